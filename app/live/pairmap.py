"""The (s1, s2) landscape of two contacts: the estimator's pair profile, as a map and an image.

The numbers are the estimator's public call, ``ContactEstimator.pair_landscape`` (the same
grid, separation and cost as the search of ``max_contacts=2``), resampled onto a uniform s
axis for the heat map; this module adds the app's colours. No viser here.
"""

from __future__ import annotations

import numpy as np

from app.live import heatmap
from app.live.records import PairMap
from estimator import ContactEstimator, RobotModel

__all__ = ["PAIR_MAP_SIZE", "pair_image", "pair_map"]

PAIR_MAP_SIZE = 160
"""Pixels per axis of the resampled map (the pair grid holds about 128 samples)."""
LOG_FLOOR = -8.0
"""[log10 cost] The image's darkest level (the profile plot's floor): two forces explain
most torques to within a few degrees, so the map is coloured by log10 cost, not by angle."""


def pair_map(robot: RobotModel, q, tau_ext, separation: float, n: int = PAIR_MAP_SIZE) -> PairMap:
    """The pair profile at (q [rad] (nq,), tau_ext [N m] (nv,), nonzero) on the estimator's
    coarse pair grid, pairs closer than ``separation`` [m] excluded (cost 1), resampled to
    ``n`` x ``n`` uniform s (each pixel takes its nearest grid sample)."""
    # A fresh estimator per call (a few grids, well under the map's own cost): one shared
    # by the app's threads would refuse concurrent calls.
    pl = ContactEstimator(robot, ambiguity_distance=separation).pair_landscape(q, tau_ext, n=n)
    return PairMap(s=pl.s, cost=pl.cost, samples=pl.samples)


def pair_image(pm: PairMap) -> np.ndarray:
    """(n, n, 3) uint8 viridis image of the map, log10 cost from LOG_FLOOR (dark) to 0
    (bright): s1 left to right, s2 bottom to top."""
    level = np.log10(np.clip(pm.cost.T, 10.0**LOG_FLOOR, 1.0))
    return np.ascontiguousarray(heatmap.colormap(level, LOG_FLOOR, 0.0)[::-1])
