"""Issue 20, the onset measured at rest (app/analyze/onset.py): a touch under the unmeasured
floor (0.5 N m) but far above the rest noise the tare measured is detected; a rest-only log
with that noise gives no contact; a log with no rest window keeps the unmeasured onset and
says so.

The logs: the lwr7 still at one pose, 1 kHz, tau_ext = bias B + a push + seeded noise of
SIGMA per joint. Known answers (independent of the analyzer's code): the rest residual's RMS
norm is SIGMA sqrt(7) = 0.0265 N m (within 10 %: 1000 samples x 7 joints), so the measured
onset is 5 x that plus the level's drift (a few mN m: the mean of ~100 samples moves by
SIGMA / sqrt(100) per joint) = 0.13-0.16 N m; the unmeasured one max(0.5, 5 x 0.05 x sqrt 7)
= 0.661 N m. A push of |tau| = 0.3 N m (11 residual norms) lies between them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.analyze import AnalysisOptions, analyze_log, log_source
from app.analyze.cli import summary
from app.analyze.write import write_csv
from conftest import LWR7
from estimator import RobotModel
from testsupport.logs import link5_push

Q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad]
B = np.array([0.4, -0.7, 0.2, 0.5, -0.3, 0.25, -0.1])  # [N m] |B| = 1.06: over the floor
SIGMA = 0.01  # [N m]
PUSH = 0.3  # [N m] |tau| of the touch
FIXED_ON = max(0.5, 5 * 0.05 * np.sqrt(7))  # [N m] the unmeasured onset (0.661)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


def _push(robot) -> np.ndarray:
    tau = link5_push(robot, LWR7, Q, 10.0)
    return PUSH * tau / np.linalg.norm(tau)


def _log(robot, tmp, name, n, touch=None, q=None, seed=0):
    t = np.arange(n) * 1e-3
    tau = B + np.random.default_rng(seed).normal(0.0, SIGMA, (n, 7))
    if touch is not None:
        tau[(t >= touch[0]) & (t < touch[1])] += _push(robot)
    q = np.tile(Q, (n, 1)) if q is None else q
    return log_source(write_csv(tmp / f"{name}.csv", robot.joint_names, [(t, q, None, tau)]))


def test_a_touch_under_the_old_floor_far_above_the_rest_noise_is_detected(robot, tmp_path):
    src = _log(robot, tmp_path, "touch", 2000, touch=(1.0, 1.6))
    r = analyze_log(src, AnalysisOptions(robot=LWR7, noise_std=0.05))
    assert r.onset.measured and 0.12 < r.onset.on < 0.17, r.onset
    assert len(r.contacts) == 1, summary(r)
    c = r.contacts[0]
    # the push's samples are 0.3 N m +- the noise: every one is over the onset (0.3 - 5
    # SIGMA sqrt 7 > 0.17), and after it the torque is back to the rest noise (< release)
    assert abs(c.start - 1.0) < 1.5e-3 and abs(c.end - 1.599) < 1.5e-3, c.line()
    assert "measured at rest" in summary(r)
    # the same log at the unmeasured onset: not detected (0.3 < 0.661), and it says so
    fixed = analyze_log(src, AnalysisOptions(robot=LWR7, noise_std=0.05, onset="fixed"))
    assert not fixed.onset.measured and fixed.onset.on == pytest.approx(FIXED_ON)
    assert fixed.contacts == () and "--onset fixed" in summary(fixed)


def test_a_rest_only_log_with_that_noise_gives_no_contact(robot, tmp_path):
    for seed in range(3):
        r = analyze_log(_log(robot, tmp_path, f"rest{seed}", 5000, seed=seed),
                        AnalysisOptions(robot=LWR7, noise_std=0.05))
        assert r.onset.measured and r.onset.on < 0.17, r.onset
        assert r.contacts == (), summary(r)


def test_a_log_without_rest_keeps_the_unmeasured_onset_and_says_so(robot, tmp_path):
    n = 2000
    q = Q + 0.2 * np.sin(np.arange(n) * 1e-3)[:, None]  # moves all along: no rest window
    r = analyze_log(_log(robot, tmp_path, "moving", n, touch=(1.0, 1.6), q=q),
                    AnalysisOptions(robot=LWR7, noise_std=0.05))
    assert r.tare == () and not r.onset.measured
    assert r.onset.on == pytest.approx(FIXED_ON)
    text = summary(r)
    assert "no rest window: no tare" in text and "0.661 N m" in text, text
    # |B + push| <= 1.06 + 0.3 N m: over 0.661, the untared bias reads as contact all along,
    # as the tare line warns (the old behaviour, unchanged)
    assert "NONE: no rest window found" in text


def test_onset_option_is_checked(robot, tmp_path):
    src = _log(robot, tmp_path, "bad", 100)
    with pytest.raises(Exception, match="onset: expected one of"):
        analyze_log(src, dataclasses.replace(AnalysisOptions(robot=LWR7), onset="k-sigma"))
