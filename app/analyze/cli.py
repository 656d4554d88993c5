"""``torque-contact analyze LOG... --robot ROBOT`` (or ``python -m app.analyze``): where and
when a recorded arm was touched, and where the answer is ambiguous.

Outputs: ``<name>-estimates.<csv|parquet>`` and ``<name>.rrd`` per log in ``--out``, where
``<name>`` is the log's file name without its suffix; logs whose names would collide
(``run.csv``, ``run.mcap``, ``run/``) keep their suffix (``run_csv``, ``run_mcap``, ``run``),
and a leading dot is dropped (no hidden files). An output that exists already is an error
unless ``--force``. Each is written to a temporary file beside it and renamed into place
when its log is done; a log that fails, or a signal (SIGINT, SIGTERM: workers stopped, their
temporary files removed), leaves nothing of that log behind.

Exit codes (the same for ``torque-contact --log`` and ``python -m app.recording``): 0 done;
2 bad input (an argument, a log or the robot that cannot be read, an output in the way; each
named in one line; in a batch, the good logs are analyzed and reported and the bad ones are
named at the end); 128 + N stopped by signal N.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from app.recording.stop import SIGNALS, Stopped, StopRequest, install
from estimator import EstimatorError
from estimator.options import FORCE_MODELS, METHODS

from .cluster import ClusterError, map_on_cluster
from .csvlog import CONVENTIONS, layout_with
from .logs import LogError
from .pipeline import EFFORTS, AnalysisOptions, LogResult, analyze_log, cached_robot
from .robot import ERD_PREFIX, ERD_ROBOTS, MeshFit
from .source import LogSource, log_source

__all__ = [
    "add_estimation_arguments",
    "add_log_arguments",
    "analysis_options",
    "build_parser",
    "main",
    "output_stems",
    "run",
    "source_of",
    "summary",
]

BAD_INPUT = 2
"""Exit code of bad input: an argument, a log, the robot, an output in the way (argparse's
own code for a bad argument; ``torque-contact --log`` and ``python -m app.recording`` use it
too)."""
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


def _span(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a <= b):
        raise argparse.ArgumentTypeError(f"expected finite T0 <= T1, got {text!r}")
    return a, b


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="torque-contact analyze",
        description="Analyze recorded runs of a real or simulated arm: contacts found (start, "
        "end, link or candidate links, ambiguity, peak force), a table of estimates and a "
        "Rerun recording per log.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG",
                   help="CSV file, rosbag2 folder (sqlite3 or MCAP storage) or .mcap file")
    p.add_argument("--robot", required=True,
                   help="lwr7, planar4, panda, an MJCF .xml, a URDF .urdf, or "
                   f"{ERD_PREFIX}<{'|'.join(ERD_ROBOTS)}> (needs the example-robot-data package)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="folder that a URDF's package:// mesh URIs resolve against (repeatable)")
    add_log_arguments(p)
    add_estimation_arguments(p)
    g = p.add_argument_group("outputs")
    g.add_argument("--out", type=Path, default=Path("."),
                   help="folder for <log>-estimates.<csv|parquet> and <log>.rrd (created if "
                   "missing)")
    g.add_argument("--force", action="store_true",
                   help="overwrite outputs that exist already (default: refuse, name them)")
    g.add_argument("--table-format", choices=("csv", "parquet"), default="csv")
    g.add_argument("--no-table", action="store_true", help="write no table")
    g.add_argument("--no-recording", action="store_true", help="write no Rerun recording")
    g.add_argument("--record-rate", type=_positive, default=30.0,
                   help="[Hz] steps logged to the recording (onsets and releases always)")
    g.add_argument("--jobs", type=int, default=1, help="logs analyzed in parallel processes")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="analyze the logs on this Dask distributed cluster instead (logs and "
                   "--out on a file system its workers share; see app.analyze.cluster)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def add_log_arguments(p: argparse.ArgumentParser, when: str = "") -> None:
    """How to read a log and what its torques mean: CSV columns and units, bag topics, the
    effort and the tare (shared by ``torque-contact analyze`` and ``torque-contact --log``;
    ``when`` ends each group's title)."""
    g = p.add_argument_group("CSV columns and units" + when)
    g.add_argument("--convention", choices=sorted(CONVENTIONS), default="default",
                   help="column set: default = t, q_<joint>, qd_<joint> (optional), "
                   "tau_<joint>; kuka = t, A<k> [deg], ExtTorque_A<k>; franka-extract = time, "
                   "q<j>, tau_ext<j>")
    g.add_argument("--time-column", help="name of the time column")
    g.add_argument("--q-columns", help="position columns: a template with {name} (joint "
                   "name), {j} (index from 0) or {k} (from 1), e.g. 'pos_{name}'")
    g.add_argument("--qd-columns", help="velocity columns (template, as --q-columns)")
    g.add_argument("--effort-columns", help="torque columns (template, as --q-columns)")
    g.add_argument("--time-unit", choices=sorted(TIME_UNITS), help="unit of the time column")
    g.add_argument("--angle-unit", choices=sorted(ANGLE_UNITS),
                   help="unit of positions (and velocities, per second)")
    g.add_argument("--torque-scale", type=_positive, help="N m per unit of the torque columns")
    g = p.add_argument_group("ROS 2 bags and MCAP" + when)
    g.add_argument("--topic", help="JointState topic of positions (and efforts); default: "
                   "franka_ros2's external_joint_torques + measured_joint_states, else the "
                   "only JointState topic")
    g.add_argument("--effort-topic", help="separate JointState topic of the efforts")
    g = p.add_argument_group("what the torques mean, and the tare" + when)
    g.add_argument("--effort", choices=EFFORTS, default="auto",
                   help="external: the effort is tau_ext; measured: measured joint torque, "
                   "tau_ext by the momentum observer (velocities from the log or differentiated "
                   "positions); auto: the log's convention says, else external")
    g.add_argument("--observer-gain", type=_positive, default=50.0, help="observer gain [1/s]")
    g.add_argument("--tare", choices=("auto", "none"), default="auto",
                   help="auto: find rest windows (still, below the detection threshold) and "
                   "remove their bias; none: use the torques as they are")
    g.add_argument("--rest", type=_span, action="append", default=[], metavar="T0:T1",
                   help="a rest window [s] to tare from (repeatable; replaces --tare auto)")
    g.add_argument("--rest-window", type=_positive, default=0.5, help="[s] auto-tare window")


def add_estimation_arguments(p: argparse.ArgumentParser, rate: bool = True,
                             when: str = "") -> None:
    """The estimator's noise level, threshold, method and force model (and ``--rate``)."""
    g = p.add_argument_group("estimation" + when)
    if rate:
        g.add_argument("--rate", type=_positive, help="estimate at this rate [Hz] (default: "
                       "every sample)")
    g.add_argument("--noise-std", type=float, default=0.05, help="[N m] per-joint torque noise")
    g.add_argument("--min-torque", type=float, default=0.5,
                   help="[N m] |tau_ext| below this is no contact (with --onset auto and a "
                   "measured rest window: the measured onset, floored at min(this, 0.1))")
    g.add_argument("--onset", choices=("auto", "fixed"), default="auto",
                   help="auto: the onset measured from the tare's rest windows (5 x their "
                   "residual's RMS norm + its drift), when there are; fixed: always "
                   "max(--min-torque, 5 x --noise-std x sqrt(joints))")
    g.add_argument("--method", choices=METHODS, default="profile",
                   help="global search: profile (the force angle eliminated exactly) or direct "
                   "(DIRECT over (s, phi), the paper's)")
    g.add_argument("--force-model", choices=FORCE_MODELS, default="normal",
                   help="the real-torques set of that model (EstimatorOptions."
                   "for_real_torques): normal (the paper's normal force, model_error 2 deg; "
                   "the default: fast enough for long logs) or cone (a friction cone of 0.3, "
                   "the default of the Franka replay and report: a truer set, ~10x slower)")


def source_of(path: Path, args) -> LogSource:
    """The LogSource of ``path`` with the CSV options of ``args`` (LogError: a bad path)."""
    src = log_source(path, args.convention, topic=args.topic, effort_topic=args.effort_topic)
    if src.kind == "csv":
        layout = layout_with(
            src.layout, time=args.time_column, q=args.q_columns, qd=args.qd_columns,
            effort=args.effort_columns, time_scale=TIME_UNITS.get(args.time_unit),
            angle_scale=ANGLE_UNITS.get(args.angle_unit), torque_scale=args.torque_scale,
        )
        src = LogSource(path=src.path, kind="csv", layout=layout)
    return src


def analysis_options(args, **outputs) -> AnalysisOptions:
    """The AnalysisOptions of the arguments :func:`add_log_arguments` and
    :func:`add_estimation_arguments` define; ``outputs``: the other fields (table, ...)."""
    return AnalysisOptions(
        robot=str(args.robot), package_dirs=tuple(getattr(args, "package_dir", ())),
        effort=args.effort, observer_gain=args.observer_gain,
        tare="given" if args.rest else args.tare, rest=tuple(args.rest),
        rest_window=args.rest_window, rate=getattr(args, "rate", None),
        noise_std=args.noise_std, min_torque=args.min_torque,
        onset=getattr(args, "onset", "auto"), method=args.method,
        force_model=args.force_model, **outputs,
    )


def _options(args, stem: str, many: bool) -> AnalysisOptions:
    return analysis_options(
        args,
        table=None if args.no_table else args.out / f"{stem}-estimates.{args.table_format}",
        recording=None if args.no_recording else args.out / f"{stem}.rrd",
        record_rate=args.record_rate, progress=not (args.no_progress or many),
    )


def output_stems(sources: list[LogSource]) -> list[str]:
    """One distinct, visible output name per log: the label without its suffix; where two
    would collide, the label with its suffix as ``_<suffix>``; then a number."""
    def plain(s: LogSource) -> str:
        label = s.label.lstrip(".") or "log"
        return label if s.path.is_dir() else (label.rsplit(".", 1)[0] or label)

    def full(s: LogSource) -> str:
        return (s.label.lstrip(".") or "log").replace(".", "_")

    first = [plain(s) for s in sources]
    stems = [full(s) if first.count(first[i]) > 1 else first[i] for i, s in enumerate(sources)]
    seen: dict[str, int] = {}
    out = []
    for stem in stems:
        n = seen.get(stem, 0) + 1
        seen[stem] = n
        out.append(stem if n == 1 and stems.count(stem) == 1 else f"{stem}-{n}")
    return out


def _outputs_in_the_way(jobs, force: bool) -> str | None:
    """A one-line error for outputs that exist (without --force) or are folders."""
    paths = [p for _, o in jobs for p in (o.table, o.recording) if p is not None]
    blocked = [p for p in paths if p.exists() and (p.is_dir() or not force)]
    if blocked:
        dirs = [p for p in blocked if p.is_dir()]
        what = "folders" if dirs else "files that exist already (--force overwrites them)"
        return f"outputs: expected new files, found {what}: {', '.join(map(str, blocked))}"
    return None


def _check_out(out: Path) -> str | None:
    """A one-line error when ``--out`` is not a folder that can be made."""
    if out.exists() and not out.is_dir():
        return f"--out {out}: expected a folder, it is a file"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"--out {out}: expected a folder, cannot make it ({exc.strerror})"
    return None


def _tare_line(windows, show: int = 4) -> str:
    """The rest windows used; a long list as its first and last few and a count."""
    if not windows:
        return "none"
    if len(windows) <= show:
        return "; ".join(w.line() for w in windows)
    return (f"{len(windows)} rest windows; " + "; ".join(w.line() for w in windows[:2])
            + "; ...; " + "; ".join(w.line() for w in windows[-2:]))


def _refused_lines(refused: tuple[str, ...], show: int = 3) -> list[str]:
    """The windows the tare refused (the first few, and how many more)."""
    more = [f"  tare refused: ... and {len(refused) - show} more"] if len(refused) > show else []
    return [f"  tare refused {r}" for r in refused[:show]] + more


def summary(r: LogResult, fits: tuple[MeshFit, ...] = ()) -> str:
    """The printed report of one log."""
    lines = [
        f"{r.log}: {r.samples} samples over {r.duration:.3f} s ({r.estimated} estimated), "
        f"robot {r.robot}, effort {r.effort}; {r.throughput:.0f} samples/s",
        *[f"  mesh fit {f.line()}" for f in fits],
        "  tare: " + (_tare_line(r.tare) if r.tare or not r.tare_note
                      else f"NONE: {r.tare_note}"),
        *_refused_lines(r.tare_refused),
        *[f"  note: {n}" for n in r.notes],
        f"  contacts: {len(r.contacts)}",
        *[f"    {c.line()}" for c in r.contacts],
    ]
    lines += [f"  wrote {p}" for p in (r.table, r.recording) if p is not None]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The command line (installs its own signal handlers; :func:`run` takes installed ones)."""
    stop = install()
    try:
        return run(stop, argv)
    finally:
        stop.restore()


def _fail(message: str) -> int:
    print(f"torque-contact analyze: {message}", file=sys.stderr)
    return BAD_INPUT


def run(stop: StopRequest, argv: list[str] | None = None) -> int:
    """The command line with ``stop`` handling SIGINT and SIGTERM (see the module docstring
    for the exit codes)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs: expected >= 1, got {args.jobs}")
    try:
        with stop.interruptible():
            fits = cached_robot(args.robot, tuple(args.package_dir)).fits
            sources = [source_of(p, args) for p in args.logs]
    except EstimatorError as exc:
        return _fail(str(exc))
    except Stopped:
        return _stopped(stop, [], [])
    error = _check_out(args.out)
    many = len(sources) > 1 and (args.jobs > 1 or args.scheduler is not None)
    stems = output_stems(sources)
    jobs = [(s, _options(args, stem, many)) for s, stem in zip(sources, stems, strict=True)]
    error = error or _outputs_in_the_way(jobs, args.force)
    if error:
        return _fail(error)
    done: list[str] = []
    failed: list[str] = []
    try:
        results = (_map(jobs, args.jobs, stop) if args.scheduler is None else
                   map_on_cluster(_safe, jobs, args.scheduler, stop))
        for label, result in results:
            if isinstance(result, EstimatorError):
                print(f"torque-contact analyze: {label}: {result}", file=sys.stderr)
                failed.append(label)
            else:
                print(summary(result, fits), flush=True)
                done.append(label)
    except Stopped:
        return _stopped(stop, done, [s.label for s, _ in jobs if s.label not in done])
    except ClusterError as exc:
        return _fail(str(exc))
    if failed:
        return _fail(f"{len(failed)} of {len(jobs)} logs could not be analyzed: "
                     f"{', '.join(failed)}")
    return 0


def _stopped(stop: StopRequest, done: list[str], left: list[str]) -> int:
    finished = f"finished: {', '.join(done)}; " if done else ""
    print(f"torque-contact analyze: {stop.name}: stopped; {finished}nothing written of "
          f"{', '.join(left) or 'any log'}", file=sys.stderr)
    return stop.exit_code


def _map(jobs, n_jobs: int, stop: StopRequest):
    """(label, LogResult or the EstimatorError it raised) per job, in order of completion.
    A signal raises Stopped here (after stopping the workers and removing their temporary
    files)."""
    if n_jobs == 1 or len(jobs) == 1:
        for src, opts in jobs:
            with stop.interruptible():
                result = _safe(src, opts)
            yield src.label, result
        return
    # The workers start with SIGINT and SIGTERM blocked (the mask is inherited), so that a
    # Ctrl-C while they import cannot print a traceback; _worker_init unblocks them.
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    pool = ProcessPoolExecutor(max_workers=min(n_jobs, len(jobs)),
                               mp_context=get_context("spawn"), initializer=_worker_init)
    try:
        futures = {pool.submit(_worker_task, src, opts): src.label for src, opts in jobs}
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    try:
        with stop.interruptible():
            for fut in as_completed(futures):
                yield futures[fut], _result(fut)
    except BaseException:
        _stop_workers(pool, jobs)
        raise
    pool.shutdown(wait=True)


def _stop_workers(pool: ProcessPoolExecutor, jobs) -> None:
    """SIGTERM to the workers (their handler removes their temporary files), then remove
    what a worker that died before its cleanup left."""
    procs = getattr(pool, "_processes", None) or {}  # no public API before Python 3.14
    for proc in list(procs.values()):
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)
    for _, opts in jobs:
        for path in (opts.table, opts.recording):
            if path is not None:
                for tmp in path.parent.glob(f".{path.name}.*.partial"):
                    tmp.unlink(missing_ok=True)


def _result(fut):
    """A worker's LogResult or EstimatorError; a worker that died (BrokenProcessPool) or was
    stopped as a LogError."""
    try:
        return fut.result()
    except Stopped as exc:
        return LogError(f"its worker was stopped by {exc}")
    except Exception as exc:  # BrokenProcessPool: a worker killed
        return LogError(f"its worker died ({type(exc).__name__}: {exc})")


_WORKER_STOP: StopRequest | None = None


def _worker_init() -> None:
    """A worker: SIGINT / SIGTERM remembered; inside a task (:func:`_worker_task`) they
    raise Stopped (its analysis removes its temporary files). An idle worker (between
    tasks, in the pool's queue) only remembers: a raise there would end the process with a
    traceback; its next task, if any, stops at once."""
    global _WORKER_STOP
    _WORKER_STOP = install()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def _worker_task(src: LogSource, opts: AnalysisOptions):
    """:func:`_safe` in a worker, interruptible by a signal."""
    assert _WORKER_STOP is not None, "_worker_init runs first"
    with _WORKER_STOP.interruptible():
        return _safe(src, opts)


def _safe(src: LogSource, opts: AnalysisOptions):
    """analyze_log's result or the EstimatorError it raised; any other exception (a defect)
    as a LogError naming its type, so that a batch goes on."""
    try:
        return analyze_log(src, opts)
    except EstimatorError as exc:
        return exc
    except Exception as exc:
        return LogError(f"unexpected {type(exc).__name__} (a defect, please report it): {exc}")
