r"""One person's session of the app: the commands behind the GUI, and the view they give.

No viser here: a :class:`Session` holds the configuration, the true contact (kept in link
coordinates, so it rides along when the joints move), the settings and the mode, takes
batches of commands (:meth:`Session.apply`, :meth:`Session.step`) and returns a
:class:`~app.live.records.View` (plus the events the commands caused) that :mod:`app.live.scene` and
:mod:`app.live.gui` draw. Tests drive it directly.

One frame, whatever the mode::

    Mode.frame(settings, now)  (app.live.modes: static, moving, replay)
      -> Frame: q, tau measured, sigma, truth or None, time, the EstimatorOptions that fit
    Pipeline.run(frame, settings)  (app.live.pipeline: one path for every mode)
      -> the estimator of those options (EstimatorCache), estimate() or update() as the
         Tracking setting says, status and reason, errors (app.metrics), landscape and heat
         map, errors over time, link poses
      -> View

Static: contact (segment, t, phi, |F|, tilt) --snapping.contact_frame--> world point and
force --StaticSim.torques (MuJoCo mj_applyFT)--> tau_ext --add_noise(snr_db)--> tau. With
the second contact on, both are simulated and their torques summed (mj_applyFT is linear),
and the estimator runs with ``max_contacts=2`` (also when only the Two-contact estimator
setting is on); where the estimator refuses two (fewer than 7 joints, the cone model) the
switches are refused with its reason (:meth:`Session.two_refusal`).
Moving: the obstacle scenario's momentum-observer output, plus the noise the settings ask
for. Replay (``--robot panda``): a recorded touch of ``app.franka.replay.replay_items``
(pose ``touch.q``, measurement ``touch.delta_tau_mean``, its estimate); only the touched
link is known. Log (``--log FILE``): the sample at the timeline's position of a log read and
tared by :mod:`app.analyze` (:mod:`app.live.logmode`); nothing is known but the log.

All calls to the estimator go through its public API.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from app.live import controls as C
from app.live.controls import JOINT_KEY, LOG_KEYS, SPEED_RANGE
from app.live.logmode import LogReplayMode, LogTimeline, franka_timeline
from app.live.modes import Mode, MovingMode, ReplayMode, StaticMode, ignores
from app.live.pipeline import Pipeline, estimate_status  # noqa: F401  (estimate_status: re-exported)
from app.live.records import (  # noqa: F401  (re-exported: the session's records)
    DIRECT_BUDGET_RANGE,
    ERROR_HISTORY,
    HOME_POSES,
    LANDSCAPE_SIZE,
    MAX_FORCE,
    MODES,
    MOVING_MIN_TORQUE,
    MOVING_NOISE_STD,
    SNR_RANGE,
    TILT_LIMIT_DEG,
    ContactSpec,
    Observability,
    ReplayInfo,
    ReplayUnavailable,
    Settings,
    View,
)
from app.robots import ROBOTS, resolve_robot
from app.sim import ObstacleScenario, SimError, StaticSim
from app.snapping import Snap, contact_frame, snap_to_cylinders, wrap_angle
from app.truth import Truth
from estimator import ContactEstimator, EstimatorError, RobotModel
from estimator.options import EstimatorOptions

__all__ = [
    "ContactSpec",
    "Outcome",
    "HOME_POSES",
    "LOG_READOUT_LABELS",
    "MODES",
    "Observability",
    "READOUT_LABELS",
    "REPLAY_UNKNOWN",
    "ReplayInfo",
    "ReplayUnavailable",
    "Session",
    "Settings",
    "Truth",
    "View",
    "log_readouts",
    "log_torque_table",
    "readouts",
]



READOUT_LABELS = (
    "Status",
    "Reason",
    "True link",
    "True s",
    "True φ (deg)",
    "True |F| (N)",
    "Est. link",
    "Est. s",
    "Est. φ (deg)",
    "Est. |F| (N)",
    "Location error (mm)",
    "Direction error (deg)",
    "Amplitude error (%)",
    "Contacts",
    "True link 2",
    "Est. link 2",
    "Est. s 2",
    "Est. |F| 2 (N)",
    "Location error 2 (mm)",
    "Direction error 2 (deg)",
    "Cost",
    "Residual angle (deg)",
    "Evaluations",
    "Solve time (ms)",
    "Noise σ (N m)",
    "Event",
    "Update #",
)
"""Labels of the read-only fields, in panel order (see :func:`readouts`)."""

READOUT_HINTS = {
    "Status": "LOCATED, AMBIGUOUS (valley: too few joints respond; rival: another stretch "
    "of the arm fits within the noise; uncertain: the best's basin is wider than 2 cm), "
    "NO CONTACT or ERROR",
    "True s": "Backbone coordinate of the true contact: 0 at the base, 1 at the tip",
    "True φ (deg)": "Direction of the radial force about the link axis (segment frame x, y)",
    "Location error (mm)": "Distance between the true and the estimated surface points",
    "Direction error (deg)": "Angle between the true and the estimated force",
    "Amplitude error (%)": "(|F_est| - |F_true|) / |F_true|",
    "Cost": "1 - cos(angle between measured and explained joint torques)",
    "Residual angle (deg)": "Angle between the measured and the explained joint torques, "
    "arccos(1 - cost)",
    "Evaluations": "Objective evaluations the search spent",
    "Noise σ (N m)": "Standard deviation of the noise on each joint torque",
    "Event": "Tracking: onset (global search), local (tracking step), global (fallback), "
    "release; two contacts: second_onset, second_release",
    "Contacts": "How many contacts the estimate explains the torques with, and how the "
    "one-vs-two test chose (two-contact estimator only)",
    "Location error 2 (mm)": "The second estimated contact against the nearest true one",
}
"""Hover hints of the readouts."""

NONE_TEXT = "—"
REPLAY_UNKNOWN = "unknown (real data)"
"""Readouts that need the true point or force, in the Franka replay (only the link is known)."""
LOG_UNKNOWN = "unknown (log)"
"""Readouts that need a truth, in the log replay."""
_TRUTH_LABELS = (
    "True s",
    "True φ (deg)",
    "True |F| (N)",
    "Location error (mm)",
    "Direction error (deg)",
    "Amplitude error (%)",
)
_EMPTY_HISTORY = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))


def readouts(view: View) -> dict[str, str]:
    """The text of every readout field for a view (keys: :data:`READOUT_LABELS`)."""
    out = dict.fromkeys(READOUT_LABELS, NONE_TEXT)
    out["Status"] = view.status
    out["Reason"] = view.reason or (view.message or "")
    tr, e = view.truth, view.estimate
    if tr is not None:
        out["True link"] = f"{tr.body} (segment {tr.segment})"
        out["True s"] = f"{tr.s:.4f}"
        out["True φ (deg)"] = f"{math.degrees(tr.phi):.1f}"
        out["True |F| (N)"] = f"{tr.magnitude:.2f}"
    if e is not None:
        out["Est. link"] = f"{e.body} (segment {e.segment})"
        out["Est. s"] = f"{e.s:.4f}"
        out["Est. φ (deg)"] = f"{math.degrees(e.phi):.1f}"
        out["Est. |F| (N)"] = f"{e.amplitude:.2f}"
        out["Cost"] = f"{e.cost:.3g}"
        out["Residual angle (deg)"] = f"{e.residual_angle_deg:.2f}"
        out["Evaluations"] = str(e.evaluations)
        out["Solve time (ms)"] = f"{1e3 * e.solve_time:.2f}"
    if view.errors is not None:
        loc, ang, amp = view.errors
        out["Location error (mm)"] = f"{loc:.1f}"
        out["Direction error (deg)"] = f"{ang:.1f}"
        out["Amplitude error (%)"] = f"{amp:+.1f}"
    _second_readouts(view, out)
    if not view.noise_on:
        out["Noise σ (N m)"] = "off"
    else:
        out["Noise σ (N m)"] = f"{view.sigma:.3g}" if view.sigma > 0 else "0 (no torque to scale)"
    rp = view.replay
    if rp is not None:  # real data: only the touched link is known
        out["True link"] = f"{rp.true_body} (link {rp.true_link}, touched)"
        for label in _TRUTH_LABELS:
            out[label] = REPLAY_UNKNOWN
        out["Noise σ (N m)"] = f"{view.sigma:.3g} (measured at rest)"
    if view.log is not None:  # a log: no truth, at most the touched link
        for label in _TRUTH_LABELS:
            out[label] = LOG_UNKNOWN
        touched = view.log.touched
        out["True link"] = f"{touched} (touched)" if touched else LOG_UNKNOWN
        out["Noise σ (N m)"] = f"{view.sigma:.3g} ({view.log.noise_source})"
    out["Event"] = view.event or NONE_TEXT
    out["Update #"] = str(view.update_id)
    return out


def _second_readouts(view: View, out: dict[str, str]) -> None:
    """The two-contact readouts: how many contacts, the second truth and estimate."""
    e = view.estimate
    if view.max_contacts == 1:
        out["Contacts"] = "1 (single-contact estimator)"
    elif e is not None:
        n = len(e.contacts)
        out["Contacts"] = f"{n} of at most 2" + (f": {e.selection}" if e.selection else "")
    if len(view.truths) > 1:
        tr = view.truths[1]
        out["True link 2"] = f"{tr.body} (segment {tr.segment}), |F| {tr.magnitude:.2f} N"
    if e is not None and len(e.contacts) > 1:
        c = e.contacts[1]
        out["Est. link 2"] = f"{c.body} (segment {c.segment})"
        out["Est. s 2"] = f"{c.s:.4f}"
        out["Est. |F| 2 (N)"] = f"{c.amplitude:.2f}"
        err = view.contact_errors[1] if len(view.contact_errors) > 1 else None
        if err is not None:
            out["Location error 2 (mm)"] = f"{err[0]:.1f}"
            out["Direction error 2 (deg)"] = f"{err[1]:.1f}"


LOG_READOUT_LABELS = ("Log time (s)", "Log sample", "Detection")
"""Labels of the log replay's read-only fields (see :func:`log_readouts`)."""


def log_readouts(view: View) -> dict[str, str]:
    """The log replay's readouts of a log view (keys: :data:`LOG_READOUT_LABELS`)."""
    info = view.log
    norm = float(np.linalg.norm(view.tau_measured))
    detected = view.estimate is not None
    return {
        "Log time (s)": f"{info.time:.3f} (log {info.span[0]:.3f} to {info.span[1]:.3f})",
        "Log sample": f"{info.sample} of {info.samples}",
        "Detection": (
            f"{'CONTACT' if detected else 'no contact'}: |τ_ext| = {norm:.3g} N m, onset "
            f"above {view.threshold:.3g} N m"
        ),
    }


def log_torque_table(view: View) -> str:
    """Markdown table of the measured (tared) and the explained joint torques [N m]."""
    tau = np.asarray(view.tau_measured)
    est = view.estimate
    explained = est.tau_explained if est is not None else None
    rows = ["| joint | measured (N m) | explained (N m) |", "|---|---:|---:|"]
    for j, x in enumerate(tau):
        y = NONE_TEXT if explained is None else f"{explained[j]:+.3f}"
        rows.append(f"| {j + 1} | {x:+.3f} | {y} |")
    return "\n".join(rows)


# ---------------------------------------------------------------------------- helpers
def _refusal(make) -> str:
    """The EstimatorError message of ``make()`` ("" when it succeeds)."""
    try:
        make()
    except EstimatorError as exc:
        return str(exc)
    return ""



def _finite(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a number, got {x!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {x!r}")
    return v


@dataclass(frozen=True)
class JointInfo:
    """One joint as the panel shows it."""

    name: str
    lower: float
    """[rad] or [m]"""
    upper: float
    """[rad] or [m]"""
    revolute: bool
    """True: shown in degrees; False (prismatic): in metres."""


# ---------------------------------------------------------------------------- the session
@dataclass(frozen=True)
class Outcome:
    """What one batch of commands gave (:meth:`Session.step`)."""

    view: View
    """The next view."""
    events: tuple[str, ...]
    """What the commands caused, in order: "reset", "moving_started", "moving_stopped",
    "replay_touch" (a touch was selected or the replay started), "replay_stopped",
    "log_started", "log_stopped"."""
    problems: tuple[str, ...]
    """Messages about inputs that were rejected (see :meth:`Session.apply`)."""



class Session:
    """State and logic of one session (shared by all browsers, or one per browser).

    Not thread-safe: one loop owns it (the app's loop thread, or a test).

    Args:
        robot: robot name (``lwr7``, ``planar4``, ``panda``) or MJCF path.
        snr_db: [dB] initial noise level; None starts with the noise off.
        seed: seeds the noise and the random contacts (reproducible sessions).
        replay_data: where the Franka replay reads its touches (the franka_contacts folder
            or its csv; default: ``app.franka.data.default_data_dir()``).
        log: a log to replay (:func:`app.live.logmode.load_timeline` on this robot); the
            session starts in the log mode, with the log's method and force model.
    """

    def __init__(
        self,
        robot: str | Path = "lwr7",
        snr_db: float | None = 40.0,
        seed: int = 0,
        replay_data: str | Path | None = None,
        log: LogTimeline | None = None,
    ):
        self.robot_path = resolve_robot(robot)
        self.robot = RobotModel.from_mjcf(self.robot_path)
        self.sim = StaticSim(self.robot_path)
        self._mj = self.sim.model
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        nseg = len(self.robot.segments)
        self._radii = np.array([seg.radius for seg in self.robot.segments])
        self._lengths = np.array([seg.length for seg in self.robot.segments])
        self.joints = self._joint_infos()
        self.home = self._home_pose()
        self.default_settings = Settings(
            noise_on=snr_db is not None, snr_db=40.0 if snr_db is None else float(snr_db)
        )
        if log is not None:
            self.default_settings = replace(self.default_settings,
                                            method=log.options.method,
                                            force_model=log.options.force_model)
        self.settings = self.default_settings
        self.q = self.home.copy()
        self.contact = self._default_contact(nseg)
        self.second = self._default_second(nseg)
        """The second contact (simulated while :attr:`second_on`)."""
        self.second_on = False
        self._two_robot = _refusal(lambda: ContactEstimator(self.robot, max_contacts=2))
        self.pipeline = Pipeline(self.robot, self._mj)
        """Frames to views, with the estimators cached by their options (all modes)."""
        self.observability: Observability | None = None
        self.t0 = time.perf_counter()
        """[s] Wall time (``time.perf_counter``) the session started: time 0 of its plots."""
        self._static = StaticMode(self)
        self._moving: MovingMode | None = None
        self.moving_speed = 1.0
        """[x real time] Speed of the moving arm, in :data:`app.live.controls.SPEED_RANGE`."""
        self.moving_loop = True
        self._q_static: np.ndarray | None = None  # the pose to return to after the scenario
        self.replay_data = replay_data
        self.replay_index: int | None = None
        """The touch shown in the Franka replay (None: not replaying)."""
        self._replay_items: list | None = None
        self._replay_error: str | None = None
        self._q_before_replay: np.ndarray | None = None
        self.log: LogReplayMode | None = None if log is None else LogReplayMode(self, log)
        """The log replay (None: no log given)."""
        self._log_on = False
        self._q_before_log: np.ndarray | None = None
        self.message = ""
        if log is not None:
            self.start_log()

    # ------------------------------------------------------------------ set-up
    def _joint_infos(self) -> tuple[JointInfo, ...]:
        out = []
        for j in range(self._mj.njnt):
            revolute = int(self._mj.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
            lo, hi = float(self.robot.lower[j]), float(self.robot.upper[j])
            limited = bool(self._mj.jnt_limited[j]) and math.isfinite(lo) and math.isfinite(hi)
            if not limited or hi <= lo:
                lo, hi = (-math.pi, math.pi) if revolute else (-1.0, 1.0)
            out.append(JointInfo(self._mj.joint(j).name, lo, hi, revolute))
        return tuple(out)

    @property
    def lower(self) -> np.ndarray:
        """[rad] (nq,) Lower joint limits the panel enforces."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """[rad] (nq,) Upper joint limits the panel enforces."""
        return np.array([j.upper for j in self.joints])

    def _home_pose(self) -> np.ndarray:
        name = self.robot_path.stem
        lo, hi = self.lower, self.upper
        if name in HOME_POSES and len(HOME_POSES[name]) == self.robot.nq:
            q = np.array(HOME_POSES[name], dtype=float)
        else:  # mid-range, every joint bent a little the other way
            sign = np.where(np.arange(self.robot.nq) % 2 == 0, 1.0, -1.0)
            q = 0.5 * (lo + hi) + 0.2 * sign * 0.5 * (hi - lo)
        return np.clip(q, lo, hi)

    def _default_contact(self, nseg: int) -> ContactSpec:
        k = min(nseg - 1, max(0, int(round(0.6 * (nseg - 1)))))
        phi = 0.0 if self.robot.is_planar else 0.6
        return ContactSpec(segment=k, t=0.5 * self._lengths[k], phi=phi, magnitude=20.0)

    def _default_second(self, nseg: int) -> ContactSpec:
        k = nseg - 1  # the last link: with the default first one, a pair located noise-free
        phi = -math.pi if self.robot.is_planar else 1.5
        return ContactSpec(segment=k, t=0.5 * self._lengths[k], phi=phi, magnitude=15.0)

    # ------------------------------------------------------------------ two contacts
    def two_refusal(self, settings: Settings | None = None) -> str:
        """Why the two-contact estimator (``max_contacts=2``) cannot run on this robot with
        these settings (default: the session's), in the estimator's words; "" where it can."""
        if self._two_robot:
            return self._two_robot
        st = self.settings if settings is None else settings
        if st.force_model == "normal":
            return ""
        return _refusal(lambda: EstimatorOptions(max_contacts=2, force_model=st.force_model))

    def wants_two(self, settings: Settings | None = None) -> bool:
        """Whether the estimator is asked for two contacts: the second contact is on, or the
        Two-contact estimator setting is."""
        st = self.settings if settings is None else settings
        return self.second_on or st.two_contacts

    def set_second_on(self, on) -> None:
        """Switch the second contact on or off.

        Raises:
            ValueError: switched on where the two-contact estimator cannot run (the
                message says why).
        """
        if not isinstance(on, (bool, np.bool_)):
            raise ValueError(f"second contact: expected true or false, got {on!r}")
        why = self.two_refusal()
        if on and why:
            raise ValueError(f"second contact unavailable: {why}")
        self.second_on = bool(on)

    def set_second(self, *, segment2=None, t_fraction2=None, phi2=None, magnitude2=None) -> None:
        """Change parts of the second contact (as :meth:`set_contact` the first)."""
        self.second = self._changed(self.second, segment=segment2, t_fraction=t_fraction2,
                                    phi=phi2, magnitude=magnitude2)

    def drag_second(self, point) -> Snap:
        """Move the second contact to the surface point nearest ``point`` (world [m])."""
        snap = self.snap(point)
        self.second = replace(self.second, segment=snap.segment, t=snap.t, phi=snap.phi)
        return snap

    # ------------------------------------------------------------------ commands
    def set_q(self, q) -> None:
        """Set the configuration [rad] (nq,), clamped to the joint limits."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q: expected {self.robot.nq} finite joint values, got {q!r}")
        clamped = np.clip(q, self.lower, self.upper)
        if np.any(np.abs(clamped - q) > 1e-6):  # not for rounding of degrees at a limit
            self.message = "joint values clamped to the joint limits"
        self.q = clamped


    def snap(self, point) -> Snap:
        """Where a world point lands on the arm's surface at the current configuration."""
        state = self.robot.backbone(self.q)
        return snap_to_cylinders(
            point,
            state.origin,
            state.R_world_segment,
            self._lengths,
            self._radii,
            planar=self.robot.is_planar,
            fallback_phi=self.contact.phi,
        )

    def drag_contact(self, point) -> Snap:
        """Move the contact to the surface point nearest ``point`` (a world point [m])."""
        snap = self.snap(point)
        self.contact = replace(self.contact, segment=snap.segment, t=snap.t, phi=snap.phi)
        return snap

    def set_contact(
        self, *, segment=None, t=None, t_fraction=None, phi=None, magnitude=None, tilt=None
    ) -> None:
        """Change parts of the contact; values are clamped to what the arm allows."""
        self.contact = self._changed(self.contact, segment=segment, t=t, t_fraction=t_fraction,
                                     phi=phi, magnitude=magnitude, tilt=tilt)

    def _changed(self, c: ContactSpec, *, segment=None, t=None, t_fraction=None, phi=None,
                 magnitude=None, tilt=None) -> ContactSpec:
        """``c`` with the given parts changed, clamped to what the arm allows."""
        if segment is not None:
            k = int(segment)
            if not 0 <= k < len(self.robot.segments):
                raise ValueError(f"segment: expected 0..{len(self.robot.segments) - 1}, got {k}")
            c = replace(c, segment=k, t=min(c.t, self._lengths[k]))
        if t_fraction is not None:
            t = _finite(t_fraction, "position along the link") * self._lengths[c.segment]
        if t is not None:
            c = replace(c, t=float(np.clip(_finite(t, "t"), 0.0, self._lengths[c.segment])))
        if phi is not None:
            p = wrap_angle(_finite(phi, "phi"))
            if self.robot.is_planar:  # a planar arm is pushed within its plane
                p = 0.0 if abs(p) < math.pi / 2 else -math.pi
            c = replace(c, phi=p)
        if magnitude is not None:
            m = _finite(magnitude, "|F|")
            if not 0.0 <= m <= MAX_FORCE:
                self.message = f"|F| clamped to [0, {MAX_FORCE:g}] N (got {m:g})"
            c = replace(c, magnitude=float(np.clip(m, 0.0, MAX_FORCE)))
        if tilt is not None:
            c = replace(c, tilt=float(np.clip(_finite(tilt, "tilt"), -math.pi / 2, math.pi / 2)))
        return c

    def turn_force(self, point) -> float:
        """Turn the force within the plane normal to its link so that it points from
        ``point`` (the arrow's tail handle, world [m]) toward the contact; |F| is kept.

        Only the part of the pull that lies in that plane counts (a force along the link is
        not offered: it is the tilt about the link axis, like the tilt slider). A direction
        that would pull the link (more than 80 deg off the inward normal) is clamped, with a
        message. Returns the new tilt [rad].
        """
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"arrow handle: expected a finite point (3,), got {point!r}")
        c = self.contact
        state = self.robot.backbone(self.q)
        R = state.R_world_segment[c.segment]
        _, surface, _ = contact_frame(state.origin[c.segment], R,
                                      self.robot.segments[c.segment].radius, c.t, c.phi, c.tilt)
        z = R[:, 2]
        u = math.cos(c.phi) * R[:, 0] + math.sin(c.phi) * R[:, 1]
        d = surface - p
        d = d - float(d @ z) * z
        if float(np.linalg.norm(d)) < 1e-6:
            return c.tilt
        tilt = math.atan2(float(d @ np.cross(z, u)), float(d @ u))
        limit = math.radians(TILT_LIMIT_DEG)
        if abs(tilt) > limit:
            self.message = (f"force direction clamped to {TILT_LIMIT_DEG:g} deg off the normal "
                            f"(got {math.degrees(tilt):.0f} deg: that would pull the link)")
            tilt = math.copysign(limit, tilt)
        self.contact = replace(c, tilt=float(tilt))
        return self.contact.tilt

    def random_contact(self) -> ContactSpec:
        """A contact anywhere on the arm (segment chosen in proportion to its length)."""
        w = self._lengths / self._lengths.sum()
        k = int(self.rng.choice(len(w), p=w))
        t = float(self.rng.uniform(0.1, 0.9) * self._lengths[k])
        if self.robot.is_planar:
            phi = float(self.rng.choice([0.0, -math.pi]))
        else:
            phi = float(self.rng.uniform(-math.pi, math.pi))
        mag = float(self.rng.uniform(5.0, 40.0))
        self.contact = ContactSpec(segment=k, t=t, phi=phi, magnitude=mag, tilt=0.0)
        return self.contact

    def random_pose(self) -> np.ndarray:
        """A configuration drawn uniformly within 80 % of each joint's range."""
        mid, half = 0.5 * (self.lower + self.upper), 0.5 * (self.upper - self.lower)
        self.set_q(mid + 0.8 * half * self.rng.uniform(-1, 1, self.robot.nq))
        return self.q

    def reset(self) -> None:
        """Home pose, default contact, default settings, tracking and history cleared (the
        moving arm and the replay stop)."""
        self.stop_moving()
        self.stop_replay()
        self.stop_log()
        self.q = self.home.copy()
        self.contact = self._default_contact(len(self.robot.segments))
        self.second = self._default_second(len(self.robot.segments))
        self.second_on = False
        self.settings = self.default_settings
        self.rng = np.random.default_rng(self.seed)
        self.pipeline.reset()
        self.message = ""

    def configure(self, **changes) -> Settings:
        """Change estimator / noise settings (fields of :class:`Settings`), validated."""
        s = replace(self.settings, **changes)
        # The estimator's own checks (an EstimatorError is a ValueError): method, force
        # model (one of METHODS, FORCE_MODELS) and their pair.
        EstimatorOptions(method=s.method, force_model=s.force_model)
        if not isinstance(s.two_contacts, (bool, np.bool_)):
            raise ValueError(f"two-contact estimator: expected true or false, got "
                             f"{s.two_contacts!r}")
        if s.two_contacts and self._two_robot:
            raise ValueError(f"two-contact estimator unavailable: {self._two_robot}")
        lo, hi = DIRECT_BUDGET_RANGE
        budget = int(np.clip(int(round(_finite(s.direct_maxeval, "DIRECT budget"))), lo, hi))
        snr = float(np.clip(_finite(s.snr_db, "SNR"), *SNR_RANGE))
        s = replace(
            s,
            direct_maxeval=budget,
            snr_db=snr,
            tracking=bool(s.tracking),
            noise_on=bool(s.noise_on),
            landscape=bool(s.landscape),
            two_contacts=bool(s.two_contacts),
        )
        if s.tracking != self.settings.tracking:
            self.pipeline.clear_history()
        self.settings = s
        return s

    CONTACT_KEYS = (C.SEGMENT_KEY, C.T_FRACTION.key, C.PHI.key, C.MAGNITUDE.key, C.TILT.key)
    """The keys :meth:`set_contact` takes, in the order it applies them."""
    SECOND_KEYS = (C.SEGMENT2_KEY, C.T_FRACTION2.key, C.PHI2.key, C.MAGNITUDE2.key)
    """The keys :meth:`set_second` takes."""
    SETTINGS_KEYS = tuple(
        c.key
        for c in (C.METHOD, C.FORCE_MODEL, C.BUDGET, C.TRACKING, C.NOISE_ON, C.SNR, C.LANDSCAPE,
                  C.TWO_CONTACTS)
    )
    """The keys :meth:`configure` takes (the fields of :class:`Settings`)."""

    def step(self, changes: dict, now: float | None = None) -> Outcome:
        """Apply a batch of commands (:meth:`apply`) and make the next view (:meth:`update`);
        with the events the commands caused (mode changes, a reset)."""
        before = (self.mode, self.replay_index)
        was_log = self._log_on
        t0 = time.perf_counter()
        problems = self.apply(changes) if changes else []
        applied = time.perf_counter() - t0
        events = []
        if changes.get("reset"):
            events.append("reset")
        if before[0] != "moving" and self.moving:
            events.append("moving_started")
        if before[0] == "moving" and not self.moving:
            events.append("moving_stopped")
        if self.replay_index != before[1]:
            events.append("replay_stopped" if self.replay_index is None else "replay_touch")
        if self._log_on != was_log:
            events.append("log_started" if self._log_on else "log_stopped")
        view = self.update(now)
        view.timings["apply"] = applied
        return Outcome(view, tuple(events), tuple(problems))

    def apply(self, changes: dict) -> list[str]:
        """Apply a batch of GUI changes (the latest value of each control), in a fixed order.

        Keys: ``"reset"``, ``"random_pose"`` (True), ``("joint", i)`` [rad], the fields of
        :class:`Settings`, ``"drag"`` (a world point [m]), ``"segment"``, ``"t_fraction"``
        (0..1 along the link), ``"phi"`` [rad], ``"magnitude"`` [N], ``"tilt"`` [rad],
        ``"turn"`` (the force arrow's tail handle, a world point [m]), ``"random"`` (True),
        ``"moving"`` (True: play the scenario, False: stop), ``"second_on"`` (the second
        contact), ``"drag2"``, ``"segment2"``, ``"t_fraction2"``, ``"phi2"``,
        ``"magnitude2"`` (the second contact's, as the first's),
        ``"speed"``, ``"loop"``, ``"mode"`` (one of :data:`MODES`), ``"touch"`` (index of a
        replayed touch; starts the replay), ``"touch_step"`` (+-n: next / previous touch),
        ``"touch_log"`` (True: the touch shown as a log), the timeline's ``"log_seek"``,
        ``"log_step"``, ``"log_play"``, ``"log_speed"`` (see :meth:`log_command`).
        Unknown keys are ignored (the GUI keeps view-only ones), and so are the keys the
        current mode ignores (:attr:`ignored`: pose and contact while the scenario plays,
        also the estimator settings in the replay).

        Returns:
            Messages about inputs that were rejected (the rest still applies); the latest
            also goes to the next view's ``message``.
        """
        problems: list[str] = []

        def attempt(fn, *args, **kwargs):
            try:
                fn(*args, **kwargs)
            except (TypeError, ValueError, SimError, EstimatorError) as exc:
                problems.append(str(exc))

        self._apply_modes(changes, attempt)
        ignored = self.ignored  # the current mode's: dropped (the panel disables them)
        changes = {k: v for k, v in changes.items() if not ignores(ignored, k)}
        self._apply_pose(changes, attempt)
        self._apply_contacts(changes, attempt)
        if problems:
            self.message = "; ".join(problems)
        return problems

    def _apply_modes(self, changes: dict, attempt) -> None:
        """:meth:`apply`'s mode part: reset, mode, the moving arm, the replays' touches, the
        log's timeline, speed and loop (never ignored: they choose what plays)."""
        if changes.get("reset"):
            attempt(self.reset)
        if "mode" in changes:
            attempt(self.set_mode, changes["mode"])
        if "moving" in changes:
            if changes["moving"] and not self.moving:
                attempt(self.set_mode, "moving")
            elif not changes["moving"] and self.moving:
                self.stop_moving()
        if "touch" in changes:
            attempt(self.select_touch, changes["touch"])
        if changes.get("touch_step"):
            attempt(self.step_touch, changes["touch_step"])
        if changes.get("touch_log"):
            attempt(self.open_touch_log)
        if any(k in changes for k in LOG_KEYS):
            attempt(self.log_command, changes)
        if "speed" in changes:
            attempt(self._set_speed, changes["speed"])
        if "loop" in changes:
            self.moving_loop = bool(changes["loop"])

    def _set_speed(self, value) -> None:
        self.moving_speed = float(np.clip(_finite(value, "speed"), *SPEED_RANGE))

    def _apply_pose(self, changes: dict, attempt) -> None:
        """:meth:`apply`'s pose and settings part: random pose, joints, estimator settings."""
        if changes.get("random_pose"):
            attempt(self.random_pose)
        joints = {
            k[1]: v for k, v in changes.items() if isinstance(k, tuple) and k[0] == JOINT_KEY
        }
        if joints:
            attempt(self._set_joints, joints)
        settings = {k: changes[k] for k in self.SETTINGS_KEYS if k in changes}
        if settings:
            attempt(self.configure, **settings)

    def _set_joints(self, joints: dict) -> None:
        """Joint index -> angle [rad], checked, applied at once."""
        q = self.q.copy()
        for i, v in joints.items():
            if not 0 <= int(i) < self.robot.nq:
                raise ValueError(f"joint index: expected 0..{self.robot.nq - 1}, got {i}")
            q[int(i)] = _finite(v, f"joint {self.joints[int(i)].name}")
        self.set_q(q)

    def _apply_contacts(self, changes: dict, attempt) -> None:
        """:meth:`apply`'s contact part: the first contact (drag, turn, fields, random) and
        the second (on/off, drag, fields)."""
        if "drag" in changes:
            attempt(self.drag_contact, changes["drag"])
        if "turn" in changes:
            attempt(self.turn_force, changes["turn"])
        contact = {k: changes[k] for k in self.CONTACT_KEYS if k in changes}
        if contact:
            attempt(self.set_contact, **contact)
        if changes.get("random"):
            attempt(self.random_contact)
        if C.SECOND_ON.key in changes:
            attempt(self.set_second_on, changes[C.SECOND_ON.key])
        if C.DRAG2_KEY in changes:
            attempt(self.drag_second, changes[C.DRAG2_KEY])
        second = {k: changes[k] for k in self.SECOND_KEYS if k in changes}
        if second:
            attempt(self.set_second, **second)

    # ------------------------------------------------------------------ estimator

    def probe_observability(self, force: float = 10.0) -> Observability:
        """Which segments a contact can be located on at the current configuration.

        For each segment, radial probe forces at mid-length in two perpendicular directions
        (one for a planar arm) are simulated and estimated noise-free. A segment is "ok"
        when some probe is located without a flat valley, "valley" when the probes make
        torques but only flat valleys, "no torque" when they make none.
        """
        t0 = time.perf_counter()
        probe = self.pipeline.cache.get(EstimatorOptions())  # noise-free probes
        state = self.robot.backbone(self.q)
        status = []
        phis = (0.0,) if self.robot.is_planar else (0.0, math.pi / 2)
        for k, seg in enumerate(self.robot.segments):
            results = []
            for phi in phis:
                if "ok" in results:  # one locatable direction is enough
                    break
                _, point, u = contact_frame(
                    state.origin[k], state.R_world_segment[k], seg.radius, 0.5 * seg.length, phi
                )
                tau = self.sim.torques(self.q, point, force * u, seg.body)
                e = probe.estimate(self.q, tau)
                results.append(
                    "no torque" if e is None else ("valley" if e.ambiguity == "valley" else "ok")
                )
            status.append(
                "ok" if "ok" in results else ("valley" if "valley" in results else "no torque")
            )
        self.observability = Observability(
            q=self.q.copy(), status=tuple(status), seconds=time.perf_counter() - t0
        )
        return self.observability

    def observability_stale(self) -> bool:
        """True when the configuration moved since the last probe."""
        return self.observability is None or not np.array_equal(self.observability.q, self.q)

    # ------------------------------------------------------------------ the update
    @property
    def current(self) -> Mode:
        """The mode that makes the next frame."""
        if self._moving is not None:
            return self._moving
        if self.replay_index is not None:
            return ReplayMode(self, self.replay_index)
        if self._log_on:
            return self.log
        return self._static

    @property
    def ignored(self) -> frozenset:
        """Control keys (:mod:`app.live.controls`) the current mode does not use."""
        return self.current.ignored

    @property
    def update_count(self) -> int:
        """Views made so far (the last view's ``update_id``)."""
        return self.pipeline.update_count

    @property
    def scenario(self) -> ObstacleScenario | None:
        """The obstacle scenario while it plays."""
        return None if self._moving is None else self._moving.scenario

    def update(self, now: float | None = None) -> View:
        """The view of the current mode's next frame at wall time ``now`` [s]
        (``time.perf_counter``; default: now), with the current settings.

        Never raises for bad state: an estimator or simulator error becomes an "ERROR"
        status with its message.
        """
        now = time.perf_counter() if now is None else now
        frame = self.current.frame(self.settings, now)
        if self._moving is not None:
            self.q = np.clip(frame.q, self.lower, self.upper)
        elif self._log_on:
            self.q = frame.q  # the logged pose, as logged (the estimate is made there)
        message, self.message = self.message, ""
        return self.pipeline.run(frame, self.settings, message)

    # ------------------------------------------------------------------ moving arm
    @property
    def moving(self) -> bool:
        """True while the obstacle scenario plays."""
        return self._moving is not None

    def start_moving(self, now: float | None = None) -> None:
        """Start the obstacle scenario (lwr7 only: its trajectory is made for that arm) at
        wall time ``now`` [s] (default: now). Tracking is switched on (the scenario shows
        it; unticking it makes every frame a fresh global estimate).

        Raises:
            SimError: the robot is not lwr7.
        """
        moving = MovingMode(self, time.perf_counter() if now is None else now)
        self.stop_log()
        self._moving = moving
        self.settings = replace(self.settings, tracking=True)
        self._q_static = self.q.copy()

    def stop_moving(self) -> None:
        """Stop the scenario; the static pose and contact come back."""
        if self._moving is not None and self._q_static is not None:
            self.q = self._q_static
        self._moving = None


    # ------------------------------------------------------------------ log replay
    @property
    def animating(self) -> bool:
        """True while frames change without input (the moving arm, a playing log)."""
        return self.moving or (self._log_on and self.log.playing)

    def _need_log(self) -> LogReplayMode:
        if self.log is None:
            raise ValueError("log replay: no log loaded (start the app with --log FILE "
                             "--robot ROBOT)")
        return self.log

    def start_log(self) -> None:
        """Show the log at its timeline position (the moving arm and the replay stop).

        Raises:
            ValueError: no log was given.
        """
        self._need_log()
        if self._log_on:
            return
        self.stop_moving()
        self.stop_replay()
        self._q_before_log = self.q.copy()
        self._log_on = True
        self.log.seek(self.log.index)  # tracking starts over

    def stop_log(self) -> None:
        """Leave the log replay (it pauses); the pose from before it comes back."""
        if not self._log_on:
            return
        self.log.play(False)
        if self._q_before_log is not None:
            self.q = self._q_before_log
        self._log_on, self._q_before_log = False, None

    def open_touch_log(self) -> None:
        """Replay the Franka touch shown (else the first) as a log: its rows, on the
        timeline, tared from its rest rows (:func:`app.live.logmode.franka_timeline`).

        Raises:
            ReplayUnavailable: not the Panda, or no data (see :meth:`replay_items`).
            LogError: the touch's rows cannot be read as a log.
        """
        self.replay_items()
        k = self.replay_index if self.replay_index is not None else 0
        timeline = franka_timeline(self.robot, k, self.replay_data)
        self.stop_log()
        self.log = LogReplayMode(self, timeline)
        self.start_log()

    def log_command(self, changes: dict) -> None:
        """The timeline's inputs: ``"log_seek"`` (a timeline position), ``"log_step"``
        (+-n samples; pauses), ``"log_play"`` (True: play, False: pause), ``"log_speed"``
        [x real time]. They start the log replay if another mode shows.

        Raises:
            ValueError: no log, or a value that is not a number.
        """
        log = self._need_log()
        self.start_log()
        if "log_speed" in changes:
            log.set_speed(_finite(changes["log_speed"], "log speed"))
        if "log_seek" in changes:
            log.seek(changes["log_seek"])
        if changes.get("log_step"):
            log.step(int(changes["log_step"]))
        if "log_play" in changes:
            log.play(bool(changes["log_play"]))

    # ------------------------------------------------------------------ Franka replay
    @property
    def replaying(self) -> bool:
        """True while the Franka replay shows a recorded touch."""
        return self.replay_index is not None

    @property
    def mode(self) -> str:
        """The current mode: "moving", "replay", "log" or "static" (see :data:`MODES`)."""
        if self.moving:
            return "moving"
        return "replay" if self.replaying else "log" if self._log_on else "static"

    def set_mode(self, mode: str) -> None:
        """Switch to a mode of :data:`MODES` (the pose of the static mode comes back when the
        moving arm or the replay stops).

        Raises:
            ValueError: an unknown mode, or one this robot / data cannot run (the message
                says why).
        """
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
        if mode == self.mode:
            return
        if mode == "log":
            if self.log is None and self._is_panda():
                self.open_touch_log()  # the Franka touches are logs too
            self.start_log()
            return
        self.stop_log()
        if mode == "replay":
            self.start_replay()
            return
        self.stop_replay()
        if mode == "moving":
            self.start_moving()
        else:
            self.stop_moving()

    def _is_panda(self) -> bool:
        return self.robot_path.resolve() == ROBOTS["panda"].resolve()

    def replay_items(self) -> list:
        """The recorded touches and their estimates (``app.franka.replay.replay_items`` on
        this session's robot), loaded once.

        Raises:
            ReplayUnavailable: the robot is not the Panda, or the data is missing or
                malformed (the message says where it was looked for).
        """
        if self._replay_items is not None:
            return self._replay_items
        if not self._is_panda():
            raise ReplayUnavailable(
                "Franka replay needs --robot panda: the touches were recorded on a Franka "
                f"Panda (this session runs {self.robot.name})"
            )
        if self._replay_error is not None:
            raise ReplayUnavailable(self._replay_error)
        from app.franka.data import FrankaDataError
        from app.franka.replay import replay_items

        try:
            self._replay_items = replay_items(self.robot, self.replay_data)
        except FrankaDataError as exc:
            self._replay_error = f"Franka replay unavailable: {exc}"
            raise ReplayUnavailable(self._replay_error) from exc
        if not self._replay_items:
            self._replay_items = None
            self._replay_error = "Franka replay unavailable: the data holds no touches"
            raise ReplayUnavailable(self._replay_error)
        return self._replay_items

    def replay_status(self) -> tuple[bool, str]:
        """(whether the replay can run, a line for the panel saying what it shows or why
        it is unavailable)."""
        try:
            items = self.replay_items()
        except ReplayUnavailable as exc:
            return False, str(exc)
        return True, (
            f"{len(items)} real touches on a Franka Panda (franka_contacts): the arm in the "
            "recorded pose, the measured Δτ (rest bias removed) as the measurement, no "
            "simulation and no added noise. Only the touched link is known: no true point "
            "or force."
        )

    def replay_labels(self) -> tuple[str, ...]:
        """The touches as the dropdown lists them, "link k: file (config c)" (empty when the
        replay is unavailable)."""
        try:
            items = self.replay_items()
        except ReplayUnavailable:
            return ()
        return tuple(
            f"link {it.touch.link}: {Path(it.touch.source_file).name} (config {it.touch.config})"
            for it in items
        )

    def start_replay(self, index: int | None = None) -> None:
        """Show recorded touch ``index`` (default: the one shown last, else the first); the
        moving arm stops.

        Raises:
            ReplayUnavailable: see :meth:`replay_items`.
        """
        if index is None:
            index = self.replay_index if self.replay_index is not None else 0
        self.select_touch(index)

    def select_touch(self, index) -> None:
        """Pose the arm at touch ``index``'s recorded q (the replay starts if it was off).

        Raises:
            ReplayUnavailable: see :meth:`replay_items`.
            ValueError: not an index of the list.
        """
        items = self.replay_items()
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise ValueError(f"touch: expected an index 0..{len(items) - 1}, got {index!r}")
        k = int(index)
        if not 0 <= k < len(items):
            raise ValueError(f"touch: expected an index 0..{len(items) - 1}, got {k}")
        if not self.replaying:
            if self.moving:
                self.stop_moving()
            self.stop_log()
            self._q_before_replay = self.q.copy()
        self.replay_index = k
        # The recorded pose as measured (the estimate was made there), not clamped.
        self.q = np.array(items[k].touch.q, dtype=float)

    def step_touch(self, delta: int) -> None:
        """Next (+1) or previous (-1) touch, wrapping around; starts the replay if it was off."""
        n = len(self.replay_items())
        if not self.replaying:
            self.start_replay(0 if delta >= 0 else n - 1)
            return
        self.select_touch((self.replay_index + int(delta)) % n)

    def stop_replay(self) -> None:
        """Leave the replay; the pose from before it comes back."""
        if self.replaying and self._q_before_replay is not None:
            self.q = self._q_before_replay
        self.replay_index = None
        self._q_before_replay = None


    def replay_info(self, index: int | None = None) -> ReplayInfo:
        """What the replay shows for touch ``index`` (default: the current one)."""
        from app.franka import estimates as fr

        items = self.replay_items()
        k = self.replay_index if index is None else int(index)
        item = items[k]
        segs = tuple(i for i, seg in enumerate(self.robot.segments) if seg.body == item.true_body)
        span = (
            (
                min(self.robot.segments[i].s_start for i in segs),
                max(self.robot.segments[i].s_end for i in segs),
            )
            if segs
            else (0.0, 0.0)
        )
        est = item.estimate
        return ReplayInfo(
            index=k,
            count=len(items),
            label=self.replay_labels()[k],
            true_link=int(item.touch.link),
            true_body=item.true_body,
            true_segments=segs,
            true_span=span,
            estimated_link=None if est is None else fr.link_of(est.body),
            note=item.note,
            source_file=item.touch.source_file,
        )

