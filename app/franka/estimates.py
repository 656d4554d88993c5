"""What the live app needs of the Franka touches: their noise level, the replay's estimator,
the links an estimate names. Shared by the replay (:mod:`app.franka.replay`,
:mod:`app.live.modes`) and the report (:mod:`app.franka.report`), so that the live app does not
import the report generator.
"""

from __future__ import annotations

import math

import numpy as np

from app.franka.data import FrankaDataError, Touch
from estimator import ContactEstimate, ContactEstimator, RobotModel, verdict
from estimator.options import EstimatorOptions

__all__ = [
    "candidate_links",
    "estimator_for",
    "input_noise",
    "link_of",
    "replay_estimator_options",
    "rest_noise_of_mean",
    "rest_std",
]


def _distinct(rows: np.ndarray) -> np.ndarray:
    """The distinct rows of a block, in their first order (duplicated log rows dropped)."""
    _, first = np.unique(rows, axis=0, return_index=True)
    return rows[np.sort(first)]


def rest_std(touch: Touch) -> np.ndarray:
    """[N m] (nv,) per-joint std (ddof 1) of the distinct rest rows of one touch."""
    rest = _distinct(touch.tau_rest)
    if len(rest) < 2:
        raise FrankaDataError(
            f"{touch.source_file}: expected at least 2 distinct rest rows for a noise level, "
            f"got {len(rest)}"
        )
    return rest.std(axis=0, ddof=1)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def input_noise(sigma: float, n_rest: int, n_touch: int | None) -> float:
    """[N m] std of the estimator's input: one row (n_touch None) or the block mean."""
    if n_touch is None:
        return sigma * math.sqrt(1.0 + 1.0 / n_rest)
    return sigma * math.sqrt(1.0 / n_touch + 1.0 / n_rest)


def rest_noise_of_mean(touch: Touch) -> float:
    """[N m] the ``rest`` setting's noise_std for the block mean of one touch: the rms over
    joints of rest_std, times sqrt(1/n_touch + 1/n_rest) (distinct rows)."""
    n_rest = len(_distinct(touch.tau_rest))
    n_touch = len(_distinct(touch.delta_tau))
    return input_noise(_rms(rest_std(touch)), n_rest, n_touch)


def rest_noise_of_row(touch: Touch) -> float:
    """[N m] noise_std of one row of a touch minus the rest mean (a tared log sample): the
    rms over joints of rest_std, times sqrt(1 + 1/n_rest) (distinct rest rows)."""
    return input_noise(_rms(rest_std(touch)), len(_distinct(touch.tau_rest)), None)


def link_of(body: str) -> int:
    """``'panda_link4'`` -> 4."""
    return int(body.rsplit("link", 1)[1])


def candidate_links(robot: RobotModel, est: ContactEstimate) -> tuple[int, ...]:
    """Links named by an estimate, sorted: its :func:`estimator.verdict`'s links (the best's,
    its candidates', every link its noise interval or a flat valley covers, and the pair of a
    "coaxial" reason: link k or k+1 at a boundary on one joint axis)."""
    return tuple(sorted({link_of(b) for b in verdict(robot, est).links}))


def estimator_for(
    robot: RobotModel, noise_std: float, noise_from_residual: bool = False,
    force_model: str = "normal", model_error: float = 0.0,
) -> ContactEstimator:
    """The estimator used for every touch: defaults, the given noise, detection off;
    ``noise_from_residual`` (the estimator's own option, on by default there) only for the
    rest+resid, model and cone settings: rest and pooled judge with the sensor noise alone;
    ``model_error`` [rad] for the model setting."""
    return ContactEstimator(
        robot, noise_std=noise_std, onset_sigmas=0.0, noise_from_residual=noise_from_residual,
        force_model=force_model, model_error=model_error,
    )


def replay_estimator_options(noise_std: float) -> EstimatorOptions:
    """The Franka replay's options (and the report's "default" setting's): the real-torques
    default (``EstimatorOptions.for_real_torques()``: the friction cone, friction 0.3, the
    residual-implied noise level on), the given noise [N m], detection off (the glove label
    is the detector)."""
    return EstimatorOptions.for_real_torques(noise_std=noise_std, onset_sigmas=0.0)
