"""The live mode: a running robot's ROS 2 topics (``--live``), as the watch estimates them.

:class:`app.live.livefeed.LiveFeed` runs ``torque-contact watch``'s pipeline on a thread
(pairing, tare, observer, estimator, skipping with a count when it cannot keep up) into a
ring buffer of the last minutes; this mode shows its newest entry: the arm in the sample's
pose, the tared tau_ext, the watch's estimate (``recorded``: the session does not estimate
again, so the browser shows what the watch found). *Pause live* holds the sample shown
while the buffer fills on; the *Seconds back* slider scrubs back over the buffered window
from the moment of the pause (moving it pauses); *Follow live* comes back to the newest.
The frame's :class:`~app.live.records.LiveInfo` carries the counts (skipped, not kept,
lost, rejected, restarts, stalls) and the scrolling timeline of |tau_ext| and |F|.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from app.live import controls as C
from app.live.modes.base import (
    CONTACT_KEYS,
    POSE_KEYS,
    SETTINGS_KEYS,
    Frame,
    Mode,
    ModeContext,
    finite,
)
from app.live.records import LiveInfo, Settings

if TYPE_CHECKING:  # app.live.livefeed needs cyclonedds: only a --live session imports it
    from app.live.livefeed import LiveEntry, LiveFeed

__all__ = ["LIVE_BACK", "LIVE_KEYS", "LIVE_PAUSE", "MAX_WINDOW", "TIMELINE_SECONDS", "LiveMode"]

LIVE_PAUSE = C.register(C.Control("live_pause", "Pause live", C.BUTTON))
"""True: hold the sample shown (the buffer fills on); False: follow the newest again. The
panel's button toggles (its label says which)."""
MAX_WINDOW = 600.0
"""[s] The longest buffer a live view scrubs over (``--live-window``)."""
LIVE_BACK = C.register(C.Control("live_back", "Seconds back", C.SLIDER, 0.0, MAX_WINDOW, 0.1))
"""[s] Scrub: the sample that arrived this long before the pause (moving it pauses; the
panel sets ``hi`` to the buffer's window)."""
LIVE_KEYS = frozenset({LIVE_PAUSE.key, LIVE_BACK.key})
TIMELINE_SECONDS = 10.0
"""[s] The scrolling timeline's width, up to the sample shown."""
TIMELINE_POINTS = 400
"""Points of the timeline at most (evenly thinned)."""


class LiveMode(Mode):
    """The live source's buffer (:attr:`feed`, None without ``--live``): the newest entry,
    or, paused, the one :attr:`back` seconds before the pause."""

    name = "live"
    label = "Live (ROS 2)"
    ignored = CONTACT_KEYS | POSE_KEYS | SETTINGS_KEYS | {C.NOISE_ON.key, C.SNR.key}
    """The pose and the torques are the robot's; the estimate is the watch's (its options:
    the command line's)."""
    keys = LIVE_KEYS
    starts = LIVE_KEYS
    started_event = "live_started"
    stopped_event = "live_stopped"

    def __init__(self, ctx: ModeContext, feed: LiveFeed | None = None):
        super().__init__(ctx)
        self.feed = feed
        self.following = True
        self.back = 0.0
        """[s] Scrub position before the pause (0 while following)."""
        self._anchor: float | None = None  # [s, monotonic] arrival time at the pause
        self._shown: LiveEntry | None = None

    def attach(self, feed: LiveFeed) -> None:
        """Show ``feed`` (following its newest entry)."""
        self.feed = feed
        self.reset()

    @property
    def q(self) -> np.ndarray:
        e = self._shown
        return np.array(e.q) if e is not None else self.ctx.home.copy()

    @property
    def animating(self) -> bool:
        return self.active  # new samples (or, paused, new counts) without input

    def unavailable(self) -> str:
        if self.feed is None:
            return "live: no live source (start the app with --live --robot ROBOT)"
        return ""

    def enter(self, now: float, settings: Settings) -> Settings:
        why = self.unavailable()
        if why:
            raise ValueError(why)
        return settings

    def reset(self) -> None:
        self.following, self.back, self._anchor = True, 0.0, None

    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """``"live_pause"`` (True: pause, False: follow the newest), ``"live_back"`` [s]
        (scrub; pauses).

        Raises:
            ValueError: no live source.
        """
        why = self.unavailable()
        if why:
            raise ValueError(why)
        try:
            if "live_back" in changes:
                self.scrub(finite(changes["live_back"], "seconds back"))
            if "live_pause" in changes:
                self.pause(bool(changes["live_pause"]))
        except (TypeError, ValueError) as exc:
            return [str(exc)]
        return []

    def pause(self, on: bool) -> None:
        """Hold the sample shown (True) or follow the newest again (False)."""
        if on and self.following:
            latest = self.feed.latest()
            self._anchor = latest.arrived if latest is not None else self.feed.now()
            self.back = 0.0
        self.following = not on
        if not on:
            self.back, self._anchor = 0.0, None

    def scrub(self, back: float) -> None:
        """Show the entry that arrived ``back`` seconds before the pause (pauses first;
        clamped to the buffered span)."""
        if self.following:
            self.pause(True)
        self.back = float(np.clip(back, 0.0, self._span()))

    def _span(self) -> float:
        entries = self.feed.oldest_and_latest()
        if entries is None:
            return 0.0
        oldest, latest = entries
        end = self._anchor if self._anchor is not None else latest.arrived
        return max(0.0, end - oldest.arrived)

    # ------------------------------------------------------------------ frames
    def shown(self) -> LiveEntry | None:
        """The entry to show now: the newest, or paused, the one scrubbed to."""
        feed = self.feed
        return feed.latest() if self.following else feed.at(self._anchor - self.back)

    def info(self, e: LiveEntry | None = None) -> LiveInfo:
        """Where the view stands, showing ``e`` (default: :meth:`shown`)."""
        e = self.shown() if e is None else e
        return LiveInfo(
            label=self.feed.label, following=self.following, back=self.back,
            span=self._span(), time=None if e is None else e.t,
            step=-1 if e is None else e.step, event="" if e is None else e.event,
            counts=self.feed.counts(), timeline=self._timeline(e),
            lag=None if e is None else time.time() - e.wall,
            stamp_lag=None if e is None else e.wall - e.t, window=self.feed.window,
        )

    def frame(self, settings: Settings, now: float) -> Frame:
        feed = self.feed
        e = self._shown = self.shown()
        if e is None:
            q, tau = self.ctx.home.copy(), np.zeros(self.ctx.robot.nv)
        else:
            q, tau = np.array(e.q), np.array(e.tau)
        return Frame(
            mode=self.name, q=q, tau_true=tau.copy(), tau=tau, sigma=feed.options.noise_std,
            noise_on=True, options=feed.options, time=0.0 if e is None else e.t,
            recorded=True, estimate=None if e is None else e.estimate, live=self.info(e),
        )

    def _timeline(self, e: LiveEntry | None):
        """(t before the sample shown [s], |tau_ext| [N m], |F| [N]) over the last
        :data:`TIMELINE_SECONDS` up to ``e``."""
        if e is None:
            z = np.zeros(0)
            return z, z, z
        recent = self.feed.recent(e.arrived, TIMELINE_SECONDS)
        step = max(1, len(recent) // TIMELINE_POINTS)
        pts = recent[::-1][::step][::-1]  # thinned, the sample shown always the last
        t = np.array([p.arrived - e.arrived for p in pts])
        tau = np.array([float(np.linalg.norm(p.tau)) for p in pts])
        f = np.array([p.estimate.amplitude if p.estimate is not None else 0.0 for p in pts])
        return t, tau, f
