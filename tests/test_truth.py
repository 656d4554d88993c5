"""app.truth: the one ground-truth type, the one backbone projection, the one radial-contact
builder, each checked against an independent path (brute force, MuJoCo, Pinocchio)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.metrics import contact_errors, location_error_mm
from app.robots import resolve_robot
from app.sim import SimError, StaticSim
from app.truth import Truth, TruthError, from_world, project, radial_contact
from estimator import ContactEstimator, RobotModel

ROBOTS = ("lwr7", "planar4", "panda")


@pytest.fixture(scope="module", params=ROBOTS)
def arm(request):
    name = request.param
    return RobotModel.from_mjcf(resolve_robot(name)), StaticSim(name)


def _mujoco_axes(sim: StaticSim, robot: RobotModel, q):
    """(start, end) [m] of every segment's axis from MuJoCo's posed geoms."""
    out = []
    for seg in robot.segments:
        g = {g.name: g for g in sim.body_geoms(seg.body, q)}[seg.geom]
        z = g.R_world_geom[:, 2]
        out.append((g.pos - g.half_length * z, g.pos + g.half_length * z))
    return out


def test_projection_is_the_nearest_axis_point_by_brute_force_on_mujocos_axes(arm):
    """Against a dense scan of MuJoCo's geom axes (an independent kinematics): the
    projection's distance is never above the scan's and at most one grid step below it; its
    axis point lies on MuJoCo's axis of the segment it names."""
    robot, sim = arm
    rng = np.random.default_rng(7)
    step = 1e-4  # [m] scan spacing along each axis
    for _ in range(25):
        q = rng.uniform(robot.lower, robot.upper)
        axes = _mujoco_axes(sim, robot, q)
        centre = np.mean([a for a, _ in axes], axis=0)
        point = centre + rng.normal(0.0, 0.3, 3)  # [m] anywhere around the arm
        pr = project(robot, q, point)
        scans = []
        for a, b in axes:
            n = max(int(np.linalg.norm(b - a) / step), 1) + 1
            pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
            scans.append(np.linalg.norm(pts - point, axis=1).min())
        assert pr.distance <= min(scans) + 1e-9
        assert min(scans) - pr.distance <= step  # the scan's grid, 1-Lipschitz distance
        a, b = axes[pr.segment]
        t_mj = float((pr.axis_point - a) @ (b - a) / np.linalg.norm(b - a))
        assert -1e-9 <= t_mj <= np.linalg.norm(b - a) + 1e-9  # clamped to the ends
        foot = a + t_mj * (b - a) / np.linalg.norm(b - a)
        assert np.linalg.norm(foot - pr.axis_point) <= 1e-9  # on MuJoCo's axis
        assert abs(t_mj - pr.t) <= 1e-9 and pr.s == pytest.approx(
            robot.s_of(pr.segment, pr.t), abs=1e-15)


def test_projection_recovers_a_known_surface_point_on_its_body(arm):
    """Exact on the segment the point was made on; on the Panda, whose links have several
    overlapping cylinders, a point may lie nearer another axis of its body (then within its
    own radius of it)."""
    robot, _ = arm
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper)
        k = int(rng.integers(len(robot.segments)))
        seg = robot.segments[k]
        s = rng.uniform(seg.s_start + 1e-3, seg.s_end - 1e-3)
        phi = rng.uniform(-np.pi, np.pi)
        point = robot.point(q, s) - seg.radius * robot.direction(q, s, phi)
        pr = project(robot, q, point, body=seg.body)
        if pr.segment != k:
            assert robot.segments[pr.segment].body == seg.body
            assert pr.distance <= seg.radius + 1e-12
            continue
        hits += 1
        assert abs(pr.s - s) <= 1e-12  # rounding of O(1) coordinates
        assert abs(pr.distance - seg.radius) <= 1e-12
        truth = from_world(robot, q, seg.body, point, 7.0 * robot.direction(q, s, phi))
        assert abs(truth.s - s) <= 1e-12 and truth.body == seg.body
        assert abs(math.remainder(truth.phi - phi, 2 * math.pi)) <= 1e-9
        # A zero force: phi is the inward normal's, from the geometry.
        still = from_world(robot, q, seg.body, point, np.zeros(3))
        assert abs(math.remainder(still.phi - phi, 2 * math.pi)) <= 1e-9
    assert hits >= 10


def test_projection_refuses_an_unknown_body_and_a_bad_point():
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    q = np.zeros(robot.nq)
    with pytest.raises(TruthError, match=r"link0.*|one of \["):
        project(robot, q, np.zeros(3), body="link0")
    with pytest.raises(TruthError, match="point"):
        project(robot, q, [0.0, np.nan, 0.0])
    with pytest.raises(TruthError, match=r"shape \(3,\)"):
        project(robot, q, np.zeros(2))


def test_radial_contact_matches_pinocchio_and_its_own_geometry(arm):
    """MuJoCo's torques of the builder's force equal J(s)^T F from the estimator's Pinocchio
    model; the surface point is one radius from the axis, against the force; the projection
    gets (segment, s, phi) back; a tilt turns the force by exactly that angle."""
    robot, sim = arm
    rng = np.random.default_rng(11)
    for _ in range(15):
        q = rng.uniform(robot.lower, robot.upper)
        k = int(rng.integers(len(robot.segments)))
        seg = robot.segments[k]
        t = float(rng.uniform(0.05, 0.95)) * seg.length
        phi = float(rng.uniform(-np.pi, np.pi))
        c = radial_contact(sim, robot, q, k, t, phi, 12.0)
        s = robot.s_of(k, t)
        assert c.segment == k and c.body == seg.body and c.s == pytest.approx(s, abs=1e-15)
        tau = robot.point_jacobian(q, s).T @ c.force
        assert np.abs(c.tau - tau).max() <= 1e-9 * max(1.0, np.abs(tau).max())
        np.testing.assert_allclose(c.axis_point, robot.point(q, s), atol=1e-12)
        u = c.force / np.linalg.norm(c.force)
        np.testing.assert_allclose(c.surface_point, c.axis_point - seg.radius * u, atol=1e-12)
        back = from_world(robot, q, c.body, c.surface_point, c.force)
        if back.segment == k:  # else another (overlapping) cylinder of the body is nearer
            assert abs(back.s - c.s) <= 1e-12
            assert abs(math.remainder(back.phi - c.phi, 2 * math.pi)) <= 1e-9
        tilted = radial_contact(sim, robot, q, k, t, phi, 12.0, tilt=0.3,
                                toward=float(rng.uniform(-np.pi, np.pi)))
        inward = (c.axis_point - c.surface_point) / seg.radius
        cos = tilted.force @ inward / np.linalg.norm(tilted.force)
        assert tilted.magnitude == pytest.approx(12.0, rel=1e-12)
        assert math.acos(min(1.0, cos)) == pytest.approx(0.3, abs=1e-9)


def test_radial_contact_refuses_bad_arguments_and_points_off_the_robot():
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    sim = StaticSim("lwr7")
    q = np.zeros(robot.nq)
    with pytest.raises(TruthError, match=r"segment: expected an index in \[0, 7\)"):
        radial_contact(sim, robot, q, 7, 0.01, 0.0, 10.0)
    with pytest.raises(TruthError, match="segment"):
        radial_contact(sim, robot, q, True, 0.01, 0.0, 10.0)
    with pytest.raises(TruthError, match=r"f: expected a finite number in \[0, inf\]"):
        radial_contact(sim, robot, q, 3, 0.01, 0.0, -1.0)
    with pytest.raises(TruthError, match="phi"):
        radial_contact(sim, robot, q, 3, 0.01, math.inf, 10.0)
    with pytest.raises(SimError, match="off the robot"):
        radial_contact(sim, robot, q, 3, 2.0 * robot.segments[3].length, 0.0, 10.0)


def _truth(**change) -> Truth:
    fields = dict(body="link4", segment=3, s=0.5, t=0.1, phi=0.2, axis_point=np.zeros(3),
                  surface_point=np.array([0.06, 0.0, 0.0]), force=np.array([-1.0, 0.0, 0.0]))
    fields.update(change)
    return Truth(**fields)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(s=1.5), r"Truth.s: expected a finite number in \[0, 1\], got 1.5"),
        (dict(s=math.nan), "Truth.s"),
        (dict(s=True), "Truth.s"),
        (dict(t=-0.1), r"Truth.t: expected a finite number in \[0, inf\] \[m\]"),
        (dict(phi=math.inf), "Truth.phi"),
        (dict(segment=-1), "Truth.segment: expected an index >= 0"),
        (dict(segment=2.0), "Truth.segment"),
        (dict(body=""), "Truth.body"),
        (dict(axis_point=np.zeros(2)), r"Truth.axis_point: expected shape \(3,\)"),
        (dict(surface_point=[0.0, np.inf, 0.0]), "Truth.surface_point"),
        (dict(force=["a", "b", "c"]), "Truth.force"),
        (dict(tau=np.zeros((2, 3))), "Truth.tau: expected a 1-D vector"),
        (dict(tau=[np.nan]), "Truth.tau"),
    ],
)
def test_truth_refuses_bad_fields_naming_what_was_expected(change, match):
    with pytest.raises(TruthError, match=match):
        _truth(**change)


def test_truth_is_frozen_read_only_copied_and_wraps_phi():
    force = np.array([-2.0, 0.0, 0.0])
    tr = _truth(phi=math.pi, force=force, tau=[1, 2, 3])
    assert tr.phi == pytest.approx(-math.pi) and tr.magnitude == 2.0
    force[0] = 5.0  # the caller's array: the truth kept a copy
    assert tr.force[0] == -2.0 and tr.tau.dtype == float
    for a in (tr.force, tr.axis_point, tr.surface_point, tr.tau):
        with pytest.raises(ValueError):
            a[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.s = 0.3


def test_location_error_of_a_truth_is_between_surface_points():
    """app.metrics on an estimate against a Truth: the surface points' distance, which
    differs from the axis points' when the estimated force angle is off."""
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    sim = StaticSim("lwr7")
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])
    truth = radial_contact(sim, robot, q, 5, 0.02, 1.0, 20.0)
    rng = np.random.default_rng(2)
    tau = truth.tau + rng.normal(0.0, 0.2, robot.nv)  # [N m] a few mm of error
    e = ContactEstimator(robot, noise_std=0.2).estimate(q, tau)
    loc, _, _ = contact_errors(e, truth)
    assert loc == location_error_mm(e.surface_point, truth.surface_point)
    assert loc == pytest.approx(1e3 * np.linalg.norm(e.surface_point - truth.surface_point))
    assert abs(loc - 1e3 * np.linalg.norm(e.point - truth.axis_point)) > 1e-3
