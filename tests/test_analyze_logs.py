"""Logs of the project's own MuJoCo simulation, written in every format the analysis reads
(CSV, rosbag2 sqlite3, rosbag2 MCAP, plain MCAP) with rosbags' writer and read back: the
samples come back bit for bit, and the analysis' estimates are those of calling the
estimator directly on the same samples. Bad logs give a LogError naming what was expected
and found, and leave no output behind."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from app.analyze import AnalysisOptions, LogError, LogSource, analyze_log, log_source  # noqa: E402
from app.analyze.pipeline import tau_ext_stream  # noqa: E402
from app.analyze.write import write_bag, write_csv  # noqa: E402
from app.sim import ObstacleScenario  # noqa: E402
from app.sim.observed import momentum_observer  # noqa: E402
from conftest import LWR7  # noqa: E402
from estimator import RobotModel, verdict  # noqa: E402

DURATION = 2.2  # [s] of the obstacle run: free motion, then the first contact (from ~1.4 s)
FORMATS = ("csv", "sqlite3", "mcap", "plain-mcap")


@pytest.fixture(scope="module")
def run():
    """(t, q, qd, tau_motor, tau_ext_observed) of the lwr7 obstacle run, as arrays."""
    sc = ObstacleScenario("lwr7", observer=momentum_observer(RobotModel.from_mjcf(LWR7)))
    steps = sc.run(DURATION)
    return {
        "t": np.array([s.t for s in steps]), "q": np.array([s.q for s in steps]),
        "qd": np.array([s.qd for s in steps]), "tau_motor": np.array([s.tau_motor for s in steps]),
        "tau_ext": np.array([s.tau_ext_observed for s in steps]),
        "contact": np.array([s.in_contact for s in steps]),
    }


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


def write_log(fmt: str, folder: Path, names, t, q, qd, effort) -> Path:
    chunks = [(t, q, qd, effort)]
    if fmt == "csv":
        return write_csv(folder / "run.csv", names, chunks)
    if fmt == "plain-mcap":
        bag = write_bag(folder / "bag", names, chunks, storage="mcap")
        plain = folder / "run.mcap"
        shutil.copy(next(bag.glob("*.mcap")), plain)  # an MCAP file on its own, no metadata
        shutil.rmtree(bag)
        return plain
    return write_bag(folder / f"run-{fmt}", names, chunks, storage=fmt)


def read_all(source: LogSource, names):
    chunks = list(source.chunks(names))
    return (np.concatenate([c.t for c in chunks]), np.concatenate([c.q for c in chunks]),
            np.concatenate([c.qd for c in chunks]), np.concatenate([c.effort for c in chunks]))


def read_table(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def direct_rows(robot, opts: AnalysisOptions, q, tau) -> list[tuple]:
    """(detected, link, s, phi, |F|, ambiguous, verdict, links) of ContactEstimator.update."""
    est = opts.estimator(robot)
    rows = []
    for k in range(len(q)):
        e = est.update(q[k], tau[k])
        v = verdict(robot, e)  # the word and the links it reports, not a count
        rows.append((False, "", math.nan, math.nan, math.nan, False, v.word, "") if e is None
                    else (True, e.body, e.s, e.phi, e.amplitude, e.ambiguous, v.word,
                          v.links_text))
    return rows


def table_rows(rows: list[dict]) -> list[tuple]:
    return [(r["detected"] == "True", r["link"], float(r["s"]), float(r["phi"]),
             float(r["force"]), r["ambiguous"] == "True", r["verdict"], r["links"])
            for r in rows]


def same(a: list[tuple], b: list[tuple]) -> bool:
    """Rows equal exactly, NaN equal to NaN."""
    def norm(row):
        return tuple("nan" if isinstance(x, float) and math.isnan(x) else x for x in row)
    return [norm(r) for r in a] == [norm(r) for r in b]


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_gives_back_the_samples_and_the_estimators_own_estimates(
    fmt, run, robot, tmp_path
):
    names = robot.joint_names
    path = write_log(fmt, tmp_path, names, run["t"], run["q"], run["qd"], run["tau_ext"])
    source = log_source(path)
    t, q, qd, effort = read_all(source, names)
    # CDR and repr() carry float64 exactly; bag times go through integer nanoseconds.
    assert np.array_equal(q, run["q"]) and np.array_equal(qd, run["qd"])
    assert np.array_equal(effort, run["tau_ext"])
    assert np.max(np.abs(t - run["t"])) < 1e-9
    opts = AnalysisOptions(robot="lwr7", tare="none", table=tmp_path / "est.csv")
    result = analyze_log(source, opts)
    assert result.samples == result.estimated == len(run["t"])
    assert same(table_rows(read_table(tmp_path / "est.csv")),
                direct_rows(robot, opts, run["q"], run["tau_ext"]))
    # The simulated post is touched from ~1.4 s on: one contact, found there.
    (contact,) = result.contacts
    t_touch = run["t"][np.argmax(run["contact"])]
    assert abs(contact.start - t_touch) < 0.05, (contact.start, t_touch)


def test_joints_are_matched_by_name_in_any_order(run, robot, tmp_path):
    names = robot.joint_names
    perm = np.array([3, 0, 6, 1, 5, 2, 4])
    path = write_csv(tmp_path / "shuffled.csv", [names[i] for i in perm],
                     [(run["t"], run["q"][:, perm], run["qd"][:, perm], run["tau_ext"][:, perm])])
    _, q, _, effort = read_all(log_source(path), names)
    assert np.array_equal(q, run["q"]) and np.array_equal(effort, run["tau_ext"])


def test_franka_ros2_topic_pair_pairs_each_external_torque_with_its_joint_state(
    run, robot, tmp_path
):
    names = [f"fr3_joint{k}" for k in range(1, 8)]  # franka_ros2 names; the robot's are A1..A7
    bag = write_bag(
        tmp_path / "franka", names, [(run["t"], run["q"], run["qd"], run["tau_ext"])],
        topic="/franka_robot_state_broadcaster/measured_joint_states",
        effort_topic="/franka_robot_state_broadcaster/external_joint_torques",
    )
    source = log_source(bag)
    assert source.effort_kind(robot.joint_names) == "external"
    with pytest.raises(LogError, match=r"no match for \['A1'"):
        list(source.chunks(robot.joint_names))  # fr3_joint<k> is not A<k>: said, not guessed
    names7 = tuple(f"panda_joint{k}" for k in range(1, 8))
    t, q, _, effort = read_all(source, names7)
    assert len(t) == len(run["t"])
    assert np.array_equal(q, run["q"]) and np.array_equal(effort, run["tau_ext"])


def test_measured_torques_go_through_the_momentum_observer(run, robot, tmp_path):
    names = robot.joint_names
    path = write_csv(tmp_path / "measured.csv", names,
                     [(run["t"], run["q"], run["qd"], run["tau_motor"])])
    stream = tau_ext_stream(log_source(path), robot, "measured", observer_gain=100.0)
    tau = np.concatenate([c[2] for c in stream])
    # The simulation's own observer ran with dt = 1 ms exactly; the log's dt comes from
    # differences of its times (1 ms to ~1e-15 s): the same up to rounding.
    err = np.max(np.abs(tau - run["tau_ext"]))
    assert err < 1e-6, err


def test_without_velocities_they_are_differentiated_and_the_contact_is_found_the_same(
    run, robot, tmp_path
):
    names = robot.joint_names
    with_qd = write_csv(tmp_path / "a.csv", names,
                        [(run["t"], run["q"], run["qd"], run["tau_motor"])])
    no_qd = write_csv(tmp_path / "b.csv", names, [(run["t"], run["q"], None, run["tau_motor"])])
    opts = AnalysisOptions(robot="lwr7", effort="measured", observer_gain=100.0, tare="none")
    (a,) = analyze_log(log_source(with_qd), opts).contacts
    (b,) = analyze_log(log_source(no_qd), opts).contacts
    # Backward differences lag the velocity by half a sample: the observer's output by ~1 ms.
    assert abs(a.start - b.start) <= 0.01 and a.links[0][0] == b.links[0][0]


def test_rate_estimates_every_nth_sample(run, robot, tmp_path):
    path = write_csv(tmp_path / "r.csv", robot.joint_names,
                     [(run["t"], run["q"], run["qd"], run["tau_ext"])])
    result = analyze_log(log_source(path), AnalysisOptions(robot="lwr7", tare="none", rate=100.0))
    assert result.estimated == math.ceil(len(run["t"]) / 10)  # 1 kHz log at 100 Hz


def test_kuka_convention_and_unit_options_convert_to_seconds_radians_newton_metres(
    run, robot, tmp_path
):
    from app.analyze.csvlog import CONVENTIONS, layout_with

    n = 50
    path = tmp_path / "kuka.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *[f"A{k}" for k in range(1, 8)],
                    *[f"ExtTorque_A{k}" for k in range(1, 8)]])
        for i in range(n):
            w.writerow([repr(1000.0 * float(run["t"][i])), *np.degrees(run["q"][i]).tolist(),
                        *(1000.0 * run["tau_ext"][i]).tolist()])
    layout = layout_with(CONVENTIONS["kuka"], time_scale=1e-3, torque_scale=1e-3)
    chunks = list(LogSource(path, "csv", layout).chunks(robot.joint_names))
    t = np.concatenate([c.t for c in chunks])
    q = np.concatenate([c.q for c in chunks])
    effort = np.concatenate([c.effort for c in chunks])
    assert chunks[0].qd is None
    assert np.allclose(t, run["t"][:n], atol=1e-12)
    assert np.allclose(q, run["q"][:n], atol=1e-12)
    assert np.allclose(effort, run["tau_ext"][:n], atol=1e-12)
