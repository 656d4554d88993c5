"""A stand-in for a ROS 2 robot driver, for tests/test_live_*.py: publishes
sensor_msgs/msg/JointState over DDS with cyclonedds alone, its types written here from the
ROS 2 message definitions (sensor_msgs/msg/JointState.msg, std_msgs/msg/Header.msg,
builtin_interfaces/msg/Time.msg) and the DDS names ROS 2 gives them. It imports nothing of
the project: what the watch receives from it is what a ROS 2 node would send.

    python tests/live_ros2_publisher.py SAMPLES.npz --domain N [--qos reliable|sensor-data]
        [--topic /joint_states] [--effort-topic TOPIC] [--wait S]

SAMPLES.npz: ``names`` (nv,), ``t`` (n,) [s] header stamps, ``q`` (n, nv), ``effort``
(n, nv), optional ``qd`` (n, nv), ``send`` (n,) [s] when to send each sample after the
first (default: t - t[0]) and ``bad`` (n,) 0 = as it is, 1 = NaN in the positions,
2 = another robot's joint names (A1..A7). It waits for a subscriber (at most ``--wait`` s,
exit code 3 if none came), sends, waits for the reliable acknowledgements, and prints
"sent N".
Stamps: nanoseconds = round(t * 1e9), as rosbags' writer gets them in the tests.

The DDS config comes from CYCLONEDDS_URI (the tests set a loopback-only one).
"""

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("samples")
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--qos", choices=("reliable", "sensor-data"), default="reliable")
    p.add_argument("--topic", default="/joint_states")
    p.add_argument("--effort-topic", default=None)
    p.add_argument("--wait", type=float, default=60.0)
    args = p.parse_args()
    d = np.load(args.samples)
    names = [str(n) for n in d["names"]]
    t, q, effort = d["t"], d["q"], d["effort"]
    qd = d["qd"] if "qd" in d else None
    send = d["send"] if "send" in d else t - t[0]
    bad = d["bad"] if "bad" in d else np.zeros(len(t), dtype=int)
    if args.qos == "reliable":  # keep all: a slow reader gets every sample
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=10**9), Policy.History.KeepAll)
    else:  # rmw_qos_profile_sensor_data
        qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    dp = DomainParticipant(args.domain)
    topics = [args.topic] + ([args.effort_topic] if args.effort_topic else [])
    writers = [DataWriter(dp, Topic(dp, "rt" + name, JointState), qos=qos) for name in topics]
    end = time.monotonic() + args.wait
    while any(not w.get_matched_subscriptions() for w in writers):
        if time.monotonic() > end:
            print("no subscriber", flush=True)
            return 3
        time.sleep(0.01)
    time.sleep(0.2)  # let the reader see the writer too (both ends of discovery)
    start = time.monotonic()
    for k in range(len(t)):
        delay = start + float(send[k]) - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        ns = int(round(float(t[k]) * 1e9))
        header = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        pos = [float(x) for x in q[k]]
        if bad[k] == 1:
            pos[0] = float("nan")
        who = names if bad[k] != 2 else [f"A{j + 1}" for j in range(len(names))]  # a KUKA's
        vel = [float(x) for x in qd[k]] if qd is not None else []
        eff = [float(x) for x in effort[k]]
        if len(writers) == 1:
            writers[0].write(JointState(header, who, pos, vel, eff))
        else:
            writers[0].write(JointState(header, who, pos, vel, []))
            writers[1].write(JointState(header, who, [], [], eff))
    if args.qos == "reliable":
        for w in writers:
            w.wait_for_acks(10**10)
    time.sleep(0.2)
    print(f"sent {len(t)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
