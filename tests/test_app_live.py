"""The app's live view (``python -m app --live``) on JointState messages that another process
publishes over DDS (tests/live_ros2_publisher.py: cyclonedds and its own copy of the ROS 2
types, none of the project's code). The known answer is ``torque-contact analyze`` on the
same samples written as a rosbag2, tared over the live source's rest window: every view the
session makes while the samples arrive, every buffered entry, and the entries scrubbed back
to after a pause carry the analyzer's estimate of that sample, row for row (every float
compared as the table writes it: repr).

Every participant stays on loopback (a unicast-only CYCLONEDDS_URI) in a domain of its own
drawn at random (the fixtures of tests/test_live_watch.py).
"""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from test_live_watch import (  # noqa: E402
    REST,
    analyze,
    finished,
    first_stamp,
    publish,
    touch_samples,
)

from app.analyze import AnalysisOptions  # noqa: E402
from app.analyze.outputs import estimate_row  # noqa: E402
from app.analyze.pipeline import cached_robot  # noqa: E402
from app.analyze.write import write_bag  # noqa: E402
from app.live.livefeed import LiveCounts, LiveFeed  # noqa: E402
from app.live.panel_live import live_readouts  # noqa: E402
from app.live.session import Session, Status  # noqa: E402
from app.ros.watch import WatchOptions  # noqa: E402
from estimator import verdict  # noqa: E402

FRAME = 1 / 30  # [s] the app's loop period while a live view shows


@pytest.fixture(scope="module")
def robot():
    return cached_robot("panda").robot


def row(t: float, estimate, tau, event: str, robot) -> list[str]:
    """A table row as the analyzer's CSV writes it (csv writes str(): repr of floats)."""
    return [str(x) for x in estimate_row(t, estimate, tau, event, verdict(robot, estimate))]


def live_feed(domain_id: int, lines: list[str], **kw) -> LiveFeed:
    opts = WatchOptions(qos="reliable", domain=domain_id, rest_seconds=REST, until_idle=1.5,
                        every_sample=True)
    return LiveFeed(opts, AnalysisOptions(robot="panda"), keep_rate=None, say=lines.append,
                    **kw)


@pytest.mark.slow  # ~10 s on a loaded 2-core machine (two processes, one analysis)
def test_live_views_show_the_estimates_analyze_makes_of_the_same_samples(
        robot, panda_truth, domain, tmp_path, capsys):
    s = touch_samples(robot, panda_truth)
    n = len(s["t"])
    lines: list[str] = []
    feed = live_feed(domain, lines).start()
    session = Session("panda", live=feed, snr_db=None)
    session.configure(landscape=False)  # the estimate is the watch's; the map costs time
    assert session.mode == "live"
    first = session.step({}).view
    assert first.status == Status.NO_CONTACT and first.reason.startswith("no estimate yet")
    pub = publish(tmp_path, s, domain, "--qos", "reliable")
    views, paused, live = [], None, []
    while feed.running:  # the app's loop: a view per frame while samples arrive
        v = session.step({}).view
        views.append(v)
        if pub.poll() is None and v.live.step >= 0:
            live.append(v)  # made while the publisher still sends
        if paused is None and v.live.step > 250 and pub.poll() is None:  # in the push
            out = session.step({"live_pause": True})
            paused = out.view.live.step
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:  # samples keep arriving; the view holds
                held = session.step({}).view
                assert held.live.step == paused and not held.live.following
            assert held.live.counts.kept > out.view.live.counts.kept
            session.step({"live_pause": False})
        time.sleep(FRAME)
    assert f"sent {n}" in finished(pub)
    assert feed.counts().error == "", feed.counts()
    c = feed.counts()
    assert (c.samples, c.estimated, c.skipped, c.kept, c.thinned) == (n, n, 0, n, 0), c
    log = write_bag(tmp_path / "run", robot.joint_names, [(s["t"], s["q"], None, s["effort"])])
    expected = analyze(capsys, log, tmp_path / "an", first_stamp(s["t"][0]))
    assert len(expected) == n + 1
    # Every buffered entry: the analyzer's row of its sample.
    entries = feed.entries()
    assert [e.step for e in entries] == list(range(n))
    assert [row(e.t, e.estimate, e.tau, e.event, robot) for e in entries] == expected[1:]
    # Every view the loop made while they arrived: the estimate of the sample it shows.
    shown = [v for v in views if v.live.step >= 0]
    assert len(shown) >= 10, len(shown)
    for v in shown:
        assert row(v.live.time, v.estimate, v.tau_measured, v.live.event, robot) == expected[
            v.live.step + 1]
    assert paused is not None
    # As they arrive, not when the stream ends: the push shows while it is published (the
    # pairing once held 4096 messages back: 20 s at 200 Hz, all of this stream).
    assert any(v.estimate is not None for v in live), [v.live.step for v in live]
    assert len(live) >= 10, len(live)
    # Scrubbed back, paused: the strongest moment of the push, then the first sample.
    strongest = max(entries, key=lambda e: e.estimate.amplitude if e.estimate else 0.0)
    assert strongest.estimate is not None
    latest = entries[-1]
    v = session.step({"live_back": latest.arrived - strongest.arrived}).view
    assert not v.live.following and v.live.step == strongest.step
    assert row(v.live.time, v.estimate, v.tau_measured, v.live.event, robot) == expected[
        strongest.step + 1]
    assert v.status in (Status.LOCATED, Status.AMBIGUOUS) and v.estimate.body
    np.testing.assert_array_equal(v.q, strongest.q)  # the arm in that sample's pose
    texts = live_readouts(v)
    assert texts["Live sample"].startswith(f"t = {strongest.t:.3f} s, sample {strongest.step}")
    assert texts["Live detection"].startswith("CONTACT")
    assert texts["Keeping up"].startswith(f"{n} of {n} estimated, nothing skipped")
    v = session.step({"live_back": 1e6}).view  # clamped to the buffered span: the first
    assert v.live.step == 0
    v = session.step({"live_pause": False}).view
    assert v.live.following and v.live.step == n - 1


def test_the_panel_says_what_was_skipped_thinned_and_lost():
    """The counts of a source that cannot keep up reach the readouts (never silent)."""
    from app.live.records import LiveInfo

    z = np.zeros(0)
    counts = LiveCounts(samples=1000, estimated=700, skipped=300, kept=350, thinned=350,
                        lost=4, rejected=1, restarts=1, stalls=2, tared=True, running=True,
                        lines=("estimator behind the input: estimated 70 of the last 100",))
    info = LiveInfo(label="/joint_states", following=True, back=0.0, span=12.0, time=1.5,
                    step=999, event="local", counts=counts, timeline=(z, z, z), lag=0.012,
                    stamp_lag=0.25)

    class _View:  # what live_readouts reads of a View
        live, tau_measured, estimate, threshold = info, np.zeros(7), None, 0.5

    t = live_readouts(_View)
    assert t["Keeping up"] == ("700 of 1000 estimated, 300 skipped (estimator behind); 350 not "
                               "kept in the buffer; 12 s buffered")
    assert t["Transport"] == "4 lost, 1 rejected, 1 restarts, 2 stalls"
    assert t["Latency (ms)"] == "12.0 estimate to this view; 250 stamp to estimate"
    assert t["Source says"].startswith("estimator behind the input")


def test_live_without_a_source_is_refused_in_words():
    s = Session("panda")
    out = s.step({"mode": "live"})
    assert s.mode == "static"
    assert out.problems == ("live: no live source (start the app with --live --robot ROBOT)",)
    assert "live" not in dict(s.setup().modes)


def test_live_cli_arguments_are_checked(capsys):
    from app.__main__ import main, parse_args

    with pytest.raises(SystemExit):
        parse_args(["--live", "--log", "x.csv"])
    a = parse_args(["--live", "--robot", "panda", "--domain", "7", "--rest-seconds", "1"])
    assert (a.live, a.domain_id, a.rest_seconds, a.qos) == (True, 7, 1.0, "sensor-data")
    assert "three starts" in capsys.readouterr().err  # --live --log
    assert main(["--live", "--robot", "panda", "--topic", "bad topic", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err == ("torque-contact: --live: expected a ROS 2 topic name like /joint_states, "
                   "got 'bad topic'\n"), err


@pytest.mark.browser
def test_browser_shows_the_live_verdict_and_pauses(robot, panda_truth, tmp_path):
    """``python -m app --live --robot panda`` in a real Chromium while ``torque-contact
    publish --loop`` plays the touch: the page shows the sample and the verdict as they
    arrive, and its Pause button holds the sample shown. (Timeouts of 60 s: under
    SwiftShader on a loaded 2-core machine the page paints about once a second.)"""
    from playwright.sync_api import sync_playwright
    from test_app_cli import _finish, _read_until, _start
    from test_browser import VIEWPORT, button, readout, wait_readout

    from app.analyze.write import write_csv
    from testsupport.chromium import launch
    from testsupport.raw_client import free_port

    s = touch_samples(robot, panda_truth)
    log = write_csv(tmp_path / "touch.csv", robot.joint_names,
                    [(s["t"], s["q"], None, s["effort"])])
    d, port = str(random.SystemRandom().randrange(1, 230)), free_port()
    dds = ("--robot", "panda", "--domain-id", d, "--loopback")
    app = _start("app", "--live", *dds, "--port", str(port), "--rest-seconds", str(REST))
    pub = _start("app", "publish", str(log), *dds, "--loop", "--wait", "60")
    try:
        assert "live from /joint_states" in "".join(_read_until(app, "open http"))
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(f"http://127.0.0.1:{port}")
            wait_readout(page, "Live sample", lambda v: v.startswith("t = "), timeout=60)
            wait_readout(page, "Status", lambda v: v.startswith(("LOCATED", "AMBIGUOUS")),
                         timeout=60)
            assert readout(page, "Keeping up").endswith("s buffered")
            button(page, "Pause live").click()
            held = wait_readout(page, "Live sample", lambda v: "paused" in v, timeout=60)
            page.wait_for_timeout(1000)  # samples keep arriving; the view holds
            assert readout(page, "Live sample") == held
            button(page, "Follow live").click()
            wait_readout(page, "Live sample", lambda v: "following" in v, timeout=60)
            browser.close()
    finally:
        for proc in (pub, app):
            proc.terminate()
            _finish(proc)


def test_a_publisher_that_stops_restarts_and_changes_rate_is_followed_and_scrubbed(
        robot, domain, tmp_path):
    """1.5 s at 200 Hz; silent 1 s; its time starts again from 1 ms (a restarted driver),
    now at 100 Hz for 2.5 s. The live view follows it: every sample is buffered in arrival
    order, the panel counts the restart and both stalls (the pause, the end) and says the
    rate change, and scrubbing back across the restart finds the samples on both sides of
    it (their stamps out of order: the scrub goes by arrival)."""
    a, b = np.arange(300) / 200.0, np.arange(250) / 100.0
    t = np.concatenate([0.001 + a, 0.001 + b])
    n = len(t)
    s = {"names": np.array(robot.joint_names), "t": t,
         "q": np.tile([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8], (n, 1)),
         "effort": np.random.default_rng(2).normal(0, 0.02, (n, robot.nv)),
         "send": np.concatenate([a, a[-1] + 1.0 + b])}
    lines: list[str] = []
    feed = live_feed(domain, lines).start()
    session = Session("panda", live=feed, snr_db=None)
    session.configure(landscape=False)
    pub = publish(tmp_path, s, domain, "--qos", "reliable")
    steps = []
    while feed.running:
        steps.append(session.step({}).view.live.step)
        time.sleep(FRAME)
    assert f"sent {n}" in finished(pub)
    c = feed.counts()
    assert (c.samples, c.estimated, c.skipped, c.restarts, c.stalls) == (n, n, 0, 1, 2), c
    entries = feed.entries()
    assert [e.step for e in entries] == list(range(n))
    assert np.all(np.diff([e.arrived for e in entries]) >= 0)
    assert any("rate changed from ~200 Hz to ~" in line for line in lines), lines
    assert np.all(np.diff([k for k in steps if k >= 0]) >= 0)  # followed, never back
    before, after = entries[299], entries[300]  # t = 1.496 s, then 0.001 s again
    assert before.t > after.t
    for e in (before, after, entries[-150]):  # the scrub goes by arrival, not by stamp
        v = session.step({"live_back": entries[-1].arrived - e.arrived}).view
        assert (v.live.step, v.live.time) == (e.step, e.t)
    text = live_readouts(v)["Transport"]
    assert text == "0 lost, 0 rejected, 1 restarts, 2 stalls", text


class _Clock:
    """A clock the test sets (the buffer's arrival times)."""

    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_the_buffer_keeps_the_window_at_its_rate_and_counts_the_rest(robot):
    """keep_rate 8 Hz, window 2 s, capacity 15, a step every 1/32 s for 200 steps on a
    clock of the test's (binary fractions: no rounding): every 4th step is kept, and the
    onset at step 101, after which the grid runs 101, 105, ...; the rest counted as not
    kept. By the end the window holds steps 137.. (2 s = 64 steps before 199), the
    capacity the last 15 of them. No DDS (the watch never runs)."""
    from app.ros.watch import LiveStep

    clock = _Clock()
    feed = LiveFeed(WatchOptions(domain=1), AnalysisOptions(robot="panda"), window=2.0,
                    keep_rate=8.0, capacity=15, say=lambda line: None, clock=clock)
    q, tau = np.zeros(robot.nq), np.zeros(robot.nv)
    for k in range(200):
        clock.t = 100.0 + k / 32
        event = "onset" if k == 101 else ""
        feed._on_step(LiveStep(k, k / 32, q, tau, None, event, 0.0, 0.0))
    assert [e.step for e in feed.entries()] == list(range(141, 198, 4))
    c = feed.counts()
    assert (c.kept, c.thinned) == (26 + 25, 200 - 51)  # 0..100 by 4, then 101..197 by 4
    session = Session("panda", live=feed, snr_db=None)
    session.configure(landscape=False)
    v = session.step({"live_back": 0.5}).view  # 16 steps before 197: the last kept <= 181
    assert (v.live.step, v.live.following, v.live.span) == (181, False, 56 / 32)
    v = session.step({"live_back": 100.0}).view  # clamped to the buffer: its oldest
    assert (v.live.step, v.live.back) == (141, 56 / 32)


def test_per_client_browsers_share_the_source_and_pause_on_their_own(robot):
    """--per-client: two websocket clients (testsupport.raw_client) see the same live
    sample and verdict; one pauses, the other still follows. The entries come from the
    watch's own estimator, fed here without DDS."""
    import asyncio
    import threading

    from app.live.server import ContactApp
    from app.ros.watch import LiveStep
    from testsupport.raw_client import RawClient

    feed = LiveFeed(WatchOptions(domain=1), AnalysisOptions(robot="panda"), keep_rate=None,
                    say=lambda line: None)
    est = feed.watch.estimator
    q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8])
    push = np.array([0.0, 5.0, 0.0, -3.0, 0.0, 1.0, 0.0])  # [N m] well above the threshold
    for k in range(30):
        tau = push if k >= 10 else np.zeros(robot.nv)
        e = est.update(q, tau)
        feed._on_step(LiveStep(k, 0.01 * k + 0.001, q, tau, e, est.last_event, 0.0, 0.0))
    app = ContactApp("panda", port=0, per_client=True, live=feed)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()

    async def scenario():
        a, b = RawClient(app.url), RawClient(app.url)
        for c in (a, b):
            await c.connect()
        for c in (a, b):
            assert await c.wait_for(lambda c=c: str(c.value("Live sample")).startswith(
                "t = 0.291 s, sample 29; following"), timeout=60)
            # The word the verdict gives the sample shown (the last one), as every surface.
            assert str(c.value("Status")).startswith(str(verdict(robot, e).word))
        await a.click("Pause live")
        assert await a.wait_for(lambda: "paused" in str(a.value("Live sample")))
        await b.pump(time.perf_counter() + 0.5)
        assert str(b.value("Live sample")).endswith("following")
        for c in (a, b):
            await c.close()

    try:
        asyncio.run(scenario())
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []
