r"""CSV logs: one row per sample, a header naming the columns.

The documented layout (``CsvLayout()``, the "default" convention)::

    t, q_<joint>..., qd_<joint>..., tau_<joint>...

``t`` [s]; ``q_<joint>`` [rad] for every robot joint, named as the robot names it (or
matched by :func:`~app.analyze.logs.match_joints`, any order); ``qd_<joint>`` [rad/s]
optional (without it, velocities are differentiated from positions when needed);
``tau_<joint>`` [N m], external torque by default (``--effort measured``: the measured
joint torque). Other layouts map their columns with templates where ``{name}`` stands for a
joint name, ``{j}`` for the robot joint's index from 0 and ``{k}`` from 1, and with unit
scales (``time_scale`` [s per unit], ``angle_scale`` [rad per unit], ``torque_scale``
[N m per unit]).

Conventions by name (:data:`CONVENTIONS`):

* ``default``: the layout above.
* ``kuka``: a KUKA-style axis column set: ``t`` [s], ``A{k}`` joint positions in degrees,
  ``ExtTorque_A{k}`` the controller's external torque estimate [N m] (our naming after
  KUKA's axis names A1..A7; map a real export's columns with the options if they differ).
* ``franka-extract``: the bundled Franka touches (``time``, ``q{j}``, ``tau_ext{j}``), see
  :mod:`app.analyze.franka`.
"""

from __future__ import annotations

import csv
import math
import re
import string
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from .logs import Chunk, LogError, SampleChecker, chunked, match_joints

__all__ = ["CONVENTIONS", "CsvLayout", "read_csv"]


@dataclass(frozen=True)
class CsvLayout:
    """Which CSV columns hold what, and in which units."""

    time: str = "t"
    """Name of the time column."""
    q: str = "q_{name}"
    """Template of the joint position columns ({name}, {j} or {k})."""
    qd: str | None = "qd_{name}"
    """Template of the joint velocity columns; used when present, None: never."""
    effort: str = "tau_{name}"
    """Template of the joint torque columns."""
    time_scale: float = 1.0
    """[s per unit] of the time column (1e-3 for milliseconds)."""
    angle_scale: float = 1.0
    """[rad per unit] of positions and velocities (pi / 180 for degrees)."""
    torque_scale: float = 1.0
    """[N m per unit] of the torque columns."""

    def __post_init__(self):
        for name in ("time_scale", "angle_scale", "torque_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise LogError(f"CsvLayout.{name}: expected a positive unit scale, got {value!r}")
        for name in ("q", "qd", "effort"):
            tpl = getattr(self, name)
            if tpl is not None:
                _template_fields(tpl, f"CsvLayout.{name}")
        if not isinstance(self.time, str) or not self.time:
            raise LogError(f"CsvLayout.time: expected a column name, got {self.time!r}")


def _template_fields(tpl, where: str) -> set[str]:
    """The fields of a column template: {"name"} or a non-empty subset of {"j", "k"}.

    Raises:
        LogError: another field ({0}, {x}, {k.y}), a format spec on {name}, a lone brace,
            no field, or {name} mixed with {j} / {k}.
    """
    expected = (f"{where}: expected a template whose fields are {{name}}, or {{j}} and/or "
                f"{{k}} (a format spec such as {{k:02d}} allowed), got {tpl!r}")
    if not isinstance(tpl, str):
        raise LogError(expected)
    try:
        parts = list(string.Formatter().parse(tpl))
    except ValueError:
        raise LogError(expected) from None
    fields = [(f, spec, conv) for _, f, spec, conv in parts if f is not None]
    names = {f for f, _, _ in fields}
    if not names or not (names == {"name"} or names <= {"j", "k"}):
        raise LogError(expected)
    for f, spec, conv in fields:
        if conv is not None or (f == "name" and spec):
            raise LogError(expected)
    if names <= {"j", "k"}:
        try:
            tpl.format(j=0, k=1)
        except (ValueError, TypeError, IndexError, KeyError):
            raise LogError(expected) from None
    return names


CONVENTIONS: dict[str, CsvLayout] = {
    "default": CsvLayout(),
    "kuka": CsvLayout(time="t", q="A{k}", qd=None, effort="ExtTorque_A{k}",
                      angle_scale=math.pi / 180.0),
    "franka-extract": CsvLayout(time="time", q="q{j}", qd=None, effort="tau_ext{j}"),
}
"""CSV column conventions by name."""


def _columns(template: str, header: list[str], robot_names, where: str) -> list[int] | None:
    """Header indices of a template's columns in robot joint order; None if none is there."""
    if _template_fields(template, where) == {"name"}:
        pieces = [(lit, f) for lit, f, _, _ in string.Formatter().parse(template)]
        pattern = re.compile("".join(
            re.escape(lit) + ("(.+)" if f is not None else "") for lit, f in pieces) + "$")
        found = {}
        for i, c in enumerate(header):
            m = pattern.match(c)
            if m and len(set(m.groups())) == 1:  # {name} twice: the same name
                found.setdefault(m.group(1), i)
        if not found:
            return None
        names = list(found)
        order = match_joints(names, robot_names, f"{where}, columns {template!r}")
        return [found[names[i]] for i in order]
    wanted = [template.format(j=j, k=j + 1) for j in range(len(robot_names))]
    index = {c: i for i, c in enumerate(header)}
    if not any(c in index for c in wanted):
        return None
    missing = [c for c in wanted if c not in index]
    if missing:
        raise LogError(f"{where}: expected columns {wanted}, missing {missing}")
    return [index[c] for c in wanted]


def read_csv(
    path: str | Path,
    robot_names: tuple[str, ...],
    layout: CsvLayout = CsvLayout(),
    where_column: tuple[str, str] | None = None,
) -> Iterator[Chunk]:
    """Stream a CSV log as checked chunks, joints in ``robot_names`` order.

    Args:
        path: the CSV file.
        robot_names: the robot's joint names, in its order.
        layout: the column layout (see the module docstring).
        where_column: (column, value): read only the rows whose column has this value
            (one touch of a file that holds several).

    Raises:
        LogError: the file is missing or empty, a column is missing, a value is not a
            number or is NaN, time goes backwards.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {str(path)!r}: expected a CSV file, it does not exist")
    _check_last_line(path)
    f = path.open(newline="", encoding="utf-8-sig")  # a byte order mark is not the header's
    try:
        reader = csv.reader(_Lines(f, path))
        header = _next(reader, path)
        if not header:
            raise LogError(f"{path}: expected a header row with {layout.time!r}, found none")
        header = [c.strip() for c in header]
        cols = _layout_columns(header, robot_names, layout, str(path))
        select = None
        if where_column is not None:
            if where_column[0] not in header:
                raise LogError(f"{path}: expected a column {where_column[0]!r}, found {header}")
            select = (header.index(where_column[0]), where_column[1])
        rows = _rows(reader, cols, select, layout, path)
        yield from chunked(rows, len(robot_names), SampleChecker(str(path)))
    finally:
        f.close()


def _check_last_line(path: Path) -> None:
    """LogError when the file's last line has no line break: a file cut while it was
    written (its last number may be cut short and still parse)."""
    with path.open("rb") as f:
        size = f.seek(0, 2)
        if size == 0:
            return
        f.seek(max(0, size - 4096))
        tail = f.read()
    if tail.endswith((b"\n", b"\r")):
        return
    last = tail.rsplit(b"\n", 1)[-1][:40].decode("utf-8", "replace")
    raise LogError(f"{path}: last line ({last!r}...): expected it to end with a line break, it "
                   "does not: a truncated file? (its last value may be cut; add the line "
                   "break if the row is complete)")


class _Lines:
    """The file's lines, counted, with a byte that is not UTF-8 as a LogError naming its
    line."""

    def __init__(self, f, path: Path):
        self.f, self.path, self.line = f, path, 0

    def __iter__(self):
        return self

    def __next__(self) -> str:
        try:
            text = next(self.f)
        except UnicodeDecodeError:
            raise LogError(_not_utf8(self.path)) from None
        self.line += 1
        return text


def _not_utf8(path: Path) -> str:
    """The message for a file that is not UTF-8: the first bad line and byte."""
    with path.open("rb") as f:
        for n, line in enumerate(f, start=1):
            try:
                line.decode("utf-8-sig" if n == 1 else "utf-8")
            except UnicodeDecodeError as exc:
                return (f"{path}, line {n}: expected UTF-8 text, found byte "
                        f"0x{line[exc.start]:02x} at column {exc.start + 1}")
    return f"{path}: expected UTF-8 text, found bytes that are not"


def _next(reader, path: Path):
    """The reader's next row (None at the end), a CSV syntax error as a LogError."""
    try:
        return next(reader, None)
    except csv.Error as exc:
        raise LogError(f"{path}, line {reader.line_num}: expected a CSV row, {exc}") from None


def _layout_columns(header, robot_names, layout: CsvLayout, where: str):
    if layout.time not in header:
        raise LogError(f"{where}: expected a time column {layout.time!r} [s], found {header}")
    q = _columns(layout.q, header, robot_names, where)
    effort = _columns(layout.effort, header, robot_names, where)
    for what, cols, tpl in (("position", q, layout.q), ("torque", effort, layout.effort)):
        if cols is None:
            raise LogError(
                f"{where}: expected joint {what} columns {tpl!r} for joints "
                f"{list(robot_names)}, found {header}"
            )
    qd = _columns(layout.qd, header, robot_names, where) if layout.qd else None
    return header.index(layout.time), q, qd, effort


def _rows(reader, cols, select, layout: CsvLayout, path: Path):
    i_t, i_q, i_qd, i_tau = cols
    width = 1 + max([i_t, *i_q, *i_tau, *(i_qd or [])])
    a, s = layout.angle_scale, layout.torque_scale
    while (row := _next(reader, path)) is not None:
        if not row:
            continue
        if select is not None and (len(row) <= select[0] or row[select[0]] != select[1]):
            continue
        if len(row) < width:
            raise LogError(
                f"{path}, line {reader.line_num}: expected at least {width} fields, found "
                f"{len(row)} (a truncated file?)"
            )
        try:
            t = float(row[i_t]) * layout.time_scale
            q = [float(row[i]) * a for i in i_q]
            qd = [float(row[i]) * a for i in i_qd] if i_qd else None
            tau = [float(row[i]) * s for i in i_tau]
        except ValueError as exc:
            raise LogError(f"{path}, line {reader.line_num}: expected numbers, {exc}") from None
        yield t, q, qd, tau


def layout_with(layout: CsvLayout, **changes) -> CsvLayout:
    """A copy of ``layout`` with the given fields replaced (None values are ignored)."""
    return replace(layout, **{k: v for k, v in changes.items() if v is not None})
