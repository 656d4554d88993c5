"""The bundled Franka extract as logs: one :class:`~app.analyze.source.LogSource` per touch.

``samples.csv`` (see :mod:`app.franka.data`) holds 21 touches; each is a CSV log of its own
rows (``source_file``) in the ``franka-extract`` column convention (``time`` [s], ``q{j}``
[rad], ``tau_ext{j}`` = libfranka's external torque estimate [N m]). Its ``rest`` rows give
the rest window the tare uses.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

from app.franka.data import _natural_key, _resolve_csv

from .csvlog import CONVENTIONS
from .logs import LogError
from .pipeline import AnalysisOptions
from .source import LogSource

__all__ = ["FrankaLog", "franka_logs"]


@dataclass(frozen=True)
class FrankaLog:
    """One touch of the extract as a log."""

    link: int
    """Touched link, 1..7."""
    source: LogSource
    """The touch's rows as a CSV log."""
    rest: tuple[float, float]
    """[s] (t_start, t_end) of its rest rows: the rest window for the tare."""

    def options(self, **fields) -> AnalysisOptions:
        """The analysis of this touch on the Panda, tared from its rest rows (``fields``:
        the other options, e.g. ``noise_std``)."""
        return AnalysisOptions(robot="panda", tare="given", rest=(self.rest,), **fields)


def franka_logs(path: str | os.PathLike[str] | None = None) -> list[FrankaLog]:
    """The touches of the extract as logs, ordered as :func:`app.franka.data.load_touches`.

    Raises:
        LogError: the data is missing, or a touch has no rest rows.
    """
    from app.franka.data import FrankaDataError

    try:
        csv_path = _resolve_csv(path)
    except FrankaDataError as exc:
        raise LogError(str(exc)) from exc
    touches: dict[str, dict] = {}
    with csv_path.open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            entry = touches.setdefault(row["source_file"], {"link": int(row["link"]), "rest": []})
            if row["phase"] == "rest":
                entry["rest"].append(float(row["time"]))
    logs = []
    for source_file, entry in touches.items():
        if not entry["rest"]:
            raise LogError(f"{csv_path}: {source_file}: expected rest rows, found none")
        logs.append(FrankaLog(
            link=entry["link"],
            source=LogSource(path=csv_path, kind="csv", layout=CONVENTIONS["franka-extract"],
                             where_column=("source_file", source_file),
                             name=Path(source_file).stem),
            rest=(min(entry["rest"]), max(entry["rest"])),
        ))
    logs.sort(key=lambda log: (log.link, _natural_key(log.source.name + ".csv")))
    return logs
