"""The judgement's scalar shortcuts (issue 24) give the whole-array paths' answers exactly:
ambiguity.flat_runs' grouping of the flat samples (scalar, on Python lists) against
ambiguity._runs' whole-array grouping of the same mask, and _unpolished_minima's brackets
(the kept minima's windows looked up once) against the windows of every minimum then the
kept ones, on seeded costs, links and profiles of three robots."""

import numpy as np
import pytest

from conftest import LWR7, PLANAR4, REPO
from estimator import RobotModel, ambiguity, search
from estimator.objective import measure

ROBOTS = {"lwr7": LWR7, "planar4": PLANAR4, "panda": REPO / "assets" / "panda" / "panda.xml"}


def _flat_mask(seg, cost, b0, b1, tol_flat):
    """The flat samples of [b0, b1] (within tol_flat of their own segment's floor there)."""
    c, sg = cost[b0 : b1 + 1], seg[b0 : b1 + 1]
    return np.array([c[i] <= c[sg == sg[i]].min() + tol_flat for i in range(len(c))])


def test_flat_runs_group_as_runs_does():
    rng = np.random.default_rng(24)
    for trial in range(400):
        k = int(rng.integers(1, 300))
        seg = np.sort(rng.integers(0, 1 + trial % 4, k))
        # Plateaus (a valley's stretch: many flat samples) and noise (few): both groupings.
        cost = np.where(rng.random(k) < rng.random(), 0.0, rng.random(k) * 1e-3)
        link = rng.random(k) < (0.5 if trial % 2 else 0.98)
        b0 = int(rng.integers(0, k))
        b1 = int(rng.integers(b0, k))
        tol_flat = float(rng.choice([0.0, 1e-6, 1e-4]))
        got = ambiguity.flat_runs(seg, cost, link[b0:b1], b0, b1, tol_flat)
        flat = _flat_mask(seg, cost, b0, b1, tol_flat)
        want = [(i0 + b0, i1 + b0) for i0, i1 in ambiguity._runs(flat, link[b0:b1])]
        assert got == want


def _old_brackets(prof, idx, keep, win, has_lo, has_hi):
    """The brackets as computed before: every minimum's window, then the kept ones'."""
    w, lo_ok, hi_ok = win[idx], has_lo[idx], has_hi[idx]
    T = prof.t[w[keep]]
    return (prof.segment[idx[keep]], np.where(lo_ok[keep], T[:, 1], T[:, 2]),
            np.where(hi_ok[keep], T[:, 3], T[:, 2]))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_unpolished_brackets_are_the_previous_ones(name, monkeypatch):
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(24)
    seen = []
    real_polish = ambiguity.polish

    def polish(robot, meas, seg, lo, hi):
        seen.append((seg.copy(), lo.copy(), hi.copy()))
        return real_polish(robot, meas, seg, lo, hi)

    monkeypatch.setattr(ambiguity, "polish", polish)
    asked = 0
    for _ in range(30):
        meas = measure(robot.backbone(rng.uniform(robot.lower, robot.upper)),
                       rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        best, polished, prof, _ = search.profile_search(robot, meas, grid, 3)
        limit = best.cost + float(rng.choice([1e-4, 1e-2, 1.0]))
        seen.clear()
        points = ambiguity.unpolished_minima(robot, prof, [best, *polished], limit,
                                             floor=best.cost)
        if not seen:
            continue
        asked += 1
        seg, lo, hi = seen[0]
        # Which minima were kept: those whose bracket polish was given, in grid order.
        idx = search.grid_minima(prof)
        win, has_lo, has_hi, _, _ = ambiguity._secant_table(prof.segment, prof.t)
        mid = prof.t[win[idx][:, 2]]
        keep = np.zeros(len(idx), dtype=bool)
        for sk, lk, hk in zip(seg.tolist(), lo.tolist(), hi.tolist(), strict=True):
            keep |= (prof.segment[idx] == sk) & (mid >= lk) & (mid <= hk)
        old = _old_brackets(prof, idx, keep, win, has_lo, has_hi)
        for a, b in zip(old, (seg, lo, hi), strict=True):
            assert a.tolist() == b.tolist()
        assert len(points) == len(seg)
    assert asked > 0


def test_run_around_is_the_run_of_runs():
    """_run_around (grown in scalars from i) is the run of _runs' grouping that holds i."""
    rng = np.random.default_rng(7)
    for _ in range(400):
        k = int(rng.integers(1, 120))
        cost = np.where(rng.random(k) < 0.6, 0.0, rng.random(k))
        cost[rng.random(k) < 0.05] = np.nan
        valid = rng.random(k) < 0.9
        link = rng.random(max(k - 1, 0)) < 0.9
        level = float(rng.choice([0.0, 0.3, 0.9]))
        i = int(rng.integers(0, k))
        mask = valid & (cost <= level)
        want = next(((a, b) for a, b in ambiguity._runs(mask, link) if a <= i <= b), None)
        assert ambiguity._run_around(i, level, cost, valid, link) == want


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_sample_distances_are_the_fancy_index_and_sum_values(name):
    """analyze's positions and distances (ambiguity.sample_distances) against the form they
    replaced: the fancy index and ndarray.sum over the rows."""
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(24)
    n = len(grid.s)
    for _ in range(40):
        state = robot.backbone(rng.uniform(robot.lower, robot.upper))
        meas = measure(state, rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        a = int(rng.integers(0, n - 3))
        b = int(rng.integers(a + 1, n + 1))
        prof = search.profile_grid(meas, grid.s[a:b], grid.segment[a:b], grid.t[a:b],
                                   np.zeros(b - a), np.ones(b - a, dtype=bool))
        best = prof.point(robot, int(rng.integers(0, b - a)))
        z = state.R_world_segment[:, :, 2]
        seg = prof.segment
        P0 = state.origin[seg] + prof.t[:, None] * z[seg]
        d = P0 - (state.origin[best.segment] + best.t * z[best.segment])
        P, dist = ambiguity.sample_distances(state, prof, best)
        assert P.tobytes() == P0.tobytes()
        assert dist.tobytes() == np.sqrt((d * d).sum(axis=1)).tobytes()
