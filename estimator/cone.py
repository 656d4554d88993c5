r"""A friction-cone force model: the force may lean off the normal by up to atan(mu).

The paper's model (objective.py) lets only the normal component act, which makes the link
radius drop out. A hand pushes with friction too (reports/friction, reports/franka). Here
the contact sits on the cylinder surface at (s, phi), with u = cos(phi) x + sin(phi) y the
inward normal, and the force is

    F = f_n u + f_z z + f_c c,     c = z x u,     sqrt(f_z^2 + f_c^2) <= mu f_n

With the surface point p = o + t z - r u and A_v = J_lin(o)^T v, B_v = J_ang^T v, the torques
of the three unit forces are (rows of ``R6 = [A_x, A_y, A_z, B_x, B_y, B_z]``):

    g_n = [ c,  s, 0, -t s,  t c,  0] . R6      (the paper's tau_u: the radius drops out)
    g_z = [ 0,  0, 1, -r s,  r c,  0] . R6
    g_c = [-s,  c, 0, -t c, -t s, -r] . R6      (c, s = cos phi, sin phi)

Everything the fit needs at a surface point is the 3 x 3 Gram matrix H = C Q C^T and the
3-vector e = C R6 m (C the rows above, Q the Gram of R6, m = tau_ext / |tau_ext|). C is
linear in (1, cos, sin) x (1, t), so every entry of H and e is a polynomial of degree <= 2
in t whose coefficients are quadratic forms in (1, cos phi, sin phi): per segment and per
measurement, one (3, 9, 6) table of numbers (powers of t x entries x the basis 1, c, s,
c^2, cs, s^2) gives H and e anywhere by two small matrix products, the way the normal
model's (3, 5) table does.

At each point the best force in the cone is the least-squares one w = H^-1 e when it lies
inside the cone; its cost is 1 - cos, cos = e . w / sqrt(w^T H w), the cosine its own force
makes (sqrt(e . w) in exact arithmetic, but on a link with one or two joints H is nearly
singular and the solve's rounding can push e . w to 1: a perfect fit with forces of kN that
its torque does not have). Otherwise the best lies on the cone's surface,
w = lam (1, mu cos a, mu sin a), where n(a) / sqrt(d(a)), n = e . W, d = W^T H W, is maximised
over the azimuth a of the tangential part (estimator.cone_surface): n and d are
trigonometric polynomials of degree 1 and 2, so the values at many azimuths of many points
are a few small matrix products. Five numbers are fitted
(s, phi, f_n, f_z, f_c), so on a 7-joint arm two equations are left to test the fit: the
model explains more and locates less sharply than the normal one.

What a global estimate computes (cone_search), and what it skips on valid bounds: the
least-squares cost is a lower bound of the cone's at its point (the cone with mu = inf), the
normal force's alone an upper bound (it lies in the cone). The profile solves the least
squares at N_PHI samples of phi at every grid s in one call; the surface is searched only at
samples whose bound is within the ambiguity's reach of the best upper bound (cone_profile's
``reach``) and not above their s's upper bound (the least of its exact samples and of the
normal force at its every phi: such a sample cannot be its s's best). Only the s within
reach are refined in phi (PHI_ROUNDS parabola rounds, the first through the samples' own
neighbours), and in every evaluation a point whose bound is above its s's best so far stays
a bound. Then N_POLISH minima are polished in (t, phi) (polish_2d): Newton steps on the fit
c^2 = max_w 2 e.w - w^T H w jointly in (t, phi, w) with closed-form gradients and Hessians
(estimator.cone_newton: H and e are polynomials in t and quadratic forms in cos, sin phi),
their ends solved exactly; the 3 x 3 stencils of _stencil_polish only where Newton stops
short (steps halved to nothing, no surface force, out of steps). Then the best's
circumference scanned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .cone_newton import EXACT_RIDGE as _EXACT_RIDGE
from .cone_newton import RIDGE as _RIDGE
from .cone_newton import newton_polish
from .cone_surface import on_surface
from .model import BackboneState, RobotModel
from .objective import NOTHING_TOL, WORST_COST
from .search import Grid, Point, ProfileGrid, grid_minima

GRID_SPACING = 0.003  # [m] the cone model's profile grid (the normal model's is finer)
N_PHI = 16  # samples of phi per grid s (22.5 deg), refined at every s
PHI_ROUNDS = 3  # parabola rounds in phi at every grid s (step / 4 each)
POLISH_ROUNDS = 8  # stencil rounds (3 x 3) in (t, phi) where the Newton polish stops short
N_POLISH = 2  # profile minima polished in (t, phi) (4 found no more of the brute force's minima)
CIRCLE = 180  # samples of phi around the best's circle for its arc within the tolerance
_TIGHT = 1e-12  # a cosine this close to the least-squares bound is the cone's best
_ILL = 1e-6  # det(H) / (H00 H11 H22) below which the least-squares solve's rounding shows
_FAINT = 1e-6  # |normal torque|^2 / scale below which its cosine is not read off e0 / sqrt(A)
# _RIDGE (cone_newton.RIDGE): the relative ridge on H, so that a rank-deficient H (too few
# joints) stays solvable. _EXACT_RIDGE (cone_newton.EXACT_RIDGE): a cost at or below that
# many times the ridge's own cost of an exact fit (_ridge_floor) is an exact fit; the
# profile does not refine its phi there, nor polish_2d run its stencils.
_TINY = float(np.finfo(float).tiny)


_PHI = np.linspace(-np.pi, np.pi, N_PHI, endpoint=False)  # [rad] the profile's samples of phi


def _gamma(r: float) -> np.ndarray:
    """(2 [power of t], 3 [basis 1, c, s], 3 [rows g_n, g_z, g_c], 6) C(t, phi) over R6."""
    G = np.zeros((2, 3, 3, 6))
    e = np.eye(6)
    G[0, 0, 1], G[0, 0, 2] = e[2], -r * e[5]
    G[0, 1, 0], G[0, 1, 1], G[0, 1, 2] = e[0], r * e[4], e[1]
    G[0, 2, 0], G[0, 2, 1], G[0, 2, 2] = e[1], -r * e[3], -e[0]
    G[1, 1, 0], G[1, 1, 2] = e[4], -e[3]
    G[1, 2, 0], G[1, 2, 2] = -e[3], -e[4]
    return G


def _aggregation_index():
    """Where the products of two rows of C (flattened (p, b, i, q, c, j): powers of t, basis
    1/c/s, rows n/z/c, twice) and C's rows dotted with R6 m (flattened (p, b, i)) land in the
    (3, 9, 6) table: powers of t x (H00, H01, H02, H11, H12, H22, e0, e1, e2) x basis
    (1, c, s, c^2, cs, s^2). Returns (H sources sorted by target, group starts, targets,
    e sources, e targets); a sparse sum (np.add.reduceat), not a mostly-zero product."""
    pair = {(0, 0): 0, (0, 1): 1, (0, 2): 2, (1, 1): 3, (1, 2): 4, (2, 2): 5}
    upper = {(0, 0): 0, (0, 1): 1, (0, 2): 2, (1, 1): 3, (1, 2): 4, (2, 2): 5}
    srcs, tgts = [], []
    for n, (p, b, i, q, c, j) in enumerate(np.ndindex(2, 3, 3, 2, 3, 3)):
        if (i, j) in upper:
            srcs.append(n)
            tgts.append(np.ravel_multi_index(
                (p + q, upper[(i, j)], pair[(min(b, c), max(b, c))]), (3, 9, 6)))
    order = np.argsort(tgts, kind="stable")
    srcs, tgts = np.array(srcs)[order], np.array(tgts)[order]
    starts = np.flatnonzero(np.r_[True, np.diff(tgts) != 0])
    e_src = np.arange(18)
    e_tgt = np.array([np.ravel_multi_index((p, 6 + i, b), (3, 9, 6))
                      for p, b, i in np.ndindex(2, 3, 3)])
    return srcs, starts, tgts[starts], e_src, e_tgt


_H_SRC, _H_STARTS, _H_TGT, _E_SRC, _E_TGT = _aggregation_index()


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class ConeMeasurement:
    """The per-segment pieces of one (q, tau_ext) for the cone model."""

    state: BackboneState
    tau_norm: float
    """[N m] |tau_ext|."""
    Q: np.ndarray
    """(nseg, 6, 6) Gram matrix of R6 = [A_x, A_y, A_z, B_x, B_y, B_z]."""
    q: np.ndarray
    """(nseg, 6) R6 @ m, m = tau_ext / |tau_ext|."""
    R6: np.ndarray
    """(nseg, 6, nv)"""
    radii: np.ndarray
    """[m] (nseg,)"""
    scale: float
    """Largest diagonal of Q: the reference for 'makes no torque'."""
    table: np.ndarray
    """(3, 9, nseg, 6) Powers of t (1, t, t^2) x (H00, H01, H02, H11, H12, H22, e0, e1, e2)
    x segment x basis (1, c, s, c^2, cs, s^2)."""


def cone_measure(robot: RobotModel, state: BackboneState, tau_ext: np.ndarray):
    # Each step with the bits of the plainer one it replaced: |tau_ext| as np.linalg.norm
    # (the sqrt of a dot), A and B written into R6 (no concatenation), R6 m as one
    # (6 nseg, nv) product (tests/test_cone.py).
    tau_norm = math.sqrt(float(tau_ext.dot(tau_ext)))
    m = tau_ext / tau_norm
    RT = state.R_world_segment.transpose(0, 2, 1)
    R6 = np.empty((len(RT), 6, len(m)))
    np.matmul(RT, state.J_lin, out=R6[:, :3])  # (nseg, 3, nv): rows A_x, A_y, A_z
    np.matmul(RT, state.J_ang, out=R6[:, 3:])
    Q = R6 @ R6.transpose(0, 2, 1)
    qv = (R6.reshape(-1, len(m)) @ m).reshape(len(RT), 6)
    trace = np.einsum("kii->k", Q)
    scale = max(float(trace[trace.argmax()]), _TINY)
    radii = np.asarray(robot.radii, dtype=float)
    G = _gamma_table(radii)  # (nseg, 18, 6)
    X = (G @ Q @ G.transpose(0, 2, 1)).reshape(-1, 324)  # products of two rows of C
    table = np.zeros((len(radii), 162))
    table[:, _H_TGT] = np.add.reduceat(X.take(_H_SRC, axis=1), _H_STARTS, axis=1)
    table[:, _E_TGT] = (G @ qv[..., None])[..., 0].take(_E_SRC, axis=1)
    table = np.ascontiguousarray(table.reshape(-1, 3, 9, 6).transpose(1, 2, 0, 3))
    return ConeMeasurement(state, tau_norm, Q, qv, R6, radii, scale, table)


def _gamma_table(radii: np.ndarray, _cache: dict = {}) -> np.ndarray:  # noqa: B006 (a cache)
    key = radii.tobytes()
    if key not in _cache:
        _cache[key] = np.stack([_gamma(float(r)).reshape(18, 6) for r in radii])
    return _cache[key]


def _basis(phi: np.ndarray) -> np.ndarray:
    """(..., 6) (1, c, s, c^2, cs, s^2) of phi."""
    c, s = np.cos(phi), np.sin(phi)
    out = np.empty((*np.shape(c), 6))
    out[..., 0], out[..., 1], out[..., 2] = 1.0, c, s
    out[..., 3], out[..., 4], out[..., 5] = c * c, c * s, s * s
    return out


_PHI_BASIS = np.ascontiguousarray(_basis(_PHI).T)  # (6, N_PHI)


def _t_table(cm: ConeMeasurement, k: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(9, ..., 6) The table at offsets t of segments k: H and e as quadratic forms in phi."""
    T = cm.table[:, :, k]  # (3, 9, ..., 6)
    t = np.asarray(t, dtype=float)[..., None]
    return T[0] + t * (T[1] + t * T[2])


def _at(cm: ConeMeasurement, k, t, phi) -> np.ndarray:
    """(9, ...) (H00, H01, H02, H11, H12, H22, e0, e1, e2) at the points (k, t, phi) (...)."""
    return np.einsum("i...j,...j->i...", _t_table(cm, k, t), _basis(phi))


# The searches divide by zero and take roots of rounding where nothing makes torque and mask
# those points after: the public functions below ignore those floating-point warnings once.
_quiet = np.errstate(divide="ignore", invalid="ignore")


def _solve(V: np.ndarray, mu: float, scale: float, cap=np.inf):
    """The best force in the cone from V = (9, ...): (H00, H01, H02, H11, H12, H22, e0, e1,
    e2) at each point.

    The cone's surface is searched only where the least-squares force leaves the cone and
    its cost (a lower bound of the cone's) is <= ``cap`` (a number, or one per point: a
    point whose bound is above the best already known need not be solved); elsewhere that
    lower bound is returned.
    Returns (cost (...), w (3, ...) the force over |tau_ext|, exact (...) bool).
    """
    A, B, C, D, E, F, e0, e1, e2 = V
    tr = A + D + F
    valid = tr > NOTHING_TOL * scale
    ridge = _RIDGE * tr + 1e-300
    A, D, F = A + ridge, D + ridge, F + ridge
    c00, c01, c02 = D * F - E * E, C * E - B * F, B * E - C * D
    c11, c12, c22 = A * F - C * C, B * C - A * E, A * D - B * B
    det = A * c00 + B * c01 + C * c02
    w = np.empty((3, *A.shape))
    w0, w1, w2 = w
    inv = 1.0 / det
    np.multiply(c00 * e0 + c01 * e1 + c02 * e2, inv, out=w0)
    np.multiply(c01 * e0 + c11 * e1 + c12 * e2, inv, out=w1)
    np.multiply(c02 * e0 + c12 * e1 + c22 * e2, inv, out=w2)
    ew = e0 * w0 + e1 * w1 + e2 * w2
    cos = np.sqrt(np.minimum(np.maximum(ew, 0.0), 1.0))
    # Where H is nearly singular (a link with one or two joints) the solve's rounding can push
    # e . w past the cosine of any torque there: the cosine the force w makes,
    # e . w / sqrt(w^T H w), instead (equal in exact arithmetic).
    ill = (det < _ILL * (A * D * F)).nonzero()
    if ill[0].size:
        a, b, c, d, e, f, v0, v1, v2 = (x[ill] for x in (A, B, C, D, E, F, w0, w1, w2))
        wHw = a * v0 * v0 + d * v1 * v1 + f * v2 * v2 + 2 * (b * v0 * v1 + c * v0 * v2
                                                             + e * v1 * v2)
        cos[ill] = np.where(wHw > 0, np.minimum(np.maximum(ew[ill] / np.sqrt(wHw), 0.0), 1.0),
                            0.0)
    inside = valid & (w0 > 0) & (w1 * w1 + w2 * w2 <= mu * mu * w0 * w0)
    cost = np.where(valid, 1.0 - cos, WORST_COST)
    # The normal force alone: where H is ill-conditioned the ridge leaves the fit a hair
    # short of it, and the cone model never fits worse than the normal one.
    # Outside the cone too where it fits as well as the bound (within rounding, _TIGHT): on a
    # link with one joint every force there makes the same torque direction.
    r_axis = np.where(valid & (e0 > 0), e0 / np.sqrt(A), 0.0)
    axis = (r_axis > cos) | (~inside & (r_axis >= cos - _TIGHT))
    if axis.any():
        cost = np.where(axis, 1.0 - np.minimum(r_axis, 1.0), cost)
        w[:, axis] = 0.0
        w[0, axis] = (e0 / A)[axis]
    exact = inside | axis | ~valid
    w[:, ~valid] = 0.0
    _fill_surface(V, cost, w, exact, mu, cap)
    return cost, w, exact


def _fill_surface(V, cost, w, exact, mu: float, cap):
    """Solve on the cone's surface, in place, the points that are not exact yet and whose
    bound is <= cap (see _solve); cost, w, exact are _solve's fresh arrays."""
    out = np.flatnonzero((~exact & (cost <= cap)).ravel())
    if out.size:
        Vo = V.reshape(9, -1)[:, out]
        wo = w.reshape(3, -1)[:, out]
        Vo[[0, 3, 5]] += _RIDGE * (Vo[0] + Vo[3] + Vo[5]) + 1e-300
        cos_b, w_b = on_surface(Vo, np.arctan2(wo[2], wo[1]), mu)
        cost.ravel()[out] = 1.0 - cos_b  # fresh contiguous arrays: ravel() views them
        w.reshape(3, -1)[:, out] = w_b
        exact.ravel()[out] = True


@_quiet
def best_in_cone(cm: ConeMeasurement, k, t, phi, mu: float):
    """The best force in the cone at surface points (segment k, offset t, normal angle phi).

    Returns:
        cost: (...) 1 - cos(angle between tau_ext and the best cone torque); 1 where no
            force there makes torque.
        force: (..., 3) [N] least-squares force components (f_n, f_z, f_c).
    """
    k, t, phi = np.broadcast_arrays(np.asarray(k), np.asarray(t, float), np.asarray(phi, float))
    cost, w, _ = _solve(_at(cm, k, t, phi), mu, cm.scale)
    return cost, cm.tau_norm * np.moveaxis(w, 0, -1)


@_quiet
def cost_grid(cm: ConeMeasurement, k: np.ndarray, t: np.ndarray, phi: np.ndarray, mu: float):
    """(n_phi, n_s) cost of the best force in the cone at every (phi, s) of a grid, s given
    as (segment k, offset t) (n_s,): best_in_cone without repeating the table per phi."""
    V = np.einsum("ikj,pj->ipk", _t_table(cm, k, t), _basis(phi))
    return _solve(V, mu, cm.scale)[0]


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class ConeProfile(ProfileGrid):
    """The profile of the cone model: best over phi and over the cone at each grid s."""

    PER_SAMPLE = ("best_phi", "forces", "exact")  # search.near_profile keeps these per sample
    SHARED = ("cone",)

    cone: ConeMeasurement | None = None
    best_phi: np.ndarray | None = None
    """[rad] (K,)"""
    forces: np.ndarray | None = None
    """[N] (K, 3) (f_n, f_z, f_c)"""
    exact: np.ndarray | None = None
    """(K,) bool: False where cost is only a lower bound, above the reach of the analysis
    (cone_profile with ``reach``)."""

    @property
    def phi(self) -> np.ndarray:
        return self.best_phi

    @property
    def amplitude(self) -> np.ndarray:
        return self.forces[:, 0]

    def point(self, robot: RobotModel, i: int) -> Point:
        return _as_point(robot, int(self.segment[i]), float(self.t[i]), float(self.best_phi[i]),
                         self.forces[i], float(self.cost[i]))


def _as_point(robot, k, t, phi, f, cost) -> Point:
    phi = math.atan2(math.sin(phi), math.cos(phi))
    return Point(k, t, robot.s_of(k, t), phi, float(f[0]), float(cost),
                 tangential=(float(f[1]), float(f[2])))


@_quiet
def cone_profile(cm: ConeMeasurement, meas, grid: Grid, mu: float, reach=None):
    """The cone model's profile on ``grid``: N_PHI samples of phi at every s, then
    PHI_ROUNDS parabola rounds in phi at every s.

    ``reach(cost)`` (optional) is the cost margin above a best of that cost within which the
    profile must be exact (the ambiguity tolerance). With it, the cone's surface is searched
    only where the least-squares bound is within reach of the best found so far, and only
    those s are refined in phi; the other samples keep that lower bound, above the reach
    (``ConeProfile.exact`` says which). Returns (ConeProfile, evaluations).
    """
    k, t = grid.segment, grid.t
    K = len(k)
    TT = _t_table(cm, k, t)  # (9, K, 6)
    V = TT @ _PHI_BASIS  # (9, K, N_PHI)
    cost, w, exact = _solve(V, mu, cm.scale, cap=-np.inf)  # (K, N_PHI): bounds, inside exact
    cap = np.inf
    row_ub = _row_bound(V, cost, exact, cm.scale)
    if reach is not None:
        # An upper bound of the best: the best exact point or normal force (the least row
        # bound); where the few lowest bounds are far below it (more than its reach: the
        # surface's best may be much better), the exact cost at those. (Those not below it
        # cannot lower it: skipped.)
        ub = float(row_ub.min())
        low = np.argpartition(cost.ravel(), 8)[:8]
        low = low[cost.ravel()[low] < ub - reach(ub)]
        if low.size:
            ub = min(ub, float(_solve(V.reshape(9, -1)[:, low], mu, cm.scale)[0].min()))
        cap = ub + reach(ub)
    bound = cost.copy()
    _fill_surface(V, cost, w, exact, mu, np.minimum(cap, row_ub))
    rows = np.arange(K)
    j = np.argmin(cost, axis=1)
    c, p, f = cost[rows, j], _PHI[j], w[:, rows, j].T
    evals = cost.size
    r = np.flatnonzero(c <= cap)  # the s whose phi is refined, but for those whose fit is
    # exact but for the ridge's own cost (a flat valley: refining would move phi along it)
    fine = c[r] <= _EXACT_RIDGE * _ridge_floor(V[:, r, j[r]], f[r])
    r, fine = r[~fine], r[fine]
    h = 2 * np.pi / N_PHI
    # The neighbours of each refined s's best sample, as an evaluation capped at its cost
    # returns them: exact where their bound is below it, the bound elsewhere.
    nb = (r[:, None], (j[r, None] + np.array([-1, 1])) % N_PHI)
    side = np.where(bound[nb] <= c[r, None], cost[nb], bound[nb])  # (R, 2) at p -+ h
    cr, pr, fr = _refine_phi(TT[:, r], c[r], p[r], f[r], side, h, mu, cm.scale)
    evals += (3 * PHI_ROUNDS - 2) * len(r)
    c[r], p[r], f[r] = cr, pr, fr
    ok = exact.all(axis=1)
    ok[r], ok[fine] = True, True  # (the best sample of a fine s is exact: see _row_bound)
    p = np.arctan2(np.sin(p), np.cos(p))
    prof = ConeProfile(meas=meas, s=grid.s, segment=k, t=t, cost=c, valid=c < WORST_COST,
                       cone=cm, best_phi=p, forces=cm.tau_norm * f, exact=ok)
    return prof, evals


def _refine_phi(TT, c, p, w, side, h: float, mu: float, scale: float):
    """Minimise the cost over phi at R grid s from their best samples: PHI_ROUNDS rounds of
    a parabola through the best point and its neighbours at -+ h / 4^round [rad] and an
    evaluation at its vertex, the best of the four kept. The first round's neighbours are the
    samples ``side`` (R, 2) (bounds where not exact, as an evaluation would return them: a
    point above its s's best so far need not be exact). The next round's neighbours are
    evaluated with this round's vertex, around both the vertex and the best before it (the
    next centre is one of the two, but for a neighbour that beat both: then its vertex is
    itself), so each round is one call.
    TT (9, R, 6), c (R,), p [rad] (R,), w (R, 3). Returns (cost, phi, w) at the best."""
    rows = np.arange(len(c))
    fs = np.zeros((len(c), 2, 3))  # the neighbours' forces (the first round's: never picked)
    lone = rows[:0]
    for k in range(PHI_ROUNDS):
        denom = side[:, 0] - 2 * c + side[:, 1]
        x = 0.5 * h * (side[:, 0] - side[:, 1]) / np.where(denom > 0, denom, 1.0)
        x = np.where(denom > 0, np.minimum(np.maximum(x, -h), h), 0.0)
        g = 0.25 * h
        if k < PHI_ROUNDS - 1:  # the vertex, then -+ g around the best so far and the vertex
            v = p + x
            pts = np.column_stack([v, p - g, p + g, v - g, v + g])
            cost, wn = _phi_at(TT, rows, pts, c, mu, scale)
        else:  # the vertex; the lone best's neighbours at -+ h instead (its vertex unknown)
            pts = np.column_stack([p + x, p - h, p + h])
            r = np.concatenate([rows, lone, lone])
            cf, wf = _phi_at(TT, r, np.concatenate([pts[:, 0], pts[lone, 1], pts[lone, 2]]),
                             c[r], mu, scale)
            cost, wn = np.full((len(c), 3), np.inf), np.zeros((len(c), 3, 3))
            m, L = len(c), len(lone)
            cost[:, 0], cost[lone, 1], cost[lone, 2] = cf[:m], cf[m:m + L], cf[m + L:]
            wn[:, 0], wn[lone, 1], wn[lone, 2] = wf[:m], wf[m:m + L], wf[m + L:]
            side[lone], fs[lone] = cost[lone, 1:3], wn[lone, 1:3]
        # (R, 4): p, the vertex, p - h, p + h (a vertex clamped to a neighbour is that point)
        cand_c = np.column_stack([c, cost[:, 0], side])
        cand_p = np.column_stack([p, pts[:, 0], p - h, p + h])
        cand_f = np.concatenate([w[:, None], wn[:, :1], fs], axis=1)  # (R, 4, 3)
        pick = np.argmin(cand_c, axis=1)
        c, p, w = cand_c[rows, pick], cand_p[rows, pick], cand_f[rows, pick]
        if k < PHI_ROUNDS - 1:
            at_v = (pick == 1)[:, None]  # the next neighbours: around the vertex or the best
            side = np.where(at_v, cost[:, 3:5], cost[:, 1:3])
            fs = np.where(at_v[..., None], wn[:, 3:5], wn[:, 1:3])
            lone = np.flatnonzero(pick >= 2)  # a neighbour beat both: no neighbours of its own
            side[lone] = c[lone, None]
            h = g
    return c, p, w


def _phi_at(TT, r, phi, cap, mu: float, scale: float):
    """Cost (r.shape + ...) and w (..., 3) at rows r of TT (9, R, 6) and angles phi (r's shape
    or (len(r), n)) [rad], each capped at its row's cap (as _solve)."""
    if phi.ndim == 2:
        cost, w, _ = _solve(np.einsum("irj,rnj->irn", TT, _basis(phi)), mu, scale,
                            cap=cap[:, None])
        return cost, np.moveaxis(w, 0, -1)
    cost, w, _ = _solve(np.einsum("irj,rj->ir", TT[:, r], _basis(phi)), mu, scale, cap=cap)
    return cost, w.T


def _row_bound(V: np.ndarray, cost: np.ndarray, exact: np.ndarray, scale: float) -> np.ndarray:
    """(K, 1) An upper bound of each grid s's best over phi (V (9, K, N_PHI) and _solve's
    cost and exact of the least squares): the least of its exact points and of the normal
    force alone at every phi (in the cone, so no better than the cone's best there). A point
    whose lower bound is above it cannot be that s's best, and its surface need not be
    searched; a margin keeps the bound's rounding off that decision. The normal force counts
    only where its torque is more than _FAINT of the largest (scale): below, e0 / sqrt(A) is
    a ratio of roundings, even far above 1."""
    A, e0 = V[0], V[6]
    ok = (e0 > 0) & (A > _FAINT * scale)
    normal = np.where(ok, 1.0 - e0 / np.sqrt(np.where(ok, A, 1.0)), WORST_COST)
    return np.where(exact, cost, normal).min(axis=1, keepdims=True) + 1e-9


_STENCIL = np.array([[-1.0, -1], [-1, 0], [-1, 1], [0, -1], [0, 0], [0, 1], [1, -1], [1, 0],
                     [1, 1]])  # (9, 2) a 3 x 3 stencil in (t, phi), in steps
_REACH = 4.0  # [stencil steps] the longest step of the stencil polish
_SHRINK = 0.25  # the least factor of the stencil from one polish round to the next
_CONVERGED = np.array([2e-5, 2e-4])  # [m, rad] stencil steps at which the polish stops
_EXACT_FIT = 1e-12  # a cost at or below which polish_2d's stencils are not run
_NO_FIT = 0.5  # ... and at or above which (60 deg off: nothing in the cone fits there)
# A Newton end converged this close above its start (or below it) needs no stencils: the
# start's own basin (the exact cost rounds to ~1e-11 where H is ill-conditioned: +8.3e-12
# seen on panda_link3 at 20 dB, where the stencils then gained nothing); the start is kept.
_NEWTON_SAME = 1e-10


@_quiet
def polish_2d(robot: RobotModel, cm: ConeMeasurement, prof: ConeProfile, idx, spacing, mu):
    """The minima at profile samples idx polished in (t, phi): Newton steps on the fit with
    closed-form derivatives (estimator.cone_newton.newton_polish), its ends' exact cost
    (_solve) kept where no worse than the start; where Newton stopped short of convergence
    (or converged more than _NEWTON_SAME above its start), the stencil rounds of
    _stencil_polish from the best seen. The best point seen is kept.
    Returns (Points, evaluations)."""
    k = prof.segment[idx]
    L = np.asarray(robot.lengths, dtype=float)[k]
    t, p = prof.t[idx].astype(float), prof.best_phi[idx].astype(float)
    c, f = prof.cost[idx].astype(float), prof.forces[idx] / cm.tau_norm
    # Newton steps with closed-form derivatives first (estimator.cone_newton; from a sample
    # that is a bound only, beyond reach, with its least-squares force's azimuth), then the
    # exact cost at their ends, and at those bounds' own points, in one call; where Newton
    # does not converge to a point at least as good, the stencils below from the best seen.
    t2, p2, conv = newton_polish(cm.table, k, t, p, np.arctan2(f[:, 2], f[:, 1]), L, mu)
    loose = np.flatnonzero(~prof.exact[idx])
    M = len(idx)
    kk, tt, pp = (np.concatenate([x, x0[loose]]) for x, x0 in ((k, k), (t2, t), (p2, p)))
    c2, w2, _ = _solve(_at(cm, kk, tt, pp), mu, cm.scale)
    evals = len(kk)
    c[loose], f[loose] = c2[M:], w2[:, M:].T
    c2, w2 = c2[:M], w2[:, :M]
    better = c2 <= c
    done = conv & (c2 <= c + _NEWTON_SAME)
    t, p, c = np.where(better, t2, t), np.where(better, p2, p), np.where(better, c2, c)
    f = np.where(better[:, None], w2.T, f)
    # The stencils where Newton stopped short (all their rounds: a minimum far above the
    # best can fall to a rival's cost in a narrow valley), but not for a fit already exact
    # to rounding (cost <= _EXACT_FIT: there the exact fits form a valley) nor where
    # nothing in the cone fits (cost >= _NO_FIT: the force's torque points away, no rival
    # of any answer), nor for a fit exact but for the ridge's own cost (_EXACT_RIDGE times
    # _ridge_floor), nor where Newton converged (done: its end kept where lower).
    rest = np.flatnonzero(~done & (c > _EXACT_FIT) & (c < _NO_FIT))
    if rest.size:  # an exact fit but for the ridge's own cost: no stencils either
        floor = _ridge_floor(_at(cm, k[rest], t[rest], p[rest]), f[rest])
        rest = rest[c[rest] > _EXACT_RIDGE * floor]
    if rest.size:
        t[rest], p[rest], c[rest], f[rest], ev = _stencil_polish(
            cm, k[rest], L[rest], t[rest], p[rest], c[rest], f[rest], spacing, mu)
        evals += ev
    pts = [_as_point(robot, int(k[m]), float(t[m]), float(p[m]), cm.tau_norm * f[m], float(c[m]))
           for m in range(len(idx))]
    return pts, evals


def _ridge_floor(V: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(M,) The cost the ridge alone gives an exact fit at M points (V (9, M) as _solve's)
    with forces f (M, 3) over |tau_ext|: with H + rho I for H (rho = _RIDGE tr H),
    e^T (H + rho I)^-1 e = 1 - rho |w|^2 + O(rho^2) where e = H w, e^T w = 1, so
    1 - cos = rho |w|^2 / 2 (first order; on the mix's noise-free pushes the exact fits'
    best costs are 1.00-1.05 times it, 5e-13 to 9e-11)."""
    return 0.5 * _RIDGE * (V[0] + V[3] + V[5]) * np.einsum("mi,mi->m", f, f)


def _stencil_polish(cm, k, L, t, p, c, f, spacing, mu):
    """Stencil rounds from M points (segment k, its length L [m], t [m], phi [rad], cost,
    force over |tau_ext| (M, 3)), all at once: POLISH_ROUNDS rounds of a 3 x 3 stencil
    around each point (steps half the grid spacing and a degree, then half the step taken,
    between a quarter of the stencil's and all of it), the quadratic of its central
    differences, and a step to its vertex (at most two stencil widths; on the segment's end
    where it lies past one, the vertex along that end), the centre of the next round's
    stencil; where that quadratic is not convex, the best point seen and half the steps.
    The table is a polynomial in t, so a stencil may reach past a segment's end for the
    differences (those points are never kept). The rounds stop where every stencil is below
    _CONVERGED. Returns the best seen (t, phi, cost, f) and the evaluations."""
    M = len(k)
    x = np.stack([t, p], axis=1)  # (M, 2) the next stencil's centre
    h = np.tile([0.5 * spacing, math.radians(1.0)], (M, 1))  # (M, 2) its steps
    rows = np.arange(M)
    evals = 0
    tab = cm.table[:, :, k].transpose(2, 0, 1, 3).reshape(M, 27, 6)  # (M, 3 x 9, 6)
    for _ in range(POLISH_ROUNDS):
        X = x[:, None, :] + _STENCIL * h[:, None, :]  # (M, 9, 2)
        T = X[..., 0]
        P = (tab @ _basis(X[..., 1]).transpose(0, 2, 1)).reshape(M, 3, 9, 9)  # powers of t
        V = (P[:, 0] + T[:, None] * (P[:, 1] + T[:, None] * P[:, 2])).transpose(1, 0, 2)
        c2, f2, _ = _solve(V, mu, cm.scale)  # (M, 9), every point exact: the differences need them
        evals += c2.size
        on = np.where((T >= 0.0) & (T <= L[:, None]), c2, np.inf)
        i = np.argmin(on, axis=1)
        better = on[rows, i] <= c
        t = np.where(better, T[rows, i], t)
        p = np.where(better, X[rows, i, 1], p)
        f = np.where(better[:, None], f2[:, rows, i].T, f)
        c = np.minimum(c, on[rows, i])
        x, h = _newton_step(c2, x, h, np.stack([t, p], axis=1), L)
        if np.all((h < _CONVERGED).all(axis=1)):
            break
    return t, p, c, f, evals


def _newton_step(c2, x, h, best, L):
    """The next stencil (centre (M, 2), steps (M, 2)) from a stencil's costs c2 (M, 9)
    around x (M, 2) with steps h (M, 2): the vertex of the quadratic of its central
    differences, at most two stencil widths away and with t in [0, L] (M,) (on an end, the
    quadratic's least along it), or the best point seen (best (M, 2)) where that quadratic
    is not convex."""
    C = c2.reshape(-1, 3, 3)  # [t offset, phi offset]
    gt, gp = (C[:, 2, 1] - C[:, 0, 1]) / 2, (C[:, 1, 2] - C[:, 1, 0]) / 2
    a = C[:, 2, 1] - 2 * C[:, 1, 1] + C[:, 0, 1]
    b = C[:, 1, 2] - 2 * C[:, 1, 1] + C[:, 1, 0]
    e = (C[:, 2, 2] - C[:, 2, 0] - C[:, 0, 2] + C[:, 0, 0]) / 4
    det = a * b - e * e
    convex = (a > 0) & (det > 0) & np.isfinite(gt + gp)
    sd = np.where(convex, det, 1.0)
    dt = np.minimum(np.maximum(-(b * gt - e * gp) / sd, -_REACH), _REACH)  # in stencil steps
    dt_end = (np.minimum(np.maximum(x[:, 0] + dt * h[:, 0], 0.0), L) - x[:, 0]) / h[:, 0]
    dp = np.minimum(np.maximum(-(gp + e * dt_end) / np.where(convex, b, 1.0), -_REACH), _REACH)
    nxt = x + np.stack([dt_end, dp], axis=1) * h
    scale = np.minimum(np.maximum(0.5 * np.abs(np.stack([dt_end, dp], axis=1)), _SHRINK), 2.0)
    return np.where(convex[:, None], nxt, best), np.where(convex[:, None], scale, 0.5) * h


@_quiet
def cone_search(robot: RobotModel, cm: ConeMeasurement, meas, grid: Grid, mu: float,
                reach=None):
    """Global search of the cone model: the profile on the grid (exact within ``reach``, see
    cone_profile), then a (t, phi) polish of its N_POLISH best minima.
    Returns (best Point, polished Points, ConeProfile, evals)."""
    prof, evals = cone_profile(cm, meas, grid, mu, reach)
    idx = grid_minima(prof)
    if len(idx) == 0:
        return None, [], prof, evals
    idx = idx[np.argsort(prof.cost[idx])[:N_POLISH]]
    spacing = float(np.max(np.diff(grid.t)[np.diff(grid.segment) == 0]))
    points, ev = polish_2d(robot, cm, prof, idx, spacing, mu)
    points.sort(key=lambda p: p.cost)
    return points[0], points, prof, evals + ev


@_quiet
def cone_local(robot: RobotModel, cm: ConeMeasurement, meas, grid: Grid, s_prev: float,
               window: float, mu: float, reach=None):
    """Tracking step of the cone model: the profile on the grid's samples within +- window
    [m] of arc around the previous s (exact within ``reach``, as cone_profile), then the
    (t, phi) polish of the best sample.
    Returns (Point, at_edge, evaluations, the window's ConeProfile, whether the window
    reaches the grid's (first, last) sample), like search.local_search."""
    half = window / robot.total_length
    i0 = int(np.searchsorted(grid.s, s_prev - half, side="left"))
    i1 = int(np.searchsorted(grid.s, s_prev + half, side="right"))
    i0, i1 = min(i0, len(grid.s) - 3), max(i1, i0 + 3)
    sub = Grid(grid.segment[i0:i1], grid.t[i0:i1], grid.s[i0:i1], grid.design[:, i0:i1])
    prof, evals = cone_profile(cm, meas, sub, mu, reach)
    i = int(np.argmin(prof.cost))
    at_edge = (i == 0 and i0 > 0) or (i == len(sub.s) - 1 and i1 < len(grid.s))
    spacing = float(np.max(np.diff(grid.t)[np.diff(grid.segment) == 0]))
    (point,), ev = polish_2d(robot, cm, prof, np.array([i]), spacing, mu)
    return point, at_edge, evals + ev, prof, (i0 == 0, i1 >= len(grid.s))


@_quiet
def circumference(robot: RobotModel, cm: ConeMeasurement, best: Point, amb, *, tol: float,
                  distance: float, mu: float):
    """Ambiguity around the circumference: the arc of phi at the best's (segment, t) where
    the cone model fits within ``tol`` of the best. When that arc spans ``distance`` or
    more of surface, its ends join the candidates as "interval_end" (kind "uncertain"
    unless graver); with friction a push along the normal fits from every normal within
    atan(mu) of it. Returns (AmbiguityResult, (phi_lo, phi_hi) [rad]) ."""
    phi = best.phi + np.linspace(-np.pi, np.pi, CIRCLE, endpoint=False)
    V = _t_table(cm, best.segment, best.t) @ _basis(phi).T  # (9, CIRCLE)
    cost, w, _ = _solve(V, mu, cm.scale, cap=best.cost + tol)
    f = cm.tau_norm * w.T
    ok = cost <= best.cost + tol
    mid = CIRCLE // 2  # phi[mid] == best.phi
    ok[mid] = True
    down, up = ok[mid::-1], ok[mid:]  # walking from the best down and up the circle
    lo = mid - (len(down) if down.all() else int(np.argmin(down))) + 1
    hi = mid + (len(up) if up.all() else int(np.argmin(up))) - 1
    arc = (hi - lo) * (2 * np.pi / CIRCLE) * float(cm.radii[best.segment])  # [m] of surface
    span = (float(phi[lo]), float(phi[hi]))
    if arc < distance:
        return amb, span
    ends = [(_as_point(robot, best.segment, best.t, float(phi[i]), f[i], float(cost[i])),
             "interval_end") for i in (lo, hi)]
    text = (f"uncertain around the circumference: with friction {mu:g} the torques fit from "
            f"normals over {np.degrees(phi[hi] - phi[lo]):.0f} deg ({arc * 100:.0f} cm of "
            f"surface) of {robot.segments[best.segment].body}")
    cands = sorted(list(amb.candidates) + ends, key=lambda c: c[0].cost)
    return replace(amb, candidates=tuple(cands), reason="; ".join(filter(None, [amb.reason, text])),
                   kind=amb.kind or "uncertain"), span


def cone_torque(cm: ConeMeasurement, p: Point) -> np.ndarray:
    """[N m] (nv,) Joint torques of the cone force of Point p."""
    C = _coefficients(p.t, p.phi, float(cm.radii[p.segment]))
    f = np.array([p.amplitude, *p.tangential])
    return f @ C @ cm.R6[p.segment]


def _coefficients(t: float, phi: float, r: float) -> np.ndarray:
    """(3, 6) rows g_n, g_z, g_c over R6 at one point."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, s, 0.0, -t * s, t * c, 0.0],
                     [0.0, 0.0, 1.0, -r * s, r * c, 0.0],
                     [-s, c, 0.0, -t * c, -t * s, -r]])
