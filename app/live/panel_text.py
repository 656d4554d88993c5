"""The panel's words: the Overview's lines, the status strip's headline, link names, the
second contact's and the log's first lines (from a view or the robot alone, no viser)."""

from __future__ import annotations

import math

from app.live import display, pairmap
from app.live.records import Status, View
from estimator.options import EstimatorOptions

__all__ = [
    "dependent_off",
    "figure_caption",
    "headline_of",
    "intro",
    "joint_range",
    "link_name",
    "link_spans",
    "log_intro",
    "off_lines",
    "pair_figure",
    "short_sentences",
    "two_line",
    "who_line",
    "why_html",
]


def joint_range(j) -> tuple[float, float, float, str]:
    """(min, max, step, unit) of a joint's slider, inside the joint's limits."""
    if j.revolute:
        lo = math.ceil(math.degrees(j.lower) * 10) / 10
        hi = math.floor(math.degrees(j.upper) * 10) / 10
        return lo, hi, 0.1, "deg"
    lo = math.ceil(j.lower * 1000) / 1000
    hi = math.floor(j.upper * 1000) / 1000
    return lo, hi, 0.001, "m"


def who_line(presenter: bool, shared: bool) -> str:
    if presenter:
        return "everyone connected sees the same arm; the presenter moves it"
    if shared:
        return "everyone connected sees and moves the same arm"
    return "this browser has its own arm"


_LEGEND = (
    "Black arrow: true force; orange: estimate; pink: rival explanations; cyan line: "
    "where along the arm the contact could be (flat valleys, the noise interval)."
)


def intro(mode: str, robot: str, who: str, hotkeys: bool = True) -> str:
    """The Overview's first lines: what this mode shows and what the person can do
    (``hotkeys``: the keyboard shortcuts exist, i.e. not in presenter mode)."""
    if mode == "replay":
        keys = " (hotkeys N / B)" if hotkeys else ""
        what = (
            f"**{robot}, Franka replay**: recorded touches on a real Panda. Pick a touch in "
            f"*Replay*{keys}; the touched link is highlighted, only the link is known (no "
            "true point or force). Orange arrow: the estimate."
        )
    elif mode == "log":
        keys = " (hotkey P)" if hotkeys else ""
        what = (
            f"**{robot}, log replay**: a recorded log on a timeline (the *Log replay* folder "
            f"below: the Sample slider, play / pause{keys}, step). The arm in its logged "
            "pose; only the torques are known (no true point or force). Orange arrow: the "
            "estimate of each sample."
        )
    elif mode == "live":
        what = (
            f"**{robot}, live**: a running robot's ROS 2 topics over DDS (*Live (ROS 2)*: "
            "pause, scrub back). The arm in its current pose; only the torques are known. "
            "Orange arrow: the estimate of the sample shown, as `torque-contact watch` made it."
        )
    elif mode == "moving":
        keys = ", hotkey P" if hotkeys else ""
        what = (
            f"**{robot}, moving arm**: the arm follows a trajectory into a post; the "
            f"estimator tracks the contact live (*Moving arm*: play / stop{keys}). " + _LEGEND
        )
    else:
        keys = " (hotkey R: random contact)" if hotkeys else ""
        what = (
            f"**{robot}**: drag the gizmo on the arm (it snaps onto the surface), or use "
            f"*Contact*{keys}. " + _LEGEND
        )
    return f"{what} Session: {who}."


def link_spans(robot) -> list[tuple[str, float, float]]:
    """(body name, s_lo, s_hi) of each body along the backbone (a body's segments merged):
    the one name the figure uses for a link."""
    out: list[tuple[str, float, float]] = []
    b = robot.s_bounds
    for k, seg in enumerate(robot.segments):
        if out and out[-1][0] == seg.body:
            out[-1] = (seg.body, out[-1][1], float(b[k + 1]))
        else:
            out.append((seg.body, float(b[k]), float(b[k + 1])))
    return out


def link_name(robot, k: int) -> str:
    """A segment's name as the panel writes it everywhere: its body's name, with the
    segment number only where the body has several (e.g. the Panda's link5)."""
    body = robot.segments[k].body
    if sum(seg.body == body for seg in robot.segments) > 1:
        return f"{body} (segment {k})"
    return body


def headline_of(view: View, texts: dict[str, str]) -> display.Headline:
    """The status strip's word and line for a view (replay: right or wrong link, and why)."""
    est = view.estimate
    codes = est.codes if est is not None else ()
    where = f"on {est.body}" if est is not None else ""  # the body: the figure's link names
    count = 0 if view.max_contacts == 1 or est is None else len(est.contacts)
    if count == 2:
        where = "on " + " and ".join(c.body for c in est.contacts)
        locs = [f"{e[0]:.0f}" for e in view.contact_errors if e is not None]
        if len(locs) == 2:
            where += f": {locs[0]} and {locs[1]} mm from the nearest truth"
    elif view.errors is not None:
        where += (
            f": {texts['Location error (mm)']} mm and {texts['Direction error (deg)']}° "
            "from the truth"
        )
    rp = view.replay
    cone = None  # the cone model's estimate: its own failure on the strip
    if est is not None and est.force_model == "cone":
        cone = math.degrees(math.atan(EstimatorOptions().friction))  # as the session runs it
    if rp is None:
        return display.headline(view.status, view.reason, codes, where, count, cone)
    detail = f"touch {rp.index + 1}/{rp.count}: {rp.true_body} touched"
    if est is not None and rp.estimated_link == rp.true_link:
        where = f"on {est.body}, the touched link (right)"
    elif est is not None:
        where = f"on {est.body}, but {rp.true_body} was touched (wrong link)"
    h = display.headline(view.status, view.reason, codes, where, cone_deg=cone)
    v = view.verdict
    if est is not None and v is not None:  # right or wrong, whatever the word
        best = "the best is the touched link" if rp.estimated_link == rp.true_link else (
            f"the best is {est.body}")
        among = ("among them" if rp.true_body in v.links else "not among them")
        detail = (f"touch {rp.index + 1}/{rp.count}: {rp.true_body} touched, reported "
                  f"{v.links_text}: {best}, the touched link {among}")
    if h.word == Status.LOCATED and rp.estimated_link == rp.true_link:
        return h
    return display.Headline(h.word, h.why, detail)


def two_line(why: str) -> str:
    """The second contact folder's first line: what it does, or why it is off."""
    if why:
        return f"**Unavailable here:** {why}"
    return ("A second push with its own gizmo; both true forces are black, the estimates "
            "orange (labelled estimate 1 / 2), rival pairs pink.")


def pair_figure(view: View, links, big: bool = False) -> str:
    """The (s1, s2) landscape of a view with two estimated contacts (its SVG; ``big``: the
    projector's text)."""
    est = view.estimate
    a, b = est.contacts[0], est.contacts[1]
    truths = view.truths
    return display.pair_svg(
        pairmap.pair_image(view.pair_map), links,
        true_pairs=((truths[0].s, truths[1].s),) if len(truths) == 2 else (),
        estimate=(a.s, b.s),
        rivals=tuple((x.s, y.s) for x, y in est.rival_pairs),
        big=big,
    )


def log_intro(info) -> str:
    """The log replay folder's first line: the log, its length, effort and tare."""
    kept = "" if info.count == info.samples else f" ({info.count} on the timeline)"
    return (
        f"**{info.label}**: {info.samples} samples{kept} over "
        f"{info.span[1] - info.span[0]:.3f} s, effort {info.effort}; tare: {info.tare}. The "
        "arm in its logged pose, the estimate of each sample."
    )


WHY_ID = "tc-why"
"""The DOM id of the panel's "why" block (:func:`why_html`)."""


def short_sentences(text: str) -> list[str]:
    """A long reason as short sentences: split at each "; " outside parentheses, each part
    starting with a capital and ending with a full stop ("flat valley: ...; rival minima
    ..." -> ["Flat valley: ....", "Rival minima ...."]). Empty text: no sentence."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth = max(0, depth - 1)
        elif ch == ";" and depth == 0 and text[i + 1 : i + 2] in (" ", ""):
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    out = []
    for part in (p.strip() for p in parts):
        if not part:
            continue
        part = part[0].upper() + part[1:]
        out.append(part if part[-1] in ".!?" else part + ".")
    return out


def why_html(reason: str, fallback: str = "", extra: tuple[tuple[str, str], ...] = ()) -> str:
    """The why in full, wrapped: the status's reason as one short sentence a line (none:
    ``fallback``, the strip's own line), then ``extra`` (label, text) lines (the replay's
    touch, the contacts' count, the log's detection). The strip keeps its one line; this
    block is where the whole of it is read."""
    import html

    lines = short_sentences(reason) or short_sentences(fallback)
    items = "".join(f"<li>{html.escape(line)}</li>" for line in lines)
    more = "".join(
        f'<div><b>{html.escape(label)}:</b> {html.escape(text)}</div>' for label, text in extra
    )
    return (
        f'<div id="{WHY_ID}" class="tc-why" style="font-size:15px;line-height:1.35;'
        'white-space:normal;overflow-wrap:anywhere;padding:2px 12px 6px 12px">'
        '<div style="font-weight:700">Why</div>'
        f'<ul style="margin:2px 0 4px 0;padding-left:18px">{items}</ul>{more}</div>'
    )


def dependent_off(settings) -> dict[str, str]:
    """Setting key -> why its control does nothing with the other ``settings`` (a
    :class:`~app.live.records.Settings`): the panel disables it and says this beside it."""
    if settings.force_model == "cone":
        return {"method": "the cone model needs the profile search (Force model normal "
                          "for DIRECT)",
                "direct_maxeval": "only the DIRECT search spends it"}
    if settings.method == "direct":
        return {"force_model": "DIRECT searches the normal model only (Global search "
                               "profile for the cone)"}
    return {"direct_maxeval": "only the DIRECT search spends it (Global search: profile)"}


MODE_OFF = {
    "replay": "The Franka replay shows each touch's own estimate, with the noise measured at "
              "rest: the estimator and noise settings are off (Landscape still draws).",
    "log": "The log replay uses the log's own torques and noise: Noise on and SNR are off.",
}
"""Why a mode leaves settings off (:attr:`app.live.modes.Mode.ignored`), by mode name."""


def off_lines(mode: str, off: dict[str, str], labels: dict[str, str]) -> str:
    """The Estimator folder's first lines: why its disabled controls do nothing here
    (``off``: key -> why, :func:`dependent_off`; ``labels``: key -> the control's label)."""
    if mode in MODE_OFF:
        return f"**Off here.** {MODE_OFF[mode]}"
    parts = [f"*{labels[k]}*: {why}" for k, why in off.items() if k in labels]
    return ("**Off here.** " + "; ".join(parts) + ".") if parts else ""


def figure_caption(view: View) -> str:
    """The figure panel's caption: what the heat map of ``view`` draws, and nothing else."""
    if view.landscape is None:
        return "No heat map: no torque on the joints, or *Landscape* is off."
    est, parts = view.estimate, [
        "Heat map: dark = the torques are explained (0°), bright = not (180°, √ scale)."]
    if est is not None and len(est.samples):
        parts.append("Black dots: samples the search evaluated.")
    if view.replay is not None:
        parts.append("White bars: over the touched link.")
    elif view.truth is not None:
        parts.append("White ring: the true contact.")
    if est is not None:
        parts.append("Orange ×: the estimate.")
        if est.candidates:
            parts.append("Pink ×: rival explanations.")
    if view.pair_map is not None:
        parts.append("Below: the (s₁, s₂) map of the two estimated contacts (the best pair "
                     "of forces at each pair of points).")
    return " ".join(parts)
