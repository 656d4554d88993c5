"""``python -m benchmarks.analyze --vs BASE``: this tree's ``analyze`` against another
checkout's on a contact-free and an in-contact log (see :mod:`benchmarks.analyze`)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path
from statistics import median

from app.analyze.write import write_csv
from estimator import RobotModel

from .analyze import REPO, contact_chunks, run_cli

OUTPUTS = {"table + recording": "all", "no outputs": "none"}
IN_PROCESS = """
import sys, time
from pathlib import Path
import rerun
from app.analyze import AnalysisOptions, analyze_log, log_source
src, out = log_source(Path(sys.argv[1])), Path(sys.argv[2])
def run(outputs):
    kw = dict(table=out / "t.csv", recording=out / "r.rrd") if outputs else {}
    for name in ("t.csv", "r.rrd"):
        (out / name).unlink(missing_ok=True)
    c = time.process_time()
    analyze_log(src, AnalysisOptions(robot="lwr7", noise_std=0.02, **kw))
    return time.process_time() - c
run(False)  # warm: robot, imports (and the recorder's, below)
run(True)
none, full = [], []
for _ in range(int(sys.argv[3])):
    none.append(run(False)); full.append(run(True))
print(min(none), min(full))
"""
"""Times analyze_log in one warm process (rerun imported, robot loaded): CPU of the analysis
without outputs and with table and recording, interleaved; prints the minima."""


def compare(base: Path, seconds: float, repeat: int, robot: RobotModel) -> None:
    """Print wall and CPU medians per (log, tree, outputs), the speed-up of this tree and
    the outputs' share of the analysis time."""
    trees = {"base": base, "this": REPO}
    print(f"base = {base}, this = {REPO}; {seconds:g} s logs at 1 kHz, lwr7, --noise-std "
          f"0.02, default options; {repeat} runs each, trees interleaved (order alternating)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        logs = {name: write_csv(tmp / f"{name}.csv", robot.joint_names,
                                contact_chunks(seconds, robot, push=push))
                for name, push in (("contact-free", False), ("in-contact", True))}
        runs: dict[tuple, list] = {}
        for log_name, log in logs.items():
            for r in range(repeat):
                order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
                for tree, root in order:
                    for out_name, outputs in OUTPUTS.items():
                        out = tmp / f"out-{tree}-{r}-{outputs}"  # a fresh folder each
                        runs.setdefault((log_name, tree, out_name), []).append(
                            run_cli(log, out, None, outputs=outputs, root=root))
        print(f"\n{'log':13} {'tree':5} {'outputs':18} {'wall med [s]':>12} {'max':>6} "
              f"{'CPU med [s]':>11} {'max':>6} {'peak RSS [MB]':>13}")
        for (log_name, tree, out_name), xs in runs.items():
            w, c = [x[0] for x in xs], [x[2] for x in xs]
            print(f"{log_name:13} {tree:5} {out_name:18} {median(w):12.2f} {max(w):6.2f} "
                  f"{median(c):11.2f} {max(c):6.2f} {max(x[1] for x in xs):13.0f}")
        print("\nin one warm process (imports and robot loaded first; CPU [s], best of "
              f"{repeat}, interleaved):")
        for log_name, log in logs.items():
            for tree, root in trees.items():
                out = tmp / f"warm-{tree}"
                out.mkdir(exist_ok=True)
                r = subprocess.run([sys.executable, "-c", IN_PROCESS, str(log), str(out),
                                    str(repeat)], cwd=root, capture_output=True, text=True,
                                   check=True)
                none, full = map(float, r.stdout.split()[-2:])
                print(f"  {log_name:13} {tree:5}: analysis {none:6.2f}, with outputs {full:6.2f}"
                      f": outputs {100 * (full - none) / none:4.0f} % of the analysis")
        print()
        for log_name in logs:
            def med(tree, out, i, log_name=log_name):
                return median(x[i] for x in runs[(log_name, tree, out)])
            for i, what in ((0, "wall"), (2, "CPU")):
                full_b, full_t = med("base", "table + recording", i), med("this",
                                                                           "table + recording", i)
                share = {tree: (med(tree, "table + recording", i) - med(tree, "no outputs", i))
                         / med(tree, "no outputs", i) for tree in trees}
                print(f"{log_name:13} {what:4}: with outputs this tree is "
                      f"{full_b / full_t:.2f}x faster than base; outputs' share of the "
                      f"analysis time: base {100 * share['base']:.0f} %, this "
                      f"{100 * share['this']:.0f} %")
