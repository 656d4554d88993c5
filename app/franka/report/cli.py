"""``python -m app.franka.report``: the report's files (report.md, touches.csv,
summary.json, the PNGs) and its command line."""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from app.analyze.franka import franka_logs
from app.franka.data import FrankaDataError, default_data_dir, load_touches
from app.robots import resolve_robot
from estimator import RobotModel

from .analysis import DEFAULT_OUT, FrankaReport, TouchRow, run_report
from .findings import SHARE_COLUMNS, report_text, share_cells
from .plots import write_plots
from .targets import touch_targets

__all__ = ["main", "write_report"]


def write_report(rep: FrankaReport, out: Path, command: str, targets=()) -> Path:
    """Writes report.md, touches.csv, summary.json and the PNGs into out; returns report.md.
    ``targets``: :func:`.targets.touch_targets` (its section; none: left out)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    path.write_text(report_text(rep, command, targets), encoding="utf-8")
    _write_csv(rep, out / "touches.csv")
    (out / "summary.json").write_text(
        json.dumps({"name": "franka", "command": command, "shares": rep.shares}, indent=2)
        + "\n", encoding="utf-8")
    write_plots(rep, out)
    return path


def _write_csv(rep: FrankaReport, path: Path) -> None:
    names = [f for f in TouchRow.__dataclass_fields__]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(names)
        for r in rep.rows:
            d = asdict(r)
            d["candidate_links"] = " ".join(str(k) for k in r.candidate_links)
            d["free_joints"] = " ".join(str(k) for k in r.free_joints)
            w.writerow([d[n] for n in names])


def _print_summary(rep: FrankaReport) -> None:
    print(" | ".join(SHARE_COLUMNS))
    for s in rep.shares:
        print(" | ".join(share_cells(s)))


def _command(argv: Sequence[str]) -> str:
    return shlex.join(["python", "-m", "app.franka.report", *argv])


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see ``python -m app.franka.report --help``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m app.franka.report",
        description="Run the contact estimator on the 21 real Franka Panda touches of "
        "franka_contacts and write a report (report.md, touches.csv, summary.json, PNGs): per "
        "touch the true and estimated link, ambiguity, candidates, s, residual cost and angle, "
        "force amplitude; confusion tables; shares of touches whose true link is the best "
        "estimate or among the candidates, for links 1-3 and 4-7, under every noise setting.",
    )
    parser.add_argument(
        "--data", type=Path, default=None,
        help="franka_contacts folder or its samples.csv (default: $TORQUE_CONTACT_FRANKA_DATA "
        f"or {default_data_dir()})",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT,
        help="folder to write the report into (created if missing; default: reports/franka)",
    )
    parser.add_argument(
        "--robot", default="panda",
        help="robot name or MJCF path (default: panda, assets/panda/panda.xml)",
    )
    args = parser.parse_args(argv)
    try:
        touches = load_touches(args.data)
    except FrankaDataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    robot = RobotModel.from_mjcf(resolve_robot(args.robot))
    rep = run_report(touches, robot)
    targets = touch_targets(touches, franka_logs(args.data), robot, resolve_robot(args.robot))
    path = write_report(rep, Path(args.out), _command(argv), targets)
    _print_summary(rep)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
