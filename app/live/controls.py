"""The control table: one definition of each panel control, the one source of every key set.

Each :class:`Control` carries its input key, label, kind and range, the panel group it
belongs to, the :class:`app.live.records.Settings` field it sets (if any), the
:class:`~estimator.options.EstimatorOptions` field that setting feeds (if any), and the unit
conversion between the control and the model (degrees on the panel, radians in the model).
From this table alone:

- the panel (:mod:`app.live.gui`) builds its sliders, dropdowns, checkboxes and buttons
  (:func:`add`; the settings folder: every control of :data:`ESTIMATOR_GROUP`);
- the server's gate (:mod:`app.live.guard`) checks every value a browser sends against the
  same definition before viser applies it or relays it to other browsers (a slider's range is
  typed once, here, and is both what the slider offers and what the server clamps to);
- :class:`app.live.records.Settings` gets one field per setting control
  (:func:`settings_controls`), the session validates settings with :meth:`Control.check`
  alone, and the estimator options take the settings that name an option
  (:func:`option_fields`);
- the modes' key sets (:func:`keys_of`) and the server's self-synced keys
  (:func:`self_synced`) are derived.

Adding a control for an estimator option is one :class:`Control` in :data:`TABLE` (plus its
line in the README): see the README's "add a control".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from estimator.options import FORCE_MODELS, METHODS

__all__ = [
    "BUTTON",
    "CHECKBOX",
    "Control",
    "DROPDOWN",
    "Refused",
    "SLIDER",
    "TABLE",
    "Unit",
    "add",
    "keys_of",
    "option_fields",
    "register",
    "self_synced",
    "setting_keys",
    "settings_controls",
]

TILT_LIMIT_DEG = 80.0  # [deg] the tilt slider's range and the arrow handle's limit
MAX_FORCE = 100.0  # [N] largest force the magnitude control offers
SNR_RANGE = (-10.0, 60.0)  # [dB] the noise control's range
DIRECT_BUDGET_RANGE = (20, 5000)  # DIRECT evaluations

SLIDER, DROPDOWN, CHECKBOX, BUTTON = "slider", "dropdown", "checkbox", "button"
KINDS = (SLIDER, DROPDOWN, CHECKBOX, BUTTON)


class Refused(ValueError):
    """A value a control cannot take; the message says what was expected and what came."""

    def shared(self) -> str:
        """The message without what came (its ", got ..." part): what a shared panel shows
        every browser, so that one browser's value never reaches the others (the server's
        log keeps the whole message)."""
        text = str(self)
        cut = text.rfind(", got ")
        return text if cut < 0 else text[:cut]


@dataclass(frozen=True)
class Unit:
    """How a control's value becomes the model's and back."""

    name: str
    to_model: Callable
    to_panel: Callable


DEGREES = Unit("deg", math.radians, math.degrees)
"""The panel shows degrees, the model takes radians."""
INTEGER = Unit("count", lambda v: int(round(v)), int)
"""A slider's float, as the integer the model takes."""

# ---------------------------------------------------------------------------- groups
CONTACT_GROUP = "contact"
"""Inputs that set the contacts (the static mode's)."""
POSE_GROUP = "pose"
"""Inputs that set the pose (the static mode's)."""
ESTIMATOR_GROUP = "estimator"
"""The settings: the panel's "Estimator and noise" folder, one field of Settings each."""
MOVING_GROUP = "moving"
REPLAY_GROUP = "replay"
LOG_GROUP = "log"
VIEW_GROUP = "view"
"""This browser's display (the panel handles them; never the session's)."""
SESSION_GROUP = "session"
GROUPS = (CONTACT_GROUP, POSE_GROUP, ESTIMATOR_GROUP, MOVING_GROUP, REPLAY_GROUP, LOG_GROUP,
          VIEW_GROUP, SESSION_GROUP)


@dataclass(frozen=True)
class Control:
    """A control of the panel and the values it accepts.

    ``key`` is what the panel records in :class:`app.live.gui.Inputs` (``None``: a view-only
    control the panel handles itself). Sliders take finite numbers (bools refused) and
    clamp them to ``[lo, hi]`` (in the slider's own unit); dropdowns take one of
    ``options``; checkboxes a bool; buttons only ``True`` (a click).
    """

    key: object
    label: str
    kind: str
    lo: float = 0.0
    hi: float = 1.0
    step: float = 1.0
    options: tuple[str, ...] = ()
    presenter_only: bool = False
    """Only a presenter (not a viewer handed control) may change it (presenter mode)."""
    group: str = ""
    """The panel group it belongs to (one of :data:`GROUPS`; "": placed by hand)."""
    setting: bool = False
    """It sets the :class:`app.live.records.Settings` field named ``key``."""
    default: object = None
    """The setting's default (the model's unit)."""
    option: str = ""
    """The :class:`~estimator.options.EstimatorOptions` field the setting feeds ("": none)."""
    unit: Unit | None = None
    """Panel value -> model value and back (None: the same)."""
    synced: bool = False
    """The control shows what was set once it is applied (no rewrite of the panel after
    it: :func:`self_synced`)."""
    shown_only: bool = False
    """A setting that only changes what is drawn: a recorded estimate still uses it."""
    hint: str = ""
    """The panel's hover text."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {self.kind!r}")
        if self.kind == SLIDER and not self.lo <= self.hi:
            raise ValueError(f"{self.label}: expected lo <= hi, got [{self.lo}, {self.hi}]")

    def to_model(self, value):
        """A panel value in the model's unit (degrees -> radians)."""
        return value if self.unit is None else self.unit.to_model(value)

    def to_panel(self, value):
        """A model value in the panel's unit (radians -> degrees)."""
        return value if self.unit is None else self.unit.to_panel(value)

    def check(self, value) -> tuple[object, str]:
        """``(value, note)``: the value to accept (a slider's clamped into range) and a note
        when it was changed ("" otherwise).

        Raises:
            Refused: a value of the wrong type, not finite, or not an option.
        """
        if self.kind == SLIDER:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise Refused(f"{self.label}: expected a number, got {_short(value)}")
            try:
                v = float(value)
            except OverflowError:
                raise Refused(
                    f"{self.label}: expected a finite number, got {_short(value)}"
                ) from None
            if not math.isfinite(v):
                raise Refused(f"{self.label}: expected a finite number, got {v!r}")
            clamped = min(max(v, self.lo), self.hi)
            if clamped != v:
                return clamped, (
                    f"{self.label} clamped to [{self.lo:g}, {self.hi:g}] (got {v:g})"
                )
            return v, ""
        if self.kind == DROPDOWN:
            if not isinstance(value, str) or value not in self.options:
                raise Refused(
                    f"{self.label}: expected one of {len(self.options)} options, "
                    f"got {_short(value)}"
                )
            return value, ""
        if self.kind == CHECKBOX:
            if isinstance(value, np.bool_):
                value = bool(value)
            if not isinstance(value, bool):
                raise Refused(f"{self.label}: expected true or false, got {_short(value)}")
            return value, ""
        if value is not True:
            raise Refused(f"{self.label}: expected a click (true), got {_short(value)}")
        return value, ""


def _short(value, limit: int = 40) -> str:
    """A value for a log line: its repr, cut to ``limit`` characters, with its type."""
    try:
        text = repr(value)
    except Exception:  # a repr that fails must not stop a refusal
        text = "?"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{text} ({type(value).__name__})"


def add(gui, control: Control, initial=None, **kwargs):
    """The viser control for ``control`` on ``gui`` (``server.gui`` or ``client.gui``);
    ``kwargs`` go to viser (hint, disabled, ...)."""
    if control.kind == SLIDER:
        return gui.add_slider(
            control.label,
            min=control.lo,
            max=control.hi,
            step=control.step,
            initial_value=control.lo if initial is None else initial,
            **kwargs,
        )
    if control.kind == DROPDOWN:
        return gui.add_dropdown(
            control.label,
            control.options,
            initial_value=control.options[0] if initial is None else initial,
            **kwargs,
        )
    if control.kind == CHECKBOX:
        return gui.add_checkbox(control.label, initial_value=bool(initial), **kwargs)
    return gui.add_button(control.label, **kwargs)


# ---------------------------------------------------------------------------- keys
JOINT_KEY = "joint"
"""First part of a joint slider's key, ``("joint", i)``."""
SEGMENT_KEY = "segment"
"""The link dropdown's key (its options are the robot's segments)."""
DRAG_KEY = "drag"
"""The contact gizmo's drag: a world point [m] (3,)."""
TURN_KEY = "turn"
"""The force arrow's tail handle: a world point [m] (3,)."""
SEGMENT2_KEY = "segment2"
"""The second contact's link dropdown."""
DRAG2_KEY = "drag2"
"""The second contact's gizmo: a world point [m] (3,)."""
SPEED_RANGE = (0.1, 2.0)
"""[x real time] The moving arm's speed, as the slider offers it and the session clamps it."""
LOG_SPEED_RANGE = (0.05, 10.0)
"""[x real time] The log replay's speed, as the slider offers it and the session clamps it."""
OTHER_KEYS = {
    CONTACT_GROUP: frozenset({SEGMENT_KEY, DRAG_KEY, TURN_KEY, SEGMENT2_KEY, DRAG2_KEY}),
    POSE_GROUP: frozenset({JOINT_KEY}),
}
"""Per group, the keys of inputs that are not fixed controls of the table (the link
dropdowns, made per robot; the gizmos; the joint sliders)."""

# ---------------------------------------------------------------------------- contact
MAGNITUDE = Control("magnitude", "|F| (N)", SLIDER, 0.0, MAX_FORCE, 0.5, group=CONTACT_GROUP,
                    synced=True, hint="Force magnitude; 0 = no contact")
PHI = Control("phi", "φ (deg)", SLIDER, -180.0, 180.0, 1.0, group=CONTACT_GROUP, unit=DEGREES,
              synced=True,
              hint="Force direction about the link axis (turns the point around the link)")
TILT = Control("tilt", "Off-radial tilt (deg)", SLIDER, -TILT_LIMIT_DEG, TILT_LIMIT_DEG, 1.0,
               group=CONTACT_GROUP, unit=DEGREES, synced=True,
               hint="Turn the force away from radial within the plane normal to the link: "
               "breaks the method's assumption (frictionless, radial force)")
T_FRACTION = Control("t_fraction", "Along link (0-1)", SLIDER, 0.0, 1.0, 0.01,
                     group=CONTACT_GROUP, synced=True)
RANDOM = Control("random", "Random contact", BUTTON, group=CONTACT_GROUP)
RESET = Control("reset", "Reset", BUTTON, group=SESSION_GROUP)

# ---------------------------------------------------------------------------- settings
# One field of records.Settings each, in the panel's order (its "Estimator and noise" folder).
METHOD = Control(
    "method", "Global search", DROPDOWN, options=METHODS, group=ESTIMATOR_GROUP, setting=True,
    default="profile", option="method", synced=True,
    hint="profile: phi eliminated exactly; direct: the paper's DIRECT over (s, phi)")
FORCE_MODEL = Control(
    "force_model", "Force model", DROPDOWN, options=FORCE_MODELS, group=ESTIMATOR_GROUP,
    setting=True, default="normal", option="force_model",
    hint="normal: the paper's (no friction, the radius drops out); cone: experimental, the "
    "force may lean off the normal (friction 0.5); slower (its heat map most)")
BUDGET = Control(
    "direct_maxeval", "DIRECT budget", SLIDER, DIRECT_BUDGET_RANGE[0], DIRECT_BUDGET_RANGE[1],
    10, group=ESTIMATOR_GROUP, setting=True, default=1000, option="direct_maxeval",
    unit=INTEGER, synced=True, hint="DIRECT objective evaluations")
TRACKING = Control(
    "tracking", "Tracking (update)", CHECKBOX, group=ESTIMATOR_GROUP, setting=True,
    default=False, synced=True,
    hint="On: est.update (global on onset, then local steps). Off: est.estimate")
NOISE_ON = Control("noise_on", "Noise on", CHECKBOX, group=ESTIMATOR_GROUP, setting=True,
                   default=True, synced=True)
SNR = Control("snr_db", "SNR (dB)", SLIDER, SNR_RANGE[0], SNR_RANGE[1], 1.0,
              group=ESTIMATOR_GROUP, setting=True, default=40.0, synced=True,
              hint="sigma = rms(tau) / 10^(SNR/20); 20 dB: rms/10")
LANDSCAPE = Control("landscape", "Landscape", CHECKBOX, group=ESTIMATOR_GROUP, setting=True,
                    default=True, synced=True, shown_only=True,
                    hint="Compute the heat map and profile")
TWO_CONTACTS = Control(
    "two_contacts", "Two-contact estimator", CHECKBOX, group=ESTIMATOR_GROUP, setting=True,
    default=False,
    hint="max_contacts=2 with one simulated contact too: one should stay one (on anyway while "
    "the second contact is)")
"""``max_contacts=2`` with one simulated contact too (a single contact should stay one)."""

# ---------------------------------------------------------------------------- pose, moving
RANDOM_POSE = Control("random_pose", "Random pose", BUTTON, group=POSE_GROUP)
PLAY = Control("moving", "Play moving arm", BUTTON, group=MOVING_GROUP)
SPEED = Control("speed", "Speed (x real time)", SLIDER, SPEED_RANGE[0], SPEED_RANGE[1], 0.05,
                group=MOVING_GROUP, synced=True)
LOOP = Control("loop", "Loop", CHECKBOX, group=MOVING_GROUP, synced=True)

# ---------------------------------------------------------------------------- view, replay
OPACITY = Control("opacity", "Link opacity", SLIDER, 0.1, 1.0, 0.05, group=VIEW_GROUP)
PROJECTOR = Control("projector", "Projector display", CHECKBOX, group=VIEW_GROUP)
FRAME = Control("frame", "Frame the arm", BUTTON, group=VIEW_GROUP)
TOUCH_PREV = Control("touch_step", "Previous touch", BUTTON, group=REPLAY_GROUP)
TOUCH_NEXT = Control("touch_step", "Next touch", BUTTON, group=REPLAY_GROUP)

# ---------------------------------------------------------------------------- two contacts
SECOND_ON = Control("second_on", "Second contact", CHECKBOX, group=CONTACT_GROUP,
                    hint="A second push (its own gizmo): both are simulated, the estimator "
                    "runs with max_contacts=2")
"""Adds a second simulated contact (its own handle and force); the estimator then runs
with ``max_contacts=2``."""
MAGNITUDE2 = Control("magnitude2", "|F₂| (N)", SLIDER, 0.0, MAX_FORCE, 0.5,
                     group=CONTACT_GROUP, synced=True)
PHI2 = Control("phi2", "φ₂ (deg)", SLIDER, -180.0, 180.0, 1.0, group=CONTACT_GROUP,
               unit=DEGREES, synced=True)
T_FRACTION2 = Control("t_fraction2", "Along link₂ (0-1)", SLIDER, 0.0, 1.0, 0.01,
                      group=CONTACT_GROUP, synced=True)

# ---------------------------------------------------------------------------- log replay
LOG_SEEK = Control("log_seek", "Sample", SLIDER, 0, 1, 1, group=LOG_GROUP, unit=INTEGER)
"""The timeline slider over the sample index (the panel sets ``hi`` to the log's last)."""
LOG_TIME = Control("log_time", "Go to time (s)", SLIDER, 0.0, 1.0, 0.0001, group=LOG_GROUP)
"""A log time [s] to seek to (a number box; a click on the timeline writes it: the panel
sets ``lo`` / ``hi`` to the log's span)."""
LOG_PLAY = Control("log_play", "Play log", BUTTON, group=LOG_GROUP)
LOG_BACK = Control("log_step", "Step back", BUTTON, group=LOG_GROUP)
LOG_FORWARD = Control("log_step", "Step forward", BUTTON, group=LOG_GROUP)
LOG_SPEED = Control(
    "log_speed", "Log speed (x real time)", SLIDER, LOG_SPEED_RANGE[0], LOG_SPEED_RANGE[1], 0.05,
    group=LOG_GROUP,
)
TOUCH_LOG = Control("touch_log", "Replay the touch as a log", BUTTON, group=REPLAY_GROUP)
"""Opens the Franka touch shown (else the first) on the log replay's timeline."""
LOG_KEYS = frozenset({LOG_SEEK.key, LOG_TIME.key, LOG_PLAY.key, LOG_BACK.key, LOG_SPEED.key})
"""Inputs of the log replay (they start it when another mode shows)."""

# ---------------------------------------------------------------------------- the table
TABLE: list[Control] = [
    MAGNITUDE, PHI, TILT, T_FRACTION, RANDOM, RESET,
    METHOD, FORCE_MODEL, BUDGET, TRACKING, NOISE_ON, SNR, LANDSCAPE, TWO_CONTACTS,
    RANDOM_POSE, PLAY, SPEED, LOOP, OPACITY, PROJECTOR, FRAME, TOUCH_PREV, TOUCH_NEXT,
    SECOND_ON, MAGNITUDE2, PHI2, T_FRACTION2,
    LOG_SEEK, LOG_PLAY, LOG_BACK, LOG_FORWARD, LOG_SPEED, TOUCH_LOG,
]
"""Every fixed control, in the panel's order within each group. The key sets below are
read from it when they are asked for, so a control :func:`register`-ed before the session
and the panel are made is part of all of them."""


def register(control: Control) -> Control:
    """Add a control to :data:`TABLE` (before :mod:`app.live.records` is imported, for a
    setting: its Settings field is made then).

    Raises:
        ValueError: its key is taken by a control of another kind, or its group unknown.
    """
    if control.group and control.group not in GROUPS:
        raise ValueError(f"{control.label}: group: expected one of {GROUPS}, got "
                         f"{control.group!r}")
    if any(c.key == control.key and c.kind != control.kind for c in TABLE):
        raise ValueError(f"{control.label}: key {control.key!r} is taken by another control")
    TABLE.append(control)
    return control


def settings_controls() -> tuple[Control, ...]:
    """The controls that set a field of :class:`app.live.records.Settings`, in order."""
    return tuple(c for c in TABLE if c.setting)


def setting(key: str) -> Control:
    """The setting control of ``key``.

    Raises:
        KeyError: not a setting.
    """
    for c in TABLE:
        if c.setting and c.key == key:
            return c
    raise KeyError(key)


def setting_keys(recorded_only: bool = False) -> frozenset:
    """Keys of the settings (``recorded_only``: those a recorded estimate does not use)."""
    return frozenset(c.key for c in settings_controls() if not (recorded_only and c.shown_only))


def option_fields() -> dict[str, str]:
    """Setting key -> the EstimatorOptions field it feeds."""
    return {c.key: c.option for c in settings_controls() if c.option}


def keys_of(group: str) -> frozenset:
    """Every input key of a group (its table controls' and :data:`OTHER_KEYS`)."""
    return frozenset(c.key for c in TABLE if c.group == group) | OTHER_KEYS.get(group, frozenset())


def in_group(group: str) -> tuple[Control, ...]:
    """The table's controls of a group, in order."""
    return tuple(c for c in TABLE if c.group == group)


def self_synced() -> frozenset:
    """Keys whose control shows what was set once applied: a batch of only these needs no
    rewrite of the panel (:attr:`Control.synced`)."""
    return frozenset(c.key for c in TABLE if c.synced)
