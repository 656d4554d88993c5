"""Section 5.3: evaluations, time and accuracy per step of each search (like Fig. 9).

Seeded random contacts on lwr7 links 4-7 (the observable ones), each the start of a
slowly moving track (1 mm of arc and 0.5 deg of phi per step: 30 mm/s and 15 deg/s at the
paper's 30 Hz). At every step each method estimates the same noisy torques (MuJoCo's
``mj_applyFT`` plus white noise at 20 dB, sigma fixed per track from its first step):

- DIRECT 5 / 15 iterations: ``scipy.optimize.direct(maxiter=5 or 15,
  locally_biased=False)`` (Jones' original DIRECT, counted in iterations as the paper
  does; nlopt has no iteration limit) on the objective of ``estimator.objective``
  (``cost_at``), global at every step.
- nlopt DIRECT: ``ContactEstimator(method="direct").estimate``, 1000 evaluations and a
  gradient polish, global at every step.
- the paper's combined method: ``ContactEstimator(method="direct", local_method="nlopt")``
  with ``update``: DIRECT at onset, then a local gradient step (SLSQP, the paper's FMINCON)
  from the previous solution.
- the default: ``ContactEstimator()`` with ``update``: the exact-in-phi profile at onset,
  then the local profile step.
- the default's global search alone (``estimate``) at every step, for reference.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import direct as scipy_direct

from app.robots import resolve_robot
from app.sim import StaticSim, add_noise
from app.truth import radial_contact
from estimator import ContactEstimator, RobotModel

from . import plots
from .common import (
    ExperimentError,
    angle_deg,
    check_count,
    check_snr_db,
    fmt,
    location_error_mm,
    md_table,
    progress,
    quantile,
    share,
    write_report,
)

NAME = "timing"
TITLE = "Time and accuracy of the searches (paper Section 5.3, Fig. 9)"
FORCE = 20.0  # [N]
TRACKS = 20  # full run
STEPS = 30  # steps per track, full run
STEP_ARC = 0.001  # [m] of arc the contact moves per step
STEP_PHI = math.radians(0.5)  # [rad] the force direction turns per step
PAPER_RATE = 30.0  # [Hz] the paper's estimation rate
FRI_RATE = 1000.0  # [Hz] KUKA FRI's external torque stream
MAXFUN = 20_000  # scipy's DIRECT allocates work arrays of this size: keep it modest
ACCURACY = 0.03  # the paper's accuracy target on s (and phi), as a fraction of the range


@dataclass(frozen=True)
class StepResult:
    """What one method gave at one step."""

    method: str
    track: int
    step: int
    evaluations: int
    """Objective evaluations spent (profile samples count one each)."""
    time: float
    """[s] Wall time of the call, kinematics included."""
    location_error_mm: float
    """[mm] Between the estimated and the true surface points (``app.metrics``); nan when
    the method gave nothing."""
    angle_error: float
    """[deg] Angle between estimated and true force directions."""
    s_error: float
    """|s_est - s_true| (the backbone's normalized coordinate)."""
    event: str
    """"global" for memoryless calls; ``update``'s ``last_event`` otherwise."""


@dataclass(frozen=True)
class MethodRow:
    """One method's summary over all steps of all tracks."""

    method: str
    evaluations: float
    """Median evaluations per step."""
    time_median_ms: float
    time_p95_ms: float
    first_step_ms: float
    """[ms] Median over tracks of the first step's time (the global search of update())."""
    rate_hz: float
    """[Hz] 1 / median time."""
    meets_paper: bool
    """p95 time <= 1 / 30 Hz."""
    meets_fri: bool
    """p95 time <= 1 / 1 kHz."""
    location_error_mm: float
    """[mm] Median location error."""
    angle_error_deg: float
    """[deg] Median force direction error."""
    within_accuracy_pct: float
    """[%] Steps with |s_est - s_true| <= 3 % (the paper's target)."""
    local_pct: float
    """[%] Share of local steps (update() methods; nan for the others)."""


class _ScipyDirect:
    """scipy's DIRECT on (s, phi) with an iteration limit; memoryless."""

    def __init__(self, robot: RobotModel, maxiter: int):
        self.robot, self.maxiter = robot, maxiter
        self.est = ContactEstimator(robot)  # only for its objective()
        self.name = f"DIRECT {maxiter} it (scipy)"

    def reset(self, noise_std: float) -> None:
        """Nothing to forget (same interface as _Estimator)."""

    def step(self, q, tau):
        t0 = time.perf_counter()
        robot = self.robot
        cost = self.est.objective(q, tau)
        count = [0]

        def f(x):
            count[0] += 1
            return cost(x[0], x[1])

        res = scipy_direct(f, [(0.0, 1.0), (-math.pi, math.pi)], maxiter=self.maxiter,
                           maxfun=MAXFUN, locally_biased=False)
        s, phi = float(res.x[0]), float(res.x[1])
        st = robot.backbone(q)
        k, _ = robot.locate(s)
        u = robot.direction(q, s, phi, st)
        surface = robot.point(q, s, st) - robot.radii[int(k)] * u  # where u enters the link
        return surface, u, s, count[0], time.perf_counter() - t0, "global"


class _Estimator:
    """A ContactEstimator, through ``estimate`` (memoryless) or ``update`` (tracking)."""

    def __init__(self, robot, name, track: bool, **opts):
        self.robot, self.name, self.track, self.opts = robot, name, track, opts
        self.est = ContactEstimator(robot, **opts)

    def reset(self, noise_std: float) -> None:
        self.est = ContactEstimator(self.robot, noise_std=noise_std, **self.opts)

    def step(self, q, tau):
        t0 = time.perf_counter()
        e = self.est.update(q, tau) if self.track else self.est.estimate(q, tau)
        dt = time.perf_counter() - t0
        event = self.est.last_event if self.track else "global"
        if e is None:
            return None, None, math.nan, 0, dt, event
        return e.surface_point, e.force, e.s, e.evaluations, dt, event


def _methods(robot):
    return [
        _ScipyDirect(robot, 5),
        _ScipyDirect(robot, 15),
        _Estimator(robot, "nlopt DIRECT (estimate)", False, method="direct"),
        _Estimator(robot, "combined: DIRECT, then local (update)", True, method="direct",
                   local_method="nlopt"),
        _Estimator(robot, "default: profile, then local (update)", True),
        _Estimator(robot, "global profile search every step (estimate)", False),
    ]


def _tail_segments(robot: RobotModel) -> list[int]:
    """Segments of links 4-7 on a 7-segment arm; the second half of the backbone otherwise."""
    n = len(robot.segments)
    return list(range(3, n)) if n == 7 else list(range(n // 2, n))


def run_timing(
    out: Path,
    *,
    robot: str | Path = "lwr7",
    quick: bool = False,
    seed: int = 0,
    snr_db: float = 20.0,
    tracks: int | None = None,
    steps: int | None = None,
    command: str = "",
    show_progress: bool | None = None,
):
    """Time every search on seeded moving contacts and write ``out/timing/report.md``.

    Args:
        out: output directory.
        robot: a spatial robot name or MJCF path (default lwr7).
        quick: 2 tracks of 4 steps.
        seed: seed of contacts and noise.
        snr_db: [dB] noise level of the timed run (a second, noise-free run gives the
            optimizer's own accuracy).
        tracks: number of tracks (default 20, quick 2).
        steps: steps per track (default 30, quick 4).
        command: the command line, stated in the report.
        show_progress: tqdm bar (default: when not quick).

    Raises:
        UnknownRobotError: unknown robot name.
        ExperimentError: a planar robot, or bad counts / noise.
    """
    t_start = time.perf_counter()
    snr_db = check_snr_db(snr_db)
    n_tracks = check_count("tracks", tracks if tracks is not None else (2 if quick else TRACKS))
    n_steps = check_count("steps", steps if steps is not None else (4 if quick else STEPS), 2)
    path = resolve_robot(robot)
    model = RobotModel.from_mjcf(path)
    if model.is_planar:
        raise ExperimentError(f"timing: expected a spatial robot, got {path.name}, a planar one")
    sim = StaticSim(path)
    rng = np.random.default_rng(seed)
    plans, truth = _tracks(sim, model, rng, n_tracks, n_steps)
    sigmas = [float(np.sqrt(np.mean(tr[0].tau ** 2))) / 10 ** (snr_db / 20) for tr in truth]
    noisy = [[add_noise(c.tau, sigma=sg, rng=rng)[0] for c in tr]
             for tr, sg in zip(truth, sigmas, strict=True)]

    methods = _methods(model)
    show = (not quick) if show_progress is None else show_progress
    q0, c0 = plans[0][0], truth[0][0]
    for m in methods:  # warm-up: first calls pay for imports and caches
        m.reset(0.0)
        m.step(q0, np.array(c0.tau))
    results: dict[str, list[StepResult]] = {}
    clean: dict[str, list[StepResult]] = {}
    jobs = [(m, noise) for noise in (True, False) for m in methods]
    for m, noise in progress(jobs, len(jobs), "timing", show):
        measured = noisy if noise else [[np.array(c.tau) for c in tr] for tr in truth]
        levels = sigmas if noise else [0.0] * len(sigmas)
        (results if noise else clean)[m.name] = _run_method(m, plans, truth, measured, levels)

    summaries = {True: _summarize(methods, results), False: _summarize(methods, clean)}

    folder = Path(out) / NAME
    folder.mkdir(parents=True, exist_ok=True)
    _plot_fig9(folder / "fig9_per_step.png", methods, clean)
    _plot_times(folder / "times.png", methods, results)
    return _report(out, path, summaries, n_tracks, n_steps, snr_db, command, seed, t_start)


def _tracks(sim: StaticSim, model: RobotModel, rng, n_tracks: int, n_steps: int):
    """Tracks at a fixed q each, the contact sliding along the backbone and turning:
    (plans [(q, s0, phi0)], truths [[Truth]])."""
    segs = _tail_segments(model)
    L = model.total_length
    s_lo = model.s_bounds[segs[0]]
    s_hi = 1.0 - (n_steps * STEP_ARC + 0.01) / L
    if s_hi <= s_lo:
        raise ExperimentError(f"steps: {n_steps} steps of {STEP_ARC} m do not fit on the links")
    plans = []
    for _ in range(n_tracks):
        q = 0.5 * (model.lower + model.upper) + 0.4 * (model.upper - model.lower) * rng.uniform(
            -1, 1, model.nq)
        plans.append((q, rng.uniform(s_lo, s_hi), rng.uniform(-math.pi, math.pi)))
    truth = []
    for q, s0, phi0 in plans:
        track = []
        for i in range(n_steps):
            k, t = model.locate(s0 + i * STEP_ARC / L)
            track.append(radial_contact(sim, model, q, int(k), float(t), phi0 + i * STEP_PHI,
                                        FORCE))
        truth.append(track)
    return plans, truth


def _run_method(m, plans, truth, measured, sigmas) -> list[StepResult]:
    """One method over every track: ``measured[j][i]`` [N m] at step i of track j, told
    the noise ``sigmas[j]`` [N m]."""
    rows = []
    for j, ((q, _, _), track) in enumerate(zip(plans, truth, strict=True)):
        m.reset(sigmas[j])
        gc.disable()  # no collector pauses inside the timed calls
        try:
            for i, c in enumerate(track):
                surface, force, s, evals, dt, event = m.step(q, measured[j][i])
                rows.append(StepResult(
                    m.name, j, i, int(evals), dt,
                    location_error_mm(surface, c.surface_point) if surface is not None
                    else math.nan,
                    angle_deg(force, c.force) if force is not None else math.nan,
                    abs(s - c.s), event))
        finally:
            gc.enable()
    return rows


def _summarize(methods, results) -> list[MethodRow]:
    summary = []
    for m in methods:
        rs = results[m.name]
        med = quantile((r.time for r in rs), 0.5)
        p95 = quantile((r.time for r in rs), 0.95)
        summary.append(MethodRow(
            method=m.name,
            evaluations=quantile((r.evaluations for r in rs), 0.5),
            time_median_ms=1e3 * med, time_p95_ms=1e3 * p95,
            first_step_ms=1e3 * quantile((r.time for r in rs if r.step == 0), 0.5),
            rate_hz=1.0 / med,
            meets_paper=p95 <= 1.0 / PAPER_RATE, meets_fri=p95 <= 1.0 / FRI_RATE,
            location_error_mm=quantile((r.location_error_mm for r in rs), 0.5),
            angle_error_deg=quantile((r.angle_error for r in rs), 0.5),
            within_accuracy_pct=share(r.s_error <= ACCURACY for r in rs),
            local_pct=share(r.event == "local" for r in rs)
            if getattr(m, "track", False) else math.nan,
        ))
    return summary


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _short(name: str) -> str:
    return name.split(" (")[0].split(":")[0]


def _table(summary) -> str:
    return md_table(
        ["method", "evaluations (median)", "time median [ms]", "time p95 [ms]",
         "first step [ms]", "rate [Hz]", "30 Hz", "1 kHz", "location error [mm]",
         "angle error [deg]", "within 3 % of s [%]", "local steps [%]"],
        [[r.method, fmt(r.evaluations, 0), fmt(r.time_median_ms, 3), fmt(r.time_p95_ms, 3),
          fmt(r.first_step_ms, 3), fmt(r.rate_hz, 0), _yes(r.meets_paper), _yes(r.meets_fri),
          fmt(r.location_error_mm, 2), fmt(r.angle_error_deg, 2), fmt(r.within_accuracy_pct),
          fmt(r.local_pct)] for r in summary],
    )


def _report(out, path, summaries, n_tracks, n_steps, snr_db, command, seed, t_start):
    noisy, clean = summaries[True], summaries[False]
    d5, d15, comb, default = clean[0], clean[1], clean[3], clean[4]
    comb_n, default_n = noisy[3], noisy[4]
    headlines = (
        f"Without noise, DIRECT 5 / 15 iterations: {fmt(d5.evaluations, 0)} / "
        f"{fmt(d15.evaluations, 0)} evaluations, {fmt(d5.time_median_ms, 2)} / "
        f"{fmt(d15.time_median_ms, 2)} ms, location error {fmt(d5.location_error_mm)} / "
        f"{fmt(d15.location_error_mm)} mm (median).",
        f"Paper's combined method (DIRECT, then local), no noise: median "
        f"{fmt(comb.time_median_ms, 3)} ms per step ({fmt(comb.rate_hz, 0)} Hz), first step "
        f"{fmt(comb.first_step_ms, 2)} ms; default (profile, then local): "
        f"{fmt(default.time_median_ms, 3)} ms ({fmt(default.rate_hz, 0)} Hz).",
        f"At {snr_db:g} dB only {fmt(comb_n.local_pct)} % (combined) and "
        f"{fmt(default_n.local_pct)} % (default) of the `update` steps were local; the rest "
        "fell back to a global search (the local minimum left the window or its cost "
        "jumped with the noise, or a rival appeared): median "
        f"{fmt(comb_n.time_median_ms, 2)} ms and {fmt(default_n.time_median_ms, 3)} ms per step.",
        f"At {snr_db:g} dB the location error is the noise's: "
        + ", ".join(f"{_short(r.method)} {fmt(r.location_error_mm)} mm" for r in noisy) + ".",
        f"Meets 1 kHz (p95, at {snr_db:g} dB): "
        + (", ".join(_short(r.method) for r in noisy if r.meets_fri) or "none")
        + "; 30 Hz: " + (", ".join(_short(r.method) for r in noisy if r.meets_paper) or "none")
        + ".",
    )
    settings = (
        f"Robot `{path.name}`; {n_tracks} seeded tracks of {n_steps} steps on links 4-7, each "
        f"at a random pose (joint range midpoint +- 40 %), starting at a random s and phi and "
        f"moving {1e3 * STEP_ARC:g} mm of arc and {math.degrees(STEP_PHI):g} deg per step; "
        f"radial {FORCE:g} N forces, torques from MuJoCo (`StaticSim`); white noise at "
        f"{snr_db:g} dB (sigma from each track's first step, fixed along it; the estimators' "
        "`noise_std` is that sigma). Every method sees the same torques. Times are wall "
        "time of one call, kinematics included, garbage collector off, on a 2-core machine "
        "shared with other work: compare them with each other, not across machines."
    )
    body = f"""
## Per method, without noise (the optimizers' own cost and accuracy)

{_table(clean)}

## Per method, at {snr_db:g} dB

{_table(noisy)}

- Rate: 1 / median time. "30 Hz" / "1 kHz": whether the p95 time fits in one period of
  the paper's 30 Hz and of KUKA FRI's 1 kHz external torque stream.
- Evaluations: objective evaluations per call. For the estimators a profile sample
  counts one; `ContactEstimator(method="direct")` counts DIRECT's evaluations only, but
  its time also holds the profile search it runs for the ambiguity analysis.
- Location error: estimated vs true surface point (`app.metrics`); angle error: estimated
  vs true force direction; "within 3 %": |s_est - s_true| <= 0.03, the paper's accuracy target.
- Local steps: share of `update` calls that took the local step (the others are the
  onset's global search and fallbacks). At {snr_db:g} dB nearly every estimate on these
  links is "uncertain" (its basin is wider than 2 cm at this noise): the default tracker
  judges it on its window as the global search would, the DIRECT tracker (the paper's
  combined method, whose local step judges no ambiguity) falls back to a global search.
- Each track holds q still (the contact slides, the arm does not): the model reuses the
  kinematics of a repeated q, which the estimators' times here include. On a moving arm
  every call computes them anew (about 0.03 ms more): `python -m benchmarks.mix` times
  that case.

## Per step on the first track (like the paper's Fig. 9)

Without noise. Horizontal lines in the time panel: 33 ms (30 Hz) and 1 ms (1 kHz).
Errors below 0.001 mm / deg are drawn at 0.001.

![per step](fig9_per_step.png)

## Time per call over all steps, at {snr_db:g} dB

![times](times.png)
"""
    return write_report(
        out, NAME, TITLE, command=command, seed=seed, wall_time=time.perf_counter() - t_start,
        settings=settings, body=body, headlines=headlines,
    )


_STYLES = (":", "--", "-.", "-", "-", (0, (1, 3)))


def _plot_fig9(path, methods, results) -> None:
    fig, axes = plots.figure(2, 2, size=(8.0, 5.2), sharex=True)
    panels = [("evaluations", lambda r: r.evaluations, True),
              ("time [ms]", lambda r: 1e3 * r.time, True),
              ("location error [mm]", lambda r: r.location_error_mm, True),
              ("angle error [deg]", lambda r: r.angle_error, True)]
    for ax, (label, get, log) in zip(axes.flat, panels, strict=True):
        for m, color, ls in zip(methods, plots.COLORS, _STYLES, strict=False):
            rs = [r for r in results[m.name] if r.track == 0]
            y = np.array([get(r) for r in rs], dtype=float)
            ax.plot([r.step for r in rs], np.maximum(y, 1e-3), ls=ls, color=color, lw=1.2,
                    label=m.name)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(label)
    for ax in axes[1]:
        ax.set_xlabel("step (33 ms at 30 Hz)")
    axes[0, 1].axhline(1e3 / PAPER_RATE, color="0.5", lw=0.8)
    axes[0, 1].axhline(1e3 / FRI_RATE, color="0.5", lw=0.8, ls="--")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.11, 1, 1))
    plots.save(fig, path, tight=False)


def _plot_times(path, methods, results) -> None:
    fig, ax = plots.figure(1, 1, size=(7.0, 3.2))
    data = [np.array([1e3 * r.time for r in results[m.name]]) for m in methods]
    ax.boxplot(data, orientation="horizontal", whis=(5, 95), showfliers=False)
    ax.set_yticks(range(1, len(methods) + 1), [m.name for m in methods], fontsize=7)
    ax.set_xscale("log")
    ax.axvline(1e3 / PAPER_RATE, color="0.4", lw=0.8)
    ax.axvline(1e3 / FRI_RATE, color="0.4", lw=0.8, ls="--")
    ax.text(1e3 / PAPER_RATE, 0.6, " 30 Hz", fontsize=7, color="0.3")
    ax.text(1e3 / FRI_RATE, 0.6, " 1 kHz", fontsize=7, color="0.3")
    ax.set_xlabel("time per call [ms] (box: quartiles, whiskers: 5-95 %)")
    ax.invert_yaxis()
    plots.save(fig, path)
