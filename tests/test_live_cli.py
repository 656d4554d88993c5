"""The live source's pieces without a second process: the ROS 2 types put the same bytes on
the wire as rosbags' ROS 2 serializer (an independent implementation of the CDR encoding
ROS 2 uses), the DDS names are ROS 2's, and bad input to ``watch`` / ``publish`` gives one
line naming what was expected and what came, never a traceback."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from app.__main__ import main  # noqa: E402
from app.ros.qos import domain_id, reader_qos, writer_qos  # noqa: E402
from app.ros.types import Header, JointState, Time, dds_topic, joint_state  # noqa: E402


def test_joint_state_bytes_are_those_of_ros2s_own_serializer():
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    J = ts.types["sensor_msgs/msg/JointState"]
    H, T = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    rng = np.random.default_rng(0)
    for n, with_velocity in ((7, True), (9, False), (0, False)):
        names = [f"panda_joint{k}" for k in range(n)]
        q, qd, tau = rng.normal(size=(3, n))
        ref = J(header=H(stamp=T(sec=1766520000, nanosec=123456789), frame_id="base"),
                name=names, position=q, velocity=qd if with_velocity else np.zeros(0),
                effort=tau)
        ours = JointState(header=Header(stamp=Time(1766520000, 123456789), frame_id="base"),
                          name=names, position=list(q), velocity=list(qd) if with_velocity else [],
                          effort=list(tau))
        wire = bytes(ts.serialize_cdr(ref, J.__msgtype__))
        assert ours.serialize() == wire
        back = JointState.deserialize(wire)
        assert back.name == names and back.position == list(q)


def test_ros2_dds_names_and_stamps():
    assert JointState.__idl_typename__ == "sensor_msgs::msg::dds_::JointState_"
    assert Header.__idl_typename__ == "std_msgs::msg::dds_::Header_"
    assert Time.__idl_typename__ == "builtin_interfaces::msg::dds_::Time_"
    assert dds_topic("/joint_states") == "rt/joint_states"
    assert dds_topic("franka_robot_state_broadcaster/external_joint_torques") == (
        "rt/franka_robot_state_broadcaster/external_joint_torques")
    m = joint_state(12.000000001, ["a"], [1.0])
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (12, 1)
    for bad in ("", "/", "/a b", "/a//b", "/1abc"):
        with pytest.raises(ValueError, match="expected a ROS 2 topic name"):
            dds_topic(bad)


def test_qos_profiles_and_domain_id(monkeypatch):
    assert "BestEffort" in str(writer_qos("sensor-data")) and "depth=5" in str(writer_qos())
    assert "Reliable" in str(reader_qos("reliable")) and "depth=4096" in str(reader_qos())
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert domain_id() == 17 and domain_id(3) == 3
    monkeypatch.setenv("ROS_DOMAIN_ID", "x")
    with pytest.raises(ValueError, match=r"ROS_DOMAIN_ID: expected a domain id in 0..232, got 'x'"):
        domain_id()
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert domain_id() == 0


@pytest.mark.parametrize("args, rc, says", [
    (["watch", "--robot", "panda", "--topic", "/bad topic"], 1,
     "expected a ROS 2 topic name like /joint_states, got '/bad topic'"),
    (["watch", "--robot", "nosuchrobot"], 1, "robot: expected one of"),
    (["watch", "--robot", "panda", "--rest-seconds", "100"], 1,
     "rest seconds: expected 0 < S <= 60 [s], got 100.0"),
    (["watch", "--robot", "panda", "--domain-id", "300"], 2, "a domain id in 0..232"),
    (["watch", "--robot", "panda", "--qos", "fast"], 2, "invalid choice: 'fast'"),
    (["publish", "nosuch.csv", "--robot", "panda"], 1, "it does not exist"),
    (["publish", "nosuch.csv", "--robot", "panda", "--speed", "0"], 2,
     "expected a positive number, got '0'"),
])
def test_bad_input_is_one_line_naming_what_was_expected(args, rc, says, capsys, monkeypatch):
    monkeypatch.setenv("CYCLONEDDS_URI", "")  # nothing here joins a domain
    with pytest.raises(SystemExit) if rc == 2 else _no_exit() as raised:
        code = main(args)
    code = raised.value.code if rc == 2 else code
    err = capsys.readouterr().err
    assert code == rc, err
    assert says in err and "Traceback" not in err
    if rc == 1:
        assert len(err.strip().splitlines()) == 1


class _no_exit:  # noqa: N801
    value = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_fast_cdr_reader_reads_what_both_serializers_write():
    """app.ros.cdr against cyclonedds' serializer and rosbags' (both byte orders), over
    lengths that exercise every alignment: frame ids of 0-8 characters, names of 1-9,
    0-9 joints, empty and full velocity arrays."""
    from rosbags.typesys import Stores, get_typestore

    from app.ros.cdr import JointStateReader

    ts = get_typestore(Stores.ROS2_HUMBLE)
    J = ts.types["sensor_msgs/msg/JointState"]
    H, T = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    rng = np.random.default_rng(1)
    reader = JointStateReader()
    for trial in range(60):
        n = int(rng.integers(0, 10))
        names = ["j" * int(rng.integers(1, 10)) + str(k) for k in range(n)]
        frame = "f" * (trial % 9)
        q, tau = rng.normal(size=(2, n))
        qd = rng.normal(size=n) if trial % 2 else np.zeros(0)
        sec, nsec = int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 10**9))
        ref = J(header=H(stamp=T(sec=sec, nanosec=nsec), frame_id=frame), name=names,
                position=q, velocity=qd, effort=tau)
        ours = JointState(header=Header(stamp=Time(sec, nsec), frame_id=frame), name=names,
                          position=list(q), velocity=list(qd), effort=list(tau))
        for wire in (ours.serialize(), bytes(ts.serialize_cdr(ref, J.__msgtype__)),
                     bytes(ts.serialize_cdr(ref, J.__msgtype__, little_endian=False))):
            m = reader.read(wire)
            assert m is not None
            assert (m.header.stamp.sec, m.header.stamp.nanosec) == (sec, nsec)
            assert m.header.frame_id == frame and m.name == tuple(names)
            np.testing.assert_array_equal(m.position, q)
            np.testing.assert_array_equal(m.velocity, qd)
            np.testing.assert_array_equal(m.effort, tau)
    assert reader.read(ours.serialize()[:-3]) is None  # truncated
    assert reader.read(b"\x00\x07\x00\x00" + ours.serialize()[4:]) is None  # XCDR2: not ours


def test_fast_cdr_writer_writes_what_cyclonedds_writes():
    from app.ros.cdr import JointStateWriter

    rng = np.random.default_rng(2)
    w = JointStateWriter()
    for trial in range(60):
        n = int(rng.integers(0, 10))
        names = ["j" * int(rng.integers(1, 10)) + str(k) for k in range(n)]
        frame = "f" * (trial % 9)
        q, tau = rng.normal(size=(2, n))
        qd = rng.normal(size=n) if trial % 2 else np.zeros(0)
        sec, nsec = int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 10**9))
        ref = JointState(header=Header(stamp=Time(sec, nsec), frame_id=frame), name=names,
                         position=list(q), velocity=list(qd), effort=list(tau)).serialize()
        ref += b"\0" * (-len(ref) % 4)  # cyclonedds' DataWriter pads to 4 as well
        assert w.encode(sec, nsec, frame, names, q, qd, tau) == ref
