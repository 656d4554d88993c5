"""Latency of one update of the browser app, per stage: median and p95.

Drives the app's own loop (:meth:`app.live.server.ContactApp.step`) with drag events exactly
as the gizmo callback records them (``Inputs.put("drag", point)``), so each measured
update is: apply the input (snap onto the cylinders) -> MuJoCo torques + noise -> estimate
-> landscape + heat map -> scene messages -> panel messages. Stages:

  apply      the batch of inputs applied to the session (snapping included)
  sim        StaticSim.torques (MuJoCo mj_applyFT) and the noise
  estimate   ContactEstimator.estimate / .update
  landscape  ContactEstimator.landscape and the heat-map image (colour map, markers)
  scene      scene updates (arrows, handle, arm pose) queued to viser
  gui        readouts, image (JPEG encoding), plots queued to viser
  total      all of the above (one drag event's update)

Runs: drags along the arm (default settings: profile search, 40 dB noise), the same in
tracking mode, with DIRECT (1000 evaluations), joint-slider moves (the arm's pose
changes too), and drags of the first contact with the second contact on (the two-contact
estimator and the (s1, s2) map on every update); then the round trip of a drag message
from a raw websocket client to the readout coming back to it. Then, if /usr/bin/chromium
exists, again with a headless Chromium page connected, plus the round trip from the input
to the browser showing the new "Update #" readout (Playwright polling, so an upper bound;
under SwiftShader the page's own rendering dominates it).

    .venv/bin/python -m benchmarks.app_latency [--events 300] [--no-browser]
"""

from __future__ import annotations

import argparse
import math
import threading
import time
from pathlib import Path

import numpy as np

from app.live.server import ContactApp
from app.snapping import contact_frame
from testsupport.chromium import CHROMIUM, launch

STAGES = ("apply", "sim", "estimate", "landscape", "scene", "gui", "total")


def drag_path(session, n: int) -> list[np.ndarray]:
    """World points a person's drag would pass: along links 4-7, turning around them, a
    few mm off the surface (the snap pulls them on)."""
    st = session.robot.backbone(session.q)
    ks = list(range(max(0, len(session.robot.segments) - 4), len(session.robot.segments)))
    out = []
    for i in range(n):
        x = i / max(n - 1, 1) * len(ks)
        k = ks[min(int(x), len(ks) - 1)]
        seg = session.robot.segments[k]
        t = (x - int(x)) * seg.length if int(x) < len(ks) else seg.length
        phi = 0.8 + 2.0 * math.sin(i / 25)
        _, surface, u = contact_frame(st.origin[k], st.R_world_segment[k], seg.radius, t, phi)
        out.append(surface - 0.004 * u)  # 4 mm outside
    return out


def measure(app: ContactApp, inputs_fn, n: int, drive=None) -> np.ndarray:
    """Stage times [s] (n, 7) of n updates, each made from one ``inputs_fn(i)`` batch."""
    b = app.shared()
    b.stage_times.clear()
    for i in range(n):
        for key, value in inputs_fn(i).items():
            b.inputs.put(key, value)
        if drive is None:
            app.step()
        else:
            drive(i)
    return np.array(b.stage_times)


def report(title: str, times: np.ndarray) -> None:
    ms = 1e3 * times
    print(f"\n{title}  ({len(ms)} updates)")
    print("  stage       median    p95    (ms)")
    for j, name in enumerate(STAGES):
        print(f"  {name:<10} {np.median(ms[:, j]):7.2f} {np.percentile(ms[:, j], 95):7.2f}")


def runs(app: ContactApp, n: int, drive=None) -> dict[str, np.ndarray]:
    s = app.shared().session
    path = drag_path(s, n)
    out = {}
    out["drag (profile, 40 dB)"] = measure(app, lambda i: {"drag": path[i]}, n, drive)
    s.configure(tracking=True)
    out["drag, tracking mode (update)"] = measure(app, lambda i: {"drag": path[i]}, n, drive)
    s.configure(tracking=False, method="direct", direct_maxeval=1000)
    out["drag, DIRECT 1000 evaluations"] = measure(app, lambda i: {"drag": path[i]}, n // 3, drive)
    s.configure(method="profile")
    q0 = s.q.copy()
    out["joint slider (arm pose changes)"] = measure(
        app, lambda i: {("joint", 1): q0[1] + 0.3 * math.sin(i / 20)}, n, drive
    )
    s.set_q(q0)
    s.set_second_on(True)  # the pair search, its ambiguity and the (s1, s2) map each update
    out["drag, second contact on (max_contacts=2)"] = measure(
        app, lambda i: {"drag": path[i]}, n // 3, drive
    )
    s.set_second_on(False)
    return out


def websocket_round_trip(app: ContactApp, n: int = 100) -> None:
    """Drag over a raw websocket client (as the gizmo sends it) -> the "Update #" readout
    back on that client: server loop + viser's ~60 Hz message frames, no browser."""
    import asyncio

    from testsupport.raw_client import RawClient

    loop = threading.Thread(target=app.run, daemon=True)
    loop.start()
    b = app.shared()

    async def run():
        c = RawClient(app.url)
        await c.connect()
        await c.wait_for(lambda: c.replay_done and "Update #" in c.labels, timeout=20)
        path = drag_path(b.session, n)
        await c.drag(path[0], "start")
        rtt = []
        for point in path:
            want = b.session.update_count + 1
            t0 = time.perf_counter()
            await c.drag(point)
            await c.wait_for(lambda w=want: int(c.value("Update #") or 0) >= w, timeout=5)
            rtt.append(time.perf_counter() - t0)
        await c.drag(path[-1], "end")
        await c.close()
        return 1e3 * np.array(rtt)

    r = asyncio.run(run())
    print(
        f"\nround trip drag message -> readout back, raw websocket client ({len(r)} drags): "
        f"median {np.median(r):.1f} ms, p95 {np.percentile(r, 95):.1f} ms"
    )
    app.stop()
    loop.join(5)


def browser_runs(app: ContactApp, n: int, shots: Path | None) -> None:
    from playwright.sync_api import sync_playwright

    loop = threading.Thread(target=app.run, daemon=True)
    loop.start()
    b = app.shared()
    with sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        t0 = time.perf_counter()
        page.goto(app.url)
        readout = (
            "xpath=//label[normalize-space(.)='Update #']"
            "/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input"
        )
        page.wait_for_selector(readout, timeout=30000)
        print(f"\nheadless Chromium: panel shown {time.perf_counter() - t0:.1f} s after goto")
        page.wait_for_timeout(3000)  # first frame under SwiftShader
        if shots is not None:
            shots.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(shots / "app_latency.png"))

        def drive(i):  # the loop thread acts; wait until it has
            want = len(b.stage_times) + 1
            end = time.perf_counter() + 2.0
            while len(b.stage_times) < want and time.perf_counter() < end:
                time.sleep(0.0005)

        for title, times in runs(app, n, drive).items():
            report(f"{title}, browser connected", times)
        # Round trip: input recorded -> the page shows the new update number.
        path = drag_path(b.session, 60)
        rtt = []
        for i, point in enumerate(path):
            want = b.session.update_count + 1
            t0 = time.perf_counter()
            b.inputs.put("drag", point)
            page.wait_for_function(
                "([sel, want]) => { const e = document.evaluate(sel, document, null, "
                "XPathResult.FIRST_ORDERED_NODE_TYPE, null).singleNodeValue; "
                "return e && Number(e.value) >= want; }",
                arg=[readout.removeprefix("xpath="), want],
                polling=2,
                timeout=10000,
            )
            rtt.append(time.perf_counter() - t0)
            if i % 10 == 0:
                page.wait_for_timeout(30)
        r = 1e3 * np.array(rtt)
        print(
            f"\nround trip input -> readout in the browser ({len(r)} drags): "
            f"median {np.median(r):.1f} ms, p95 {np.percentile(r, 95):.1f} ms"
        )
        browser.close()
    app.stop()
    loop.join(5)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--events", type=int, default=300, help="drag events per run")
    p.add_argument("--robot", default="lwr7", help="robot name or MJCF path")
    p.add_argument("--no-browser", action="store_true", help="skip the headless-browser runs")
    p.add_argument(
        "--screenshots",
        type=Path,
        default=Path("test-artifacts"),
        help="folder for a screenshot of the browser run",
    )
    args = p.parse_args(argv)
    app = ContactApp(args.robot, port=0, snr_db=40.0, seed=0)
    try:
        for _ in range(20):  # warm up (first JPEG encode, numpy caches)
            app.shared().inputs.put("phi", 0.1 * _)
            app.step()
        print(f"robot {args.robot}; no browser connected")
        for title, times in runs(app, args.events).items():
            report(title, times)
        websocket_round_trip(app)
    finally:
        if args.no_browser or not CHROMIUM.exists():
            app.close()
    if args.no_browser or not CHROMIUM.exists():
        if not args.no_browser:
            print(f"\n{CHROMIUM} not found: browser runs skipped")
        return 0
    app.close()
    app = ContactApp(args.robot, port=0, snr_db=40.0, seed=0)
    try:
        browser_runs(app, args.events, args.screenshots)
    finally:
        app.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
