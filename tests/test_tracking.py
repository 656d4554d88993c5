"""update(): detection with hysteresis, local tracking of a moving contact, fallbacks."""

import re
from collections import Counter

import numpy as np
import pytest

from conftest import LWR7, PANDA, PLANAR4, MujocoTruth, snr_noise
from estimator import (
    ContactDetector,
    ContactEstimator,
    DetectionThresholds,
    EstimatorError,
    RobotModel,
    ambiguity,
    search,
    window,
)
from estimator.ambiguity import rival_tolerance
from estimator.objective import measure


@pytest.fixture(scope="module")
def lwr():
    return RobotModel.from_mjcf(LWR7)


def _tau(robot, q, s, phi, f):
    return robot.point_jacobian(q, s).T @ (f * robot.direction(q, s, phi))


def test_tracking_follows_a_slowly_moving_contact(lwr):
    """600 steps: the contact slides from link4 over link5 to link6 and turns; noise-free.
    Every step must be within 1 mm; almost all steps must be local (cheap) ones."""
    est = ContactEstimator(lwr)
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])
    s_path = np.linspace(0.62, 0.95, 600)  # crosses the link4/5 and link5/6 boundaries
    events = []
    for i, s in enumerate(s_path):
        phi = 0.5 + 0.8 * np.sin(i / 100)
        e = est.update(q, _tau(lwr, q, s, phi, 15.0))
        events.append(est.last_event)
        assert e is not None
        assert np.linalg.norm(e.point - lwr.point(q, s)) < 1e-3, f"step {i}, {est.last_event}"
    assert events[0] == "onset"
    assert events.count("local") >= 590
    assert {lwr.segment_at(s).body for s in s_path} >= {"link4", "link5", "link6"}


def test_tracking_falls_back_to_global_when_the_contact_jumps(lwr):
    est = ContactEstimator(lwr)
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])
    est.update(q, _tau(lwr, q, 0.7, 0.3, 10.0))
    e = est.update(q, _tau(lwr, q, 0.97, -1.0, 10.0))  # 28 cm further, far outside the window
    assert est.last_event == "global" and est.last_fallback in ("edge", "jump")
    assert np.linalg.norm(e.point - lwr.point(q, 0.97)) < 1e-3


def test_no_contact_and_hysteresis(lwr):
    est = ContactEstimator(lwr, min_torque=1.0, release_ratio=0.5)
    q = np.zeros(7) + 0.3
    direction = _tau(lwr, q, 0.8, 0.2, 1.0)
    direction /= np.linalg.norm(direction)
    assert est.estimate(q, np.zeros(7)) is None  # zero torque: "no contact", not an error
    assert est.update(q, 0.9 * direction) is None
    assert est.update(q, 1.2 * direction) is not None and est.last_event == "onset"
    # Between off (0.5) and on (1.0): stays on.
    assert est.update(q, 0.7 * direction) is not None
    assert est.update(q, 0.4 * direction) is None and est.last_event == "release"
    assert est.update(q, 0.7 * direction) is None  # below on: stays off
    est.reset()
    assert est.last is None


def test_detector_thresholds_scale_with_noise():
    th = DetectionThresholds.from_noise(nv=7, noise_std=0.1, min_torque=0.05, onset_sigmas=5)
    assert th.on == pytest.approx(5 * 0.1 * np.sqrt(7))
    assert th.off < th.on
    d = ContactDetector(th)
    states = [d.update(x) for x in [0.0, th.on * 1.01, th.on * 0.9, th.off * 0.99, th.on * 0.9]]
    assert states == [False, True, True, False, False]


def test_planar_tracking(lwr):
    robot = RobotModel.from_mjcf(PLANAR4)
    est = ContactEstimator(robot)
    q = np.array([0.4, -0.7, 0.9, -0.5])
    for i, s in enumerate(np.linspace(0.5, 0.9, 200)):
        J = robot.point_jacobian(q, s)
        u = robot.direction(q, s, 0.0)
        e = est.update(q, J.T @ (8.0 * u))
        assert np.linalg.norm(e.point - robot.point(q, s)) < 1e-3, i
        assert e.force @ u > 0


@pytest.mark.parametrize("which", ["lwr7", "planar4"])
def test_paper_style_nlopt_tracking_follows_too(which):
    """The paper's combined method: DIRECT on onset, a gradient-based local search after."""
    robot = RobotModel.from_mjcf(LWR7 if which == "lwr7" else PLANAR4)
    est = ContactEstimator(robot, method="direct", local_method="nlopt")
    q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])[: robot.nq]
    for i, s in enumerate(np.linspace(0.75, 0.9, 150)):
        e = est.update(q, _tau(robot, q, s, 0.4 + 0.002 * i if which == "lwr7" else 0.0, 12.0))
        assert np.linalg.norm(e.point - robot.point(q, s)) < 1e-3, (i, est.last_event)
    assert e.method == "local"


def _agrees(robot, local, glob, options) -> bool:
    """A local answer is as honest as the global one on the same sample: the same ambiguity
    kind, a best cost within the global answer's rival tolerance of the global best's (the
    margin within which the analysis calls two explanations equal), and the global best
    inside the reported set (within the ambiguity distance of the best or a candidate, or
    inside a valley or the interval)."""
    tol = rival_tolerance(glob.tau_norm, glob.noise_std, options.confidence,
                          options.cost_tol, options.model_error)[0]
    if local.ambiguity != glob.ambiguity or local.cost > glob.cost + tol:
        return False
    near = [local.point, *(c.point for c in local.candidates)]
    spans = [local.interval, *local.valleys]
    return (any(np.linalg.norm(p - glob.point) < options.ambiguity_distance for p in near)
            or any(lo - 1e-9 <= glob.s <= hi + 1e-9 for lo, hi in spans))


def _slide(truth, robot, q, g, frac0, phi0, steps, rng, snr_db):
    """update() on a contact that MuJoCo makes, sliding 1 mm and 0.5 deg a step along geom
    g; returns [(event, local answer, global estimate() of the same sample)]."""
    half = truth.m.geom_size[g][1]
    c0 = truth.contact(q, g, frac0, phi0, 20.0)
    sigma = float(np.sqrt(np.mean(c0.tau**2)) / 10 ** (snr_db / 20)) if snr_db else 0.0
    est, ref = ContactEstimator(robot, noise_std=sigma), ContactEstimator(robot, noise_std=sigma)
    out = []
    for i in range(steps):
        frac = frac0 + i * 1e-3 / (2 * half)
        tau = truth.contact(q, g, frac, phi0 + np.radians(0.5) * i, 20.0).tau
        if sigma:
            tau = tau + rng.normal(0.0, sigma, tau.shape)
        e = est.update(q, tau)
        out.append((est.last_event, e, ref.estimate(q, tau) if e is not None else None))
    return out


@pytest.mark.parametrize("path, links, snr_db", [
    (LWR7, ("link1", "link2", "link3"), None),  # flat valleys
    (LWR7, ("link1", "link2", "link3"), 20.0),
    (PANDA, None, 20.0),  # rivals within the noise
    (PLANAR4, None, 20.0),  # noise basins wider than local_window: the windows widen
    (LWR7, ("link7",), 20.0),  # noise basins that reach the tip: judged on the window
])
def test_ambiguous_answers_track_locally_and_agree_with_the_global_search(path, links, snr_db):
    """Valleys and rivals no longer force a global search every step: the local step judges
    the windows around the best, the valleys and the candidates as the global search judges
    the whole profile. On seeded MuJoCo tracks, every local answer agrees with estimate()
    on the same sample, and most steps are local."""
    truth, robot = MujocoTruth(path), RobotModel.from_mjcf(path)
    rng = np.random.default_rng(3)
    geoms = [g for g in truth.cyl
             if links is None or truth.m.body(truth.m.geom_bodyid[g]).name in links]
    events, checked = [], 0
    for _ in range(6):
        q, g = truth.random_q(rng), int(rng.choice(geoms))
        track = _slide(truth, robot, q, g, rng.uniform(0.1, 0.4), rng.uniform(-np.pi, np.pi),
                       30, rng, snr_db)
        for event, e, glob in track:
            events.append(event)
            if event == "local" and glob is not None and e.ambiguity:
                checked += 1
                assert _agrees(robot, e, glob, ContactEstimator(robot).options), (
                    f"{truth.geom_name(g)}: local {e.ambiguity!r} s={e.s:.4f} cost={e.cost:.3g}"
                    f" vs global {glob.ambiguity!r} s={glob.s:.4f} cost={glob.cost:.3g}")
    assert checked >= 40  # enough ambiguous local answers to mean something
    contact = [ev for ev in events if ev]  # link1's own joint axis: no torque, no contact
    assert events.count("local") >= 0.5 * len(contact), Counter(events)


def test_the_issue_rival_tracks_locally_with_its_rival(panda_truth):
    """Issue 10's case (panda_link3, an exact rival on panda_link4 12 cm away), sliding:
    the local steps keep reporting the rival, as the global search does."""
    robot = RobotModel.from_mjcf(PANDA)
    q = np.array([-1.4744, 0.9467, -1.6707, -0.5763, -2.5339, 3.0946, -1.944])
    k, t = robot.locate(0.3751)
    seg = robot.segments[int(k)]
    g = next(g for g in panda_truth.cyl if panda_truth.geom_name(g) == seg.geom)
    half = panda_truth.m.geom_size[g][1]
    track = _slide(panda_truth, robot, q, g, float(t) / seg.length, -1.1515, 10, None, None)
    assert half > 0 and track[0][0] == "onset" and track[0][1].ambiguity == "rival"
    local = [(e, glob) for event, e, glob in track if event == "local"]
    assert len(local) >= 5
    for e, glob in local:
        assert _agrees(robot, e, glob, ContactEstimator(robot).options)
        assert e.ambiguity == "rival" and "rival" in e.codes



def test_a_rival_that_appears_while_the_arm_moves_is_reported_by_the_local_steps(panda_truth):
    """Noise-free, on a slowly moving Panda (every joint by up to 2e-4 rad a step), a push
    sliding along panda_link3: after a few steps an exact rival appears on panda_link4
    7-12 cm away, and its basin (narrower than the grid) drifts 4-5 mm a step. The watched
    minima follow their basins, so the local steps report the rival as the global search
    does: at most a step or two late (one watched minimum is followed per step), where a
    fixed watch missed it on 17 steps in a row (the tracks of benchmarks.mix, seed 0)."""
    robot = RobotModel.from_mjcf(PANDA)
    q0 = np.array([-1.7417025007965012, 0.4812427491550904, 0.6823234750145196,
                   -1.2936911162666207, -0.5392336352592721, 3.36708516634026,
                   2.2289987632581942])
    dq = np.array([-5.92e-06, 1.923e-04, 1.847e-04, 8.99e-05, 1.65e-05, -8.92e-05, -1.357e-04])
    k, t0 = robot.locate(0.3828651040629465)
    seg = robot.segments[int(k)]
    g = next(g for g in panda_truth.cyl if panda_truth.geom_name(g) == seg.geom)
    est, ref = ContactEstimator(robot), ContactEstimator(RobotModel.from_mjcf(PANDA))
    hidden, rival = [], 0
    for i in range(24):
        q = q0 + i * dq
        frac = (float(t0) + i * 1e-3) / seg.length
        tau = panda_truth.contact(q, g, frac, -1.3797324654074306 + np.radians(0.5) * i,
                                  15.0).tau
        e, glob = est.update(q, tau), ref.estimate(q, tau)
        rival += glob.ambiguity == "rival"
        if est.last_event == "local" and glob.ambiguity == "rival" and e.ambiguity != "rival":
            hidden.append(i)
    assert rival >= 10, rival  # the rival is there for most of the track
    assert len(hidden) <= 2, hidden


def test_a_rival_that_sinks_from_far_above_is_flagged_by_the_next_local_step(panda_truth):
    """Issue 25: noise-free, on a slowly moving Panda, a push sliding along panda_link4
    (MuJoCo's torques): a basin at the start of panda_link3's second cylinder, 1e-2 above
    the best when the last global search ran (no watched minimum there), sinks to an exact
    rival 10-12 cm away by step 91. update() used to answer "unambiguous" for the 9 steps
    where estimate() on the same torques flags the rival (the hunt of benchmarks.mix-style
    tracks, seed 1, track 4); the local step now looks at the whole profile outside its
    window (a sample, or a basin narrower than the grid, polished, within twice the
    tolerance) and goes to the global search: update() and estimate() agree on every step
    about being ambiguous."""
    robot = RobotModel.from_mjcf(PANDA)
    q0 = np.array([0.4308448188056673, -0.6766403506061166, 1.575581969414881,
                   -1.547994690937943, 0.050477383943817795, 2.6306391064297685,
                   -1.6321207771523925])
    dq = np.array([4.548677536103492e-05, 0.00013174245032263258, -7.775780331008319e-07,
                   7.700725273198937e-05, -6.438985014027598e-05, 9.131401569505572e-06,
                   -0.00011351064359239422])
    start = 76  # the track's step 76: the contact at s = 0.5239 - 76 mm of arc
    k, t0 = robot.locate(0.523896791884882 - start * 1e-3 / robot.total_length)
    seg = robot.segments[int(k)]
    g = next(g for g in panda_truth.cyl if panda_truth.geom_name(g) == seg.geom)
    est, ref = ContactEstimator(robot), ContactEstimator(RobotModel.from_mjcf(PANDA))
    disagree, rival = [], 0
    for i in range(start, start + 24):
        q = q0 + i * dq
        frac = (float(t0) - (i - start) * 1e-3) / seg.length
        tau = panda_truth.contact(q, g, frac, 2.464517295828916 + np.radians(0.5) * i,
                                  15.0).tau
        e, glob = est.update(q, tau), ref.estimate(q, tau)
        rival += glob.ambiguity == "rival"
        if e.ambiguous != glob.ambiguous:
            disagree.append((i, est.last_event, e.ambiguity, glob.ambiguity))
    assert rival >= 8, rival  # the rival is there for the last third of the track
    assert disagree == []


def test_detector_and_thresholds_refuse_bad_input_with_an_estimator_error():
    """Issue 25: ContactDetector raised plain ValueError/TypeError and from_noise(nan) gave
    thresholds of 0 (every sample a contact); each is now an EstimatorError naming the
    input, what was expected and what came, and the detector's state is left as it was."""
    with pytest.raises(EstimatorError, match=r"noise_std: expected .* got nan"):
        DetectionThresholds.from_noise(7, float("nan"), 0.05)
    with pytest.raises(EstimatorError, match=r"noise_std: expected .* got -0.1"):
        DetectionThresholds.from_noise(7, -0.1, 0.05)
    with pytest.raises(EstimatorError, match=r"min_torque: expected .* got inf"):
        DetectionThresholds.from_noise(7, 0.1, float("inf"))
    with pytest.raises(EstimatorError, match=r"nv: expected an integer >= 1, got int 0"):
        DetectionThresholds.from_noise(0, 0.1, 0.05)
    with pytest.raises(EstimatorError, match=r"release_ratio: expected .* \(0, 1\), got 1.5"):
        DetectionThresholds.from_noise(7, 0.1, 0.05, release_ratio=1.5)
    with pytest.raises(EstimatorError, match=r"thresholds: expected 0 <= off <= on, got off=2"):
        DetectionThresholds(on=1.0, off=2.0)
    with pytest.raises(EstimatorError, match=r"on: expected .* got nan"):
        DetectionThresholds(on=float("nan"), off=0.0)
    with pytest.raises(EstimatorError, match=r"thresholds: expected a DetectionThresholds, got "
                                             r"dict"):
        ContactDetector({"on": 1.0, "off": 0.5})
    d = ContactDetector(DetectionThresholds(on=1.0, off=0.5))
    assert d.update(2.0) and d.onset
    for bad, got in (("1.0", "str '1.0'"), (float("nan"), "nan"), (-1.0, "-1.0"),
                     (None, "NoneType None")):
        with pytest.raises(EstimatorError, match=rf"tau_norm: expected .* got {re.escape(got)}"):
            d.update(bad)
        assert d.active and d.onset  # the refused sample changed nothing
    assert not d.update(0.4) and d.release


@pytest.mark.parametrize("opts", [dict(force_model="cone"), dict(local_method="nlopt")])
def test_tracking_without_a_watch_never_answers_an_ambiguous_contact_locally(opts):
    """The cone model's and nlopt's local steps watch nothing outside their window, so
    after an ambiguous answer (at 20 dB on the LWR's links 4-7 nearly every one is
    "uncertain") the next step is a global search ("ambiguous"); a local answer they do
    give (after an unambiguous one) agrees with estimate() on the same sample. Before, an
    uncertain answer tracked locally and dropped its interval: the mix's agree column read
    0 % at 20 dB for the cone."""
    truth, robot = MujocoTruth(LWR7), RobotModel.from_mjcf(LWR7)
    rng = np.random.default_rng(5)
    geoms = [g for g in truth.cyl
             if truth.m.body(truth.m.geom_bodyid[g]).name in ("link4", "link5", "link6", "link7")]
    ambiguous = 0
    for _ in range(3):
        q, g = truth.random_q(rng), int(rng.choice(geoms))
        half = truth.m.geom_size[g][1]
        frac0, phi0 = rng.uniform(0.2, 0.5), rng.uniform(-np.pi, np.pi)
        sigma = float(np.sqrt(np.mean(truth.contact(q, g, frac0, phi0, 20.0).tau**2)) / 10)
        est = ContactEstimator(robot, noise_std=sigma, **opts)
        ref = ContactEstimator(robot, noise_std=sigma, **opts)
        prev = None
        for i in range(10):
            tau = truth.contact(q, g, frac0 + i * 1e-3 / (2 * half), phi0, 20.0).tau
            tau = tau + rng.normal(0.0, sigma, tau.shape)
            e = est.update(q, tau)
            if prev is not None and prev.ambiguity:
                ambiguous += 1
                assert est.last_event == "global" and est.last_fallback == "ambiguous"
            elif est.last_event == "local":
                assert _agrees(robot, e, ref.estimate(q, tau), est.options)
            prev = e
    assert ambiguous >= 10  # the ambiguous answers this test is about do occur


def test_a_basin_that_reaches_the_tip_is_judged_on_its_window():
    """window.window_basin on a tracking window that ends at the grid's own end (the
    tip): with ``grid_ends`` saying so it gives the whole profile's analysis (estimate()'s
    path) exactly, the basin closed by the end of the arm; without, it cannot judge (None:
    the basin might go on beyond the window)."""
    truth, robot = MujocoTruth(LWR7), RobotModel.from_mjcf(LWR7)
    g = next(g for g in truth.cyl if truth.m.body(truth.m.geom_bodyid[g]).name == "link7")
    grid = search.make_grid(robot, 0.002)
    rng = np.random.default_rng(12)
    judged = 0
    for _ in range(12):
        q = truth.random_q(rng)
        c = truth.contact(q, g, rng.uniform(0.5, 0.9), rng.uniform(-np.pi, np.pi), 20.0)
        tau, sigma = snr_noise(c.tau, 20.0, rng)
        meas = measure(robot.backbone(q), tau, robot.lengths)
        best, polished, prof, _ = search.profile_search(robot, meas, grid, 4)
        tol_r, tol_f = ambiguity.rival_tolerance(meas.tau_norm, sigma, 0.95, 1e-8)
        kw = dict(tol_rival=tol_r, tol_flat=tol_f, distance=0.02, max_candidates=8)
        whole = ambiguity.analyze(robot, meas, prof, best, polished, **kw)
        if whole.kind not in ("uncertain", "") or whole.interval[1] < grid.s[-1]:
            continue  # a rival, or a basin that stops short of the tip
        lo, hi = whole.interval
        _, _, _, win = search.local_search(robot, meas, grid, 0.5 * (lo + hi),
                                           0.05 + (hi - lo) * robot.total_length)
        assert win.s[-1] == grid.s[-1] and win.s[0] > 0.0  # the window ends at the tip
        amb = window.window_basin(robot, meas, win, best, grid_ends=(False, True), **kw)
        assert amb is not None
        assert (amb.kind, amb.interval, amb.valleys) == (whole.kind, whole.interval, ())
        assert [(p.segment, p.t, p.cost, k) for p, k in amb.candidates] == [
            (p.segment, p.t, p.cost, k) for p, k in whole.candidates]
        assert window.window_basin(robot, meas, win, best, **kw) is None
        judged += 1
    assert judged >= 3
