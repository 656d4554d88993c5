"""The objective: closed-form elimination of phi, amplitude, analytic gradient."""

import numpy as np
import pytest

from conftest import LWR7, PLANAR4, assert_close
from estimator import RobotModel
from estimator.objective import best_over_phi, cost_and_gradient, cost_at, measure, profile_cost


@pytest.fixture(scope="module", params=[LWR7, PLANAR4], ids=["lwr7", "planar4"])
def robot(request):
    return RobotModel.from_mjcf(request.param)


def _meas(robot, rng):
    q = rng.uniform(-1.5, 1.5, robot.nq)
    tau = rng.normal(size=robot.nv)
    return q, tau, measure(robot.backbone(q), tau, robot.lengths)


def test_cost_matches_the_definition_with_pinocchio_jacobians(robot):
    """cost = 1 - cos(angle(tau_ext, J^T u)), J from RobotModel.point_jacobian (another path)."""
    rng = np.random.default_rng(0)
    q, tau, meas = _meas(robot, rng)
    for _ in range(50):
        s, phi = rng.uniform(0, 1), rng.uniform(-np.pi, np.pi)
        k, t = robot.locate(s)
        tau_u = robot.point_jacobian(q, s).T @ robot.direction(q, s, phi)
        if np.linalg.norm(tau_u) < 1e-6:
            continue
        expected = 1 - tau @ tau_u / (np.linalg.norm(tau) * np.linalg.norm(tau_u))
        assert cost_at(meas, k, t, phi) == pytest.approx(expected, abs=1e-12)


def test_profile_is_the_minimum_over_phi(robot):
    """best_over_phi equals a brute-force minimum over 20000 phi (1.6e-8 rad^2 grid error)."""
    rng = np.random.default_rng(1)
    _, _, meas = _meas(robot, rng)
    s = rng.uniform(0, 1, 40)
    k, t = robot.locate(s)
    phi = np.linspace(-np.pi, np.pi, 20000, endpoint=False)
    brute = cost_at(meas, k[:, None], t[:, None], phi[None, :])
    cost, phi_best, _, valid = best_over_phi(meas, k, t)
    assert_close(cost[valid], brute.min(axis=1)[valid], 1e-7, "profile vs brute force")
    # The returned phi attains the profile's value.
    assert_close(cost_at(meas, k, t, phi_best)[valid], cost[valid], 1e-10, "cost at best phi")
    assert_close(profile_cost(meas, k, t)[0], cost, 1e-12, "lean profile vs full")


def test_amplitude_is_least_squares(robot):
    """f minimizes |tau_ext - f tau_u| along the best direction: f = tau . tau_u / |tau_u|^2."""
    rng = np.random.default_rng(2)
    q, tau, meas = _meas(robot, rng)
    for s in rng.uniform(0, 1, 20):
        k, t = robot.locate(s)
        cost, phi, amp, valid = best_over_phi(meas, np.array([k]), np.array([t]))
        if not valid[0]:
            continue
        tau_u = robot.point_jacobian(q, s).T @ robot.direction(q, s, phi[0])
        f_ls = tau @ tau_u / (tau_u @ tau_u)
        assert amp[0] == pytest.approx(f_ls, rel=1e-9, abs=1e-12)


def test_gradient_matches_finite_differences():
    robot = RobotModel.from_mjcf(LWR7)
    rng = np.random.default_rng(3)
    _, _, meas = _meas(robot, rng)
    h = 1e-6
    for _ in range(30):
        k = int(rng.integers(1, len(robot.segments)))
        L = robot.lengths[k]
        t = rng.uniform(0.1 * L, 0.9 * L)
        phi = rng.uniform(-np.pi, np.pi)
        c, g = cost_and_gradient(meas, k, t, phi, robot.total_length)
        dt = h * robot.total_length  # d t = total_length d s inside a segment
        c_sp = cost_and_gradient(meas, k, t + dt, phi, robot.total_length)[0]
        c_sm = cost_and_gradient(meas, k, t - dt, phi, robot.total_length)[0]
        c_pp = cost_and_gradient(meas, k, t, phi + h, robot.total_length)[0]
        c_pm = cost_and_gradient(meas, k, t, phi - h, robot.total_length)[0]
        num = np.array([(c_sp - c_sm) / (2 * h), (c_pp - c_pm) / (2 * h)])
        # O(h^2) truncation and 1e-16/h rounding: 1e-7 absolute is ample.
        assert_close(g, num, 1e-7, "d cost / d (s, phi)")
        assert c == pytest.approx(float(cost_at(meas, k, t, phi)), abs=1e-14)


def test_a_candidate_that_makes_no_torque_gets_the_worst_cost():
    """LWR link1: a radial force crosses A1's axis and no other joint is upstream."""
    robot = RobotModel.from_mjcf(LWR7)
    rng = np.random.default_rng(4)
    _, _, meas = _meas(robot, rng)
    k = np.zeros(10, dtype=int)
    t = np.linspace(0, robot.lengths[0], 10)
    cost, _, amp, valid = best_over_phi(meas, k, t)
    assert not valid.any()
    assert np.all(cost == 1.0) and np.all(amp == 0.0)


def test_public_objective_function_agrees_with_the_estimate():
    """ContactEstimator.objective(q, tau)(s, phi) is the cost the search minimized."""
    from estimator import ContactEstimator

    robot = RobotModel.from_mjcf(LWR7)
    est = ContactEstimator(robot)
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])
    tau = robot.point_jacobian(q, 0.8).T @ (10 * robot.direction(q, 0.8, 1.0)) + 0.05
    e = est.estimate(q, tau)
    f = est.objective(q, tau)
    assert f(e.s, e.phi) == pytest.approx(e.cost, abs=1e-12)
    for s, phi in [(0.3, 0.0), (0.95, -2.0)]:
        assert f(s, phi) >= e.cost


def test_few_points_in_python_floats_give_numpys_values_bit_for_bit(robot):
    """profile_cost on up to SCALAR_POINTS points (Python floats) equals the vectorized path
    (the same points padded past the threshold) exactly, valid flags and dtypes included,
    with the base's on-axis points (no torque) and the planar arm's rank-one G among them."""
    from estimator.objective import SCALAR_POINTS

    rng = np.random.default_rng(7)
    n = len(robot.segments)
    for _ in range(40):
        _, _, meas = _meas(robot, rng)
        k = rng.integers(0, n, SCALAR_POINTS)
        t = rng.uniform(0, 1, SCALAR_POINTS) * robot.lengths[k]
        t[::3] = 0.0  # segment starts: on a joint axis for the first links
        for m in range(SCALAR_POINTS + 1):
            cost, valid = profile_cost(meas, k[:m], t[:m])
            pad = 2 * SCALAR_POINTS  # beyond the threshold: numpy's path
            ref_cost, ref_valid = profile_cost(meas, np.resize(k[:m], pad), np.resize(t[:m], pad))
            assert cost.dtype == np.float64 and valid.dtype == np.bool_
            assert np.array_equal(cost, ref_cost[:m]) and np.array_equal(valid, ref_valid[:m])


def test_measurements_of_a_kept_state_equal_those_of_a_fresh_one(robot):
    """measure keeps H, its coefficients and the scale on the state (a repeated q's): the
    next torque at that q gets every array and the scale of a fresh model's measurement,
    bit for bit."""
    fresh = RobotModel.from_mjcf(robot.source)
    rng = np.random.default_rng(9)
    q = rng.uniform(-1.5, 1.5, robot.nq)
    for _ in range(3):
        tau = rng.normal(size=robot.nv)
        meas = measure(robot.backbone(q), tau, robot.lengths)
        ref = measure(fresh.backbone(q.copy()), tau, fresh.lengths)
        fresh.backbone(rng.uniform(-1.5, 1.5, robot.nq))  # the fresh model keeps nothing of q
        for name in ("m", "H", "e", "coeffs"):
            assert np.array_equal(getattr(meas, name), getattr(ref, name))
        assert meas.scale == ref.scale and meas.tau_norm == ref.tau_norm


def test_profile_cost_equals_best_over_phi_on_whole_grids():
    """profile_cost (the search's branches: all regular, regular wherever a torque is made,
    rank one somewhere) gives best_over_phi's cost bit for bit on the whole grid of each
    robot: the LWR's base link makes no torque, the Panda has rank-one stretches, the
    planar arm is rank one everywhere."""
    from conftest import REPO
    from estimator.search import make_grid

    for path in (LWR7, REPO / "assets" / "panda" / "panda.xml", PLANAR4):
        robot = RobotModel.from_mjcf(path)
        grid = make_grid(robot, 0.002)
        rng = np.random.default_rng(10)
        for _ in range(5):
            _, _, meas = _meas(robot, rng)
            cost, valid = profile_cost(meas, grid.segment, grid.t)
            ref_cost, _, _, ref_valid = best_over_phi(meas, grid.segment, grid.t)
            assert np.array_equal(cost, ref_cost) and np.array_equal(valid, ref_valid)
            assert not valid.all() or path != LWR7
