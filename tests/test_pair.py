"""Two contacts at once (max_contacts=2): MuJoCo truth with two mj_applyFT forces, judged by
an independent scan (testsupport.pair_truth: MuJoCo Jacobians, SVD least squares on a 5 mm
axis grid of pairs, scipy polish), never by the estimator's own pair search."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LWR7, PANDA, PLANAR4, snr_noise
from estimator import Candidate, Contact, ContactEstimator, EstimatorError, RobotModel
from testsupport.pair_truth import PairTruth, pair_distance

# [m] An exact explanation this far from the estimate must be flagged: the estimator's 2 cm
# plus 5 mm (as tests/test_rivals.py).
FAR = 0.025
# [m] Noise-free, a pair without rivals is found to the polish's convergence (about 1e-7 m
# in s); 1 mm leaves room for a slow, flat basin, and is 5x tighter than the target.
# Seven torques for six unknowns: two exact pairs can lie a few mm apart, under the 2 cm
# that makes a rival; such an estimate is checked for exactness by MuJoCo instead.
TOL_POINT = 1e-3
# chi-square quantile, 4 dof (nv - 3), 1 - 1e-3: a double below it is one force within noise.
CHI2_4_999 = 18.4668


def _double(truth: PairTruth, rng, geoms=None, sep=0.05):
    """(q, two true contacts 5 cm or more apart, on ``geoms`` or any cylinder)."""
    geoms = truth.cyl if geoms is None else geoms
    q = truth.random_q(rng)
    while True:
        cs = [truth.contact(q, int(rng.choice(geoms)), rng.uniform(0.1, 0.9),
                            rng.uniform(-np.pi, np.pi), rng.uniform(10.0, 30.0))
              for _ in range(2)]
        if np.linalg.norm(cs[0].axis_point - cs[1].axis_point) >= sep:
            return q, cs


def _points(e) -> np.ndarray:
    return np.array([c.point for c in e.contacts])


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_two_forces_recovered_noise_free_where_no_other_pair_explains_them(path):
    truth, robot = PairTruth(path), RobotModel.from_mjcf(path)
    est = ContactEstimator(robot, max_contacts=2)
    rng = np.random.default_rng(7)
    checked = near = 0
    for _ in range(40):
        q, cs = _double(truth, rng, geoms=truth.cyl[-4:])  # the distal links: fewer rivals
        tau = truth.torques(q, cs)
        T = np.array([c.axis_point for c in cs])
        if truth.one_explains(q, tau):
            continue
        if any(pair_distance(p, T) >= 0.02 for p, _ in truth.exact_pairs(q, tau)):
            continue
        e = est.estimate(q, tau)
        checked += 1
        assert len(e.contacts) == 2 and e.method == "pair"
        np.testing.assert_allclose(e.tau_explained, tau, atol=1e-6 * np.linalg.norm(tau))
        err = pair_distance(_points(e), T)
        if err > TOL_POINT:
            # Another exact pair closer than 2 cm (the same contacts by the rival rule):
            # MuJoCo alone confirms that forces at the estimated points make tau exactly.
            assert err < 0.02 and truth.residual_at(q, tau, _points(e)) < 1e-9
            near += 1
            continue
        for c in cs:  # each true force, at the estimated contact nearest its point
            got = min(e.contacts, key=lambda x: np.linalg.norm(x.point - c.axis_point))
            np.testing.assert_allclose(got.force, c.force, atol=1e-3 * np.linalg.norm(c.force))
    assert checked >= 5  # enough pairs without rivals to mean something
    assert near <= 0.2 * checked, f"{near} of {checked} at another exact pair under 2 cm"


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_every_exact_pair_far_from_the_estimate_is_flagged(path):
    truth, robot = PairTruth(path), RobotModel.from_mjcf(path)
    est = ContactEstimator(robot, max_contacts=2)
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(25):
        q, cs = _double(truth, rng)
        tau = truth.torques(q, cs)
        if truth.one_explains(q, tau):  # one contact is the parsimonious answer
            continue
        e = est.estimate(q, tau)
        assert len(e.contacts) == 2  # the pair search finds an exact pair (the truth is one)
        T = np.array([c.axis_point for c in cs])
        exact = [p for p, _ in truth.exact_pairs(q, tau)] + [T]
        far = [p for p in exact if pair_distance(p, _points(e)) >= FAR]
        if not far:
            continue
        checked += 1
        assert e.ambiguous, f"exact pair {far[0].round(3).tolist()} not flagged"
        assert e.ambiguity in ("valley", "rival", "uncertain")
        assert {r.code for r in e.reasons} & {"valley", "rival", "uncertain"}
    assert checked >= 5


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_one_contact_is_not_split_at_40_db(path):
    truth, robot = PairTruth(path), RobotModel.from_mjcf(path)
    rng = np.random.default_rng(3)
    ones, n = 0, 0
    while n < 40:
        q = truth.random_q(rng)
        c = truth.contact(q, int(rng.choice(truth.cyl)), rng.uniform(0.05, 0.95),
                          rng.uniform(-np.pi, np.pi), 20.0)
        if np.linalg.norm(c.tau) < 1e-3:  # a push no joint feels
            continue
        tau, sigma = snr_noise(c.tau, 40, rng)
        e = ContactEstimator(robot, noise_std=sigma, max_contacts=2).estimate(q, tau)
        n += 1
        ones += e is not None and len(e.contacts) == 1 and e.selection.startswith("one")
    # The test splits a true single contact with probability split_significance (1e-3):
    # every one of 40 stays one.
    assert ones == n


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_two_contacts_are_not_forced_into_one_at_40_db(path):
    truth, robot = PairTruth(path), RobotModel.from_mjcf(path)
    rng = np.random.default_rng(5)
    twos, n = 0, 0
    while n < 25:
        q, cs = _double(truth, rng)
        tau0 = truth.torques(q, cs)
        tau, sigma = snr_noise(tau0, 40, rng)
        r1 = truth.single_residual(q, tau0) * np.linalg.norm(tau0)
        # Only doubles one force cannot explain within the noise, by a margin of 2 on the
        # test's quantile (the noise draws the statistic around its noise-free value).
        if (r1 / sigma) ** 2 < 2 * CHI2_4_999:
            continue
        e = ContactEstimator(robot, noise_std=sigma, max_contacts=2).estimate(q, tau)
        n += 1
        twos += len(e.contacts) == 2 and e.selection.startswith("two")
    assert twos >= 0.95 * n, f"{twos} of {n} doubles estimated as two"


def test_the_api_shape(panda_truth):
    robot = RobotModel.from_mjcf(PANDA)
    est = ContactEstimator(robot, max_contacts=2)
    rng = np.random.default_rng(2)
    q, cs = _double(panda_truth, rng, geoms=panda_truth.cyl[-4:])
    tau = sum(c.tau for c in cs)
    e = est.estimate(q, tau)
    assert est.options.max_contacts == 2
    assert len(e.contacts) == 2 and all(isinstance(c, Contact) for c in e.contacts)
    assert e.contacts[0].amplitude >= e.contacts[1].amplitude  # strongest first
    assert (e.s, e.body, e.amplitude) == (e.contacts[0].s, e.contacts[0].body,
                                          e.contacts[0].amplitude)
    for c in e.contacts:
        assert c.point.shape == c.force.shape == c.surface_point.shape == (3,)
        assert c.tau_explained.shape == (robot.nv,) and not c.tau_explained.flags.writeable
        assert all(isinstance(x, Candidate) for x in c.candidates)
        assert c.interval[0] <= c.s <= c.interval[1]
    np.testing.assert_allclose(e.contacts[0].tau_explained + e.contacts[1].tau_explained,
                               e.tau_explained)
    assert all(len(p) == 2 for p in e.rival_pairs)
    assert e.selection.startswith("two contacts")
    one = est.estimate(q, cs[0].tau)
    assert len(one.contacts) == 1 and one.contacts[0].s == one.s
    np.testing.assert_array_equal(one.contacts[0].point, one.point)


def test_a_pair_estimate_keeps_its_samples_with_keep_samples(panda_truth):
    """Issue 25: max_contacts=2 ignored keep_samples (a pair estimate's ``samples`` came
    back empty). A pair estimate now keeps its one-contact search's samples: the profile's
    (s, phi) on its grid, as ContactEstimator.profile() gives them on the same torques (an
    independent call), and nothing without the option."""
    robot = RobotModel.from_mjcf(PANDA)
    q, cs = _double(panda_truth, np.random.default_rng(2), geoms=panda_truth.cyl[-4:])
    tau = sum(c.tau for c in cs)
    e = ContactEstimator(robot, max_contacts=2, keep_samples=True).estimate(q, tau)
    assert len(e.contacts) == 2 and e.method == "pair"
    prof = ContactEstimator(robot).profile(q, tau)
    assert e.samples.shape == (len(prof.s), 2) and not e.samples.flags.writeable
    np.testing.assert_array_equal(e.samples[:, 0], prof.s)
    np.testing.assert_array_equal(e.samples[:, 1], prof.phi)
    plain = ContactEstimator(robot, max_contacts=2).estimate(q, tau)
    assert len(plain.contacts) == 2 and plain.samples.shape == (0, 2)


def test_max_contacts_1_is_the_single_contact_estimator(lwr7_truth):
    robot = RobotModel.from_mjcf(LWR7)
    rng = np.random.default_rng(4)
    q, cs = _double(lwr7_truth, rng)
    for tau in (cs[0].tau, cs[0].tau + cs[1].tau):
        a = ContactEstimator(robot, noise_std=0.01).estimate(q, tau)
        b = ContactEstimator(robot, noise_std=0.01, max_contacts=1).estimate(q, tau)
        for f in ("s", "phi", "cost", "amplitude", "ambiguity", "fit_pvalue", "selection"):
            assert getattr(a, f) == getattr(b, f)
        assert len(a.contacts) == 1 and a.rival_pairs == () and a.selection == ""
        assert [x.s for x in a.candidates] == [x.s for x in b.candidates]


@pytest.mark.parametrize("bad", [0, 3, 1.5, True, "2", None])
def test_max_contacts_refuses_anything_but_1_or_2(bad):
    robot = RobotModel.from_mjcf(LWR7)
    with pytest.raises(EstimatorError, match="max_contacts"):
        ContactEstimator(robot, max_contacts=bad)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, float("nan"), "0.01", True])
def test_split_significance_refuses_anything_outside_0_1(bad):
    robot = RobotModel.from_mjcf(LWR7)
    with pytest.raises(EstimatorError, match="split_significance"):
        ContactEstimator(robot, max_contacts=2, split_significance=bad)


def test_two_contacts_refused_with_the_cone_and_on_too_few_joints():
    with pytest.raises(EstimatorError, match="max_contacts.*normal"):
        ContactEstimator(RobotModel.from_mjcf(LWR7), max_contacts=2, force_model="cone")
    with pytest.raises(EstimatorError, match="max_contacts.*at least 5 joints.*got 4"):
        ContactEstimator(RobotModel.from_mjcf(PLANAR4), max_contacts=2)


def test_two_contact_estimates_refuse_bad_vectors_and_give_none_below_onset():
    robot = RobotModel.from_mjcf(LWR7)
    est = ContactEstimator(robot, max_contacts=2, noise_std=0.01)
    with pytest.raises(EstimatorError, match="tau_ext"):
        est.estimate(np.zeros(7), np.full(7, np.nan))
    with pytest.raises(EstimatorError, match="q"):
        est.estimate(np.zeros(6), np.ones(7))
    assert est.estimate(np.zeros(7), np.full(7, 1e-4)) is None
    assert est.update(np.zeros(7), np.zeros(7)) is None


def test_tracking_a_pair_local_steps_and_the_second_contact_s_onset_and_release():
    robot = RobotModel.from_mjcf(PANDA)
    truth = PairTruth(PANDA)
    rng = np.random.default_rng(7)
    while True:  # a pair with no exact rival (independent scan), so that it is tracked locally
        q = truth.random_q(rng)
        g = [int(x) for x in rng.choice(truth.cyl[-4:], 2)]
        frac, phi = rng.uniform(0.1, 0.9, 2), rng.uniform(-np.pi, np.pi, 2)

        def pushes(qi, g=g, frac=frac, phi=phi):
            return [truth.contact(qi, g[j], frac[j], phi[j], 20.0 - 5 * j) for j in range(2)]

        cs = pushes(q)
        tau = truth.torques(q, cs)
        T = np.array([c.axis_point for c in cs])
        if (np.linalg.norm(T[0] - T[1]) >= 0.05 and not truth.one_explains(q, tau)
                and not any(pair_distance(p, T) >= 0.02 for p, _ in truth.exact_pairs(q, tau))):
            break
    est = ContactEstimator(robot, max_contacts=2)
    events, errors = [], []
    for i in range(12):  # the arm moves slowly; the second push leaves at step 6, back at 9
        qi = q + 0.001 * i
        c0, c1 = pushes(qi)
        second = i < 6 or i >= 9
        e = est.update(qi, c0.tau + (c1.tau if second else 0.0))
        events.append(est.last_event)
        if second:
            errors.append(pair_distance(_points(e), np.array([c0.axis_point, c1.axis_point]))
                          if len(e.contacts) == 2 else np.inf)
        else:
            assert len(e.contacts) == 1 and np.linalg.norm(e.point - c0.axis_point) < 1e-3
    assert events[0] == "onset" and events[6] == "second_release" and events[9] == "second_onset"
    assert "local" in events[1:6], events
    assert max(errors) < 1e-3, errors


def test_a_tracked_pair_that_drifts_to_a_rival_pair_is_flagged():
    """The ``two`` recording's scenario (lwr7, 20 N on link5 held, 15 N sliding along link7,
    60 dB): local pair steps once slid into a rival pair's basin and drifted to link4 + link6,
    167 mm from the truth, with nothing flagged. Every tracked answer more than 2 cm from the
    nearest true contact must now be flagged (a rival pair), so no confident wrong pair."""
    from app.recording.cli import _sigma, two_samples
    from app.sim import add_noise

    robot, samples = two_samples(120)
    sigma = _sigma([s.tau_clean for s in samples], 60.0)
    rng = np.random.default_rng(0)
    est = ContactEstimator(robot, noise_std=sigma, max_contacts=2)
    wrong, pairs = [], 0
    for i, smp in enumerate(samples):
        tau, _ = add_noise(smp.tau_clean, sigma=sigma, rng=rng)
        e = est.update(smp.q, tau)
        if e is None:
            continue
        pairs += len(e.contacts) == 2
        truths = [t for t in (smp.truth, smp.second) if t is not None]
        err = max(min(np.linalg.norm(c.surface_point - t.surface_point) for t in truths)
                  for c in e.contacts)
        if err > 0.02 and not e.ambiguous:
            wrong.append((i, est.last_event, round(1e3 * err, 1)))
    assert pairs >= 40, pairs  # the pair is tracked (60 steps with two pushes)
    assert wrong == [], wrong
