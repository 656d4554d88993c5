"""What a call costs with no judgement at all, against issue 24's and issue 20's targets.

    python -m benchmarks.floor                       # against /work/wt-base (5723ec5)
    python -m benchmarks.floor --base TREE --n 30 --tracks 4 --steps 100

The question it answers: how much of a call is the search itself, and how much is left for
the judgement (ambiguity analysis, fit test, rival watch) that makes the answers the same as
the reference's, inside a 2x target? On benchmarks.speed's mix (every link of lwr7, panda,
planar4, clean and 20 dB, default options, the arm moving; the same seeds, so the same
pushes and tracks), for this tree, in one process:

- estimate(): the full call, and its minimal pipeline: the measurement (kinematics, Gram),
  the profile on the global grid, its minima polished (``search.profile_search``) and the
  result object (``Judge.make`` without an ambiguity), no analysis, no fit test;
- update(): on the plain window steps (a local answer after an unambiguous one: the most
  common step), the full call and the minimal step: the measurement, the window's profile
  and parabola (``search.local_search``), the result object; and the measurement alone;
- the cone model (lwr7, panda): the full estimate(), and its first stage alone: the
  measurement, the cone's table and the least-squares bound at its 16 angles on its grid
  (no surface search, no refinement, no polish, no judgement).

The baseline tree's full estimate() and update() run in a benchmarks.speed worker (its own
subprocess, that tree's estimator), interleaved job by job with this tree's, so the 2x
targets (the baseline's median / 2) come from the same run. Each minimal pipeline runs on its
own RobotModel, so its kinematics are computed for the new q as the full call's are.
Thread CPU time; prints medians and p95 [ms]; asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks import speed

CONE_ROBOTS = ("lwr7", "panda")


def _cpu(fn):
    c0 = time.thread_time()
    out = fn()
    return time.thread_time() - c0, out


class Floor:
    """This tree's full calls and minimal pipelines on the speed mix."""

    def __init__(self, n: int, tracks: int, steps: int, seed: int):
        from app.robots import ROBOTS as PATHS
        from estimator import RobotModel

        mix = speed._mix()
        self.mix, self.steps = mix, steps
        self.robots, self.work = {}, {}
        for name in speed.ROBOTS:
            # Three models: the full call's, the minimal pipeline's, the measurement's alone.
            self.robots[name] = [RobotModel.from_mjcf(PATHS[name]) for _ in range(3)]
            twin = RobotModel.from_mjcf(PATHS[name])
            contacts = mix.make_contacts(name, n, seed)
            for snr in speed.NOISES:
                rng = np.random.default_rng(seed + 1)
                pushes = [mix.noisy(tau, rng, snr) if snr else (tau, 0.0)
                          for _, tau, _ in contacts]
                self.work[name, snr] = (contacts, pushes,
                                        speed._tracks(mix, twin, contacts[:tracks], snr, rng,
                                                      steps))
        self.res: dict[str, list[float]] = {}

    def add(self, key: str, dt: float) -> None:
        self.res.setdefault(key, []).append(1e3 * dt)

    def estimate(self, name: str, snr, i: int) -> None:
        from estimator import ContactEstimator, search

        contacts, pushes, _ = self.work[name, snr]
        tau_in, sigma = pushes[i]
        q = np.array(contacts[i][0], dtype=float)
        ests = [ContactEstimator(r, noise_std=sigma) for r in self.robots[name][:2]]
        for e in ests:
            e.estimate(*contacts[i - 1][:2])  # warm on another q, as benchmarks.speed
        self.add("estimate full", _cpu(lambda: ests[0].estimate(q, tau_in))[0])
        judge, grid = ests[1].judge, ests[1].tracker.grid

        def minimal():
            meas = judge.measured(q.copy(), np.asarray(tau_in, dtype=float))
            best, _, _, evals = search.profile_search(judge.robot, meas, grid, judge.n_polish)
            return judge.make(meas, best, "profile", evals, 0.0).force

        self.add("estimate minimal", _cpu(minimal)[0])
        if name in CONE_ROBOTS:
            self._cone(name, q, tau_in, sigma, contacts[i - 1][:2])

    def _cone(self, name, q, tau_in, sigma, warm) -> None:
        from estimator import ContactEstimator, cone

        ests = [ContactEstimator(r, noise_std=sigma, force_model="cone")
                for r in self.robots[name][:2]]
        for e in ests:
            e.estimate(*warm)
        self.add("cone estimate full", _cpu(lambda: ests[0].estimate(q, tau_in))[0])
        judge = ests[1].judge
        grid = judge.cone_grid

        def stage_one():
            meas = judge.measured(q.copy(), np.asarray(tau_in, dtype=float))
            cm = cone.cone_measure(judge.robot, meas.state, meas.tau_ext)
            V = cone._t_table(cm, grid.segment, grid.t) @ cone._PHI_BASIS
            return cone._solve(V, judge.friction, cm.scale, cap=-np.inf)[0]

        self.add("cone stage one", _cpu(stage_one)[0])

    def update(self, name: str, snr, j: int) -> None:
        from estimator import ContactEstimator, search

        sigma, track = self.work[name, snr][2][j]
        full, mini, alone = (ContactEstimator(r, noise_std=sigma) for r in self.robots[name])
        prev = None
        for q, tau in track:
            dt, now = _cpu(lambda q=q, tau=tau: full.update(q, tau))
            self.add("update full (all steps)", dt)
            plain = (prev is not None and now is not None and not prev.ambiguous
                     and full.tracker.last_event == "local")
            if plain:
                self.add("update full (plain window steps)", dt)
                self.add("update minimal (plain window steps)",
                         _cpu(lambda q=q, tau=tau, p=prev: _window_step(mini, search, q, tau,
                                                                        p))[0])
                self.add("measurement alone (plain window steps)",
                         _cpu(lambda q=q, tau=tau: alone.judge.measured(
                             np.array(q, dtype=float), np.asarray(tau, dtype=float)))[0])
            prev = now


def _window_step(est, search, q, tau, prev):
    """The plain window step without its judgement: measurement, window, result."""
    judge, robot = est.judge, est.judge.robot
    meas = judge.measured(np.array(q, dtype=float), np.asarray(tau, dtype=float))
    lo, hi = min(prev.s, prev.interval[0]), max(prev.s, prev.interval[1])
    point, _, evals, _ = search.local_search(
        robot, meas, est.tracker.grid, 0.5 * (lo + hi),
        est.options.local_window + (hi - lo) * robot.total_length)
    return judge.make(meas, point, "local", evals, 0.0).force


def _row(label: str, t, target: float | None = None) -> str:
    t = np.asarray(t)
    head = f"{label:42s} {len(t):6d} {np.median(t):8.3f} {np.percentile(t, 95):8.3f}"
    if target is None:
        return head
    return head + f"   {np.median(t) / target:5.2f} of the target"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", type=Path, default=Path("/work/wt-base"),
                    help="the baseline tree of the 2x targets (default: 5723ec5's)")
    ap.add_argument("--n", type=int, default=30, help="estimate() pushes per robot and noise")
    ap.add_argument("--tracks", type=int, default=4, help="update() tracks per robot and noise")
    ap.add_argument("--steps", type=int, default=100, help="steps per update() track")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.causes = False
    base = speed.Tree(args.base.resolve(), args)
    floor = Floor(args.n, args.tracks, args.steps, args.seed)
    base.ready()
    jobs = [("estimate", name, snr, i) for name in speed.ROBOTS for snr in speed.NOISES
            for i in range(1, args.n)]
    jobs += [("update", name, snr, j) for name in speed.ROBOTS for snr in speed.NOISES
             for j in range(args.tracks)]
    t0 = time.perf_counter()
    base_ms: dict[str, list[float]] = {"estimate": [], "update": []}
    for j, job in enumerate(jobs):
        runs = [lambda job=job: base_ms[job[0]].extend(1e3 * c for _, c in base.run(list(job))),
                lambda job=job: getattr(floor, job[0])(*job[1:])]
        for run in runs if j % 2 == 0 else runs[::-1]:
            run()
    base.close()
    r = floor.res
    est_target, upd_target = np.median(base_ms["estimate"]) / 2, np.median(base_ms["update"]) / 2
    print(f"benchmarks.floor: this tree against {args.base} (targets: its median / 2), the mix "
          f"of benchmarks.speed ({args.n - 1} pushes, {args.tracks} x {args.steps} steps per "
          f"robot and noise), {time.perf_counter() - t0:.0f} s; thread CPU [ms]")
    print(f"{'':42s} {'n':>6s} {'median':>8s} {'p95':>8s}")
    print(_row("estimate() baseline", base_ms["estimate"]))
    print(f"{'estimate() 2x target':42s} {'':6s} {est_target:8.3f}")
    print(_row("estimate() full", r["estimate full"], est_target))
    print(_row("estimate() minimal: no judgement", r["estimate minimal"], est_target))
    print(_row("update() baseline (all steps)", base_ms["update"]))
    print(f"{'update() 2x target':42s} {'':6s} {upd_target:8.3f}")
    for key in ("update full (all steps)", "update full (plain window steps)",
                "update minimal (plain window steps)", "measurement alone (plain window steps)"):
        print(_row(key, r[key], upd_target))
    print(f"{'cone estimate() target (issue 20)':42s} {'':6s} {1.5:8.3f}")
    print(_row("cone estimate() full (lwr7, panda)", r["cone estimate full"], 1.5))
    print(_row("cone stage one: measure + LS bound", r["cone stage one"], 1.5))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
