"""Generated inputs into every public entry point of the estimator; counts what came back.

    python -m benchmarks.fuzz --examples 10000                 # every entry point, every robot
    python -m benchmarks.fuzz --examples 300 --robots lwr7 --entries estimate observer

The examples, their checks and the outcome classes are testsupport.fuzz's (tests/
test_hardening.py runs the same, fewer of them): valid, EstimatorError, other exception,
invalid result, warned; the last three must be zero.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from testsupport.fuzz import ENTRY_POINTS, OUTCOMES, ROBOTS, make_context, run


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", type=int, default=1000,
                   help="generated examples per entry point and robot (default 1000)")
    p.add_argument("--robots", nargs="+", choices=ROBOTS, default=ROBOTS)
    p.add_argument("--entries", nargs="+", choices=ENTRY_POINTS, default=ENTRY_POINTS)
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    args = p.parse_args()
    print(f"{'robot':8s} {'entry point':12s} {'examples':>8s} {'calls':>7s} "
          + " ".join(f"{o:>15s}" for o in OUTCOMES) + f" {'wall s':>7s}")
    total: Counter = Counter()
    t_all = time.perf_counter()
    for name in args.robots:
        ctx = make_context(name)
        for entry in args.entries:
            t0 = time.perf_counter()
            n, counts, findings = run(entry, ctx, args.examples, args.seed)
            total.update(counts)
            print(f"{name:8s} {entry:12s} {n:8d} {sum(counts.values()):7d} "
                  + " ".join(f"{counts[o]:15d}" for o in OUTCOMES)
                  + f" {time.perf_counter() - t0:7.1f}", flush=True)
            for outcome, detail in findings:
                print(f"    {outcome}: {detail}")
    bad = sum(total[o] for o in OUTCOMES[2:])
    print(f"total calls {sum(total.values())}: " + ", ".join(f"{o} {total[o]}" for o in OUTCOMES)
          + f"; wall {time.perf_counter() - t_all:.0f} s; "
          + ("no foreign exception, invalid result or warning" if bad == 0 else f"{bad} FINDINGS"))


if __name__ == "__main__":
    main()
