"""What every experiment shares: scoring against a ground truth (:mod:`app.truth`), statistics,
reports.

A report is one folder ``<out>/<name>/`` holding ``report.md`` (the command that made it,
the seed, tables, plots), its PNGs and ``summary.json`` (the headline numbers that
``reports/README.md`` collects).
"""

from __future__ import annotations

import json
import math
import numbers
import platform
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.metrics import (
    angle_deg,  # noqa: F401  (re-exported: the one definition)
    location_error_mm,  # noqa: F401  (re-exported: the one definition)
)
from app.robots import REPO_ROOT
from app.truth import Truth

DEFAULT_OUT = REPO_ROOT / "reports"
"""Where reports go unless told otherwise."""


class ExperimentError(ValueError):
    """A bad experiment parameter: the message says what was expected and what came."""


# ---------------------------------------------------------------------------- checks
def check_snr_db(snr_db) -> float:
    """[dB] ``snr_db`` as a finite float, or ExperimentError."""
    if isinstance(snr_db, bool) or not isinstance(snr_db, numbers.Real) or not math.isfinite(
        snr_db
    ):
        raise ExperimentError(
            f"snr_db: expected a finite number of decibels (20 means sigma = rms(tau)/10), "
            f"got {snr_db!r}"
        )
    return float(snr_db)


def check_count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an int >= minimum, or ExperimentError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ExperimentError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def check_positive(name: str, value, unit: str) -> float:
    """``value`` as a finite float > 0, or ExperimentError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
        math.isfinite(value) and value > 0
    ):
        raise ExperimentError(f"{name}: expected a finite number > 0 [{unit}], got {value!r}")
    return float(value)


# ---------------------------------------------------------------------------- ground truth
def explains(e, truth: Truth, distance: float = 0.02, s_tol: float = 1e-3) -> bool:
    """Whether a ContactEstimate's explanations hold the true contact.

    True when the true s lies in ``e.interval`` (the stretch around the best that fits
    within the noise) or in one of ``e.valleys`` (within ``s_tol``), or when the best or a
    reported candidate is within ``distance`` [m] of the true axis point.
    """
    if e is None:
        return False
    spans = (e.interval, *e.valleys)
    if any(lo - s_tol <= truth.s <= hi + s_tol for lo, hi in spans):
        return True
    points = [e.point, *(c.point for c in e.candidates)]
    return any(float(np.linalg.norm(p - truth.axis_point)) <= distance for p in points)


# ---------------------------------------------------------------------------- statistics
def quantile(x: Iterable[float], q: float) -> float:
    """The q-quantile (0..1) of the finite values of x; nan when there are none."""
    a = np.asarray(list(x), dtype=float)
    a = a[np.isfinite(a)]
    return float(np.quantile(a, q)) if a.size else math.nan


def share(flags: Iterable[bool]) -> float:
    """[%] Share of True values; nan for an empty sequence."""
    a = np.asarray(list(flags), dtype=bool)
    return 100.0 * float(a.mean()) if a.size else math.nan


def fmt(x, digits: int = 1) -> str:
    """A number for a table: fixed digits, 'n/a' for nan/None."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    return f"{x:.{digits}f}"


def md_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub markdown table; cells are already formatted strings."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- progress
def progress(iterable, total: int | None, desc: str, enabled: bool):
    """A tqdm bar over ``iterable`` (to stderr) when ``enabled``."""
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, disable=not enabled, leave=False)


# ---------------------------------------------------------------------------- reports
@dataclass(frozen=True)
class Report:
    """One written report."""

    name: str
    """Folder name under the output directory ("planar", "slide", ...)."""
    title: str
    """First heading of report.md."""
    command: str
    """The exact command line that made it."""
    seed: int
    """Seed of every random draw in it."""
    wall_time: float
    """[s] Wall time of the experiment, plots included."""
    headlines: tuple[str, ...]
    """3-6 one-line findings for reports/README.md."""
    path: Path
    """report.md."""


def versions() -> str:
    """Library versions the numbers were made with."""
    import matplotlib
    import mujoco
    import pinocchio
    import scipy

    return (
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"mujoco {mujoco.__version__}, pin {pinocchio.__version__}, "
        f"matplotlib {matplotlib.__version__}"
    )


def write_report(
    out: Path, name: str, title: str, *, command: str, seed: int, wall_time: float,
    settings: str, body: str, headlines: Sequence[str],
) -> Report:
    """Write ``out/name/report.md`` and ``summary.json``; return the Report.

    Args:
        out: the output directory (reports/).
        name: the report's folder.
        title: its heading.
        command: the command line that made it (stated at the top).
        seed: the seed (stated at the top).
        wall_time: [s] how long it took.
        settings: one markdown paragraph of the settings (noise, sizes).
        body: the rest of the report (markdown).
        headlines: one-line findings for the index.
    """
    folder = Path(out) / name
    folder.mkdir(parents=True, exist_ok=True)
    text = (
        f"# {title}\n\n"
        f"Made by `{command}` (seed {seed}), in {wall_time:.1f} s on a shared 2-core CPU "
        f"machine.\n\n{settings}\n\n"
        f"Versions: {versions()}.\n\n"
        "## Headline numbers\n\n" + "\n".join(f"- {h}" for h in headlines) + "\n\n"
        + body.strip() + "\n"
    )
    path = folder / "report.md"
    path.write_text(text)
    summary = dict(name=name, title=title, command=command, seed=seed,
                   wall_time_s=round(wall_time, 2), headlines=list(headlines))
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return Report(name, title, command, seed, wall_time, tuple(headlines), path)
