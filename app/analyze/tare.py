r"""Tare: the bias a real tau_ext carries with nothing touching, removed from rest windows.

A real robot's external torque estimate has configuration-dependent offsets at rest
(franka_ros issue 404: up to ~0.8 N m per joint on a Panda). The bias is the mean torque
over a rest window; each sample gets the bias of the latest rest window that starts at or
before it (the first window's before that), so a new pose's offset is taken up at the
next rest.

Rest windows are given as times, or found (:class:`RestFinder`): the log is cut into
windows of ``window`` seconds; a window is at rest when the arm is still (every joint's
position range below ``still_tol``), quiet (every sample within the detection threshold
of the window's mean torque) and level (cut into parts of about 50 samples, at most 10:
the mean of its last part within half the threshold of its first's, "drift", and no two
neighbouring parts' means further apart than that, "jump"), and, when the arm has not moved
since the last rest window, its mean is within the threshold of that window's (a steady push
on a still arm is not a rest). A window ends at a gap in the log (a sample interval over a
tenth of the window; the samples before it, at least MIN_GAP_SAMPLES, judged alone: a log
of blocks, such as the Franka extract's rest and touch rows). Adjacent rest windows merge.
Each window used says why it was taken (:attr:`RestWindow.why`), and the still windows
refused say why not (:attr:`Tare.refused`). With the momentum observer (effort "measured") the first
``settle`` seconds are left out: the observer starts from zero and reaches tau_ext through
a lag of 1 / gain (:data:`SETTLE_TIME_CONSTANTS` of them). Limit: a steady push that starts
before the arm is still and lasts a whole window after it stops moving, with no rest before
it, is taken as rest; give the times then.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .logs import LogError

__all__ = ["SETTLE_TIME_CONSTANTS", "RestFinder", "RestWindow", "Tare", "given_windows",
           "level_of"]

SETTLE_TIME_CONSTANTS = 5.0
"""The momentum observer has settled after this many time constants 1 / gain (the start's
error down to exp(-5) = 0.7 %): the tare and the detection wait that long."""
LEVEL_FRACTION = 0.5
"""A window's level may drift or jump by at most this fraction of the detection threshold."""
REFUSED_KEPT = 50
"""Refused windows kept for the summary (the first ones)."""
GAP_FRACTION = 0.1
"""A sample interval longer than this fraction of the window is a gap in the log: the window
ends there (what happened in the gap is not known)."""
MIN_GAP_SAMPLES = 8
"""Samples a window cut short by a gap needs to be judged (the mean of 8: sigma / 2.8)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class RestWindow:
    """A stretch of the log at rest and the torque bias measured over it."""

    t_start: float
    """[s] First sample's time."""
    t_end: float
    """[s] Last sample's time."""
    bias: np.ndarray
    """[N m] (nv,) Mean torque over the window."""
    samples: int
    """Samples averaged."""
    found: str
    """"given" (from the command line) or "auto" (found at rest)."""
    why: str = ""
    """Why it was taken: still, quiet and level, with the figures ("" unknown)."""
    noise: float = field(default=float("nan"), repr=False)
    """[N m] RMS of |tau - bias| over its samples: the rest residual's norm after the tare
    (the largest of its merged parts'; nan: not measured, under MIN_GAP_SAMPLES samples)."""
    level: float = field(default=float("nan"), repr=False)
    """[N m] Its drift or jump (:func:`level_of`), the larger (of its merged parts'; nan: not
    measured)."""

    @property
    def measured(self) -> bool:
        """Whether the window measured its residual's noise and level."""
        return bool(np.isfinite(self.noise) and np.isfinite(self.level))

    def line(self) -> str:
        why = f": {self.why}" if self.why else ""
        return (f"{self.t_start:.3f}-{self.t_end:.3f} s ({self.found}, {self.samples} samples, "
                f"|bias| = {np.linalg.norm(self.bias):.3f} N m){why}")


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Tare:
    """The rest windows of one log, and the bias they give each sample."""

    windows: tuple[RestWindow, ...]
    """In time order; empty: no tare (zero bias)."""
    refused: tuple[str, ...] = ()
    """Windows refused while the arm was still (or the observer settled), each "t0-t1 s:
    why", the first REFUSED_KEPT of them."""

    def bias(self, t: np.ndarray, nv: int) -> np.ndarray:
        """[N m] (n, nv) The bias at each time t [s] (n,)."""
        if not self.windows:
            return np.zeros((len(t), nv))
        starts = np.array([w.t_start for w in self.windows])
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.windows) - 1)
        return np.array([w.bias for w in self.windows])[k]


class _Sums:
    """Running sums of the torque over samples (one window)."""

    def __init__(self, nv: int):
        self.n, self.sum, self.t0, self.t1 = 0, np.zeros(nv), np.inf, -np.inf

    def add(self, t: np.ndarray, tau: np.ndarray) -> None:
        if len(t):
            self.n += len(t)
            self.sum += tau.sum(axis=0)
            self.t0, self.t1 = min(self.t0, float(t[0])), max(self.t1, float(t[-1]))

    def window(self, found: str, why: str = "", noise: float = float("nan"),
               level: float = float("nan")) -> RestWindow:
        return RestWindow(self.t0, self.t1, self.sum / self.n, self.n, found, why, noise, level)


def residual_of(tau: np.ndarray) -> tuple[float, float]:
    """(noise, level) [N m] of a window's torques (n, nv): the RMS of |tau - mean| and the
    larger of its drift and jump (:func:`level_of`); (nan, nan) under MIN_GAP_SAMPLES."""
    if len(tau) < MIN_GAP_SAMPLES:
        return float("nan"), float("nan")
    noise = float(np.sqrt(np.mean(np.sum(np.square(tau - tau.mean(axis=0)), axis=1))))
    return noise, max(level_of(tau))


def level_of(tau: np.ndarray) -> tuple[float, float]:
    """(drift, jump) [N m] of a window's torques (n, nv): the distance between the means of
    its last and first parts, and the largest between neighbouring parts' means (parts of
    about 50 samples, at most 10, at least 2; (0, 0) below 4 samples)."""
    n = len(tau)
    if n < 4:
        return 0.0, 0.0
    parts = max(2, min(10, n // 50))
    means = np.array([p.mean(axis=0) for p in np.array_split(tau, parts)])
    steps = np.linalg.norm(np.diff(means, axis=0), axis=1)
    return float(np.linalg.norm(means[-1] - means[0])), float(steps.max())


def given_windows(spans, stream, nv: int, settle: float = 0.0) -> Tare:
    """The Tare of given (t_start, t_end) spans [s], averaged over ``stream``'s chunks of
    (t, q, tau), leaving out the observer's first ``settle`` [s]. Raises LogError for a span
    without samples (after the settling)."""
    sums = [_Sums(nv) for _ in spans]
    taus: list[list[np.ndarray]] = [[] for _ in spans]
    t_lo, t_hi = np.inf, -np.inf
    for t, _, tau in stream:
        if len(t):
            t_lo, t_hi = min(t_lo, float(t[0])), max(t_hi, float(t[-1]))
        for (a, b), s, kept in zip(spans, sums, taus, strict=True):
            m = (t >= max(a, t_lo + settle)) & (t <= b)
            s.add(t[m], tau[m])
            kept.append(tau[m])
    for (a, b), s in zip(spans, sums, strict=True):
        if s.n == 0:
            after = f" after the observer settles ({settle:.3f} s)" if settle else ""
            raise LogError(f"rest window {a}-{b} s: expected samples in it{after}, found none "
                           f"(the log spans {t_lo:.3f}-{t_hi:.3f} s)")
    why = (f"given; the observer's first {settle:.3f} s left out (it settles)"
           if settle else "given")
    windows = (s.window("given", why, *residual_of(np.concatenate(kept)))
               for s, kept in zip(sums, taus, strict=True))
    return Tare(tuple(sorted(windows, key=lambda w: w.t_start)))


class RestFinder:
    """Finds rest windows in a stream of (t, q, tau) chunks; see the module docstring.

    Args:
        nv: joints.
        threshold: [N m] the detection threshold (the estimator's onset level).
        window: [s] window length.
        still_tol: [rad] largest position range of a still joint within a window.
        settle: [s] the first samples left out (the momentum observer settling; 0: none).
        measured: (noise, level) [N m] of a rest window -> the onset it measures
            (:func:`app.analyze.onset.measured_on`), or None. Given, a window at the pose of
            the last rest is judged against that rest's measured onset where it is lower than
            ``threshold`` (a weak push on a still arm is no rest: it would be tared away).
    """

    def __init__(self, nv: int, threshold: float, window: float = 0.5, still_tol: float = 2e-3,
                 settle: float = 0.0, measured: Callable[[float, float], float] | None = None):
        if not (window > 0 and still_tol > 0 and threshold > 0 and settle >= 0):
            raise LogError(f"tare: expected window, still_tol, threshold > 0 and settle >= 0, "
                           f"got {window}, {still_tol}, {threshold}, {settle}")
        self.nv, self.threshold, self.window, self.still_tol = nv, threshold, window, still_tol
        self.settle = float(settle)
        self._buf: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._rest: list[list] = []  # [sums, q, t_end, why, noise, level]
        self._q_last_rest: np.ndarray | None = None
        self._bias_last: np.ndarray | None = None
        self._t_first: float | None = None
        self.measured = measured
        self._on_last: float | None = None  # [N m] measured at the last rest (None: not)
        self.refused: list[str] = []

    def feed(self, t: np.ndarray, q: np.ndarray, tau: np.ndarray) -> None:
        for k in range(len(t)):
            tk = float(t[k])
            if self._t_first is None:
                self._t_first = tk
                if self.settle > 0:
                    self._refuse(tk, tk + self.settle, "the observer settles (5 / gain)")
            if tk < self._t_first + self.settle:
                continue
            if self._buf and tk - self._buf[-1][0] > GAP_FRACTION * self.window:
                self._gap(tk)  # the log has a gap: no window spans it
            elif self._buf and tk - self._buf[0][0] >= self.window:
                self._close()
            self._buf.append((tk, q[k], tau[k]))

    def _gap(self, t_next: float) -> None:
        """A gap in the log before ``t_next``: the samples before it are judged as a window
        of their own when there are MIN_GAP_SAMPLES of them."""
        if len(self._buf) >= MIN_GAP_SAMPLES:
            self._close()
            return
        t0, t1 = self._buf[0][0], self._buf[-1][0]
        self._buf = []
        self._refuse(t0, t1, f"too few samples before a gap in the log (to {t_next:.3f} s)")

    def _refuse(self, t0: float, t1: float, why: str) -> None:
        if len(self.refused) < REFUSED_KEPT:
            self.refused.append(f"{t0:.3f}-{t1:.3f} s: {why}")

    def _close(self) -> None:
        t = np.array([b[0] for b in self._buf])
        q = np.array([b[1] for b in self._buf])
        tau = np.array([b[2] for b in self._buf])
        self._buf = []
        mean = tau.mean(axis=0)
        q_range = float(np.max(q.max(axis=0) - q.min(axis=0)))
        if not q_range < self.still_tol:
            return  # the arm moves: not said (most of a moving log)
        q_mean = q.mean(axis=0)
        same_pose = (self._q_last_rest is not None
                     and np.max(np.abs(q_mean - self._q_last_rest)) < self.still_tol)
        thr = self.threshold  # at the pose of the last rest: the onset it measured, if lower
        if same_pose and self._on_last is not None:
            thr = min(thr, self._on_last)
        spread = float(np.max(np.linalg.norm(tau - mean, axis=1)))
        drift, jump = level_of(tau)
        level = LEVEL_FRACTION * thr
        t0, t1 = float(t[0]), float(t[-1])
        if spread > thr:
            return self._refuse(t0, t1, f"not quiet: a sample {spread:.3f} N m off the mean "
                                f"(threshold {thr:.3g} N m)")
        if drift > level or jump > level:
            what = "jumps" if (jump > level and 2 * jump >= drift) else "drifts"
            return self._refuse(t0, t1, f"its level {what}: drift {drift:.3f} N m, jump "
                                f"{jump:.3f} N m (at most {level:.3g} N m)")
        if same_pose and np.linalg.norm(mean - self._bias_last) > thr:
            return self._refuse(t0, t1, f"a steady push on a still arm: |mean - last rest's| = "
                                f"{np.linalg.norm(mean - self._bias_last):.3f} N m")
        why = (f"still ({1e3 * q_range:.2f} mrad), quiet ({spread:.3f} N m), level (drift "
               f"{drift:.3f}, jump {jump:.3f} N m; at most {level:.3g})")
        self._q_last_rest, self._bias_last = q_mean, mean
        noise, lvl = residual_of(tau)
        if self._rest and same_pose and self._rest[-1][2] >= t[0] - 1.5 * self.window:
            last = self._rest[-1]  # continues the last rest window
            last[0].add(t, tau)
            last[1:3] = q_mean, float(t[-1])
            last[4:6] = np.fmax(last[4], noise), np.fmax(last[5], lvl)
        else:
            sums = _Sums(self.nv)
            sums.add(t, tau)
            self._rest.append([sums, q_mean, float(t[-1]), why, noise, lvl])
        on = self.measured(*self._rest[-1][4:6]) if self.measured else math.nan
        self._on_last = on if math.isfinite(on) else None
        return None

    def tare(self) -> Tare:
        """The windows found (the last, unfinished window is judged too), and those refused."""
        if self._buf and self._buf[-1][0] - self._buf[0][0] >= 0.5 * self.window:
            self._close()
        return Tare(tuple(s.window("auto", why, float(nz), float(lv))
                          for s, _, _, why, nz, lv in self._rest),
                    tuple(self.refused))
