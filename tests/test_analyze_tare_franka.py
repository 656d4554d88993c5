"""The tare (rest windows given or found), the Franka extract read as logs through the
adapter, the recording's landing on a contact, and the command line's --jobs."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("rosbags")

from app.analyze import AnalysisOptions, analyze_log, log_source  # noqa: E402
from app.analyze.franka import franka_logs  # noqa: E402
from app.analyze.pipeline import tau_ext_stream  # noqa: E402
from app.analyze.tare import RestFinder, given_windows  # noqa: E402
from app.analyze.write import write_csv  # noqa: E402
from app.franka.data import default_data_dir, load_touches  # noqa: E402
from app.sim import StaticSim  # noqa: E402
from conftest import LWR7, REPO  # noqa: E402
from estimator import ContactEstimator, RobotModel  # noqa: E402

Q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad] a pose of the lwr7
BIAS = np.array([0.4, -0.7, 0.2, 0.5, -0.3, 0.25, -0.1])  # [N m] an offset like a real arm's
SIGMA = 0.01  # [N m] seeded sensor noise


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


@pytest.fixture(scope="module")
def push(robot):
    """A still arm, 1 kHz: rest 0-1 s, a 30 N push on link5 1-2 s, rest 2-3 s; the logged
    torque is J^T F (MuJoCo) + BIAS + noise. Returns (t, q, tau_logged, tau_true)."""
    state = robot.backbone(Q)
    k = next(i for i, s in enumerate(robot.segments) if s.body == "link5")
    seg = robot.segments[k]
    R = state.R_world_segment[k]
    axis = state.origin[k] + 0.5 * seg.length * R[:, 2]
    f = -30.0 * R[:, 0]  # pushes along -x onto the surface at +x
    tau_push = StaticSim(LWR7).torques(Q, axis + seg.radius * R[:, 0], f, "link5")
    t = np.arange(3000) * 1e-3
    touching = (t >= 1.0) & (t < 2.0)
    tau_true = np.where(touching[:, None], tau_push, 0.0)
    rng = np.random.default_rng(7)
    tau = tau_true + BIAS + rng.normal(0.0, SIGMA, tau_true.shape)
    return t, np.tile(Q, (len(t), 1)), tau, tau_true


def test_auto_tare_finds_the_rests_around_a_push_and_removes_the_bias(robot, push, tmp_path):
    t, q, tau, tau_true = push
    path = write_csv(tmp_path / "push.csv", robot.joint_names, [(t, q, None, tau)])
    result = analyze_log(log_source(path), AnalysisOptions(robot="lwr7", noise_std=SIGMA))
    # Windows of 0.5 s: 0-1 s and 2-3 s are rest; the push (still arm, torque off the last
    # rest's by 30 N's worth) is not.
    spans = [(round(w.t_start, 3), round(w.t_end, 3)) for w in result.tare]
    assert spans == [(0.0, 0.999), (2.0, 2.999)], spans
    for w in result.tare:  # the mean of 1000 noisy samples: sigma / sqrt(1000) = 0.3 mN m
        assert np.max(np.abs(w.bias - BIAS)) < 5 * SIGMA / np.sqrt(w.samples)
    (contact,) = result.contacts
    assert abs(contact.start - 1.0) <= 0.002 and abs(contact.end - 2.0) <= 0.002
    assert contact.links[0][0] == "link5" and abs(contact.peak_force - 30.0) < 1.0


def test_given_rest_windows_average_what_they_cover(robot, push):
    t, q, tau, _ = push
    stream = [(t, q, tau)]
    tare = given_windows([(0.1, 0.5), (2.5, 2.9)], stream, robot.nv)
    a, b = tare.windows
    assert a.samples == 401 and a.found == "given"
    assert np.allclose(a.bias, tau[100:501].mean(axis=0), atol=1e-12)
    assert np.allclose(tare.bias(np.array([0.0, 1.5, 2.6]), robot.nv),
                       [a.bias, a.bias, b.bias], atol=0)


def test_a_push_on_a_still_arm_is_not_taken_for_rest(robot, push):
    t, q, tau, _ = push
    finder = RestFinder(robot.nv, threshold=0.5, window=0.5)
    finder.feed(t[:2000], q[:2000], tau[:2000])  # rest, then the push: no rest after 1 s
    assert [w.t_end <= 1.0 for w in finder.tare().windows] == [True]


@pytest.fixture(scope="module")
def touches():
    if not default_data_dir().exists():
        pytest.skip(f"the Franka extract is not at {default_data_dir()}")
    return load_touches()


def test_franka_extract_through_the_adapter_gives_the_loaders_samples(touches):
    logs = franka_logs()
    assert [(lg.link, lg.source.name) for lg in logs] == [
        (tc.link, tc.source_file.rsplit("/", 1)[-1][:-4]) for tc in touches]
    robot = RobotModel.from_mjcf(REPO / "assets" / "panda" / "panda.xml")
    for lg, tc in zip(logs, touches, strict=True):
        chunks = list(lg.source.chunks(robot.joint_names))
        t = np.concatenate([c.t for c in chunks])
        q = np.concatenate([c.q for c in chunks])
        tau = np.concatenate([c.effort for c in chunks])
        rest = (t >= lg.rest[0]) & (t <= lg.rest[1])
        assert np.array_equal(tau[rest], tc.tau_rest)
        assert np.array_equal(q[~rest], tc.q_touch) and np.array_equal(tau[~rest], tc.tau_touch)
        assert np.allclose(q[rest].mean(axis=0), tc.q, atol=1e-15)
        tare = given_windows([lg.rest], tau_ext_stream(lg.source, robot, "external"), robot.nv)
        assert np.allclose(tare.windows[0].bias, tc.tau_bias, atol=1e-12)


def test_franka_touch_analyzed_as_a_log_estimates_as_the_report_does(touches):
    logs = franka_logs()
    lg, tc = logs[-1], touches[-1]  # a touch of link 7
    robot = RobotModel.from_mjcf(REPO / "assets" / "panda" / "panda.xml")
    opts = AnalysisOptions(robot="panda", tare="given", rest=(lg.rest,), noise_std=0.05)
    result = analyze_log(lg.source, opts)
    assert result.contacts, "the touch rows exceed the detection threshold"
    est = opts.estimator(robot)
    direct = [est.update(q, d) for q, d in zip(tc.q_touch, tc.delta_tau, strict=True)]
    bodies = {e.body for e in direct if e is not None}
    assert {b for c in result.contacts for b, _ in c.links} == bodies


def test_recording_opens_on_the_strongest_contact(robot, push, tmp_path):
    from rerun.chunk import RrdReader

    t, q, tau, _ = push
    path = write_csv(tmp_path / "push.csv", robot.joint_names, [(t, q, None, tau)])
    rrd = tmp_path / "push.rrd"
    result = analyze_log(log_source(path), AnalysisOptions(
        robot="lwr7", noise_std=SIGMA, recording=rrd, record_rate=10.0))
    (contact,) = result.contacts
    assert contact.steps == (1000, 1999)
    reader = RrdReader(rrd)
    assert "/world/estimate/point" in reader.store().schema().entity_paths()
    assert not list(tmp_path.glob(".*partial"))
    # The blueprint sent last loops the viewer over the contact's steps (the stock
    # recordings open at their end, after the release).
    panels = []
    for store in reader.blueprints():
        cols = {}
        for chunk in reader.stream(store=store):
            if str(chunk.entity_path) == "/time_panel":
                batch = chunk.to_record_batch()
                cols.update({n.split(":")[1]: batch.column(n).to_pylist()[0]
                             for n in batch.schema.names if n.startswith("TimePanelBlueprint:")})
        panels.append(cols)
    (focus,) = [p for p in panels if "time_selection" in p]
    assert focus["time_selection"] == [{"min": 1000, "max": 1999}]
    assert focus["timeline"] == ["step"]


def test_estimates_table_as_parquet_matches_the_csv(robot, push, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    t, q, tau, _ = push
    path = write_csv(tmp_path / "push.csv", robot.joint_names, [(t, q, None, tau)])
    for suffix in ("csv", "parquet"):
        analyze_log(log_source(path), AnalysisOptions(
            robot="lwr7", noise_std=SIGMA, rate=100.0, table=tmp_path / f"est.{suffix}"))
    table = pq.read_table(tmp_path / "est.parquet").to_pydict()
    with (tmp_path / "est.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(table["t"]) == 300
    assert [float(r["s"]) for r in rows if r["detected"] == "True"] == [
        s for s, d in zip(table["s"], table["detected"], strict=True) if d]


def test_command_line_runs_logs_in_parallel_processes(robot, push, tmp_path):
    t, q, tau, _ = push
    for name in ("a", "b"):
        write_csv(tmp_path / f"{name}.csv", robot.joint_names, [(t, q, None, tau)])
    out = subprocess.run(
        [sys.executable, "-m", "app", "analyze", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"),
         "--robot", "lwr7", "--noise-std", str(SIGMA), "--rate", "100", "--jobs", "2",
         "--no-recording", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )
    assert out.returncode == 0, out.stderr
    for name in ("a", "b"):
        assert f"{name}.csv: 3000 samples over 2.999 s (300 estimated)" in out.stdout
        assert (tmp_path / "out" / f"{name}-estimates.csv").is_file()
    assert out.stdout.count("on link5") == 2


def test_estimator_directly_agrees_with_the_pipeline_on_the_tared_push(robot, push, tmp_path):
    t, q, tau, tau_true = push
    path = write_csv(tmp_path / "push.csv", robot.joint_names, [(t, q, None, tau)])
    table = tmp_path / "est.csv"
    analyze_log(log_source(path), AnalysisOptions(robot="lwr7", noise_std=SIGMA, table=table))
    with table.open() as f:
        rows = list(csv.DictReader(f))
    est = ContactEstimator(robot, noise_std=SIGMA, min_torque=0.5)
    e = est.estimate(Q, tau_true[1500])  # the push without bias or noise
    s = np.array([float(r["s"]) for r in rows[1000:2000]])
    # Bias removed to 0.3 mN m and noise of 10 mN m per joint on 30 N: s within 5 mm.
    assert np.max(np.abs(s - e.s)) * robot.total_length < 0.005
