"""The log replay: any log the analysis reads, sample by sample on a timeline.

:func:`load_timeline` reads a log through :mod:`app.analyze` (CSV, rosbag2 sqlite3 / MCAP,
plain MCAP), turns its efforts into tau_ext and removes the tare exactly as
``torque-contact analyze`` does (:func:`app.analyze.pipeline.tare_of`, then
``tau - tare.bias(t)``), and keeps the samples in memory, at most ``max_samples`` of them
(a longer log keeps every ``stride``-th sample, so memory stays bounded on any length).

:class:`app.live.modes.LogReplayMode` plays a timeline: each frame is the sample at the
timeline's position (the logged pose, the tared tau_ext, the noise level of
``--noise-std``); :class:`app.live.pipeline.Pipeline` estimates it like any other frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from app.analyze.logs import LogError
from app.analyze.onset import onset_of
from app.analyze.pipeline import (
    AnalysisOptions,
    check_options,
    detecting,
    effort_of,
    no_rest_note,
    tare_of,
    tau_ext_stream,
)
from app.analyze.source import LogSource
from estimator import ContactDetector, DetectionThresholds, RobotModel

__all__ = ["MAX_SAMPLES", "LogTimeline", "franka_timeline", "load_timeline"]

MAX_SAMPLES = 500_000
"""Samples a timeline keeps at most (about 60 MB for a 7-joint arm)."""


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class LogTimeline:
    """A log's samples, tared, as the replay plays them (arrays read-only)."""

    label: str
    """The log's name."""
    t: np.ndarray
    """[s] (n,) Log time of each sample, non-decreasing."""
    q: np.ndarray
    """[rad] (n, nq) Logged configuration."""
    tau: np.ndarray
    """[N m] (n, nv) tau_ext after the tare (what the estimator gets)."""
    stride: int
    """Every ``stride``-th sample of the log is kept (1: all)."""
    samples: int
    """Samples in the log."""
    effort: str
    """"external" or "measured" (tau_ext by the momentum observer)."""
    tare: str
    """The rest windows used, one line ("none": no tare)."""
    options: AnalysisOptions
    """How the log was read and what the estimator is told (noise_std, min_torque)."""
    touched: str = ""
    """MJCF body the log says was touched (a Franka touch's label); "": not known."""
    noise_source: str = "--noise-std"
    """Where ``options.noise_std`` comes from (the command line, or measured at rest)."""
    settle: float = 0.0
    """[s] The observer's settling from the log's start (effort "measured"): no detection
    before ``t[0] + settle``, as in ``torque-contact analyze``."""

    def __len__(self) -> int:
        return len(self.t)


def load_timeline(source: LogSource, opts: AnalysisOptions, robot: RobotModel,
                  max_samples: int = MAX_SAMPLES) -> LogTimeline:
    """Read ``source`` for the replay on ``robot``: tau_ext (the effort, or the observer's for
    effort "measured"), tared as ``opts`` says, at most ``max_samples`` kept.

    Raises:
        LogError: a bad log or option (the message says what was expected and found), or a
            log without samples.
    """
    check_options(opts)
    if max_samples < 2:
        raise LogError(f"max_samples: expected >= 2, got {max_samples}")
    effort = effort_of(source, robot, opts)
    tare = tare_of(source, robot, effort, opts)
    ts, qs, taus = [], [], []
    stride, seen = 1, 0
    for t, q, tau_raw in tau_ext_stream(source, robot, effort, opts.observer_gain):
        keep = (seen + np.arange(len(t))) % stride == 0
        seen += len(t)
        ts.append(t[keep])
        qs.append(q[keep])
        taus.append((tau_raw - tare.bias(t, robot.nv))[keep])
        while sum(len(x) for x in ts) > max_samples:  # keep every other one from now on
            ts, qs, taus = ([np.concatenate(x)[::2]] for x in (ts, qs, taus))
            stride *= 2
    if seen == 0:
        raise LogError(f"{source.label}: expected samples, found none")
    line = ("; ".join(w.line() for w in tare.windows) if tare.windows
            else f"NONE: {no_rest_note(tare, opts, robot)}" if opts.tare != "none" else "none")
    return LogTimeline(
        label=source.label, t=_frozen(np.concatenate(ts)), q=_frozen(np.concatenate(qs)),
        tau=_frozen(np.concatenate(taus)), stride=stride, samples=seen, effort=effort,
        tare=line, settle=opts.settle(effort),
        options=detecting(opts, onset_of(tare, opts.unmeasured_onset(robot),
                                         opts.min_torque, opts.onset)),  # as analyze's
    )


def franka_timeline(robot: RobotModel, index: int, data=None) -> LogTimeline:
    """Touch ``index`` of the Franka extract (order of :func:`app.franka.data.load_touches`)
    as a log: its rows through the adapter (:func:`app.analyze.franka.franka_logs`), tared
    from its rest rows, the estimator told the noise of one tared row.

    Raises:
        LogError: the data is missing or malformed, or ``index`` is not a touch.
    """
    from app.analyze.franka import franka_logs
    from app.franka.data import FrankaDataError, load_touches
    from app.franka.estimates import rest_noise_of_row

    logs = franka_logs(data)
    if not 0 <= index < len(logs):
        raise LogError(f"Franka touch: expected an index 0..{len(logs) - 1}, got {index}")
    lg = logs[index]
    try:
        touch = load_touches(data)[index]
        sigma = rest_noise_of_row(touch)
    except FrankaDataError as exc:
        raise LogError(str(exc)) from exc
    tl = load_timeline(lg.source, lg.options(noise_std=sigma), robot)
    return replace(tl, touched=f"panda_link{lg.link}", noise_source="measured at rest")


def contact_spans(timeline: LogTimeline, nv: int) -> tuple[tuple[int, int, float, float], ...]:
    """(first, last position, start [s], end [s]) of each stretch of ``timeline`` that the
    estimator's detector (:class:`estimator.ContactDetector`, with the thresholds
    :meth:`estimator.DetectionThresholds.from_noise` gives the log's noise_std and
    min_torque on ``nv`` joints, as the replay's estimator has them) calls a contact, the
    samples fed in order from the start."""
    opts = timeline.options
    det = ContactDetector(DetectionThresholds.from_noise(nv, opts.noise_std, opts.min_torque,
                                                         opts.onset_sigmas))
    out, start = [], None
    norms = np.linalg.norm(np.asarray(timeline.tau, dtype=float), axis=1)
    for i, n in enumerate(norms):
        if det.update(float(n)) and start is None:
            start = i
        elif not det.active and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(norms) - 1))
    t = timeline.t
    return tuple((a, b, float(t[a]), float(t[b])) for a, b in out)
