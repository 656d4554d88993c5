r"""Rerun recordings of a contact-estimation run: one ``.rrd`` file per run.

:class:`RunRecorder` writes the file as it goes (``RecordingStream.save``) with a blueprint
embedded, so that the stock viewer (``rerun FILE.rrd``) opens it laid out, and flushes every
``flush_interval`` seconds, so that a run stopped by Ctrl-C, a crash or ``kill -9`` leaves a
file that reads back up to its last flushed step. Each stream has one ``_log_*`` method.

Timelines: ``step`` (sequence: the caller's step number) and ``sim_time`` (duration [s],
when the caller gives one).

Entity paths (archetype; static = logged once):

============================================  ======================  ==================
``world``                                      ViewCoordinates         static, z up
``world/arm/segment_<k>``                      Transform3D             per step: the
                                                                       segment frame
                                                                       (origin, R_world_segment)
``world/arm/segment_<k>/cylinder``             Mesh3D                  static, in the
                                                                       segment frame
``world/arm/backbone``                         LineStrips3D            per step
``world/scene/<name>``                         Cylinders3D             static obstacles
``world/truth/point``, ``.../force``           Points3D, Arrows3D      per step (green)
``world/estimate/point``, ``.../force``        Points3D, Arrows3D      per step (red)
``world/estimate/candidates``                  Arrows3D                rivals, faint
``world/estimate/interval``                    LineStrips3D            s interval, valleys
``landscape/cost``                             DepthImage (f16)        (n_phi, n_s) cost
``landscape/boundaries``                       LineStrips2D            static
``landscape/samples``                          Points2D                the search's samples
``landscape/candidates``                       Points2D                rivals
``landscape/estimate``, ``landscape/truth``    Points2D                the minima
``profile/curve``                              LineStrips2D            best cost over phi
``profile/normal``                             LineStrips2D            the normal model's,
                                                                       under a cone landscape
``profile/boundaries``                         LineStrips2D            static
``profile/estimate``, ``profile/truth``        LineStrips2D            vertical markers
``profile/interval``, ``profile/valleys``      LineStrips2D            s intervals
``plots/s/{true,estimate}``                    Scalars                 [1]
``plots/phi/{true,estimate}``                  Scalars                 [rad]
``plots/force/{true,estimate}``                Scalars                 |F| [N]
``plots/error/{location_mm,direction_deg,      Scalars                 [mm], [deg], [%]
amplitude_pct}``
``plots/search/{cost,evaluations,              Scalars                 [1], [1], [ms]
solve_time_ms}``
``plots/torque/{measured,explained}``          Scalars (nv per row)    [N m]
``events``                                     TextLog                 onset, release, ...
``info``                                       TextDocument            static
============================================  ======================  ==================

Pixel coordinates of the landscape (``landscape/*``, ``profile/*``), for a landscape of shape
(n_phi, n_s) over ``s = linspace(0, 1, n_s)`` and ``phi = linspace(-pi, pi, n_phi,
endpoint=False)`` (``ContactEstimator.landscape``): ``x = s (n_s - 1) + 0.5`` (pixel centres),
``y = (phi + pi) n_phi / (2 pi) + 0.5`` (phi = -pi at the top). The profile view shares x
and draws ``y = h (1 - cost)`` with ``h = n_phi / 2``, so its minima are valleys.

The errors are :mod:`app.metrics`'s, against an :class:`app.truth.Truth`: the location error
is the distance between the true and the estimated surface points; the direction error is
the angle between true and estimated force; the amplitude error is
``100 (|F_est| - |F_true|) / |F_true|``.
"""

from __future__ import annotations

import math
import time
import uuid
from datetime import timedelta
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import trimesh

from app.metrics import contact_errors, location_error_mm
from app.truth import Truth
from estimator import BackboneState, ContactEstimate, ContactEstimator, Landscape, RobotModel
from estimator.errors import check_vector
from estimator.options import FORCE_MODELS, EstimatorOptions

__all__ = ["FORCE_SCALE", "LEVELS", "RecordingError", "RunRecorder"]

FORCE_SCALE = 0.005
"""[m / N] Arrow length per newton: 20 N draws 10 cm."""
LEVELS = ("CRITICAL", "ERROR", "WARN", "INFO", "DEBUG", "TRACE")
"""Text log levels the viewer knows."""

_TRUE_COLOR = (40, 190, 80)
_EST_COLOR = (230, 60, 40)
_RIVAL_COLOR = (90, 110, 255, 110)
_SAMPLE_COLOR = (255, 255, 255, 90)
_BOUNDARY_COLOR = (255, 255, 255, 120)
_VALLEY_COLOR = (255, 170, 0)
_SEGMENT_COLORS = (  # one per segment, cycling
    (237, 130, 33), (242, 196, 15), (92, 184, 92), (51, 153, 219), (143, 89, 204),
    (232, 77, 61), (153, 153, 158), (26, 188, 156),
)
# Joint colours in the torque plots (measured: lines; explained: points of the same colour).
_JOINT_COLORS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
_MARKER = rr.components.Radius.ui_points(5.0)
_SAMPLE_MARKER = rr.components.Radius.ui_points(1.5)
_LINE = rr.components.Radius.ui_points(1.5)
# Estimate entities cleared on a step without an estimate (so nothing stale stays shown);
# the landscape image and profile curve are cleared when there is no landscape to show.
_ESTIMATE_ENTITIES = (
    "world/estimate",
    "landscape/samples", "landscape/candidates", "landscape/estimate",
    "profile/estimate", "profile/interval", "profile/valleys",
    "plots/s/estimate", "plots/phi/estimate", "plots/force/estimate", "plots/error",
    "plots/search", "plots/torque/explained",
)
# ContactEstimate.ambiguity kinds, least to most grave ("" = none).
_GRAVITY = {"": -1, "uncertain": 0, "ambiguous": 0, "rival": 1, "valley": 2}
_SECOND_TRUTH_ENTITIES = ("world/truth/second", "plots/s/true_2")
_CONTACTS_ENTITIES = ("world/estimate/contacts", "plots/s/estimate_2",
                      "plots/error/location_2_mm", "pair_landscape")
_TRUTH_ENTITIES = (
    "world/truth", "landscape/truth", "profile/truth",
    "plots/s/true", "plots/phi/true", "plots/force/true", "plots/error",
)


class RecordingError(ValueError):
    """Bad input to the recorder: the message says what was expected and what came."""


def _vec(name: str, x, size: int) -> np.ndarray:
    a = check_vector(name, x, size, error=RecordingError).copy()
    a.setflags(write=False)
    return a


def _cylinder_mesh(radius: float, length: float, color, sections: int = 32) -> rr.Mesh3D:
    """A closed cylinder spanning z in [0, length] of the segment frame (smooth side, flat caps)."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=sections)
    mesh.apply_translation([0.0, 0.0, 0.5 * length])
    v = mesh.vertices[mesh.faces].reshape(-1, 3)  # unshared: one vertex per face corner
    face_n = np.repeat(mesh.face_normals, 3, axis=0)
    radial = np.column_stack([v[:, 0], v[:, 1], np.zeros(len(v))])
    side = np.abs(face_n[:, 2]) < 0.5
    normals = np.where(side[:, None], radial / max(radius, 1e-12), face_n)
    return rr.Mesh3D(
        vertex_positions=v,
        triangle_indices=np.arange(len(v)).reshape(-1, 3),
        vertex_normals=normals,
        albedo_factor=(*color, 255),
    )


class RunRecorder:
    """Writes one contact-estimation run to a Rerun ``.rrd`` file, step by step.

    Static data (arm meshes, segment boundaries, series styles, a description) is logged
    once here; :meth:`log_step` logs everything that changes. Use it as a context manager,
    or call :meth:`close` (which writes the file's footer); a file whose writer died reads
    back with ``RrdReader(path).stream()`` up to the last flush.

    The recorder runs ``robot``'s kinematics (and a landscape through its own
    ContactEstimator on the same model): call it from the thread that owns ``robot``.

    Args:
        path: the ``.rrd`` file to write (its folder is created).
        robot: the estimator's robot model (backbone geometry).
        application_id: Rerun application id (the viewer keys blueprints by it).
        recording_name: a name shown in the viewer's recording list.
        landscape_shape: (n_phi, n_s) of the cost image; a Landscape passed to
            :meth:`log_step` must have this shape.
        force_scale: [m / N] arrow length per newton.
        force_model: the force model of the landscapes the recorder computes itself
            ("normal" or "cone"; a Landscape passed to :meth:`log_step` carries its own).
            Under a cone landscape the normal model's profile is drawn too.
        flush_interval: [s] wall time between flushes to the file (0: after every step).
            A writer that dies loses at most the steps of the last interval.
        recording_id: Rerun recording id; default a fresh UUID.
    """

    def __init__(
        self,
        path,
        robot: RobotModel,
        *,
        application_id: str = "torque-contact",
        recording_name: str | None = None,
        landscape_shape: tuple[int, int] = (128, 256),
        force_scale: float = FORCE_SCALE,
        force_model: str = "normal",
        flush_interval: float = 0.1,
        recording_id: str | None = None,
    ):
        if not isinstance(robot, RobotModel):
            raise RecordingError(f"robot: expected a RobotModel, got {type(robot).__name__}")
        try:
            n_phi, n_s = (int(n) for n in landscape_shape)
        except (TypeError, ValueError) as exc:
            raise RecordingError(
                f"landscape_shape: expected (n_phi, n_s), got {landscape_shape!r}"
            ) from exc
        if n_phi < 2 or n_s < 2:
            raise RecordingError(
                f"landscape_shape: expected both sizes >= 2, got {landscape_shape}"
            )
        if force_model not in FORCE_MODELS:
            raise RecordingError(
                f"force_model: expected one of {FORCE_MODELS}, got {force_model!r}"
            )
        if not (math.isfinite(force_scale) and force_scale > 0):
            raise RecordingError(f"force_scale: expected a positive [m/N], got {force_scale!r}")
        if not (math.isfinite(flush_interval) and flush_interval >= 0):
            raise RecordingError(
                f"flush_interval: expected a time >= 0 [s], got {flush_interval!r}"
            )
        self.path = Path(path)
        self.robot = robot
        self.landscape_shape = (n_phi, n_s)
        self.force_scale = float(force_scale)
        self.force_model = force_model
        self.flush_interval = float(flush_interval)
        self.steps_logged = 0
        """Steps logged so far."""
        self.steps_flushed = 0
        """Steps written to the file at the last flush (a killed writer leaves at least these)."""
        self._landscaper: ContactEstimator | None = None  # made on first need
        self._ambiguity = ""  # gravest ambiguity kind logged since it started ("" when none)
        self._closed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Each flush cuts every entity's pending rows into a chunk of its own, and a chunk
        # costs ~1.5 kB of schema in the file: flushing every step (~40 entities) would
        # write ~60 kB a step. So flush by time: the batcher's tick as a backstop while the
        # caller is idle, and log_step once flush_interval has passed.
        batcher = rr.ChunkBatcherConfig(
            flush_tick=timedelta(seconds=max(self.flush_interval, 0.01)),
            flush_num_bytes=8 << 20,
        )
        self.rec = rr.RecordingStream(
            application_id, recording_id=recording_id or str(uuid.uuid4()), batcher_config=batcher
        )
        self._last_flush = time.monotonic()
        self.rec.save(self.path, default_blueprint=self.blueprint())
        if recording_name:
            self.rec.send_recording_name(recording_name)
        self._log_static()
        self.rec.set_time("step", sequence=0)  # events logged before the first step go at 0
        self.rec.flush()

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
            color = _SEGMENT_COLORS[seg.index % len(_SEGMENT_COLORS)]
            rec.log(f"world/arm/segment_{seg.index}/cylinder",
                    _cylinder_mesh(seg.radius, seg.length, color), static=True)
        rec.log(
            "world/arm/backbone",
            rr.LineStrips3D.from_fields(colors=[(20, 20, 20)], radii=[_LINE]), static=True,
        )

    def _log_boundaries(self) -> None:
        n_phi, _ = self.landscape_shape
        x = self._x(self.robot.s_bounds)
        strips = [[[xi, 0.0], [xi, float(n_phi)]] for xi in x]
        self.rec.log(
            "landscape/boundaries",
            rr.LineStrips2D(strips, colors=_BOUNDARY_COLOR, radii=_LINE, draw_order=20.0),
            static=True,
        )
        h = 0.5 * n_phi
        labels = [seg.body for seg in self.robot.segments] + [""]
        self.rec.log(
            "profile/boundaries",
            rr.LineStrips2D(
                [[[xi, -0.05 * h], [xi, 1.05 * h]] for xi in x],
                colors=(128, 128, 128), radii=_LINE, labels=labels, show_labels=False,
            ),
            static=True,
        )

    def _log_series_styles(self) -> None:
        rec = self.rec
        styles = {
            "plots/s/true": ("s true", _TRUE_COLOR),
            "plots/s/estimate": ("s estimate", _EST_COLOR),
            "plots/phi/true": ("phi true", _TRUE_COLOR),
            "plots/phi/estimate": ("phi estimate", _EST_COLOR),
            "plots/force/true": ("|F| true", _TRUE_COLOR),
            "plots/force/estimate": ("|F| estimate", _EST_COLOR),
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
        colors = [_JOINT_COLORS[j % len(_JOINT_COLORS)] for j in range(nv)]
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

    # ------------------------------------------------------------------ per step
    def log_step(
        self,
        step: int,
        *,
        q,
        tau_measured,
        estimate: ContactEstimate | None = None,
        sim_time: float | None = None,
        truth: Truth | None = None,
        landscape: Landscape | bool | None = None,
        event: str | None = None,
        second_truth: Truth | None = None,
        pair_landscape: bool = False,
    ) -> None:
        """Log one step.

        Args:
            step: the step number (the ``step`` timeline).
            q: [rad] (nq,) configuration.
            tau_measured: [N m] (nv,) the external torques the estimator was given.
            estimate: the estimator's result; None for a step without contact (the
                estimate's entities are cleared).
            sim_time: [s] simulation time (the ``sim_time`` timeline), if any.
            truth: the true contact, if known; None clears the truth's entities.
            landscape: the cost image: a Landscape of ``landscape_shape``; None computes
                one from (q, tau_measured) when there is an estimate; False logs none.
            event: the estimator's ``last_event`` ("onset", "release", "global" are logged
                as text; "local" and "" are not; anything else is logged verbatim).
            second_truth: a second true contact (two pushes), if any; None clears it.
            pair_landscape: log the (s1, s2) pair profile as an image
                (``pair_landscape``) when the estimate holds two contacts.
        """
        if self._closed:
            raise RecordingError(f"log_step: the recorder of {self.path} is closed")
        q = self.robot.check_q(q)
        tau = _vec("tau_measured", tau_measured, self.robot.nv)
        if estimate is not None and not isinstance(estimate, ContactEstimate):
            raise RecordingError(
                f"estimate: expected a ContactEstimate or None, got {type(estimate).__name__}"
            )
        for name, tr in (("truth", truth), ("second_truth", second_truth)):
            if tr is not None and not isinstance(tr, Truth):
                raise RecordingError(
                    f"{name}: expected an app.truth.Truth or None, got {type(tr).__name__}"
                )
        rec = self.rec
        rec.set_time("step", sequence=int(step))
        if sim_time is not None:
            rec.set_time("sim_time", duration=float(sim_time))
        state = self.robot.backbone(q)
        self._log_arm(state)
        self._log_torques(tau, estimate)
        self._log_landscape(q, tau, estimate, landscape)
        if estimate is None:
            for path in _ESTIMATE_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
        else:
            self._log_estimate_3d(state, estimate)
            self._log_estimate_2d(estimate)
            self._log_estimate_scalars(estimate)
        if truth is None:
            for path in _TRUTH_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
        else:
            self._log_truth(truth)
            if estimate is not None:
                self._log_errors(estimate, truth)
        self._log_contacts(q, tau, estimate, (truth, second_truth), pair_landscape)
        self._log_events(event, estimate)
        self.steps_logged += 1
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def _log_arm(self, state: BackboneState) -> None:
        rec = self.rec
        for k in range(len(self.robot.segments)):
            rec.log(
                f"world/arm/segment_{k}",
                rr.Transform3D(translation=state.origin[k], mat3x3=state.R_world_segment[k]),
            )
        ends = state.origin + self.robot.lengths[:, None] * state.R_world_segment[:, :, 2]
        strips = list(np.stack([state.origin, ends], axis=1))  # one 2-point strip per segment
        rec.log("world/arm/backbone", rr.LineStrips3D.from_fields(strips=strips))

    def _log_torques(self, tau: np.ndarray, estimate: ContactEstimate | None) -> None:
        self.rec.log("plots/torque/measured", rr.Scalars(tau))
        if estimate is not None:
            self.rec.log("plots/torque/explained", rr.Scalars(estimate.tau_explained))

    def _landscape_for(self, q, tau) -> Landscape:
        if self._landscaper is None:
            self._landscaper = ContactEstimator(self.robot, force_model=self.force_model)
        n_phi, n_s = self.landscape_shape
        return self._landscaper.landscape(q, tau, n_s=n_s, n_phi=n_phi)

    def _log_landscape(self, q, tau, estimate, landscape) -> None:
        if landscape is None:
            if estimate is not None and np.any(tau):
                landscape = self._landscape_for(q, tau)
        elif landscape is False:
            landscape = None
        elif not isinstance(landscape, Landscape):
            raise RecordingError(
                f"landscape: expected a Landscape, None or False, got {type(landscape).__name__}"
            )
        if landscape is None:
            self.rec.log("landscape/cost", rr.Clear(recursive=False))
            self.rec.log("profile/curve", rr.Clear(recursive=False))
            self.rec.log("profile/normal", rr.Clear(recursive=False))
            return
        if landscape.cost.shape != self.landscape_shape:
            raise RecordingError(
                f"landscape: expected cost of shape (n_phi, n_s) = {self.landscape_shape}, "
                f"got {landscape.cost.shape}"
            )
        # float16 halves the file against float32 and keeps 3 digits of cost in [0, 2];
        # depth_range fixes the colours across steps (cost > 1 saturates).
        self.rec.log(
            "landscape/cost",
            rr.DepthImage(
                landscape.cost.astype(np.float16), meter=1.0, colormap="viridis",
                depth_range=(0.0, 1.0), draw_order=0.0,
            ),
        )
        curve = np.column_stack([self._x(landscape.s), self._y_profile(landscape.profile)])
        self.rec.log("profile/curve", rr.LineStrips2D([curve], colors=(230, 230, 230), radii=_LINE))
        if landscape.force_model != "normal" and landscape.profile_normal is not None:
            normal = np.column_stack([self._x(landscape.s),
                                      self._y_profile(landscape.profile_normal)])
            self.rec.log("profile/normal", rr.LineStrips2D(
                [normal], colors=(120, 170, 255), radii=_LINE, labels=["normal model"]))
        else:
            self.rec.log("profile/normal", rr.Clear(recursive=False))

    def _log_estimate_3d(self, state: BackboneState, e: ContactEstimate) -> None:
        rec, k = self.rec, self.force_scale
        rec.log("world/estimate/point",
                rr.Points3D([e.surface_point], colors=_EST_COLOR, radii=0.012))
        rec.log(
            "world/estimate/force",
            rr.Arrows3D(
                origins=[e.surface_point - k * e.force], vectors=[k * e.force],
                colors=_EST_COLOR, radii=0.006, labels=[f"estimate {e.amplitude:.1f} N"],
            ),
        )
        if e.candidates:
            F = np.array([c.force for c in e.candidates])
            P = np.array([c.surface_point for c in e.candidates])
            rec.log(
                "world/estimate/candidates",
                rr.Arrows3D(origins=P - k * F, vectors=k * F, colors=_RIVAL_COLOR, radii=0.003),
            )
        else:
            rec.log("world/estimate/candidates", rr.Clear(recursive=False))
        lo, hi = e.interval
        strips = [self._backbone_points(state, lo, hi)] + [
            self._backbone_points(state, a, b) for a, b in e.valleys
        ]
        rec.log(
            "world/estimate/interval",
            rr.LineStrips3D(strips, colors=[_EST_COLOR] + [_VALLEY_COLOR] * len(e.valleys),
                            radii=0.004),
        )

    def _backbone_points(self, state: BackboneState, s_lo: float, s_hi: float) -> np.ndarray:
        """[m] (n, 3) Points along the backbone from s_lo to s_hi (following its bends)."""
        s = np.unique(np.concatenate([
            np.linspace(s_lo, s_hi, 16),
            self.robot.s_bounds[(self.robot.s_bounds > s_lo) & (self.robot.s_bounds < s_hi)],
        ]))
        k, t = self.robot.locate(np.clip(s, 0.0, 1.0))
        return state.origin[k] + t[:, None] * state.R_world_segment[k, :, 2]

    def _log_estimate_2d(self, e: ContactEstimate) -> None:
        rec = self.rec
        if len(e.samples):
            pts = np.column_stack([self._x(e.samples[:, 0]), self._y(e.samples[:, 1])])
            rec.log("landscape/samples",
                    rr.Points2D(pts, colors=_SAMPLE_COLOR, radii=_SAMPLE_MARKER, draw_order=30.0))
        else:
            rec.log("landscape/samples", rr.Clear(recursive=False))
        if e.candidates:
            rec.log(
                "landscape/candidates",
                rr.Points2D(
                    np.column_stack([self._x([c.s for c in e.candidates]),
                                     self._y([c.phi for c in e.candidates])]),
                    colors=_RIVAL_COLOR[:3], radii=_MARKER, labels=[c.kind for c in e.candidates],
                    show_labels=False, draw_order=40.0,
                ),
            )
        else:
            rec.log("landscape/candidates", rr.Clear(recursive=False))
        rec.log(
            "landscape/estimate",
            rr.Points2D([[self._x(e.s), self._y(e.phi)]], colors=_EST_COLOR, radii=_MARKER,
                        labels=["estimate"], show_labels=False, draw_order=50.0),
        )
        h = 0.5 * self.landscape_shape[0]
        xe = float(self._x(e.s))
        rec.log("profile/estimate", rr.LineStrips2D([[[xe, 0.0], [xe, h]]], colors=_EST_COLOR,
                                                    radii=_LINE, labels=["estimate"],
                                                    show_labels=False))
        lo, hi = e.interval
        y0 = float(self._y_profile(0.0)) + 0.02 * h
        rec.log(
            "profile/interval",
            rr.LineStrips2D([[[self._x(lo) - 0.5, y0], [self._x(hi) + 0.5, y0]]],
                            colors=_EST_COLOR, radii=rr.components.Radius.ui_points(3.0)),
        )
        if e.valleys:
            rec.log("profile/valleys", rr.LineStrips2D(
                [[[self._x(a), y0 + 0.03 * h], [self._x(b), y0 + 0.03 * h]] for a, b in e.valleys],
                colors=_VALLEY_COLOR, radii=rr.components.Radius.ui_points(3.0)))
        else:
            rec.log("profile/valleys", rr.Clear(recursive=False))

    def _log_estimate_scalars(self, e: ContactEstimate) -> None:
        rec = self.rec
        rec.log("plots/s/estimate", rr.Scalars(e.s))
        rec.log("plots/phi/estimate", rr.Scalars(e.phi))
        rec.log("plots/force/estimate", rr.Scalars(e.amplitude))
        rec.log("plots/search/cost", rr.Scalars(e.cost))
        rec.log("plots/search/evaluations", rr.Scalars(e.evaluations))
        rec.log("plots/search/solve_time_ms", rr.Scalars(1000.0 * e.solve_time))

    def _log_truth(self, truth: Truth) -> None:
        rec, k, p = self.rec, self.force_scale, truth.surface_point
        rec.log("world/truth/point", rr.Points3D([p], colors=_TRUE_COLOR, radii=0.012))
        rec.log(
            "world/truth/force",
            rr.Arrows3D(origins=[p - k * truth.force], vectors=[k * truth.force],
                        colors=_TRUE_COLOR, radii=0.006,
                        labels=[f"true {truth.magnitude:.1f} N"], show_labels=False),
        )
        x = float(self._x(truth.s))
        rec.log("landscape/truth", rr.Points2D([[x, self._y(truth.phi)]], colors=_TRUE_COLOR,
                                               radii=_MARKER, draw_order=45.0))
        h = 0.5 * self.landscape_shape[0]
        rec.log("profile/truth", rr.LineStrips2D([[[x, 0.0], [x, h]]], colors=_TRUE_COLOR,
                                                 radii=_LINE, labels=["truth"], show_labels=False))
        rec.log("plots/s/true", rr.Scalars(truth.s))
        rec.log("plots/phi/true", rr.Scalars(truth.phi))
        rec.log("plots/force/true", rr.Scalars(truth.magnitude))

    def _log_errors(self, e: ContactEstimate, truth: Truth) -> None:
        rec = self.rec
        rec.log("plots/error/location_mm",
                rr.Scalars(location_error_mm(e.surface_point, truth.surface_point)))
        errors = contact_errors(e, truth)  # None for a zero true force
        if errors is not None and math.isfinite(errors[1]):
            rec.log("plots/error/direction_deg", rr.Scalars(errors[1]))
        if errors is not None:
            rec.log("plots/error/amplitude_pct", rr.Scalars(errors[2]))

    def _log_contacts(self, q, tau, e: ContactEstimate | None, truths, pair_landscape) -> None:
        """Two contacts: the second truth, both estimated contacts ("estimate 1 / 2"), the
        second's s and its location error against the nearest truth, the pair landscape;
        each cleared when absent."""
        rec, k = self.rec, self.force_scale
        second = truths[1]
        if second is None:
            for path in _SECOND_TRUTH_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
        else:
            p = second.surface_point
            rec.log("world/truth/second", rr.Arrows3D(
                origins=[p - k * second.force], vectors=[k * second.force], colors=_TRUE_COLOR,
                radii=0.006, labels=[f"true 2: {second.magnitude:.1f} N"], show_labels=False))
            rec.log("plots/s/true_2", rr.Scalars(second.s))
        two = e is not None and len(e.contacts) > 1
        if not two:
            for path in _CONTACTS_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
            return
        P = np.array([c.surface_point for c in e.contacts])
        F = np.array([c.force for c in e.contacts])
        names = [f"estimate {i + 1}: {c.amplitude:.1f} N" for i, c in enumerate(e.contacts)]
        rec.log("world/estimate/contacts", rr.Arrows3D(
            origins=P - k * F, vectors=k * F, colors=_EST_COLOR, radii=0.006, labels=names))
        rec.log("plots/s/estimate_2", rr.Scalars(e.contacts[1].s))
        known = [t for t in truths if t is not None]
        if known:
            c = e.contacts[1]
            d = min(location_error_mm(c.surface_point, t.surface_point) for t in known)
            rec.log("plots/error/location_2_mm", rr.Scalars(d))
        if pair_landscape:
            self._log_pair(q, tau, e, known)

    def _log_pair(self, q, tau, e: ContactEstimate, truths) -> None:
        """The pair profile image (s1 right, s2 up, the app's colours) with the true and
        estimated pairs marked (where s1 < s2) and the rival pairs."""
        from app.live import pairmap  # numpy only: the app's pair map helper

        pm = pairmap.pair_map(self.robot, q, tau, EstimatorOptions().ambiguity_distance)
        n = len(pm.s)
        self.rec.log("pair_landscape/cost", rr.Image(pairmap.pair_image(pm)))

        def xy(pairs):
            return [[n * min(a, b), n * (1.0 - max(a, b))] for a, b in pairs]

        marks = (("truth", [(truths[0].s, truths[1].s)] if len(truths) > 1 else [], _TRUE_COLOR),
                 ("estimate", [(e.contacts[0].s, e.contacts[1].s)], _EST_COLOR),
                 ("rivals", [(a.s, b.s) for a, b in e.rival_pairs], _RIVAL_COLOR[:3]))
        for name, pairs, colour in marks:
            path = f"pair_landscape/{name}"
            if pairs:
                self.rec.log(path, rr.Points2D(xy(pairs), colors=colour, radii=_MARKER,
                                               draw_order=50.0))
            else:
                self.rec.log(path, rr.Clear(recursive=False))

    def _log_events(self, event: str | None, e: ContactEstimate | None) -> None:
        if event == "onset" and e is not None:
            self.log_event(
                f"contact onset: {e.body}, s = {e.s:.3f}, |F| = {e.amplitude:.1f} N "
                f"({e.method} search, {e.evaluations} evaluations)"
            )
        elif event == "onset":
            self.log_event("contact onset")
        elif event == "release":
            self.log_event("contact released")
        elif event == "second_onset" and e is not None:
            self.log_event("second contact onset: " + " and ".join(
                f"{c.body} (s = {c.s:.3f}, {c.amplitude:.1f} N)" for c in e.contacts))
        elif event == "second_release" and e is not None:
            self.log_event(f"second contact released: one contact explains the torques, "
                           f"{e.body} (s = {e.s:.3f})")
        elif event == "global" and not self._ambiguity:
            # After an ambiguous estimate the estimator searches globally every step: only
            # a switch from tracking is news.
            where = f": {e.body}, s = {e.s:.3f}" if e is not None else ""
            self.log_event(f"switch to global search (tracking lost){where}")
        elif event and event not in ("local", "global"):
            self.log_event(str(event))
        # The reason's numbers change every step, and noise makes the kind flicker: log when
        # an ambiguity starts, when it turns graver, and when it ends.
        kind = (e.ambiguity or "ambiguous") if (e is not None and e.ambiguous) else ""
        if kind and _GRAVITY.get(kind, 0) > _GRAVITY.get(self._ambiguity, -1):
            self.log_event(f"ambiguous: {e.reason}", level="WARN")
            self._ambiguity = kind
        elif not kind and self._ambiguity and e is not None:
            self.log_event(f"unambiguous again: {e.body}, s = {e.s:.3f}")
            self._ambiguity = ""
        elif e is None:
            self._ambiguity = ""

    # ------------------------------------------------------------------ public helpers
    def log_obstacle(self, name: str, *, center, radius: float, length: float,
                     color=(140, 140, 150)) -> None:
        """A fixed vertical cylinder (an obstacle) at ``world/scene/<name>``, static.

        Args:
            center: [m] (3,) centre, world frame.
            radius: [m]; length: [m] along world z.
        """
        center = _vec("center", center, 3)
        if not (radius > 0 and length > 0):
            raise RecordingError(
                f"obstacle: expected radius, length > 0 [m], got {radius}, {length}"
            )
        self.rec.log(
            f"world/scene/{name}",
            rr.Cylinders3D(centers=[center], radii=[radius], lengths=[length], colors=[color],
                           fill_mode="solid"),
            static=True,
        )

    def log_event(self, text: str, level: str = "INFO") -> None:
        """A line in the text log (``events``) at the current step."""
        if level not in LEVELS:
            raise RecordingError(f"level: expected one of {LEVELS}, got {level!r}")
        self.rec.log("events", rr.TextLog(str(text), level=level))

    def flush(self) -> None:
        """Write everything logged so far to the file (blocks until written)."""
        self.rec.flush()
        self.steps_flushed = self.steps_logged
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush, write the footer and close the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        self.rec.disconnect()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
