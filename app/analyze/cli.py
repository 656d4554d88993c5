"""``torque-contact analyze LOG... --robot ROBOT`` (or ``python -m app.analyze``): where and
when a recorded arm was touched, and where the answer is ambiguous.

Exit codes: 0 all logs analyzed; 1 a log or the robot could not be (the reason is printed,
no output of that log is left behind); 2 bad arguments.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from estimator import EstimatorError
from estimator.options import FORCE_MODELS, METHODS

from .csvlog import CONVENTIONS, layout_with
from .pipeline import EFFORTS, AnalysisOptions, LogResult, analyze_log, cached_robot
from .robot import ERD_PREFIX, ERD_ROBOTS, MeshFit
from .source import LogSource, log_source

__all__ = [
    "add_estimation_arguments",
    "add_log_arguments",
    "analysis_options",
    "build_parser",
    "main",
    "source_of",
    "summary",
]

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
                   help="folder for <log>-estimates.<csv|parquet> and <log>.rrd")
    g.add_argument("--table-format", choices=("csv", "parquet"), default="csv")
    g.add_argument("--no-table", action="store_true", help="write no table")
    g.add_argument("--no-recording", action="store_true", help="write no Rerun recording")
    g.add_argument("--record-rate", type=_positive, default=30.0,
                   help="[Hz] steps logged to the recording (onsets and releases always)")
    g.add_argument("--jobs", type=int, default=1, help="logs analyzed in parallel processes")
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
                   help="[N m] |tau_ext| below this is no contact")
    g.add_argument("--method", choices=METHODS, default="profile",
                   help="global search: profile (the force angle eliminated exactly) or direct "
                   "(DIRECT over (s, phi), the paper's)")
    g.add_argument("--force-model", choices=FORCE_MODELS, default="normal",
                   help="normal: only a force normal to the surface (the paper's); cone: "
                   "within a friction cone (experimental)")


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
        noise_std=args.noise_std, min_torque=args.min_torque, method=args.method,
        force_model=args.force_model, **outputs,
    )


def _options(args, label: str, many: bool) -> AnalysisOptions:
    stem = label.rsplit(".", 1)[0] if not Path(label).is_dir() else label
    return analysis_options(
        args,
        table=None if args.no_table else args.out / f"{stem}-estimates.{args.table_format}",
        recording=None if args.no_recording else args.out / f"{stem}.rrd",
        record_rate=args.record_rate, progress=not (args.no_progress or many),
    )


def _tare_line(windows, show: int = 4) -> str:
    """The rest windows used; a long list as its first and last few and a count."""
    if not windows:
        return "none"
    if len(windows) <= show:
        return "; ".join(w.line() for w in windows)
    return (f"{len(windows)} rest windows; " + "; ".join(w.line() for w in windows[:2])
            + "; ...; " + "; ".join(w.line() for w in windows[-2:]))


def summary(r: LogResult, fits: tuple[MeshFit, ...] = ()) -> str:
    """The printed report of one log."""
    lines = [
        f"{r.log}: {r.samples} samples over {r.duration:.3f} s ({r.estimated} estimated), "
        f"robot {r.robot}, effort {r.effort}; {r.throughput:.0f} samples/s",
        *[f"  mesh fit {f.line()}" for f in fits],
        "  tare: " + _tare_line(r.tare),
        *[f"  note: {n}" for n in r.notes],
        f"  contacts: {len(r.contacts)}",
        *[f"    {c.line()}" for c in r.contacts],
    ]
    lines += [f"  wrote {p}" for p in (r.table, r.recording) if p is not None]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs: expected >= 1, got {args.jobs}")
    try:
        fits = cached_robot(args.robot, tuple(args.package_dir)).fits
        sources = [source_of(p, args) for p in args.logs]
    except EstimatorError as exc:
        print(f"torque-contact analyze: {exc}", file=sys.stderr)
        return 1
    labels = [s.label for s in sources]
    if len(set(labels)) < len(labels):
        parser.error(f"logs: expected distinct file names (outputs are named after them), got "
                     f"{labels}")
    many = len(sources) > 1 and args.jobs > 1
    jobs = [(s, _options(args, s.label, many)) for s in sources]
    failed = 0
    for label, result in _map(jobs, args.jobs):
        if isinstance(result, EstimatorError):
            print(f"torque-contact analyze: {label}: {result}", file=sys.stderr)
            failed += 1
        else:
            print(summary(result, fits), flush=True)
    return 1 if failed else 0


def _map(jobs, n_jobs: int):
    """(label, LogResult or the EstimatorError it raised) per job, in order of completion."""
    if n_jobs == 1 or len(jobs) == 1:
        for src, opts in jobs:
            yield src.label, _safe(src, opts)
        return
    with ProcessPoolExecutor(max_workers=n_jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(_safe, src, opts): src.label for src, opts in jobs}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def _safe(src: LogSource, opts: AnalysisOptions):
    try:
        return analyze_log(src, opts)
    except EstimatorError as exc:
        return exc
