"""Throughput and memory of ``torque-contact analyze`` on long generated 1 kHz logs.

Generates an lwr7 log (every 10 s: a 2 s move, a rest, a 20 N push on link5 for 2 s, a
rest; a constant bias and 0.02 N m noise on tau_ext) in each format, then runs the command
line on it in a fresh process, at the full 1 kHz and at ``--rate 100``, with the table of
estimates and without the recording, and prints for each run: samples per second of wall
time (and the real-time factor) and the process' peak resident memory. Two log lengths
show whether memory grows with the log; the 1 h figure is extrapolated from them.

    python -m benchmarks.analyze                  # 10 s and 40 s logs, csv / sqlite3 / mcap
    python -m benchmarks.analyze --seconds 20 120 --formats csv

With ``--vs BASE`` (another checkout of the project, e.g. the tree before a change) it
compares instead, on two 1 kHz CSV logs of ``--seconds`` (default 3 s): a contact-free one
(the moving arm, no push) and an in-contact one (0.6 s still, then a 20 N push on link5
while the arm moves); each tree runs ``analyze`` in a fresh process from its own root with
the default outputs (table and recording) and with none (``--no-table --no-recording``),
the trees interleaved, ``--repeat`` times; printed: median and max wall time and CPU time
(user + system: less sensitive to a shared machine), peak RSS, the speed-up, and the
outputs' share in a fresh process: (time with outputs - time without) / time without
(``import rerun`` and the recorder's start included: ~0.5 s, a fixed cost per process); and
in one warm process per tree and round (imports and robot loaded first), ``--rounds`` pairs of
runs (without outputs, with) in each, medians over all: the analysis, its
``ContactEstimator.update`` calls (the estimator's share; the rest is the analyzer's, the
verdicts and the estimates' fields read on demand included), the run with outputs and the
outputs' own CPU time (thread time in their calls, the lazy fields they read included, plus
Rerun's threads), and their share of the analysis measured within each run (outputs / (run -
outputs): a loaded machine slows both parts of one run alike, where a difference of two runs
reads the load as the outputs'); then, per log, this tree's floor with the default outputs:
its CPU time without outputs plus ``import rerun``'s (measured in ``--repeat`` fresh
processes), and the speed-up over BASE that bounds while the recording imports Rerun;
``--warm-only`` prints the warm figures alone.

    python -m benchmarks.analyze --vs ../base --seconds 3 --repeat 3
    python -m benchmarks.analyze --vs ../base ../main --seconds 3   # three trees
    python -m benchmarks.analyze --vs ../base --warm-only --repeat 3 --rounds 3

With ``--same TREE`` it checks instead that this tree writes the same outputs as the checkout
TREE: the tables (byte for byte, row by row) and summaries of the 21 Franka touches (where
the data is found) and of three generated logs (contact-free, in contact, pushes); it prints
the differing rows per log and exits 1 if any.

    python -m benchmarks.analyze --same ../main
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from app.analyze.write import write_bag, write_csv
from estimator import RobotModel
from testsupport.logs import RATE, chunks, contact_chunks  # noqa: F401 (re-exported)

REPO = Path(__file__).resolve().parents[1]

OUTPUT_FLAGS = {"all": [], "table": ["--no-recording"], "none": ["--no-table", "--no-recording"]}


def run_cli(log: Path, out: Path, rate: float | None, outputs: str = "table",
            root: Path = REPO) -> tuple[float, float, float]:
    """(wall time [s], peak RSS [MB], CPU time [s]) of one `python -m app.analyze` process
    run from ``root`` (that tree's code), with ``outputs`` "all" (table and recording),
    "table" or "none"."""
    cmd = [sys.executable, "-m", "app.analyze", str(log), "--robot", "lwr7", "--noise-std",
           "0.02", "--no-progress", "--out", str(out)]
    cmd += OUTPUT_FLAGS[outputs]
    if rate:
        cmd += ["--rate", str(rate)]
    # Output to files, not pipes: a long log's summary would fill a pipe nobody reads yet.
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:
            err.seek(0)
            raise SystemExit(f"analyze failed on {log}: {err.read().decode()}")
    # ru_maxrss is in kB on Linux
    return wall, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime


def _rate(rate: float | None) -> str:
    return "1 kHz" if rate is None else f"{rate:g} Hz"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, nargs="+",
                   help="log lengths [s] at 1 kHz (default 10 40; with --vs: 3)")
    p.add_argument("--formats", default="csv,sqlite3,mcap")
    p.add_argument("--rates", default="full,100",
                   help="estimation rates: 'full' (every sample) and/or numbers [Hz]")
    p.add_argument("--vs", type=Path, nargs="+", metavar="BASE",
                   help="compare with the checkout BASE, and other checkouts given after it "
                   "(see the module docstring)")
    p.add_argument("--same", type=Path, metavar="TREE",
                   help="check that this tree writes the same tables and contacts as the "
                   "checkout TREE (Franka touches and generated logs)")
    p.add_argument("--repeat", type=int, default=3, help="runs per tree and log (--vs)")
    p.add_argument("--rounds", type=int, default=2,
                   help="pairs of warm runs in each warm process (--vs)")
    p.add_argument("--warm-only", action="store_true", help="--vs: the warm figures alone")
    args = p.parse_args(argv)
    robot = RobotModel.from_mjcf(REPO / "assets" / "lwr7" / "lwr7.xml")
    if args.same is not None:
        from benchmarks.analyze_vs import same_outputs

        raise SystemExit(1 if same_outputs(args.same.resolve(), (args.seconds or [3.0])[0],
                                           robot) else 0)
    if args.vs is not None:
        from benchmarks.analyze_vs import compare

        compare(args.vs[0].resolve(), (args.seconds or [3.0])[0], args.repeat, robot,
                tuple(v.resolve() for v in args.vs[1:]), args.rounds, args.warm_only)
        return
    args.seconds = args.seconds or [10.0, 40.0]
    rates = [None if r == "full" else float(r) for r in args.rates.split(",")]
    print(f"machine: {os.cpu_count()} CPUs; one process per run; each run once (shared "
          "machines vary: rerun for spread)")
    print(f"{'format':8} {'log [s]':>8} {'rate':>6} {'samples':>8} {'wall [s]':>9} "
          f"{'samples/s':>10} {'x real time':>11} {'peak RSS [MB]':>14}")
    rss: dict[tuple, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for fmt in args.formats.split(","):
            for seconds in args.seconds:
                gen = chunks(seconds, robot)
                log = (write_csv(tmp / f"log{seconds:g}.csv", robot.joint_names, gen)
                       if fmt == "csv" else
                       write_bag(tmp / f"log{seconds:g}-{fmt}", robot.joint_names, gen, fmt))
                n = int(seconds * RATE)
                for rate in rates:
                    # a folder per run: the outputs of one are not in the next one's way
                    wall, mb, _ = run_cli(log, tmp / f"out-{fmt}-{seconds:g}-{_rate(rate)}", rate)
                    rss.setdefault((fmt, rate), []).append((seconds, mb, wall))
                    print(f"{fmt:8} {seconds:8.0f} {_rate(rate):>6} "
                          f"{n:8d} {wall:9.1f} {n / wall:10.0f} {seconds / wall:11.2f} "
                          f"{mb:14.0f}", flush=True)
    print("\nbetween the shortest and the longest log (start-up and fixed costs cancel):")
    for (fmt, rate), pts in rss.items():
        (s0, m0, w0), (s1, m1, w1) = pts[0], pts[-1]
        if s1 <= s0:
            continue
        per_s = (w1 - w0) / (s1 - s0)  # [s of wall per s of log]
        slope = (m1 - m0) / (s1 - s0)  # [MB per s of log]
        print(f"  {fmt:8} {_rate(rate):>6}: "
              f"{RATE / per_s:6.0f} samples/s ({1 / per_s:.2f} x real time); 1 h of log: "
              f"{3600 * per_s / 60:.0f} min; peak RSS {m0:.0f} MB at {s0:.0f} s, {m1:.0f} MB at "
              f"{s1:.0f} s, extrapolated linearly to 1 h: {m1 + slope * (3600 - s1):.0f} MB")


if __name__ == "__main__":
    main()
