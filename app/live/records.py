"""The records of the app: what a person sets, what a mode measures, what a view shows.

No viser and no MuJoCo here: plain frozen dataclasses and the ranges of the inputs (the
truth of a simulated contact is :class:`app.truth.Truth`), shared
by :mod:`app.live.session`, :mod:`app.live.modes`, :mod:`app.live.pipeline` and
:mod:`app.live.controls`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.truth import Truth
from estimator import ContactEstimate, Landscape

HOME_POSES: dict[str, tuple[float, ...]] = {
    # Bent poses where most links can be located (a straight arm is singular).
    "lwr7": (0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1),
    "planar4": (0.5, 0.7, -0.9, 0.8),
    "panda": (0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8),
}
"""[rad] Start configuration per known robot; other robots start mid-range, bent."""

TILT_LIMIT_DEG = 80.0  # [deg] the tilt slider's range and the arrow handle's limit
MODES = ("static", "moving", "replay", "log")
"""What a session shows: a simulated contact the person sets, the moving-arm scenario, the
replay of real Franka Panda touches (``--robot panda``, needs the franka_contacts data), or
the replay of a recorded log (``--log FILE``, :mod:`app.live.logmode`)."""
LANDSCAPE_SIZE = (96, 256)  # (n_phi, n_s) of the heat map grid
MAX_FORCE = 100.0  # [N] largest force the magnitude control offers
SNR_RANGE = (-10.0, 60.0)  # [dB] the noise control's range
DIRECT_BUDGET_RANGE = (20, 5000)  # DIRECT evaluations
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


@dataclass(frozen=True)
class Settings:
    """How the torques are measured and estimated."""

    method: str = "profile"
    """Global search: "profile" (phi eliminated exactly) or "direct" (the paper's DIRECT)."""
    force_model: str = "normal"
    """"normal" (the paper's: only the normal force acts) or "cone" (experimental: the force
    may lean off the normal within a friction cone of coefficient 0.5)."""
    direct_maxeval: int = 1000
    """Evaluation budget of DIRECT."""
    tracking: bool = False
    """True: ContactEstimator.update (global on onset, local steps after); False: a fresh
    global ContactEstimator.estimate on every change."""
    noise_on: bool = True
    """Add white sensor noise to the simulated torques."""
    snr_db: float = 40.0
    """[dB] Signal-to-noise ratio of that noise (sigma = rms(tau) / 10^(snr/20))."""
    landscape: bool = True
    """Compute the objective landscape (heat map and profile) on every change."""
    two_contacts: bool = False
    """Run the estimator with ``max_contacts=2`` even with one simulated contact (it is on
    anyway while the second contact is): one contact should stay one."""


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


@dataclass(frozen=True)
class View:
    """Everything the scene and the panel show after one update."""

    update_id: int
    """Counts updates of this session (1, 2, ...)."""
    mode: str
    """"static" (the person sets the contact), "moving" (the obstacle scenario plays) or
    "replay" (a recorded Franka touch: no simulation, no added noise, no true point)."""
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
    status: str
    """"LOCATED", "AMBIGUOUS (valley|rival|uncertain)", "NO CONTACT" or "ERROR"."""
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
