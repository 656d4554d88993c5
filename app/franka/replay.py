"""Data for the app's replay mode: the 21 real Franka Panda touches and their estimates.

``replay_items()`` gives one ReplayItem per touch: the touch (recorded pose ``touch.q`` and
torques), the estimator's answer on the block-mean Delta tau, the MJCF body of the true link
(to highlight) and a one-line note. It runs the real-torques default
(``EstimatorOptions.for_real_torques()``: the friction cone) at the touch's rest noise, as
``python -m app.franka.report`` does (its "default, mean" table), so the app and the report
agree. No viser here: the app draws ``estimate.surface_point``, ``estimate.force``
and ``estimate.candidates`` and highlights ``true_body``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from app.franka import estimates as fr
from app.franka.data import Touch, load_touches
from app.robots import resolve_robot
from estimator import ContactEstimate, ContactEstimator, RobotModel, verdict

__all__ = ["ReplayItem", "replay_items"]


@dataclass(frozen=True, eq=False)
class ReplayItem:
    """One recorded touch and what the estimator makes of it.

    ``eq=False``: items compare by identity (their touch holds arrays).
    """

    touch: Touch
    """The touch: ``touch.q`` [rad] (7,) is the recorded pose (mean of the rest rows),
    ``touch.delta_tau_mean`` [N m] (7,) the torques the estimate was made from."""
    estimate: ContactEstimate | None
    """The estimator's answer (world frame); None if it found no explanation."""
    true_body: str
    """MJCF body of the touched link, ``'panda_link{k}'``."""
    note: str
    """One line for the GUI: true vs estimated link, ambiguity, residual angle, findings."""


def _note(touch: Touch, est: ContactEstimate | None, robot: RobotModel) -> str:
    """One line: the touched link, the estimate's verdict (word and links) and whether the
    best or the reported links hold the touched link."""
    name = Path(touch.source_file).stem
    if est is None:
        return f"{name}: true link {touch.link}; no estimate"
    b = fr.link_of(est.body)
    v = verdict(robot, est)
    links = fr.candidate_links(robot, est)
    right = "correct" if b == touch.link else (
        "true link among the candidates" if touch.link in links else "wrong link")
    return (
        f"{name}: true link {touch.link}, estimated link {b} ({right}); {v.label}, links "
        f"{', '.join(map(str, links))}; residual {est.residual_angle_deg:.1f} deg, "
        f"{est.amplitude:.1f} N"
    )


def replay_items(
    robot: RobotModel | None = None,
    data: str | os.PathLike[str] | Sequence[Touch] | None = None,
) -> list[ReplayItem]:
    """One ReplayItem per touch, in the data's order (by link, then file).

    Args:
        robot: the Panda model (default: ``assets/panda/panda.xml``).
        data: the franka_contacts folder or its csv, or already loaded touches (default:
            ``load_touches()``, which honours ``$TORQUE_CONTACT_FRANKA_DATA``).

    Returns:
        The items. The estimate is made on ``touch.delta_tau_mean`` at ``touch.q`` with the
        real-torques default (``app.franka.estimates.replay_estimator_options``: the cone),
        ``noise_std`` = the touch's rest noise propagated to the block mean (see
        app/franka/report/) and the glove label as the detector.

    Raises:
        FrankaDataError: the data is missing or malformed.
    """
    if data is None or isinstance(data, (str, os.PathLike)):
        touches = load_touches(data)
    else:
        touches = list(data)
    robot = robot if robot is not None else RobotModel.from_mjcf(resolve_robot("panda"))
    items = []
    for touch in touches:
        sigma = fr.rest_noise_of_mean(touch)
        est = ContactEstimator(robot, fr.replay_estimator_options(sigma)).estimate(
            touch.q, touch.delta_tau_mean)
        items.append(ReplayItem(touch=touch, estimate=est, true_body=f"panda_link{touch.link}",
                                note=_note(touch, est, robot)))
    return items
