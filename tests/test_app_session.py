"""The app's state logic without a browser: app.live.session (drag -> snapped contact -> torques
-> estimate -> readouts), app.live.heatmap and app.live.gui.Inputs."""

import math

import numpy as np
import pytest

from app.live import heatmap
from app.live.gui import Inputs
from app.live.session import MAX_FORCE, NONE_TEXT, READOUT_LABELS, Session, readouts
from app.snapping import contact_frame
from conftest import assert_close
from estimator import verdict


@pytest.fixture
def lwr():
    return Session("lwr7", snr_db=None, seed=1)  # noise off unless a test turns it on


def _surface_of(session, segment, t, phi):
    st = session.robot.backbone(session.q)
    seg = session.robot.segments[segment]
    return contact_frame(st.origin[segment], st.R_world_segment[segment], seg.radius, t, phi)


def test_drag_snaps_simulates_estimates_and_fills_the_readouts(lwr):
    k = 4  # link5
    seg = lwr.robot.segments[k]
    _, surface, u = _surface_of(lwr, k, 0.3 * seg.length, 1.0)
    outward = -u
    problems = lwr.apply({"drag": surface + 0.03 * outward})  # 3 cm off the surface
    assert problems == []
    c = lwr.contact
    assert (c.segment, round(c.t, 9), round(c.phi, 9)) == (k, round(0.3 * seg.length, 9), 1.0)
    v = lwr.update()
    assert_close(v.truth.surface_point, surface, 1e-9, "snapped onto the surface")
    # Torques: MuJoCo's J^T F against the estimator's own point Jacobian (another code path).
    J = lwr.robot.point_jacobian(lwr.q, v.truth.s)
    assert_close(v.tau_true, J.T @ (c.magnitude * u), 1e-9, "tau_ext = J^T F")
    assert v.sigma == 0 and np.array_equal(v.tau_measured, v.tau_true)
    e = v.estimate
    assert e is not None and e.body == "link5" and not e.ambiguous
    assert np.linalg.norm(e.surface_point - surface) < 1e-3
    loc, ang, amp = v.errors
    assert loc < 1.0 and ang < 0.5 and abs(amp) < 0.5
    r = readouts(v)
    assert set(r) == set(READOUT_LABELS)
    assert r["Status"] == "LOCATED" and r["Reason"] == "on link5"  # the verdict's sentence
    assert r["True link"].startswith("link5") and r["Est. link"].startswith("link5")
    assert abs(float(r["Est. s"]) - float(r["True s"])) < 1e-3
    assert float(r["True |F| (N)"]) == pytest.approx(20.0)
    assert float(r["Location error (mm)"]) < 1.0
    assert int(r["Evaluations"]) > 0 and float(r["Solve time (ms)"]) > 0
    assert r["Noise σ (N m)"] == "off" and r["Update #"] == "1"
    assert v.image is not None and v.image.dtype == np.uint8 and v.image.ndim == 3


def test_contact_dragged_far_off_the_arm_snaps_back_onto_the_surface(lwr):
    lwr.apply({"drag": np.array([4.0, -3.0, 6.0])})
    v = lwr.update()
    k = v.truth.segment
    axis = v.truth.axis_point
    r = lwr.robot.segments[k].radius
    assert np.linalg.norm(v.truth.surface_point - axis) == pytest.approx(r, abs=1e-12)
    assert v.status != "ERROR", v.reason  # MuJoCo accepted the point as on the link


def test_joint_slider_at_its_limit_and_beyond_is_clamped_and_the_contact_rides_along(lwr):
    before = lwr.contact
    hi = lwr.upper[3]
    lwr.apply({("joint", 3): hi})
    v = lwr.update()
    assert v.q[3] == hi and v.message == ""  # exactly at the limit: no complaint
    lwr.apply({("joint", 3): hi + 1.0})  # a value typed past the limit
    v = lwr.update()
    assert v.q[3] == hi
    assert "clamped" in v.message and "clamped" in readouts(v)["Reason"]
    assert lwr.contact == before  # link coordinates unchanged
    _, surface, _ = _surface_of(lwr, before.segment, before.t, before.phi)
    assert_close(v.truth.surface_point, surface, 1e-12, "the contact moved with its link")
    assert v.status in ("LOCATED", "NO CONTACT") or v.status.startswith("AMBIGUOUS")


def test_zero_force_reads_no_contact(lwr):
    lwr.apply({"magnitude": 0.0})
    v = lwr.update()
    assert v.estimate is None and v.status == "NO CONTACT"
    r = readouts(v)
    assert "no force" in r["Reason"]
    assert r["Est. s"] == NONE_TEXT and r["Location error (mm)"] == NONE_TEXT
    assert v.image is None  # no torque, no landscape


def test_force_out_of_range_and_garbage_are_stated_not_raised(lwr):
    lwr.apply({"magnitude": 1e9})
    v = lwr.update()
    assert lwr.contact.magnitude == MAX_FORCE and "clamped" in v.message
    before = lwr.contact
    problems = lwr.apply({"phi": "north", "magnitude": float("nan")})
    assert problems == ["phi: expected a number, got 'north'"]
    assert lwr.contact == before  # the rejected batch changed nothing
    assert lwr.apply({"magnitude": float("nan")}) == ["|F|: expected a finite number, got nan"]
    v = lwr.update()
    assert "expected a finite number" in v.message and v.status == "LOCATED"


def test_noise_off_is_exact_and_very_high_noise_is_a_stated_no_contact(lwr):
    v = lwr.update()
    assert v.sigma == 0.0 and v.errors[0] < 0.5
    lwr.apply({"noise_on": True, "snr_db": -10.0})  # sigma = 3 x rms(tau)
    v = lwr.update()
    assert v.sigma > 0
    assert v.status == "NO CONTACT"
    assert "below the detection threshold" in v.reason and "noise" in v.reason
    lwr.apply({"snr_db": 500.0})  # out of range: clamped to the slider's 60 dB
    assert lwr.settings.snr_db == 60.0
    v = lwr.update()
    assert v.status == "LOCATED" and v.errors[0] < 5.0


def test_moderate_noise_gives_a_sensible_estimate():
    s = Session("lwr7", snr_db=20.0, seed=3)
    v = s.update()
    assert v.sigma == pytest.approx(np.sqrt(np.mean(v.tau_true**2)) / 10.0)
    assert v.estimate is not None and v.errors[0] < 60.0  # mm, 20 dB on this link


def test_unobservable_links_are_stated(lwr):
    # link1 (segment 0): only A1 moves it, and a radial force there makes no A1 torque.
    lwr.apply({"segment": 0, "t_fraction": 0.5, "phi": 0.3})
    v = lwr.update()
    assert v.status == "NO CONTACT" and "no joint torque" in v.reason
    # link2 (segment 1): two joints respond to three unknowns -> a flat valley.
    lwr.apply({"segment": 1})
    v = lwr.update()
    # The best point of the valley needs an implausible force: the valley is the story.
    assert v.status_text == "AMBIGUOUS (valley, implausible_force)" and "flat valley" in v.reason
    assert len(v.valley_lines) >= 1
    obs = lwr.probe_observability()
    assert obs.status[:3] == ("no torque", "valley", "valley")
    assert all(s == "ok" for s in obs.status[3:])
    assert not lwr.observability_stale()
    lwr.apply({("joint", 0): 0.5})
    assert lwr.observability_stale()


def test_phi_and_link_position_controls(lwr):
    lwr.apply({"segment": 5, "t_fraction": 2.0, "phi": math.radians(200)})  # 200 deg wraps
    c = lwr.contact
    assert c.segment == 5 and c.t == pytest.approx(lwr.robot.segments[5].length)
    assert c.phi == pytest.approx(math.radians(-160))
    v = lwr.update()
    assert abs(math.degrees(v.truth.phi) + 160) < 1e-9
    assert readouts(v)["True φ (deg)"] == "-160.0"


def test_off_radial_tilt_breaks_the_model_and_the_estimate_drifts(lwr):
    v0 = lwr.update()
    lwr.apply({"tilt": math.radians(60)})
    v = lwr.update()
    assert v.truth.surface_point == pytest.approx(v0.truth.surface_point)
    assert v.errors is None or v.errors[0] > v0.errors[0]  # worse (or not even found)


def test_a_tilted_push_under_known_noise_is_called_a_misfit():
    """With sensor noise on, a push 40 deg off the normal is reported as one the
    normal-force model cannot explain (the goodness-of-fit test), a normal one is not."""
    s = Session("lwr7", snr_db=40.0, seed=2)
    v0 = s.update()
    assert v0.estimate is not None and v0.estimate.model_fits
    assert "not those of one normal force" not in v0.reason
    s.apply({"tilt": math.radians(40)})
    v = s.update()
    assert v.estimate is not None and not v.estimate.model_fits
    assert "not those of one normal force" in v.reason and "fit p" in v.reason


def test_tracking_mode_goes_onset_then_local_and_keeps_a_history(lwr):
    lwr.apply({"tracking": True})
    k = 4
    seg = lwr.robot.segments[k]
    events = []
    for i in range(12):
        _, surface, _ = _surface_of(lwr, k, (0.2 + 0.05 * i) * seg.length, 0.8)
        lwr.apply({"drag": surface})
        v = lwr.update()
        events.append(v.event)
    assert events[0] == "onset" and events.count("local") >= 9
    t, loc, ang, amp = v.history
    assert len(t) == 12 and np.all(loc < 2.0)


def test_direct_method_with_its_budget(lwr):
    lwr.apply({"method": "direct", "direct_maxeval": 300})
    v = lwr.update()
    assert v.estimate.method == "direct"
    assert 300 <= v.estimate.evaluations <= 600  # budget plus the local polish
    lwr.apply({"direct_maxeval": 1})  # below the slider's range: clamped
    assert lwr.settings.direct_maxeval == 20
    assert lwr.apply({"method": "simplex"})  # rejected, stated
    assert lwr.settings.method == "direct"


def test_random_contact_is_seeded_and_reset_goes_home():
    a, b = Session("lwr7", seed=5), Session("lwr7", seed=5)
    assert a.random_contact() == b.random_contact()
    a.apply({"random_pose": True, ("joint", 0): 0.1})
    a.apply({"reset": True})
    assert np.array_equal(a.q, a.home)
    assert a.contact == b.static.default_contact(len(b.robot.segments))


def test_planar_robot_keeps_forces_in_its_plane():
    s = Session("planar4", snr_db=None)
    s.apply({"phi": math.radians(80)})  # out of plane is not offered: nearest side
    assert s.contact.phi == 0.0
    s.apply({"drag": np.array([0.5, 0.4, 0.9])})
    assert s.contact.phi in (0.0, -math.pi)
    v = s.update()
    assert v.status == "LOCATED", v.reason


def test_moving_arm_mode_follows_the_contact():
    s = Session("lwr7", seed=0)
    q_static = s.q.copy()
    s.apply({"moving": True})
    assert s.moving
    seen = []
    for k in range(1, 100):  # 3.3 s of the scenario at 30 frames/s
        v = s.update(s.current.clock + k / 30.0)
        assert v.mode == "moving" and v.status != "ERROR", v.reason
        if v.truth is not None and v.estimate is not None:
            seen.append(v.errors[0])
    assert len(seen) >= 30
    assert np.median(seen) < 30.0  # mm
    s.apply({("joint", 0): 1.0})  # joint sliders do nothing while the scenario plays
    assert not np.array_equal(s.q, q_static) and s.q[0] != 1.0
    s.apply({"moving": False})
    assert not s.moving and s.update().mode == "static"
    np.testing.assert_array_equal(s.q, q_static)  # the static pose comes back


def test_moving_arm_needs_lwr7():
    s = Session("planar4")
    problems = s.apply({"moving": True})
    assert problems and "lwr7" in problems[0] and not s.moving


def test_heatmap_colours_and_markers():
    cost = np.tile(np.linspace(0, 2, 64), (32, 1))  # angle from 0 (left) to 180 deg (right)
    img = heatmap.landscape_image(
        cost, boundaries=[0.5], true_point=(0.25, 0.0), estimate=(0.75, 1.0), upscale=2
    )
    assert img.shape == (64, 128, 3) and img.dtype == np.uint8
    assert tuple(img[5, 0]) == tuple(heatmap.VIRIDIS[0])  # dark = explains the torques
    assert tuple(img[5, -1]) == tuple(heatmap.VIRIDIS[-1])
    r, c = heatmap.pixel_of(0.75, 1.0, 64, 128, 2)
    assert tuple(img[r, c]) == heatmap.ESTIMATE_COLOUR
    _, cb = heatmap.pixel_of(0.5, 0.0, 64, 128, 2)
    assert img[10, cb].mean() > img[10, cb + 3].mean()  # the boundary line is light
    row_top, _ = heatmap.pixel_of(0.0, math.pi - 1e-9, 64, 128, 2)
    row_bottom, _ = heatmap.pixel_of(0.0, -math.pi, 64, 128, 2)
    assert row_top == 0 and row_bottom == 63
    # A grid sample's marker lands in that sample's own 2 x 2 cell.
    land_cost = np.zeros((32, 64))
    j, i = 5, 40  # phi index, s index
    land_cost[j, i] = 2.0
    img = heatmap.landscape_image(land_cost, upscale=2)
    r, c = heatmap.pixel_of(i / 63, -math.pi + j * 2 * math.pi / 32, 64, 128, 2)
    assert tuple(img[r, c]) == tuple(heatmap.VIRIDIS[-1])
    # The replay's touched link: white bars along the top and bottom edges over its span.
    img = heatmap.landscape_image(cost, true_span=(0.25, 0.5), upscale=2)
    _, c_in = heatmap.pixel_of(0.4, 0.0, 64, 128, 2)
    _, c_out = heatmap.pixel_of(0.7, 0.0, 64, 128, 2)
    assert tuple(img[2, c_in]) == tuple(img[-3, c_in]) == heatmap.TRUE_COLOUR
    assert tuple(img[2, c_out]) != heatmap.TRUE_COLOUR


def test_inputs_coalesce_latest_wins():
    inputs = Inputs()
    for i in range(100):
        inputs.put("drag", i)
    inputs.put("phi", 1.0)
    assert inputs.received == 101 and inputs.coalesced == 99
    assert inputs.take() == {"drag": 99, "phi": 1.0}
    assert inputs.take() == {} and not inputs.pending()
    for step in (1, 1, -1, 1):  # previous / next clicks add up
        inputs.add("touch_step", step)
    assert inputs.take() == {"touch_step": 2}


# ---------------------------------------------------------------------------- Franka replay
@pytest.fixture(scope="module")
def franka_items():
    """replay_items() on the real data, or a skip that says what is missing."""
    from app.franka.data import FrankaDataError
    from app.franka.replay import replay_items

    try:
        return replay_items()
    except FrankaDataError as exc:
        pytest.skip(f"Franka replay data not available: {exc}")


def test_replay_selecting_a_touch_poses_the_arm_and_draws_replay_items_estimate(franka_items):
    from app.live.session import REPLAY_UNKNOWN

    s = Session("panda", snr_db=40.0, seed=0)  # noise on: the replay must not add any
    q_static = s.q.copy()
    k = 10  # link 4, d3_6
    item = franka_items[k]
    assert s.apply({"touch": k}) == [] and s.mode == "replay"  # picking a touch starts it
    v = s.update()
    assert v.mode == "replay" and v.truth is None and v.contact is None
    np.testing.assert_array_equal(v.q, item.touch.q)  # the recorded pose, as measured
    np.testing.assert_array_equal(v.tau_measured, item.touch.delta_tau_mean)  # no noise added
    # The arm is drawn at that pose: MuJoCo's geom positions there.
    import mujoco

    d = mujoco.MjData(s.sim.model)
    d.qpos[:] = item.touch.q
    mujoco.mj_kinematics(s.sim.model, d)
    np.testing.assert_allclose(v.geom_pos, d.geom_xpos, atol=1e-12)
    # The estimate is replay_items' for that touch.
    e, want = v.estimate, item.estimate
    assert (e.body, e.segment, e.ambiguous, e.ambiguity) == (
        want.body,
        want.segment,
        want.ambiguous,
        want.ambiguity,
    )
    assert e.s == want.s and e.phi == want.phi
    np.testing.assert_array_equal(e.surface_point, want.surface_point)
    np.testing.assert_array_equal(e.force, want.force)
    assert len(e.candidates) == len(want.candidates)
    # The true link is flagged for highlighting: the body and its backbone segments.
    rp = v.replay
    assert rp.index == k and rp.true_body == item.true_body == f"panda_link{item.touch.link}"
    assert rp.true_segments and all(
        s.robot.segments[i].body == rp.true_body for i in rp.true_segments
    )
    assert rp.note == item.note and rp.label == "link 4: d3_6.csv (config 6)"
    r = readouts(v)
    assert r["True link"] == "panda_link4 (link 4, touched)"
    assert r["Est. link"].startswith(want.body)
    assert r["Residual angle (deg)"] == f"{want.residual_angle_deg:.2f}"
    for label in ("True s", "True |F| (N)", "Location error (mm)", "Direction error (deg)"):
        assert r[label] == REPLAY_UNKNOWN
    want_v = verdict(s.robot, want)  # the one verdict: word and codes, its sentence
    assert v.status_text == want_v.label and v.reason == want_v.sentence
    # Real touches the normal-force model cannot explain within the rest noise say so.
    assert ("not those of one normal force" in v.reason) == (not want.model_fits)
    assert v.landscape is not None and v.image is not None  # landscape of that measurement
    # Leaving the replay brings the pose back.
    s.apply({"mode": "static"})
    assert s.mode == "static" and np.array_equal(s.q, q_static)
    assert s.update().replay is None


def test_replay_previous_and_next_wrap_and_the_ambiguous_kind_is_read_out(franka_items):
    s = Session("panda", snr_db=None)
    s.apply({"mode": "replay"})
    assert s.replay_index == 0
    s.apply({"touch_step": -1})
    assert s.replay_index == len(franka_items) - 1
    s.apply({"touch_step": 2})
    assert s.replay_index == 1
    v = s.update()
    want = franka_items[1].estimate
    assert want.ambiguous and v.status_text == verdict(s.robot, want).label
    assert v.status_text.startswith("AMBIGUOUS (")  # the codes, as the Reason says them
    assert readouts(v)["Reason"] == verdict(s.robot, want).sentence
    # Pose inputs do nothing in the replay; bad indices are stated.
    s.apply({("joint", 0): 0.3, "random_pose": True})
    np.testing.assert_array_equal(s.q, franka_items[1].touch.q)
    assert s.apply({"touch": 99}) and s.replay_index == 1
    s.apply({"reset": True})
    assert s.mode == "static" and np.array_equal(s.q, s.home)


def test_replay_without_its_data_is_disabled_with_a_stated_message(tmp_path):
    s = Session("panda", replay_data=tmp_path / "no_such_folder")
    ok, message = s.replay_status()
    assert not ok
    assert message.startswith("Franka replay unavailable") and "not found" in message
    assert str(tmp_path / "no_such_folder") in message
    assert s.replay_labels() == ()
    problems = s.apply({"mode": "replay"})
    assert problems == [message] and s.mode == "static"
    assert s.update().status != "ERROR"
    ok, message = Session("lwr7").replay_status()
    assert not ok and "--robot panda" in message


def test_mode_switch_plays_and_stops_the_moving_arm_and_rejects_unknown_modes():
    s = Session("lwr7", seed=0)
    assert s.mode == "static"
    assert s.apply({"mode": "moving"}) == [] and s.mode == "moving"
    assert s.apply({"mode": "static"}) == [] and s.mode == "static"
    assert s.apply({"mode": "dance"}) and s.mode == "static"
    problems = s.apply({"mode": "replay"})  # the replay is the Panda's
    assert problems and "--robot panda" in problems[0] and s.mode == "static"


def test_friction_cone_force_model_follows_a_tilted_push():
    """The experimental cone model (Estimator panel) finds a push tilted 20 deg off the
    normal where the paper's normal model drifts; the cone and DIRECT do not mix."""
    s = Session("lwr7", snr_db=None, seed=3)
    s.apply({"tilt": math.radians(20)})
    v_normal = s.update()
    s.apply({"force_model": "cone"})
    v_cone = s.update()
    assert s.settings.force_model == "cone" and v_cone.estimate.method == "cone"
    assert v_cone.errors[0] < 1.0 < v_normal.errors[0]  # [mm] surface-point error
    # The heat map shows the cone model's landscape, the normal profile alongside: on the
    # same torques the cone explains at least as well everywhere (it holds the normal force).
    assert v_normal.landscape.force_model == "normal" and v_cone.landscape.force_model == "cone"
    assert np.array_equal(v_cone.landscape.profile_normal, v_normal.landscape.profile)
    assert np.all(v_cone.landscape.cost <= np.minimum(v_normal.landscape.cost, 1.0) + 1e-9)
    s.apply({"method": "direct"})
    v = s.update()
    assert s.settings.method == "profile"  # refused, with the reason in the message
    assert "friction cone has its own search" in v.message


def test_the_arrow_tail_handle_turns_the_force_in_the_plane_normal_to_the_link(lwr):
    """Dragging the arrow's tail to a point 30 deg around the normal (and off along the link,
    which does not count) sets the tilt to 30 deg; |F| stays; a pulling direction is
    clamped to 80 deg with a message."""
    v0 = lwr.update()
    c = lwr.contact
    st = lwr.robot.backbone(lwr.q)
    R = st.R_world_segment[c.segment]
    z = R[:, 2]
    u = math.cos(c.phi) * R[:, 0] + math.sin(c.phi) * R[:, 1]
    w = np.cross(z, u)
    d = math.cos(math.radians(30)) * u + math.sin(math.radians(30)) * w
    tail = v0.truth.surface_point - 0.15 * d + 0.05 * z
    lwr.apply({"turn": tail})
    v = lwr.update()
    assert lwr.contact.tilt == pytest.approx(math.radians(30), abs=1e-9)
    assert v.truth.magnitude == pytest.approx(v0.truth.magnitude)
    f = v.truth.force / np.linalg.norm(v.truth.force)
    assert f @ d == pytest.approx(1.0, abs=1e-9)  # the force now points along d
    lwr.apply({"turn": v0.truth.surface_point - 0.15 * (-u)})  # behind: a pull
    v = lwr.update()
    assert abs(math.degrees(lwr.contact.tilt)) == pytest.approx(80.0)
    assert "clamped" in v.message


def test_the_status_reason_carries_the_coaxial_and_force_codes(lwr7_truth):
    """estimate_status words the structured reasons: a push where link5's cylinder starts on
    joint 5's axis reads "link4 or link5"; a bound below the push's 20 N reads implausible."""
    from app.live.session import estimate_status
    from conftest import LWR7
    from estimator import ContactEstimator, RobotModel

    robot = RobotModel.from_mjcf(LWR7)
    q = lwr7_truth.random_q(np.random.default_rng(3))
    g = next(g for g in lwr7_truth.cyl if lwr7_truth.geom_name(g) == "link5_geom")
    c = lwr7_truth.contact(q, g, 0.03, 0.7, 20.0)
    status, reason = estimate_status(ContactEstimator(robot).estimate(q, c.tau), robot)
    # link4 or link5: the verdict says AMBIGUOUS (one place, two links), with the reason.
    assert status == "AMBIGUOUS" and reason.startswith("on link5 or link4: at a link boundary")
    e = ContactEstimator(robot, max_force=10.0).estimate(q, c.tau)
    assert "implausible force: 20 N exceeds max_force 10 N" in estimate_status(e, robot)[1]


# ---------------------------------------------------------------------------- settings live
def _moving_until_contact(s: Session, t0: float, k0: int, frames: int = 120):
    """Frames at 30 /s from frame k0 until the scenario's post touches the arm."""
    for k in range(k0, k0 + frames):
        v = s.update(t0 + k / 30.0)
        if v.truth is not None and v.estimate is not None:
            return k, v
    raise AssertionError("the scenario made no located contact")


def test_moving_arm_switching_to_direct_makes_the_next_estimates_direct():
    s = Session("lwr7", snr_db=None, seed=0)
    s.apply({"moving": True})
    t0 = s.current.clock
    k, v = _moving_until_contact(s, t0, 1)
    assert v.estimate.method in ("profile", "local")  # the default global search
    assert s.apply({"method": "direct"}) == []
    v = s.update(t0 + (k + 1) / 30.0)
    # A new estimator (DIRECT) takes over: its first frame is a global DIRECT onset.
    assert v.estimate is not None and v.estimate.method == "direct" and v.event == "onset"
    methods = {s.update(t0 + j / 30.0).estimate.method for j in range(k + 2, k + 8)}
    assert "profile" not in methods  # tracking steps from there on, never the old search


def test_moving_arm_snr_change_changes_the_noise_the_estimator_is_told():
    s = Session("lwr7", snr_db=None, seed=0)  # noise off: the observer's own error only
    s.apply({"moving": True})
    t0 = s.current.clock
    k, v = _moving_until_contact(s, t0, 1)
    from app.live.session import MOVING_NOISE_STD

    assert v.sigma == MOVING_NOISE_STD
    s.apply({"noise_on": True, "snr_db": 0.0})  # noise as large as the torque (rms)
    v = s.update(t0 + (k + 1) / 30.0)
    # sigma = hypot(observer residual, rms(observed tau) / 10^(0/20)); the contact's
    # torque is tens of N m (|tau| > 0.5 N m on), so sigma is far above the residual.
    assert v.sigma > 10 * MOVING_NOISE_STD
    assert v.threshold > 5 * v.sigma  # the detector follows: onset at 5 sigma sqrt(nv)


def test_moving_arm_unticking_tracking_makes_every_frame_a_global_estimate():
    from app.live.session import MOVING_MIN_TORQUE
    from estimator import ContactEstimator
    from estimator.options import EstimatorOptions

    s = Session("lwr7", snr_db=None, seed=0)
    s.apply({"moving": True})
    assert s.settings.tracking  # the scenario starts tracking
    t0 = s.current.clock
    k, v = _moving_until_contact(s, t0, 1)
    v = s.update(t0 + (k + 1) / 30.0)
    assert v.event == "local"  # update(): a tracking step
    s.apply({"tracking": False})
    for j in range(k + 2, k + 6):
        v = s.update(t0 + j / 30.0)
        assert v.event == "global (profile)" and v.estimate.method == "profile"
        # The independent path: a fresh estimator's estimate() of the same measurement.
        fresh = ContactEstimator(s.robot, EstimatorOptions(
            noise_std=v.sigma, min_torque=MOVING_MIN_TORQUE, keep_samples=True))
        want = fresh.estimate(v.q, v.tau_measured)
        assert want is not None and v.estimate.s == want.s and v.estimate.phi == want.phi


def test_estimators_are_cached_by_their_options_and_shared():
    from estimator.options import EstimatorOptions

    s = Session("lwr7", snr_db=None, seed=0)
    s.update()
    cache = s.pipeline.cache
    a = cache.get(EstimatorOptions(method="direct", keep_samples=True))
    assert cache.get(EstimatorOptions(method="direct", keep_samples=True)) is a
    assert cache.get(EstimatorOptions(method="profile", keep_samples=True)) is not a
    for _ in range(cache.size + 5):  # bounded: the least recently used go
        cache.get(EstimatorOptions(noise_std=float(_ + 1)))
    assert len(cache) == cache.size


def test_each_mode_names_the_controls_it_ignores():
    from app.live import controls as C
    from app.live.modes import MovingMode, ReplayMode, StaticMode

    settings = {C.METHOD.key, C.FORCE_MODEL.key, C.BUDGET.key, C.TRACKING.key,
                C.NOISE_ON.key, C.SNR.key}
    contact = {C.MAGNITUDE.key, C.PHI.key, C.TILT.key, C.T_FRACTION.key, C.RANDOM.key}
    assert StaticMode.ignored == frozenset()
    assert contact <= MovingMode.ignored and not settings & MovingMode.ignored
    assert settings | contact <= ReplayMode.ignored
    assert C.LANDSCAPE.key not in ReplayMode.ignored  # the replay still draws its landscape
    s = Session("lwr7", snr_db=None)
    assert s.ignored == frozenset()
    s.apply({"moving": True})
    assert s.ignored == MovingMode.ignored
    assert s.step({"moving": False}).events == ("moving_stopped",)


def test_replay_reports_the_estimator_settings_ignored_and_leaves_them(franka_items):
    from app.live import controls as C

    s = Session("panda", snr_db=None)
    out = s.step({"mode": "replay"})
    assert out.events == ("replay_touch",) and s.mode == "replay"
    for c in (C.METHOD, C.FORCE_MODEL, C.BUDGET, C.TRACKING, C.NOISE_ON, C.SNR):
        assert c.key in s.ignored, c.label
    before = s.settings
    v = s.step({"method": "direct", "tracking": True, "snr_db": 0.0}).view
    want = franka_items[0].estimate  # replay_items' own estimate, not a new one
    assert s.settings == before and (v.estimate.s, v.estimate.phi) == (want.s, want.phi)


@pytest.mark.parametrize("tilt_deg", [10.0, 20.0, 40.0])
def test_a_tilted_force_the_normal_model_rejects_says_the_cone_would(tilt_deg):
    """Issue 20: when a person tilts the force beyond what the normal model explains, the
    app says the friction cone would (tilt within atan(friction) = 26.6 deg) or that even
    it would not; with the cone chosen, or a radial force, it says nothing of the kind.
    The lean printed is the tilt the slider set (app.truth.radial_contact builds the force
    at that angle to the inward normal; the app measures it back from the true force and
    the point's axis point), to the degree."""
    s = Session("lwr7", seed=0)
    v = s.step({"tilt": math.radians(tilt_deg)}).view
    assert str(v.status) == "MODEL DOES NOT FIT", v.reason  # 40 dB: a 10 deg lean is seen
    assert v.reason.startswith(verdict(s.robot, v.estimate).sentence)
    assert f"The force leans {tilt_deg:.0f} deg off the link's normal" in v.reason
    cone = math.degrees(math.atan(0.5))
    if tilt_deg <= cone:
        assert "the friction cone (Estimator tab, Force model: cone, up to 27 deg) would" \
            " explain it" in v.reason
    else:
        assert "beyond the friction cone's 27 deg too" in v.reason
    with_cone = s.step({"force_model": "cone"}).view
    assert "leans" not in with_cone.reason
    if tilt_deg <= cone:
        assert str(with_cone.status) == "LOCATED", with_cone.reason  # the cone explains it
    radial = s.step({"force_model": "normal", "tilt": 0.0}).view
    assert str(radial.status) == "LOCATED" and "leans" not in radial.reason
