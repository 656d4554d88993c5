"""Where a browser's camera looks from: the arm, the contact and the 3D labels in view.

:func:`camera_frame` places the camera from the view alone (the arm's extent and the
contact); :func:`frame` then pans and backs it off until the labels the scene shows fit too
(:func:`label_boxes`: each label's box on screen, from its text and its screen scale:
labels keep their pixel size whatever the distance, so a far camera does not shrink them;
only a pan, or the arm drawn smaller beside them, makes room).

Label size model (Chromium, viser 1.1.1's screen-size labels, measured on this machine's
screenshots at 1280 x 720, ``font_screen_scale`` 1.62): a text's width is its characters'
widths in em (:func:`text_em`: narrow i, l, t, f, r, space and punctuation 0.28, m and w
0.85, capitals 0.68, digits and the rest 0.55-0.56) x 11.6-11.8 px per em per unit of
scale ("link2: cannot be located: flat valley": 297 px, 15.8 em; "fixed base: makes no
torque": 244 px, 12.7 em); its box about 14 px high per unit. :data:`EM_PX` and
:data:`LINE_PX` round up (tests/test_browser_lecture.py checks that each label's text
ends inside its modelled box).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.live.records import View

__all__ = ["EM_PX", "FRAME_ASPECT", "LINE_PX", "LabelBox", "MARGIN_PX", "camera_frame",
           "fit", "frame", "label_boxes", "pixel_box", "rotation",
           "screen_bounds", "strip_inset", "text_em"]

FRAME_ASPECT = 0.75  # width / height assumed of a 3D view not yet measured (docked panels)
EM_PX = 12.4  # [px] a label's width per em of text (text_em) per unit of font_screen_scale
LINE_PX = 16.0  # [px] a label's height per unit of font_screen_scale
PAD_PX = 6.0  # [px] a label's padding (both sides together)
MARGIN_PX = 6.0  # [px] a label's least distance from the 3D view's edge
INNER = 0.8
"""The points of interest stay within this fraction of the view's half-width and
half-height (:data:`app.live.follow.INNER`, the rule that reframes)."""
MAX_BACK = 2.0  # the farthest :func:`fit` backs a camera off, x its framed distance
STRIP_FONTS = {False: ((32, 1.15), (17, 1.25), (14, 1.2)), True: ((40, 1.15), (24, 1.25),
                                                                    (18, 1.2))}
"""[px, line height in em] The status strip's word, line and detail
(:func:`app.live.display.status_html`; the projector preset's: ``projector_css``)."""
STRIP_TOP_PX, STRIP_PAD_PX, STRIP_SIDE_PX = 10.0, 10.0, 24.0 + 32.0
"""[px] The strip's top, its padding (top and bottom together) and what its text lacks of
the 3D view's width (its max-width margin and its side padding)."""
STRIP_EM = 1.04
"""[em per text_em unit] The strip's text (its word bold): 0.98-1.02 measured on this
machine's screenshots at 1280 x 720; rounded up, so that a line wraps early, not late."""


@dataclass(frozen=True)
class LabelBox:
    """One shown label: its anchor point [m] (3,), its anchor (viser's: the box's point
    that sits there, e.g. "center-left") and its size on screen [px]."""

    text: str
    point: np.ndarray
    anchor: str
    width: float
    height: float


_NARROW = set("iljtfr :.,;|!()[]'")


def text_em(text: str) -> float:
    """[em] A text's width in a sans-serif font, by character class (an estimate)."""
    return sum(0.28 if c in _NARROW else 0.85 if c in "mwMW" else 0.68 if c.isupper()
               else 0.56 if c.isdigit() else 0.55 for c in text)


def label_boxes(scene, view: View) -> list[LabelBox]:
    """The visible labels of ``scene`` (an :class:`app.live.scene.ArmScene`) where ``view``
    puts them (a label on a link moves with its geom)."""
    out = []
    for label, g in scene.labels():
        if not label.visible or not label.text:
            continue
        p = np.asarray(label.position, dtype=float)
        if g is not None:
            p = np.asarray(view.geom_pos[g], float) + rotation(view.geom_wxyz[g]) @ p
        k = float(label.font_screen_scale)
        out.append(LabelBox(label.text, p, str(label.anchor),
                            EM_PX * k * text_em(label.text) + PAD_PX, LINE_PX * k))
    return out


def pixel_box(box: LabelBox, u: float, v: float) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) [px] of a label whose anchor point projects to pixel (u, v)."""
    vert, horiz = box.anchor.split("-")
    x0 = {"left": u, "center": u - box.width / 2, "right": u - box.width}[horiz]
    y0 = {"top": v, "center": v - box.height / 2, "bottom": v - box.height}[vert]
    return x0, y0, x0 + box.width, y0 + box.height


def rotation(wxyz) -> np.ndarray:
    """The (3, 3) rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
def camera_frame(
    view: View, fov: float = math.radians(75.0), aspect: float = FRAME_ASPECT
) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) [m] of a camera that shows the whole arm and the contact.

    Args:
        view: the arm's pose, the contact and the post.
        fov: [rad] the camera's vertical field of view.
        aspect: width / height of the 3D view (the narrower side decides the distance).

    Looks from the default diagonal (front right, above); in the moving-arm mode from
    across the line between the base and the post, above, on the side of the post away
    from the arm (the arm's tip says which): the contact, on the arm's side that faces the
    post, then faces the camera, and its arrows (in the see-through post, along its push)
    lie in front of the arm, not behind it.
    """
    pts = [view.backbone.reshape(-1, 3)]
    for p in (view.truth, view.estimate):
        if p is not None:
            pts.append(np.asarray(p.surface_point)[None])
    direction = np.array([0.55, -0.8, 0.35])
    if view.obstacle is not None:
        x, y, r, h = view.obstacle
        pts.append(np.array([[x, y, 0.0], [x, y, h]]))
        u = np.array([x, y, 0.0]) / max(math.hypot(x, y), 1e-9)
        side = np.array([u[1], -u[0], 0.0])  # across the base-post line
        tip = view.backbone.reshape(-1, 3)[-1]
        if (tip[:2] - np.array([x, y])) @ side[:2] > 0:  # the arm's side of the post:
            side = -side  # the camera on the other (the contact faces the post)
        direction = side + np.array([0.0, 0.0, 0.7]) - 0.25 * u
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.2) + 0.08
    d = direction / np.linalg.norm(direction)
    half = math.atan(math.tan(fov / 2) * min(1.0, aspect))  # the narrower half-angle
    return center + d * radius / math.sin(half), center




def strip_inset(headline, projector: bool, width: float) -> float:
    """[px] The status strip's bottom edge below the window's (and the 3D view's) top, plus
    :data:`MARGIN_PX`: the band framing keeps the arm, the contact and the labels out of.
    ``headline``: what the strip says (an :class:`app.live.display.Headline`; None: 0);
    ``projector``: its larger type; ``width`` [px]: the 3D view's width (the strip's
    lines wrap within it)."""
    if headline is None or not getattr(headline, "word", ""):
        return 0.0
    avail = max(float(width) - STRIP_SIDE_PX, 80.0)
    h = STRIP_TOP_PX + STRIP_PAD_PX + MARGIN_PX
    word = headline.word
    texts = (str(getattr(word, "value", word)), headline.why, getattr(headline, "detail", ""))
    for text, (px, lh) in zip(texts, STRIP_FONTS[bool(projector)], strict=True):
        if text:
            k = 1.0 if text is texts[0] else STRIP_EM  # the word: 1.01 measured, one line
            h += _lines(text, avail / (k * px)) * px * lh
    return h


def _lines(text: str, em: float) -> int:
    """How many lines ``text`` takes, wrapped at spaces in ``em`` (:func:`text_em`) a line."""
    n, used = 1, 0.0
    for word in text.split():
        w = text_em(word)
        if used and used + text_em(" ") + w > em:
            n, used = n + 1, w
        else:
            used += (text_em(" ") if used else 0.0) + w
    return n


def _axes(position: np.ndarray, look_at: np.ndarray) -> np.ndarray:
    """(3, 3) rows: right, down, forward of a camera at ``position`` looking at ``look_at``
    with +z up (OpenCV axes, as viser's)."""
    f = look_at - position
    f = f / max(float(np.linalg.norm(f)), 1e-12)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r = r / max(float(np.linalg.norm(r)), 1e-12)
    return np.array([r, np.cross(f, r), f])


def screen_bounds(position, look_at, fov, size, points, boxes, inner: float = 1.0,
                  wxyz=None, top: float = 0.0):
    """(u0, v0, u1, v1) [px] the points' and the labels' extent in a view of ``size``
    (width, height) [px], each point counted as the box of the usable view's outer
    ``1 - inner`` around it (so that inside the view means within its inner ``inner``;
    the usable view: below ``top`` [px], the strip's band); None when one is behind the
    camera. ``wxyz``: the camera's orientation as the browser reports it (viser's
    camera-to-world; default: looking at ``look_at`` with +z up)."""
    w, h = size
    axes = _axes(position, look_at) if wxyz is None else rotation(wxyz).T
    f = (h / 2) / math.tan(fov / 2)
    rects = []
    for p, box in [(p, None) for p in points] + [(b.point, b) for b in boxes]:
        x, y, z = axes @ (np.asarray(p, dtype=float) - position)
        if z <= 1e-6:
            return None
        u, v = w / 2 + f * x / z, h / 2 + f * y / z
        du, dv = (1 - inner) * w / 2, (1 - inner) * (h - top) / 2
        rects.append((u - du, v - dv, u + du, v + dv) if box is None else pixel_box(box, u, v))
    r = np.array(rects)
    return r[:, 0].min(), r[:, 1].min(), r[:, 2].max(), r[:, 3].max()


def fit(position, look_at, fov: float, size: tuple[float, float], points, boxes,
        margin: float = MARGIN_PX, rounds: int = 40, inner: float = INNER,
        max_back: float = MAX_BACK, top: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The camera (position, look_at) [m] panned (and backed off, 12 % a round, to at most
    ``max_back`` x its distance) until ``points`` (k, 3) [m], within the view's inner
    ``inner``, and the labels ``boxes`` lie inside a view of ``size`` [px] with ``margin``
    [px], below its top ``top`` [px] (the status strip's band, :func:`strip_inset`); the
    last try after ``rounds`` when they cannot (a label wider than the view)."""
    position, look_at = np.array(position, float), np.array(look_at, float)
    w, h = size
    f = (h / 2) / math.tan(fov / 2)
    far = max_back * float(np.linalg.norm(position - look_at))
    for _ in range(rounds):
        b = screen_bounds(position, look_at, fov, size, points, boxes, inner, top=top)
        if b is None:
            break
        u0, v0, u1, v1 = b
        if u0 >= margin and v0 >= top + margin and u1 <= w - margin and v1 <= h - margin:
            break
        right, down, _ = _axes(position, look_at)
        depth = float(np.linalg.norm(look_at - position))
        shift = (right * ((u0 + u1) / 2 - w / 2)
                 + down * ((v0 + v1) / 2 - (h + top) / 2)) * depth / f
        position, look_at = position + shift, look_at + shift
        if (u1 - u0 > w - 2 * margin or v1 - v0 > h - top - 2 * margin) and (
                depth * 1.12 <= far):
            position = look_at + (position - look_at) * 1.12
    return position, look_at


def frame(view: View, camera, scene=None, top: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) [m] for a browser's ``camera`` (a viser camera handle): the arm
    and the contact (:func:`camera_frame`), then its labels too (:func:`fit`, once the
    browser has said its view's size) of ``scene`` (an :class:`app.live.scene.ArmScene`),
    all below ``top`` [px] (the status strip's band: :func:`strip_inset`)."""
    position, look_at = camera_frame(view, camera.fov, camera.aspect)
    size = (float(camera.image_width), float(camera.image_height))
    if scene is None or min(size) <= 0:
        return position, look_at
    pts = [view.backbone.reshape(-1, 3)]
    for p in (*view.truths, view.estimate):
        if p is not None:
            pts.append(np.asarray(p.surface_point, dtype=float)[None])
    return fit(position, look_at, camera.fov, size, np.concatenate(pts),
               label_boxes(scene, view), top=top)
