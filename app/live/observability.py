"""Which links a contact can be located on at one configuration: probe forces, simulated by
MuJoCo and estimated noise-free."""

from __future__ import annotations

import math
import time

import numpy as np

from app.live.records import Observability
from app.sim import StaticSim
from app.snapping import contact_frame
from estimator import ContactEstimator, RobotModel

__all__ = ["probe"]


def probe(robot: RobotModel, sim: StaticSim, estimator: ContactEstimator, q: np.ndarray,
          force: float = 10.0) -> Observability:
    """For each segment, radial probe forces of ``force`` [N] at mid-length in two
    perpendicular directions (one for a planar arm) are simulated and estimated (a
    noise-free ``estimator``). A segment is "ok" when some probe is located without a flat
    valley, "valley" when the probes make torques but only flat valleys, "no torque" when
    they make none."""
    t0 = time.perf_counter()
    q = np.array(q, dtype=float)
    state = robot.backbone(q)
    status = []
    phis = (0.0,) if robot.is_planar else (0.0, math.pi / 2)
    for k, seg in enumerate(robot.segments):
        results = []
        for phi in phis:
            if "ok" in results:  # one locatable direction is enough
                break
            _, point, u = contact_frame(
                state.origin[k], state.R_world_segment[k], seg.radius, 0.5 * seg.length, phi
            )
            e = estimator.estimate(q, sim.torques(q, point, force * u, seg.body))
            results.append(
                "no torque" if e is None else ("valley" if e.ambiguity == "valley" else "ok")
            )
        status.append(
            "ok" if "ok" in results else ("valley" if "valley" in results else "no torque")
        )
    return Observability(q=q, status=tuple(status), seconds=time.perf_counter() - t0)
