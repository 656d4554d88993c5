"""Where update()'s time goes: its pieces' self time on the speed mix and on an in-contact log.

    python -m benchmarks.update_share                      # 20 contacts, 3 x 100 steps
    python -m benchmarks.update_share --tracks 6 --steps 100

Two workloads: (1) benchmarks.speed's update() tracks (lwr7, panda, planar4, clean and 20 dB,
the contact sliding, the arm moving: every joint by up to 2e-4 rad a step, so q differs at
every step); (2) benchmarks.analyze's in-contact log (lwr7, 3 s at 1 kHz, 0.6 s still then
a 20 N push on link5 while the arm moves), tared by its first 0.5 s' mean and run with the
analyzer's options (``for_real_torques("normal", noise_std=0.02)``), and again with the
estimator's default options (its answers there unambiguous). Each piece below is
wrapped with a timer (thread CPU time) that counts its own time, less the wrapped pieces it
calls; printed per workload: update() in all, each piece's share and calls, and, for the
whole-profile look (Tracker._unseen_rival), how many segments it sampled. The timers cost
a little: read the shares, not the totals. Asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from app.robots import ROBOTS as PATHS
from estimator import ContactEstimator, EstimatorOptions, RobotModel, judge, search
from estimator import tracker as tracker_mod
from testsupport.logs import contact_chunks

from . import speed

# (owner, attribute, label): the pieces timed (the tracker calls them through these names).
PIECES = (
    (judge.Judge, "measured", "kinematics + measure"),
    (search, "local_search", "local_search"),
    (tracker_mod, "window_basin", "window_basin"),
    (tracker_mod.Tracker, "_watched_rival", "watched minima"),
    (tracker_mod.Tracker, "_unseen_rival", "whole-profile look"),
    (tracker_mod.Tracker, "_local_judged", "windowed judged step"),
    (judge.Judge, "global_search", "global search"),
    (judge.Judge, "make", "results (Judge.make)"),
)


class Timers:
    """Self time [s] and calls per label of the wrapped pieces (a stack of open pieces)."""

    def __init__(self):
        self.self_s, self.calls, self.stack = Counter(), Counter(), []
        self.look_segments = Counter()

    def wrap(self, fn, label):
        def timed(*args, **kwargs):
            t0 = time.thread_time()
            self.stack.append(0.0)  # the time of the wrapped pieces it calls
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.thread_time() - t0
                inner = self.stack.pop()
                self.self_s[label] += dt - inner
                self.calls[label] += 1
                if self.stack:
                    self.stack[-1] += dt
        return timed

    def install(self, mp):
        for owner, name, label in PIECES:
            mp.append((owner, name, getattr(owner, name)))
            setattr(owner, name, self.wrap(getattr(owner, name), label))
        look = tracker_mod.Tracker._look_profile

        def counted(tracker, meas, limit):
            prof = look(tracker, meas, limit)
            n = 0 if prof is None else len(np.unique(prof.segment[prof.valid]))
            self.look_segments[n] += 1
            return prof
        mp.append((tracker_mod.Tracker, "_look_profile", look))
        tracker_mod.Tracker._look_profile = counted


def run(jobs, title: str) -> None:
    """Time update() over ``jobs`` [(robot, options, [(q, tau), ...])] and print the shares."""
    timers, saved = Timers(), []
    timers.install(saved)
    total = 0.0
    try:
        for robot, opts, track in jobs:
            est = ContactEstimator(robot, opts)
            for q, tau in track:
                t0 = time.thread_time()
                est.update(q, tau)
                total += time.thread_time() - t0
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)
    n = sum(len(track) for _, _, track in jobs)
    print(f"{title}: {n} update() calls, {1e6 * total / n:.0f} us a call (timers on)")
    for label, s in timers.self_s.most_common():
        print(f"  {label:24s} {100 * s / total:5.1f} %  {timers.calls[label]:6d} calls")
    rest = total - sum(timers.self_s.values())
    print(f"  {'the rest':24s} {100 * rest / total:5.1f} %")
    segs = ", ".join(f"{k}: {v}" for k, v in sorted(timers.look_segments.items()))
    print(f"  the look's sampled segments (segments: looks): {segs or 'no look'}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=20, help="contacts made per robot (speed's mix)")
    ap.add_argument("--tracks", type=int, default=3, help="tracks per robot and noise")
    ap.add_argument("--steps", type=int, default=100, help="steps per track")
    ap.add_argument("--seconds", type=float, default=3.0, help="the in-contact log's length")
    args = ap.parse_args(argv)
    mix = speed._mix()
    jobs = []
    for name in speed.ROBOTS:
        robot, twin = RobotModel.from_mjcf(PATHS[name]), RobotModel.from_mjcf(PATHS[name])
        contacts = mix.make_contacts(name, args.n, 0)
        for snr in speed.NOISES:
            rng = np.random.default_rng(1)
            for sigma, track in speed._tracks(mix, twin, contacts[:args.tracks], snr, rng,
                                              args.steps):
                jobs.append((robot, EstimatorOptions(noise_std=sigma), track))
    run(jobs, "speed mix (benchmarks.speed's update() tracks)")
    lwr7 = RobotModel.from_mjcf(PATHS["lwr7"])
    _, q, _, tau = next(contact_chunks(args.seconds, lwr7))
    tau = tau - tau[:500].mean(axis=0)  # the analyzer's tare on the still start
    opts = EstimatorOptions.for_real_torques("normal", noise_std=0.02)
    log = list(zip(q, tau, strict=True))
    run([(lwr7, opts, log)], "in-contact log (benchmarks.analyze's, the analyzer's options)")
    run([(lwr7, EstimatorOptions(noise_std=0.02), log)],
        "in-contact log, the estimator's default options (noise_std 0.02)")


if __name__ == "__main__":
    main()
