"""RobotModel.states_for: the kinematics of many configurations at once, against the robot's
own one-configuration path (RobotModel.backbone), and the estimator's answers with the
batched states handed over (update / estimate ``state=``) against its answers without
them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import LWR7, PANDA, PLANAR4
from estimator import ContactEstimator, EstimatorError, EstimatorOptions, RobotModel
from testsupport.logs import contact_chunks

FIELDS = ("q", "origin", "R_world_segment", "E", "V_world", "W_world", "support")


@pytest.fixture(scope="module", params=[LWR7, PANDA, PLANAR4], ids=["lwr7", "panda", "planar4"])
def robot(request):
    return RobotModel.from_mjcf(request.param)


def _configurations(robot: RobotModel, n: int, seed: int = 0) -> np.ndarray:
    """n configurations [rad] within the joint limits (seeded)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    return lo + rng.random((n, robot.nq)) * (hi - lo)


def test_states_are_the_robots_own_bit_for_bit(robot):
    qs = _configurations(robot, 300)
    batched = robot.states_for(qs)
    assert len(batched) == len(qs)
    for q, b in zip(qs, batched, strict=True):
        a = robot.backbone(q)
        for f in FIELDS:
            x, y = getattr(a, f), getattr(b, f)
            assert x.shape == y.shape and x.tobytes() == y.tobytes(), f
            assert not y.flags.writeable or y is x, f  # support: the robot's own mask
    # each state its own arrays: one kept state does not keep the whole batch
    assert all(getattr(batched[0], f).base is None or getattr(batched[0], f).base.size
               < 100 * robot.nv * len(robot.segments) for f in FIELDS[:-1])
    assert robot.states_for(np.zeros((0, robot.nq))) == []


def _same_estimate(a, b) -> None:
    """Every field of two estimates equal (floats and arrays bit for bit), but the time."""
    assert (a is None) == (b is None)
    if a is None:
        return
    for f in dataclasses.fields(a):
        if f.name == "solve_time":
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.tobytes() == y.tobytes(), f.name
        else:
            assert repr(x) == repr(y), f.name


@pytest.mark.parametrize("options", [
    EstimatorOptions(noise_std=0.02),
    EstimatorOptions.for_real_torques("normal", noise_std=0.02),
], ids=["default", "real-torques"])
def test_update_with_states_gives_the_same_answers(options):
    robot, own = RobotModel.from_mjcf(LWR7), RobotModel.from_mjcf(LWR7)  # batched, own path
    (_, q, _, tau), = contact_chunks(1.0, robot)  # still 0.6 s, then a 20 N push on link5
    tau = tau - tau[:500].mean(axis=0)  # tared from the rest
    q, tau = q[550:], tau[550:]  # 50 samples at rest, then 400 in contact
    plain, batched = ContactEstimator(own, options), ContactEstimator(robot, options)
    found = 0
    for k, st in enumerate(robot.states_for(q)):
        a = plain.update(q[k], tau[k])
        b = batched.update(q[k], tau[k], state=st)
        _same_estimate(a, b)
        assert plain.last_event == batched.last_event
        found += a is not None
        # the state handed over is the one the robot hands for q (its last)
        assert a is None or robot.backbone_checked(q[k].copy()) is st
        if k % 50 == 0:
            _same_estimate(plain.estimate(q[k], tau[k]), batched.estimate(q[k], tau[k], state=st))
    assert found == 400


def test_bad_states_are_refused_in_one_line():
    robot = RobotModel.from_mjcf(LWR7)
    other = RobotModel.from_mjcf(PLANAR4)
    q = _configurations(robot, 2)
    tau = np.full(robot.nv, 1.0)
    est = ContactEstimator(robot)
    st = robot.states_for(q)
    for state, says in ((st[1], "expected the state of q"), ("E", "expected a BackboneState"),
                        (other.states_for(_configurations(other, 1))[0], "of another robot")):
        with pytest.raises(EstimatorError, match=says) as info:
            est.update(q[0], tau, state=state)
        assert "\n" not in str(info.value)
    for qs, says in ((q[:, :3], "shape"), (np.full((2, robot.nq), np.nan), "NaN"),
                     ("qs", "array")):
        with pytest.raises(EstimatorError, match=says):
            robot.states_for(qs)
