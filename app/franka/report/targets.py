"""Issue 20's targets on the Franka touches, as an engineer meets them: each touch written as a
log (its rest rows, then its touch rows) through ``torque-contact analyze``'s own analysis
(``app.analyze.analyze_log``, ``AnalysisOptions(robot="panda")``: its defaults, automatic
tare), once with analyze's default force model and once with ``--force-model cone``; beside
them the identifiability oracle (:mod:`app.franka.oracle`: on which links some force of the
cone of mu 0.5 explains the block mean within the rest noise as well as on the true link).
Touch by touch, a line says why a target is missed.

Targets (issue 20): links 4-7 best (most frequent best link over the detected samples)
>= 85 %, the true link in the per-sample reported set >= 95 % of detected samples at <= 2
links a sample; links 1-3 true or flagged (most samples not LOCATED) 100 %; every touch
detected.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from app.analyze.pipeline import AnalysisOptions
from app.franka.data import Touch
from app.franka.estimates import link_of, rest_noise_of_mean, rest_noise_of_row
from app.franka.oracle import link_fits, model_geoms
from estimator import RobotModel, options

__all__ = ["FORCE_MODELS", "TouchTarget", "target_lines", "touch_targets"]

_ANALYZE_DEFAULT = AnalysisOptions.force_model  # the dataclass field's default
FORCE_MODELS = (_ANALYZE_DEFAULT, *(m for m in options.FORCE_MODELS if m != _ANALYZE_DEFAULT))
"""analyze's default force model, then the one a flag away (``--force-model cone``)."""


@dataclass(frozen=True)
class TouchTarget:
    """One touch through analyze (one force model) and the oracle."""

    touch: str
    link: int
    force_model: str
    detected: int
    """Detected samples (in a contact)."""
    best: int | None
    """Most frequent best link over them (None: not detected)."""
    inset: float
    """Share of them whose reported links hold the true link (nan: none)."""
    links: float
    """Reported links per detected sample (nan: none)."""
    flagged: float
    """Share of them whose verdict is not LOCATED (nan: none)."""
    tau: float
    """[N m] |block mean Delta tau|."""
    onset: float
    """[N m] analyze's onset for this log (measured from its rest window by the tare, else
    from its noise_std and min_torque: :mod:`app.analyze.onset`)."""
    margin: float
    """|tau| / (rest noise of one tared row * sqrt(nv)): the detection margin of one sample
    at the touch's own noise (analyze's onset is 5 of them at its assumed noise)."""
    as_good: tuple[int, ...]
    """Oracle: links whose best force explains the torque as well as the true link's, within
    the noise (the true link among them)."""
    oracle_best: int
    angle_true: float
    """[deg] Residual angle the true link's best cone force leaves (oracle)."""
    onset_why: str = ""
    """Where the onset comes from (:attr:`app.analyze.onset.Onset.why`)."""


def _oracle(touches: Sequence[Touch], robot: RobotModel, path) -> list[tuple]:
    segs = {s.geom for s in robot.segments}
    m, d, geoms = model_geoms(path, segs, link_of)
    out = []
    for t in touches:
        tau = np.asarray(t.delta_tau_mean, dtype=float)
        sigma = rest_noise_of_mean(t)
        fits = link_fits(m, d, geoms, t.q, tau)
        res = fits.residual[t.link]
        angle = math.degrees(math.asin(min(1.0, math.sqrt(max(res, 0.0)) / np.linalg.norm(tau))))
        out.append((fits.within(res + sigma**2 * chi2.ppf(0.95, 2)), fits.best(), angle, sigma))
    return out


def touch_targets(touches: Sequence[Touch], logs: Sequence, robot: RobotModel,
                  path) -> list[TouchTarget]:
    """Every touch under each of :data:`FORCE_MODELS` (``logs``: app.analyze.franka_logs of
    the same data, same order; ``path``: the robot's MJCF, for the oracle)."""
    from app.analyze import AnalysisOptions, analyze_log

    oracle = _oracle(touches, robot, path)
    out = []
    for fm in FORCE_MODELS:
        opts = AnalysisOptions(robot=str(path), force_model=fm)
        for t, lg, (as_good, o_best, angle, _) in zip(touches, logs, oracle, strict=True):
            res = analyze_log(lg.source, opts)
            best, reported, words = {}, {}, {}
            for c in res.contacts:
                for b, k in c.links:
                    best[link_of(b)] = best.get(link_of(b), 0) + k
                for b, k in c.reported:
                    reported[link_of(b)] = reported.get(link_of(b), 0) + k
                for w, k in c.words:
                    words[w] = words.get(w, 0) + k
            n = sum(best.values())
            tau = float(np.linalg.norm(t.delta_tau_mean))
            out.append(TouchTarget(
                touch=Path(t.source_file).stem, link=t.link, force_model=fm, detected=n,
                best=max(best, key=best.get) if best else None,
                inset=reported.get(t.link, 0) / n if n else math.nan,
                links=sum(reported.values()) / n if n else math.nan,
                flagged=1.0 - words.get("LOCATED", 0) / n if n else math.nan,
                tau=tau, onset=res.onset.on, onset_why=res.onset.why,
                margin=tau / (rest_noise_of_row(t) * math.sqrt(robot.nv)),
                as_good=as_good, oracle_best=o_best, angle_true=angle))
    return out


def _why(r: TouchTarget) -> str:
    """Why this touch misses a target ("" none missed)."""
    if not r.detected:
        return (f"not detected: |Delta tau| {r.tau:.2f} N m is under analyze's "
                f"{r.onset_why or f'onset {r.onset:.2f} N m'}; at the touch's own rest noise "
                f"one sample is {r.margin:.0f} noise norms up")
    rivals = [k for k in r.as_good if k != r.link]
    twin = (f"links {', '.join(map(str, r.as_good))} explain the torques as well as the true "
            f"link within the noise (oracle on the block mean at its rest noise, cone mu 0.5, "
            f"radius +-5 mm; its best: link "
            f"{r.oracle_best}): no method with this model can prefer the true link"
            if rivals else "")
    parts = []
    if r.link >= 4:
        if r.best != r.link:
            parts.append(f"best link {r.best}: " + (twin or (
                f"the oracle's best is the true link ({r.angle_true:.1f} deg): the estimator "
                f"with this force model does not reach it")))
        if r.inset < 0.95:
            parts.append(f"the true link in {100 * r.inset:.0f} % of the samples' sets")
        if r.links > 2:
            parts.append(f"{r.links:.1f} links a sample" + (
                f" ({twin})" if twin and r.best == r.link else "" if twin else
                f" where the block mean at its rest noise needs {len(r.as_good)} (oracle: "
                f"links {', '.join(map(str, r.as_good))}): the estimator's tolerance (the noise "
                f"level its own residual implies, model_error) is wider than the data's"))
    elif r.best != r.link and not r.flagged >= 0.5:
        parts.append(f"LOCATED on link {r.best} in {100 * (1 - r.flagged):.0f} % of the "
                     f"samples, not flagged" + (f": {twin}" if twin else ""))
    return "; ".join(parts)


def _share(xs) -> str:
    xs = list(xs)
    return f"{100 * sum(xs) / len(xs):.0f} % ({sum(xs)}/{len(xs)})" if xs else "-"


def target_lines(targets: Sequence[TouchTarget]) -> list[str]:
    """The report's section: the targets per force model, the oracle, touch by touch."""
    L = ["## Issue 20's targets through `torque-contact analyze`", "", __doc__.split(
        "\n\n")[0].replace("\n", " "), "",
         "| force model | detected | 4-7 best (>= 85 %) | 4-7 true in set (>= 95 %) | "
         "4-7 links a sample (<= 2) | 1-3 true or flagged (100 %) |", "|---|---|---|---|---|---|"]
    for fm in FORCE_MODELS:
        sel = [r for r in targets if r.force_model == fm]
        hi = [r for r in sel if r.link >= 4 and r.detected]
        w = np.array([r.detected for r in hi], dtype=float)
        inset = float(np.sum(w * [r.inset for r in hi]) / w.sum()) if hi else math.nan
        links = float(np.sum(w * [r.links for r in hi]) / w.sum()) if hi else math.nan
        L.append(f"| {fm}{' (default)' if fm == FORCE_MODELS[0] else ''} | "
                 f"{_share(r.detected > 0 for r in sel)} | "
                 f"{_share(r.best == r.link for r in sel if r.link >= 4)} | "
                 f"{100 * inset:.0f} % | {links:.2f} | "
                 f"{_share(r.best == r.link or r.flagged >= 0.5 for r in sel if r.link <= 3)} |")
    first = [r for r in targets if r.force_model == FORCE_MODELS[0]]
    L += ["| oracle (achievable) | - | "
          f"{_share(r.oracle_best == r.link for r in first if r.link >= 4)} | - | "
          f"{np.mean([len(r.as_good) for r in first if r.link >= 4]):.2f} links as good | - |",
          "", "The oracle row: the share of touches on links 4-7 whose best cone force lies on "
          "the true link, and the mean number of links that explain the torque as well as the "
          "true link (a set covering the true link needs them all).", "",
          "Touch by touch (a line only where a target is missed):", ""]
    for fm in FORCE_MODELS:
        for r in (r for r in targets if r.force_model == fm):
            why = _why(r)
            if why:
                L.append(f"* {fm}, `{r.touch}` (link {r.link}): {why}.")
    return L + [""]
