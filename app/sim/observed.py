"""The estimator's momentum observer for :class:`app.sim.ObstacleScenario`.

The simulator knows no estimator: it feeds whatever observer it is given. This is the one
that the app, the recordings and the slide experiment give it.
"""

from __future__ import annotations

from collections.abc import Callable

from estimator.model import RobotModel
from estimator.observer import MomentumObserver

from .scenario import DEFAULT_OBSERVER_GAIN

__all__ = ["momentum_observer"]


def momentum_observer(
    model: RobotModel, gain: float = DEFAULT_OBSERVER_GAIN
) -> Callable[[float], MomentumObserver]:
    """``ObstacleScenario(observer=...)``: a MomentumObserver of gain K = ``gain`` [1/s] on
    ``model``, for the scenario's control timestep [s]."""
    return lambda dt: MomentumObserver(model, gain=gain, dt=dt)
