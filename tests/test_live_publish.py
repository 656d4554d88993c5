"""``torque-contact publish LOG`` seen from outside: a subscriber written here with
cyclonedds and the ROS 2 types of tests/live_ros2_publisher.py (none of the project's DDS
code) receives the log's samples bit for bit, stamped with the log's times, on one topic or
on franka_ros2's pair; ``--loop`` keeps time going forward. And the watch on a stream
faster than its estimator: every sample is estimated or counted as skipped, never silently
behind. Loopback only, a random domain per test."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from live_ros2_publisher import JointState  # noqa: E402  (the tests' own ROS 2 types)
from test_live_watch import PUBLISHER, read  # noqa: E402

from app.__main__ import main  # noqa: E402
from app.analyze.pipeline import cached_robot  # noqa: E402
from app.analyze.write import write_bag, write_csv  # noqa: E402
from conftest import REPO  # noqa: E402

FRANKA = "/franka_robot_state_broadcaster"


@pytest.fixture(scope="module")
def robot():
    return cached_robot("panda").robot


def samples(robot, n: int, rate: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = 0.25 + np.arange(n) / rate
    q = rng.uniform(-1, 1, (n, robot.nq))
    qd = rng.normal(0, 0.1, (n, robot.nv))
    tau = rng.normal(0, 1, (n, robot.nv))
    return t, q, qd, tau


class Subscriber:
    """Every JointState message on some topics (reliable, keep all)."""

    def __init__(self, domain: int, topics):
        self.dp = DomainParticipant(domain)
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=10**8), Policy.History.KeepAll)
        self.readers = {n: DataReader(self.dp, Topic(self.dp, "rt" + n, JointState), qos=qos)
                        for n in topics}
        self.got = {n: [] for n in topics}

    def poll(self) -> int:
        for n, r in self.readers.items():
            self.got[n] += [s for s in r.take(N=1000) if getattr(s, "header", None) is not None]
        return min(len(v) for v in self.got.values())

    def until_done(self, proc: subprocess.Popen, timeout: float = 60.0) -> str:
        end = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < end:
            self.poll()
            time.sleep(0.01)
        out = proc.communicate(timeout=10)[0]
        time.sleep(0.3)
        self.poll()
        return out


def publish(log: Path, domain: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "app", "publish", str(log), "--robot", "panda", "--domain-id",
         str(domain), "--qos", "reliable", "--wait", "30", *args],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_publish_sends_the_logs_samples_bit_for_bit_with_its_stamps(robot, domain, tmp_path):
    t, q, qd, tau = samples(robot, 120, 200.0)
    log = write_csv(tmp_path / "run.csv", robot.joint_names, [(t, q, qd, tau)])
    sub = Subscriber(domain, ["/joint_states"])
    out = sub.until_done(publish(log, domain))
    got = sub.got["/joint_states"]
    assert len(got) == len(t), out
    assert all(list(m.name) == list(robot.joint_names) for m in got)
    assert [stamp_ns(m) for m in got] == [int(round(x * 1e9)) for x in t]
    np.testing.assert_array_equal([m.position for m in got], q)
    np.testing.assert_array_equal([m.velocity for m in got], qd)
    np.testing.assert_array_equal([m.effort for m in got], tau)
    assert "publish: 120 samples" in out


def test_publish_on_the_franka_pair_from_a_bag(robot, domain, tmp_path):
    t, q, _, tau = samples(robot, 60, 100.0, seed=1)
    log = write_bag(tmp_path / "bag", robot.joint_names, [(t, q, None, tau)], storage="mcap")
    topics = [f"{FRANKA}/measured_joint_states", f"{FRANKA}/external_joint_torques"]
    sub = Subscriber(domain, topics)
    out = sub.until_done(publish(log, domain, "--to-topic", topics[0], "--to-effort-topic",
                                 topics[1]))
    state, effort = sub.got[topics[0]], sub.got[topics[1]]
    assert len(state) == len(effort) == len(t), out
    assert [stamp_ns(m) for m in state] == [stamp_ns(m) for m in effort]
    np.testing.assert_array_equal([m.position for m in state], q)
    np.testing.assert_array_equal([m.effort for m in effort], tau)
    assert all(len(m.effort) == 0 for m in state) and all(len(m.position) == 0 for m in effort)


def test_publish_loop_keeps_time_going_forward_until_ctrl_c(robot, domain, tmp_path):
    t, q, _, tau = samples(robot, 20, 100.0, seed=2)
    log = write_csv(tmp_path / "run.csv", robot.joint_names, [(t, q, None, tau)])
    sub = Subscriber(domain, ["/joint_states"])
    proc = publish(log, domain, "--loop", "--speed", "4")
    end = time.monotonic() + 60
    while sub.poll() < 50 and time.monotonic() < end:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    out = sub.until_done(proc)
    assert proc.returncode == 0, out
    got = sub.got["/joint_states"]
    assert len(got) >= 50
    ns = np.array([stamp_ns(m) for m in got])
    assert np.all(np.diff(ns) > 0), "time goes forward across the loops"
    # Each pass is the log again, shifted by its span and one interval (0.2 s in all).
    np.testing.assert_array_equal([m.effort for m in got[20:40]], tau)
    assert ns[20] - ns[0] == int(round(0.2e9))


def test_a_stream_faster_than_the_estimator_is_decimated_and_counted(robot, panda_truth, domain,
                                                                      tmp_path, capsys):
    """1 kHz for 1.5 s with a push from 0.6 s (global searches take milliseconds each): the
    watch estimates what it can, counts the rest, and says so; the table has a row per
    estimate. How many it keeps up with depends on the machine: not asserted here
    (benchmarks/live_latency.py measures it)."""
    n = 1500
    t = 0.001 + np.arange(n) / 1000.0
    q = np.tile([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8], (n, 1))
    push = panda_truth.contact(q[0], panda_truth.cyl[5], 0.5, 0.4, 20.0).tau
    effort = (t > 0.6)[:, None] * push + np.random.default_rng(3).normal(0, 0.02, (n, 7))
    path = tmp_path / "samples.npz"
    np.savez(path, names=np.array(robot.joint_names), t=t, q=q, effort=effort)
    pub = subprocess.Popen([sys.executable, str(PUBLISHER), str(path), "--domain", str(domain)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rc = main(["watch", "--robot", "panda", "--domain-id", str(domain), "--qos", "reliable",
               "--until-idle", "1.5", "--max-lag", "0.01", "--out", str(tmp_path / "live")])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "sent 1500" in pub.communicate(timeout=60)[0]
    import re

    m = re.search(r"watch: (\d+) samples, (\d+) estimated, (\d+) skipped", text)
    samples_, estimated, skipped = (int(x) for x in m.groups())
    assert samples_ == n and estimated + skipped == n, text
    assert len(read(tmp_path / "live" / "live-estimates.csv")) == estimated + 1
    if skipped:
        assert "estimator behind the input: estimated" in text
    assert "onset on" in text
