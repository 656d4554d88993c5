"""The app in a lecture, in a real headless Chromium at a projector's 1280 x 720: the why
read in full (issue 22). The server runs in-process, so each check compares the page with
the server's own state (the view's reason), an independent path from the page's text.
"""

from __future__ import annotations

import threading
import time

import pytest
from test_browser import shot, show_tab

# Skipped (or, with TORQUE_CONTACT_REQUIRE_BROWSER=1, failed) without Chromium: see conftest.
pytestmark = [pytest.mark.browser]
SIZE = (1280, 720)


def _replay_app():
    from app.__main__ import ReplayDataMissing, app_kwargs, parse_args
    from app.live.server import ContactApp

    try:
        args = parse_args(["--replay-franka", "--port", "0"])
    except ReplayDataMissing as exc:
        pytest.skip(f"Franka replay data not available: {exc}")
    app = ContactApp(**app_kwargs(args))
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    return app, th


def _until(page, predicate, timeout: float = 15.0, what: str = "") -> None:
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return
        page.wait_for_timeout(100)
    raise AssertionError(f"timed out waiting for {what}")


def _clauses(reason: str) -> list[str]:
    """The reason's parts as the estimator joins them ("; "), lower case, no full stop."""
    return [c.strip().lower().rstrip(".") for c in reason.split("; ") if c.strip()]


def test_the_why_of_a_long_replay_reason_is_read_in_full_wrapped_in_the_panel(browser):
    app, th = _replay_app()
    try:
        b = app.shared()
        b.inputs.put("touch", 0)  # touch 1: a flat valley, rivals and an implausible force
        _until(b.panel, lambda: b.last_view.replay.index == 0 and len(
            _clauses(b.last_view.reason)) >= 3, what="touch 1's three-part reason")
        reason = b.last_view.reason
        assert len(reason) > 250, reason  # one of the long ones the issue measured
        page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
        page.goto(app.url)
        page.wait_for_selector("#tc-why", timeout=30000)
        show_tab(page, "Overview")
        why = page.locator("#tc-why")
        text = lambda: " ".join(why.inner_text().lower().replace(".\n", " ").split())  # noqa: E731
        _until(page, lambda: all(c in text() for c in _clauses(reason)),
               what=f"every part of {reason!r} in {text()!r}")
        # One part a line (a list item each), none cut: the block is as wide as its panel
        # column and wraps; its text does not overflow the box.
        items = why.locator("li")
        assert items.count() == len(_clauses(reason))
        box = why.bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= SIZE[0] + 0.5, box
        assert why.evaluate("e => e.scrollWidth <= e.clientWidth + 1")
        line = float(why.evaluate("e => parseFloat(getComputedStyle(e).lineHeight)"))
        assert box["height"] >= (len(items.all()) + 2) * line, (box, line)  # wrapped lines
        assert float(why.evaluate("e => parseFloat(getComputedStyle(e).fontSize)")) >= 15
        # In view at the top of the panel, without scrolling.
        assert box["y"] >= 0 and box["y"] < SIZE[1] - 3 * line, box
        shot(page, "lecture_why_replay_touch1")
        # Another touch: the block follows the server's reason.
        b.inputs.put("touch", 3)
        _until(page, lambda: b.last_view.replay.index == 3, what="touch 4")
        reason = b.last_view.reason
        _until(page, lambda: all(c in text() for c in _clauses(reason)),
               what=f"touch 4's reason {reason!r}")
        page.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []
