"""Issue 20, measured torque: the tare refuses a window whose level drifts or jumps and says
which window it chose and why; with the momentum observer (effort "measured") the tare and
the detection wait until it has settled; a log with no rest says so in the summary.

The log: the lwr7 held still at one pose, 1 kHz, logged *motor* torques tau_m = g(q) -
tau_push - B + noise (a still arm: the observer's tau_ext = g - tau_m = tau_push + B), with
B an offset of 2 N m like a real arm's model error, rest 0-0.6 s, a 30 N push on link5
0.6-2.0 s, rest 2.0-2.6 s. The known answers: the bias is B (the mean of the rest samples
after the observer's 0.1 s), the contact is one, 0.6 to 2.0 s on link5. Before this change
the tare took the push plateau for the rest (the settling first window not quiet, nothing to
compare the plateau with) and the rest read as contact.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("rosbags")

from app.analyze import AnalysisOptions, analyze_log, log_source  # noqa: E402
from app.analyze.cli import summary  # noqa: E402
from app.analyze.tare import RestFinder  # noqa: E402
from app.analyze.write import write_csv  # noqa: E402
from conftest import LWR7  # noqa: E402
from estimator import RobotModel  # noqa: E402
from testsupport.logs import link5_push  # noqa: E402

Q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad] a pose of the lwr7
B = np.array([0.8, -1.2, 0.5, 0.9, -0.6, 0.45, -0.3])  # [N m] |B| = 2.0: a model offset
SIGMA = 0.01  # [N m] seeded sensor noise
GAIN = 50.0  # [1/s] the observer's default: settles in 5 / 50 = 0.1 s


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


def _push_torque(robot) -> np.ndarray:
    return link5_push(robot, LWR7, Q, 30.0)


@pytest.fixture(scope="module")
def measured_log(robot, tmp_path_factory):
    t = np.arange(2600) * 1e-3
    touching = (t >= 0.6) & (t < 2.0)
    tau_ext = np.where(touching[:, None], _push_torque(robot), 0.0) + B
    g = np.asarray(pin.computeGeneralizedGravity(robot.model, robot.data, Q)).reshape(-1)
    rng = np.random.default_rng(20)
    tau_m = g - tau_ext + rng.normal(0.0, SIGMA, tau_ext.shape)
    path = tmp_path_factory.mktemp("measured") / "measured.csv"
    return write_csv(path, robot.joint_names, [(t, np.tile(Q, (len(t), 1)), None, tau_m)])


def test_the_tare_waits_for_the_observer_and_refuses_the_push_plateau(robot, measured_log):
    opts = AnalysisOptions(robot="lwr7", effort="measured", noise_std=SIGMA,
                           observer_gain=GAIN)
    r = analyze_log(log_source(measured_log), opts)
    spans = [(round(w.t_start, 3), round(w.t_end, 3)) for w in r.tare]
    assert spans == [(0.1, 0.599), (2.1, 2.599)], spans  # after the 0.1 s of settling
    # The rest level: B, plus after the release the observer's tail of the push, which
    # decays by (1 - K dt) a sample (its discrete first-order lag): 0.7 % of the push at
    # 2.1 s, 2.7 mN m on average over the window; the mean of 500 samples: 5 sigma / sqrt(500).
    after = np.arange(2100, 2600) - 1999
    tail = np.outer(np.mean((1 - GAIN * 1e-3) ** after), _push_torque(robot))[0]
    for w, want in zip(r.tare, (B, B + tail), strict=True):
        tol = 5 * SIGMA / np.sqrt(w.samples) + 0.05 * np.max(np.abs(want - B))
        assert np.max(np.abs(w.bias - want)) < tol, (w.line(), w.bias - want)
        assert w.why.startswith("still (") and "level (drift" in w.why
    # The refused: the settling, the onset (not quiet), the plateau (a steady push).
    assert r.tare_refused[0] == "0.000-0.100 s: the observer settles (5 / gain)"
    assert any("a steady push on a still arm" in x for x in r.tare_refused), r.tare_refused
    assert not any(x.startswith("1.1") and "level (" in x for x in r.tare_refused)
    (c,) = r.contacts  # one touch, one contact (the plateau no longer splits it)
    # The end: the observer's estimate of the push decays by (1 - K dt) a sample after 2.0 s
    # and the contact ends where it falls under the release level (0.6 x the onset the rest
    # measured); the noise norm SIGMA sqrt(7) moves that crossing by 3 of it over the
    # decay's slope there (release level x K).
    assert r.onset.measured, r.onset
    off = 0.6 * r.onset.on
    push = np.linalg.norm(_push_torque(robot))
    end = 2.0 + 1e-3 * np.log(push / off) / -np.log(1 - GAIN * 1e-3)
    tol = 3 * SIGMA * np.sqrt(7) / (off * GAIN) + 2e-3
    assert abs(c.start - 0.6) <= 0.01 and abs(c.end - end) <= tol, (c.line(), end, tol)
    assert c.links[0][0] == "link5"
    text = summary(r)
    assert "tare: 0.100-0.599 s (auto, 500 samples" in text and "tare refused 0.000" in text
    assert "the observer settles over the log's first 0.100 s" in text


def test_given_rest_leaves_out_the_settling_and_detection_waits(measured_log):
    """--rest 0:0.5: the window starts where the observer has settled, and the samples
    before it are not estimated (before, the settling read as a contact at the start)."""
    opts = AnalysisOptions(robot="lwr7", effort="measured", noise_std=SIGMA,
                           observer_gain=GAIN, tare="given", rest=((0.0, 0.5),))
    r = analyze_log(log_source(measured_log), opts)
    (w,) = r.tare
    assert round(w.t_start, 3) == 0.1 and w.samples == 401 and "settles" in w.why
    (c,) = r.contacts
    assert abs(c.start - 0.6) <= 0.01


def test_a_window_whose_level_drifts_or_jumps_is_refused(robot):
    """Still and quiet (every sample within 0.5 N m of the mean), but the level drifts
    0.4 N m across the window, or jumps 0.3 N m in its middle: more than half the threshold
    (0.25 N m), refused, with the reason; a flat one is taken."""
    t = np.arange(500) * 1e-3
    q = np.tile(Q, (len(t), 1))
    rng = np.random.default_rng(3)
    flat = B + rng.normal(0.0, SIGMA, (len(t), robot.nv))
    e = np.zeros(robot.nv)
    e[1] = 1.0
    cases = {"drifts": flat + np.outer(0.4 * t / t[-1], e),
             "jumps": flat + np.outer(0.3 * (t >= 0.25), e), "": flat}
    for what, tau in cases.items():
        finder = RestFinder(robot.nv, threshold=0.5, window=0.5)
        finder.feed(t, q, tau)
        tare = finder.tare()
        if what:
            assert tare.windows == () and len(tare.refused) == 1, what
            assert f"its level {what}" in tare.refused[0], tare.refused
        else:
            assert len(tare.windows) == 1 and tare.refused == ()


def test_a_log_without_rest_says_so_in_the_summary(robot, tmp_path):
    """The arm moves all the time: no rest window; the summary's tare line says what that
    means (the bias stays), not only a note."""
    t = np.arange(1500) * 1e-3
    q = Q + np.outer(0.2 * t, np.ones(robot.nv))  # every joint turning at 0.2 rad/s
    tau = np.tile(B, (len(t), 1))
    path = write_csv(tmp_path / "moving.csv", robot.joint_names, [(t, q, None, tau)])
    r = analyze_log(log_source(path), AnalysisOptions(robot="lwr7", noise_std=SIGMA))
    assert r.tare == () and r.tare_note.startswith("no rest window found")
    assert "  tare: NONE: no rest window found (still, quiet and level for 0.5 s): the rest " \
        "bias stays in tau_ext" in summary(r)
    # |B| = 2 N m above the 0.5 N m onset: the untared rest reads as contact, as it says.
    assert r.contacts


def test_the_app_replays_the_measured_log_as_analyze_does(robot, measured_log, tmp_path):
    """The log replay: the same tare (its line says why), no detection while the observer
    settles (NO CONTACT with that reason), the push detected after; a log without rest says
    NONE on the tare line and in the Detection readout."""
    from app.live.logmode import load_timeline
    from app.live.readouts import log_readouts
    from app.live.session import Session

    opts = AnalysisOptions(robot="lwr7", effort="measured", noise_std=SIGMA,
                           observer_gain=GAIN)
    tl = load_timeline(log_source(measured_log), opts, robot)
    assert tl.settle == pytest.approx(0.1) and tl.tare.startswith("0.100-0.599 s (auto")
    s = Session("lwr7", log=tl)
    s.apply({"landscape": False})
    for i, settling in ((50, True), (99, True), (300, False), (1300, False)):
        v = s.step({"log_seek": i}).view
        assert v.log.settling == settling, i
        if settling:
            assert v.estimate is None and v.status == "NO CONTACT" and "settles" in v.reason
            assert log_readouts(v)["Detection"].startswith("no contact: the observer settles")
    assert v.estimate is not None and v.estimate.body == "link5"  # the push, at 1.3 s
    t = np.arange(1500) * 1e-3
    q = Q + np.outer(0.2 * t, np.ones(robot.nv))
    path = write_csv(tmp_path / "moving.csv", robot.joint_names,
                     [(t, q, None, np.tile(B, (len(t), 1)))])
    tl = load_timeline(log_source(path), AnalysisOptions(robot="lwr7", noise_std=SIGMA), robot)
    assert tl.tare.startswith("NONE: no rest window found")
    v = Session("lwr7", log=tl).step({"log_seek": 10}).view
    assert log_readouts(v)["Detection"].endswith("; untared: no rest window found")


def test_the_automatic_tare_finds_each_franka_touchs_rest_rows():
    """The bundled touches as logs (rest rows, a gap, touch rows), analyze's defaults: the
    automatic tare takes exactly each touch's rest rows (the extract's own phase column, an
    independent truth), their mean the bias; a window no longer spans the gap into the
    touch (before: 11 of 21 logs without a tare, their rest bias read as contact)."""
    from app.analyze.franka import franka_logs
    from app.franka.data import default_data_dir, load_touches

    if not default_data_dir().exists():
        pytest.skip(f"the Franka extract is not at {default_data_dir()}")
    touches = load_touches()
    for lg, tc in zip(franka_logs(), touches, strict=True):
        r = analyze_log(lg.source, AnalysisOptions(robot="panda"))
        (w,) = r.tare
        assert (w.t_start, w.t_end) == lg.rest and w.samples == len(tc.tau_rest), lg.source.name
        assert np.allclose(w.bias, tc.tau_bias, atol=1e-12), lg.source.name
        assert r.tare_note == ""
