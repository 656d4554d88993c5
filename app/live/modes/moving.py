"""The moving-arm mode: the robot's obstacle scenario (:attr:`app.robots.RobotProfile.moving`)
plays in real time; the momentum observer's output, plus the noise the settings ask for, is
the measurement."""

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
from app.live.records import MOVING_MIN_TORQUE, MOVING_NOISE_STD, Settings
from app.robots import PROFILES
from app.sim import ObstacleScenario, SimError, Step, add_noise
from app.sim.observed import momentum_observer
from app.truth import from_world

__all__ = ["MovingMode"]


class MovingMode(Mode):
    """The obstacle scenario, stepped up to wall time x :attr:`speed`.

    The measurement is the momentum observer's output, plus the sensor noise the settings
    ask for; the estimator is told both (sigma = hypot(observer residual, added noise)).
    Each :meth:`enter` starts the scenario over; :attr:`speed` and :attr:`loop` stay.
    """

    name = "moving"
    label = "Moving arm"
    ignored = CONTACT_KEYS | POSE_KEYS
    keys = frozenset({C.SPEED.key, C.LOOP.key})
    started_event = "moving_started"
    stopped_event = "moving_stopped"

    def __init__(self, ctx: ModeContext):
        super().__init__(ctx)
        self.speed = 1.0
        """[x real time] Speed of the moving arm, in :data:`app.live.controls.SPEED_RANGE`."""
        self.loop = True
        self.scenario: ObstacleScenario | None = None
        """The scenario while it plays (None before the first :meth:`enter`)."""
        self.clock = 0.0
        """[s] Wall time matching scenario time 0."""
        self._last: Step | None = None
        self._q = ctx.home.copy()

    @property
    def q(self) -> np.ndarray:
        return self._q

    @property
    def animating(self) -> bool:
        return self.active

    def unavailable(self) -> str:
        p = self.ctx.profile
        if p is not None and p.moving is not None:
            return ""
        where = " and ".join(n for n, q in PROFILES.items() if q.moving is not None)
        why = p.no_moving if p is not None else f"{self.ctx.robot_path.name} has no scenario"
        return f"moving arm: it runs on {where} (--robot); not here: {why}"

    def enter(self, now: float, settings: Settings) -> Settings:
        """Start the scenario at wall time ``now``; tracking is switched on (the scenario
        shows it; unticking it makes every frame a fresh global estimate).

        Raises:
            SimError: the robot has no scenario (the message says why).
        """
        why = self.unavailable()
        if why:
            raise SimError(why)
        self.scenario = ObstacleScenario(self.ctx.robot_path,
                                         observer=momentum_observer(self.ctx.robot))
        self.clock, self._last = now, None
        return replace(settings, tracking=True)

    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """Speed [x real time] (clamped to its range) and loop."""
        problems = []
        if C.SPEED.key in changes:
            try:
                v = finite(changes[C.SPEED.key], "speed")
                self.speed = float(np.clip(v, *C.SPEED_RANGE))
            except ValueError as exc:
                problems.append(str(exc))
        if C.LOOP.key in changes:
            self.loop = bool(changes[C.LOOP.key])
        return problems

    def _advance(self, now: float, max_steps: int) -> tuple[Step, bool]:
        """Step up to ``now``; at most ``max_steps`` physics steps (a slow frame falls
        behind real time instead of piling up work). Returns (last step, restarted)."""
        sc, speed = self.scenario, self.speed
        restart = self._last is None
        target = (now - self.clock) * speed
        if target >= sc.duration:
            if self.loop:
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
        robot = self.ctx.robot
        t0 = time.perf_counter()
        step, restart = self._advance(now, max_steps)
        q = np.array(step.q)
        self._q = np.clip(q, self.ctx.lower, self.ctx.upper)
        truth = None
        if step.in_contact and step.contact_body in {g.body for g in robot.segments}:
            truth = from_world(robot, q, step.contact_body, step.contact_point,
                               step.contact_force)
        observed = np.array(step.tau_ext_observed)
        tau, added = observed, 0.0
        if settings.noise_on:
            tau, added = add_noise(observed, snr_db=settings.snr_db, rng=self.ctx.rng)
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
