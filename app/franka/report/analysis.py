"""The report's analysis: every touch estimated under every noise setting and aggregation,
one :class:`TouchRow` each, and the shares of touches whose true link is found (see
:mod:`app.franka.report` for what is estimated and why)."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.franka.data import FrankaDataError, Touch, load_touches
from app.franka.estimates import (
    _distinct,
    _rms,
    candidate_links,
    estimator_for,
    input_noise,
    link_of,
    replay_estimator_options,
    rest_noise_of_mean,
    rest_std,
)
from app.robots import REPO_ROOT, resolve_robot
from app.truth import project
from estimator import REASON_CODES, ContactEstimate, ContactEstimator, RobotModel, Word, verdict
from estimator.ambiguity import chi2_sf

__all__ = [
    "AGGREGATIONS",
    "DEFAULT_OUT",
    "DISTAL_TOL",
    "GOF_LEVEL",
    "MODEL_ERROR_DEG",
    "N_FIT",
    "NOISE_SETTINGS",
    "SIGNIFICANT_SIGMAS",
    "TORQUE_FREE_ARM",
    "FrankaReport",
    "TouchRow",
    "candidate_links",
    "coaxial_joints",
    "distance_to_link",
    "estimator_for",
    "input_noise",
    "joint_noise",
    "last_significant_joint",
    "link_of",
    "mean_row",
    "pooled_rest_std",
    "rest_noise_of_mean",
    "rest_std",
    "run_report",
    "shares_of",
    "significance_threshold",
    "torque_free_joints",
]

DEFAULT_OUT = REPO_ROOT / "reports" / "franka"
"""Where the report goes unless ``--out`` says otherwise."""

NOISE_SETTINGS: dict[str, str] = {
    "rest": "per touch: per-joint std of the distinct rest rows of the same touch, rms over "
    "joints",
    "pooled": "one for all touches: per-joint std pooled over all 21 rest blocks (each about "
    "its own mean), rms over joints",
    "rest+resid": "max(rest input noise, |tau - tau_explained| / sqrt(nv - 3)): the rest "
    "level, raised to the a-posteriori noise of the best fit (sensor noise + model error; it "
    "looks at the residual, not at the label): `ContactEstimator(noise_from_residual=True)`; "
    "the best estimate is the same, only the candidate set widens",
    "model": "the new defaults for a real arm, every option fixed before this run: the rest "
    "level, noise_from_residual, and `model_error` = the Panda's level (MODEL_ERROR_DEG, "
    "chosen by the stress bench's rule on simulated perturbations, never on these touches; "
    "assets/panda/README.md); the candidate links include the coaxial pair (link k or k+1) "
    "that the estimate's reasons name",
    "default": "the real-torques default of the Franka replay and this report "
    "(`EstimatorOptions.for_real_torques()`: the friction cone, friction 0.3, "
    "noise_from_residual; chosen on the stress bench over every link, "
    "`benchmarks/real_torques.py`) at the rest level",
    "cone": "the rest level, with the experimental friction-cone force model "
    "(`force_model='cone'`, friction 0.5 fixed before running it: a hand on a painted shell) "
    "and noise_from_residual: the force may lean off the normal, five numbers are fitted (the "
    "true-link angle column stays the normal model's)",
}
"""The principled noise settings, all reported side by side (none picked as the best)."""

MODEL_ERROR_DEG = 4.0
"""[deg] The Panda's model-error level (assets/panda/README.md): the smallest model_error at
which ``python -m benchmarks.stress`` covers the true link on 95 % of its calibration
contacts under friction, bias, model error, a patch and 40 dB noise together (4.04 deg on
400 contacts of seed 1000). Fixed before this report ran; not tuned on the touches."""

AGGREGATIONS: dict[str, str] = {
    "mean": "one estimate on the mean Delta tau of the touch block, q = mean rest q",
    "rows": "one estimate per distinct touch row (its own q), majority vote over the best link",
}
"""How the touch block becomes estimates."""

DISTAL_TOL = 0.05
"""[N m] |mean Delta tau| below this on a joint beyond the touched link counts as zero
(the data's README: at most 0.034 N m over all 21 touches). A physics tolerance, absolute:
it covers the bias drift between the rest and touch blocks, which the rest rows cannot see."""

SIGNIFICANT_SIGMAS = 5.0
"""Joint j's mean Delta tau is significant above this many input sigmas of joint j (the
per-joint rest std of the same touch, propagated to the block mean)."""

TORQUE_FREE_ARM = 5e-4
"""[m] An estimate's force is torque-free on a joint by geometry when its moment arm about
that joint's axis, |tau_explained_j| / amplitude, is below this (coaxial cylinder, a line
through the axis, a force parallel to it)."""

GOF_LEVEL = 1e-3
"""The normal-force model is rejected for a touch when its chi-square goodness-of-fit
p-value (nv - 3 dof, the rest noise level) is below this."""

N_FIT = 3
"""Unknowns of one fit: s, phi and the amplitude f."""


# ----------------------------------------------------------------------------- noise


def pooled_rest_std(touches: Sequence[Touch]) -> np.ndarray:
    """[N m] (nv,) per-joint std pooled over the rest blocks of all touches."""
    ss, dof = 0.0, 0
    for t in touches:
        rest = _distinct(t.tau_rest)
        ss = ss + ((rest - rest.mean(axis=0)) ** 2).sum(axis=0)
        dof += len(rest) - 1
    if dof < 1:
        raise FrankaDataError("expected rest blocks with at least 2 distinct rows to pool")
    return np.sqrt(ss / dof)


def joint_noise(touch: Touch) -> np.ndarray:
    """[N m] (nv,) per-joint std of the block mean Delta tau, from the rest rows:
    rest_std * sqrt(1/n_touch + 1/n_rest) with distinct row counts."""
    n_rest = len(_distinct(touch.tau_rest))
    n_touch = len(_distinct(touch.delta_tau))
    return rest_std(touch) * math.sqrt(1.0 / n_touch + 1.0 / n_rest)


def significance_threshold(touch: Touch) -> np.ndarray:
    """[N m] (nv,) joint j's mean Delta tau is significant above this (SIGNIFICANT_SIGMAS
    times joint_noise: relative to the noise level, no absolute floor)."""
    return SIGNIFICANT_SIGMAS * joint_noise(touch)


def last_significant_joint(tau: np.ndarray, threshold) -> int:
    """1-based index of the last joint with |tau_j| > threshold_j; 0 when none is."""
    sig = np.flatnonzero(np.abs(np.asarray(tau)) > np.asarray(threshold))
    return int(sig[-1]) + 1 if len(sig) else 0


def _gof_pvalue(x: float, dof: int) -> float:
    """Survival function of chi-square (the estimator's own, which also gives
    ContactEstimate.fit_pvalue)."""
    return chi2_sf(x, dof)


# ----------------------------------------------------------------------------- geometry


def coaxial_joints(robot: RobotModel, q: np.ndarray, tol: float = 1e-9) -> list[tuple[int, ...]]:
    """Per segment, the 1-based joints whose axis carries the whole segment axis.

    A radial force on such a segment meets that joint's axis, so it makes no torque on it.
    Tested by the joint's velocity at both ends of the segment axis being zero: ``V_j +
    w_j x p = 0`` (the columns of the point Jacobian).
    """
    state = robot.backbone(q)
    out = []
    for k, seg in enumerate(robot.segments):
        ends = (state.origin[k], state.origin[k] + seg.length * state.R_world_segment[k][:, 2])
        joints = []
        for j in range(robot.nv):
            if state.support[k, j] == 0:
                continue
            v = [state.V_world[:, j] + np.cross(state.W_world[:, j], p) for p in ends]
            if max(float(np.linalg.norm(x)) for x in v) < tol:
                joints.append(j + 1)
        out.append(tuple(joints))
    return out


def distance_to_link(robot: RobotModel, q: np.ndarray, point: np.ndarray, link: int) -> float:
    """[m] distance from a world point to the nearest backbone (axis) point of one link
    (:func:`app.truth.project`; inf when the link has no cylinder)."""
    bodies = {seg.body for seg in robot.segments if link_of(seg.body) == link}
    return min((project(robot, q, point, body=b).distance for b in sorted(bodies)),
               default=float("inf"))


def torque_free_joints(est: ContactEstimate) -> tuple[int, ...]:
    """1-based joints up to the estimate's link on which its force has a moment arm below
    TORQUE_FREE_ARM (coaxial cylinder, force line through or parallel to the axis)."""
    b = link_of(est.body)
    arm = np.abs(est.tau_explained[:b]) / max(est.amplitude, 1e-300)  # [m]
    return tuple(int(j) + 1 for j in np.flatnonzero(arm < TORQUE_FREE_ARM))


def _boundaries(robot: RobotModel, q: np.ndarray, coax) -> list[tuple[str, str, float, int]]:
    """Where the backbone passes from one link to the next: the two cylinders, the gap
    between their axis ends [m], and the joint whose axis carries both (0: none)."""
    state = robot.backbone(q)
    out = []
    for k in range(len(robot.segments) - 1):
        a, b = robot.segments[k], robot.segments[k + 1]
        if a.body == b.body:
            continue
        end = state.origin[k] + a.length * state.R_world_segment[k][:, 2]
        # the joint of link b whose axis carries a's whole axis too (b coaxial with it)
        j_b = link_of(b.body)
        both = j_b if j_b in coax[k + 1] and _on_axis(state, j_b, state.origin[k], end) else 0
        out.append((a.geom, b.geom, float(np.linalg.norm(end - state.origin[k + 1])), both))
    return out


def _on_axis(state, joint: int, *points, tol: float = 1e-9) -> bool:
    """All points lie on the axis of joint (1-based): the joint moves none of them."""
    j = joint - 1
    return all(float(np.linalg.norm(state.V_world[:, j] + np.cross(state.W_world[:, j], p)))
               < tol for p in points)


def _best_angle_on_link(est: ContactEstimator, robot, q, tau, link: int) -> float:
    """[deg] the best residual angle any point of one link reaches (profile grid)."""
    prof = est.profile(q, tau)
    links = np.array([link_of(s.body) for s in robot.segments])[prof.segment]
    mask = prof.valid & (links == link)
    if not np.any(mask):
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(1.0 - prof.cost[mask].min(), -1.0, 1.0))))


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class _One:
    """One estimate with what the report needs about it."""

    estimate: ContactEstimate
    q: np.ndarray  # [rad] (nq,) the configuration it was made at
    sigma: float  # [N m] noise_std given to the estimator
    links: tuple[int, ...]
    true_link_angle: float  # [deg]
    resid_norm: float  # [N m]
    true_link_dist: float  # [m] best axis point to the true link's backbone


@dataclass(frozen=True)
class TouchRow:
    """One line of a per-touch table: one touch under one noise setting and aggregation."""

    touch: str
    """Source file name without folder and suffix, e.g. ``d3_6``."""
    link: int
    """True (touched) link, 1..7."""
    config: int
    """Joint configuration number of the data."""
    setting: str
    """Noise setting, a key of NOISE_SETTINGS."""
    aggregation: str
    """A key of AGGREGATIONS."""
    est_link: int
    """Link of the best estimate (0: no estimate)."""
    ambiguous: bool
    """The estimator flagged the (majority of the) estimate(s) ambiguous."""
    kind: str
    """Its ambiguity kind: "valley", "rival", "uncertain" or ""."""
    codes: tuple[str, ...]
    """The estimate's reason codes (ContactEstimate.codes; for ``rows``: those at least half
    of the rows carry)."""
    verdict: str
    """The estimate's :func:`estimator.verdict` word (for ``rows``: the most frequent, a tie
    in the verdict's precedence order): the word the app and ``analyze`` say for it."""
    candidate_links: tuple[int, ...]
    """Links the estimate names (best included), see candidate_links()."""
    s: float
    """Normalized backbone coordinate of the best estimate."""
    cost: float
    """Residual cost 1 - cos of the best estimate."""
    angle_deg: float
    """[deg] Residual angle between measured and explained torques."""
    true_link_angle_deg: float
    """[deg] Best residual angle reachable anywhere on the true link (diagnostic only)."""
    true_link_dist: float
    """[m] From the best's axis point to the nearest axis point of the true link (0 when
    the best is on it; diagnostic only)."""
    free_joints: tuple[int, ...]
    """Joints (1-based, up to est_link) on which the best's force is torque-free by
    geometry (see torque_free_joints)."""
    amplitude: float
    """[N] Force amplitude of the best estimate."""
    resid_norm: float
    """[N m] |Delta tau - tau_explained|."""
    tau_norm: float
    """[N m] |Delta tau|."""
    distal_norm: float
    """[N m] |mean Delta tau| of the joints beyond the true link (physically zero)."""
    sigma: float
    """[N m] noise_std given to the estimator (for ``rows``: the median over rows)."""
    snr: float
    """|Delta tau| / (sigma sqrt(nv)): the detection margin in noise norms."""
    gof_p: float
    """Chi-square (nv - 3 dof) p-value of |resid|^2 / sigma^2 with sigma the noise_std given
    to the estimator; nan for rest+resid, whose sigma is fitted to the residual."""
    last_sig_joint: int
    """Last joint (1-based) with significant block-mean Delta tau (significance_threshold;
    the same for every setting and aggregation)."""
    beyond: str
    """When est_link > last_sig_joint: why the estimate's force is torque-free there."""
    n_est: int
    """Estimates behind this line (1 for ``mean``, distinct rows for ``rows``)."""
    agree: float
    """Share of those estimates whose best link is est_link."""

    @property
    def correct(self) -> bool:
        return self.est_link == self.link

    @property
    def among(self) -> bool:
        return self.link in self.candidate_links or self.correct

    @property
    def flagged(self) -> bool:
        """Ambiguous, or any reason to doubt the estimate (a reason code)."""
        return self.ambiguous or bool(self.codes)

    @property
    def proximal(self) -> bool:
        """Links 1-3 (few joints respond) vs 4-7."""
        return self.link <= 3


@dataclass
class FrankaReport:
    """Everything the report shows."""

    rows: list[TouchRow]
    shares: list[dict]
    coaxial: list[tuple[str, str, tuple[int, ...]]]  # (body, geom, joints)
    boundaries: list[tuple[str, str, float, int]]  # (geom, next geom on the next link,
    # [m] gap between their axis ends, joint both are coaxial with or 0)
    pooled_sigma: float
    distal_max: float
    distal_row_max: float


def shares_of(rows: Sequence[TouchRow]) -> dict:
    out: dict = {}
    for name, sel in (("1-3", [r for r in rows if r.proximal]),
                      ("4-7", [r for r in rows if not r.proximal])):
        n = len(sel)
        out[name] = {
            "n": n,
            "best": sum(r.correct for r in sel) / n if n else float("nan"),
            "among": sum(r.among for r in sel) / n if n else float("nan"),
            "flagged_or_true": sum(r.correct or r.flagged for r in sel) / n
            if n else float("nan"),
            "links": sum(len(set(r.candidate_links) | {r.est_link}) for r in sel) / n
            if n else float("nan"),
        }
    return out


def _explain_beyond(robot, one: _One, last_sig: int, coax) -> str:
    """Why the best's force makes no torque on joints last_sig+1 .. its link."""
    est = one.estimate
    b = link_of(est.body)
    if b <= last_sig:
        return ""
    u = est.force / max(est.amplitude, 1e-300)
    state = robot.backbone(one.q)
    parts = []
    for j in range(last_sig + 1, b + 1):
        w = state.W_world[:, j - 1]
        tau_j = float(est.tau_explained[j - 1])
        arm = abs(tau_j) / max(est.amplitude, 1e-300)  # [m]
        if j in coax[est.segment]:
            why = "coaxial cylinder"
        elif arm < TORQUE_FREE_ARM and abs(float(u @ w)) > math.cos(math.radians(5.0)):
            why = "force parallel to the axis"
        elif arm < TORQUE_FREE_ARM:
            why = "force line through the axis"
        else:
            why = f"moment arm {1e3 * arm:.1f} mm"
        parts.append(f"J{j} {why}, explains {tau_j:+.3f} N m")
    return "; ".join(parts)


def _estimate(robot, touch: Touch, q, tau, sigma: float, setting: str) -> _One:
    est = ContactEstimator(robot, replay_estimator_options(sigma)) if setting == "default" \
        else estimator_for(
            robot, sigma, noise_from_residual=setting in ("rest+resid", "model", "cone"),
            force_model="cone" if setting == "cone" else "normal",
            model_error=math.radians(MODEL_ERROR_DEG) if setting == "model" else 0.0,
        )
    e = est.estimate(q, tau)
    if e is None:
        raise RuntimeError(f"{touch.source_file}: no estimate for a nonzero torque")
    sigma = e.noise_std  # rest+resid: max(rest level, the fit's residual level)
    return _One(
        estimate=e,
        q=np.asarray(q, dtype=float),
        sigma=sigma,
        links=candidate_links(robot, e),
        true_link_angle=_best_angle_on_link(est, robot, q, tau, touch.link),
        resid_norm=float(np.linalg.norm(tau - e.tau_explained)),
        true_link_dist=distance_to_link(robot, q, e.point, touch.link),
    )


def _row_for(robot, touch, setting, agg, ones: list[_One], last_sig: int, coax) -> TouchRow:
    """Aggregate one or more estimates into a table line."""
    nv = robot.nv
    votes = Counter(link_of(o.estimate.body) for o in ones)
    top = max(votes.values())
    tied = [k for k, v in votes.items() if v == top]
    best_link = min(tied, key=lambda k: float(np.median(
        [o.estimate.cost for o in ones if link_of(o.estimate.body) == k])))
    winners = [o for o in ones if link_of(o.estimate.body) == best_link]
    med = lambda xs: float(np.median(xs))  # noqa: E731
    n = len(ones)
    flagged = [o for o in ones if o.estimate.ambiguous]
    ambiguous = 2 * len(flagged) > n if n > 1 else bool(flagged)
    kind = Counter(o.estimate.ambiguity for o in flagged).most_common(1)[0][0] if ambiguous else ""
    named = Counter(k for o in ones for k in o.links)
    words = Counter(verdict(robot, o.estimate).word for o in ones)
    word = min(words, key=lambda w: (-words[w], list(Word).index(w)))
    code_votes = Counter(c for o in ones for c in set(o.estimate.codes))
    codes = tuple(c for c in REASON_CODES if 2 * code_votes[c] >= n and code_votes[c])
    links = tuple(sorted({k for k, c in named.items() if 2 * c >= n} | {best_link}))
    typical = min(winners, key=lambda o: abs(o.estimate.cost - med([w.estimate.cost
                                                                     for w in winners])))
    cost = med([o.estimate.cost for o in winners])
    tau_norm = med([o.estimate.tau_norm for o in ones])
    sigma = med([o.sigma for o in ones])
    resid = med([o.resid_norm for o in winners])
    if setting == "rest+resid":
        gof = float("nan")
    elif setting in ("cone", "model", "default"):  # the estimator's own test, rest level
        gof = med([o.estimate.fit_pvalue for o in winners])
    else:
        gof = med([_gof_pvalue((o.resid_norm / o.sigma) ** 2, nv - N_FIT) for o in winners])
    return TouchRow(
        touch=Path(touch.source_file).stem, link=touch.link, config=touch.config,
        setting=setting, aggregation=agg, est_link=best_link, ambiguous=ambiguous, kind=kind,
        codes=codes, verdict=str(word),
        candidate_links=links, s=med([o.estimate.s for o in winners]), cost=cost,
        angle_deg=float(np.degrees(np.arccos(np.clip(1.0 - cost, -1.0, 1.0)))),
        true_link_angle_deg=med([o.true_link_angle for o in ones]),
        true_link_dist=med([o.true_link_dist for o in winners]),
        free_joints=torque_free_joints(typical.estimate),
        amplitude=med([o.estimate.amplitude for o in winners]), resid_norm=resid,
        tau_norm=tau_norm, distal_norm=float(np.linalg.norm(touch.delta_tau_mean[touch.link:])),
        sigma=sigma, snr=tau_norm / (sigma * math.sqrt(nv)), gof_p=gof,
        last_sig_joint=last_sig, beyond=_explain_beyond(robot, typical, last_sig, coax),
        n_est=n, agree=len(winners) / n,
    )


def mean_row(robot: RobotModel, touch: Touch, setting: str = "rest", pooled: float = 0.0,
             coax=None) -> TouchRow:
    """One touch's line of the ``mean`` aggregation under a noise setting (the report's own
    path; "default" is the app's Franka replay estimate). ``pooled`` [N m]: the pooled rest
    level (the "pooled" setting only); ``coax``: coaxial_joints at the touch's pose."""
    coax = coax if coax is not None else coaxial_joints(robot, touch.q)
    n_rest = len(_distinct(touch.tau_rest))
    n_touch = len(np.unique(touch.delta_tau, axis=0))
    level = pooled if setting == "pooled" else _rms(rest_std(touch))
    sigma = input_noise(level, n_rest, n_touch)
    last_sig = last_significant_joint(touch.delta_tau_mean, significance_threshold(touch))
    one = _estimate(robot, touch, touch.q, touch.delta_tau_mean, sigma, setting)
    return _row_for(robot, touch, setting, "mean", [one], last_sig, coax)


def run_report(
    touches: Sequence[Touch] | None = None, robot: RobotModel | None = None,
    data: str | Path | None = None,
) -> FrankaReport:
    """Runs every noise setting and aggregation on every touch.

    Args:
        touches: the touches (default: ``load_touches(data)``).
        robot: the Panda model (default: ``assets/panda/panda.xml``).
        data: data folder or csv, used when ``touches`` is None.
    """
    touches = list(touches) if touches is not None else load_touches(data)
    robot = robot if robot is not None else RobotModel.from_mjcf(resolve_robot("panda"))
    pooled = _rms(pooled_rest_std(touches))
    coax = coaxial_joints(robot, touches[0].q)
    rows: list[TouchRow] = []
    for touch in touches:
        n_rest = len(_distinct(touch.tau_rest))
        keep = np.sort(np.unique(touch.delta_tau, axis=0, return_index=True)[1])
        d_rows, q_rows = touch.delta_tau[keep], touch.q_touch[keep]
        base = {"rest": _rms(rest_std(touch)), "pooled": pooled}
        base["rest+resid"] = base["model"] = base["cone"] = base["default"] = base["rest"]
        last_sig = last_significant_joint(touch.delta_tau_mean, significance_threshold(touch))
        for setting in NOISE_SETTINGS:
            s_row = input_noise(base[setting], n_rest, None)
            rows.append(mean_row(robot, touch, setting, pooled, coax))
            ones = [_estimate(robot, touch, q, d, s_row, setting)
                    for q, d in zip(q_rows, d_rows, strict=True)]
            rows.append(_row_for(robot, touch, setting, "rows", ones, last_sig, coax))
    shares = []
    for setting in NOISE_SETTINGS:
        for agg in AGGREGATIONS:
            sel = [r for r in rows if r.setting == setting and r.aggregation == agg]
            shares.append({"setting": setting, "aggregation": agg, **shares_of(sel)})
    distal = max(
        (float(np.max(np.abs(t.delta_tau_mean[t.link:]))) for t in touches if t.link < robot.nv),
        default=0.0,
    )
    distal_row = max(
        (float(np.max(np.abs(t.delta_tau[:, t.link:]))) for t in touches if t.link < robot.nv),
        default=0.0,
    )
    coaxial = [(s.body, s.geom, c) for s, c in zip(robot.segments, coax, strict=True)]
    boundaries = _boundaries(robot, touches[0].q, coax)
    return FrankaReport(rows=rows, shares=shares, coaxial=coaxial, boundaries=boundaries,
                        pooled_sigma=pooled,
                        distal_max=distal, distal_row_max=distal_row)
