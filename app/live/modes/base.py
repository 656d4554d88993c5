"""What every mode is: the :class:`Mode` interface, the :class:`Frame` it measures, and the
:class:`ModeContext` it is made from.

A mode is one thing a session can show (a simulated contact, the moving arm, a recorded
touch, a log). It owns its state (its pose, its contact, its scenario, its timeline...),
takes the inputs that are its own (:meth:`Mode.apply`) and measures one :class:`Frame` per
update from the session's :class:`~app.live.records.Settings` (:meth:`Mode.frame`); it does
not estimate: :class:`app.live.pipeline.Pipeline` turns every mode's frames into views the
same way. It never sees the session: what it needs of the robot comes in its
:class:`ModeContext`.

The :class:`app.live.session.Session` holds the modes of :data:`app.live.modes.MODE_CLASSES`,
one of them current. Switching calls :meth:`Mode.exit` on the old one and :meth:`Mode.enter`
on the new; a mode's state survives the time another one shows (the static pose and contact
come back when the moving arm stops).

A new mode is a subclass of :class:`Mode` (name, the controls it ignores, the inputs it
takes, ``frame``) and one entry of :data:`app.live.modes.MODE_CLASSES`; the Mode dropdown
lists it by :attr:`Mode.label`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from app.live import controls as C
from app.live.records import ContactSpec, JointInfo, LiveInfo, LogInfo, ReplayInfo, Settings
from app.robots import RobotProfile
from app.sim import StaticSim
from app.truth import Truth
from estimator import ContactEstimate, RobotModel
from estimator.options import EstimatorOptions

__all__ = [
    "CONTACT_KEYS",
    "IGNORABLE",
    "POSE_KEYS",
    "SETTINGS_KEYS",
    "Frame",
    "Mode",
    "ModeContext",
    "estimator_options",
    "finite",
    "ignores",
]

CONTACT_KEYS = C.keys_of(C.CONTACT_GROUP)
"""Inputs that set the contacts (sliders, the gizmos' drags, the arrow's turn, the second
contact's switch and controls)."""
POSE_KEYS = C.keys_of(C.POSE_GROUP)
"""Inputs that set the pose (every ``("joint", i)`` slider and the random pose)."""
SETTINGS_KEYS = C.setting_keys(recorded_only=True)
"""The estimator and noise settings a recorded touch does not use (Landscape still does)."""
IGNORABLE = CONTACT_KEYS | POSE_KEYS | SETTINGS_KEYS
"""Every key some mode ignores (the panel enables them again in a mode that uses them)."""


def ignores(ignored: frozenset, key) -> bool:
    """Whether an input ``key`` (``("joint", i)`` counts as :data:`app.live.controls.JOINT_KEY`)
    is one of ``ignored``."""
    if isinstance(key, tuple):
        key = key[0]
    return key in ignored


def finite(x, name: str) -> float:
    """``x`` as a finite float.

    Raises:
        ValueError: not a number, or not finite (the message names ``name``).
    """
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a number, got {x!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {x!r}")
    return v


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
    live: LiveInfo | None = None
    """Where the live view stands (live mode only; the estimate is the watch's:
    :attr:`recorded`)."""


@dataclass(frozen=True, eq=False)
class ModeContext:
    """What a mode may know of the session's robot (never the session itself)."""

    robot: RobotModel
    robot_path: Path
    """The MJCF file (the moving arm builds its own scene from it)."""
    sim: StaticSim
    """MuJoCo, for the static contact's torques."""
    rng: np.random.Generator
    """The session's noise and random draws (one stream: reproducible sessions)."""
    t0: float
    """[s] Wall time (``time.perf_counter``) the session started: time 0 of its plots."""
    joints: tuple[JointInfo, ...]
    """The joints and the limits the panel enforces."""
    home: np.ndarray
    """[rad] (nq,) The start pose."""
    profile: RobotProfile | None = None
    """The bundled robot's profile (None: another MJCF file)."""
    replay_data: str | Path | None = None
    """Where the Franka replay reads its touches (None: the data's default place)."""

    @property
    def lower(self) -> np.ndarray:
        """[rad] (nq,) Lower joint limits the panel enforces."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """[rad] (nq,) Upper joint limits the panel enforces."""
        return np.array([j.upper for j in self.joints])


def estimator_options(settings: Settings, sigma: float, **extra) -> EstimatorOptions:
    """The live estimator's options for these settings and this noise level [N m]: every
    setting whose control names an :class:`EstimatorOptions` field (the control table),
    plus what the mode adds (``extra``)."""
    fields = {name: getattr(settings, key) for key, name in C.option_fields().items()}
    return EstimatorOptions(**fields, noise_std=sigma, keep_samples=True, **extra)


class Mode(ABC):
    """One thing a session can show; owns its state (subclasses say what).

    Class attributes (what the session and the panel read without an instance):
    :attr:`name`, :attr:`label`, :attr:`ignored`, :attr:`keys`, :attr:`starts`,
    :attr:`started_event`, :attr:`stopped_event`.

    Lifecycle: made once per session from a :class:`ModeContext`; :meth:`enter` when it
    becomes the current mode, :meth:`exit` when another one does, :meth:`reset` on the Reset
    button (whatever mode shows). :meth:`apply` may be called while another mode shows (an
    input of its own that is not ignored: the moving arm's speed, a replay's touch).
    """

    name: ClassVar[str]
    """One of :data:`app.live.records.MODES`."""
    label: ClassVar[str]
    """The Mode dropdown's text."""
    ignored: ClassVar[frozenset] = frozenset()
    """Control keys (:mod:`app.live.controls`) this mode does not use: the session drops
    them while it shows and the panel disables them."""
    keys: ClassVar[frozenset] = frozenset()
    """The inputs this mode takes (:meth:`apply`), whatever mode shows."""
    starts: ClassVar[frozenset] = frozenset()
    """Inputs among :attr:`keys` that make this mode the current one (a touch picked, a
    timeline input)."""
    started_event: ClassVar[str] = ""
    """The session's event when this mode becomes current (or its :meth:`marker` changes
    while it is)."""
    stopped_event: ClassVar[str] = ""
    """The session's event when another mode takes over."""

    def __init__(self, ctx: ModeContext):
        self.ctx = ctx
        self.active = False
        """Whether this mode is the current one (set by the session around enter / exit)."""

    @property
    @abstractmethod
    def q(self) -> np.ndarray:
        """[rad] (nq,) The pose this mode shows (the last frame's)."""

    @property
    def animating(self) -> bool:
        """True while frames change without input (the loop then ticks at its rate)."""
        return False

    def unavailable(self) -> str:
        """Why this mode cannot run for this robot / data ("" where it can)."""
        return ""

    def enter(self, now: float, settings: Settings) -> Settings:
        """Become the current mode at wall time ``now`` [s]; returns the settings to use
        from now on (the moving arm switches tracking on).

        Raises:
            ValueError, SimError: it cannot run (the message says why); nothing changed.
        """
        return settings

    def exit(self) -> None:  # noqa: B027  (a hook: most modes keep all as it is)
        """Another mode takes over (a log pauses)."""

    def reset(self) -> None:  # noqa: B027  (a hook: a mode without a start state)
        """Back to its start state (the Reset button)."""

    def marker(self) -> object:
        """What, when it changes while this mode shows, is an event again (the replay's
        touch index); None: nothing."""
        return None

    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """Take the inputs of :attr:`keys` in ``changes`` (the latest value of each).

        Returns:
            Messages about inputs that were rejected (the rest still applies).

        Raises:
            ValueError: the inputs cannot apply at all (no log loaded, no replay data): the
                session does not switch to this mode.
        """
        return []

    @abstractmethod
    def frame(self, settings: Settings, now: float) -> Frame:
        """The measurement at wall time ``now`` [s] (``time.perf_counter``)."""
