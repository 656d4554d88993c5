"""ROS 2 logs: rosbag2 folders (sqlite3 or MCAP storage) and plain MCAP files of
``sensor_msgs/msg/JointState``, read with ``rosbags`` (pure Python).

Which topics: ``topic`` (and ``effort_topic``) when given; otherwise franka_ros2's
``franka_robot_state_broadcaster`` convention when its topics are there
(``.../external_joint_torques``: effort = tau_ext_hat_filtered, with positions and
velocities from ``.../measured_joint_states``; ``.../measured_joint_states`` alone:
effort = measured tau_J); otherwise the bag's only JointState topic. With two topics, each
effort message is paired with the latest state message before it (messages in time order).

Sample times are the messages' header stamps (the bag's receive time where a stamp is 0);
messages are read in stamp order even where the bag received them in another
(:data:`REORDER`). Each JointState array holds one value per joint name (velocity may be
empty).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .logs import LIMITS, Chunk, LogError, SampleChecker, chunked, match_joints

__all__ = ["JOINT_STATE", "BagTopics", "read_bag", "select_topics"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_FRANKA_EXT = "external_joint_torques"
_FRANKA_MEAS = "measured_joint_states"


@dataclass(frozen=True)
class BagTopics:
    """The topics one analysis reads."""

    state: str
    """Topic of the positions (and velocities)."""
    effort: str
    """Topic of the efforts (the same as ``state`` for one JointState topic)."""
    effort_kind: str | None
    """"external" or "measured" when the convention says what the effort is; None."""


def _open(path: Path):
    """A rosbags reader (not yet opened) for a bag folder, its .db3/.mcap file or a plain
    MCAP file."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.storage_mcap import McapReader

    if path.is_file() and path.suffix == ".db3" and (path.parent / "metadata.yaml").is_file():
        path = path.parent
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise LogError(f"{path}: expected a rosbag2 folder with metadata.yaml, found none")
        return Reader(path)
    if path.suffix == ".mcap":
        return McapReader(path)
    raise LogError(f"{path}: expected a rosbag2 folder, a .db3 in one, or an .mcap file")


def select_topics(types: dict[str, str], topic: str | None, effort_topic: str | None,
                  where: str) -> BagTopics:
    """Which topics to read, from {topic: message type}; LogError with what was found."""
    def check(name: str) -> str:
        if name not in types:
            raise LogError(f"{where}: expected a topic {name!r}, found topics {types}")
        if types[name] != JOINT_STATE:
            raise LogError(
                f"{where}: topic {name!r}: expected {JOINT_STATE}, found {types[name]}"
            )
        return name

    if topic is not None:
        return BagTopics(check(topic), check(effort_topic or topic), None)
    joint = [n for n, t in types.items() if t == JOINT_STATE]
    ext = [n for n in joint if n.endswith(_FRANKA_EXT)]
    meas = [n for n in joint if n.endswith(_FRANKA_MEAS)]
    if effort_topic is not None:
        state = meas[0] if len(meas) == 1 else None
        if state is None:
            raise LogError(f"{where}: effort topic given: expected --topic for the positions "
                           f"(JointState topics found: {joint})")
        return BagTopics(state, check(effort_topic), None)
    if len(ext) == 1 and len(meas) == 1:
        return BagTopics(meas[0], ext[0], "external")
    if len(meas) == 1 and not ext:
        return BagTopics(meas[0], meas[0], "measured")
    if len(joint) == 1:
        return BagTopics(joint[0], joint[0], None)
    if not joint:
        raise LogError(f"{where}: expected a {JOINT_STATE} topic, found topics {types}")
    raise LogError(f"{where}: expected one {JOINT_STATE} topic, found {joint}: choose with "
                   "--topic (and --effort-topic)")


def bag_topics(path: str | Path) -> dict[str, str]:
    """{topic: message type} of a bag or MCAP file."""
    path = Path(path)
    with _Guard(path):
        reader = _open(path)
        reader.open()
        try:
            return {c.topic: c.msgtype for c in reader.connections}
        finally:
            reader.close()


class _Guard:
    """Turns the storage libraries' own errors (a truncated or damaged file) into LogError."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc is None or isinstance(exc, (LogError, GeneratorExit, KeyboardInterrupt)):
            return False
        if not isinstance(exc, Exception):
            return False
        raise LogError(
            f"{self.path}: expected a readable rosbag2/MCAP log, found a damaged or truncated "
            f"file ({type(exc).__name__}: {exc})"
        ) from exc


def read_bag(
    path: str | Path,
    robot_names: tuple[str, ...],
    topic: str | None = None,
    effort_topic: str | None = None,
) -> tuple[BagTopics, Iterator[Chunk]]:
    """The topics chosen and a stream of checked chunks, joints in ``robot_names`` order.

    Raises:
        LogError: missing or ambiguous topic, another message type, joints that do not
            match, empty position/effort arrays, NaN values, time going backwards, a damaged
            or truncated file (some only while the stream is read).
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"log {str(path)!r}: expected a rosbag2 folder or .mcap file, "
                       "it does not exist")
    topics = select_topics(bag_topics(path), topic, effort_topic, str(path))
    return topics, _stream(path, topics, robot_names)


def _stream(path: Path, topics: BagTopics, robot_names) -> Iterator[Chunk]:
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with _Guard(path):
        reader = _open(path)
        reader.open()
        try:
            conns = [c for c in reader.connections if c.topic in (topics.state, topics.effort)]
            rows = _pair(reader.messages(connections=conns), typestore, topics, robot_names, path)
            yield from chunked(rows, len(robot_names), SampleChecker(str(path)))
        finally:
            reader.close()


REORDER = 4096
"""Messages a bag's receive order may run ahead of its header stamps (they are read back
in stamp order; further apart, a LogError)."""


@dataclass(frozen=True)
class _Msg:
    """Where a message came from, for messages about it."""

    topic: str
    index: int  # in receive order
    t: float  # [s] its stamp
    n_names: int


def _by_stamp(messages, typestore, path: Path, reorder: int = REORDER):
    """(t, index, topic, msg) in header-stamp order (the bag's receive time where a stamp is
    0), through a heap of ``reorder`` messages (each is yielded once ``reorder`` more have
    come: a live stream wants few)."""
    heap: list = []
    last = -np.inf
    for index, (conn, t_ns, raw) in enumerate(messages):
        msg = typestore.deserialize_cdr(raw, conn.msgtype)
        stamp = msg.header.stamp
        t = stamp.sec + 1e-9 * stamp.nanosec if (stamp.sec or stamp.nanosec) else 1e-9 * t_ns
        heapq.heappush(heap, (t, index, conn.topic, msg))
        if len(heap) > reorder:
            item = heapq.heappop(heap)
            if item[0] < last:
                raise LogError(f"{path}, topic {item[2]}, message {item[1]}: expected header "
                               f"stamps at most {reorder} messages out of receive order, found "
                               f"t = {item[0]:.6g} s after t = {last:.6g} s")
            last = item[0]
            yield item
    while heap:
        yield heapq.heappop(heap)


def _pair(messages, typestore, topics: BagTopics, robot_names, path: Path,
          reorder: int = REORDER):
    """(t, q, qd, effort) rows from the messages in stamp order (``reorder``: see
    :func:`_by_stamp`): each effort with the state of the same stamp (in whichever order the
    two come), else the latest before it."""
    order: dict[tuple, np.ndarray] = {}  # the message's name list -> robot order
    state = None  # (t, q, qd) of the latest state message
    pending = None  # (t, effort) waiting for a state message of its stamp
    for t, index, topic, msg in _by_stamp(messages, typestore, path, reorder):
        names = tuple(msg.name)
        idx = order.get(names)
        if idx is None:
            idx = order[names] = match_joints(names, robot_names, f"{path}, topic {topic}")
        info = _Msg(topic, index, t, len(names))
        if topic == topics.state:
            new = (t, _field(msg.position, idx, "position", info, path),
                   _field(msg.velocity, idx, "velocity", info, path)
                   if len(msg.velocity) else None)
            if pending is not None and pending[0] != t and state is not None:
                yield pending[0], state[1], state[2], pending[1]
                pending = None
            state = new
        if topic == topics.effort:
            if pending is not None and state is not None:
                yield pending[0], state[1], state[2], pending[1]
            pending = (t, _field(msg.effort, idx, "effort", info, path))
        if pending is not None and state is not None and state[0] == pending[0]:
            yield pending[0], state[1], state[2], pending[1]
            pending = None
    if pending is not None and state is not None:
        yield pending[0], state[1], state[2], pending[1]


def _field(values, idx: np.ndarray, what: str, msg: _Msg, path: Path) -> np.ndarray:
    """The message's ``what`` values in robot order: one per name (ROS's JointState rule),
    LogError otherwise."""
    values = np.asarray(values, dtype=float)
    if len(values) != msg.n_names:
        raise LogError(f"{path}, topic {msg.topic}, message {msg.index} (t = {msg.t:.6g} s): "
                       f"expected {msg.n_names} {what} values (one per joint name), found "
                       f"{len(values)}")
    if what == "velocity" and not np.all(np.abs(values[idx]) <= LIMITS["velocity"]):
        # (velocities are dropped where a message has none: check them here)
        raise LogError(f"{path}, topic {msg.topic}, message {msg.index} (t = {msg.t:.6g} s): "
                       f"expected finite velocity values <= {LIMITS['velocity']:g} rad/s, "
                       f"found {values[idx].tolist()}")
    return values[idx]
