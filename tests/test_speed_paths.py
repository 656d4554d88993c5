"""The speed paths of the profile (issue 24) give the plain paths' values bit for bit: the
design's product over the rows of the samples' segments alone (objective.design_rows)
against the product over every row, at random q, torques and column ranges on the three
robots (the rows left out hold exact zeros)."""

import numpy as np
import pytest

from conftest import LWR7, PLANAR4, REPO
from estimator import RobotModel, search
from estimator.objective import _trim_exact, design_rows, measure, profile_on_grid

ROBOTS = {"lwr7": LWR7, "planar4": PLANAR4, "panda": REPO / "assets" / "panda" / "panda.xml"}


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_row_trimmed_profile_is_the_full_product(name):
    robot = RobotModel.from_mjcf(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(24)
    n, trimmed = len(grid.s), 0
    for _ in range(60):
        q = rng.uniform(robot.lower, robot.upper)
        meas = measure(robot.backbone(q), rng.normal(0.0, 1.0, robot.nv), robot.lengths)
        a = int(rng.integers(0, n - 3))
        b = int(rng.integers(a + 3, min(n, a + 400) + 1))
        rows = search.grid_rows(grid, a, b)
        k0, k1 = int(grid.segment[a]), int(grid.segment[b - 1]) + 1
        assert rows == design_rows(grid.design.shape[0], k0, k1)
        full_cost, full_valid = profile_on_grid(meas, grid.design[:, a:b])
        if rows is None:
            continue
        r0, r1 = rows
        assert r0 <= 3 * k0 and 3 * k1 <= r1 and r0 % 8 == 0
        assert not grid.design[:r0, a:b].any() and not grid.design[r1:, a:b].any()
        cost, valid = profile_on_grid(meas, grid.design[r0:r1, a:b], rows)
        assert np.array_equal(cost, full_cost) and np.array_equal(valid, full_valid)
        trimmed += 1
    if not _trim_exact():  # this BLAS sums otherwise: the rows are never trimmed
        assert trimmed == 0
        pytest.skip("this process's matrix product gives a row-trimmed design other bits")
    assert trimmed > 0 or name == "planar4"  # planar4's 12 rows: often nothing to leave out
