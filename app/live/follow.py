"""The camera follows the contact: a browser whose view loses the contact or the estimate
gets its camera framed again (:func:`app.live.scene.camera_frame`), without pressing F.

The rule (:func:`out_of_view`): a point of interest (the true contact point, each estimated
contact's point) that projects outside the inner :data:`INNER` of the browser's 3D view on
either axis, or behind its camera, is out of view; so is a 3D label whose box on screen
(:func:`app.live.framing.label_boxes`) reaches past the view's edge (a label cut by the
edge or by a docked panel). The camera is then framed on the arm, the contact and the
labels (:func:`app.live.framing.frame`). The server checks it when those points or the
labels change (a new touch, a seek in a log, the moving arm's next estimate, the projector
preset's larger labels), never while they stay put, so a person who orbits away from them
is not pulled back; and at most once per :data:`MIN_INTERVAL` per browser, so a moving
estimate does not shake the camera.
"""

from __future__ import annotations

import math
import time

import numpy as np

from app.live.framing import (
    INNER,
    MARGIN_PX,
    frame,
    label_boxes,
    rotation,
    screen_bounds,
    strip_inset,
)

__all__ = ["INNER", "MIN_INTERVAL", "follow", "follow_due", "interest", "labels_cut", "out_of_view",
           "strip_top"]

MIN_INTERVAL = 1.0  # [s] the least time between two framings of one browser's camera


def interest(view) -> np.ndarray:
    """(k, 3) [m] the points a view is about: its true contacts' and its estimated
    contacts' surface points (k may be 0)."""
    pts = [np.asarray(t.surface_point, dtype=float) for t in view.truths]
    est = view.estimate
    if est is not None:
        pts += [np.asarray(c.surface_point, dtype=float) for c in est.contacts]
    return np.array(pts).reshape(-1, 3)


def out_of_view(wxyz, position, fov: float, aspect: float, points: np.ndarray,
                inner: float = INNER) -> bool:
    """Whether any of ``points`` (k, 3) [m] falls outside the inner ``inner`` of a camera's
    view: orientation ``wxyz`` (viser's camera-to-world, OpenCV axes: +z forward, +y down),
    ``position`` (3,) [m], vertical field of view ``fov`` [rad], ``aspect`` = width / height.
    """
    if len(points) == 0:
        return False
    p = (np.asarray(points, dtype=float) - np.asarray(position, dtype=float)) @ rotation(wxyz)
    if np.any(p[:, 2] <= 1e-6):
        return True
    t = math.tan(fov / 2)
    x = p[:, 0] / (p[:, 2] * t * aspect)
    y = p[:, 1] / (p[:, 2] * t)
    return bool(np.any(np.abs(x) > inner) or np.any(np.abs(y) > inner))


def strip_top(b, camera) -> float:
    """[px] The status strip's band at the top of ``camera``'s view (a viser camera
    handle) for binding ``b``: :func:`app.live.framing.strip_inset` of what its panel's
    strip says, at its preset's size, in that view's width."""
    panel = getattr(b, "panel", None)
    return strip_inset(getattr(panel, "headline", None), getattr(panel, "big", False),
                       float(camera.image_width))


def labels_cut(camera, position, look_at, boxes, margin: float = MARGIN_PX / 2,
               wxyz=None, top: float = 0.0, arm=()) -> bool:
    """Whether a label of ``boxes`` reaches past the edge of ``camera``'s view (its size
    as the browser reported it), or it or a point of ``arm`` (k, 3) [m] into the band of
    ``top`` [px] at its top (the status strip's), when it sits at ``position`` looking at
    ``look_at`` (``wxyz``: the orientation it has, else the one looking there with +z up).
    The arm's points count with the usable view's outer 5 % around them (its radius)."""
    size = (float(camera.image_width), float(camera.image_height))
    if min(size) <= 0:
        return False
    position, look_at = np.asarray(position, float), np.asarray(look_at, float)
    if top > 0 and len(arm):
        a = screen_bounds(position, look_at, camera.fov, size, arm, [], 0.9, wxyz, top)
        if a is None or a[1] < top + margin:
            return True
    if not boxes:
        return False
    b = screen_bounds(position, look_at, camera.fov, size, [], boxes, wxyz=wxyz)
    return b is None or b[0] < margin or b[1] < margin + top or b[2] > size[0] - margin or (
        b[3] > size[1] - margin)


def follow(b, view, clients, now: float | None = None) -> None:
    """Frame the cameras of ``clients`` (viser client handles showing binding ``b``, an
    :class:`app.live.server.Binding`) that lost ``view``'s points of interest or cut its
    labels, when those (or its view's size: a page laid out again) changed since
    ``b.followed`` had them for that browser (a new browser: checked once); one framed
    less than :data:`MIN_INTERVAL` ago is looked at again at ``b.follow_at`` (the loop's
    next pass then)."""
    pts = interest(view)
    boxes = label_boxes(b.scene, view)
    arm = view.backbone.reshape(-1, 3)
    key = pts.round(3).tobytes() + repr([(x.text, x.width) for x in boxes]).encode()
    now = time.monotonic() if now is None else now
    for client in clients:
        try:
            cam = client.camera
            top = strip_top(b, cam)  # its view's size, the strip's band in it:
            mine = key + repr((cam.image_width, cam.image_height, round(top))).encode()
            if b.followed.get(client.client_id) == mine:
                continue
            lost = out_of_view(cam.wxyz, cam.position, cam.fov, cam.aspect, pts)
            framed = None
            if not lost and labels_cut(cam, cam.position, cam.look_at, boxes, wxyz=cam.wxyz,
                                       top=top, arm=arm):
                framed = frame(view, cam, b.scene, top)  # a cut label: reframed if it helps
                lost = not labels_cut(cam, *framed, boxes, top=top, arm=arm)
            if not lost:
                b.followed[client.client_id] = mine
                continue
            last = b.framed.get(client.client_id, -math.inf)
            if now - last < MIN_INTERVAL:
                b.follow_at = min(b.follow_at or math.inf, last + MIN_INTERVAL)
                continue
            position, look_at = framed or frame(view, cam, b.scene, top)
            with client.atomic():  # one camera message, not two
                cam.position, cam.look_at = position, look_at
            b.framed[client.client_id] = now
            b.followed[client.client_id] = mine
        except (AssertionError, ValueError):  # not yet sent its first camera
            continue


def follow_due(b, clients) -> bool:
    """Whether the cameras of binding ``b`` (:class:`app.live.server.Binding`) are to be
    looked at again outside an update (the loop asks each pass): one was framed too
    recently, a browser of ``clients`` is not checked yet or its view changed size, or the
    labels changed (the idle probe's, the projector preset's)."""
    due = bool(b.follow_at) and time.monotonic() >= b.follow_at
    if due:
        b.follow_at = 0.0
    new = any(c.client_id not in b.followed or c.camera.image_width != b.sizes.get(
        c.client_id) for c in clients)
    for c in clients:
        b.sizes[c.client_id] = c.camera.image_width
    labels = tuple((lb.visible, lb.text, lb.font_screen_scale) for lb, _ in b.scene.labels())
    changed, b.label_state = labels != b.label_state, labels
    return due or new or changed
