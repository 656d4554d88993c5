"""The five things a session can show, behind one interface (:class:`~app.live.modes.base.Mode`).

- :class:`StaticMode` (:mod:`.static`): the contact the person sets, simulated by MuJoCo
  (noise added).
- :class:`MovingMode` (:mod:`.moving`): the robot's obstacle scenario plays; the momentum
  observer's output (plus the noise the settings ask for) is the measurement.
- :class:`ReplayMode` (:mod:`.replay`): a recorded Franka touch; the estimate was made by
  ``app.franka.replay.replay_items``, so the estimator settings do not apply.
- :class:`LogReplayMode` (:mod:`.log`): any log the analysis reads (``--log FILE``),
  sample by sample on a timeline, tared as ``torque-contact analyze`` tares it.
- :class:`LiveMode` (:mod:`.live`): a running robot's ROS 2 topics (``--live``), estimated
  by ``torque-contact watch``'s pipeline on a thread, paused and scrubbed over the last
  minutes.

A new mode: a subclass of :class:`Mode` in its own module and its entry in
:data:`MODE_CLASSES` (the session makes one of each, the Mode dropdown offers those that
can run).
"""

from app.live.modes.base import (
    CONTACT_KEYS,
    IGNORABLE,
    POSE_KEYS,
    SETTINGS_KEYS,
    Frame,
    Mode,
    ModeContext,
    estimator_options,
    ignores,
)
from app.live.modes.live import LiveMode
from app.live.modes.log import LogReplayMode
from app.live.modes.moving import MovingMode
from app.live.modes.replay import ReplayMode
from app.live.modes.static import StaticMode

__all__ = [
    "CONTACT_KEYS",
    "IGNORABLE",
    "MODE_CLASSES",
    "POSE_KEYS",
    "SETTINGS_KEYS",
    "Frame",
    "LiveMode",
    "LogReplayMode",
    "Mode",
    "ModeContext",
    "MovingMode",
    "ReplayMode",
    "StaticMode",
    "estimator_options",
    "ignores",
]

MODE_CLASSES: tuple[type[Mode], ...] = (StaticMode, MovingMode, ReplayMode, LogReplayMode,
                                         LiveMode)
"""Every mode, in the Mode dropdown's order (the first is where a session starts and what
Reset comes back to). Events of one batch are reported in this order too."""
