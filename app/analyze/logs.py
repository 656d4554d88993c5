"""What every log reader gives: chunks of samples in the robot's joint order, checked.

A log is read as a stream of :class:`Chunk` (a few thousand samples each, so memory stays
bounded however long the log). Every reader maps the log's joints to the robot's by name
(:func:`match_joints`) and passes its rows through :class:`SampleChecker`, which rejects NaN
rows and time that goes backwards with a :class:`LogError` naming the file and the sample.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimator.errors import EstimatorError

__all__ = [
    "CHUNK", "LIMITS", "Chunk", "LogError", "SampleChecker", "atomic_output", "match_joints",
]

CHUNK = 4096
"""Samples per chunk a reader yields (bounded memory: ~1 MB for a 7-joint arm)."""


class LogError(EstimatorError):
    """A log that cannot be analyzed: the message names the file, what was expected and what
    was found (a missing topic, joints that do not match, a NaN row, time going backwards,
    a truncated file, another message type)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Chunk:
    """Consecutive samples of a log, joints in the robot's order."""

    t: np.ndarray
    """[s] (n,) Sample times, non-decreasing across the whole log."""
    q: np.ndarray
    """[rad] (n, nq) Joint positions."""
    qd: np.ndarray | None
    """[rad/s] (n, nv) Joint velocities; None when the log has none."""
    effort: np.ndarray
    """[N m] (n, nv) The logged joint torques: external (tau_ext) or measured (tau_J),
    as the analysis is told."""

    def __len__(self) -> int:
        return len(self.t)


_JOINT_PREFIX = re.compile(r"^.*joint[_-]?", re.IGNORECASE)


def _joint_key(name: str) -> str:
    """The name without its robot prefix: fr3_joint1, panda_joint1, joint_1 -> 1."""
    return _JOINT_PREFIX.sub("", name)


def match_joints(log_names: Sequence[str], robot_names: Sequence[str], where: str) -> np.ndarray:
    """Indices into ``log_names`` of each robot joint, in the robot's order.

    Names match exactly; failing that, after removing everything up to "joint" in each
    (``fr3_joint1`` matches ``panda_joint1`` and ``joint_1``; ``A1`` matches only ``A1``).
    Joints the robot does not have (fingers) are ignored.

    Raises:
        LogError: a robot joint has no match; the message lists both sides.
    """
    log_names = [str(n) for n in log_names]
    index = {n: i for i, n in enumerate(log_names)}
    if all(n in index for n in robot_names):
        return np.array([index[n] for n in robot_names], dtype=int)
    keys: dict[str, int] = {}
    for i, n in enumerate(log_names):
        keys.setdefault(_joint_key(n), i)
    found = [keys.get(_joint_key(n)) for n in robot_names]
    if all(i is not None for i in found) and len(set(found)) == len(found):
        return np.array(found, dtype=int)
    missing = [n for n in robot_names if n not in index]
    raise LogError(
        f"{where}: expected the robot's joints {list(robot_names)} (in any order), found "
        f"{log_names}; no match for {missing}"
    )


LIMITS = {"time": 9.2e9, "position": 1e4, "velocity": 1e4, "effort": 1e6}
"""Largest magnitude of a sample's values: time [s] (Rerun's nanosecond timeline; epoch
seconds fit, epoch milliseconds or nanoseconds need their unit), position [rad], velocity
[rad/s], effort [N m] (beyond any arm: a unit or scale error)."""
_UNITS = {"time": "s", "position": "rad", "velocity": "rad/s", "effort": "N m"}


class SampleChecker:
    """Rejects NaN samples, values beyond :data:`LIMITS` and time that goes backwards,
    across the chunks of one log."""

    def __init__(self, where: str):
        self.where = where
        self.count = 0  # samples checked so far
        self.t_last = -np.inf  # [s]

    def check(self, chunk: Chunk) -> Chunk:
        arrays = {"time": chunk.t[:, None], "position": chunk.q, "effort": chunk.effort}
        if chunk.qd is not None:
            arrays["velocity"] = chunk.qd
        for what, a in arrays.items():
            bad = ~np.all(np.isfinite(a), axis=1)
            if np.any(bad):
                k = int(np.flatnonzero(bad)[0])
                raise LogError(
                    f"{self.where}: sample {self.count + k} (t = {float(chunk.t[k]):.6g} s): "
                    f"expected finite {what} values, found {a[k].tolist()}"
                )
            big = np.any(np.abs(a) > LIMITS[what], axis=1)
            if np.any(big):
                k = int(np.flatnonzero(big)[0])
                hint = (" (epoch milliseconds or nanoseconds? give the time unit: --time-unit)"
                        if what == "time" else " (a unit or scale error?)")
                raise LogError(
                    f"{self.where}: sample {self.count + k}: expected |{what}| <= "
                    f"{LIMITS[what]:g} {_UNITS[what]}, found {_short(a[k])}{hint}"
                )
        t = np.concatenate([[self.t_last], chunk.t])
        back = np.flatnonzero(np.diff(t) < 0)
        if len(back):
            k = int(back[0])
            raise LogError(
                f"{self.where}: sample {self.count + k}: expected time not to go backwards, "
                f"found t = {float(t[k + 1]):.6g} s after t = {float(t[k]):.6g} s"
            )
        self.count += len(chunk)
        if len(chunk):
            self.t_last = float(chunk.t[-1])
        return chunk


def _short(values: np.ndarray) -> str:
    """A sample's values for a message: ``[1e+300, 0.5]``, at most 8 of them."""
    v = [f"{x:.6g}" for x in np.asarray(values).tolist()[:8]]
    return "[" + ", ".join(v) + (", ...]" if len(values) > 8 else "]")


def stack_rows(rows: list, nq: int) -> Chunk:
    """A Chunk from rows of (t, q, qd or None, effort); qd is None unless every row has it."""
    has_qd = all(r[2] is not None for r in rows)
    t = np.array([r[0] for r in rows], dtype=float)
    q = np.array([r[1] for r in rows], dtype=float).reshape(len(rows), nq)
    qd = np.array([r[2] for r in rows], dtype=float).reshape(len(rows), nq) if has_qd else None
    effort = np.array([r[3] for r in rows], dtype=float).reshape(len(rows), nq)
    return Chunk(t=t, q=q, qd=qd, effort=effort)


def chunked(rows: Iterator, nq: int, checker: SampleChecker) -> Iterator[Chunk]:
    """Group an iterator of (t, q, qd, effort) rows into checked chunks of :data:`CHUNK`."""
    buf: list = []
    for row in rows:
        buf.append(row)
        if len(buf) >= CHUNK:
            yield checker.check(stack_rows(buf, nq))
            buf = []
    if buf:
        yield checker.check(stack_rows(buf, nq))


class atomic_output:  # noqa: N801 (a context manager used like a function)
    """Write ``path`` through a temporary file beside it, renamed into place on success and
    removed on any error, so that a failed analysis leaves no half-written output.

    ``with atomic_output(path) as tmp: write(tmp)``.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)
