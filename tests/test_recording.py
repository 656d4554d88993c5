"""Rerun recordings: written here, read back with rerun's own reader (no viewer, no display).

A short planar4 run (no contact, contact, release, contact again) is recorded once per
module; the tests check what the file holds against what the estimator returned in the
same run. A writer killed with SIGKILL leaves a readable file; the committed samples load
with the pinned rerun-sdk.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from app.metrics import contact_errors, location_error_mm  # noqa: E402
from app.recording import RecordingError, RunRecorder  # noqa: E402
from app.recording.recorder import verdict_line  # noqa: E402
from app.sim import StaticSim, add_noise  # noqa: E402
from app.truth import radial_contact  # noqa: E402
from estimator import ContactEstimator, RobotModel, verdict  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RECORDINGS = REPO / "recordings"
SHAPE = (16, 32)  # (n_phi, n_s): small, the test only reads it back
Q = np.array([0.5, -0.7, 0.9, -0.6])  # [rad] planar4
# Contact (True) or none per step: onset at 2, release at 8, onset again at 11.
CONTACT = [False, False, True, True, True, True, True, True, False, False, False, True, True]
RERUN_BIN = Path(sys.executable).with_name("rerun")


@pytest.fixture(autouse=True)
def _strict_rerun():
    """Make rerun raise on bad log calls instead of warning (its default)."""
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def _contact(robot: RobotModel, sim: StaticSim, q, s: float, phi: float, f: float):
    """A radial force at (s, phi) of f [N]: (Truth, tau [N m] from MuJoCo)."""
    k, t = robot.locate(s)
    truth = radial_contact(sim, robot, q, int(k), float(t), phi, f)
    return truth, truth.tau


def _pydict(chunk) -> dict[str, list]:
    """A chunk's columns as Python lists, without the row ids and log_time (wall-clock
    nanoseconds would need pandas to become Python objects)."""
    batch = chunk.to_record_batch()
    return {name: batch.column(name).to_pylist() for name in batch.schema.names
            if name not in ("rerun.controls.RowId", "log_time")}


def read(path) -> dict[str, list[dict]]:
    """Every row of a recording by entity path: column -> value, plus "static"; temporal
    rows sorted by step. Works on files without a footer (a killed writer's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer/manifest": expected for a killed writer
        reader = RrdReader(path)
    rows = defaultdict(list)
    for chunk in reader.stream():
        d = _pydict(chunk)
        for i in range(chunk.num_rows):
            row = {k: v[i] for k, v in d.items()}
            rows[chunk.entity_path].append({"static": chunk.is_static, **row})
    for r in rows.values():
        r.sort(key=lambda row: (row.get("step") is not None, row.get("step") or 0))
    return rows


def column(rows: list[dict], name: str) -> dict[int, object]:
    """step -> value of a component column (temporal rows that have it)."""
    return {r.get("step"): r[name] for r in rows if not r["static"] and r.get(name) is not None}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Record the CONTACT schedule; return (path, estimates, taus, truths, events)."""
    robot = RobotModel.from_mjcf(REPO / "assets" / "planar4" / "planar4.xml")
    sim = StaticSim("planar4")
    est = ContactEstimator(robot, keep_samples=True)
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    estimates, taus, truths, events = [], [], [], []
    with RunRecorder(path, robot, landscape_shape=SHAPE, recording_name="test run") as rec:
        for i, touched in enumerate(CONTACT):
            truth, tau = _contact(robot, sim, Q, 0.35 + 0.03 * i, 0.0, 12.0)
            if not touched:
                truth, tau = None, np.zeros(robot.nv)
            e = est.update(Q, tau)
            rec.log_step(i, q=Q, tau_measured=tau, estimate=e, sim_time=0.01 * i, truth=truth,
                         event=est.last_event)
            estimates.append(e)
            taus.append(tau)
            truths.append(truth)
            events.append(est.last_event)
    return path, robot, estimates, taus, truths, events


def test_expected_entities_and_archetypes(run):
    path, robot = run[0], run[1]
    rows = read(path)
    expected = {  # entity -> (a component column it must have, static?)
        "/world": ("ViewCoordinates:xyz", True),
        "/world/arm/backbone": ("LineStrips3D:strips", False),
        "/world/estimate/point": ("Points3D:positions", False),
        "/world/estimate/force": ("Arrows3D:vectors", False),
        "/world/estimate/interval": ("LineStrips3D:strips", False),
        "/world/truth/point": ("Points3D:positions", False),
        "/world/truth/force": ("Arrows3D:vectors", False),
        "/landscape/cost": ("DepthImage:buffer", False),
        "/landscape/boundaries": ("LineStrips2D:strips", True),
        "/landscape/samples": ("Points2D:positions", False),
        "/landscape/estimate": ("Points2D:positions", False),
        "/landscape/truth": ("Points2D:positions", False),
        "/profile/curve": ("LineStrips2D:strips", False),
        "/profile/boundaries": ("LineStrips2D:strips", True),
        "/profile/estimate": ("LineStrips2D:strips", False),
        "/profile/truth": ("LineStrips2D:strips", False),
        "/plots/torque/measured": ("Scalars:scalars", False),
        "/plots/torque/explained": ("Scalars:scalars", False),
        "/events": ("TextLog:text", False),
        "/info": ("TextDocument:text", True),
    }
    for k in range(len(robot.segments)):
        expected[f"/world/arm/segment_{k}"] = ("Transform3D:translation", False)
        expected[f"/world/arm/segment_{k}/cylinder"] = ("Mesh3D:vertex_positions", True)
    for name in ("s/true", "s/estimate", "phi/true", "phi/estimate", "force/true",
                 "force/estimate", "error/location_mm", "error/direction_deg",
                 "error/amplitude_pct", "search/cost", "search/evaluations",
                 "search/solve_time_ms"):
        expected[f"/plots/{name}"] = ("Scalars:scalars", False)
    missing = sorted(set(expected) - set(rows))
    assert not missing, f"entities missing from the recording: {missing}"
    for entity, (col, static) in expected.items():
        have = [r for r in rows[entity] if r["static"] == static and r.get(col) is not None]
        assert have, f"{entity}: no {'static' if static else 'temporal'} {col} row"
    # Series styles are static, on the same entity as the values.
    assert any(r["static"] and r.get("SeriesLines:names") for r in rows["/plots/s/estimate"])
    assert any(r["static"] and r.get("SeriesPoints:names") for r in rows["/plots/torque/explained"])


def test_landscape_has_the_stated_shape_and_the_estimators_values(run):
    path, robot, estimates, taus = run[:4]
    buffers = column(read(path)["/landscape/cost"], "DepthImage:buffer")
    formats = column(read(path)["/landscape/cost"], "DepthImage:format")
    steps = [i for i, e in enumerate(estimates) if e is not None]
    assert sorted(buffers) == steps, "one landscape per step with an estimate"
    reference = ContactEstimator(robot)
    for i in steps:
        (fmt,) = formats[i]
        assert (fmt["height"], fmt["width"]) == SHAPE
        (buf,) = buffers[i]
        img = np.frombuffer(bytes(buf), dtype=np.float16).reshape(SHAPE)
        expect = reference.landscape(Q, taus[i], n_s=SHAPE[1], n_phi=SHAPE[0]).cost
        np.testing.assert_allclose(img.astype(float), expect, atol=2e-3)  # float16: 3 digits


def test_scalar_series_one_row_per_step_with_the_estimators_values(run):
    path, robot, estimates, taus, truths, _ = run
    rows = read(path)
    measured = column(rows["/plots/torque/measured"], "Scalars:scalars")
    assert sorted(measured) == list(range(len(CONTACT))), "one torque row per step"
    for i, tau in enumerate(taus):
        np.testing.assert_allclose(measured[i], tau, rtol=0, atol=0)
    with_est = [i for i, e in enumerate(estimates) if e is not None]
    assert with_est, "the run must have estimates"
    checks = {
        "/plots/s/estimate": lambda e: [e.s],
        "/plots/phi/estimate": lambda e: [e.phi],
        "/plots/force/estimate": lambda e: [e.amplitude],
        "/plots/search/cost": lambda e: [e.cost],
        "/plots/search/evaluations": lambda e: [float(e.evaluations)],
        "/plots/search/solve_time_ms": lambda e: [1000.0 * e.solve_time],
        "/plots/torque/explained": lambda e: list(e.tau_explained),
    }
    for entity, value in checks.items():
        got = column(rows[entity], "Scalars:scalars")
        assert sorted(got) == with_est, f"{entity}: rows at {sorted(got)}, estimates at {with_est}"
        for i in with_est:
            np.testing.assert_allclose(got[i], value(estimates[i]), rtol=1e-12, atol=0,
                                       err_msg=entity)
    s_true = column(rows["/plots/s/true"], "Scalars:scalars")
    assert {i: v[0] for i, v in s_true.items()} == {
        i: t.s for i, t in enumerate(truths) if t is not None
    }
    # Noise-free torques: the estimate sits on the truth, and the errors say so.
    loc = column(rows["/plots/error/location_mm"], "Scalars:scalars")
    assert loc and max(v[0] for v in loc.values()) < 1.0, loc
    # sim_time is a duration timeline.
    times = {r["step"]: r["sim_time"] for r in rows["/plots/torque/measured"] if not r["static"]}
    assert sorted(times) == list(range(len(CONTACT)))
    assert all(abs(times[i].total_seconds() - 0.01 * i) < 1e-6 for i in times)


def test_no_contact_steps_clear_the_estimate_and_events_are_logged(run):
    path, robot, estimates, _, _, events = run
    rows = read(path)
    cleared = column(rows["/world/estimate"], "Clear:is_recursive")
    none_steps = [i for i, e in enumerate(estimates) if e is None]
    assert sorted(cleared) == none_steps
    for entity in ("/landscape/cost", "/plots/s/estimate", "/plots/torque/explained"):
        assert set(column(rows[entity], "Clear:is_recursive")) >= set(none_steps), entity
    texts: dict[int, list[str]] = {}  # step -> every line logged at it, in order
    for r in rows["/events"]:
        if not r["static"] and r.get("TextLog:text") is not None:
            texts.setdefault(r["step"], []).extend(r["TextLog:text"])
    onsets = [i for i, ev in enumerate(events) if ev == "onset"]
    releases = [i for i, ev in enumerate(events) if ev == "release"]
    assert onsets == [2, 11] and releases == [8], events
    for i in onsets:  # the onset, then the estimate's verdict (its word, sentence, links)
        assert "contact onset" in texts[i][0]
        assert texts[i][-1] == verdict_line(verdict(robot, estimates[i]))
    for i in releases:
        assert texts[i] == ["contact released"]


def test_blueprint_is_embedded(run):
    reader = RrdReader(run[0])
    (recording,) = reader.recordings()
    assert recording.application_id == "torque-contact"
    (bp,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=bp):
        d = _pydict(chunk)
        for cls, origin in zip(d.get("ViewBlueprint:class_identifier", []),
                               d.get("ViewBlueprint:space_origin", []), strict=True):
            if cls and origin:
                views[origin[0]] = cls[0]
    assert views.get("world") == "3D"
    assert views.get("landscape") == "2D" and views.get("profile") == "2D"
    assert views.get("events") == "TextLog"
    for origin in ("plots/s", "plots/error", "plots/torque"):
        assert views.get(origin) == "TimeSeries", (origin, views)


def test_closed_recording_has_a_footer_and_verifies(run):
    store = RrdReader(run[0]).store()  # needs the footer that close() writes
    assert "/landscape/cost" in store.schema().entity_paths()
    if RERUN_BIN.exists():
        out = subprocess.run([str(RERUN_BIN), "rrd", "verify", str(run[0])],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr[-2000:]


WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    sys.path.insert(0, {repo!r})
    from app.recording import RunRecorder
    from estimator import ContactEstimator, RobotModel
    robot = RobotModel.from_mjcf({model!r})
    est = ContactEstimator(robot)
    q = np.array({q!r})
    tau = np.array([3.0, 2.0, 1.0, 0.5])
    with RunRecorder(sys.argv[1], robot, landscape_shape=(16, 32), flush_interval=0.1) as rec:
        for i in range(100000):
            rec.log_step(i, q=q, tau_measured=tau, estimate=est.update(q, tau))
            print(i, rec.steps_flushed, flush=True)
            time.sleep(0.005)
    """
)


def _stop_writer(tmp_path: Path, sig: int) -> tuple[Path, int]:
    """Run WRITER until it has flushed 20 steps, send it ``sig``; (file, steps flushed)."""
    script = tmp_path / "writer.py"
    script.write_text(WRITER.format(repo=str(REPO), model=str(REPO / "assets/planar4/planar4.xml"),
                                    q=Q.tolist()))
    path = tmp_path / "stopped.rrd"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, cwd=tmp_path,
        # A shell's background job inherits SIGINT ignored; Python then never raises
        # KeyboardInterrupt. Restore the default so the child behaves as under Ctrl-C.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    flushed, deadline = 0, time.monotonic() + 60
    try:
        for line in proc.stdout:
            flushed = int(line.split()[1])
            if flushed >= 20 or time.monotonic() > deadline:
                break
        proc.send_signal(sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert flushed >= 20, f"the writer flushed only {flushed} steps: {proc.stderr.read()[-2000:]}"
    return path, flushed


def test_killed_writer_leaves_a_readable_recording(tmp_path):
    """SIGKILL mid-run: no footer, but every step flushed before the kill reads back."""
    path, flushed = _stop_writer(tmp_path, signal.SIGKILL)
    rows = read(path)
    steps = sorted(column(rows["/plots/torque/measured"], "Scalars:scalars"))
    assert steps[: flushed] == list(range(flushed)), "every flushed step is in the file"
    assert len(column(rows["/landscape/cost"], "DepthImage:buffer")) >= flushed
    assert any(r["static"] for r in rows["/world/arm/segment_0/cylinder"])


def test_interrupted_writer_closes_its_recording(tmp_path):
    """Ctrl-C (SIGINT) mid-run: the context manager closes the file, footer included."""
    path, flushed = _stop_writer(tmp_path, signal.SIGINT)
    store = RrdReader(path).store()  # raises without the footer
    assert "/plots/torque/measured" in store.schema().entity_paths()
    steps = sorted(column(read(path)["/plots/torque/measured"], "Scalars:scalars"))
    assert len(steps) >= flushed and steps == list(range(len(steps)))


def test_cone_landscape_is_recorded_with_the_normal_profile_alongside(tmp_path):
    """A recorder with force_model="cone" logs the cone model's landscape (its own values)
    and the normal model's profile curve beside the cone's, on the same torques."""
    robot = RobotModel.from_mjcf(REPO / "assets" / "lwr7" / "lwr7.xml")
    sim = StaticSim("lwr7")
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])
    truth, tau = _contact(robot, sim, q, 0.8, 0.5, 15.0)
    est = ContactEstimator(robot, force_model="cone")
    path = tmp_path / "cone.rrd"
    with RunRecorder(path, robot, landscape_shape=SHAPE, force_model="cone") as rec:
        rec.log_step(0, q=q, tau_measured=tau, estimate=est.estimate(q, tau), truth=truth)
    rows = read(path)
    land = est.landscape(q, tau, n_s=SHAPE[1], n_phi=SHAPE[0])
    image = np.array(column(rows["/landscape/cost"], "DepthImage:buffer")[0], dtype=np.uint8)
    cost = image.view(np.float16).reshape(SHAPE).astype(float)
    assert np.allclose(cost, land.cost, atol=2e-3)  # float16
    assert column(rows["/profile/normal"], "LineStrips2D:strips")
    with pytest.raises(RecordingError, match="force_model"):
        RunRecorder(tmp_path / "x.rrd", robot, force_model="magic")


def test_recorded_errors_are_app_metrics_between_surface_points(tmp_path):
    """A recorded run's location error is app.metrics' on the same estimate (surface points),
    not the distance between axis points; direction and amplitude likewise."""
    robot = RobotModel.from_mjcf(REPO / "assets" / "lwr7" / "lwr7.xml")
    sim = StaticSim("lwr7")
    q = np.array([0.4, 0.7, 0.3, -1.1, 0.5, 0.9, 0.2])
    rng = np.random.default_rng(5)
    path, expected, axis = tmp_path / "err.rrd", {}, {}
    with RunRecorder(path, robot, landscape_shape=SHAPE, flush_interval=0.0) as rec:
        for i, (s, phi) in enumerate([(0.62, -2.0), (0.8, 0.5), (0.95, 3.0)]):
            truth, tau = _contact(robot, sim, q, s, phi, 15.0)
            tau, sigma = add_noise(tau, snr_db=15.0, rng=rng)  # errors of several mm
            e = ContactEstimator(robot, noise_std=sigma).estimate(q, tau)
            rec.log_step(i, q=q, tau_measured=tau, estimate=e, truth=truth, landscape=False)
            expected[i] = contact_errors(e, truth)
            assert expected[i][0] == location_error_mm(e.surface_point, truth.surface_point)
            axis[i] = 1e3 * float(np.linalg.norm(e.point - truth.axis_point))
    rows = read(path)
    names = ("location_mm", "direction_deg", "amplitude_pct")
    for j, name in enumerate(names):
        got = column(rows[f"/plots/error/{name}"], "Scalars:scalars")
        assert sorted(got) == sorted(expected)
        for i, errors in expected.items():
            assert got[i][0] == pytest.approx(errors[j], rel=1e-12, abs=1e-12), (name, i)
    loc = column(rows["/plots/error/location_mm"], "Scalars:scalars")
    # The two definitions differ by more than rounding here (the estimated phi is off).
    assert max(abs(loc[i][0] - axis[i]) for i in loc) > 0.1


def test_bad_input_is_refused_with_a_message(tmp_path):
    robot = RobotModel.from_mjcf(REPO / "assets" / "planar4" / "planar4.xml")
    est = ContactEstimator(robot)
    tau = np.array([3.0, 2.0, 1.0, 0.5])
    with RunRecorder(tmp_path / "bad.rrd", robot, landscape_shape=SHAPE) as rec:
        with pytest.raises(RecordingError, match=r"shape \(4,\)"):
            rec.log_step(0, q=Q, tau_measured=tau[:3])
        wrong = est.landscape(Q, tau, n_s=8, n_phi=4)
        with pytest.raises(RecordingError, match=r"\(16, 32\)"):
            rec.log_step(0, q=Q, tau_measured=tau, estimate=est.estimate(Q, tau), landscape=wrong)
        with pytest.raises(RecordingError, match="level"):
            rec.log_event("x", level="LOUD")
    with pytest.raises(RecordingError, match="closed"):
        rec.log_step(1, q=Q, tau_measured=tau)
    with pytest.raises(RecordingError, match="truth: expected an app.truth.Truth"):
        rec2 = RunRecorder(tmp_path / "bad2.rrd", robot, landscape_shape=SHAPE)
        with rec2:
            rec2.log_step(0, q=Q, tau_measured=tau, truth=(0.5, 0.0))


# ---------------------------------------------------------------------------- committed samples
SAMPLES = sorted(RECORDINGS.glob("*.rrd"))


def _file_version(path: Path) -> tuple[int, int, int]:
    """The rerun-sdk version that wrote an .rrd (bytes 4-7 of its header: 0, minor, patch)."""
    head = path.read_bytes()[:8]
    assert head[:4] == b"RRF2", f"{path.name}: not an .rrd file (header {head!r})"
    return head[4], head[5], head[6]


@pytest.mark.skipif(not SAMPLES, reason="no committed recordings in recordings/ to check")
@pytest.mark.parametrize("path", SAMPLES, ids=[p.name for p in SAMPLES])
def test_committed_sample_loads_with_the_pinned_rerun_sdk(path):
    major, minor = (int(x) for x in rr.__version__.split(".")[:2])
    fmaj, fmin, _ = _file_version(path)
    assert fmaj == major and fmin in (minor, minor - 1), (
        f"{path.name} was written by rerun-sdk {fmaj}.{fmin}; this rerun-sdk "
        f"{rr.__version__} reads only {major}.{minor} and {major}.{minor - 1} files: "
        "re-record it (recordings/README.md has the command)"
    )
    reader = RrdReader(path)
    (recording,) = reader.recordings()
    assert recording.application_id == "torque-contact"
    assert reader.blueprints(), f"{path.name}: no blueprint embedded"
    paths = reader.store().schema().entity_paths()
    for entity in ("/landscape/cost", "/world/estimate/force", "/plots/torque/measured",
                   "/events"):
        assert entity in paths, f"{path.name}: {entity} missing"
    assert path.stat().st_size < 4e6, f"{path.name}: {path.stat().st_size / 1e6:.1f} MB"
    readme = (RECORDINGS / "README.md").read_text()
    assert path.name in readme, f"recordings/README.md does not list {path.name}"
    row = next(line for line in readme.splitlines() if path.name in line and "|" in line)
    assert f"{fmaj}.{fmin}." in row, f"README row of {path.name} does not give its version"


def test_recordings_readme_commands_run_and_help_lists_every_option(tmp_path):
    """Each command of recordings/README.md runs (to a temporary file, fewer steps)."""
    readme = (RECORDINGS / "README.md").read_text()
    found = re.findall(r"(\.venv/bin/python -m app\.recording [^`#\n]+)", readme)
    commands = [c.strip() for c in found if "--help" not in c]
    assert len(commands) >= 2, f"recordings/README.md lists too few commands: {commands}"
    for cmd in commands:
        args = cmd.split()[3:]
        args = [a for a in args if not a.endswith(".rrd")]
        if "--out" in args:
            args.remove("--out")
        out = tmp_path / "x.rrd"
        res = subprocess.run(
            [sys.executable, "-m", "app.recording", *args, "--out", str(out), "--steps", "6",
             "--quiet"], cwd=REPO, capture_output=True, text=True, timeout=120,
        )
        assert res.returncode == 0, f"{cmd}: {res.stderr[-2000:]}"
        steps = column(read(out)["/plots/torque/measured"], "Scalars:scalars")
        assert sorted(steps) == list(range(6)), cmd
    res = subprocess.run([sys.executable, "-m", "app.recording", "--help"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0
    for opt in ("--out", "--seed", "--snr-db", "--steps", "--every", "--landscape", "--quiet"):
        assert opt in res.stdout, f"--help does not explain {opt}"


def test_cylinder_mesh_is_trimeshs_closed_cylinder_wound_outward():
    """The segment mesh (numpy, no trimesh import) has trimesh's cylinder's volume, area and
    bounds (within float32 rounding), is watertight and wound outward, normals outward."""
    trimesh = pytest.importorskip("trimesh")
    from app.recording.layout import cylinder_mesh

    r, h = 0.05, 0.3
    m = cylinder_mesh(r, h, (1, 2, 3))
    v = np.array(m.vertex_positions.as_arrow_array().to_pylist())
    n = np.array(m.vertex_normals.as_arrow_array().to_pylist())
    mesh = trimesh.Trimesh(v, np.arange(len(v)).reshape(-1, 3), process=True)
    ref = trimesh.creation.cylinder(radius=r, height=h, sections=32)
    ref.apply_translation([0.0, 0.0, 0.5 * h])
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(ref.volume, rel=1e-6)  # > 0: wound outward
    assert mesh.area == pytest.approx(ref.area, rel=1e-6)
    np.testing.assert_allclose(mesh.bounds, ref.bounds, atol=1e-7)  # float32 positions
    f = v.reshape(-1, 3, 3)
    face_n = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    assert np.all(np.einsum("ij,ij->i", face_n, n.reshape(-1, 3, 3).mean(axis=1)) > 0)


def test_a_recorder_does_not_import_trimesh(tmp_path):
    code = ("import sys; from app.recording import RunRecorder; from estimator import RobotModel; "
            f"r = RunRecorder({str(tmp_path / 'x.rrd')!r}, RobotModel.from_mjcf("
            f"{str(REPO / 'assets' / 'lwr7' / 'lwr7.xml')!r})); r.close(); "
            "print('trimesh' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=300)
    assert r.stdout.strip() == "False", r.stderr
