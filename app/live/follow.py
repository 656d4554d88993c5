"""The camera follows the contact: a browser whose view loses the contact or the estimate
gets its camera framed again (:func:`app.live.scene.camera_frame`), without pressing F.

The rule (:func:`out_of_view`): a point of interest (the true contact point, each estimated
contact's point) that projects outside the inner :data:`INNER` of the browser's 3D view on
either axis, or behind its camera, is out of view. The server checks it when those points
change (a new touch, a seek in a log, the moving arm's next estimate), never while they stay
put, so a person who orbits away from them is not pulled back; and at most once per
:data:`MIN_INTERVAL` per browser, so a moving estimate does not shake the camera.
"""

from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["INNER", "MIN_INTERVAL", "follow", "interest", "out_of_view"]

INNER = 0.8
"""A point must project within this fraction of the half-width and half-height of the 3D
view (its label, beside it, then fits too in most cases)."""
MIN_INTERVAL = 1.0  # [s] the least time between two framings of one browser's camera


def interest(view) -> np.ndarray:
    """(k, 3) [m] the points a view is about: its true contacts' and its estimated
    contacts' surface points (k may be 0)."""
    pts = [np.asarray(t.surface_point, dtype=float) for t in view.truths]
    est = view.estimate
    if est is not None:
        pts += [np.asarray(c.surface_point, dtype=float) for c in est.contacts]
    return np.array(pts).reshape(-1, 3)


def _rotation(wxyz) -> np.ndarray:
    """The (3, 3) rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def out_of_view(wxyz, position, fov: float, aspect: float, points: np.ndarray,
                inner: float = INNER) -> bool:
    """Whether any of ``points`` (k, 3) [m] falls outside the inner ``inner`` of a camera's
    view: orientation ``wxyz`` (viser's camera-to-world, OpenCV axes: +z forward, +y down),
    ``position`` (3,) [m], vertical field of view ``fov`` [rad], ``aspect`` = width / height.
    """
    if len(points) == 0:
        return False
    p = (np.asarray(points, dtype=float) - np.asarray(position, dtype=float)) @ _rotation(wxyz)
    if np.any(p[:, 2] <= 1e-6):
        return True
    t = math.tan(fov / 2)
    x = p[:, 0] / (p[:, 2] * t * aspect)
    y = p[:, 1] / (p[:, 2] * t)
    return bool(np.any(np.abs(x) > inner) or np.any(np.abs(y) > inner))


def follow(b, view, clients, now: float | None = None) -> None:
    """Frame the cameras of ``clients`` (viser client handles showing binding ``b``, an
    :class:`app.live.server.Binding`) that lost ``view``'s points of interest, when those
    changed since ``b.followed``; one framed less than :data:`MIN_INTERVAL` ago is looked
    at again at ``b.follow_at`` (the loop's next pass then)."""
    from app.live.scene import camera_frame

    pts = interest(view)
    key = pts.round(3).tobytes()
    if key == b.followed:
        return
    now = time.monotonic() if now is None else now
    waited = False
    for client in clients:
        try:
            cam = client.camera
            if not out_of_view(cam.wxyz, cam.position, cam.fov, cam.aspect, pts):
                continue
            last = b.framed.get(client.client_id, -math.inf)
            if now - last < MIN_INTERVAL:
                waited = True
                b.follow_at = min(b.follow_at or math.inf, last + MIN_INTERVAL)
                continue
            cam.position, cam.look_at = camera_frame(view, cam.fov, cam.aspect)
            b.framed[client.client_id] = now
        except (AssertionError, ValueError):  # not yet sent its first camera
            continue
    if not waited:
        b.followed = key
