r"""``torque-contact watch``: the contact estimator on a running robot's ROS 2 topics.

::

    DDS (rt/<topic>, JointState)  -> Feed: checked messages in stamp order (app.ros.feed)
        -> the log reader's pairing of positions and efforts (app.analyze.baglog)
        -> tau_ext: the effort, or the momentum observer (app.analyze.pipeline.tau_ext_stream)
        -> tare: the bias of the first ``rest_seconds`` (app.analyze.tare.given_windows)
        -> ContactEstimator.update, decimated when it cannot keep up
        -> onset / release lines as they happen; the analyzer's table and recording

Every step after the DDS subscription is the analyzer's own code, imported: the estimates of
a watch equal those of ``torque-contact analyze --rest T0:T1`` on the same samples written
as a log, ``T0:T1`` the watch's tare window (tests/test_live_watch.py).

Keeping up: the samples that arrived while the estimator worked come as one batch. With
``every_sample`` each is estimated, however far behind that falls (the lag is said every
few seconds). Otherwise as many as fit in ``max_lag`` seconds of estimator time are
estimated, evenly spaced and always the newest (the cost per update: the last one's, or a
running mean when that is larger, so that it rises at once when a contact starts the
costly global searches); a batch that runs out of that time anyway goes on to its newest
sample. The others are skipped and counted, and a line says so while it happens. The
observer and the tare still see every sample, and the tare window's own samples (at rest,
cheap) are all estimated once the tare is known.

Memory is bounded on an unbounded stream: the feed's batches, the tare buffer (at most
``rest_seconds`` of samples) and one contact's running summary; the table and the
recording stream to their files.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from app.analyze import AnalysisOptions, LogError
from app.analyze.baglog import _pair, select_topics
from app.analyze.logs import CHUNK, Chunk, stack_rows
from app.analyze.onset import onset_of
from app.analyze.pipeline import (
    SETTLING,
    ContactSummary,
    _ContactLog,
    _focus,
    _Outputs,
    cached_robot,
    check_options,
    detecting,
    tau_ext_stream,
)
from app.analyze.tare import RestFinder, RestWindow, Tare, given_windows
from estimator import ContactEstimate, Verdict, verdict

from .feed import PASSTHROUGH, Feed, FeedStats

__all__ = ["LiveStep", "WatchOptions", "WatchResult", "Watch", "verdict"]

_BEHIND_EVERY = 2.0  # [s] wall time between two "behind" lines
_STAMP_LATE = 1.0  # [s] a newest sample older than this by its stamp is "behind"
_SAME_CLOCK = 3600.0  # [s] stamps further off are another clock's (a log's times, a robot's)
LIVE_REORDER = 8
"""Messages the pairing holds back to put two topics' messages in stamp order (the feed
sorts each take; a take may split a stamp's pair). One topic: none (its stamps come in
order, a restart ends the segment). The log readers hold 4096 (a bag's receive order): at
1 kHz that was 4 s of delay on the live stream."""


@dataclass(frozen=True)
class WatchOptions:
    """What to subscribe to and how to keep up (the estimation itself: AnalysisOptions)."""

    topic: str = "/joint_states"
    """ROS 2 topic of the positions (and efforts without ``effort_topic``)."""
    effort_topic: str | None = None
    """ROS 2 topic of the efforts (franka_ros2: .../external_joint_torques)."""
    qos: str = "sensor-data"
    """Reader QoS: "sensor-data" (best effort, matches every writer) or "reliable"."""
    domain: int | None = None
    """DDS domain id; None: ROS_DOMAIN_ID, else 0."""
    rest_seconds: float = 0.5
    """[s] The tare window at the start: the arm still and untouched."""
    max_lag: float = 0.05
    """[s] Estimator time per batch before samples are skipped."""
    every_sample: bool = False
    """Estimate every sample, falling behind if need be (said, never silent)."""
    until_idle: float | None = None
    """[s] Stop when no sample came for this long after the first (None: run until stop)."""
    stall: float = 0.5
    """[s] Silence after which the publisher is said to have stopped."""
    out: Path | None = None
    """Folder of ``live-estimates.csv`` and ``live.rrd``; None: no files."""
    rerun: str | None = None
    """Stream the recording to a Rerun viewer: "spawn" (start one) or "serve" (gRPC on
    127.0.0.1:``rerun_port``); None: none."""
    rerun_port: int = 9876
    """Port of the viewer (spawn) or of the server (serve)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class LiveStep:
    """One estimated sample, as it happens (what the callbacks get)."""

    step: int
    """Index of the sample in the stream (the recording's ``step``)."""
    t: float
    """[s] Its stamp."""
    q: np.ndarray
    """[rad] (nq,) Joint positions."""
    tau: np.ndarray
    """[N m] (nv,) Tared external torque the estimator was given."""
    estimate: ContactEstimate | None
    """The estimate; None: no contact."""
    event: str
    """The estimator's ``last_event`` ("onset", "release", "local", ...)."""
    wall: float
    """[s] time.time() when the estimate was made."""
    cost: float
    """[s] Wall time of the estimator's update."""


@dataclass(frozen=True)
class WatchResult:
    """What one watch saw and did."""

    samples: int
    """Paired samples (positions with efforts) after the tare started."""
    estimated: int
    """Samples given to the estimator."""
    skipped: int
    """Samples not estimated because the estimator could not keep up."""
    effort: str
    """"external" or "measured"."""
    tare: tuple[RestWindow, ...]
    """The rest window the tare used (empty before it was complete)."""
    contacts: int
    """Contacts reported."""
    feed: FeedStats
    table: Path | None = None
    recording: Path | None = None
    notes: tuple[str, ...] = field(default=())


def onset_line(t: float, e: ContactEstimate, v: Verdict) -> str:
    """The onset's line: where, and the estimate's verdict (:func:`estimator.verdict`)."""
    return f"{t:10.3f} s  onset on {e.body}; {v.text}; links {v.links_text}; {e.amplitude:.1f} N"


def release_line(t: float, c: ContactSummary) -> str:
    return f"{t:10.3f} s  release after {c.end - c.start:.3f} s: {c.line().strip()}"


class _LiveSource:
    """What ``tau_ext_stream`` asks of a log source (a label, chunks in robot order), over
    one segment of the feed: the log reader's pairing, in chunks of what has arrived."""

    def __init__(self, feed: Feed, until_idle: float | None):
        self.feed, self.until_idle = feed, until_idle
        self.label = feed.label
        self.rows = 0

    def chunks(self, robot_names) -> Iterator[Chunk]:
        topics = self.feed.topics
        reorder = 0 if topics.state == topics.effort else LIVE_REORDER
        rows = _pair(self.feed.segment(self.until_idle), PASSTHROUGH, topics,
                     tuple(robot_names), self.label, reorder)
        buf: list = []
        for row in rows:
            buf.append(row)
            if self.feed.pending() == 0 or len(buf) >= CHUNK:
                self.rows += len(buf)
                yield stack_rows(buf, len(robot_names))
                buf = []
        if buf:
            self.rows += len(buf)
            yield stack_rows(buf, len(robot_names))


class Watch:
    """One live watch; :meth:`run` blocks until :meth:`stop` (or ``until_idle``).

    Args:
        opts: topics, QoS, tare window, keeping up, outputs.
        analysis: the estimation as ``torque-contact analyze`` takes it (robot, effort,
            noise, method, ...; its table/recording fields are ignored: ``opts.out``).
        say: called with each line to print.
        on_step: called with every :class:`LiveStep` (from the thread running :meth:`run`).

    Raises:
        LogError: a bad option; ModelError: a robot that does not load; ValueError: a bad
            topic name, QoS or domain id.
    """

    def __init__(self, opts: WatchOptions, analysis: AnalysisOptions,
                 say: Callable[[str], None] = print,
                 on_step: Callable[[LiveStep], None] | None = None):
        check_options(analysis)
        if not (math.isfinite(opts.rest_seconds) and 0 < opts.rest_seconds <= 60):
            raise LogError(f"rest seconds: expected 0 < S <= 60 [s], got {opts.rest_seconds!r}")
        if not (math.isfinite(opts.max_lag) and opts.max_lag > 0):
            raise LogError(f"max lag: expected a positive time [s], got {opts.max_lag!r}")
        if opts.rerun not in (None, "spawn", "serve"):
            raise LogError(f"rerun: expected 'spawn' or 'serve', got {opts.rerun!r}")
        self.opts, self.say, self.on_step = opts, say, on_step
        self.robot = cached_robot(analysis.robot, tuple(analysis.package_dirs)).robot
        self.analysis = analysis
        self.feed = Feed(self.robot.joint_names, opts.topic, opts.effort_topic, opts.qos,
                         opts.domain, notice=say, stall=opts.stall)
        self.effort = self._effort()
        self.estimator = analysis.estimator(self.robot)
        self.contacts = _ContactLog(self.robot)
        self.tare: Tare | None = None
        self._rest: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._t0: float | None = None
        self.step = 0  # samples after the tare started
        self.estimated = self.skipped = self.reported = 0
        self.cost = 0.0  # [s] the estimator's time per update (see the module docstring)
        self._behind_said = -math.inf
        self._behind_from = (0, 0)  # (samples, skipped) when the last behind line was said
        self._strongest: ContactSummary | None = None
        self._t_last = -math.inf

    def _effort(self) -> str:
        if self.analysis.effort != "auto":
            return self.analysis.effort
        state, effort = self.feed.topics.state, self.feed.topics.effort
        from app.analyze.baglog import JOINT_STATE

        try:  # franka_ros2's names say what the effort is, as they do in a bag
            t = select_topics({state: JOINT_STATE, effort: JOINT_STATE}, None, None, "")
        except LogError:
            return "external"
        if (t.state, t.effort) == (state, effort) and t.effort_kind:
            return t.effort_kind
        return "external"

    def stop(self) -> None:
        """Make :meth:`run` return soon (thread-safe; a signal handler may call it)."""
        self.feed.stop()

    # ------------------------------------------------------------------ the loop
    def run(self) -> WatchResult:
        o = self.opts
        tmp = None
        outputs = self._outputs()
        if outputs.opts.recording is None and o.rerun:
            tmp = tempfile.TemporaryDirectory(prefix="torque-contact-watch-")
            outputs.opts = replace(outputs.opts, recording=Path(tmp.name) / "live.rrd")
        topics = o.topic + (f" + {o.effort_topic}" if o.effort_topic else "")
        start = (f"watching {topics} on DDS domain {self.feed.domain} (QoS {o.qos}), robot "
                 f"{self.robot.name}, effort {self.effort}; the first {o.rest_seconds:g} s "
                 "are the tare: keep the arm still and untouched")
        try:
            with outputs as out:
                if o.rerun:
                    self._to_viewer(out.recording.recorder, keep_file=tmp is None)
                self.feed.open()  # once the outputs are ready: from here it keeps up
                self.say(start)
                self._loop(out)
                if self._strongest is not None:
                    out.focus = _focus((self._strongest,))
        finally:
            self.feed.close()
            if tmp is not None:
                tmp.cleanup()
        result = self.result(outputs)
        self.say(self.summary(result))
        return result

    def _outputs(self) -> _Outputs:
        out = self.opts.out
        opts = replace(self.analysis, table=None if out is None else out / "live-estimates.csv",
                       recording=None if out is None else out / "live.rrd", progress=False)
        return _Outputs(opts, self.robot, "live")

    def _loop(self, out: _Outputs) -> None:
        o = self.opts
        while not self.feed.stopped:
            source = _LiveSource(self.feed, o.until_idle)
            try:
                for t, q, tau_raw in tau_ext_stream(source, self.robot, self.effort,
                                                    self.analysis.observer_gain):
                    if len(t):
                        self._take(t, q, tau_raw, out)
            except LogError as exc:  # the observer refuses a gap: start it again
                self.say(f"{exc}; starting the observer again")
            if o.until_idle is not None and self.feed.idle_for() >= o.until_idle:
                break

    def _take(self, t, q, tau_raw, out: _Outputs) -> None:
        if t[0] < self._t_last and self.tare is None:
            self._rest, self._t0 = [], None  # the publisher restarted during the tare
        self._t_last = float(t[-1])
        if self.tare is None:
            self._rest.append((t, q, tau_raw))
            if self._t0 is None:
                self._t0 = float(t[0])
            if t[-1] <= self._t0 + self.opts.rest_seconds:
                return
            t, q, tau_raw = (np.concatenate(a) for a in zip(*self._rest, strict=True))
            self._rest = []
            self._make_tare(t, q, tau_raw)
            tau = tau_raw - self.tare.bias(t, self.robot.nv)
            k = int(np.searchsorted(t, self._t0 + self.opts.rest_seconds, side="right"))
            k0 = int(np.searchsorted(t, self._t0 + self._settle(), side="left"))  # settled
            for j in range(k0):  # the observer settles: no detection (as analyze)
                out.write(self.step, float(t[j]), q[j], tau[j], None, "settling", SETTLING)
                self.step += 1
            self._estimate(t[k0:k], q[k0:k], tau[k0:k], out, every=True)  # the rest window
            t, q, tau_raw = t[k:], q[k:], tau_raw[k:]
            if not len(t):
                return
        tau = tau_raw - self.tare.bias(t, self.robot.nv)
        self._estimate(t, q, tau, out)

    def _settle(self) -> float:
        """[s] The observer's settling (effort "measured"), left out of the tare and the
        detection; none where the tare window is not longer than it."""
        settle = self.analysis.settle(self.effort)
        return settle if settle < self.opts.rest_seconds else 0.0

    def _make_tare(self, t, q, tau_raw) -> None:
        window = (self._t0, self._t0 + self.opts.rest_seconds)
        settle = self._settle()
        self.tare = given_windows([window], [(t, q, tau_raw)], self.robot.nv, settle)
        w = self.tare.windows[0]
        self.say(f"tare: {w.line()}")
        fixed_on = self.estimator.thresholds.on
        onset = onset_of(self.tare, fixed_on, self.analysis.min_torque, self.analysis.onset)
        if onset.measured:  # as analyze does (app.analyze.onset)
            self.estimator = detecting(self.analysis, onset).estimator(self.robot)
        self.say(f"note: {onset.why}")
        finder = RestFinder(self.robot.nv, fixed_on,
                            self.opts.rest_seconds - settle, self.analysis.still_tol, settle)
        m = t <= window[1]
        finder.feed(t[m], q[m], tau_raw[m])
        found = finder.tare()
        if not found.windows:
            why = next((r for r in found.refused if "settles" not in r), "")
            self.say("note: the arm was not at rest in the tare window (moving, or touched"
                     + (f"; {why}" if why else "") + "): the tare may be off; start the "
                     "watch with the arm still and untouched")

    def _estimate(self, t, q, tau, out: _Outputs, every: bool = False) -> None:
        n = len(t)
        every = every or self.opts.every_sample
        if every or n == 1 or self.cost * n <= self.opts.max_lag:
            idx = np.arange(n)
        else:
            m = max(1, int(self.opts.max_lag / self.cost))
            idx = np.unique(np.round(np.linspace(n - 1, 0, m)).astype(int))
        est = self.estimator
        w_start = time.perf_counter()
        done_here = 0
        for j, k in enumerate(idx):
            if (not every and j < len(idx) - 1
                    and time.perf_counter() - w_start > self.opts.max_lag):
                continue  # out of time (the cost went up within the batch): on to the newest
            w0 = time.perf_counter()
            e = est.update(q[k], tau[k])
            dt = time.perf_counter() - w0
            self.cost = dt if self.estimated == 0 else max(dt, 0.9 * self.cost + 0.1 * dt)
            step, tk, event = self.step + int(k), float(t[k]), est.last_event
            done = len(self.contacts.done)
            v = verdict(self.robot, e)
            self.contacts.add(step, tk, e, v)
            out.write(step, tk, q[k], tau[k], e, event, v)
            self.estimated += 1
            done_here += 1
            if event == "onset" and e is not None:
                self.say(onset_line(tk, e, v))
            if len(self.contacts.done) > done:
                c = self.contacts.done.pop()
                self.reported += 1
                if self._strongest is None or c.peak_force > self._strongest.peak_force:
                    self._strongest = c
                self.say(release_line(tk, c))
            if self.on_step is not None:
                self.on_step(LiveStep(step, tk, q[k], tau[k], e, event, time.time(), dt))
        self.skipped += n - done_here
        self.step += n
        self._say_behind()

    def _say_behind(self) -> None:
        now = time.monotonic()
        if now - self._behind_said < _BEHIND_EVERY:
            return
        late = time.time() - self._t_last  # stamps of this machine's clock: how old
        if _STAMP_LATE < late < _SAME_CLOCK:  # (another clock: a day or more off, unsaid)
            self.say(f"behind the input: the newest sample is {late:.1f} s old by its stamp "
                     f"({self.skipped} skipped in all; the machine may be too busy)")
            self._behind_said = now
            return
        if self.opts.every_sample:
            lag = self.feed.idle_for()  # no lag to speak of when the feed waits
            backlog = self.feed.pending()
            if backlog > 0 and lag < 0.5:
                self.say(f"estimator behind the input: {backlog} samples waiting "
                         "(--every-sample: none skipped)")
                self._behind_said = now
            return
        s0, k0 = self._behind_from
        if self.skipped > k0:
            a, b = self.step - s0, self.skipped - k0
            rate = f"~{(a - b) / (now - self._behind_said):.0f} estimates/s; " if math.isfinite(
                self._behind_said) else ""
            self.say(f"estimator behind the input: estimated {a - b} of the last {a} samples "
                     f"({rate}{self.skipped} skipped in all)")
            self._behind_said, self._behind_from = now, (self.step, self.skipped)

    # ------------------------------------------------------------------ results
    def result(self, outputs: _Outputs | None = None) -> WatchResult:
        notes = []
        if self.tare is None:
            notes.append(f"the tare window ({self.opts.rest_seconds:g} s) never filled: "
                         "nothing estimated")
        c = self.contacts.finish()  # a contact still going at the end
        self.reported += len(c)
        for s in c:
            self.say(f"{s.end:10.3f} s  (still in contact at the end) {s.line().strip()}")
        self.contacts.done.clear()
        o = outputs.opts if outputs is not None else None
        keep = self.opts.out is not None
        return WatchResult(
            samples=self.step, estimated=self.estimated, skipped=self.skipped,
            effort=self.effort, tare=self.tare.windows if self.tare else (),
            contacts=self.reported, feed=self.feed.stats,
            table=o.table if (o is not None and keep) else None,
            recording=o.recording if (o is not None and keep) else None, notes=tuple(notes),
        )

    def summary(self, r: WatchResult) -> str:
        f = r.feed
        rejected = sum(f.rejected.values())
        over = f", {f.overflows} history overflows" if f.overflows else ""
        lines = [
            f"watch: {r.samples} samples, {r.estimated} estimated, {r.skipped} skipped (estimator "
            f"behind), {f.lost} lost in transport, {rejected} rejected{over}; {r.contacts} "
            f"contacts; {f.restarts} restarts, {f.stalls} stalls of the publisher",
            *[f"  note: {n}" for n in r.notes],
        ]
        lines += [f"  wrote {p}" for p in (r.table, r.recording) if p is not None]
        return "\n".join(lines)

    def _to_viewer(self, recorder, keep_file: bool) -> None:
        """Tee the recording to a Rerun viewer (the static arm logged again for it)."""
        import rerun as rr

        o = self.opts
        if o.rerun == "spawn":
            rr.spawn(port=o.rerun_port, connect=False)
            sink = rr.GrpcSink(f"rerun+http://127.0.0.1:{o.rerun_port}/proxy")
            where = f"a Rerun viewer (spawned, port {o.rerun_port})"
        else:
            sink = rr.GrpcServerSink(bind_ip="127.0.0.1", port=o.rerun_port)
            where = f"a Rerun gRPC server: `rerun --connect {sink.uri}`"
        sinks = (rr.FileSink(str(recorder.path)), sink) if keep_file else (sink,)
        recorder.rec.set_sinks(*sinks, default_blueprint=recorder.blueprint())
        recorder._log_static()  # set_sinks sends only what is logged after it
        recorder.rec.set_time("step", sequence=0)
        self.say(f"streaming the recording to {where}")
