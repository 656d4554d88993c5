"""The app's log replay as a person uses it: a log of the project's own MuJoCo simulation
(the lwr7 obstacle run after a still rest, with a known joint-torque bias and seeded noise),
written in the formats the analysis reads, replayed through the session sample by sample.
Each frame's estimate is the estimator's own on the same sample after the tare; the
timeline seeks, steps and plays at the log's rate; the controls the log decides are
ignored; a bad log at startup exits with code 2 and says why."""

from __future__ import annotations

import math
import subprocess
import sys
from contextlib import contextmanager

import numpy as np
import pytest

pytest.importorskip("rosbags")

from test_analyze_logs import read_table, write_log  # noqa: E402

from app.analyze import AnalysisOptions, LogError, analyze_log, log_source  # noqa: E402
from app.live import controls as C  # noqa: E402
from app.live.logmode import load_timeline  # noqa: E402
from app.live.modes import LogReplayMode  # noqa: E402
from app.live.session import LOG_UNKNOWN, Session, log_readouts, log_torque_table  # noqa: E402
from app.sim import ObstacleScenario  # noqa: E402
from app.sim.observed import momentum_observer  # noqa: E402
from conftest import LWR7, REPO  # noqa: E402
from estimator import RobotModel  # noqa: E402
from testsupport.chromium import launch  # noqa: E402

REST = 600  # samples of the still rest before the run (0.6 s at 1 kHz: one 0.5 s tare window)
BIAS = np.array([0.3, -0.2, 0.1, 0.25, -0.1, 0.05, 0.15])  # [N m] (7,) an offset to tare
NOISE = 0.01  # [N m] per-joint noise on the logged torque
OPTS = AnalysisOptions(robot="lwr7")  # auto tare, noise_std 0.05 N m, as the CLI's defaults


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_mjcf(LWR7)


@pytest.fixture(scope="module")
def log(robot):
    """(t, q, qd, tau raw, contact) of the logged run: a still rest, then the obstacle run."""
    steps = ObstacleScenario("lwr7", observer=momentum_observer(robot)).run(2.2)
    t = np.array([s.t for s in steps])
    dt = t[1] - t[0]
    q = np.array([s.q for s in steps])
    rng = np.random.default_rng(7)
    tau = np.concatenate([np.zeros((REST, 7)), [s.tau_ext_observed for s in steps]])
    return {
        "t": np.concatenate([np.arange(REST) * dt, t + REST * dt]),
        "q": np.concatenate([np.repeat(q[:1], REST, axis=0), q]),
        "qd": np.concatenate([np.zeros((REST, 7)), [s.qd for s in steps]]),
        "tau": tau + BIAS + rng.normal(0.0, NOISE, tau.shape),
        "contact": np.concatenate([np.zeros(REST, bool), [s.in_contact for s in steps]]),
    }


@pytest.fixture(scope="module")
def csv_log(log, robot, tmp_path_factory):
    return write_log("csv", tmp_path_factory.mktemp("log"), robot.joint_names, log["t"],
                     log["q"], log["qd"], log["tau"])


@pytest.fixture(scope="module")
def timeline(csv_log, robot):
    return load_timeline(log_source(csv_log), OPTS, robot)


def first_contact(log) -> int:
    return int(np.argmax(log["contact"]))


@pytest.mark.parametrize("fmt", ["csv", "sqlite3", "mcap", "plain-mcap"])
def test_every_format_replays_the_logged_samples_minus_the_rest_bias(fmt, log, robot, tmp_path):
    path = write_log(fmt, tmp_path, robot.joint_names, log["t"], log["q"], log["qd"], log["tau"])
    tl = load_timeline(log_source(path), OPTS, robot)
    assert len(tl) == tl.samples == len(log["t"]) and tl.stride == 1
    assert np.array_equal(tl.q, log["q"])
    # The tare found the rest: the mean of the first 0.5 s window (samples 0..499), computed
    # here from the raw log; it is the known bias within 5 standard errors of that mean.
    bias = log["tau"][:500].mean(axis=0)
    assert np.max(np.abs(bias - BIAS)) < 5 * NOISE / math.sqrt(500)
    assert np.max(np.abs(tl.tau - (log["tau"] - bias))) < 1e-12
    assert tl.tare.startswith("0.000-0.499 s (auto, 500 samples")
    assert not tl.tau.flags.writeable and not tl.q.flags.writeable


def test_each_frame_is_the_logged_pose_and_the_estimators_answer_on_the_tared_sample(
    log, timeline, robot
):
    s = Session("lwr7", log=timeline)
    assert s.mode == "log"
    est = OPTS.estimator(robot)  # the analysis' estimator: ContactEstimator.estimate per sample
    bias = log["tau"][:500].mean(axis=0)
    k = first_contact(log)
    for i in (0, 300, k - 100, k + 50, k + 200, len(log["t"]) - 1):
        v = s.step({"log_seek": i}).view
        tau = log["tau"][i] - bias
        assert np.array_equal(v.q, log["q"][i]) and np.max(np.abs(v.tau_measured - tau)) < 1e-12
        want = est.estimate(log["q"][i], v.tau_measured)
        assert v.log.index == i and v.log.time == log["t"][i]
        if want is None:
            assert v.estimate is None and v.status == "NO CONTACT", (i, v.status)
            assert log_readouts(v)["Detection"].startswith("no contact")
            continue
        e = v.estimate
        assert (e.body, e.s, e.phi, e.amplitude, e.ambiguity) == (
            want.body, want.s, want.phi, want.amplitude, want.ambiguity), i
        assert [c.s for c in e.candidates] == [c.s for c in want.candidates]
        assert log_readouts(v)["Detection"].startswith("CONTACT")
        table = log_torque_table(v)
        assert f"{tau[3]:+.3f}" in table and f"{want.tau_explained[3]:+.3f}" in table
    # The free motion before the touch is no contact; the touch is found on the distal links.
    assert s.step({"log_seek": k - 100}).view.estimate is None
    v = s.step({"log_seek": k + 200}).view
    assert v.estimate is not None and v.estimate.body in {"link5", "link6", "link7"}
    assert v.truth is None and readouts_unknown(v)


def readouts_unknown(view) -> bool:
    from app.live.session import readouts

    r = readouts(view)
    return (r["True link"] == r["Location error (mm)"] == LOG_UNKNOWN
            and r["Noise σ (N m)"] == "0.05 (--noise-std)")


def test_tracking_through_the_timeline_gives_the_analysis_own_estimates(
    log, csv_log, timeline, tmp_path
):
    """Stepping forward one sample at a time with Tracking on is the analysis' per-sample
    ContactEstimator.update: its table, row for row, from before the touch on."""
    table = tmp_path / "est.csv"
    analyze_log(log_source(csv_log), AnalysisOptions(robot="lwr7", table=table))
    rows = read_table(table)
    s = Session("lwr7", log=timeline)
    s.apply({"tracking": True, "landscape": False})
    k0 = first_contact(log) - 20  # nothing detected before: the tracking state is empty
    v = s.step({"log_seek": k0}).view
    for i in range(k0, k0 + 250):
        if i > k0:
            v = s.step({"log_step": 1}).view
        r = rows[i]
        assert v.log.index == i
        assert (v.estimate is not None) == (r["detected"] == "True"), i
        if v.estimate is not None:
            e = v.estimate
            assert (e.body, e.s, e.phi, e.amplitude) == (
                r["link"], float(r["s"]), float(r["phi"]), float(r["force"])), i


def test_timeline_seeks_steps_and_plays_at_the_logs_rate_times_the_speed(log, timeline):
    s = Session("lwr7", log=timeline)
    n, t = len(log["t"]), log["t"]
    assert s.step({"log_seek": 10**9}).view.log.index == n - 1  # clamped to the end
    assert s.step({"log_seek": -5}).view.log.index == 0
    assert s.step({"log_step": 3}).view.log.index == 3
    assert s.step({"log_step": -2}).view.log.index == 1
    out = s.step({"log_seek": "x"})
    assert out.problems and "sample index" in out.problems[0] and out.view.log.index == 1
    # Play at 2x: 0.25 s of wall time later the log is 0.5 s further (the sample at or
    # before that time). Times are given, not read from the clock.
    s.apply({"log_seek": 100, "log_speed": 2.0})
    v = s.step({"log_play": True}, now=50.0).view
    assert v.log.playing and v.log.index == 100 and s.animating
    v = s.step({}, now=50.25).view
    assert v.log.index == int(np.searchsorted(t, t[100] + 0.5, side="right")) - 1
    assert s.step({"log_play": False}, now=50.3).view.log.playing is False
    assert not s.animating
    # The speed is clamped to the slider's range; playing to the end stops there.
    s.apply({"log_speed": 1e6})
    assert s.log.speed == C.LOG_SPEED_RANGE[1]
    s.step({"log_play": True}, now=60.0)
    v = s.step({}, now=60.0 + 10.0).view
    assert v.log.index == n - 1 and not v.log.playing
    # Play at the end starts from the beginning.
    assert s.step({"log_play": True}, now=70.0).view.log.index == 0


def test_the_log_decides_pose_contact_and_noise_the_estimator_settings_apply(log, timeline):
    s = Session("lwr7", log=timeline)
    k = first_contact(log) + 200
    s.step({"log_seek": k})
    assert s.ignored == LogReplayMode.ignored
    for key in (C.JOINT_KEY, C.MAGNITUDE.key, C.SEGMENT_KEY, C.NOISE_ON.key, C.SNR.key):
        assert key in s.ignored
    assert C.METHOD.key not in s.ignored and C.TRACKING.key not in s.ignored
    v = s.step({("joint", 0): 1.0, "magnitude": 60.0, "noise_on": False, "snr_db": 0.0}).view
    assert np.array_equal(v.q, log["q"][k]) and s.settings.noise_on
    assert v.sigma == OPTS.noise_std and s.contact.magnitude != 60.0
    v = s.step({"method": "direct"}).view
    assert v.estimate is not None and v.estimate.method == "direct"


def test_other_modes_and_back_and_a_session_without_a_log(log, timeline):
    s = Session("lwr7", log=timeline)
    home = s.home.copy()
    out = s.step({"log_seek": 900})
    out = s.step({"mode": "static"})
    assert out.events == ("log_stopped",) and s.mode == "static" and np.array_equal(s.q, home)
    out = s.step({"log_step": 1})  # a timeline input brings the log back, where it was
    assert out.events == ("log_started",) and out.view.log.index == 901
    s.step({"mode": "moving"})
    assert s.mode == "moving" and s.log is not None and not s.log.active
    s.step({"reset": True})
    assert s.mode == "static"
    plain = Session("lwr7")
    problems = plain.apply({"log_seek": 3})
    assert problems and "no log loaded" in problems[0] and plain.mode == "static"
    assert "no log loaded" in plain.apply({"mode": "log"})[0]


def test_a_long_log_is_kept_every_stride_th_sample_within_the_bound(log, csv_log, robot):
    tl = load_timeline(log_source(csv_log), OPTS, robot, max_samples=1000)
    n = len(log["t"])
    assert tl.samples == n and tl.stride == 4 and len(tl) <= 1000
    assert np.array_equal(tl.t, log["t"][::4]) and np.array_equal(tl.q, log["q"][::4])
    s = Session("lwr7", log=tl)
    v = s.step({"log_seek": 100}).view
    assert v.log.sample == 400 and v.log.samples == n


def test_a_bad_log_is_a_log_error():
    with pytest.raises(LogError, match="does not exist"):
        log_source(REPO / "no_such_log.csv")


def _app(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


def test_cli_a_missing_or_unreadable_log_exits_2_with_the_reason(tmp_path):
    r = _app("--log", str(tmp_path / "missing.csv"), "--robot", "lwr7")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "missing.csv" in r.stderr and "does not exist" in r.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0.0,1.0\n")
    r = _app("--log", str(bad), "--robot", "lwr7")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "bad.csv" in r.stderr and "expected" in r.stderr
    r = _app("--log", str(bad), "--robot", "no_such_robot")
    assert r.returncode == 2 and "no_such_robot" in r.stderr and "Traceback" not in r.stderr


def test_cli_help_names_the_log_replay_and_the_analyze_subcommand():
    r = _app("--help")
    assert r.returncode == 0
    assert "--log FILE" in r.stdout and "torque-contact analyze" in r.stdout
    for option in ("--effort", "--tare", "--noise-std", "--rest"):
        assert option in r.stdout


def test_the_app_panel_has_the_timeline_and_follows_it(running, timeline, log):
    import time

    app = running(log=timeline)
    b = app.shared()
    panel = b.panel
    assert panel.log_seek.max == len(timeline) - 1 and panel.mode.value == "Log replay"
    k = first_contact(log) + 200
    b.inputs.put("log_seek", k)
    end = time.monotonic() + 30
    while time.monotonic() < end and (b.last_view is None or b.last_view.log.index != k):
        time.sleep(0.05)
    assert b.last_view.log.index == k and panel.log_seek.value == k
    assert panel.log_readouts["Log sample"].value == f"{k} of {len(timeline)}"
    assert panel.log_readouts["Detection"].value.startswith("CONTACT")
    # The controls the log decides are disabled, the estimator's are not.
    assert panel.magnitude.disabled and panel.snr.disabled and not panel.method.disabled


@pytest.mark.browser
def test_browser_the_timeline_slider_moves_the_arm_and_the_estimate(csv_log, log):
    """``python -m app --log FILE --robot lwr7`` in a real Chromium: a click on the Sample
    slider's track moves the arm to that sample's logged pose and shows its estimate."""
    from playwright.sync_api import sync_playwright
    from test_app_cli import _finish, _read_until, _start
    from test_browser import VIEWPORT, click_slider, readout, shot, wait_readout

    from testsupport.raw_client import free_port

    port = free_port()
    proc = _start("app", "--log", str(csv_log), "--robot", "lwr7", "--port", str(port))
    try:
        lines = _read_until(proc, "open http")
        assert "log replay of run.csv" in "".join(lines)
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(f"http://127.0.0.1:{port}")
            wait_readout(page, "Log sample", lambda v: v.startswith("0 of"), timeout=60)
            assert readout(page, "Est. link") == "—"  # at rest: no contact
            page.wait_for_timeout(2500)  # the scene fades in
            before = shot(page, "log_replay_start").astype(float)
            click_slider(page, "Sample", 0.9)  # into the touch (from ~71 % of the log on)
            text = wait_readout(page, "Log sample", lambda v: not v.startswith("0 of"))
            index = int(text.split()[0])
            assert index > first_contact(log)
            wait_readout(page, "Est. link", lambda v: v.startswith("link"))
            assert readout(page, "Detection").startswith("CONTACT")
            page.wait_for_timeout(1500)
            after = shot(page, "log_replay_touch").astype(float)
            browser.close()
        # The arm moved in the 3D view (left of the panel): many pixels changed colour.
        view = slice(0, int(before.shape[1] * 0.6))
        changed = np.mean(np.abs(after[:, view] - before[:, view]).max(axis=2) > 40)
        assert changed > 0.005, changed
    finally:
        proc.terminate()
        _finish(proc)


def test_the_timelines_contacts_are_the_logged_touch(log, timeline, robot):
    """The contact stretches marked on the timeline: the run's one touch (the simulation's
    own in_contact flags, an independent path), found after it starts (the observer and the
    detector's threshold lag it) and ended near its end."""
    from app.live.logmode import contact_spans

    spans = contact_spans(timeline, robot.nv)
    truth = np.flatnonzero(log["contact"])
    assert len(spans) >= 1
    first, last, t0, t1 = max(spans, key=lambda c: c[1] - c[0])
    assert truth[0] <= first <= truth[0] + 200 and abs(last - truth[-1]) <= 200, (spans,
                                                                                  truth[[0, -1]])
    assert t0 == timeline.t[first] and t1 == timeline.t[last]
    assert sum(b - a + 1 for a, b, _, _ in spans) >= 0.8 * len(truth)


@contextmanager
def _timeline_page(url: str):
    """(page, the timeline's svg) of the app at ``url`` in Chromium at 1280 x 720, once the
    timeline is drawn; closed after."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        try:
            page.goto(url)
            svg = page.locator("#tc-timeline")
            svg.wait_for(timeout=30000)
            yield page, svg
        finally:
            page.close()
            browser.close()


@pytest.mark.browser
def test_browser_log_replay_is_a_first_class_mode(running, timeline, log, robot):
    """At 1280 x 720: the log's folder first in Overview, its timeline in seconds in view
    with the touch marked where the log has it; "Go to contact" seeks to it; P plays the
    log (not the moving arm); Play at the end starts over."""
    import time

    from test_browser import canvas_box, row, shot

    from app.live.logmode import contact_spans

    app = running(log=timeline)
    b = app.shared()
    spans = contact_spans(timeline, robot.nv)
    with _timeline_page(app.url) as (page, svg):
        box = svg.bounding_box()
        assert box["y"] >= 0 and box["y"] + box["height"] <= 720, box  # no scrolling
        readouts = page.get_by_text("Readouts", exact=True).first.bounding_box()
        assert box["y"] < readouts["y"]  # the timeline comes before the readouts
        # Ticks in seconds, within the log's span; the touch marked at its time.
        ticks = [float(t) for t in svg.locator("text").all_text_contents()
                 if t.replace(".", "", 1).isdigit()]
        assert len(ticks) >= 3 and all(0 <= t <= timeline.t[-1] + 1e-9 for t in ticks)
        marks = svg.locator("rect.tc-contact")
        assert marks.count() == len(spans)
        track = svg.locator("rect").first.bounding_box()
        t_touch = log["t"][np.flatnonzero(log["contact"])[0]]
        x_touch = track["x"] + track["width"] * t_touch / timeline.t[-1]
        longest = max(range(len(spans)), key=lambda i: spans[i][1] - spans[i][0])
        mark = marks.nth(longest).bounding_box()
        assert abs(mark["x"] - x_touch) < 0.05 * track["width"], (mark, x_touch)
        # Seek by a contact.
        row(page, "Go to contact").get_by_role("combobox").click()
        page.get_by_role("option", name=f"Contact {longest + 1}:", exact=False).click()
        end = time.monotonic() + 20
        while time.monotonic() < end and b.last_view.log.index != spans[longest][0]:
            page.wait_for_timeout(100)
        assert b.last_view.log.index == spans[longest][0]
        # P plays the log (the 3D view has the focus, as after a click), not the arm.
        c = canvas_box(page)
        page.mouse.click(c["x"] + 0.5 * c["width"], c["y"] + 0.9 * c["height"])
        page.keyboard.press("p")
        end = time.monotonic() + 20
        while time.monotonic() < end and not b.last_view.log.playing:
            page.wait_for_timeout(100)
        assert b.last_view.log.playing and b.session.mode == "log"
        page.keyboard.press("p")  # pause
        while time.monotonic() < end and b.last_view.log.playing:
            page.wait_for_timeout(100)
        # At the end, Play starts over from the start.
        b.inputs.put("log_seek", len(timeline) - 1)
        while time.monotonic() < end and b.last_view.log.index != len(timeline) - 1:
            page.wait_for_timeout(100)
        page.mouse.click(c["x"] + 0.5 * c["width"], c["y"] + 0.9 * c["height"])
        page.keyboard.press("p")
        end = time.monotonic() + 20
        while time.monotonic() < end and not (b.last_view.log.playing and
                                              b.last_view.log.index < len(timeline) // 2):
            page.wait_for_timeout(100)
        assert b.last_view.log.playing and b.last_view.log.index < len(timeline) // 2
        shot(page, "log_replay_first_class")
    assert app.errors == []


def test_a_log_time_seeks_to_the_nearest_sample_and_a_bad_one_says_why(log, timeline):
    s = Session("lwr7", log=timeline)
    t = log["t"]
    for want in (t[0] - 1.0, 0.4 * t[-1], t[1234] + 0.4 * (t[1235] - t[1234]), t[-1] + 5):
        v = s.step({"log_time": float(want)}).view
        assert v.log.index == int(np.argmin(np.abs(t - want))), want
    out = s.step({"log_time": "soon"})
    assert out.problems and "log time: expected a number of seconds" in out.problems[0]
    assert out.view.log.index == len(t) - 1  # unchanged


@pytest.mark.browser
def test_browser_a_click_on_the_timeline_goes_to_that_time(running, timeline, log, robot):
    """At 1280 x 720, a person clicks the timeline: at 30 % of its track, the sample shown
    is the log's sample nearest the time under the pointer (from the track's box on the
    page and the log's own times, within one pixel's time); on a contact's mark, a sample
    inside that contact, shown as a contact."""
    import time

    from test_browser import readout, shot, wait_readout

    from app.live.logmode import contact_spans

    app = running(log=timeline)
    b = app.shared()
    spans = contact_spans(timeline, robot.nv)
    t = log["t"]
    with _timeline_page(app.url) as (page, svg):
        track = svg.locator("rect").first.bounding_box()
        pixel = (t[-1] - t[0]) / track["width"]  # [s] the time one pixel spans

        def click_at(x: float) -> int:
            before = b.last_view.log.index
            page.mouse.click(x, track["y"] + track["height"] / 2)
            end = time.monotonic() + 20
            while time.monotonic() < end and b.last_view.log.index == before:
                page.wait_for_timeout(100)
            index = b.last_view.log.index
            assert index != before, "the click did not seek"
            wait_readout(page, "Log sample", lambda v: v == f"{index} of {len(t)}")
            return index

        x = track["x"] + 0.3 * track["width"]
        want_t = t[0] + 0.3 * (t[-1] - t[0])
        index = click_at(x)
        assert abs(t[index] - want_t) <= pixel, (t[index], want_t, pixel)
        # The page shows that sample: its cursor line on the timeline where the click was.
        cursor = svg.locator("line").first.bounding_box()
        assert abs(cursor["x"] + cursor["width"] / 2 - x) <= 3, (cursor, x)
        # A click on the longest contact's mark: a sample inside that contact.
        longest = max(range(len(spans)), key=lambda i: spans[i][1] - spans[i][0])
        mark = svg.locator("rect.tc-contact").nth(longest).bounding_box()
        index = click_at(mark["x"] + mark["width"] / 2)
        first, last, t0, t1 = spans[longest]
        assert first <= index <= last and t0 <= t[index] <= t1, (index, spans[longest])
        assert readout(page, "Detection").startswith("CONTACT")
        assert b.session.mode == "log"
        shot(page, "log_replay_timeline_click")
    assert app.errors == []


# ---------------------------------------------------------------------------- Franka touches
def test_a_franka_touch_replays_as_a_log_through_the_adapter(touches):
    """The Franka extract is one more log: a touch's rows on the timeline, tared from its rest
    rows (the loader's tau_bias), each sample estimated as the analysis would."""
    from app.franka.estimates import rest_noise_of_row

    s = Session("panda", seed=0)
    k = len(touches) - 1  # a touch of link 7
    tc = touches[k]
    s.step({"touch": k})
    out = s.step({"touch_log": True})
    assert out.problems == () and s.mode == "log"
    assert out.events == ("replay_stopped", "log_started")
    n_rest = len(tc.tau_rest)
    assert len(s.log.timeline) == n_rest + len(tc.tau_touch)
    sigma = rest_noise_of_row(tc)
    est = AnalysisOptions(robot="panda", noise_std=sigma).estimator(s.robot)
    for j in (0, 3, len(tc.q_touch) - 1):  # touch rows
        v = s.step({"log_seek": n_rest + j}).view
        assert np.array_equal(v.q, tc.q_touch[j])
        assert np.max(np.abs(v.tau_measured - tc.delta_tau[j])) < 1e-12
        want = est.estimate(tc.q_touch[j], tc.delta_tau[j])
        assert v.estimate is not None and want is not None
        assert (v.estimate.body, v.estimate.s) == (want.body, want.s)
        assert readouts_of(v)["True link"] == f"panda_link{tc.link} (touched)"
        assert readouts_of(v)["Noise σ (N m)"] == f"{sigma:.3g} (measured at rest)"
    v = s.step({"log_seek": 0}).view  # a rest row, minus the rest mean: no contact
    assert v.estimate is None and np.max(np.abs(v.tau_measured)) < 0.2
    # The Log replay mode of a Panda session without --log opens the touch shown.
    s2 = Session("panda")
    assert s2.apply({"mode": "log"}) == [] and s2.mode == "log"
    assert s2.log.timeline.touched == f"panda_link{touches[0].link}"


def readouts_of(view) -> dict[str, str]:
    from app.live.session import readouts

    return readouts(view)


def test_the_panda_panel_puts_a_franka_touch_on_the_timeline_with_its_own_range(touches):
    from app.live.server import ContactApp

    app = ContactApp("panda", port=0, seed=0)
    try:
        b = app.shared()
        p = b.panel
        assert "Log replay" in p.mode.options and p.log_seek.max == 1  # no log yet
        b.inputs.put("touch", 3)
        app.step()
        b.inputs.put("touch_log", True)
        app.step()
        tc = touches[3]
        n = len(tc.tau_rest) + len(tc.tau_touch)
        assert b.session.mode == "log" and p.mode.value == "Log replay"
        assert p.log_seek.max == n - 1 and p.log_readouts["Log sample"].value == f"0 of {n}"
        b.inputs.put("log_seek", 10**6)  # past the end: clamped to this log's last sample
        app.step()
        assert b.last_view.log.index == n - 1 and p.log_seek.value == n - 1
        assert p.readouts["True link"].value == f"panda_link{tc.link} (touched)"
    finally:
        app.close()
    assert app.errors == []
