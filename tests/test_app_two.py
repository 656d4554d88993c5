"""Two contacts in the app: the second contact, the two-contact estimator, what the view says.

Session level (no browser): the second contact's torques against MuJoCo's own sum of two
mj_applyFT forces (testsupport/pair_truth, no app code), the view's contacts against
``ContactEstimator(max_contacts=2)`` on the same torques, recovery where the independent
exact-pair scan finds no rival, a single contact kept as one, the refusals on planar4 and
with the cone. One browser test ticks "Second contact" and looks for the two estimates
and the pair heat map.
"""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np
import pytest

from app.live import display, pairmap
from app.live.gui import _headline
from app.live.records import ContactSpec, Status
from app.live.session import Session, readouts
from conftest import LWR7, PANDA
from estimator import ContactEstimator, EstimatorOptions
from estimator.pair import pair_distance
from testsupport.chromium import launch
from testsupport.pair_truth import PairTruth

# (robot, MJCF, first (segment, phi), second (segment, phi)): pairs that are LOCATED
# noise-free at the home pose (both contacts on links where enough joints respond).
LOCATED_PAIRS = [
    ("lwr7", LWR7, (4, 0.6), (6, 1.5)),
    ("panda", PANDA, (12, 0.6), (20, 1.5)),
]


def _set_pair(s: Session, first, second, f1=20.0, f2=15.0) -> None:
    L = s._lengths
    s.contact = ContactSpec(first[0], 0.5 * L[first[0]], first[1], f1)
    s.second = ContactSpec(second[0], 0.5 * L[second[0]], second[1], f2)


def _mujoco_tau(path, s: Session, q) -> np.ndarray:
    """[N m] (nv,) The two contacts' torques by MuJoCo alone (PairTruth: mj_applyFT)."""
    truth = PairTruth(path)
    out = []
    for c in (s.contact, s.second):
        seg = s.robot.segments[c.segment]
        g = mujoco.mj_name2id(truth.m, mujoco.mjtObj.mjOBJ_GEOM, seg.geom)
        out.append(truth.contact(q, g, c.t / seg.length, c.phi, c.magnitude))
    return truth.torques(q, out), truth


@pytest.mark.parametrize("robot,path,first,second", LOCATED_PAIRS, ids=["lwr7", "panda"])
def test_two_mujoco_forces_are_located_by_the_apps_pipeline(robot, path, first, second):
    s = Session(robot, snr_db=None, seed=3)
    _set_pair(s, first, second)
    out = s.step({"second_on": True})
    v = out.view
    assert out.problems == () and v.max_contacts == 2 and len(v.truths) == 2
    tau, truth = _mujoco_tau(path, s, v.q)
    # The summed torques are MuJoCo's own sum of the two forces (1e-9 N m: rounding).
    assert np.max(np.abs(v.tau_true - tau)) <= 1e-9
    # The independent scan finds no exact pair 2 cm or more from the truth: the pair is
    # determined, so the estimate must be the truth.
    T = np.array([tr.axis_point for tr in v.truths])
    assert not any(pair_distance(p, T) >= 0.02 for p, _ in truth.exact_pairs(v.q, tau))
    est = v.estimate
    assert v.status == "LOCATED" and len(est.contacts) == 2
    # Noise-free: the surface points within 1 mm (the polish stops at 0.1 um of arc; the
    # remainder is the rounding of MuJoCo's vs Pinocchio's kinematics).
    for e in v.contact_errors:
        assert e is not None and e[0] <= 1.0 and e[1] <= 1.0 and abs(e[2]) <= 1.0
    # The same answer as the estimator's own call on the same torques.
    ref = ContactEstimator(s.robot, EstimatorOptions(max_contacts=2, keep_samples=True))
    want = ref.estimate(v.q, v.tau_measured)
    for a, b in zip(est.contacts, want.contacts, strict=True):
        assert a.segment == b.segment and a.s == pytest.approx(b.s, abs=1e-12)
        assert a.amplitude == pytest.approx(b.amplitude, rel=1e-9)
    h = _headline(v, readouts(v))
    assert h.word == "LOCATED" and h.why.startswith("two contacts on ")
    assert readouts(v)["Contacts"].startswith("2 of at most 2: two contacts")


def test_noisy_pairs_match_the_estimator_and_the_strip_says_why():
    """With noise the view's estimate is still ContactEstimator(max_contacts=2)'s on the
    view's measured torques; the strip reads the selection (two, or a rival pair)."""
    s = Session("lwr7", snr_db=40.0, seed=5)
    s.step({"second_on": True})
    for k2, phi2 in ((6, 1.5), (5, -1.2), (2, 1.5)):
        s.second = ContactSpec(k2, 0.5 * s._lengths[k2], phi2, 15.0)
        v = s.step({}).view
        opts = EstimatorOptions(max_contacts=2, keep_samples=True, noise_std=v.sigma)
        want = ContactEstimator(s.robot, opts).estimate(v.q, v.tau_measured)
        got = v.estimate
        assert len(got.contacts) == len(want.contacts)
        for a, b in zip(got.contacts, want.contacts, strict=True):
            assert a.s == pytest.approx(b.s, abs=1e-12)
        assert got.selection == want.selection
        h = _headline(v, readouts(v))
        if len(got.contacts) == 2 and got.ambiguity == "rival":  # the gravest kind
            assert got.rival_pairs and h.word == "AMBIGUOUS" and h.why.startswith("rival pair")
        elif len(got.contacts) == 2 and not got.ambiguous:
            assert h.word == "LOCATED" and h.why.startswith("two contacts")


@pytest.mark.parametrize("robot", ["lwr7", "panda"])
def test_a_single_contact_with_the_two_contact_estimator_stays_one(robot):
    """One true contact, 40 dB noise (seeded): the one-vs-two test keeps one (it splits a
    single contact with probability split_significance = 1e-3 per estimate)."""
    s = Session(robot, snr_db=40.0, seed=11)
    out = s.step({"two_contacts": True})
    assert out.problems == ()
    for _ in range(6):
        s.random_contact()
        v = s.step({}).view
        assert v.max_contacts == 2 and len(v.truths) == 1
        if v.estimate is None:  # below the detection threshold
            continue
        assert len(v.estimate.contacts) == 1, v.estimate.selection
        assert v.estimate.selection.startswith("one contact")
        if v.status == "LOCATED":
            h = _headline(v, readouts(v))
            assert h.why.startswith("one contact explains the torques")


def test_two_contacts_forced_into_one_without_the_two_contact_estimator():
    """The single-contact estimator keeps its answer (max_contacts=1) for one contact: the
    view is the same as before the two-contact options existed (default options)."""
    s = Session("lwr7", snr_db=None, seed=2)
    v = s.step({}).view
    want = ContactEstimator(s.robot, EstimatorOptions(keep_samples=True)).estimate(
        v.q, v.tau_measured)
    assert v.max_contacts == 1 and v.estimate.s == pytest.approx(want.s, abs=1e-15)
    assert readouts(v)["Contacts"] == "1 (single-contact estimator)"
    assert v.pair_map is None and v.truths == (v.truth,)


def test_refused_on_planar4_and_with_the_cone():
    p = Session("planar4")
    out = p.step({"second_on": True})
    assert not p.second_on and len(out.view.truths) == 1
    assert "second contact unavailable" in out.problems[0] and "joints" in out.problems[0]
    assert "joints" in out.view.two_note
    out = p.step({"two_contacts": True})
    assert not p.settings.two_contacts and "two-contact estimator unavailable" in out.problems[0]
    s = Session("lwr7")
    assert s.two_refusal() == ""
    assert s.step({"second_on": True}).view.max_contacts == 2
    v = s.step({"force_model": "cone"}).view
    # The second force stays simulated; the cone estimator runs with one contact.
    assert len(v.truths) == 2 and v.max_contacts == 1 and "cone" in v.two_note
    out = s.step({"second_on": False})
    out = s.step({"second_on": True})  # with the cone the switch is refused
    assert not s.second_on and "cone" in out.problems[0]
    out = s.step({"force_model": "normal"})
    assert out.view.max_contacts == 1 and out.view.two_note == ""  # the second is off
    assert s.step({"second_on": True}).view.max_contacts == 2


def test_the_second_gizmo_snaps_onto_the_arm():
    s = Session("lwr7", snr_db=None)
    s.step({"second_on": True})
    st = s.robot.backbone(s.q)
    k = 2
    z = st.R_world_segment[k, :, 2]
    x = st.R_world_segment[k, :, 0]
    off = st.origin[k] + 0.4 * s._lengths[k] * z - (s._radii[k] + 0.01) * x
    v = s.step({"drag2": off}).view
    assert s.second.segment == k
    assert s.second.t == pytest.approx(0.4 * s._lengths[k], abs=1e-9)
    assert s.second.phi == pytest.approx(0.0, abs=1e-9)  # pulled onto the +x side's normal
    surface = v.truths[1].surface_point
    assert np.linalg.norm(surface - (off + 0.01 * x)) <= 1e-9
    assert s.contact == s.static.default_contact(len(s.robot.segments))  # the first stays


def test_the_pair_map_is_the_estimators_pair_profile():
    """The map's darkest pixel lies at the located pair (within two pair-grid spacings) and
    is no lower than the polished pair's cost (the polish only improves on the grid)."""
    s = Session("lwr7", snr_db=None)
    _set_pair(s, (4, 0.6), (6, 1.5))
    v = s.step({"second_on": True}).view
    pm = v.pair_map
    assert pm is not None and pm.cost.shape == (pairmap.PAIR_MAP_SIZE,) * 2
    np.testing.assert_array_equal(pm.cost, pm.cost.T)
    assert pm.cost.min() >= v.estimate.cost - 1e-12
    i, j = np.unravel_index(np.argmin(pm.cost), pm.cost.shape)
    got = sorted((pm.s[i], pm.s[j]))
    want = sorted(t.s for t in v.truths)
    spacing = 1.0 / pm.samples
    assert np.max(np.abs(np.array(got) - want)) <= 2 * spacing + 1.0 / len(pm.s)
    image = pairmap.pair_image(pm)
    assert image.shape == (len(pm.s), len(pm.s), 3) and image.dtype == np.uint8
    svg = display.pair_svg(image, [("link1", 0.0, 0.5), ("link2", 0.5, 1.0)],
                           true_pairs=(tuple(want),), estimate=tuple(got))
    assert svg.startswith('<svg id="tc-pair-landscape"') and svg.count("<circle") == 2


def test_the_headline_words_for_one_and_two_contacts():
    assert display.headline("LOCATED", "", (), "on link4 and link6", contacts=2).why == (
        "two contacts on link4 and link6")
    assert display.headline("LOCATED", "", (), "on link5", contacts=1).why == (
        "one contact explains the torques: on link5")
    h = display.headline(Status.AMBIGUOUS, "", ("rival",), contacts=2)
    assert h.word == "AMBIGUOUS" and h.why.startswith("rival pair")
    assert display.headline("LOCATED", "", (), "on link5").why == "on link5"


# ---------------------------------------------------------------------------- in a browser
@pytest.mark.browser
def test_ticking_second_contact_shows_two_estimates_and_the_pair_map():
    from playwright.sync_api import sync_playwright
    from test_browser import _row_xpath, readout

    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0, snr_db=None)
    th = threading.Thread(target=app.run, daemon=True)
    th.start()
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(app.url)
            page.wait_for_selector("#tc-status", timeout=30000)
            assert page.locator("#tc-pair-landscape").count() == 0
            page.get_by_role("tab", name="Contact", exact=True).click()
            page.locator(_row_xpath("Second contact")).first.locator("input").first.check()
            page.wait_for_selector("#tc-pair-landscape", timeout=15000)
            b = app.shared()
            end = time.time() + 10
            while time.time() < end and (b.last_view is None or b.last_view.estimate is None
                                         or len(b.last_view.estimate.contacts) < 2):
                page.wait_for_timeout(50)
            est = b.last_view.estimate
            assert b.session.second_on and len(est.contacts) == 2
            assert all(label.visible for label in b.scene.est_labels)
            assert [label.text for label in b.scene.est_labels] == ["estimate 1", "estimate 2"]
            assert b.scene.handle2.visible and b.scene.est_arrow2.visible
            # Noise-free, the default pair (link5 and link7) is located.
            strip = page.locator("#tc-status").inner_text()
            assert strip.split("\n")[0].strip() == "LOCATED"
            assert "two contacts on link5 and link7" in strip
            # The 3D labels draw on the canvas (checked on the server's nodes above); the
            # panel's readouts of the second estimate are in the page.
            assert readout(page, "Est. link 2").startswith("link7")
            assert readout(page, "Contacts").startswith("2 of at most 2")
            browser.close()
    finally:
        app.stop()
        th.join(5)
        app.close()


def test_panel_disables_the_two_contact_controls_on_planar4():
    from app.live.server import ContactApp

    app = ContactApp("planar4", port=0, seed=0)
    try:
        b = app.shared()
        assert b.panel.second_on.disabled and b.panel.two_contacts.disabled
        assert b.panel.two_why.content.startswith("**Unavailable here:**")
    finally:
        app.close()
    app = ContactApp("lwr7", port=0, seed=0)
    try:
        b = app.shared()
        assert not b.panel.second_on.disabled and not b.panel.two_contacts.disabled
        app._update(b, {"force_model": "cone"})
        assert b.panel.second_on.disabled and "cone" in b.panel.two_why.content
        app._update(b, {"force_model": "normal"})
        assert not b.panel.second_on.disabled
    finally:
        app.close()



# ---------------------------------------------------------------------------- recordings
def test_a_recording_holds_both_contacts_and_the_pair_landscape(tmp_path):
    """Two steps: two contacts (both truths, both estimates, the pair image), then one
    (the second's entities cleared). Read back from the file alone."""
    from test_recording import read

    from app.recording import RunRecorder

    s = Session("lwr7", snr_db=None)
    _set_pair(s, (4, 0.6), (6, 1.5))
    v = s.step({"second_on": True}).view
    path = tmp_path / "two.rrd"
    with RunRecorder(path, s.robot) as rec:
        rec.log_step(1, q=v.q, tau_measured=v.tau_measured, estimate=v.estimate,
                     truth=v.truths[0], second_truth=v.truths[1], pair_landscape=True)
        w = s.step({"second_on": False}).view
        rec.log_step(2, q=w.q, tau_measured=w.tau_measured, estimate=w.estimate,
                     truth=w.truth, pair_landscape=True)
    rows = read(path)
    arrows = [r for r in rows["/world/estimate/contacts"] if r.get("step") == 1]
    labels = arrows[0]["Arrows3D:labels"]
    assert [x.split(":")[0] for x in labels] == ["estimate 1", "estimate 2"]
    image = [r for r in rows["/pair_landscape/cost"] if r.get("step") == 1]
    assert image, "no pair image at step 1"
    s2 = [r for r in rows["/plots/s/estimate_2"] if r.get("step") == 1]
    assert s2[0]["Scalars:scalars"] == [pytest.approx(v.estimate.contacts[1].s)]
    loc2 = [r for r in rows["/plots/error/location_2_mm"] if r.get("step") == 1]
    assert loc2[0]["Scalars:scalars"][0] <= 1.0  # noise-free: within 1 mm of a truth
    assert [r for r in rows["/world/truth/second"] if r.get("step") == 1]
    # Step 2: one contact: the second truth and the pair entities cleared.
    for entity in ("/world/truth/second", "/world/estimate/contacts", "/pair_landscape"):
        assert any(r.get("step") == 2 for r in rows[entity]), entity


def test_the_two_push_recording_says_when_the_second_arrives_and_leaves(tmp_path):
    """``python -m app.recording two`` (40 steps, 60 dB): the estimator's second_onset and
    second_release are in the text log, two contacts in the middle half only."""
    from test_recording import read

    from app.recording.cli import main

    path = tmp_path / "two.rrd"
    assert main(["two", "--out", str(path), "--steps", "40", "--quiet"]) == 0
    rows = read(path)
    events = [r["TextLog:text"][0] for r in rows["/events"]]
    assert any(t.startswith("second contact onset: link5") and "link7" in t
               for t in events), events
    assert any(t.startswith("second contact released: one contact explains the torques, "
                            "link5") for t in events), events
    two = sorted(r["step"] for r in rows["/plots/s/estimate_2"]
                 if r.get("Scalars:scalars") is not None)
    assert two == list(range(10, 30))  # steps 40 // 4 to 40 - 40 // 4 (exclusive)
    assert {r["step"] for r in rows["/pair_landscape/cost"]
            if r.get("DepthImage:buffer") is not None} == set(two)
