"""The per-call kinematics and measurement of two trees side by side (issue 24).

    python -m benchmarks.kinematics [--base /work/wt-base] [--n 2000] [--rounds 3]

What every estimate() and update() call does first, in a tight loop on a new configuration
each call (seeded, the same in both trees): ``RobotModel._backbone`` (Pinocchio's
computeJointJacobians and the numpy around it), ``objective.measure`` of a fresh state (the
backbone included, as ``Judge.measured`` runs it), the cone model's ``cone.cone_measure`` on
top of that, and ``BackboneState.J_lin`` (the cone's, per state). Each tree runs in its own
subprocess (its root the working directory and first on the path), the two alternating
``--rounds`` times; prints each figure's median over the calls [us of thread CPU], the
median of the rounds, and base / this tree. The machine may be shared: compare the ratios of
one run; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROBOTS = ("lwr7", "panda", "planar4")
FIGURES = ("backbone", "measure", "cone_measure", "J_lin")


def worker(n: int) -> None:
    """Print {robot: {figure: median [us]}} of the tree on the path as one JSON line."""
    import numpy as np

    from app.robots import ROBOTS as PATHS
    from estimator import RobotModel, cone
    from estimator.objective import measure

    out = {}
    for name in ROBOTS:
        robot = RobotModel.from_mjcf(PATHS[name])
        rng = np.random.default_rng(0)
        qs = [rng.uniform(-1.0, 1.0, robot.nq) for _ in range(n)]
        tau = rng.normal(size=robot.nv)
        calls = {
            "backbone": lambda q, r=robot: r._backbone(q.copy()),
            "measure": lambda q, r=robot, tau=tau: measure(r.backbone_checked(q.copy()), tau,
                                                           r.lengths),
            "cone_measure": lambda q, r=robot, tau=tau: cone.cone_measure(
                r, r.backbone_checked(q.copy()), tau),
            "J_lin": lambda state: state.J_lin,  # of a state made before the timer
        }
        out[name] = {}
        for figure, call in calls.items():
            times = []
            for q in qs if figure in ("backbone", "measure") else qs[: n // 4]:
                arg = robot._backbone(q.copy()) if figure == "J_lin" else q
                c0 = time.thread_time_ns()
                call(arg)
                times.append(time.thread_time_ns() - c0)
            out[name][figure] = float(np.median(times)) / 1e3
    print(json.dumps(out), flush=True)


def _run(root: Path, n: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--n", str(n)]
    done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f"kinematics: the worker of {root} failed: {done.stderr.strip()[-400:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", type=Path, default=Path("/work/wt-base"),
                    help="the tree to compare against (default /work/wt-base, main at 5723ec5)")
    ap.add_argument("--new", type=Path, default=HERE.parent, help="the tree to compare")
    ap.add_argument("--n", type=int, default=2000, help="configurations per figure")
    ap.add_argument("--rounds", type=int, default=3, help="alternating runs of each tree")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        if sys.path and Path(sys.path[0]).resolve() == HERE:
            sys.path.pop(0)  # this folder's estimator.py (a benchmark) would shadow the package
        worker(args.n)
        return 0
    import numpy as np

    runs = {"base": [], "new": []}
    for i in range(args.rounds):
        order = (("base", args.base), ("new", args.new))
        for key, root in order if i % 2 == 0 else order[::-1]:
            runs[key].append(_run(root.resolve(), args.n))
    print(f"base {args.base}  vs  new {args.new}: {args.n} configurations per figure "
          f"(cone_measure, J_lin: a quarter), {args.rounds} alternating rounds; "
          "median of the rounds' medians [us of thread CPU]")
    print(f"{'robot':8} {'figure':13} {'base':>8} {'new':>8} {'base/new':>9}")
    for name in ROBOTS:
        for figure in FIGURES:
            b = float(np.median([r[name][figure] for r in runs["base"]]))
            a = float(np.median([r[name][figure] for r in runs["new"]]))
            print(f"{name:8} {figure:13} {b:8.1f} {a:8.1f} {b / a:8.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
