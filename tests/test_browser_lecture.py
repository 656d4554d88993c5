"""The app in a lecture, in a real headless Chromium at a projector's 1280 x 720: the why
read in full (issue 22). The server runs in-process, so each check compares the page with
the server's own state (the view's reason), an independent path from the page's text.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from test_browser import shot, show_tab

# Skipped (or, with TORQUE_CONTACT_REQUIRE_BROWSER=1, failed) without Chromium: see conftest.
pytestmark = [pytest.mark.browser]
SIZE = (1280, 720)


def _new(browser):
    """A page at the projector's 1280 x 720."""
    return browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})


def _load(page, url: str, dismiss: bool = False) -> None:
    """Open the app's ``url`` in ``page`` and wait for its panel (the why); ``dismiss``:
    close the "Software WebGL rendering detected" notice too (it covers the top left)."""
    page.goto(url)
    page.wait_for_selector("#tc-why", timeout=30000)
    if dismiss:
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click()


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
    """Wait for ``predicate``, polling every 0.1 s (a Playwright page's own wait when
    ``page`` is one, so that its events run; else a sleep)."""
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return
        if hasattr(page, "wait_for_timeout"):
            page.wait_for_timeout(100)
        else:
            time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _clauses(reason: str) -> list[str]:
    """The reason's parts as the estimator joins them ("; "), lower case, no full stop."""
    return [c.strip().lower().rstrip(".") for c in reason.split("; ") if c.strip()]


def test_the_why_of_a_long_replay_reason_is_read_in_full_wrapped_in_the_panel(browser):
    app, th = _replay_app()
    try:
        b = app.shared()
        b.inputs.put("touch", 4)  # touch 5 (f3_6): the fit test rejects it; the best guess
        _until(b.panel, lambda: b.last_view.replay.index == 4 and len(
            _clauses(b.last_view.reason)) >= 2, what="touch 5's two-part reason")
        reason = b.last_view.reason
        # The verdict's sentence (~250 characters with the replay's cone default: the
        # rejection, the best guess's links), 7x what the one-line box showed (~35).
        assert len(reason) > 150, reason
        page = _new(browser)
        _load(page, app.url)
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


_SMALL_TEXT = """() => {
  // Every piece of text on screen (text nodes' elements, inputs with a value), with the
  // size it is drawn at: an SVG text's font size times its figure's scale.
  const out = [];
  for (const e of document.querySelectorAll('body *')) {
    const own = [...e.childNodes].some(c => c.nodeType === 3 && c.textContent.trim());
    if (!own && !(e.tagName === 'INPUT' && e.value)) continue;
    const r = e.getBoundingClientRect();
    if (r.width < 1 || r.height < 1) continue;
    if (r.right <= 0 || r.bottom <= 0 || r.left >= innerWidth || r.top >= innerHeight) continue;
    const st = getComputedStyle(e);
    if (st.visibility === 'hidden' || st.opacity === '0') continue;
    let px = parseFloat(st.fontSize);
    if (e instanceof SVGElement) {
      const svg = e.ownerSVGElement;
      px *= svg.getBoundingClientRect().width / svg.viewBox.baseVal.width;
    }
    out.push({px: Math.round(px * 10) / 10, tag: e.tagName, id: e.closest('[id]')?.id || '',
              text: (e.value || e.textContent).trim().slice(0, 40),
              box: [r.left, r.top, r.right, r.bottom]});
  }
  return out;
}"""


def _regions(page) -> dict[str, float]:
    """[px^2] The 3D view's and the two panel areas' on-screen areas."""
    from test_browser import canvas_box

    c = canvas_box(page)
    out = {"3d": c["width"] * c["height"]}
    for side in ("left", "right"):
        area = page.evaluate(
            "s => { const b = document.querySelector(`[data-dock-region-collapse=${s}]`);"
            " let e = b; while (e && e.getBoundingClientRect().height < innerHeight * 0.5)"
            " e = e.parentElement; const r = e ? e.getBoundingClientRect() : null;"
            " return r ? Math.max(0, Math.min(r.right, innerWidth) - Math.max(r.left, 0)) *"
            " r.height : 0 }", side)
        out[side] = float(area)
    return out


def test_the_projector_preset_scales_the_whole_page_at_1280x720(browser, running):
    from test_browser import row

    app = running()
    page = _new(browser)
    try:
        page.goto(app.url)
        page.wait_for_selector("#tc-landscape image", timeout=30000)
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click()  # "Software WebGL rendering detected" (a browser's notice)
        page.wait_for_timeout(500)
        before = page.evaluate(_SMALL_TEXT)
        assert min(t["px"] for t in before) < 12  # the normal page: 10 px ticks
        # A person ticks the preset in the View tab.
        row(page, "Projector display").locator("input").first.check(force=True)
        page.wait_for_selector("#tc-projector", state="attached", timeout=15000)
        b = app.shared()
        _until(page, lambda: b.panel.big and b.scene.projector, what="the preset on")
        page.wait_for_timeout(1500)  # the figure drawn again with its larger text
        show_tab(page, "Overview")
        page.wait_for_timeout(500)
        texts = page.evaluate(_SMALL_TEXT)
        small = [t for t in texts if t["px"] < 16]
        assert not small, small[:10]
        # The strip's word >= 28 px (40), its line 24 px; the why in the panel 18 px.
        strip = page.locator("#tc-status > div")
        sizes = [float(strip.nth(i).evaluate("e => parseFloat(getComputedStyle(e).fontSize)"))
                 for i in range(2)]
        assert sizes[0] >= 28 and sizes[1] >= 24, sizes
        # The figure's text inside its figure (nothing clipped at its edges), and its ticks
        # drawn larger than before.
        svg = page.locator("#tc-landscape").bounding_box()
        inside = [t for t in texts if t["id"] == "tc-landscape"]
        assert len(inside) > 20
        for t in inside:
            x0, y0, x1, y1 = t["box"]
            assert x0 >= svg["x"] - 0.5 and x1 <= svg["x"] + svg["width"] + 0.5, t
        # The 3D view is the largest region. The control panel collapses (a person's click
        # on its edge) to the strip: its copy in the figure panel, as large; the 3D view
        # then has most of the window.
        regions = _regions(page)
        assert regions["3d"] > max(regions["left"], regions["right"]), regions
        shot(page, "lecture_projector_1280x720")
        page.locator("[data-dock-region-collapse=right]").click()
        copy = page.locator("#tc-status-figure")
        copy.wait_for(state="visible", timeout=10000)
        page.wait_for_timeout(800)
        word = float(copy.locator("div").first.evaluate(
            "e => parseFloat(getComputedStyle(e).fontSize)"))
        assert word >= 28, word
        small = [t for t in page.evaluate(_SMALL_TEXT) if t["px"] < 16]
        assert not small, small[:10]  # the preset stays with the control panel collapsed
        from test_browser import canvas_box

        assert canvas_box(page)["width"] >= 0.6 * SIZE[0]
        shot(page, "lecture_projector_panel_collapsed")
        # Off again: the normal page.
        page.locator('[data-dock-region="right"] [data-dock-minimize-all]').first.click()
        page.locator("[data-dock-region-collapse=right]").wait_for(timeout=10000)
        row(page, "Projector display").locator("input").first.uncheck(force=True)
        page.wait_for_selector("#tc-projector", state="detached", timeout=15000)
    finally:
        page.close()
    assert app.errors == []


KEY = "lecture-test-key_0123456789"


def test_the_presenter_has_hotkeys_of_its_own_and_a_viewers_keys_change_nothing(browser):
    from test_browser import VIEWPORT, canvas_box
    from viser import _messages

    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0, control_key=KEY)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    b = app.shared()
    pages = []
    try:
        for url in (app.control_url, app.url):
            pg = browser.new_page(viewport=VIEWPORT)
            pg.goto(url)
            pages.append(pg)
            pg.wait_for_selector("#tc-why", timeout=30000)
        presenter, viewer = pages
        presenter.get_by_text("Hotkeys (yours alone)").first.wait_for(timeout=15000)
        _until(presenter, lambda: len(app.presenter.hotkeys) == 1, what="the presenter's hotkeys")
        (pcid,) = app.presenter.presenters
        (vcid,) = app.presenter.viewers

        def press(pg, key: str) -> None:
            box = canvas_box(pg)  # the 3D view has the focus, as after a person's click
            pg.mouse.click(box["x"] + 0.5 * box["width"], box["y"] + 0.9 * box["height"])
            pg.keyboard.press(key)

        before = b.session.contact
        press(presenter, "r")  # random contact
        _until(presenter, lambda: b.session.contact != before, what="R to move the contact")
        moved = b.session.contact
        # The viewer's page has no such command; its R reaches nothing.
        refused, updates = app.gate.refused, app.updates
        press(viewer, "r")
        viewer.wait_for_timeout(1500)
        assert b.session.contact == moved and app.gate.refused == refused
        # A viewer that sends the presenter's command anyway is refused at the gate.
        uuid = app.presenter.hotkeys[pcid][0]._impl.uuid
        assert not app.gate.admit(vcid, _messages.CommandTriggerMessage(uuid), loud=True)
        assert app.gate.refused == refused + 1
        assert "a presenter's hotkey" in app.gate.notes[-1]
        assert app.gate.admit(pcid, _messages.CommandTriggerMessage(uuid), loud=False)
        del updates
        # The presenter leaves: its commands go with it.
        presenter.close()
        pages.remove(presenter)
        _until(viewer, lambda: not app.presenter.hotkeys, what="the hotkeys to go")
        assert not app.gate.admit(pcid, _messages.CommandTriggerMessage(uuid), loud=False)
    finally:
        for pg in pages:
            pg.close()
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


def _disabled(page, label: str) -> bool:
    """Whether a panel row's control is disabled as the page draws it."""
    from test_browser import row

    r = row(page, label)
    track = r.locator(".mantine-Slider-track")
    if track.count():
        return track.first.get_attribute("data-disabled") == "true"
    return r.locator("input").first.is_disabled()


def _pick(page, label: str, option: str) -> None:
    from test_browser import row

    row(page, label).get_by_role("combobox").click()
    page.get_by_role("option", name=option, exact=True).click()


def test_no_control_does_nothing_it_is_off_with_the_reason_beside_it(browser, running):
    from test_browser import TAB_OF

    for label in ("Global search", "DIRECT budget"):
        TAB_OF.setdefault(label, "Estimator")
    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url)
        show_tab(page, "Force model")
        off = page.get_by_text("Off here.").first
        off.wait_for(timeout=15000)
        line = lambda: off.locator("xpath=..").inner_text()  # noqa: E731
        # The profile search: the DIRECT budget is off, and the line says why.
        assert b.session.settings.method == "profile"
        _until(page, lambda: _disabled(page, "DIRECT budget"), what="the budget off")
        assert "DIRECT budget: only the DIRECT search spends it" in line()
        assert not _disabled(page, "Force model")
        # DIRECT: the budget on, the force model off (DIRECT searches the normal model).
        _pick(page, "Global search", "direct")
        _until(page, lambda: b.session.settings.method == "direct", what="method direct")
        _until(page, lambda: _disabled(page, "Force model") and not _disabled(
            page, "DIRECT budget"), what="force model off, budget on")
        assert "Force model: DIRECT searches the normal model only" in line()
        # Back to the profile search, then the cone: the method is off (and the budget).
        _pick(page, "Global search", "profile")
        _until(page, lambda: not _disabled(page, "Force model"), what="force model on")
        _pick(page, "Force model", "cone")
        _until(page, lambda: b.session.settings.force_model == "cone", what="the cone")
        _until(page, lambda: _disabled(page, "Global search"), what="the method off")
        assert "the cone model needs the profile search" in line()
        assert b.session.settings.method == "profile"  # nothing snapped back
        shot(page, "lecture_off_here_cone")
    finally:
        page.close()
    assert app.errors == []


def test_a_typed_snr_in_the_replay_says_it_is_not_used_instead_of_reverting_silently(browser):
    from test_browser import row, type_into

    app, th = _replay_app()
    try:
        b = app.shared()
        page = _new(browser)
        _load(page, app.url)
        show_tab(page, "SNR (dB)")
        off = page.get_by_text("Off here.").first
        off.wait_for(timeout=15000)
        assert "noise measured at rest" in off.locator("xpath=..").inner_text()
        assert _disabled(page, "SNR (dB)")
        snr = b.session.settings.snr_db
        type_into(page, "SNR (dB)", "12")  # viser leaves the number box editable
        show_tab(page, "Overview")
        why = page.locator("#tc-why")
        _until(page, lambda: "not used in the Franka replay" in why.inner_text(),
               what="the why to say the SNR is not used")
        assert "SNR (dB)" in why.inner_text()
        assert b.session.settings.snr_db == snr
        box = row(page, "SNR (dB)").locator("input").last
        _until(page, lambda: float(box.input_value()) == snr, what="the box to show the SNR")
        page.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


def _canvas_pixels(page) -> np.ndarray:
    from test_browser import canvas_box

    box = canvas_box(page)
    img = shot(page, "lecture_own_view_tmp")
    x, y, w, h = (int(box[k]) for k in ("x", "y", "width", "height"))
    return img[y : y + h, x : x + w].astype(int)


def test_each_viewer_keeps_its_own_projector_preset_and_opacity(browser):
    from test_browser import wait_arm_rendered
    from viser import _messages

    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0, control_key=KEY)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    b = app.shared()
    pages = []
    try:
        for url in (app.control_url, app.url, app.url):
            pg = _new(browser)
            pg.goto(url)
            pages.append(pg)
            pg.wait_for_selector("#tc-why", timeout=30000)
        presenter, v1, v2 = pages
        views = app.own_views
        _until(v1, lambda: len(views.folders) == 3, what="a Your view folder each")
        by_number = {n: cid for cid, n in app.presenter.viewers.items()}
        c1, c2 = by_number[1], by_number[2]
        for pg in pages:
            for close in pg.locator(".mantine-Notification-closeButton").all():
                close.click()
        # Viewer 1 ticks its own projector preset: its page alone grows.
        updates, refused = app.updates, app.gate.refused
        own = v1.locator("xpath=//label[normalize-space(.)='Projector display']"
                         "/ancestor::div[contains(@class,'mantine-Flex-root')][1]")
        own.last.scroll_into_view_if_needed()
        own.last.locator("input").first.check(force=True)
        v1.wait_for_selector("#tc-projector", state="attached", timeout=15000)
        _until(v1, lambda: views.projector.get(c1), what="viewer 1's preset")
        v1.locator("#tc-landscape-big").wait_for(state="visible", timeout=15000)
        assert not v1.locator("#tc-landscape").is_visible()
        v1.evaluate("() => document.querySelector('#tc-landscape-big').scrollIntoView()")
        v1.wait_for_timeout(500)
        big = [t for t in v1.evaluate(_SMALL_TEXT) if t["id"] == "tc-landscape-big"]
        assert big and min(t["px"] for t in big) >= 16, big[:3]
        for pg in (presenter, v2):  # the others: the normal page
            assert pg.locator("#tc-projector").count() == 0
            assert pg.locator("#tc-landscape").is_visible()
        # Viewer 2 lowers its links' opacity: its 3D view changes, no one else's.
        wait_arm_rendered(v2, "own_view_v2_before")
        wait_arm_rendered(presenter, "own_view_presenter_before")
        p_before, v2_before = _canvas_pixels(presenter), _canvas_pixels(v2)
        slider = [h for h in views.folders[c2][1:2]][0]
        assert slider.value == b.scene.opacity == 0.8
        # A person types the value into the slider's number box.
        box = v2.locator("xpath=//label[normalize-space(.)='Link opacity']"
                         "/ancestor::div[contains(@class,'mantine-Flex-root')][1]").last
        box.scroll_into_view_if_needed()
        box.locator("input").last.fill("0.2")
        box.locator("input").last.press("Enter")
        _until(v2, lambda: views.opacity.get(c2) == 0.2, what="viewer 2's opacity")
        v2.wait_for_timeout(2000)
        v2_after, p_after = _canvas_pixels(v2), _canvas_pixels(presenter)
        changed = np.abs(v2_after - v2_before).sum(axis=2) > 40
        unchanged = np.abs(p_after - p_before).sum(axis=2) > 40
        assert changed.mean() > 5 * max(unchanged.mean(), 1e-3), (changed.mean(),
                                                                    unchanged.mean())
        # Nothing reached the session or the shared scene; nothing was refused.
        assert b.scene.opacity == 0.8 and app.updates == updates
        assert app.gate.refused == refused and b.session.settings.noise_on
        # Viewer 2's control is its own: from viewer 1 it is refused.
        uuid = slider._impl.uuid
        msg = _messages.GuiUpdateMessage(uuid, {"value": 0.5})
        assert not app.gate.admit(c1, msg, loud=True)
        assert "another browser's own view" in app.gate.notes[-1]
        assert views.opacity[c2] == 0.2
        shot(v1, "lecture_own_view_viewer1_projector")
        shot(v2, "lecture_own_view_viewer2_opacity")
    finally:
        for pg in pages:
            pg.close()
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


def test_the_camera_keeps_every_replay_touch_and_its_estimate_in_view_without_f(browser):
    from test_browser import _project, canvas_box

    app, th = _replay_app()
    try:
        b = app.shared()
        page = _new(browser)
        _load(page, app.url)
        _until(page, lambda: len(app.server.get_clients()) == 1, what="the browser")
        (client,) = app.server.get_clients().values()
        box = canvas_box(page)
        n = len(b.session.replay_items())
        assert n >= 20
        misses = []
        for i in range(n):
            b.inputs.put("touch", i)
            _until(page, lambda i=i: b.last_view.replay.index == i, what=f"touch {i + 1}")
            point = np.asarray(b.last_view.estimate.surface_point)

            def seen(point=point) -> bool:  # by the browser's own reported camera
                x, y = _project(client.camera, point, box)
                return (box["x"] <= x <= box["x"] + box["width"]
                        and box["y"] <= y <= box["y"] + box["height"])

            end = time.time() + 6
            while time.time() < end and not seen():
                page.wait_for_timeout(100)
            if not seen():
                misses.append(i + 1)
        assert misses == [], f"touches whose estimate is off screen: {misses}"
        shot(page, "lecture_follow_last_touch")
        page.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


def test_a_flat_valley_is_drawn_as_its_stretch_and_rivals_sit_on_the_arm(browser, running):
    from test_browser import canvas_box, link_pixels, wait_arm_rendered

    from app.live import controls as C
    from app.live.display import ESTIMATE_HEX
    from app.live.scene import ARROW_LENGTH

    orange = tuple(int(ESTIMATE_HEX[i:i + 2], 16) / 255 for i in (1, 3, 5))
    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url, dismiss=True)
        wait_arm_rendered(page, "valley_before")
        located = link_pixels(shot(page, "valley_located"), orange, canvas_box(page))
        assert b.last_view.status == "LOCATED" and located > 150, located
        # lwr7's link3 at the home pose: a flat valley (too few joints respond there).
        b.inputs.put(C.SEGMENT_KEY, 2)
        b.inputs.put(C.T_FRACTION.key, 0.5)
        _until(page, lambda: b.last_view.truth.segment == 2, what="the contact on link3")
        est = b.last_view.estimate
        assert "valley" in est.codes and len(b.last_view.valley_lines)
        assert not b.scene.est_arrow.visible and not b.scene.est_collar.visible
        assert any(s.visible for s in b.scene.sleeves)  # the stretch, in cyan
        page.wait_for_timeout(1500)
        img = shot(page, "valley_stretch")
        valley = link_pixels(img, orange, canvas_box(page))
        assert valley < 0.1 * located, (valley, located)  # no orange arrow, point or collar
        # Its rivals: short arrows that end on the arm's surface, above the ground.
        cands = est.candidates
        assert cands and b.scene._candidates.visible
        pts = np.asarray(b.scene._candidates.points, dtype=float)
        for (tail, head), c in zip(pts, cands, strict=True):
            assert np.allclose(head, c.surface_point, atol=1e-5)
            assert np.linalg.norm(head - tail) <= ARROW_LENGTH[0] + 1e-6
            assert tail[2] >= 0.0
    finally:
        page.close()
    assert app.errors == []


def test_the_moving_arms_strip_does_not_flicker(browser, running):
    """In Chromium, the moving arm played for 8 s of the page's time: every change of the
    strip's word comes at least STRIP_HOLD (scenario time) after the one before, while the
    server's own per-frame statuses may change more often."""
    from app.live.gui import STRIP_HOLD

    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url)
        b.inputs.put("moving", True)
        _until(page, lambda: b.session.mode == "moving" and b.last_view.sim_time, what="moving")
        strip = page.locator("#tc-status > div").first
        changes, raw, last_word, last_raw = [], 0, None, None
        end = time.time() + 8
        while time.time() < end:
            word, t = strip.inner_text().strip(), b.last_view.sim_time
            status = str(b.last_view.status)
            raw += status != last_raw and last_raw is not None
            last_raw = status
            if word != last_word and t is not None:
                changes.append((t, word))
                last_word = word
            page.wait_for_timeout(30)
        gaps = [b2[0] - a2[0] for a2, b2 in zip(changes[1:], changes[2:], strict=False)]
        # The page's polling lags the server by a frame or two: 0.15 s of slack.
        assert all(g >= STRIP_HOLD - 0.15 for g in gaps), changes
        assert len(changes) - 1 <= raw + 1, (changes, raw)
        print(f"\nstrip word changes {len(changes) - 1}, server status changes {raw}")
    finally:
        page.close()
    assert app.errors == []


def test_hotkeys_work_after_a_click_on_a_checkbox_or_a_dropdown_not_while_typing(
        browser, running):
    """R (random contact) right after a click on a checkbox and after a dropdown's choice,
    with no click on the 3D view between (viser's shortcuts ignored keys while an input had
    the focus); a key typed into a number box stays typing."""
    from test_browser import TAB_OF, row

    for label in ("Force model", "Noise on"):
        TAB_OF.setdefault(label, "Estimator")
    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url)
        _until(page, lambda: b.last_view is not None, what="the first view")
        box = row(page, "Noise on").locator("input").first
        box.click(force=True)  # a person's click: the checkbox has the focus
        _until(page, lambda: not b.session.settings.noise_on, what="noise off")
        assert page.evaluate("document.activeElement.type") == "checkbox"
        for what in ("after the checkbox", "after the dropdown"):
            before = b.session.contact
            focus = page.evaluate("() => { const e = document.activeElement; return [e.tagName,"
                                  " e.type, e.readOnly, e.getAttribute('role')] }")
            page.keyboard.press("r")
            _until(page, lambda before=before: b.session.contact != before,
                   what=f"R {what} to move the contact (focus on {focus})")
            if what == "after the checkbox":
                _pick(page, "Force model", "cone")
                _until(page, lambda: b.session.settings.force_model == "cone",
                       what="the cone")
        # Typing into a number box: "r" is a character typed there, not the hotkey.
        page.wait_for_timeout(500)
        before = b.session.contact
        number = row(page, "|F| (N)").locator("input").last
        number.click()
        page.keyboard.press("r")
        page.wait_for_timeout(1500)
        assert b.session.contact == before
    finally:
        page.close()
    assert app.errors == []


def test_the_cone_models_failure_is_named_on_the_strip_not_the_normal_models(
        browser, running):
    """A push leaning 70 deg off the normal, the cone model on (its half-angle 27 deg): the
    estimate is rejected, and the strip names the cone (the estimate's own method, read on
    the server), not "one normal force"."""
    import math as _m

    from test_browser import TAB_OF, type_into

    from estimator.options import EstimatorOptions

    TAB_OF.setdefault("Force model", "Estimator")
    TAB_OF.setdefault("Off-radial tilt (deg)", "Contact")
    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url)
        _pick(page, "Force model", "cone")
        _until(page, lambda: b.session.settings.force_model == "cone", what="the cone")
        type_into(page, "Off-radial tilt (deg)", "70")
        _until(page, lambda: b.last_view.estimate is not None and b.last_view.estimate.method
               == "cone" and str(b.last_view.status) == "MODEL DOES NOT FIT",
               what="the cone's estimate rejected")
        strip = page.locator("#tc-status")
        cone = _m.degrees(_m.atan(EstimatorOptions().friction))
        _until(page, lambda: "friction cone" in strip.inner_text(), what="the cone on the strip")
        text = " ".join(strip.inner_text().split())
        assert "MODEL DOES NOT FIT" in text and f"{cone:.0f}°" in text, text
        assert "normal force" not in text, text
        shot(page, "lecture_cone_rejected_strip")
        # The normal model again: its own line.
        _pick(page, "Force model", "normal")
        _until(page, lambda: "one normal force" in strip.inner_text(), what="the normal's line")
    finally:
        page.close()
    assert app.errors == []


def _colour_box(img: np.ndarray, hexc: str, box: dict) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) [page px] of the pixels of colour ``hexc`` (its hue within 12 deg,
    saturated, not dark) inside ``box``; None when there are none."""
    from test_browser import link_pixels  # noqa: F401  (the same colour rule, per pixel)

    rgb = [int(hexc[i:i + 2], 16) / 255 for i in (1, 3, 5)]
    x0, y0 = int(box["x"]), int(box["y"])
    view = img[y0:int(box["y"] + box["height"]), x0:int(box["x"] + box["width"])] / 255.0
    mx, mn = view.max(2), view.min(2)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    hue = np.degrees(np.arctan2(np.sqrt(3) * (g - b), 2 * r - g - b)) % 360
    import colorsys

    h0 = colorsys.rgb_to_hsv(*rgb)[0] * 360
    mask = (np.abs((hue - h0 + 180) % 360 - 180) < 12) & (sat > 0.3) & (mx > 0.2)
    ys, xs = np.nonzero(mask)
    if not len(ys):
        return None
    return x0 + xs.min(), y0 + ys.min(), x0 + xs.max(), y0 + ys.max()


@pytest.mark.parametrize("projector", [False, True])
def test_the_moving_arms_error_plot_has_its_tick_labels_inside_it(browser, running, projector):
    """The errors-over-time plot of the moving arm, at 1280 x 720 (normal and projector
    page): each axis' tick labels (drawn in the axis' colour on uPlot's canvas, found by
    their pixels) lie inside the plot's canvas with a margin: none is cut at its top."""
    from app.live.panel_folders import ERROR_COLOURS

    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url)
        if projector:
            b.inputs.put("projector", True)
        b.inputs.put("moving", True)
        _until(page, lambda: len(b.last_view.history[0]) > 5, timeout=40,
               what=f"errors ({b.session.mode}, {len(b.last_view.history[0])})")
        page.get_by_role("tab", name="Errors over time").click()
        canvas = page.locator(".uplot canvas").first
        canvas.wait_for(timeout=10000)
        page.wait_for_timeout(1500)
        b.inputs.put("moving", False)  # still now: one picture of the plot
        page.wait_for_timeout(1500)
        box = canvas.bounding_box()
        img = shot(page, f"lecture_errors_plot{'_projector' if projector else ''}")
        for colour in ERROR_COLOURS:
            found = _colour_box(img, colour, box)
            assert found is not None, colour  # its axis and tick labels are drawn
            x0, y0, x1, y1 = found
            assert y0 >= box["y"] + 3, (colour, found, box)  # not cut at the top
            assert x0 >= box["x"] + 1 and x1 <= box["x"] + box["width"] - 1, (colour, found)
    finally:
        page.close()
    assert app.errors == []


def _moving_in_contact(page, b) -> None:
    """The moving arm played at its slowest, until it presses on the post with an estimate
    drawn."""
    b.inputs.put("speed", 0.1)
    b.inputs.put("moving", True)

    def pressing() -> bool:
        v = b.last_view
        return (v is not None and v.mode == "moving" and v.truth is not None
                and v.truth.magnitude > 5 and v.estimate is not None
                and b.scene.est_arrow.visible and b.scene.true_arrow.visible)

    _until(page, pressing, timeout=90, what="the moving arm pressing on the post")


def test_the_moving_arms_force_arrows_at_the_post_are_in_view_and_not_hidden(browser,
                                                                            running):
    """From the camera the moving arm starts with (no F, no orbit): the true (black) and
    estimated (orange) arrows at the post project inside the 3D view, by the browser's own
    reported camera, clear of the docked panels; and they are seen, not hidden in the post:
    the arrows' colours at their projected shafts."""
    from test_browser import ESTIMATE_LIT, _project, canvas_box, link_pixels

    app = running()
    b = app.shared()
    page = _new(browser)
    try:
        _load(page, app.url, dismiss=True)
        _until(page, lambda: len(app.server.get_clients()) == 1, what="the browser")
        (client,) = app.server.get_clients().values()
        _moving_in_contact(page, b)
        page.wait_for_timeout(2500)  # the camera framed for the mode, the scene drawn
        box = canvas_box(page)
        img = shot(page, "lecture_moving_arrows")
        arrows = {"true": np.asarray(b.scene.true_arrow.points, float)[0],
                  "estimate": np.asarray(b.scene.est_arrow.points, float)[0]}
        panels = [page.locator(f'[data-dock-region="{s}"]').first.bounding_box()
                  for s in ("left", "right")]
        for name, (tail, head) in arrows.items():
            for p in (tail, head, (tail + head) / 2):
                x, y = _project(client.camera, p, box)
                assert box["x"] + 10 <= x <= box["x"] + box["width"] - 10, (name, x, box)
                assert box["y"] + 10 <= y <= box["y"] + box["height"] - 10, (name, y, box)
                for r in panels:
                    if r is not None:
                        assert not (r["x"] <= x <= r["x"] + r["width"] and r["y"] <= y
                                    <= r["y"] + r["height"]), (name, x, y, r)
        # Seen: the estimate's orange around its shaft's middle (the collar is at the arm's
        # axis, away from it), the true arrow's near-black there.
        tail, head = arrows["estimate"]
        x, y = _project(client.camera, (tail + head) / 2, box)
        win = {"x": x - 12, "y": y - 12, "width": 24, "height": 24}
        orange = link_pixels(img, ESTIMATE_LIT, win, hue_tol=15.0)
        print(f"\norange pixels at the estimate's shaft {orange}")
        assert orange >= 15, orange
        tail, head = arrows["true"]
        x, y = _project(client.camera, (tail + head) / 2, box)
        patch = img[int(y) - 6:int(y) + 7, int(x) - 6:int(x) + 7].astype(int)
        dark = int((patch.max(axis=2) < 70).sum())
        print(f"dark pixels at the true arrow's shaft {dark}")
        assert dark >= 8, dark
    finally:
        page.close()
    assert app.errors == []


def _text_extent(img: np.ndarray, band: tuple[int, int], lo: int, hi: int, start: float,
                 gap: int = 10) -> tuple[int, int] | None:
    """[page px] The columns of the run of dark (text) pixels in rows ``band`` that holds
    column ``start`` or begins nearest it, searched in [lo, hi), runs joined over gaps of
    up to ``gap`` px (the spaces between words)."""
    rows = img[band[0]:band[1], lo:hi].astype(int)
    cols = np.flatnonzero((rows.max(axis=2) < 110).sum(axis=0) > 0) + lo
    if not len(cols):
        return None
    runs, a = [], cols[0]
    for p, q in zip(cols[:-1], cols[1:], strict=True):
        if q - p > gap:
            runs.append((a, p))
            a = q
    runs.append((a, cols[-1]))
    return min(runs, key=lambda r: 0 if r[0] <= start <= r[1] else min(abs(r[0] - start),
                                                                          abs(r[1] - start)))


def _label_boxes_on_page(page, client, scene, view) -> list[tuple]:
    """(label, (x0, y0, x1, y1) [page px]) of each shown label: its anchor projected by the
    browser's own camera into the 3D view's box, its size by app.live.framing's model."""
    from test_browser import _project, canvas_box

    from app.live.framing import label_boxes, pixel_box

    box = canvas_box(page)
    out = []
    for lb in label_boxes(scene, view):
        u, v = _project(client.camera, lb.point, box)
        x0, y0, x1, y1 = pixel_box(lb, u - box["x"], v - box["y"])
        out.append((lb, (x0 + box["x"], y0 + box["y"], x1 + box["x"], y1 + box["y"])))
    return out


def _cut(page, rects) -> list[str]:
    """The labels of ``rects`` that reach past the 3D view's box."""
    from test_browser import canvas_box

    c = canvas_box(page)
    return [lb.text for lb, (x0, y0, x1, y1) in rects
            if x0 < c["x"] or y0 < c["y"] or x1 > c["x"] + c["width"]
            or y1 > c["y"] + c["height"]]


def test_no_3d_label_is_cut_by_the_views_edge_with_the_projector_preset(browser, running):
    """The projector preset at 1280 x 720 (the 3D view 512 px wide between the panels):
    after the idle probe labels the links that cannot be located, every shown label's box
    (its anchor projected by the browser's own camera, its size by app.live.framing's
    model) lies inside the 3D view, so no panel and no edge cuts it, without F; and the
    model holds on the page: each label's text, found by its dark pixels on its row, ends
    inside its modelled box (so the box is not smaller than the text). A browser that
    connects later, the labels already shown, gets them in its view too."""
    from test_browser import canvas_box, row

    app = running()
    b = app.shared()
    page = _new(browser)
    later = None
    try:
        _load(page, app.url, dismiss=True)
        _until(page, lambda: len(app.server.get_clients()) == 1, what="the browser")
        (client,) = app.server.get_clients().values()
        row(page, "Projector display").locator("input").first.check(force=True)
        _until(page, lambda: b.scene.projector and sum(
            lb.visible for lb, _ in b.scene.labels()) >= 4, timeout=30,
            what="the preset on and the probe's labels")
        page.wait_for_timeout(3000)  # the camera framed again, the page drawn
        box = canvas_box(page)
        img = shot(page, "lecture_labels_projector")
        rects = _label_boxes_on_page(page, client, b.scene, b.last_view)
        assert len(rects) >= 4
        assert _cut(page, rects) == [], rects
        for lb, (x0, y0, x1, y1) in rects:
            start = x0 if lb.anchor.endswith("left") else x1
            band = (int(y0 + 0.3 * (y1 - y0)), int(y1 - 0.3 * (y1 - y0)))
            run = _text_extent(img, band, int(box["x"]), int(box["x"] + box["width"]),
                               start)
            assert run is not None, lb.text
            # Its far end (the anchor's end meets the arm's dark backbone line).
            end = run[1] if lb.anchor.endswith("left") else run[0]
            assert x0 - 3 <= end <= x1 + 3, (lb.text, run, (x0, x1))
            print(f"\n{lb.text!r}: text {run}, modelled {x0:.0f}-{x1:.0f} px")
        # A browser that comes later (its page the normal one; the 3D labels are shared).
        known = set(app.server.get_clients())
        later = _new(browser)
        _load(later, app.url, dismiss=True)
        _until(later, lambda: set(app.server.get_clients()) - known, what="the later one")
        other = app.server.get_clients()[max(set(app.server.get_clients()) - known)]
        _until(later, lambda: not _cut(later, _label_boxes_on_page(
            later, other, b.scene, b.last_view)), timeout=20,
            what="the later browser's labels in its view")
        shot(later, "lecture_labels_later_browser")
    finally:
        page.close()
        if later is not None:
            later.close()
    assert app.errors == []


def _arm_top(page, client, scene, view) -> float:
    """[page px] The highest point of the arm on the page: every vertex of its meshes (as
    the scene placed them for ``view``) projected by the browser's own reported camera
    into the 3D view's box."""
    from test_browser import _project, canvas_box

    from app.live.framing import rotation

    box = canvas_box(page)
    tops = []
    for g, mesh in scene._meshes.items():
        verts = np.asarray(mesh.vertices, dtype=float)
        world = verts @ rotation(view.geom_wxyz[g]).T + np.asarray(view.geom_pos[g], float)
        tops.append(min(_project(client.camera, p, box)[1] for p in world))
    return min(tops)


def _arm_clear_of_strip(page, client, b) -> tuple[float, float]:
    """([page px] the strip's bottom, the arm's top) once the arm is below the strip (or
    after 15 s) and has stayed there 1.5 s (no later framing moves it back)."""
    strip = page.locator("#tc-status")

    def now() -> tuple[float, float]:
        box = strip.bounding_box()
        while box is None:  # the strip being written again (a new touch's text)
            page.wait_for_timeout(50)
            box = strip.bounding_box()
        return box["y"] + box["height"], _arm_top(page, client, b.scene, b.last_view)

    end = time.time() + 15
    while time.time() < end and not now()[0] < now()[1]:
        page.wait_for_timeout(200)
    page.wait_for_timeout(1500)
    return now()


def test_the_replays_arm_is_framed_below_the_status_strip_with_and_without_projector(browser):
    """The Franka replay at 1280 x 720, its strip (up to six lines: the word, the why, the
    touch) over the top of the 3D view. Without F, on every touch (every third with the
    normal page; the camera following them), the arm's highest mesh vertex, projected by
    the browser's own reported camera, lies below the strip's box on the page (measured,
    not modelled), and so do the 3D labels' modelled boxes: with the normal page, and in a
    browser that opens it with the projector preset's larger strip (which covered the arm
    on touches 5, 9, 14 and 21 before framing kept out of the strip's band)."""
    app, th = _replay_app()
    b = app.shared()
    page = None
    try:
        for projector in (False, True):
            if projector:
                b.inputs.put("projector", True)
                _until(page, lambda: b.scene.projector and b.panel.big, what="the preset")
                page.close()
            known = set(app.server.get_clients())
            page = _new(browser)
            _load(page, app.url, dismiss=True)
            _until(page, lambda k=known: set(app.server.get_clients()) - k, what="the browser")
            client = app.server.get_clients()[max(set(app.server.get_clients()) - known)]
            under = []
            # Every touch with the preset's larger strip; every third with the normal one
            # (its strip is 2-3 lines: the suite's time, not the check, sets the stride).
            for i in range(0, len(b.session.replay_items()), 1 if projector else 3):
                b.inputs.put("touch", i)
                _until(page, lambda i=i: b.last_view.replay.index == i, what=f"touch {i + 1}")
                bottom, top = _arm_clear_of_strip(page, client, b)
                rects = _label_boxes_on_page(page, client, b.scene, b.last_view)
                cut = [lb.text for lb, r in rects if r[1] < bottom]
                print(f"projector={projector} touch {i + 1}: strip bottom {bottom:.0f} px, "
                      f"arm top {top:.0f} px")
                if top <= bottom or cut:
                    under.append((i + 1, round(bottom), round(top), cut))
            shot(page, f"lecture_replay_strip_{'projector' if projector else 'normal'}")
            assert under == [], (projector, under)
    finally:
        if page is not None:
            page.close()
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []
