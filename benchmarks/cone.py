"""The friction-cone model beside the normal one on the realistic mix, and its global minimum
against an independent brute force (prints figures, asserts nothing).

    python -m benchmarks.cone                  # 60 contacts, 6 tracks per robot and noise
    python -m benchmarks.cone --n 200 --n-ref 100 --robots lwr7,panda
    python -m benchmarks.cone --n 30 --against /path/to/other/tree   # this tree vs another

The mix is benchmarks.mix's: every link of lwr7 and panda (planar4 with ``--robots``),
MuJoCo pushes tilted 20 deg off the normal (inside the cone of friction 0.5), clean and at
20 dB (sigma = rms(tau) / 10, the estimator told it), the arm moving during the update()
tracks. Per row, both models on the same contacts, interleaved call by call:
``estimate()`` median and p95 [ms] (a fresh estimator, warmed on another contact: the
kinematics of a new q), ``update()`` median, p95 and p99 [ms] over every step of the sliding
tracks (global fallbacks included), the share of local steps and ``differ``: of the local
answers checked against a global estimate() of the same sample, those whose best link differs
or whose cost exceeds the global's by more than its rival tolerance; for the cone, ``global``:
the share of the first ``--n-ref`` contacts where estimate()'s cost is within 1e-9 + 1e-5 x
the reference's of the minimum of testsupport/cone_reference.py (a brute force every 2 mm
and 3 deg, closed forms of the best force on the cone's boundary for a grid of boundary
angles, Newton steps, its best minima polished by Nelder-Mead; nothing of estimator/cone.py).
"""

from __future__ import annotations

import argparse
import os
import pickle
import subprocess
import sys
import tempfile
import time

import numpy as np

from app.robots import ROBOTS
from benchmarks import mix
from estimator import ContactEstimator, RobotModel
from estimator.ambiguity import rival_tolerance
from estimator.options import FORCE_MODELS
from testsupport.cone_reference import reference_minimum

MODELS = FORCE_MODELS
TILT = np.radians(20.0)


def time_rows(robot, contacts, snr, seed):
    """{model: estimate() times [ms]} on the same contacts and noise, the models interleaved;
    and the cone's estimates with their noisy torques."""
    rng = np.random.default_rng(seed)
    inputs = [mix.noisy(tau, rng, snr) if snr else (tau, 0.0) for _, tau, _ in contacts]
    times = {m: [] for m in MODELS}
    cone_out = []
    for i, ((q, _, _), (tau, sigma)) in enumerate(zip(contacts, inputs, strict=True)):
        for model in MODELS:
            est = ContactEstimator(robot, noise_std=sigma, force_model=model)
            est.estimate(contacts[i - 1][0], contacts[i - 1][1])  # warm on another q
            t0 = time.perf_counter()
            e = est.estimate(q, tau)
            times[model].append(1e3 * (time.perf_counter() - t0))
            if model == "cone":
                cone_out.append((q, tau, e))
    return times, cone_out


def same_link_within_tolerance(local, glob, options) -> bool:
    """Whether a local answer names the global estimate()'s best link at a cost not above
    the global's by more than its rival tolerance (the ``differ`` column counts the rest)."""
    tol = rival_tolerance(glob.tau_norm, glob.noise_std, options.confidence, options.cost_tol,
                          options.model_error)[0]
    return local.body == glob.body and not local.cost > glob.cost + tol


def time_tracks(robot, twin, contacts, snr, rng, opts, steps):
    """update() on mix.sliding_track's tracks (the arm moving): (times [ms], local share,
    local answers checked, disagreements), each local answer checked against a global
    estimate() of the same sample (mix.checked_tracks, same_link_within_tolerance)."""
    times, local, checked, same = mix.checked_tracks(robot, twin, contacts, snr, rng, opts,
                                                     steps, same_link_within_tolerance)
    return times, local / max(len(times), 1), checked, checked - same


def found_share(robot, cone_out, n_ref):
    """Share of the first n_ref cone estimates that reached the reference minimum."""
    hits = []
    for q, tau, e in cone_out[:n_ref]:
        ref = reference_minimum(robot, q, tau, mu=0.5, ds=2e-3, n_phi=120)[0]
        hits.append(e is not None and e.cost <= ref + 1e-9 + 1e-5 * ref)
    return float(np.mean(hits)) if hits else float("nan"), len(hits)


# Run from a tree's root (its own estimator imported): the cone's estimate() on pickled cases,
# each on a fresh estimator warmed on another contact, then update() along pickled tracks;
# thread CPU time [ms] and cost per case and per step.
_WORKER = """
import pickle, sys, time
from app.robots import ROBOTS
from estimator import ContactEstimator, RobotModel
cases, tracks = pickle.load(open(sys.argv[1], "rb"))
robots = {n: RobotModel.from_mjcf(ROBOTS[n]) for n in {c[0] for c in cases + tracks}}
out = []
for name, q, tau, sigma, wq, wtau in cases:
    est = ContactEstimator(robots[name], noise_std=sigma, force_model="cone")
    est.estimate(wq, wtau)
    t0 = time.thread_time()
    e = est.estimate(q, tau)
    out.append((1e3 * (time.thread_time() - t0), e.cost))
steps = []
for name, sigma, track in tracks:
    est = ContactEstimator(robots[name], noise_std=sigma, force_model="cone")
    for i, (q, tau) in enumerate(track):
        t0 = time.thread_time()
        e = est.update(q, tau)
        dt = 1e3 * (time.thread_time() - t0)
        if i:  # the first step is the onset's global search
            steps.append((dt, e.cost if e is not None else float("nan"), est.last_event))
pickle.dump((out, steps), open(sys.argv[2], "wb"))
"""


def against(tree: str, args) -> int:
    """The cone's estimate() in this tree and in ``tree``, on the same contacts, each tree in
    its own process from its root, alternately (--rounds times, the order flipped each round):
    per robot and noise the median thread CPU time [ms], the least of the rounds a contact
    (CPU time and the least: the other processes of a shared machine add to wall-clock time,
    and to no run less than to its least), and how many costs differ by more than 1e-9."""
    trees = {"this": os.getcwd(), "other": os.path.abspath(tree)}
    cases, rows, tracks, track_rows = [], [], [], []
    for name in args.robots.split(","):
        contacts = mix.make_contacts(name, args.n, args.seed, None, TILT)
        twin = RobotModel.from_mjcf(ROBOTS[name])
        for snr in (None, 20.0):
            rng = np.random.default_rng(args.seed + 1)
            for i, (q, tau, _) in enumerate(contacts):
                tau_in, sigma = mix.noisy(tau, rng, snr) if snr else (tau, 0.0)
                cases.append((name, q, tau_in, sigma, *contacts[i - 1][:2]))
                rows.append((name, "clean" if snr is None else "20 dB"))
            rng = np.random.default_rng(args.seed + 2)
            for q0, _, body in contacts[: args.tracks]:
                sigma, track = mix.sliding_track(twin, q0, body, snr, rng, args.steps)
                tracks.append((name, sigma, track))
                track_rows += [(name, "clean" if snr is None else "20 dB")] * (args.steps - 1)
    times = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "cases.pkl")
        with open(path, "wb") as f:
            pickle.dump((cases, tracks), f)
        for r in range(args.rounds):
            for k in (("this", "other") if r % 2 == 0 else ("other", "this")):
                out = os.path.join(tmp, f"{k}.pkl")
                subprocess.run([sys.executable, "-c", _WORKER, path, out], cwd=trees[k],
                               env={**os.environ, "PYTHONPATH": trees[k]}, check=True)
                with open(out, "rb") as f:
                    times[k].append(pickle.load(f))
    t = {k: np.min([[x[0] for x in run[0]] for run in v], axis=0) for k, v in times.items()}
    cost = {k: np.array([x[1] for x in v[-1][0]]) for k, v in times.items()}
    print(f"the cone's estimate(), thread CPU ms (median, least of {args.rounds} runs a contact); "
          f"this tree {trees['this']} vs {trees['other']}")
    _print_rows(rows, t["this"], t["other"])
    n, total, lower, _ = _cost_diff(cost["this"], cost["other"])
    print(f"costs differing by more than 1e-9: {n} of {total}; lower here: {lower}")
    if tracks:
        _print_updates(times, track_rows, args)
    return 0


def _print_updates(times, track_rows, args) -> None:
    """against()'s update() lines: per robot and noise the median and p95 thread CPU time
    [ms] of every step after the onset (the least of the rounds a step), the share of local
    steps, and how many steps' costs differ between the trees by more than 1e-9."""
    u = {k: np.min([[x[0] for x in run[1]] for run in v], axis=0) for k, v in times.items()}
    last = {k: v[-1][1] for k, v in times.items()}
    print(f"the cone's update(), thread CPU ms ({args.tracks} tracks x {args.steps} steps a row, "
          f"the arm moving; the onset not counted)")
    local = {k: np.array([x[2] == "local" for x in v]) for k, v in last.items()}
    _print_rows(track_rows, u["this"], u["other"],
                lambda m, k: f" local {100 * np.mean(local[k][m]):5.1f}%")
    n, total, lower, worst = _cost_diff(np.array([x[1] for x in last["this"]]),
                                        np.array([x[1] for x in last["other"]]))
    print(f"update() costs differing by more than 1e-9: {n} of {total}; lower here: {lower}; "
          f"the most higher here: {worst:.2g}")


def _print_rows(rows, this, other, extra=None) -> None:
    """against()'s table: per (robot, noise) of ``rows`` (one a sample) and over all, each
    tree's median and p95 [ms] of its samples ``this`` / ``other`` and the ratio of the
    medians; ``extra(m, "this" | "other")``: more of a tree's figures for the samples m."""
    keys = np.array([f"{a} {b}" for a, b in rows])
    for key in [*dict.fromkeys(keys), "all"]:
        m = keys == key if key != "all" else np.ones(len(keys), bool)
        a, b = this[m], other[m]
        ea, eb = (extra(m, "this"), extra(m, "other")) if extra else ("", "")
        print(f"{key:14s} this {np.median(a):7.3f} p95 {np.percentile(a, 95):7.3f}{ea} | "
              f"other {np.median(b):7.3f} p95 {np.percentile(b, 95):7.3f}{eb} | "
              f"x{np.median(b) / np.median(a):.2f}")


def _cost_diff(ca: np.ndarray, cb: np.ndarray) -> tuple[int, int, int, float]:
    """(costs differing by more than 1e-9 (NaN, no answer, differs), of how many, how many
    of them lower in ``ca``, the most ``ca`` is higher by)."""
    diff = ~(np.abs(ca - cb) <= 1e-9)
    up = diff & ~(ca < cb)
    return (int(diff.sum()), len(diff), int((diff & (ca < cb)).sum()),
            float(np.max((ca - cb)[up], initial=0.0)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=60, help="contacts per robot and noise")
    ap.add_argument("--n-ref", type=int, default=30,
                    help="of those, how many the brute-force reference checks (~3 s each)")
    ap.add_argument("--tracks", type=int, default=6, help="update() tracks per robot and noise")
    ap.add_argument("--steps", type=int, default=60, help="update() steps per track")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robots", default="lwr7,panda")
    ap.add_argument("--against", metavar="TREE",
                    help="instead: the cone's estimate() here vs in another tree (CPU time)")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: runs per tree")
    args = ap.parse_args(argv)
    if args.against:
        return against(args.against, args)
    print(f"all links, pushes {np.degrees(TILT):.0f} deg off the normal, 20 N; estimate(): "
          f"{args.n} contacts a row; update(): {args.tracks} tracks x {args.steps} steps, the "
          f"arm moving; global: the cone vs the brute force on {args.n_ref} a row")
    print(f"{'robot':8s} {'noise':5s} | {'model':6s} {'estimate ms':>11s} {'p95':>7s} | "
          f"{'update ms':>9s} {'p95':>7s} {'p99':>7s} {'local':>6s} {'differ':>7s} | "
          f"{'global':>7s}")
    all_t = {m: {"estimate": [], "update": [], "checked": 0, "bad": 0, "local": 0}
             for m in MODELS}
    for name in args.robots.split(","):
        robot = RobotModel.from_mjcf(ROBOTS[name])
        twin = RobotModel.from_mjcf(ROBOTS[name])
        contacts = mix.make_contacts(name, args.n, args.seed, None, TILT)
        for snr in (None, 20.0):
            times, cone_out = time_rows(robot, contacts, snr, args.seed + 1)
            share, n_ref = found_share(robot, cone_out, args.n_ref)
            for model in MODELS:
                rng = np.random.default_rng(args.seed + 2)
                t_u, loc, checked, bad = time_tracks(robot, twin, contacts[: args.tracks], snr,
                                                     rng, {"force_model": model}, args.steps)
                t_e = np.asarray(times[model])
                row = all_t[model]
                row["estimate"].extend(t_e)
                row["update"].extend(t_u)
                row["checked"] += checked
                row["bad"] += bad
                row["local"] += round(loc * len(t_u))
                glob = f"{100 * share:6.1f}%" if model == "cone" else f"{'':7s}"
                print(f"{name:8s} {'clean' if snr is None else '20 dB':5s} | {model:6s} "
                      f"{np.median(t_e):11.3f} {np.percentile(t_e, 95):7.3f} | "
                      f"{np.median(t_u):9.3f} {np.percentile(t_u, 95):7.3f} "
                      f"{np.percentile(t_u, 99):7.3f} {100 * loc:5.1f}% {bad:3d}/{checked:<3d} | "
                      f"{glob}", flush=True)
    for model in MODELS:
        row = all_t[model]
        e, u = np.asarray(row["estimate"]), np.asarray(row["update"])
        print(f"all rows, {model:6s}: estimate() median {np.median(e):.3f} ms p95 "
              f"{np.percentile(e, 95):.3f}; update() median {np.median(u):.3f} ms p95 "
              f"{np.percentile(u, 95):.3f} p99 {np.percentile(u, 99):.3f}; local "
              f"{100 * row['local'] / max(len(u), 1):.1f}%, differ {row['bad']}/{row['checked']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
