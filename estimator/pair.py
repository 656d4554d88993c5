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
force is eliminated at every step), all seeds in one batch. Every polished pair within the
tolerance of the best and 2 cm or more away from it is a *rival pair*; per contact, a scan
of the other contact's coordinate with this one fixed gives its interval and flat valley.

Two contacts closer than ``min_separation`` are one (a contact patch): such pairs are
excluded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import RobotModel
from .objective import Measurement
from .search import Grid, Point

PAIR_SPACING = 0.01
"""[m] Arc spacing of the coarse grid the pair profile is sampled on."""
N_SEEDS = 24
"""How many of the coarse grid's best local minima are polished."""
LM_STEPS = 30
"""Levenberg-Marquardt iterations of the polish (stops earlier when every seed settled)."""
RIDGE = 1e-12
"""N + RIDGE * scale * I stands for N^+ (scale: the largest column energy at this q)."""
_FD_STEP = 1e-7
"""Finite-difference step in s for the polish's Jacobian (about 0.1 um of arc)."""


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


def fit(meas: Measurement, A: np.ndarray):
    """Least squares of m on the columns A (..., nv, p): (cost (...), x (..., p)), x the
    coefficients of the unit measurement (multiply by |tau_ext| for forces)."""
    N = np.swapaxes(A, -1, -2) @ A
    c = np.swapaxes(A, -1, -2) @ meas.m
    lam = RIDGE * meas.scale
    x = np.linalg.solve(N + lam * np.eye(N.shape[-1]), c[..., None])[..., 0]
    cos2 = np.clip(np.sum(c * x, axis=-1), 0.0, 1.0)
    return 1.0 - np.sqrt(cos2), x


def residual(meas: Measurement, A: np.ndarray) -> np.ndarray:
    """m - A x (..., nv) of the least-squares fit on the columns A (..., nv, p)."""
    _, x = fit(meas, A)
    return meas.m - (A @ x[..., None])[..., 0]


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
    K = len(U)
    c = np.einsum("knp,n->kp", U, meas.m)  # (K, 2)
    flat = U.transpose(1, 2, 0).reshape(U.shape[1], 2 * K)  # first columns, then second
    Wf = flat.T @ flat  # (2K, 2K)
    w00, w01, w10, w11 = Wf[:K, :K], Wf[:K, K:], Wf[K:, :K], Wf[K:, K:]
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


def _orthonormal(B: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal columns spanning each B (K, nv, 2): B V Lam^(-1/2) from the eigenpairs of
    B^T B, a column of zeros for an eigenvalue at or below ``tol``."""
    lam, V = np.linalg.eigh(np.swapaxes(B, 1, 2) @ B)  # (K, 2), (K, 2, 2)
    with np.errstate(divide="ignore"):
        inv_sqrt = np.where(lam > tol, 1.0 / np.sqrt(np.maximum(lam, tol)), 0.0)
    return B @ (V * inv_sqrt[:, None, :])


def locate(robot: RobotModel, s: np.ndarray):
    """(segment, offset t [m]) of backbone coordinates s (any shape), clipped to [0, 1]:
    RobotModel.locate without its input checks (the polish's inner loop)."""
    s = np.clip(s, 0.0, 1.0)
    k = np.clip(np.searchsorted(robot.s_bounds, s, side="right") - 1, 0, len(robot.segments) - 1)
    t = np.clip((s - robot.s_bounds[k]) * robot.total_length, 0.0, robot.lengths[k])
    return k, t


def pair_columns(robot: RobotModel, meas: Measurement, s: np.ndarray) -> np.ndarray:
    """A = [B(s1) B(s2)] for pairs s (..., 2): (..., nv, 4)."""
    k, t = locate(robot, s)
    B = columns(meas, k, t)  # (..., 2, nv, 2)
    return np.concatenate([B[..., 0, :, :], B[..., 1, :, :]], axis=-1)


def polish(robot: RobotModel, meas: Measurement, s0: np.ndarray, lo=None, hi=None):
    r"""Levenberg-Marquardt on the pair profile from the pairs s0 (M, 2), all at once.

    Variable projection: the residual ``r(s1, s2) = m - A (A^T A)^+ A^T m`` (nv,) has the
    force eliminated; its Jacobian in (s1, s2) by central differences. Each pair stays in
    its box [lo, hi] (M, 2) (default [0, 1]). Returns (s (M, 2), cost (M,), evaluations).
    """
    s = np.array(s0, dtype=float)
    lo = np.zeros_like(s) if lo is None else np.asarray(lo, dtype=float)
    hi = np.ones_like(s) if hi is None else np.asarray(hi, dtype=float)
    M = len(s)
    mu = np.full(M, 1e-3)
    r = residual(meas, pair_columns(robot, meas, s))
    f = np.sum(r * r, axis=1)
    evals = M
    h = _FD_STEP
    steps = np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
    active = np.ones(M, dtype=bool)
    for _ in range(LM_STEPS):
        if not active.any():
            break
        ia = np.flatnonzero(active)
        sp = np.clip(s[ia, None, :] + steps[None], lo[ia, None], hi[ia, None])  # (m, 4, 2)
        rp = residual(meas, pair_columns(robot, meas, sp))  # (m, 4, nv)
        width = np.maximum(sp[:, 0::2, :] - sp[:, 1::2, :], 1e-300)  # (m, 2, 2)
        J = np.stack([(rp[:, 0] - rp[:, 1]) / width[:, 0, 0, None],
                      (rp[:, 2] - rp[:, 3]) / width[:, 1, 1, None]], axis=-1)  # (m, nv, 2)
        JtJ = np.swapaxes(J, 1, 2) @ J
        g = np.einsum("mnp,mn->mp", J, r[ia])
        damp = mu[ia, None, None] * (np.eye(2) * np.diagonal(JtJ, axis1=1, axis2=2)[:, None, :]
                                     + 1e-12 * np.eye(2))
        step = -np.linalg.solve(JtJ + damp, g[..., None])[..., 0]
        s_new = np.clip(s[ia] + step, lo[ia], hi[ia])
        r_new = residual(meas, pair_columns(robot, meas, s_new))
        f_new = np.sum(r_new * r_new, axis=1)
        evals += 5 * len(ia)
        better = f_new < f[ia]
        moved = np.max(np.abs(s_new - s[ia]), axis=1)
        jb = ia[better]
        s[jb], r[jb], f[jb] = s_new[better], r_new[better], f_new[better]
        mu[ia] = np.where(better, mu[ia] * 0.3, mu[ia] * 10.0)
        settled = (better & (moved < 1e-9)) | (mu[ia] > 1e8) | (f[ia] < 1e-30)
        active[ia[settled]] = False
    cost = 1.0 - np.sqrt(np.clip(1.0 - f, 0.0, 1.0))
    return s, cost, evals


def points_of(robot: RobotModel, meas: Measurement, s: np.ndarray) -> np.ndarray:
    """[m] Backbone points of coordinates s (any shape S), world frame: (*S, 3)."""
    k, t = locate(robot, s)
    st = meas.state
    return st.origin[k] + t[..., None] * st.R_world_segment[k, :, 2]


def pair_distance(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """[m] Distance between unordered pairs of points P, Q (..., 2, 3): the larger of the two
    point distances, under the better of the two matchings."""
    d = np.linalg.norm(P[..., :, None, :] - Q[..., None, :, :], axis=-1)  # (..., 2, 2)
    same = np.maximum(d[..., 0, 0], d[..., 1, 1])
    return np.minimum(same, np.maximum(d[..., 0, 1], d[..., 1, 0]))


def seeds(C: np.ndarray, grid: Grid, n: int) -> np.ndarray:
    """The ``n`` best local minima (8-neighbourhood, i < j) of the grid's pair profile C
    (K, K) as pairs of s: (m, 2), m <= n, best first."""
    K = len(C)
    pad = np.pad(C, 1, constant_values=2.0)
    nb = np.min([pad[1 + di : 1 + di + K, 1 + dj : 1 + dj + K]
                 for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)], axis=0)
    i, j = np.nonzero((C <= nb) & (C < 1.0) & np.triu(np.ones((K, K), dtype=bool), 1))
    order = np.argsort(C[i, j], kind="stable")[:n]
    return np.stack([grid.s[i[order]], grid.s[j[order]]], axis=1)


def make_pair(robot: RobotModel, meas: Measurement, s: np.ndarray) -> PairPoint:
    """The PairPoint at coordinates s (2,): both forces from the least squares."""
    s = np.sort(np.asarray(s, dtype=float))
    k, t = locate(robot, s)
    A = pair_columns(robot, meas, s)
    cost, x = fit(meas, A)
    x = meas.tau_norm * x  # [N] (4,) force components along each segment's x, y
    pts, taus = [], []
    for i in range(2):
        a = x[2 * i : 2 * i + 2]
        pts.append(Point(int(k[i]), float(t[i]), robot.s_of(int(k[i]), float(t[i])),
                         float(np.arctan2(a[1], a[0])), float(np.hypot(a[0], a[1])), float(cost)))
        taus.append(A[:, 2 * i : 2 * i + 2] @ a)
    return PairPoint(pts[0], pts[1], float(cost), (taus[0], taus[1]))


def pair_search(robot: RobotModel, meas: Measurement, grid: Grid, separation: float,
                n_seeds: int = N_SEEDS):
    """Global two-contact search: the pair profile on ``grid``, its best ``n_seeds`` local
    minima polished. Pairs closer than ``separation`` [m] are excluded.

    Returns (polished PairPoints, best first, deduplicated at ``separation``; evaluations).
    An empty list when no pair makes any torque.
    """
    P = points_of(robot, meas, grid.s)
    sep = np.linalg.norm(P[:, None] - P[None], axis=-1) >= separation
    C = grid_profile(meas, grid, sep)
    evals = C.size // 2
    s0 = seeds(C, grid, n_seeds)
    if len(s0) == 0:
        return [], evals
    s, cost, ev = polish(robot, meas, s0)
    evals += ev
    pts = points_of(robot, meas, s)  # (m, 2, 3)
    ok = np.linalg.norm(pts[:, 0] - pts[:, 1], axis=1) >= separation
    kept: list[int] = []
    for i in np.argsort(cost, kind="stable"):
        if ok[i] and all(pair_distance(pts[i], pts[j]) >= separation for j in kept):
            kept.append(int(i))
    return [make_pair(robot, meas, s[i]) for i in kept], evals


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
    evaluations: int


def analyze(robot: RobotModel, meas: Measurement, scan: Grid, best: PairPoint,
            polished: list[PairPoint], tol_rival: float, tol_flat: float,
            distance: float, max_rivals: int) -> PairAmbiguity:
    """Rival pairs among ``polished``, and each contact's interval and flat valley from a
    scan of its coordinate on the grid ``scan`` with the other contact fixed."""
    pb = np.array([best.first.s, best.second.s])
    P_best = points_of(robot, meas, pb)
    rivals = []
    for r in polished:
        if r is best or r.cost > best.cost + tol_rival:
            continue
        P_r = points_of(robot, meas, np.array([r.first.s, r.second.s]))
        if pair_distance(P_best, P_r) >= distance and len(rivals) < max_rivals:
            rivals.append(r)
    P_scan = points_of(robot, meas, scan.s)
    intervals, valleys = [], []
    for i in range(2):
        other = pb[1 - i]
        s = np.empty((len(scan.s), 2))
        s[:, i], s[:, 1 - i] = scan.s, other
        cost = fit(meas, pair_columns(robot, meas, s))[0]
        near = np.linalg.norm(P_scan - P_best[1 - i], axis=1) < distance
        cost = np.where(near, 1.0, cost)
        level = min(best.cost, float(cost.min()))
        j = int(np.argmin(np.abs(scan.s - pb[i])))
        lo, hi = _run(cost <= level + tol_rival, j)
        intervals.append((float(min(scan.s[lo], pb[i])), float(max(scan.s[hi], pb[i]))))
        flo, fhi = _run(cost <= level + tol_flat, j)
        span = np.linalg.norm(P_scan[fhi] - P_scan[flo]) if fhi > flo else 0.0
        arc = (scan.s[fhi] - scan.s[flo]) * robot.total_length
        flat = max(span, arc) >= distance
        valleys.append((float(scan.s[flo]), float(scan.s[fhi])) if flat else None)
    return PairAmbiguity(tuple(rivals), tuple(intervals), tuple(valleys), 2 * len(scan.s))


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


def local_step(robot: RobotModel, meas: Measurement, s_prev: np.ndarray, window: float):
    """Tracking step on a pair: the polish from the previous pair s_prev (2,), each contact
    kept in its box of +- ``window`` [m] of arc. Returns (PairPoint, at_edge, evaluations);
    ``at_edge`` is True when a contact ended on an inner edge of its box."""
    half = window / robot.total_length
    s_prev = np.asarray(s_prev, dtype=float)
    lo, hi = np.clip(s_prev - half, 0.0, 1.0), np.clip(s_prev + half, 0.0, 1.0)
    s, _, evals = polish(robot, meas, s_prev[None], lo[None], hi[None])
    s = s[0]
    tiny = 1e-9
    at_edge = bool(np.any(((s <= lo + tiny) & (lo > 0)) | ((s >= hi - tiny) & (hi < 1))))
    return make_pair(robot, meas, s), at_edge, evals
