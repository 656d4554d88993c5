r"""One person's session of the app: the commands behind the GUI, and the view they give.

No viser here: a :class:`Session` holds the modes (:mod:`app.live.modes`, one of them
current), the settings and the pipeline; it takes batches of commands
(:meth:`Session.apply`, :meth:`Session.step`) and returns a :class:`~app.live.records.View`
(plus the events the commands caused) that :mod:`app.live.scene` and :mod:`app.live.gui`
draw. Tests drive it directly.

One frame, whatever the mode::

    Mode.frame(settings, now)  (app.live.modes: static, moving, replay, log)
      -> Frame: q, tau measured, sigma, truth or None, time, the EstimatorOptions that fit
    Pipeline.run(frame, settings)  (app.live.pipeline: one path for every mode)
      -> the estimator of those options (EstimatorCache), estimate() or update() as the
         Tracking setting says, status and reason, errors (app.metrics), landscape and heat
         map, errors over time, link poses
      -> View

Each mode owns its state (the static pose and contacts, the scenario, the touch, the
timeline); the session routes each input to the mode it belongs to, switches modes
(:meth:`Session.set_mode`: ``exit`` on the old one, ``enter`` on the new) and validates the
settings with the control table's checks (:meth:`Session.configure`). All calls to the
estimator go through its public API.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from app.live import controls as C
from app.live.logmode import LogTimeline, franka_timeline
from app.live.modes import MODE_CLASSES, Mode, ModeContext, ignores
from app.live.observability import probe as probe_links
from app.live.pipeline import Pipeline, estimate_status  # noqa: F401  (estimate_status: re-exported)
from app.live.readouts import (  # noqa: F401  (re-exported)
    LOG_READOUT_LABELS,
    LOG_UNKNOWN,
    NONE_TEXT,
    READOUT_HINTS,
    READOUT_LABELS,
    REPLAY_UNKNOWN,
    log_readouts,
    log_torque_table,
    readouts,
)
from app.live.records import (  # noqa: F401  (re-exported: the session's records)
    DIRECT_BUDGET_RANGE,
    ERROR_HISTORY,
    LANDSCAPE_SIZE,
    MAX_FORCE,
    MODES,
    MOVING_MIN_TORQUE,
    MOVING_NOISE_STD,
    SNR_RANGE,
    TILT_LIMIT_DEG,
    ContactSpec,
    ControlState,
    JointInfo,
    Observability,
    PanelSetup,
    ReplayInfo,
    ReplayUnavailable,
    Settings,
    Status,
    View,
)
from app.robots import profile_of, resolve_robot
from app.sim import ObstacleScenario, SimError, StaticSim
from app.truth import Truth
from estimator import EstimatorError, RobotModel
from estimator.options import EstimatorOptions

__all__ = [
    "ContactSpec",
    "LOG_READOUT_LABELS",
    "MODES",
    "Observability",
    "Outcome",
    "READOUT_LABELS",
    "REPLAY_UNKNOWN",
    "ReplayInfo",
    "ReplayUnavailable",
    "Session",
    "Settings",
    "Status",
    "Truth",
    "View",
    "log_readouts",
    "log_torque_table",
    "readouts",
]

_ERRORS = (TypeError, ValueError, SimError, EstimatorError)


@dataclass(frozen=True)
class Outcome:
    """What one batch of commands gave (:meth:`Session.step`)."""

    view: View
    """The next view."""
    events: tuple[str, ...]
    """What the commands caused, in order: "reset", then each mode's started / stopped
    events in :data:`app.live.modes.MODE_CLASSES` order ("moving_started",
    "moving_stopped", "replay_touch" (a touch was selected or the replay started),
    "replay_stopped", "log_started", "log_stopped")."""
    problems: tuple[str, ...]
    """Messages about inputs that were rejected (see :meth:`Session.apply`)."""


class _Via:
    """An attribute of the session that is a mode's (``mode.attr``), read and written."""

    def __init__(self, mode: str, attr: str):
        self.mode, self.attr = mode, attr

    def __get__(self, session, owner=None):
        return self if session is None else getattr(session.modes[self.mode], self.attr)

    def __set__(self, session, value) -> None:
        setattr(session.modes[self.mode], self.attr, value)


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
        live: a started :class:`app.live.livefeed.LiveFeed` on this robot: the session
            starts in the live mode (one feed may serve many sessions).
    """

    contact = _Via("static", "contact")
    """The first contact the person sets (link coordinates: it rides along with the pose)."""
    second = _Via("static", "second")
    """The second contact (simulated while :attr:`second_on`)."""
    second_on = _Via("static", "second_on")
    moving_speed = _Via("moving", "speed")
    """[x real time] Speed of the moving arm, in :data:`app.live.controls.SPEED_RANGE`."""
    moving_loop = _Via("moving", "loop")
    _lengths = _Via("static", "lengths")
    _radii = _Via("static", "radii")

    def __init__(
        self,
        robot: str | Path = "lwr7",
        snr_db: float | None = 40.0,
        seed: int = 0,
        replay_data: str | Path | None = None,
        log: LogTimeline | None = None,
        live=None,
    ):
        self.robot_path = resolve_robot(robot)
        self.profile = profile_of(self.robot_path)
        self.robot = RobotModel.from_mjcf(self.robot_path)
        self.sim = StaticSim(self.robot_path)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.joints = self._joint_infos()
        self.home = self._home_pose()
        self.default_settings = Settings(
            noise_on=snr_db is not None, snr_db=40.0 if snr_db is None else float(snr_db)
        )
        if log is not None:
            self.default_settings = replace(self.default_settings, method=log.options.method,
                                            force_model=log.options.force_model)
        self.settings = self.default_settings
        self.pipeline = Pipeline(self.robot, self.sim.model)
        """Frames to views, with the estimators cached by their options (all modes)."""
        self.observability: Observability | None = None
        self.t0 = time.perf_counter()
        """[s] Wall time (``time.perf_counter``) the session started: time 0 of its plots."""
        ctx = ModeContext(robot=self.robot, robot_path=self.robot_path, sim=self.sim,
                          rng=self.rng, t0=self.t0, joints=self.joints, home=self.home,
                          profile=self.profile, replay_data=replay_data)
        self.modes: dict[str, Mode] = {cls.name: cls(ctx) for cls in MODE_CLASSES}
        """One of each mode (:data:`app.live.modes.MODE_CLASSES`), by name."""
        self.static = self.modes["static"]
        self.current: Mode = self.static
        """The mode that makes the next frame."""
        self.static.active = True
        self.replay_data = replay_data
        self.message = ""
        if log is not None:
            self.modes["log"].load(log)
            self.set_mode("log")
        if live is not None:
            self.modes["live"].attach(live)
            self.set_mode("live")

    # ------------------------------------------------------------------ set-up
    def _joint_infos(self) -> tuple[JointInfo, ...]:
        mj, out = self.sim.model, []
        for j in range(mj.njnt):
            revolute = int(mj.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
            lo, hi = float(self.robot.lower[j]), float(self.robot.upper[j])
            limited = bool(mj.jnt_limited[j]) and math.isfinite(lo) and math.isfinite(hi)
            if not limited or hi <= lo:
                lo, hi = (-math.pi, math.pi) if revolute else (-1.0, 1.0)
            out.append(JointInfo(mj.joint(j).name, lo, hi, revolute))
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
        """The profile's home pose; another robot mid-range, every joint bent a little."""
        lo, hi = self.lower, self.upper
        home = self.profile.home if self.profile is not None else ()
        if len(home) == self.robot.nq:
            q = np.array(home, dtype=float)
        else:
            sign = np.where(np.arange(self.robot.nq) % 2 == 0, 1.0, -1.0)
            q = 0.5 * (lo + hi) + 0.2 * sign * 0.5 * (hi - lo)
        return np.clip(q, lo, hi)

    def setup(self) -> PanelSetup:
        """What the panel is built from: the robot, the modes that can run, the replay's and
        the log's offers, and a first view (without estimating: the controls' values)."""
        replay, log = self.modes["replay"], self.modes["log"]
        ok, message = replay.status()
        offered = [(m.name, m.label) for m in self.modes.values()
                   if m.name == "static" or not m.unavailable()
                   or (m.name == "log" and ok)]  # the Franka touches are logs too
        moving = self.modes["moving"]
        p = self.profile
        return PanelSetup(
            robot=self.robot, joints=self.joints, modes=tuple(offered),
            replay_available=ok, replay_message=message, replay_labels=replay.labels(),
            log=log.info() if log.timeline is not None else None,
            moving_hint=moving.unavailable() or p.moving.story,
            mode=self.mode, q=self.q.copy(), controls=self.control_state(),
            live=None if self.modes["live"].unavailable() else self.modes["live"].info(),
        )

    def control_state(self) -> ControlState:
        """What the panel's controls show now."""
        st = self.static
        return ControlState(settings=self.settings, contact=st.contact, second=st.second,
                            second_on=st.second_on, ignored=self.current.ignored,
                            moving_speed=self.moving_speed, moving_loop=self.moving_loop,
                            two_refusal=self.two_refusal(),
                            replay_index=self.replay_index)

    # ------------------------------------------------------------------ the mode
    @property
    def mode(self) -> str:
        """The current mode's name (one of :data:`MODES`)."""
        return self.current.name

    @property
    def q(self) -> np.ndarray:
        """[rad] (nq,) The pose the current mode shows."""
        return self.current.q

    @property
    def ignored(self) -> frozenset:
        """Control keys (:mod:`app.live.controls`) the current mode does not use."""
        return self.current.ignored

    @property
    def moving(self) -> bool:
        """True while the obstacle scenario plays."""
        return self.mode == "moving"

    @property
    def replaying(self) -> bool:
        """True while the Franka replay shows a recorded touch."""
        return self.mode == "replay"

    @property
    def replay_index(self) -> int | None:
        """The touch shown in the Franka replay (None: not replaying)."""
        return self.modes["replay"].index if self.replaying else None

    @property
    def log(self):
        """The log replay mode (None: no log loaded)."""
        log = self.modes["log"]
        return log if log.timeline is not None else None

    @property
    def scenario(self) -> ObstacleScenario | None:
        """The obstacle scenario while it plays."""
        return self.modes["moving"].scenario if self.moving else None

    @property
    def animating(self) -> bool:
        """True while frames change without input (the moving arm, a playing log)."""
        return self.current.animating

    @property
    def update_count(self) -> int:
        """Views made so far (the last view's ``update_id``)."""
        return self.pipeline.update_count

    def set_mode(self, mode: str, now: float | None = None) -> None:
        """Switch to a mode of :data:`MODES`: the old one's ``exit``, the new one's
        ``enter`` (its state comes back as it was: the static pose when the moving arm
        stops). On the Panda without a log, the log mode opens the Franka touch shown.

        Raises:
            ValueError, SimError: an unknown mode, or one this robot / data cannot run (the
                message says why; the current mode stays).
        """
        if mode not in self.modes:
            raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
        new = self.modes[mode]
        if new is self.current:
            return
        if mode == "log" and self.log is None and not self.modes["replay"].unavailable():
            self.open_touch_log()  # the Franka touches are logs too
            return
        now = time.perf_counter() if now is None else now
        settings = new.enter(now, self.settings)
        self.current.exit()
        self.current.active = False
        self.current, new.active = new, True
        self.settings = settings

    def open_touch_log(self) -> None:
        """Replay the Franka touch shown (else the first) as a log: its rows, on the
        timeline, tared from its rest rows (:func:`app.live.logmode.franka_timeline`).

        Raises:
            ReplayUnavailable: not the Panda, or no data.
            LogError: the touch's rows cannot be read as a log.
        """
        replay = self.modes["replay"]
        replay.items()
        k = replay.index if self.replaying else 0
        timeline = franka_timeline(self.robot, k, self.replay_data)
        log = self.modes["log"]
        log.load(timeline)
        if log.active:
            log.enter(time.perf_counter(), self.settings)
        else:
            self.set_mode("log")

    # ------------------------------------------------------------------ the static mode's
    def two_refusal(self, settings: Settings | None = None) -> str:
        """Why the two-contact estimator cannot run on this robot with these settings
        (default: the session's), in the estimator's words; "" where it can."""
        return self.static.two_refusal(self.settings if settings is None else settings)

    def wants_two(self, settings: Settings | None = None) -> bool:
        """Whether the estimator is asked for two contacts."""
        return self.static.wants_two(self.settings if settings is None else settings)

    def set_second_on(self, on) -> None:
        """Switch the second contact on or off (:meth:`StaticMode.set_second_on`)."""
        self.static.set_second_on(on, self.settings)

    def set_q(self, q) -> None:
        """Set the static pose [rad] (nq,), clamped to the joint limits."""
        self.static.set_q(q)

    def snap(self, point):
        """Where a world point lands on the arm's surface at the static pose."""
        return self.static.snap(point)

    def random_contact(self) -> ContactSpec:
        """A contact anywhere on the arm (:meth:`StaticMode.random_contact`)."""
        return self.static.random_contact()

    # ------------------------------------------------------------------ the replay's
    def replay_items(self) -> list:
        """The recorded touches (:meth:`app.live.modes.ReplayMode.items`)."""
        return self.modes["replay"].items()

    def replay_status(self) -> tuple[bool, str]:
        """(whether the replay can run, the panel's line about it)."""
        return self.modes["replay"].status()

    def replay_labels(self) -> tuple[str, ...]:
        """The touches as the dropdown lists them."""
        return self.modes["replay"].labels()

    def replay_info(self, index: int | None = None) -> ReplayInfo:
        """What the replay shows for touch ``index`` (default: the current one)."""
        return self.modes["replay"].info(index)

    def start_replay(self, index: int | None = None) -> None:
        """Show recorded touch ``index`` (default: the one shown, else the first).

        Raises:
            ReplayUnavailable: see :meth:`replay_items`.
        """
        replay = self.modes["replay"]
        if index is not None:
            replay.select(index)
        self.set_mode("replay")

    # ------------------------------------------------------------------ commands
    def reset(self) -> None:
        """The first mode (static), every mode's start state (home pose, default contact),
        default settings, tracking and history cleared, the random stream from its seed."""
        self.set_mode(MODE_CLASSES[0].name)
        for m in self.modes.values():
            m.reset()
        self.settings = self.default_settings
        self.rng.bit_generator.state = np.random.default_rng(self.seed).bit_generator.state
        self.pipeline.reset()
        self.message = ""

    def configure(self, **changes) -> Settings:
        """Change settings (fields of :class:`Settings`): each value passes its control's
        check (:meth:`app.live.controls.Control.check`: type, options, a slider's range)
        and its unit; then the estimator's own checks of the method / force model pair.

        Raises:
            ValueError: a value its control refuses, a field that is not a setting, or the
                two-contact estimator on a robot that cannot have it.
        """
        values = {}
        for key, value in changes.items():
            try:
                control = C.setting(key)
            except KeyError:
                raise ValueError(f"settings: expected one of {sorted(C.setting_keys())}, "
                                 f"got {key!r}") from None
            values[key] = control.to_model(control.check(value)[0])
        s = replace(self.settings, **values)
        EstimatorOptions(method=s.method, force_model=s.force_model)  # an EstimatorError
        if s.two_contacts and self.static.two_robot:
            raise ValueError(f"two-contact estimator unavailable: {self.static.two_robot}")
        if s.tracking != self.settings.tracking:
            self.pipeline.clear_history()
        self.settings = s
        return s

    def step(self, changes: dict, now: float | None = None) -> Outcome:
        """Apply a batch of commands (:meth:`apply`) and make the next view (:meth:`update`);
        with the events the commands caused (mode changes, a reset)."""
        before = (self.current, self.current.marker())
        t0 = time.perf_counter()
        problems = self.apply(changes) if changes else []
        applied = time.perf_counter() - t0
        events = ["reset"] if changes.get(C.RESET.key) else []
        for m in self.modes.values():
            was, now_on = before[0] is m, self.current is m
            if now_on and m.started_event and (not was or m.marker() != before[1]):
                events.append(m.started_event)
            elif was and not now_on and m.stopped_event:
                events.append(m.stopped_event)
        view = self.update(now)
        view.timings["apply"] = applied
        return Outcome(view, tuple(events), tuple(problems))

    def apply(self, changes: dict) -> list[str]:
        """Apply a batch of GUI changes (the latest value of each control), in a fixed order:
        reset, the mode (``"mode"``, one of :data:`MODES`; ``"moving"`` True / False: play /
        stop the moving arm), ``"touch_log"`` (the touch shown as a log), each mode's own
        inputs (:attr:`Mode.keys`: the moving arm's speed and loop, the replay's
        ``"touch"`` / ``"touch_step"``, the timeline's ``"log_seek"``, ``"log_step"``,
        ``"log_play"``, ``"log_speed"``; those of :attr:`Mode.starts` switch to their mode),
        then the settings (fields of :class:`Settings`) and the static mode's pose and
        contacts (``("joint", i)`` [rad], ``"random_pose"``, ``"drag"``, ``"segment"``,
        ``"t_fraction"``, ``"phi"`` [rad], ``"magnitude"`` [N], ``"tilt"`` [rad], ``"turn"``,
        ``"random"``, ``"second_on"``, ``"drag2"``, ``"segment2"``, ``"t_fraction2"``,
        ``"phi2"``, ``"magnitude2"``). Unknown keys are ignored (the GUI keeps view-only
        ones), and so are the keys the current mode ignores (:attr:`ignored`).

        Returns:
            Messages about inputs that were rejected (the rest still applies); the latest
            also goes to the next view's ``message``.
        """
        problems: list[str] = []

        def attempt(fn, *args, **kwargs):
            try:
                out = fn(*args, **kwargs)
            except _ERRORS as exc:
                out = [str(exc)]
            if isinstance(out, list):  # a mode's apply: the inputs it rejected
                problems.extend(out)

        if changes.get(C.RESET.key):
            attempt(self.reset)
        if "mode" in changes:
            attempt(self.set_mode, changes["mode"])
        if C.PLAY.key in changes and bool(changes[C.PLAY.key]) != self.moving:
            attempt(self.set_mode, "moving" if changes[C.PLAY.key] else "static")
        for m in self.modes.values():  # the modes' own inputs (never ignored)
            if m.name == "log" and changes.get(C.TOUCH_LOG.key):  # the touch picked first
                attempt(self.open_touch_log)
            if m is not self.static:
                attempt(self._apply_to, m, changes)
        ignored = self.current.ignored  # the current mode's: dropped (the panel disables them)
        for key in sorted(C.setting_keys() & changes.keys() & ignored):  # typed when disabled
            problems.append(f"{C.setting(key).label}: not used in the {self.current.label} "
                            "(its setting is off here)")
        changes = {k: v for k, v in changes.items() if not ignores(ignored, k)}
        settings = {k: changes[k] for k in C.setting_keys() if k in changes}
        if settings:
            attempt(self.configure, **settings)
        attempt(self._apply_to, self.static, changes)
        self.message = self.static.message or self.message
        self.static.message = ""
        if problems:
            self.message = "; ".join(problems)
        return problems

    def _apply_to(self, mode: Mode, changes: dict) -> list[str]:
        """A mode's own inputs in ``changes``; it becomes current if one of them starts it."""
        mine = {k: v for k, v in changes.items() if ignores(mode.keys, k)}
        if not mine:
            return []
        problems = mode.apply(mine, self.settings)
        if mine.keys() & mode.starts:
            self.set_mode(mode.name)
        return problems

    # ------------------------------------------------------------------ estimator
    def probe_observability(self, force: float = 10.0) -> Observability:
        """Which segments a contact can be located on at the current configuration
        (:func:`app.live.observability.probe`)."""
        probe = self.pipeline.cache.get(EstimatorOptions())  # noise-free probes
        self.observability = probe_links(self.robot, self.sim, probe, self.q, force)
        return self.observability

    def observability_stale(self) -> bool:
        """True when the configuration moved since the last probe."""
        return self.observability is None or not np.array_equal(self.observability.q, self.q)

    # ------------------------------------------------------------------ the update
    def update(self, now: float | None = None) -> View:
        """The view of the current mode's next frame at wall time ``now`` [s]
        (``time.perf_counter``; default: now), with the current settings.

        Never raises for bad state: an estimator or simulator error becomes an "ERROR"
        status with its message.
        """
        now = time.perf_counter() if now is None else now
        frame = self.current.frame(self.settings, now)
        message = self.message or self.static.message
        self.message = self.static.message = ""
        view = self.pipeline.run(frame, self.settings, message)
        return replace(view, controls=self.control_state())
