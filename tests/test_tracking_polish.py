"""update()'s plain window step on noise-free tracks: polished to the global search's answer
(window.window_polish), checked against a fresh estimate() of the same sample."""

import numpy as np
import pytest

from conftest import LWR7, PANDA, PLANAR4
from estimator import ContactEstimator, RobotModel
from testsupport.contacts import make_contacts, sliding_track

# The profile's cost is 1 - sqrt(cos2): near an exact fit one unit in the last place of
# cos2 (2.2e-16) is 1.1e-16 of cost, and the polish pins the minimum only where rounding
# dominates, so the global search's own answers on these tracks lie between 0 and ~4e-14.
# 1e-11 leaves that rounding a factor of ~250 and lies 100-7000x below what the window
# step's one parabola through the grid samples left before (lwr7 1.3e-9, planar4 4.9e-9,
# Panda 7.2e-8 on benchmarks.speed's tracks).
COST_TOL = 1e-11
# The force of an exact fit at the same place (within 1 mm of the global's point: the
# parabola stopped up to 0.15 mm short): the parabola's answer was up to 4 % off on the
# Panda; the polished one within 4e-6 (a cost of 1e-10 allows about sqrt(2e-10) = 1.4e-5
# of angle). Elsewhere the same cost at another place is another exact fit of the same
# torque (the line of action's other crossing of the link: panda track 2, step 27, 9 mm
# along the arm, the force reversed), which the cost check covers.
FORCE_TOL = 1e-4
SAME_PLACE = 1e-3  # [m]


@pytest.mark.parametrize("name, path", [("panda", PANDA), ("lwr7", LWR7),
                                        ("planar4", PLANAR4)])
def test_clean_window_steps_reach_the_global_searchs_cost(name, path):
    robot, twin = RobotModel.from_mjcf(path), RobotModel.from_mjcf(path)
    rng = np.random.default_rng(1)
    checked, gaps = 0, []
    for q0, _, body in make_contacts(name, 4, 0)[:4]:
        _, track = sliding_track(twin, q0, body, None, rng, 40)
        est, ref = ContactEstimator(robot), ContactEstimator(twin)
        for q, tau in track:
            e = est.update(q, tau)
            if est.last_event != "local" or e.ambiguity:
                continue  # the plain window step's answers alone
            g = ref.estimate(q, tau)  # the independent path: a fresh global search
            checked += 1
            same = np.linalg.norm(e.point - g.point) < SAME_PLACE
            force_gap = np.linalg.norm(e.force - g.force) / np.linalg.norm(g.force)
            gaps.append((e.cost - g.cost, force_gap if same else 0.0, same))
    assert checked >= 60, f"only {checked} plain local steps on {name}'s clean tracks"
    worst_cost, worst_force, _ = np.max(gaps, axis=0)
    assert sum(g[2] for g in gaps) >= 0.95 * checked  # nearly all at the global's place
    assert worst_cost <= COST_TOL, f"{name}: a window step {worst_cost:.3g} above the global"
    assert worst_force <= FORCE_TOL, f"{name}: a window step's force {worst_force:.3g} off"
