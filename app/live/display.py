"""What the panel shows as HTML: the status strip and the landscape figure (heat map and
profile on one s axis). Text and numbers in, HTML strings out; no viser here.

The status strip is a ``position: fixed`` block at the top of the browser window: it stays
on screen whatever the panel does (scrolled, collapsed, a phone's bottom sheet). The
figure is one inline SVG: the heat map image (JPEG, base64) with its phi ticks, a band of
link names under it, the s ticks, a colour bar, and the profile below on the same s axis,
so a valley in the image lines up with the flat stretch of the curve.

Colours: Okabe-Ito (colour-blind safe), none of them the estimate's orange.
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
import threading
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from app.live import heatmap
from app.live.pagejs import GO_TO_TIME
from app.live.records import Status
from estimator.verdict import Word, word_of

__all__ = ["Headline", "PALETTE", "headline", "landscape_svg", "pair_svg", "status_html"]

PALETTE = {
    "blue": "#0072B2",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "purple": "#CC79A7",
    "grey": "#666666",
    "black": "#141414",
}
"""Okabe-Ito colours used by the plots and the status strip (no orange, no red/green pair)."""
ESTIMATE_HEX = "#ff8200"  # the estimate's orange, as lit in the 3D view and the heat map
TRUE_HEX = "#141414"  # the true force's near-black (app.live.scene.TRUE_RGB)

STATUS_COLOURS = {  # (background, text)
    "LOCATED": (PALETTE["blue"], "#ffffff"),
    "AMBIGUOUS": (PALETTE["yellow"], "#141414"),
    "MODEL DOES NOT FIT": (PALETTE["purple"], "#141414"),
    "NO CONTACT": ("#4d4d4d", "#ffffff"),
    "ERROR": ("#141414", "#ffffff"),
}
STATUS_ID = "tc-status"
"""The strip's element id (tests and screen readers find it by this); its copy in the
docked figure panel (on screen while the control panel is collapsed) has ``-figure``
appended."""

_WHY = {
    "valley": "too few joints respond here: it could be anywhere along the cyan stretch",
    "rival": "another place on the arm explains the torques as well (pink arrows)",
    "uncertain": "within the noise a long stretch (cyan) fits equally well",
    "coaxial": "at a boundary of two links on one joint axis: either link",
    "model_rejected": "the torques are not one normal force at one point (friction, a "
    "second contact or a model error)",
    "implausible_force": "the force that would explain the torques is implausibly large",
}
"""One line per reason code of :attr:`estimator.ContactEstimate.reasons`."""

CONE_REJECTED = ("the torques are not one force within the friction cone ({deg:.0f}° off the "
                 "normal) at one point (a push leaning further, a second contact or a model "
                 "error)")
"""The ``model_rejected`` line of an estimate of the cone force model (``{deg}``: the
cone's half-angle, atan of the friction coefficient): the cone's failure, not the normal
model's."""


@dataclass(frozen=True)
class Headline:
    """The status strip's content."""

    word: Status | str
    """LOCATED, AMBIGUOUS, NO CONTACT, MODEL DOES NOT FIT or ERROR ("": nothing yet)."""
    why: str
    """One line: where (LOCATED) or why not."""
    detail: str = ""
    """A smaller line under it (the replay: which link was touched, which estimated)."""


_WHY_PAIR = {
    "rival": "rival pair: another pair of points explains the torques as well (pink arrows)",
    "valley": "two contacts, but too few joints respond: one could be anywhere along the "
    "cyan stretch",
    "uncertain": "two contacts, but within the noise a long stretch (cyan) fits equally well",
}
"""The two-contact lines of the ambiguity codes (an estimate with two contacts)."""


def headline(status: Status, reason: str, codes: tuple[str, ...], where: str = "",
             contacts: int = 0, cone_deg: float | None = None) -> Headline:
    """The strip's word and line for a view's status, reason and the estimate's codes: the
    word by :func:`estimator.verdict.word_of` (the verdict's precedence; the view's status
    is the verdict's word, see app.live.pipeline).

    Args:
        status: the view's status (LOCATED, AMBIGUOUS, NO CONTACT, ERROR).
        reason: the view's reason sentence (used for NO CONTACT and ERROR).
        codes: the estimate's reason codes (empty without an estimate).
        where: LOCATED's line (e.g. "on link5, 3 mm and 2° from the truth").
        contacts: with the two-contact estimator, the contacts the estimate holds (1 or 2:
            the line says "two contacts" or "one contact explains the torques"); 0: the
            single-contact estimator.
        cone_deg: [deg] the estimate came from the friction-cone force model, of this
            half-angle (its rejection says so, :data:`CONE_REJECTED`); None: the normal model.
    """
    status = Status(status)
    if status in (Status.NO_CONTACT, Status.ERROR):
        return Headline(status, reason)
    word = word_of(codes, spread=status == Status.AMBIGUOUS)  # the verdict's precedence
    if word == Word.MODEL_DOES_NOT_FIT:
        code = "model_rejected" if "model_rejected" in codes else "implausible_force"
        if code == "model_rejected" and cone_deg is not None:
            return Headline(Status.MODEL_DOES_NOT_FIT, CONE_REJECTED.format(deg=cone_deg))
        return Headline(Status.MODEL_DOES_NOT_FIT, _WHY[code])
    if word == Word.AMBIGUOUS:
        code = next((c for c in codes if c in _WHY), "")
        if contacts == 2 and code in _WHY_PAIR:
            return Headline(Status.AMBIGUOUS, _WHY_PAIR[code])
        return Headline(Status.AMBIGUOUS, _WHY.get(code, reason))
    if contacts == 2:
        return Headline(Status.LOCATED, "two contacts" + (f" {where}" if where else ""))
    if contacts == 1:
        return Headline(Status.LOCATED, "one contact explains the torques"
                        + (f": {where}" if where else ""))
    return Headline(Status.LOCATED, where)


def status_html(h: Headline, left: int = 0, right: int = 0, copy: bool = False) -> str:
    """The fixed strip at the top of the window: the word large, the line under it.

    Args:
        h: what it says.
        left, right: [px] widths of the panels docked at the window's edges: on a wide
            window the strip is centred over the 3D view between them (on a narrow one,
            where the panels become a bottom sheet, over the window).
        copy: the copy in the docked figure panel (its own id, hidden from screen readers:
            both copies sit at the same place, one over the other).
    """
    bg, fg = STATUS_COLOURS.get(h.word, STATUS_COLOURS["ERROR"])
    detail = (
        f'<div style="font-size:14px;line-height:1.2;opacity:.9">{html.escape(h.detail)}</div>'
        if h.detail
        else ""
    )
    cls = "tc-status"
    who = 'aria-hidden="true"' if copy else 'role="status" aria-live="polite"'
    return (
        f"<style>.{cls}{{left:50%;max-width:92vw}}@media (min-width:900px){{.{cls}{{"
        f"left:calc({left}px + (100vw - {left + right}px) / 2);"
        f"max-width:calc(100vw - {left + right + 24}px)}}}}</style>"
        f'<div id="{STATUS_ID}{"-figure" if copy else ""}" class="{cls}" {who} '
        'style="position:fixed;'
        "top:10px;transform:translateX(-50%);z-index:150;width:max-content;"
        f"background:{bg};color:{fg};padding:5px 16px;border-radius:8px;"
        "text-align:center;box-shadow:0 2px 8px rgba(0,0,0,.35);font-family:sans-serif;"
        'pointer-events:none">'
        f'<div style="font-size:32px;font-weight:800;letter-spacing:1px;line-height:1.15">'
        f"{html.escape(h.word)}</div>"
        f'<div style="font-size:17px;line-height:1.25">{html.escape(h.why)}</div>{detail}</div>'
    )


PROJECTOR_PAGE_SCALE = 1.3
"""The projector preset's scale of the panels' type and spacing (viser's Mantine theme:
13 px labels at 16.9 px, 12.6 px tabs at 16.4 px)."""


def projector_css(on: bool) -> str:
    """The page style of the projector preset (``on``), or none: the panels' text and
    spacing :data:`PROJECTOR_PAGE_SCALE` larger, the strip's word 40 px, its line 24 px
    and its detail 18 px, the why 18 px (the figures' own text: :func:`landscape_svg`'s
    ``big``)."""
    if not on:
        return ""

    def rows(n: int) -> str:  # the n-th line of the strip and of its copy
        return ", ".join(f"#{STATUS_ID}{c} > div:nth-of-type({n})" for c in ("", "-figure"))

    return (
        f'<style id="tc-projector">:root{{--mantine-scale:{PROJECTOR_PAGE_SCALE}}}'
        f"{rows(1)}{{font-size:40px !important}}{rows(2)}{{font-size:24px !important}}"
        f"{rows(3)}{{font-size:18px !important}}.tc-why{{font-size:18px !important}}"
        ".tc-fig-normal{display:none !important}.tc-fig-big{display:block !important}"
        ".mantine-Input-input{font-size:16px !important}</style>"
    )


def dual_figure(normal: str, big: str) -> str:
    """Both sizes of a figure in one element (presenter mode: each browser's own projector
    style, :func:`projector_css`, shows the big one, the others the normal one); the big
    copy's ids get ``-big`` so that none is there twice."""
    for name in ("tc-landscape", "tc-pair-landscape", "tc-viridis", "tc-timeline"):
        big = big.replace(f'id="{name}"', f'id="{name}-big"').replace(f"#{name})", f"#{name}-big)")
    return (f'<div class="tc-fig-normal">{normal}</div>'
            f'<div class="tc-fig-big" style="display:none">{big}</div>')


# ---------------------------------------------------------------------------- the figure
W = 470  # [svg px] figure width
L, R = 46, 14  # [svg px] left margin (phi ticks) and right margin
PW = W - L - R  # plot width
HEAT_Y, HEAT_H = 22, 200  # heat map top and height
BAND_Y, BAND_H = HEAT_Y + HEAT_H + 2, 18  # link names
TICK_Y = BAND_Y + BAND_H + 14  # s tick labels
BAR_Y = TICK_Y + 14  # colour bar
PROF_Y, PROF_H = BAR_Y + 52, 170  # profile plot
H = PROF_Y + PROF_H + 62
PROFILE_FLOOR = -8.0  # [log10 cost] the profile's axis starts here


def _x(s) -> float:
    return L + PW * float(s)


def _jpeg_b64(image: np.ndarray, quality: int = 88) -> str:
    from PIL import Image  # pillow comes with matplotlib (the app extra)

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="JPEG", quality=quality)
    return base64.b64encode(buf.getvalue()).decode("ascii")


PROJECTOR_TEXT = 1.55
"""The projector preset's text scale in the figures: 11-unit ticks at 17 units, which the
docked panel (440 px for 470 units) shows at 16 px."""
_scale = threading.local()


def _k() -> float:
    """The text scale of the figure being drawn (1, or :data:`PROJECTOR_TEXT`)."""
    return getattr(_scale, "k", 1.0)


@contextmanager
def _text_scale(big: bool):
    """Draw a figure's text at the projector's scale (``big``) or the normal one."""
    before = _k()
    _scale.k = PROJECTOR_TEXT if big else 1.0
    try:
        yield _scale.k
    finally:
        _scale.k = before


def _n(v: float) -> float | int:
    """A coordinate as the figures write it: a whole number without ".0"."""
    return int(v) if float(v).is_integer() else v


def _text(x, y, s, size=12, anchor="middle", fill="#222", weight="400") -> str:
    if _k() != 1:
        size = round(size * _k(), 1)
    return (
        f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size}" text-anchor="{anchor}" '
        f'fill="{fill}" font-weight="{weight}">{html.escape(str(s))}</text>'
    )


def short_names(names: list[str]) -> tuple[str, list[str]]:
    """(axis label, one label per link): the figures' one convention for link names. Names
    that share a stem and end in distinct numbers ("link1" ... "link7", "panda_link1" ...)
    are labelled by their numbers under the axis label "link" (a number fits the narrowest
    link); other names by themselves without the prefix they all share (e.g. "arm_")."""
    import re

    prefix = os.path.commonprefix(names) if len(names) > 1 else ""
    prefix = prefix[: prefix.rfind("_") + 1] if "_" in prefix else ""
    rest = [n[len(prefix):] for n in names]
    parts = [re.fullmatch(r"([A-Za-z_]*?)(\d+)", n) for n in rest]
    if all(parts) and len({m.group(1) for m in parts}) == 1 and \
            len({m.group(2) for m in parts}) == len(parts):
        return parts[0].group(1).rstrip("_") or "link", [m.group(2) for m in parts]
    return "", rest


def _link_band(links: list[tuple[str, float, float]], y: float, h: float) -> list[str]:
    """Alternating shaded bands, one per link, each labelled by :func:`short_names` (its
    axis label left of the band; the full name is the band's tooltip)."""
    axis, labels = short_names([name for name, _, _ in links])
    out = [_text(L - 3, y + h - 5, axis, size=11, anchor="end")] if axis else []
    for i, ((name, lo, hi), label) in enumerate(zip(links, labels, strict=True)):
        x0, x1 = _x(lo), _x(hi)
        shade = "#e4e4e4" if i % 2 else "#cfcfcf"
        out.append(f'<rect x="{x0:.1f}" y="{y}" width="{x1 - x0:.1f}" height="{h}" '
                   f'fill="{shade}"><title>{html.escape(name)}</title></rect>')
        if axis or x1 - x0 >= 6.5 * _k() * len(label):  # a number always fits
            out.append(_text((x0 + x1) / 2, y + h - 5, label, size=11))
    return out


def _colour_bar() -> list[str]:
    """Viridis on the heat map's sqrt scale, with angle ticks."""
    stops = "".join(
        f'<stop offset="{t:.2f}" stop-color="rgb{tuple(int(c) for c in rgb)}"/>'
        for t, rgb in ((t, heatmap.VIRIDIS[int(t * 255)]) for t in np.linspace(0, 1, 11))
    )
    x0, w = L + PW * 0.42, PW * 0.58
    out = [
        f'<defs><linearGradient id="tc-viridis">{stops}</linearGradient></defs>',
        f'<rect x="{x0:.1f}" y="{BAR_Y}" width="{w:.1f}" height="10" fill="url(#tc-viridis)"/>',
        _text(x0 - 6, BAR_Y + 9, "torque angle", size=11, anchor="end"),
    ]
    for deg in (0, 10, 45, 90, 180):
        x = x0 + w * math.sqrt(deg / 180.0)
        out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{BAR_Y + 10}" y2="{BAR_Y + 14}" '
                   'stroke="#222"/>')
        anchor = "end" if deg == 180 and _k() > 1 else "middle"  # inside the figure
        out.append(_text(x, BAR_Y + 14 + 11 * _k(), f"{deg}°", size=11, anchor=anchor))
    return out


def _s_ticks(y: float) -> list[str]:
    out = []
    for s in (0.0, 0.25, 0.5, 0.75, 1.0):
        anchor = "start" if s == 0 else "end" if s == 1 else "middle"
        out.append(_text(_x(s), y, f"{s:g}", size=11, anchor=anchor))
    return out


def _polyline(s, y, colour, width=2.0, dash="") -> str:
    pts = " ".join(f"{_x(a):.1f},{b:.1f}" for a, b in zip(s, y, strict=True))
    d = f' stroke-dasharray="{dash}"' if dash else ""
    return (f'<polyline points="{pts}" fill="none" stroke="{colour}" '
            f'stroke-width="{width}"{d}/>')


def _profile(land, marks: dict) -> list[str]:
    """The profile plot: log10 best cost over phi at each s, for the model of the heat map
    and (cone) for the normal model too, with the true and estimated s."""
    s = np.asarray(land.s)
    curves = [(np.asarray(land.profile), PALETTE["blue"], "")]
    if land.force_model != "normal" and land.profile_normal is not None:
        curves.append((np.asarray(land.profile_normal), PALETTE["sky"], "6 4"))
    logs = [np.log10(np.clip(c, 10.0**PROFILE_FLOOR, 2.0)) for c, _, _ in curves]
    top = max(0.5, math.ceil(max(float(v.max()) for v in logs)))
    lo = PROFILE_FLOOR

    def y_of(v):
        return PROF_Y + PROF_H * (top - np.asarray(v)) / (top - lo)

    out = [f'<rect x="{L}" y="{PROF_Y}" width="{PW}" height="{PROF_H}" fill="#fafafa" '
           'stroke="#999"/>']
    for k in range(int(lo), int(math.floor(top)) + 1, 2):
        y = float(y_of(k))
        out.append(f'<line x1="{L}" x2="{L + PW}" y1="{y:.1f}" y2="{y:.1f}" stroke="#e0e0e0"/>')
        out.append(_text(L - 5, y + 4, f"1e{k}", size=11, anchor="end"))
    for b in marks["boundaries"]:
        out.append(f'<line x1="{_x(b):.1f}" x2="{_x(b):.1f}" y1="{PROF_Y}" '
                   f'y2="{PROF_Y + PROF_H}" stroke="#bbbbbb"/>')
    span = marks.get("true_span")
    if span is not None:
        out.append(f'<rect x="{_x(span[0]):.1f}" y="{PROF_Y}" '
                   f'width="{_x(span[1]) - _x(span[0]):.1f}" height="{PROF_H}" '
                   'fill="#141414" fill-opacity="0.12"/>')
    for (_, colour, dash), v in zip(curves, logs, strict=True):
        out.append(_polyline(s, y_of(v), colour, dash=dash))
    for key, colour, w in (("true_s", TRUE_HEX, 2.5), ("est_s", ESTIMATE_HEX, 2.5)):
        if marks.get(key) is not None:
            x = _x(marks[key])
            out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{PROF_Y}" '
                       f'y2="{PROF_Y + PROF_H}" stroke="{colour}" stroke-width="{w}"/>')
    out += _s_ticks(PROF_Y + PROF_H + 14)
    out.append(_text(L + PW / 2, PROF_Y + PROF_H + 14 + 14 * _k(), "s: base 0 → tip 1",
                     size=11))
    title = ("Profile: best cost over φ at each s" if _k() > 1 else
             "Profile: best cost over φ at each s (flat = cannot be told apart)")
    out.append(_text(L, PROF_Y - 6, title, size=12, anchor="start", weight="600"))
    return out


def _legend(land, marks) -> list[str]:
    y = _n(PROF_Y + PROF_H + 20 + 28 * _k())
    items = [(PALETTE["blue"], "", f"{land.force_model} model")]
    if land.force_model != "normal" and land.profile_normal is not None:
        items.append((PALETTE["sky"], "6 4", "normal model"))
    items.append((TRUE_HEX, "", "touched link" if marks.get("true_span") else "true s"))
    items.append((ESTIMATE_HEX, "", "estimate"))
    out, x = [], L
    for colour, dash, label in items:
        wide = 34 + 6.2 * _k() * len(label)
        if x > L and x + wide - 8 > W - R:  # the next row (the projector's larger text)
            x, y = L, _n(y + 16 * _k())
        d = f' stroke-dasharray="{dash}"' if dash else ""
        out.append(f'<line x1="{x}" x2="{x + 22}" y1="{y - 4}" y2="{y - 4}" stroke="{colour}" '
                   f'stroke-width="3"{d}/>')
        out.append(_text(x + 26, y, label, size=11, anchor="start"))
        x += wide
    return out


def _height(parts: list[str], floor: float) -> float:
    """[svg units] A figure's height: ``floor``, or below its lowest text line."""
    ys = [float(p.split('y="', 1)[1].split('"', 1)[0]) for p in parts if p.startswith("<text")]
    return max(floor, max(ys, default=0.0) + 8 * _k())


def landscape_svg(
    image: np.ndarray | None,
    land,
    links: list[tuple[str, float, float]],
    *,
    true_s: float | None = None,
    est_s: float | None = None,
    true_span: tuple[float, float] | None = None,
    big: bool = False,
) -> str:
    """The landscape figure as one inline SVG (HTML).

    Args:
        image: (h, w, 3) uint8 heat map with its markers (:func:`heatmap.landscape_image`),
            or None (a grey placeholder and no profile).
        land: the :class:`estimator.Landscape` of the image (None with ``image`` None).
        links: (name, s_lo, s_hi) per link along the backbone.
        true_s, est_s: the true and estimated s (None: not drawn).
        true_span: (s_lo, s_hi) of the touched link (replay), shaded in the profile.
        big: the projector preset's text (:data:`PROJECTOR_TEXT` times larger, shorter
            titles, fewer ticks; the legend wraps).
    """
    with _text_scale(big):
        parts = _landscape_parts(image, land, links, true_s, est_s, true_span)
        h = _height(parts, H)
    head = (f'<svg id="tc-landscape" viewBox="0 0 {W} {h:.0f}" width="100%" '
            'font-family="sans-serif" role="img" aria-label="objective landscape and '
            'profile">')
    return head + "".join(parts) + "</svg>"


def _landscape_parts(image, land, links, true_s, est_s, true_span) -> list[str]:
    """The landscape figure's SVG elements (at the current text scale)."""
    title = ("Heat map: cost(s, φ)" if _k() > 1 else
             "cost(s, φ): how well a force at (s, φ) explains the torques")
    parts = [_text(L, 14, title, size=12, anchor="start", weight="600")]
    if image is None:
        parts.append(f'<rect x="{L}" y="{HEAT_Y}" width="{PW}" height="{HEAT_H}" '
                     'fill="#c8c8c8"/>')
        parts.append(_text(L + PW / 2, HEAT_Y + HEAT_H / 2, "no landscape (no torque, or "
                           "Landscape off)", size=13))
    else:
        parts.append(f'<image x="{L}" y="{HEAT_Y}" width="{PW}" height="{HEAT_H}" '
                     'preserveAspectRatio="none" '
                     f'href="data:image/jpeg;base64,{_jpeg_b64(image)}"/>')
    for deg in (180, 90, 0, -90, -180) if _k() == 1 else (180, 0, -180):
        y = HEAT_Y + HEAT_H * (180 - deg) / 360
        anchor_dy = 10 if deg == 180 else -2 if deg == -180 else 4
        label = f"{deg:+d}°" if _k() == 1 else f"{deg:d}°"  # the projector's: narrower
        parts.append(_text(L - 5 if _k() == 1 else L - 3, y + anchor_dy, label if deg else "0°",
                           size=11, anchor="end"))
    if _k() == 1:  # the projector's title names φ: its ticks need the margin
        parts.append(_text(12, HEAT_Y + HEAT_H / 2, "φ", size=14))
    parts += _link_band(links, BAND_Y, BAND_H)
    parts += _s_ticks(TICK_Y)
    parts += _colour_bar()
    if land is not None:
        marks = {"boundaries": [b for _, b, _ in links[1:]], "true_s": true_s,
                 "est_s": est_s, "true_span": true_span}
        parts += _profile(land, marks)
        parts += _legend(land, marks)
    return parts


def _nice_step(span: float) -> float:
    """A tick step of 1, 2 or 5 x 10^k giving about five ticks over ``span``."""
    raw = max(span, 1e-9) / 5
    k = 10.0 ** math.floor(math.log10(raw))
    return next(m * k for m in (1, 2, 5, 10) if m * k >= raw)


TIMELINE_W = 300  # [svg units] the timeline's width: the control panel's ~290 px


def timeline_svg(info, big: bool = False) -> str:
    """The log replay's timeline in seconds (HTML): the log's span with ticks, each contact
    stretch the detector found (``info.contacts``, orange, numbered) and the current
    sample (a black line). ``info``: a :class:`app.live.records.LogInfo`."""
    t0, t1 = info.span
    lx, pw = 14, TIMELINE_W - 28

    def x(t: float) -> float:
        return lx + pw * (t - t0) / max(t1 - t0, 1e-9)

    with _text_scale(big):
        k = _k()
        parts = [f'<rect x="{lx}" y="{8 + 12 * k:.1f}" width="{pw}" height="14" fill="#e4e4e4"/>']
        for n, (_, _, a, b) in enumerate(info.contacts, 1):
            x0 = x(a)
            parts.append(f'<rect class="tc-contact" x="{x0:.1f}" y="{8 + 12 * k:.1f}" '
                         f'width="{max(x(b) - x0, 2.0):.1f}" height="14" fill="{ESTIMATE_HEX}">'
                         f"<title>contact {n}: {a:.3f} to {b:.3f} s</title></rect>")
            parts.append(_text(x0, 4 + 11 * k, str(n), size=11, anchor="start"))
        step = _nice_step((t1 - t0) * (1.6 if big else 1.0))
        v = math.ceil(t0 / step) * step
        while v <= t1 + 1e-9:
            parts.append(_text(x(v), 22 + 12 * k + 12 * k, f"{v:g}", size=11))
            v += step
        cx = x(info.time)
        parts.append(f'<line x1="{cx:.1f}" x2="{cx:.1f}" y1="{4 + 12 * k:.1f}" '
                     f'y2="{26 + 12 * k:.1f}" stroke="#141414" stroke-width="3"/>')
        h = 30 + 26 * k
        label = _text(TIMELINE_W - 14, h - 2, "log time (s)", size=11, anchor="end",
                      fill="#555")
    go = html.escape(GO_TO_TIME, quote=True)  # a click seeks there (app.live.pagejs)
    return (f'<svg id="tc-timeline" viewBox="0 0 {TIMELINE_W} {h:.0f}" width="100%" '
            f'data-tc-t0="{float(t0)!r}" data-tc-t1="{float(t1)!r}" data-tc-lx="{lx}" '
            f'data-tc-pw="{pw}" '
            f'data-tc-input="{go}" style="cursor:pointer" '
            'font-family="sans-serif" role="img" aria-label="log timeline in seconds: '
            'click to seek">'
            + "".join(parts) + label + "</svg>")


# ---------------------------------------------------------------------------- the pair map
PAIR_X, PAIR_Y, PAIR_S = 78, 40, 320  # [svg px] the pair map's left, top and side
PAIR_BAND = 18  # [svg px] the link bands along both axes
PAIR_H = PAIR_Y + PAIR_S + PAIR_BAND + 62
CANDIDATE_HEX = "#fa9fd2"  # rival pairs: the 3D view's faint pink


def _pair_xy(s1: float, s2: float) -> tuple[float, float]:
    """[svg px] Where (s1, s2) lies on the pair map (s1 right, s2 up)."""
    return PAIR_X + PAIR_S * float(s1), PAIR_Y + PAIR_S * (1.0 - float(s2))


def _pair_bands(links: list[tuple[str, float, float]]) -> list[str]:
    """Link bands under the map (s1) and left of it (s2, names turned), with s ticks."""
    axis, labels = short_names([name for name, _, _ in links])
    out, yb, xb = [], PAIR_Y + PAIR_S + 2, PAIR_X - 2 - PAIR_BAND
    if axis:
        out.append(_text(PAIR_X - 4, yb + PAIR_BAND - 5, axis, size=11, anchor="end"))
    for i, ((name, lo, hi), label) in enumerate(zip(links, labels, strict=True)):
        shade = "#e4e4e4" if i % 2 else "#cfcfcf"
        x0, x1 = PAIR_X + PAIR_S * lo, PAIR_X + PAIR_S * hi
        y0, y1 = _pair_xy(0, hi)[1], _pair_xy(0, lo)[1]
        tip = f"<title>{html.escape(name)}</title>"
        out.append(f'<rect x="{x0:.1f}" y="{yb}" width="{x1 - x0:.1f}" height="{PAIR_BAND}" '
                   f'fill="{shade}">{tip}</rect>')
        out.append(f'<rect x="{xb}" y="{y0:.1f}" width="{PAIR_BAND}" height="{y1 - y0:.1f}" '
                   f'fill="{shade}">{tip}</rect>')
        fits = [label] if axis or x1 - x0 >= 6.5 * _k() * len(label) else []
        if fits:
            out.append(_text((x0 + x1) / 2, yb + PAIR_BAND - 5, fits[0], size=11))
            cx, cy = xb + PAIR_BAND - 5, (y0 + y1) / 2
            out.append(f'<text x="{cx:.1f}" y="{cy:.1f}" font-size="{11 * _k():g}" '
                       'text-anchor="middle" '
                       f'fill="#222" transform="rotate(-90 {cx:.1f} {cy:.1f})">'
                       f"{html.escape(fits[0])}</text>")
    for v in (0.0, 0.5, 1.0):
        x, y = _pair_xy(v, v)
        out.append(_text(x, yb + PAIR_BAND + 2 + 11 * _k(), f"{v:g}", size=11))
        out.append(_text(xb - 4, y + 4, f"{v:g}", size=11, anchor="end"))
    return out


def _pair_mark(s1: float, s2: float, kind: str) -> str:
    """A marker at the pair (s1, s2), drawn in the half s1 < s2."""
    a, b = sorted((float(s1), float(s2)))
    x, y = _pair_xy(a, b)
    if kind == "true":  # white ring, black rim (the heat map's minima are dark)
        return (f'<circle cx="{x:.1f}" cy="{y:.1f}" r="7" fill="none" stroke="#141414" '
                f'stroke-width="4"/><circle cx="{x:.1f}" cy="{y:.1f}" r="7" fill="none" '
                'stroke="#ffffff" stroke-width="2"/>')
    colour, r, w = ((ESTIMATE_HEX, 7, 3) if kind == "estimate" else (CANDIDATE_HEX, 5, 2))
    return (f'<path d="M{x - r:.1f},{y - r:.1f}L{x + r:.1f},{y + r:.1f}M{x - r:.1f},'
            f'{y + r:.1f}L{x + r:.1f},{y - r:.1f}" stroke="{colour}" stroke-width="{w}"/>')


def pair_svg(
    image: np.ndarray,
    links: list[tuple[str, float, float]],
    *,
    true_pairs: tuple[tuple[float, float], ...] = (),
    estimate: tuple[float, float] | None = None,
    rivals: tuple[tuple[float, float], ...] = (),
    big: bool = False,
) -> str:
    """The (s1, s2) landscape of two contacts as one inline SVG (HTML).

    Args:
        image: (n, n, 3) uint8 pair map (:func:`app.live.pairmap.pair_image`: s1 left to
            right, s2 bottom to top), on the heat map's colour scale.
        links: (name, s_lo, s_hi) per link along the backbone (both axes).
        true_pairs: the true pair (s1, s2) (empty: none drawn).
        estimate: the estimated pair (s1, s2).
        rivals: the rival pairs (s1, s2).
        big: the projector preset's text (as :func:`landscape_svg`'s).
    """
    with _text_scale(big):
        parts = _pair_parts(image, links, true_pairs, estimate, rivals)
        h = _height(parts, PAIR_H)
    head = (f'<svg id="tc-pair-landscape" viewBox="0 0 {W} {h:.0f}" width="100%" '
            'font-family="sans-serif" role="img" aria-label="two-contact landscape over '
            '(s1, s2)">')
    return head + "".join(parts) + "</svg>"


def _pair_parts(image, links, true_pairs, estimate, rivals) -> list[str]:
    """The pair map's SVG elements (at the current text scale)."""
    big = _k() > 1
    title = ("Two contacts: cost(s₁, s₂)" if big else
             "Two contacts: cost(s₁, s₂), the best forces at both points")
    sub = ("log₁₀ cost: dark 1e-8, bright 1" if big else
           "log₁₀ cost, 1e-8 dark to 1 bright; marked where s₁ < s₂; diagonal: one point")
    parts = [_text(L, 14, title, size=12, anchor="start", weight="600"),
             _text(L, 30, sub, size=11, anchor="start", fill="#555"),
             f'<image x="{PAIR_X}" y="{PAIR_Y}" width="{PAIR_S}" height="{PAIR_S}" '
             'preserveAspectRatio="none" style="image-rendering:pixelated" '
             f'href="data:image/jpeg;base64,{_jpeg_b64(image)}"/>']
    parts += _pair_bands(links)
    for lo in (b for _, b, _ in links[1:]):  # link boundaries across the map
        x, y = _pair_xy(lo, lo)
        parts.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{PAIR_Y}" y2="{PAIR_Y + PAIR_S}" '
                     'stroke="#ebebeb" stroke-opacity="0.5"/>')
        parts.append(f'<line x1="{PAIR_X}" x2="{PAIR_X + PAIR_S}" y1="{y:.1f}" y2="{y:.1f}" '
                     'stroke="#ebebeb" stroke-opacity="0.5"/>')
    parts += [_pair_mark(a, b, "rival") for a, b in rivals]
    parts += [_pair_mark(a, b, "true") for a, b in true_pairs]
    if estimate is not None:
        parts.append(_pair_mark(*estimate, "estimate"))
    y = PAIR_Y + PAIR_S + PAIR_BAND + 2 + 28 * _k()
    parts.append(_text(PAIR_X + PAIR_S / 2, y, "s₁ (base 0 → tip 1); s₂ up", size=11))
    x = L
    y = _n(y + 4 * _k() - 4)
    for colour, label in (("#ffffff", "true pair"), (ESTIMATE_HEX, "estimate"),
                          (CANDIDATE_HEX, "rival pairs")):
        stroke = ' stroke="#141414"' if colour == "#ffffff" else ""
        parts.append(f'<rect x="{x}" y="{y + 12}" width="14" height="10" fill="{colour}"'
                     f"{stroke}/>")
        parts.append(_text(x + 18, y + 21, label, size=11, anchor="start"))
        x += 40 + 6.2 * _k() * len(label)
    return parts

