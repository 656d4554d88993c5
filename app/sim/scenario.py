r"""The obstacle scenario: an arm on a smooth trajectory under computed-torque control,
touching a fixed post (see :mod:`app.sim`; each bundled robot's trajectory and post are its
profile's, :data:`app.robots.PROFILES`)."""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from app.robots import PROFILES, profile_of, resolve_robot

from .static import SimError, _gains, _readonly, _route_mujoco_warnings


class MinJerkTrajectory:
    r"""Joint waypoints joined by minimum-jerk (quintic) pieces.

    Between waypoints k and k+1, with ``x = (t - t_k) / (t_{k+1} - t_k)``:
    ``q(t) = q_k + (q_{k+1} - q_k) (10 x^3 - 15 x^4 + 6 x^5)``: zero velocity and
    acceleration at every waypoint, continuous acceleration. Before the first time and
    after the last the trajectory holds.

    Args:
        times: [s] (K,) strictly increasing, K >= 2.
        waypoints: [rad] (K, nq).
    """

    def __init__(self, times, waypoints):
        times = np.asarray(times, dtype=float)
        waypoints = np.asarray(waypoints, dtype=float)
        if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
            raise SimError(f"times: expected >= 2 strictly increasing times [s], got {times}")
        if waypoints.ndim != 2 or waypoints.shape[0] != times.size:
            raise SimError(
                f"waypoints: expected shape ({times.size}, nq), got {waypoints.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(waypoints))):
            raise SimError("times/waypoints: expected finite values, got NaN/inf")
        self.times = _readonly(times)  # [s] (K,)
        self.waypoints = _readonly(waypoints)  # [rad] (K, nq)

    @property
    def duration(self) -> float:
        """[s] Time of the last waypoint."""
        return float(self.times[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired ``(q [rad], qd [rad/s], qdd [rad/s^2])``, each (nq,), at time t [s]."""
        T, W = self.times, self.waypoints
        if t <= T[0]:
            return W[0].copy(), np.zeros(W.shape[1]), np.zeros(W.shape[1])
        if t >= T[-1]:
            return W[-1].copy(), np.zeros(W.shape[1]), np.zeros(W.shape[1])
        k = int(np.searchsorted(T, t, side="right") - 1)
        dt = T[k + 1] - T[k]
        x = (t - T[k]) / dt
        s = x**3 * (10 - 15 * x + 6 * x**2)
        sd = 30 * x**2 * (1 - x) ** 2 / dt
        sdd = 60 * x * (1 - 3 * x + 2 * x**2) / dt**2
        dq = W[k + 1] - W[k]
        return W[k] + s * dq, sd * dq, sdd * dq


# ---------------------------------------------------------------------------- scenario records
@dataclass(frozen=True)
class Post:
    """A fixed vertical cylinder standing on the floor (the obstacle)."""

    x: float
    """[m] Axis position, world x."""
    y: float
    """[m] Axis position, world y."""
    radius: float
    """[m] Cylinder radius."""
    height: float
    """[m] Height; the post spans z in [0, height]."""
    solref: tuple[float, float] = (0.02, 1.0)
    """MuJoCo contact solref (time constant [s], damping ratio); the post's geom has
    priority 1, so its solref/solimp set the contact's softness."""
    solimp: tuple[float, float, float] = (0.5, 0.9, 0.005)
    """MuJoCo contact solimp (dmin, dmax, width [m]). Softer than MuJoCo's default
    (0.9, 0.95, 0.001): with that the contact is so stiff (penetration ~1e-5 m) that an arm
    sliding along the post loses and regains it every few milliseconds."""

    def __post_init__(self):
        for name in ("x", "y", "radius", "height"):
            value = getattr(self, name)
            if not (isinstance(value, numbers.Real) and math.isfinite(value)):
                raise SimError(f"Post.{name}: expected a finite number [m], got {value!r}")
        if not (self.radius > 0 and self.height > 0):
            raise SimError(
                f"Post: expected radius > 0 and height > 0 [m], got radius={self.radius}, "
                f"height={self.height}"
            )

    @property
    def pos(self) -> np.ndarray:
        """[m] (3,) Centre of the cylinder, world frame."""
        return np.array([self.x, self.y, 0.5 * self.height])


@dataclass(frozen=True)
class Contact:
    """One contact between the obstacle and the robot, as MuJoCo resolved it."""

    body: str
    """MJCF name of the robot body touched."""
    geom: str
    """MJCF name of the robot geom touched."""
    point: np.ndarray
    """[m] (3,) Contact point, world frame (MuJoCo's: midway through the penetration)."""
    force: np.ndarray
    """[N] (3,) Force the obstacle applies to the robot, world frame."""
    tau: np.ndarray
    """[N m] (nv,) Its joint torques ``J^T F`` (mj_applyFT at ``point`` on ``body``)."""


@dataclass(frozen=True)
class Step:
    """One control step of :class:`ObstacleScenario`: measurements and ground truth.

    All quantities are taken at the state at time ``t``, before that step's integration:
    the motor torques are the ones applied during [t, t + dt].
    """

    t: float
    """[s] Simulation time."""
    q: np.ndarray
    """[rad] (nq,) Joint positions (measured)."""
    qd: np.ndarray
    """[rad/s] (nv,) Joint velocities (measured)."""
    tau_motor: np.ndarray
    """[N m] (nv,) Actuator torques actually applied (``d.qfrc_actuator``, after limits)."""
    tau_ext_observed: np.ndarray | None
    """[N m] (nv,) The observer's estimate of tau_ext from (q, qd, tau_motor); None when
    the scenario runs without an observer."""
    tau_ext_true: np.ndarray
    """[N m] (nv,) Ground truth: sum over contacts of ``J^T F`` (mj_applyFT)."""
    in_contact: bool
    """Ground truth: the obstacle pushes on the robot (some normal force > 0)."""
    contact_body: str | None
    """MJCF body of the strongest contact, None without contact."""
    contact_point: np.ndarray | None
    """[m] (3,) Point of the strongest contact, world frame; None without contact."""
    contact_force: np.ndarray | None
    """[N] (3,) Force on the robot at the strongest contact, world frame; None without."""
    q_desired: np.ndarray
    """[rad] (nq,) The trajectory's set point."""
    contacts: tuple[Contact, ...] = field(default=())
    """Every contact with force > 0 (usually one; two while crossing between links)."""


@dataclass(frozen=True)
class RunStats:
    """Timing of one :meth:`ObstacleScenario.run`."""

    steps: int
    """Control steps simulated."""
    sim_time: float
    """[s] Simulated time."""
    wall_time: float
    """[s] Wall-clock time spent."""

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf


def contact_intervals(steps: Sequence[Step]) -> list[tuple[float, float]]:
    """[s] ``(t_onset, t_release)`` of each run of consecutive in-contact steps.

    ``t_release`` is the time of the first step without contact after the run (or the
    last step's time if the run lasts to the end).
    """
    out, start = [], None
    for st in steps:
        if st.in_contact and start is None:
            start = st.t
        elif not st.in_contact and start is not None:
            out.append((start, st.t))
            start = None
    if start is not None:
        out.append((start, steps[-1].t))
    return out


# ---------------------------------------------------------------------------- scenario
# Each bundled robot's scene (trajectory and post) is its profile's (app.robots.PROFILES);
# lwr7's is the default.
_LWR7 = PROFILES["lwr7"].moving
DEFAULT_POST = Post(*_LWR7.post)
DEFAULT_TIMES = _LWR7.times  # [s]
DEFAULT_WAYPOINTS = _LWR7.waypoints  # [rad] A1..A7 at DEFAULT_TIMES
DEFAULT_KP = 60.0  # [1/s^2] computed-torque stiffness: omega_n = 7.7 rad/s, every joint
DEFAULT_OBSERVER_GAIN = 100.0  # [1/s] observer bandwidth; settles (e^-5) in 5/K = 0.05 s


class Observer(Protocol):
    """What :class:`ObstacleScenario` feeds every control step (e.g. the estimator's
    ``MomentumObserver``)."""

    def reset(self) -> None:
        """Forget the past (the scenario starts over)."""
        ...

    def update(self, q: np.ndarray, qd: np.ndarray, tau_motor: np.ndarray) -> np.ndarray:
        """[N m] (nv,) tau_ext estimated from [rad] (nq,), [rad/s] (nv,), [N m] (nv,)."""
        ...
OBSTACLE_GEOM = "obstacle"  # MJCF name of the post's geom in the scene


class ObstacleScenario:
    r"""An arm moving along a joint trajectory into a fixed post (lwr7, panda: twice).

    Scene: the robot's MJCF (loaded with ``mujoco.MjSpec``) plus one vertical cylinder
    geom on the world body, ``contype=0 conaffinity=1 condim=1`` and frictionless, so only
    the arm's geoms (``contype=1``) touch it and only with normal forces.

    Controller: computed torque on MuJoCo's own dynamics,

        tau_motor = M(q) (qdd_d + Kp (q_d - q) + Kd (qd_d - qd)) + b(q, qd)

    with M from ``mj_fullM`` and ``b = C qd + g`` from ``qfrc_bias``, both at the measured
    state (after ``mj_step1``). In free motion every joint's error obeys
    ``e'' + Kd e' + Kp e = 0``. In contact ``M (e'' + Kd e' + Kp e) = -tau_ext``, so the arm
    settles where ``M Kp e = -tau_ext``: it yields with the stiffness ``M Kp`` (moderate:
    Kp = 60 1/s^2), and the contact force is set by how far the set point reaches into the
    post. ``Kd = 2 sqrt(Kp)`` (critical damping) unless given. (A plain diagonal joint PD is
    unstable here at dt = 1 ms: the wrist's tiny inertias make ``M^-1 Kd`` too fast for
    the explicit integrator.) The actuators clip the torque at the model's
    ``actuatorfrcrange``; ``tau_motor`` is what was applied (``d.qfrc_actuator``).

    Each control step is one physics step: ``mj_step1`` (positions, velocities, M, bias,
    collisions), the controller, ``mj_step2`` (forces, integration). The observer is fed
    (q, qd, tau_motor) only; ``tau_ext_true`` is rebuilt from the contacts with
    ``mj_applyFT``, never read from MuJoCo's constraint forces.

    Args:
        robot: robot name or MJCF path (a bundled robot's profile gives the default
            trajectory and post: lwr7's, :data:`DEFAULT_TIMES` / :data:`DEFAULT_WAYPOINTS` /
            :data:`DEFAULT_POST`, or the Panda's).
        post: the obstacle; default: the profile's (another robot: :data:`DEFAULT_POST`).
        trajectory: the set points; default: the profile's (another robot must give one).
        kp: [1/s^2] (nv,) or scalar, the computed-torque position gain.
        kd: [1/s] (nv,) or scalar, the velocity gain; None: ``2 sqrt(kp)`` (critical).
        observer: makes the observer for the control timestep [s] it is called with
            (:func:`app.sim.observed.momentum_observer`); None: none (``tau_ext_observed`` None).
        duration: [s] default length of :meth:`run`; None: trajectory end + 0.5 s.
    """

    def __init__(
        self,
        robot: str | Path = "lwr7",
        post: Post | None = None,
        trajectory: MinJerkTrajectory | None = None,
        kp=DEFAULT_KP,
        kd=None,
        observer: Callable[[float], Observer] | None = None,
        duration: float | None = None,
    ):
        _route_mujoco_warnings()
        self.robot_path = resolve_robot(robot)
        profile = profile_of(self.robot_path)
        moving = None if profile is None else profile.moving
        if post is None:
            post = Post(*moving.post) if moving is not None else DEFAULT_POST
        self.post = post
        spec = mujoco.MjSpec.from_file(str(self.robot_path))
        geom = spec.worldbody.add_geom()
        geom.name = OBSTACLE_GEOM
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = [post.radius, 0.5 * post.height, 0.0]
        geom.pos = post.pos
        geom.contype = 0
        geom.conaffinity = 1
        geom.condim = 1
        geom.friction = [0.0, 0.0, 0.0]
        geom.rgba = [0.55, 0.55, 0.6, 1.0]
        geom.priority = 1  # the post's solref/solimp decide, not a mix with the arm's
        geom.solref = list(post.solref)
        geom.solimp = list(post.solimp) + [0.5, 2.0]  # midpoint, power: MuJoCo defaults
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.nq, self.nv = int(m.nq), int(m.nv)
        if m.nu != m.nv or np.any(m.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT):
            raise SimError(
                f"{self.robot_path}: expected one joint motor per degree of freedom, got "
                f"nu={m.nu} actuators for nv={m.nv}"
            )
        if np.any(m.actuator_gear[:, 0] != 1.0):
            raise SimError(f"{self.robot_path}: expected motors with gear 1 (ctrl = torque)")
        # ctrl index -> dof index, so ctrl can be written from dof-ordered torques.
        self._ctrl_dof = m.jnt_dofadr[m.actuator_trnid[:, 0]].copy()
        self.timestep = float(m.opt.timestep)  # [s]
        self.obstacle_geom_id = int(m.geom(OBSTACLE_GEOM).id)
        if trajectory is None:
            if moving is None:
                why = profile.no_moving if profile is not None else "not a bundled robot"
                raise SimError(f"trajectory: {self.robot_path.name} has no default moving-arm "
                               f"scenario ({why}); give a trajectory")
            trajectory = MinJerkTrajectory(moving.times, moving.waypoints)
        if trajectory.waypoints.shape[1] != self.nq:
            raise SimError(
                f"trajectory: expected waypoints of {self.nq} joints, got "
                f"{trajectory.waypoints.shape[1]}"
            )
        self.trajectory = trajectory
        self.kp = _gains("kp", kp, self.nv)  # [1/s^2] (nv,)
        self.kd = _gains("kd", 2.0 * np.sqrt(self.kp) if kd is None else kd, self.nv)  # [1/s]
        self.observer: Observer | None = None if observer is None else observer(self.timestep)
        self.duration = float(duration) if duration is not None else trajectory.duration + 0.5
        self._M = np.zeros((self.nv, self.nv))  # [kg m^2] (nv, nv) scratch
        self._force6 = np.zeros(6)  # scratch for mj_contactForce
        self.last_run: RunStats | None = None
        self.reset()

    # -------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to t = 0 at the trajectory's start, at rest; the observer restarts."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.trajectory(0.0)[0]
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        if self.observer is not None:
            self.observer.reset()

    @property
    def time(self) -> float:
        """[s] Current simulation time."""
        return float(self.data.time)

    def warnings_count(self) -> int:
        """How many MuJoCo warnings this simulation has raised (0 when all is well)."""
        return int(sum(w.number for w in self.data.warning))

    # -------------------------------------------------------------- one step
    def _contacts(self) -> tuple[Contact, ...]:
        m, d = self.model, self.data
        out = []
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == self.obstacle_geom_id:
                robot_geom, sign = c.geom2, 1.0
            elif c.geom2 == self.obstacle_geom_id:
                robot_geom, sign = c.geom1, -1.0
            else:
                continue
            if c.exclude or c.efc_address < 0:  # listed (inside a margin) but inactive
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            if self._force6[0] <= 0.0:
                continue
            # The force in the contact frame (rows of c.frame: normal, tangents) acts on
            # geom2 along +normal (the normal points from geom1 to geom2): the obstacle
            # pushes the robot away from itself.
            force = sign * (c.frame.reshape(3, 3).T @ self._force6[:3])  # [N] (3,) on robot
            body = int(m.geom_bodyid[robot_geom])
            tau = np.zeros(self.nv)  # [N m] (nv,)
            mujoco.mj_applyFT(m, d, force, np.zeros(3), c.pos, body, tau)
            out.append(
                Contact(
                    body=m.body(body).name,
                    geom=m.geom(robot_geom).name,
                    point=_readonly(c.pos),
                    force=_readonly(force),
                    tau=_readonly(tau),
                )
            )
        return tuple(out)

    def step(self) -> Step:
        """Advance one control step (= one physics step) and return what it measured.

        Does not sleep: a real-time caller paces itself.
        """
        m, d = self.model, self.data
        t = float(d.time)
        mujoco.mj_step1(m, d)  # kinematics, M, bias, collisions at the current state
        q = d.qpos.copy()  # [rad] (nq,)
        qd = d.qvel.copy()  # [rad/s] (nv,)
        q_d, qd_d, qdd_d = self.trajectory(t)
        mujoco.mj_fullM(m, d, self._M)
        qdd_ref = qdd_d + self.kp * (q_d - q) + self.kd * (qd_d - qd)  # [rad/s^2] (nv,)
        tau_cmd = self._M @ qdd_ref + d.qfrc_bias  # [N m] (nv,)
        d.ctrl[:] = tau_cmd[self._ctrl_dof]
        mujoco.mj_step2(m, d)  # actuation (clipped), constraints, integration
        # After mj_step2 the contact list, constraint forces, qfrc_actuator and the poses
        # still belong to time t; only qpos, qvel and time have moved on.
        tau_motor = d.qfrc_actuator.copy()  # [N m] (nv,)
        contacts = self._contacts()
        tau_true = np.zeros(self.nv)
        for c in contacts:
            tau_true += c.tau
        tau_obs = None if self.observer is None else self.observer.update(q, qd, tau_motor)
        main = max(contacts, key=lambda c: float(np.linalg.norm(c.force))) if contacts else None
        return Step(
            t=t,
            q=_readonly(q),
            qd=_readonly(qd),
            tau_motor=_readonly(tau_motor),
            tau_ext_observed=None if tau_obs is None else _readonly(tau_obs),
            tau_ext_true=_readonly(tau_true),
            in_contact=bool(contacts),
            contact_body=main.body if main else None,
            contact_point=main.point if main else None,
            contact_force=main.force if main else None,
            q_desired=_readonly(q_d),
            contacts=contacts,
        )

    # -------------------------------------------------------------- a whole run
    def iter_steps(self, duration: float | None = None, progress: bool = False) -> Iterator[Step]:
        """Yield steps from the current state for ``duration`` [s] (default: self.duration).

        No reset (use :meth:`run` for that). When the generator is exhausted its timing is
        in :attr:`last_run`. ``progress`` shows a tqdm bar.
        """
        from tqdm import tqdm

        duration = self.duration if duration is None else float(duration)
        if not (math.isfinite(duration) and duration >= 0):
            raise SimError(f"duration: expected a finite time >= 0 [s], got {duration!r}")
        n = int(round(duration / self.timestep))
        start = time.perf_counter()
        with tqdm(total=n, disable=not progress, unit="step", desc="simulating") as bar:
            for k in range(n):
                yield self.step()
                if (k + 1) % 100 == 0 or k + 1 == n:  # a bar update per step costs ~20 %
                    bar.update(k + 1 - bar.n)
        wall = time.perf_counter() - start
        self.last_run = RunStats(steps=n, sim_time=n * self.timestep, wall_time=wall)

    def run(self, duration: float | None = None, progress: bool = False) -> list[Step]:
        """Reset, then simulate ``duration`` [s] (default: self.duration) and return the steps.

        Timing goes to :attr:`last_run` (its ``realtime_factor`` > 1 means faster than
        real time).
        """
        self.reset()
        return list(self.iter_steps(duration, progress))


# ---------------------------------------------------------------------------- ground truth s
