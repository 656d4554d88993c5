"""The static mode: the contact (or two) the person sets at the pose they set, simulated by
MuJoCo, with the noise the settings ask for.

Static: contact (segment, t, phi, |F|, tilt) --snapping.contact_frame--> world point and
force --StaticSim.torques (MuJoCo mj_applyFT)--> tau_ext --add_noise(snr_db)--> tau. With
the second contact on, both are simulated and their torques summed (mj_applyFT is linear),
and the estimator runs with ``max_contacts=2`` (also when only the Two-contact estimator
setting is on); where the estimator refuses two (fewer than 7 joints, the cone model) the
switches are refused with its reason (:meth:`StaticMode.two_refusal`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from app.live import controls as C
from app.live.modes.base import (
    CONTACT_KEYS,
    POSE_KEYS,
    Frame,
    Mode,
    ModeContext,
    estimator_options,
    finite,
)
from app.live.records import ContactSpec, Settings
from app.sim import SimError, add_noise
from app.snapping import Snap, contact_frame, snap_to_cylinders, wrap_angle
from app.truth import radial_contact
from estimator import ContactEstimator, EstimatorError
from estimator.options import EstimatorOptions

__all__ = ["StaticMode", "refusal"]


def refusal(make) -> str:
    """The EstimatorError message of ``make()`` ("" when it succeeds)."""
    try:
        make()
    except EstimatorError as exc:
        return str(exc)
    return ""


class StaticMode(Mode):
    """The contact the person sets (:attr:`contact`, :attr:`second`) at the pose they set
    (:attr:`q`), simulated; its state stays while another mode shows."""

    name = "static"
    label = "Simulated contact"
    keys = CONTACT_KEYS | POSE_KEYS

    CONTACT_KEYS = (C.SEGMENT_KEY, C.T_FRACTION.key, C.PHI.key, C.MAGNITUDE.key, C.TILT.key)
    """The keys :meth:`set_contact` takes, in the order it applies them."""
    SECOND_KEYS = (C.SEGMENT2_KEY, C.T_FRACTION2.key, C.PHI2.key, C.MAGNITUDE2.key)
    """The keys :meth:`set_second` takes."""

    def __init__(self, ctx: ModeContext):
        super().__init__(ctx)
        robot = ctx.robot
        self.robot = robot
        self.lengths = np.array([seg.length for seg in robot.segments])
        """[m] (nseg,) Length of each segment."""
        self.radii = np.array([seg.radius for seg in robot.segments])
        """[m] (nseg,) Radius of each segment."""
        self.two_robot = refusal(lambda: ContactEstimator(robot, max_contacts=2))
        """Why this robot cannot have two contacts estimated ("" where it can)."""
        self.message = ""
        """A note of the last inputs (a value clamped); the session takes it."""
        self.reset()

    @property
    def q(self) -> np.ndarray:
        return self._q

    def reset(self) -> None:
        nseg = len(self.robot.segments)
        self._q = self.ctx.home.copy()
        self.contact = self.default_contact(nseg)
        self.second = self.default_second(nseg)
        """The second contact (simulated while :attr:`second_on`)."""
        self.second_on = False

    def default_contact(self, nseg: int) -> ContactSpec:
        k = min(nseg - 1, max(0, int(round(0.6 * (nseg - 1)))))
        phi = 0.0 if self.robot.is_planar else 0.6
        return ContactSpec(segment=k, t=0.5 * self.lengths[k], phi=phi, magnitude=20.0)

    def default_second(self, nseg: int) -> ContactSpec:
        k = nseg - 1  # the last link: with the default first one, a pair located noise-free
        phi = -math.pi if self.robot.is_planar else 1.5
        return ContactSpec(segment=k, t=0.5 * self.lengths[k], phi=phi, magnitude=15.0)

    # ------------------------------------------------------------------ two contacts
    def two_refusal(self, settings: Settings) -> str:
        """Why the two-contact estimator (``max_contacts=2``) cannot run on this robot with
        these settings, in the estimator's words; "" where it can."""
        if self.two_robot:
            return self.two_robot
        if settings.force_model == "normal":
            return ""
        return refusal(lambda: EstimatorOptions(max_contacts=2, force_model=settings.force_model))

    def wants_two(self, settings: Settings) -> bool:
        """Whether the estimator is asked for two contacts: the second contact is on, or the
        Two-contact estimator setting is."""
        return self.second_on or settings.two_contacts

    def set_second_on(self, on, settings: Settings) -> None:
        """Switch the second contact on or off.

        Raises:
            ValueError: switched on where the two-contact estimator cannot run (the
                message says why).
        """
        if not isinstance(on, (bool, np.bool_)):
            raise ValueError(f"second contact: expected true or false, got {on!r}")
        why = self.two_refusal(settings)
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

    # ------------------------------------------------------------------ pose
    def set_q(self, q) -> None:
        """Set the configuration [rad] (nq,), clamped to the joint limits."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q: expected {self.robot.nq} finite joint values, got {q!r}")
        lower, upper = self.ctx.lower, self.ctx.upper
        clamped = np.clip(q, lower, upper)
        if np.any(np.abs(clamped - q) > 1e-6):  # not for rounding of degrees at a limit
            self.message = "joint values clamped to the joint limits"
        self._q = clamped

    def set_joints(self, joints: dict) -> None:
        """Joint index -> angle [rad], checked, applied at once."""
        q = self._q.copy()
        for i, v in joints.items():
            if not 0 <= int(i) < self.robot.nq:
                raise ValueError(f"joint index: expected 0..{self.robot.nq - 1}, got {i}")
            q[int(i)] = finite(v, f"joint {self.ctx.joints[int(i)].name}")
        self.set_q(q)

    def random_pose(self) -> np.ndarray:
        """A configuration drawn uniformly within 80 % of each joint's range."""
        lower, upper = self.ctx.lower, self.ctx.upper
        mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
        self.set_q(mid + 0.8 * half * self.ctx.rng.uniform(-1, 1, self.robot.nq))
        return self._q

    # ------------------------------------------------------------------ the first contact
    def snap(self, point) -> Snap:
        """Where a world point lands on the arm's surface at the current configuration."""
        state = self.robot.backbone(self._q)
        return snap_to_cylinders(point, state.origin, state.R_world_segment, self.lengths,
                                 self.radii, planar=self.robot.is_planar,
                                 fallback_phi=self.contact.phi)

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
            c = replace(c, segment=k, t=min(c.t, self.lengths[k]))
        if t_fraction is not None:
            t = finite(t_fraction, "position along the link") * self.lengths[c.segment]
        if t is not None:
            c = replace(c, t=float(np.clip(finite(t, "t"), 0.0, self.lengths[c.segment])))
        if phi is not None:
            p = wrap_angle(finite(phi, "phi"))
            if self.robot.is_planar:  # a planar arm is pushed within its plane
                p = 0.0 if abs(p) < math.pi / 2 else -math.pi
            c = replace(c, phi=p)
        if magnitude is not None:
            m = finite(magnitude, "|F|")
            if not 0.0 <= m <= C.MAX_FORCE:
                self.message = f"|F| clamped to [0, {C.MAX_FORCE:g}] N (got {m:g})"
            c = replace(c, magnitude=float(np.clip(m, 0.0, C.MAX_FORCE)))
        if tilt is not None:
            c = replace(c, tilt=float(np.clip(finite(tilt, "tilt"), -math.pi / 2, math.pi / 2)))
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
        state = self.robot.backbone(self._q)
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
        limit = math.radians(C.TILT_LIMIT_DEG)
        if abs(tilt) > limit:
            self.message = (f"force direction clamped to {C.TILT_LIMIT_DEG:g} deg off the normal "
                            f"(got {math.degrees(tilt):.0f} deg: that would pull the link)")
            tilt = math.copysign(limit, tilt)
        self.contact = replace(c, tilt=float(tilt))
        return self.contact.tilt

    def random_contact(self) -> ContactSpec:
        """A contact anywhere on the arm (segment chosen in proportion to its length)."""
        rng = self.ctx.rng
        w = self.lengths / self.lengths.sum()
        k = int(rng.choice(len(w), p=w))
        t = float(rng.uniform(0.1, 0.9) * self.lengths[k])
        if self.robot.is_planar:
            phi = float(rng.choice([0.0, -math.pi]))
        else:
            phi = float(rng.uniform(-math.pi, math.pi))
        mag = float(rng.uniform(5.0, 40.0))
        self.contact = ContactSpec(segment=k, t=t, phi=phi, magnitude=mag, tilt=0.0)
        return self.contact

    # ------------------------------------------------------------------ inputs
    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """The pose (random pose, joints) and the contacts (the first: drag, turn, fields,
        random; the second: on / off, drag, fields), in that order."""
        problems: list[str] = []

        def attempt(fn, *args, **kwargs):
            try:
                fn(*args, **kwargs)
            except (TypeError, ValueError, SimError, EstimatorError) as exc:
                problems.append(str(exc))

        if changes.get(C.RANDOM_POSE.key):
            attempt(self.random_pose)
        joints = {k[1]: v for k, v in changes.items()
                  if isinstance(k, tuple) and k[0] == C.JOINT_KEY}
        if joints:
            attempt(self.set_joints, joints)
        if C.DRAG_KEY in changes:
            attempt(self.drag_contact, changes[C.DRAG_KEY])
        if C.TURN_KEY in changes:
            attempt(self.turn_force, changes[C.TURN_KEY])
        contact = {k: changes[k] for k in self.CONTACT_KEYS if k in changes}
        if contact:
            attempt(self.set_contact, **contact)
        if changes.get(C.RANDOM.key):
            attempt(self.random_contact)
        if C.SECOND_ON.key in changes:
            attempt(self.set_second_on, changes[C.SECOND_ON.key], settings)
        if C.DRAG2_KEY in changes:
            attempt(self.drag_second, changes[C.DRAG2_KEY])
        second = {k: changes[k] for k in self.SECOND_KEYS if k in changes}
        if second:
            attempt(self.set_second, **second)
        return problems

    # ------------------------------------------------------------------ the frame
    def frame(self, settings: Settings, now: float) -> Frame:
        ctx, robot = self.ctx, self.robot
        t0 = time.perf_counter()
        q = self._q.copy()
        second = self.second if self.second_on else None
        truths, error = [], ""
        try:  # MuJoCo poses the cylinders and gives the torques (mj_applyFT: linear, summed)
            for c in (self.contact,) if second is None else (self.contact, second):
                truths.append(radial_contact(ctx.sim, robot, q, c.segment, c.t, c.phi,
                                             c.magnitude, tilt=c.tilt))
        except (SimError, ValueError) as exc:
            truths, error = [], str(exc)
        tau_true = sum((tr.tau for tr in truths), np.zeros(robot.nv))
        timings = {"sim": time.perf_counter() - t0}
        tau, sigma = tau_true.copy(), 0.0
        if settings.noise_on and truths:
            tau, sigma = add_noise(tau_true, snr_db=settings.snr_db, rng=ctx.rng)
        note = self.two_refusal(settings)
        extra = {"max_contacts": 2} if self.wants_two(settings) and not note else {}
        return Frame(
            mode=self.name, q=q, tau_true=tau_true, tau=tau, sigma=float(sigma),
            noise_on=settings.noise_on, options=estimator_options(settings, float(sigma), **extra),
            time=now - ctx.t0, truth=truths[0] if truths else None, contact=self.contact,
            error=error, timings=timings, truths=tuple(truths), second=second, two_note=note,
        )
