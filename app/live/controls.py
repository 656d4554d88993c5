"""One definition of each panel control: its input key, label, kind and range.

The panel builds its sliders, dropdowns, checkboxes and buttons from these definitions
(:func:`add`), and the server's gate (:mod:`app.live.guard`) checks every value a browser sends
against the same definition before viser applies it or relays it to other browsers: a
slider's range is typed once, here, and is both what the slider offers and what the
server clamps to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.live.records import DIRECT_BUDGET_RANGE, MAX_FORCE, SNR_RANGE, TILT_LIMIT_DEG
from estimator.options import FORCE_MODELS, METHODS

__all__ = [
    "BUTTON",
    "CHECKBOX",
    "Control",
    "DROPDOWN",
    "Refused",
    "SLIDER",
    "add",
]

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

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {self.kind!r}")
        if self.kind == SLIDER and not self.lo <= self.hi:
            raise ValueError(f"{self.label}: expected lo <= hi, got [{self.lo}, {self.hi}]")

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
SPEED_RANGE = (0.1, 2.0)
"""[x real time] The moving arm's speed, as the slider offers it and the session clamps it."""

# ---------------------------------------------------------------------------- fixed controls
MAGNITUDE = Control("magnitude", "|F| (N)", SLIDER, 0.0, MAX_FORCE, 0.5)
PHI = Control("phi", "φ (deg)", SLIDER, -180.0, 180.0, 1.0)
TILT = Control("tilt", "Off-radial tilt (deg)", SLIDER, -TILT_LIMIT_DEG, TILT_LIMIT_DEG, 1.0)
T_FRACTION = Control("t_fraction", "Along link (0-1)", SLIDER, 0.0, 1.0, 0.01)
RANDOM = Control("random", "Random contact", BUTTON)
RESET = Control("reset", "Reset", BUTTON)
METHOD = Control("method", "Global search", DROPDOWN, options=METHODS)
FORCE_MODEL = Control("force_model", "Force model", DROPDOWN, options=FORCE_MODELS)
BUDGET = Control(
    "direct_maxeval", "DIRECT budget", SLIDER, DIRECT_BUDGET_RANGE[0], DIRECT_BUDGET_RANGE[1], 10
)
TRACKING = Control("tracking", "Tracking (update)", CHECKBOX)
NOISE_ON = Control("noise_on", "Noise on", CHECKBOX)
SNR = Control("snr_db", "SNR (dB)", SLIDER, SNR_RANGE[0], SNR_RANGE[1], 1.0)
LANDSCAPE = Control("landscape", "Landscape", CHECKBOX)
RANDOM_POSE = Control("random_pose", "Random pose", BUTTON)
PLAY = Control("moving", "Play moving arm", BUTTON)
SPEED = Control("speed", "Speed (x real time)", SLIDER, SPEED_RANGE[0], SPEED_RANGE[1], 0.05)
LOOP = Control("loop", "Loop", CHECKBOX)
OPACITY = Control("opacity", "Link opacity", SLIDER, 0.1, 1.0, 0.05)
TOUCH_PREV = Control("touch_step", "Previous touch", BUTTON)
TOUCH_NEXT = Control("touch_step", "Next touch", BUTTON)
PROJECTOR = Control("projector", "Projector display", CHECKBOX)
FRAME = Control("frame", "Frame the arm", BUTTON)

# ---------------------------------------------------------------------------- two contacts
SECOND_ON = Control("second_on", "Second contact", CHECKBOX)
"""Adds a second simulated contact (its own handle and force); the estimator then runs
with ``max_contacts=2``."""
TWO_CONTACTS = Control("two_contacts", "Two-contact estimator", CHECKBOX)
"""``max_contacts=2`` with one simulated contact too (a single contact should stay one)."""
MAGNITUDE2 = Control("magnitude2", "|F₂| (N)", SLIDER, 0.0, MAX_FORCE, 0.5)
PHI2 = Control("phi2", "φ₂ (deg)", SLIDER, -180.0, 180.0, 1.0)
T_FRACTION2 = Control("t_fraction2", "Along link₂ (0-1)", SLIDER, 0.0, 1.0, 0.01)
SEGMENT2_KEY = "segment2"
"""The second contact's link dropdown."""
DRAG2_KEY = "drag2"
"""The second contact's gizmo: a world point [m] (3,)."""

# ---------------------------------------------------------------------------- log replay
LOG_SPEED_RANGE = (0.05, 10.0)
"""[x real time] The log replay's speed, as the slider offers it and the session clamps it."""
LOG_SEEK = Control("log_seek", "Sample", SLIDER, 0, 1, 1)
"""The timeline slider over the sample index (the panel sets ``hi`` to the log's last)."""
LOG_PLAY = Control("log_play", "Play log", BUTTON)
LOG_BACK = Control("log_step", "Step back", BUTTON)
LOG_FORWARD = Control("log_step", "Step forward", BUTTON)
LOG_SPEED = Control(
    "log_speed", "Log speed (x real time)", SLIDER, LOG_SPEED_RANGE[0], LOG_SPEED_RANGE[1], 0.05
)
TOUCH_LOG = Control("touch_log", "Replay the touch as a log", BUTTON)
"""Opens the Franka touch shown (else the first) on the log replay's timeline."""
LOG_KEYS = frozenset({LOG_SEEK.key, LOG_PLAY.key, LOG_BACK.key, LOG_SPEED.key})
"""Inputs of the log replay (they start it when another mode shows)."""
