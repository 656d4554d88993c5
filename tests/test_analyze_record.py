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
        cols = {n: b.column(n).to_pylist() for n in b.schema.names
                if n not in ("rerun.controls.RowId", "log_time")}  # wall-clock nanoseconds
        for i, step in enumerate(cols["step"]):
            rows[str(chunk.entity_path)].setdefault(step, {}).update(
                {n: v[i] for n, v in cols.items() if v[i] is not None})
    return rows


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
