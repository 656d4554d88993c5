"""The app's layout in a real headless Chromium, at a laptop's and a desktop's window size:
what is on screen without scrolling, by the page's DOM boxes and by the screenshot's
pixels. The server runs in-process (the `running` fixture), so each check compares the
page with the server's state.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from test_browser import button, canvas_box, row, shot, show_tab, type_into

# Skipped (or, with TORQUE_CONTACT_REQUIRE_BROWSER=1, failed) without Chromium: see conftest.
pytestmark = [pytest.mark.browser]
SIZES = [(1280, 720), (1600, 1000)]
OLD_HEATMAP_AREA = 300 * 110  # [px^2] the heat map's size before the docked figure


def _open(browser, app, size):
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(app.url)
    page.wait_for_selector("#tc-status", timeout=30000)
    return page


def _in_view(box: dict, size) -> bool:
    """The whole box lies inside the window (nothing scrolled away, nothing cut off)."""
    return (
        box is not None
        and box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["width"] <= size[0] + 0.5
        and box["y"] + box["height"] <= size[1] + 0.5
    )


def _hex_rgb(h: str) -> np.ndarray:
    return np.array([int(h[i : i + 2], 16) for i in (1, 3, 5)])


def _wait_strip(page, word: str, which: str = "#tc-status", timeout: float = 15.0) -> None:
    end = time.time() + timeout
    text = ""
    while time.time() < end:
        text = page.locator(which).inner_text()
        if text.split("\n")[0].strip() == word:
            return
        page.wait_for_timeout(100)
    raise AssertionError(f"the status strip says {text!r}, expected {word!r}")


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_status_strip_and_landscape_are_in_view_without_scrolling(browser, running, size):
    from app.live.display import STATUS_COLOURS

    app = running()
    page = _open(browser, app, size)
    try:
        _wait_strip(page, "LOCATED")  # the home pose's default contact is located
        strip = page.locator("#tc-status")
        box = strip.bounding_box()
        assert _in_view(box, size), box
        # Large: the word in 32 px type, readable from the back of a room.
        size_px = strip.locator("div").first.evaluate("e => getComputedStyle(e).fontSize")
        assert float(size_px.rstrip("px")) >= 28, size_px
        # The figure: heat map and profile, wholly in view, at least twice the old area.
        fig = page.locator("#tc-landscape")
        fig.wait_for(timeout=15000)
        end = time.time() + 15
        while time.time() < end and page.locator("#tc-landscape image").count() == 0:
            page.wait_for_timeout(100)
        fbox = fig.bounding_box()
        assert _in_view(fbox, size), fbox
        ibox = page.locator("#tc-landscape image").bounding_box()
        assert ibox["width"] * ibox["height"] >= 2 * OLD_HEATMAP_AREA, ibox
        # Link names under the heat map, and tick labels that are not clipped.
        # Every link labelled, one convention: "link" on the axis, each link's number.
        labels = page.locator("#tc-landscape text").all_text_contents()
        assert "link" in labels and all(str(i) in labels for i in range(1, 8)), labels
        for tick in page.locator("#tc-landscape text").all():
            assert _in_view(tick.bounding_box(), size)
        # By pixels: the strip shows LOCATED's blue, the heat map viridis, the 3D view
        # is wide enough to show the arm (not covered by the panels).
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click()  # "Software WebGL rendering detected" covers the top left
        page.wait_for_timeout(1500)
        img = shot(page, f"layout_{size[0]}x{size[1]}")
        x, y, w, h = (int(box[k]) for k in ("x", "y", "width", "height"))
        # The strip's top padding, above the word: its background colour only.
        patch = img[y + 2 : y + 5, x + 10 : x + w - 10].reshape(-1, 3).astype(int)
        blue = _hex_rgb(STATUS_COLOURS["LOCATED"][0])
        assert np.mean(np.abs(patch - blue).sum(axis=1) < 40) > 0.8
        x, y, w, h = (int(ibox[k]) for k in ("x", "y", "width", "height"))
        heat = img[y + 2 : y + h - 2, x + 2 : x + w - 2].reshape(-1, 3).astype(int)
        assert np.mean(heat.std(axis=1) > 25) > 0.5  # coloured, not a grey placeholder
        assert canvas_box(page)["width"] >= 0.35 * size[0]
    finally:
        page.close()
    assert app.errors == []


def test_status_strip_stays_on_screen_with_the_panel_collapsed_and_on_a_phone(
    browser, running
):
    app = running()
    phone = _open(browser, app, (390, 844))
    try:
        _wait_strip(phone, "LOCATED")
        assert _in_view(phone.locator("#tc-status").bounding_box(), (390, 844))
    finally:
        phone.close()
    page = _open(browser, app, (1280, 720))
    try:
        _wait_strip(page, "LOCATED")
        app.server.gui.main_panel.minimize()
        page.wait_for_timeout(1500)
        assert not page.get_by_role("tab", name="Overview", exact=True).is_visible()
        copy = page.locator("#tc-status-figure")
        assert copy.is_visible() and _in_view(copy.bounding_box(), (1280, 720))
        # The strip follows the state with the panel collapsed: zero force, NO CONTACT.
        app.shared().inputs.put("magnitude", 0.0)
        _wait_strip(page, "NO CONTACT", "#tc-status-figure")
        why = copy.inner_text()
        assert "no force" in why and "raise the force" not in why
        app.server.gui.main_panel.expand()
    finally:
        page.close()
    assert app.errors == []


def _legend_words(text: str) -> list[str]:
    """The model names a figure's text holds ("normal model", "cone model")."""
    return [w for w in ("normal model", "cone model") if w in text]


def test_a_moving_arm_settings_change_takes_effect_while_it_plays(browser, running):
    app = running()
    page = _open(browser, app, (1280, 720))
    try:
        b = app.shared()
        button(page, "Play moving arm").click()
        end = time.time() + 15
        while time.time() < end and not b.session.moving:
            page.wait_for_timeout(100)
        assert b.session.moving and b.session.mode == "moving"
        type_into(page, "Speed (x real time)", "0.5")
        while time.time() < end and b.session.moving_speed != 0.5:
            page.wait_for_timeout(100)
        assert b.session.moving_speed == 0.5
        # An estimator setting applies to the next frames of the scenario.
        show_tab(page, "Force model")
        row(page, "Force model").get_by_role("combobox").click()
        page.get_by_role("option", name="cone", exact=True).click()
        end = time.time() + 15
        while time.time() < end and not (
            b.last_view.landscape is not None and b.last_view.landscape.force_model == "cone"
        ):
            page.wait_for_timeout(100)
        assert b.session.settings.force_model == "cone"
        assert b.last_view.mode == "moving" and b.last_view.landscape.force_model == "cone"
        # The figure compares the two models on the same torques (the normal model's legend
        # shows before the switch too: wait for both).
        end = time.time() + 15
        while time.time() < end and not {"normal model", "cone model"} <= set(
            _legend_words(page.locator("#tc-landscape").text_content())
        ):
            page.wait_for_timeout(100)
        text = page.locator("#tc-landscape").text_content()
        assert "cone model" in text and "normal model" in text
        # Stopped: the scenario time clears.
        button(page, "Stop moving arm").click()
        end = time.time() + 15
        while time.time() < end and b.session.moving:
            page.wait_for_timeout(100)
        page.wait_for_timeout(500)
        assert b.panel.sim_time.value == ""
    finally:
        page.close()
    assert app.errors == []


def test_replay_disables_the_controls_it_ignores(browser):
    import threading

    from app.__main__ import ReplayDataMissing, app_kwargs, parse_args
    from app.live.server import ContactApp

    try:
        args = parse_args(["--replay-franka", "--port", "0"])
    except ReplayDataMissing as exc:
        pytest.skip(f"Franka replay data not available: {exc}")
    app = ContactApp(**app_kwargs(args))
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    try:
        page = _open(browser, app, (1280, 720))
        page.wait_for_timeout(1000)
        # The intro says what this mode shows.
        show_tab(page, "Status")
        assert page.get_by_text("Franka replay", exact=False).first.is_visible()
        for label in ("|F| (N)", "SNR (dB)"):
            track = row(page, label).locator(".mantine-Slider-track")
            assert track.get_attribute("data-disabled") == "true", label
        assert button(page, "Random contact").is_disabled()
        assert button(page, "Random pose").is_disabled()
        assert not button(page, "Next touch").is_disabled()
        # The strip names the touched link by its body name.
        strip = page.locator("#tc-status").inner_text()
        assert app.shared().session.replay_info().true_body in strip
        shot(page, "layout_replay")
        page.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


def test_keyboard_shortcuts_give_a_random_contact_and_frame_the_arm(browser, running):
    app = running()
    page = _open(browser, app, (1280, 720))
    try:
        _wait_strip(page, "LOCATED")
        b = app.shared()
        before = b.session.contact
        page.keyboard.press("r")  # R: random contact
        end = time.time() + 15
        while time.time() < end and b.session.contact == before:
            page.wait_for_timeout(100)
        assert b.session.contact != before
        # F: the camera frames the arm and its labels (after the person orbited it away).
        from app.live.framing import frame

        end = time.time() + 15
        while time.time() < end and not app.server.get_clients():
            page.wait_for_timeout(100)
        client = next(iter(app.server.get_clients().values()))
        client.camera.position = (3.0, 3.0, 3.0)
        page.wait_for_timeout(500)
        page.keyboard.press("f")
        want, _ = frame(b.last_view, client.camera, b.scene)
        end = time.time() + 15
        while time.time() < end and np.linalg.norm(client.camera.position - want) > 0.05:
            page.wait_for_timeout(100)
        assert np.linalg.norm(client.camera.position - want) <= 0.05, client.camera.position
    finally:
        page.close()
    assert app.errors == []
