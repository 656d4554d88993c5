"""The (s1, s2) landscape of two contacts: the estimator's pair profile, as a map and an image.

The estimator has no public call for the pair profile on its coarse grid, so this module
calls :mod:`estimator.pair` itself (``make_pair_grid``, ``points_at``, ``grid_profile``:
the same grid, the same separation and the same cost as the search of
``ContactEstimator(max_contacts=2)``) and resamples it onto a uniform s axis for the heat
map. No viser here.
"""

from __future__ import annotations

import numpy as np

from app.live import heatmap
from app.live.records import PairMap
from estimator import RobotModel
from estimator import pair as pair_math
from estimator.objective import measure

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
    meas = measure(robot.backbone(q), np.asarray(tau_ext, dtype=float), robot.lengths)
    grid = pair_math.make_pair_grid(robot)
    P = pair_math.points_at(robot, meas, grid.segment, grid.s)
    apart = np.linalg.norm(P[:, None] - P[None], axis=-1) >= separation
    C = pair_math.grid_profile(meas, grid, apart)  # (K, K)
    s = np.linspace(0.0, 1.0, n)
    j = np.clip(np.searchsorted(grid.s, s), 1, len(grid.s) - 1)
    j = np.where(np.abs(grid.s[j - 1] - s) <= np.abs(grid.s[j] - s), j - 1, j)
    cost = C[j][:, j]
    s.setflags(write=False)
    cost.setflags(write=False)
    return PairMap(s=s, cost=cost, samples=len(grid.s))


def pair_image(pm: PairMap) -> np.ndarray:
    """(n, n, 3) uint8 viridis image of the map, log10 cost from LOG_FLOOR (dark) to 0
    (bright): s1 left to right, s2 bottom to top."""
    level = np.log10(np.clip(pm.cost.T, 10.0**LOG_FLOOR, 1.0))
    return np.ascontiguousarray(heatmap.colormap(level, LOG_FLOOR, 0.0)[::-1])
