"""The records of the app: what a person sets, what a mode measures, what a view shows.

No viser and no MuJoCo here: plain frozen dataclasses (the truth of a simulated contact is
:class:`app.truth.Truth`), shared by :mod:`app.live.session`, :mod:`app.live.modes`,
:mod:`app.live.pipeline` and :mod:`app.live.gui`. :class:`Settings` is made from the control
table (:func:`app.live.controls.settings_controls`: one field per setting control).
"""

from __future__ import annotations

from dataclasses import dataclass, field, make_dataclass
from enum import StrEnum

import numpy as np

from app.live import controls as C
from app.live.controls import (  # noqa: F401  (the ranges, re-exported)
    DIRECT_BUDGET_RANGE,
    MAX_FORCE,
    SNR_RANGE,
    TILT_LIMIT_DEG,
)
from app.truth import Truth
from estimator import ContactEstimate, Landscape, Verdict

MODES = ("static", "moving", "replay", "log", "live")
"""What a session shows: a simulated contact the person sets, the moving-arm scenario, the
replay of real Franka Panda touches (``--robot panda``, needs the franka_contacts data),
the replay of a recorded log (``--log FILE``, :mod:`app.live.logmode`), or a running robot's
ROS 2 topics (``--live``, :mod:`app.live.livefeed`)."""
LANDSCAPE_SIZE = (96, 256)  # (n_phi, n_s) of the heat map grid
MOVING_NOISE_STD = 0.03  # [N m] the momentum observer's residual without contact (test_sim)
MOVING_MIN_TORQUE = 0.5  # [N m] moving arm: below this the observer's lag is not a contact
ERROR_HISTORY = 600  # points kept for the error plot


# ---------------------------------------------------------------------------- records
@dataclass(frozen=True)
class ContactSpec:
    """The contact the person sets, in link coordinates (it stays on its link)."""

    segment: int
    """Backbone segment index (one cylinder of the arm)."""
    t: float
    """[m] Axial offset from the segment start, in [0, length]."""
    phi: float
    """[rad] Force angle (estimator convention: u = cos(phi) x + sin(phi) y of the segment
    frame); the force enters the surface at axis - radius u."""
    magnitude: float
    """[N] |F| >= 0."""
    tilt: float = 0.0
    """[rad] Turn of the force away from radial within the plane normal to the link
    (0: radial, as the method assumes; anything else breaks its assumption)."""


class Status(StrEnum):
    """What a view says of its estimate (the status strip's word; a str, its text)."""

    LOCATED = "LOCATED"
    AMBIGUOUS = "AMBIGUOUS"
    """Located, but the place is not unique (the view's ``ambiguity`` says how)."""
    NO_CONTACT = "NO CONTACT"
    MODEL_DOES_NOT_FIT = "MODEL DOES NOT FIT"
    """The estimate's torques are not those of the force model (the strip's word, from the
    estimate's reason codes; the view's own status is LOCATED or AMBIGUOUS then)."""
    ERROR = "ERROR"


def _settings_class():
    """:class:`Settings` from the control table: one field per setting control, its key the
    field's name, its default the control's."""
    fields = [(c.key, type(c.default), field(default=c.default)) for c in C.settings_controls()]
    cls = make_dataclass("Settings", fields, frozen=True)
    cls.__module__ = __name__
    lines = "\n".join(f"    {c.key}: {c.label}" + (f" ({c.hint})" if c.hint else "")
                      for c in C.settings_controls())
    cls.__doc__ = ("How the torques are measured and estimated: one field per setting of the "
                   "control table (app.live.controls), its default the control's.\n\n" + lines)
    return cls


Settings = _settings_class()
"""How the torques are measured and estimated (fields: the setting controls' keys)."""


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


@dataclass(frozen=True)
class ControlState:
    """What the panel's controls show after an update: the session's state, whatever mode
    plays (the static contact and settings while the moving arm runs, too)."""

    settings: Settings
    contact: ContactSpec
    """The first contact (the static mode's)."""
    second: ContactSpec
    """The second contact (shown whether on or off)."""
    second_on: bool
    ignored: frozenset
    """Control keys the current mode ignores (the panel disables them)."""
    moving_speed: float = 1.0
    """[x real time] The moving arm's speed."""
    moving_loop: bool = True
    two_refusal: str = ""
    """Why the two-contact estimator cannot run with these settings ("" where it can)."""
    replay_index: int | None = None
    """The touch the replay shows (None: not replaying)."""


@dataclass(frozen=True)
class PanelSetup:
    """What the panel is built from, once (the robot's facts and the modes' offers); every
    later change comes in a :class:`View`."""

    robot: object
    """The :class:`estimator.RobotModel` (its segments' names, for the link dropdowns)."""
    joints: tuple[JointInfo, ...]
    modes: tuple[tuple[str, str], ...]
    """(name, dropdown label) of every mode this session can show, in order."""
    replay_available: bool
    replay_message: str
    """What the replay shows, or why it is unavailable."""
    replay_labels: tuple[str, ...]
    """The touches as the dropdown lists them (empty: no replay)."""
    log: LogInfo | None
    """The loaded log (None: none)."""
    moving_hint: str
    """The moving arm's story, or why there is none."""
    mode: str
    """The mode the session starts in."""
    q: np.ndarray
    """[rad] (nq,) The pose it starts with (the joint sliders' initial values)."""
    controls: ControlState
    """The controls' initial values."""
    live: LiveInfo | None = None
    """The live source (``--live``; None: none)."""


@dataclass(frozen=True, eq=False)  # holds arrays
class PairMap:
    """The pair profile over (s1, s2) (:func:`app.live.pairmap.pair_map`): how well two
    normal forces at s1 and s2 explain the torques, on the estimator's coarse pair grid."""

    s: np.ndarray
    """(n,) Backbone coordinates of both axes, uniform in [0, 1]."""
    cost: np.ndarray
    """(n, n) Pair profile, 1 - cos in [0, 1], symmetric; 1 where the two points are
    closer than the estimator's separation (one contact patch)."""
    samples: int
    """Samples of the estimator's pair grid the map was resampled from."""


@dataclass(frozen=True)
class Observability:
    """Which links a probe contact can locate at one configuration."""

    q: np.ndarray
    """[rad] (nq,) The configuration probed."""
    status: tuple[str, ...]
    """Per segment: "ok", "valley" (a flat valley: too few joints respond) or "no torque"."""
    seconds: float
    """[s] Time the probes took."""

    def locatable(self, segment: int) -> bool:
        return self.status[segment] == "ok"


class ReplayUnavailable(ValueError):
    """The Franka replay cannot run: not the Panda, or its data is missing (the message
    says which and where the data was looked for)."""


@dataclass(frozen=True)
class ReplayInfo:
    """Which real touch a replay view shows (``app.franka.replay.ReplayItem``)."""

    index: int
    """Position of the touch in the replay list (0-based)."""
    count: int
    """Touches in the list."""
    label: str
    """"link k: file (config c)", as the touch dropdown shows it."""
    true_link: int
    """The touched link, 1..7 (the only ground truth of the data)."""
    true_body: str
    """MJCF body of the touched link (to highlight)."""
    true_segments: tuple[int, ...]
    """Backbone segments of that body."""
    true_span: tuple[float, float]
    """(s_lo, s_hi): where that link lies along the backbone."""
    estimated_link: int | None
    """The estimate's link, 1..7 (None: no estimate)."""
    note: str
    """The replay item's one-line note (true vs estimated link, ambiguity, residual)."""
    source_file: str
    """The touch's source csv in the original data set."""


@dataclass(frozen=True)
class LogInfo:
    """Where a log replay stands (:class:`app.live.logmode.LogReplayMode`)."""

    label: str
    """The log's name."""
    index: int
    """Position on the timeline, 0..count - 1."""
    count: int
    """Samples on the timeline (the log's, or every ``stride``-th of a long log)."""
    sample: int
    """Index of this sample in the log."""
    samples: int
    """Samples in the log."""
    time: float
    """[s] The sample's log time."""
    span: tuple[float, float]
    """[s] (first, last) log time."""
    playing: bool
    """Whether the timeline plays."""
    speed: float
    """[x real time] Play speed."""
    effort: str
    """"external" or "measured" (tau_ext by the momentum observer), as replayed."""
    tare: str
    """The rest windows the bias was taken from, one line ("none": no tare)."""
    touched: str = ""
    """MJCF body the log says was touched (a Franka touch); "": not known."""
    noise_source: str = "--noise-std"
    """Where the estimator's noise level comes from."""
    settling: bool = False
    """The momentum observer still settles at this sample (effort "measured", the log's
    first 5 / gain seconds): no detection, as in ``torque-contact analyze``."""

    contacts: tuple[tuple[int, int, float, float], ...] = ()
    """(first, last timeline position, start [s], end [s]) of each stretch the detector calls
    a contact, played from the log's start (:func:`app.live.logmode.contact_spans`)."""


@dataclass(frozen=True)
class LiveInfo:
    """Where the live view stands (:class:`app.live.modes.LiveMode`)."""

    label: str
    """The topics, the DDS domain and the QoS."""
    following: bool
    """True: the newest sample shows; False: paused (or scrubbed back)."""
    back: float
    """[s] How far before the pause the sample shown arrived (0 while following)."""
    span: float
    """[s] Arrival time the buffer covers (the scrub range)."""
    time: float | None
    """[s] Header stamp of the sample shown (None: none yet)."""
    step: int
    """Index of the sample shown in the stream (-1: none yet)."""
    event: str
    """The estimator's ``last_event`` for that sample."""
    counts: object
    """The source's :class:`app.live.livefeed.LiveCounts`."""
    timeline: tuple[np.ndarray, np.ndarray, np.ndarray]
    """(t [s] before the sample shown, |tau_ext| [N m], estimated |F| [N], 0 without a
    contact) over the buffered seconds up to the sample shown: the scrolling timeline."""
    lag: float | None = None
    """[s] Wall time from the estimate of the sample shown to this view (None: none)."""
    window: float = 180.0
    """[s] How far back the buffer keeps entries (the scrub slider's range)."""
    stamp_lag: float | None = None
    """[s] From the sample's header stamp to its estimate (this machine's clock minus the
    publisher's: the input's lag when the two clocks agree, as ROS 2 stamps with the system
    clock; None: none)."""


@dataclass(frozen=True)
class View:
    """Everything the scene and the panel show after one update."""

    update_id: int
    """Counts updates of this session (1, 2, ...)."""
    mode: str
    """One of :data:`MODES`: "static" (the person sets the contact), "moving" (the obstacle
    scenario plays), "replay" (a recorded Franka touch: no simulation, no added noise, no
    true point) or "log" (a recorded log on a timeline)."""
    q: np.ndarray
    """[rad] (nq,) Configuration."""
    geom_pos: np.ndarray
    """[m] (ngeom, 3) World positions of the MJCF geoms (MuJoCo kinematics)."""
    geom_wxyz: np.ndarray
    """(ngeom, 4) World orientations of the MJCF geoms."""
    backbone: np.ndarray
    """[m] (nseg, 2, 3) Start and end of every segment axis, world frame."""
    contact: ContactSpec | None
    """The contact in link coordinates (None in the moving mode)."""
    truth: Truth | None
    """The simulated contact (None: no contact, e.g. the moving arm in free motion)."""
    tau_true: np.ndarray
    """[N m] (nv,) Noise-free external torques (replay: unknown; the measurement)."""
    tau_measured: np.ndarray
    """[N m] (nv,) What the estimator got."""
    sigma: float
    """[N m] Noise standard deviation used (0: noise off, or no torque to scale it by)."""
    estimate: ContactEstimate | None
    """The estimator's answer; None = "no contact"."""
    status: Status
    """LOCATED, AMBIGUOUS (:attr:`ambiguity` says how), NO CONTACT or ERROR."""
    reason: str
    """Why (empty when located)."""
    event: str
    """The estimator's last_event in tracking mode ("onset", "local", ...), else the method."""
    errors: tuple[float, float, float] | None
    """(location [mm], direction [deg], amplitude [%]) of estimate vs truth, or None."""
    threshold: float
    """[N m] Detection threshold |tau_ext| must exceed."""
    landscape: Landscape | None
    """cost(s, phi) and the profile (None without torque or when switched off)."""
    image: np.ndarray | None
    """(H, W, 3) uint8 heat map with markers (None when there is no landscape)."""
    valley_lines: np.ndarray
    """[m] (M, 2, 3) Backbone stretches where the contact could be: the estimate's flat
    valleys and its interval of s within the noise."""
    history: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    """(t [s], location [mm], direction [deg], amplitude [%]) of the updates since the last
    contact onset (tracking and moving modes; empty otherwise)."""
    sim_time: float | None
    """[s] Scenario time in the moving mode."""
    obstacle: tuple[float, float, float, float] | None
    """(x, y, radius, height) [m] of the post in the moving mode."""
    timings: dict[str, float] = field(default_factory=dict)
    """[s] Time of each stage of this update (snap, sim, estimate, landscape, image)."""
    message: str = ""
    """A note for the person (e.g. why an input was clamped)."""
    noise_on: bool = False
    """Whether noise was asked for (sigma may still be 0: SNR noise of a zero torque)."""
    replay: ReplayInfo | None = None
    """The recorded touch shown (replay mode only)."""
    log: LogInfo | None = None
    """Where the log replay stands (log mode only)."""
    truths: tuple[Truth, ...] = ()
    """Every simulated contact (the first is ``truth``; two with the second contact on)."""
    second: ContactSpec | None = None
    """The second contact in link coordinates (None: off, or not the static mode)."""
    max_contacts: int = 1
    """The estimator's ``max_contacts`` for this view (2: the one-vs-two test ran)."""
    contact_errors: tuple[tuple[float, float, float] | None, ...] = ()
    """Per estimated contact (``estimate.contacts`` order), (location [mm], direction [deg],
    amplitude [%]) against the nearest true contact (by surface point), or None."""
    pair_map: PairMap | None = None
    """The (s1, s2) landscape when two contacts are estimated (and Landscape is on)."""
    two_note: str = ""
    """Why the two-contact estimator cannot run here ("" where it can)."""
    ambiguity: str = ""
    """The kind of an AMBIGUOUS status: "valley", "rival" or "uncertain" ("" otherwise)."""
    controls: ControlState | None = None
    """What the panel's controls show (the session fills it in)."""
    verdict: Verdict | None = None
    """The estimate's :func:`estimator.verdict` (word, codes, sentence, links; None: ERROR),
    the one source of the strip's word and the Status / Reason readouts."""
    live: LiveInfo | None = None
    """Where the live view stands (live mode only)."""

    @property
    def status_text(self) -> str:
        """The status as the readout writes it: the verdict's word and codes,
        "AMBIGUOUS (rival)", "MODEL DOES NOT FIT (model_rejected)", "LOCATED", ..."""
        if self.verdict is not None:
            return self.verdict.label
        return f"{self.status} ({self.ambiguity})" if self.ambiguity else str(self.status)
