r"""One contact or two: the selection test, two-contact estimates, their tracking.

With ``max_contacts=2`` every global estimate is judged by a stated test at the sensor
noise sigma (``noise_std``) and the level alpha (``split_significance``):

1. One contact is kept unless its fit test rejects it:
   ``p1 = P(chi2_{nv - n1} > r1^2 / sigma^2) < alpha`` with r1 = |tau_ext - tau_1| the
   best one-contact residual and n1 = 3 fitted numbers (2 on a planar arm).
2. Then the pair search (estimator.pair) runs; two contacts are reported when their own
   fit test passes, ``p2 = P(chi2_{nv - n2} > r2^2 / sigma^2) >= alpha`` (n2 = 6; 4 on a
   planar arm). Otherwise the one-contact estimate stands, with its "model_rejected"
   reason: neither one nor two normal forces explain the torques.

A single true contact is split only when its own fit test fails, with probability alpha
(up to the search missing the global one-contact minimum); two are forced into one only
where one normal force explains their torques within the noise. With ``noise_std`` 0
"fits" means cost <= ``cost_tol``.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from . import ambiguity, pair, search
from . import reasons as rules
from .errors import EstimatorError
from .objective import Measurement
from .results import AMBIGUITY_KINDS, Candidate, Contact, ContactEstimate, frozen

PAIR_RECHECK = 10
"""[steps] A tracked pair goes back to the global search after this many local steps (or
``recheck_every``, when that is smaller and set). A local pair step judges no ambiguity: with
seven torques for six unknowns a pair can slide into a rival pair's basin and drift to a
wrong pair with nothing flagged (seen on the ``two`` recording: 167 mm, unflagged, with no
recheck); the recheck bounds how long that can go unseen."""


def fitted_numbers(robot, contacts: int) -> int:
    """Numbers one fit determines: per contact its s and its force (1 or 2 components)."""
    return contacts * (2 if robot.is_planar else 3)


def check_robot(robot, max_contacts: int) -> None:
    """Refuse max_contacts=2 where the two-contact fit leaves no degree of freedom."""
    if max_contacts == 2 and robot.nv - fitted_numbers(robot, 2) < 1:
        need = fitted_numbers(robot, 2) + 1
        raise EstimatorError(
            f"max_contacts: two contacts need at least {need} joints on this "
            f"{'planar' if robot.is_planar else 'spatial'} robot (the fit test needs a degree "
            f"of freedom), got {robot.nv}"
        )


def _residual(tau_norm: float, cost: float) -> float:
    """[N m] |tau_ext - tau_explained| from the cost 1 - cos."""
    cos = 1.0 - cost
    return tau_norm * float(np.sqrt(max(0.0, 1.0 - cos * cos)))


def fit_test(est, meas: Measurement, cost: float, contacts: int) -> tuple[bool, float]:
    """(fits, p-value) of the model with ``contacts`` contacts at this cost (module doc); the
    p-value is nan with ``noise_std`` 0."""
    dof = est.robot.nv - fitted_numbers(est.robot, contacts)
    if est.noise_std > 0 and dof > 0:
        with np.errstate(over="ignore"):
            x = float(np.square(np.float64(_residual(meas.tau_norm, cost)) / est.noise_std))
        p = ambiguity.chi2_sf(x, dof)
        return p >= est.options.split_significance, p
    return cost <= est.cost_tol, float("nan")


def select(est, meas: Measurement, single, t0: float):
    """The selection test on a global one-contact estimate: it, or two contacts."""
    ok1, p1 = fit_test(est, meas, single.cost, 1)
    if ok1:
        return replace(single, selection=f"one contact: it fits ({_says(p1, single.cost)})")
    polished, evals = pair.pair_search(est.robot, meas, est.pair_grid, est.ambiguity_distance)
    if polished is None:
        return replace(single, selection="one contact: no pair of points makes any torque")
    best = polished.pair(est.robot, meas, 0)
    ok2, p2 = fit_test(est, meas, best.cost, 2)
    if not ok2:
        return replace(single, selection=f"one contact, rejected ({_says(p1, single.cost)}); "
                                         f"two do not fit either ({_says(p2, best.cost)})")
    text = (f"two contacts: one is rejected ({_says(p1, single.cost)}), two fit "
            f"({_says(p2, best.cost)})")
    return _global_two(est, meas, best, polished, evals + single.evaluations, t0, p2, text,
                       single.samples)


def _says(p: float, cost: float) -> str:
    """The test's number in words: the p-value, or the cost where the noise is 0."""
    return f"cost {cost:.2g}" if np.isnan(p) else f"p = {p:.2g}"


def _noise(est, meas: Measurement, cost: float) -> float:
    """[N m] The noise level the two-contact tolerance is judged with."""
    dof = est.robot.nv - fitted_numbers(est.robot, 2)
    noise = est.noise_std
    if est.noise_from_residual and dof > 0:
        noise = max(noise, _residual(meas.tau_norm, cost) / np.sqrt(dof))
    return noise


def _global_two(est, meas, best, polished, evals, t0, p2, text, samples):
    noise = _noise(est, meas, best.cost)
    tol_rival, tol_flat = ambiguity.rival_tolerance(
        meas.tau_norm, noise, est.confidence, est.cost_tol, est.model_error)
    amb = pair.analyze(est.robot, meas, est.grid, best, polished, tol_rival, tol_flat,
                       est.ambiguity_distance, est.max_candidates)
    return make_two(est, meas, best, amb, "pair", evals + amb.evaluations, t0, p2, noise, text,
                    samples)


def make_two(est, meas, pp, amb, method, evals, t0, p2=float("nan"), noise=None, text="",
             samples=None):
    """The ContactEstimate of the pair ``pp`` (with its PairAmbiguity ``amb``, or None for a
    tracking step): the stronger contact's fields on top, both in ``contacts``. ``samples``:
    the one-contact search's (``keep_samples``: the pair estimate keeps the profile's
    samples, as the one-contact estimate it replaces did)."""
    members = (pp.first, pp.second)
    P_best = np.array([est.explain(meas, p)[1] for p in members])
    contacts, rival_pairs = [], []
    for i, p in enumerate(members):
        cands, kinds = [], []
        if amb is not None:
            cands, kinds = _contact_candidates(est, meas, amb, members, P_best, i)
        phi, point, surface, force = est.explain(meas, p)
        kind = next((str(k) for k in AMBIGUITY_KINDS if k in kinds), "")
        contacts.append(Contact(
            s=p.s, phi=phi, body=est.robot.segments[p.segment].body, segment=p.segment,
            point=point, surface_point=surface, force=force, cost=pp.cost, kind="minimum",
            amplitude=p.amplitude, tau_explained=frozen(pp.tau[i]), ambiguous=bool(kind),
            ambiguity=kind, candidates=tuple(cands),
            interval=amb.intervals[i] if amb is not None else (p.s, p.s)))
    if amb is not None:
        rival_pairs = [tuple(est.candidate(meas, x, "minimum") for x in (r.first, r.second))
                       for r in amb.rivals]
    reasons = rules.two_contacts(contacts, rival_pairs, est.max_force, judged=amb is not None)
    contacts.sort(key=lambda c: -c.amplitude)
    top = contacts[0]
    kinds = [c.ambiguity for c in contacts if c.ambiguity]
    gravest = min(kinds, key=AMBIGUITY_KINDS.index) if kinds else ""
    cands: tuple[Candidate, ...] = tuple(x for c in contacts for x in c.candidates)
    return ContactEstimate(
        s=top.s, phi=top.phi, body=top.body, segment=top.segment, point=top.point,
        surface_point=top.surface_point, force=top.force, cost=pp.cost, kind="minimum",
        amplitude=top.amplitude, ambiguous=bool(gravest), ambiguity=gravest,
        reason="; ".join(r.detail for r in reasons if r.code in AMBIGUITY_KINDS),
        candidates=cands[: est.max_candidates],
        valleys=tuple(v for v in (amb.valleys if amb is not None else ()) if v is not None),
        interval=top.interval, tau_explained=frozen(pp.tau[0] + pp.tau[1]),
        tau_norm=meas.tau_norm, evaluations=int(evals), solve_time=time.perf_counter() - t0,
        method=method, noise_std=est.noise_std if noise is None else float(noise),
        **({} if samples is None else {"samples": samples}),
        fit_pvalue=float(p2), reasons=reasons, contacts=tuple(contacts),
        rival_pairs=tuple(rival_pairs), selection=text,
    )


def _contact_candidates(est, meas, amb, members, P_best, i):
    """Contact i's candidates (valley ends, interval ends, its member of each rival pair)
    and the ambiguity kinds they stand for."""
    robot, other = est.robot, members[1 - i]
    cands, kinds = [], []
    valley = amb.valleys[i]
    seg_interval, seg_valley = amb.segments[i]
    if valley is not None:
        kinds.append("valley")
        cands += [est.candidate(meas, pair.member(robot, meas, k, s, other), "valley_end")
                  for k, s in zip(seg_valley, valley, strict=True)]
    lo, hi = amb.intervals[i]
    if valley is None and (hi - lo) * robot.total_length >= est.ambiguity_distance:
        kinds.append("uncertain")
        cands += [est.candidate(meas, pair.member(robot, meas, k, s, other), "interval_end")
                  for k, s in zip(seg_interval, (lo, hi), strict=True)]
    if amb.along:
        kinds.append(amb.along)
        end_kind = "valley_end" if amb.along == "valley" else "interval_end"
        cands += [est.candidate(meas, (e.first, e.second)[i], end_kind) for e in amb.along_ends]
    for r in amb.rivals:
        kinds.append("rival")
        rm = (r.first, r.second)
        P_r = np.array([est.explain(meas, x)[1] for x in rm])
        swap = (np.linalg.norm(P_r[0] - P_best[1]) + np.linalg.norm(P_r[1] - P_best[0])
                < np.linalg.norm(P_r[0] - P_best[0]) + np.linalg.norm(P_r[1] - P_best[1]))
        x = rm[1 - i] if swap else rm[i]
        if np.linalg.norm(P_r[1 - i if swap else i] - P_best[i]) >= est.ambiguity_distance:
            cands.append(est.candidate(meas, x, "minimum"))
    return cands, kinds


def track(tracker, meas: Measurement, prev, t0: float):
    """Tracking step on a tracked pair: (estimate, "") after a local step, or (None, why)
    when the global search must run: "ambiguous" (the last answer had a rival pair or a
    valley: a local pair step judges no ambiguity), "recheck" (:data:`PAIR_RECHECK` local
    steps since the last global search), "edge" (a contact left its box), "jump" (the cost
    jumped, or a contact leapt by more than half ``ambiguity_distance`` in one step: the
    pair may have slid into a rival pair's basin), "merged" (the two came within
    ``ambiguity_distance``). A pair whose weaker contact no longer matters (one contact
    alone fits a local one-contact step around the stronger) is a release of that contact:
    the one-contact estimate, event "second_release". ``tracker``: the estimator's
    estimator.tracker.Tracker (its judge makes the estimates; its ``last_event`` is set)."""
    est = tracker.judge
    if prev.ambiguous:  # a rival pair or a valley: only the global search judges it
        return None, "ambiguous"
    every = min(PAIR_RECHECK, est.recheck_every or PAIR_RECHECK)
    if tracker.steps_since_global >= every:
        return None, "recheck"
    first, second = sorted(prev.contacts, key=lambda c: c.s)
    pp, at_edge, evals = pair.local_step(est.robot, meas, _Pair(first, second),
                                         est.local_window)
    tol_rival, _ = est.tolerances(meas.tau_norm)
    P = pair.pair_points(est.robot, meas, pp)
    if at_edge:
        return None, "edge"
    if pp.cost > 2.0 * prev.cost + 4.0 * tol_rival + 1e-6:
        return None, "jump"
    if np.linalg.norm(P[0] - P[1]) < est.ambiguity_distance:
        return None, "merged"
    moved = float(np.linalg.norm(P - np.array([first.point, second.point]), axis=1).max())
    if moved > 0.5 * est.ambiguity_distance:  # a leap within one step: a rival pair's basin?
        return None, "jump"
    strong = max((pp.first, pp.second), key=lambda p: p.amplitude)
    one, _, ev, _ = search.local_search(est.robot, meas, est.grid, strong.s, est.local_window)
    if fit_test(est, meas, one.cost, 1)[0]:
        tracker.last_event = "second_release"
        return est.make(meas, one, "local", evals + ev, t0), ""
    tracker.last_event = "local"
    return make_two(est, meas, pp, None, "pair_local", evals + ev, t0), ""


class _Pair(NamedTuple):
    first: object
    second: object

