r"""Rerun recordings of a contact-estimation run: one ``.rrd`` file per run.

:class:`RunRecorder` writes the file as it goes (``RecordingStream.save``) with a blueprint
embedded, so that the stock viewer (``rerun FILE.rrd``) opens it laid out, and flushes every
``flush_interval`` seconds (0.1 s), so that a run stopped by a crash or ``kill -9`` leaves a
file without its footer that reads back every step up to its last flush (``RrdReader``,
the viewer); :meth:`~RunRecorder.close` writes the footer and compacts the file
(:func:`compact`). Each stream has one ``_log_*`` method; the blueprint and the static
streams are :mod:`app.recording.layout`'s.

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
``events``                                     TextLog                 onset, release, verdict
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
import os
import shutil
import subprocess
import sys
import time
import uuid
from datetime import timedelta
from pathlib import Path

import numpy as np
import rerun as rr

from app.metrics import contact_errors, location_error_mm
from app.truth import Truth
from estimator import (
    BackboneState,
    ContactEstimate,
    ContactEstimator,
    Landscape,
    RobotModel,
    Verdict,
)
from estimator.errors import check_vector
from estimator.options import FORCE_MODELS

from .contacts import event_lines, log_contacts, verdict_line
from .layout import (
    EST_COLOR,
    LINE,
    MARKER,
    RIVAL_COLOR,
    SAMPLE_COLOR,
    SAMPLE_MARKER,
    TRUE_COLOR,
    VALLEY_COLOR,
    StaticLayout,
)

__all__ = ["COMPACT_AFTER", "ESTIMATE_ENTITIES", "FORCE_SCALE", "LEVELS", "RecordingError",
           "RunRecorder", "TRUTH_ENTITIES", "compact", "verdict_line"]

FORCE_SCALE = 0.005
"""[m / N] Arrow length per newton: 20 N draws 10 cm."""
LEVELS = ("CRITICAL", "ERROR", "WARN", "INFO", "DEBUG", "TRACE")
"""Text log levels the viewer knows."""

# What RunRecorder.log_step clears (recursively) on a step without an estimate (so nothing
# stale stays shown), and without a truth; the landscape image and profile curve are
# cleared when there is no landscape to show.
ESTIMATE_ENTITIES = (
    "world/estimate",
    "landscape/samples", "landscape/candidates", "landscape/estimate",
    "profile/estimate", "profile/interval", "profile/valleys",
    "plots/s/estimate", "plots/phi/estimate", "plots/force/estimate", "plots/error",
    "plots/search", "plots/torque/explained",
)
TRUTH_ENTITIES = (
    "world/truth", "landscape/truth", "profile/truth",
    "plots/s/true", "plots/phi/true", "plots/force/true", "plots/error",
)

COMPACT_AFTER = 1.0
"""[s] Wall time open after which :meth:`RunRecorder.close` compacts the file (the batcher
flushes every ``flush_interval`` too: ~10 chunks per entity and second)."""
RERUN = Path(sys.executable).with_name("rerun")
"""The rerun command of this environment (``rerun rrd optimize`` compacts a file)."""


def compact(path: Path) -> bool:
    """Rewrite a closed recording with its chunks merged (``rerun rrd optimize``): the same
    rows, a fraction of the size that frequent flushes cost (0.1 s flushes: ~3x; compacted,
    below a 1 s flush's file). The compacted file replaces the original only once written
    whole (a kill leaves the original); without the rerun command, or if it fails, the
    original stays as it is. Returns whether it was compacted."""
    if not RERUN.exists():
        return False
    tmp = path.with_name(f".{path.name}.{os.getpid()}.compact")
    try:
        # Through a pipe: a killed parent leaves no child writing on.
        with tmp.open("wb") as out, subprocess.Popen(
            [str(RERUN), "rrd", "optimize", str(path)], stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        ) as child:
            shutil.copyfileobj(child.stdout, out, 1 << 20)
        if child.returncode != 0 or tmp.stat().st_size == 0:
            return False
        os.replace(tmp, path)
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        tmp.unlink(missing_ok=True)


class RecordingError(ValueError):
    """Bad input to the recorder: the message says what was expected and what came."""


def _vec(name: str, x, size: int) -> np.ndarray:
    a = check_vector(name, x, size, error=RecordingError).copy()
    a.setflags(write=False)
    return a



class RunRecorder(StaticLayout):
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
        self._word = ""  # the verdict word logged last ("" after a step without contact)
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
        self.flushes = 0
        """Flushes so far (each cuts every entity's rows into a chunk of its own)."""
        self._opened = self._last_flush = time.monotonic()
        self.rec.save(self.path, default_blueprint=self.blueprint())
        if recording_name:
            self.rec.send_recording_name(recording_name)
        self._log_static()
        self.rec.set_time("step", sequence=0)  # events logged before the first step go at 0
        self.rec.flush()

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
            for path in ESTIMATE_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
        else:
            self._log_estimate_3d(state, estimate)
            self._log_estimate_2d(estimate)
            self._log_estimate_scalars(estimate)
        if truth is None:
            for path in TRUTH_ENTITIES:
                rec.log(path, rr.Clear(recursive=True))
        else:
            self._log_truth(truth)
            if estimate is not None:
                self._log_errors(estimate, truth)
        log_contacts(rec, self.robot, self.force_scale, q, tau, estimate, (truth, second_truth),
                     pair_landscape)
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
        self.rec.log("profile/curve", rr.LineStrips2D([curve], colors=(230, 230, 230), radii=LINE))
        if landscape.force_model != "normal" and landscape.profile_normal is not None:
            normal = np.column_stack([self._x(landscape.s),
                                      self._y_profile(landscape.profile_normal)])
            self.rec.log("profile/normal", rr.LineStrips2D(
                [normal], colors=(120, 170, 255), radii=LINE, labels=["normal model"]))
        else:
            self.rec.log("profile/normal", rr.Clear(recursive=False))

    def _log_estimate_3d(self, state: BackboneState, e: ContactEstimate) -> None:
        rec, k = self.rec, self.force_scale
        rec.log("world/estimate/point",
                rr.Points3D([e.surface_point], colors=EST_COLOR, radii=0.012))
        rec.log(
            "world/estimate/force",
            rr.Arrows3D(
                origins=[e.surface_point - k * e.force], vectors=[k * e.force],
                colors=EST_COLOR, radii=0.006, labels=[f"estimate {e.amplitude:.1f} N"],
            ),
        )
        if e.candidates:
            F = np.array([c.force for c in e.candidates])
            P = np.array([c.surface_point for c in e.candidates])
            rec.log(
                "world/estimate/candidates",
                rr.Arrows3D(origins=P - k * F, vectors=k * F, colors=RIVAL_COLOR, radii=0.003),
            )
        else:
            rec.log("world/estimate/candidates", rr.Clear(recursive=False))
        lo, hi = e.interval
        strips = [self.backbone_points(state, lo, hi)] + [
            self.backbone_points(state, a, b) for a, b in e.valleys
        ]
        rec.log(
            "world/estimate/interval",
            rr.LineStrips3D(strips, colors=[EST_COLOR] + [VALLEY_COLOR] * len(e.valleys),
                            radii=0.004),
        )

    def backbone_points(self, state: BackboneState, s_lo: float, s_hi: float) -> np.ndarray:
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
                    rr.Points2D(pts, colors=SAMPLE_COLOR, radii=SAMPLE_MARKER, draw_order=30.0))
        else:
            rec.log("landscape/samples", rr.Clear(recursive=False))
        if e.candidates:
            rec.log(
                "landscape/candidates",
                rr.Points2D(
                    np.column_stack([self._x([c.s for c in e.candidates]),
                                     self._y([c.phi for c in e.candidates])]),
                    colors=RIVAL_COLOR[:3], radii=MARKER, labels=[c.kind for c in e.candidates],
                    show_labels=False, draw_order=40.0,
                ),
            )
        else:
            rec.log("landscape/candidates", rr.Clear(recursive=False))
        rec.log(
            "landscape/estimate",
            rr.Points2D([[self._x(e.s), self._y(e.phi)]], colors=EST_COLOR, radii=MARKER,
                        labels=["estimate"], show_labels=False, draw_order=50.0),
        )
        h = 0.5 * self.landscape_shape[0]
        xe = float(self._x(e.s))
        rec.log("profile/estimate", rr.LineStrips2D([[[xe, 0.0], [xe, h]]], colors=EST_COLOR,
                                                    radii=LINE, labels=["estimate"],
                                                    show_labels=False))
        lo, hi = e.interval
        y0 = float(self._y_profile(0.0)) + 0.02 * h
        rec.log(
            "profile/interval",
            rr.LineStrips2D([[[self._x(lo) - 0.5, y0], [self._x(hi) + 0.5, y0]]],
                            colors=EST_COLOR, radii=rr.components.Radius.ui_points(3.0)),
        )
        if e.valleys:
            rec.log("profile/valleys", rr.LineStrips2D(
                [[[self._x(a), y0 + 0.03 * h], [self._x(b), y0 + 0.03 * h]] for a, b in e.valleys],
                colors=VALLEY_COLOR, radii=rr.components.Radius.ui_points(3.0)))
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
        rec.log("world/truth/point", rr.Points3D([p], colors=TRUE_COLOR, radii=0.012))
        rec.log(
            "world/truth/force",
            rr.Arrows3D(origins=[p - k * truth.force], vectors=[k * truth.force],
                        colors=TRUE_COLOR, radii=0.006,
                        labels=[f"true {truth.magnitude:.1f} N"], show_labels=False),
        )
        x = float(self._x(truth.s))
        rec.log("landscape/truth", rr.Points2D([[x, self._y(truth.phi)]], colors=TRUE_COLOR,
                                               radii=MARKER, draw_order=45.0))
        h = 0.5 * self.landscape_shape[0]
        rec.log("profile/truth", rr.LineStrips2D([[[x, 0.0], [x, h]]], colors=TRUE_COLOR,
                                                 radii=LINE, labels=["truth"], show_labels=False))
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

    def _log_events(self, event: str | None, e: ContactEstimate | None) -> None:
        for text, level in self.event_lines(event, e):
            self.log_event(text, level)

    def event_lines(self, event: str | None, e: ContactEstimate | None,
                    v: Verdict | None = None) -> list[tuple[str, str]]:
        """The text log's (text, level) lines that :meth:`log_step` would log for this
        event and estimate, not logged (the caller logs them at its step); the ambiguity
        state moves on as if they were."""
        lines, self._word = event_lines(self.robot, event, e, self._word, v)
        return lines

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
        self.flushes += 1
        self._last_flush = time.monotonic()

    def close(self, compact_file: bool = True) -> None:
        """Flush, write the footer and close the file; then, if it was open longer than
        :data:`COMPACT_AFTER` and ``compact_file``, compact it (:func:`compact`; a caller
        that discards the file passes False). Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        self.rec.disconnect()
        if compact_file and time.monotonic() - self._opened > COMPACT_AFTER:
            compact(self.path)

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
