"""The log replay mode: any log the analysis reads (``--log FILE``, :mod:`app.live.logmode`),
sample by sample on a timeline, tared as ``torque-contact analyze`` tares it. Nothing is
known but the log: the logged pose, the tared tau_ext, the noise level of ``--noise-std``.
The timeline plays at the log's own rate times a speed, or stands still; seeking or stepping
back starts tracking over."""

from __future__ import annotations

import numpy as np

from app.live import controls as C
from app.live.logmode import LogTimeline, contact_spans
from app.live.modes.base import (
    CONTACT_KEYS,
    POSE_KEYS,
    Frame,
    Mode,
    ModeContext,
    estimator_options,
    finite,
)
from app.live.records import LogInfo, Settings
from estimator.options import real_torques

__all__ = ["LogReplayMode"]


class LogReplayMode(Mode):
    """A log on a timeline (:attr:`timeline`, None until one is loaded): the frame of the
    sample at :attr:`index`."""

    name = "log"
    label = "Log replay"
    ignored = CONTACT_KEYS | POSE_KEYS | {C.NOISE_ON.key, C.SNR.key}
    """The contact and the pose are the log's; so is the noise (``--noise-std``)."""
    keys = C.LOG_KEYS
    starts = C.LOG_KEYS
    started_event = "log_started"
    stopped_event = "log_stopped"

    def __init__(self, ctx: ModeContext, timeline: LogTimeline | None = None):
        super().__init__(ctx)
        self.timeline: LogTimeline | None = None
        """The log's samples (None: no log loaded)."""
        self.load(timeline)

    def load(self, timeline: LogTimeline | None) -> None:
        """Put ``timeline`` on the timeline, at its start, paused."""
        self.timeline = timeline
        self.index = 0
        """Position on the timeline, 0..len(timeline) - 1."""
        self.playing = False
        self.speed = 1.0
        """[x real time] Play speed, in :data:`app.live.controls.LOG_SPEED_RANGE`."""
        self._anchor: tuple[float, float] | None = None  # (wall time, log time) of play start
        self._restart = True
        self._contacts = () if timeline is None else contact_spans(timeline, self.ctx.robot.nv)

    @property
    def q(self) -> np.ndarray:
        return np.array(self.timeline.q[self.index])  # the logged pose, as logged

    @property
    def animating(self) -> bool:
        return self.active and self.playing

    def unavailable(self) -> str:
        if self.timeline is None:
            return "log replay: no log loaded (start the app with --log FILE --robot ROBOT)"
        return ""

    def enter(self, now: float, settings: Settings) -> Settings:
        """Show the log at its timeline position (tracking starts over).

        Raises:
            ValueError: no log was given.
        """
        why = self.unavailable()
        if why:
            raise ValueError(why)
        self.seek(self.index)
        return settings

    def exit(self) -> None:
        self.play(False)

    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """The timeline's inputs: ``"log_seek"`` (a timeline position), ``"log_time"``
        (a log time [s]: the sample nearest it), ``"log_step"``
        (+-n samples; pauses), ``"log_play"`` (True: play, False: pause), ``"log_speed"``
        [x real time]; the first one rejected stops the rest.

        Raises:
            ValueError: no log loaded.
        """
        why = self.unavailable()
        if why:
            raise ValueError(why)
        try:
            if "log_speed" in changes:
                self.set_speed(finite(changes["log_speed"], "log speed"))
            if "log_seek" in changes:
                self.seek(changes["log_seek"])
            if "log_time" in changes:
                self.seek_time(changes["log_time"])
            if changes.get("log_step"):
                self.step(int(changes["log_step"]))
            if "log_play" in changes:
                self.play(bool(changes["log_play"]))
        except (TypeError, ValueError) as exc:
            return [str(exc)]
        return []

    # ------------------------------------------------------------------ timeline
    def seek(self, index) -> None:
        """Go to timeline position ``index`` (clamped); tracking starts over.

        Raises:
            ValueError: not an integer.
        """
        if isinstance(index, bool) or not isinstance(index, (int, float, np.integer)):
            raise ValueError(f"log position: expected a sample index, got {index!r}")
        if not np.isfinite(index):
            raise ValueError(f"log position: expected a finite sample index, got {index!r}")
        new = int(np.clip(round(index), 0, len(self.timeline) - 1))
        if new != self.index + 1:  # anything but the next sample breaks tracking
            self._restart = True
        self.index = new
        self._anchor = None

    def seek_time(self, t) -> None:
        """Go to the sample nearest log time ``t`` [s] (clamped to the log's span).

        Raises:
            ValueError: not a finite number.
        """
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise ValueError(f"log time: expected a number of seconds, got {t!r}")
        if not np.isfinite(t):
            raise ValueError(f"log time: expected a finite number of seconds, got {t!r}")
        times = self.timeline.t
        if len(times) == 1:
            self.seek(0)
            return
        k = int(np.clip(np.searchsorted(times, float(t)), 1, len(times) - 1))
        self.seek(k if abs(times[k] - t) < abs(times[k - 1] - t) else k - 1)

    def step(self, delta: int) -> None:
        """``delta`` samples forward (negative: back); pauses."""
        self.playing = False
        self.seek(self.index + int(delta))

    def play(self, on: bool) -> None:
        """Play from the current position (from the start when at the end) or pause."""
        if on and self.index >= len(self.timeline) - 1:
            self.seek(0)
        self.playing = bool(on)
        self._anchor = None

    def set_speed(self, speed: float) -> None:
        lo, hi = C.LOG_SPEED_RANGE
        self.speed = float(np.clip(speed, lo, hi))
        self._anchor = None

    def _advance(self, now: float) -> None:
        """While playing: the sample at log time ``anchor + (now - wall anchor) x speed``."""
        if not self.playing:
            return
        t = self.timeline.t
        if self._anchor is None:
            self._anchor = (now, float(t[self.index]))
            return
        wall, t0 = self._anchor
        target = t0 + (now - wall) * self.speed
        new = int(np.searchsorted(t, target, side="right")) - 1
        new = min(max(new, self.index), len(t) - 1)
        if new == len(t) - 1:
            self.playing = False
        self.index = new

    # ------------------------------------------------------------------ frames
    def info(self) -> LogInfo:
        tl, i = self.timeline, self.index
        return LogInfo(
            label=tl.label, index=i, count=len(tl), sample=i * tl.stride, samples=tl.samples,
            time=float(tl.t[i]), span=(float(tl.t[0]), float(tl.t[-1])), playing=self.playing,
            speed=self.speed, effort=tl.effort, tare=tl.tare, touched=tl.touched,
            noise_source=tl.noise_source, settling=bool(tl.t[i] < tl.t[0] + tl.settle),
            contacts=self._contacts,
        )

    def frame(self, settings: Settings, now: float) -> Frame:
        self._advance(now)
        tl, i = self.timeline, self.index
        tau = np.array(tl.tau[i])
        restart, self._restart = self._restart, False
        sigma = tl.options.noise_std
        return Frame(
            mode=self.name, q=np.array(tl.q[i]), tau_true=tau.copy(), tau=tau, sigma=sigma,
            noise_on=True,  # the log's own noise, as --noise-std states it
            options=estimator_options(settings, sigma, min_torque=tl.options.min_torque,
                                      onset_sigmas=tl.options.onset_sigmas,
                                      **_real_torques_extra(settings.force_model)),
            time=float(tl.t[i]), restart=restart, log=self.info(),
        )


def _real_torques_extra(force_model: str) -> dict:
    """The real-torques options of that force model (``estimator.options.real_torques``), as
    ``torque-contact analyze`` uses them, less the force model (the Estimator tab's)."""
    return {k: v for k, v in real_torques(force_model).items() if k != "force_model"}
