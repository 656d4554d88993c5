"""Loader for the franka_contacts extract: real Franka Panda touches and their joint torques.

The extract (``shared/data/franka_contacts``, MIT licence, see its README.md) holds 21 touches:
a Panda held still while a person pushed one of its links, 3 touches per link. For each touch
(one source file) it keeps a short block of ``rest`` rows before the touch and a short block of
``touch`` rows inside it, with the measured joint positions ``q0..q6`` and libfranka's external
torque estimate ``tau_ext0..tau_ext6``.

That estimate is biased at rest (up to ~0.8 N m per joint), so the loader subtracts, per touch,
the mean of its rest rows: ``delta_tau = tau_touch - mean(tau_rest)``. Only the touched link is
known; there is no ground truth for the contact point or force.

Only the ``csv`` module and numpy are used.
"""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "CSV_NAME",
    "ENV_VAR",
    "FrankaDataError",
    "Touch",
    "default_data_dir",
    "load_touches",
]

ENV_VAR = "TORQUE_CONTACT_FRANKA_DATA"
"""Environment variable naming the data folder (or the csv file itself)."""

CSV_NAME = "samples.csv"
"""File name of the samples inside the data folder."""

N_JOINTS = 7
Q_COLUMNS = tuple(f"q{j}" for j in range(N_JOINTS))
TAU_COLUMNS = tuple(f"tau_ext{j}" for j in range(N_JOINTS))
REQUIRED_COLUMNS = ("link", "source_file", "row_index", "phase", *Q_COLUMNS, *TAU_COLUMNS)
PHASES = ("rest", "touch")

_REPO_ROOT = Path(__file__).resolve().parents[2]
_CONFIG_RE = re.compile(r"_(\d+)\.csv$")


class FrankaDataError(Exception):
    """The Franka contact data is missing or not in the documented format."""


@dataclass(frozen=True, eq=False)
class Touch:
    """One touch of the extract: a rest block and a touch block of the same source file.

    All arrays are read-only copies. ``eq=False``: two touches compare by identity, since
    elementwise array comparison has no single truth value.
    """

    link: int
    """Touched link, 1 (first moving link) ... 7 (the link carrying the flange)."""
    source_file: str
    """Path of the source CSV in the original repository, as written in ``samples.csv``."""
    config: int
    """Joint configuration number: the number after the underscore in the file name."""
    q: np.ndarray
    """[rad], (7,): mean measured joint positions of the rest rows."""
    q_touch: np.ndarray
    """[rad], (k, 7): measured joint positions of the k touch rows (the arm yields slightly)."""
    tau_rest: np.ndarray
    """[N m], (r, 7): external torque estimate of the r rest rows."""
    tau_touch: np.ndarray
    """[N m], (k, 7): external torque estimate of the k touch rows."""
    tau_bias: np.ndarray
    """[N m], (7,): mean of ``tau_rest``, the estimator's bias at rest."""
    delta_tau: np.ndarray
    """[N m], (k, 7): ``tau_touch - tau_bias``, the torques due to the touch."""
    delta_tau_mean: np.ndarray
    """[N m], (7,): mean of ``delta_tau`` over the touch rows."""

    def __post_init__(self) -> None:
        shapes = {
            "q": (N_JOINTS,),
            "q_touch": (None, N_JOINTS),
            "tau_rest": (None, N_JOINTS),
            "tau_touch": (None, N_JOINTS),
            "tau_bias": (N_JOINTS,),
            "delta_tau": (None, N_JOINTS),
            "delta_tau_mean": (N_JOINTS,),
        }
        for name, shape in shapes.items():
            arr = np.array(getattr(self, name), dtype=float)  # a copy, so callers keep theirs
            ok = arr.ndim == len(shape) and all(
                want is None or got == want for got, want in zip(arr.shape, shape, strict=True)
            )
            if not ok:
                raise ValueError(f"Touch.{name}: expected shape {shape}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        k = self.q_touch.shape[0]
        if self.tau_touch.shape[0] != k or self.delta_tau.shape[0] != k:
            raise ValueError(
                f"Touch: q_touch, tau_touch and delta_tau need the same number of rows, got "
                f"{k}, {self.tau_touch.shape[0]}, {self.delta_tau.shape[0]}"
            )
        if not 1 <= self.link <= N_JOINTS:
            raise ValueError(f"Touch.link: expected 1..{N_JOINTS}, got {self.link}")

    @classmethod
    def from_blocks(
        cls,
        link: int,
        source_file: str,
        q_rest: np.ndarray,
        q_touch: np.ndarray,
        tau_rest: np.ndarray,
        tau_touch: np.ndarray,
    ) -> Touch:
        """Builds a touch from its raw blocks, subtracting the rest bias.

        Args:
            link: Touched link, 1..7.
            source_file: Source CSV path; its name ends in ``_<config>.csv``.
            q_rest: [rad], (r, 7) joint positions of the rest rows.
            q_touch: [rad], (k, 7) joint positions of the touch rows.
            tau_rest: [N m], (r, 7) external torques of the rest rows.
            tau_touch: [N m], (k, 7) external torques of the touch rows.

        Returns:
            The touch, with ``q``, ``tau_bias``, ``delta_tau`` and ``delta_tau_mean`` computed.

        Raises:
            FrankaDataError: When the file name carries no configuration number or a block is
                empty.
        """
        match = _CONFIG_RE.search(Path(source_file).name)
        if match is None:
            raise FrankaDataError(
                f"source_file {source_file!r}: expected a name ending in '_<config>.csv' "
                "(e.g. 'g1_2.csv' for configuration 2)"
            )
        q_rest = np.asarray(q_rest, dtype=float)  # [rad], (r, 7)
        tau_rest = np.asarray(tau_rest, dtype=float)  # [N m], (r, 7)
        tau_touch = np.asarray(tau_touch, dtype=float)  # [N m], (k, 7)
        if len(q_rest) == 0 or len(tau_rest) == 0 or len(tau_touch) == 0:
            raise FrankaDataError(f"{source_file}: needs at least one rest row and one touch row")
        tau_bias = tau_rest.mean(axis=0)  # [N m], (7,)
        delta_tau = tau_touch - tau_bias  # [N m], (k, 7)
        return cls(
            link=int(link),
            source_file=source_file,
            config=int(match.group(1)),
            q=q_rest.mean(axis=0),
            q_touch=q_touch,
            tau_rest=tau_rest,
            tau_touch=tau_touch,
            tau_bias=tau_bias,
            delta_tau=delta_tau,
            delta_tau_mean=delta_tau.mean(axis=0),
        )


def default_data_dir() -> Path:
    """Where the data is looked for when no path is given.

    Returns:
        ``$TORQUE_CONTACT_FRANKA_DATA`` when that variable is set and not empty; otherwise
        ``shared/data/franka_contacts`` beside the repository root (``<repo>/../shared/...``),
        where the project's read-only shared folder sits.
    """
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        return Path(env).expanduser()
    return _REPO_ROOT.parent / "shared" / "data" / "franka_contacts"


def load_touches(path: str | os.PathLike[str] | None = None) -> list[Touch]:
    """Reads ``samples.csv`` and returns its touches with the rest bias removed.

    Args:
        path: The data folder, or the csv file itself. ``None``: ``default_data_dir()``
            (which honours ``$TORQUE_CONTACT_FRANKA_DATA``).

    Returns:
        One ``Touch`` per source file, ordered by link, then by file name in natural order
        (``b1_4``, ``b6_1``, ``b11_7``), as in the data's README. Rows of a block keep the
        source's ``row_index`` order.

    Raises:
        FrankaDataError: When the folder or file is missing, a required column is absent, a
            value is not a finite number, a phase or link is unknown, or a source file lacks a
            rest or a touch block. The message names the path looked at and what was expected.
    """
    csv_path = _resolve_csv(path)
    blocks = _read_blocks(csv_path)
    if not blocks:
        raise FrankaDataError(f"{csv_path}: no data rows; expected rest and touch rows")
    touches = [_touch_of(csv_path, source, block) for source, block in blocks.items()]
    touches.sort(key=lambda t: (t.link, _natural_key(Path(t.source_file).name)))
    return touches


def _read_blocks(csv_path: Path) -> dict[str, dict]:
    """The csv's rows by source file: ``{"link": int, "rest": [...], "touch": [...]}`` with
    ``(row_index, q [rad] (7,), tau [N m] (7,))`` per row; every value checked."""
    blocks: dict[str, dict] = {}
    with csv_path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames
        if not header:
            raise FrankaDataError(
                f"{csv_path}: empty file; expected a header with {REQUIRED_COLUMNS}"
            )
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            raise FrankaDataError(
                f"{csv_path}: missing column(s) {missing}; "
                f"expected at least {list(REQUIRED_COLUMNS)}"
            )
        for row in reader:
            _add_row(blocks, row, csv_path, reader.line_num)
    return blocks


def _add_row(blocks: dict[str, dict], row: dict, csv_path: Path, line: int) -> None:
    """One csv row, checked, into its source file's block."""
    source = row["source_file"]
    if not source:
        raise FrankaDataError(f"{csv_path}, line {line}: empty 'source_file'")
    link = _parse_int(row["link"], "link", csv_path, line)
    if not 1 <= link <= N_JOINTS:
        raise FrankaDataError(
            f"{csv_path}, line {line}: column 'link' is {link}; expected 1..{N_JOINTS}"
        )
    phase = row["phase"]
    if phase not in PHASES:
        raise FrankaDataError(
            f"{csv_path}, line {line}: column 'phase' is {phase!r}; "
            f"expected one of {PHASES}"
        )
    row_index = _parse_int(row["row_index"], "row_index", csv_path, line)
    q = [_parse_float(row[c], c, csv_path, line) for c in Q_COLUMNS]  # [rad]
    tau = [_parse_float(row[c], c, csv_path, line) for c in TAU_COLUMNS]  # [N m]
    block = blocks.setdefault(source, {"link": link, "rest": [], "touch": []})
    if block["link"] != link:
        raise FrankaDataError(
            f"{csv_path}, line {line}: {source} is listed under link {block['link']} "
            f"and link {link}; expected one link per source file"
        )
    block[phase].append((row_index, q, tau))


def _touch_of(csv_path: Path, source: str, block: dict) -> Touch:
    """A source file's rest and touch blocks, in ``row_index`` order, as one Touch."""
    for phase in PHASES:
        if not block[phase]:
            raise FrankaDataError(
                f"{csv_path}: {source} has no '{phase}' rows; expected a rest and a touch block"
            )
        block[phase].sort(key=lambda item: item[0])
    rest = np.array([q + tau for _, q, tau in block["rest"]])  # (r, 14)
    touch = np.array([q + tau for _, q, tau in block["touch"]])  # (k, 14)
    return Touch.from_blocks(
        link=block["link"],
        source_file=source,
        q_rest=rest[:, :N_JOINTS],
        q_touch=touch[:, :N_JOINTS],
        tau_rest=rest[:, N_JOINTS:],
        tau_touch=touch[:, N_JOINTS:],
    )


def _resolve_csv(path: str | os.PathLike[str] | None) -> Path:
    """The csv file to read, or a FrankaDataError saying where it was looked for."""
    from_env = path is None and bool(os.environ.get(ENV_VAR, "").strip())
    where = Path(path).expanduser() if path is not None else default_data_dir()
    how = (
        f"(from ${ENV_VAR})"
        if from_env
        else "(given)"
        if path is not None
        else f"(default; pass path= or set ${ENV_VAR})"
    )
    if where.is_file():
        return where
    if not where.exists():
        raise FrankaDataError(
            f"Franka contact data not found: {where} {how} does not exist. Expected the "
            f"franka_contacts folder holding {CSV_NAME} (see its README.md), or that csv file."
        )
    csv_path = where / CSV_NAME
    if not csv_path.is_file():
        raise FrankaDataError(
            f"Franka contact data not found: {csv_path} does not exist. Expected {where} {how} "
            f"to be the franka_contacts folder holding {CSV_NAME}."
        )
    return csv_path


def _parse_float(text: str | None, column: str, csv_path: Path, line: int) -> float:
    """A finite float from a csv field, or a FrankaDataError naming where it failed."""
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FrankaDataError(
            f"{csv_path}, line {line}: column {column!r} is {text!r}; expected a number"
        ) from None
    if not np.isfinite(value):
        raise FrankaDataError(
            f"{csv_path}, line {line}: column {column!r} is {text!r}; expected a finite number"
        )
    return value


def _parse_int(text: str | None, column: str, csv_path: Path, line: int) -> int:
    """An integer from a csv field, or a FrankaDataError naming where it failed."""
    try:
        return int(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FrankaDataError(
            f"{csv_path}, line {line}: column {column!r} is {text!r}; expected an integer"
        ) from None


def _natural_key(name: str) -> tuple:
    """Sort key that orders embedded numbers by value: 'b1_4' < 'b6_1' < 'b11_7'."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name))
