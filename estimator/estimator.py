"""ContactEstimator: the public face of the method (the results are in estimator.results).

The estimator composes a judge (estimator.judge: the global search, the judgement of a
searched profile, the results) and a tracker (estimator.tracker: ``update``'s state and
steps). This module checks the inputs at the public boundary, refuses concurrent calls, and
draws the profile, the objective and the landscapes.
"""

from __future__ import annotations

import math
import threading
import time
from functools import wraps

import numpy as np

from . import cone, multi, pair, search
from .detection import ContactDetector, DetectionThresholds
from .errors import EstimatorError, check_choice, check_int, check_real, check_vector
from .judge import TINY_TORQUE, Judge, torque_norm
from .model import BackboneState, RobotModel
from .objective import best_over_phi, cost_at
from .options import (
    FORCE_MODELS,
    MAX_CONE_SAMPLES,
    MAX_LANDSCAPE_CELLS,
    MAX_PROFILE_SAMPLES,
    MAX_TORQUE,
    METHODS,
    EstimatorOptions,
)
from .results import (  # noqa: F401 (re-exported: estimator.estimator's names before the split)
    REASON_CODES,
    Candidate,
    Contact,
    ContactEstimate,
    Landscape,
    PairLandscape,
    Reason,
    frozen,
)
from .tracker import Tracker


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


def _one_at_a_time(method):
    """Refuse a call while another call on the same estimator runs (another thread's): the
    estimator and its robot model keep state between and during calls, so that a shared
    estimator would silently mix two calls' answers. A non-blocking lock: no waiting."""

    @wraps(method)
    def guarded(self, *args, **kwargs):
        if not self._busy.acquire(blocking=False):
            raise EstimatorError(
                f"{method.__name__}: expected one call at a time on a ContactEstimator (it "
                f"is not thread-safe: make one per thread), got a call while another was "
                f"running"
            )
        try:
            return method(self, *args, **kwargs)
        finally:
            self._busy.release()

    return guarded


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
        self.detector = ContactDetector(self.thresholds)
        self.judge = Judge(robot, options)
        """The estimate-making half (estimator.judge.Judge): search grids, results."""
        self.tracker = Tracker(self.judge, self.detector)
        """``update``'s state and steps (estimator.tracker.Tracker)."""
        self._busy = threading.Lock()  # _one_at_a_time

    @property
    def last(self) -> ContactEstimate | None:
        """The last ``update`` answer (None: no contact)."""
        return self.tracker.last

    @property
    def last_event(self) -> str:
        """What the last ``update`` did (see ``update``)."""
        return self.tracker.last_event

    @property
    def last_fallback(self) -> str:
        """Why the last ``update`` fell back to the global search ("" where it did not)."""
        return self.tracker.last_fallback

    # ------------------------------------------------------------------ public API
    @_one_at_a_time
    def reset(self) -> None:
        """Forget the tracked contact (the next ``update`` starts with a global search)."""
        self.tracker.reset()

    @_one_at_a_time
    def estimate(self, q, tau_ext, method: str | None = None,
                 state: BackboneState | None = None) -> ContactEstimate | None:
        """Global search with no memory. None when |tau_ext| is below the onset threshold
        (or below :data:`TINY_TORQUE`). ``method`` (one of METHODS) overrides the option;
        ``state``: q's kinematics precomputed (as in ``update``)."""
        t0 = time.perf_counter()
        q, tau_ext = self._check(q, tau_ext)
        if state is not None:
            self._keep(q, state)
        if method is not None:
            method = check_choice("method", method, METHODS)
            if self.force_model == "cone" and method != "profile":
                raise EstimatorError(
                    f"method: the friction cone has its own search (force_model 'cone'), "
                    f"expected 'profile', got {method!r}"
                )
        if torque_norm(tau_ext) <= self.thresholds.on:
            return None
        meas = self.judge.measured(q, tau_ext)
        return self.judge.global_search(meas, method or self.method, t0, watch=False)[0]


    @_one_at_a_time
    def update(self, q, tau_ext, state: BackboneState | None = None) -> ContactEstimate | None:
        """Tracking step. None while there is no contact (with hysteresis).

        ``state``: q's kinematics precomputed for many samples at once
        (``RobotModel.states_for``: the same bits as ``robot.backbone(q)``), used instead of
        the robot's own; the same answer as without it. EstimatorError for a state of another
        q or robot.

        ``last_event`` says what happened: "onset", "release", "global" (a fallback to the
        global search), "local" or "" (no contact). For a fallback, ``last_fallback`` says
        why: "ambiguous" (the last estimate was ambiguous, and the cone model's or nlopt's
        local step watches nothing outside its window), "recheck" (``recheck_every``), "edge" (the
        local minimum was on the window's edge, or the best's basin reaches it), "basin" (a
        window around a candidate, a valley or a minimum of the last global search has a
        stretch within reach of the best at its edge, or falls outward there: the
        stretch or a deeper basin may go on beyond it), "jump" (the local cost jumped:
        the contact moved too far or changed; for an ambiguous estimate, the cost rose by
        more than twice the rival tolerance: a rival outside the windows may have appeared)
        or "rival" (before an unambiguous answer, the whole profile showed a sample within
        twice the tolerance outside the windows searched, or a basin narrower than the grid
        that reaches it, far from the best: a rival where no window looks).

        The local step of the profile method: the window of ``local_window`` around the
        previous estimate's interval; where its basin spreads to half the ambiguity distance,
        the basin and its flat valleys judged on the window's samples
        (window.window_basin; for a rival, only where it has gone: nothing within twice
        the tolerance in the windows below); where that cannot judge, or a minimum the last
        global search polished outside the window comes within twice the tolerance of the
        best, windows around the interval, every valley, every candidate and the last global
        search's polished minima, searched and judged as the global search judges the whole
        profile. The answer then carries the kind, candidates and valleys the global
        search would report. An unambiguous answer is given only after a look at the whole
        profile outside the windows ("rival" above), so that update() and estimate() agree
        about a rival on the same torques; an ambiguous one does not look further than its
        windows (``recheck_every`` bounds how long a new stretch outside them goes unseen).

        Not thread-safe: a call while another runs on the same estimator (another thread's)
        raises EstimatorError; make one estimator per thread.

        With ``max_contacts=2`` a tracked pair takes a local step on both coordinates
        (estimator.multi.track); ``last_event`` is also "second_onset" (a second contact
        appeared: one no longer fits, the global search found two) or "second_release"
        (one of two contacts ended: one fits again), and ``last_fallback`` also "second"
        (a local one-contact step failed the fit test) or "merged" (the pair's points came
        within ``ambiguity_distance``).
        """
        t0 = time.perf_counter()
        q, tau_ext = self._check(q, tau_ext)
        if state is not None:
            self._keep(q, state)
        return self.tracker.step(q, tau_ext, t0)

    @_one_at_a_time
    def profile(self, q, tau_ext, force_model: str | None = None):
        """The profile (best cost over phi at each grid s) as a search.ProfileGrid: of the
        estimator's force model, or of ``force_model`` ("normal" or "cone") if given (the
        cone model's on its own grid, every sample exact, as a cone.ConeProfile)."""
        q, tau_ext = self._check_nonzero(q, tau_ext, "to draw a profile")
        meas = self.judge.measured(q, tau_ext)
        if self._model(force_model) == "cone":
            cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
            return cone.cone_profile(cm, meas, self.judge.cone_grid, self.friction)[0]
        return search.sample_profile(meas, self.judge.grid)

    @_one_at_a_time
    def objective(self, q, tau_ext):
        """The objective at this measurement as a plain function ``cost(s, phi) -> float``
        (1 - cos of the angle between measured and predicted torques), for outside
        optimizers (e.g. scipy.optimize.direct) to search the same landscape."""
        q, tau_ext = self._check_nonzero(q, tau_ext, "for an objective")
        meas = self.judge.measured(q, tau_ext)
        locate = self.robot.locate

        def cost(s: float, phi: float) -> float:
            """Raises EstimatorError unless s is a real number in [0, 1] and phi [rad] a
            finite one."""
            s = check_real("s", s, 0.0, 1.0)
            phi = check_real("phi", phi, unit="rad")
            k, t = locate(s)
            return float(cost_at(meas, k, t, phi))

        return cost

    @_one_at_a_time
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
        meas = self.judge.measured(q, tau_ext)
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
            s=frozen(s), phi=frozen(phi), cost=frozen(cost), profile=frozen(prof),
            profile_phi=frozen(prof_phi), boundaries=frozen(self.robot.s_bounds),
            force_model=model, profile_normal=frozen(normal),
        )

    @_one_at_a_time
    def pair_landscape(self, q, tau_ext, n: int | None = None) -> PairLandscape:
        """The pair profile over (s1, s2) (two contacts) on the two-contact search's coarse
        grid: the same grid, separation (``ambiguity_distance``: pairs closer are cost 1)
        and cost as the search of ``max_contacts=2`` (estimator.pair.pair_search), for any
        ``max_contacts``; with ``n`` (an integer >= 2, n * n <= MAX_LANDSCAPE_CELLS)
        resampled onto n uniform s, each cell taking its nearest grid sample. Refuses what
        ``landscape`` refuses."""
        if n is not None:
            n = check_int("n", n, 2, math.isqrt(MAX_LANDSCAPE_CELLS))
        q, tau_ext = self._check_nonzero(q, tau_ext, "for a pair landscape")
        meas = self.judge.measured(q, tau_ext)
        grid = self.judge.pair_grid
        s, cost = grid.s, pair.grid_landscape(self.robot, meas, grid, self.ambiguity_distance)
        if n is not None:
            s = np.linspace(0.0, 1.0, n)
            j = np.clip(np.searchsorted(grid.s, s), 1, len(grid.s) - 1)
            j = np.where(np.abs(grid.s[j - 1] - s) <= np.abs(grid.s[j] - s), j - 1, j)
            cost = cost[j][:, j]
        return PairLandscape(s=frozen(s), cost=frozen(cost),
                             separation=float(self.ambiguity_distance), samples=len(grid.s))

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

    def _keep(self, q: np.ndarray, state: BackboneState) -> None:
        """Have the robot hand ``state`` for the checked ``q`` (RobotModel.keep_state)."""
        self.robot.keep_state(state)
        if state.q.tobytes() != q.tobytes():
            raise EstimatorError(f"state: expected the state of q = {q.tolist()}, got that of "
                                 f"q = {state.q.tolist()}")

    def _check_nonzero(self, q, tau_ext, what: str):
        """_check, and refuse a torque that is zero or below TINY_TORQUE: no contact."""
        q, tau_ext = self._check(q, tau_ext)
        if torque_norm(tau_ext) == 0.0:
            raise EstimatorError(
                f"tau_ext: expected a nonzero torque (|tau_ext| > {TINY_TORQUE:g} N m) {what}, "
                f"got largest |tau_ext_i| = {np.max(np.abs(tau_ext)):.3g} N m (no contact)"
            )
        return q, tau_ext

