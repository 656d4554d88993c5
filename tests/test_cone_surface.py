"""The best force on the friction cone's surface (estimator.cone_surface.on_surface) against
answers from independent paths: the Lagrange dual of the convex problem, a dense scan of the
boundary angle, and closed forms of two degenerate cases (no force of the cone helps; a link
whose torque sees only the tangential force)."""

import numpy as np

from estimator import cone_surface

MU = 0.5
J = np.array([-MU * MU, 1.0, 1.0])  # the cone: w^T diag(J) w <= 0, w0 >= 0


def _pack(H, e):
    """Vo (9, M) in _solve's order from H (M, 3, 3), e (M, 3)."""
    return np.stack([H[:, 0, 0], H[:, 0, 1], H[:, 0, 2], H[:, 1, 1], H[:, 1, 2], H[:, 2, 2],
                     e[:, 0], e[:, 1], e[:, 2]])


def _solve(H, e):
    Vo = _pack(H, e)
    a0 = np.arctan2(*np.linalg.solve(H, e[..., None])[:, [2, 1], 0].T)
    with np.errstate(all="ignore"):
        return cone_surface.on_surface(Vo, a0, MU)


def _scan(H, e, n_az=100_000):
    """The best cosine over n_az boundary angles and the normal force, (M,)."""
    a = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    W = np.stack([np.ones_like(a), MU * np.cos(a), MU * np.sin(a)])  # (3, n_az)
    n = e @ W
    d = np.einsum("ia,mij,ja->ma", W, H, W)
    scan = np.where(n > 0, n / np.sqrt(d), 0.0).max(axis=1)
    return np.maximum(scan, np.where(e[:, 0] > 0, e[:, 0] / np.sqrt(H[:, 0, 0]), 0.0))


def _outside(rng, m, cond):
    """m random (H, e) = (R^T R, R^T u) of a 7 x 3 torque map R (singular values 1 to
    1 / sqrt(cond): H's condition about ``cond``, times a random scale) and a unit torque
    direction u (so no cosine exceeds 1), the least-squares force H^-1 e outside the cone
    (where on_surface is called), on either nappe."""
    Hs, es = [], []
    while len(Hs) < m:
        U = np.linalg.qr(rng.normal(size=(7, 3)))[0]
        Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R = U @ np.diag(np.geomspace(1.0, cond**-0.5, 3)) @ Q.T * rng.uniform(0.1, 3)
        u = rng.normal(size=7)
        u /= np.linalg.norm(u)
        H, e = R.T @ R, R.T @ u
        w = np.linalg.solve(H, e)
        if w[0] > 0 and w[1] ** 2 + w[2] ** 2 <= (MU * w[0]) ** 2:
            continue
        Hs.append(H)
        es.append(e)
    return np.array(Hs), np.array(es)


def test_surface_force_meets_the_dual_bound_and_the_dense_scan():
    """Well-conditioned H (condition 10 to 1e4): min_w w^T H w - 2 e.w over the cone K is
    -cos^2 of the best force, and for any z in the dual cone K* = {z0 >= mu |(z1, z2)|}
    it is >= -(e + z)^T H^-1 (e + z) (weak duality: w^T H w - 2 e.w >= that for every w,
    less 2 z.w >= 0). With z = H w - e of the returned force (raised into K* where rounding
    left it out): cos^2 never exceeds that bound (no cosine better than the cone allows),
    and meets it with equality at the optimum: within 1e-10 at condition 10, 4e-9 at 1e2
    (an upper bound from a path that shares nothing with the search; its gap grows with
    the force's error times H's condition, so at 1e4 only the scan checks the optimum).
    cos is no less than the best of 1e5 boundary angles (0.0036 deg) or the normal
    force's, less 2e-9, and is the cosine its own force makes, a force inside the cone.
    (The search's parabola on its 0.088 deg table leaves up to 9e-10 of the cosine at
    condition 1e4, 1.4e-11 at 1e2, 0 at 10; its dual gaps are 5.8e-12 at 10, 9.7e-10 at
    1e2, measured: the tolerances.)"""
    rng = np.random.default_rng(7)
    for cond, gap in ((10.0, 1e-10), (1e2, 4e-9), (1e4, np.inf)):
        H, e = _outside(rng, 60, cond)
        cos, w = _solve(H, e)
        w = w.T
        z = np.einsum("mij,mj->mi", H, w) - e
        z[:, 0] = np.maximum(z[:, 0], MU * np.hypot(z[:, 1], z[:, 2]))  # into K*
        y = e + z
        bound = np.einsum("mi,mi->m", y, np.linalg.solve(H, y[..., None])[..., 0])
        assert np.all(cos**2 <= bound + 1e-12)
        assert np.all(cos**2 >= bound - gap), (cond, (bound - cos**2).max())
        assert np.all(cos >= _scan(H, e) - 2e-9)
        pos = cos > 0  # elsewhere the force 0 (the next test)
        w, He, Hp = w[pos], e[pos], H[pos]
        own = np.einsum("mi,mi->m", He, w) / np.sqrt(np.einsum("mi,mij,mj->m", w, Hp, w))
        assert np.allclose(cos[pos], own, rtol=0, atol=1e-12)
        assert np.all(np.einsum("mi,i,mi->m", w, J, w) <= 1e-9 * w[:, 0] ** 2)
        assert np.all(w[:, 0] > 0)


def test_no_force_of_the_cone_helps_where_minus_e_is_in_the_dual_cone():
    """e0 + mu |(e1, e2)| <= 0: every force of the cone has e.w <= 0 (e.w >= 0 for all w
    in K means e in K*), so the best cosine is 0 and the force 0; the dense scan agrees."""
    rng = np.random.default_rng(8)
    H, e = _outside(rng, 400, 1e2)
    apex = e[:, 0] + MU * np.hypot(e[:, 1], e[:, 2]) <= 0
    assert 20 < apex.sum() < 380  # both kinds present
    cos, w = _solve(H, e)
    assert np.all(cos[apex] == 0.0) and np.all(w[:, apex] == 0.0)
    assert np.all(_scan(H[apex], e[apex], 4096) == 0.0)
    assert np.all(cos[~apex] > 0.0)


def test_a_link_whose_torque_sees_only_the_tangential_force():
    """H = diag(eps, eps, c) (the ridge on two directions, a link with one joint whose axis
    only the force along the surface's third direction turns), e = (0, 0, g): the best force
    is w = (w2 / mu, 0, w2), on the cone's edge, cos = g / sqrt(c + eps / mu^2) (closed
    form); a hair below g / sqrt(c), the normal force's 0 far below. The force is on the
    cone's edge, pushing along +z."""
    eps = np.array([4.2e-15, 1e-12, 1e-9, 1e-6])
    c = np.full(4, 4.225e-3)
    g = np.sqrt(c) * np.array([1.0, 0.9, 0.5, 1.0])
    H = np.zeros((4, 3, 3))
    H[:, 0, 0], H[:, 1, 1], H[:, 2, 2] = eps, eps, c
    e = np.zeros((4, 3))
    e[:, 2] = g
    cos, w = _solve(H, e)
    exact = g / np.sqrt(c + eps / MU**2)
    assert np.allclose(cos, exact, rtol=1e-12, atol=0), (cos - exact)
    assert np.all(w[2] > 0)  # (w1 is free to order eps: every such force turns the joint alike)
    assert np.allclose(np.hypot(w[1], w[2]), MU * w[0], rtol=1e-9)


# (A, B, C, D, E, F, e0, e1, e2, a0) of six points recorded from the cone's estimate() on the
# mix (benchmarks/cone_surface_kkt --capture), where d = W^T H W dips to 2.5e-7 .. 1e-3 of
# its mean at one or two azimuths and the search before the polish near d's minima fell
# short by 0.02 .. 0.18 (0.817, 0.861, 0.872, 0.892, 0.892, 0.975).
_NARROW = np.array([
    [2.8662809975553963e-07, 1.2482653550641026e-06, -3.477708349297677e-05,
     5.436195625752221e-06, -0.00015145419861191384, 0.004442330567582075,
     -5.536590899788267e-05, -0.00024111853368577905, 0.021542454452074367, 0.038692611097856],
    [0.02123961371755521, 0.030059673784211958, 0.037430000137089046, 0.12008969649919107,
     0.037769396136470935, 0.06894277764625117, -0.005044613818615023, 0.2704510723151705,
     -0.06331451055647741, -0.6137274245381285],
    [3.5596164782077234e-05, 0.00038755324401847736, 1.406881560571574e-05,
     0.004219485944255433, 0.0001531742299072301, 5.63588196639641e-06,
     -0.004434350445009076, -0.04827899047003631, -0.0015706121743460362, 1.61147357489958],
    [3.5596164782077234e-05, 0.00038755324401847736, 1.406881560571574e-05,
     0.004219485944255433, 0.0001531742299072301, 5.63588196639641e-06,
     -0.004593428690614163, -0.0500109548690617, -0.00164023748179407, 1.611829320593164],
    [8.909300398023085e-06, 0.00019400001607473583, 2.408040386515463e-06,
     0.004224350350031609, 5.243507941637421e-05, 1.7276962342835234e-06,
     -0.0019234117249641363, -0.04188229031109407, 0.00026656426270120454, 1.5967240662147806],
    [2.3803321292482106e-06, 5.183173202213455e-05, 8.585088691307151e-05,
     0.001128635964786216, 0.0018694030625321322, 0.003105274705750214,
     -0.0012692331585822763, -0.02763755202812907, -0.04410259071103694, 2.630427141832233],
])


def test_narrow_peaks_near_either_minimum_of_the_torque_of_w():
    """Where W^T H W nearly vanishes at an azimuth (links with few joints) the cosine peaks
    there, narrower than the zoom's rounds, and the better peak may lie near d's shallower
    minimum: on the six recorded points cos is no less than the best of 4e5 boundary angles
    (1.6e-5 rad apart, the peaks >= 5e-4 wide) less 1e-9, at least 0.99 (the scan's), and
    the cosine its own force makes (within 1e-9 relative: d there is 2.5e-7 of its terms,
    so n / sqrt(d) carries about 1e-10 of rounding)."""
    Vo, a0 = _NARROW[:, :9].T.copy(), _NARROW[:, 9].copy()
    H = np.array([[[A, B, C], [B, D, E], [C, E, F]] for A, B, C, D, E, F in Vo[:6].T])
    e = Vo[6:].T
    with np.errstate(all="ignore"):
        cos, w = cone_surface.on_surface(Vo, a0, MU)
    scan = _scan(H, e, 400_000)
    assert np.all(scan > 0.99)
    assert np.all(cos >= scan - 1e-9), cos - scan
    own = np.einsum("mi,mi->m", e, w.T) / np.sqrt(np.einsum("mi,mij,mj->m", w.T, H, w.T))
    assert np.allclose(cos, np.minimum(own, 1.0), rtol=1e-9, atol=0)
