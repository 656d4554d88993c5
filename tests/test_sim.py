"""Tests of the simulator (app/sim/) and the robot registry (app/robots.py).

The static torques are checked against Pinocchio's Jacobians (a path independent of both
MuJoCo and the estimator); the moving scenario against MuJoCo's own constraint forces
(for the sign of the contact force) and the momentum observer's first-order lag.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app import sim
from app.robots import ROBOTS, UnknownRobotError, resolve_robot
from app.sim import scenario
from app.sim.observed import momentum_observer
from app.truth import project
from estimator.model import RobotModel


def assert_close(actual, expected, atol: float, why: str) -> None:
    """Element-wise |actual - expected| <= atol; NaN anywhere fails. ``why`` justifies atol."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"shape {actual.shape} != {expected.shape}"
    assert np.all(np.isfinite(actual)), f"non-finite values in {actual}"
    err = np.max(np.abs(actual - expected)) if actual.size else 0.0
    assert err <= atol, f"max error {err:.3e} > {atol:.1e} ({why})\n{actual}\nvs\n{expected}"


# ---------------------------------------------------------------------------- robots
def test_resolve_robot_accepts_names_and_existing_paths():
    assert resolve_robot("lwr7") == ROBOTS["lwr7"]
    assert resolve_robot("planar4") == ROBOTS["planar4"]
    assert resolve_robot(str(ROBOTS["planar4"])) == ROBOTS["planar4"].resolve()
    assert resolve_robot(ROBOTS["lwr7"]) == ROBOTS["lwr7"].resolve()
    assert set(ROBOTS) == {"lwr7", "planar4", "panda"}
    assert ROBOTS["panda"].name == "panda.xml"


@pytest.mark.parametrize("arg", ["ur5", "no/such/robot.xml", "pyproject.toml"])
def test_unknown_robot_lists_known_names(arg):
    with pytest.raises(UnknownRobotError) as info:
        resolve_robot(arg)
    assert isinstance(info.value, ValueError)
    for name in ("lwr7", "planar4", "panda"):
        assert name in str(info.value)


def test_unknown_robot_name_in_static_sim():
    with pytest.raises(UnknownRobotError, match="lwr7"):
        sim.StaticSim("kuka")


# ---------------------------------------------------------------------------- static torques
def _random_point_on_geom(geom: sim.GeomPose, rng: np.random.Generator) -> np.ndarray:
    """[m] (3,) A point on the surface (half the time) or inside a cylinder geom."""
    assert geom.kind == "cylinder"
    a = rng.uniform(-np.pi, np.pi)
    rho = geom.radius * (1.0 if rng.random() < 0.5 else np.sqrt(rng.random()))
    z = rng.uniform(-geom.half_length, geom.half_length)
    return geom.pos + geom.R_world_geom @ np.array([rho * np.cos(a), rho * np.sin(a), z])


def _pinocchio_point_jacobian(model, data, q, body: str, point) -> np.ndarray:
    """(3, nv) Linear Jacobian of a world point fixed to a body, world-aligned (Pinocchio)."""
    pin.computeJointJacobians(model, data, q)
    frame = model.frames[model.getFrameId(body)]
    joint = int(frame.parentJoint)
    placement = pin.SE3(np.eye(3), data.oMi[joint].actInv(np.asarray(point)))
    return pin.getFrameJacobian(model, data, joint, placement, pin.LOCAL_WORLD_ALIGNED)[:3]


@pytest.mark.parametrize("robot", ["lwr7", "planar4"])
def test_static_torques_equal_pinocchio_jacobian_transpose_force(robot):
    static = sim.StaticSim(robot)
    model = pin.buildModelFromMJCF(str(ROBOTS[robot]))
    data = model.createData()
    # Same joints in the same order in both libraries (serial chains from one MJCF).
    assert [model.names[j] for j in range(1, model.njoints)] == [
        static.model.joint(j).name for j in range(static.model.njnt)
    ]
    rng = np.random.default_rng(7)
    bodies = [b for b in static.body_names if static.body_geoms(b)]
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)
    for _ in range(40):
        q = rng.uniform(lower, upper)
        body = str(rng.choice(bodies))
        geom = static.body_geoms(body, q)[0]
        point = _random_point_on_geom(geom, rng)
        force = rng.normal(0.0, 20.0, 3)  # [N]
        tau = static.torques(q, point, force, body=body)
        J = _pinocchio_point_jacobian(model, data, q, body, point)
        # Both are one 3 x nv product in float64 of |tau| ~ 10 N m: rounding is ~1e-14;
        # 1e-10 leaves room for the two libraries' different kinematic recursions.
        assert_close(tau, J.T @ force, 1e-10, "same J^T F in double precision")


def test_static_torques_on_fixed_base_are_zero():
    static = sim.StaticSim("lwr7")
    geom = static.body_geoms("link0", np.zeros(7))[0]
    point = geom.pos + geom.R_world_geom @ np.array([geom.radius, 0.0, 0.0])
    tau = static.torques(np.zeros(7), point, [0.0, 30.0, 0.0], body="link0")
    assert_close(tau, np.zeros(7), 0.0, "no joint moves the base")


def test_point_off_the_robot_raises_with_distance():
    static = sim.StaticSim("lwr7")
    q = np.array([0.3, 0.5, -0.2, 1.0, 0.4, -0.6, 0.1])
    geom = static.body_geoms("link4", q)[0]
    # 0.2 m out from the side surface, radially, at mid length.
    point = geom.pos + geom.R_world_geom @ np.array([geom.radius + 0.2, 0.0, 0.0])
    with pytest.raises(sim.SimError) as info:
        static.torques(q, point, [1.0, 0.0, 0.0], body="link4")
    msg = str(info.value)
    assert "0.2000 m" in msg and "off the robot" in msg and "link4" in msg
    # Within max_distance of the surface is accepted.
    near = geom.pos + geom.R_world_geom @ np.array([geom.radius + 0.005, 0.0, 0.0])
    assert np.all(np.isfinite(static.torques(q, near, [1.0, 0.0, 0.0], body="link4")))


def test_static_sim_rejects_bad_inputs_clearly():
    static = sim.StaticSim("planar4")
    q = np.zeros(4)
    geom = static.body_geoms("link2", q)[0]
    with pytest.raises(sim.SimError, match=r"body: expected one of \[.*'link2'"):
        static.torques(q, geom.pos, [1, 0, 0], body="link9")
    with pytest.raises(sim.SimError, match=r"q: expected shape \(4,\), got \(3,\)"):
        static.torques(np.zeros(3), geom.pos, [1, 0, 0], body="link2")
    with pytest.raises(sim.SimError, match="q: expected finite values"):
        static.torques([0, np.nan, 0, 0], geom.pos, [1, 0, 0], body="link2")
    with pytest.raises(sim.SimError, match="point: expected finite values"):
        static.torques(q, [np.inf, 0, 0], [1, 0, 0], body="link2")
    with pytest.raises(sim.SimError, match="force: expected shape"):
        static.torques(q, geom.pos, [1, 0], body="link2")


_radius, _half = 0.0625, 0.0975  # [m] lwr7 link 4


@settings(max_examples=200, deadline=None)
@given(
    gap=st.floats(0.0, 0.5),
    angle=st.floats(-np.pi, np.pi),
    frac=st.floats(-1.0, 1.0),
    inside=st.floats(0.0, 1.0),
)
def test_cylinder_distance_is_exact_outside_and_zero_inside(gap, angle, frac, inside):
    c, s = math.cos(0.4), math.sin(0.4)
    geom = sim.GeomPose(
        name="g",
        kind="cylinder",
        pos=np.array([0.1, -0.2, 0.5]),
        R_world_geom=np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        size=np.array([_radius, _half, 0.0]),
    )
    radial = np.array([math.cos(angle), math.sin(angle), 0.0])

    def world(p_local):
        return geom.pos + geom.R_world_geom @ p_local

    # Out through the side, through an end cap, diagonally off the rim, and inside.
    side = world((_radius + gap) * radial + [0, 0, frac * _half])
    cap = world(inside * _radius * radial + [0, 0, _half + gap])
    rim = world((_radius + gap) * radial + [0, 0, -_half - gap])
    within = world(inside * _radius * radial + [0, 0, frac * _half])
    tol = 1e-12  # [m] a few roundings of O(1) coordinates
    assert abs(sim.point_geom_distance(geom, side) - gap) <= tol
    assert abs(sim.point_geom_distance(geom, cap) - gap) <= tol
    assert abs(sim.point_geom_distance(geom, rim) - math.sqrt(2) * gap) <= tol
    assert sim.point_geom_distance(geom, within) <= tol


# ---------------------------------------------------------------------------- noise
@pytest.mark.parametrize("snr_db", [10.0, 20.0, 40.0])
def test_noise_std_matches_snr_in_db(snr_db):
    rng = np.random.default_rng(1)
    tau = rng.normal(0.0, 3.0, 7)  # [N m] one torque vector
    rms = np.sqrt(np.mean(tau**2))
    n = 20_000
    gen = np.random.default_rng(2)
    noise = np.empty((n, tau.size))
    for i in range(n):
        noisy, sigma = sim.add_noise(tau, snr_db=snr_db, rng=gen)
        noise[i] = noisy - tau
    expected = rms / 10 ** (snr_db / 20)  # MATLAB awgn(x, snr_db, 'measured')
    assert sigma == pytest.approx(expected, rel=1e-12)
    # The sample std of N = 140 000 Gaussian draws has relative standard error
    # 1/sqrt(2N) = 0.19 %; 1 % is more than 5 standard errors.
    assert np.std(noise) == pytest.approx(expected, rel=0.01)
    # The sample mean: standard error sigma/sqrt(N); allow 5 of them.
    assert abs(np.mean(noise)) <= 5 * expected / np.sqrt(noise.size)


def test_noise_with_fixed_sigma_and_seeds():
    tau = np.array([1.0, -2.0, 0.5, 0.0])
    a, sa = sim.add_noise(tau, sigma=0.05, rng=np.random.default_rng(42))
    b, sb = sim.add_noise(tau, sigma=0.05, rng=np.random.default_rng(42))
    c, _ = sim.add_noise(tau, sigma=0.05, rng=np.random.default_rng(43))
    d, _ = sim.add_noise(tau, sigma=0.05, rng=42)
    assert sa == sb == 0.05
    assert np.array_equal(a, b) and np.array_equal(a, d)
    assert not np.array_equal(a, c)
    same, zero = sim.add_noise(tau)
    assert zero == 0.0 and np.array_equal(same, tau) and same is not tau


@pytest.mark.parametrize("bad", ["abc", float("nan"), float("inf"), -float("inf"), True])
def test_bad_snr_raises_clearly(bad):
    with pytest.raises(sim.SimError, match="snr_db: expected a finite real number") as info:
        sim.add_noise(np.ones(3), snr_db=bad, rng=0)
    assert isinstance(info.value, ValueError)
    assert repr(bad) in str(info.value)


def test_noise_rejects_both_and_bad_sigma():
    with pytest.raises(sim.SimError, match="not both"):
        sim.add_noise(np.ones(3), snr_db=20, sigma=0.1)
    with pytest.raises(sim.SimError, match="sigma: expected a finite standard deviation"):
        sim.add_noise(np.ones(3), sigma=-1.0)
    with pytest.raises(sim.SimError, match="tau: expected a finite 1-D array"):
        sim.add_noise([1.0, np.nan], snr_db=20)


# ---------------------------------------------------------------------------- trajectory
def test_min_jerk_derivatives_match_finite_differences():
    traj = sim.MinJerkTrajectory(scenario.DEFAULT_TIMES, scenario.DEFAULT_WAYPOINTS)
    h = 1e-6  # [s]
    for t in np.linspace(0.05, traj.duration - 0.05, 97):
        q, qd, qdd = traj(t)
        qp, qdp, _ = traj(t + h)
        qm, qdm, _ = traj(t - h)
        # Central differences: error ~ h^2 q''' ~ 1e-12 plus rounding ~ 1e-16 / h = 1e-10.
        assert_close(qd, (qp - qm) / (2 * h), 1e-7, "central difference of q")
        assert_close(qdd, (qdp - qdm) / (2 * h), 1e-6, "central difference of qd")
    for t in traj.times:  # at rest at every waypoint
        _, qd, qdd = traj(t)
        assert_close(qd, np.zeros(7), 1e-12, "min-jerk ends at rest")
        assert_close(qdd, np.zeros(7), 1e-9, "min-jerk ends with zero acceleration")


# ---------------------------------------------------------------------------- moving arm
@dataclasses.dataclass
class _Run:
    scenario: sim.ObstacleScenario
    steps: list
    qfrc_constraint: np.ndarray  # [N m] (nsteps, nv) MuJoCo's own, for checking only
    wall: float  # [s]


def _lwr7() -> RobotModel:
    return RobotModel.from_mjcf(resolve_robot("lwr7"))


def _observed() -> sim.ObstacleScenario:
    """The scenario with the estimator's momentum observer (gain DEFAULT_OBSERVER_GAIN)."""
    return sim.ObstacleScenario(observer=momentum_observer(_lwr7()))


@pytest.fixture(scope="module")
def run() -> _Run:
    scenario = _observed()
    steps, qc = [], []
    start = time.perf_counter()
    for _ in range(int(round(scenario.duration / scenario.timestep))):
        steps.append(scenario.step())
        qc.append(scenario.data.qfrc_constraint.copy())
    wall = time.perf_counter() - start
    print(
        f"\nObstacleScenario: {scenario.duration:.1f} s simulated in {wall:.2f} s wall, "
        f"{scenario.duration / wall:.1f}x real time"
    )
    return _Run(scenario, steps, np.array(qc), wall)


def _arrays(steps, name):
    return np.array([getattr(s, name) for s in steps])


def test_two_separate_contact_intervals(run):
    intervals = sim.contact_intervals(run.steps)
    assert len(intervals) == 2, intervals
    (on1, off1), (on2, off2) = intervals
    assert off1 - on1 > 1.0 and off2 - on2 > 1.0, intervals  # long enough to slide
    assert on2 - off1 > 1.0, intervals  # really apart
    assert run.scenario.warnings_count() == 0


def test_contact_is_on_the_arm_with_a_few_newtons_or_more(run):
    arm = {f"link{i}" for i in range(1, 8)}
    observable = {"link4", "link5", "link6", "link7"}
    touching = [s for s in run.steps if s.in_contact]
    assert {s.contact_body for s in touching} <= arm
    assert sum(s.contact_body in observable for s in touching) >= 0.9 * len(touching)
    for on, off in sim.contact_intervals(run.steps):
        inner = [s for s in touching if on + 0.05 <= s.t < off - 0.05]
        total = np.array([np.linalg.norm(sum(c.force for c in s.contacts)) for s in inner])
        # Away from the 50 ms where it builds up or fades, the post pushes with a few N
        # at least, and the yielding controller keeps it moderate.
        assert total.min() >= 3.0, total.min()
        assert total.max() <= 60.0, total.max()
        assert np.median(total) >= 10.0


def test_contact_slides_along_the_arm_and_the_post(run):
    model = _lwr7()
    for on, off in sim.contact_intervals(run.steps):
        inner = [s for s in run.steps if on <= s.t < off]
        s_true = [project(model, s.q, s.contact_point, body=s.contact_body).s for s in inner]
        assert max(s_true) - min(s_true) > 0.15  # ~0.16 m of the 1.07 m backbone
        assert {"link4", "link5"} <= {s.contact_body for s in inner}
        z = [s.contact_point[2] for s in inner]
        assert max(z) - min(z) > 0.08  # [m] along the post too


def test_contact_force_pushes_the_arm_and_matches_mujoco_constraint_forces(run):
    post_axis = np.array([run.scenario.post.x, run.scenario.post.y])
    model = _lwr7()
    for k, s in enumerate(run.steps):
        # The arm has no joint limits active and no other contact, so MuJoCo's total
        # constraint force is the contacts' J^T F: this checks the sign of the force.
        assert_close(s.tau_ext_true, run.qfrc_constraint[k], 1e-9, "same J^T F, rounding")
        for c in s.contacts:
            out = (c.point[:2] - post_axis) / np.linalg.norm(c.point[:2] - post_axis)
            # Frictionless on a vertical post: horizontal, away from the post's axis.
            assert out @ c.force[:2] >= 0.97 * np.linalg.norm(c.force)
            assert abs(c.force[2]) <= 1e-5 * np.linalg.norm(c.force)
            dist = project(model, s.q, c.point, body=c.body).distance
            radius = next(g.radius for g in model.segments if g.body == c.body)
            # MuJoCo puts the point mid-penetration; penetrations stay below a few mm.
            assert abs(dist - radius) <= 0.003


def test_observer_matches_truth_after_settling(run):
    """The momentum observer is a first-order lag of tau_ext with time constant 1/K.

    For a discrete lag ``r+ = r + K dt (tau - r)`` following a ramp of slope tau_dot, the
    error settles at ``(1/K + dt) tau_dot``; 5/K after a transient what is left of it is
    e^-5 < 1 %. So, from 5/K after onset, the error is bounded by the lag term of the
    fastest change in the last 5/K, plus 2 % of |tau_ext| (the observer's Euler
    integral against MuJoCo's semi-implicit Euler) plus 0.02 N m.
    """
    sc = run.scenario
    K, dt = sim.DEFAULT_OBSERVER_GAIN, sc.timestep
    t = _arrays(run.steps, "t")
    true = _arrays(run.steps, "tau_ext_true")
    obs = _arrays(run.steps, "tau_ext_observed")
    err = np.linalg.norm(obs - true, axis=1)  # [N m]
    size = np.linalg.norm(true, axis=1)  # [N m]
    rate = np.linalg.norm(np.diff(true, axis=0, prepend=true[:1]), axis=1) / dt  # [N m/s]
    settle = int(round(5 / K / dt))  # steps in 5/K
    recent_rate = np.array([rate[max(0, k - settle) : k + 1].max() for k in range(len(t))])
    bound = (1 / K + dt) * recent_rate + 0.02 * size + 0.02
    intervals = sim.contact_intervals(run.steps)
    for on, off in intervals:
        m = (t >= on + 5 / K) & (t < off)
        assert np.all(err[m] <= bound[m]), np.max(err[m] / bound[m])
        # Where the contact changes slowly (lag term < 2 % of |tau|), within 5 %.
        quasi = m & ((1 / K + dt) * recent_rate < 0.02 * size)
        assert quasi.sum() > 0.5 * m.sum()
        assert np.max(err[quasi] / size[quasi]) <= 0.05
    # Without contact, from 5/K after each release: what is left of the last error
    # (e^-5 of ~1 N m) plus 0.02 N m.
    free = np.ones(len(t), bool)
    for on, off in intervals:
        free &= ~((t >= on) & (t < off + 5 / K))
    assert np.max(err[free]) <= 0.03


def test_run_is_reproducible_and_matches_step(run):
    sc = _observed()
    first = sc.run(duration=0.3)
    again = sc.run(duration=0.3)
    assert len(first) == 300
    assert sc.last_run is not None and sc.last_run.steps == 300
    print(f"\nrun(0.3 s): {sc.last_run.realtime_factor:.1f}x real time")
    for a, b, c in zip(first, again, run.steps[:300], strict=True):
        assert a.t == b.t == c.t
        assert np.array_equal(a.q, b.q) and np.array_equal(a.q, c.q)
        assert np.array_equal(a.tau_ext_observed, c.tau_ext_observed)
    assert_close(np.diff([s.t for s in first]), np.full(299, sc.timestep), 1e-12, "dt steps")


def test_steps_are_frozen_and_read_only(run):
    s = next(s for s in run.steps if s.in_contact)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.t = 0.0
    with pytest.raises(ValueError):
        s.q[0] = 1.0
    with pytest.raises(ValueError):
        s.contact_force[0] = 1.0


def test_mujoco_warnings_become_python_warnings_not_a_log_file(tmp_path, monkeypatch):
    import mujoco

    sim.StaticSim("planar4")  # installs the handler (if no one else did)
    monkeypatch.chdir(tmp_path)  # MuJoCo would write MUJOCO_LOG.TXT here
    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    d = mujoco.MjData(m)
    d.qvel[0] = 1e300  # "Nan, Inf or huge value in QVEL"
    with pytest.warns(sim.MujocoWarning, match="QVEL"):
        mujoco.mj_step(m, d)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_simulator_runs_without_an_observer_and_builds_no_estimator_part():
    import ast
    import inspect

    from app.sim import static

    runtime = [  # module level only, in the simulator's modules (not app.sim.observed)
        n for module in (sim, scenario, static)
        for n in ast.parse(inspect.getsource(module)).body if isinstance(n, ast.ImportFrom)
    ]
    estimator_imports = {n.module for n in runtime if (n.module or "").startswith("estimator")}
    # Only the shared input checks; no model, no observer (the caller passes one in).
    assert estimator_imports == {"estimator.errors"}, estimator_imports
    steps = sim.ObstacleScenario().run(duration=0.01)
    assert steps and all(s.tau_ext_observed is None for s in steps)
