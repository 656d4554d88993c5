"""Benchmark of the estimator on seeded random contacts on lwr7 (prints figures, asserts nothing).

    python -m benchmarks.estimator            # 300 contacts (about a minute)
    python -m benchmarks.estimator --n 50     # quicker
    python -m benchmarks.estimator --mix      # the realistic mix instead: every link of
                                              # lwr7, panda, planar4 (benchmarks/mix.py)

Truth: MuJoCo's mj_applyFT of a radial force at a random point of the surface of links 4-7
(the observable ones) at a random pose. For each global method it prints the median and p95
time of ``estimate()``, the evaluations, the share of contacts where it found the global
minimum (noise-free: within 1 mm of the truth, whose cost is 0), and the location and
direction errors at 0 dB and 20 dB noise; the experimental friction-cone model is timed on
the same (normal) pushes. ``scipy.optimize.direct`` runs on the same
objective as an independent DIRECT. ``update()`` is timed on slowly moving contacts on a
slowly moving arm.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import direct as scipy_direct

from estimator import ContactEstimator, RobotModel
from estimator.options import FORCE_MODELS

REPO = Path(__file__).resolve().parents[1]
LWR7 = REPO / "assets" / "lwr7" / "lwr7.xml"


def make_contacts(n: int, seed: int, segments=(3, 4, 5, 6), f: float = 20.0):
    """n contacts: (q, tau, axis_point, force) from MuJoCo alone."""
    m = mujoco.MjModel.from_xml_path(str(LWR7))
    d = mujoco.MjData(m)
    geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"link{k + 1}_geom") for k in segments]
    rng = np.random.default_rng(seed)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    out = []
    for _ in range(n):
        q = 0.5 * (lo + hi) + 0.4 * (hi - lo) * rng.uniform(-1, 1, m.nq)
        g = geoms[rng.integers(len(geoms))]
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        R = d.geom_xmat[g].reshape(3, 3)
        radius, half = m.geom_size[g][:2]
        axis = d.geom_xpos[g] + rng.uniform(-0.9, 0.9) * half * R[:, 2]
        phi = rng.uniform(-np.pi, np.pi)
        u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
        tau = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, f * u, np.zeros(3), axis - radius * u, m.geom_bodyid[g], tau)
        out.append((q, tau, axis, f * u))
    return out


def add_noise(tau, snr_db, rng):
    sigma = np.sqrt(np.mean(tau**2)) / 10 ** (snr_db / 20)
    return tau + rng.normal(0, sigma, tau.shape), sigma


def angle_deg(a, b):
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300)
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def run_scipy_direct(est, q, tau, maxfun):
    """scipy's DIRECT (Jones, locally biased) on the estimator's own (s, phi) objective."""
    robot = est.robot
    cost = est.objective(q, tau)
    count = [0]

    def f(x):
        count[0] += 1
        return cost(x[0], x[1])

    t0 = time.perf_counter()
    res = scipy_direct(f, [(0, 1), (-np.pi, np.pi)], maxfun=maxfun, maxiter=100000,
                       locally_biased=True)
    dt = time.perf_counter() - t0
    s, phi = res.x
    st = robot.backbone(q)
    k, t = robot.locate(s)
    R = st.R_world_segment[k]
    point = st.origin[k] + t * R[:, 2]
    u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
    return point, u, dt, count[0]


def stats(x):
    x = np.asarray(x, dtype=float)
    return np.median(x), np.percentile(x, 95)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=300, help="number of random contacts (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="seed of contacts and noise")
    ap.add_argument("--direct-maxeval", type=int, default=1000, help="DIRECT budget (nlopt, scipy)")
    ap.add_argument("--track-steps", type=int, default=300, help="update() steps per track")
    ap.add_argument("--mix", action="store_true",
                    help="run benchmarks.mix (all links of lwr7, panda, planar4; clean and 20 dB; "
                         "estimate() and update(); also links 4-7) with --n contacts a row")
    args = ap.parse_args(argv)
    if args.mix:
        from benchmarks import mix

        for model in FORCE_MODELS:
            mix.main(["--n", str(args.n), "--seed", str(args.seed), "--force-model", model])
        return

    robot = RobotModel.from_mjcf(LWR7)
    contacts = make_contacts(args.n, args.seed)
    rng = np.random.default_rng(args.seed + 1)
    noisy = [add_noise(tau, 20.0, rng) for _, tau, _, _ in contacts]

    rows = []
    methods = {
        "profile (default)": dict(method="profile"),
        f"nlopt DIRECT {args.direct_maxeval}": dict(method="direct",
                                                     direct_maxeval=args.direct_maxeval),
        "cone (experimental)": dict(force_model="cone"),
    }
    for name, opts in methods.items():
        est = ContactEstimator(robot, **opts)
        est.estimate(contacts[0][0], contacts[0][1])  # warm-up
        times, evals, found, err0, ang0 = [], [], [], [], []
        for q, tau, axis, F in contacts:
            t0 = time.perf_counter()
            e = est.estimate(q, tau)
            times.append(time.perf_counter() - t0)
            evals.append(e.evaluations)
            err0.append(np.linalg.norm(e.point - axis))
            ang0.append(angle_deg(e.force, F))
            found.append(err0[-1] < 1e-3)
        err20, ang20 = [], []
        for (q, _, axis, F), (tau_n, sigma) in zip(contacts, noisy, strict=True):
            e = ContactEstimator(robot, noise_std=sigma, **opts).estimate(q, tau_n)
            err20.append(np.linalg.norm(e.point - axis))
            ang20.append(angle_deg(e.force, F))
        rows.append((name, times, evals, found, err0, ang0, err20, ang20))

    # scipy DIRECT on the same objective (noise-free and 20 dB).
    plain = ContactEstimator(robot)
    times, evals, found, err0, ang0, err20, ang20 = [], [], [], [], [], [], []
    for (q, tau, axis, F), (tau_n, _) in zip(contacts, noisy, strict=True):
        p, u, dt, n = run_scipy_direct(plain, q, tau, args.direct_maxeval)
        times.append(dt)
        evals.append(n)
        err0.append(np.linalg.norm(p - axis))
        ang0.append(angle_deg(u, F))
        found.append(err0[-1] < 1e-3)
        p, u, _, _ = run_scipy_direct(plain, q, tau_n, args.direct_maxeval)
        err20.append(np.linalg.norm(p - axis))
        ang20.append(angle_deg(u, F))
    rows.append((f"scipy DIRECT {args.direct_maxeval}", times, evals, found, err0, ang0, err20,
                 ang20))

    print(f"lwr7, {args.n} random contacts on links 4-7 (seed {args.seed}), 20 N")
    print(f"{'method':24s} {'median ms':>9s} {'p95 ms':>7s} {'evals':>6s} {'global':>7s} "
          f"{'err0 mm':>8s} {'ang0 deg':>8s} {'err20 mm':>9s} {'ang20 deg':>9s}")
    for name, times, evals, found, err0, ang0, err20, ang20 in rows:
        med, p95 = stats(times)
        print(f"{name:24s} {med * 1e3:9.3f} {p95 * 1e3:7.3f} {np.median(evals):6.0f} "
              f"{100 * np.mean(found):6.1f}% {np.median(err0) * 1e3:8.3f} {np.median(ang0):8.3f} "
              f"{np.median(err20) * 1e3:9.1f} {np.median(ang20):9.2f}")
    base = np.median(rows[0][1])
    for name, times, *_ in rows[1:]:
        print(f"profile is {np.median(times) / base:.0f}x faster than {name}")

    # update(): slowly moving contacts (1 mm and 0.5 deg per step) on a slowly moving arm
    # (every joint by up to 2e-4 rad a step: each step's kinematics are new), noise-free; the
    # torques and the true points from a twin model, so that the timed model sees only its
    # own calls.
    est = ContactEstimator(robot)
    twin = RobotModel.from_mjcf(LWR7)
    times, n_local, errs = [], 0, []
    for q0, _, _, _ in contacts[: max(1, args.n // 30)]:
        est.reset()
        s0 = rng.uniform(0.62, 0.9)
        phi0 = rng.uniform(-np.pi, np.pi)
        dq = rng.uniform(-2e-4, 2e-4, q0.shape)
        for i in range(args.track_steps):
            q = q0 + i * dq
            s = min(s0 + i * 1e-3 / robot.total_length, 1.0)
            phi = phi0 + np.radians(0.5) * i
            tau = twin.point_jacobian(q, s).T @ (15.0 * twin.direction(q, s, phi))
            t0 = time.perf_counter()
            e = est.update(q, tau)
            dt = time.perf_counter() - t0
            if est.last_event == "local":
                times.append(dt)
                n_local += 1
            errs.append(np.linalg.norm(e.point - twin.point(q, s)))
    med, p95 = stats(times)
    print(f"update() local step: median {med * 1e3:.3f} ms, p95 {p95 * 1e3:.3f} ms over "
          f"{n_local} local steps of {len(errs)}; location error median "
          f"{np.median(errs) * 1e3:.4f} mm, max {np.max(errs) * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
