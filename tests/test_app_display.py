"""The status strip's words and the landscape figure, from real estimates and landscapes of
the session (MuJoCo torques, the estimator), read back from the HTML they make."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.live import display
from app.live.records import Status

pytest.importorskip("mujoco")


def test_each_reason_code_gives_its_word_and_one_line():
    h = display.headline(Status.AMBIGUOUS, "flat valley: ...", ("valley",))
    assert h.word == "AMBIGUOUS" and "cyan" in h.why
    h = display.headline(Status.AMBIGUOUS, "rival minima", ("rival", "model_rejected"))
    assert h.word == "MODEL DOES NOT FIT"  # a rejected model outranks the ambiguity
    h = display.headline("LOCATED", "", ("implausible_force",))
    assert h.word == "MODEL DOES NOT FIT" and "implausibly large" in h.why
    h = display.headline("LOCATED", "", (), "on link5")
    assert h == display.Headline("LOCATED", "on link5")
    h = display.headline("NO CONTACT", "no force is applied", ())
    assert h == display.Headline("NO CONTACT", "no force is applied")


def test_the_strip_escapes_its_text_and_stays_fixed_on_screen():
    out = display.status_html(display.Headline("ERROR", "<script>x</script> & more"), 440, 320)
    assert "<script>" not in out and "&lt;script&gt;" in out and "&amp; more" in out
    assert "position:fixed" in out and 'role="status"' in out
    # Centred over the 3D view between the docked panels on a wide window.
    assert "calc(440px + (100vw - 760px) / 2)" in out
    copy = display.status_html(display.Headline("LOCATED", "on link5"), copy=True)
    assert 'id="tc-status-figure"' in copy and 'aria-hidden="true"' in copy


def _session_view(force_model: str):
    from app.live.session import Session

    s = Session("lwr7", snr_db=None, seed=0)
    s.configure(force_model=force_model)
    return s, s.update()


def test_the_figure_draws_the_cone_and_the_normal_profile_on_the_same_torques():
    from app.live.gui import _link_spans

    s, v = _session_view("cone")
    land = v.landscape
    assert land.force_model == "cone" and land.profile_normal is not None
    links = _link_spans(s.robot)
    svg = display.landscape_svg(v.image, land, links, true_s=v.truth.s, est_s=v.estimate.s)
    lines = re.findall(r'<polyline points="([^"]+)" fill="none" stroke="([^"]+)"', svg)
    assert [c for _, c in lines] == [display.PALETTE["blue"], display.PALETTE["sky"]]
    # Each curve has one point per s of the landscape, inside the plot's box.
    for pts, _ in lines:
        xy = np.array([p.split(",") for p in pts.split()], dtype=float)
        assert len(xy) == len(land.s)
        assert np.all(xy[:, 0] >= display.L - 1e-9)
        assert np.all(xy[:, 0] <= display.L + display.PW + 1e-9)
        assert np.all(xy[:, 1] >= display.PROF_Y - 1e-9)
        assert np.all(xy[:, 1] <= display.PROF_Y + display.PROF_H + 1e-9)
    assert "cone model" in svg and "normal model" in svg
    # Every body along the backbone is named once, in order of s.
    assert [name for name, _, _ in links] == [f"link{i}" for i in range(1, 8)]
    assert np.all(np.diff([lo for _, lo, _ in links]) > 0) and links[-1][2] == 1.0


def test_the_normal_model_draws_one_profile_and_no_landscape_a_placeholder():
    from app.live.gui import _link_spans

    s, v = _session_view("normal")
    svg = display.landscape_svg(v.image, v.landscape, _link_spans(s.robot))
    assert svg.count("<polyline") == 1 and "normal model" in svg
    blank = display.landscape_svg(None, None, _link_spans(s.robot))
    assert "<polyline" not in blank and "no landscape" in blank


def test_a_long_reason_reads_as_short_sentences_one_a_line():
    from app.live.panel_text import WHY_ID, short_sentences, why_html

    reason = ("flat valley: the torques fit along 10 cm of link2 (too few joints; none near); "
              "rival minima on link1 (cost 5e-05); implausible force: 452 N")
    assert short_sentences(reason) == [
        "Flat valley: the torques fit along 10 cm of link2 (too few joints; none near).",
        "Rival minima on link1 (cost 5e-05).",
        "Implausible force: 452 N.",
    ]
    assert short_sentences("") == [] and short_sentences("done.") == ["Done."]
    html = why_html(reason, "unused", (("Touch", "touch 1/21: <b>"),))
    assert f'id="{WHY_ID}"' in html and html.count("<li>") == 3 and "unused" not in html
    assert "&lt;b&gt;" in html  # text is escaped
    assert why_html("", "on link5: 1 mm from the truth").count("<li>") == 1


def test_every_link_is_labelled_in_the_figures_with_one_convention():
    import re

    from app.live import display
    from app.live.panel_text import link_spans
    from app.robots import ROBOTS
    from estimator import RobotModel

    assert display.short_names(["panda_link1", "panda_link5"]) == ("link", ["1", "5"])
    assert display.short_names(["link1", "link7"]) == ("link", ["1", "7"])
    assert display.short_names(["base", "upper_arm"]) == ("", ["base", "upper_arm"])
    for name in ("lwr7", "panda"):
        links = link_spans(RobotModel.from_mjcf(ROBOTS[name]))
        for svg in (display.landscape_svg(None, None, links),
                    display.landscape_svg(None, None, links, big=True)):
            texts = re.findall(r"<text[^>]*>([^<]*)</text>", svg)
            numbers = [re.search(r"(\d+)$", n).group(1) for n, _, _ in links]
            band = texts[texts.index("link") + 1 : texts.index("link") + 1 + len(links)]
            assert band == numbers, (name, band)  # every link, the tip's too


def test_the_moving_arms_strip_shows_a_new_word_once_it_held_half_a_second():
    """The hysteresis rule (gui.STRIP_HOLD), frame by frame at 30 Hz: a word that flickers
    for a few frames never reaches the strip; one that holds shows after 0.5 s; other modes
    show every frame's word."""
    from types import SimpleNamespace

    from app.live.display import Headline
    from app.live.gui import STRIP_HOLD, Panel

    assert STRIP_HOLD == 0.5
    me = SimpleNamespace(_strip_shown=None, _strip_since=None)
    words = ["LOCATED"] * 10 + ["AMBIGUOUS", "NO CONTACT", "AMBIGUOUS"] + ["LOCATED"] * 5 \
        + ["AMBIGUOUS"] * 20
    shown = []
    for i, w in enumerate(words):
        view = SimpleNamespace(mode="moving", sim_time=i / 30)
        shown.append(Panel._held(me, view, Headline(w, w.lower())).word)
    assert shown[:18] == ["LOCATED"] * 18  # the 3-frame flicker never shows
    first = shown.index("AMBIGUOUS")  # frame 18 starts the held word: shown 15 frames later
    assert first == 18 + 15 and all(s == "AMBIGUOUS" for s in shown[first:])
    static = SimpleNamespace(mode="static", sim_time=None)
    assert Panel._held(me, static, Headline("NO CONTACT", "")).word == "NO CONTACT"
