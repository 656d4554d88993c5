"""The report's text: the tables (per touch, shares, confusion) and the findings, every
number and touch named in them computed from the rows."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .analysis import (
    AGGREGATIONS,
    DISTAL_TOL,
    GOF_LEVEL,
    MODEL_ERROR_DEG,
    N_FIT,
    NOISE_SETTINGS,
    SIGNIFICANT_SIGMAS,
    TORQUE_FREE_ARM,
    FrankaReport,
    TouchRow,
    shares_of,
)

__all__ = ["ROW_COLUMNS", "SHARE_COLUMNS", "confusion", "report_text", "share_cells",
           "target_47_met"]

ROW_COLUMNS = (
    "touch", "true link", "est. link", "verdict", "ambiguous", "reasons", "candidate links", "s",
    "cost",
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
        f"`{r.touch}`", str(r.link), str(r.est_link), r.verdict, amb, " ".join(r.codes) or "-",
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


def share_cells(sh: dict) -> list[str]:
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
        sh = shares_of(sel)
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


def report_text(rep: FrankaReport, command: str, targets=()) -> str:
    """report.md: the intro, issue 20's targets (``targets``: :func:`.targets.touch_targets`;
    none: no such section), the shares, the confusion tables, the findings, the geometry and
    the per-touch tables."""
    from .targets import target_lines

    L = _intro(rep, command)
    L += target_lines(targets) if targets else []
    L += [
        "## Shares",
        "",
        "\"best\": the true link is the best estimate's link. \"among\": it is among the "
        "answer's links (\"candidate links\"). \"links/answer\": their mean count. "
        "\"flagged\": ambiguous, or carrying any reason code (column \"reasons\"). Targets "
        "(issue 10): links 4-7 among >= 95 % with at most 2 links per answer on average and "
        "best >= 75 %; links 1-3 flagged or the true link named by the best estimate on 100 %.",
        "",
        *_table(SHARE_COLUMNS, [share_cells(s) for s in rep.shares]),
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
    return "\n".join(L) + "\n"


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
        "* \"verdict\": the word the app, `torque-contact analyze` and the recordings say for "
        "the same estimate (`estimator.verdict`: MODEL DOES NOT FIT when the fit test rejects "
        "the model, else AMBIGUOUS for a valley, rival, wide basin, coaxial pair or several "
        "links, else MODEL DOES NOT FIT for an implausible force, else LOCATED; rows: the "
        "most frequent). \"candidate links\": the verdict's links: the best estimate's link, "
        "its candidates' links, every link "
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
