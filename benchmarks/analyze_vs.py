"""``python -m benchmarks.analyze --vs BASE [TREE ...]``: this tree's ``analyze`` against other
checkouts' on a contact-free and an in-contact log (see :mod:`benchmarks.analyze`); and
``--same TREE``: whether this tree's analyzer writes the same tables and contacts as another
checkout's (:func:`same_outputs`)."""

from __future__ import annotations

import json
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
from app.analyze import AnalysisOptions, analyze_log, log_source, pipeline
from estimator import ContactEstimator
src, out = log_source(Path(sys.argv[1])), Path(sys.argv[2])
spent = {"update": 0.0, "outputs": 0.0}
def timed(f, key):
    def g(*a, **k):
        c = time.thread_time()
        try:
            return f(*a, **k)
        finally:
            spent[key] += time.thread_time() - c
    return g
ContactEstimator.update = timed(ContactEstimator.update, "update")
for name in ("__enter__", "write", "__exit__"):
    setattr(pipeline._Outputs, name, timed(getattr(pipeline._Outputs, name), "outputs"))
def run(outputs):
    kw = dict(table=out / "t.csv", recording=out / "r.rrd") if outputs else {}
    for name in ("t.csv", "r.rrd"):
        (out / name).unlink(missing_ok=True)
    spent.update(update=0.0, outputs=0.0)
    c, main = time.process_time(), time.thread_time()
    analyze_log(src, AnalysisOptions(robot="lwr7", noise_std=0.02, **kw))
    cpu, main = time.process_time() - c, time.thread_time() - main
    return cpu, spent["update"], spent["outputs"] + (cpu - main)
run(False)  # warm: robot, imports (and the recorder's, below)
run(True)
for _ in range(int(sys.argv[3])):
    print(*run(False), *run(True))
"""
"""Times analyze_log in one warm process (rerun imported, robot loaded), without outputs and
with table and recording, interleaved, ``argv[3]`` rounds; prints a line per round: CPU time,
update() thread time and the outputs' CPU time of each run (the outputs': thread time in the
_Outputs calls, lazy fields they read included, plus the other threads' CPU: Rerun's)."""

RERUN_IMPORT = """
import resource
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
import app.analyze.cli
c = cpu()
import rerun
print(cpu() - c)
"""
"""Run in a tree's root: prints the CPU time [s] of ``import rerun`` after the analyzer's own
imports (numpy, Pinocchio, the estimator loaded), in a fresh process."""


def rerun_import_cpu(root: Path, repeat: int) -> float:
    """Median over ``repeat`` fresh processes of :data:`RERUN_IMPORT`'s time [s CPU]."""
    return median(float(subprocess.run([sys.executable, "-c", RERUN_IMPORT], cwd=root,
                                       check=True, capture_output=True, text=True).stdout)
                  for _ in range(repeat))


def floors(logs, runs: dict, repeat: int) -> None:
    """Print, per log, this tree's least CPU time with the default outputs while they
    import Rerun: its run without outputs plus ``import rerun``, as if the table and the
    recording cost nothing else; and the speed-up over base that bounds."""
    rr = rerun_import_cpu(REPO, repeat)
    for log_name in logs:
        bare, base = (median(x[2] for x in runs[(log_name, tree, out)]) for tree, out in
                      (("this", "no outputs"), ("base", "table + recording")))
        print(f"{log_name:13} CPU : this tree with free outputs but Rerun imported: no outputs"
              f" {bare:.2f} + import rerun {rr:.2f} = {bare + rr:.2f} s: at most "
              f"{base / (bare + rr):.2f}x faster than base")


def warm_share(logs: dict, trees: dict, repeat: int, rounds: int, tmp: Path) -> None:
    """Print per log and tree the warm figures of :data:`IN_PROCESS` (one process per tree and
    round, trees interleaved, ``rounds`` pairs of runs in each): medians of the analysis, its
    update() calls, the run with outputs and the outputs' own CPU time; their share of the
    analysis measured within each run (outputs / (run - outputs): the load slows both
    alike) and, for comparison, by difference ((with - without) / without, pairs of runs)."""
    print(f"\nin one warm process (imports and robot loaded first; CPU [s], medians over {repeat} "
          f"processes per tree x {rounds} rounds, trees interleaved):")
    for log_name, log in logs.items():
        warm: dict[str, list] = {}
        for r in range(repeat):  # one warm process per tree and round, order alternating
            order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
            for tree, root in order:
                out = tmp / f"warm-{tree}"
                out.mkdir(exist_ok=True)
                p = subprocess.run([sys.executable, "-c", IN_PROCESS, str(log), str(out),
                                    str(rounds)], cwd=root, capture_output=True, text=True,
                                   check=True)
                warm.setdefault(tree, []).extend(
                    tuple(map(float, line.split())) for line in p.stdout.splitlines()[-rounds:])
        for tree in trees:
            xs = warm[tree]
            none, upd = median(x[0] for x in xs), median(x[1] for x in xs)
            full, outs = median(x[3] for x in xs), median(x[5] for x in xs)
            within = sorted(x[5] / (x[3] - x[5]) for x in xs)
            diff = median((x[3] - x[0]) / x[0] for x in xs)
            print(f"  {log_name:13} {tree:5}: analysis {none:6.3f} (update() {upd:5.3f}, the "
                  f"rest {none - upd:5.3f}), with outputs {full:6.3f}, the outputs {outs:5.3f}: "
                  f"{100 * median(within):4.1f} % of the analysis (runs {100 * within[0]:.0f}"
                  f"-{100 * within[-1]:.0f} %; by difference {100 * diff:3.0f} %)")


def compare(base: Path, seconds: float, repeat: int, robot: RobotModel,
            others: tuple[Path, ...] = (), rounds: int = 2, warm_only: bool = False) -> None:
    """Print wall and CPU medians per (log, tree, outputs), the speed-up of this tree (and
    of each of ``others``, named tree1, tree2, ...) against ``base`` and the outputs' share
    of the analysis time."""
    trees = {"base": base, **{f"tree{i + 1}": t for i, t in enumerate(others)}, "this": REPO}
    print(", ".join(f"{k} = {v}" for k, v in trees.items()) + f"; {seconds:g} s logs at 1 kHz, "
          f"lwr7, --noise-std 0.02, default options; {repeat} runs each, trees interleaved "
          "(order alternating)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        logs = {name: write_csv(tmp / f"{name}.csv", robot.joint_names,
                                contact_chunks(seconds, robot, push=push))
                for name, push in (("contact-free", False), ("in-contact", True))}
        if warm_only:
            warm_share(logs, trees, repeat, rounds, tmp)
            return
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
        warm_share(logs, trees, repeat, rounds, tmp)
        print()
        for log_name in logs:
            def med(tree, out, i, log_name=log_name):
                return median(x[i] for x in runs[(log_name, tree, out)])
            for i, what in ((0, "wall"), (2, "CPU")):
                share = {tree: (med(tree, "table + recording", i) - med(tree, "no outputs", i))
                         / med(tree, "no outputs", i) for tree in trees}
                for tree in list(trees)[1:]:
                    full_b, full_t = (med(x, "table + recording", i) for x in ("base", tree))
                    print(f"{log_name:13} {what:4}: with outputs {tree} is {full_b / full_t:.2f}x"
                          f" faster than base; the outputs' share in a fresh process (import "
                          f"rerun and the recorder's start included): base "
                          f"{100 * share['base']:.0f} %, {tree} {100 * share[tree]:.0f} %")
        floors(logs, runs, repeat)


SAME = """
import dataclasses, json, sys
from pathlib import Path
from app.analyze import AnalysisOptions, LogError, analyze_log, log_source
out, jobs = Path(sys.argv[1]), []
try:
    from app.analyze.franka import franka_logs
    jobs += [(lg.source.name, lg.source, lg.options(noise_std=0.05)) for lg in franka_logs()]
except LogError as exc:
    print(json.dumps(["no franka data", str(exc)]))
for p in sys.argv[2:]:
    jobs.append((Path(p).stem, log_source(Path(p)), AnalysisOptions(robot="lwr7", noise_std=0.02)))
for name, src, opts in jobs:
    r = analyze_log(src, dataclasses.replace(opts, table=out / (name + ".csv")))
    print(json.dumps([name, r.samples, r.estimated, r.effort, [str(w) for w in r.tare],
                      [c.line() for c in r.contacts], r.tare_note]))
"""
"""Run in a tree's root: analyzes the 21 Franka touches (panda, tared from their rest rows,
noise 0.05 N m, as benchmarks.analyze_franka) and the generated logs given (lwr7, noise
0.02 N m, automatic tare), a table each; prints one JSON line per log: its summary."""


def same_outputs(other: Path, seconds: float, robot: RobotModel) -> int:
    """Analyze the Franka touches and three generated lwr7 logs (contact-free, in contact,
    a push every 10 s over ``max(seconds, 20)`` s) in this tree and in ``other``; print per
    log the table rows, the rows whose bytes differ, and whether the summary (samples,
    effort, tare windows, each contact's line) is equal. Returns the differing rows plus
    the differing summaries (0: the same outputs)."""
    from .analyze import chunks

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        logs = [write_csv(tmp / f"{name}.csv", robot.joint_names, gen) for name, gen in (
            ("contact-free", contact_chunks(seconds, robot, push=False)),
            ("in-contact", contact_chunks(seconds, robot)),
            ("pushes", chunks(max(seconds, 20.0), robot)))]
        res = {}
        for tree, root in (("other", other), ("this", REPO)):
            out = tmp / tree
            out.mkdir()
            r = subprocess.run([sys.executable, "-c", SAME, str(out), *map(str, logs)],
                               cwd=root, capture_output=True, text=True)
            if r.returncode != 0:
                raise SystemExit(f"{root}: the analysis failed: {r.stderr.strip()[-2000:]}")
            res[tree] = [json.loads(line) for line in r.stdout.splitlines()]
        print(f"this = {REPO}, other = {other}: tables and summaries, log by log")
        print(f"{'log':14} {'rows':>6} {'differ':>6}  summary")
        bad = 0
        other_by_name = {a[0]: a for a in res["other"]}
        for b in res["this"]:
            a = other_by_name.get(b[0])
            if len(b) == 2:  # no Franka data here
                print(f"{b[0]}: {b[1]}")
                continue
            if a is None:
                print(f"{b[0]:14} only in this tree (the other found no such log)")
                bad += 1
                continue
            ta = (tmp / "other" / f"{a[0]}.csv").read_text().splitlines()
            tb = (tmp / "this" / f"{b[0]}.csv").read_text().splitlines()
            differ = sum(x != y for x, y in zip(ta, tb, strict=False)) + abs(len(ta) - len(tb))
            bad += differ + (a != b)
            print(f"{a[0]:14} {len(tb) - 1:6d} {differ:6d}  {'equal' if a == b else 'DIFFERS'}")
        print(f"differing rows and summaries in all: {bad}")
        return bad
