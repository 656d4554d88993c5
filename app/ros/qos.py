"""QoS profiles as ROS 2 names them, the domain id, and the loopback-only DDS config.

ROS 2's two common profiles (rmw's ``rmw_qos_profile_sensor_data`` and the default):

* ``sensor-data``: best effort, keep last 5, volatile. franka_ros2's JointState
  convenience topics use it; a best-effort reader also matches reliable writers, so it
  is the reader's default here.
* ``reliable``: reliable, keep last 10, volatile (ROS 2's default for publishers and
  subscriptions). A reliable reader does not match a best-effort writer.

A reader keeps a deeper history than the writer's (``READER_DEPTH`` samples) so that the
samples that arrive while the estimator works wait for it; see :mod:`app.ros.feed`.
"""

from __future__ import annotations

import os

from cyclonedds.core import Policy, Qos

__all__ = [
    "LOOPBACK_URI",
    "PROFILES",
    "READER_DEPTH",
    "domain_id",
    "reader_qos",
    "use_loopback",
    "writer_qos",
]

PROFILES = {"sensor-data": ("best-effort", 5), "reliable": ("reliable", 10)}
"""QoS profile name -> (reliability, history depth of a writer)."""
READER_DEPTH = 4096
"""History a reader keeps per topic: 4 s at 1 kHz."""

LOOPBACK_URI = (
    '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
    "<AllowMulticast>false</AllowMulticast></General>"
    '<Discovery><Peers><Peer address="127.0.0.1"/></Peers>'
    "<ParticipantIndex>auto</ParticipantIndex></Discovery>"
)
"""A CYCLONEDDS_URI that keeps every participant on 127.0.0.1 (unicast discovery, no
multicast): two processes on one machine find each other, nothing leaves it."""


def _qos(profile: str, depth: int) -> Qos:
    if profile not in PROFILES:
        raise ValueError(f"QoS: expected one of {sorted(PROFILES)}, got {profile!r}")
    reliability = (
        Policy.Reliability.Reliable(max_blocking_time=100_000_000)  # [ns]: ROS 2 default
        if PROFILES[profile][0] == "reliable"
        else Policy.Reliability.BestEffort
    )
    return Qos(reliability, Policy.History.KeepLast(depth), Policy.Durability.Volatile)


def writer_qos(profile: str = "sensor-data") -> Qos:
    """The QoS of a ROS 2 publisher with this profile."""
    return _qos(profile, PROFILES.get(profile, ("", 1))[1])


def reader_qos(profile: str = "sensor-data") -> Qos:
    """The QoS of a subscription with this profile's reliability, keeping
    :data:`READER_DEPTH` samples."""
    return _qos(profile, READER_DEPTH)


def domain_id(given: int | None = None) -> int:
    """The DDS domain: ``given``, else ``ROS_DOMAIN_ID`` (ROS 2's variable), else 0.

    Raises:
        ValueError: ``ROS_DOMAIN_ID`` or ``given`` is not an integer in 0..232 (ROS 2's
            range on Linux with the default port mapping).
    """
    text = str(given) if given is not None else os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 232:
        src = "--domain-id" if given is not None else "ROS_DOMAIN_ID"
        raise ValueError(f"{src}: expected a domain id in 0..232, got {text!r}")
    return value


def use_loopback() -> None:
    """Set ``CYCLONEDDS_URI`` to :data:`LOOPBACK_URI` (before the first participant of the
    process is made: cyclonedds reads it then)."""
    os.environ["CYCLONEDDS_URI"] = LOOPBACK_URI
