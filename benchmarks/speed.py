"""estimate() and update() of two trees side by side, on the realistic mix (issue 24).

    python -m benchmarks.speed                          # this tree against /work/wt-base
    python -m benchmarks.speed --base /path/to/tree --n 40 --tracks 4 --steps 100

Each tree runs in its own subprocess (its root the working directory and first on the path,
so that its estimator package is the one imported); the two get the same jobs, one job at a
time, in alternating order (ABBA), so that a busy machine slows both alike. The mix is
benchmarks.mix's (this folder's copy, run by both): every link of lwr7, panda and planar4,
clean and 20 dB (sigma = rms(tau) / 10 per joint, told to the estimator), default options.

- estimate(): ``--n`` MuJoCo pushes per robot and noise; each timed call on a fresh
  estimator warmed on the previous push (another q: the timed call computes the kinematics
  of a new configuration, as benchmarks.mix.time_estimates).
- update(): ``--tracks`` tracks of ``--steps`` steps per robot and noise, the contact
  sliding 1 mm and 0.5 deg a step and the arm moving (every joint by up to 2e-4 rad a step),
  every step timed (global fallbacks included), as benchmarks.mix.time_tracks; the torques
  are computed before the timed calls.

Prints the median, p95 (and p99 for update()) [ms] of each tree per robot and over the whole
mix, and base / this tree of each figure. ``--causes``: also each tree's update() steps by
cause (what the step did, ``last_event``; why it fell back to the global search,
``last_fallback``; whether the windowed judge ran, ``Tracker._local_judged``; the previous
answer's ambiguity), with their count, how many took over 1 ms and their median / p95 /
max [ms] of thread CPU time: what sets the p99. Wall clock of this process's calls: the machine
may be shared, hence the interleaving; asserts nothing.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROBOTS = ("lwr7", "panda", "planar4")
NOISES = (None, 20.0)


# --------------------------------------------------------------------------- the worker
def _mix():
    """benchmarks/mix.py of this folder, whichever tree's estimator is on the path."""
    spec = importlib.util.spec_from_file_location("_speed_mix", HERE / "mix.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _tracks(mix, twin, contacts, snr, rng, steps):
    """[(sigma, [(q, tau), ...]), ...]: mix.time_tracks' torques, computed beforehand."""
    return [mix.sliding_track(twin, q0, body, snr, rng, steps) for q0, _, body in contacts]


def _judged_flag():
    """[flag]: set True by each call of Tracker._local_judged (the windowed judge) of the
    imported tree, where it has one (an attribute of the class, wrapped)."""
    flag = [False]
    try:
        from estimator.tracker import Tracker
    except ImportError:  # a tree before the tracker's module
        return flag
    judged = getattr(Tracker, "_local_judged", None)
    if judged is None:
        return flag

    def wrapped(self, *a, **k):
        flag[0] = True
        return judged(self, *a, **k)

    Tracker._local_judged = wrapped
    return flag


def _cause(est, prev, judged: bool) -> str:
    """One update() step's cause: event, fallback, judged or not, the previous ambiguity."""
    tr = getattr(est, "tracker", est)
    event = getattr(tr, "last_event", "?") or "-"
    fallback = getattr(tr, "last_fallback", "") or "-"
    was = "none" if prev is None else (prev.ambiguity or "plain")
    return f"{event}/{fallback}/{'judged' if judged else 'window'}/{was}"


def worker(n: int, tracks: int, steps: int, seed: int, causes: bool = False) -> None:
    """Build the mix, then answer one job a line on stdin with its times [s] on stdout
    (a "causes" job: [cause, CPU time [s]] per step)."""
    import numpy as np

    from app.robots import ROBOTS as PATHS
    from estimator import ContactEstimator, RobotModel

    mix = _mix()
    robots, work = {}, {}
    for name in ROBOTS:
        robots[name] = RobotModel.from_mjcf(PATHS[name])
        twin = RobotModel.from_mjcf(PATHS[name])
        contacts = mix.make_contacts(name, n, seed)
        for snr in NOISES:
            rng = np.random.default_rng(seed + 1)
            pushes = [mix.noisy(tau, rng, snr) if snr else (tau, 0.0) for _, tau, _ in contacts]
            work[name, snr] = (contacts, pushes,
                               _tracks(mix, twin, contacts[:tracks], snr, rng, steps))
        ContactEstimator(robots[name]).estimate(*contacts[0][:2])  # the robot's own caches
    flag = _judged_flag() if causes else None
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        kind, name, snr, i = json.loads(line)
        robot = robots[name]
        contacts, pushes, track_list = work[name, snr]
        times = []
        if kind == "estimate":
            tau_in, sigma = pushes[i]
            est = ContactEstimator(robot, noise_std=sigma)
            est.estimate(*contacts[i - 1][:2])  # warm on another q
            t0, c0 = time.perf_counter(), time.thread_time()
            est.estimate(contacts[i][0], tau_in)
            times.append((time.perf_counter() - t0, time.thread_time() - c0))
        elif kind == "causes":
            sigma, track = track_list[i]
            est = ContactEstimator(robot, noise_std=sigma)
            prev = None
            for q, tau in track:
                flag[0] = False
                c0 = time.thread_time()
                now = est.update(q, tau)
                dt = time.thread_time() - c0
                times.append((_cause(est, prev, flag[0]), dt))
                prev = now
        else:
            sigma, track = track_list[i]
            est = ContactEstimator(robot, noise_std=sigma)
            for q, tau in track:
                t0, c0 = time.perf_counter(), time.thread_time()
                est.update(q, tau)
                times.append((time.perf_counter() - t0, time.thread_time() - c0))
        print(json.dumps(times), flush=True)


# --------------------------------------------------------------------------- the parent
class Tree:
    """One tree's worker subprocess."""

    def __init__(self, root: Path, args):
        env = {**os.environ, "PYTHONPATH": str(root)}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--n", str(args.n),
               "--tracks", str(args.tracks), "--steps", str(args.steps), "--seed",
               str(args.seed)] + (["--causes"] if args.causes else [])
        self.root = root
        self.proc = subprocess.Popen(cmd, cwd=root, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)

    def ready(self) -> None:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"speed: the worker of {self.root} ended before it was ready")

    def run(self, job) -> list[list[float]]:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _figures(t_ms) -> str:
    import numpy as np

    t = np.asarray(t_ms)
    return f"{np.median(t):7.3f} {np.percentile(t, 95):7.3f} {np.percentile(t, 99):7.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", type=Path, default=Path("/work/wt-base"),
                    help="the baseline tree (default /work/wt-base, main at 5723ec5)")
    ap.add_argument("--new", type=Path, default=HERE.parent, help="the tree to compare")
    ap.add_argument("--n", type=int, default=60, help="estimate() pushes per robot and noise")
    ap.add_argument("--tracks", type=int, default=6, help="update() tracks per robot and noise")
    ap.add_argument("--steps", type=int, default=100, help="steps per update() track")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--causes", action="store_true",
                    help="also each tree's update() steps by cause (what sets the p99)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.n, args.tracks, args.steps, args.seed, args.causes)
        return 0
    import numpy as np

    trees = [Tree(args.base.resolve(), args), Tree(args.new.resolve(), args)]
    for tr in trees:
        tr.ready()
    jobs = [("estimate", name, snr, i) for name in ROBOTS for snr in NOISES
            for i in range(args.n)]
    jobs += [("update", name, snr, j) for name in ROBOTS for snr in NOISES
             for j in range(args.tracks)]
    res = {(job[0], job[1]): ([], []) for job in jobs}  # [(wall, cpu) ms] of base, new
    t0 = time.perf_counter()
    for j, job in enumerate(jobs):
        order = (0, 1) if j % 2 == 0 else (1, 0)
        for w in order:
            res[job[0], job[1]][w].extend((1e3 * a, 1e3 * b) for a, b in trees[w].run(list(job)))
    print(f"base {trees[0].root}  vs  new {trees[1].root}: the mix of benchmarks.mix (all links, "
          f"clean and 20 dB, default options, the arm moving); {args.n} estimate() pushes and "
          f"{args.tracks} x {args.steps} update() steps per robot and noise, ABBA-interleaved, "
          f"{time.perf_counter() - t0:.0f} s")
    for clock, col in (("wall clock", 0), ("thread CPU time", 1)):
        print(f"{clock} [ms]")
        print(f"{'call':9s} {'robot':8s} {'n':>5s} | {'base: median':>12s} {'p95':>7s} "
              f"{'p99':>7s} | {'new: median':>11s} {'p95':>7s} {'p99':>7s} | "
              f"{'x median':>8s} {'x p95':>6s} {'x p99':>6s}")
        for kind in ("estimate", "update"):
            for name in (*ROBOTS, "all"):
                keys = [(kind, r) for r in ROBOTS] if name == "all" else [(kind, name)]
                base = np.array([x[col] for k in keys for x in res[k][0]])
                new = np.array([x[col] for k in keys for x in res[k][1]])
                ratio = [np.percentile(base, p) / np.percentile(new, p) for p in (50, 95, 99)]
                print(f"{kind:9s} {name:8s} {len(new):5d} | {_figures(base):>28s} | "
                      f"{_figures(new):>27s} | {ratio[0]:7.2f}x {ratio[1]:5.2f}x "
                      f"{ratio[2]:5.2f}x")
    if args.causes:
        _print_causes(trees, args)
    for tr in trees:
        tr.close()
    return 0


def _print_causes(trees, args) -> None:
    """Each tree's update() steps by cause (a second, untimed-against-each-other pass: the
    tracks once more, each step's thread CPU time [ms] and cause)."""
    import numpy as np

    for tr in trees:
        by: dict[str, list[float]] = {}
        for name in ROBOTS:
            for snr in NOISES:
                for j in range(args.tracks):
                    for cause, dt in tr.run(["causes", name, snr, j]):
                        by.setdefault(cause, []).append(1e3 * dt)
        total = sum(len(v) for v in by.values())
        over = sum(int((np.asarray(v) > 1.0).sum()) for v in by.values())
        print(f"update() by cause, {tr.root} ({total} steps, {over} over 1 ms; thread CPU "
              "time [ms]; event/fallback/windowed judge or window alone/previous ambiguity)")
        print(f"{'cause':44s} {'n':>5s} {'>1ms':>5s} {'median':>7s} {'p95':>7s} {'max':>7s}")
        for cause, v in sorted(by.items(), key=lambda kv: -int((np.asarray(kv[1]) > 1).sum())):
            t = np.asarray(v)
            print(f"{cause:44s} {len(t):5d} {int((t > 1.0).sum()):5d} {np.median(t):7.3f} "
                  f"{np.percentile(t, 95):7.3f} {t.max():7.3f}")


if __name__ == "__main__":
    if sys.path and Path(sys.path[0]).resolve() == HERE:
        sys.path.pop(0)  # this folder's estimator.py (a benchmark) would shadow the package
    sys.exit(main())
