"""The analyzer's batched kinematics (``RobotModel.states_for``) against the robot's own one
configuration at a time (``RobotModel.backbone``), interleaved block by block on the same
seeded configurations: CPU time per configuration (median and p95 over the blocks) and the
states whose bits differ.

    python -m benchmarks.analyze_batch                 # lwr7, panda, planar4; 40 blocks of 128
    python -m benchmarks.analyze_batch --blocks 100 --block 64 --robots panda
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from app.analyze.robot import load_robot

FIELDS = ("q", "origin", "R_world_segment", "E", "V_world", "W_world")


def _differs(a, b) -> bool:
    """Whether two states of one q differ in any bit."""
    return any(getattr(a, f).tobytes() != getattr(b, f).tobytes() for f in FIELDS)


def compare(name: str, blocks: int, block: int, seed: int = 0) -> None:
    robot = load_robot(name).robot
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    batched, single, differ = [], [], 0
    for _ in range(blocks):
        qs = lo + rng.random((block, robot.nq)) * (hi - lo)
        c = time.process_time()
        got = robot.states_for(qs)
        batched.append((time.process_time() - c) / block)
        c = time.process_time()
        own = []
        for q in qs:
            own.append(robot.backbone(q))  # (each q another: the robot computes each)
        single.append((time.process_time() - c) / block)
        differ += sum(_differs(a, b) for a, b in zip(got, own, strict=True))
    b, s = np.array(batched) * 1e6, np.array(single) * 1e6
    print(f"{name:8} {len(robot.segments):4d} {blocks * block:7d} {np.median(s):9.1f} "
          f"{np.percentile(s, 95):7.1f} {np.median(b):9.1f} {np.percentile(b, 95):7.1f} "
          f"{np.median(s) / np.median(b):7.2f}x {differ:7d}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=["lwr7", "panda", "planar4"])
    p.add_argument("--blocks", type=int, default=40)
    p.add_argument("--block", type=int, default=128, help="configurations per batch")
    args = p.parse_args(argv)
    print("CPU time per configuration [us], median and p95 over the blocks, one at a time "
          "and batched interleaved block by block")
    print(f"{'robot':8} {'segs':>4} {'q':>7} {'one med':>9} {'p95':>7} {'batch med':>9} "
          f"{'p95':>7} {'speed-up':>8} {'differ':>7}")
    for name in args.robots:
        compare(name, args.blocks, args.block)


if __name__ == "__main__":
    main()
