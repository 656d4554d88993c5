"""The pair least squares and its Levenberg-Marquardt polish (estimator.pair's numerics).

For a pair of contacts on segments (k1, k2) at coordinates (s1, s2) the columns are
``A = [B(s1) B(s2)]`` (nv x 4, estimator.pair), and the fit of the unit measurement m on
them a linear least squares; :func:`polish` moves (s1, s2) by Levenberg-Marquardt on its
residual (variable projection: the force eliminated at every step), many seeds in one
batch. Every batch computes each seed's numbers as that seed alone would (the same numpy
kernels on the same layouts): a result does not depend on which other seeds share the
batch, bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .model import RobotModel
from .objective import Measurement

N_CONTINUE = 8
"""How many of the best polished pairs may go on across a segment end."""
LM_STEPS = 20
"""Levenberg-Marquardt iterations of the polish (stops earlier when every seed settled)."""
RIDGE = 1e-12
"""N + RIDGE * scale * I stands for N^+ (scale: the largest column energy at this q)."""
F_EXACT = 1e-16
"""A seed whose |r|^2 falls below this is settled: an exact fit (|r| 1e-8 of |tau|; a cost
of 5e-17, eight orders under the default cost_tol). Below it the steps only chase rounding
along the pair's valley (1e-28 before: noise-free seeds crept on for 10-20 steps)."""
_FD_STEP = 1e-7
"""Finite-difference step in s for the polish's Jacobian (about 0.1 um of arc)."""


_EYES: dict[int, np.ndarray] = {}


def eye(p: int) -> np.ndarray:
    """np.eye(p), read-only, made once (the least squares ask for it hundreds of times)."""
    e = _EYES.get(p)
    if e is None:
        e = _EYES[p] = np.eye(p)
        e.setflags(write=False)
    return e


_TINY_EYE2 = 1e-12 * eye(2)

try:  # np.linalg.solve's own kernel, without its checks (~5 us a call, dozens a search)
    from numpy.linalg import _umath_linalg

    def solve_stack(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """np.linalg.solve(a, b) for float stacks a (..., p, p), b (..., p, 1), a regular
        (every matrix here has its ridge): the same kernel, so the same bits."""
        return _umath_linalg.solve(a, b, signature="dd->d")
except ImportError:  # pragma: no cover - a numpy without the private module
    solve_stack = np.linalg.solve


def _solve(meas: Measurement, A: np.ndarray):
    """(x (..., p), residual m - A x (..., nv)) of the least squares of m on the columns A
    (..., nv, p); x the coefficients of the unit measurement (times |tau_ext|: forces)."""
    N = np.swapaxes(A, -1, -2) @ A
    c = np.swapaxes(A, -1, -2) @ meas.m
    lam = RIDGE * meas.scale
    x = solve_stack(N + lam * eye(N.shape[-1]), c[..., None])[..., 0]
    return x, meas.m - (A @ x[..., None])[..., 0]


def fit(meas: Measurement, A: np.ndarray):
    """Least squares of m on the columns A (..., nv, p): (cost (...), x (..., p)). The cost
    is 1 - sqrt(1 - |r|^2) from the residual r itself: c^T x would carry the ridge's bias,
    RIDGE |x|^2, where an exact fit needs large forces."""
    x, r = _solve(meas, A)
    f = np.sum(r * r, axis=-1)
    return 1.0 - np.sqrt(np.clip(1.0 - f, 0.0, 1.0)), x


def residual(meas: Measurement, A: np.ndarray) -> np.ndarray:
    """m - A x (..., nv) of the least-squares fit on the columns A (..., nv, p)."""
    return _solve(meas, A)[1]


def segment_box(robot: RobotModel, k: np.ndarray):
    """(lo, hi) in s of segments k (any shape)."""
    return robot.s_bounds[k], robot.s_bounds[k + 1]


def polish(robot: RobotModel, meas: Measurement, k: np.ndarray, s0: np.ndarray,
           lo: np.ndarray, hi: np.ndarray):
    r"""Levenberg-Marquardt on the pair profile from the pairs s0 (M, 2) on segments k
    (M, 2), all at once, each coordinate kept in its box [lo, hi] (M, 2) (within its
    segment).

    Variable projection: the residual ``r(s1, s2) = m - A (A^T A)^+ A^T m`` (nv,) has the
    force eliminated; its Jacobian in (s1, s2) by central differences, evaluated in the
    same batch as the trial point (a rejected step reuses the last Jacobian). Each seed's
    steps are its own (a batch only shares the numpy calls): the seeds still moving are
    kept packed, and a settled one leaves the batch. Returns (s (M, 2), cost (M,),
    evaluations).
    """
    rows = polish_rows(robot, meas, k, s0, lo, hi, go_on=False)
    return rows.s, rows.cost(), int(rows.evals.sum())


def polish_rows(robot: RobotModel, meas: Measurement, k: np.ndarray, s0: np.ndarray,
            lo: np.ndarray, hi: np.ndarray, go_on: bool) -> Rows:
    """polish's steps on the seeds (k, s0) in their boxes [lo, hi]; with ``go_on``, each
    seed that ends on an end of its segment also starts, as it ends, its continuation on
    the neighbouring segment (Rows.spawn), in the same batch. Returns the rows (seeds
    first, then the continuations in the order they started)."""
    rows = Rows.of(robot, k, s0, lo, hi)
    L, ridge = robot.total_length, RIDGE * meas.scale * eye(4)
    ia, w, sa = np.arange(len(k)), _Seeds.of(robot, meas, k, lo, hi), rows.s.copy()
    r, J = _evaluate_seeds(meas, L, w, sa, ridge)
    fa = np.add.reduce(r * r, axis=1)  # np.sum's kernel: the same bits, one call fewer
    mu, steps = np.full(len(ia), 1e-3), np.zeros(len(ia), dtype=int)
    while len(ia):
        JtJ = np.swapaxes(J, 1, 2) @ J
        g = np.einsum("mnp,mn->mp", J, r)
        damp = mu[:, None, None] * (eye(2) * np.diagonal(JtJ, axis1=1, axis2=2)[:, None, :]
                                    + _TINY_EYE2)
        H = JtJ + damp
        step = -solve_stack(H, g[..., None])[..., 0]
        step, cornered = _bounded(step, g, H, sa, w.lo[:, 0], w.hi[:, 0])
        s_new = np.minimum(np.maximum(sa + step, w.lo[:, 0]), w.hi[:, 0])  # np.clip
        r_new, J_new = _evaluate_seeds(meas, L, w, s_new, ridge)
        f_new = np.add.reduce(r_new * r_new, axis=1)
        steps += 1
        better = f_new < fa
        moved = np.maximum.reduce(np.abs(s_new - sa), axis=1)
        # Settled: a step too small to matter (0.1 um of arc), a gain below 1e-6 of the
        # residual, damping that no longer finds descent, or an exact fit.
        done = better & ((moved < 1e-7) | ((fa - f_new) < 1e-6 * fa))
        sa, r = np.where(better[:, None], s_new, sa), np.where(better[:, None], r_new, r)
        J, fa = np.where(better[:, None, None], J_new, J), np.where(better, f_new, fa)
        mu = np.where(better, mu * 0.3, mu * 10.0)
        done |= (mu > 1e4) | (fa < F_EXACT) | (steps >= LM_STEPS) | cornered
        if not done.any():
            continue
        rows.f[ia] = fa  # an active seed's f: a bound on where it ends (LM only descends)
        ended = ia[done]
        rows.s[ended], rows.evals[ended] = sa[done], 5 + 5 * steps[done]
        keep = ~done
        new = ia[:0]
        if go_on:  # continuations of the seeds that may still be among the N_CONTINUE best
            new = rows.spawn(robot, ended)
            keep &= ~rows.hopeless(ia)
        ia, sa, fa, mu, r, J, w, steps = (ia[keep], sa[keep], fa[keep], mu[keep], r[keep],
                                          J[keep], w.take(keep), steps[keep])
        if len(new):  # continuations: their first evaluation, then they join the batch
            wn = _Seeds.of(robot, meas, rows.k[new], rows.lo[new], rows.hi[new])
            rn, Jn = _evaluate_seeds(meas, L, wn, rows.s[new], ridge)
            ia, sa, fa = (np.concatenate([ia, new]), np.concatenate([sa, rows.s[new]]),
                          np.concatenate([fa, np.add.reduce(rn * rn, axis=1)]))
            mu = np.concatenate([mu, np.full(len(new), 1e-3)])
            r, J, w = np.concatenate([r, rn]), np.concatenate([J, Jn]), w.join(wn)
            steps = np.concatenate([steps, np.zeros(len(new), dtype=int)])
    return rows


def _bounded(step: np.ndarray, g: np.ndarray, H: np.ndarray, s: np.ndarray, lo: np.ndarray,
             hi: np.ndarray):
    """The LM step (m, 2) kept in the boxes [lo, hi] (m, 2) at s (m, 2) (gradient g (m, 2),
    damped normal matrix H (m, 2, 2)). A coordinate on an end of its box whose step leaves
    the box stays there, and the other takes its own damped step -g / H_ii (clipping the
    coupled step instead moved it slowly along the edge, 20 steps a seed). Where both steps
    leave, the gradient decides: a coordinate whose own step leaves too stays; both: the
    seed is settled in its corner. Returns (step, cornered (m,))."""
    at_lo, at_hi = s <= lo, s >= hi
    blocked = (at_lo & (step < 0.0)) | (at_hi & (step > 0.0))
    if not blocked.any():
        return step, blocked[:, 0]
    alone = -g / np.diagonal(H, axis1=1, axis2=2)
    both = blocked[:, :1] & blocked[:, 1:]
    blocked = np.where(both, (at_lo & (alone < 0.0)) | (at_hi & (alone > 0.0)), blocked)
    step = np.where(blocked, 0.0, np.where(blocked[:, ::-1], alone, step))
    return step, blocked[:, 0] & blocked[:, 1]


class Rows:
    """The pairs of one polish run: seeds, then continuations (growing as they start)."""

    def __init__(self, k, s, lo, hi, parent, coord):
        self.k, self.s, self.lo, self.hi = k, s, lo, hi
        self.f = np.ones(len(k))
        self.evals = np.full(len(k), 5)  # the first evaluation (5 points)
        self.parent, self.coord = parent, coord  # -1 for a seed; its seed and coordinate

    @classmethod
    def of(cls, robot: RobotModel, k, s0, lo, hi) -> Rows:
        """Seeds (k, s0) (m, 2) in boxes [lo, hi] (m, 2)."""
        m = len(k)
        return cls(np.array(k, dtype=int).reshape(m, 2),
                   np.clip(np.array(s0, dtype=float), lo, hi).reshape(m, 2),
                   np.asarray(lo, dtype=float).reshape(m, 2),
                   np.asarray(hi, dtype=float).reshape(m, 2),
                   np.full(m, -1), np.full(m, -1))

    def cost(self) -> np.ndarray:
        return 1.0 - np.sqrt(np.clip(1.0 - self.f, 0.0, 1.0))

    def spawn(self, robot: RobotModel, ended: np.ndarray) -> np.ndarray:
        """Start the continuations of the ended seeds (rows ``ended``): for each coordinate
        on an end of its segment, a seed on the neighbouring segment at its near end, the
        other coordinate where the seed ended (the profile's minimum may lie just across:
        the backbone can jump or turn between segments). Returns the new rows."""
        n, add = len(robot.segments), []
        seeds = ended[self.parent[ended] < 0]  # a continuation goes on no further
        if not len(seeds):
            return seeds
        for i in seeds[~self.outranked(seeds)].tolist():
            for c in (0, 1):
                s, lo, hi = self.s[i, c], self.lo[i, c], self.hi[i, c]
                if not (s <= lo + 1e-12 or s >= hi - 1e-12):
                    continue
                step = -1 if s <= lo + 1e-12 else 1
                nk = int(self.k[i, c]) + step
                if 0 <= nk < n:
                    kk, sn = self.k[i].copy(), self.s[i].copy()
                    kk[c] = nk
                    sn[c] = robot.s_bounds[nk + 1] if step < 0 else robot.s_bounds[nk]
                    add.append((kk, sn, i, c))
        if not add:
            return np.zeros(0, dtype=int)
        k2 = np.array([a[0] for a in add])
        lo2, hi2 = segment_box(robot, k2)
        s2 = np.clip(np.array([a[1] for a in add]), lo2, hi2)
        first = len(self.k)
        self.k, self.s = np.concatenate([self.k, k2]), np.concatenate([self.s, s2])
        self.lo, self.hi = np.concatenate([self.lo, lo2]), np.concatenate([self.hi, hi2])
        self.f = np.concatenate([self.f, np.ones(len(add))])
        self.evals = np.concatenate([self.evals, np.full(len(add), 5)])
        self.parent = np.concatenate([self.parent, [a[2] for a in add]])
        self.coord = np.concatenate([self.coord, [a[3] for a in add]])
        return np.arange(first, len(self.k))

    def hopeless(self, rows: np.ndarray) -> np.ndarray:
        """(len(rows),) bool: which of ``rows`` are continuations of a seed that cannot be
        among the N_CONTINUE best: that many other seeds are already sure to end better
        (their f now is a bound on their end; ties go to the lower index, as a stable
        argsort's)."""
        par = self.parent[rows]
        out = np.zeros(len(rows), dtype=bool)
        if (par >= 0).any():
            out[par >= 0] = self.outranked(par[par >= 0])
        return out

    def outranked(self, seeds: np.ndarray) -> np.ndarray:
        """(len(seeds),) bool: which of the ended ``seeds`` are sure to be outside the
        N_CONTINUE best by cost (hopeless)."""
        m = int(np.count_nonzero(self.parent < 0))
        c = self.cost()[:m]
        ci = c[seeds][:, None]
        j = np.arange(m)[None, :]
        sure = (c[None, :] < ci) | ((c[None, :] == ci) & (j < seeds[:, None]))
        return np.count_nonzero(sure & (j != seeds[:, None]), axis=1) >= N_CONTINUE

    def continued(self, best: np.ndarray) -> np.ndarray:
        """The continuation rows of the seeds ``best`` (in that order, then by coordinate):
        what a second polish of _continuations(best) would have run."""
        where = {(int(p), int(c)): i for i, (p, c) in enumerate(zip(self.parent, self.coord,
                                                                     strict=True)) if p >= 0}
        return np.array([where[m, c] for m in best.tolist() for c in (0, 1)
                         if (m, c) in where], dtype=int)


_STEPS = np.array([[0.0, 0.0], [_FD_STEP, 0.0], [-_FD_STEP, 0.0], [0.0, _FD_STEP],
                   [0.0, -_FD_STEP]])


class _Seeds(NamedTuple):
    """What a polish needs of each seed's two segments, gathered once for all its steps
    (two arrays, so that packing the batch when seeds settle costs two gathers)."""

    E: np.ndarray
    """(m, 4, 1, 2, nv) Each segment's rows of the measurement's E (the columns'
    makings): E[:, i] is row i, (m, 1, 2, nv)."""
    box: np.ndarray
    """(m, 4, 1, 2) Per coordinate: s at its segment's start, its segment's length [m], and
    the lower and upper ends of its box in s."""

    @classmethod
    def of(cls, robot: RobotModel, meas: Measurement, k: np.ndarray, lo: np.ndarray,
           hi: np.ndarray) -> _Seeds:
        """The seeds on segments k (m, 2) in the boxes [lo, hi] (m, 2)."""
        E = np.moveaxis(meas.state.E[k], 2, 1)[:, :, None]  # (m, 4, 1, 2, nv)
        box = np.stack([robot.s_bounds[k], robot.lengths[k], lo, hi], axis=1)[:, :, None]
        return cls(np.ascontiguousarray(E), box)

    @property
    def lo(self) -> np.ndarray:
        """(m, 1, 2)"""
        return self.box[:, 2]

    @property
    def hi(self) -> np.ndarray:
        """(m, 1, 2)"""
        return self.box[:, 3]

    def take(self, keep: np.ndarray) -> _Seeds:
        """The seeds where ``keep`` (m,) bool."""
        return _Seeds(self.E[keep], self.box[keep])

    def join(self, other: _Seeds) -> _Seeds:
        """These seeds, then ``other``."""
        return _Seeds(np.concatenate([self.E, other.E]), np.concatenate([self.box, other.box]))


def _evaluate_seeds(meas: Measurement, total_length: float, w: _Seeds, s: np.ndarray,
                    ridge: np.ndarray | None = None):
    """(residual (m, nv), d residual / d (s1, s2) (m, nv, 2)) at pairs s (m, 2) of the seeds
    w, the Jacobian by central differences inside their boxes; one batch. ``ridge``:
    RIDGE * meas.scale * I (4, 4), made once a polish. The same arithmetic as offsets,
    columns, pair_columns and residual (A bit for bit, laid out as theirs, so that the
    products sum in the same order), in fewer numpy calls (written into place)."""
    m, nv = len(s), w.E.shape[-1]
    E, box = w.E, w.box
    sp = np.add(s[:, None, :], _STEPS)  # (m, 5, 2)
    np.minimum(np.maximum(sp, box[:, 2], out=sp), box[:, 3], out=sp)  # np.clip's values
    sp[:, 0] = s
    t = np.subtract(sp, box[:, 0])
    t *= total_length
    np.minimum(np.maximum(t, 0.0, out=t), box[:, 1], out=t)
    t = t[..., None]  # (m, 5, 2, 1) [m] offsets
    A = np.empty((m, 5, nv, 2, 2))  # (m, 5, nv, contact, column): pair_columns' A
    At = A.transpose(0, 1, 3, 2, 4)  # (m, 5, contact, nv, column), a view
    a, b = At[..., 0], At[..., 1]
    np.add(E[:, 0], np.multiply(t, E[:, 3], out=a), out=a)  # a = e0 + t e3
    np.subtract(E[:, 1], np.multiply(t, E[:, 2], out=b), out=b)  # b = e1 - t e2
    A = A.reshape(m, 5, nv, 4)
    AT = np.swapaxes(A, -1, -2)
    N = AT @ A
    N += RIDGE * meas.scale * eye(4) if ridge is None else ridge
    x = solve_stack(N, (AT @ meas.m)[..., None])
    rp = meas.m - (A @ x)[..., 0]  # (m, 5, nv)
    width = np.maximum(sp[:, 1::2, :] - sp[:, 2::2, :], 1e-300)  # (m, 2, 2)
    J = np.empty((m, nv, 2))
    np.divide(np.subtract(rp[:, 1], rp[:, 2], out=J[..., 0]), width[:, 0, 0, None],
              out=J[..., 0])
    np.divide(np.subtract(rp[:, 3], rp[:, 4], out=J[..., 1]), width[:, 1, 1, None],
              out=J[..., 1])
    return rp[:, 0], J


def _evaluate(robot: RobotModel, meas: Measurement, k: np.ndarray, s: np.ndarray,
              lo: np.ndarray, hi: np.ndarray):
    """(residual (m, nv), d residual / d (s1, s2) (m, nv, 2)) at pairs s (m, 2) on segments
    k, the Jacobian by central differences inside the boxes [lo, hi]; one batch."""
    return _evaluate_seeds(meas, robot.total_length, _Seeds.of(robot, meas, k, lo, hi), s)


def jacobian(robot: RobotModel, meas: Measurement, k: np.ndarray, s: np.ndarray,
             lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """d residual / d (s1, s2) (m, nv, 2) at pairs s (m, 2) on segments k, by central
    differences inside the boxes [lo, hi]."""
    return _evaluate(robot, meas, k, s, lo, hi)[1]
