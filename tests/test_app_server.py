"""The app's server without a browser: a real viser server in-process, driven by raw
websocket clients that speak viser's protocol (testsupport.raw_client.RawClient), and the
command line as a subprocess."""

import asyncio
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from app.live.server import ContactApp
from conftest import REPO
from testsupport.raw_client import RawClient, free_port


async def _connected(app, n=1):
    clients = [RawClient(app.url) for _ in range(n)]
    for c in clients:
        await c.connect()
    for c in clients:
        ok = await c.wait_for(
            lambda c=c: (
                c.replay_done
                and "Est. s" in c.labels
                and "/contact_handle" in c.owners
                and c.value("Update #")
            )
        )
        assert ok, "the panel never arrived"
    return clients


def test_shared_session_two_clients_see_one_drag(running):
    app = running()
    b = app.shared()

    async def scenario():
        a, c = await _connected(app, 2)
        target = b.last_view.truth.surface_point + np.array([0.0, 0.0, -0.05])
        await a.drag(target, "start")
        await a.drag(target + [0.2, 0.2, 0.0], "update")  # off the arm
        await a.drag(target + [0.2, 0.2, 0.0], "end")
        surface = lambda: b.last_view.truth.surface_point  # noqa: E731
        assert await a.wait_for(
            lambda: not b.inputs.dragging and np.linalg.norm(surface() - target) > 1e-3
        )
        # Both clients end up with the same readout, the server's.
        want = b.panel.readouts["Est. s"].value
        for cl in (a, c):
            assert await cl.wait_for(
                lambda cl=cl: cl.value("Est. s") == b.panel.readouts["Est. s"].value
            )
        assert want not in ("", "—")
        # After the drag ended the handle was put on the snapped surface point.
        assert await c.wait_for(
            lambda: np.allclose(c.positions.get("/contact_handle", (9, 9, 9)), surface(), atol=1e-6)
        )
        # A slider moved by one client changes the shared state and the other's slider.
        await a.set_gui("|F| (N)", 35.0)
        assert await c.wait_for(lambda: b.session.contact.magnitude == 35.0)
        assert await c.wait_for(lambda: c.value("|F| (N)") == 35.0)
        assert await c.wait_for(lambda: c.value("True |F| (N)") == "35.00")
        for cl in (a, c):
            await cl.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_the_force_arrow_tail_handle_turns_the_force_over_the_wire(running):
    """A browser drags the arrow's tail handle (viser's transform-controls messages): the
    shared contact's tilt follows, the tilt slider shows it, and after the drag the handle
    sits at the new arrow's tail."""
    app = running()
    b = app.shared()

    async def scenario():
        (a,) = await _connected(app, 1)
        assert await a.wait_for(lambda: "/force_handle" in a.owners)
        s = b.session
        c = s.contact
        st = s.robot.backbone(s.q)
        R = st.R_world_segment[c.segment]
        u = math.cos(c.phi) * R[:, 0] + math.sin(c.phi) * R[:, 1]
        w = np.cross(R[:, 2], u)
        d = math.cos(math.radians(40)) * u + math.sin(math.radians(40)) * w
        tail = b.last_view.truth.surface_point - 0.3 * d  # farther than the arrow is long
        await a.drag(tail, "start", name="/force_handle")
        await a.drag(tail, "end", name="/force_handle")
        assert await a.wait_for(lambda: abs(math.degrees(s.contact.tilt) - 40.0) < 1e-6)
        assert await a.wait_for(lambda: abs(a.value("Off-radial tilt (deg)") - 40.0) < 0.05)
        along = lambda: float(b.last_view.truth.force @ d) / float(  # noqa: E731
            np.linalg.norm(b.last_view.truth.force))
        assert await a.wait_for(lambda: abs(along() - 1.0) < 1e-9)  # the view is made last
        f = b.last_view.truth.force
        assert float(f @ d) / float(np.linalg.norm(f)) == pytest.approx(1.0, abs=1e-9)
        from app.live.scene import _arrows

        new_tail = _arrows(b.last_view.truth.surface_point[None], f[None])[0, 0]
        assert await a.wait_for(lambda: np.allclose(
            a.positions.get("/force_handle", (9, 9, 9)), new_tail, atol=1e-6))
        await a.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_drag_events_are_coalesced_latest_wins(running):
    app = running()
    b = app.shared()
    updates_before = app.updates

    async def scenario():
        (a,) = await _connected(app)
        base = b.last_view.truth.surface_point
        await a.drag(base, "start")
        path = [base + 0.0005 * i * np.array([1.0, 0.0, 0.0]) for i in range(300)]
        for p in path:  # as fast as the socket takes them
            await a.drag(p, "update")
        await a.drag(path[-1], "end")
        want = b.session.snap(path[-1]).surface_point
        assert await a.wait_for(
            lambda: np.allclose(b.last_view.truth.surface_point, want, atol=1e-9)
        )
        await a.close()

    asyncio.run(scenario())
    made = app.updates - updates_before
    assert b.inputs.coalesced > 0
    assert made < 302, f"{made} updates for 302 drag events: not coalesced"
    assert app.errors == []


def test_per_client_sessions_are_independent(running):
    app = running(per_client=True)

    async def scenario():
        a, c = await _connected(app, 2)
        assert await a.wait_for(lambda: len(app.bindings) == 2)
        await a.set_gui("|F| (N)", 42.0)
        assert await a.wait_for(lambda: a.value("True |F| (N)") == "42.00")
        await c.pump(time.perf_counter() + 0.3)
        assert c.value("True |F| (N)") == "20.00"
        mags = sorted(bd.session.contact.magnitude for bd in app.bindings.values())
        assert mags == [20.0, 42.0]
        await a.close()
        assert await c.wait_for(lambda: len(app.bindings) == 1)
        await c.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_bad_values_over_the_wire_give_stated_readouts(running):
    app = running()
    b = app.shared()

    async def scenario():
        (a,) = await _connected(app)
        await a.set_gui("|F| (N)", 1e9)  # past the slider's end
        assert await a.wait_for(lambda: "clamped" in (a.value("Reason") or ""))
        assert await a.wait_for(lambda: a.value("|F| (N)") == 100.0)  # the slider is put back
        refused = app.gate.refused
        await a.set_gui("φ (deg)", float("nan"))  # refused: a log line, nothing anyone sees
        assert await a.wait_for(lambda: app.gate.refused == refused + 1)
        await a.pump(time.perf_counter() + 0.5)
        assert "clamped" in a.value("Reason") and math.isfinite(a.value("φ (deg)"))
        await a.set_gui("|F| (N)", 0.0)
        assert await a.wait_for(lambda: a.value("Status") == "NO CONTACT")
        await a.set_gui("A4 (deg)", 1e6)  # a joint far past its limit: clamped at the gate
        top = b.panel.joint_sliders[3].max  # the joint's limit, rounded inward to 0.1 deg
        assert await a.wait_for(lambda: b.session.q[3] == pytest.approx(math.radians(top)))
        assert await a.wait_for(lambda: a.value("A4 (deg)") == top)
        await a.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_moving_arm_plays_in_the_loop(running):
    app = running()
    b = app.shared()

    async def scenario():
        (a,) = await _connected(app)
        await a.click("Play moving arm")
        assert await a.wait_for(lambda: b.session.moving, timeout=5)
        assert await a.wait_for(
            lambda: b.last_view.sim_time is not None and b.last_view.sim_time > 2.0, timeout=20
        )
        assert await a.wait_for(lambda: b.last_view.estimate is not None, timeout=10)
        await a.click("Play moving arm")  # the same button stops it
        assert await a.wait_for(lambda: not b.session.moving, timeout=5)
        await a.close()

    asyncio.run(scenario())
    assert app.errors == []


# ---------------------------------------------------------------------------- Franka replay
def _franka_items():
    from app.franka.data import FrankaDataError
    from app.franka.replay import replay_items

    try:
        return replay_items()
    except FrankaDataError as exc:
        pytest.skip(f"Franka replay data not available: {exc}")


def test_replay_mode_highlights_the_touched_link_and_steps_through_touches():
    from app.live.scene import DIMMED_RGB, ESTIMATE_RGB

    items = _franka_items()
    app = ContactApp("panda", port=0, replay=True)
    try:
        b = app.shared()
        assert b.session.mode == "replay" and b.panel.mode.value == "Franka replay"
        assert b.panel.touch.value == "link 1: g1_2.csv (config 2)"
        b.inputs.add("touch_step", 1)
        b.inputs.add("touch_step", 1)
        b.inputs.add("touch_step", 7)  # nine clicks on "Next touch": d1_4 (link 4)
        app.step()
        k = b.session.replay_index
        assert k == 9 and b.panel.touch.value == "link 4: d1_4.csv (config 4)"
        item = items[k]
        sc = b.scene
        assert sc.highlight == item.true_body == "panda_link4"
        assert sc.touched_label.visible and sc.touched_label.text == "touched: panda_link4"
        robot = b.session.robot
        for seg_k, g in enumerate(sc._segment_geom):
            colour = tuple(sc._meshes[g].color)
            if robot.segments[seg_k].body == "panda_link4":
                assert colour != DIMMED_RGB and sc._meshes[g].opacity > 0.8
            else:
                assert colour == DIMMED_RGB and sc._meshes[g].opacity < 0.5
        np.testing.assert_allclose(
            sc.est_arrow.points[0, 1], item.estimate.surface_point, atol=1e-6
        )
        assert tuple(np.asarray(sc.est_arrow.colors).reshape(-1, 3)[0]) == ESTIMATE_RGB
        assert not sc.true_arrow.visible and not sc.handle.visible  # no true force
        p = b.panel
        assert p.readouts["True link"].value == "panda_link4 (link 4, touched)"
        assert p.readouts["Est. link"].value.startswith(item.estimate.body)
        assert p.readouts["True s"].value == "unknown (real data)"
        assert item.note in p.replay_note.content
        # The joint sliders show the recorded pose and are locked; so are the estimator
        # settings the recorded estimate did not use (Landscape still applies).
        assert all(sl.disabled for sl in p.joint_sliders)
        ignored = (p.method, p.force_model, p.budget, p.tracking, p.noise_on, p.snr, p.magnitude)
        assert all(h.disabled for h in ignored) and not p.landscape_on.disabled
        assert abs(p.joint_sliders[3].value - np.degrees(item.touch.q[3])) < 0.06
        # Back to the simulated contact: no highlight, the links in their own colours.
        b.inputs.put("mode", "static")
        app.step()
        assert b.session.mode == "static" and sc.highlight is None
        assert not sc.touched_label.visible and not any(sl.disabled for sl in p.joint_sliders)
        # (the DIRECT budget stays off under the profile search: nothing spends it)
        assert not any(h.disabled for h in ignored if h is not p.budget) and p.budget.disabled
    finally:
        app.close()
    assert app.errors == []


def test_moving_arm_disables_the_contact_and_pose_controls_and_obeys_the_settings():
    app = ContactApp("lwr7", port=0, seed=0)
    try:
        b = app.shared()
        p = b.panel
        b.inputs.put("moving", True)
        app.step()
        assert b.session.mode == "moving"
        locked = (p.magnitude, p.phi, p.tilt, p.segment, p.t_fraction, *p.joint_sliders)
        assert all(h.disabled for h in locked)
        assert not any(h.disabled for h in (p.method, p.tracking, p.snr, p.noise_on))
        assert p.tracking.value is True  # the scenario starts tracking
        b.inputs.put("method", "direct")
        app.step()
        assert b.session.settings.method == "direct" and p.method.value == "direct"
        b.inputs.put("moving", False)
        app.step()
        assert b.session.mode == "static" and not any(h.disabled for h in locked)
    finally:
        app.close()
    assert app.errors == []


def test_replay_without_data_is_disabled_in_the_panel(tmp_path):
    app = ContactApp("panda", port=0, replay_data=tmp_path / "missing")
    try:
        p = app.shared().panel
        # No Franka replay in the Mode list (the moving arm runs on the Panda too).
        assert p.mode.options == ("Simulated contact", "Moving arm") and not p.mode.disabled
        assert "Franka replay unavailable" in p.replay_info.content
        assert "not found" in p.replay_info.content
        assert p.touch.disabled and p.touch_next.disabled and p.touch_prev.disabled
    finally:
        app.close()
    from app.live.session import ReplayUnavailable

    with pytest.raises(ReplayUnavailable, match="not found"):
        ContactApp("panda", port=0, replay=True, replay_data=tmp_path / "missing")


# ---------------------------------------------------------------------------- the CLI
def _run_cli(*args, timeout=30):
    return subprocess.run(
        [sys.executable, "-m", "app", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_cli_help_explains_every_option():
    r = _run_cli("--help")
    assert r.returncode == 0
    for opt in (
        "--host",
        "--port",
        "--robot",
        "--snr-db",
        "--seed",
        "--record",
        "--per-client",
        "--replay-franka",
    ):
        assert opt in r.stdout
    assert "lwr7" in r.stdout and "planar4" in r.stdout and "panda" in r.stdout


def test_cli_replay_franka_needs_the_panda_and_its_data(tmp_path):
    r = _run_cli("--replay-franka", "--robot", "lwr7")
    assert r.returncode == 2 and "--robot panda" in r.stderr
    missing = tmp_path / "no_franka_data"
    r = subprocess.run(
        [sys.executable, "-m", "app", "--replay-franka"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
        env={**os.environ, "TORQUE_CONTACT_FRANKA_DATA": str(missing)},
    )
    assert r.returncode == 2, r.stderr
    assert "--replay-franka" in r.stderr and "not found" in r.stderr and str(missing) in r.stderr
    assert "Traceback" not in r.stderr
    from app.__main__ import app_kwargs, parse_args

    _franka_items()
    kw = app_kwargs(parse_args(["--replay-franka"]))  # implies --robot panda
    assert kw["robot"] == "panda" and kw["replay"] is True
    assert app_kwargs(parse_args([]))["robot"] == "lwr7"


def test_cli_rejects_a_bad_robot_and_bad_numbers():
    r = _run_cli("--robot", "nosuch")
    assert r.returncode == 2 and "nosuch" in r.stderr and "lwr7" in r.stderr
    r = _run_cli("--snr-db", "loud")
    assert r.returncode == 2 and "dB" in r.stderr
    r = _run_cli("--port", "99999")
    assert r.returncode == 2 and "port" in r.stderr


def test_stop_on_the_loops_own_thread_never_waits_for_the_wake_lock():
    """SIGTERM's handler calls app.stop() on the main thread, where `python -m app` runs the
    loop; the signal can land while the loop's Event.wait or Event.clear holds the wake
    event's lock. A CI run hung there for good (stop() set the event, which waits for that
    lock). Here the loop's thread holds the lock and calls stop(): it must return with the
    lock still held. If it waited, the timer would free it after 10 s and ``locked()`` says
    so."""
    app = ContactApp("lwr7", port=0, seed=0)
    try:
        threading.Timer(0.2, app.stop).start()  # another thread ends a first run() ...
        app.run()  # ... on this thread: the loop's thread from here on
        lock = app._wake._cond._lock  # the Lock an interrupted wait or clear holds
        lock.acquire()
        rescue = threading.Timer(10.0, lock.release)
        rescue.start()
        app.stop()
        held_after_stop = lock.locked()
        rescue.cancel()
        if held_after_stop:
            lock.release()
        assert held_after_stop, "stop() waited for the wake lock (a signal handler hangs)"
        app.run()  # stopped: returns at once
    finally:
        app.close()
    assert app.errors == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_starts_prints_the_url_and_stops_cleanly(sig, tmp_path):
    port = free_port()
    record = ["--record", str(tmp_path / "cli.rrd")] if sig == signal.SIGINT else []
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app",
            "--port",
            str(port),
            "--snr-db",
            "off",
            "--seed",
            "3",
            *record,
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        line = ""
        end = time.time() + 60
        while "open http" not in line and time.time() < end:
            line = proc.stdout.readline()
        assert f"open http://127.0.0.1:{port}" in line
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "torque-contact: stopped" in out and "Traceback" not in out
    if record:  # the recording was closed properly on Ctrl-C: it reads back
        from rerun.chunk import RrdReader

        entities = {c.entity_path for c in RrdReader(tmp_path / "cli.rrd").stream()}
        assert any(e.startswith("/world/truth") for e in entities), sorted(entities)


def test_record_writes_what_the_session_showed(tmp_path):
    pytest.importorskip("app.recording")
    from rerun.chunk import RrdReader

    path = tmp_path / "session.rrd"
    app = ContactApp("lwr7", port=0, record=path, snr_db=None)
    try:
        b = app.shared()
        for i in range(5):
            b.inputs.put("phi", 0.2 * i)
            app.step()
        b.inputs.put("magnitude", 0.0)  # a step without contact
        app.step()
        b.inputs.put("moving", True)
        app.step()
        for _ in range(3):
            app.step(timeout=0.05)
    finally:
        app.close()
    assert app.errors == []
    assert path.stat().st_size > 0
    entities = {c.entity_path for c in RrdReader(path).stream()}
    for want in (
        "/world/truth/force",
        "/world/estimate/force",
        "/landscape/cost",
        "/plots/error/location_mm",
        "/events",
        "/world/scene/post",
    ):
        assert any(e.startswith(want) for e in entities), (want, sorted(entities))
