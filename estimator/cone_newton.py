r"""Newton steps on the friction-cone model's fit with closed-form derivatives (estimator.cone).

At a surface point x = (t, phi) the cone model's best cosine c satisfies

    c^2 = max_w F(x, w),   F = 2 e(x) . w - w^T H(x) w,   w in the cone,

(the best w is the least-squares H^-1 e where that lies in the cone, otherwise on the cone's
surface w = lam (1, mu cos a, mu sin a)), so the fit's minimum over (t, phi) is the maximum
of F over (t, phi, w) jointly. H and e are polynomials of degree <= 2 in t and quadratic
forms in (1, cos phi, sin phi) (the (3, 9, 6) table of estimator.cone), so F's gradient and
Hessian in (t, phi, y), y = w (inside the cone) or y = (lam, a) (on its surface), are closed
forms: newton_polish takes Newton steps from each point, its regime read afresh at every
step (inside where its least-squares force lies in the cone), the least-squares force, or
the surface's azimuth (AZ_STEPS Newton steps from the last) and lam, solved at the step's x
(their gradient is then about zero and the step in x the Newton step on c^2 itself, the
Schur complement of the inner variables). Where H is ill-conditioned (a link with few
joints: H singular, the force's null direction free) the steps are on the function the
exact solve evaluates, H + rho I (cone._solve's ridge), its least squares by pivoted
elimination (the cofactors' rounding there is ~1e-12 in c^2, more than the gains left),
down to GAIN_ILL; a fit exact but for the ridge's own cost stops there. On a segment's end
a step that points out goes along the end. A point whose Hessian no ridge makes negative
definite stops; the caller evaluates the end points exactly (cone._solve) and keeps the
better of start and end.

The polish has one or two points: its arithmetic is on Python floats, point by point (a
numpy call on arrays of two costs more than the dozen float operations it does), the table
products alone in numpy (table_derivatives).
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

NEWTON_ITERS = 16  # Newton steps of the polish at most (one ~50 us, a stencil round ~0.4 ms)
MAX_DT = 0.03  # [m] the longest step in t (ten of the cone grid's spacings)
MAX_DPHI = 0.5  # [rad] the longest step in phi
MAX_DA = 0.4  # [rad] the longest step in the surface azimuth a
AZ_STEPS = 3  # Newton steps on the azimuth alone at every point of the polish
GAIN = 1e-14  # predicted gain in c^2 (about twice that in cost) below which a point is done
# ... and where H is ill-conditioned: there the caller's exact solve (cone._solve, its
# cofactors of H + rho I) rounds c^2 to ~1e-12 (its cost jitters by 5e-13 along steps of
# 2e-7 on lwr7's link3 at 20 dB), so a smaller gain is invisible to it.
GAIN_ILL = 1e-12
REGULARIZE = (0.0, 1e-6, 1e-4, 1e-2, 0.1, 1.0, 10.0)  # ridges on the scaled -Hessian, in turn
# rho = RIDGE tr H on H's diagonal: a rank-deficient H (too few joints) stays solvable; the
# function cone._solve evaluates everywhere and the polish steps on where H is ill-conditioned.
RIDGE = 1e-12
# A cost at or below this many times the ridge's own cost of an exact fit (cone._ridge_floor)
# is an exact fit (the mix's bests 1.00-1.05 times it, true points up to 1.1: tests/test_cone):
# the profile does not refine its phi, nor polish_2d run its stencils, nor Newton step on,
# which would only move it along a flat valley of exact fits for a gain below the rounding.
EXACT_RIDGE = 2.0
_ILL = 1e-6  # det(H) / (H00 H11 H22) below which H is ill-conditioned (solved with the ridge)


def table_derivatives(Tk: np.ndarray, t: float, phi: float):
    """(6, 9) nested lists: (H00, H01, H02, H11, H12, H22, e0, e1, e2) at (t [m], phi [rad])
    of one segment's table Tk (3 [powers of t], 9, 6 [basis 1, c, s, c^2, cs, s^2]) and
    their derivatives d/dt, d/dphi, d2/dt2, d2/dt dphi, d2/dphi2."""
    c, s = math.cos(phi), math.sin(phi)
    cc, cs, ss = c * c, c * s, s * s
    B = np.array([[1.0, 0.0, 0.0], [c, -s, -c], [s, c, -s], [cc, -2 * cs, 2 * (ss - cc)],
                  [cs, cc - ss, -4 * cs], [ss, 2 * cs, 2 * (cc - ss)]])
    P = Tk @ B  # (3, 9, 3): powers of t x entries x (value, d/dphi, d2/dphi2)
    Q = P[0] + t * (P[1] + t * P[2])
    R = P[1] + 2 * t * P[2]
    return np.stack([Q[:, 0], R[:, 0], Q[:, 1], 2 * P[2, :, 0], R[:, 1], Q[:, 2]]).tolist()


def _quad(V, w):
    """2 e . w - w^T H w of V (9 numbers, as table_derivatives' rows) and w (3)."""
    A, B, C, D, E, F, e0, e1, e2 = V
    w0, w1, w2 = w
    return (2 * (e0 * w0 + e1 * w1 + e2 * w2)
            - (A * w0 * w0 + D * w1 * w1 + F * w2 * w2
               + 2 * (B * w0 * w1 + C * w0 * w2 + E * w1 * w2)))


def _hv(V, v):
    """H v (3) of V (9) and v (3)."""
    A, B, C, D, E, F = V[:6]
    return [A * v[0] + B * v[1] + C * v[2], B * v[0] + D * v[1] + E * v[2],
            C * v[0] + E * v[1] + F * v[2]]


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _dirs(a: float, mu: float):
    """W = (1, mu cos a, mu sin a) and its first and second derivatives in a."""
    c, s = mu * math.cos(a), mu * math.sin(a)
    return [1.0, c, s], [0.0, -s, c], [0.0, -c, -s]


def _pivoted_solve(V):
    """H^-1 e of V (9) by symmetric Gaussian elimination, the largest remaining diagonal the
    pivot each time (backward stable where H is nearly singular, unlike the cofactors), or
    None where a pivot is not positive."""
    A, B, C, D, E, F, e0, e1, e2 = V
    M = [[A, B, C, e0], [B, D, E, e1], [C, E, F, e2]]
    order = []
    left = [0, 1, 2]
    while left:
        p = max(left, key=lambda i: M[i][i])
        piv = M[p][p]
        if not piv > 0:
            return None
        left.remove(p)
        order.append(p)
        for i in left:
            r = M[i][p] / piv
            Mi, Mp = M[i], M[p]
            for j in range(4):
                Mi[j] -= r * Mp[j]
    w = [0.0, 0.0, 0.0]
    for n, p in enumerate(reversed(order)):
        Mp = M[p]
        acc = Mp[3]
        for q in order[len(order) - n:]:
            acc -= Mp[q] * w[q]
        w[p] = acc / Mp[p]
    return w


def _inner(V, a: float, mu: float, ridged: bool = False):
    """At one point (V (9)): (w, inside, ill, a, lam): the least-squares force w where it lies
    in the cone (inside True); otherwise the best surface force near azimuth a (AZ_STEPS
    Newton steps on its cosine n / sqrt(d) from a), w = lam W(a), lam = n / d. ill: H is
    ill-conditioned (det(H) <= _ILL H00 H11 H22), w None. ``ridged``: V's H carries the
    ridge (_ridged), w solved by _pivoted_solve (ill only where a pivot is not positive)."""
    A, B, C, D, E, F, e0, e1, e2 = V
    c00, c01, c02 = D * F - E * E, C * E - B * F, B * E - C * D
    c11, c12, c22 = A * F - C * C, B * C - A * E, A * D - B * B
    det = A * c00 + B * c01 + C * c02
    if ridged:
        w = _pivoted_solve(V)
        if w is None:
            return None, False, True, a, 0.0
    elif not det > _ILL * A * D * F:
        return None, False, True, a, 0.0
    else:
        w = [(c00 * e0 + c01 * e1 + c02 * e2) / det, (c01 * e0 + c11 * e1 + c12 * e2) / det,
             (c02 * e0 + c12 * e1 + c22 * e2) / det]
    if w[0] > 0 and w[1] * w[1] + w[2] * w[2] <= mu * mu * w[0] * w[0]:
        return w, True, False, a, 0.0
    e = V[6:]
    for _ in range(AZ_STEPS):  # Newton steps on log n - log d / 2 in a (from the last a)
        W, W1, W2 = _dirs(a, mu)
        HW = _hv(V, W)
        n, n1, n2, d = _dot(e, W), _dot(e, W1), _dot(e, W2), _dot(W, HW)
        if not (n > 0 and d > 0):
            break
        d1 = 2 * _dot(W1, HW)
        d2 = 2 * (_dot(W2, HW) + _dot(W1, _hv(V, W1)))
        f1 = n1 / n - 0.5 * d1 / d
        f2 = n2 / n - (n1 / n) ** 2 - 0.5 * (d2 / d - (d1 / d) ** 2)
        step = -f1 / f2 if f2 < 0 else math.copysign(0.25 * MAX_DA, f1)
        a += min(max(step, -MAX_DA), MAX_DA)
    W = _dirs(a, mu)[0]
    n, d = _dot(e, W), _dot(W, _hv(V, W))
    lam = n / d if n > 0 and d > 0 else 0.0
    return [lam * W[0], lam * W[1], lam * W[2]], False, False, a, lam


def joint_derivatives(D6, w, surface: bool, lam: float, a: float, mu: float, free_t=True):
    """F = 2 e.w - w^T H w, its gradient g and Hessian G (lists) in (t, phi, y) at one
    point: D6 from table_derivatives, w (3) the force; y = w where not ``surface``,
    y = (lam, a) with w = lam (1, mu cos a, mu sin a) where it is. ``free_t`` False: t is
    left out (the variables (phi, y))."""
    V, Vt, Vp, Vtt, Vtp, Vpp = D6
    e, et, ep = V[6:], Vt[6:], Vp[6:]
    Hw = _hv(V, w)
    Fw = [2 * (e[i] - Hw[i]) for i in range(3)]
    Htw, Hpw = _hv(Vt, w), _hv(Vp, w)
    Fxw = [[2 * (et[i] - Htw[i]) for i in range(3)], [2 * (ep[i] - Hpw[i]) for i in range(3)]]
    gx = [_quad(Vt, w), _quad(Vp, w)]
    Gxx = [[_quad(Vtt, w), _quad(Vtp, w)], [_quad(Vtp, w), _quad(Vpp, w)]]
    if not surface:  # y = w: J = I
        gy = Fw
        Gyy = [[-2 * x for x in row] for row in (_hv(V, [1.0, 0, 0]), _hv(V, [0, 1.0, 0]),
                                                  _hv(V, [0, 0, 1.0]))]
        Gxy = Fxw
    else:  # y = (lam, a): dw/dy = [W, lam W1]
        W, W1, W2 = _dirs(a, mu)
        HW, HW1 = _hv(V, W), _hv(V, W1)
        fw1 = _dot(Fw, W1)
        gy = [_dot(Fw, W), lam * fw1]
        Gyy = [[-2 * _dot(W, HW), -2 * lam * _dot(W1, HW) + fw1],
               [0.0, -2 * lam * lam * _dot(W1, HW1) + lam * _dot(Fw, W2)]]
        Gyy[1][0] = Gyy[0][1]
        Gxy = [[_dot(row, W), lam * _dot(row, W1)] for row in Fxw]
    x0 = 0 if free_t else 1
    g = gx[x0:] + list(gy)
    G = [Gxx[i][x0:] + list(Gxy[i]) for i in range(x0, 2)]
    G += [[Gxy[i][j] for i in range(x0, 2)] + list(Gyy[j]) for j in range(len(gy))]
    return _quad(V, w), g, G


def _newton_direction(g, G, fits):
    """The Newton step -G^-1 g of a maximum (Cholesky of -G, diagonally scaled), or where
    -G is not positive definite (a saddle, a valley's floor) the least ridge of REGULARIZE
    on the scaled diagonal that makes it so and whose step ``fits`` (a bool of the step: a
    ridge barely above the least eigenvalue's size gives a step of any length); the last
    ridge's step where none fits. Returns (step, ridge), (None, None) where no ridge makes
    -G positive definite."""
    n = len(g)
    sc = [1.0 / math.sqrt(abs(G[i][i])) if G[i][i] != 0 else 0.0 for i in range(n)]
    if 0.0 in sc:
        return None, None
    M = [[-G[i][j] * sc[i] * sc[j] for j in range(n)] for i in range(n)]
    b = [g[i] * sc[i] for i in range(n)]
    found = None, None
    for ridge in REGULARIZE:
        z = _cholesky_solve([[M[i][j] + (ridge if i == j else 0.0) for j in range(n)]
                             for i in range(n)], b)
        if z is not None:
            found = [z[i] * sc[i] for i in range(n)], ridge
            if ridge == 0.0 or fits(found[0]):
                return found
    return found


def _cholesky_solve(M, b):
    """M^-1 b (M symmetric (n, n) lists) by Cholesky, or None where M is not positive
    definite (a pivot <= 1e-12: M's diagonal is about 1)."""
    # The sums accumulated from 0 left to right in plain loops: the values of sum() over a
    # generator (CPython 3.11 adds floats in order), at half the cost.
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        Li = L[i]
        for j in range(i + 1):
            Lj = L[j]
            acc = 0
            for k in range(j):
                acc += Li[k] * Lj[k]
            x = M[i][j] - acc
            if i == j:
                if not x > 1e-12:
                    return None
                Li[i] = math.sqrt(x)
            else:
                Li[j] = x / Lj[j]
    y = [0.0] * n
    for i in range(n):
        Li, acc = L[i], 0
        for k in range(i):
            acc += Li[k] * y[k]
        y[i] = (b[i] - acc) / Li[i]
    z = [0.0] * n
    for i in reversed(range(n)):
        acc = 0
        for k in range(i + 1, n):
            acc += L[k][i] * z[k]
        z[i] = (y[i] - acc) / L[i][i]
    return z


def newton_polish(table: np.ndarray, k: np.ndarray, t: np.ndarray, phi: np.ndarray,
                  a: np.ndarray, L: np.ndarray, mu: float, iters=NEWTON_ITERS):
    """Newton steps on F (module docstring) from M points (segment k, offset t [m], normal
    angle phi [rad], surface azimuth a [rad] of their best force where on the surface; all
    (M,)), t kept in [0, L] (M,) [m] (on an end, along it while the gradient in t points
    out of the segment, or the step does). A step that lowers c^2 is halved
    (the point goes back half way): across the boundary between inside and surface c^2 is
    smooth once, not twice.
    Returns (t, phi, converged) (M,): where each point stopped (the caller evaluates them
    exactly) and whether its predicted gain in c^2 fell below GAIN (GAIN_ILL where H is
    ill-conditioned; False: an exact fit but for the ridge, a step halved to nothing, a
    Hessian not negative definite, no surface force, or ``iters`` steps)."""
    out_t, out_p = t.astype(float), phi.astype(float)
    conv = np.zeros(len(t), bool)
    for m in range(len(t)):
        out_t[m], out_p[m], conv[m] = _polish_one(
            table[:, :, int(k[m])], float(t[m]), float(phi[m]), float(a[m]), float(L[m]), mu,
            iters)
    return out_t, out_p, conv


def _fits(on_end: bool, inside: bool, w, lam: float, step) -> bool:
    """Whether a step of _polish_one (its variables: t unless ``on_end``, phi, then w
    inside the cone or (lam, a) on its surface) stays within the longest steps and changes
    the force by at most its own size."""
    x = step if on_end else step[1:]
    if abs(x[0]) > MAX_DPHI or (not on_end and abs(step[0]) > MAX_DT):
        return False
    if inside:
        return math.sqrt(x[1] ** 2 + x[2] ** 2 + x[3] ** 2) <= math.sqrt(_dot(w, w))
    return abs(x[1]) <= lam and abs(x[2]) <= MAX_DA


def _ridged(D6, a: float, mu: float):
    """At a point whose H is ill-conditioned (a link with few joints: H is singular, the
    force's null direction free): D6 with cone._solve's ridge rho = RIDGE tr H on H's
    diagonal (the function the exact solve evaluates, smooth in (t, phi); its w-block of
    the Hessian then ~rho, which _newton_direction's ridges handle) and _inner's answer
    for it. Returns (D6, (w, inside, ill, a, lam), exact): ``exact`` where the fit is
    exact but for the ridge's own cost (1 - c^2 <= EXACT_RIDGE rho |w|^2: cone's
    _ridge_floor), which moving only moves along its valley."""
    V = list(D6[0])
    rho = RIDGE * (V[0] + V[3] + V[5]) + 1e-300
    V[0], V[3], V[5] = V[0] + rho, V[3] + rho, V[5] + rho
    inner = _inner(V, a, mu, ridged=True)
    w = inner[0]
    exact = w is not None and 1.0 - _quad(V, w) <= EXACT_RIDGE * rho * _dot(w, w)
    return [V, *D6[1:]], inner, exact


def _polish_one(Tk, t: float, phi: float, a: float, L: float, mu: float, iters: int):
    """newton_polish at one point (its segment's table Tk (3, 9, 6)): (t, phi, converged)."""
    on_end = False
    F_old, back = -math.inf, (0.0, 0.0, 0.0)
    for _ in range(iters):
        D6 = table_derivatives(Tk, t, phi)
        w, inside, ill, a_s, lam = _inner(D6[0], a, mu)
        gain = GAIN_ILL if ill else GAIN
        if ill:  # H + rho I, as the exact solve; an exact fit (but the ridge) stops there
            D6, (w, inside, ill, a_s, lam), exact = _ridged(D6, a, mu)
            if exact:
                return t, phi, False
        if ill or not (inside or lam > 0):
            return t, phi, False
        if not inside:
            a = a_s
        F, g, G = joint_derivatives(D6, w, not inside, lam, a, mu)
        # On an end, along it while the fit would gain past it (the gradient in t points
        # out); free again where it points back in (the best along the end is no minimum).
        # (A step halved back from an end leaves it.)
        on_end = on_end and ((t >= L and g[0] > 0) or (t <= 0.0 and g[0] < 0))
        if on_end:
            g, G = g[1:], [row[1:] for row in G[1:]]
        if F < F_old:  # back half way; a point halved to nothing stops
            back = tuple(0.5 * x for x in back)
            t, phi, a = t - back[0], phi - back[1], a - back[2]
            if max(abs(back[0]) / MAX_DT, abs(back[1]) / MAX_DPHI) < 1e-4:
                return t, phi, False
            continue
        F_old = F
        step, ridge = _newton_direction(g, G, partial(_fits, on_end, inside, w, lam))
        if (step is not None and not on_end
                and ((t >= L and step[0] > 0) or (t <= 0.0 and step[0] < 0))):
            # On an end with the step pointing out of the segment (the gradient may point
            # in: a valley slanted across the end): the step along the end instead.
            on_end, g, G = True, g[1:], [row[1:] for row in G[1:]]
            step, ridge = _newton_direction(g, G, partial(_fits, on_end, inside, w, lam))
        if step is None or not all(map(math.isfinite, step)):
            return t, phi, False
        if 0.5 * sum(gi * si for gi, si in zip(g, step, strict=True)) < gain:
            return t, phi, True
        dt, step = (step[0], step[1:]) if not on_end else (0.0, step)
        dp, da = step[0], (step[2] if not inside else 0.0)
        # The whole step scaled down to the longest steps (its direction kept), and to the
        # segment's end where it crosses one (from there on, along that end).
        ratio = max(abs(dt) / MAX_DT, abs(dp) / MAX_DPHI, abs(da) / MAX_DA, 1.0)
        dt, dp, da = dt / ratio, dp / ratio, da / ratio
        t_new = min(max(t + dt, 0.0), L)
        if t_new != t + dt:
            frac = (t_new - t) / dt
            dp, da, on_end = dp * frac, da * frac, True
        if inside:  # a surface point's azimuth would start at the least-squares force's
            a_new = math.atan2(w[2], w[1])
        else:
            a_new = a + da
        back = (t_new - t, dp, a_new - a)
        t, phi, a = t_new, phi + dp, a_new
    return t, phi, False
