"""JointState messages from a running ROS 2 system over DDS, in time order, checked.

:class:`Feed` subscribes to one JointState topic (positions, velocities and efforts) or two
(positions on one, efforts on another: franka_ros2's ``measured_joint_states`` /
``external_joint_torques``) and yields ``(connection, t_ns, message)`` in stamp order, the
shape :func:`app.analyze.baglog._pair` reads from a bag, so that the live source pairs
positions and efforts by time and matches joints by name exactly as the log readers do.

What a live stream does that a log does not, and what the feed does about it (each said
once through ``notice``, never a traceback):

* messages whose joints do not match the robot, whose arrays are too short, or that hold
  NaN/inf: dropped and counted (:attr:`FeedStats.rejected`), the reason said once per kind;
* a publisher that falls silent: said after ``stall`` seconds, and again when it resumes;
* a publisher whose time goes backwards (restarted, or a log played again): the current
  segment ends (:meth:`Feed.segment` returns) and the next segment starts from the new
  time; said once per restart;
* a rate that changes by more than 20 %: said, with the new rate;
* samples lost in transport (best effort): DDS's own count (sequence-number gaps per
  writer, the reader's SAMPLE_LOST status) in :attr:`FeedStats.lost`;
* a reader history that filled up (the watch more than ``READER_DEPTH`` samples behind:
  the oldest were overwritten): said, and counted in :attr:`FeedStats.overflows`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from app.analyze.baglog import JOINT_STATE, BagTopics
from app.analyze.logs import LogError, match_joints
from app.recording.stop import StopFlag

from .cdr import JointStateReader
from .qos import READER_DEPTH, domain_id, reader_qos
from .types import JointState, dds_topic

try:  # cyclonedds' C layer: samples as bytes (app.ros.cdr reads them ~20x faster)
    from cyclonedds._clayer import ddspy_take as _ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    _MASK = SampleState.Any | ViewState.Any | InstanceState.Any
except ImportError:  # pragma: no cover (another cyclonedds)
    _ddspy_take, _MASK = None, 0

__all__ = ["Conn", "Feed", "FeedStats", "PASSTHROUGH"]

_TAKE = 1024  # samples taken from a reader at a time
_WAIT = 0.05  # [s] longest wait for data before the stop flag and the stall clock are checked


@dataclass(frozen=True)
class Conn:
    """What the log reader's pairing reads of a bag connection: the topic and its type."""

    topic: str
    msgtype: str = JOINT_STATE


class _Passthrough:
    """The "typestore" the log reader's pairing deserializes with: a DDS sample is already
    a message."""

    @staticmethod
    def deserialize_cdr(raw, msgtype):
        return raw


PASSTHROUGH = _Passthrough()


@dataclass
class FeedStats:
    """Counts of one feed (they only grow)."""

    received: int = 0
    """Valid messages taken from DDS (all topics)."""
    rejected: dict[str, int] = field(default_factory=dict)
    """Messages dropped, by reason."""
    lost: int = 0
    """Samples lost in transport (DDS's SAMPLE_LOST count, all topics)."""
    overflows: int = 0
    """Takes that found a reader's history full (older samples overwritten)."""
    restarts: int = 0
    """Times the publisher's time went backwards."""
    stalls: int = 0
    """Times the publisher fell silent for longer than ``stall``."""


class _TopicClock:
    """The rate and the gaps of one topic, from its stamps."""

    def __init__(self, topic: str):
        self.topic = topic
        self.t_last: float | None = None
        self.window: list[float] = []  # stamps of the current 1 s window
        self.rate: float | None = None  # [Hz] the rate last announced
        self.changed = 0  # windows in a row at another rate

    def add(self, t: float) -> str | None:
        """A line to say (the first rate, a change of rate) or None, judged over 1 s
        windows of stamps."""
        self.t_last = t
        self.window.append(t)
        span = self.window[-1] - self.window[0]
        if span < 1.0 or len(self.window) < 3:
            return None
        rate = (len(self.window) - 1) / span
        self.window = [t]
        if self.rate is None:
            self.rate = rate
            return f"receiving {self.topic} at ~{rate:.0f} Hz"
        if abs(rate - self.rate) <= 0.2 * self.rate:
            self.changed = 0
            return None
        self.changed += 1
        if self.changed < 2:  # two windows in a row: not a hiccup
            return None
        old, self.rate, self.changed = self.rate, rate, 0
        return f"{self.topic}: rate changed from ~{old:.0f} Hz to ~{rate:.0f} Hz"

    def restart(self) -> None:
        self.t_last, self.window = None, []


class Feed:
    """A DDS subscription to the JointState topic(s) of a robot's joints.

    Args:
        robot_names: the robot's joint names, in its order.
        topic: ROS 2 topic of the positions (and efforts, without ``effort_topic``).
        effort_topic: ROS 2 topic of the efforts, or None.
        qos: "sensor-data" (best effort: matches any writer) or "reliable".
        domain: DDS domain id; None: ``ROS_DOMAIN_ID`` or 0.
        notice: called with each line to say (stall, restart, rate, rejected messages).
        stall: [s] silence after which the publisher is said to have stopped.

    Raises:
        ValueError: a bad topic name, QoS or domain id.

    :meth:`open` subscribes; :meth:`segment` yields what arrives.
    """

    def __init__(self, robot_names, topic: str = "/joint_states", effort_topic: str | None = None,
                 qos: str = "sensor-data", domain: int | None = None,
                 notice: Callable[[str], None] = print, stall: float = 0.5):
        self.robot_names = tuple(robot_names)
        self.topics = BagTopics(state=topic, effort=effort_topic or topic, effort_kind=None)
        self.domain = domain_id(domain)
        self.qos = qos
        reader_qos(qos)  # ValueError now, not at open()
        self.notice = notice
        self.stall = float(stall)
        self.stats = FeedStats()
        self.label = f"DDS domain {self.domain}"
        self._names = [topic] if effort_topic in (None, topic) else [topic, effort_topic]
        self._dds_names = [dds_topic(n) for n in self._names]  # ValueError before any DDS entity
        self._participant = self._waitset = None
        self._readers: list[tuple[str, object]] = []
        self._conns = {n: Conn(n) for n in self._names}
        self._clocks = {n: _TopicClock(n) for n in self._names}
        self._buf: deque = deque()  # (conn, t_ns, msg) taken, checked, not yet yielded
        self._stop = StopFlag()  # the signal handler of `watch`/`publish` sets it: no lock
        self._order: dict[tuple[str, ...], tuple | None] = {}  # names -> (idx, need)
        self._said: set[str] = set()
        self._last_wall: float | None = None  # wall time of the last message taken
        self._stalled = False
        self._cdr = JointStateReader()

    def open(self) -> None:
        """Join the domain and subscribe (samples published before are not seen)."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self._participant = DomainParticipant(self.domain)
        self._waitset = WaitSet(self._participant)
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        for name, dds_name in zip(self._names, self._dds_names, strict=True):
            topic = Topic(self._participant, dds_name, JointState)
            reader = DataReader(self._participant, topic, qos=reader_qos(self.qos))
            self._waitset.attach(ReadCondition(reader, mask))
            self._readers.append((name, reader))

    # ------------------------------------------------------------------ control
    def stop(self) -> None:
        """Make :meth:`segment` return at its next wait (within ~50 ms); thread-safe."""
        self._stop.set()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def pending(self) -> int:
        """Messages taken and checked but not yet yielded (0: the next one means a wait)."""
        return len(self._buf)

    def idle_for(self) -> float:
        """[s] Wall time since the last message (inf before the first)."""
        return math.inf if self._last_wall is None else time.monotonic() - self._last_wall

    def close(self) -> None:
        """Leave the domain (the readers go with the participant)."""
        self.stop()
        self._readers = []

    # ------------------------------------------------------------------ messages
    def segment(self, until_idle: float | None = None) -> Iterator[tuple[Conn, int, object]]:
        """Messages in stamp order until the publisher's time goes backwards (the message
        that did waits for the next segment), :meth:`stop`, or ``until_idle`` seconds
        without a message after the first."""
        while not self._stop.is_set():
            if not self._buf:
                self._fill(until_idle)
                if not self._buf:
                    return
            item = self._buf[0]
            if item is _RESTART:
                self._buf.popleft()
                return
            yield self._buf.popleft()

    def _fill(self, until_idle: float | None) -> None:
        """Wait for messages and take every one there is (or return with none on stop or
        idle)."""
        if self._participant is None:
            self.open()
        while not self._stop.is_set():
            batch = self._take()
            if batch:
                self._last_wall = time.monotonic()
                if self._stalled:
                    self._stalled = False
                    self.notice(f"{self._what()}: samples again")
                self._accept(batch)
                if self._buf:
                    return
                continue
            idle = self.idle_for()
            if until_idle is not None and self._last_wall is not None and idle >= until_idle:
                return
            if idle >= self.stall and not self._stalled and self._last_wall is not None:
                self._stalled = True
                self.stats.stalls += 1
                self.notice(f"{self._what()}: no samples for {self.stall:g} s (publisher "
                            "stopped?); waiting for it")
            self._waitset.wait(int(_WAIT * 1e9))

    def _what(self) -> str:
        return " + ".join(self._conns)

    def _take(self) -> list[tuple[float, Conn, int, object]]:
        out = []
        for name, reader in self._readers:
            got = []
            while True:  # drain: a full take means there may be more
                part = self._take_some(reader)
                got += part
                if len(part) < _TAKE:
                    break
            if len(got) >= READER_DEPTH:
                self.stats.overflows += 1
                if self.stats.overflows == 1:
                    self.notice(f"{name}: the reader's history ({READER_DEPTH} samples) was "
                                "full: older samples were overwritten (the watch is that far "
                                "behind; counted)")
            for s in got:
                if s is None:  # an instance-state change, no data
                    continue
                info = s.sample_info
                stamp = s.header.stamp
                t = (stamp.sec + 1e-9 * stamp.nanosec if (stamp.sec or stamp.nanosec)
                     else 1e-9 * info.source_timestamp)
                out.append((t, self._conns[name], int(info.source_timestamp), s))
        self.stats.received += len(out)
        if out:
            self.stats.lost = sum(r.get_sample_lost_status().total_count
                                  for _, r in self._readers)
        out.sort(key=lambda x: x[0])  # stable: a state before its effort of the same stamp
        return out

    def _take_some(self, reader) -> list:
        """Up to _TAKE messages of a reader (None for a sample without data), read by the
        fast CDR reader (cyclonedds' own deserializer for anything it does not read)."""
        if _ddspy_take is None:  # another cyclonedds: its own take
            return [s if getattr(s, "header", None) is not None else None
                    for s in reader.take(N=_TAKE)]
        ret = _ddspy_take(reader._ref, _MASK, _TAKE)
        if isinstance(ret, int):  # a DDS error code
            from cyclonedds.core import DDSException

            raise DDSException(ret, f"taking samples of {reader}")
        out = []
        fast = self._cdr
        for data, info in ret:
            if not info.valid_data:
                out.append(None)
                continue
            msg = fast.read(data)
            if msg is None:
                msg = JointState.deserialize(data)
            msg.sample_info = info
            out.append(msg)
        return out

    def _accept(self, batch) -> None:
        for t, conn, t_ns, msg in batch:
            why = self._reject(conn.topic, msg)
            if why is not None:
                self.stats.rejected[why] = self.stats.rejected.get(why, 0) + 1
                if why not in self._said:
                    self._said.add(why)
                    self.notice(f"{conn.topic}: dropping messages: {why} (said once; counted)")
                continue
            clock = self._clocks[conn.topic]
            if clock.t_last is not None and t < clock.t_last:
                self.stats.restarts += 1
                self.notice(f"{conn.topic}: time went back from {clock.t_last:.3f} s to "
                            f"{t:.3f} s (publisher restarted?): following the new stream")
                for c in self._clocks.values():
                    c.restart()
                self._buf.append(_RESTART)
            line = clock.add(t)
            if line:
                self.notice(line)
            self._buf.append((conn, t_ns, msg))

    def _reject(self, topic: str, msg) -> str | None:
        """Why a message cannot be used (None: it can). Plain Python on purpose: numpy's
        per-call cost on 7 numbers is most of the time at 1 kHz."""
        names = msg.name if isinstance(msg.name, tuple) else tuple(msg.name)
        known = self._order.get(names, False)
        if known is False:
            try:
                idx = match_joints(names, self.robot_names, topic)
                known = self._order[names] = ([int(i) for i in idx], int(idx.max()) + 1)
            except LogError:
                known = self._order[names] = None
        if known is None:
            return f"joints {list(names)} do not match the robot's {list(self.robot_names)}"
        idx, need = known
        isfinite = math.isfinite
        for what, values, required in self._fields(topic, msg):
            if not required and len(values) == 0:
                continue
            if len(values) < need:
                return (f"expected {what} values for the {len(names)} joints named, found "
                        f"{len(values)}")
            for i in idx:
                if not isfinite(values[i]):
                    return f"non-finite {what} values (NaN or inf)"
        return None

    def _fields(self, topic: str, msg):
        if topic == self.topics.state:
            yield "position", msg.position, True
            yield "velocity", msg.velocity, False
        if topic == self.topics.effort:
            yield "effort", msg.effort, True


_RESTART = object()  # in the buffer: the segment ends here
