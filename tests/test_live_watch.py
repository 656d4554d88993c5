"""``torque-contact watch`` on JointState messages that another process publishes over DDS
(tests/live_ros2_publisher.py: cyclonedds and its own copy of the ROS 2 types, none of the
project's code). The known answer is ``torque-contact analyze`` on the same samples written
as a rosbag2 (rosbags' writer, header stamps in nanoseconds as the publisher sends them),
tared over the watch's rest window: the two tables of estimates are equal, row for row and
character for character (every float written with repr).

Every participant stays on loopback (a unicast-only CYCLONEDDS_URI set here) in a domain of
its own drawn at random, so parallel runs do not see each other.
"""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from app.__main__ import main  # noqa: E402
from app.analyze.pipeline import cached_robot  # noqa: E402
from app.analyze.write import write_bag  # noqa: E402
from conftest import REPO  # noqa: E402

PUBLISHER = REPO / "tests" / "live_ros2_publisher.py"
FRANKA = "/franka_robot_state_broadcaster"
RATE = 200.0  # [Hz] of the published samples: the estimator keeps up with every one here
REST = 0.5  # [s] the watch's tare window


@pytest.fixture(scope="module")
def robot():
    return cached_robot("panda").robot


def touch_samples(robot, panda_truth, seed: int = 0, duration: float = 2.4) -> dict:
    """A still Panda with an offset on every joint (the tare's job), pushed on its
    forearm from 1.0 s to 1.6 s; seeded noise. Stamps start at 1 ms (a zero stamp is
    ROS 2's "not set")."""
    rng = np.random.default_rng(seed)
    n = int(duration * RATE)
    t = 0.001 + np.arange(n) / RATE
    q = np.tile([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8], (n, 1))
    geom = panda_truth.cyl[5]
    push = panda_truth.contact(q[0], geom, 0.5, 0.4, 20.0).tau
    ramp = np.clip((t - 1.0) / 0.1, 0, 1) * np.clip((1.6 - t) / 0.1, 0, 1)
    effort = (rng.normal(0, 0.3, robot.nv) + ramp[:, None] * push
              + rng.normal(0, 0.02, (n, robot.nv)))
    return {"names": np.array(robot.joint_names), "t": t, "q": q, "effort": effort}


def publish(tmp_path: Path, samples: dict, domain: int, *args: str) -> subprocess.Popen:
    path = tmp_path / "samples.npz"
    np.savez(path, **samples)
    return subprocess.Popen([sys.executable, str(PUBLISHER), str(path), "--domain", str(domain),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def watch(capsys, domain: int, out: Path, *args: str) -> str:
    rc = main(["watch", "--robot", "panda", "--domain-id", str(domain), "--every-sample",
               "--until-idle", "1.5", "--rest-seconds", str(REST), "--out", str(out), *args])
    text = capsys.readouterr().out
    assert rc == 0, text
    return text


def finished(pub: subprocess.Popen) -> str:
    text = pub.communicate(timeout=60)[0]
    assert pub.returncode == 0, text
    return text


def analyze(capsys, log: Path, out: Path, t0: float, *args: str) -> list[list[str]]:
    rc = main(["analyze", str(log), "--robot", "panda", "--rest", f"{t0!r}:{t0 + REST!r}",
               "--out", str(out), "--no-recording", "--no-progress", *args])
    text = capsys.readouterr().out
    assert rc == 0, text
    return read(out / f"{log.name}-estimates.csv")


def read(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        return list(csv.reader(f))


def first_stamp(t: float) -> float:
    """The time the stamp of t says (ns rounding, then sec + 1e-9 nanosec, as both read it)."""
    ns = int(round(t * 1e9))
    return ns // 10**9 + 1e-9 * (ns % 10**9)


@pytest.mark.slow  # 8-14 s each on a loaded 2-core machine (two processes, two analyses)
@pytest.mark.parametrize("effort", ["external", "measured"])
def test_watch_estimates_equal_analyze_on_the_same_samples(robot, panda_truth, domain, tmp_path,
                                                           capsys, effort):
    s = touch_samples(robot, panda_truth)
    pub = publish(tmp_path, s, domain, "--qos", "reliable")
    text = watch(capsys, domain, tmp_path / "live", "--qos", "reliable", "--effort", effort)
    assert f"sent {len(s['t'])}" in finished(pub)
    # With the observer, its first 5 / gain = 0.1 s are not estimated (it settles), as in
    # analyze; their rows say "settling".
    settling = int(np.sum(s["t"] < s["t"][0] + 0.1)) if effort == "measured" else 0
    n = len(s["t"])
    assert f"watch: {n} samples, {n - settling} estimated, 0 skipped" in text, text
    log = write_bag(tmp_path / "run", robot.joint_names, [(s["t"], s["q"], None, s["effort"])])
    expected = analyze(capsys, log, tmp_path / "an", first_stamp(s["t"][0]), "--effort", effort)
    got = read(tmp_path / "live" / "live-estimates.csv")
    assert len(got) == len(s["t"]) + 1  # a header and one row per sample
    assert got == expected
    detected = [r for r in got[1:] if r[1] == "True"]
    assert detected, "the push is found"
    assert "onset on" in text and "release after" in text
    assert (tmp_path / "live" / "live.rrd").stat().st_size > 0


def test_franka_topic_pair_best_effort_pairs_by_stamp_and_joint_name(robot, panda_truth, domain,
                                                                    tmp_path, capsys):
    """franka_ros2's two JointState topics with sensor-data QoS (best effort), joints in
    another order than the robot's: positions and efforts are paired by stamp and matched
    by name, the effort taken as external (the topic's convention), as analyze does."""
    s = touch_samples(robot, panda_truth, seed=1)
    order = np.array([3, 0, 6, 1, 5, 2, 4])
    shuffled = dict(s, names=s["names"][order], q=s["q"][:, order], effort=s["effort"][:, order])
    pub = publish(tmp_path, shuffled, domain, "--qos", "sensor-data", "--topic",
                  f"{FRANKA}/measured_joint_states", "--effort-topic",
                  f"{FRANKA}/external_joint_torques")
    text = watch(capsys, domain, tmp_path / "live", "--topic", f"{FRANKA}/measured_joint_states",
                 "--effort-topic", f"{FRANKA}/external_joint_torques")
    assert f"sent {len(s['t'])}" in finished(pub)
    assert "effort external" in text
    n = len(s["t"])
    assert f"watch: {n} samples, {n} estimated, 0 skipped (estimator behind), 0 lost" in text, (
        "best effort on loopback at 200 Hz lost samples: " + text)
    log = write_bag(tmp_path / "run", robot.joint_names, [(s["t"], s["q"], None, s["effort"])],
                    topic=f"{FRANKA}/measured_joint_states",
                    effort_topic=f"{FRANKA}/external_joint_torques")
    expected = analyze(capsys, log, tmp_path / "an", first_stamp(s["t"][0]))
    assert read(tmp_path / "live" / "live-estimates.csv") == expected


def test_a_publisher_that_stops_restarts_changes_rate_and_sends_bad_messages_is_followed(
        robot, panda_truth, domain, tmp_path, capsys):
    """1.5 s at 200 Hz; silent 1 s; its time starts again from 1 ms (a restarted driver),
    now at 100 Hz for 2.5 s, with one NaN message and one of another robot's joints. Each
    is said once (the silence at the end too), the watch goes on to the end, and every
    good sample is estimated."""
    a = np.arange(300) / 200.0
    b = np.arange(250) / 100.0
    t = np.concatenate([0.001 + a, 0.001 + b])
    send = np.concatenate([a, a[-1] + 1.0 + b])
    n = len(t)
    q = np.tile([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8], (n, 1))
    effort = np.random.default_rng(2).normal(0, 0.02, (n, robot.nv))
    bad = np.zeros(n, dtype=int)
    bad[400], bad[450] = 1, 2
    s = {"names": np.array(robot.joint_names), "t": t, "q": q, "effort": effort, "send": send,
         "bad": bad}
    pub = publish(tmp_path, s, domain, "--qos", "reliable")
    text = watch(capsys, domain, tmp_path / "live", "--qos", "reliable")
    assert f"sent {n}" in finished(pub)
    lines = text.splitlines()

    def once(part: str) -> None:
        assert sum(part in line for line in lines) == 1, f"{part!r} said once in:\n{text}"

    assert sum("no samples for 0.5 s" in line for line in lines) == 2, text  # pause, end
    once("samples again")
    once("time went back from 1.496 s to 0.001 s")
    once("rate changed from ~200 Hz to ~")
    new_rate = float(re.search(r"rate changed from ~200 Hz to ~(\d+) Hz", text).group(1))
    assert 90 <= new_rate <= 110  # 100 Hz; the two dropped messages make a window ~99 Hz
    once("non-finite position values")
    once("do not match the robot's")
    assert f"watch: {n - 2} samples, {n - 2} estimated, 0 skipped" in text, text
    assert "2 rejected" in text and "1 restarts, 2 stalls" in text
    assert "Traceback" not in text


def test_a_watch_behind_its_input_by_the_stamps_says_so(robot):
    """Stamped by this machine's clock (ROS 2's default) and 2 s old when estimated: the
    watch says it is behind, skipped or not; a log's stamps (another clock) say nothing.
    No DDS: the watch's state after a batch, set here."""
    import time

    from app.analyze import AnalysisOptions
    from app.ros.watch import Watch, WatchOptions

    lines: list[str] = []
    w = Watch(WatchOptions(domain=1, every_sample=True), AnalysisOptions(robot="panda"),
              say=lines.append)
    w._t_last = time.time() - 2.0
    w._say_behind()
    assert len(lines) == 1 and lines[0].startswith("behind the input: the newest sample is 2.")
    lines.clear()
    w._behind_said = -float("inf")
    w._t_last = 1.5  # a log's time
    w._say_behind()
    assert lines == []
