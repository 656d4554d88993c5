"""The friction-cone model's best force on the cone's surface (estimator.cone's inner solve).

Where the least-squares force leaves the cone, the best force lies on its surface,
w = lam (1, mu cos a, mu sin a), and n(a) / sqrt(d(a)), n = e . W, d = W^T H W, is maximised
over the azimuth a of the tangential part. n and d are trigonometric polynomials of degree
1 and 2 in a, so the values at many azimuths of many points are a few small matrix products
(on_surface: N_AZIMUTH samples and the least-squares force's own azimuth, zoom rounds on a
table of N_TABLE azimuths and a parabola's vertex). Where W^T H W nearly vanishes at some
azimuth (a link with few joints) the cosine peaks sharply there, narrower than the zoom's
first round: at those points (NARROW) d's two local minima are found (_least_d2) and
Newton steps on the azimuth (_polish) start from the zoom's answer and from the peak near
each minimum, the better answer kept.
"""

from __future__ import annotations

import numpy as np

N_AZIMUTH = 16  # samples of the tangential part's azimuth on the cone's surface (22.5 deg)
N_TABLE = 4096  # the azimuths the surface search zooms on (0.088 deg apart)
AZIMUTH_ROUNDS = (64, 8, 1)  # steps [table entries] of its zoom rounds, offsets -4..4 each
MAX_STEP = 0.4  # [rad] the largest Newton step on d (_least_d2)
DMIN_STEPS = 3  # Newton steps toward each local minimum of W^T H W (_least_d2)
POLISH_STEPS = 3  # Newton steps of the polish near d's minima (_polish)
NARROW = 0.02  # least / mean d over the samples below which the peak may lie between them
_TABLE_STEP = 2 * np.pi / N_TABLE  # [rad]
# Least W^T H W on the cone's surface, relative to its mean over the azimuth: below it the
# torque of W is rounding, and n / sqrt(d) of two roundings could even exceed 1.
_D_FLOOR = 1e-9
_CHUNK = 1300  # points per matrix product of the surface search (BLAS threads from ~1400)
# Newton's divisions meet d' = 0 or n = 0 at some starts: those iterates are never kept.
_QUIET = np.errstate(divide="ignore", invalid="ignore", over="ignore")
_TURNS = np.array([1.0, 1.0, 2.0])  # Z_n, Z_1, Z_2 turn by a, a, 2 a


def _offset_basis(offsets: np.ndarray) -> np.ndarray:
    """(6, 2 n) (Re, Im) of (Z_n, Z_1, Z_2) -> n - e0 (first n columns) and d - d0 (last n)
    at angles ``offsets`` (n,) [rad] past theirs: Re(Z e^{-i k a}) = Re Z cos ka + Im Z sin ka."""
    c, s, c2, s2 = np.cos(offsets), np.sin(offsets), np.cos(2 * offsets), np.sin(2 * offsets)
    k = len(offsets)
    B = np.zeros((6, 2 * k))
    B[0, :k], B[1, :k] = c, s
    B[2, k:], B[3, k:], B[4, k:], B[5, k:] = c, s, c2, s2
    return B


_COARSE = np.arange(N_AZIMUTH) * (N_TABLE // N_AZIMUTH)  # table entries of the coarse samples
_AZ = _COARSE * _TABLE_STEP  # [rad] the coarse azimuths
_COARSE_BASIS = _offset_basis(_AZ)
_ROUND_BASES = [_offset_basis(step * _TABLE_STEP * np.arange(-4.0, 5.0)) for step in AZIMUTH_ROUNDS]
_TURN = np.exp(-1j * np.arange(N_TABLE)[:, None] * _TABLE_STEP * _TURNS)  # (N_TABLE, 3)
_COS, _SIN = _TURN[:, 0].real.copy(), -_TURN[:, 0].imag  # cos, sin of the table's azimuths
_PREV, _NEXT = np.roll(np.arange(N_AZIMUTH), 1), np.roll(np.arange(N_AZIMUTH), -1)


def on_surface(Vo: np.ndarray, a0: np.ndarray, mu: float):
    r"""Best force on the cone's surface: max over the azimuth a of n(a) / sqrt(d(a)),
    n = e . W, d = W^T H W, W = (1, mu cos a, mu sin a), at M points (Vo (9, M) as _solve's V).

    n and d are trigonometric polynomials of degree 1 and 2 in a:

        n(a) = e0 + Re(Z_n e^{-ia}),   Z_n = mu (e1 + i e2)
        d(a) = A + mu^2 (D + F) / 2 + Re(Z_1 e^{-ia}) + Re(Z_2 e^{-2ia}),
               Z_1 = 2 mu (B + i C),   Z_2 = mu^2 ((D - F) / 2 + i E)

    so turning the Z by a table angle is one complex product per point, and the values at a
    round's offsets one small matrix product. The search maximises n |n| / d (monotone in
    n / sqrt(d) where n > 0): N_AZIMUTH samples and the least-squares force's own azimuth a0
    (M,), zoom rounds of nine around the best on the table of N_TABLE azimuths
    (AZIMUTH_ROUNDS, _zoom) from the best of those, and from another local maximum among the
    samples where there is one; the narrow peaks again by _polish. Returns (cos (M,),
    w (3, M)).

    Where e0 + mu |(e1, e2)| <= 0 (-e in the dual cone) no force of the cone has e . w > 0:
    cos 0 and w 0 there without a search (the search's own answer, about a fifth of the
    points on the realistic mix)."""
    e0, e1, e2 = Vo[6:]
    live = e0 + mu * np.hypot(e1, e2) > 0
    if not live.all():
        r, w = np.zeros(len(a0)), np.zeros((3, len(a0)))
        idx = np.flatnonzero(live)
        if idx.size:
            r[idx], w[:, idx] = on_surface(Vo[:, idx], a0[idx], mu)
        return r, w
    if len(a0) > _CHUNK:  # keeps each matrix product on one thread (BLAS splits big ones)
        parts = [on_surface(Vo[:, i:i + _CHUNK], a0[i:i + _CHUNK], mu)
                 for i in range(0, len(a0), _CHUNK)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts], 1)
    return _search(Vo, a0, mu)


def _search(Vo: np.ndarray, a0: np.ndarray, mu: float):
    """on_surface's search at M <= _CHUNK points where some force of the cone has e.w > 0."""
    Wz = Vo.T @ surface_map(mu)  # (M, 8): Z_n, Z_1, Z_2 as (Re, Im), d0, e0
    d0, n0 = Wz[:, 6:7], Wz[:, 7:8]
    floor = _D_FLOOR * d0[:, 0]
    rows = np.arange(len(a0))
    v = Wz[:, :6] @ _COARSE_BASIS
    n_c, d_c = n0 + v[:, :N_AZIMUTH], np.maximum(d0 + v[:, N_AZIMUTH:], floor[:, None])
    sc = n_c * np.abs(n_c) / d_c
    j = np.argmax(sc, axis=1)
    base, r = _COARSE[j], sc[rows, j]
    i0 = np.rint(a0 * (1 / _TABLE_STEP)).astype(np.intp) & (N_TABLE - 1)
    Z0 = Wz[:, :6].view(complex) * _TURN[i0]
    n, d = n0[:, 0] + Z0[:, 0].real, np.maximum(d0[:, 0] + Z0[:, 1].real + Z0[:, 2].real, floor)
    base = np.where(n * np.abs(n) / d > r, i0, base)
    # Another local maximum among the samples (n > 0): the zoom follows it too.
    peaks = (sc > sc[:, _PREV]) & (sc >= sc[:, _NEXT]) & (sc > 0)
    peaks[rows, j] = False
    two = np.flatnonzero(peaks.any(axis=1))
    # Where d nearly vanishes between the samples the cosine peaks sharply there: a zoom
    # from the least d too, and Newton steps near both of d's minima (_polish).
    dmean = np.abs(d_c.mean(axis=1))
    jd = np.argmin(d_c, axis=1)  # d's least sample, and the parabola's vertex through it
    y0, y1, y2 = d_c[rows, _PREV[jd]], d_c[rows, jd], d_c[rows, _NEXT[jd]]
    low = np.flatnonzero(y1 - (y0 - y2) ** 2 / (8 * np.abs(y0 - 2 * y1 + y2)) < NARROW * dmean)
    extras, bases = [base], [base]
    if two.size:
        extras.append(two)
        bases.append(_COARSE[np.argmax(np.where(peaks[two], sc[two], -np.inf), 1)])
    narrow = low[:0]
    if low.size:
        W8 = np.ascontiguousarray(Wz[low].T)  # (8, m) rows, for the Newton steps
        ad = _least_d2(W8, d_c[low])  # (2, m) d's two local minima (the least first)
        extras.append(low)
        bases.append(np.rint(ad[0] * (1 / _TABLE_STEP)).astype(np.intp) & (N_TABLE - 1))
        narrow = np.flatnonzero(_d_at(W8, ad[0]) < NARROW * dmean[low])
    if len(bases) == 1:
        n, d, c, s = _zoom(Wz, base, floor)
    else:
        idx = np.concatenate([rows, *extras[1:]])
        n, d, c, s = _zoom(Wz[idx], np.concatenate(bases), floor[idx])
        m = len(rows)
        for extra in extras[1:]:  # the better of the zooms
            sl = slice(m, m + extra.size)
            better = n[sl] * np.abs(n[sl]) / d[sl] > n[extra] * np.abs(n[extra]) / d[extra]
            for x in (n, d, c, s):
                x[extra[better]] = x[sl][better]
            m += extra.size
        m = len(rows)
        n, d, c, s = n[:m], d[:m], c[:m], s[:m]
    r, w = _best_force(n, d, c, s, Vo[0], Vo[6], mu)
    if narrow.size:  # the peaks near d's minima, narrower than the zoom's rounds
        idx = low[narrow]
        a_z = np.arctan2(s[idx], c[idx])
        a_n, n_n, d_n = _polish(W8[:, narrow], a_z, ad[:, narrow], floor[idx])
        r_n, w_n = _best_force(n_n, d_n, np.cos(a_n), np.sin(a_n), Vo[0, idx], Vo[6, idx], mu)
        better = r_n > r[idx]
        r[idx[better]] = r_n[better]
        w[:, idx[better]] = w_n[:, better]
    return r, w


def _zoom(Wz: np.ndarray, base: np.ndarray, floor: np.ndarray):
    """The zoom of on_surface from table entries ``base`` (M,) at M points (Wz (M, 8)):
    AZIMUTH_ROUNDS rounds of nine, then the vertex of the parabola through the last round's
    best three, kept where better. Returns (n, d, cos a, sin a) (M,) at the best."""
    Z = Wz[:, :6].view(complex)  # (M, 3)
    d0, n0 = Wz[:, 6:7], Wz[:, 7:8]
    rows = np.arange(len(base))

    def scores(Zf, B):  # (M, n) n |n| / d, n and d at the offsets of B (6, 2 n) past Zf's
        v = Zf @ B  # Zf (M, 6): the Z as (Re, Im), turned
        k = B.shape[1] // 2
        n, d = n0 + v[:, :k], np.maximum(d0 + v[:, k:], floor[:, None])
        return n * np.abs(n) / d, n, d

    for step, B in zip(AZIMUTH_ROUNDS, _ROUND_BASES, strict=True):
        sc, n, d = scores((Z * _TURN[base]).view(float), B)
        j = np.argmax(sc, axis=1)
        base = (base + step * (j - 4)) & (N_TABLE - 1)
    jc = np.minimum(np.maximum(j, 1), 7)
    y0, y1, y2 = sc[rows, jc - 1], sc[rows, jc], sc[rows, jc + 1]
    den = y0 - 2 * y1 + y2
    x = np.where(den < 0, np.minimum(np.maximum(0.5 * (y0 - y2) / den, -1.0), 1.0), 0.0)
    a_v = (base + AZIMUTH_ROUNDS[-1] * (jc - j + x)) * _TABLE_STEP
    c, s = np.cos(a_v), np.sin(a_v)
    P = Wz[:, :6] * np.stack([c, s, c, s, c * c - s * s, 2 * c * s], axis=1)
    n_v, d_v = n0[:, 0] + P[:, 0] + P[:, 1], np.maximum(d0[:, 0] + P[:, 2:].sum(axis=1), floor)
    n, d = n[rows, j], d[rows, j]
    better = n_v * np.abs(n_v) / d_v > n * np.abs(n) / d
    n, d = np.where(better, n_v, n), np.where(better, d_v, d)
    return n, d, np.where(better, c, _COS[base]), np.where(better, s, _SIN[base])


def _best_force(n, d, c, s, A, e0, mu: float):
    """The cosine r (M,) and the force w (3, M) (per unit of the amplitude's scale) of the
    surface force at azimuth (cos, sin) = (c, s) with its n, d (M,), or of the normal force
    (the cone's axis: e0 / sqrt(A)) where that fits better: it is feasible too, so a surface
    search that falls short of it keeps it (the cone model never fits worse than the normal
    one). r is at most 1."""
    r = np.where(n > 0, n / np.sqrt(d), 0.0)
    lam = np.where(n > 0, n / d, 0.0)
    r_axis = np.where((e0 > 0) & (A > 0), e0 / np.sqrt(A), 0.0)
    w = np.empty((3, len(lam)))
    w[0], w[1], w[2] = lam, (mu * c) * lam, (mu * s) * lam
    axis = r_axis > r
    if axis.any():
        w[:, axis] = 0.0
        w[0, axis] = e0[axis] / A[axis]
        r = np.where(axis, r_axis, r)
    return np.minimum(r, 1.0), w


@_QUIET
def _least_d2(W8, d_c):
    """d's two local minima [rad] (2, m) of m points (W8 (8, m) rows as surface_map's columns,
    d_c (m, N_AZIMUTH) d at the samples): DMIN_STEPS Newton steps on d from the least sample
    and from the least other local minimum among the samples (else the opposite azimuth);
    the lower of the two first. d is a trigonometric polynomial of degree 2: two minima at
    most, and the cosine's narrow peaks lie near them."""
    _, _, u, v, x, y, _, _ = W8
    rows = np.arange(d_c.shape[0])
    j1 = np.argmin(d_c, axis=1)
    dl = (d_c < d_c[:, _PREV]) & (d_c <= d_c[:, _NEXT])
    dl[rows, j1] = False
    j2 = np.argmin(np.where(dl, d_c, np.inf), axis=1)
    j2 = np.where(dl[rows, j2], j2, (j1 + N_AZIMUTH // 2) % N_AZIMUTH)
    a = _AZ[np.stack([j1, j2])]
    for _ in range(DMIN_STEPS):
        c, s = np.cos(a), np.sin(a)
        c2, s2 = c * c - s * s, 2 * c * s
        d1 = v * c - u * s + 2 * (y * c2 - x * s2)
        d2 = -(u * c + v * s) - 4 * (x * c2 + y * s2)  # d'' (> 0 near a minimum)
        step = -d1 / np.abs(d2)  # downhill either way
        a = a + np.minimum(np.maximum(step, -MAX_STEP), MAX_STEP)
    swap = _d_at(W8, a[1]) < _d_at(W8, a[0])
    return np.where(swap, a[::-1], a)


def _d_at(W8, a):
    """d at azimuths a (m,) [rad] of _least_d2's points (no floor)."""
    _, _, u, v, x, y, d0, _ = W8
    c, s = np.cos(a), np.sin(a)
    return d0 + u * c + v * s + x * (c * c - s * s) + y * (2 * c * s)


@_QUIET
def _polish(W8, a_z, ad, floor):
    """Newton steps on log n - log d / 2 at m points (W8 (8, m)) from three starts: the
    zoom's azimuth a_z (m,) and, near d's two minima ad (2, m), the peak of n / sqrt(d) with
    n linear and d quadratic there (d = dm + k t^2: t = n' dm / (k n)). Each step at most
    the dip's width sqrt(dm / k) (or t, and at most the zoom's second round), uphill where
    the curvature is not negative; the best azimuth seen is kept. Returns (a, n, d) (m,)."""
    p, q, u, v, x, y, d0, e0 = W8
    c, s = np.cos(ad), np.sin(ad)
    c2, s2 = c * c - s * s, 2 * c * s
    n = e0 + p * c + q * s
    dm = np.maximum(d0 + u * c + v * s + x * c2 + y * s2, floor)
    k = np.maximum(0.5 * (-(u * c + v * s) - 4 * (x * c2 + y * s2)), 1e-300)  # d'' / 2
    cap = 64 * _TABLE_STEP  # the zoom's first round
    t = np.minimum(np.maximum((q * c - p * s) * dm / (k * n), -cap), cap)
    lim = np.minimum(np.maximum(np.sqrt(dm / k), np.abs(t)), cap)
    a = np.concatenate([a_z[None], ad + t])  # (3, m)
    lim = np.concatenate([np.full((1, len(a_z)), cap), lim])
    best_sc, best_a = np.full(a.shape, -np.inf), a
    for i in range(POLISH_STEPS + 1):
        c, s = np.cos(a), np.sin(a)
        c2, s2 = c * c - s * s, 2 * c * s
        nt = p * c + q * s
        n = nt + e0
        g, h = u * c + v * s, x * c2 + y * s2  # d = d0 + g + h, d'' = -(g + 4 h)
        d = np.maximum(d0 + g + h, floor)
        sc = n * np.abs(n) / d
        better = sc > best_sc
        best_sc, best_a = np.where(better, sc, best_sc), np.where(better, a, best_a)
        if i == POLISH_STEPS:
            break
        rn = (q * c - p * s) / n
        rd = (v * c - u * s + 2 * (y * c2 - x * s2)) / d
        g1 = rn - 0.5 * rd
        g2 = 0.5 * ((g + 4 * h) / d + rd * rd) - nt / n - rn * rn
        step = g1 / np.abs(g2)  # Newton's where g2 < 0, else uphill
        a = np.where(better, a + np.minimum(np.maximum(step, -lim), lim), 0.5 * (a + best_a))
    rows = np.arange(len(a_z))
    a = best_a[np.argmax(best_sc, axis=0), rows]
    c, s = np.cos(a), np.sin(a)
    n = e0 + p * c + q * s
    return a, n, np.maximum(_d_at(W8, a), floor)


def _score(Wz, a, floor, derivatives=False, values=False):
    """n |n| / d at azimuths a (..., M) [rad] of _on_surface's M points (Wz (M, 8)); with
    ``derivatives`` also the first and second derivative of log n - log d / 2 in a (where
    n > 0) and n; with ``values`` n and d as well."""
    p, q, u, v, x, y, d0, e0 = Wz.T
    c, s = np.cos(a), np.sin(a)
    c2, s2 = c * c - s * s, 2 * c * s
    pc_qs = p * c + q * s
    n = e0 + pc_qs
    d = np.maximum(d0 + u * c + v * s + x * c2 + y * s2, floor)
    sc = n * np.abs(n) / d
    if values:
        return sc, None, None, n, d
    if not derivatives:
        return sc, None, None, n
    rn = (q * c - p * s) / n
    rd = (v * c - u * s + 2 * (y * c2 - x * s2)) / d
    d2 = -(u * c + v * s) - 4 * (x * c2 + y * s2)
    g1 = rn - 0.5 * rd
    g2 = -pc_qs / n - rn * rn - 0.5 * (d2 / d - rd * rd)
    return sc, g1, g2, n


def surface_map(mu: float, _cache: dict = {}) -> np.ndarray:  # noqa: B006 (a cache)
    """(9, 8) V's rows -> (Re Z_n, Im Z_n, Re Z_1, Im Z_1, Re Z_2, Im Z_2, d0, e0) of
    _on_surface."""
    if mu not in _cache:
        m2 = mu * mu
        L = np.zeros((9, 8))
        L[7, 0], L[8, 1] = mu, mu
        L[1, 2], L[2, 3] = 2 * mu, 2 * mu
        L[3, 4], L[5, 4], L[4, 5] = 0.5 * m2, -0.5 * m2, m2
        L[0, 6], L[3, 6], L[5, 6] = 1.0, 0.5 * m2, 0.5 * m2
        L[6, 7] = 1.0
        _cache[mu] = L
    return _cache[mu]
