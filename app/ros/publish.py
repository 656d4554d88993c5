"""``torque-contact publish LOG``: a recorded log played onto ROS 2 topics over DDS.

Any log ``torque-contact analyze`` reads (CSV, rosbag2, MCAP; read by :mod:`app.analyze`)
goes out as ``sensor_msgs/msg/JointState`` at its recorded rate (times a speed factor), so
that the live path can be shown in a class and tested without a robot. Joint names are the
robot's. With an effort topic, positions and velocities go on the topic and efforts on the
effort topic with the same stamp (franka_ros2's measured_joint_states /
external_joint_torques). Stamps are the log's times (each loop shifted by the log's span
plus one sample interval, so time keeps going forward; a time of exactly 0 goes out as
1 ns, as ROS 2 reads a zero stamp as "not set") or the wall clock at sending.

Pacing: sample k leaves at ``start + (t_k - t_0) / speed`` wall time; a publisher that falls
behind (a slow machine) sends at once until it has caught up, and says how far behind it
fell at the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from app.analyze.source import LogSource
from app.recording.stop import StopFlag

from .cdr import JointStateWriter
from .qos import domain_id, writer_qos
from .types import JointState, dds_topic, joint_state

try:  # cyclonedds' C layer: writes bytes (app.ros.cdr encodes them ~10x faster)
    from cyclonedds._clayer import ddspy_write as _ddspy_write
except ImportError:  # pragma: no cover (another cyclonedds)
    _ddspy_write = None

__all__ = ["PublishResult", "Publisher"]


@dataclass(frozen=True)
class PublishResult:
    """What a publish sent."""

    samples: int
    """Samples sent (each one message, or two with an effort topic)."""
    loops: int
    """Passes over the log."""
    wall_time: float
    """[s] From the first sample sent to the last."""
    worst_late: float
    """[s] Largest delay of a sample behind its schedule."""

    @property
    def rate(self) -> float:
        """[Hz] Samples per wall second."""
        return (self.samples - 1) / self.wall_time if self.wall_time > 0 else math.inf


class Publisher:
    """Plays a log onto DDS.

    Args:
        source: the log (:func:`app.analyze.cli.source_of`).
        robot_names: the robot's joint names (the log's are matched to them, and published).
        topic, effort_topic: ROS 2 topics (effort_topic None: efforts in the same message).
        qos: "sensor-data" or "reliable".
        domain: DDS domain id; None: ROS_DOMAIN_ID, else 0.
        speed: playback speed factor (2: twice as fast).
        loop: play the log again and again until :meth:`stop`.
        stamp: "log" (the log's times) or "now" (the wall clock when sent).
        say: called with each line to print.

    Raises:
        ValueError: a bad topic, QoS, domain, speed or stamp.
    """

    def __init__(self, source: LogSource, robot_names, topic: str = "/joint_states",
                 effort_topic: str | None = None, qos: str = "sensor-data",
                 domain: int | None = None, speed: float = 1.0, loop: bool = False,
                 stamp: str = "log", say: Callable[[str], None] = print):
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed: expected a positive factor, got {speed!r}")
        if stamp not in ("log", "now"):
            raise ValueError(f"stamp: expected 'log' or 'now', got {stamp!r}")
        self.source, self.names = source, tuple(robot_names)
        self.speed, self.loop, self.stamp, self.say = float(speed), loop, stamp, say
        self.topic, self.effort_topic = topic, effort_topic
        names = [topic] if effort_topic in (None, topic) else [topic, effort_topic]
        dds_names = [dds_topic(n) for n in names]
        self.domain = domain_id(domain)
        self._participant = DomainParticipant(self.domain)
        self._writers = [
            DataWriter(self._participant, Topic(self._participant, n, JointState),
                       qos=writer_qos(qos))
            for n in dds_names
        ]
        self._stop = StopFlag()  # the signal handler of `watch`/`publish` sets it: no lock
        self._cdr = JointStateWriter()

    def stop(self) -> None:
        """End the playback after the current sample (thread-safe)."""
        self._stop.set()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def matched(self) -> int:
        """Subscriptions matched on every topic (the fewest over the topics)."""
        return min(len(w.get_matched_subscriptions()) for w in self._writers)

    def wait_for_subscriber(self, timeout: float | None) -> bool:
        """Wait until a subscription matches every topic (None: as long as it takes)."""
        end = math.inf if timeout is None else time.monotonic() + timeout
        while not self._stop.is_set() and time.monotonic() < end:
            if self.matched() > 0:
                # Discovery is two-sided: the reader may not know this writer yet, and what
                # is written before it does is not delivered (volatile). Give it a moment.
                time.sleep(0.25)
                return True
            time.sleep(0.02)
        return self.matched() > 0

    def run(self) -> PublishResult:
        """Play the log (once, or until :meth:`stop` with ``loop``)."""
        sent, loops, offset, worst = 0, 0, 0.0, 0.0
        t_first = w_first = None
        w_start = time.monotonic()
        state_w = self._writers[0]
        effort_w = self._writers[1] if len(self._writers) > 1 else None
        empty: list[float] = []
        while not self._stop.is_set():
            t_prev = t0 = None
            for c in self.source.chunks(self.names):
                for k in range(len(c)):
                    if self._stop.is_set():
                        break
                    t = float(c.t[k])
                    if t0 is None:
                        t0 = t
                    if t_first is None:
                        t_first = t + offset
                    due = w_start + (t + offset - t_first) / self.speed
                    late = time.monotonic() - due
                    if late < 0:
                        time.sleep(-late)
                    else:
                        worst = max(worst, late)
                    ts = time.time() if self.stamp == "now" else t + offset
                    if ts == 0.0:
                        ts = 1e-9  # ROS 2 reads a zero stamp as "not set"
                    qd = c.qd[k] if c.qd is not None else empty
                    if effort_w is None:
                        self._write(state_w, ts, c.q[k], qd, c.effort[k])
                    else:
                        self._write(state_w, ts, c.q[k], qd, empty)
                        self._write(effort_w, ts, empty, empty, c.effort[k])
                    if w_first is None:
                        w_first = time.monotonic()
                    sent += 1
                    t_prev = t
            loops += 1
            if not self.loop or t_prev is None:
                break
            span = t_prev - t0
            offset += span + (span / max(sent / loops - 1, 1))  # one sample interval on
        wall = time.monotonic() - w_first if w_first is not None else 0.0
        return PublishResult(samples=sent, loops=loops, wall_time=wall, worst_late=worst)

    def _write(self, writer, t: float, position, velocity, effort) -> None:
        """One JointState stamped t [s], encoded by app.ros.cdr (cyclonedds' own
        serializer where its C layer is not there)."""
        if _ddspy_write is None:
            writer.write(joint_state(t, self.names, position, velocity, effort))
            return
        ns = int(round(t * 1e9))
        data = self._cdr.encode(ns // 10**9, ns % 10**9, "", self.names, position, velocity,
                                effort)
        ret = _ddspy_write(writer._ref, data)
        if ret < 0:
            from cyclonedds.core import DDSException

            raise DDSException(ret, f"writing a sample on {writer}")

    def close(self) -> None:
        self._writers = []

