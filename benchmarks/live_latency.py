"""Latency and throughput of the live path: ``torque-contact publish`` in another process
sends JointState over DDS (loopback, sensor-data QoS, stamped with the wall clock when
sent); the watch (:class:`app.ros.watch.Watch`, in this process) receives, tares, estimates.

A still Panda is pushed on its forearm for 0.4 s of every second after a 1 s rest (tau =
J^T F from MuJoCo, a joint-torque offset and seeded noise). For each input rate it prints:

* publish -> onset line: wall time from sending the sample that the onset line reports to
  that line being said (median / p95 over the touches);
* publish -> estimate: the same for every estimated sample after the tare window (the lag
  while it runs);
* samples received, estimated, skipped (the estimator behind), lost (transport), and the
  estimator's updates per second in contact and out of it.

"Keeps up" is the highest input rate at which nothing was skipped. Every number depends
on the machine and on what else runs on it: the watch, the publisher and DDS share its
cores.

    .venv/bin/python -m benchmarks.live_latency
    .venv/bin/python -m benchmarks.live_latency --rates 1000 --seconds 8
    .venv/bin/python -m benchmarks.live_latency --soak 300     # memory on an endless stream
    .venv/bin/python -m benchmarks.live_latency --browser --rates 1000   # to the browser

``--browser``: the app's live view instead of the watch (``python -m app --live``'s
:class:`app.live.server.ContactApp` with its :class:`app.live.livefeed.LiveFeed`, the loop
run here, one headless Chromium on the page). For each rate it prints publish -> view sent
(the loop's update of the view that shows a sample drawn and sent, per new sample shown),
publish -> socket (the "Live sample" readout's message reaching a raw viser websocket
client, testsupport.raw_client: the wire without a page to render) and publish -> browser
(that readout in the page, read at every animation frame: the page's clock minus the
sample's send stamp, per change; under SwiftShader on a loaded machine the page's own
rendering dominates it), how many of each were seen, and the live source's counts
(estimated, skipped, not kept in the buffer, lost).
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
Q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8])  # [rad] the Panda's pose
PUSH = 20.0  # [N]


def touch_log(folder: Path, rate: float, seconds: float) -> Path:
    """A CSV log at ``rate`` [Hz]: rest 1 s, then a push for 0.4 s of every second."""
    from app.analyze.pipeline import cached_robot
    from app.analyze.write import write_csv
    from app.sim.static import StaticSim

    robot = cached_robot("panda").robot
    sim = StaticSim("panda")
    g = sim.body_geoms("panda_link4", Q)[0]
    point = g.pos + g.R_world_geom @ np.array([g.radius, 0.0, 0.0])
    tau_push = sim.torques(Q, point, -PUSH * g.R_world_geom[:, 0], "panda_link4")
    n = int(seconds * rate)
    t = 0.001 + np.arange(n) / rate
    pushed = (t > 1.0) & ((t % 1.0) < 0.4)
    rng = np.random.default_rng(0)
    effort = rng.normal(0, 0.3, 7) + pushed[:, None] * tau_push + rng.normal(0, 0.02, (n, 7))
    q = np.tile(Q, (n, 1))
    return write_csv(folder / f"touch-{rate:.0f}Hz.csv", robot.joint_names, [(t, q, None, effort)])


def run_rate(log: Path, rate: float, domain: int, every_sample: bool = False) -> dict:
    from app.analyze import AnalysisOptions
    from app.ros.qos import use_loopback
    from app.ros.watch import Watch, WatchOptions

    use_loopback()

    onset_said: list[float] = []  # wall times of the onset lines
    onsets: list[float] = []  # stamps (send wall times) of the onset samples
    lags: list[float] = []
    costs = {True: [], False: []}  # [s] estimator time per update, in / out of contact
    lines: list[str] = []

    def say(line: str) -> None:
        if " onset on " in line:
            onset_said.append(time.time())
        lines.append(line)

    stamps: list[float] = []

    def on_step(s) -> None:
        lags.append(s.wall - s.t)
        stamps.append(s.t)
        if s.event == "onset":
            onsets.append(s.t)
        costs[s.estimate is not None].append(s.cost)

    watch = Watch(WatchOptions(qos="sensor-data", domain=domain, until_idle=1.5,
                               every_sample=every_sample),
                  AnalysisOptions(robot="panda"), say=say, on_step=on_step)
    pub = subprocess.Popen(
        [sys.executable, "-m", "app", "publish", str(log), "--robot", "panda", "--domain-id",
         str(domain), "--stamp", "now", "--wait", "30", "--loopback"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    result = watch.run()
    if result.tare:  # the tare window's samples wait for it to end: not a lag of the path
        t_end = result.tare[0].t_end
        lags = [lag for lag, t in zip(lags, stamps, strict=True) if t > t_end]
    pub_out = pub.communicate(timeout=60)[0]
    lat = np.array(onset_said[: len(onsets)]) - np.array(onsets[: len(onset_said)])
    per = {k: (1.0 / np.median(v) if v else float("nan")) for k, v in costs.items()}
    return dict(rate=rate, result=result, onset=lat, lag=np.array(lags), per=per,
                pub=[ln for ln in pub_out.splitlines() if "samples in" in ln])


_COLLECT_JS = """([el, ms]) => new Promise((done) => {
    const out = []; let last = ""; const t0 = performance.now();
    function tick() {
        if (el.value !== last) { last = el.value; out.push([Date.now() / 1000, last]); }
        if (performance.now() - t0 < ms) requestAnimationFrame(tick); else done(out);
    }
    tick();
})"""
"""Every change of the readout with the page's clock, at each animation frame."""


def _socket_changes(url: str, label: str, ready, stop, out: list) -> None:
    """(time.time(), value) of every change of readout ``label`` that reaches a raw viser
    websocket client (testsupport.raw_client: the messages, no page to render them)."""
    import asyncio

    from testsupport.raw_client import RawClient

    async def run() -> None:
        c = RawClient(url)
        await c.connect()
        await c.wait_for(lambda: label in c.labels, timeout=120)
        ready.set()
        last = None
        while not stop.is_set():
            await c.pump(time.perf_counter() + 0.05, once=True)
            v = c.value(label)
            if v != last:
                last = v
                out.append((time.time(), v))
        await c.close()

    asyncio.run(run())


def browser_rate(log: Path, rate: float, domain: int, seconds: float,
                 landscape: bool = True) -> dict:
    """The app's live view of ``log`` played at ``rate``, in a headless Chromium (the
    Landscape setting on or off)."""
    import re
    import threading

    from playwright.sync_api import sync_playwright

    from app.analyze import AnalysisOptions
    from app.live.livefeed import LiveFeed
    from app.live.server import ContactApp
    from app.ros.watch import WatchOptions
    from testsupport.chromium import launch

    feed = LiveFeed(WatchOptions(qos="sensor-data", domain=domain),
                    AnalysisOptions(robot="panda"), say=lambda line: None).start()
    app = ContactApp("panda", port=0, live=feed)
    app.shared().inputs.put("landscape", landscape)
    sent: list[float] = []  # [s] publish -> view sent, per new sample shown
    stop = threading.Event()

    def loop() -> None:  # ContactApp.run, timing each view
        last = None
        while not stop.is_set():
            app.step(timeout=0.25)
            v = app.shared().last_view
            if v is not None and v.live is not None and v.live.step >= 0 and v.live.step != last:
                last = v.live.step
                sent.append(time.time() - v.live.time)

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    socket_out: list = []
    ready = threading.Event()
    sock = threading.Thread(target=_socket_changes, daemon=True,
                            args=(app.url, "Live sample", ready, stop, socket_out))
    sock.start()
    pub = None
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1280, "height": 860})
            page.goto(app.url)
            row = page.locator("xpath=//label[normalize-space(.)='Live sample']/ancestor::div"
                               "[contains(@class,'mantine-Flex-root')][1]").first
            el = row.locator("input").last.element_handle(timeout=120000)
            page.wait_for_timeout(2000)  # the scene's first frames
            ready.wait(60)
            pub = subprocess.Popen(  # once the page shows: the stream starts now
                [sys.executable, "-m", "app", "publish", str(log), "--robot", "panda",
                 "--domain-id", str(domain), "--stamp", "now", "--wait", "60", "--loopback"],
                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            )
            changes = page.evaluate(_COLLECT_JS, [el, 1e3 * seconds])
            browser.close()
        pub.communicate(timeout=120)
    finally:
        if pub is not None and pub.poll() is None:
            pub.kill()
        stop.set()
        th.join(10)
        sock.join(10)
        app.close()
        feed.stop()

    def lags(changes) -> np.ndarray:
        return np.array([wall - float(m.group(1)) for wall, text in changes
                         if (m := re.match(r"t = ([0-9.]+) s", str(text)))])

    return dict(sent=np.array(sent), browser=lags(changes), socket=lags(socket_out),
                counts=feed.counts())


def browser_main(rates, seconds: float, landscape: bool = True) -> None:
    print(f"live latency to the browser: torque-contact publish -> DDS (loopback, sensor-data) "
          f"-> app --live (its loop here) -> headless Chromium; {os.cpu_count()} CPUs; "
          f"{seconds:g} s per rate; medians and p95 in ms; load average "
          f"{os.getloadavg()[0]:.1f}; Landscape {'on' if landscape else 'off'}")
    print(f"{'rate Hz':>8} {'sent med':>8} {'p95':>8} {'socket med':>10} {'p95':>8} "
          f"{'browser med':>11} {'p95':>8} {'views':>6} {'socket':>6} {'page':>5} "
          f"{'samples':>8} {'estim.':>7} {'skipped':>8} {'not kept':>8} {'lost':>5}")
    with tempfile.TemporaryDirectory() as tmp:
        for rate in rates:
            log = touch_log(Path(tmp), rate, seconds)  # its start: the publisher's start-up
            r = browser_rate(log, rate, random.SystemRandom().randrange(1, 230), seconds,
                             landscape)
            c = r["counts"]
            print(f"{rate:8.0f} {ms(r['sent'])} {ms(r['socket']):>19} {ms(r['browser']):>20} "
                  f"{len(r['sent']):6d} {len(r['socket']):6d} {len(r['browser']):5d} "
                  f"{c.samples:8d} {c.estimated:7d} {c.skipped:8d} {c.thinned:8d} {c.lost:5d}"
                  f"  (load {os.getloadavg()[0]:.1f})", flush=True)


def rss_mb() -> float:
    """[MB] This process's resident memory (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def soak(seconds: float, domain: int, folder: Path) -> None:
    """1 kHz with touches, looped, for ``seconds``, writing the table and the recording:
    the process's memory every tenth of the run."""
    import threading

    from app.analyze import AnalysisOptions
    from app.ros.qos import use_loopback
    from app.ros.watch import Watch, WatchOptions

    use_loopback()
    log = touch_log(folder, 1000.0, 10.0)
    watch = Watch(WatchOptions(domain=domain, out=folder / "soak"), AnalysisOptions(robot="panda"),
                  say=lambda line: None)
    pub = subprocess.Popen(
        [sys.executable, "-m", "app", "publish", str(log), "--robot", "panda", "--domain-id",
         str(domain), "--loop", "--wait", "30", "--loopback"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )
    th = threading.Thread(target=watch.run)
    th.start()
    print(f"soak: 1 kHz, looped, table and recording written, {seconds:g} s; RSS in MB:")
    marks = []
    for k in range(10):
        time.sleep(seconds / 10)
        marks.append(rss_mb())
        print(f"  {(k + 1) * seconds / 10:6.0f} s  {marks[-1]:7.1f}  ({watch.step} samples, "
              f"{watch.estimated} estimated)", flush=True)
    watch.stop()
    th.join(30)
    pub.send_signal(2)
    pub.wait(30)
    print(f"soak: RSS {marks[0]:.1f} MB after {seconds / 10:g} s, {marks[-1]:.1f} MB at the end")


def ms(a: np.ndarray) -> str:
    if not len(a):
        return "    -        -   "
    return f"{1e3 * np.median(a):7.1f} {1e3 * np.percentile(a, 95):8.1f}"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rates", type=float, nargs="+", default=[100, 250, 500, 1000])
    p.add_argument("--seconds", type=float, default=6.0, help="[s] of log per rate")
    p.add_argument("--every-sample", action="store_true", help="never skip (lag grows instead)")
    p.add_argument("--soak", type=float, default=0.0, metavar="S",
                   help="instead: S seconds of a looped 1 kHz stream, printing the memory")
    p.add_argument("--browser", action="store_true",
                   help="instead: to the app's live view in a headless Chromium")
    p.add_argument("--landscape", choices=("on", "off"), default="on",
                   help="--browser: the app's Landscape setting (the cost map of each view)")
    args = p.parse_args(argv)
    from app.ros.qos import use_loopback

    use_loopback()  # this process and the publisher: 127.0.0.1 only
    os.environ.pop("ROS_DOMAIN_ID", None)
    if args.browser:
        browser_main(args.rates, args.seconds, args.landscape == "on")
        return
    if args.soak > 0:
        with tempfile.TemporaryDirectory() as tmp:
            soak(args.soak, random.SystemRandom().randrange(1, 230), Path(tmp))
        return
    print(f"live latency: torque-contact publish -> DDS (loopback, sensor-data) -> watch; "
          f"{os.cpu_count()} CPUs; {args.seconds:g} s per rate; medians and p95 in ms; load "
          f"average {os.getloadavg()[0]:.1f}")
    print(f"{'rate Hz':>8} {'onset med':>9} {'p95':>8} {'lag med':>8} {'p95':>8} {'samples':>8}"
          f" {'estim.':>7} {'skipped':>8} {'lost':>5} {'touches':>7} {'upd/s in':>9}"
          f" {'upd/s out':>9}")
    keeps = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            log = touch_log(Path(tmp), rate, args.seconds)
            r = run_rate(log, rate, random.SystemRandom().randrange(1, 230), args.every_sample)
            w = r["result"]
            print(f"{rate:8.0f} {ms(r['onset'])} {ms(r['lag'])} {w.samples:8d} "
                  f"{w.estimated:7d} {w.skipped:8d} {w.feed.lost:5d} {len(r['onset']):7d} "
                  f"{r['per'][True]:9.0f} {r['per'][False]:9.0f}", flush=True)
            if w.skipped == 0 and w.samples > 0:
                keeps = max(keeps, rate)
    print(f"keeps up (nothing skipped) at up to {keeps:.0f} Hz of those tried"
          if keeps else "skipped samples at every rate tried")


if __name__ == "__main__":
    main()
