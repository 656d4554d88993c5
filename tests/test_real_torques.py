"""The default for real torques (issue 20): its values, and that every entry point for real
torques builds it: ``torque-contact analyze`` (and through it the log replay and the ROS
watch), the Franka replay and the Franka report. Known answers: the options written out
here, field by field, from the rule's outcome (benchmarks/real_torques.py, "Choosing the
default"), not read from the preset."""

from __future__ import annotations

import math
import time

import pytest

from app.analyze import AnalysisOptions
from estimator import ContactEstimator, EstimatorError, EstimatorOptions, RobotModel
from estimator.options import REAL_TORQUES, REAL_TORQUES_NORMAL, real_torques

CONE = {"force_model": "cone", "friction": 0.3, "model_error": 0.0, "noise_from_residual": True}
NORMAL = {"force_model": "normal", "model_error": math.radians(2.0), "noise_from_residual": True}


def _has(o: EstimatorOptions, want: dict) -> bool:
    return all(getattr(o, k) == v for k, v in want.items())


def test_the_presets_are_the_rules_outcome():
    assert REAL_TORQUES == CONE and REAL_TORQUES_NORMAL == NORMAL
    assert real_torques("cone") == CONE and real_torques("normal") == NORMAL
    real_torques("cone")["friction"] = 9.0  # a copy: the preset stays
    assert REAL_TORQUES["friction"] == 0.3
    with pytest.raises(EstimatorError, match="force_model"):
        real_torques("rigid")


def test_for_real_torques_takes_overrides_and_refuses_bad_ones():
    o = EstimatorOptions.for_real_torques(noise_std=0.05)
    assert _has(o, CONE) and o.noise_std == 0.05 and o.method == "profile"
    n = EstimatorOptions.for_real_torques("normal", noise_std=0.05)
    assert _has(n, NORMAL) and n.friction == 0.5  # the cone's friction unused, its default
    assert EstimatorOptions.for_real_torques(model_error=0.01).model_error == 0.01
    with pytest.raises(EstimatorError, match="friction"):
        EstimatorOptions.for_real_torques(friction=-1.0)
    with pytest.raises(EstimatorError, match="options"):
        EstimatorOptions.for_real_torques(magic=1)


def test_analyze_builds_the_normal_preset_and_the_cone_one_flag_away():
    """AnalysisOptions (the CLI's defaults and ``--force-model cone``, parsed by the CLI's own
    parser): the estimator's options are the preset of that force model with analyze's
    noise level, min_torque and method."""
    import argparse

    from app.analyze.cli import add_estimation_arguments, add_log_arguments, analysis_options

    p = argparse.ArgumentParser()
    p.add_argument("--robot", required=True)  # as analyze's own parser defines it
    add_log_arguments(p)
    add_estimation_arguments(p)
    for flags, want in (([], NORMAL), (["--force-model", "cone"], CONE)):
        opts = analysis_options(p.parse_args(["--robot", "panda", *flags]))
        o = opts.estimator_options()
        assert _has(o, want), flags
        assert (o.noise_std, o.min_torque, o.method) == (0.05, 0.5, "profile")
    robot = RobotModel.from_mjcf(_lwr7())
    assert AnalysisOptions(robot="lwr7").estimator(robot).options == \
        AnalysisOptions(robot="lwr7").estimator_options()


def _lwr7():
    from app.robots import resolve_robot

    return resolve_robot("lwr7")


def test_the_log_replay_uses_analyzes_preset_and_the_estimator_tabs_force_model(touches):
    """A Franka touch opened as a log: the frame's options are analyze's (the normal preset),
    and the Estimator tab's Force model switches them to the cone's preset in one click."""
    from app.live.session import Session

    s = Session("panda", seed=0)
    s.step({"touch": len(touches) - 1})
    s.step({"touch_log": True})
    assert s.mode == "log"
    o = s.current.frame(s.settings, time.perf_counter()).options
    assert _has(o, NORMAL)
    assert s.apply({"force_model": "cone"}) == []
    o = s.current.frame(s.settings, time.perf_counter()).options
    assert _has(o, CONE)


def test_the_franka_replay_and_report_use_the_cone_preset(touches):
    """The replay mode's frame, replay_items' estimates and the report's "default" row: the
    cone preset at the touch's rest noise, detection off."""
    from app.franka.estimates import replay_estimator_options, rest_noise_of_mean
    from app.franka.replay import replay_items
    from app.franka.report.analysis import mean_row
    from app.franka.report.findings import _row_cells  # noqa: F401  (the row renders)
    from app.live.session import Session

    o = replay_estimator_options(0.01)
    assert _has(o, CONE) and o.noise_std == 0.01 and o.onset_sigmas == 0.0
    s = Session("panda", seed=0)
    assert s.apply({"mode": "replay"}) == [] and s.mode == "replay"
    f = s.current.frame(s.settings, time.perf_counter())
    assert _has(f.options, CONE) and f.options.onset_sigmas == 0.0
    robot = s.robot
    items = replay_items(robot=robot, data=touches[-3:])
    for it in items:
        want = ContactEstimator(robot, **CONE, noise_std=rest_noise_of_mean(it.touch),
                                onset_sigmas=0.0).estimate(it.touch.q, it.touch.delta_tau_mean)
        assert (it.estimate.body, it.estimate.s) == (want.body, want.s)
        row = mean_row(robot, it.touch, "default")
        assert row.est_link == int(want.body.removeprefix("panda_link"))
