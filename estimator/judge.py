"""The judge: from a searched profile to a ContactEstimate, the one place results are made.

``Judge`` holds the robot, the options and the search grids of one ContactEstimator; it runs
the global search (``global_search``), judges a searched profile (``judge``: the deeper
basins between the samples, the ambiguity analysis, the fit test, the reasons) and makes the
results (``make``, ``candidate``, ``explain``). The tracker (estimator.tracker) and the
two-contact paths (estimator.multi) call it; it calls estimator.multi for the one-or-two
test, and nothing here keeps state between calls.
"""

from __future__ import annotations

import math
import time
from functools import partial

import numpy as np

from . import ambiguity, cone, multi, pair, search
from . import reasons as rules
from .errors import EstimatorError
from .model import RobotModel
from .objective import Measurement, measure, predicted_torque
from .options import METHODS, EstimatorOptions
from .results import Candidate, ContactEstimate, Once, filled, filled_lazy, frozen, own_contact

# [N m] |tau_ext| at or below this is no torque at all: its squares underflow, and
# (noise_std / |tau_ext|)^2 stays finite for any noise_std <= MAX_TORQUE.
TINY_TORQUE = 1e-100
# The grid minima a tracked contact watches for rivals (Judge.watch_list).
MAX_WATCHED = 16
_EMPTY_SAMPLES = np.zeros((0, 2))
_EMPTY_SAMPLES.setflags(write=False)


def torque_norm(tau_ext: np.ndarray) -> float:
    """[N m] |tau_ext|, 0 below TINY_TORQUE (the same "no contact" answer everywhere)."""
    norm = math.sqrt(float(tau_ext.dot(tau_ext)))  # np.linalg.norm's own sum, less its calls
    return norm if norm > TINY_TORQUE else 0.0


def fit_pvalue(resid: float, noise_std: float, dof: int) -> float:
    """P(chi2_dof > (resid / noise_std)^2); nan when the noise is unknown or dof < 1. A
    ratio beyond float range is a certain rejection (0), not an overflow."""
    if not (noise_std > 0 and dof > 0):
        return float("nan")
    ratio = float(resid) / noise_std  # Python floats overflow to inf, silently
    return ambiguity.chi2_sf(ratio * ratio, dof)


class Judge:
    """The estimate-making half of a ContactEstimator: its robot, options and grids.

    Args:
        robot: the robot model.
        options: the estimator's settings (validated).
    """

    def __init__(self, robot: RobotModel, options: EstimatorOptions):
        self.robot = robot
        self.options = options
        o = options
        self.method, self.n_polish, self.noise_std = o.method, o.n_polish, o.noise_std
        self.direct_maxeval, self.direct_algorithm = o.direct_maxeval, o.direct_algorithm
        self.direct_polish, self.confidence = o.direct_polish, o.confidence
        self.cost_tol = o.cost_tol
        self.ambiguity_distance, self.max_candidates = o.ambiguity_distance, o.max_candidates
        self.local_window, self.recheck_every = o.local_window, o.recheck_every
        self.keep_samples, self.local_method = o.keep_samples, o.local_method
        self.noise_from_residual, self.force_model = o.noise_from_residual, o.force_model
        self.friction, self.model_error, self.max_force = o.friction, o.model_error, o.max_force
        self.grid = search.make_grid(robot, o.grid_spacing)
        # The cone model's profile costs a 2-D search per s: a coarser grid, then a polish.
        self.cone_grid = search.make_grid(robot, max(o.grid_spacing, cone.GRID_SPACING))
        self._pair_grid = pair.make_pair_grid(robot) if o.max_contacts == 2 else None

    @property
    def pair_grid(self) -> search.Grid:
        """The two-contact search's coarse grid (estimator.pair.make_pair_grid)."""
        if self._pair_grid is None:
            self._pair_grid = pair.make_pair_grid(self.robot)
        return self._pair_grid

    def measured(self, q: np.ndarray, tau_ext: np.ndarray) -> Measurement:
        """The measurement of a checked (q [rad] (nq,), tau_ext [N m] (nv,))."""
        return measure(self.robot.backbone_checked(q), tau_ext, self.robot.lengths)

    def tolerances(self, tau_norm: float) -> tuple[float, float]:
        """(tol_rival, tol_flat) at |tau_ext| = ``tau_norm`` [N m] and the noise option."""
        return ambiguity.rival_tolerance(
            tau_norm, self.noise_std, self.confidence, self.cost_tol, self.model_error
        )

    def global_search(self, meas: Measurement, method: str, t0: float, watch: bool = True):
        """The global search and its judgement: (estimate, watched minima) (``judge``), or
        (None, ()) where no sample of the backbone makes any torque. ``watch`` False: the
        minima are not looked up (estimate() has no use for them): ()."""
        if method not in METHODS:
            raise EstimatorError(f"method: expected one of {METHODS}, got {method!r}")
        cm = None
        if self.force_model == "cone":
            cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
            best, polished, prof, evals = cone.cone_search(
                self.robot, cm, meas, self.cone_grid, self.friction, reach=self.cone_reach(meas)
            )
            samples = np.stack([prof.s, prof.best_phi], axis=1) if self.keep_samples else None
        else:
            best, polished, prof, evals = search.profile_search(
                self.robot, meas, self.grid, self.n_polish
            )
            samples = np.stack([prof.s, prof.phi], axis=1) if self.keep_samples else None
        if method == "direct":
            best_d, samples, evals = search.direct_search(
                self.robot, meas, self.direct_maxeval, self.direct_algorithm, self.direct_polish
            )
            best = best_d
        if best is None:  # no sample of the backbone makes any torque
            return None, ()
        return self.judge(meas, method, best, polished, prof, cm, evals, samples, t0, watch)

    def judge(self, meas, method, best, polished, prof, cm, evals, samples, t0,
              watch: bool = True):
        """The estimate of a searched profile: the deeper basins between its samples (normal
        model), the ambiguity analysis on the samples within reach, the fit test, the
        reasons. ``prof`` is the whole profile, or the tracking windows' (the rest invalid).

        Returns (estimate, minima): minima as ``watch_list`` gives them, for the tracker
        (``watch`` False: (), not looked up)."""
        dof, fit_p, noise, tol_rival, tol_flat = self.fit(meas, best, cm)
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
                dof, fit_p, noise, tol_rival, tol_flat = self.fit(meas, best, cm)
                keep_idx = ambiguity.nearest_samples(prof, [best, *polished])
            best_idx = int(keep_idx[0])
            if more:  # [best, *polished, *more]'s nearest samples (intp), best first
                all_idx = np.concatenate((keep_idx, ambiguity.nearest_samples(prof, more)))
                polished = [*polished, *more]
            else:
                all_idx = keep_idx
            keep_idx = all_idx[1:]
        else:
            best_idx = int(keep_idx[0])
            keep_idx = keep_idx[1:]
        amb = None
        if cm is None:  # one basin and nothing else within the tolerance: read off directly
            amb = ambiguity.lone_basin(
                self.robot, meas, prof, best, polished, all_idx, tol_rival=tol_rival,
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
        why = partial(rules.one_contact, self.robot, meas, best, amb, fit_p, dof,
                      self.ambiguity_distance)  # judged when read (make)
        minima = (self.watch_list(prof, best, polished, tol_rival, (amb.interval, *amb.valleys))
                  if watch else ())
        est = self.make(meas, best, method, evals, t0, amb, samples, noise, fit_p, tau, why)
        if self.options.max_contacts == 2:  # one contact, or two (estimator.multi's test)
            est = multi.select(self, meas, est, t0)
        return est, minima

    def watch_list(self, prof, best, polished, tol_rival: float, spans):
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

    def fit(self, meas: Measurement, best: search.Point, cm):
        """(dof, fit p-value, noise [N m], tol_rival, tol_flat) of the best point: the fit
        test and the ambiguity tolerances (the residual-implied noise included)."""
        dof, resid, noise, tol_rival, tol_flat = self._fit_parts(meas, best, cm)
        return dof, fit_pvalue(resid, self.noise_std, dof), noise, tol_rival, tol_flat

    def fit_tolerances(self, meas: Measurement, best: search.Point, cm) -> tuple[float, float]:
        """(tol_rival, tol_flat) of ``fit`` alone (the same values, no p-value computed)."""
        return self._fit_parts(meas, best, cm)[3:]

    def _fit_parts(self, meas: Measurement, best: search.Point, cm):
        """(dof, residual [N m], noise [N m], tol_rival, tol_flat): ``fit`` less the p-value."""
        noise = self.noise_std
        n_fit = 5 if cm is not None else 2 if self.robot.is_planar else 3
        dof = self.robot.nv - n_fit
        cos = 1.0 - best.cost
        sin2 = 1.0 - cos * cos
        # max(0.0, sin2) and max(noise, x) as comparisons (the builtins' results, nan included)
        # [N m] |tau - tau_explained|
        resid = meas.tau_norm * math.sqrt(sin2 if sin2 > 0.0 else 0.0)
        if self.noise_from_residual and dof > 0:
            implied = resid / math.sqrt(dof)
            noise = implied if implied > noise else noise
        tol_rival, tol_flat = ambiguity.rival_tolerance(
            meas.tau_norm, noise, self.confidence, self.cost_tol, self.model_error
        )
        return dof, resid, noise, tol_rival, tol_flat

    def cone_reach(self, meas: Measurement):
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

    def explain(self, meas: Measurement, p: search.Point):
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
            return float(np.arctan2(s, c)), frozen(point), frozen(surface), frozen(force)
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

    def candidate(self, meas: Measurement, p: search.Point, kind: str) -> Candidate:
        """The Candidate of a Point, of this ``kind``."""
        phi, point, surface, force = self.explain(meas, p)
        return filled(Candidate, dict(
            s=p.s, phi=phi, body=self.robot.segments[p.segment].body, segment=p.segment,
            point=point, surface_point=surface, force=force, cost=p.cost, kind=kind,
        ))

    def make(self, meas, p, method, evals, t0, amb=None, samples=None, noise=None,
             fit_p=float("nan"), tau=None, reasons=()) -> ContactEstimate:
        """The one-contact ContactEstimate of Point ``p`` with its AmbiguityResult ``amb``
        (None: unambiguous, unjudged), the judged ``reasons`` (reasons.one_contact, or a
        callable that gives them; the implausible force is added here) and how it was found.

        The candidates, the reasons, the explained torque and the contacts are made on their
        first read (results.lazy_fields): most answers are read for their point and force
        alone."""
        phi, point, surface, force = self.explain(meas, p)
        body = self.robot.segments[p.segment].body
        tau = Once(partial(_explained_torque, meas.state, p, tau))
        ambiguous = bool(amb.candidates) if amb else False
        values = {  # a literal: fewer calls than dict(**keywords)
            "s": p.s, "phi": phi, "body": body, "segment": p.segment,
            "point": point, "surface_point": surface, "force": force, "cost": p.cost,
            "kind": "minimum",
            "amplitude": p.amplitude,
            "ambiguous": ambiguous,
            "reason": amb.reason if ambiguous else "",
            "ambiguity": amb.kind if ambiguous else "",
            "valleys": amb.valleys if amb else (),
            "interval": amb.interval if amb else (p.s, p.s),
            "tau_norm": meas.tau_norm,
            "evaluations": int(evals),
            "solve_time": time.perf_counter() - t0,
            "method": method,
            "force_model": self.options.force_model,
            "samples": frozen(samples) if samples is not None else _EMPTY_SAMPLES,
            "noise_std": self.noise_std if noise is None else float(noise),
            "fit_pvalue": float(fit_p),
            "rival_pairs": (),
            "selection": "",
        }
        cands = (Once(partial(self._candidates, meas, amb.candidates)) if ambiguous
                 else _NO_CANDIDATES)
        shared = {"candidates": cands, "tau_explained": tau}
        lazy = {**shared, "reasons": partial(self._reasons, reasons, p.amplitude, body),
                "contacts": partial(_own_contacts, values, shared),
                "_candidate_bodies": (partial(self._bodies, amb.candidates) if ambiguous
                                      else _NO_CANDIDATES)}
        return filled_lazy(ContactEstimate, values, lazy)

    def _bodies(self, pairs) -> tuple[str, ...]:
        """The bodies of ``_candidates``' Candidates, without making them."""
        segs = self.robot.segments
        return tuple(segs[q.segment].body for q, _ in pairs)

    def _candidates(self, meas: Measurement, pairs) -> tuple[Candidate, ...]:
        """The Candidates of an AmbiguityResult's (Point, kind) pairs."""
        return tuple(self.candidate(meas, q, kind) for q, kind in pairs)

    def _reasons(self, judged, amplitude: float, body: str) -> tuple:
        """The judged reasons (a tuple, or a callable that gives them) and the implausible
        force's."""
        return (*(judged() if callable(judged) else judged),
                *rules.implausible_force(amplitude, self.max_force, body))


def _explained_torque(state, p: search.Point, tau) -> np.ndarray:
    """[N m] (nv,) read-only: the normal force's torque at Point ``p`` (``tau`` None), or a
    float copy of the caller's ``tau``."""
    tau = (predicted_torque(state, p.segment, p.t, p.phi, p.amplitude) if tau is None
           else np.array(tau, dtype=float))
    tau.setflags(write=False)
    return tau


def _own_contacts(values: dict, shared: dict) -> tuple:
    """The one-contact estimate's ``contacts``: its own Contact (results.own_contact), the
    thunks ``shared`` with the estimate (one value each for both)."""
    return (own_contact(values, shared),)


def _no_candidates() -> tuple:
    return ()


_NO_CANDIDATES = _no_candidates
