"""The analysis' outputs: the table of estimates (CSV or Parquet) and the Rerun recording
(:mod:`app.analyze.record`).

Both are written through a temporary file and renamed into place when the analysis ends
well (:func:`~app.analyze.logs.atomic_output`), so a failed analysis leaves nothing behind.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from estimator import ContactEstimate, Verdict

from .logs import LogError
from .record import LogRecording

__all__ = ["COLUMNS", "EstimateTable", "LogRecording", "estimate_row"]

COLUMNS = (
    "t", "detected", "link", "s", "phi", "point_x", "point_y", "point_z",
    "force_x", "force_y", "force_z", "force", "ambiguous", "kind", "verdict", "links",
    "reasons", "residual", "fit_pvalue", "event",
)
"""Table columns: t [s]; detected (bool); link (body name); s [1]; phi [rad]; point [m]
(the contact's surface point, world frame); force [N] (world frame) and its normal
amplitude; ambiguous (bool) and kind ("valley", "rival", "uncertain" or ""): the
estimator's own flags; verdict (:func:`estimator.verdict`'s word: LOCATED, AMBIGUOUS,
MODEL DOES NOT FIT, NO CONTACT), links (the bodies it reports, space-separated, the best
first) and reasons (its codes, space-separated); residual [N m] = |tau_ext -
tau_explained|; fit_pvalue (nan without a noise level or on a tracking step); event
(onset, release, global, local)."""
_NAN = float("nan")
_BATCH = 4096  # rows per Parquet row group


def estimate_row(t: float, e: ContactEstimate | None, tau: np.ndarray, event: str,
                 v: Verdict) -> tuple:
    """One table row (see :data:`COLUMNS`); ``v``: the estimate's verdict."""
    if e is None:
        return (t, False, "", _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, False, "",
                str(v.word), "", "", _NAN, _NAN, event)
    d = tau - e.tau_explained
    residual = math.sqrt(d.dot(d))  # np.linalg.norm's own sum and sqrt, less its calls
    return (t, True, e.body, e.s, e.phi, *e.surface_point.tolist(), *e.force.tolist(),
            e.amplitude, e.ambiguous, e.ambiguity, str(v.word), v.links_text,
            " ".join(v.codes), residual, e.fit_pvalue, event)


_STRING_COLUMNS = ("link", "kind", "verdict", "links", "reasons", "event")
_STRINGS = frozenset(i for i, c in enumerate(COLUMNS) if c in _STRING_COLUMNS)
_FLOATS = frozenset(i for i, c in enumerate(COLUMNS)
                    if c not in ("detected", "ambiguous") and i not in _STRINGS)


def _csv_field(text: str) -> str:
    """A string as ``csv.writer`` (QUOTE_MINIMAL) writes it."""
    if any(ch in text for ch in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _csv_column(texts: list[str]) -> list[str]:
    """:func:`_csv_field` of each string, each distinct string once (a column repeats a few
    link names, words and codes)."""
    field = {t: _csv_field(t) for t in set(texts)}
    return [field[t] for t in texts]


class EstimateTable:
    """Writes rows to ``path``: Parquet when it ends in .parquet (needs pyarrow), else CSV
    (floats written exactly: ``repr``; the bytes ``csv.writer`` writes).

    Rows are held as :func:`estimate_row`'s tuples of floats and strings (no estimate is
    kept: a block of them would be garbage collector work and memory) and written every
    :data:`_BATCH` rows, a column at a time (``repr`` mapped over a column; one Parquet
    row group)."""

    def __init__(self, path: Path, parquet: bool):
        self.path, self.parquet, self.rows = path, parquet, 0
        self._held: list[tuple] = []  # rows not yet written
        if parquet:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError as exc:
                raise LogError(f"{path}: a .parquet table needs pyarrow (pip install "
                               "'torque-contact[logs]'); or write .csv") from exc
            self._pa = pa
            self._schema = pa.schema([
                (c, pa.bool_() if c in ("detected", "ambiguous") else
                 pa.string() if c in _STRING_COLUMNS
                 else pa.float64()) for c in COLUMNS
            ])
            self._writer = pq.ParquetWriter(str(path), self._schema)
        else:
            self._file = path.open("w", newline="", encoding="utf-8")
            csv.writer(self._file).writerow(COLUMNS)

    def write(self, row: tuple) -> None:
        """One row (see :data:`COLUMNS`, :func:`estimate_row`)."""
        self._held.append(row)
        self.rows += 1
        if len(self._held) >= _BATCH:
            self._flush()

    def add(self, t: float, e: ContactEstimate | None, tau: np.ndarray, event: str,
            v: Verdict) -> None:
        """``write(estimate_row(t, e, tau, event, v))``."""
        self.write(estimate_row(t, e, tau, event, v))

    def _flush(self) -> None:
        held, self._held = self._held, []
        if not held:
            return
        cols = list(zip(*held, strict=True))  # the rows' tuples (floats, strings) as columns
        if self.parquet:
            self._writer.write_table(self._pa.table(
                {c: self._pa.array(v, type=self._schema.field(c).type)
                 for c, v in zip(COLUMNS, cols, strict=True)}, schema=self._schema))
            return
        text = [list(map(repr, map(float, v))) if i in _FLOATS else
                _csv_column(v) if i in _STRINGS else list(map(str, v))
                for i, v in enumerate(cols)]
        self._file.write("".join(",".join(r) + "\r\n" for r in zip(*text, strict=True)))

    def close(self) -> None:
        self._flush()
        if self.parquet:
            self._writer.close()
        else:
            self._file.close()
