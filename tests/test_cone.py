"""The experimental friction-cone force model (force_model="cone") against MuJoCo truth:
pushes tilted off the normal, which the paper's normal-force model cannot explain."""

import numpy as np
import pytest

from conftest import LWR7, angle_deg
from estimator import ContactEstimator, EstimatorError, RobotModel, cone
from estimator.cone import best_in_cone, cone_measure

TILT = np.radians(20.0)  # inside the cone of friction 0.5 (26.6 deg)


def _tilted(truth, rng, segments, tilt):
    q = truth.random_q(rng)
    k = int(rng.choice(segments))
    g = truth.cyl[k]
    frac, phi = rng.uniform(0.1, 0.9), rng.uniform(-np.pi, np.pi)
    radial = truth.contact(q, g, frac, phi, 20.0)
    R = truth.d.geom_xmat[g].reshape(3, 3)
    u = radial.force / 20.0
    gamma = rng.uniform(-np.pi, np.pi)
    tangent = np.cos(gamma) * R[:, 2] + np.sin(gamma) * np.cross(R[:, 2], u)
    d = np.cos(tilt) * u + np.sin(tilt) * tangent
    return q, k, phi, frac, truth.contact(q, g, frac, phi, 20.0, direction=d)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


def test_cone_cost_is_zero_at_the_truth_and_matches_the_definition(robot, lwr7_truth):
    """At the true surface point and normal, the best cone force explains the torques
    exactly (an independent check of the three torque rows against mj_applyFT)."""
    rng = np.random.default_rng(20)
    for _ in range(10):
        q, k, phi, frac, c = _tilted(lwr7_truth, rng, [3, 4, 5, 6], TILT)
        cm = cone_measure(robot, robot.backbone(q), c.tau)
        cost, f = best_in_cone(cm, np.array([k]), np.array([c.t]), np.array([phi]), 0.5)
        assert cost[0] < 1e-9
        # The recovered components rebuild the true force: f_n u + f_z z + f_c (z x u).
        st = robot.backbone(q)
        R = st.R_world_segment[k]
        u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
        F = f[0, 0] * u + f[0, 1] * R[:, 2] + f[0, 2] * np.cross(R[:, 2], u)
        assert np.linalg.norm(F - c.force) < 1e-4 * 20.0


def test_cone_model_locates_tilted_pushes_the_normal_model_cannot(robot, lwr7_truth):
    """Links 5-7 (enough joints respond for five unknowns): 20 deg tilted pushes, noise-free.
    The cone model's median surface-point error is a few mm and its force direction right;
    the normal model's is over a centimetre and off by about the tilt."""
    rng = np.random.default_rng(21)
    cone_est = ContactEstimator(robot, force_model="cone", friction=0.5)
    normal_est = ContactEstimator(robot)
    err_c, err_n, ang_c, ang_n = [], [], [], []
    for _ in range(25):
        q, _, _, _, c = _tilted(lwr7_truth, rng, [4, 5, 6], TILT)
        ec, en = cone_est.estimate(q, c.tau), normal_est.estimate(q, c.tau)
        assert ec.method == "cone" and np.all(np.isfinite(ec.force))
        err_c.append(np.linalg.norm(ec.surface_point - c.surface_point))
        err_n.append(np.linalg.norm(en.surface_point - c.surface_point))
        ang_c.append(angle_deg(ec.force, c.force))
        ang_n.append(angle_deg(en.force, c.force))
    assert np.median(err_c) < 0.005 and np.median(ang_c) < 1.0
    assert np.median(err_n) > 0.010 and np.median(ang_n) > 10.0
    assert np.median(err_c) < 0.5 * np.median(err_n)


def test_cone_model_flags_links_with_too_few_joints_for_five_unknowns(robot, lwr7_truth):
    """Link4: only A1-A4 respond (four equations for s, phi and three force components):
    most cone estimates there are ambiguous, and never confidently far off."""
    rng = np.random.default_rng(22)
    est = ContactEstimator(robot, force_model="cone")
    flagged = 0
    for _ in range(10):
        q, _, _, _, c = _tilted(lwr7_truth, rng, [3], TILT)
        e = est.estimate(q, c.tau)
        flagged += e.ambiguous
    assert flagged >= 6


def test_cone_options_are_checked(robot):
    with pytest.raises(EstimatorError, match="force_model"):
        ContactEstimator(robot, force_model="magic")
    with pytest.raises(EstimatorError, match="friction"):
        ContactEstimator(robot, force_model="cone", friction=-0.1)
    with pytest.raises(EstimatorError, match="friction cone has its own search"):
        ContactEstimator(robot, force_model="cone", method="direct")
    est = ContactEstimator(robot, force_model="cone")
    assert est.estimate(np.zeros(7), np.zeros(7)) is None


PANDA = LWR7.parents[1] / "panda" / "panda.xml"


def _cone_directions(u, z, mu, n_polar=60, n_azimuth=240):
    """(N, 3) unit directions within the cone of half-angle atan(mu) around u (z: the axis)."""
    c = np.cross(z, u)
    theta = np.linspace(0.0, np.arctan(mu), n_polar)
    psi = np.linspace(-np.pi, np.pi, n_azimuth, endpoint=False)
    T, P = np.meshgrid(theta, psi, indexing="ij")
    d = (np.cos(T)[..., None] * u + np.sin(T)[..., None]
         * (np.cos(P)[..., None] * z + np.sin(P)[..., None] * c))
    return d.reshape(-1, 3)


def test_best_in_cone_equals_a_brute_force_over_the_cones_directions(robot, lwr7_truth):
    """At surface points of MuJoCo contacts, the best cone force's cost equals the best
    angle over 14400 directions in the cone, each direction's torques from MuJoCo's mj_jac
    at the surface point (an independent path): pushes tilted inside the cone (the
    least-squares force) and 40 deg off the normal (outside: the cone's surface). The
    directions' grid (0.45 deg polar, 1.5 deg azimuth) leaves up to ~1e-4 of cost."""
    import mujoco

    m, d = lwr7_truth.m, lwr7_truth.d
    rng = np.random.default_rng(23)
    for tilt in (TILT, np.radians(40.0)):
        for _ in range(6):
            q, k, phi, frac, c = _tilted(lwr7_truth, rng, [3, 4, 5, 6], tilt)
            tau = c.tau + rng.normal(0, 0.02, c.tau.shape)  # off every exact fit
            g = lwr7_truth.cyl[k]
            R = d.geom_xmat[g].reshape(3, 3)
            u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
            jacp = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jacp, None, c.surface_point, m.geom_bodyid[g])
            T = _cone_directions(u, R[:, 2], 0.5) @ jacp  # (N, nv) torques of unit forces
            cos = T @ tau / (np.linalg.norm(T, axis=1) * np.linalg.norm(tau))
            cm = cone_measure(robot, robot.backbone(q), tau)
            cost, _ = best_in_cone(cm, np.array([k]), np.array([c.t]), np.array([phi]), 0.5)
            assert cost[0] <= 1.0 - cos.max() + 1e-9  # never worse than a sampled direction
            assert cost[0] >= 1.0 - cos.max() - 1e-4  # and not better than the cone allows


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_cone_search_reaches_the_minimum_of_a_dense_scan(path):
    """On links 5-7 (tilted 20 deg, noise-free), estimate()'s cost is no worse than the
    least over a dense scan of (s, phi) every 1 mm and 1 deg of the exact cone fit, less
    1e-6 (the scan is itself a sample: it may sit 1e-7 above a minimum)."""
    from conftest import MujocoTruth

    robot = RobotModel.from_mjcf(path)
    truth = MujocoTruth(path)
    names = [truth.geom_name(g) for g in truth.cyl]
    links = [i for i, n in enumerate(names) if any(f"link{j}" in n for j in (5, 6, 7))]
    est = ContactEstimator(robot, force_model="cone")
    rng = np.random.default_rng(24)
    s = np.linspace(0.0, 1.0, int(robot.total_length / 1e-3))
    k, t = robot.locate(s)
    phi = np.radians(np.arange(-180.0, 180.0, 1.0))
    for _ in range(6):
        q, _, _, _, c = _tilted(truth, rng, links, TILT)
        e = est.estimate(q, c.tau)
        cm = cone_measure(robot, robot.backbone(q), c.tau)
        dense = min(float(cone.cost_grid(cm, k[i : i + 200], t[i : i + 200], phi, 0.5).min())
                    for i in range(0, len(s), 200))
        assert e.cost <= dense + 1e-6


def test_cone_tracking_takes_local_steps_along_a_slow_slide(robot, lwr7_truth):
    """A 20 deg tilted push sliding 1 mm a step along the middle of link5 (MuJoCo truth,
    noise-free; near the link4 boundary a rival fit across the shared axis goes unflagged,
    the defect of issue 10 that ambiguity.py is fixing):
    update() with the cone model takes local steps (not a global search every time), stays
    within 5 mm of the truth, and each local step's cost is that of a fresh estimate()."""
    rng = np.random.default_rng(25)
    q = lwr7_truth.random_q(rng)
    g = lwr7_truth.cyl[4]
    R = lwr7_truth.d.geom_xmat[g].reshape(3, 3)
    est = ContactEstimator(robot, force_model="cone")
    fresh = ContactEstimator(robot, force_model="cone")
    events, errors = [], []
    length = 2 * lwr7_truth.m.geom_size[g][1]
    for i in range(40):
        frac = 0.5 + i * 1e-3 / length
        radial = lwr7_truth.contact(q, g, frac, 0.7, 20.0)
        u = radial.force / 20.0
        d = np.cos(TILT) * u + np.sin(TILT) * R[:, 2]  # leaning along the link axis
        c = lwr7_truth.contact(q, g, frac, 0.7, 20.0, direction=d)
        e = est.update(q, c.tau)
        events.append(est.last_event)
        errors.append(np.linalg.norm(e.surface_point - c.surface_point))
        assert e.force_model == "cone"  # read by the verdict's sentence and the strip
        if est.last_event == "local":
            assert e.method == "local"
            assert e.cost <= fresh.estimate(q, c.tau).cost + 1e-6
    assert events[0] == "onset"
    assert events.count("local") >= 30, events
    assert max(errors) < 0.005


def test_cone_landscape_and_profile_are_the_cone_models(robot, lwr7_truth):
    """landscape(force_model="cone") holds the cone fit: never worse than the normal model
    at the same (s, phi) (the cone contains the normal force), the normal profile alongside;
    profile() of the cone model is exact (every sample solved) on its own grid."""
    rng = np.random.default_rng(26)
    q, _, _, _, c = _tilted(lwr7_truth, rng, [4, 5, 6], TILT)
    est = ContactEstimator(robot, force_model="cone")
    lc = est.landscape(q, c.tau, n_s=64, n_phi=32)
    ln = est.landscape(q, c.tau, n_s=64, n_phi=32, force_model="normal")
    assert lc.force_model == "cone" and ln.force_model == "normal"
    assert np.all(lc.cost <= np.minimum(ln.cost, 1.0) + 1e-9)
    assert np.array_equal(lc.profile_normal, ln.profile)
    prof = est.profile(q, c.tau)
    assert np.all(prof.exact) and len(prof.s) < len(est.profile(q, c.tau, "normal").s)
    assert prof.cost.min() <= est.estimate(q, c.tau).cost + 1e-6
    with pytest.raises(EstimatorError, match="force_model"):
        est.landscape(q, c.tau, force_model="magic")


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_cone_cost_is_the_cosine_its_own_force_makes(path):
    """On every link, the first ones (one or two joints respond: H nearly singular) included,
    and with noise: the cost best_in_cone reports is 1 - cos(angle between tau_ext and the
    torque its force makes), that torque from MuJoCo's mj_jac at the surface point (an
    independent path). A least-squares fit whose rounding claims a better cosine than its
    own force makes (cost 0 with forces of kN) fails this."""
    import mujoco

    from conftest import MujocoTruth

    robot = RobotModel.from_mjcf(path)
    truth = MujocoTruth(path)
    m, d = truth.m, truth.d
    rng = np.random.default_rng(27)
    for _ in range(6):
        q, k, phi, frac, c = _tilted(truth, rng, range(len(truth.cyl)), TILT)
        tau = c.tau + rng.normal(0, 0.05 * np.sqrt(np.mean(c.tau**2)), c.tau.shape)
        cm = cone_measure(robot, robot.backbone(q), tau)
        st = robot.backbone(q)
        for k in range(len(truth.cyl)):
            g = truth.cyl[k]
            R = d.geom_xmat[g].reshape(3, 3)
            t = rng.uniform(0.0, robot.lengths[k], 8)
            phis = rng.uniform(-np.pi, np.pi, 8)
            cost, f = best_in_cone(cm, np.full(8, k), t, phis, 0.5)
            for i in range(8):
                u = np.cos(phis[i]) * R[:, 0] + np.sin(phis[i]) * R[:, 1]
                F = f[i, 0] * u + f[i, 1] * R[:, 2] + f[i, 2] * np.cross(R[:, 2], u)
                p = st.origin[k] + t[i] * R[:, 2] - robot.radii[k] * u
                jacp = np.zeros((3, m.nv))
                mujoco.mj_jac(m, d, jacp, None, p, m.geom_bodyid[g])
                torque = jacp.T @ F
                if cost[i] >= 1.0:  # no force there makes torque
                    continue
                cos = torque @ tau / (np.linalg.norm(torque) * np.linalg.norm(tau))
                assert abs((1.0 - cost[i]) - cos) < 1e-5, (k, cost[i], 1.0 - cos)


def test_surface_solve_equals_a_dense_scan_of_the_boundary_angle(robot, lwr7_truth):
    """On the cone's surface (cone_surface.on_surface), at random points of every link (links
    1-2 included: there W^T H W nearly vanishes at some boundary angle and the cosine peaks
    within a few degrees, where the table zoom alone missed by up to 0.7), the best cosine
    is no less than the best of 20000 boundary angles (0.018 deg) or the normal force's,
    whichever is larger, less 1e-7; and it is the cosine its own force makes, a force in the
    cone (so no better than the cone allows)."""
    from estimator import cone_surface

    rng = np.random.default_rng(28)
    A = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    W = np.stack([np.ones_like(A), 0.5 * np.cos(A), 0.5 * np.sin(A)])  # (3, NA)
    for _ in range(6):
        q, _, _, _, c = _tilted(lwr7_truth, rng, range(7), np.radians(30.0))
        tau = c.tau + rng.normal(0, 0.1 * np.sqrt(np.mean(c.tau**2)), c.tau.shape)
        cm = cone_measure(robot, robot.backbone(q), tau)
        k = rng.integers(7, size=200)
        t = rng.uniform(0, 1, 200) * np.asarray(robot.lengths)[k]
        V = cone._at(cm, k, t, rng.uniform(-np.pi, np.pi, 200))
        V[[0, 3, 5]] += 1e-12 * (V[0] + V[3] + V[5]) + 1e-300
        with np.errstate(all="ignore"):
            cos, w = cone_surface.on_surface(V, rng.uniform(-np.pi, np.pi, 200), 0.5)
        a, b, cc, d, e, f, e0, e1, e2 = V
        H = np.array([[a, b, cc], [b, d, e], [cc, e, f]]).transpose(2, 0, 1)
        n = np.stack([e0, e1, e2], 1) @ W
        dd = np.einsum("ia,mij,ja->ma", W, H, W)
        scan = np.where(n > 0, n / np.sqrt(np.maximum(dd, 1e-300)), 0.0).max(axis=1)
        ref = np.minimum(np.maximum(scan, np.where(e0 > 0, e0 / np.sqrt(a), 0.0)), 1.0)
        valid = a + d + f > 1e-9 * cm.scale
        assert np.all(cos[valid] >= ref[valid] - 1e-7)
        own = e0 * w[0] + e1 * w[1] + e2 * w[2]
        wHw = np.einsum("im,mij,jm->m", w, H, w)
        ok = valid & (cos > 0)
        assert np.allclose(cos[ok], own[ok] / np.sqrt(wHw[ok]), rtol=0, atol=1e-9)
        assert np.all(w[1, ok] ** 2 + w[2, ok] ** 2 <= (0.5 * w[0, ok]) ** 2 * (1 + 1e-9))


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_cone_estimate_reaches_the_brute_force_global_minimum(path):
    """Every link, 20 deg tilted pushes, clean and 20 dB: estimate()'s cost reaches the global
    minimum of testsupport/cone_reference.py (a brute force every 2 mm and 3 deg with closed
    forms of the best boundary force, its best minima polished by Nelder-Mead; nothing of
    estimator/cone.py) within 1e-9 + 1e-5 of it (the reference's own polish stops at ~1e-7
    relative), on at least 3 of 4 contacts, and never below it (the reference is a true
    minimum). The issue's target is 99 %; benchmarks/cone.py measures the rate on more
    contacts (120 of 120 on lwr7 and panda, clean and 20 dB, 30 a row, with the Newton
    polish of estimator/cone_newton.py; 119 with the stencil polish alone, whose quadratic
    steps crept along a valley diagonal in (t, phi) at the switch between the force inside
    the cone and on its surface: here lwr7's second contact, then 0.24 % above)."""
    from conftest import MujocoTruth
    from testsupport.cone_reference import reference_minimum

    robot = RobotModel.from_mjcf(path)
    truth = MujocoTruth(path)
    rng = np.random.default_rng(29)
    hits = []
    for i in range(4):
        q, _, _, _, c = _tilted(truth, rng, range(len(truth.cyl)), TILT)
        sigma = 0.1 * np.sqrt(np.mean(c.tau**2)) if i % 2 else 0.0
        tau = c.tau + rng.normal(0, sigma, c.tau.shape) if sigma else c.tau
        e = ContactEstimator(robot, force_model="cone", noise_std=sigma).estimate(q, tau)
        ref = reference_minimum(robot, q, tau, mu=0.5, ds=2e-3, n_phi=120)[0]
        assert e.cost >= ref - 1e-6 * max(ref, 1e-6)  # the reference is a true minimum
        hits.append(e.cost <= ref + 1e-9 + 1e-5 * ref)
    assert sum(hits) >= 3, hits


@pytest.mark.parametrize("path", [LWR7, PANDA], ids=["lwr7", "panda"])
def test_cone_profile_is_exact_within_reach_and_a_bound_beyond(path):
    """The global search's profile (cone_search with the estimator's reach), every link, 20 deg
    tilted pushes, clean and 20 dB: a sample marked exact has the cost of the best force in
    the cone at its own phi (best_in_cone, to 1e-10: the same closed forms at the wrapped
    phi, the surface's azimuth search from another start; seen 1.6e-12); a sample not exact
    is a lower bound above the reach of the best (the ambiguity analysis never reads it),
    which needs the profile's upper bound of the best to be one: the normal force's cosine
    e0 / sqrt(A) where its torque is rounding (A ~ 1e-20 of the largest) is a ratio of
    roundings, once -2.4e7, which made every sample a bound."""
    from conftest import MujocoTruth

    robot = RobotModel.from_mjcf(path)
    truth = MujocoTruth(path)
    rng = np.random.default_rng(31)
    for i in range(6):
        q, _, _, _, c = _tilted(truth, rng, range(len(truth.cyl)), TILT)
        sigma = 0.1 * np.sqrt(np.mean(c.tau**2)) if i % 2 else 0.0
        tau = c.tau + rng.normal(0, sigma, c.tau.shape) if sigma else c.tau
        est = ContactEstimator(robot, force_model="cone", noise_std=sigma)
        meas = est.judge.measured(q, tau)
        reach = est.judge.cone_reach(meas)
        cm = cone_measure(robot, meas.state, meas.tau_ext)
        best, _, prof, _ = cone.cone_search(robot, cm, meas, est.judge.cone_grid, 0.5, reach)
        ex = prof.exact & prof.valid
        cost, _ = best_in_cone(cm, prof.segment[ex], prof.t[ex], prof.best_phi[ex], 0.5)
        assert np.max(np.abs(cost - prof.cost[ex])) < 1e-10
        assert np.all(prof.cost[~prof.exact] > best.cost + reach(best.cost))


def test_an_exact_fit_costs_the_ridge_floor(robot, lwr7_truth):
    """At the true surface point of a noise-free push on every link (MuJoCo's torques: an
    exact fit), the cost of the best cone force is cone._ridge_floor's first-order cost of
    the ridge, rho |w|^2 / 2 (rho = _RIDGE tr H), to 20 % (seen 1.00-1.095 here, 1.00-1.05
    for the estimates' bests on the mix): the bar (_EXACT_RIDGE = 2 floors) below which the
    profile's refinement in phi and the stencils are skipped catches exact fits, and
    nothing that fits worse than twice that."""
    rng = np.random.default_rng(40)
    ratios = []
    for _ in range(14):
        q, k, phi, _, c = _tilted(lwr7_truth, rng, range(7), TILT)
        cm = cone_measure(robot, robot.backbone(q), c.tau)
        kk, tt, pp = np.array([k]), np.array([c.t]), np.array([phi])
        cost, f = best_in_cone(cm, kk, tt, pp, 0.5)
        floor = cone._ridge_floor(cone._at(cm, kk, tt, pp), f / cm.tau_norm)
        ratios.append(cost[0] / floor[0])
    assert 0.9 < min(ratios) and max(ratios) < 1.2, ratios


def test_exact_fits_in_a_flat_valley_skip_the_polish_and_keep_the_answer(robot, lwr7_truth,
                                                                         monkeypatch):
    """Noise-free pushes on lwr7's links 1-2 (two joints respond: a flat valley of exact
    fits): with the exact-fit skips (_EXACT_RIDGE) the estimate names the same link, kind
    and valleys as with them off (_EXACT_RIDGE = 0: every s refined, every stencil run),
    at a cost within two ridge floors (the skips move the point along the valley only),
    in fewer evaluations."""
    rng = np.random.default_rng(41)
    est = ContactEstimator(robot, force_model="cone")
    fewer = 0
    for _ in range(4):
        q, _, _, _, c = _tilted(lwr7_truth, rng, [0, 1], TILT)
        e = est.estimate(q, c.tau)
        with monkeypatch.context() as m:
            m.setattr(cone, "_EXACT_RIDGE", 0.0)
            full = est.estimate(q, c.tau)
        assert (e.body, e.ambiguity, e.valleys) == (full.body, full.ambiguity, full.valleys)
        assert e.cost <= full.cost + 1e-11  # two floors (~1e-12 each) above the exact fit
        fewer += e.evaluations < full.evaluations
    assert fewer >= 2
