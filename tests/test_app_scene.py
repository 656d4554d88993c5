"""The scene's geometry helpers: arrows that stay above the ground, the camera framing."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")


def test_an_arrow_whose_tail_would_reach_below_the_ground_is_shortened():
    from app.live.scene import ARROW_LENGTH, GROUND_CLEARANCE, _arrows

    end = np.array([[0.3, 0.0, 0.05]])  # [m] 5 cm above the ground
    up = np.array([[0.0, 0.0, 40.0]])  # [N] pushing up: the tail would be 24 cm below
    (tail, head), = _arrows(end, up)
    assert np.allclose(head, end[0])
    assert tail[2] == pytest.approx(GROUND_CLEARANCE, abs=1e-12)
    assert np.allclose(tail[:2], end[0, :2])  # still along the force
    # Sideways: untouched, to scale.
    (tail, _), = _arrows(end, np.array([[20.0, 0.0, 0.0]]))
    assert np.linalg.norm(end[0] - tail) == pytest.approx(0.006 * 20.0)
    # An implausible force is drawn short, not to scale.
    (tail, _), = _arrows(np.array([[0.3, 0.0, 0.8]]), np.array([[0.0, 0.0, -450.0]]), True)
    assert np.linalg.norm(tail - [0.3, 0.0, 0.8]) == pytest.approx(ARROW_LENGTH[0])


@pytest.mark.parametrize("aspect", [0.5, 0.75, 1.6])
def test_the_framed_camera_sees_the_whole_arm_and_the_contact(aspect):
    from app.live.scene import camera_frame
    from app.live.session import Session

    s = Session("lwr7", snr_db=None, seed=0)
    v = s.update()
    fov = math.radians(75.0)
    position, look_at = camera_frame(v, fov, aspect)
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    pts = np.concatenate([v.backbone.reshape(-1, 3), v.truth.surface_point[None]])
    rel = pts - position
    depth = rel @ forward
    assert np.all(depth > 0)
    tan_v = math.tan(fov / 2)
    assert np.all(np.abs(rel @ up / depth) <= tan_v)  # inside the vertical field of view
    assert np.all(np.abs(rel @ right / depth) <= tan_v * aspect)  # and the horizontal one


def test_the_projector_preset_thickens_arrows_and_enlarges_points_and_labels():
    from app.live.scene import EST_ARROW, LABEL_SCALE, PROJECTOR_SCALE, TRUE_POINT_RADIUS
    from app.live.server import ContactApp

    app = ContactApp("lwr7", port=0, seed=0)
    try:
        b = app.shared()
        b.inputs.put("projector", True)
        app.step()
        sc = b.scene
        assert sc.est_arrow.shaft_radius == pytest.approx(
            PROJECTOR_SCALE * EST_ARROW["shaft_radius"]
        )
        assert sc.true_point.radius == pytest.approx(PROJECTOR_SCALE * TRUE_POINT_RADIUS)
        assert all(
            lb.font_screen_scale == pytest.approx(PROJECTOR_SCALE * LABEL_SCALE)
            for lb in sc._labels.values()
        )
        b.inputs.put("projector", False)
        app.step()
        assert sc.est_arrow.shaft_radius == pytest.approx(EST_ARROW["shaft_radius"])
        assert app.errors == []
    finally:
        app.close()
