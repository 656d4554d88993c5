"""The analyzer's recording in columns (issue 24): at the record rate, every recorded step
holds the arm, the torques and the estimate, with the values the estimator gives on the same
samples (an independent run of ``ContactEstimator.update``); the landscape is drawn at the
onset and every 0.5 s of log time in contact; the file verifies with ``rerun rrd verify``."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from app.analyze import AnalysisOptions, analyze_log, log_source
from app.analyze.record import LANDSCAPE_PERIOD
from app.analyze.write import write_csv
from conftest import LWR7
from estimator import RobotModel

RATE = 30.0  # [Hz] record rate
SECONDS = 1.6  # 0.6 s still, 1 s in contact
Q0 = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad]


def push_log(robot: RobotModel, seconds: float, seed: int = 0):
    """(t, q, tau_ext) at 1 kHz: still for 0.6 s, then moving slowly (0.1 rad sine) under a
    20 N push on link5 (the model's own Jacobian), 0.02 N m seeded noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * 1000)) / 1000.0
    moving = t >= 0.6
    q = Q0 + 0.1 * np.sin(0.5 * np.where(moving, t - 0.6, 0.0))[:, None] * np.ones(7)
    tau = rng.normal(0.0, 0.02, (len(t), 7))
    k5 = next(i for i, s in enumerate(robot.segments) if s.body == "link5")
    s_push = 0.5 * (robot.s_bounds[k5] + robot.s_bounds[k5 + 1])
    for i in np.flatnonzero(moving):
        tau[i] += robot.point_jacobian(q[i], s_push).T @ (
            20.0 * robot.direction(q[i], s_push, 0.0))
    return t, q, tau


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    robot = RobotModel.from_mjcf(LWR7)
    d = tmp_path_factory.mktemp("rec")
    t, q, tau = push_log(robot, SECONDS)
    log = write_csv(d / "push.csv", robot.joint_names, [(t, q, None, tau)])
    opts = AnalysisOptions(robot="lwr7", tare="none", noise_std=0.02, recording=d / "push.rrd",
                           record_rate=RATE)
    analyze_log(log_source(log), opts)
    est = opts.estimator(robot)
    estimates, events = [], []
    for k in range(len(t)):
        estimates.append(est.update(q[k], tau[k]))
        events.append(est.last_event)
    return robot, d / "push.rrd", t, q, estimates, events


def _columns(path: Path) -> dict[str, dict[int, dict]]:
    from rerun.chunk import RrdReader

    rows: dict[str, dict[int, dict]] = defaultdict(dict)
    for chunk in RrdReader(path).stream():
        b = chunk.to_record_batch()
        if "step" not in b.schema.names:
            continue
        cols = {n: _pylist(b.column(n)) for n in b.schema.names
                if n not in ("rerun.controls.RowId", "log_time")}  # wall-clock nanoseconds
        for i, step in enumerate(cols["step"]):
            rows[str(chunk.entity_path)].setdefault(step, {}).update(
                {n: v[i] for n, v in cols.items() if v[i] is not None})
    return rows


def _pylist(column) -> list:
    """A column's values; durations (sim_time) as integer nanoseconds."""
    import pyarrow as pa

    if pa.types.is_duration(column.type):
        column = column.cast(pa.int64())
    return column.to_pylist()


def _with(rows, path: str, column: str) -> list[int]:
    """The steps at which ``path`` has a value of ``column`` (not a Clear)."""
    return sorted(k for k, row in rows[path].items() if column in row)


def _expected_steps(t, estimates, events):
    """The decimation rule, written again: a step at least 1 / RATE after the last recorded
    one, or an onset / release; and the full steps among them (landscape)."""
    steps, full, t_next, t_full, had = [], [], -math.inf, -math.inf, None
    for k, (e, ev) in enumerate(zip(estimates, events, strict=True)):
        if t[k] < t_next and ev not in ("onset", "release"):
            continue
        t_next = t[k] + 1.0 / RATE
        steps.append(k)
        if ev in ("onset", "release") or (e is not None) != had or (
                e is not None and t[k] >= t_full):
            full.append(k)
            t_full = t[k] + LANDSCAPE_PERIOD
        had = e is not None
    return steps, full


def test_each_recorded_step_holds_the_estimators_values(analyzed):
    robot, path, t, q, estimates, events = analyzed
    rows = _columns(path)
    steps, full = _expected_steps(t, estimates, events)
    hit = [k for k in steps if estimates[k] is not None]
    assert len(hit) >= 25 and events[hit[0]] == "onset"
    assert _with(rows, "/plots/torque/measured", "Scalars:scalars") == steps
    assert _with(rows, "/plots/s/estimate", "Scalars:scalars") == hit
    for k in hit:
        e = estimates[k]
        assert rows["/plots/s/estimate"][k]["Scalars:scalars"] == [e.s]
        assert rows["/plots/force/estimate"][k]["Scalars:scalars"] == [e.amplitude]
        np.testing.assert_allclose(rows["/plots/torque/explained"][k]["Scalars:scalars"],
                                   e.tau_explained, rtol=0, atol=0)
        np.testing.assert_allclose(rows["/world/estimate/point"][k]["Points3D:positions"],
                                   [e.surface_point], rtol=1e-6, atol=1e-7)  # float32
    state = robot.backbone(q[hit[-1]])
    for seg in range(len(robot.segments)):
        got = rows[f"/world/arm/segment_{seg}"][hit[-1]]["Transform3D:translation"]
        np.testing.assert_allclose(got, [state.origin[seg]], rtol=1e-6, atol=1e-7)
    landscape = _with(rows, "/landscape/cost", "DepthImage:buffer")
    assert landscape == [k for k in full if estimates[k] is not None]
    assert len(landscape) == math.ceil((t[hit[-1]] - t[hit[0]]) / LANDSCAPE_PERIOD + 1e-9)


def test_each_full_step_holds_what_the_apps_recorder_logs(analyzed, tmp_path):
    """The full steps, sent in columns with the block, hold what RunRecorder.log_step (the
    app's recorder, a log call per entity) writes for the same sample and estimate (the
    independent run's): every entity, component and value at that step, sim_time
    included (the log's times off the millisecond grid: a log call rounds seconds to
    nanoseconds where a time column truncates); the solve time (wall clock) and the text
    log (its lines depend on the steps between) left out."""
    from app.recording import RunRecorder

    robot, _, t, q, estimates, events = analyzed
    tau = push_log(robot, SECONDS)[2]
    t = 4.2838888176 + t * (1.0 + 1e-7)  # odd times, as a Franka log's
    path = tmp_path / "odd.rrd"
    log = write_csv(tmp_path / "odd.csv", robot.joint_names, [(t, q, None, tau)])
    analyze_log(log_source(log), AnalysisOptions(robot="lwr7", tare="none", noise_std=0.02,
                                                 recording=path, record_rate=RATE))
    full = _expected_steps(t, estimates, events)[1]
    assert len(full) >= 3
    assert all(round(1e9 * t[k]) != int(1e9 * t[k]) for k in full)  # the two conversions differ
    with RunRecorder(tmp_path / "ref.rrd", robot, flush_interval=1.0) as ref:
        for k in full:
            ref.log_step(k, q=q[k], tau_measured=tau[k], estimate=estimates[k],
                         sim_time=float(t[k]), event=events[k])
    want, got = _columns(tmp_path / "ref.rrd"), _columns(path)
    skip = ("/events", "/plots/search/solve_time_ms")
    entities = {e for e in want if e not in skip}
    assert len(entities) >= 40
    for k in full:
        at_k = {e for e in got if k in got[e] and e not in skip}
        assert at_k == {e for e in entities if k in want[e]}, k
        for e in at_k:
            assert got[e][k] == want[e][k], (k, e)


def test_blocks_of_any_size_hold_the_same_rows(analyzed, tmp_path, monkeypatch):
    """Held steps sent in blocks of 5 steps or 2 full steps (the block boundaries fall
    between a full step and its column steps): the same rows as one block, entity by
    entity and step by step (solve time aside)."""
    import app.analyze.record as record

    robot, path, t, q, estimates, events = analyzed
    monkeypatch.setattr(record, "BLOCK", 5)
    monkeypatch.setattr(record, "FULL_BLOCK", 2)
    small = tmp_path / "small.rrd"
    tau = push_log(robot, SECONDS)[2]
    log = write_csv(tmp_path / "push.csv", robot.joint_names, [(t, q, None, tau)])
    analyze_log(log_source(log), AnalysisOptions(robot="lwr7", tare="none", noise_std=0.02,
                                                 recording=small, record_rate=RATE))
    want, got = _columns(path), _columns(small)
    want.pop("/plots/search/solve_time_ms")
    got.pop("/plots/search/solve_time_ms")
    assert got == want


def test_the_recording_verifies(analyzed):
    path = analyzed[1]
    rerun = Path(sys.executable).with_name("rerun")
    if not rerun.exists():
        pytest.skip("no rerun command in this environment")
    r = subprocess.run([str(rerun), "rrd", "verify", str(path)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr


def test_recording_asks_the_sdk_allocator_to_return_freed_pages(tmp_path):
    """A process that records before importing rerun starts the Rerun SDK's mimalloc heap
    with MIMALLOC_PURGE_DELAY=0 (half the resident growth of a long in-contact analysis is
    freed pages it keeps otherwise); mimalloc's own verbose start-up says the option it
    read. A value the user set is kept."""
    code = (
        "import sys; from pathlib import Path; from estimator import RobotModel\n"
        "from app.analyze.record import LogRecording\n"
        f"r = LogRecording(Path(sys.argv[1]), RobotModel.from_mjcf({str(LWR7)!r}), 30.0, 'x')\n"
        "r.close(None)\n"
    )
    for given, expected in ((None, "0"), ("250", "250")):
        env = {k: v for k, v in os.environ.items()
               if k != "MIMALLOC_PURGE_DELAY"}
        env["MIMALLOC_VERBOSE"] = "1"
        if given is not None:
            env["MIMALLOC_PURGE_DELAY"] = given
        out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "r.rrd")],
                             capture_output=True, text=True, env=env, check=True,
                             cwd=Path(__file__).resolve().parents[1])
        lines = [ln for ln in out.stderr.splitlines() if "option 'purge_delay'" in ln]
        assert lines and lines[0].split(":")[-1].split()[0] == expected, out.stderr[-2000:]
