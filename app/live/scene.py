"""The 3D scene of one session: the arm, the contact handle, true and estimated forces.

Drawing only: every number comes from a :class:`app.live.session.View`. Works on
``server.scene`` (shared by every browser) or on ``client.scene`` (one browser).

What is drawn:

* the arm from the MJCF: each primitive geom a trimesh mesh at the geom's MuJoCo pose,
  coloured with the MJCF rgba; segments where a probe contact cannot be located are grey,
  faint and labelled "cannot be located";
* the backbone (cylinder axes) as a thin dark line; the links are slightly see-through
  so it shows;
* a ground grid;
* the contact handle (transform controls without rotations) at the true contact point;
* the true force (near-black) and the estimated force (orange) as arrows that end where
  they enter the surface, the estimate's backbone point, faint pink arrows for rival
  candidates and a cyan line along the backbone where the contact could be (flat valleys
  and the interval of s within the noise: the set of explanations). The colours stay clear
  of the handle's red / green / blue axes, drawn at the same spot;
* the second contact (the "Second contact" switch): its own handle, its true force
  (near-black) and, when two contacts are estimated, the second estimated force (orange)
  with "estimate 1" / "estimate 2" labels at both; rival pairs' members are among the pink
  candidates;
* the post of the moving-arm scenario;
* in the Franka replay: the touched link in its own colour with a "touched: link k" label,
  the other links dimmed, and an "estimate: link j" label at the estimated force (there is
  no true force to draw).
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

from app.live.framing import FRAME_ASPECT, camera_frame
from app.live.session import Session, View

__all__ = ["ArmScene", "FRAME_ASPECT", "camera_frame", "TRUE_RGB", "ESTIMATE_RGB",
           "CANDIDATE_RGB", "VALLEY_RGB"]

# Not red, green or blue: the contact handle's x / y / z axes are drawn at the true contact.
TRUE_RGB = (20, 20, 20)
"""The true force: near-black."""
ESTIMATE_RGB = (235, 85, 0)
"""The estimated force and its backbone point: orange (deep: the scene's lights brighten
it towards (235, 185, 65) on screen; heatmap.ESTIMATE_COLOUR is that lit shade)."""
CANDIDATE_RGB = (250, 170, 210)
"""Rival explanations: faint pink."""
VALLEY_RGB = (0, 185, 200)
"""Where along the backbone the contact could be (flat valleys, noise interval): cyan."""
BACKBONE_RGB = (70, 70, 70)
UNLOCATABLE_RGB = (150, 150, 150)
UNLOCATABLE_OPACITY = 0.3
DIMMED_RGB = (200, 200, 205)
DIMMED_OPACITY = 0.25
"""Franka replay: the links that were not touched."""
HANDLE_SCALE = 0.13  # [m] length of the contact handle's axes
TIP_HANDLE_SCALE = 0.07  # [m] the force arrow's tail handle (turns the force)
ARROW_M_PER_N = 0.006  # [m/N] arrow length per newton
ARROW_LENGTH = (0.06, 0.4)  # [m] shortest and longest arrow
TRUE_ARROW = {"shaft_radius": 0.0055, "head_radius": 0.021, "head_length": 0.038}  # [m]
EST_ARROW = {"shaft_radius": 0.009, "head_radius": 0.016, "head_length": 0.032}  # [m]
CANDIDATE_ARROW = {"shaft_radius": 0.004, "head_radius": 0.011, "head_length": 0.025}  # [m]
EST_POINT_RADIUS = 0.012  # [m]
TRUE_POINT_RADIUS = 0.01  # [m]
COLLAR_MINOR = 0.12  # the estimate's collar tube, as a fraction of its ring radius
COLLAR_GAP = 0.006  # [m] the collar's ring radius beyond the link's radius
SLEEVE_GAP = 0.008  # [m] a valley sleeve's radius beyond the link's radius
SLEEVE_OPACITY = 0.45
MAX_SLEEVES = 8  # valley stretches drawn as sleeves (the rest: the backbone line only)
LABEL_SCALE = 0.9  # labels' font_screen_scale (the projector preset multiplies it)
REPLAY_LABEL_SCALE = 1.1
GROUND_CLEARANCE = 0.01  # [m] an arrow's tail stays this far above the ground
POST_RGB = (140, 140, 155)
POST_OPACITY = 0.3
"""The moving arm's post: see-through, since the force arrows at the contact (they end at
the arm's surface, along the post's push) run inside it; at 0.9 it hid them."""
PROJECTOR_SCALE = 1.8
"""The projector preset: arrows' radii, points and labels grow by this factor."""


def _geom_mesh(kind: int, size: np.ndarray) -> trimesh.Trimesh | None:
    """A trimesh of a MuJoCo primitive in its own geom frame (None for other kinds)."""
    t = mujoco.mjtGeom
    if kind == t.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=40)
    if kind == t.mjGEOM_CAPSULE:
        m = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[24, 24])
        m.apply_translation([0.0, 0.0, -size[1]])
        return m
    if kind == t.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == t.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if kind == t.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(size)
        return m
    return None


def _scaled(radii: dict, k: float) -> dict:
    return {name: k * v for name, v in radii.items()}


def _z_to(d: np.ndarray) -> np.ndarray:
    """(4,) wxyz of the rotation that takes +z onto the unit vector ``d``."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.clip(z @ d, -1.0, 1.0))
    if c < -1.0 + 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, d)
    w = np.sqrt((1.0 + c) / 2.0)
    return np.concatenate([[w], axis / (2.0 * w)])


def _distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """[m] Distance from the point p to the segment a-b."""
    d = b - a
    t = float(np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - a - t * d))


def _add_trimesh(scene, name: str, mesh: trimesh.Trimesh, **kwargs):
    """A trimesh as a viser mesh (float32 vertices [m], uint32 faces), casting and receiving
    no shadows; ``kwargs`` (color, opacity, position, visible) as ``add_mesh_simple``'s."""
    return scene.add_mesh_simple(
        name,
        np.asarray(mesh.vertices, np.float32),
        np.asarray(mesh.faces, np.uint32),
        cast_shadow=False,
        receive_shadow=False,
        **kwargs,
    )


def _visible(node, on: bool) -> None:
    """Show or hide a scene node, sending a message only when that changes."""
    if node.visible != on:
        node.visible = on


def _arrows(points_end: np.ndarray, forces: np.ndarray, implausible: bool = False) -> np.ndarray:
    """(N, 2, 3) arrows that end at the given points, pointing along the forces; a tail
    that would reach below the ground is shortened to stay above it. ``implausible``: the
    shortest arrow (a force the estimator flagged as implausible is not drawn to scale)."""
    out = np.zeros((len(points_end), 2, 3))
    for i, (p, f) in enumerate(zip(points_end, forces, strict=True)):
        n = float(np.linalg.norm(f))
        length = float(np.clip(ARROW_M_PER_N * n, *ARROW_LENGTH))
        if implausible:
            length = ARROW_LENGTH[0]
        d = f / n if n > 0 else np.zeros(3)
        if d[2] > 1e-9 and p[2] - length * d[2] < GROUND_CLEARANCE:  # the tail below ground
            length = max((p[2] - GROUND_CLEARANCE) / d[2], 0.0)
        out[i] = (p - length * d, p)
    return out


def _show_sleeves(sleeves, segments, view: View) -> None:
    """A translucent cyan tube around the link over each valley stretch (``sleeves``: the
    scene's tube nodes, ``segments``: the robot's)."""
    lines = view.valley_lines[:MAX_SLEEVES]
    for i, sleeve in enumerate(sleeves):
        if i >= len(lines):
            if sleeve.visible:
                sleeve.visible = False
            continue
        a, b = lines[i]
        length = float(np.linalg.norm(b - a))
        mid = (a + b) / 2
        k = int(np.argmin([_distance(mid, *view.backbone[j]) for j in range(len(segments))]))
        r = segments[k].radius + SLEEVE_GAP
        sleeve.position = mid
        sleeve.wxyz = _z_to((b - a) / max(length, 1e-9))
        sleeve.scale = (r, r, max(length, 0.01))
        sleeve.visible = True


def _short(body: str) -> str:
    """A body's short name for the projector's 3D labels ("panda_link3" -> "link3")."""
    tail = body.rsplit("_", 1)[-1]
    return tail if tail.startswith("link") else body


def _show_post(scene, prefix: str, post, obstacle):
    """The moving arm's post (x, y, radius, height) [m] shown (made at its first showing),
    or hidden (``obstacle`` None); returns its node (None: not made yet)."""
    if obstacle is None:
        if post is not None:
            post.visible = False
        return post
    x, y, r, h = obstacle
    if post is None:
        mesh = trimesh.creation.cylinder(radius=r, height=h, sections=40)
        post = _add_trimesh(scene, f"{prefix}/obstacle", mesh, color=POST_RGB,
                            opacity=POST_OPACITY, position=(x, y, h / 2))
    post.visible = True
    return post


def _line_nodes(scene, nseg: int, prefix: str):
    """(backbone, valleys, sleeves): the backbone, the cyan valleys along it and their
    sleeves (seen through the links: a translucent tube just outside the link's surface)."""
    backbone = scene.add_line_segments(
        f"{prefix}/backbone",
        np.zeros((nseg, 2, 3), dtype=np.float32),
        BACKBONE_RGB,
        thickness=0.004,
    )
    valleys = scene.add_line_segments(
        f"{prefix}/valleys",
        np.zeros((1, 2, 3), dtype=np.float32),
        VALLEY_RGB,
        thickness=0.014,
        visible=False,
    )
    tube = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=32)
    sleeves = [
        _add_trimesh(scene, f"{prefix}/valley_sleeve/{i}", tube, color=VALLEY_RGB,
                     opacity=SLEEVE_OPACITY, visible=False)
        for i in range(MAX_SLEEVES)
    ]
    return backbone, valleys, sleeves


def _handle_nodes(scene, prefix: str):
    """(contact handle, the arrow's tail handle: drag it to turn the force within the plane
    normal to the link)."""
    handle = scene.add_transform_controls(
        f"{prefix}/contact_handle",
        scale=HANDLE_SCALE,
        disable_rotations=True,
        depth_test=False,
        line_width=3.0,
    )
    tip = scene.add_transform_controls(
        f"{prefix}/force_handle",
        scale=TIP_HANDLE_SCALE,
        disable_rotations=True,
        depth_test=False,
        line_width=2.0,
    )
    return handle, tip


def _force_nodes(scene, prefix: str):
    """(true arrow, estimated arrow). When the estimate is right the two arrows coincide: the
    true one has the thinner shaft and the wider head, so the pair reads as one two-tone
    arrow (orange shaft, black head) instead of one hiding the other."""
    true_arrow = scene.add_arrows(
        f"{prefix}/true_force", np.zeros((1, 2, 3)), TRUE_RGB, **TRUE_ARROW
    )
    est_arrow = scene.add_arrows(
        f"{prefix}/estimated_force",
        np.zeros((1, 2, 3)),
        ESTIMATE_RGB,
        **EST_ARROW,
        visible=False,
    )
    return true_arrow, est_arrow


class ArmScene:
    """The scene nodes of one session and how a view updates them.

    Args:
        scene: ``server.scene`` or ``client.scene``.
        session: gives the robot's MJCF geoms and backbone (read once).
        prefix: scene-tree prefix, so several sessions could share one scene.
    """

    def __init__(self, scene, session: Session, prefix: str = ""):
        self.scene = scene
        self.session = session
        self.prefix = prefix
        self.opacity = 0.8
        self.colour_version = 0  # link colourings sent so far (app.live.ownview resends)
        self.projector = False
        """The projector preset: thicker arrows, larger points and labels."""
        self._add_arm(scene, session, prefix)
        self._add_labels(scene, session, prefix)
        self._status: tuple[str, ...] | None = None
        scene.add_grid(
            f"{prefix}/ground",
            width=3.0,
            height=3.0,
            cell_size=0.1,
            section_size=0.5,
            plane="xy",
            position=(0.0, 0.0, 0.0),
        )
        self.backbone, self.valleys, self.sleeves = _line_nodes(
            scene, len(session.robot.segments), prefix)
        self.handle, self.tip_handle = _handle_nodes(scene, prefix)
        self.true_arrow, self.est_arrow = _force_nodes(scene, prefix)
        self._add_markers(scene, prefix)
        self._add_second(scene, prefix)
        self.highlight: str | None = None
        """The body shown as touched (Franka replay); None: no highlight."""
        self._candidates = None
        self._n_candidates = -1
        self.post = None
        self._shown_q: np.ndarray | None = None
        self._opacity_shown = self.opacity

    # ------------------------------------------------------------------ construction
    def _add_arm(self, scene, session: Session, prefix: str) -> None:
        """One mesh per MJCF primitive geom; which geom each segment's cylinder is."""
        m = session.sim.model
        self._geom_names = [m.geom(g).name or f"geom{g}" for g in range(m.ngeom)]
        self._meshes: dict[int, object] = {}
        self._rgba: dict[int, np.ndarray] = {}
        self._segment_geom: list[int | None] = []
        for seg in session.robot.segments:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, seg.geom) if seg.geom else -1
            self._segment_geom.append(gid if gid >= 0 else None)
        for g in range(m.ngeom):
            mesh = _geom_mesh(int(m.geom_type[g]), np.array(m.geom_size[g]))
            if mesh is None:
                continue
            rgba = np.array(m.geom_rgba[g], dtype=float)
            self._rgba[g] = rgba
            self._meshes[g] = _add_trimesh(
                scene,
                f"{prefix}/arm/{self._geom_names[g]}",
                mesh,
                color=tuple(int(round(255 * c)) for c in rgba[:3]),
                opacity=float(self._rgba.get(g, np.ones(4))[3]) * self.opacity,
            )

    def _add_labels(self, scene, session: Session, prefix: str) -> None:
        """A "cannot be located" label per body (hidden until the probe says so), the fixed
        base greyed and labelled."""
        m = session.sim.model
        self._labels: dict[str, object] = {}
        self.label_geoms: dict[str, int | None] = {}  # label node -> the geom it hangs on
        self._unlocatable: dict[str, str] = {}  # body -> why it cannot be located ("": it can)
        self._body_segments: dict[str, list[int]] = {}
        for k, seg in enumerate(session.robot.segments):
            self._body_segments.setdefault(seg.body, []).append(k)
        for body, ks in self._body_segments.items():
            g = self._segment_geom[ks[len(ks) // 2]]
            parent = f"{prefix}/arm/{self._geom_names[g]}" if g is not None else f"{prefix}/arm"
            self._labels[body] = scene.add_label(
                f"{parent}/unlocatable_label",
                f"{body}: cannot be located",
                visible=False,
                font_screen_scale=LABEL_SCALE,
                anchor="center-left",
            )
            self.label_geoms[self._labels[body].name] = g
        segment_geoms = {g for g in self._segment_geom if g is not None}
        # The fixed base (geoms on bodies with no joint) makes no torque at all.
        base_geoms = [
            g
            for g in self._meshes
            if g not in segment_geoms
            and m.body_jntnum[m.geom_bodyid[g]] == 0
            and m.geom_bodyid[g] != 0
        ]
        world_geoms = [g for g in self._meshes if m.geom_bodyid[g] == 0]
        for g in base_geoms + world_geoms:
            self._meshes[g].color = UNLOCATABLE_RGB
        self._base_label = None
        if base_geoms:
            self._base_label = scene.add_label(
                f"{prefix}/arm/{self._geom_names[base_geoms[0]]}/label",
                "fixed base: makes no torque",
                font_screen_scale=LABEL_SCALE,
                anchor="center-left",  # on the links' side: all labels one way, to fit
            )
            self.label_geoms[self._base_label.name] = base_geoms[0]

    def _add_markers(self, scene, prefix: str) -> None:
        """The estimate's backbone point (with an orange collar around the link, so that it
        shows through the link), the true contact point, the replay's labels."""
        self.est_point = scene.add_icosphere(
            f"{prefix}/estimated_backbone_point",
            radius=EST_POINT_RADIUS,
            color=ESTIMATE_RGB,
            visible=False,
            cast_shadow=False,
            receive_shadow=False,
        )
        ring = trimesh.creation.torus(major_radius=1.0, minor_radius=COLLAR_MINOR)
        self.est_collar = _add_trimesh(scene, f"{prefix}/estimate_collar", ring,
                                       color=ESTIMATE_RGB, visible=False)
        self.true_point = scene.add_icosphere(
            f"{prefix}/true_contact_point",
            radius=TRUE_POINT_RADIUS,
            color=TRUE_RGB,
            cast_shadow=False,
            receive_shadow=False,
        )
        self.touched_label = scene.add_label(
            f"{prefix}/replay/touched_label",
            "touched",
            visible=False,
            font_screen_scale=REPLAY_LABEL_SCALE,
            anchor="bottom-left",
        )
        self.estimate_label = scene.add_label(
            f"{prefix}/replay/estimate_label",
            "estimate",
            visible=False,
            font_screen_scale=REPLAY_LABEL_SCALE,
            anchor="top-right",
        )

    def _add_second(self, scene, prefix: str) -> None:
        """The second contact's handle, true force and point, the second estimate's arrow
        and point, and the "estimate 1 / 2" labels (hidden until two contacts show)."""
        self.handle2 = scene.add_transform_controls(
            f"{prefix}/second_contact_handle", scale=HANDLE_SCALE, disable_rotations=True,
            depth_test=False, line_width=3.0, visible=False,
        )
        self.true_arrow2 = scene.add_arrows(
            f"{prefix}/true_force_2", np.zeros((1, 2, 3)), TRUE_RGB, **TRUE_ARROW, visible=False
        )
        self.true_point2 = scene.add_icosphere(
            f"{prefix}/true_contact_point_2", radius=TRUE_POINT_RADIUS, color=TRUE_RGB,
            cast_shadow=False, receive_shadow=False, visible=False,
        )
        self.est_arrow2 = scene.add_arrows(
            f"{prefix}/estimated_force_2", np.zeros((1, 2, 3)), ESTIMATE_RGB, **EST_ARROW,
            visible=False,
        )
        self.est_point2 = scene.add_icosphere(
            f"{prefix}/estimated_backbone_point_2", radius=EST_POINT_RADIUS, color=ESTIMATE_RGB,
            visible=False, cast_shadow=False, receive_shadow=False,
        )
        self.est_labels = [
            scene.add_label(f"{prefix}/estimate_label_{i + 1}", f"estimate {i + 1}",
                            visible=False, font_screen_scale=REPLAY_LABEL_SCALE,
                            anchor="top-left")
            for i in range(2)
        ]

    # ------------------------------------------------------------------ pieces
    def labels(self) -> list[tuple[object, int | None]]:
        """Every 3D label, with the geom it hangs on (None: a world position)."""
        base = (self._base_label,) if self._base_label is not None else ()
        every = (*self._labels.values(), *base, self.touched_label, self.estimate_label,
                 *self.est_labels)
        return [(lb, self.label_geoms.get(lb.name)) for lb in every]

    def node_opacities(self, opacity: float | None = None) -> dict[str, float]:
        """Scene node -> opacity of each link mesh as drawn with the base ``opacity``
        (default: this scene's): the touched link and the faded rest (replay), else the
        locatable links at ``opacity`` and the others at :data:`UNLOCATABLE_OPACITY`."""
        opacity = self.opacity if opacity is None else float(opacity)
        status = self._status or tuple("ok" for _ in self._segment_geom)
        body, out = self.highlight, {}
        for k, g in enumerate(self._segment_geom):
            if g is not None and g in self._meshes:
                a = float(self._rgba[g][3])
                if body is not None:
                    touched = self.session.robot.segments[k].body == body
                    v = a * max(opacity, 0.9) if touched else DIMMED_OPACITY
                else:
                    v = a * (opacity if status[k] == "ok" else UNLOCATABLE_OPACITY)
                out[self._meshes[g].name] = v
        return out

    def _colour_links(self) -> None:
        """Link colours from the observability status, or the replay's highlight."""
        status = self._status or tuple("ok" for _ in self._segment_geom)
        body, opacities = self.highlight, self.node_opacities()
        for k, g in enumerate(self._segment_geom):
            if g is None or g not in self._meshes:
                continue
            mesh = self._meshes[g]
            own = tuple(int(round(255 * c)) for c in self._rgba[g][:3])
            if body is not None:  # the touched link stands out, the others fade
                mesh.color = own if self.session.robot.segments[k].body == body else DIMMED_RGB
            else:
                mesh.color = own if status[k] == "ok" else UNLOCATABLE_RGB
            mesh.opacity = opacities[mesh.name]
        self.colour_version += 1

    def set_highlight(self, body: str | None) -> None:
        """Show ``body`` as the touched link (Franka replay), or no highlight (None)."""
        if body == self.highlight:
            return
        self.highlight = body
        self._colour_links()
        for b, label in self._labels.items():  # the touched link's own label says why
            label.visible = bool(self._unlocatable.get(b)) and b != body

    def show_observability(self, status: tuple[str, ...] | None) -> None:
        """Grey out and label the segments a contact cannot be located on."""
        if status is None or (status == self._status and self._opacity_shown == self.opacity):
            return
        self._status, self._opacity_shown = status, self.opacity
        self._colour_links()
        for body, ks in self._body_segments.items():
            bad = [status[k] for k in ks if status[k] != "ok"]
            label = self._labels[body]
            if not bad:
                self._unlocatable[body] = ""
                label.visible = False
                continue
            why = "no torque" if all(b == "no torque" for b in bad) else "flat valley"
            part = "" if len(bad) == len(ks) else " (partly)"
            self._unlocatable[body] = f"cannot be located{part}: {why}"
            label.text = self._body_label(body)
            # The replay's touched link says it in its own label (no two labels at one spot).
            label.visible = body != self.highlight

    def _body_label(self, body: str) -> str:
        """A link's "cannot be located" label (the projector's: short, "link3: flat valley")."""
        why = self._unlocatable[body]
        return f"{_short(body)}: {why.split(': ')[-1]}" if self.projector else f"{body}: {why}"

    def _k(self) -> float:
        return PROJECTOR_SCALE if self.projector else 1.0

    def set_projector(self, on: bool) -> None:
        """The projector preset (thicker arrows, larger points and labels) or the normal
        sizes."""
        self.projector = bool(on)
        k = self._k()
        for handle, radii in (
            (self.true_arrow, TRUE_ARROW),
            (self.est_arrow, EST_ARROW),
            (self._candidates, CANDIDATE_ARROW),
        ):
            if handle is not None:
                for name, v in _scaled(radii, k).items():
                    setattr(handle, name, v)
        self.est_point.radius = k * EST_POINT_RADIUS
        self.true_point.radius = k * TRUE_POINT_RADIUS
        for body, label in self._labels.items():  # the projector's shorter texts
            label.font_screen_scale = k * LABEL_SCALE
            if self._unlocatable.get(body):
                label.text = self._body_label(body)
        if self._base_label is not None:
            self._base_label.font_screen_scale = k * LABEL_SCALE
            self._base_label.text = "base: no torque" if on else "fixed base: makes no torque"
        for label in (self.touched_label, self.estimate_label, *self.est_labels):
            label.font_screen_scale = k * REPLAY_LABEL_SCALE
        for handle, radii in ((self.true_arrow2, TRUE_ARROW), (self.est_arrow2, EST_ARROW)):
            for name, v in _scaled(radii, k).items():
                setattr(handle, name, v)
        self.est_point2.radius = k * EST_POINT_RADIUS
        self.true_point2.radius = k * TRUE_POINT_RADIUS
        self.backbone.thickness = 0.004 * k
        self.valleys.thickness = 0.014 * k

    def set_opacity(self, opacity: float) -> None:
        """Opacity of the locatable links (lower shows the backbone better)."""
        self.opacity = float(np.clip(opacity, 0.1, 1.0))
        self._opacity_shown = self.opacity
        self._colour_links()

    def _show_replay(self, view: View) -> None:
        rp = view.replay
        self.set_highlight(rp.true_body if rp is not None else None)
        if rp is None:
            self.touched_label.visible = False
            self.estimate_label.visible = False
            return
        if rp.true_segments:
            mids = view.backbone[list(rp.true_segments)].mean(axis=1)  # (n, 3)
            self.touched_label.position = mids[len(mids) // 2] + np.array([0.0, 0.0, 0.06])
        why = self._unlocatable.get(rp.true_body, "")
        self.touched_label.text = f"touched: {_short(rp.true_body)}" if self.projector else (
            f"touched: {rp.true_body}" + (f" ({why})" if why else ""))
        self.touched_label.visible = True
        est = view.estimate
        if est is not None:
            self.estimate_label.position = est.surface_point
            name = _short(est.body) if self.projector else est.body
            self.estimate_label.text = f"estimate: {name}"
            self.estimate_label.visible = True
        else:
            self.estimate_label.visible = False

    def _show_candidates(self, est) -> None:
        cands = est.candidates if est is not None else ()
        if not cands:
            if self._candidates is not None:
                self._candidates.visible = False
            return
        pts = _arrows(  # short, at the arm (their forces are not drawn to scale)
            np.array([c.surface_point for c in cands]), np.array([c.force for c in cands]), True
        )
        if self._candidates is None or len(cands) != self._n_candidates:
            self._candidates = self.scene.add_arrows(
                f"{self.prefix}/candidates",
                pts,
                CANDIDATE_RGB,
                **_scaled(CANDIDATE_ARROW, self._k()),
            )
            self._n_candidates = len(cands)
        else:
            self._candidates.points = pts.astype(np.float32)
            self._candidates.visible = True

    def _show_collar(self, view: View, est) -> None:
        """The orange ring around the link at the estimate's backbone point."""
        a, b = view.backbone[est.segment]
        axis = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        r = self.session.robot.segments[est.segment].radius + COLLAR_GAP
        self.est_collar.position = est.point
        self.est_collar.wxyz = _z_to(axis)
        self.est_collar.scale = (r, r, r)
        self.est_collar.visible = True

    # ------------------------------------------------------------------ the update
    def _show_second(self, view: View, dragging2: bool) -> None:
        """The second true contact (and its handle) and the second estimated contact; the
        "estimate 1 / 2" labels while two contacts are estimated. Nodes that stay hidden
        are not touched (the single-contact drag sends nothing more)."""
        trs = view.truths
        tr = trs[1] if len(trs) > 1 else None
        on = tr is not None and tr.magnitude > 0
        if on:
            self.true_arrow2.points = _arrows(tr.surface_point[None],
                                              tr.force[None]).astype(np.float32)
            self.true_point2.position = tr.surface_point
            if not dragging2:
                self.handle2.position = tr.surface_point
        _visible(self.true_arrow2, on)
        _visible(self.true_point2, tr is not None)
        _visible(self.handle2, view.mode == "static" and view.second is not None)
        est = view.estimate
        two = est is not None and len(est.contacts) > 1
        if two:
            c = est.contacts[1]
            implausible = c.amplitude > 0 and "implausible_force" in est.codes
            self.est_arrow2.points = _arrows(c.surface_point[None], c.force[None],
                                             implausible).astype(np.float32)
            self.est_point2.position = c.point
            for label, cc in zip(self.est_labels, est.contacts, strict=False):
                label.position = cc.surface_point
        _visible(self.est_arrow2, two)
        _visible(self.est_point2, two)
        for label in self.est_labels:
            _visible(label, two)

    def show(self, view: View, *, dragging: bool = False, turning: bool = False,
             dragging2: bool = False) -> None:
        """Update every node from a view. ``dragging``: leave the handle where the person holds
        it (it snaps onto the surface when the drag ends); ``turning``: likewise for the
        arrow's tail handle; ``dragging2``: for the second contact's handle."""
        if self._shown_q is None or not np.array_equal(self._shown_q, view.q):
            for g, mesh in self._meshes.items():
                mesh.position = view.geom_pos[g]
                mesh.wxyz = view.geom_wxyz[g]
            self.backbone.points = view.backbone.astype(np.float32)
            self._shown_q = view.q.copy()
        tr = view.truth
        static = view.mode == "static"
        if tr is not None and tr.magnitude > 0:
            pts = _arrows(tr.surface_point[None], tr.force[None])
            self.true_arrow.points = pts.astype(np.float32)
            self.true_arrow.visible = True
            if static and not turning:
                self.tip_handle.position = pts[0, 0]
        else:
            self.true_arrow.visible = False
        self.tip_handle.visible = static and tr is not None and tr.magnitude > 0
        if tr is not None:
            self.true_point.position = tr.surface_point
            self.true_point.visible = True
        else:
            self.true_point.visible = False
        self.handle.visible = static
        if static and tr is not None and not dragging:
            self.handle.position = tr.surface_point
        est = view.estimate  # a flat valley: its stretch (cyan sleeve), no one confident arrow
        if est is not None and not ("valley" in est.codes and len(view.valley_lines)):
            implausible = "implausible_force" in est.codes
            self.est_arrow.points = _arrows(
                est.surface_point[None], est.force[None], implausible
            ).astype(np.float32)
            self.est_arrow.visible = True
            self.est_point.position = est.point
            self.est_point.visible = True
            self._show_collar(view, est)
        else:
            self.est_arrow.visible = False
            self.est_point.visible = False
            self.est_collar.visible = False
        self._show_candidates(est)
        self._show_replay(view)
        if len(view.valley_lines):
            self.valleys.points = view.valley_lines.astype(np.float32)
            self.valleys.visible = True
        else:
            self.valleys.visible = False
        _show_sleeves(self.sleeves, self.session.robot.segments, view)
        self.post = _show_post(self.scene, self.prefix, self.post, view.obstacle)
        self._show_second(view, dragging2)
