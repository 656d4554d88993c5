r"""The one check against a real arm: the estimator on 21 real Franka Panda touches.

``python -m app.franka.report [--data PATH] [--out reports/franka]`` runs the estimator on every
touch of ``shared/data/franka_contacts`` (7 links x 3 touches, only the touched link is known)
and writes ``report.md``, ``touches.csv``, ``summary.json`` and two PNGs into ``--out``.

What is estimated (decided here, stated in the report):

* Torques: ``Touch.delta_tau`` = tau_ext of the touch rows minus the mean of the rest rows of
  the same touch; q from the data. Two *aggregations*, both reported:

  - ``mean``: one estimate on the mean of the touch block (``Touch.delta_tau_mean``) at the
    mean rest q;
  - ``rows``: one estimate per *distinct* touch row (duplicated rows dropped: they carry no new
    value) at that row's q, aggregated by a majority vote over the best link (ties: the link
    whose rows have the lowest median cost); "candidate links" are those named by at least
    half of the rows; s, cost, angle, amplitude are medians over the rows that voted for the
    winning link.

* Noise levels (never tuned on these touches; they look at rest rows or at the fit residual,
  never at the touch labels). The estimator assumes i.i.d. noise of one standard deviation
  per joint, so per-joint standard deviations are combined as their root mean square (this
  keeps E|noise|^2 right):

  - ``rest``: sigma_j = std (ddof 1) of the distinct rest rows of the same touch, per joint;
  - ``pooled``: sigma_j pooled over the rest blocks of all 21 touches (each about its own
    mean);
  - ``rest+resid``: max(``rest``, |tau - tau_explained| / sqrt(nv - 3)), the a-posteriori
    noise level of a first fit (nv equations, 3 unknowns s, phi, f): it lets the ambiguity
    tolerance grow to cover model error, which the rest rows cannot see.

  The noise of the estimator's *input* follows from sigma and the distinct row counts
  n_rest, n_touch: sigma * sqrt(1/n_touch + 1/n_rest) for the block mean, sigma *
  sqrt(1 + 1/n_rest) for one row (the rest mean is subtracted from both).

* Detection is left to the glove label (every touch block is a contact), so the estimator's
  own onset threshold is switched off (``onset_sigmas=0``); the report still gives
  |Delta tau| / (sigma sqrt(nv)), the detection margin in noise norms (default onset: 5).

The module holds no estimator math: it calls ``ContactEstimator.estimate`` / ``.profile`` and
reads their results.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shlex
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from app.franka.data import FrankaDataError, Touch, default_data_dir, load_touches
from app.franka.estimates import (  # noqa: F401  (re-exported: the report's helpers)
    _distinct,
    _rms,
    candidate_links,
    estimator_for,
    input_noise,
    link_of,
    rest_noise_of_mean,
    rest_std,
)
from app.robots import REPO_ROOT, resolve_robot
from app.truth import project
from estimator import REASON_CODES, ContactEstimate, ContactEstimator, RobotModel
from estimator.ambiguity import chi2_sf

__all__ = [
    "AGGREGATIONS",
    "DEFAULT_OUT",
    "DISTAL_TOL",
    "GOF_LEVEL",
    "MODEL_ERROR_DEG",
    "NOISE_SETTINGS",
    "ROW_COLUMNS",
    "SHARE_COLUMNS",
    "SIGNIFICANT_SIGMAS",
    "TORQUE_FREE_ARM",
    "candidate_links",
    "coaxial_joints",
    "confusion",
    "distance_to_link",
    "estimator_for",
    "FrankaReport",
    "input_noise",
    "joint_noise",
    "last_significant_joint",
    "link_of",
    "main",
    "pooled_rest_std",
    "rest_noise_of_mean",
    "rest_std",
    "run_report",
    "significance_threshold",
    "target_47_met",
    "torque_free_joints",
    "TouchRow",
    "write_report",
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


def _shares(rows: Sequence[TouchRow]) -> dict:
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
    est = estimator_for(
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
    elif setting in ("cone", "model"):  # the estimator's own test at the rest level
        gof = med([o.estimate.fit_pvalue for o in winners])
    else:
        gof = med([_gof_pvalue((o.resid_norm / o.sigma) ** 2, nv - N_FIT) for o in winners])
    return TouchRow(
        touch=Path(touch.source_file).stem, link=touch.link, config=touch.config,
        setting=setting, aggregation=agg, est_link=best_link, ambiguous=ambiguous, kind=kind,
        codes=codes,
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
        n_touch = len(d_rows)
        base = {"rest": _rms(rest_std(touch)), "pooled": pooled}
        base["rest+resid"] = base["model"] = base["cone"] = base["rest"]
        last_sig = last_significant_joint(touch.delta_tau_mean, significance_threshold(touch))
        for setting in NOISE_SETTINGS:
            s_mean = input_noise(base[setting], n_rest, n_touch)
            s_row = input_noise(base[setting], n_rest, None)
            one = _estimate(robot, touch, touch.q, touch.delta_tau_mean, s_mean, setting)
            rows.append(_row_for(robot, touch, setting, "mean", [one], last_sig, coax))
            ones = [_estimate(robot, touch, q, d, s_row, setting)
                    for q, d in zip(q_rows, d_rows, strict=True)]
            rows.append(_row_for(robot, touch, setting, "rows", ones, last_sig, coax))
    shares = []
    for setting in NOISE_SETTINGS:
        for agg in AGGREGATIONS:
            sel = [r for r in rows if r.setting == setting and r.aggregation == agg]
            shares.append({"setting": setting, "aggregation": agg, **_shares(sel)})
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


# ----------------------------------------------------------------------------- writing
ROW_COLUMNS = (
    "touch", "true link", "est. link", "ambiguous", "reasons", "candidate links", "s", "cost",
    "angle [deg]", "true-link angle [deg]", "to true link [cm]", "torque-free joints",
    "amplitude [N]", "|resid| [N m]", "|dtau| [N m]",
    "sigma [N m]", "margin", "GOF p", "last sig. joint", "agree", "note",
)
"""Columns of every per-touch table in report.md."""

SHARE_COLUMNS = (
    "noise", "aggregation", "1-3 best", "1-3 among", "1-3 flagged or true",
    "4-7 best", "4-7 among", "4-7 links/answer", "target 4-7", "target 1-3",
)
"""Columns of the shares table in report.md."""


def _links(links: Sequence[int]) -> str:
    return " ".join(str(k) for k in links) if links else "-"


def _note(r: TouchRow) -> str:
    notes = []
    if not math.isnan(r.gof_p) and r.gof_p < GOF_LEVEL:
        notes.append(f"model rejected (residual {r.resid_norm:.3f} N m)")
    if r.beyond:
        notes.append(f"beyond last sig. joint: {r.beyond}")
    if r.snr < 5.0:
        notes.append("below default onset")
    return "; ".join(notes)


def _row_cells(r: TouchRow) -> list[str]:
    amb = f"yes ({r.kind})" if r.ambiguous else "no"
    return [
        f"`{r.touch}`", str(r.link), str(r.est_link), amb, " ".join(r.codes) or "-",
        _links(r.candidate_links),
        f"{r.s:.3f}", f"{r.cost:.2e}", f"{r.angle_deg:.2f}", f"{r.true_link_angle_deg:.2f}",
        f"{100 * r.true_link_dist:.1f}", _links(r.free_joints),
        f"{r.amplitude:.1f}", f"{r.resid_norm:.3f}", f"{r.tau_norm:.2f}", f"{r.sigma:.4f}",
        f"{r.snr:.1f}", "nan" if math.isnan(r.gof_p) else f"{r.gof_p:.1e}",
        str(r.last_sig_joint), f"{r.agree:.2f}", _note(r),
    ]


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in body]
    return lines


def _pct(x: float) -> str:
    return "nan" if math.isnan(x) else f"{100 * x:.0f} %"


def _share_cells(sh: dict) -> list[str]:
    a, b = sh["1-3"], sh["4-7"]
    ok47 = target_47_met(b)
    ok13 = a["flagged_or_true"] >= 1.0
    return [
        sh["setting"], sh["aggregation"],
        f"{_pct(a['best'])} ({round(a['best'] * a['n'])}/{a['n']})",
        f"{_pct(a['among'])} ({round(a['among'] * a['n'])}/{a['n']})",
        f"{_pct(a['flagged_or_true'])} ({round(a['flagged_or_true'] * a['n'])}/{a['n']})",
        f"{_pct(b['best'])} ({round(b['best'] * b['n'])}/{b['n']})",
        f"{_pct(b['among'])} ({round(b['among'] * b['n'])}/{b['n']})",
        f"{b['links']:.2f}", "met" if ok47 else "not met", "met" if ok13 else "not met",
    ]


def target_47_met(b: dict) -> bool:
    """Issue 10's target on links 4-7: the true link among the answer's links on >= 95 %,
    at most 2 links per answer on average, the best on the true link on >= 75 %."""
    return b["among"] >= 0.95 and b["links"] <= 2.0 and b["best"] >= 0.75


def confusion(rows: Sequence[TouchRow], n_links: int = 7) -> np.ndarray:
    """(n_links, n_links + 1) counts: row = true link - 1, column = estimated link (0: none)."""
    m = np.zeros((n_links, n_links + 1), dtype=int)
    for r in rows:
        m[r.link - 1, r.est_link] += 1
    return m


def _confusion_lines(rows: Sequence[TouchRow]) -> list[str]:
    m = confusion(rows)
    header = ["true \\ est.", *[str(k) for k in range(1, 8)]]
    body = [[str(i + 1), *[str(v) if v else "." for v in m[i, 1:]]] for i in range(7)]
    return _table(header, body)


def _touch_list(rows: Sequence[TouchRow], fmt) -> str:
    return ", ".join(fmt(r) for r in rows) if rows else "none"


def _findings(rep: FrankaReport) -> list[str]:
    """Prose findings; every number and touch named in it is computed from the rows."""
    prim = _sel(rep, "rest", "mean")
    return (_physics_findings(rep, prim) + _link1_findings(prim) + _coaxial_findings(prim)
            + _rows_findings(rep, prim) + _noise_findings(rep, prim) + _target_findings(rep)
            + _cone_findings(rep, prim))


def _sel(rep: FrankaReport, setting: str, agg: str) -> list[TouchRow]:
    """The rows of one setting and aggregation."""
    return [r for r in rep.rows if r.setting == setting and r.aggregation == agg]


def _joints(js) -> str:
    return ", ".join(f"J{j}" for j in js) or "none"


def _physics_findings(rep: FrankaReport, prim: list[TouchRow]) -> list[str]:
    """The data's physics and the normal-force model's residuals against it."""
    L: list[str] = []
    rejected = sorted((r for r in prim if r.gof_p < GOF_LEVEL), key=lambda r: -r.angle_deg)
    angles = np.array([r.angle_deg for r in prim])
    noise_angles = np.degrees(np.array(
        [math.atan(r.sigma * math.sqrt(7 - N_FIT) / r.tau_norm) for r in prim]))
    lo = [r for r in prim if r.link <= 4]
    hi = [r for r in prim if r.link >= 5]
    L += [
        "### Physics of the data",
        "",
        "A force on link k torques joints 1..k only. On the block mean the joints beyond the "
        f"touched link carry at most {rep.distal_max:.3f} N m over all 21 touches (tolerance "
        f"{DISTAL_TOL} N m, asserted in tests/test_franka_report.py); single rows reach "
        f"{rep.distal_row_max:.3f} N m. The last joint with torque significant against the "
        "rest noise (column \"last sig. joint\") is often beyond the touched link all the "
        "same: the rest rows' spread (a few mN m on the wrist joints) is smaller than the bias "
        "drift between the rest and touch blocks.",
        "",
        "### The normal-force model against the real residuals",
        "",
        f"With the rest noise level and the block mean, the residual angle of the best "
        f"estimate is {np.median(angles):.1f} deg in the median (range {angles.min():.2f} - "
        f"{angles.max():.1f} deg), while the rest noise alone would leave about "
        f"{np.median(noise_angles):.2f} deg (median of atan(sigma sqrt(nv - 3) / |dtau|)). "
        f"The chi-square goodness-of-fit test at the rest noise rejects the model (p < "
        f"{GOF_LEVEL:g}) on {len(rejected)} of {len(prim)} touches: "
        + _touch_list(rejected, lambda r: f"`{r.touch}` (link {r.link}, {r.angle_deg:.1f} deg, "
                                          f"|resid| {r.resid_norm:.3f} N m)")
        + ". On these touches a normal force on the modelled cylinders does not explain the "
        "measured torques to the sensor's noise; the rest is model error: tangential "
        "(friction) forces of the hand, a contact patch instead of a point, the cylinders only "
        "approximating the shells, and bias drift between the rest and touch blocks (up to "
        f"{rep.distal_max:.3f} N m on the block mean of joints beyond the touched link, where "
        "physics says zero). Median residual angle on links 1-4: "
        f"{np.median([r.angle_deg for r in lo]):.1f} deg, on links 5-7: "
        f"{np.median([r.angle_deg for r in hi]):.1f} deg (median |dtau| "
        f"{np.median([r.tau_norm for r in lo]):.1f} and "
        f"{np.median([r.tau_norm for r in hi]):.1f} N m): the pushes on the wrist are both "
        "stronger and explained worse, which is what a tangential component that grows with "
        "the push would do.",
        "",
    ]
    worst = [r for r in prim if r.true_link_angle_deg > 5.0]
    L += [
        "Touches whose true link cannot reach 5 deg anywhere (the best angle reachable on the "
        "true link's cylinders): "
        + _touch_list(worst, lambda r: f"`{r.touch}` (link {r.link}: {r.true_link_angle_deg:.1f}"
                                       f" deg; best link {r.est_link} at {r.angle_deg:.1f} deg)")
        + ". There a radial force on the touched link's modelled cylinders cannot reproduce the "
        "measured torque direction: the touch was off the modelled shell (e.g. beyond a "
        "cylinder's end, see the coaxial case below), its tangential part mattered, or (on a "
        "weak touch) the bias drift dominates.",
        "",
    ]
    return L


def _link1_findings(prim: list[TouchRow]) -> list[str]:
    """Link 1: one equation for (s, phi, f), a flat valley."""
    L: list[str] = []
    link1 = [r for r in prim if r.link == 1]
    big = [r for r in prim if r.kind == "valley" and r.amplitude > 100]
    L += [
        "### Link 1",
        "",
        "A force on link 1 acts on joint 1 only. Of link 1's three cylinders the column is "
        "coaxial with joint 1 (a radial force on it makes no torque at all), but the bend and "
        "the shoulder drum leave the joint-1 axis, so their radial forces do make joint-1 "
        "torque: the normal-force model can explain a link-1 touch, with one equation for "
        "(s, phi, f), i.e. along a flat valley, which also runs onto link 2's shoulder drum "
        "(coaxial with J2: J1 torque only) and onto link 3 where the force line meets the J2 "
        "axis. On the data: "
        + _touch_list(link1, lambda r: f"`{r.touch}` best on link {r.est_link} "
                      f"({r.angle_deg:.2f} deg), link 1 reaches {r.true_link_angle_deg:.2f} "
                      f"deg, {'ambiguous (' + r.kind + ')' if r.ambiguous else 'not flagged'}")
        + ". What the other links explain better than link 1 is the small Delta tau on joints "
        "2-7 (bias drift; physically zero): "
        + _touch_list(link1, lambda r: f"`{r.touch}` {r.distal_norm:.3f} N m there, "
                                       f"{100 * r.distal_norm / r.tau_norm:.0f} % of |dtau|")
        + ". On a weak touch that share is large, and a tolerance built from the rest noise "
        "treats it as signal. The amplitude of a valley estimate is arbitrary (it grows "
        "without bound toward a joint axis: "
        + _touch_list(big, lambda r: f"{r.amplitude:.0f} N on `{r.touch}`")
        + "): it is not a measurement.",
        "",
    ]
    return L


def _coaxial_findings(prim: list[TouchRow]) -> list[str]:
    """Coaxial cylinders: link k or link k+1, and placements beyond the last torqued joint."""
    L: list[str] = []
    beyond = [r for r in prim if r.beyond]
    wrong = [r for r in prim if not r.correct]
    L += [
        "### Coaxial cylinders: link k or link k+1",
        "",
        "A radial force on a cylinder coaxial with joint k+1 makes no torque on joint k+1. On "
        "the Panda the backbone runs along a joint axis across almost every joint: link 1's "
        "and link 2's shoulder halves on the J2 axis, link 2's column end and link 3's column "
        "on the J3 axis, link 3's and link 4's elbow halves on the J4 axis, link 4's forearm "
        "root and link 5's forearm on the J5 axis, link 5's wrist housing and link 6's hub on "
        "the J6 axis, link 6's J7 housing and link 7's flange on the J7 axis (tables below). "
        "On such a line a force on link k and the same force on link k+1 make the same "
        "torques on joints 1..k and none on joint k+1, so the torques cannot tell the links "
        "apart: only the axial position along the line does, and a centimetre of location "
        "error moves the estimate across the boundary. Wrong-link estimates (rest noise, block "
        "mean), with the distance from the estimated axis point to the true link's cylinders "
        "and the joints on which the estimate's force is torque-free by geometry: "
        + _touch_list(wrong, lambda r: f"`{r.touch}` (true {r.link}, est. {r.est_link}, "
                                       f"{100 * r.true_link_dist:.1f} cm away, torque-free on "
                                       f"{_joints(r.free_joints)}; {r.angle_deg:.1f} deg vs "
                                       f"{r.true_link_angle_deg:.1f} deg on the true link)")
        + f". {sum(r.est_link == r.link + 1 for r in wrong)} of these {len(wrong)} name the "
        "next link toward the tip. The J5 and J6 axes of the Panda cross (DH a = d = 0 for J6) "
        "at the wrist centre, "
        "where link 6's J7-offset cylinder starts: a force through that point makes no torque "
        "on J5 and J6 whatever its direction, so a link-5 touch with little J5 torque can be "
        "explained on link 6 there.",
        "",
        "A placement beyond the last joint with significant torque is legitimate under the "
        "model only where the estimate's force makes (almost) no torque there. On the "
        "block-mean estimates (rest noise): "
        + _touch_list(beyond, lambda r: f"`{r.touch}` (true {r.link}, est. {r.est_link}, last "
                                        f"sig. joint {r.last_sig_joint}: {r.beyond})")
        + ".",
        "",
    ]
    return L


def _rows_findings(rep: FrankaReport, prim: list[TouchRow]) -> list[str]:
    """The block mean against the per-row majority."""
    L: list[str] = []
    rows = _sel(rep, "rest", "rows")
    split = [r for r in rows if r.agree < 1.0]
    changed = [(a, b) for a, b in zip(prim, rows, strict=True) if a.est_link != b.est_link]
    L += [
        "### Block mean or rows",
        "",
        "The best link of the per-row majority differs from the block mean's on "
        + _touch_list(changed, lambda ab: f"`{ab[0].touch}` ({ab[0].est_link} -> "
                                          f"{ab[1].est_link})")
        + "; the rows of "
        + _touch_list(split, lambda r: f"`{r.touch}` ({100 * r.agree:.0f} % for link "
                                       f"{r.est_link})")
        + " do not agree among themselves. Single rows carry the full sensor noise (per row, "
        f"the joints beyond the touched link reach {rep.distal_row_max:.3f} N m against "
        f"{rep.distal_max:.3f} N m for the block mean), so the block mean is the steadier "
        "input; the arm is held still, so averaging loses only the rise or fall of the force, "
        "which changes the amplitude and not (for a fixed contact point) the direction.",
        "",
    ]
    return L


def _noise_findings(rep: FrankaReport, prim: list[TouchRow]) -> list[str]:
    """What the noise level changes: the ambiguity tolerance, not the best estimate."""
    L: list[str] = []
    rest47 = [r for r in prim if not r.proximal]
    resid47 = [r for r in _sel(rep, "rest+resid", "mean") if not r.proximal]
    gained = [b for a, b in zip(rest47, resid47, strict=True) if b.among and not a.among]
    calm = [r for r in _sel(rep, "rest+resid", "mean") if not r.ambiguous]
    L += [
        "### Noise level and the ambiguity tolerance",
        "",
        "The best estimate does not depend on noise_std (the profile search does not use it), "
        "so the \"best\" shares are the same under the rest, pooled and rest+resid settings "
        "(the cone setting is another force model); the noise level only "
        "sets the tolerance within which rivals become candidates. At the rest noise that "
        "tolerance is a fraction of a degree, while the real residuals are degrees: the "
        "estimator is overconfident on real data, naming one link where others fit within the "
        "model error. Raising the noise to the a-posteriori level of the fit (rest+resid) adds "
        "the true link as a candidate on links 4-7 for "
        + _touch_list(gained, lambda r: f"`{r.touch}`")
        + "; it leaves unflagged "
        + _touch_list(calm, lambda r: f"`{r.touch}` ({r.angle_deg:.1f} deg, "
                                      f"{'right' if r.correct else 'wrong'} link)")
        + ".",
        "",
    ]
    return L


def _cone_findings(rep: FrankaReport, prim: list[TouchRow]) -> list[str]:
    """The experimental friction-cone model on the same touches."""
    L: list[str] = []
    cone_rows = _sel(rep, "cone", "mean")
    if not cone_rows:
        return L
    rejected = [r for r in cone_rows if r.gof_p < GOF_LEVEL]
    rejected_normal = [r for r in prim if r.gof_p < GOF_LEVEL]
    cone47 = [r for r in cone_rows if not r.proximal]
    L += [
        "### The friction cone (experimental force model)",
        "",
        "With the force allowed to lean off the normal by up to atan(0.5) = 27 deg "
        "(`force_model='cone'`, friction fixed before this run), the goodness-of-fit test "
        f"at the rest noise rejects the model on {len(rejected)} of {len(cone_rows)} touches "
        f"(the normal model: {len(rejected_normal)}), with 2 dof left instead of 4. The best "
        f"link is right on {sum(r.correct for r in cone47)} of {len(cone47)} touches of "
        f"links 4-7 and among the candidates on {sum(r.among for r in cone47)}: tangential "
        "forces explain much of the residual, but the link is not better told apart, since "
        "more freedom also lets neighbouring links fit. Wrong best links with the cone: "
        + _touch_list([r for r in cone_rows if not r.correct],
                      lambda r: f"`{r.touch}` ({r.link} -> {r.est_link})")
        + ".",
        "",
    ]
    return L


def _needed_model_error(r: TouchRow) -> float:
    """[deg] The model_error at which the true link's best point would fit within the
    tolerance's model part alone: 1 - cos(kappa) = cost(true link) - cost(best)."""
    excess = math.cos(math.radians(r.angle_deg)) - math.cos(math.radians(r.true_link_angle_deg))
    return math.degrees(math.acos(min(1.0, max(-1.0, 1.0 - max(excess, 0.0)))))


def _why(r: TouchRow) -> str:
    codes = " ".join(r.codes) or "no reason code"
    return (f"`{r.touch}` (link {r.link}, best {r.est_link} at {r.angle_deg:.2f} deg, the true "
            f"link at best {r.true_link_angle_deg:.2f} deg: it needs model_error >= "
            f"{_needed_model_error(r):.1f} deg; named {_links(r.candidate_links)}; {codes})")


def _target_findings(rep: FrankaReport) -> list[str]:
    """Issue 10's targets under the model setting, and why each miss, touch by touch."""
    L = ["### The new defaults (model setting) against the targets", ""]
    for agg in AGGREGATIONS:
        sel = [r for r in rep.rows if r.setting == "model" and r.aggregation == agg]
        sh = _shares(sel)
        d47 = [r for r in sel if not r.proximal]
        missed = [r for r in d47 if not r.among]
        wide = [r for r in d47 if len(set(r.candidate_links) | {r.est_link}) > 2]
        wrong = [r for r in d47 if not r.correct]
        silent = [r for r in sel if r.proximal and not (r.correct or r.flagged)]
        L += [
            f"**{agg}**: links 4-7 true link among the answer's links on "
            f"{_pct(sh['4-7']['among'])} (target 95 %) with {sh['4-7']['links']:.2f} links per "
            f"answer (target <= 2), best {_pct(sh['4-7']['best'])} (target 75 %): "
            f"{'met' if target_47_met(sh['4-7']) else 'not met'}; links 1-3 true or flagged "
            f"{_pct(sh['1-3']['flagged_or_true'])} (target 100 %).",
            "",
            f"* True link missed (the tolerance, built from the rest noise, the fit's residual "
            f"and model_error {MODEL_ERROR_DEG:g} deg, does not reach the true link's best "
            f"fit): " + _touch_list(missed, _why) + ".",
            "* Answers naming more than 2 links (rivals within the widened tolerance; real "
            "residuals are larger than the stress bench's, so the residual-implied level "
            "widens the set further): "
            + _touch_list(wide, lambda r: f"`{r.touch}` ({_links(r.candidate_links)}; "
                                          f"{' '.join(r.codes) or '-'})") + ".",
            "* Wrong best link on links 4-7: "
            + _touch_list(wrong, lambda r: f"`{r.touch}` ({r.link} -> {r.est_link}, "
                                           f"{'named' if r.among else 'not named'})") + ".",
            "* Links 1-3 neither right nor flagged: " + _touch_list(silent, _why) + ".",
            "",
        ]
    return L


def write_report(rep: FrankaReport, out: Path, command: str) -> Path:
    """Writes report.md, touches.csv, summary.json and the PNGs into out; returns report.md."""
    out.mkdir(parents=True, exist_ok=True)
    L = _intro(rep, command)
    L += [
        "## Shares",
        "",
        "\"best\": the true link is the best estimate's link. \"among\": it is among the "
        "answer's links (\"candidate links\"). \"links/answer\": their mean count. "
        "\"flagged\": ambiguous, or carrying any reason code (column \"reasons\"). Targets "
        "(issue 10): links 4-7 among >= 95 % with at most 2 links per answer on average and "
        "best >= 75 %; links 1-3 flagged or the true link named by the best estimate on 100 %.",
        "",
        *_table(SHARE_COLUMNS, [_share_cells(s) for s in rep.shares]),
        "",
        "## Confusion tables (true link vs best estimate's link)",
        "",
    ]
    L += _confusion_section(rep)
    L += ["![confusion](confusion.png)", "", "## Findings", "", *_findings(rep)]
    L += _geometry_section(rep)
    L += ["", "![residual angle](residual_angle.png)", "", "## Per-touch tables", ""]
    for setting in NOISE_SETTINGS:
        for agg in AGGREGATIONS:
            sel = [r for r in rep.rows if r.setting == setting and r.aggregation == agg]
            L += [f"### noise {setting}, {agg}", "",
                  *_table(ROW_COLUMNS, [_row_cells(r) for r in sel]), ""]
    text = "\n".join(L) + "\n"
    path = out / "report.md"
    path.write_text(text, encoding="utf-8")
    _write_csv(rep, out / "touches.csv")
    (out / "summary.json").write_text(
        json.dumps({"name": "franka", "command": command, "shares": rep.shares}, indent=2)
        + "\n", encoding="utf-8")
    _plots(rep, out)
    return path


def _intro(rep: FrankaReport, command: str) -> list[str]:
    """The heading, the data and what was run."""
    return [
        "# Franka Panda: the estimator on 21 real touches",
        "",
        f"Made by: `{command}`",
        "",
        "Data: `shared/data/franka_contacts` (real Franka Panda, 7 links x 3 touches, only the "
        "touched link is known; MIT licence, Copyright (c) 2024 Maryam REZAYATI). Model: "
        "`assets/panda/panda.xml` (21 cylinders from published geometry, not fitted to this "
        "data). These touches are a test set: no option was tuned on them.",
        "",
        "## What was run",
        "",
        "* Torques: Delta tau = tau_ext of the touch rows minus the mean of the rest rows of the "
        "same touch (`Touch.delta_tau`); q from the data.",
        "* Aggregations (both reported): "
        + "; ".join(f"**{k}**: {v}" for k, v in AGGREGATIONS.items())
        + ". For **rows**, duplicated log rows are dropped first; ties of the vote go to the "
        "link with the lowest median cost; \"candidate links\" are those named by at least half "
        "of the rows; s, cost, angle and amplitude are medians over the rows that voted for the "
        "winning link; \"ambiguous\" means a majority of rows were flagged.",
        "* Noise settings (none looks at the touch labels; all reported side by side): "
        + "; ".join(f"**{k}**: {v}" for k, v in NOISE_SETTINGS.items())
        + f". Pooled level: {rep.pooled_sigma:.4f} N m. The estimator's input noise is sigma * "
        "sqrt(1/n_touch + 1/n_rest) for the block mean and sigma * sqrt(1 + 1/n_rest) for one "
        "row (n = distinct rows); the tables give that input value.",
        "* Estimator: `ContactEstimator(robot, noise_std=<input noise>, onset_sigmas=0)`, all "
        "else default (confidence 0.95, ambiguity distance 2 cm, max_force 300 N); the model "
        f"setting adds `model_error={MODEL_ERROR_DEG:g} deg` and noise_from_residual. Every "
        "option was fixed before this report ran (model_error by the stress bench's rule, "
        "`python -m benchmarks.stress`, on simulated perturbations); none was tuned on these "
        "touches. Detection is the glove "
        "label's job here; \"margin\" = |Delta tau| / (sigma sqrt(7)) is what the default "
        "detector (onset at 5) would have seen.",
        "* \"candidate links\": the best estimate's link, its candidates' links, every link "
        "that its noise interval or a flat valley covers, and the pair a \"coaxial\" reason "
        "names. \"reasons\": the estimate's reason codes (`ContactEstimate.codes`: valley, "
        "rival, uncertain, coaxial, model_rejected, implausible_force). \"among\" = the true "
        "link is one of "
        "them. \"true-link angle\": the best residual angle reachable anywhere on the true link "
        "(profile grid); a diagnostic, it used the label and fed nothing back.",
        f"* \"last sig. joint\": the last joint j with |mean Delta tau_j| > "
        f"{SIGNIFICANT_SIGMAS:g} sigma_j, sigma_j = per-joint rest std of the same touch "
        "propagated to the block mean (relative to the noise only; the same for every noise "
        "setting). "
        f"\"GOF p\": chi-square ({7 - N_FIT} dof: 7 torques, 3 unknowns s, phi, f; cone: 2 "
        "dof, 5 unknowns) p-value of "
        "|resid|^2 / sigma^2, sigma = the noise_std given to the estimator (nan for "
        "rest+resid, whose sigma comes from the residual; model and cone: the estimator's own "
        "fit_pvalue at the rest level); the note says \"model rejected\" "
        f"below p = {GOF_LEVEL:g}. \"to true link\": distance from the best's axis point to "
        "the true link's cylinder axes; \"torque-free joints\": joints on which the best's "
        f"force has a moment arm below {1e3 * TORQUE_FREE_ARM:g} mm (coaxial cylinder, force "
        "line through or parallel to the axis). \"agree\": share of the rows voting for the "
        "reported link (1 for the block mean).",
        "",
    ]


def _confusion_section(rep: FrankaReport) -> list[str]:
    """Confusion tables per aggregation; settings whose matrices agree are shown once."""
    L: list[str] = []
    for agg in AGGREGATIONS:
        # Settings whose matrices agree are shown once (the best does not use noise_std).
        groups: dict[bytes, list[str]] = {}
        for setting in NOISE_SETTINGS:
            sel = [r for r in rep.rows if r.setting == setting and r.aggregation == agg]
            groups.setdefault(confusion(sel).tobytes(), []).append(setting)
        for names in groups.values():
            sel = [r for r in rep.rows if r.setting == names[0] and r.aggregation == agg]
            L += [f"**{agg}; noise {', '.join(names)}**", "", *_confusion_lines(sel), ""]
    return L


def _geometry_section(rep: FrankaReport) -> list[str]:
    """The coaxial cylinders and the backbone's link boundaries."""
    L: list[str] = []
    L += ["Cylinders coaxial with a joint (a radial force on them makes no torque on it):", ""]
    L += _table(("body", "geom", "coaxial with joint(s)"),
                [[b, g, ", ".join(f"J{j}" for j in c)] for b, g, c in rep.coaxial if c])
    L += ["", "Where the backbone passes to the next link (gap between the two cylinders' axis "
          "ends; \"shared axis\": the joint whose axis carries both):", ""]
    L += _table(("last cylinder of link k", "first cylinder of link k+1", "gap [mm]",
                 "shared axis"),
                [[a, b, f"{1e3 * g:.3f}", f"J{j}" if j else "-"] for a, b, g, j in rep.boundaries])
    return L


def _write_csv(rep: FrankaReport, path: Path) -> None:
    names = [f for f in TouchRow.__dataclass_fields__]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(names)
        for r in rep.rows:
            d = asdict(r)
            d["candidate_links"] = " ".join(str(k) for k in r.candidate_links)
            d["free_joints"] = " ".join(str(k) for k in r.free_joints)
            w.writerow([d[n] for n in names])


def _plots(rep: FrankaReport, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.8), dpi=80,
                             gridspec_kw={"width_ratios": [1, 1, 1.5]})
    for ax, agg in zip(axes[:2], AGGREGATIONS, strict=True):
        # The best estimate does not depend on noise_std: one matrix per aggregation.
        sel = [r for r in rep.rows if r.setting == "rest" and r.aggregation == agg]
        m = confusion(sel)[:, 1:]
        ax.imshow(m, cmap="Blues", vmin=0, vmax=3)
        for a in range(7):
            for b in range(7):
                if m[a, b]:
                    ax.text(b, a, str(m[a, b]), ha="center", va="center", fontsize=9,
                            color="white" if m[a, b] >= 2 else "black")
        ax.set_xticks(range(7), [str(k) for k in range(1, 8)], fontsize=8)
        ax.set_yticks(range(7), [str(k) for k in range(1, 8)], fontsize=8)
        ax.set_title(f"best link, {agg} (any noise)", fontsize=9)
        ax.set_xlabel("estimated link", fontsize=8)
        ax.set_ylabel("true link", fontsize=8)
    ax = axes[2]
    labels = [f"{s['setting']}\n{s['aggregation']}" for s in rep.shares]
    x = np.arange(len(labels))
    width = 0.2
    for i, (group, key, color) in enumerate([
        ("1-3", "best", "#9ecae1"), ("1-3", "among", "#3182bd"),
        ("4-7", "best", "#fdae6b"), ("4-7", "among", "#e6550d"),
    ]):
        ax.bar(x + (i - 1.5) * width, [100 * s[group][key] for s in rep.shares], width,
               color=color, label=f"links {group} {key}")
    ax.axhline(75, color="k", lw=0.8, ls=":")
    ax.axhline(95, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("share of touches [%]", fontsize=8)
    ax.set_title("true link best / among candidates (targets 75 %, 95 % on 4-7)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "confusion.png")
    plt.close(fig)

    prim = [r for r in rep.rows if r.setting == "rest" and r.aggregation == "mean"]
    x = np.arange(len(prim))
    fig, ax = plt.subplots(figsize=(9.0, 3.6), dpi=80)
    colors = ["#2ca02c" if r.correct else "#ff7f0e" if r.among else "#d62728" for r in prim]
    ax.bar(x, [r.angle_deg for r in prim], color=colors)
    ax.plot(x, [r.true_link_angle_deg for r in prim], "k_", ms=14, mew=2)
    noise = [math.degrees(math.atan(r.sigma * math.sqrt(7 - N_FIT) / r.tau_norm)) for r in prim]
    ax.plot(x, noise, "b.")
    handles = [
        Patch(color="#2ca02c", label="best estimate: true link"),
        Patch(color="#ff7f0e", label="best estimate: true link among candidates"),
        Patch(color="#d62728", label="best estimate: true link missed"),
        plt.Line2D([], [], color="k", marker="_", ms=14, mew=2, ls="",
                   label="best anywhere on the true link"),
        plt.Line2D([], [], color="b", marker=".", ls="", label="rest noise angle"),
    ]
    ax.set_yscale("log")
    ax.set_ylim(top=80.0)
    ax.set_xticks(x, [f"{r.touch}\n({r.link}->{r.est_link})" for r in prim], fontsize=6)
    ax.set_ylabel("residual angle [deg]")
    ax.set_title("residual angle per touch (rest noise, block mean); x: touch (true -> est. link)",
                 fontsize=8)
    ax.legend(handles=handles, fontsize=6, loc="upper left", ncol=2)
    fig.tight_layout()
    fig.savefig(out / "residual_angle.png")
    plt.close(fig)


def _print_summary(rep: FrankaReport) -> None:
    print(" | ".join(SHARE_COLUMNS))
    for s in rep.shares:
        print(" | ".join(_share_cells(s)))


def _command(argv: Sequence[str]) -> str:
    return shlex.join(["python", "-m", "app.franka.report", *argv])


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see ``python -m app.franka.report --help``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m app.franka.report",
        description="Run the contact estimator on the 21 real Franka Panda touches of "
        "franka_contacts and write a report (report.md, touches.csv, summary.json, PNGs): per "
        "touch the true and estimated link, ambiguity, candidates, s, residual cost and angle, "
        "force amplitude; confusion tables; shares of touches whose true link is the best "
        "estimate or among the candidates, for links 1-3 and 4-7, under every noise setting.",
    )
    parser.add_argument(
        "--data", type=Path, default=None,
        help="franka_contacts folder or its samples.csv (default: $TORQUE_CONTACT_FRANKA_DATA "
        f"or {default_data_dir()})",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT,
        help="folder to write the report into (created if missing; default: reports/franka)",
    )
    parser.add_argument(
        "--robot", default="panda",
        help="robot name or MJCF path (default: panda, assets/panda/panda.xml)",
    )
    args = parser.parse_args(argv)
    try:
        touches = load_touches(args.data)
    except FrankaDataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    robot = RobotModel.from_mjcf(resolve_robot(args.robot))
    rep = run_report(touches, robot)
    path = write_report(rep, Path(args.out), _command(argv))
    _print_summary(rep)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
