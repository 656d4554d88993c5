"""The fast paths of the search give the answers of the plain ones, on every link of the
three robots, noise-free and at 20 dB (truth from MuJoCo's mj_applyFT)."""

import pickle
import re

import mujoco
import numpy as np
import pytest

from app.truth import project
from conftest import LWR7, PLANAR4, REPO, MujocoTruth, snr_noise
from estimator import ContactEstimator, RobotModel, ambiguity, search
from estimator.objective import best_over_phi, cost_at, measure

PANDA = REPO / "assets" / "panda" / "panda.xml"
ROBOTS = {"lwr7": LWR7, "planar4": PLANAR4, "panda": PANDA}


def _contacts(path, n, seed):
    """n (q, tau) pairs: radial 20 N pushes on random cylinders (any link) at random poses."""
    truth = MujocoTruth(path)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = truth.random_q(rng)
        g = truth.cyl[rng.integers(len(truth.cyl))]
        c = truth.contact(q, g, rng.uniform(0.05, 0.95), rng.uniform(-np.pi, np.pi), 20.0)
        if np.linalg.norm(c.tau) > 1e-2:  # the base link's column makes no torque
            out.append((q, c.tau))
    return out


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def case(request):
    robot = RobotModel.from_mjcf(ROBOTS[request.param])
    return robot, _contacts(ROBOTS[request.param], 12, seed=70)


def _same(a: ambiguity.AmbiguityResult, b: ambiguity.AmbiguityResult):
    assert a.kind == b.kind and a.reason == b.reason
    assert a.valleys == b.valleys and a.interval == b.interval
    assert [(p.segment, p.t, p.cost, k) for p, k in a.candidates] == [
        (p.segment, p.t, p.cost, k) for p, k in b.candidates
    ]


def test_ambiguity_on_the_near_profile_equals_the_whole_profile(case):
    """search.near_profile keeps only what ambiguity.analyze looks at: the same candidates,
    valleys, interval, kind and reason, exactly, noise-free and at 20 dB."""
    robot, contacts = case
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(71)
    taken = judged = 0
    for q, tau in contacts:
        for snr in (None, 20.0):
            tau_in, sigma = (tau, 0.0) if snr is None else snr_noise(tau, snr, rng)
            meas = measure(robot.backbone(q), tau_in, robot.lengths)
            best, polished, prof, _ = search.profile_search(robot, meas, grid, 4)
            # The tolerance of the noise model, and a wide one (model error), both exact.
            for noise in (sigma, 0.05 * meas.tau_norm):
                tol_r, tol_f = ambiguity.rival_tolerance(meas.tau_norm, noise, 0.95, 1e-8)
                kw = dict(tol_rival=tol_r, tol_flat=tol_f, distance=0.02, max_candidates=8)
                whole = ambiguity.analyze(robot, meas, prof, best, polished, **kw)
                # What estimate() does: the sharp basins polished on the whole profile, their
                # nearest samples kept, no refinement on the reduced profile.
                more = [*polished, *ambiguity.unpolished_minima(
                    robot, prof, [best, *polished], best.cost + tol_r)]
                near = search.near_profile(prof, best, tol_r + tol_f,
                                           keep_idx=ambiguity.nearest_samples(prof, more))
                assert len(near.s) <= len(prof.s)
                _same(whole, ambiguity.analyze(robot, meas, near, best, more, refine=False,
                                               **kw))
                # One basin and nothing else within the tolerance: read off the whole
                # profile directly, the same answer (None: the full analysis runs).
                lone = ambiguity.lone_basin(robot, meas, prof, best, more,
                                            ambiguity.nearest_samples(prof, [best, *more]),
                                            **kw)
                if lone is not None:
                    _same(whole, lone)
                    taken += 1
                judged += 1
    # The fast path must be the usual case, not a branch the test never reaches (on this
    # sample 48-100 % of the answers per robot, panda lowest: a third is a margin below).
    assert taken >= judged / 3


def test_every_global_minimum_is_found_against_a_dense_scan(case):
    """estimate() with default options reaches the minimum of the profile sampled every
    0.1 mm (exact in phi): its cost is no worse (1e-9: below any noise-level difference)."""
    robot, contacts = case
    dense = ContactEstimator(robot, grid_spacing=1e-4)
    rng = np.random.default_rng(72)
    for q, tau in contacts:
        for snr in (None, 20.0):
            tau_in, sigma = (tau, 0.0) if snr is None else snr_noise(tau, snr, rng)
            e = ContactEstimator(robot, noise_std=sigma).estimate(q, tau_in)
            assert e is not None
            assert e.cost <= float(np.min(dense.profile(q, tau_in).cost)) + 1e-9


@pytest.mark.parametrize("name", ["lwr7", "panda"])
def test_a_basin_deeper_than_the_best_between_two_samples_is_found(name):
    """At 20 dB a sharp basin between two grid samples, beside a grid minimum that is within
    the noise tolerance already (so it was not polished as a rival), can be deeper than every
    polished minimum: estimate() still reaches the dense scan's minimum. Seed 74 holds such a
    contact on each arm (b9d2407 missed both; seeds 73-75, 240 contacts, find no other)."""
    robot = RobotModel.from_mjcf(ROBOTS[name])
    dense = ContactEstimator(robot, grid_spacing=1e-4)
    rng = np.random.default_rng(174)
    for q, tau in _contacts(ROBOTS[name], 40, seed=74):
        tau_in, sigma = snr_noise(tau, 20.0, rng)
        e = ContactEstimator(robot, noise_std=sigma).estimate(q, tau_in)
        assert e.cost <= float(np.min(dense.profile(q, tau_in).cost)) + 1e-9



@pytest.mark.parametrize("name", ["lwr7", "panda"])
def test_a_noise_free_flat_valley_is_not_polished_minimum_by_minimum(name):
    """Noise-free pushes on links 1-2 lie in flat valleys at cost 0 to rounding: the grid
    minima along such a plateau differ by rounding only, so none inside the best's valley is
    polished as "deeper than the best" (17-69 per estimate were, before COST_ROUND: the
    slowest 5 % of noise-free estimates); the answer is still the valley, and the true
    point lies in it (truth: MuJoCo's mj_applyFT)."""
    robot = RobotModel.from_mjcf(ROBOTS[name])
    truth = MujocoTruth(ROBOTS[name])
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(76)
    first = [g for g in truth.cyl
             if re.search(r"link[12]$", mujoco.mj_id2name(truth.m, mujoco.mjtObj.mjOBJ_BODY,
                                                           truth.m.geom_bodyid[g]))]
    seen = 0
    for _ in range(200):
        q = truth.random_q(rng)
        c = truth.contact(q, first[rng.integers(len(first))], rng.uniform(0.1, 0.9),
                          rng.uniform(-np.pi, np.pi), 20.0)
        if np.linalg.norm(c.tau) < 1e-2:
            continue
        e = ContactEstimator(robot).estimate(q, c.tau)
        if e is None or not e.valleys or e.cost > ambiguity.COST_ROUND:
            continue
        seen += 1
        meas = measure(robot.backbone(q), c.tau, robot.lengths)
        best, polished, prof, _ = search.profile_search(robot, meas, grid, 4)
        more = ambiguity.unpolished_minima(robot, prof, [best, *polished],
                                           best.cost + 1e-8, floor=best.cost)
        assert e.ambiguity == "valley"
        # A rival's sharp basin elsewhere (or at the valley's end) may be polished, not a
        # member of the plateau: none inside the valley by more than two grid steps.
        lo, hi = next(v for v in e.valleys if v[0] <= e.s <= v[1])
        pad = 0.004 / robot.total_length
        assert not [p.s for p in more if lo + pad < p.s < hi - pad]
        s_true = project(robot, q, c.axis_point, body=c.body).s
        assert any(lo - 1e-3 <= s_true <= hi + 1e-3 for lo, hi in e.valleys), (s_true,
                                                                               e.valleys)
    assert seen >= 5  # valleys are the rule on these links


def test_rank_one_closed_form_matches_a_brute_force_over_phi():
    """The single-direction form (a planar arm: G has rank one everywhere) equals the best
    of 20000 phi (grid error 1.2e-8) and its phi attains the cost."""
    robot = RobotModel.from_mjcf(PLANAR4)
    rng = np.random.default_rng(73)
    phi = np.linspace(-np.pi, np.pi, 20000, endpoint=False)
    for q, tau in _contacts(PLANAR4, 5, seed=74):
        meas = measure(robot.backbone(q), tau + rng.normal(0, 0.05, tau.shape), robot.lengths)
        k, t = robot.locate(rng.uniform(0, 1, 50))
        cost, phi_best, _, valid = best_over_phi(meas, k, t)
        brute = cost_at(meas, k[:, None], t[:, None], phi[None, :]).min(axis=1)
        assert np.all(valid)
        assert np.max(np.abs(cost - brute)) < 2e-8
        assert np.max(np.abs(cost_at(meas, k, t, phi_best) - cost)) < 1e-12
        for i in range(0, 50, 10):  # the scalar tracking path agrees with the vector one
            p = search._point_at(robot, meas, int(k[i]), float(t[i]))
            assert p.cost == pytest.approx(cost[i], abs=1e-14)
            assert p.phi == pytest.approx(phi_best[i], abs=1e-12)


def test_results_filled_directly_are_those_the_dataclasses_build():
    """The estimator fills its results' and the search's Points' fields directly
    (search.filled): every field is there, equal to what the
    dataclass's own __init__ makes of the same values (its __post_init__'s Contact
    included), frozen, and the arrays read-only; on global estimates with candidates, on
    tracking steps, on polished and scalar profile points."""
    import dataclasses

    from estimator.estimator import Contact, ContactEstimate

    robot = RobotModel.from_mjcf(LWR7)
    rng = np.random.default_rng(75)
    seen = set()
    for q, tau in _contacts(LWR7, 6, seed=76):
        tau_n, sigma = snr_noise(tau, 20.0, rng)
        est = ContactEstimator(robot, noise_std=sigma)
        for e in (est.estimate(q, tau_n), est.update(q, tau_n), est.update(q, tau_n)):
            seen.add((e.method, bool(e.candidates)))
            for obj in (e, *e.contacts, *e.candidates):
                names = {f.name for f in dataclasses.fields(obj)}
                for name in names:  # the lazy fields (results.lazy_fields) made on read
                    getattr(obj, name)
                # Every field made; what may stay lazy is a shortcut to a property's value
                # (a leading underscore: ContactEstimate.candidate_bodies), not a field.
                left = [k for k in vars(obj).get("_lazy", ()) if not k.startswith("_")]
                assert set(vars(obj)) - {"_lazy"} == names and not left, left
                with pytest.raises(dataclasses.FrozenInstanceError):
                    obj.s = 0.0
                assert not (obj.point.flags.writeable or obj.force.flags.writeable
                            or obj.surface_point.flags.writeable)
            assert e.candidate_bodies == tuple(c.body for c in e.candidates)
            built = ContactEstimate(**{f.name: getattr(e, f.name)
                                       for f in dataclasses.fields(e) if f.name != "contacts"})
            assert type(e.contacts[0]) is Contact and len(e.contacts) == 1
            for f in dataclasses.fields(Contact):
                assert getattr(e.contacts[0], f.name) is getattr(built.contacts[0], f.name)
            assert not e.tau_explained.flags.writeable
    assert {("profile", True), ("local", False)} <= seen
    # Unread lazy fields pickle as their values (the thunks do not travel).
    e = ContactEstimator(robot, noise_std=sigma).estimate(q, tau_n)
    back = pickle.loads(pickle.dumps(e))
    assert "_lazy" not in vars(back) and back.reasons == e.reasons
    assert [c.s for c in back.candidates] == [c.s for c in e.candidates]
    meas = measure(robot.backbone(q), tau, robot.lengths)
    for p in (search._point_at(robot, meas, 3, 0.05),
              *search.polish(robot, meas, np.array([2, 4]), np.array([0.0, 0.01]),
                             np.array([0.02, 0.03]))[0]):
        built = search.Point(**{f.name: getattr(p, f.name) for f in dataclasses.fields(p)})
        assert vars(p) == vars(built) and p.tangential == (0.0, 0.0)
        with pytest.raises(dataclasses.FrozenInstanceError):
            p.cost = 0.0


def test_the_whole_profile_look_samples_only_segments_that_can_hold_a_rival(case):
    """update()'s look outside its windows (tracker._unseen_rival) samples only the segments
    whose bound 1 - |m_S| (m on the joints that move the segment) is within its limit: the
    bound holds below every sample of the whole profile and below a brute force over phi
    between the samples, and on sliding tracks of a moving arm, clean and 20 dB, the look
    answers as the look on the whole profile does, every time."""
    from estimator import tracker as tracker_mod

    robot, contacts = case
    rng = np.random.default_rng(77)
    grid = search.make_grid(robot, 0.002)
    for q, tau in contacts[:6]:
        meas = measure(robot.backbone(q), tau, robot.lengths)
        floor = 1.0 - np.sqrt(meas.state.support @ (meas.m * meas.m))
        prof = search.sample_profile(meas, grid)
        assert (prof.cost[prof.valid] >= floor[prof.segment[prof.valid]] - 1e-12).all()
        k = rng.integers(len(robot.segments), size=400)
        t = rng.uniform(0.0, 1.0, 400) * robot.lengths[k]
        phi = np.linspace(-np.pi, np.pi, 64, endpoint=False)
        dense = cost_at(meas, k[None, :], t[None, :], phi[:, None]).min(axis=0)
        assert (dense >= floor[k] - 1e-12).all()
    looks, plain = [0, 0], tracker_mod.Tracker._unseen_rival

    def both(self, meas, point, limit, seen, sharp_inside):
        got = plain(self, meas, point, limit, seen, sharp_inside)
        self._look_profile = lambda meas, limit: search.sample_profile(meas, self.grid)
        try:
            whole = plain(self, meas, point, limit, seen, sharp_inside)
        finally:
            del self._look_profile
        looks[0] += 1
        looks[1] += got != whole
        return got

    mp = pytest.MonkeyPatch()
    mp.setattr(tracker_mod.Tracker, "_unseen_rival", both)
    try:
        for q0, tau0 in contacts[:4]:
            for snr in (None, 20.0):
                sigma = snr_noise(tau0, snr, rng)[1] if snr else 0.0
                est = ContactEstimator(robot, noise_std=sigma)
                dq = rng.uniform(-2e-4, 2e-4, q0.shape)
                for i in range(25):  # the arm moving, the torques scaled a little each step
                    noise = rng.normal(0.0, sigma, tau0.shape) if sigma else 0.0
                    est.update(q0 + i * dq, tau0 * (1.0 + 0.002 * i) + noise)
    finally:
        mp.undo()
    assert looks[0] > 20 and looks[1] == 0


def test_the_look_in_one_stretch_answers_as_the_sample_by_sample_lookup():
    """tracker._unseen_rival's one-stretch shortcut (every sample within the limit inside the
    local window where the lowest and highest are) answers as the sample-by-sample lookup,
    reached by handing the same stretch twice: on seeded tracks of a static push with
    0.02 N m noise and of a moving arm (lwr7, panda; the estimator's default options, whose
    unambiguous answers take the look every step), every look, on the window and on a part
    of it that leaves out the samples of the best's basin below it (a rival then found)."""
    from estimator import tracker as tracker_mod

    plain, looks = tracker_mod.Tracker._unseen_rival, [0, 0, 0]

    def both(self, meas, point, limit, seen, sharp_inside):
        got = plain(self, meas, point, limit, seen, sharp_inside)
        if len(seen) == 1:  # the window, and a part of it that leaves the best's basin out
            for part in (seen, [(point.s + 1e-9, seen[0][1])]):
                one = plain(self, meas, point, limit, part, sharp_inside)
                looks[0] += 1
                looks[1] += one != plain(self, meas, point, limit, part * 2, sharp_inside)
                looks[2] += one
        return got

    rng = np.random.default_rng(79)
    mp = pytest.MonkeyPatch()
    mp.setattr(tracker_mod.Tracker, "_unseen_rival", both)
    try:
        for path in (LWR7, PANDA):
            robot = RobotModel.from_mjcf(path)
            for q0, tau0 in _contacts(path, 4, seed=78):
                dq = rng.uniform(-2e-4, 2e-4, q0.shape)
                for moving in (False, True):
                    est = ContactEstimator(robot, noise_std=0.02)
                    for i in range(40):
                        q = q0 + i * dq if moving else q0
                        est.update(q, tau0 + rng.normal(0.0, 0.02, tau0.shape))
    finally:
        mp.undo()
    assert looks[0] > 200 and looks[1] == 0 and 0 < looks[2] < looks[0]
