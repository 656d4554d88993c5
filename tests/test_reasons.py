"""Structured reasons on every estimate: each code against a case with a known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import LWR7, snr_noise
from estimator import REASON_CODES, ContactEstimator, EstimatorError, RobotModel
from estimator.ambiguity import rival_tolerance


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


def _geom(truth, name):
    return next(g for g in truth.cyl if truth.geom_name(g) == name)


def _contact(truth, q, geom, frac, phi=0.7, f=20.0, direction=None):
    g = _geom(truth, geom)
    if direction is None:
        return truth.contact(q, g, frac, phi, f)
    return truth.contact(q, g, frac, phi, f, direction=direction)


def test_a_push_at_a_coaxial_boundary_names_both_links_and_the_joint(lwr7_truth, robot):
    # link5's cylinder starts on joint 5's axis, where link4's ends: MuJoCo says joint 5
    # feels nothing of a radial push there (the independent evidence), so link 4 or 5.
    q = lwr7_truth.random_q(np.random.default_rng(3))
    c = _contact(lwr7_truth, q, "link5_geom", 0.03)
    assert abs(c.tau[4]) < 1e-12 and abs(c.tau[3]) > 0.1
    e = ContactEstimator(robot).estimate(q, c.tau)
    coax = [r for r in e.reasons if r.code == "coaxial"]
    assert len(coax) == 1 and coax[0].bodies == ("link4", "link5")
    assert "joint 5" in coax[0].detail


def test_a_push_mid_link_is_not_coaxial_and_carries_no_reason(lwr7_truth, robot):
    q = lwr7_truth.random_q(np.random.default_rng(3))
    c = _contact(lwr7_truth, q, "link4_geom", 0.5)
    e = ContactEstimator(robot).estimate(q, c.tau)
    assert e.reasons == () and e.codes == () and not e.ambiguous


def test_a_tangential_push_is_rejected_by_the_fit_test(lwr7_truth, robot):
    """A force leaning 27 deg off the normal (along the axis) at 40 dB noise: the normal
    model cannot explain it within the sensor noise; the same push along the normal can."""
    rng = np.random.default_rng(5)
    q = lwr7_truth.random_q(rng)
    g = _geom(lwr7_truth, "link6_geom")
    normal = lwr7_truth.contact(q, g, 0.5, 0.3, 20.0)
    z = lwr7_truth.d.geom_xmat[g].reshape(3, 3)[:, 2]
    u = normal.force / 20.0
    d = (u + 0.5 * z) / math.hypot(1.0, 0.5)
    lean = _contact(lwr7_truth, q, "link6_geom", 0.5, 0.3, direction=d)
    for c, rejected in [(normal, False), (lean, True)]:
        tau, sigma = snr_noise(c.tau, 40.0, rng)
        e = ContactEstimator(robot, noise_std=sigma).estimate(q, tau)
        assert ("model_rejected" in e.codes) == rejected == (e.fit_pvalue < 1e-3), e.fit_pvalue


def test_an_amplitude_above_max_force_is_flagged_on_global_and_tracking_steps(lwr7_truth, robot):
    q = lwr7_truth.random_q(np.random.default_rng(3))
    c = _contact(lwr7_truth, q, "link4_geom", 0.5, f=20.0)
    assert "implausible_force" not in ContactEstimator(robot).estimate(q, c.tau).codes
    est = ContactEstimator(robot, max_force=10.0)
    e = est.estimate(q, c.tau)
    r = [r for r in e.reasons if r.code == "implausible_force"]
    assert len(r) == 1 and r[0].bodies == ("link4",) and abs(e.amplitude - 20.0) < 1e-6
    est.update(q, c.tau)
    step = est.update(q, c.tau)
    assert est.last_event == "local" and "implausible_force" in step.codes


def test_ambiguity_codes_agree_with_the_ambiguity_kind(lwr7_truth, robot):
    """On seeded contacts on every link, at 20 dB: an ambiguous estimate carries its kind
    among its codes; one that is not ambiguous carries none of the ambiguity codes."""
    rng = np.random.default_rng(11)
    seen = set()
    for _ in range(60):
        q = lwr7_truth.random_q(rng)
        g = int(rng.choice(lwr7_truth.cyl))
        c = lwr7_truth.contact(q, g, rng.uniform(0.05, 0.95), rng.uniform(-np.pi, np.pi), 20.0)
        if np.linalg.norm(c.tau) < 1e-2:  # a radial push on link 1 turns no joint
            continue
        tau, sigma = snr_noise(c.tau, 20.0, rng)
        e = ContactEstimator(robot, noise_std=sigma, onset_sigmas=0.0).estimate(q, tau)
        amb = [x for x in e.codes if x in ("valley", "rival", "uncertain")]
        assert set(e.codes) <= set(REASON_CODES)
        assert bool(amb) == e.ambiguous and (not e.ambiguous or e.ambiguity in amb)
        assert list(e.codes) == sorted(e.codes, key=REASON_CODES.index)
        seen |= set(amb)
    assert seen == {"valley", "rival", "uncertain"}


def test_model_error_widens_the_rival_tolerance_by_one_minus_its_cosine():
    base = rival_tolerance(3.0, 0.05, 0.95, 1e-8)
    wide = rival_tolerance(3.0, 0.05, 0.95, 1e-8, model_error=0.1)
    assert wide[0] - base[0] == pytest.approx(1 - math.cos(0.1), rel=1e-12)
    assert wide[1] == base[1]  # flatness of valleys is a matter of rounding, not of model


def test_a_model_error_as_large_as_the_truths_angle_covers_the_truth(lwr7_truth, robot):
    """A push leaning off the normal: the normal model's best lies elsewhere; with
    model_error at the truth's own residual angle (plus 10 %) the truth is in the answer."""
    rng = np.random.default_rng(2)
    q = lwr7_truth.random_q(rng)
    g = _geom(lwr7_truth, "link5_geom")
    normal = lwr7_truth.contact(q, g, 0.6, -1.0, 20.0)
    z = lwr7_truth.d.geom_xmat[g].reshape(3, 3)[:, 2]
    d = normal.force / 20.0 + 0.4 * z
    c = _contact(lwr7_truth, q, "link5_geom", 0.6, -1.0, direction=d / np.linalg.norm(d))
    plain = ContactEstimator(robot).estimate(q, c.tau)
    assert np.linalg.norm(plain.point - c.axis_point) > 0.02  # the normal model is off
    cost = ContactEstimator(robot).objective(q, c.tau)
    k = next(s for s in robot.segments if s.geom == "link5_geom")
    s_true = k.s_start + 0.6 * k.length / robot.total_length
    c_true = min(cost(s_true, p) for p in np.linspace(-np.pi, np.pi, 721))
    e = ContactEstimator(robot, model_error=1.1 * math.acos(1 - c_true)).estimate(q, c.tau)
    lo, hi = e.interval
    near = [np.linalg.norm(x.point - c.axis_point) for x in (e, *e.candidates)]
    assert lo <= s_true <= hi or min(near) < 0.02


@pytest.mark.parametrize("opts", [{"max_force": float("nan")}, {"max_force": 0.0},
                                  {"max_force": -5.0}, {"model_error": -0.1},
                                  {"model_error": float("nan")}, {"model_error": 2.0}])
def test_bad_max_force_or_model_error_is_refused_with_its_name(robot, opts):
    with pytest.raises(EstimatorError, match=next(iter(opts))):
        ContactEstimator(robot, **opts)


def test_the_candidate_bodies_shortcut_equals_the_made_candidates(lwr7_truth, robot):
    """``candidate_bodies`` of a fresh estimate (from the ambiguity's points, without
    Candidates) against the candidates made in full, and the verdict against that of a pickled copy
    (every field made, no shortcut): global searches and tracking steps, coaxial, ambiguous,
    rejected and implausible cases among them."""
    import pickle

    from estimator import EstimatorOptions, verdict

    rng = np.random.default_rng(11)
    seen: set[str] = set()
    geoms = ["link2_geom", "link4_geom", "link5_geom", "link6_geom", "link7_geom"]
    for i in range(24):
        q = lwr7_truth.random_q(rng)
        c = _contact(lwr7_truth, q, geoms[i % len(geoms)], float(rng.uniform(0.01, 0.99)),
                     float(rng.uniform(-3, 3)))
        opts = EstimatorOptions(noise_std=0.02 if i % 3 else 0.2,
                                max_force=10.0 if i % 4 == 0 else 1000.0)
        est = ContactEstimator(robot, opts)
        for k in range(4):
            tau = c.tau + rng.normal(0.0, 0.02, robot.nv)
            qk = q + 1e-3 * k
            fresh = est.estimate(qk, tau) if k == 0 else est.update(qk, tau)
            if fresh is None:
                continue
            v, codes, bodies = verdict(robot, fresh), fresh.codes, fresh.candidate_bodies
            full = pickle.loads(pickle.dumps(fresh))  # made in full, then copied
            assert v == verdict(robot, full)
            assert bodies == tuple(x.body for x in full.candidates)
            assert codes == tuple(r.code for r in full.reasons) == fresh.codes
            seen.update(codes)
            seen.add(v.word)
    assert {"coaxial", "implausible_force", "rival", "AMBIGUOUS", "LOCATED",
            "MODEL DOES NOT FIT"} <= seen, seen
