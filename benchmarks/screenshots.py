"""Screenshots of the browser app for the docs, in a real headless Chromium.

Starts the app in-process (lwr7 simulated contact; then the Franka replay, when its data
is there), opens it at each window size, waits until the arm has rendered (the scene
fades in under software WebGL) and writes PNGs:

    docs/app-1280x720.png   docs/app-1600x1000.png   docs/replay.png
    docs/moving.png         docs/errors.png         docs/phone.png
    docs/two.png            (two contacts: noise off, the second contact on)
    docs/projector-1280x720.png   docs/replay-projector.png   (the projector preset on)

The moving arm is shot while it presses on the post (slowed to 0.1x once it does).

    .venv/bin/python -m benchmarks.screenshots [--out docs]

Needs Debian's /usr/bin/chromium (never `playwright install`).
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

from testsupport.chromium import launch

SETTLE_S = 6.0  # [s] the first frame under SwiftShader takes 3-4 s, then the fade-in


def _start(**kwargs):
    from app.live.server import ContactApp

    app = ContactApp(port=0, seed=0, **kwargs)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    return app, th


def _stop(app, th) -> None:
    app.stop()
    th.join(5)
    app.close()


def _dismiss_notifications(page) -> None:
    """Close the "Software WebGL rendering detected" notice (it covers the top left)."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        try:
            button.click(timeout=1000)
        except Exception:  # gone already
            pass


def _shoot(browser, url: str, size: tuple[int, int], path: Path, before=None) -> None:
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(url)
    page.wait_for_selector("#tc-status", timeout=30000)
    if before is not None:
        before(page)
    page.wait_for_timeout(int(1000 * SETTLE_S))
    _dismiss_notifications(page)
    page.wait_for_timeout(500)
    page.screenshot(path=str(path))
    page.close()
    print(f"wrote {path}")


def _pressing(b, timeout: float = 60.0) -> None:
    """Wait until the moving arm presses on the post (a true force over 5 N), then play it
    at its slowest (0.1x) so that the shots a few seconds later still show the push."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = b.last_view
        if v is not None and v.truth is not None and v.truth.magnitude > 5:
            break
        time.sleep(0.05)
    b.inputs.put("speed", 0.1)


def shoot_two(browser, out: Path) -> None:
    """Two contacts (noise off: the default pair is located), the figure panel scrolled to
    the (s1, s2) map."""
    app, th = _start(robot="lwr7", snr_db=None)
    try:
        app.shared().inputs.put("second_on", True)
        def scroll(page) -> None:
            page.wait_for_selector("#tc-pair-landscape").scroll_into_view_if_needed()

        _shoot(browser, app.url, (1600, 1000), out / "two.png", before=scroll)
    finally:
        _stop(app, th)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs"), help="folder for the PNGs")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch(pw)
        app, th = _start(robot="lwr7")
        try:
            for size in ((1280, 720), (1600, 1000)):
                _shoot(browser, app.url, size, args.out / f"app-{size[0]}x{size[1]}.png")
            _shoot(browser, app.url, (390, 844), args.out / "phone.png")
            b = app.shared()
            b.inputs.put("projector", True)
            _shoot(browser, app.url, (1280, 720), args.out / "projector-1280x720.png")
            b.inputs.put("projector", False)
            b.inputs.put("moving", True)
            _pressing(b)  # into the scenario's contact with the post, then slowed there
            _shoot(browser, app.url, (1280, 720), args.out / "moving.png")
            _shoot(
                browser,
                app.url,
                (1280, 720),
                args.out / "errors.png",
                before=lambda page: page.get_by_role("tab", name="Errors over time").click(),
            )
        finally:
            _stop(app, th)
        shoot_two(browser, args.out)
        try:
            app, th = _start(robot="panda", replay=True)
        except Exception as exc:  # no franka_contacts data: no replay picture
            print(f"replay skipped: {exc}")
        else:
            try:
                _shoot(browser, app.url, (1280, 720), args.out / "replay.png")
                app.shared().inputs.put("projector", True)
                _shoot(browser, app.url, (1280, 720), args.out / "replay-projector.png")
            finally:
                _stop(app, th)
        browser.close()


if __name__ == "__main__":
    main()
