"""The ROS 2 message types the live source speaks, as cyclonedds ``IdlStruct`` classes.

ROS 2 (rmw_cyclonedds, rmw_fastrtps, ...) puts ``sensor_msgs/msg/JointState`` on the wire as
the DDS type ``sensor_msgs::msg::dds_::JointState_`` (its ``std_msgs/Header`` as
``std_msgs::msg::dds_::Header_``, ``builtin_interfaces/Time`` as
``builtin_interfaces::msg::dds_::Time_``), CDR-encoded, on the DDS topic ``rt/<topic>``.
The fields below follow the ``.msg`` definitions in order (sensor_msgs/msg/JointState.msg:
``header``, ``name``, ``position``, ``velocity``, ``effort``).

cyclonedds resolves each field's type by name in this module, so the classes are at module
level and this module must not use ``from __future__ import annotations`` (the annotations
would be strings it cannot resolve: "Type sequence[str] ... cannot be resolved").
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32

__all__ = ["Header", "JointState", "Time", "dds_topic", "joint_state"]


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/msg/Time."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/msg/Header."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """sensor_msgs/msg/JointState: ``position`` [rad], ``velocity`` [rad/s], ``effort``
    [N m], each empty or one value per ``name``."""

    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


def dds_topic(ros_topic: str) -> str:
    """The DDS topic name ROS 2 uses for a topic: ``/joint_states`` -> ``rt/joint_states``.

    Raises:
        ValueError: not a ROS 2 topic name (empty, or with characters ROS 2 refuses).
    """
    name = ros_topic.strip()
    if not name.startswith("/"):
        name = "/" + name
    body = name[1:]
    if not body or body.endswith("/") or "//" in body or not all(
        c.isalnum() or c in "_/~" for c in body
    ) or body[0].isdigit():
        raise ValueError(f"expected a ROS 2 topic name like /joint_states, got {ros_topic!r}")
    return "rt" + name


def joint_state(t: float, names, position=(), velocity=(), effort=()) -> JointState:
    """A JointState stamped ``t`` [s] (seconds and nanoseconds of the header stamp)."""
    ns = int(round(float(t) * 1e9))
    return JointState(
        header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9)),
        name=[str(n) for n in names],
        position=[float(x) for x in position],
        velocity=[float(x) for x in velocity],
        effort=[float(x) for x in effort],
    )
