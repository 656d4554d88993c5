r"""Two contacts at once: a normal force at each of two backbone points.

A normal force at backbone point s, free in the normal plane, makes ``tau = B(s) a`` with
``B(s) = [a(t), b(t)]`` (nv x 2; a = a_x + t b_y, b = a_y - t b_x, method.md) and
``a`` in R^2 (the force's two components along the segment's x and y axes). Two contacts
make ``tau = A(s1, s2) x`` with ``A = [B(s1) B(s2)]`` (nv x 4) and ``x = [a1; a2]``: for a
fixed pair the fit is a linear least squares in four unknowns, closed in form. With the
unit measurement ``m = tau_ext / |tau_ext|``, ``N = A^T A`` (4 x 4) and ``c = A^T m``

    cos^2(s1, s2) = c^T N^+ c,        cost(s1, s2) = 1 - cos(s1, s2)

the same cost as the one-contact profile (1 - cos of the angle between the measured and
the explained torque), now over two coordinates: the *pair profile*. ``N^+`` is taken as
``(N + lam I)^-1`` with ``lam`` 1e-12 of the largest column energy: ``c`` lies in the
range of N, so this is the pseudo-inverse's value where a contact's two columns are
(nearly) parallel (a planar arm, a link where few joints respond).

The search (:func:`pair_search`): the pair profile on a coarse grid of the backbone (all
pairs at once, the 4 x 4 normal equations eliminated blockwise: 2 x 2 closed forms), its
best local minima polished by Levenberg-Marquardt on (s1, s2) (variable projection: the
force is eliminated at every step; estimator.pairfit), all seeds in one batch. Every
polished pair within the tolerance of the best and 2 cm or more away from it is a *rival
pair*; per contact, a scan of the other contact's coordinate with this one fixed gives its
interval and flat valley.

Two contacts closer than ``min_separation`` are one (a contact patch): such pairs are
excluded.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .model import RobotModel
from .objective import Measurement
from .pairfit import (
    N_CONTINUE,
    RIDGE,
    fit,
    jacobian,
    polish,
    polish_rows,
    segment_box,
)
from .search import Grid, Point, make_grid

PAIR_SPACING = 0.01
"""[m] Arc spacing of the coarse grid the pair profile is sampled on."""
PAIR_SAMPLES = 128
"""About how many samples the coarse grid holds at most (its spacing grows on long
backbones)."""
N_SEEDS = 32
"""How many of the coarse grid's best local minima are polished."""
SEED_RADIUS = 1.5
"""Seeds are at least this many grid spacings apart in one of their two coordinates."""
ALONG_CAP = 0.1
"""[m] The ends of a valley along both points are reported at most this far from the best."""
SEED_LEVEL = 1e-3
"""Relative difference of grid costs under which two seeds on one sample are one valley."""


@dataclass(frozen=True)
class PairPoint:
    """One two-contact explanation, in search coordinates."""

    first: Point
    """The contact nearer the base (its ``cost`` is the pair's)."""
    second: Point
    """The contact nearer the tip."""
    cost: float
    """1 - cos of the angle between measured and explained torques, in [0, 1]."""
    tau: tuple[np.ndarray, np.ndarray]
    """[N m] ((nv,), (nv,)) The torque each contact explains."""


def columns(meas: Measurement, k: np.ndarray, t: np.ndarray) -> np.ndarray:
    """B(s) = [a(t), b(t)] at segments k, offsets t [m] (any shape S): (*S, nv, 2)."""
    E = meas.state.E[k]  # (*S, 4, nv)
    t = np.asarray(t, dtype=float)[..., None]
    a = E[..., 0, :] + t * E[..., 3, :]
    b = E[..., 1, :] - t * E[..., 2, :]
    return np.stack([a, b], axis=-1)


def grid_profile(meas: Measurement, grid: Grid, separation: np.ndarray) -> np.ndarray:
    r"""The pair profile at every pair (i, j) of grid samples: (K, K), symmetric, 1 (the
    worst) on the diagonal and wherever ``separation`` (K, K) bool is False.

    Each sample's columns are orthonormalized first, U_i = B_i V_i Lam_i^(-1/2) from the
    eigenvectors of G_ii = B_i^T B_i (eigenvalues below RIDGE * scale dropped: a contact
    whose two columns are parallel, or make nothing). With c_i = U_i^T m and W = U_i^T U_j,
    the projection of m on span(U_i, U_j) has, blockwise,
    ``cos^2 = |c_i|^2 + d^T S^-1 d``, d = c_j - W^T c_i, S = I - W^T W (2 x 2 closed forms,
    elementwise over all pairs).
    """
    B = columns(meas, grid.segment, grid.t)  # (K, nv, 2)
    U = _orthonormal(B, RIDGE * meas.scale)  # (K, nv, 2)
    c = np.einsum("knp,n->kp", U, meas.m)  # (K, 2)
    w00, w01, w10, w11 = _gram_blocks(U)
    ci0, ci1 = c[:, 0, None], c[:, 1, None]  # the row contact i
    d0 = c[None, :, 0] - (w00 * ci0 + w10 * ci1)
    d1 = c[None, :, 1] - (w01 * ci0 + w11 * ci1)
    # S = I - W^T W, made regular (1e-12): a direction both contacts share explains nothing new.
    s00 = 1.0 + 1e-12 - (w00 * w00 + w10 * w10)
    s11 = 1.0 + 1e-12 - (w01 * w01 + w11 * w11)
    s01 = -(w00 * w01 + w10 * w11)
    det = s00 * s11 - s01 * s01
    with np.errstate(divide="ignore", invalid="ignore"):
        e2 = (s11 * d0 * d0 - 2.0 * s01 * d0 * d1 + s00 * d1 * d1) / det
    e2 = np.where(det > 1e-24, e2, 0.0)
    cos2 = np.clip((ci0 * ci0 + ci1 * ci1) + e2, 0.0, 1.0)
    cost = 1.0 - np.sqrt(cos2)
    cost = np.minimum(cost, cost.T)  # the same pair both ways: keep the better rounding
    return np.where(separation, cost, 1.0)


def _gram_blocks(U: np.ndarray):
    """(W00, W01, W10, W11), each (K, K): W_ab[i, j] = U[i, :, a] . U[j, :, b] for U
    (K, nv, 2). Four products of (K, nv) by (nv, K), not one (2K, 2K): OpenBLAS runs a
    product over its threads when M N K passes 2^18, and on a loaded machine the threads'
    hand-off costs 15 ms where the product itself takes 0.1 ms (seen on the Panda, K =
    159); each product is cut into row blocks under that size (_product), and its entries
    are the same dot products (bit for bit)."""
    U0, U1 = np.ascontiguousarray(U[:, :, 0]), np.ascontiguousarray(U[:, :, 1])
    w01 = _product(U0, U1)
    return _product(U0, U0), w01, w01.T, _product(U1, U1)


_UNTHREADED = 1 << 18
"""M N K of a matrix product under which OpenBLAS keeps to one thread."""


def _product(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """X @ Y.T for X (K, n), Y (K', n), in row blocks small enough to stay on one thread."""
    rows = max(1, _UNTHREADED // max(1, Y.shape[0] * X.shape[1]))
    if rows >= len(X):
        return X @ Y.T
    return np.concatenate([X[i : i + rows] @ Y.T for i in range(0, len(X), rows)])


def _orthonormal(B: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal columns spanning each B (K, nv, 2): B V Lam^(-1/2) from the eigenpairs of
    B^T B, a column of zeros for an eigenvalue at or below ``tol``."""
    lam, V = np.linalg.eigh(np.swapaxes(B, 1, 2) @ B)  # (K, 2), (K, 2, 2)
    with np.errstate(divide="ignore"):
        inv_sqrt = np.where(lam > tol, 1.0 / np.sqrt(np.maximum(lam, tol)), 0.0)
    return B @ (V * inv_sqrt[:, None, :])


def offsets(robot: RobotModel, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    """[m] Offsets t along segments k of coordinates s (any shape), clipped to the segment:
    a pair's coordinates stay on their segments (the profile is smooth inside one; between
    segments the backbone may jump)."""
    return np.clip((s - robot.s_bounds[k]) * robot.total_length, 0.0, robot.lengths[k])


def pair_columns(robot: RobotModel, meas: Measurement, k: np.ndarray, s: np.ndarray):
    """A = [B(s1) B(s2)] for pairs on segments k (..., 2) at coordinates s (..., 2):
    (..., nv, 4)."""
    B = columns(meas, k, offsets(robot, k, s))  # (..., 2, nv, 2)
    return np.concatenate([B[..., 0, :, :], B[..., 1, :, :]], axis=-1)


def points_at(robot: RobotModel, meas: Measurement, k: np.ndarray, s: np.ndarray):
    """[m] Backbone points on segments k at coordinates s (any shape S), world: (*S, 3)."""
    st = meas.state
    return st.origin[k] + offsets(robot, k, s)[..., None] * st.R_world_segment[k, :, 2]


def pair_points(robot: RobotModel, meas: Measurement, pp: PairPoint) -> np.ndarray:
    """[m] (2, 3) The pair's two backbone points, world."""
    k = np.array([pp.first.segment, pp.second.segment])
    return points_at(robot, meas, k, np.array([pp.first.s, pp.second.s]))


def pair_distance(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """[m] Distance between unordered pairs of points P, Q (..., 2, 3): the larger of the two
    point distances, under the better of the two matchings."""
    d = np.linalg.norm(P[..., :, None, :] - Q[..., None, :, :], axis=-1)  # (..., 2, 2)
    same = np.maximum(d[..., 0, 0], d[..., 1, 1])
    return np.minimum(same, np.maximum(d[..., 0, 1], d[..., 1, 0]))


def seeds(C: np.ndarray, grid: Grid, n: int, radius: float):
    """The ``n`` best local minima (i < j) of the grid's pair profile C (K, K), each
    coordinate compared with its neighbours on the same segment only, as sample indices
    (m, 2), m <= n, best first. A minimum within ``radius`` (in s, both coordinates) of a
    better one is skipped, and so is one that shares a grid sample (in either coordinate)
    and a segment pair with a better seed at the same level (within SEED_LEVEL): the rows
    of minima of a valley along one contact would otherwise take every seed."""
    K = len(C)
    seg = grid.segment
    same = seg[1:] == seg[:-1]
    has = {-1: np.concatenate(([False], same)), 0: np.ones(K, dtype=bool),
           1: np.concatenate((same, [False]))}  # i has a neighbour i + d on its segment
    pad = np.pad(C, 1, constant_values=2.0)
    nb = np.full_like(C, 2.0)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if (di, dj) != (0, 0):
                shifted = pad[1 + di : 1 + di + K, 1 + dj : 1 + dj + K]
                nb = np.minimum(nb, np.where(has[di][:, None] & has[dj][None, :], shifted, 2.0))
    i, j = np.nonzero((C <= nb) & (C < 1.0) & np.triu(np.ones((K, K), dtype=bool), 1))
    costs = C[i, j]
    order = np.argsort(costs, kind="stable")
    idx = np.stack([i[order], j[order]], axis=1)
    kept: list[int] = []
    near: list[tuple[float, float]] = []  # the kept seeds' (s1, s2)
    level: dict[tuple, list[float]] = {}  # grid costs of kept seeds, by (sample, block)
    gs, sg = grid.s.tolist(), seg.tolist()  # Python floats: the same values, fewer calls
    for a, (i, j, c) in enumerate(zip(idx[:, 0].tolist(), idx[:, 1].tolist(),
                                      costs[order].tolist(), strict=True)):
        if len(kept) == n:
            break
        block = (sg[i], sg[j])
        if any(abs(c - x) <= SEED_LEVEL * x
               for x in level.get((i, block), []) + level.get((j, block), [])):
            continue  # the same valley as a better seed on this sample and segment pair
        si, sj = gs[i], gs[j]
        if any(abs(x - si) < radius and abs(y - sj) < radius for x, y in near):
            continue
        kept.append(a)
        near.append((si, sj))
        level.setdefault((i, block), []).append(c)
        level.setdefault((j, block), []).append(c)
    return idx[kept]


def make_pair(robot: RobotModel, meas: Measurement, k: np.ndarray, s: np.ndarray) -> PairPoint:
    """The PairPoint on segments k (2,) at coordinates s (2,): both forces from the least
    squares, the contact nearer the base first."""
    return make_pairs(robot, meas, np.asarray(k)[None], np.asarray(s, dtype=float)[None])[0]


def make_pairs(robot: RobotModel, meas: Measurement, k: np.ndarray,
               s: np.ndarray) -> list[PairPoint]:
    """make_pair of each pair on segments k (n, 2) at coordinates s (n, 2), the least
    squares of all in one batch (each pair's the same numbers as its own)."""
    k, s = np.array(k, dtype=int).reshape(-1, 2), np.array(s, dtype=float).reshape(-1, 2)
    swap = s[:, 1] < s[:, 0]
    k[swap], s[swap] = k[swap, ::-1], s[swap, ::-1]
    t = offsets(robot, k, s)
    A = pair_columns(robot, meas, k, s)  # (n, nv, 4)
    cost, x = fit(meas, A)
    x = meas.tau_norm * x  # [N] (n, 4) force components along each segment's x, y
    out = []
    for j in range(len(k)):
        pts, taus, c = [], [], float(cost[j])
        for i in range(2):
            a = x[j, 2 * i : 2 * i + 2]
            kk, tt = int(k[j, i]), float(t[j, i])
            pts.append(Point(kk, tt, robot.s_of(kk, tt), float(np.arctan2(a[1], a[0])),
                             float(np.hypot(a[0], a[1])), c))
            taus.append(A[j, :, 2 * i : 2 * i + 2] @ a)
        out.append(PairPoint(pts[0], pts[1], c, (taus[0], taus[1])))
    return out


def grid_landscape(robot: RobotModel, meas: Measurement, grid: Grid,
                   separation: float) -> np.ndarray:
    """(K, K) The pair profile on ``grid`` (grid_profile), pairs whose points are closer
    than ``separation`` [m] excluded (cost 1): what pair_search searches."""
    x, y, z = points_at(robot, meas, grid.segment, grid.s).T
    dx, dy, dz = x[:, None] - x[None], y[:, None] - y[None], z[:, None] - z[None]
    # np.linalg.norm's sum, ((dx^2 + dy^2) + dz^2), on (K, K) planes: the same bits, 5x faster
    apart = np.sqrt(dx * dx + dy * dy + dz * dz) >= separation
    return grid_profile(meas, grid, apart)


def pair_search(robot: RobotModel, meas: Measurement, grid: Grid, separation: float,
                n_seeds: int = N_SEEDS):
    """Global two-contact search: the pair profile on ``grid``, its best ``n_seeds`` local
    minima polished, each coordinate on its seed's segment. Pairs closer than
    ``separation`` [m] are excluded.

    Returns (Polished, best first, deduplicated at ``separation``; evaluations); None for
    the first when no pair makes any torque.
    """
    C = grid_landscape(robot, meas, grid, separation)
    evals = C.size // 2
    spacing = float(np.max(np.diff(grid.s)))  # in s
    idx = seeds(C, grid, n_seeds, SEED_RADIUS * spacing)
    if len(idx) == 0:
        return None, evals
    k = grid.segment[idx]
    lo, hi = segment_box(robot, k)
    # A coordinate that stops at its segment's end goes on on the next segment: for the
    # N_CONTINUE best polished seeds (each continuation starts as its seed ends, in the
    # same batch; those of the other seeds are dropped).
    rows = polish_rows(robot, meas, k, grid.s[idx], lo, hi, go_on=True)
    cost_all, M = rows.cost(), len(idx)
    take = np.concatenate([np.arange(M),
                           rows.continued(np.argsort(cost_all[:M], kind="stable")[:N_CONTINUE])])
    k, s, cost = rows.k[take], rows.s[take], cost_all[take]
    evals += int(rows.evals[take].sum())
    pts = points_at(robot, meas, k, s)  # (m, 2, 3)
    ok = np.linalg.norm(pts[:, 0] - pts[:, 1], axis=1) >= separation
    dist = pair_distance(pts[:, None], pts[None])  # (m, m)
    kept: list[int] = []
    for i in np.argsort(cost, kind="stable").tolist():
        if ok[i] and all(dist[i, j] >= separation for j in kept):
            kept.append(i)
    if not kept:
        return None, evals
    return Polished(k[kept], s[kept], cost[kept], pts[kept]), evals


class Polished(NamedTuple):
    """The polished pairs of a global search, best first, pairwise ``separation`` apart."""

    segment: np.ndarray
    """(m, 2) int Segments of the two coordinates."""
    s: np.ndarray
    """(m, 2) Coordinates."""
    cost: np.ndarray
    """(m,) Pair profile there."""
    points: np.ndarray
    """[m] (m, 2, 3) Backbone points, world."""

    def pair(self, robot: RobotModel, meas: Measurement, i: int) -> PairPoint:
        """Polished pair i as a PairPoint (forces solved)."""
        return make_pair(robot, meas, self.segment[i], self.s[i])


@dataclass(frozen=True)
class PairAmbiguity:
    """What else explains the torques about as well as the best pair."""

    rivals: tuple[PairPoint, ...]
    """Other polished pairs within the rival tolerance of the best, ``distance`` or more
    away from it, best first."""
    intervals: tuple[tuple[float, float], tuple[float, float]]
    """Per contact, (s_lo, s_hi) of its stretch within the rival tolerance, the other
    contact fixed at the best pair."""
    valleys: tuple[tuple[float, float] | None, tuple[float, float] | None]
    """Per contact, (s_lo, s_hi) of its flat stretch (within the flat tolerance) where that
    is ``distance`` or longer, else None."""
    segments: tuple[tuple[tuple[int, int], tuple[int, int]], ...]
    """Per contact, the segments of (interval ends, valley ends)."""
    along: str
    """"valley" or "uncertain" where both points can move together (the pair profile's
    weakest direction, from its Gauss-Newton curvature at the best) ``distance`` or more
    within the flat (rival) tolerance; "" otherwise."""
    along_ends: tuple[PairPoint, ...]
    """The pairs at the two ends of that stretch (at most ALONG_CAP from the best), or ()."""
    evaluations: int


def analyze(robot: RobotModel, meas: Measurement, scan: Grid, best: PairPoint,
            polished: Polished, tol_rival: float, tol_flat: float,
            distance: float, max_rivals: int) -> PairAmbiguity:
    """Rival pairs among ``polished`` (its first is ``best``), and each contact's interval
    and flat valley from a scan of its coordinate on the grid ``scan`` with the other
    contact fixed."""
    P_best = pair_points(robot, meas, best)
    far = pair_distance(P_best[None], polished.points) >= distance
    near_cost = polished.cost <= best.cost + tol_rival
    idx = np.flatnonzero(far & near_cost)[:max_rivals]
    rivals = make_pairs(robot, meas, polished.segment[idx], polished.s[idx])
    P_scan = points_at(robot, meas, scan.segment, scan.s)
    B_scan = columns(meas, scan.segment, scan.t)  # (K, nv, 2)
    members = (best.first, best.second)
    intervals, valleys, segments = [], [], []
    for i in range(2):
        other = members[1 - i]
        B_other = columns(meas, np.array(other.segment), np.array(other.t))  # (nv, 2)
        A = np.concatenate([B_scan, np.broadcast_to(B_other, B_scan.shape)], axis=2)
        cost = fit(meas, A)[0]
        near = np.linalg.norm(P_scan - P_best[1 - i], axis=1) < distance
        cost = np.where(near, 1.0, cost)
        level = min(best.cost, float(cost.min()))
        on = scan.segment == members[i].segment
        j = int(np.flatnonzero(on)[np.argmin(np.abs(scan.t[on] - members[i].t))])
        lo, hi = _run(cost <= level + tol_rival, j)
        s_i = members[i].s
        intervals.append((float(min(scan.s[lo], s_i)), float(max(scan.s[hi], s_i))))
        flo, fhi = _run(cost <= level + tol_flat, j)
        span = np.linalg.norm(P_scan[fhi] - P_scan[flo]) if fhi > flo else 0.0
        arc = (scan.s[fhi] - scan.s[flo]) * robot.total_length
        flat = max(span, arc) >= distance
        valleys.append((float(scan.s[flo]), float(scan.s[fhi])) if flat else None)
        sg = scan.segment
        segments.append(((int(sg[lo]), int(sg[hi])), (int(sg[flo]), int(sg[fhi]))))
    along, ends = _along(robot, meas, best, tol_rival, tol_flat, distance)
    return PairAmbiguity(tuple(rivals), tuple(intervals), tuple(valleys), tuple(segments),
                         along, ends, 2 * len(scan.s) + 5)


def _along(robot: RobotModel, meas: Measurement, best: PairPoint, tol_rival: float,
           tol_flat: float, distance: float):
    r"""A valley in which both points move together: with J = d r / d(arc1, arc2) at the
    best, the cost rises by about ``|J v|^2 d^2 / 2`` over d [m] along the unit direction v;
    along J^T J's weakest eigenvector that stays within a tolerance for
    ``d = sqrt(2 tol / lam_min)``. Returns (kind, end pairs)."""
    k = np.array([[best.first.segment, best.second.segment]])
    s = np.array([[best.first.s, best.second.s]])
    lo, hi = segment_box(robot, k)
    J = jacobian(robot, meas, k, s, lo, hi)[0] / robot.total_length  # per m of arc
    lam, V = np.linalg.eigh(J.T @ J)
    lam_min = max(float(lam[0]), 0.0)
    with np.errstate(divide="ignore"):
        reach_flat, reach = (np.sqrt(2.0 * tol / lam_min) if lam_min > 0 else np.inf
                             for tol in (tol_flat, tol_rival))
    if reach < distance:
        return "", ()
    d = min(reach, ALONG_CAP)
    v = V[:, 0] / robot.total_length  # in s per m of arc
    ends = tuple(make_pair(robot, meas, k[0], np.clip(s[0] + sign * d * v, lo[0], hi[0]))
                 for sign in (-1.0, 1.0))
    return ("valley" if reach_flat >= distance else "uncertain"), ends


def _run(mask: np.ndarray, j: int) -> tuple[int, int]:
    """(lo, hi) of the run of True in mask around index j (j itself counts as True)."""
    n = len(mask)
    lo = j
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    hi = j
    while hi < n - 1 and mask[hi + 1]:
        hi += 1
    return lo, hi


def local_step(robot: RobotModel, meas: Measurement, prev, window: float):
    """Tracking step on a pair: the polish from the previous pair (anything with ``first``
    and ``second`` that have an ``s``), each contact kept within
    +- ``window`` [m] of arc of where it was, on its segment or a neighbour the window
    reaches (one seed per combination). Returns (PairPoint, at_edge, evaluations);
    ``at_edge`` is True when a contact ended on an inner edge of its window."""
    half = window / robot.total_length
    options = []
    for p in (prev.first, prev.second):
        lo_w, hi_w = max(p.s - half, 0.0), min(p.s + half, 1.0)
        segs = [g.index for g in robot.segments if g.s_end >= lo_w and g.s_start <= hi_w]
        options.append([(g, max(lo_w, robot.s_bounds[g]), min(hi_w, robot.s_bounds[g + 1]))
                        for g in segs])
    combos = [(a, b) for a in options[0] for b in options[1]]
    k = np.array([[a[0], b[0]] for a, b in combos])
    lo = np.array([[a[1], b[1]] for a, b in combos])
    hi = np.array([[a[2], b[2]] for a, b in combos])
    s0 = np.clip(np.array([prev.first.s, prev.second.s])[None], lo, hi)
    s, cost, evals = polish(robot, meas, k, s0, lo, hi)
    i = int(np.argmin(cost))
    tiny = 1e-9
    w_lo = np.array([max(p.s - half, 0.0) for p in (prev.first, prev.second)])
    w_hi = np.array([min(p.s + half, 1.0) for p in (prev.first, prev.second)])
    at_edge = bool(np.any(((s[i] <= w_lo + tiny) & (w_lo > 0))
                          | ((s[i] >= w_hi - tiny) & (w_hi < 1))))
    return make_pair(robot, meas, k[i], s[i]), at_edge, evals


def make_pair_grid(robot: RobotModel) -> Grid:
    """The coarse grid of the pair profile: PAIR_SPACING, coarser on long backbones so that
    it holds about PAIR_SAMPLES samples (the profile costs their square), at least two
    per segment (both ends)."""
    spacing = max(PAIR_SPACING, robot.total_length / PAIR_SAMPLES)
    return make_grid(robot, spacing, min_per_segment=2)


def member(robot: RobotModel, meas: Measurement, k: int, s_this: float, other: Point) -> Point:
    """The contact on segment k at s_this of the best fit of the pair (it, other)."""
    pp = make_pair(robot, meas, np.array([k, other.segment]), np.array([s_this, other.s]))
    return pp.first if pp.first.segment == k and abs(pp.first.s - s_this) < 1e-12 else pp.second
