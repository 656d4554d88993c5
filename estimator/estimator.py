"""ContactEstimate and ContactEstimator: the public face of the method."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import ambiguity, cone, multi, pair, search
from .detection import ContactDetector, DetectionThresholds
from .errors import EstimatorError, check_choice, check_int, check_real, check_vector
from .model import RobotModel
from .objective import (
    Measurement,
    best_over_phi,
    cost_at,
    measure,
    predicted_torque,
    profile_cost,
)
from .options import (
    FORCE_MODELS,
    MAX_CONE_SAMPLES,
    MAX_LANDSCAPE_CELLS,
    MAX_PROFILE_SAMPLES,
    MAX_TORQUE,
    METHODS,
    EstimatorOptions,
)

# [N m] |tau_ext| at or below this is no torque at all: its squares underflow, and
# (noise_std / |tau_ext|)^2 stays finite for any noise_std <= MAX_TORQUE.
TINY_TORQUE = 1e-100
# Grid samples on each side of a watched minimum that a tracking step looks at: the minimum
# follows the lowest of them (ContactEstimator._watched_rival).
WATCH_REACH = 2
_WATCH_AROUND = np.arange(-WATCH_REACH, WATCH_REACH + 1)
_WATCH_WALK = 8  # rounds of following a watched basin downhill per step, at most
# The grid minima a tracked contact watches for rivals (ContactEstimator._watch_list).
MAX_WATCHED = 16
_EMPTY_SAMPLES = np.zeros((0, 2))
_EMPTY_SAMPLES.setflags(write=False)


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


REASON_CODES = ("valley", "rival", "uncertain", "coaxial", "model_rejected",
                "implausible_force")
"""Every code a Reason can carry, gravest ambiguity first (ContactEstimate.reasons)."""


@dataclass(frozen=True)
class Reason:
    """One machine-readable reason to doubt an estimate, with its sentence."""

    code: str
    """One of REASON_CODES: "valley" (a flat valley: too few joints respond), "rival" (another
    stretch of the arm fits within the tolerance), "uncertain" (the best's own basin is wider
    than ``ambiguity_distance``), "coaxial" (at a link boundary where both links sit on one
    joint axis: link k or k + 1), "model_rejected" (the fit test rejects a normal force at one
    point within the sensor noise: ``fit_pvalue`` < 0.001), "implausible_force" (the
    least-squares amplitude exceeds ``max_force``: the explanation needs a lever arm near a
    joint axis)."""
    detail: str
    """Human-readable sentence."""
    bodies: tuple[str, ...] = ()
    """The MJCF bodies the reason names (the rival's, the valley's, the coaxial pair)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Candidate:
    """One explanation of the torques: a radial force at a backbone point."""

    s: float
    """Normalized backbone coordinate, [0, 1]."""
    phi: float
    """[rad] Force direction angle about the segment axis, in [-pi, pi)."""
    body: str
    """MJCF name of the touched body."""
    segment: int
    """Backbone segment index."""
    point: np.ndarray
    """[m] (3,) Point on the backbone (cylinder axis), world frame."""
    surface_point: np.ndarray
    """[m] (3,) Where the force enters the cylinder surface: point - radius * u."""
    force: np.ndarray
    """[N] (3,) Force on the robot, world frame."""
    cost: float
    """Objective 1 - cos(angle between measured and explained torque) at this point."""
    kind: str = "minimum"
    """"minimum" (a local minimum of the profile), "valley_end" (an end of a flat valley) or
    "interval_end" (an end of the best's basin within the noise)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Contact(Candidate):
    """One of the contacts an estimate explains the torques with (``ContactEstimate.contacts``).
    ``cost`` is the whole estimate's."""

    amplitude: float = 0.0
    """[N] The force's normal component."""
    tau_explained: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(0)))
    """[N m] (nv,) The joint torques this contact's force makes."""
    ambiguous: bool = False
    """True when another place for this contact fits within the tolerance."""
    ambiguity: str = ""
    """Gravest kind for this contact: "valley", "rival", "uncertain" or "" (as
    ContactEstimate.ambiguity)."""
    candidates: tuple[Candidate, ...] = ()
    """Other places for this contact that fit about as well (for two contacts: valley and
    interval ends with the other contact fixed, and this contact's member of each rival
    pair)."""
    interval: tuple[float, float] = (0.0, 0.0)
    """(s_lo, s_hi) of this contact's stretch within the noise tolerance."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class ContactEstimate(Candidate):
    """The best explanation of one torque measurement, and how it was found."""

    amplitude: float = 0.0
    """[N] The force's normal component (= |force| for the normal force model)."""
    ambiguous: bool = False
    """True when another explanation 2 cm or more away fits within the tolerance."""
    reason: str = ""
    """Why the estimate is ambiguous (empty otherwise)."""
    ambiguity: str = ""
    """The gravest kind of ambiguity found: "valley" (a flat valley: too few joints respond),
    "rival" (another stretch of the arm fits within the noise), "uncertain" (the best's own
    basin is wider than ``ambiguity_distance`` at this noise), or "" (none)."""
    candidates: tuple[Candidate, ...] = ()
    """The other explanations that fit about as well, best first (valley ends included)."""
    valleys: tuple[tuple[float, float], ...] = ()
    """(s_lo, s_hi) of flat stretches of the profile at the best level."""
    interval: tuple[float, float] = (0.0, 0.0)
    """(s_lo, s_hi): the stretch around the best s that fits within the noise tolerance
    (a confidence interval of s; for a tracking step whose basin spans less than half the
    ambiguity distance, just (s, s))."""
    tau_explained: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(0)))
    """[N m] (nv,) Joint torques the estimated force makes."""
    tau_norm: float = 0.0
    """[N m] |tau_ext| of the measurement."""
    evaluations: int = 0
    """Objective evaluations spent (profile samples count one each)."""
    solve_time: float = 0.0
    """[s] Wall time of the search, kinematics included."""
    method: str = "profile"
    """"profile", "direct", "cone" (global searches), "local" (a tracking step), "pair" (a
    global two-contact estimate) or "pair_local" (a tracking step on a pair)."""
    samples: np.ndarray = field(default_factory=lambda: _frozen(np.zeros((0, 2))))
    """(N, 2) The (s, phi) points the search evaluated (the profile's grid at its best phi;
    filled for the profile method only with ``keep_samples=True``). The "direct" method also
    samples the profile to judge ambiguity; ``evaluations`` and ``samples`` are DIRECT's own."""

    noise_std: float = 0.0
    """[N m] The per-joint noise level the ambiguity tolerance was judged with (the option,
    or the residual-implied level with ``noise_from_residual``)."""
    fit_pvalue: float = float("nan")
    """Goodness of fit of the normal-force model: P(chi2_{nv-p} > |tau_ext - tau_explained|^2
    / sigma^2) with sigma the ``noise_std`` option (the sensor noise) and p the fitted numbers
    (3; 2 on a planar arm). Below 0.001 the torques are not explained by a normal force at
    one point within the noise (friction, several contacts, a wrong model). nan when
    ``noise_std`` is 0 or for a tracking step whose basin spans less than half the
    ambiguity distance (the plain local step)."""

    reasons: tuple[Reason, ...] = ()
    """Every reason to doubt this estimate, machine-readable (``codes``), gravest ambiguity
    first; empty when the estimate stands as it is. Filled for global searches and for
    tracking steps of an ambiguous contact (judged as the global search judges); the plain
    local step (an unambiguous basin) carries "implausible_force" only."""

    contacts: tuple[Contact, ...] = ()
    """The contacts the torques are explained with, one or two (``max_contacts=2``), the
    strongest first; the top-level point, force and candidates are the first's. For one
    contact it holds that one (filled from this estimate's own fields)."""
    rival_pairs: tuple[tuple[Candidate, Candidate], ...] = ()
    """Two contacts: other pairs of points that explain the torques about as well, 2 cm or
    more away from the estimate's pair, best first."""
    selection: str = ""
    """With ``max_contacts=2``: how the number of contacts was chosen (the one-contact and
    the two-contact fit tests, ``split_significance``); empty otherwise."""

    def __post_init__(self):
        if not self.contacts:  # one contact: it is this estimate
            object.__setattr__(self, "contacts", (_own_contact(vars(self)),))

    @property
    def codes(self) -> tuple[str, ...]:
        """The codes of ``reasons``, e.g. ("rival", "model_rejected")."""
        return tuple(r.code for r in self.reasons)

    @property
    def model_fits(self) -> bool:
        """False when ``fit_pvalue`` rejects the normal-force model at the 0.001 level."""
        return not (self.fit_pvalue < 1e-3)

    @property
    def residual_angle_deg(self) -> float:
        """[deg] Angle between measured and explained torque vectors."""
        return float(np.degrees(np.arccos(np.clip(1.0 - self.cost, -1.0, 1.0))))


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Landscape:
    """cost(s, phi) on a regular grid, for plots (the paper's Figs. 4 and 7)."""

    s: np.ndarray
    """(ns,) Backbone coordinates."""
    phi: np.ndarray
    """[rad] (nphi,)"""
    cost: np.ndarray
    """(nphi, ns) Objective, 1 - cos, in [0, 2]; 1 where a force makes no torque."""
    profile: np.ndarray
    """(ns,) Best cost over phi at each s (exact, phi eliminated in closed form)."""
    profile_phi: np.ndarray
    """[rad] (ns,) The phi that attains it."""
    boundaries: np.ndarray
    """(nseg + 1,) s of the segment boundaries."""
    force_model: str = "normal"
    """The force model of ``cost`` and ``profile``: "normal" or "cone"."""
    profile_normal: np.ndarray | None = None
    """(ns,) The normal model's profile at the same s (= ``profile`` for the normal model),
    so that the two models can be compared on the same torques."""


# The fields a one-contact estimate's Contact takes from the estimate (kind: "minimum").
_CONTACT_FIELDS = ("s", "phi", "body", "segment", "point", "surface_point", "force", "cost",
                   "amplitude", "tau_explained", "ambiguous", "ambiguity", "candidates",
                   "interval")


def _own_contact(values: dict) -> Contact:
    """The Contact of a one-contact estimate with these field values: its own fields'."""
    return search.filled(Contact, {**{name: values[name] for name in _CONTACT_FIELDS},
                             "kind": "minimum"})


def _torque_norm(tau_ext: np.ndarray) -> float:
    """[N m] |tau_ext|, 0 below TINY_TORQUE (the same "no contact" answer everywhere)."""
    norm = float(np.linalg.norm(tau_ext))
    return norm if norm > TINY_TORQUE else 0.0


def _fit_pvalue(resid: float, noise_std: float, dof: int) -> float:
    """P(chi2_dof > (resid / noise_std)^2); nan when the noise is unknown or dof < 1. A
    ratio beyond float range is a certain rejection (0), not an overflow."""
    if not (noise_std > 0 and dof > 0):
        return float("nan")
    ratio = float(resid) / noise_std  # Python floats overflow to inf, silently
    return ambiguity.chi2_sf(ratio * ratio, dof)


def _options(options, kwargs: dict) -> EstimatorOptions:
    """The EstimatorOptions from either ``options`` or keywords (not both)."""
    if options is None:
        return EstimatorOptions.from_dict(kwargs)
    if not isinstance(options, EstimatorOptions):
        raise EstimatorError(
            f"options: expected an EstimatorOptions or None, got {type(options).__name__}"
        )
    if kwargs:
        raise EstimatorError(
            f"options: expected an EstimatorOptions or keywords, got both (keywords "
            f"{sorted(kwargs)}); use dataclasses.replace(options, ...)"
        )
    return options


def _check_cost(robot: RobotModel, o: EstimatorOptions) -> None:
    """Refuse settings whose one estimate would cost more than the bounds allow."""
    samples = robot.total_length / o.grid_spacing  # about the profile's samples
    cap, which = (
        (MAX_CONE_SAMPLES, "MAX_CONE_SAMPLES") if o.force_model == "cone"
        else (MAX_PROFILE_SAMPLES, "MAX_PROFILE_SAMPLES")
    )
    if samples > cap:
        raise EstimatorError(
            f"grid_spacing: expected at most {which} = {cap} profile samples per estimate "
            f"(backbone {robot.total_length:.3f} m / grid_spacing, so grid_spacing >= "
            f"{robot.total_length / cap:.3g} m for the {o.force_model} model), got "
            f"{samples:.3g} samples at grid_spacing={o.grid_spacing:g} m"
        )


class ContactEstimator:
    """Estimates the contact point and force from q and tau_ext (Likar & Zlajpah 2014).

    ``estimate`` is a global search with no memory; ``update`` tracks: a global search on
    contact onset, a local step on the profile afterwards (an ambiguous estimate's windows
    judged as the global search judges the whole profile), and a new global search when
    the cost jumps or the minimum or a window's stretch within reach leaves the windows.

    Args:
        robot: the robot model.
        options: the settings, an :class:`EstimatorOptions` (its fields say what each does
            and what it takes); None: the defaults, changed by ``**kwargs``.
        **kwargs: fields of :class:`EstimatorOptions` (``method="direct"``,
            ``noise_std=0.05``, ...), instead of ``options``.

    Raises:
        EstimatorError: an option of the wrong type or out of range, both ``options`` and
            keywords, or settings whose cost exceeds a bound of estimator.options
            (:data:`MAX_PROFILE_SAMPLES`, :data:`MAX_CONE_SAMPLES` for this robot's
            backbone, :data:`MAX_DIRECT_EVALS`).
    """

    def __init__(self, robot: RobotModel, options: EstimatorOptions | None = None, **kwargs):
        if not isinstance(robot, RobotModel):
            raise EstimatorError(f"robot: expected a RobotModel, got {type(robot).__name__}")
        options = _options(options, kwargs)
        _check_cost(robot, options)
        multi.check_robot(robot, options.max_contacts)
        self.robot = robot
        self.options = options  # the settings (frozen); the attributes below mirror them
        self.method = options.method
        self.grid_spacing = options.grid_spacing
        self.n_polish = options.n_polish
        self.direct_maxeval = options.direct_maxeval
        self.direct_algorithm = options.direct_algorithm
        self.direct_polish = options.direct_polish
        self.noise_std = options.noise_std
        self.confidence = options.confidence
        self.cost_tol = options.cost_tol
        self.ambiguity_distance = options.ambiguity_distance
        self.max_candidates = options.max_candidates
        self.local_window = options.local_window
        self.recheck_every = options.recheck_every
        self.keep_samples = options.keep_samples
        self.local_method = options.local_method
        self.noise_from_residual = options.noise_from_residual
        self.force_model = options.force_model
        self.friction = options.friction
        self.model_error = options.model_error
        self.max_force = options.max_force
        self.thresholds = DetectionThresholds.from_noise(
            robot.nv, options.noise_std, options.min_torque, options.onset_sigmas,
            options.release_ratio,
        )
        self._grid = search.make_grid(robot, self.grid_spacing)
        # The cone model's profile costs a 2-D search per s: a coarser grid, then a polish.
        self._cone_grid = search.make_grid(robot, max(self.grid_spacing, cone.GRID_SPACING))
        self._pair_grid = pair.make_pair_grid(robot) if options.max_contacts == 2 else None
        self.detector = ContactDetector(self.thresholds)
        self.reset()

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Forget the tracked contact (the next ``update`` starts with a global search)."""
        self.detector.reset()
        self.last: ContactEstimate | None = None
        self._steps_since_global = 0
        self.last_event = ""
        self.last_fallback = ""
        self._minima: tuple[tuple[int, float, float], ...] = ()  # the last judged's polished
        # The last global search's watched minima, as grid indices that follow their basins.
        self._watch_idx: np.ndarray = np.zeros(0, dtype=np.intp)
        self._watch_turn = 0  # which watched minimum a tracking step follows next

    def estimate(self, q, tau_ext, method: str | None = None) -> ContactEstimate | None:
        """Global search with no memory. None when |tau_ext| is below the onset threshold
        (or below :data:`TINY_TORQUE`). ``method`` (one of METHODS) overrides the option."""
        t0 = time.perf_counter()
        q, tau_ext = self._check(q, tau_ext)
        if method is not None:
            method = check_choice("method", method, METHODS)
            if self.force_model == "cone" and method != "profile":
                raise EstimatorError(
                    f"method: the friction cone has its own search (force_model 'cone'), "
                    f"expected 'profile', got {method!r}"
                )
        if _torque_norm(tau_ext) <= self.thresholds.on:
            return None
        meas = self._measure(q, tau_ext)
        return self._global(meas, method or self.method, t0)

    def update(self, q, tau_ext) -> ContactEstimate | None:
        """Tracking step. None while there is no contact (with hysteresis).

        ``last_event`` says what happened: "onset", "release", "global" (a fallback to the
        global search), "local" or "" (no contact). For a fallback, ``last_fallback`` says
        why: "ambiguous" (the last estimate was ambiguous, and the cone model's or nlopt's
        local step watches nothing outside its window), "recheck" (``recheck_every``), "edge" (the
        local minimum was on the window's edge, or the best's basin reaches it), "basin" (a
        window around a candidate, a valley or a minimum of the last global search has a
        stretch within reach of the best at its edge, or falls outward there: the
        stretch or a deeper basin may go on beyond it) or "jump" (the local cost jumped:
        the contact moved too far or changed; for an ambiguous estimate, the cost rose by
        more than twice the rival tolerance: a rival outside the windows may have appeared).

        The local step of the profile method: the window of ``local_window`` around the
        previous estimate's interval; where its basin spreads to half the ambiguity distance,
        the basin and its flat valleys judged on the window's samples
        (ambiguity.window_basin; for a rival, only where it has gone: nothing within twice
        the tolerance in the windows below); where that cannot judge, or a minimum the last
        global search polished outside the window comes within twice the tolerance of the
        best, windows around the interval, every valley, every candidate and the last global
        search's polished minima, searched and judged as the global search judges the whole
        profile. The answer then carries the kind, candidates and valleys the global
        search would report, as long as no new stretch within the tolerance appears outside
        the windows (``recheck_every`` bounds how long such a stretch goes unseen).

        With ``max_contacts=2`` a tracked pair takes a local step on both coordinates
        (estimator.multi.track); ``last_event`` is also "second_onset" (a second contact
        appeared: one no longer fits, the global search found two) or "second_release"
        (one of two contacts ended: one fits again), and ``last_fallback`` also "second"
        (a local one-contact step failed the fit test) or "merged" (the pair's points came
        within ``ambiguity_distance``).
        """
        t0 = time.perf_counter()
        q, tau_ext = self._check(q, tau_ext)
        tau_norm = _torque_norm(tau_ext)
        active = self.detector.update(tau_norm)
        if not active or tau_norm == 0.0:
            self.last_event = "release" if self.detector.release else ""
            self.last = None
            return None
        meas = self._measure(q, tau_ext)
        prev = self.last
        self.last_fallback = ""
        if prev is not None and prev.ambiguity and not self._windowed:
            # The cone model's and nlopt's local steps watch nothing outside their window:
            # an ambiguous answer (a valley, a rival, an uncertain basin, whose rivals may
            # lie anywhere) needs the global view every step.
            self.last_fallback = "ambiguous"
        if (prev is not None and self.recheck_every > 0
                and self._steps_since_global >= self.recheck_every):
            self.last_fallback = "recheck"
        if not self.last_fallback and prev is not None and len(prev.contacts) == 2:
            est, self.last_fallback = multi.track(self, meas, prev, t0)
            if est is not None:
                self._steps_since_global += 1
                self.last = est
                return est
        est = None
        if prev is not None and not self.last_fallback:
            est, self.last_fallback = self._local_step(meas, prev, t0)
            if (est is not None and self.options.max_contacts == 2
                    and not multi.fit_test(self, meas, est.cost, 1)[0]):
                est, self.last_fallback = None, "second"  # one contact no longer fits
            if est is not None:
                self._steps_since_global += 1
                self.last_event = "local"
        if est is None:
            est = self._global(meas, self.method, t0)
            self._watch_idx = self._grid_samples(self._minima if est is not None else ())
            self._steps_since_global = 0
            self.last_event = "onset" if prev is None else "global"
            if prev is not None and est is not None and len(est.contacts) != len(prev.contacts):
                self.last_event = "second_onset" if len(est.contacts) == 2 else "second_release"
        self.last = est
        return est

    @property
    def _windowed(self) -> bool:
        """Whether an ambiguous estimate tracks locally (the normal model's profile step)."""
        return self.force_model == "normal" and self.local_method == "profile"

    def _jumped(self, meas: Measurement, prev: ContactEstimate, cost: float) -> bool:
        """The local cost jumped: the contact moved too far or changed."""
        tol_rival, _ = self._tolerances(meas.tau_norm)
        return cost > 2.0 * prev.cost + 4.0 * tol_rival + 1e-6

    def _local_step(self, meas: Measurement, prev: ContactEstimate, t0: float):
        """The tracking step of an estimate with no valley or rival (or of the cone model
        and nlopt: any estimate): the window around it (widened by the half-width of its
        interval; the profile's own step: _local_profile). Returns (estimate or None,
        fallback reason)."""
        window = self.local_window + self.robot.total_length * max(
            prev.s - prev.interval[0], prev.interval[1] - prev.s, 0.0)
        if self.force_model == "cone":  # its own local step, on its own grid
            return self._local_cone(meas, prev, window, t0)
        if self.local_method == "nlopt":
            point, at_edge, evals = search.local_nlopt_search(
                self.robot, meas, prev.s, prev.phi, window
            )
        else:
            return self._local_profile(meas, prev, t0)
        if at_edge:
            return None, "edge"
        if self._jumped(meas, prev, point.cost):
            return None, "jump"
        return self._make(meas, point, "local", evals, t0), ""

    def _local_cone(self, meas: Measurement, prev: ContactEstimate, window: float, t0: float):
        """The cone model's tracking step (cone.cone_local), judged on its window as the
        global search judges the whole profile: the basin at the noise level and its flat
        valleys (ambiguity.window_basin: an "uncertain" interval keeps its ends as
        candidates), then the circumference. Falls back ("basin") where the window cannot
        judge: the basin reaches its edge, or another stretch within the tolerance lies in
        it far from the best."""
        cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
        point, at_edge, evals, win, ends = cone.cone_local(
            self.robot, cm, meas, self._cone_grid, prev.s, window, self.friction,
        )
        if at_edge:
            return None, "edge"
        if self._jumped(meas, prev, point.cost):
            return None, "jump"
        dof, fit_p, noise, tol_rival, tol_flat = self._fit(meas, point, cm)
        amb = ambiguity.window_basin(self.robot, meas, win, point, tol_rival=tol_rival,
                                     tol_flat=tol_flat, distance=self.ambiguity_distance,
                                     max_candidates=self.max_candidates, grid_ends=ends)
        if amb is None:
            return None, "basin"
        amb, _ = cone.circumference(self.robot, cm, point, amb, tol=tol_rival,
                                    distance=self.ambiguity_distance, mu=self.friction)
        reasons = self._global_reasons(meas, point, amb, fit_p, dof)
        return self._make(meas, point, "local", evals, t0, amb, None, noise, fit_p,
                          cone.cone_torque(cm, point), reasons), ""

    def _local_profile(self, meas: Measurement, prev: ContactEstimate, t0: float):
        """The profile's tracking step: the window around the previous estimate (its
        interval's middle; the interval's width and ``local_window`` on each side: a wide
        noise basin's minimum moves widely from step to step), judged with the one-basin
        analysis (ambiguity.window_basin) where the basin spreads to half the ambiguity
        distance; where that cannot judge (another stretch within the tolerance) or a
        minimum the last global search polished outside the window comes within twice the
        tolerance (a rival then out of it), the windowed step judges (_local_judged).

        A rival's step takes this path only where the rival has gone: every sample of the
        windowed step's other windows (around the interval, the candidates, the watched
        minima) more than twice the tolerance above the window's best and no window open
        (search.open_window_edge); otherwise (a first look on those windows alone:
        _rival_stays), and wherever this step would fall back, the windowed step judges.
        Returns (estimate or None, fallback reason)."""
        rival = prev.ambiguity == "rival"
        windows = None
        if rival:
            windows = self._judged_windows(meas, prev)
            if self._rival_stays(meas, prev, windows):
                return self._local_judged(meas, prev, t0, windows)
        lo, hi = min(prev.s, prev.interval[0]), max(prev.s, prev.interval[1])
        point, at_edge, evals, win = search.local_search(
            self.robot, meas, self._grid, 0.5 * (lo + hi),
            self.local_window + (hi - lo) * self.robot.total_length)
        fallback = "edge" if at_edge else "jump" if self._jumped(meas, prev, point.cost) else ""
        if not fallback:
            dof, fit_p, noise, tol_rival, tol_flat = self._fit(meas, point, None)
            if prev.ambiguity and point.cost > prev.cost + 2.0 * tol_rival:
                fallback = "jump"  # the fit got worse beyond the noise: the landscape changed
        if fallback:
            return self._local_judged(meas, prev, t0) if rival else (None, fallback)
        L, distance = self.robot.total_length, self.ambiguity_distance
        # Before the watched minima: a rival that stays is judged whatever they say.
        if rival and not self._rival_gone(windows, win, point, tol_rival, tol_flat):
            return self._local_judged(meas, prev, t0, windows)
        if len(self._watch_idx) and self._watched_rival(meas, win, point.cost + 2.0 * tol_rival):
            return self._local_judged(meas, prev, t0, windows)
        spread = np.abs(win.s[win.cost <= point.cost + tol_rival] - point.s).max(initial=0.0)
        if spread * L < 0.49 * distance:  # the basin spans less than the distance: alone
            return self._make(meas, point, "local", evals, t0), ""
        grid_s = self._grid.s
        amb = ambiguity.window_basin(self.robot, meas, win, point, tol_rival=tol_rival,
                                     tol_flat=tol_flat, distance=distance,
                                     max_candidates=self.max_candidates,
                                     grid_ends=(bool(win.s[0] <= grid_s[0]),
                                                bool(win.s[-1] >= grid_s[-1])))
        if amb is None:
            return self._local_judged(meas, prev, t0, windows)
        reasons = self._global_reasons(meas, point, amb, fit_p, dof)
        return self._make(meas, point, "local", evals, t0, amb, None, noise, fit_p,
                          reasons=reasons), ""

    def _rival_stays(self, meas: Measurement, prev: ContactEstimate, windows) -> bool:
        """A first look, before the local window is searched: a sample of the windowed
        step's windows (``windows``: _judged_windows) outside the one that holds the best
        within twice the rival tolerance (the noise option's) of that window's best sample.
        True sends the step to the windowed judge at once; False is no verdict (the rival
        may still be there: _rival_gone decides)."""
        ranges, prof = windows
        i = int(prof.s.searchsorted(prev.s))
        a, b = next(((a, b) for a, b in ranges if a <= i < b), ranges[0])
        inside = prof.cost[a:b][prof.valid[a:b]]
        if len(inside) == 0:
            return False
        outside = prof.valid.copy()
        outside[a:b] = False
        limit = float(inside.min()) + 2.0 * self._tolerances(meas.tau_norm)[0]
        return bool((prof.cost[outside] <= limit).any())

    def _rival_gone(self, windows, win: search.ProfileGrid, point: search.Point,
                    tol_rival: float, tol_flat: float) -> bool:
        """Whether the windowed step's windows (``windows``: _judged_windows) hold no rival
        of ``point`` (the local window ``win``'s best) within twice the rival tolerance: no
        sample outside ``win`` within it, no basin narrower than the grid (an exact rival's,
        ambiguity.unpolished_minima) that reaches it half the ambiguity distance of arc or
        more away, and no window open (a stretch within reach, or a deeper basin, may go on
        beyond its edge: search.open_window_edge)."""
        ranges, prof = windows
        limit = point.cost + 2.0 * tol_rival
        out = prof.valid & ((prof.s < win.s[0]) | (prof.s > win.s[-1]))
        if (prof.cost[out] <= limit).any():
            return False
        reach = 0.49 * self.ambiguity_distance / self.robot.total_length
        sharp = ambiguity.unpolished_minima(self.robot, prof, [point], limit)
        if any(p.cost <= limit and abs(p.s - point.s) >= reach for p in sharp):
            return False
        return not search.open_window_edge(prof, ranges, point, reach=tol_rival + tol_flat,
                                           margin=4.0 * tol_rival + 1e-6)

    def _grid_samples(self, points) -> np.ndarray:
        """(M,) int: the grid sample nearest each (segment, t [m], s) of ``points`` on its
        own segment (the watched minima's places on the grid)."""
        grid = self._grid
        return np.array([search.segment_nearest(grid.segment, grid.t, k, t) for k, t, _ in points],
                        dtype=np.intp)

    def _watched_rival(self, meas: Measurement, win: search.ProfileGrid, limit: float) -> bool:
        """Whether a minimum the last global search watched, outside the local window
        ``win``, may now reach ``limit``: every watched minimum's sample within the limit;
        and one of them in turn (each every so many steps as there are), followed to the
        lowest of the grid's samples within WATCH_REACH of it on its segment (downhill
        beyond, while that is at the neighbourhood's edge) and judged there by that sample
        and the secant bound of its basin (a basin narrower than the grid, an exact rival's,
        as ambiguity.unpolished_minima bounds it) against sqrt(2 limit). The watched
        minima so follow their basins as the arm and the contact move: an exact rival's
        basin can move several millimetres a step while the contact moves one."""
        grid, idx = self._grid, self._watch_idx
        s_w = grid.s[idx]
        out = np.flatnonzero((s_w < win.s[0]) | (s_w > win.s[-1]))  # inside: win judges it
        if len(out) == 0:
            return False
        if (profile_cost(meas, grid.segment[idx[out]], grid.t[idx[out]])[0] <= limit).any():
            return True
        w = int(out[self._watch_turn % len(out)])
        self._watch_turn += 1
        threshold = math.sqrt(2.0 * max(limit, 0.0))
        n, seg, t_all = len(grid.s), grid.segment, grid.t
        for _ in range(_WATCH_WALK):
            col = np.minimum(np.maximum(idx[w] + _WATCH_AROUND, 0), n - 1)  # (m,)
            k = seg[col]
            c, ok = profile_cost(meas, k, t_all[col])
            own = (ok & (k == seg[idx[w]])).tolist()
            col, c = col.tolist(), c.tolist()
            here = [j for j in range(len(col)) if own[j] and (j == 0 or col[j] != col[j - 1])]
            if not here:
                return False
            j = min(here, key=lambda j: c[j])
            idx[w] = col[j]
            if c[j] <= limit or _secant_bound(c, t_all, col, own, j) <= threshold:
                return True
            if not (j in (0, len(col) - 1) and self._goes_on(col[j], j == 0)):
                return False  # a minimum inside its neighbourhood: followed
        return False  # still downhill after the walk: followed on the next turn

    def _goes_on(self, i: int, down: bool) -> bool:
        """Whether grid sample i has a neighbour of its own segment on that side."""
        seg = self._grid.segment
        j = i - 1 if down else i + 1
        return 0 <= j < len(seg) and seg[j] == seg[i]

    def _judged_windows(self, meas: Measurement, prev: ContactEstimate):
        """(index ranges, windowed ProfileGrid) of the windowed step: +- ``local_window``
        around the best's interval (widened by its width on each side), each valley, each
        candidate and each minimum the last global search polished."""
        lo, hi = min(prev.s, prev.interval[0]), max(prev.s, prev.interval[1])
        spans = [(2.0 * lo - hi, 2.0 * hi - lo),  # a wide noise basin moves widely: its width
                 *prev.valleys, *((c.s, c.s) for c in prev.candidates),
                 *((s, s) for s in self._grid.s[self._watch_idx].tolist())]
        ranges = search.window_ranges(self._grid, spans, self.robot.total_length,
                                      self.local_window)
        return ranges, search.windowed_profile(meas, self._grid, ranges)

    def _local_judged(self, meas: Measurement, prev: ContactEstimate, t0: float,
                      windows=None):
        """The tracking step of an ambiguous estimate (a valley, a rival, an uncertain
        basin): the profile in the windows of _judged_windows (``windows`` where the caller
        has them), polished and judged as the global search judges the whole profile, so
        that the answer carries the same kind, candidates and valleys as long as every
        sample within reach of the best lies inside the windows.

        Returns (estimate or None, fallback reason): "edge" where a window's edge sample
        could extend the best's basin (within reach of the best's level, or falling
        outward to within the jump margin of it), "basin" where a candidate's window shows
        that, "jump" where the cost jumped."""
        ranges, prof = windows if windows is not None else self._judged_windows(meas, prev)
        best, polished, evals = search.polish_minima(self.robot, prof, self.n_polish)
        if best is None:
            return None, "edge"
        if self._jumped(meas, prev, best.cost):
            return None, "jump"
        _, _, _, tol_rival, tol_flat = self._fit(meas, best, None)
        if best.cost > prev.cost + 2.0 * tol_rival:
            return None, "jump"  # the fit got worse beyond the noise: the landscape changed
        open_edge = search.open_window_edge(
            prof, ranges, best, reach=tol_rival + tol_flat,
            margin=4.0 * tol_rival + 1e-6)
        if open_edge:
            return None, open_edge
        evals += sum(b - a for a, b in ranges)
        return self._judge(meas, "local", best, polished, prof, None, evals, None, t0), ""

    def profile(self, q, tau_ext, force_model: str | None = None):
        """The profile (best cost over phi at each grid s) as a search.ProfileGrid: of the
        estimator's force model, or of ``force_model`` ("normal" or "cone") if given (the
        cone model's on its own grid, every sample exact, as a cone.ConeProfile)."""
        q, tau_ext = self._check_nonzero(q, tau_ext, "to draw a profile")
        meas = self._measure(q, tau_ext)
        if self._model(force_model) == "cone":
            cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
            return cone.cone_profile(cm, meas, self._cone_grid, self.friction)[0]
        return search.sample_profile(meas, self._grid)

    def objective(self, q, tau_ext):
        """The objective at this measurement as a plain function ``cost(s, phi) -> float``
        (1 - cos of the angle between measured and predicted torques), for outside
        optimizers (e.g. scipy.optimize.direct) to search the same landscape."""
        q, tau_ext = self._check_nonzero(q, tau_ext, "for an objective")
        meas = self._measure(q, tau_ext)
        locate = self.robot.locate

        def cost(s: float, phi: float) -> float:
            """Raises EstimatorError unless s is a real number in [0, 1] and phi [rad] a
            finite one."""
            s = check_real("s", s, 0.0, 1.0)
            phi = check_real("phi", phi, unit="rad")
            k, t = locate(s)
            return float(cost_at(meas, k, t, phi))

        return cost

    def landscape(self, q, tau_ext, n_s: int = 256, n_phi: int = 128,
                  force_model: str | None = None) -> Landscape:
        """cost(s, phi) on an (n_phi, n_s) grid and the exact profile over the same s, of the
        estimator's force model or of ``force_model`` ("normal" or "cone") if given; the
        normal model's profile always comes along (``Landscape.profile_normal``).

        Sizes are integers >= 1 with ``n_s * n_phi <= MAX_LANDSCAPE_CELLS``."""
        n_s = check_int("n_s", n_s, 1, MAX_LANDSCAPE_CELLS)
        n_phi = check_int("n_phi", n_phi, 1, MAX_LANDSCAPE_CELLS)
        if n_s * n_phi > MAX_LANDSCAPE_CELLS:
            raise EstimatorError(
                f"n_s * n_phi: expected at most MAX_LANDSCAPE_CELLS = {MAX_LANDSCAPE_CELLS}, "
                f"got {n_s} * {n_phi} = {n_s * n_phi}"
            )
        q, tau_ext = self._check_nonzero(q, tau_ext, "for a landscape")
        model = self._model(force_model)
        meas = self._measure(q, tau_ext)
        s = np.linspace(0.0, 1.0, n_s)
        phi = np.linspace(-np.pi, np.pi, n_phi, endpoint=False)
        k, t = self.robot.locate(s)
        normal, normal_phi, _, _ = best_over_phi(meas, k, t)
        if model == "cone":
            cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
            cost = cone.cost_grid(cm, k, t, phi, self.friction)
            grid = search.Grid(k, t, s, np.zeros((0, len(s))))
            prof_c = cone.cone_profile(cm, meas, grid, self.friction)[0]
            prof, prof_phi = prof_c.cost, prof_c.best_phi
        else:
            cost = cost_at(meas, k[None, :], t[None, :], phi[:, None])
            prof, prof_phi = normal, normal_phi
        return Landscape(
            s=_frozen(s), phi=_frozen(phi), cost=_frozen(cost), profile=_frozen(prof),
            profile_phi=_frozen(prof_phi), boundaries=_frozen(self.robot.s_bounds),
            force_model=model, profile_normal=_frozen(normal),
        )

    def _model(self, force_model: str | None) -> str:
        if force_model is None:
            return self.force_model
        return check_choice("force_model", force_model, FORCE_MODELS)

    # ------------------------------------------------------------------ internals
    def _check(self, q, tau_ext):
        q = self.robot.check_q(q)
        tau_ext = check_vector("tau_ext", tau_ext, self.robot.nv)
        if max(map(abs, tau_ext.tolist())) > MAX_TORQUE:  # nv Python floats: fewer calls
            raise EstimatorError(
                f"tau_ext: expected joint torques of magnitude <= {MAX_TORQUE:g} N m, "
                f"got {np.max(np.abs(tau_ext)):.3g} N m"
            )
        return q, tau_ext

    def _check_nonzero(self, q, tau_ext, what: str):
        """_check, and refuse a torque that is zero or below TINY_TORQUE: no contact."""
        q, tau_ext = self._check(q, tau_ext)
        if _torque_norm(tau_ext) == 0.0:
            raise EstimatorError(
                f"tau_ext: expected a nonzero torque (|tau_ext| > {TINY_TORQUE:g} N m) {what}, "
                f"got largest |tau_ext_i| = {np.max(np.abs(tau_ext)):.3g} N m (no contact)"
            )
        return q, tau_ext

    def _measure(self, q: np.ndarray, tau_ext: np.ndarray) -> Measurement:
        """The measurement of a checked (q, tau_ext) (see _check)."""
        return measure(self.robot.backbone_checked(q), tau_ext, self.robot.lengths)

    def _tolerances(self, tau_norm: float) -> tuple[float, float]:
        return ambiguity.rival_tolerance(
            tau_norm, self.noise_std, self.confidence, self.cost_tol, self.model_error
        )

    def _global(self, meas: Measurement, method: str, t0: float) -> ContactEstimate | None:
        if method not in METHODS:
            raise EstimatorError(f"method: expected one of {METHODS}, got {method!r}")
        cm = None
        if self.force_model == "cone":
            cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
            best, polished, prof, evals = cone.cone_search(
                self.robot, cm, meas, self._cone_grid, self.friction, reach=self._cone_reach(meas)
            )
            samples = np.stack([prof.s, prof.best_phi], axis=1) if self.keep_samples else None
        else:
            best, polished, prof, evals = search.profile_search(
                self.robot, meas, self._grid, self.n_polish
            )
            samples = np.stack([prof.s, prof.phi], axis=1) if self.keep_samples else None
        if method == "direct":
            best_d, samples, evals = search.direct_search(
                self.robot, meas, self.direct_maxeval, self.direct_algorithm, self.direct_polish
            )
            best = best_d
        if best is None:  # no sample of the backbone makes any torque
            return None
        return self._judge(meas, method, best, polished, prof, cm, evals, samples, t0)

    def _judge(self, meas, method, best, polished, prof, cm, evals, samples, t0):
        """The estimate of a searched profile: the deeper basins between its samples (normal
        model), the ambiguity analysis on the samples within reach, the fit test, the
        reasons. ``prof`` is the whole profile, or the tracking windows' (the rest invalid)."""
        dof, fit_p, noise, tol_rival, tol_flat = self._fit(meas, best, cm)
        # The nearest samples of the polished minima, looked up once on the whole profile.
        keep_idx = ambiguity.nearest_samples(prof, [best, *polished])
        if cm is None:  # sharp basins between the grid's samples, on the whole profile
            while True:
                more = ambiguity.unpolished_minima(
                    self.robot, prof, [best, *polished], best.cost + tol_rival,
                    exclude_idx=keep_idx, floor=best.cost if method != "direct" else None)
                deeper = min(more, key=lambda p: p.cost, default=best)
                if deeper.cost >= best.cost:
                    break
                # A basin narrower than the grid beat the polished best: it is the best
                # (the old one a polished minimum), and the tolerances follow its cost.
                polished = sorted([best, *polished, *(p for p in more if p is not deeper)],
                                  key=lambda p: p.cost)
                best = deeper
                dof, fit_p, noise, tol_rival, tol_flat = self._fit(meas, best, cm)
                keep_idx = ambiguity.nearest_samples(prof, [best, *polished])
            best_idx = int(keep_idx[0])
            keep_idx = np.concatenate((keep_idx[1:], ambiguity.nearest_samples(prof, more)))
            polished = [*polished, *more]
        else:
            best_idx = int(keep_idx[0])
            keep_idx = keep_idx[1:]
        amb = None
        if cm is None:  # one basin and nothing else within the tolerance: read off directly
            amb = ambiguity.lone_basin(
                self.robot, meas, prof, best, polished,
                np.concatenate(([best_idx], keep_idx)).astype(np.intp), tol_rival=tol_rival,
                tol_flat=tol_flat, distance=self.ambiguity_distance,
                max_candidates=self.max_candidates)
        if amb is None:
            near, src = search.near_profile_with_source(prof, best, tol_rival + tol_flat,
                                                        keep_idx=keep_idx)
            amb = ambiguity.analyze(
                self.robot, meas, near, best, polished, tol_rival=tol_rival,
                tol_flat=tol_flat, distance=self.ambiguity_distance,
                max_candidates=self.max_candidates, refine=False,
                nearest=ambiguity.nearest_on_near(near, src, best_idx, keep_idx,
                                                  [best, *polished]),
            )
        tau = None
        if cm is not None:
            amb, _ = cone.circumference(self.robot, cm, best, amb, tol=tol_rival,
                                        distance=self.ambiguity_distance, mu=self.friction)
            tau = cone.cone_torque(cm, best)
        method = "cone" if cm is not None else method
        reasons = self._global_reasons(meas, best, amb, fit_p, dof)
        self._minima = self._watch_list(prof, best, polished, tol_rival,
                                        (amb.interval, *amb.valleys))
        est = self._make(meas, best, method, evals, t0, amb, samples, noise, fit_p, tau,
                         reasons)
        if self.options.max_contacts == 2:  # one contact, or two (estimator.multi's test)
            return multi.select(self, meas, est, t0)
        return est

    def _watch_list(self, prof, best, polished, tol_rival: float, spans):
        """(segment, t, s) of the polished minima and of the grid minima within the jump
        margin of the best outside ``spans`` (the interval and the valleys, which the
        tracking windows cover; at most MAX_WATCHED, best first): where a rival may appear
        while tracking (update() watches them until the next global search)."""
        idx = search.grid_minima(prof)
        s_idx = prof.s[idx]
        inside = np.zeros(len(idx), dtype=bool)
        for lo, hi in spans:
            inside |= (s_idx >= lo) & (s_idx <= hi)
        idx = idx[~inside & (prof.cost[idx] <= best.cost + 4.0 * tol_rival + 1e-6)]
        idx = idx[prof.cost[idx].argsort()[:MAX_WATCHED]]
        return (*((p.segment, p.t, p.s) for p in polished),
                *zip(prof.segment[idx].tolist(), prof.t[idx].tolist(), prof.s[idx].tolist(),
                     strict=True))

    def _fit(self, meas: Measurement, best: search.Point, cm):
        """(dof, fit p-value, noise [N m], tol_rival, tol_flat) of the best point: the fit
        test and the ambiguity tolerances (the residual-implied noise included)."""
        noise = self.noise_std
        n_fit = 5 if cm is not None else 2 if self.robot.is_planar else 3
        dof = self.robot.nv - n_fit
        cos = 1.0 - best.cost
        resid = meas.tau_norm * math.sqrt(max(0.0, 1.0 - cos * cos))  # [N m] |tau - tau_explained|
        fit_p = _fit_pvalue(resid, self.noise_std, dof)
        if self.noise_from_residual and dof > 0:
            noise = max(noise, resid / math.sqrt(dof))
        tol_rival, tol_flat = ambiguity.rival_tolerance(
            meas.tau_norm, noise, self.confidence, self.cost_tol, self.model_error
        )
        return dof, fit_p, noise, tol_rival, tol_flat

    def _global_reasons(self, meas, best, amb, fit_p: float, dof: int) -> list[Reason]:
        """The ambiguity kinds found, the coaxial boundary and the fit test, as Reasons."""
        out = []
        kind_of = {"valley": "valley_end", "uncertain": "interval_end", "rival": "minimum"}
        for code, text in amb.parts if amb.candidates else ():
            segs = [c.segment for c, k in amb.candidates if k == kind_of[code]]
            out.append(Reason(code, text, self._bodies(segs)))
        coax = ambiguity.coaxial_boundary(self.robot, meas, best, self.ambiguity_distance)
        if coax is not None:
            parent, child, joint = coax
            out.append(Reason(
                "coaxial", f"coaxial: {parent} or {child}: both sit on joint {joint}'s axis "
                f"here, and a force through that axis makes no torque on joint {joint}",
                (parent, child)))
        if fit_p < 1e-3:
            out.append(Reason(
                "model_rejected", f"the torques are not those of one normal force at one point "
                f"within the sensor noise (fit p = {fit_p:.1e}, {dof} dof)"))
        return sorted(out, key=lambda r: REASON_CODES.index(r.code))

    def _bodies(self, segments) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.robot.segments[k].body for k in segments))

    def _cone_reach(self, meas: Measurement):
        """cost -> the margin the ambiguity analysis looks within, above a best of that cost
        (the tolerance of _global, the residual-implied noise included)."""
        dof = self.robot.nv - 5

        def reach(cost: float) -> float:
            noise = self.noise_std
            if self.noise_from_residual and dof > 0:
                cos = 1.0 - cost
                noise = max(noise, meas.tau_norm * np.sqrt(max(0.0, 1.0 - cos * cos) / dof))
            tol_rival, tol_flat = ambiguity.rival_tolerance(
                meas.tau_norm, noise, self.confidence, self.cost_tol
            )
            return tol_rival + tol_flat

        return reach

    def _explain(self, meas: Measurement, p: search.Point):
        """(phi wrapped, point, surface point, force) of a Point, world frame."""
        k = p.segment
        R = meas.state.R_world_segment[k]
        if p.tangential != (0.0, 0.0):  # the cone model's friction part
            c, s = np.cos(p.phi), np.sin(p.phi)
            u = c * R[:, 0] + s * R[:, 1]
            point = meas.state.origin[k] + p.t * R[:, 2]
            surface = point - self.robot.radii[k] * u
            f_z, f_c = p.tangential
            force = p.amplitude * u + f_z * R[:, 2] + f_c * np.cross(R[:, 2], u)
            return float(np.arctan2(s, c)), _frozen(point), _frozen(surface), _frozen(force)
        # Three-vectors in scalar arithmetic: the same products and sums as numpy's, per
        # component, at a fraction of the calls; the three are slices of one read-only array.
        c, s = math.cos(p.phi), math.sin(p.phi)
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = R.tolist()  # rows: world x, y, z
        o0, o1, o2 = meas.state.origin[k].tolist()
        t, r, f = p.t, float(self.robot.radii[k]), p.amplitude
        u0, u1, u2 = c * x0 + s * y0, c * x1 + s * y1, c * x2 + s * y2
        p0, p1, p2 = o0 + t * z0, o1 + t * z1, o2 + t * z2
        out = np.array([p0, p1, p2, p0 - r * u0, p1 - r * u1, p2 - r * u2,
                        f * u0, f * u1, f * u2])  # point [m], surface point [m], force [N]
        out.setflags(write=False)
        return float(np.arctan2(s, c)), out[0:3], out[3:6], out[6:9]

    def _candidate(self, meas: Measurement, p: search.Point, kind: str) -> Candidate:
        phi, point, surface, force = self._explain(meas, p)
        return search.filled(Candidate, dict(
            s=p.s, phi=phi, body=self.robot.segments[p.segment].body, segment=p.segment,
            point=point, surface_point=surface, force=force, cost=p.cost, kind=kind,
        ))

    def _make(self, meas, p, method, evals, t0, amb=None, samples=None, noise=None,
              fit_p=float("nan"), tau=None, reasons=()):
        phi, point, surface, force = self._explain(meas, p)
        reasons = list(reasons)
        if p.amplitude > self.max_force:
            reasons.append(Reason(
                "implausible_force", f"implausible force: {p.amplitude:.0f} N exceeds "
                f"max_force {self.max_force:.0f} N (a lever arm near a joint axis)",
                (self.robot.segments[p.segment].body,)))
        cands = tuple(self._candidate(meas, q, kind) for q, kind in amb.candidates) if amb else ()
        # A fresh array (the normal force's torque) or a copy (the caller's), read-only.
        tau = (predicted_torque(meas.state, p.segment, p.t, p.phi, p.amplitude) if tau is None
               else np.array(tau, dtype=float))
        tau.setflags(write=False)
        values = dict(
            s=p.s, phi=phi, body=self.robot.segments[p.segment].body, segment=p.segment,
            point=point, surface_point=surface, force=force, cost=p.cost, kind="minimum",
            amplitude=p.amplitude,
            ambiguous=bool(cands),
            reason=amb.reason if cands else "",
            ambiguity=amb.kind if cands else "",
            candidates=cands,
            valleys=amb.valleys if amb else (),
            interval=amb.interval if amb else (p.s, p.s),
            tau_explained=tau,
            tau_norm=meas.tau_norm,
            evaluations=int(evals),
            solve_time=time.perf_counter() - t0,
            method=method,
            samples=_frozen(samples) if samples is not None else _EMPTY_SAMPLES,
            noise_std=self.noise_std if noise is None else float(noise),
            fit_pvalue=float(fit_p),
            reasons=tuple(reasons),
        )
        return search.filled(ContactEstimate, {**values, "contacts": (_own_contact(values),),
                                         "rival_pairs": (), "selection": ""})


def _secant_bound(c: list, t_all: np.ndarray, col: list, ok: list, j: int) -> float:
    """A lower bound of r = sqrt(2 cost) across the brackets of sample j (the lowest of a
    watched minimum's neighbourhood: costs ``c`` at the grid's samples ``col``, offsets
    ``t_all`` [m], ``ok`` on its own segment): the secants through j and a neighbour (or
    through the two neighbours on one side, where j has one side only) extended across j,
    as ambiguity.unpolished_minima bounds a basin; inf where the neighbourhood holds too
    few samples."""
    def ext(a: int, b: int, d: int) -> float:  # the line through a, b at t[d]
        ra, rb = math.sqrt(2.0 * max(c[a], 0.0)), math.sqrt(2.0 * max(c[b], 0.0))
        ta, tb, td = float(t_all[col[a]]), float(t_all[col[b]]), float(t_all[col[d]])
        return rb + (rb - ra) * (td - tb) / (tb - ta) if tb != ta else rb

    m = len(c)
    lo = j > 0 and ok[j - 1]
    hi = j < m - 1 and ok[j + 1]
    if lo and hi:
        return min(ext(j - 1, j, j + 1), ext(j + 1, j, j - 1))
    if lo and j > 1 and ok[j - 2]:
        return ext(j - 2, j - 1, j)
    if hi and j < m - 2 and ok[j + 2]:
        return ext(j + 2, j + 1, j)
    return math.inf
