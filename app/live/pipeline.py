"""ONE pipeline from a mode's measurement to the view: estimate or update, status, errors,
landscape, history, link poses.

Every mode (:mod:`app.live.modes`) produces a :class:`~app.live.modes.Frame`; :meth:`Pipeline.run`
turns it into a :class:`~app.live.records.View` with the current settings. The estimators come
from :class:`EstimatorCache`, keyed by their frozen
:class:`~estimator.options.EstimatorOptions`, so a settings change takes effect on the
next frame of whatever mode plays.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from dataclasses import replace

import mujoco
import numpy as np

from app.live import heatmap, pairmap
from app.live.modes import Frame
from app.live.records import ERROR_HISTORY, LANDSCAPE_SIZE, Settings, Status, View
from app.metrics import contact_errors
from estimator import ContactEstimate, ContactEstimator, EstimatorError, RobotModel, verdict
from estimator.options import EstimatorOptions

__all__ = ["EstimatorCache", "Pipeline", "estimate_status"]

EMPTY_HISTORY = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
NO_TORQUE = 1e-9
"""[N m / N] |tau_ext| / |F| below this is no torque at all (rounding of an exactly
torque-free force, e.g. a radial push on a link turning only about its own axis)."""


class EstimatorCache:
    """ContactEstimators by their options (least recently used dropped beyond ``size``).

    One estimator per options value: a mode that comes back to the same options finds its
    estimator (and its tracking state) again. Making one costs ~0.1 ms.
    """

    def __init__(self, robot: RobotModel, size: int = 32):
        self.robot = robot
        self.size = int(size)
        self._items: OrderedDict[EstimatorOptions, ContactEstimator] = OrderedDict()

    def get(self, options: EstimatorOptions) -> ContactEstimator:
        est = self._items.get(options)
        if est is None:
            est = self._items[options] = ContactEstimator(self.robot, options)
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(options)
        return est

    def __len__(self) -> int:
        return len(self._items)


def estimate_status(est: ContactEstimate, robot: RobotModel) -> tuple[Status, str]:
    """(status, reason) of an estimate: its :func:`estimator.verdict`'s word and sentence
    (LOCATED, AMBIGUOUS or MODEL DOES NOT FIT; the precedence is the verdict's)."""
    v = verdict(robot, est)
    return Status(v.word), v.sentence


def lean_deg(truth) -> float:
    """[deg] How far a true force leans off its link's inward normal at its surface point
    (0: the paper's radial force; nan: no force, or the point on the axis)."""
    n = np.asarray(truth.axis_point) - np.asarray(truth.surface_point)
    f = np.asarray(truth.force)
    nn, fn = float(np.linalg.norm(n)), float(np.linalg.norm(f))
    if nn == 0.0 or fn == 0.0:
        return math.nan
    return math.degrees(math.acos(float(np.clip(f @ n / (nn * fn), -1.0, 1.0))))


CONE_HINT_DEG = 1.0
"""[deg] A true force leaning more than this off the normal, with the normal model's fit
rejected, makes the app say that the friction cone would explain it (the normal model has
no lean at all; 1 deg is the noise-free fits' scale of model error, method.md)."""


def cone_hint(status: Status, frame: Frame, settings: Settings) -> str:
    """The sentence the status adds when the normal force model does not fit a true force
    that leans off the normal (a simulated contact: the truth is known): what the
    friction-cone model would explain, or that even it would not. "" otherwise."""
    if (status != Status.MODEL_DOES_NOT_FIT or settings.force_model != "normal"
            or frame.mode not in ("static", "moving") or not (frame.truths or (frame.truth,))[0]):
        return ""
    leans = [lean_deg(t) for t in (frame.truths or (frame.truth,)) if t is not None]
    lean = max((x for x in leans if math.isfinite(x)), default=0.0)
    if lean <= CONE_HINT_DEG:
        return ""
    cone = math.degrees(math.atan(EstimatorOptions().friction))
    if lean <= cone:
        return (f". The force leans {lean:.0f} deg off the link's normal, which the normal "
                f"model cannot explain: the friction cone (Estimator tab, Force model: cone, "
                f"up to {cone:.0f} deg) would explain it")
    return (f". The force leans {lean:.0f} deg off the link's normal: beyond the normal "
            f"model and beyond the friction cone's {cone:.0f} deg too")


def _same_but_noise(a: EstimatorOptions, b: EstimatorOptions) -> bool:
    """Whether two options differ at most in noise_std, within a factor 2 (or both 0)."""
    if replace(a, noise_std=b.noise_std) != b:
        return False
    x, y = a.noise_std, b.noise_std
    return (x == 0 and y == 0) or (x > 0 and y > 0 and 0.5 <= y / x <= 2.0)


def _errors_per_contact(est, truths) -> tuple:
    """Per estimated contact, its errors against the nearest true contact (by surface
    point); () without an estimate."""
    if est is None:
        return ()
    if not truths:
        return tuple(None for _ in est.contacts)
    out = []
    for c in est.contacts:
        near = min(truths, key=lambda t: float(np.linalg.norm(t.surface_point - c.surface_point)))
        out.append(contact_errors(c, near))
    return tuple(out)


class Pipeline:
    """Frames to views for one session's robot (not thread-safe: the session's loop owns
    it). Keeps the estimator cache, the error history and the update counter."""

    def __init__(self, robot: RobotModel, mj_model: mujoco.MjModel):
        self.robot = robot
        self.cache = EstimatorCache(robot)
        self._mj = mj_model
        self._mjd = mujoco.MjData(mj_model)  # our own data: poses for the scene
        self._lengths = np.array([seg.length for seg in robot.segments])
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=ERROR_HISTORY)
        self._last: tuple[str, EstimatorOptions] | None = None
        self.update_count = 0

    def clear_history(self) -> None:
        self._history.clear()

    def reset(self) -> None:
        """Forget the estimators (their tracking state) and the history."""
        self.cache = EstimatorCache(self.robot)
        self._history.clear()
        self._last = None

    def estimator(self, frame: Frame, settings: Settings) -> ContactEstimator:
        """The frame's estimator. While tracking, the previous one is kept when only the
        noise level moved within a factor 2 (noise drawn anew each frame must not restart
        tracking); it starts over on a mode change or when the frame says so."""
        options = frame.options
        last = self._last
        tracking = settings.tracking and not frame.recorded  # the replay does not track
        if tracking and last is not None and last[0] == frame.mode:
            if not frame.restart and _same_but_noise(last[1], options):
                options = last[1]
        est = self.cache.get(options)
        if frame.restart or last is None or last[0] != frame.mode:
            est.reset()
            self._history.clear()
        self._last = (frame.mode, options)
        return est

    def run(self, frame: Frame, settings: Settings, message: str = "") -> View:
        """The view of one frame. Never raises for bad state: an estimator or simulator
        error becomes an "ERROR" status with its message."""
        timings = dict(frame.timings)
        est = land = image = None
        status, reason, event, threshold = Status.ERROR, frame.error, "", 0.0
        v = None  # the verdict (None: ERROR)
        if not frame.error:
            try:
                t0 = time.perf_counter()
                est_obj = self.estimator(frame, settings)
                threshold = est_obj.thresholds.on
                est, event = self._estimate(est_obj, frame, settings)
                timings["estimate"] = time.perf_counter() - t0
                status, reason, v = self._judge(est, frame, threshold, settings)
                land, image = self._landscape(est_obj, frame, est, settings, timings)
            except (EstimatorError, ValueError) as exc:
                status, reason, est, v = Status.ERROR, str(exc), None, None
        if len(frame.truths) > 1 or (est is not None and len(est.contacts) > 1):
            per_contact = _errors_per_contact(est, frame.truths)
            errors = per_contact[0] if per_contact else None
        else:
            errors = contact_errors(est, frame.truth)
            per_contact = () if est is None else (errors,)
        history = self._history_of(frame, settings, errors, event)
        pm = self._pair_map(frame, est, settings, timings)
        return self._view(frame, est, timings, message, status=status, reason=reason,
                          event=event, errors=errors, threshold=threshold, landscape=land,
                          image=image, history=history, contact_errors=per_contact,
                          pair_map=pm, truths=frame.truths, second=frame.second,
                          max_contacts=frame.options.max_contacts, two_note=frame.two_note,
                          ambiguity=est.ambiguity if status == Status.AMBIGUOUS else "",
                          verdict=v)

    def _pair_map(self, frame: Frame, est, settings: Settings, timings):
        """The (s1, s2) landscape when two contacts are estimated (Landscape on)."""
        if est is None or len(est.contacts) < 2 or not settings.landscape:
            return None
        t0 = time.perf_counter()
        pm = pairmap.pair_map(self.robot, frame.q, frame.tau,
                              frame.options.ambiguity_distance)
        timings["pair_landscape"] = time.perf_counter() - t0
        return pm

    def _estimate(self, est_obj: ContactEstimator, frame: Frame, settings: Settings):
        if frame.live is not None:  # the watch's estimate of this sample
            return frame.estimate, frame.live.event
        if frame.recorded:
            info = frame.replay
            event = f"replay {info.index + 1}/{info.count}" if info is not None else "replay"
            return frame.estimate, event
        if frame.log is not None and frame.log.settling:
            return None, "settling"  # the observer settles: no detection yet (as analyze)
        if settings.tracking:
            est = est_obj.update(frame.q, frame.tau)
            return est, est_obj.last_event or ("release" if est is None else "")
        est = est_obj.estimate(frame.q, frame.tau)
        return est, f"global ({settings.method})" if est is not None else ""

    def _judge(self, est, frame: Frame, threshold: float, settings: Settings):
        """(status, reason, verdict) of the frame's estimate (None: why no contact): the
        verdict made once, its word the status, its sentence the reason (and the cone's hint)."""
        if est is None:
            status, reason = self._no_contact(frame, threshold, settings)
            return status, reason, verdict(self.robot, None, reason)
        v = verdict(self.robot, est)
        status = Status(v.word)
        return status, v.sentence + cone_hint(status, frame, settings), v

    def _no_contact(self, frame: Frame, threshold: float, settings: Settings):
        """(NO CONTACT, why) of a frame without an estimate."""
        norm = float(np.linalg.norm(frame.tau))
        truth = frame.truth
        if frame.live is not None and frame.live.step < 0:
            return Status.NO_CONTACT, "no estimate yet: " + (
                "the tare window is filling (keep the arm still and untouched)"
                if frame.live.counts.samples else "waiting for samples from the robot")
        if frame.recorded and frame.live is None:
            return Status.NO_CONTACT, (
                f"the estimator found no explanation of these torques (|Δτ| = {norm:.3g} N m)"
            )
        if frame.log is not None and frame.log.settling:
            return Status.NO_CONTACT, (
                "the observer settles over the log's first 5 / gain seconds: no detection yet"
            )
        if frame.mode in ("log", "live"):
            return Status.NO_CONTACT, (
                f"not detected: |τ_ext| = {norm:.3g} N m (tared); a contact starts above "
                f"{threshold:.3g} N m"
            )
        if truth is None or max(t.magnitude for t in frame.truths or (truth,)) == 0.0:
            why = "the arm moves freely" if frame.mode == "moving" else "no force is applied"
            return Status.NO_CONTACT, f"{why} (|τ_ext| = {norm:.3g} N m)"
        if norm <= NO_TORQUE * max(t.magnitude for t in frame.truths or (truth,)):
            return Status.NO_CONTACT, (
                "this force makes no joint torque at this configuration: it cannot be "
                "located (e.g. a radial force on a link whose only joints turn about its "
                "own axis, or the fixed base)"
            )
        return Status.NO_CONTACT, (
            f"|τ_ext| = {norm:.3g} N m is below the detection threshold {threshold:.3g} N m"
            + (
                " set by the noise, which grows with the torque (SNR): a larger force does "
                "not help; raise the SNR, or touch where more joints respond"
                if settings.noise_on
                else ""
            )
        )

    def _landscape(self, est_obj, frame: Frame, est, settings: Settings, timings):
        if not settings.landscape or not np.any(frame.tau):
            return None, None
        if frame.live is not None and est is None:  # a robot's noise: its time is the watch's
            return None, None
        t0 = time.perf_counter()
        land = est_obj.landscape(frame.q, frame.tau, n_s=LANDSCAPE_SIZE[1],
                                 n_phi=LANDSCAPE_SIZE[0])
        t1 = time.perf_counter()
        truth = frame.truth
        image = heatmap.landscape_image(
            land.cost,
            boundaries=land.boundaries[1:-1],
            samples=est.samples if est is not None and len(est.samples) else None,
            true_point=(truth.s, truth.phi) if truth is not None else None,
            estimate=(est.s, est.phi) if est is not None else None,
            candidates=[(c.s, c.phi) for c in est.candidates] if est is not None else (),
            true_span=frame.replay.true_span if frame.replay is not None else None,
        )
        timings["landscape"] = t1 - t0
        timings["image"] = time.perf_counter() - t1
        return land, image

    def _history_of(self, frame: Frame, settings: Settings, errors, event: str):
        """The errors since the last onset: the moving arm always, the static mode while
        tracking (uPlot draws no gaps, so it starts over at each onset)."""
        if frame.mode == "replay" or (frame.mode == "static" and not settings.tracking):
            return EMPTY_HISTORY
        if event == "onset":
            self._history.clear()
        if errors is not None and all(math.isfinite(x) for x in errors):
            self._history.append((frame.time, *errors))
        if not self._history:
            return EMPTY_HISTORY
        h = np.array(self._history)
        return h[:, 0], h[:, 1], h[:, 2], h[:, 3]

    # ------------------------------------------------------------------ geometry
    def geom_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[m] (ngeom, 3) positions and (ngeom, 4) orientations of the MJCF geoms at q."""
        m, d = self._mj, self._mjd
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        wxyz = np.zeros((m.ngeom, 4))
        for g in range(m.ngeom):
            mujoco.mju_mat2Quat(wxyz[g], d.geom_xmat[g])
        return d.geom_xpos.copy(), wxyz

    def _stretches(self, state, intervals) -> np.ndarray:
        """[m] (M, 2, 3) Backbone pieces covering the given s intervals."""
        lines = []
        for lo, hi in intervals:
            if hi - lo <= 1e-9:
                continue
            for k, seg in enumerate(self.robot.segments):
                a, b = max(lo, seg.s_start), min(hi, seg.s_end)
                if b <= a:
                    continue
                z = state.R_world_segment[k, :, 2]
                ta = (a - seg.s_start) * self.robot.total_length
                tb = (b - seg.s_start) * self.robot.total_length
                lines.append([state.origin[k] + ta * z, state.origin[k] + tb * z])
        return np.array(lines, dtype=float).reshape(-1, 2, 3)

    def _view(self, frame: Frame, est, timings, message: str, **fields) -> View:
        t = time.perf_counter()
        state = self.robot.backbone(frame.q)
        geom_pos, geom_wxyz = self.geom_poses(frame.q)
        valley = (
            np.zeros((0, 2, 3)) if est is None
            else self._stretches(state, [*est.valleys, est.interval])
        )
        z = state.R_world_segment[:, :, 2]
        backbone = np.stack([state.origin, state.origin + self._lengths[:, None] * z], axis=1)
        timings["poses"] = time.perf_counter() - t
        self.update_count += 1
        return View(
            update_id=self.update_count, mode=frame.mode, q=frame.q, geom_pos=geom_pos,
            geom_wxyz=geom_wxyz, backbone=backbone, contact=frame.contact, truth=frame.truth,
            tau_true=frame.tau_true, tau_measured=frame.tau, sigma=frame.sigma, estimate=est,
            valley_lines=valley, sim_time=frame.sim_time, obstacle=frame.obstacle,
            timings=timings, message=message, noise_on=frame.noise_on, replay=frame.replay,
            log=frame.log, live=frame.live,
            **fields,
        )

