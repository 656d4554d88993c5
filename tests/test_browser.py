"""End to end in a real headless Chromium (Playwright, Debian's /usr/bin/chromium): the app
as a person uses it. The server runs in-process (its loop in a thread) so the tests can
check its state; screenshots go to test-artifacts/.

Inputs are found as a person finds them, by their label: viser puts each label in a
``<label>`` inside the row's flex container, and the row's inputs beside it.
"""

from __future__ import annotations

import colorsys
import math
import threading
import time

import numpy as np
import pytest

from conftest import REPO

ARTIFACTS = REPO / "test-artifacts"
VIEWPORT = {"width": 1280, "height": 860}

# Skipped (or, with TORQUE_CONTACT_REQUIRE_BROWSER=1, failed) without Chromium: see conftest.
pytestmark = [pytest.mark.browser]


@pytest.fixture(scope="module")
def app():
    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    yield app
    app.stop()
    th.join(5)
    app.close()


def _open(browser, app):
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(app.url)
    page.wait_for_selector("#tc-why", timeout=90000)  # the panel (> 30 s when loaded)
    return page


@pytest.fixture(scope="module")
def page(browser, app):
    page = _open(browser, app)
    yield page
    page.close()


# ---------------------------------------------------------------------------- helpers
def _row_xpath(label: str) -> str:
    return (
        f"xpath=//label[normalize-space(.)='{label}']"
        "/ancestor::div[contains(@class,'mantine-Flex-root')][1]"
    )


TAB_OF = {
    "|F| (N)": "Contact",
    "Random contact": "Contact",
    "Reset": "Contact",
    "SNR (dB)": "Estimator",
    "Force model": "Estimator",
    "Landscape": "Estimator",
    "Touch": "Replay",
    "Next touch": "Replay",
    "Previous touch": "Replay",
    "Play moving arm": "Moving arm",
    "Stop moving arm": "Moving arm",
    "Speed (x real time)": "Moving arm",
    "Projector display": "View",
    "Random pose": "Joints",
}
"""The panel's tab of a control (joint sliders: Joints; the rest: Overview)."""


def show_tab(page, label: str) -> None:
    """Open the tab that holds ``label``, as a person would (inactive tabs are hidden)."""
    tab = TAB_OF.get(label, "Joints" if label.startswith("A") and "(deg)" in label else "Overview")
    t = page.get_by_role("tab", name=tab, exact=True)
    if t.get_attribute("aria-selected") != "true":
        t.click()


def row(page, label):
    show_tab(page, label)
    return page.locator(_row_xpath(label)).first


def button(page, name: str):
    """A panel button by its text, in its tab."""
    show_tab(page, name)
    return page.get_by_role("button", name=name)


def readout(page, label: str) -> str:
    return row(page, label).locator("input").last.input_value()


def wait_readout(page, label: str, predicate, timeout: float = 15.0) -> str:
    end = time.time() + timeout
    value = None
    while time.time() < end:
        value = readout(page, label)
        if predicate(value):
            return value
        page.wait_for_timeout(100)
    raise AssertionError(f"readout {label!r} stayed {value!r}")


def click_slider(page, label: str, fraction: float) -> None:
    """Click a slider's track at a fraction of its width, as a person would."""
    track = row(page, label).locator(".mantine-Slider-track")
    track.scroll_into_view_if_needed()
    box = track.bounding_box()
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)


def type_into(page, label: str, text: str) -> None:
    """Type a value into the number box beside a slider and press Enter."""
    box = row(page, label).locator("input").last
    box.scroll_into_view_if_needed()
    box.fill(text)
    box.press("Enter")


def shot(page, name: str) -> np.ndarray:
    """Screenshot (saved under test-artifacts/) as an (H, W, 3) uint8 array."""
    import imageio.v3 as iio

    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    png = page.screenshot()
    path.write_bytes(png)  # the artifact; the pixels come from memory, not the file
    return iio.imread(png, extension=".png")[..., :3]


def link_pixels(img: np.ndarray, rgb, box: dict, hue_tol: float = 12.0) -> int:
    """Pixels of a link's colour: its hue (within hue_tol degrees), saturated, not dark,
    in the 3D view's ``box`` (:func:`canvas_box`; the docked heat map has such colours
    too). Shading changes brightness, not hue."""
    x0, y0 = max(int(box["x"]), 0), max(int(box["y"]), 0)
    view = img[y0 : int(box["y"] + box["height"]), x0 : int(box["x"] + box["width"])]
    view = view.reshape(-1, 3) / 255.0
    mx, mn = view.max(1), view.min(1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
    r, g, b = view.T
    hue = np.degrees(np.arctan2(np.sqrt(3) * (g - b), 2 * r - g - b)) % 360
    h0 = colorsys.rgb_to_hsv(*rgb)[0] * 360
    dh = np.abs((hue - h0 + 180) % 360 - 180)
    return int(np.sum((dh < hue_tol) & (sat > 0.3) & (mx > 0.2)))


LINK4_BLUE = (0.20, 0.60, 0.86)  # the MJCF rgba of lwr7's link4 and link5
LINK5_PURPLE = (0.56, 0.35, 0.80)
ESTIMATE_LIT = (0.92, 0.72, 0.25)  # app.live.scene.ESTIMATE_RGB as the lights render it (hue 42°)


def wait_arm_rendered(page, name: str, timeout: float = 40.0) -> dict[str, int]:
    """Poll screenshots until the arm's links show (the scene fades in under SwiftShader)."""
    end = time.time() + timeout
    counts = {}
    while time.time() < end:
        img, box = shot(page, name), canvas_box(page)
        counts = {
            "link4": link_pixels(img, LINK4_BLUE, box),
            "link5": link_pixels(img, LINK5_PURPLE, box),
        }
        if min(counts.values()) > 300:
            return counts
        page.wait_for_timeout(500)
    raise AssertionError(f"the arm did not render: link pixels {counts}")


# ---------------------------------------------------------------------------- tests
def test_page_loads_and_the_arm_renders(page, app):
    assert wait_readout(page, "Status", lambda v: v == "LOCATED") == "LOCATED"
    counts = wait_arm_rendered(page, "browser_scene")
    assert counts["link4"] > 300 and counts["link5"] > 300, counts
    # The readouts in the page are the server's.
    b = app.shared()
    assert readout(page, "Est. s") == b.panel.readouts["Est. s"].value != ""
    # The links a contact cannot be located on are labelled in the scene (after the idle
    # probe): lwr7's link1 (no torque), link2 and link3 (flat valleys) at this pose. The
    # labels are drawn in the WebGL canvas (see the screenshot), so check what was sent.
    labels = b.scene._labels
    assert all(labels[f"link{i}"].visible for i in (1, 2, 3))
    assert "no torque" in labels["link1"].text and "flat valley" in labels["link2"].text
    assert not any(labels[f"link{i}"].visible for i in (4, 5, 6, 7))
    assert app.errors == []


def test_moving_a_joint_slider_changes_the_servers_configuration(page, app):
    b = app.shared()
    q_before = b.session.q.copy()
    n_before = int(readout(page, "Update #"))
    click_slider(page, "A1 (deg)", 0.8)  # -170 .. 170 deg: about +102 deg
    end = time.time() + 10
    while time.time() < end and b.session.q[0] == q_before[0]:
        page.wait_for_timeout(50)
    a1 = math.degrees(b.session.q[0])
    assert abs(a1 - (-170 + 0.8 * 340)) < 6.0, a1
    np.testing.assert_array_equal(b.session.q[1:], q_before[1:])
    wait_readout(page, "Update #", lambda v: int(v) > n_before)
    assert abs(float(row(page, "A1 (deg)").locator("input").last.input_value()) - a1) < 0.11
    shot(page, "browser_joint_moved")
    assert app.errors == []


def test_random_contact_through_the_gui_shows_an_estimate(page, app):
    b = app.shared()
    before = b.session.contact
    n_before = int(readout(page, "Update #"))
    btn = button(page, "Random contact")
    btn.scroll_into_view_if_needed()
    btn.click()
    wait_readout(page, "Update #", lambda v: int(v) > n_before)
    assert b.session.contact != before
    status = wait_readout(page, "Status", lambda v: v != "")
    assert status in ("LOCATED", "NO CONTACT") or status.startswith(
        ("AMBIGUOUS", "MODEL DOES NOT FIT")), status  # the verdict's word, with its codes
    want = b.panel.readouts["Est. s"].value
    got = wait_readout(page, "Est. s", lambda v: v == b.panel.readouts["Est. s"].value)
    assert got == want
    true_s = float(readout(page, "True s"))
    assert 0.0 <= true_s <= 1.0
    if status == "LOCATED":
        assert abs(float(got) - true_s) < 0.05
        assert float(readout(page, "Location error (mm)")) < 50
    shot(page, "browser_random_contact")
    assert app.errors == []


def test_two_browsers_see_the_arm_and_the_same_estimate(browser, page, app):
    other = _open(browser, app)
    try:
        counts = wait_arm_rendered(other, "browser_second_client")
        assert min(counts.values()) > 300, counts
        # A change made in the first page shows up in the second.
        n_before = int(readout(other, "Update #"))
        button(page, "Random contact").click()
        wait_readout(other, "Update #", lambda v: int(v) > n_before)
        b = app.shared()
        for label in ("Est. s", "True s", "Status"):
            want = b.panel.readouts[label].value
            assert wait_readout(page, label, lambda v, w=want: v == w) == want
            assert wait_readout(other, label, lambda v, w=want: v == w) == want
        shot(other, "browser_second_client_after")
    finally:
        other.close()
    assert app.errors == []


def test_bad_input_through_the_gui_gives_stated_readouts(page, app):
    b = app.shared()
    # A joint slider pushed to its end: exactly at the limit, a stated readout.
    click_slider(page, "A4 (deg)", 1.0)
    row(page, "A4 (deg)").locator("[role=slider]").press("End")
    end = time.time() + 10
    while time.time() < end and abs(b.session.q[3] - b.session.upper[3]) > math.radians(0.1):
        page.wait_for_timeout(50)
    assert abs(b.session.q[3] - b.session.upper[3]) <= math.radians(0.1)
    status = wait_readout(page, "Status", lambda v: v != "")
    assert status in ("LOCATED", "NO CONTACT") or status.startswith(
        ("AMBIGUOUS", "MODEL DOES NOT FIT"))
    # Zero force: "no contact", with the reason.
    click_slider(page, "|F| (N)", 0.0)
    row(page, "|F| (N)").locator("[role=slider]").press("Home")
    assert wait_readout(page, "Status", lambda v: v == "NO CONTACT") == "NO CONTACT"
    assert "no force" in readout(page, "Reason")
    assert readout(page, "Est. s") == "—"
    shot(page, "browser_zero_force")
    # A force typed far past the slider's range is clamped, not taken.
    type_into(page, "|F| (N)", "5000")
    wait_readout(page, "True |F| (N)", lambda v: v != "0.00")
    assert 0.0 < b.session.contact.magnitude <= 100.0
    assert float(readout(page, "True |F| (N)")) == b.session.contact.magnitude
    # Very high noise (the SNR slider at its low end, -10 dB): the detector stays quiet and
    # the page says why.
    type_into(page, "|F| (N)", "30")
    wait_readout(page, "True |F| (N)", lambda v: v == "30.00")
    click_slider(page, "SNR (dB)", 0.0)
    row(page, "SNR (dB)").locator("[role=slider]").press("Home")
    end = time.time() + 10
    while time.time() < end and b.session.settings.snr_db != -10.0:
        page.wait_for_timeout(50)
    assert b.session.settings.snr_db == -10.0
    assert wait_readout(page, "Status", lambda v: v == "NO CONTACT") == "NO CONTACT"
    assert "detection threshold" in readout(page, "Reason")
    shot(page, "browser_high_noise")
    assert app.errors == []


def canvas_box(page) -> dict:
    """The 3D view's box on the page (between the docked panels)."""
    return page.locator("canvas").first.bounding_box()


def _project(camera, point, box: dict):
    """Page pixel of a world point seen by a client's camera (OpenCV convention: +z
    forward, +y down; fov is vertical). Projects to the 3D view's box on the page
    (:func:`canvas_box`), not to the camera's reported image size (SwiftShader renders at
    a reduced resolution)."""
    from viser import transforms as tf

    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = R.T @ (np.asarray(point, dtype=float) - np.asarray(camera.position))
    w, h = box["width"], box["height"]
    f = (h / 2) / math.tan(camera.fov / 2)
    return box["x"] + w / 2 + f * p[0] / p[2], box["y"] + h / 2 + f * p[1] / p[2]


def test_dragging_the_gizmo_moves_the_contact_and_snaps_it_onto_the_surface(browser, app):
    b = app.shared()
    known = set(app.server.get_clients())
    page = _open(browser, app)
    try:
        wait_arm_rendered(page, "browser_drag_before")
        end = time.time() + 10
        while time.time() < end and not (set(app.server.get_clients()) - known):
            page.wait_for_timeout(100)
        client = app.server.get_clients()[max(set(app.server.get_clients()) - known)]
        # Start from the home pose and default contact (earlier tests moved things).
        reset = button(page, "Reset")
        reset.scroll_into_view_if_needed()
        reset.click()
        end = time.time() + 10
        while time.time() < end and not np.array_equal(b.session.q, b.session.home):
            page.wait_for_timeout(50)
        page.wait_for_timeout(1500)  # the page shows the reset pose
        before = b.session.contact
        p0 = b.last_view.truth.surface_point.copy()
        n_before = int(readout(page, "Update #"))
        # Grab the gizmo's z arrow (HANDLE_SCALE m long) at 70 % of its length and pull it
        # 8 cm down, in small steps as a hand would.
        from app.live.scene import HANDLE_SCALE

        z = np.array([0.0, 0.0, 1.0])
        grab = p0 + 0.7 * HANDLE_SCALE * z
        box = canvas_box(page)
        x0, y0 = _project(client.camera, grab, box)
        x1, y1 = _project(client.camera, grab - 0.08 * z, box)
        page.mouse.move(x0, y0)
        page.mouse.down()
        for i in range(1, 13):
            page.mouse.move(x0 + (x1 - x0) * i / 12, y0 + (y1 - y0) * i / 12)
            page.wait_for_timeout(40)
        page.mouse.up()
        end = time.time() + 10
        while time.time() < end and (b.inputs.dragging or b.session.contact == before):
            page.wait_for_timeout(50)
        after = b.session.contact
        assert after != before, "the drag did not reach the server (did it miss the gizmo?)"
        assert after.segment == before.segment and after.t < before.t  # slid down its link
        # Released: the handle sits on the snapped surface point, on the link's cylinder.
        page.wait_for_timeout(300)
        surface = b.last_view.truth.surface_point
        assert np.allclose(b.scene.handle.position, surface, atol=1e-9)
        k = after.segment
        assert np.linalg.norm(surface - b.last_view.truth.axis_point) == pytest.approx(
            b.session.robot.segments[k].radius, abs=1e-9
        )
        wait_readout(page, "Update #", lambda v: int(v) > n_before)
        assert wait_readout(page, "True s", lambda v: v == b.panel.readouts["True s"].value)
        shot(page, "browser_drag_after")
    finally:
        page.close()
    assert app.errors == []


def test_per_client_mode_gives_each_browser_its_own_arm(browser):
    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0, per_client=True)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    try:
        a, c = _open(browser, app), _open(browser, app)
        for pg, name in ((a, "browser_per_client_a"), (c, "browser_per_client_b")):
            assert min(wait_arm_rendered(pg, name).values()) > 300
        true_s_c = readout(c, "True s")
        n_c = int(readout(c, "Update #"))
        button(a, "Random contact").click()
        wait_readout(a, "True s", lambda v: v != true_s_c)
        c.wait_for_timeout(500)
        assert readout(c, "True s") == true_s_c and int(readout(c, "Update #")) == n_c
        assert len(app.bindings) == 2
        a.close()
        c.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []


# ---------------------------------------------------------------------------- Franka replay
def pick(page, label: str, option: str) -> None:
    """Choose an option of a dropdown, as a person does: open it, click the option."""
    box = row(page, label).get_by_role("combobox")
    box.scroll_into_view_if_needed()
    box.click()
    page.get_by_role("option", name=option, exact=True).click()


def test_replay_franka_shows_the_touched_and_the_estimated_link(browser):
    from app.__main__ import ReplayDataMissing, app_kwargs, parse_args
    from app.franka.replay import replay_items
    from app.live.server import ContactApp

    try:
        args = parse_args(["--replay-franka", "--port", "0"])  # what the CLI starts
    except ReplayDataMissing as exc:
        pytest.skip(f"Franka replay data not available: {exc}")
    items = replay_items()
    app = ContactApp(**app_kwargs(args))
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    try:
        page = _open(browser, app)
        b = app.shared()
        # It starts in the replay, on the first touch.
        assert wait_readout(page, "True link", lambda v: "touched" in v).startswith(
            items[0].true_body
        )
        k = 11  # link 4, d5_1: no flat valley (the cone default names d3_6 a valley: no arrow)
        pick(page, "Touch", "link 4: d5_1.csv (config 1)")
        end = time.time() + 10
        while time.time() < end and b.session.replay_index != k:
            page.wait_for_timeout(50)
        assert b.session.replay_index == k
        np.testing.assert_array_equal(b.session.q, items[k].touch.q)
        true_link = wait_readout(page, "True link", lambda v: v.startswith("panda_link4"))
        assert true_link == "panda_link4 (link 4, touched)"
        est = items[k].estimate
        assert wait_readout(page, "Est. link", lambda v: v.startswith(est.body)).startswith(
            est.body
        )
        assert readout(page, "True s") == "unknown (real data)"
        assert readout(page, "Residual angle (deg)") == f"{est.residual_angle_deg:.2f}"
        assert readout(page, "Status") == b.panel.readouts["Status"].value
        # "Next touch" steps on, the page follows.
        button(page, "Next touch").click()
        want = f"{items[k + 1].true_body} (link {items[k + 1].touch.link}, touched)"
        assert wait_readout(page, "True link", lambda v: v == want) == want
        assert b.session.replay_index == k + 1
        button(page, "Previous touch").click()
        wait_readout(page, "True link", lambda v: v == true_link)
        # The scene: the touched link highlighted, the orange estimate arrow drawn.
        assert b.scene.highlight == "panda_link4" and b.scene.est_arrow.visible
        end = time.time() + 40
        counts = {}
        while time.time() < end:
            img, box = shot(page, "browser_replay_franka"), canvas_box(page)
            counts = {
                "touched link4": link_pixels(img, LINK4_BLUE, box),
                "estimate": link_pixels(img, ESTIMATE_LIT, box, hue_tol=10.0),
            }
            if counts["touched link4"] > 300 and counts["estimate"] > 30:
                break
            page.wait_for_timeout(500)
        assert counts["touched link4"] > 300 and counts["estimate"] > 30, counts
        page.close()
    finally:
        app.stop()
        th.join(5)
        app.close()
    assert app.errors == []
