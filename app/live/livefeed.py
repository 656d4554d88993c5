r"""The app's live source: ``torque-contact watch`` on a background thread, its estimates in
a bounded ring buffer of the last minutes, for :class:`app.live.modes.LiveMode` to show.

::

    DDS -> app.ros.watch.Watch (pairing, tare, observer, estimator, keeping up)  [thread]
        -> on_step: every estimated sample -> LiveBuffer (the last ``window`` seconds)
    the app's loop -> LiveMode.frame(): the newest entry (or the paused / scrubbed one)

The estimates are the watch's own (the analyzer's code): what the browser shows equals
``torque-contact analyze`` on the same samples written as a log (tests/test_app_live.py).
The watch skips samples when the estimator cannot keep up and counts them; the buffer keeps
at most ``keep_rate`` entries a second (onsets and releases always), and counts those it
did not keep: :class:`LiveCounts` says both, and the panel shows them.

Memory is bounded: the watch's own bound, plus the entries of the last ``window`` seconds
at ``keep_rate`` (at most ``capacity``; q and tau copied, 2 x nv floats, and an estimate,
~9 KB, while in contact: 180 s x 50 Hz in contact all along is ~80 MB) and the last
:data:`LINES` lines said.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from app.analyze import AnalysisOptions
from app.live.modes.live import MAX_WINDOW
from app.ros.watch import LiveStep, Watch, WatchOptions

__all__ = ["LINES", "LiveCounts", "LiveEntry", "LiveFeed"]

LINES = 6
"""Lines of the watch (tare, stalls, restarts, rate changes, behind) the panel keeps."""
_KEPT_EVENTS = ("onset", "release")


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class LiveEntry(LiveStep):
    """One estimated sample in the buffer: the watch's LiveStep (its own copies of q and tau)
    and where the buffer keeps it."""

    index: int
    """Its place in the buffer's stream (0, 1, ...: entries kept so far)."""
    arrived: float
    """[s] ``time.monotonic()`` when it reached the buffer: the scrub axis (a publisher's
    restart sends its stamps back; this never goes back)."""

    @classmethod
    def kept(cls, s: LiveStep, index: int, arrived: float) -> LiveEntry:
        """``s`` as the buffer's entry ``index`` (q and tau copied: the watch reuses its)."""
        return cls(**{f.name: getattr(s, f.name) for f in fields(LiveStep)}
                   | {"q": s.q.copy(), "tau": s.tau.copy()}, index=index, arrived=arrived)


@dataclass(frozen=True)
class LiveCounts:
    """Where the live source stands (counts only grow)."""

    samples: int
    """Paired samples after the tare started."""
    estimated: int
    skipped: int
    """Not estimated: the estimator was behind (the watch's count)."""
    kept: int
    """Entries the buffer took."""
    thinned: int
    """Estimated samples the buffer did not keep (above ``keep_rate``)."""
    lost: int
    """Samples DDS lost in transport."""
    rejected: int
    """Messages dropped as malformed (NaN, other joints...)."""
    restarts: int
    stalls: int
    tared: bool
    """The tare window is complete (before: nothing is estimated)."""
    running: bool
    """The watch's thread runs."""
    lines: tuple[str, ...]
    """The watch's last lines, oldest first."""
    error: str = ""
    """Why the watch stopped ("" while it runs or after a normal stop)."""


class LiveFeed:
    """A watch on a thread and the ring buffer of its estimates (thread-safe reads).

    Args:
        opts: topics, QoS, domain, rest window (``until_idle``, ``out``, ``rerun`` as for
            the watch).
        analysis: the estimation, as ``torque-contact analyze`` takes it.
        window: [s] how far back the buffer keeps entries (the scrub range).
        keep_rate: [Hz] entries a second the buffer keeps at most (None: every one).
        capacity: entries at most, whatever the window.
        say: called with each of the watch's lines (from its thread).
        clock: [s] the arrival clock (monotonic; a test may pass its own).

    Raises:
        LogError, ModelError, ValueError: as :class:`app.ros.watch.Watch` (bad options, a
            robot that does not load, a bad topic or domain id), or a bad window.
    """

    def __init__(self, opts: WatchOptions, analysis: AnalysisOptions, *, window: float = 180.0,
                 keep_rate: float | None = 50.0, capacity: int = 20_000,
                 say: Callable[[str], None] = print,
                 clock: Callable[[], float] = time.monotonic):
        if not (np.isfinite(window) and 0 < window <= MAX_WINDOW):
            raise ValueError(f"live window: expected 0 < S <= {MAX_WINDOW:g} [s], got "
                             f"{window!r}")
        if keep_rate is not None and not (np.isfinite(keep_rate) and keep_rate > 0):
            raise ValueError(f"live keep rate: expected a positive rate [Hz], got {keep_rate!r}")
        if int(capacity) < 2:
            raise ValueError(f"live capacity: expected >= 2 entries, got {capacity!r}")
        self.window, self.keep_rate, self.capacity = float(window), keep_rate, int(capacity)
        self._say, self._clock = say, clock
        self.watch = Watch(opts, analysis, say=self._line, on_step=self._on_step)
        self.robot = self.watch.robot
        self.opts, self.analysis = opts, analysis
        self.options = self.watch.estimator.options
        """The watch's EstimatorOptions (its threshold is what the panel quotes)."""
        topics = opts.topic + (f" + {opts.effort_topic}" if opts.effort_topic else "")
        self.label = f"{topics} (DDS domain {self.watch.feed.domain}, QoS {opts.qos})"
        self._lock = threading.Lock()
        self._ring: deque[LiveEntry] = deque(maxlen=self.capacity)
        self._kept = self._thinned = 0
        self._last_kept = -np.inf
        self._lines: deque[str] = deque(maxlen=LINES)
        self._thread: threading.Thread | None = None
        self._error = ""

    # ------------------------------------------------------------------ the thread
    def start(self) -> LiveFeed:
        """Subscribe and run the watch on a daemon thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="live-watch", daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        try:
            self.watch.run()
        except Exception as exc:  # said once, shown in the panel; the app goes on
            self._error = f"the live source stopped: {type(exc).__name__}: {exc}"
            self._line(self._error)

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the watch and wait for its thread (at most ``timeout`` s)."""
        self.watch.stop()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _line(self, line: str) -> None:
        with self._lock:
            self._lines.append(line)
        self._say(line)

    def _on_step(self, s: LiveStep) -> None:
        now = self._clock()
        keep = (self.keep_rate is None or s.event in _KEPT_EVENTS
                or now - self._last_kept >= 1.0 / self.keep_rate)
        with self._lock:
            if not keep:
                self._thinned += 1
                return
            self._ring.append(LiveEntry.kept(s, self._kept, now))
            self._kept += 1
            self._last_kept = now
            while self._ring and self._ring[0].arrived < now - self.window:
                self._ring.popleft()

    # ------------------------------------------------------------------ reads
    def now(self) -> float:
        """[s] The arrival clock's time now."""
        return self._clock()

    def entries(self) -> list[LiveEntry]:
        """The buffered entries, oldest first (a copy of the list)."""
        with self._lock:
            return list(self._ring)

    def latest(self) -> LiveEntry | None:
        with self._lock:
            return self._ring[-1] if self._ring else None

    def oldest_and_latest(self) -> tuple[LiveEntry, LiveEntry] | None:
        with self._lock:
            return (self._ring[0], self._ring[-1]) if self._ring else None

    def _after(self, arrived: float) -> int:
        """Index of the first buffered entry that arrived after ``arrived`` (lock held)."""
        ring = self._ring
        lo, hi = 0, len(ring)
        while lo < hi:  # bisect on the arrival times (non-decreasing)
            mid = (lo + hi) // 2
            if ring[mid].arrived <= arrived:
                lo = mid + 1
            else:
                hi = mid
        return lo

    def at(self, arrived: float) -> LiveEntry | None:
        """The last entry that arrived at or before ``arrived`` [s, monotonic] (the oldest
        when all came later); None: the buffer is empty."""
        with self._lock:
            if not self._ring:
                return None
            return self._ring[max(self._after(arrived) - 1, 0)]

    def recent(self, arrived: float, seconds: float) -> list[LiveEntry]:
        """The entries that arrived in ``[arrived - seconds, arrived]``, oldest first."""
        with self._lock:
            a, b = self._after(arrived - seconds - 1e-12), self._after(arrived)
            return list(itertools.islice(self._ring, a, b))

    def counts(self) -> LiveCounts:
        w = self.watch
        f = w.feed.stats
        with self._lock:
            kept, thinned, lines = self._kept, self._thinned, tuple(self._lines)
        return LiveCounts(
            samples=w.step, estimated=w.estimated, skipped=w.skipped, kept=kept,
            thinned=thinned, lost=f.lost, rejected=sum(f.rejected.values()),
            restarts=f.restarts, stalls=f.stalls, tared=w.tare is not None,
            running=self.running, lines=lines, error=self._error,
        )
