"""Golden outputs of the estimator: record every field of a fixed seeded mix, compare two.

    python -m benchmarks.golden record --out /tmp/golden.jsonl
    python -m benchmarks.golden compare /tmp/golden-base.jsonl /tmp/golden.jsonl [--tol 0]

To record another tree (e.g. the baseline), import it first on the path; the script itself
uses only the estimator's public API, MuJoCo and numpy, and finds the robots' MJCF files
beside the estimator package it imported::

    cd /work/wt-base && PYTHONPATH=/work/wt-base python /work/wt-est/benchmarks/golden.py \\
        record --out /tmp/golden-base.jsonl

The mix (seeded, the same on every run): lwr7, panda and planar4, noise-free and 20 dB
(sigma = rms(tau) / 10 per joint, the estimator told that sigma):

- "estimate": global ``estimate()`` of MuJoCo ``mj_applyFT`` pushes at random points of
  random links at random poses (``--n`` per robot and noise);
- "estimate_samples": a few of them with ``keep_samples=True`` and, on the 7-joint arms,
  ``max_contacts=2`` (the samples a pair estimate keeps);
- "cone": a few with ``force_model="cone"`` on pushes 20 deg off the normal;
- "pair": ``max_contacts=2`` estimates of two pushes at once (lwr7, panda);
- "update": ``update()`` tracks on a moving arm (every joint by up to 2e-4 rad a step)
  with the contact sliding 1 mm and 0.5 deg a step (``--tracks`` x ``--steps`` per robot
  and noise), each step's ``last_event`` and ``last_fallback`` recorded too;
- "update_pair": ``max_contacts=2`` tracks of two sliding pushes, "update_cone" cone tracks.

Each record is one JSON line: its kind, robot, noise, index and the result, every field of
the frozen result dataclasses (nested Candidates, Contacts, Reasons, arrays) with floats as
``repr`` strings (exact) and the rest as they are; ``solve_time`` (wall time) is left out.
``compare`` prints the number of differing records by kind and by top-level field; floats
differ when ``|a - b| > tol * max(1, |a|, |b|)``.
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np

# Run as a script, this folder comes first on the path, and its estimator.py (a benchmark)
# would shadow the estimator package: the package of PYTHONPATH (or the working tree) wins.
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import estimator  # noqa: E402 (after the path fix above)
from estimator import ContactEstimator, RobotModel  # noqa: E402

ROBOT_NAMES = ("lwr7", "panda", "planar4")
SKIPPED_FIELDS = ("solve_time",)
"""Wall time: differs on every run."""


def robot_path(name: str) -> Path:
    """The bundled MJCF file of ``name``, beside the imported estimator package."""
    return Path(estimator.__file__).resolve().parents[1] / "assets" / name / f"{name}.xml"


# --------------------------------------------------------------------------- the mix
def make_pushes(name: str, n: int, seed: int, tilt: float = 0.0, f: float = 20.0):
    """n pushes (q [rad] (nq,), tau [N m] (nv,)) from MuJoCo alone: ``f`` [N] at a random
    point of a random moving cylinder's surface, ``tilt`` [rad] off the normal."""
    m = mujoco.MjModel.from_xml_path(str(robot_path(name)))
    d = mujoco.MjData(m)
    cyl = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
    geoms = [g for g in range(m.ngeom)
             if int(m.geom_type[g]) in cyl and m.body_jntnum[m.geom_bodyid[g]] > 0]
    rng = np.random.default_rng(seed)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    out = []
    while len(out) < n:
        q = 0.5 * (lo + hi) + 0.4 * (hi - lo) * rng.uniform(-1, 1, m.nq)
        tau = push_torque(m, d, q, geoms[rng.integers(len(geoms))], rng, tilt, f)
        if np.linalg.norm(tau) > 1e-3 * f:
            out.append((q, tau))
    return out


def push_torque(m, d, q, g, rng, tilt: float, f: float) -> np.ndarray:
    """[N m] (nv,) MuJoCo's joint torques of a push of f [N] on geom g at q: a random point
    of its middle 90 %, a random direction normal to the axis, tilted by ``tilt`` [rad]
    toward a random tangent (rng draws: place, phi, tangent)."""
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    R = d.geom_xmat[g].reshape(3, 3)
    radius, half = m.geom_size[g][:2]
    axis = d.geom_xpos[g] + rng.uniform(-0.9, 0.9) * half * R[:, 2]
    phi = rng.uniform(-np.pi, np.pi)
    u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
    gamma = rng.uniform(-np.pi, np.pi)
    tangent = np.cos(gamma) * R[:, 2] + np.sin(gamma) * np.cross(R[:, 2], u)
    direction = np.cos(tilt) * u + np.sin(tilt) * tangent
    tau = np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, f * direction, np.zeros(3), axis - radius * u,
                      m.geom_bodyid[g], tau)
    return tau


def noisy(tau, rng, snr_db):
    """(tau with white noise at ``snr_db``, sigma [N m]); (tau, 0) for None."""
    if snr_db is None:
        return tau, 0.0
    sigma = float(np.sqrt(np.mean(tau**2)) / 10 ** (snr_db / 20))
    return tau + rng.normal(0.0, sigma, tau.shape), sigma


def track_torques(twin: RobotModel, rng, steps: int, n_contacts: int = 1):
    """One track: (q, tau) per step, the arm moving slowly and ``n_contacts`` model pushes
    (15 N) sliding 1 mm and 0.5 deg a step from random points (the model's own torques)."""
    lo, hi = -1.2, 1.2
    q0 = rng.uniform(lo, hi, twin.nq)
    dq = rng.uniform(-2e-4, 2e-4, twin.nq)
    L = twin.total_length
    starts = np.sort(rng.uniform(0.15, 0.95, n_contacts))
    if n_contacts == 2 and (starts[1] - starts[0]) * L < 0.15:
        starts[1] = min(0.98, starts[0] + 0.15 / L)
    phis = rng.uniform(-np.pi, np.pi, n_contacts)
    dirs = np.where(starts < 0.5, 1.0, -1.0)
    out = []
    for i in range(steps):
        q = q0 + i * dq
        tau = np.zeros(twin.nv)
        for s0, phi0, sd in zip(starts, phis, dirs, strict=True):
            s = float(np.clip(s0 + sd * i * 1e-3 / L, 0.0, 1.0))
            phi = phi0 + np.radians(0.5) * i
            tau = tau + twin.point_jacobian(q, s).T @ (15.0 * twin.direction(q, s, phi))
        out.append((q, tau))
    return out


# --------------------------------------------------------------------------- encoding
def encode(x):
    """A JSON value of a result: floats as repr strings, arrays as {shape, v}, dataclasses
    as {field: value} (SKIPPED_FIELDS left out), enums as their value."""
    if x is None or isinstance(x, bool):
        return x
    if isinstance(x, enum.Enum):
        return encode(x.value)
    if isinstance(x, str):
        return str(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    if isinstance(x, np.ndarray):
        return {"shape": list(x.shape), "v": [encode(v) for v in x.ravel().tolist()]}
    if dataclasses.is_dataclass(x):
        return {f.name: encode(getattr(x, f.name)) for f in dataclasses.fields(x)
                if f.name not in SKIPPED_FIELDS}
    if isinstance(x, (tuple, list)):
        return [encode(v) for v in x]
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(f"golden: cannot encode {type(x).__name__}")


def record(out: Path, n: int, tracks: int, steps: int, seed: int) -> int:
    t0 = time.perf_counter()
    count = 0
    with out.open("w") as fh:
        def put(kind, name, snr, i, result, est=None):
            nonlocal count
            rec = {"kind": kind, "robot": name, "noise": snr, "i": i, "result": encode(result)}
            if est is not None:
                rec["event"] = est.last_event
                rec["fallback"] = est.last_fallback
            fh.write(json.dumps(rec, sort_keys=True) + "\n")
            count += 1

        for name in ROBOT_NAMES:
            robot = RobotModel.from_mjcf(robot_path(name))
            twin = RobotModel.from_mjcf(robot_path(name))
            two = robot.nv >= 7
            for snr in (None, 20.0):
                rng = np.random.default_rng(seed + (0 if snr is None else 1))
                pushes = make_pushes(name, n, seed + 10 * ROBOT_NAMES.index(name))
                for i, (q, tau) in enumerate(pushes):
                    tau_in, sigma = noisy(tau, rng, snr)
                    put("estimate", name, snr, i,
                        ContactEstimator(robot, noise_std=sigma).estimate(q, tau_in))
                for i, (q, tau) in enumerate(pushes[:6]):
                    tau_in, sigma = noisy(tau, rng, snr)
                    extra = dict(max_contacts=2) if two and i % 2 else {}
                    put("estimate_samples", name, snr, i, ContactEstimator(
                        robot, noise_std=sigma, keep_samples=True, **extra).estimate(q, tau_in))
                cone = make_pushes(name, 6, seed + 100, tilt=np.radians(20.0))
                for i, (q, tau) in enumerate(cone):
                    tau_in, sigma = noisy(tau, rng, snr)
                    put("cone", name, snr, i, ContactEstimator(
                        robot, noise_std=sigma, force_model="cone").estimate(q, tau_in))
                if two:
                    for i, (q, ta) in enumerate(make_pushes(name, 8, seed + 200)):
                        # A second MuJoCo push at the same pose, on another random link.
                        tau_in, sigma = noisy(ta + _repush(name, q, seed + i), rng, snr)
                        put("pair", name, snr, i, ContactEstimator(
                            robot, noise_std=sigma, max_contacts=2).estimate(q, tau_in))
                for j in range(tracks):
                    _track(put, "update", name, snr, j, robot, twin, rng, steps, {})
                if snr is None:
                    _track(put, "update_cone", name, snr, 0, robot, twin, rng, 40,
                           dict(force_model="cone"))
                if two:
                    _track(put, "update_pair", name, snr, 0, robot, twin, rng, 40,
                           dict(max_contacts=2), n_contacts=2)
    print(f"wrote {count} records to {out} in {time.perf_counter() - t0:.1f} s "
          f"(estimator from {Path(estimator.__file__).resolve().parent})")
    return 0


def _repush(name: str, q, seed: int) -> np.ndarray:
    """A second MuJoCo push at pose q (another random link and point)."""
    m = mujoco.MjModel.from_xml_path(str(robot_path(name)))
    d = mujoco.MjData(m)
    cyl = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
    geoms = [g for g in range(m.ngeom)
             if int(m.geom_type[g]) in cyl and m.body_jntnum[m.geom_bodyid[g]] > 0]
    rng = np.random.default_rng(seed)
    return push_torque(m, d, q, geoms[rng.integers(len(geoms))], rng, 0.0, 20.0)


def _track(put, kind, name, snr, j, robot, twin, rng, steps, opts, n_contacts=1):
    steps_qt = track_torques(twin, rng, steps, n_contacts)
    _, sigma = noisy(steps_qt[0][1], rng, snr)
    est = ContactEstimator(robot, noise_std=sigma, **opts)
    for i, (q, tau) in enumerate(steps_qt):
        if sigma:
            tau = tau + rng.normal(0.0, sigma, tau.shape)
        put(kind, name, snr, j * 100_000 + i, est.update(q, tau), est)


# --------------------------------------------------------------------------- compare
def _differs(a, b, tol: float) -> bool:
    if isinstance(a, str) and isinstance(b, str) and a != b:
        try:
            x, y = float(a), float(b)
        except ValueError:
            return True
        if math.isnan(x) and math.isnan(y):
            return False
        return not abs(x - y) <= tol * max(1.0, abs(x), abs(y))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() != b.keys() or any(_differs(a[k], b[k], tol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) != len(b) or any(_differs(x, y, tol) for x, y in zip(a, b, strict=True))
    return a != b


def compare(path_a: Path, path_b: Path, tol: float, show: int,
            ignore: frozenset[str] = frozenset()) -> int:
    A = [json.loads(line) for line in path_a.open()]
    B = [json.loads(line) for line in path_b.open()]
    if len(A) != len(B):
        print(f"record counts differ: {len(A)} vs {len(B)}")
    by_kind, by_field, total = Counter(), Counter(), Counter()
    shown = 0
    for a, b in zip(A, B, strict=False):
        key = (a["kind"], a["robot"], a["noise"], a["i"])
        if key != (b["kind"], b["robot"], b["noise"], b["i"]):
            print(f"records out of step at {key}")
            return 2
        total[a["kind"]] += 1
        fields = []
        ra, rb = a["result"], b["result"]
        if (ra is None) != (rb is None):
            fields = ["<None>"]
        elif ra is not None:
            fields = [f for f in sorted((set(ra) | set(rb)) - ignore)
                      if f not in ra or f not in rb or _differs(ra[f], rb[f], tol)]
        fields += [f for f in ("event", "fallback") if a.get(f) != b.get(f)]
        if fields:
            by_kind[a["kind"]] += 1
            by_field.update(fields)
            if shown < show:
                print(f"  {key}: {', '.join(fields)}")
                shown += 1
    print(f"tol {tol:g}: {sum(by_kind.values())} of {min(len(A), len(B))} records differ")
    for kind in total:
        print(f"  {kind:18s} {by_kind[kind]:6d} of {total[kind]}")
    for f, c in by_field.most_common():
        print(f"  field {f:18s} {c:6d}")
    return 0 if not by_kind and len(A) == len(B) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run the mix and write its results")
    r.add_argument("--out", type=Path, required=True, help="the JSON-lines file to write")
    r.add_argument("--n", type=int, default=60, help="global estimates per robot and noise")
    r.add_argument("--tracks", type=int, default=5, help="update() tracks per robot and noise")
    r.add_argument("--steps", type=int, default=150, help="steps per update() track")
    r.add_argument("--seed", type=int, default=0)
    c = sub.add_parser("compare", help="count the records that differ, by kind and field")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    c.add_argument("--tol", type=float, default=0.0, help="relative float tolerance")
    c.add_argument("--show", type=int, default=20, help="differing records to list")
    c.add_argument("--ignore", default="", help="comma-separated result fields not compared "
                   "(a field one tree does not have: force_model against trees before it)")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        return record(args.out, args.n, args.tracks, args.steps, args.seed)
    ignore = frozenset(f for f in args.ignore.split(",") if f)
    return compare(args.a, args.b, args.tol, args.show, ignore)


if __name__ == "__main__":
    sys.exit(main())
