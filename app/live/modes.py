"""The three things a session can show, behind one small protocol.

A :class:`Mode` produces the measurement of one frame (:class:`Frame`: the pose, the
measured joint torques, the truth when there is one, the time and the estimator options
that fit that measurement) from the current :class:`~app.live.records.Settings`; it does not
estimate. :class:`app.live.pipeline.Pipeline` turns every mode's frames into views the same way.

- :class:`StaticMode`: the contact the person sets, simulated by MuJoCo (noise added).
- :class:`MovingMode`: the obstacle scenario plays; the momentum observer's output (plus
  the noise the settings ask for) is the measurement.
- :class:`ReplayMode`: a recorded Franka touch; the estimate was made by
  ``app.franka.replay.replay_items``, so the estimator settings do not apply.
- :class:`app.live.logmode.LogReplayMode`: any log the analysis reads (``--log FILE``),
  sample by sample on a timeline, tared as ``torque-contact analyze`` tares it.

Each mode names the controls it ignores (:attr:`Mode.ignored`, keys of
:mod:`app.live.controls`): the session drops those inputs and the panel disables them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from app.live import controls as C
from app.live.records import (
    MOVING_MIN_TORQUE,
    MOVING_NOISE_STD,
    ContactSpec,
    LogInfo,
    ReplayInfo,
    Settings,
)
from app.sim import ObstacleScenario, SimError, Step, add_noise
from app.sim.observed import momentum_observer
from app.truth import Truth, from_world, radial_contact
from estimator import ContactEstimate
from estimator.options import EstimatorOptions

__all__ = [
    "CONTACT_KEYS",
    "IGNORABLE",
    "SETTINGS_KEYS",
    "Frame",
    "Mode",
    "MovingMode",
    "ReplayMode",
    "StaticMode",
    "ignores",
]

CONTACT_KEYS = frozenset(
    c.key for c in (C.MAGNITUDE, C.PHI, C.TILT, C.T_FRACTION, C.RANDOM, C.SECOND_ON,
                    C.MAGNITUDE2, C.PHI2, C.T_FRACTION2)
) | {C.SEGMENT_KEY, C.DRAG_KEY, C.TURN_KEY, C.SEGMENT2_KEY, C.DRAG2_KEY}
"""Inputs that set the contacts (sliders, the gizmos' drags, the arrow's turn, the second
contact's switch and controls)."""
POSE_KEYS = frozenset({C.JOINT_KEY, C.RANDOM_POSE.key})
"""Inputs that set the pose (every ``("joint", i)`` slider and the random pose)."""
SETTINGS_KEYS = frozenset(
    c.key for c in (C.METHOD, C.FORCE_MODEL, C.BUDGET, C.TRACKING, C.NOISE_ON, C.SNR,
                    C.TWO_CONTACTS)
)
"""The estimator and noise settings a recorded touch does not use (Landscape still does)."""
IGNORABLE = CONTACT_KEYS | POSE_KEYS | SETTINGS_KEYS
"""Every key some mode ignores (the panel enables them again in a mode that uses them)."""


def ignores(ignored: frozenset, key) -> bool:
    """Whether an input ``key`` (``("joint", i)`` counts as :data:`app.live.controls.JOINT_KEY`) is
    one of ``ignored``."""
    if isinstance(key, tuple):
        key = key[0]
    return key in ignored


@dataclass(frozen=True)
class Frame:
    """The measurement of one frame, as a mode produced it."""

    mode: str
    """The mode's name (one of :data:`app.live.records.MODES`)."""
    q: np.ndarray
    """[rad] (nq,) Configuration."""
    tau_true: np.ndarray
    """[N m] (nv,) Noise-free external torques (replay: the measurement itself)."""
    tau: np.ndarray
    """[N m] (nv,) What the estimator gets."""
    sigma: float
    """[N m] Standard deviation of the noise on each component of ``tau`` (what the
    estimator is told; 0: noise-free)."""
    noise_on: bool
    """Whether noise was asked for (sigma may still be 0: SNR noise of a zero torque)."""
    options: EstimatorOptions
    """The estimator that fits this measurement (the pipeline takes it from its cache)."""
    time: float
    """[s] Time of the frame (scenario time in the moving mode, session time otherwise):
    the x of the errors-over-time plot."""
    truth: Truth | None = None
    """The simulated contact (None: none, or unknown as in the replay)."""
    contact: ContactSpec | None = None
    """The contact in link coordinates (static mode only)."""
    sim_time: float | None = None
    """[s] Scenario time (moving mode only)."""
    obstacle: tuple[float, float, float, float] | None = None
    """(x, y, radius, height) [m] of the post (moving mode only)."""
    restart: bool = False
    """Tracking starts over with this frame (the scenario started or looped)."""
    recorded: bool = False
    """The estimate was made already (replay): :attr:`estimate` is the answer."""
    estimate: ContactEstimate | None = None
    """The recorded estimate when :attr:`recorded` (None: it found no contact)."""
    replay: ReplayInfo | None = None
    """The recorded touch (replay mode only)."""
    log: LogInfo | None = None
    """Where the log replay stands (log mode only)."""
    error: str = ""
    """Why the simulation failed (the view then says ERROR)."""
    timings: dict[str, float] = field(default_factory=dict)
    """[s] Time of the mode's stages (sim)."""
    truths: tuple[Truth, ...] = ()
    """Every simulated contact (static mode: the first is ``truth``, the second contact's
    follows while it is on)."""
    second: ContactSpec | None = None
    """The second contact in link coordinates (static mode, while it is on)."""
    two_note: str = ""
    """Why the two-contact estimator cannot run with these settings ("" where it can)."""


class Mode(Protocol):
    """What a session can show: it measures one frame from the settings."""

    name: str
    """One of :data:`app.live.records.MODES`."""
    ignored: frozenset
    """Control keys (:mod:`app.live.controls`) this mode does not use."""

    def frame(self, settings: Settings, now: float) -> Frame:
        """The measurement at wall time ``now`` [s] (``time.perf_counter``)."""
        ...


def estimator_options(settings: Settings, sigma: float, **extra) -> EstimatorOptions:
    """The live estimator's options for these settings and this noise level [N m]."""
    return EstimatorOptions(
        method=settings.method,
        direct_maxeval=settings.direct_maxeval,
        force_model=settings.force_model,
        noise_std=sigma,
        keep_samples=True,
        **extra,
    )


class StaticMode:
    """The contact the person sets (``session.contact`` at ``session.q``), simulated."""

    name = "static"
    ignored = frozenset()

    def __init__(self, session):
        self.session = session

    def frame(self, settings: Settings, now: float) -> Frame:
        s = self.session
        t0 = time.perf_counter()
        q = s.q.copy()
        second = s.second if s.second_on else None
        truths, error = [], ""
        try:  # MuJoCo poses the cylinders and gives the torques (mj_applyFT: linear, summed)
            for c in (s.contact,) if second is None else (s.contact, second):
                truths.append(radial_contact(s.sim, s.robot, q, c.segment, c.t, c.phi,
                                             c.magnitude, tilt=c.tilt))
        except (SimError, ValueError) as exc:
            truths, error = [], str(exc)
        tau_true = sum((tr.tau for tr in truths), np.zeros(s.robot.nv))
        timings = {"sim": time.perf_counter() - t0}
        tau, sigma = tau_true.copy(), 0.0
        if settings.noise_on and truths:
            tau, sigma = add_noise(tau_true, snr_db=settings.snr_db, rng=s.rng)
        note = s.two_refusal(settings)
        extra = {"max_contacts": 2} if s.wants_two(settings) and not note else {}
        return Frame(
            mode=self.name, q=q, tau_true=tau_true, tau=tau, sigma=float(sigma),
            noise_on=settings.noise_on, options=estimator_options(settings, float(sigma), **extra),
            time=now - s.t0, truth=truths[0] if truths else None, contact=s.contact,
            error=error, timings=timings, truths=tuple(truths), second=second, two_note=note,
        )


class MovingMode:
    """The obstacle scenario (lwr7), stepped up to wall time x ``speed``.

    The measurement is the momentum observer's output, plus the sensor noise the settings
    ask for; the estimator is told both (sigma = hypot(observer residual, added noise)).

    Raises:
        SimError: the robot is not lwr7 (on construction).
    """

    name = "moving"
    ignored = CONTACT_KEYS | POSE_KEYS

    def __init__(self, session, now: float):
        self.session = session  # its moving_speed and moving_loop, its rng
        self.scenario = ObstacleScenario(session.robot_path,
                                         observer=momentum_observer(session.robot))
        self.clock = now
        """[s] Wall time matching scenario time 0."""
        self._last: Step | None = None

    def _advance(self, now: float, max_steps: int) -> tuple[Step, bool]:
        """Step up to ``now``; at most ``max_steps`` physics steps (a slow frame falls
        behind real time instead of piling up work). Returns (last step, restarted)."""
        sc, speed = self.scenario, self.session.moving_speed
        restart = self._last is None
        target = (now - self.clock) * speed
        if target >= sc.duration:
            if self.session.moving_loop:
                sc.reset()
                self._last, restart, self.clock, target = None, True, now, 0.0
            else:
                target = sc.duration
        n, step = 0, self._last
        while (step is None or sc.time < target) and n < max_steps and sc.time < sc.duration:
            step = sc.step()
            n += 1
        if n == max_steps:  # fell behind: let the clock slip rather than pile up
            self.clock = now - sc.time / max(speed, 1e-9)
        self._last = step
        return step, restart

    def frame(self, settings: Settings, now: float, max_steps: int = 500) -> Frame:
        s, robot = self.session, self.session.robot
        t0 = time.perf_counter()
        step, restart = self._advance(now, max_steps)
        q = np.array(step.q)
        truth = None
        if step.in_contact and step.contact_body in {g.body for g in robot.segments}:
            truth = from_world(robot, q, step.contact_body, step.contact_point,
                               step.contact_force)
        observed = np.array(step.tau_ext_observed)
        tau, added = observed, 0.0
        if settings.noise_on:
            tau, added = add_noise(observed, snr_db=settings.snr_db, rng=s.rng)
        sigma = math.hypot(MOVING_NOISE_STD, float(added))
        post = self.scenario.post
        return Frame(
            mode=self.name, q=q, tau_true=np.array(step.tau_ext_true), tau=tau, sigma=sigma,
            noise_on=True,  # the observer's own error, at least
            options=estimator_options(settings, sigma, min_torque=MOVING_MIN_TORQUE),
            time=step.t, truth=truth, sim_time=step.t,
            obstacle=(post.x, post.y, post.radius, post.height), restart=restart,
            timings={"sim": time.perf_counter() - t0},
        )


class ReplayMode:
    """A recorded Franka touch: pose ``touch.q``, measurement ``touch.delta_tau_mean`` (no
    simulation, no noise added) and the estimate ``replay_items`` made of it."""

    name = "replay"
    ignored = CONTACT_KEYS | POSE_KEYS | SETTINGS_KEYS

    def __init__(self, session, index: int):
        self.session = session
        self.index = index

    def frame(self, settings: Settings, now: float) -> Frame:
        from app.franka.estimates import replay_estimator_options, rest_noise_of_mean

        s = self.session
        item = s.replay_items()[self.index]
        touch = item.touch
        tau = np.array(touch.delta_tau_mean, dtype=float)
        sigma = float(rest_noise_of_mean(touch))
        return Frame(
            mode=self.name, q=np.array(touch.q, dtype=float), tau_true=tau.copy(), tau=tau,
            sigma=sigma, noise_on=True,  # the sensors' own noise, measured at rest
            options=replay_estimator_options(sigma), time=now - s.t0, recorded=True,
            estimate=item.estimate, replay=s.replay_info(self.index),
        )
