"""The tracking step's scalar shortcuts (issue 24) give the numpy paths' values bit for bit:
window_basin's positions and distances (window._window_positions) against the vectorised
form it replaced, its interval length against np.linalg.norm, and _select's every-one-kept
shortcut against the body-first selection, on seeded q, torques and windows of three
robots."""

import numpy as np
import pytest

from conftest import LWR7, PLANAR4, REPO
from estimator import RobotModel, ambiguity, search, window
from estimator.objective import measure

ROBOTS = {"lwr7": LWR7, "planar4": PLANAR4, "panda": REPO / "assets" / "panda" / "panda.xml"}


def _numpy_distances(state, prof, best, idx):
    """The vectorised positions and distances (the form before the scalar shortcut)."""
    k = prof.segment[idx]
    P = state.origin[k] + prof.t[idx][:, None] * state.R_world_segment[k, :, 2]
    zb = state.R_world_segment[best.segment, :, 2]
    d = P - (state.origin[best.segment] + best.t * zb)
    return P, np.sqrt(np.add.reduce(d * d, axis=1))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_window_positions_are_the_numpy_values(name):
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(24)
    n = len(grid.s)
    for _ in range(40):
        meas = measure(robot.backbone(rng.uniform(robot.lower, robot.upper)),
                       rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        a = int(rng.integers(0, n - 20))
        b = int(rng.integers(a + 3, min(n, a + 300) + 1))
        prof = search.profile_grid(meas, grid.s[a:b], grid.segment[a:b], grid.t[a:b],
                                   np.zeros(b - a), np.ones(b - a, dtype=bool))
        best = prof.point(robot, int(rng.integers(0, b - a)))
        idx = rng.integers(0, b - a, 12)
        P, dist = _numpy_distances(meas.state, prof, best, idx)
        pos = window._window_positions(meas.state, prof, best)
        got = [pos(int(i)) for i in idx]
        assert [p for p, _ in got] == [tuple(row) for row in P.tolist()]
        assert [d for _, d in got] == dist.tolist()
        for far in (0.0, float(np.median(dist)), float(dist.max()), 1.1 * float(dist.max())):
            assert window._any_far(meas.state, prof, best, idx.tolist(), far) == any(
                d >= far for _, d in got)
        for i, j in zip(idx[:6].tolist(), idx[6:].tolist(), strict=True):
            chord = P[idx.tolist().index(j)] - P[idx.tolist().index(i)]
            assert window._norm3(pos(j)[0], pos(i)[0]) == float(
                np.sqrt(np.add.reduce(chord * chord)))
            assert window._norm_np(pos(j)[0], pos(i)[0]) == float(np.linalg.norm(chord))


def test_select_candidates_keeps_the_best_of_every_body_first():
    """select_candidates' promise, checked as properties (not a copy of its loop): at most n,
    best first; all of them where they fit (the shortcut); else as many bodies named as n
    allows, each body's kept candidates its best ones."""
    robot = RobotModel.from_mjcf(LWR7)
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(7)
    meas = measure(robot.backbone(rng.uniform(robot.lower, robot.upper)),
                   rng.normal(0.0, 1.0, robot.nv), robot.lengths)
    body = lambda c: robot.segments[c[0].segment].body  # noqa: E731
    for _ in range(30):
        idx = rng.integers(0, len(grid.s), int(rng.integers(0, 10)))
        cands = [(search._point_at(robot, meas, int(grid.segment[i]), float(grid.t[i])),
                  str(rng.choice(["interval_end", "valley_end"]))) for i in idx]
        ranked = sorted(cands, key=lambda c: c[0].cost)
        for n in (8, 2):  # the default max_candidates (shortcut when all fit), and fewer
            kept = ambiguity.select_candidates(robot, cands, n)
            if len(cands) <= n:
                assert kept == tuple(ranked)
                continue
            assert len(kept) == n and list(kept) == [c for c in ranked if c in kept]
            assert len({body(c) for c in kept}) == min(n, len({body(c) for c in cands}))
            for b in {body(c) for c in kept}:
                mine = [c for c in ranked if body(c) == b]
                assert [c for c in kept if body(c) == b] == mine[: len(
                    [c for c in kept if body(c) == b])]


def test_basin_bodies_is_bodies_text():
    robot = RobotModel.from_mjcf(LWR7)
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = int(rng.integers(0, len(grid.s) - 1))
        b = int(rng.integers(a + 1, min(len(grid.s), a + 200) + 1))
        sb = grid.segment[a:b]
        assert window._basin_bodies(robot, sb) == ambiguity.bodies_text(robot, sb)


def _flat_runs_by_loop(cb, sb, b0, tol_flat):
    """The flat stretches sample by sample (the form before the grouped runs): each
    segment's floor, then consecutive flat samples joined."""
    floor = np.array([cb[sb == k].min() for k in sb.tolist()])
    starts, stops = [], []
    for i in range(len(cb)):
        if cb[i] <= floor[i] + tol_flat:
            if stops and stops[-1] == i - 1 + b0:
                stops[-1] = i + b0
            else:
                starts.append(i + b0)
                stops.append(i + b0)
    return starts, stops


def test_window_flat_groups_runs_as_the_loop():
    """_window_flat's runs (ambiguity.flat_runs: grouped in numpy past _SCALAR_RUNS flat
    samples, in Python below) are the sample-by-sample loop's, on seeded basins of one to
    three segments, few and many flat samples, runs touching the basin's ends."""
    rng = np.random.default_rng(24)
    sizes = set()
    for _ in range(600):
        n = int(rng.integers(1, 400))
        sb = np.sort(rng.integers(0, int(rng.integers(1, 4)), n))
        cb = rng.uniform(0.0, 1.0, n) * rng.choice([1e-6, 1e-3, 1.0])
        if rng.random() < 0.5:  # long flat stretches: plateaus at the floor
            cb[rng.random(n) < rng.uniform(0.2, 0.95)] = 0.0
        tol_flat = float(rng.choice([0.0, 1e-7, 1e-4, 0.5]))
        b0 = int(rng.integers(0, 500))
        want = _flat_runs_by_loop(cb, sb, b0, tol_flat)
        assert window._window_flat(cb, sb, b0, tol_flat) == want
        sizes.add(sum(b - a + 1 for a, b in zip(*want, strict=True)) > ambiguity._SCALAR_RUNS)
    assert sizes == {True, False}  # both branches ran
