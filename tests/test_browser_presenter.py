"""Presenter mode in a real headless Chromium: one presenter (the control URL) and two
viewers. The presenter's drag of the gizmo reaches both viewers; a viewer sees its panel
disabled under a "view only" line, and its own drag of the gizmo changes nothing."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from test_browser import (
    VIEWPORT,
    _project,
    button,
    canvas_box,
    readout,
    row,
    shot,
    type_into,
    wait_arm_rendered,
    wait_readout,
)

from testsupport.chromium import launch

# Skipped (or, with TORQUE_CONTACT_REQUIRE_BROWSER=1, failed) without Chromium: see conftest.
pytestmark = [pytest.mark.browser]
KEY = "browser-test-key_0123456789"


def _drag_gizmo(page, camera, p0, dz: float) -> None:
    """Grab the gizmo's z arrow at 70 % of its length and pull it dz [m], in steps."""
    from app.live.scene import HANDLE_SCALE

    z = np.array([0.0, 0.0, 1.0])
    grab = p0 + 0.7 * HANDLE_SCALE * z
    box = canvas_box(page)
    x0, y0 = _project(camera, grab, box)
    x1, y1 = _project(camera, grab + dz * z, box)
    page.mouse.move(x0, y0)
    page.mouse.down()
    for i in range(1, 13):
        page.mouse.move(x0 + (x1 - x0) * i / 12, y0 + (y1 - y0) * i / 12)
        page.wait_for_timeout(40)
    page.mouse.up()


def _client_of(app, cids, timeout: float = 15.0):
    end = time.time() + timeout
    while time.time() < end:
        clients = app.server.get_clients()
        for cid in cids:
            if cid in clients:
                return clients[cid]
        time.sleep(0.1)
    raise AssertionError("the browser never counted as connected")


def test_presenter_drags_viewers_follow_and_a_viewers_drag_changes_nothing():
    from playwright.sync_api import sync_playwright

    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0, control_key=KEY)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    b = app.shared()
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            pages = []
            for url in (app.control_url, app.url, app.url):
                pg = browser.new_page(viewport=VIEWPORT)
                pg.goto(url)
                pg.wait_for_selector("#tc-why", timeout=30000)
                pages.append(pg)
            presenter, v1, v2 = pages
            wait_arm_rendered(presenter, "presenter_before")
            # Each viewer: the line, a disabled panel; the presenter: controls enabled.
            for v in (v1, v2):
                v.get_by_text("View only, the presenter drives").first.wait_for(timeout=15000)
            presenter.get_by_text("Presenter: you drive").first.wait_for(timeout=15000)

            def slider_disabled(pg) -> bool:
                track = row(pg, "|F| (N)").locator(".mantine-Slider-track")
                return track.get_attribute("data-disabled") == "true"

            deadline = time.time() + 15
            while time.time() < deadline and slider_disabled(presenter):
                presenter.wait_for_timeout(100)
            assert not slider_disabled(presenter)
            assert not button(presenter, "Reset").is_disabled()
            for v in (v1, v2):
                assert slider_disabled(v)
                assert button(v, "Reset").is_disabled()
            # The presenter drags the contact down its link: both viewers follow.
            before = b.session.contact
            p0 = b.last_view.truth.surface_point.copy()
            camera = _client_of(app, app.presenter.presenters).camera
            _drag_gizmo(presenter, camera, p0, -0.08)
            end = time.time() + 10
            while time.time() < end and (b.inputs.dragging or b.session.contact == before):
                presenter.wait_for_timeout(50)
            after = b.session.contact
            assert after != before, "the presenter's drag did not reach the server"
            assert after.segment == before.segment and after.t < before.t
            want = b.panel.readouts["True s"].value
            for v in (v1, v2):
                assert wait_readout(v, "True s", lambda x: x == want) == want
            shot(v1, "presenter_viewer_after_drag")
            # viser 1.1.1 leaves the number box beside a disabled slider editable: a viewer
            # types a force there; the server refuses it and the box shows the server's.
            magnitude = b.session.contact.magnitude
            refused = app.gate.refused
            type_into(v1, "|F| (N)", "55")
            end = time.time() + 10
            while time.time() < end and app.gate.refused == refused:
                v1.wait_for_timeout(50)
            assert app.gate.refused > refused and b.session.contact.magnitude == magnitude
            box = row(v1, "|F| (N)").locator("input").last
            end = time.time() + 10
            while time.time() < end and float(box.input_value()) != magnitude:
                v1.wait_for_timeout(100)
            assert float(box.input_value()) == magnitude
            assert float(row(v2, "|F| (N)").locator("input").last.input_value()) == magnitude
            # A viewer drags the gizmo (it moves in its own page only): refused at the server.
            wait_arm_rendered(v1, "viewer_before_drag")
            refused = app.gate.refused
            p1 = b.last_view.truth.surface_point.copy()
            viewer = _client_of(app, app.presenter.viewers).camera
            _drag_gizmo(v1, viewer, p1, -0.08)
            v1.wait_for_timeout(1500)
            assert app.gate.refused > refused, "the viewer's drag never reached the server"
            assert b.session.contact == after
            assert readout(v2, "True s") == want and readout(presenter, "True s") == want
            browser.close()
        # What real pages sent (drags, a typed number, cameras): far under the server's cap.
        from app.live.guard import MAX_MESSAGE

        print(f"\nlargest incoming message: {app.gate.largest_incoming} B")
        assert 0 < app.gate.largest_incoming <= MAX_MESSAGE // 8
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []
