"""What a recording shows before its first step: the blueprint (the viewer's layout), the
pixel maps of the landscape and profile views, and the static streams (arm meshes,
boundaries, series styles, the description); the colours every stream uses.

:class:`RunRecorder <app.recording.recorder.RunRecorder>` inherits :class:`StaticLayout`;
the entity paths and pixel maps are documented in :mod:`app.recording.recorder`.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

__all__ = [
    "BOUNDARY_COLOR", "EST_COLOR", "JOINT_COLORS", "LINE", "MARKER", "RIVAL_COLOR",
    "SAMPLE_COLOR", "SAMPLE_MARKER", "SEGMENT_COLORS", "TRUE_COLOR", "VALLEY_COLOR",
    "StaticLayout", "cylinder_mesh",
]

TRUE_COLOR = (40, 190, 80)
EST_COLOR = (230, 60, 40)
RIVAL_COLOR = (90, 110, 255, 110)
SAMPLE_COLOR = (255, 255, 255, 90)
BOUNDARY_COLOR = (255, 255, 255, 120)
VALLEY_COLOR = (255, 170, 0)
SEGMENT_COLORS = (  # one per segment, cycling
    (237, 130, 33), (242, 196, 15), (92, 184, 92), (51, 153, 219), (143, 89, 204),
    (232, 77, 61), (153, 153, 158), (26, 188, 156),
)
# Joint colours in the torque plots (measured: lines; explained: points of the same colour).
JOINT_COLORS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
MARKER = rr.components.Radius.ui_points(5.0)
SAMPLE_MARKER = rr.components.Radius.ui_points(1.5)
LINE = rr.components.Radius.ui_points(1.5)

def cylinder_mesh(radius: float, length: float, color, sections: int = 32) -> rr.Mesh3D:
    """A closed cylinder spanning z in [0, length] of the segment frame (smooth side, flat
    caps): ``sections`` side quads (two triangles each) and two cap fans around the axis,
    triangles wound outward, one vertex per triangle corner (so the caps' normals stay
    flat). Built with numpy (trimesh's import costs ~0.6 s of CPU per recording)."""
    a = np.linspace(0.0, 2.0 * np.pi, sections + 1)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a)])  # (sections + 1, 2)
    lo = np.column_stack([ring, np.zeros(len(ring))])
    hi = np.column_stack([ring, np.full(len(ring), float(length))])
    i = np.arange(sections)
    side = np.stack([lo[i], lo[i + 1], hi[i + 1], lo[i], hi[i + 1], hi[i]], axis=1)
    bottom = np.stack([np.zeros((sections, 3)), lo[i + 1], lo[i]], axis=1)
    top = np.stack([np.tile([0.0, 0.0, float(length)], (sections, 1)), hi[i], hi[i + 1]],
                   axis=1)
    v = np.concatenate([side.reshape(-1, 3), bottom.reshape(-1, 3), top.reshape(-1, 3)])
    n_side = 6 * sections
    normals = np.zeros_like(v)
    normals[:n_side, :2] = v[:n_side, :2] / max(radius, 1e-12)
    normals[n_side:n_side + 3 * sections, 2] = -1.0
    normals[n_side + 3 * sections:, 2] = 1.0
    return rr.Mesh3D(
        vertex_positions=v,
        triangle_indices=np.arange(len(v)).reshape(-1, 3),
        vertex_normals=normals,
        albedo_factor=(*color, 255),
    )


class StaticLayout:
    """The blueprint, pixel maps and static streams of a recorder (it sets ``rec``,
    ``robot``, ``landscape_shape`` and ``force_scale``)."""

    # ------------------------------------------------------------------ layout
    def blueprint(self) -> rrb.Blueprint:
        """The layout the viewer opens with: 3D arm and text log | landscape and profile |
        time series (s, errors, torques; phi, |F|, amplitude error and the search in tabs)."""
        n_phi, n_s = self.landscape_shape
        h = 0.5 * n_phi
        L = self.robot.total_length
        left = rrb.Vertical(
            rrb.Spatial3DView(
                origin="world", name="arm and contact",
                eye_controls=rrb.EyeControls3D(
                    position=(1.1 * L, -1.6 * L, 1.0 * L), look_target=(0.0, 0.0, 0.35 * L),
                    eye_up=(0.0, 0.0, 1.0),
                ),
            ),
            rrb.Tabs(
                rrb.TextLogView(origin="events", name="events"),
                rrb.TextDocumentView(origin="info", name="about"),
            ),
            row_shares=[3, 1],
        )
        middle = rrb.Vertical(
            rrb.Spatial2DView(
                origin="landscape", name="cost(s, phi)",
                visual_bounds=rrb.VisualBounds2D(x_range=[0, n_s], y_range=[0, n_phi]),
            ),
            rrb.Tabs(
                rrb.Spatial2DView(
                    origin="profile", name="profile: best cost over phi",
                    visual_bounds=rrb.VisualBounds2D(x_range=[0, n_s],
                                                     y_range=[-0.05 * h, 1.05 * h]),
                ),
                rrb.Spatial2DView(origin="pair_landscape", name="two contacts: cost(s1, s2)"),
            ),
        )
        right = rrb.Vertical(
            rrb.TimeSeriesView(origin="plots/s", name="s: true, estimate"),
            rrb.TimeSeriesView(
                origin="plots/error", contents=["$origin/location_mm", "$origin/direction_deg"],
                name="location error [mm], direction error [deg]",
            ),
            rrb.TimeSeriesView(
                origin="plots/torque", name="tau_ext measured (lines), explained (dots)"
            ),
            rrb.Tabs(
                rrb.TimeSeriesView(origin="plots/phi", name="phi [rad]"),
                rrb.TimeSeriesView(origin="plots/force", name="|F| [N]"),
                rrb.TimeSeriesView(origin="plots/error/amplitude_pct", name="amplitude error [%]"),
                rrb.TimeSeriesView(origin="plots/search/cost", name="cost"),
                rrb.TimeSeriesView(origin="plots/search/evaluations", name="evaluations"),
                rrb.TimeSeriesView(origin="plots/search/solve_time_ms", name="solve time [ms]"),
            ),
        )
        return rrb.Blueprint(
            rrb.Horizontal(left, middle, right, column_shares=[4, 3, 3]),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="expanded", timeline="step"),
        )

    # ------------------------------------------------------------------ pixel maps
    def _x(self, s) -> np.ndarray:
        return np.asarray(s, dtype=float) * (self.landscape_shape[1] - 1) + 0.5

    def _y(self, phi) -> np.ndarray:
        phi = (np.asarray(phi, dtype=float) + np.pi) % (2.0 * np.pi)
        return phi * self.landscape_shape[0] / (2.0 * np.pi) + 0.5

    def _y_profile(self, cost) -> np.ndarray:
        return 0.5 * self.landscape_shape[0] * (1.0 - np.asarray(cost, dtype=float))

    # ------------------------------------------------------------------ static streams
    def _log_static(self) -> None:
        self._log_arm_geometry()
        self._log_boundaries()
        self._log_series_styles()
        self._log_info()

    def _log_arm_geometry(self) -> None:
        rec = self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for seg in self.robot.segments:
            color = SEGMENT_COLORS[seg.index % len(SEGMENT_COLORS)]
            rec.log(f"world/arm/segment_{seg.index}/cylinder",
                    cylinder_mesh(seg.radius, seg.length, color), static=True)
        rec.log(
            "world/arm/backbone",
            rr.LineStrips3D.from_fields(colors=[(20, 20, 20)], radii=[LINE]), static=True,
        )

    def _log_boundaries(self) -> None:
        n_phi, _ = self.landscape_shape
        x = self._x(self.robot.s_bounds)
        strips = [[[xi, 0.0], [xi, float(n_phi)]] for xi in x]
        self.rec.log(
            "landscape/boundaries",
            rr.LineStrips2D(strips, colors=BOUNDARY_COLOR, radii=LINE, draw_order=20.0),
            static=True,
        )
        h = 0.5 * n_phi
        labels = [seg.body for seg in self.robot.segments] + [""]
        self.rec.log(
            "profile/boundaries",
            rr.LineStrips2D(
                [[[xi, -0.05 * h], [xi, 1.05 * h]] for xi in x],
                colors=(128, 128, 128), radii=LINE, labels=labels, show_labels=False,
            ),
            static=True,
        )

    def _log_series_styles(self) -> None:
        rec = self.rec
        styles = {
            "plots/s/true": ("s true", TRUE_COLOR),
            "plots/s/estimate": ("s estimate", EST_COLOR),
            "plots/phi/true": ("phi true", TRUE_COLOR),
            "plots/phi/estimate": ("phi estimate", EST_COLOR),
            "plots/force/true": ("|F| true", TRUE_COLOR),
            "plots/force/estimate": ("|F| estimate", EST_COLOR),
            "plots/error/location_mm": ("location error [mm]", (230, 120, 20)),
            "plots/error/direction_deg": ("direction error [deg]", (120, 60, 220)),
            "plots/error/amplitude_pct": ("amplitude error [%]", (20, 160, 200)),
            "plots/search/cost": ("cost (1 - cos)", (200, 200, 60)),
            "plots/search/evaluations": ("evaluations", (160, 160, 160)),
            "plots/search/solve_time_ms": ("solve time [ms]", (100, 200, 200)),
        }
        for path, (name, color) in styles.items():
            rec.log(path, rr.SeriesLines(names=name, colors=color), static=True)
        nv = self.robot.nv
        names = list(self.robot.joint_names)
        colors = [JOINT_COLORS[j % len(JOINT_COLORS)] for j in range(nv)]
        rec.log(
            "plots/torque/measured",
            rr.SeriesLines(names=[f"{n} measured" for n in names], colors=colors),
            static=True,
        )
        rec.log(
            "plots/torque/explained",
            rr.SeriesPoints(
                names=[f"{n} explained" for n in names], colors=colors,
                markers=["circle"] * nv, marker_sizes=[2.0] * nv,
            ),
            static=True,
        )

    def _log_info(self) -> None:
        r = self.robot
        n_phi, n_s = self.landscape_shape
        lines = [
            f"# {r.name}: {r.nv} joints, {len(r.segments)} backbone segments, "
            f"{r.total_length:.3f} m backbone, {'planar' if r.is_planar else 'spatial'}",
            "",
            "| segment | body | s range | radius [m] |",
            "|---|---|---|---|",
            *[
                f"| {g.index} | {g.body} | {g.s_start:.3f} - {g.s_end:.3f} | {g.radius:.3f} |"
                for g in r.segments
            ],
            "",
            f"Landscape: {n_phi} x {n_s} image, x = s (0 left, 1 right), y = phi (-pi top, "
            "+pi bottom); cost = 1 - cos(angle between measured and explained torque).",
            "Green: truth. Red: estimate. Blue: rival explanations. White dots: the search's "
            f"samples. Arrows end at the contact, {self.force_scale * 1000:.0f} mm per N.",
        ]
        self.rec.log("info", rr.TextDocument("\n".join(lines), media_type="text/markdown"),
                     static=True)
