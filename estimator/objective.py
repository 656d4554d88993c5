r"""The objective: the angle between measured and predicted joint torques.

For a candidate x = (s, phi) the predicted torque of a unit radial force is
``tau_u = cos(phi) a(t) + sin(phi) b(t)`` with ``a = a_x + t b_y`` and
``b = a_y - t b_x`` (method.md). With the unit measurement ``m = tau_ext / |tau_ext|``

    cost(s, phi) = 1 - (m . tau_u) / |tau_u|        in [0, 2]

Everything is a quadratic form in (cos phi, sin phi) whose coefficients are polynomials of
degree <= 2 in t, built from the 4 x 4 Gram matrix ``H = E E^T`` and the 4-vector ``e = E m``
of each segment (E = rows a_x, a_y, b_x, b_y). The whole search therefore never touches an
n-vector once H and e are known.

Eliminating phi (method.md, "phi can be eliminated"): with ``v = (a.m, b.m)`` and the 2 x 2
Gram matrix G of (a, b), the best cosine over phi at fixed t is

    cos*(t) = sqrt(v^T G^{-1} v),    attained at  w = G^{-1} v  (w = (cos phi, sin phi) |w|)

and the least-squares amplitude is ``f = |tau_ext| |w|``. Where G is singular relative to
its larger eigenvalue (a planar arm, a degenerate pose) the single-direction form along the
principal eigenvector is used; where G is negligible against the largest G of the robot at
this q, the candidate explains nothing and gets the worst cost, 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model import BackboneState
from .results import filled

# det(G) < RANK_TOL * max(G11, G22)^2: G is treated as rank one (method.md).
RANK_TOL = 1e-10
# max(G11, G22) < NOTHING_TOL * scale: the candidate makes no torque at all.
NOTHING_TOL = 1e-10
WORST_COST = 1.0
# profile_cost evaluates at most this many points in Python floats (numpy's per-call cost
# exceeds a few points' arithmetic).
SCALAR_POINTS = 8
_TINY = float(np.finfo(float).tiny)
_count = np.count_nonzero


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Measurement:
    """The pieces of one (q, tau_ext) pair that the search needs."""

    state: BackboneState
    tau_ext: np.ndarray
    """[N m] (nv,) External joint torques."""
    tau_norm: float
    """[N m] |tau_ext|."""
    m: np.ndarray
    """(nv,) tau_ext / |tau_ext|."""
    H: np.ndarray
    """(nseg, 4, 4) Gram matrix of the rows a_x, a_y, b_x, b_y per segment."""
    e: np.ndarray
    """(nseg, 4) Those rows dotted with m."""
    coeffs: np.ndarray
    """(nseg, 3, 5) Polynomial coefficients (powers 1, t, t^2) of va, vb, Gaa, Gab, Gbb."""
    scale: float
    """Largest max(G11, G22) over the backbone: the reference for 'explains nothing'."""

    _rows: dict = field(default_factory=dict, init=False, repr=False)
    """Segment -> coeff_row(segment), filled on first use."""

    def coeff_row(self, k: int) -> list[float]:
        """``coeffs[k]`` flattened as 15 Python floats, index ``5 p + j`` for power p of t and
        piece j (va, vb, Gaa, Gab, Gbb): the scalar hot paths index them (converted on a
        segment's first use: a search touches a few segments)."""
        row = self._rows.get(k)
        if row is None:
            row = self._rows[k] = self.coeffs[k].ravel().tolist()
        return row


def _coefficient_maps() -> tuple[np.ndarray, np.ndarray]:
    """Linear maps from H (flattened 4 x 4) and e (4,) to the (3, 5) polynomial coefficients
    (powers 1, t, t^2) of va, vb, Gaa, Gab, Gbb:

        va  = e0 + t e3                       vb  = e1 - t e2
        Gaa = H00 + 2 t H03 + t^2 H33         Gbb = H11 - 2 t H12 + t^2 H22
        Gab = H01 + t (H13 - H02) - t^2 H23
    """
    mh = np.zeros((4, 4, 3, 5))
    me = np.zeros((4, 3, 5))
    me[0, 0, 0], me[3, 1, 0], me[1, 0, 1], me[2, 1, 1] = 1, 1, 1, -1
    mh[0, 0, 0, 2], mh[0, 3, 1, 2], mh[3, 3, 2, 2] = 1, 2, 1
    mh[0, 1, 0, 3], mh[1, 3, 1, 3], mh[0, 2, 1, 3], mh[2, 3, 2, 3] = 1, 1, -1, -1
    mh[1, 1, 0, 4], mh[1, 2, 1, 4], mh[2, 2, 2, 4] = 1, -2, 1
    return mh.reshape(16, 15), me.reshape(4, 15)


_H_TO_COEFFS, _E_TO_COEFFS = _coefficient_maps()


def measure(state: BackboneState, tau_ext: np.ndarray, lengths: np.ndarray) -> Measurement:
    """Precompute H, e, the polynomial coefficients and the scale. tau_ext must be nonzero."""
    tau_norm = math.sqrt(float(tau_ext.dot(tau_ext)))  # np.linalg.norm's own sum (a dot)
    m = tau_ext / tau_norm
    H, coeffs_H, scale = _gram(state, lengths)
    e = state.E @ m
    coeffs = (coeffs_H + e @ _E_TO_COEFFS).reshape(-1, 3, 5)
    return filled(Measurement, dict(  # every field (_rows too): straight into the instance
        state=state, tau_ext=tau_ext, tau_norm=tau_norm, m=m, H=H, e=e, coeffs=coeffs,
        scale=scale, _rows={}))


def _gram(state: BackboneState, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """What a measurement takes from the state alone, kept on it (the robot hands a repeated
    q's state again, its arrays read-only): H (nseg, 4, 4), H's part of the coefficients
    (nseg, 15) and the scale (the coefficients of Gaa and Gbb are H's alone)."""
    kept = state.__dict__.get("_gram")
    if kept is not None and kept[0] is lengths:
        return kept[1]
    E = state.E
    H = E @ E.transpose(0, 2, 1)
    H.setflags(write=False)
    coeffs_H = H.reshape(-1, 16) @ _H_TO_COEFFS
    # max(Gaa, Gbb) is largest at a segment end (each is a convex quadratic in t).
    L = lengths
    g = coeffs_H[:, 2:15:5] + coeffs_H[:, 4:15:5]  # (nseg, 3) powers of t of Gaa + Gbb
    g0 = g[:, 0]
    gL = g0 + L * g[:, 1] + L * L * g[:, 2]
    gmax = np.maximum(g0, gL)
    out = H, coeffs_H, max(float(gmax[gmax.argmax()]), _TINY)  # .max(), less its call
    state.__dict__["_gram"] = (lengths, out)
    return out


def quadratic_pieces(meas: Measurement, k: np.ndarray, t: np.ndarray):
    """v = (a.m, b.m) and G = [[Gaa, Gab], [Gab, Gbb]] at segment k, offset t [m].

    Returns (va, vb, Gaa, Gab, Gbb), each of the broadcast shape of k and t.
    """
    C = meas.coeffs[k]  # (..., 3, 5)
    t = np.asarray(t)[..., None]
    P = C[..., 0, :] + t * (C[..., 1, :] + t * C[..., 2, :])
    return P[..., 0], P[..., 1], P[..., 2], P[..., 3], P[..., 4]


def grid_pieces(meas: Measurement, design: np.ndarray, rows: tuple[int, int] | None = None):
    """(va, vb, Gaa, Gab, Gbb) at every sample of a fixed grid, as one matrix product.

    ``design`` is (nseg * 3, K): column i holds (1, t_i, t_i^2) in the rows of sample i's
    segment and zeros elsewhere (search.make_grid builds it once per grid); or, with
    ``rows`` (r0, r1), its rows r0 .. r1 - 1 alone (design_rows: every nonzero of the
    columns inside, both ends multiples of ROW_ALIGN or the last row): the same values.
    """
    if rows is None:
        return meas.coeffs.reshape(-1, 5).T @ design
    return meas.coeffs.reshape(-1, 5).T[:, rows[0] : rows[1]] @ design


# The rows of a design that a product may skip come in multiples of this: the left-out
# terms are exact zeros, and with both ends of the rows kept on multiples of 8 every
# nonzero term meets the same place in the product's unrolled sum over rows (OpenBLAS's
# kernels here sum 8 at a time), so the values are the full product's bit for bit (checked
# on lwr7, panda and planar4 at random q and column ranges: tests/test_speed_paths.py, and
# by benchmarks.golden). Another BLAS may sum otherwise: _trim_exact probes the one loaded
# once, and the rows are trimmed only where it gives the full product's values.
ROW_ALIGN = 8
_TRIM_EXACT: list[bool] = []


def _trim_exact() -> bool:
    """Whether this process's matrix product gives a design's row-trimmed product the
    full one's bits: probed once on seeded designs of the grids' shape (3 rows per segment,
    (1, t, t^2) in a sample's rows) at the column ranges and trims the searches use."""
    if not _TRIM_EXACT:
        rng = np.random.default_rng(24)
        ok = True
        for nseg in (4, 7, 21):
            k = np.sort(rng.integers(0, nseg, 400))
            t = rng.uniform(0.0, 0.3, 400)
            design = np.zeros((3 * nseg, 400))
            for p in range(3):
                design[3 * k + p, np.arange(400)] = t**p
            coeffs = rng.normal(0.0, 1.0, (nseg * 3, 5)).T
            for _ in range(8):
                a = int(rng.integers(0, 397))
                b = int(rng.integers(a + 3, 401))
                rows = design_rows(3 * nseg, int(k[a]), int(k[b - 1]) + 1, probe=False)
                if rows is not None:
                    full = coeffs @ design[:, a:b]
                    cut = coeffs[:, rows[0] : rows[1]] @ design[rows[0] : rows[1], a:b]
                    ok = ok and bool(np.array_equal(full, cut))
        _TRIM_EXACT.append(ok)
    return _TRIM_EXACT[0]


def design_rows(nrows: int, k0: int, k1: int, probe: bool = True) -> tuple[int, int] | None:
    """The rows (r0, r1) of a design of ``nrows`` rows that hold segments k0 .. k1 - 1,
    widened to multiples of ROW_ALIGN (r1 at most nrows); None where that is every row, or
    where this process's product would not give the full product's values (_trim_exact;
    ``probe`` False: not asked)."""
    r0 = 3 * k0 // ROW_ALIGN * ROW_ALIGN
    r1 = min(nrows, -(-3 * k1 // ROW_ALIGN) * ROW_ALIGN)
    if (r0 == 0 and r1 == nrows) or (probe and not _trim_exact()):
        return None
    return r0, r1


def profile_on_grid(meas: Measurement, design: np.ndarray, rows: tuple[int, int] | None = None):
    """profile_cost at every sample of a fixed grid (see grid_pieces; ``rows``: the design
    given is those rows of it, design_rows). Returns (cost, valid)."""
    cost, valid, _, _ = _solve_pieces(meas, *grid_pieces(meas, design, rows), want_w=False)
    return cost, valid


def bracket_profile(meas: Measurement, k, lo: np.ndarray, hi: np.ndarray,
                    u: np.ndarray) -> np.ndarray:
    """profile_cost on brackets, one segment per row: k (M,) (array or list), offsets
    lo + (hi - lo) u [m] with lo, hi (M,) and u (Z,) or (M, Z) in [0, 1] -> (M, Z), the
    pieces as one batched product of each segment's coefficients with (1, t, t^2) (the
    offsets written straight into their powers, t^2 as t * t)."""
    powers = np.empty((len(lo), 3, np.shape(u)[-1]))
    powers[:, 0] = 1.0
    T = powers[:, 1]
    np.multiply((hi - lo)[:, None], u, out=T)
    T += lo[:, None]
    np.multiply(T, T, out=powers[:, 2])
    P = meas.coeffs.take(k, axis=0).transpose(0, 2, 1) @ powers  # (M, 5, Z)
    # The pieces as five contiguous (M, Z) blocks (one copy): the elementwise passes below
    # walk strided views of P at about three times the cost.
    return _solve_pieces(meas, *np.ascontiguousarray(P.transpose(1, 0, 2)), want_w=False)[0]


def _solve(meas: Measurement, k: np.ndarray, t: np.ndarray, want_w: bool):
    """The profile's closed form at (segment k, offset t); see _solve_pieces."""
    return _solve_pieces(meas, *quadratic_pieces(meas, k, t), want_w=want_w)


def _solve_pieces(meas: Measurement, va, vb, Gaa, Gab, Gbb, want_w: bool):
    """The profile's closed form from the quadratic pieces, all elementwise (no branches on
    subsets: the search's hot path).

    Regular G: cos^2 = v^T G^-1 v, w = G^-1 v. Rank one relative to G's size (method.md):
    G = lam e e^T, so G^+ v = G v / lam^2 with lam = tr G, and cos^2 = |G v|^2 / (tr G)^3,
    the single-direction form. Returns (cost, valid, w0, w1) with w = None unless want_w.
    """
    gmax = np.maximum(Gaa, Gbb)
    det = Gaa * Gbb
    det -= Gab * Gab
    valid = gmax > NOTHING_TOL * meas.scale
    bound = RANK_TOL * gmax
    bound *= gmax
    regular = det > bound
    # all() as a count (np.count_nonzero: a third of the method's call).
    n_regular = _count(regular)
    all_regular = n_regular == regular.size
    if all_regular and not want_w:  # det > 0 everywhere: nothing to silence
        cost = _full_form(va, vb, Gaa, Gab, Gbb, det)
        if _count(valid) != valid.size:
            cost[~valid] = WORST_COST
        return cost, valid, None, None
    if not want_w and not n_regular and _count(valid) == valid.size:
        # Rank one everywhere (a planar arm), every sample making torque: the
        # single-direction form alone (the general path's operations), tr G >= max(Gaa, Gbb)
        # > 0 leaving no quotient to silence.
        tr = Gaa + Gbb
        g0, g1 = Gaa * va + Gab * vb, Gab * va + Gbb * vb
        cos2 = (g0 * g0 + g1 * g1) / (tr * tr * tr)
        return 1.0 - np.sqrt(np.minimum(np.maximum(cos2, 0.0), 1.0)), valid, None, None
    if not want_w:
        return _mixed_form(va, vb, Gaa, Gab, Gbb, det, valid, regular, n_regular), valid, None, None
    with np.errstate(divide="ignore", invalid="ignore"):
        if all_regular:
            cos2 = (Gbb * va * va - 2.0 * Gab * va * vb + Gaa * vb * vb) / det
        else:
            tr = Gaa + Gbb
            g0, g1 = Gaa * va + Gab * vb, Gab * va + Gbb * vb
            one = (g0 * g0 + g1 * g1) / (tr * tr * tr)
            if n_regular:
                full = (Gbb * va * va - 2.0 * Gab * va * vb + Gaa * vb * vb) / det
                cos2 = np.where(regular, full, one)
            else:
                cos2 = one
        cost = 1.0 - np.sqrt(np.minimum(np.maximum(cos2, 0.0), 1.0))
        cost = np.where(valid, cost, WORST_COST)
        w0 = (Gbb * va - Gab * vb) / det
        w1 = (Gaa * vb - Gab * va) / det
        if not all_regular:
            tr2 = tr * tr
            w0 = np.where(regular, w0, g0 / tr2)
            w1 = np.where(regular, w1, g1 / tr2)
    return cost, valid, w0, w1


def _mixed_form(va, vb, Gaa, Gab, Gbb, det, valid, regular, n_regular: int):
    """The profile's cost where G is regular at some samples only, or some make no torque:
    the full form where regular, the single-direction form elsewhere, WORST_COST where
    invalid (_solve_pieces' general path, the same values: each form's operations in its
    order, elementwise), in place. The single-direction form is computed only on the
    stretch from the first to the last sample that is not regular (on a spatial arm the
    links near the base; everywhere on a planar one), the full form only where some
    sample is regular; the quotients silenced where a sample makes no torque (0 / 0)."""
    n = regular.size
    with np.errstate(divide="ignore", invalid="ignore"):
        if n_regular:
            cos2 = _full_cos2(va, vb, Gaa, Gab, Gbb, det)
            irregular = ~regular
            if _count(irregular & valid):
                nz = irregular.nonzero()[0]
                a, b = int(nz[0]), int(nz[-1]) + 1
                one = _one_cos2(va[a:b], vb[a:b], Gaa[a:b], Gab[a:b], Gbb[a:b])
                np.copyto(cos2[a:b], one, where=irregular[a:b])
        else:
            cos2 = _one_cos2(va, vb, Gaa, Gab, Gbb)
        np.maximum(cos2, 0.0, out=cos2)
        np.minimum(cos2, 1.0, out=cos2)
        np.sqrt(cos2, out=cos2)
    cost = np.subtract(1.0, cos2, out=cos2)
    if _count(valid) != n:
        cost[~valid] = WORST_COST
    return cost


def _one_cos2(va, vb, Gaa, Gab, Gbb):
    """(g0 g0 + g1 g1) / (tr tr tr), g = G v, tr = Gaa + Gbb: the single-direction form's
    cos^2 in its order of operations, in place (new arrays only)."""
    g0 = Gaa * va
    x = Gab * vb
    g0 += x  # g0 = Gaa va + Gab vb
    g1 = Gab * va
    np.multiply(Gbb, vb, out=x)
    g1 += x  # g1 = Gab va + Gbb vb
    g0 *= g0
    g1 *= g1
    g0 += g1
    tr = Gaa + Gbb
    np.multiply(tr, tr, out=g1)
    g1 *= tr
    g0 /= g1
    return g0


def _full_cos2(va, vb, Gaa, Gab, Gbb, det):
    """(Gbb va va - 2 Gab va vb + Gaa vb vb) / det in that order, in place (a new array)."""
    cos2 = Gbb * va
    cos2 *= va
    x = 2.0 * Gab
    x *= va
    x *= vb
    cos2 -= x
    np.multiply(Gaa, vb, out=x)
    x *= vb
    cos2 += x
    cos2 /= det
    return cos2


def _full_form(va, vb, Gaa, Gab, Gbb, det):
    """1 - sqrt(v^T G^-1 v), clipped to [0, 1]: the profile's cost where G is regular."""
    # In place, in the order of (Gbb va va - 2 Gab va vb + Gaa vb vb) / det: the same
    # values, a third of the temporaries.
    cos2 = _full_cos2(va, vb, Gaa, Gab, Gbb, det)
    np.maximum(cos2, 0.0, out=cos2)
    np.minimum(cos2, 1.0, out=cos2)
    np.sqrt(cos2, out=cos2)
    return np.subtract(1.0, cos2, out=cos2)


def best_over_phi(meas: Measurement, k: np.ndarray, t: np.ndarray):
    """Profile: the best cost over phi at each (segment k, offset t), phi eliminated exactly.

    Returns:
        cost: (K,) 1 - cos*(t), in [0, 1].
        phi: (K,) [rad] the direction that attains it.
        amplitude: (K,) [N] least-squares force amplitude along u(phi), >= 0.
        valid: (K,) bool, False where the candidate makes no torque at all.
    """
    cost, valid, w0, w1 = _solve(meas, k, t, want_w=True)
    phi = np.where(valid, np.arctan2(w1, w0), 0.0)
    amplitude = np.where(valid, meas.tau_norm * np.hypot(w0, w1), 0.0)
    return cost, phi, amplitude, valid


def profile_cost(meas: Measurement, k: np.ndarray, t: np.ndarray):
    """The profile's cost alone (no phi, no amplitude): the search's inner loop.

    Same values as ``best_over_phi(...)[0]``. Returns (cost, valid).
    """
    if (type(k) is np.ndarray and type(t) is np.ndarray and k.ndim == 1
            and k.shape == t.shape and len(k) <= SCALAR_POINTS):
        cost, valid = [], []
        for kk, tt in zip(k.tolist(), t.tolist(), strict=True):
            c = _cost_scalar(meas, kk, tt)
            cost.append(WORST_COST if c is None else c)
            valid.append(c is not None)
        return np.array(cost, dtype=float), np.array(valid, dtype=bool)
    cost, valid, _, _ = _solve(meas, k, t, want_w=False)
    return cost, valid


def pieces_at(meas: Measurement, k: int, t: float) -> tuple[float, float, float, float, float]:
    """(va, vb, Gaa, Gab, Gbb) at offset t [m] of segment k in Python floats: the
    coefficients' polynomials in t as quadratic_pieces evaluates them (the scalar paths)."""
    c = meas.coeff_row(k)
    return (c[0] + t * (c[5] + t * c[10]), c[1] + t * (c[6] + t * c[11]),
            c[2] + t * (c[7] + t * c[12]), c[3] + t * (c[8] + t * c[13]),
            c[4] + t * (c[9] + t * c[14]))


def _cost_scalar(meas: Measurement, k: int, t: float) -> float | None:
    """profile_cost at one point in Python floats: _solve_pieces' operations in its order
    (IEEE arithmetic: the same value), at a fraction of numpy's per-call cost. None where
    the point makes no torque."""
    va, vb, Gaa, Gab, Gbb = pieces_at(meas, k, t)
    gmax = Gaa if Gaa > Gbb else Gbb
    if not gmax > NOTHING_TOL * meas.scale:
        return None
    det = Gaa * Gbb - Gab * Gab
    if det > RANK_TOL * gmax * gmax:
        cos2 = (Gbb * va * va - 2.0 * Gab * va * vb + Gaa * vb * vb) / det
    else:  # rank one: the single-direction form
        tr = Gaa + Gbb
        g0, g1 = Gaa * va + Gab * vb, Gab * va + Gbb * vb
        cos2 = (g0 * g0 + g1 * g1) / (tr * tr * tr)
    # min(max(cos2, 0.0), 1.0) as comparisons (the builtins' results, nan included)
    cos2 = 0.0 if 0.0 > cos2 else cos2
    return 1.0 - math.sqrt(1.0 if 1.0 < cos2 else cos2)


scalar_cost = _cost_scalar
"""profile_cost at one point (segment k, offset t [m]) in Python floats, None where it makes
no torque: the scalar paths' (the tracker's watched minima)."""


def cost_at(meas: Measurement, k: np.ndarray, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """cost(s, phi) = 1 - cos(angle(tau_ext, tau_u)) at given (k, t, phi), broadcasting.

    Candidates that make no torque get the worst value, 1 (method.md).
    """
    va, vb, Gaa, Gab, Gbb = quadratic_pieces(meas, k, t)
    c, s = np.cos(phi), np.sin(phi)
    num = c * va + s * vb
    norm2 = c * c * Gaa + 2 * c * s * Gab + s * s * Gbb
    ok = norm2 > NOTHING_TOL * meas.scale
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = np.where(ok, num / np.sqrt(np.where(ok, norm2, 1.0)), 0.0)
    return np.where(ok, 1.0 - np.clip(cos, -1.0, 1.0), WORST_COST)


def cost_and_gradient(
    meas: Measurement, k: int, t: float, phi: float, total_length: float
) -> tuple[float, np.ndarray]:
    r"""cost(s, phi) and its gradient d cost / d (s, phi) at one point.

    ``d cos / d tau = (m - cos tau_hat) / |tau|``; ``d tau / d t = cos(phi) b_y - sin(phi) b_x``,
    ``d tau / d phi = -sin(phi) a + cos(phi) b``; ``d t / d s = total_length`` inside a segment.
    Uses only H and e: every n-dimensional product is a 4-dimensional one.
    """
    H, e = meas.H[k], meas.e[k]
    c, s = np.cos(phi), np.sin(phi)
    # tau_u = P @ rows, with rows = (a_x, a_y, b_x, b_y): coefficients P, dP/dt, dP/dphi.
    P = np.array([c, s, -t * s, t * c])
    P_t = np.array([0.0, 0.0, -s, c])
    P_phi = np.array([-s, c, -t * c, -t * s])
    norm2 = P @ H @ P
    if norm2 <= NOTHING_TOL * meas.scale:
        return WORST_COST, np.zeros(2)
    norm = np.sqrt(norm2)
    num = P @ e
    cos = num / norm
    # d cos = (m . dtau)/|tau| - cos (tau . dtau)/|tau|^2
    d_t = (P_t @ e) / norm - cos * (P @ H @ P_t) / norm2
    d_phi = (P_phi @ e) / norm - cos * (P @ H @ P_phi) / norm2
    return float(1.0 - cos), -np.array([d_t * total_length, d_phi])


def predicted_torque(state: BackboneState, k: int, t: float, phi: float, amplitude: float):
    """[N m] (nv,) Joint torques of a radial force of the given amplitude at (k, t, phi)."""
    c, s = math.cos(phi), math.sin(phi)  # Python floats: numpy's values, without its calls
    P = np.array([c, s, -t * s, t * c])
    return amplitude * (P @ state.E[k])
