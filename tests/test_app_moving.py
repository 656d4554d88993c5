"""The moving arm on every bundled robot that has one (app.robots.PROFILES): the Panda's
scenario makes contact frames that the app's pipeline locates; planar4 says why it has none."""

import numpy as np
import pytest

pytest.importorskip("mujoco")

from app.live.session import Session  # noqa: E402
from app.robots import PROFILES  # noqa: E402

RATE = 30.0  # [Hz] the app's frame rate in the moving mode


def _frames(s: Session, t_end: float):
    """The views of the moving arm at 30 Hz from its start to scenario time ``t_end`` [s]."""
    t0 = s.current.clock
    return [s.update(t0 + k / RATE) for k in range(int(t_end * RATE) + 1)]


@pytest.mark.slow
def test_the_panda_moving_arm_touches_link5_then_link4_and_is_located():
    s = Session("panda", snr_db=None, seed=0)
    assert s.apply({"moving": True}) == [] and s.mode == "moving"
    views = _frames(s, 6.5)
    touched = [v for v in views if v.truth is not None]
    bodies = {v.truth.body for v in touched}
    assert {"panda_link5", "panda_link4"} <= bodies, bodies
    # The truth is MuJoCo's own contact (the scenario's, from_world); the estimate the
    # observer's tau through the app's pipeline. Once the press holds (the observer settled,
    # the contact no longer sliding: the last 0.5 s of each hold), the estimate is on the
    # touched link within 2 cm (the Panda's link4/5 joint sits inside the second press's
    # stretch, so that estimate is "uncertain" about which of the two, mm apart).
    for lo, hi, body in ((2.6, 3.1, "panda_link5"), (6.0, 6.5, "panda_link4")):
        held = [v for v in touched if lo <= v.sim_time <= hi]
        assert held, (lo, hi)
        for v in held:
            assert v.truth.body == body and v.estimate is not None
            assert v.errors[0] < 20.0, (v.sim_time, v.errors)
    assert all(v.obstacle == (*PROFILES["panda"].moving.post,) for v in views)
    free = [v for v in views if v.sim_time < 1.0]
    assert free and all(v.truth is None and v.estimate is None for v in free)


def test_planar4_has_no_moving_arm_and_says_why():
    s = Session("planar4")
    problems = s.apply({"moving": True})
    assert s.mode == "static" and len(problems) == 1
    assert "lwr7 and panda" in problems[0] and PROFILES["planar4"].no_moving in problems[0]
    assert ("moving", "Moving arm") not in s.setup().modes


def test_each_bundled_robot_has_one_profile():
    from app.robots import ROBOTS, profile_of

    assert set(PROFILES) == set(ROBOTS)
    for name, path in ROBOTS.items():
        p = profile_of(path)
        assert p is PROFILES[name] and (p.moving is None) == bool(p.no_moving)
        s = Session(name, snr_db=None)
        np.testing.assert_array_equal(s.home, np.clip(p.home, s.lower, s.upper))
