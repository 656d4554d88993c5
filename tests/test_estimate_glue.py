"""estimate()'s shortcuts (issue 24) give the plain paths' answers: the profile's in-place
mixed path against best_over_phi's general closed form (another code path) bit for bit, the
brackets' costs the same way, the numpy run finders against a sample-by-sample walk, the
polish's kept nearest sample against segment_nearest, and one grid per robot and spacing."""

import numpy as np
import pytest

from conftest import LWR7, PLANAR4, REPO
from estimator import ContactEstimator, RobotModel, ambiguity, search
from estimator.objective import (
    _solve_pieces,
    best_over_phi,
    bracket_profile,
    grid_pieces,
    measure,
    profile_on_grid,
)

ROBOTS = {"lwr7": LWR7, "planar4": PLANAR4, "panda": REPO / "assets" / "panda" / "panda.xml"}


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.array_equal(a.view(np.int64), b.view(np.int64)))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_grid_and_bracket_costs_are_best_over_phi_bit_for_bit(name):
    # planar4: rank one everywhere and its base sample invalid; panda: regular and rank-one
    # stretches on one grid (the mixed path); lwr7 regular where it makes torque.
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(7)
    for _ in range(25):
        q = rng.uniform(robot.lower, robot.upper)
        meas = measure(robot.backbone(q), rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        cost, valid = profile_on_grid(meas, grid.design)
        # best_over_phi's pieces are quadratic_pieces' (t t c2 + t c1 + c0, no FMA) and the
        # grid's a matrix product: compare each closed form on the grid's own pieces.
        ref, _, _, ref_valid = _closed_form_on(meas, grid)
        assert _same_bits(cost, ref) and np.array_equal(valid, ref_valid)
        k = rng.integers(0, len(robot.segments), 4)
        u = rng.uniform(0.0, 1.0, (4, 33))
        T = robot.lengths[k][:, None] * u  # lo + (hi - lo) u with lo = 0: the same bits
        got = bracket_profile(meas, k, np.zeros(4), robot.lengths[k], u)
        powers = np.stack([np.ones_like(T), T, T * T], axis=1)
        pieces = np.ascontiguousarray((meas.coeffs[k].transpose(0, 2, 1) @ powers)
                                      .transpose(1, 0, 2))
        assert _same_bits(got, _solve_pieces(meas, *pieces, want_w=True)[0])
        # and close to best_over_phi's own pieces (no FMA in its polynomial)
        want = best_over_phi(meas, np.repeat(k, 33), T.ravel())[0].reshape(4, 33)
        assert np.allclose(got, want, rtol=0.0, atol=1e-6)


def _closed_form_on(meas, grid):
    """best_over_phi's general path (want_w: the np.where of both forms) on the grid's
    pieces."""
    cost, valid, w0, w1 = _solve_pieces(meas, *grid_pieces(meas, grid.design), want_w=True)
    return cost, w0, w1, valid


def _walk_runs(flat, link):
    """The runs of consecutive flat samples (linked), sample by sample."""
    runs, start = [], None
    for i, f in enumerate(flat):
        if f and start is not None and (link is None or link[i - 1]) and flat[i - 1]:
            continue
        if start is not None:
            runs.append((start, i - 1))
            start = None
        if f:
            start = i
    if start is not None:
        runs.append((start, len(flat) - 1))
    return runs


@pytest.mark.parametrize("use_link", [False, True])
def test_flat_runs_in_numpy_are_the_walks_runs(use_link, monkeypatch):
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(2, 300))
        cost = np.where(rng.random(n) < 0.8, 0.0, 1.0)  # long flat stretches at cost 0
        seg = np.zeros(n, dtype=int)
        link = rng.random(n - 1) < 0.95 if use_link else None
        want = _walk_runs(cost <= 1e-9, link)
        for scalar in (0, 10_000):  # every run found in numpy, then in the scalar loop
            monkeypatch.setattr(ambiguity, "_SCALAR_RUNS", scalar)
            got = ambiguity.flat_runs(seg, cost, link, 0, n - 1, 1e-9)
            assert got == want


def test_run_around_a_long_valley_is_the_walks_run(monkeypatch):
    rng = np.random.default_rng(5)
    for _ in range(300):
        n = int(rng.integers(3, 400))
        cost = np.where(rng.random(n) < 0.97, 0.0, 1.0)
        valid = rng.random(n) < 0.99
        link = rng.random(n - 1) < 0.99
        i = int(rng.integers(0, n))
        ok = valid & (cost <= 0.5)
        want = None
        if ok[i]:
            j0 = i
            while j0 > 0 and link[j0 - 1] and ok[j0 - 1]:
                j0 -= 1
            j1 = i
            while j1 < n - 1 and link[j1] and ok[j1 + 1]:
                j1 += 1
            want = (j0, j1)
        for scalar in (2, 24, 10_000):
            monkeypatch.setattr(ambiguity, "_SCALAR_RUNS", scalar)
            assert ambiguity._run_around(i, 0.5, cost, valid, link) == want


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_the_polishs_kept_sample_is_segment_nearests(name):
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper)
        meas = measure(robot.backbone(q), rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        best, points, prof, _ = search.profile_search(robot, meas, grid, 6)
        for p in points:
            assert search.nearest_of_segment(prof, p) == search.segment_nearest(
                prof.segment, prof.t, p.segment, p.t)
        other = search.Point(best.segment, best.t, best.s, 0.0, 0.0, best.cost)  # not kept
        assert search.nearest_of_segment(prof, other) == search.segment_nearest(
            prof.segment, prof.t, best.segment, best.t)


def test_estimators_of_one_robot_share_one_read_only_grid():
    robot = RobotModel.from_mjcf(LWR7)
    a, b = ContactEstimator(robot), ContactEstimator(robot, noise_std=0.1)
    assert a.judge.grid is b.judge.grid
    assert ContactEstimator(robot, grid_spacing=0.004).judge.grid is not a.judge.grid
    assert ContactEstimator(RobotModel.from_mjcf(LWR7)).judge.grid is not a.judge.grid
    for arr in a.judge.grid:
        assert not arr.flags.writeable
