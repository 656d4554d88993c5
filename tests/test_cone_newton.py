"""The cone model's Newton polish (estimator/cone_newton.py): its closed-form derivatives
against finite differences, and the fast path (Newton steps, then the exact solve) against
the exact one (the 3 x 3 stencil polish on the exact cone fit) on seeded contacts."""

import numpy as np
import pytest

from conftest import LWR7, PANDA
from estimator import ContactEstimator, RobotModel, cone
from estimator import cone_newton as cn
from estimator.cone import cone_measure

MU = 0.5


@pytest.fixture(scope="module")
def lwr7():
    return RobotModel.from_mjcf(LWR7)


def _measurement(robot, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, robot.nq)
    return cone_measure(robot, robot.backbone(q), rng.normal(size=robot.nv)), rng


def test_table_derivatives_are_the_tables_values_and_their_differences(lwr7):
    """Values equal cone._at (the same table, the estimator's product); first and second
    derivatives in t and phi equal central differences of those values (steps 1e-5 for the
    first, 1e-3 for the second: their error ~1e-10 and ~1e-7 of the entries' scale,
    asserted to 1e-7 and 1e-6)."""
    cm, rng = _measurement(lwr7, 40)
    h, h2 = 1e-5, 1e-3
    for _ in range(6):
        k, t, phi = int(rng.integers(2, 7)), rng.uniform(0.0, 0.1), rng.uniform(-3.0, 3.0)

        def at(t, phi, k=k):
            return cone._at(cm, np.array([k]), np.array([t]), np.array([phi]))[:, 0]

        D = np.array(cn.table_derivatives(cm.table[:, :, k], t, phi))
        scale = np.abs(D[0]).max()
        assert np.allclose(D[0], at(t, phi), rtol=0, atol=1e-12 * scale)
        fd = [(at(t + h, phi) - at(t - h, phi)) / (2 * h),
              (at(t, phi + h) - at(t, phi - h)) / (2 * h),
              (at(t + h2, phi) - 2 * at(t, phi) + at(t - h2, phi)) / h2**2,
              (at(t + h2, phi + h2) - at(t + h2, phi - h2) - at(t - h2, phi + h2)
               + at(t - h2, phi - h2)) / (4 * h2 * h2),
              (at(t, phi + h2) - 2 * at(t, phi) + at(t, phi - h2)) / h2**2]
        for i, d in enumerate(fd, start=1):
            tol = 1e-7 if i < 3 else 1e-6
            assert np.allclose(D[i], d, rtol=0, atol=tol * max(scale, np.abs(D[i]).max()))


@pytest.mark.parametrize("surface", [False, True], ids=["inside", "surface"])
def test_joint_gradient_and_hessian_equal_finite_differences(lwr7, surface):
    """F = 2 e.w - w^T H w in (t, phi, w) (inside) and (t, phi, lam, a) (on the cone's
    surface, w = lam (1, mu cos a, mu sin a)), at random points and forces: the gradient
    equals central differences of F, the Hessian central differences of the gradient (step
    1e-5; seen 3e-11 relative, asserted to 1e-7); with t frozen, the same entries less t's."""
    cm, rng = _measurement(lwr7, 41)

    def derivs(z, k, free_t=True):
        t, phi, *y = z
        D6 = cn.table_derivatives(cm.table[:, :, k], t, phi)
        if surface:
            w = [y[0] * x for x in cn._dirs(y[1], MU)[0]]
            return cn.joint_derivatives(D6, w, True, y[0], y[1], MU, free_t)
        return cn.joint_derivatives(D6, list(y), False, 0.0, 0.0, MU, free_t)

    h = 1e-5
    for _ in range(5):
        k = int(rng.integers(3, 7))
        y = [rng.uniform(0.5, 2.0), rng.uniform(-3, 3)] if surface else list(rng.normal(size=3))
        z = np.array([rng.uniform(0.0, 0.1), rng.uniform(-3.0, 3.0), *y])
        _, g, G = derivs(z, k)
        g, G = np.array(g), np.array(G)
        eye = np.eye(len(z)) * h
        g_fd = np.array([(derivs(z + d, k)[0] - derivs(z - d, k)[0]) / (2 * h) for d in eye])
        G_fd = np.array([(np.array(derivs(z + d, k)[1]) - np.array(derivs(z - d, k)[1]))
                         / (2 * h) for d in eye])
        assert np.abs(g - g_fd).max() <= 1e-7 * np.abs(g).max()
        assert np.abs(G - G_fd).max() <= 1e-7 * np.abs(G).max()
        _, g1, G1 = derivs(z, k, free_t=False)
        assert np.allclose(g1, g[1:]) and np.allclose(G1, G[1:, 1:])


def _newton_and_stencils(robot, q, tau, sigma):
    """(the cone measurement, polish_2d's points, the stencil polish's costs) from the same
    N_POLISH lowest profile minima of (q, tau) at noise ``sigma``."""
    est = ContactEstimator(robot, force_model="cone", noise_std=sigma)
    meas = est.judge.measured(q, tau)
    cm = cone_measure(robot, meas.state, meas.tau_ext)
    prof, _ = cone.cone_profile(cm, meas, est.judge.cone_grid, MU, est.judge.cone_reach(meas))
    idx = cone.grid_minima(prof)
    idx = idx[np.argsort(prof.cost[idx])[:cone.N_POLISH]]
    fast, _ = cone.polish_2d(robot, cm, prof, idx, cone.GRID_SPACING, MU)
    k = prof.segment[idx]
    with np.errstate(divide="ignore", invalid="ignore"):  # as the estimator's searches
        c0, w0, _ = cone._solve(cone._at(cm, k, prof.t[idx], prof.best_phi[idx]), MU, cm.scale)
        _, _, slow, _, _ = cone._stencil_polish(
            cm, k, np.asarray(robot.lengths, dtype=float)[k], prof.t[idx].astype(float),
            prof.best_phi[idx].astype(float), c0, w0.T, cone.GRID_SPACING, MU)
    return cm, fast, slow


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_newton_polish_equals_the_stencil_polish_or_is_better(path):
    """Seeded contacts on every link (testsupport.contacts, benchmarks.mix's; tilted 20 deg,
    clean and 20 dB): from
    the same profile minima, polish_2d (Newton steps with the closed forms, then the exact
    solve; the stencils where Newton stops short) reaches a cost no higher than the stencil
    polish alone (the exact path on the exact cone fit) by more than 1e-9 + 1e-6 of it, and
    its points' costs are the exact cone fit at their (t, phi) (best_in_cone at the wrapped
    phi, its surface azimuth searched from another start: to 1e-12 + 1e-7 of the cost, the
    azimuth search's resolution; seen 4e-8 relative on a panda link)."""
    from testsupport import contacts as mix

    robot = RobotModel.from_mjcf(path)
    name = "lwr7" if path == LWR7 else "panda"
    rng = np.random.default_rng(42)
    for i, (q, tau, _) in enumerate(mix.make_contacts(name, 8, 43, None, np.radians(20.0))):
        tau, sigma = mix.noisy(tau, rng, 20.0) if i % 2 else (tau, 0.0)
        cm, fast, slow = _newton_and_stencils(robot, q, tau, sigma)
        for p, c_slow in zip(fast, slow, strict=True):
            assert p.cost <= c_slow + 1e-9 + 1e-6 * c_slow
            exact, _ = cone.best_in_cone(cm, np.array([p.segment]), np.array([p.t]),
                                         np.array([p.phi]), MU)
            assert abs(exact[0] - p.cost) <= 1e-12 + 1e-7 * p.cost


def test_newton_polish_on_a_sliding_tracks_flat_valley():
    """A 20 dB sample of benchmarks.cone's update() tracks (lwr7, track 0, step 11: a valley
    falling toward link4's start) where an indefinite Hessian once gave a ridged step of
    hundreds of times the force and the polish stopped 1.4 % above the stencil polish's
    cost: polish_2d's minima no higher than the stencils' from the same profile minima (by
    1e-9 + 1e-6 of them, as above)."""
    from app.robots import ROBOTS
    from testsupport import contacts as mix

    robot = RobotModel.from_mjcf(LWR7)
    twin = RobotModel.from_mjcf(ROBOTS["lwr7"])
    q0, _, body = mix.make_contacts("lwr7", 1, 0, None, np.radians(20.0))[0]
    sigma, track = mix.sliding_track(twin, q0, body, 20.0, np.random.default_rng(2), 12)
    q, tau = track[11]
    _, fast, slow = _newton_and_stencils(robot, q, tau, sigma)
    for p, c_slow in zip(fast, slow, strict=True):
        assert p.cost <= c_slow + 1e-9 + 1e-6 * c_slow


def test_the_ridge_and_the_exact_fit_rule_are_the_exact_solves():
    """Newton's ridged function and its exact-fit stop are cone._solve's and polish_2d's."""
    assert cn.RIDGE == cone._RIDGE and cn.EXACT_RIDGE == cone._EXACT_RIDGE


def test_pivoted_solve_is_the_least_squares_force_where_h_is_singular(lwr7):
    """benchmarks.cone's lwr7 20 dB contact 2 (a push on link3, seed 0; H of rank 2 there:
    two joints move it): along 9 steps of 2e-7 in (t, phi) from its profile minimum on link3
    (the segment's end), with H + rho I (rho = RIDGE tr H, as cone._solve), c^2 =
    2 e.w - w^T (H + rho I) w from _pivoted_solve's w equals the eigen-decomposition's
    sum (u_i.e)^2 / (lam_i + rho) (numpy's eigh, an independent path) to 1e-14 (seen
    1.3e-15; the cofactors' solve: 3.3e-12) and its second differences are below 1e-14
    (seen 1.2e-15; the cofactors': 2.4e-12, the noise that stopped Newton there)."""
    from testsupport import contacts as mix

    rng = np.random.default_rng(1)  # benchmarks.cone's noise, drawn contact by contact
    contacts = mix.make_contacts("lwr7", 3, 0, None, np.radians(20.0))
    for _, t0, _ in contacts:
        tau, sigma = mix.noisy(t0, rng, 20.0)
    q = contacts[2][0]
    est = ContactEstimator(lwr7, force_model="cone", noise_std=sigma)
    meas = est.judge.measured(q, tau)
    cm = cone_measure(lwr7, meas.state, meas.tau_ext)
    prof, _ = cone.cone_profile(cm, meas, est.judge.cone_grid, MU, est.judge.cone_reach(meas))
    i = [j for j in cone.grid_minima(prof) if prof.segment[j] == 2][0]
    vals = []
    for d in np.arange(9) * 2e-7:
        V = list(cn.table_derivatives(cm.table[:, :, 2], prof.t[i] - 2e-6 + d,
                                      prof.best_phi[i] + d)[0])
        H = np.array([[V[0], V[1], V[2]], [V[1], V[3], V[4]], [V[2], V[4], V[5]]])
        lam = np.linalg.eigvalsh(H)
        assert lam[0] < 1e-12 * lam[-1] and cn._inner(V, 0.0, MU)[2]  # singular, ill
        rho = cn.RIDGE * np.trace(H) + 1e-300
        Vr = V.copy()
        Vr[0], Vr[3], Vr[5] = V[0] + rho, V[3] + rho, V[5] + rho
        F = cn._quad(Vr, cn._pivoted_solve(Vr))
        lam_r, U = np.linalg.eigh(H + rho * np.eye(3))
        assert abs(F - float(np.sum((U.T @ np.array(V[6:])) ** 2 / lam_r))) <= 1e-14
        vals.append(F)
    assert np.abs(np.diff(vals, 2)).max() <= 1e-14


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_newton_converges_where_h_is_singular(path):
    """Seeded 20 dB pushes on links 2-3 (testsupport.contacts, tilted 20 deg), their
    N_POLISH lowest profile minima where H is ill-conditioned (too few joints: H singular,
    where Newton once stopped at its first step and the stencils ran): newton_polish
    converges from every one (H + rho I, the exact solve's ridge), some of them on a
    segment's end, and the better of its end and the start costs no more than the stencil
    polish from the same start by 1e-10 (cone._NEWTON_SAME: the exact solve's rounding
    there; seen up to 5.9e-11, a push on panda_link2, where the stencils' gain is that
    rounding)."""
    from testsupport import contacts as mix

    robot = RobotModel.from_mjcf(path)
    name = "lwr7" if path == LWR7 else "panda"
    rng = np.random.default_rng(7)
    n_ill = n_end = 0
    for q, tau, _ in mix.make_contacts(name, 12, 44, (2, 3), np.radians(20.0)):
        tau, sigma = mix.noisy(tau, rng, 20.0)
        est = ContactEstimator(robot, force_model="cone", noise_std=sigma)
        meas = est.judge.measured(q, tau)
        cm = cone_measure(robot, meas.state, meas.tau_ext)
        prof, _ = cone.cone_profile(cm, meas, est.judge.cone_grid, MU,
                                    est.judge.cone_reach(meas))
        idx = cone.grid_minima(prof)
        idx = idx[np.argsort(prof.cost[idx])[:cone.N_POLISH]]
        for i in idx:
            k = prof.segment[i:i + 1]
            L = np.asarray(robot.lengths, dtype=float)[k]
            t, p = prof.t[i:i + 1].astype(float), prof.best_phi[i:i + 1].astype(float)
            if not (prof.exact[i] and cn._inner(
                    cn.table_derivatives(cm.table[:, :, k[0]], t[0], p[0])[0], 0.0, MU)[2]):
                continue
            n_ill += 1
            n_end += t[0] in (0.0, L[0])
            with np.errstate(divide="ignore", invalid="ignore"):  # as the estimator's searches
                c0, w0, _ = cone._solve(cone._at(cm, k, t, p), MU, cm.scale)
                t2, p2, conv = cn.newton_polish(cm.table, k, t, p, np.arctan2(w0[2], w0[1]),
                                                L, MU)
                c2 = cone._solve(cone._at(cm, k, t2, p2), MU, cm.scale)[0]
                slow = cone._stencil_polish(cm, k, L, t, p, c0, w0.T, cone.GRID_SPACING, MU)[2]
            assert conv[0]
            assert min(c2[0], c0[0]) <= slow[0] + cone._NEWTON_SAME
    assert n_ill >= 8 and n_end >= 2  # seen 9 and 4 (lwr7), 13 and 6 (panda)
