"""Section 5.2: the lwr7 arm hits a post twice and slides along it; track the contact.

The simulation (``app.sim.ObstacleScenario``) gives at each 1 ms control step what a
torque-sensing robot gives: q, qd, motor torques, and the momentum observer's tau_ext. To
that we add white sensor noise (``noise_std`` per joint, seeded) and call
``ContactEstimator.update`` on every ``every``-th step (the estimator's ``noise_std`` is the
same value). Ground truth: the strongest MuJoCo contact of the step (point, force, link).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.robots import resolve_robot
from app.sim import DEFAULT_OBSERVER_GAIN as OBSERVER_GAIN
from app.sim import ObstacleScenario, contact_intervals
from app.sim.observed import momentum_observer
from app.truth import from_world
from estimator import ContactEstimator, RobotModel

from . import plots
from .common import (
    angle_deg,
    check_count,
    check_positive,
    fmt,
    location_error_mm,
    md_table,
    progress,
    quantile,
    share,
    write_report,
)

NAME = "slide"
TITLE = "Sliding along an obstacle: tracking on the lwr7 (paper Section 5.2)"
NOISE_STD = 0.1  # [N m] white noise per joint on the observer's output (ours; see report)
EVERY = 5  # estimate on every 5th control step (200 Hz at the scenario's 1 kHz)
SETTLE_TIME_CONSTANTS = 5.0  # exclude 5 / K after each onset: e^-5 of the observer's lag left


@dataclass(frozen=True)
class SlideSample:
    """One estimated step of the scenario, with its ground truth."""

    t: float
    """[s] Simulation time."""
    in_contact: bool
    """Ground truth: the post pushes on the arm."""
    n_contacts: int
    """How many contacts MuJoCo has (2 while the post touches two links at once)."""
    body_true: str
    """Link of the strongest contact ("" without contact)."""
    s_true: float
    """Backbone coordinate of the true contact (``app.truth.project``); nan without contact."""
    phi_true: float
    """[rad] Direction of the true force's radial part in the true link's segment frame,
    ``atan2(F . y_k, F . x_k)`` (the estimator's phi convention); nan without contact."""
    detected: bool
    """``update`` returned an estimate."""
    event: str
    """``ContactEstimator.last_event``: "onset", "local", "global", "release" or ""."""
    s_est: float
    phi_est: float
    """[rad] Estimated phi, in the estimated link's segment frame."""
    body_est: str
    location_error_mm: float
    """[mm] Between the estimated surface point and MuJoCo's contact point (``app.metrics``)."""
    angle_error: float
    """[deg] Angle between estimated and true force vectors."""
    tau_norm_true: float
    """[N m] |tau_ext| of the true contacts."""
    tau_norm_measured: float
    """[N m] |tau_ext| the estimator saw (observer + noise)."""
    solve_time: float
    """[s] Wall time of the ``update`` call."""


def run_slide(
    out: Path,
    *,
    robot: str | Path = "lwr7",
    quick: bool = False,
    seed: int = 0,
    noise_std: float | None = None,
    every: int | None = None,
    command: str = "",
    show_progress: bool | None = None,
):
    """Run the sliding scenario, track the contact and write ``out/slide/report.md``.

    Args:
        out: output directory.
        robot: robot name or MJCF path; the scenario's trajectory is made for lwr7.
        quick: estimate every 20th step instead of every 5th.
        seed: seed of the sensor noise.
        noise_std: [N m] sensor noise per joint (default 0.1).
        every: estimate on every this many control steps (default 5, quick 20).
        command: the command line, stated in the report.
        show_progress: tqdm bars (default: when not quick).

    Raises:
        UnknownRobotError: unknown robot name.
        SimError: a robot other than lwr7 (no trajectory for it).
        ExperimentError: bad noise or step count.
    """
    t_start = time.perf_counter()
    noise_std = NOISE_STD if noise_std is None else noise_std
    if noise_std != 0:
        noise_std = check_positive("noise_std", noise_std, "N m")
    every = check_count("every", every if every is not None else (20 if quick else EVERY))
    show = (not quick) if show_progress is None else show_progress
    model = RobotModel.from_mjcf(resolve_robot(robot))
    scenario = ObstacleScenario(robot, observer=momentum_observer(model, OBSERVER_GAIN))
    steps = scenario.run(progress=show)
    dt = scenario.timestep
    settle = SETTLE_TIME_CONSTANTS / OBSERVER_GAIN  # [s]
    rng = np.random.default_rng(seed)
    picked = steps[::every]
    samples, est = _track(model, picked, noise_std, rng, False,
                          progress(picked, len(picked), "slide: tracking", show))
    intervals = contact_intervals(steps)
    # What the error is made of: no observer lag (true tau_ext), no noise, less noise.
    sensitivity = []
    for label, level, use_true in [("true tau_ext (no observer), no noise", 0.0, True),
                                   ("observer, no noise", 0.0, False),
                                   ("observer + 0.02 N m", 0.02, False),
                                   (f"observer + {noise_std:g} N m (the run above)", None, False)]:
        xs = samples if level is None else _track(
            model, picked, level, rng, use_true,
            progress(picked, len(picked), f"slide: {label}", show))[0]
        sc = [x for x in xs if _scored(x, intervals, settle)]
        sensitivity.append([
            label, fmt(quantile((x.location_error_mm for x in sc), 0.5), 2),
            fmt(quantile((x.location_error_mm for x in sc), 0.95), 2),
            fmt(quantile((x.angle_error for x in sc), 0.5), 2),
            fmt(share(x.event == "local" for x in xs if x.detected)),
            fmt(sum(x.event == "onset" and not x.in_contact for x in xs)),
        ])

    folder = Path(out) / NAME
    folder.mkdir(parents=True, exist_ok=True)
    _plot_fig8(folder / "fig8_s_phi.png", model, samples, intervals)
    _plot_errors(folder / "errors.png", samples, intervals, est, settle)
    return _report(out, scenario, samples, intervals, est, noise_std, every, dt, settle,
                   sensitivity, command, seed, t_start)


def _track(model, picked, noise_std, rng, use_true, bar):
    """``update`` on each picked step: (samples, the estimator).

    Args:
        model: the estimator's RobotModel.
        picked: the scenario's steps to estimate on.
        noise_std: [N m] white noise added per joint (and the estimator's noise_std).
        rng: noise generator.
        use_true: feed the true tau_ext instead of the observer's (no observer lag).
        bar: the iterable over ``picked`` (a progress bar).
    """
    est = ContactEstimator(model, noise_std=noise_std)
    samples: list[SlideSample] = []
    for st in bar:
        tau = np.array(st.tau_ext_true if use_true else st.tau_ext_observed)  # [N m] (nv,)
        if noise_std > 0:
            tau += rng.normal(0.0, noise_std, model.nv)
        t0 = time.perf_counter()
        e = est.update(st.q, tau)
        solve = time.perf_counter() - t0
        s_true = phi_true = math.nan
        loc = ang = math.nan
        body = ""
        if st.in_contact:
            body = st.contact_body
            truth = from_world(model, st.q, body, st.contact_point, st.contact_force)
            s_true, phi_true = truth.s, truth.phi
            if e is not None:
                loc = location_error_mm(e.surface_point, truth.surface_point)
                ang = angle_deg(e.force, truth.force)
        samples.append(SlideSample(
            t=st.t, in_contact=st.in_contact, n_contacts=len(st.contacts), body_true=body,
            s_true=s_true, phi_true=phi_true, detected=e is not None, event=est.last_event,
            s_est=e.s if e else math.nan, phi_est=e.phi if e else math.nan,
            body_est=e.body if e else "", location_error_mm=loc, angle_error=ang,
            tau_norm_true=float(np.linalg.norm(st.tau_ext_true)),
            tau_norm_measured=float(np.linalg.norm(tau)), solve_time=solve,
        ))
    return samples, est


def _scored(x: SlideSample, intervals, settle: float) -> bool:
    """In contact (one MuJoCo contact), detected, and past the settling time."""
    return (x.in_contact and x.n_contacts == 1 and x.detected
            and not _in_settling(x.t, intervals, settle))


def _in_settling(t: float, intervals, settle: float) -> bool:
    return any(on <= t < on + settle for on, _ in intervals)


def _report(out, scenario, samples, intervals, est, noise_std, every, dt, settle, sensitivity,
            command, seed, t_start):
    err_table = _error_table(samples, intervals, settle)
    det_table, onset_delays, release_delays = _detection(samples, intervals)
    ev_table, ev_rows, false_on = _events(samples)
    sens_table = md_table(
        ["input", "median location error [mm]", "p95 location error [mm]",
         "median direction error [deg]", "local steps [%]", "false onsets"],
        sensitivity,
    )
    sc_all = [x for x in samples if _scored(x, intervals, settle)]
    headlines = _headlines(sc_all, settle, onset_delays, release_delays, every, dt, ev_rows,
                           false_on)
    settings = (
        f"`ObstacleScenario()` on `{scenario.robot_path.name}`: {len(samples) * every} control "
        f"steps of {1e3 * dt:g} ms ({samples[-1].t + dt:.1f} s), a computed-torque "
        f"controller, the post at ({scenario.post.x:.3f}, {scenario.post.y:.3f}) m, "
        f"momentum observer gain K = {OBSERVER_GAIN:g} 1/s. The estimator runs on "
        f"every {every}th step ({1 / (every * dt):g} Hz): `ContactEstimator(robot, "
        f"noise_std={noise_std:g}).update(q, tau)` with tau = the observer's tau_ext plus "
        f"white noise of {noise_std:g} N m per joint (ours: a plausible joint torque sensor "
        f"noise for an arm of this size; the paper gives none). Onset threshold "
        f"{est.thresholds.on:.2f} N m, release {est.thresholds.off:.2f} N m (|tau_ext|)."
    )
    body = _body(settle, every, dt, err_table, det_table, ev_table, sens_table)
    return write_report(
        out, NAME, TITLE, command=command, seed=seed, wall_time=time.perf_counter() - t_start,
        settings=settings, body=body, headlines=headlines,
    )


def _error_table(samples, intervals, settle: float) -> str:
    """Errors per contact and over all of them."""
    err_rows = []
    groups = [(f"contact {i + 1} ({on:.2f}-{off:.2f} s)", on, off)
              for i, (on, off) in enumerate(intervals)]
    groups.append(("all contacts", -math.inf, math.inf))
    for label, on, off in groups:
        xs = [x for x in samples if on <= x.t < off]
        sc = [x for x in xs if _scored(x, intervals, settle)]
        due = [x for x in xs if x.in_contact and not _in_settling(x.t, intervals, settle)]
        links = sorted({x.body_true for x in xs if x.in_contact})
        err_rows.append([
            label, ", ".join(links) or "-", fmt(len(sc)),
            fmt(quantile((x.location_error_mm for x in sc), 0.5)),
            fmt(quantile((x.location_error_mm for x in sc), 0.95)),
            fmt(quantile((x.angle_error for x in sc), 0.5)),
            fmt(quantile((x.angle_error for x in sc), 0.95)),
            fmt(share(x.body_est == x.body_true for x in sc)),
            fmt(share(not x.detected for x in due)),
            fmt(sum(x.n_contacts > 1 for x in xs)),
        ])
    err_table = md_table(
        ["contact", "links touched", "scored steps", "median location error [mm]",
         "p95 location error [mm]", "median direction error [deg]",
         "p95 direction error [deg]", "right link [%]", "missed [%]", "two-contact steps"],
        err_rows,
    )
    return err_table


def _detection(samples, intervals) -> tuple[str, list[float], list[float]]:
    """The detection table and the onset / release delays [s] of every contact."""
    det_rows, onset_delays, release_delays = [], [], []
    for i, (on, off) in enumerate(intervals):
        d_on = next((x.t for x in samples if x.t >= on and x.event == "onset"), math.nan)
        d_off = next((x.t for x in samples if x.t >= off and not x.detected), math.nan)
        onset_delays.append(d_on - on)
        release_delays.append(d_off - off)
        det_rows.append([f"contact {i + 1}", fmt(on, 3), fmt(d_on, 3),
                         fmt(1e3 * (d_on - on), 0), fmt(off, 3), fmt(d_off, 3),
                         fmt(1e3 * (d_off - off), 0)])
    det_table = md_table(
        ["contact", "true onset [s]", "detected [s]", "onset delay [ms]", "true release [s]",
         "released [s]", "release delay [ms]"],
        det_rows,
    )
    return det_table, onset_delays, release_delays


def _events(samples) -> tuple[str, list[list[str]], list]:
    """The table of step kinds (onset, global, local), its rows and the false onsets."""
    false_on = [x for x in samples if x.event == "onset" and not x.in_contact]
    det = [x for x in samples if x.detected]
    ev_rows = []
    for ev in ("onset", "global", "local"):
        xs = [x for x in det if x.event == ev]
        ev_rows.append([ev, fmt(len(xs)), fmt(share(x.event == ev for x in det)),
                        fmt(1e3 * quantile((x.solve_time for x in xs), 0.5), 3),
                        fmt(1e3 * quantile((x.solve_time for x in xs), 0.95), 3)])
    ev_table = md_table(["step kind", "steps", "share of detected steps [%]",
                         "median time [ms]", "p95 time [ms]"], ev_rows)
    return ev_table, ev_rows, false_on


def _headlines(sc_all, settle, onset_delays, release_delays, every, dt, ev_rows,
               false_on) -> tuple[str, ...]:
    return (
        f"Location error during contact (after {1e3 * settle:.0f} ms settling): median "
        f"{fmt(quantile((x.location_error_mm for x in sc_all), 0.5))} mm, p95 "
        f"{fmt(quantile((x.location_error_mm for x in sc_all), 0.95))} mm.",
        f"Force direction error: median {fmt(quantile((x.angle_error for x in sc_all), 0.5))} "
        f"deg, p95 {fmt(quantile((x.angle_error for x in sc_all), 0.95))} deg.",
        "Detection delay at onset: "
        + ", ".join(f"{fmt(1e3 * d, 0)} ms" for d in onset_delays)
        + "; at release: " + ", ".join(f"{fmt(1e3 * d, 0)} ms" for d in release_delays)
        + f" (sampling {1e3 * every * dt:g} ms).",
        f"Tracking: {ev_rows[2][2]} % of the detected steps were local, {ev_rows[1][2]} % "
        f"global fallbacks, {ev_rows[0][2]} % onsets; {len(false_on)} false onsets.",
    )


def _body(settle, every, dt, err_table, det_table, ev_table, sens_table) -> str:
    return f"""
## Definitions

- Location error: distance between the estimated surface point and MuJoCo's contact point
  (`app.metrics.location_error_mm`, the app's definition); true s: that point projected on
  the backbone (`app.truth.project`).
- Direction error: angle between the estimated and the true force vectors (3-D).
- True phi: the angle of the true force in the true link's segment frame,
  atan2(F . y, F . x), the estimator's convention. The estimate's phi is in the frame of
  the link it chose, so the two phi curves compare only where the link is right.
- Scored steps: in contact (one MuJoCo contact), detected, and more than
  {1e3 * settle:.0f} ms (= {SETTLE_TIME_CONSTANTS:g} / K: e^-{SETTLE_TIME_CONSTANTS:g} of
  the observer's first-order lag left) after the contact's onset. Steps where the post
  touches two links at once are left out (one contact is the method's assumption).
- Missed: in contact after the settling time, but no estimate (|tau_ext| under the
  release threshold).
- Detection delays: from MuJoCo's first / last contact to the estimator's onset / release,
  at the estimator's sampling of {1e3 * every * dt:g} ms.

## s and phi over time (like the paper's Fig. 8)

![s and phi](fig8_s_phi.png)

## Errors over time

Top: |tau_ext| true and as measured (observer + noise), with the onset/release
thresholds. Shaded: the settling windows left out of the statistics.

![errors](errors.png)

## Errors during contact

{err_table}

## Detection

{det_table}

## Search: global vs local steps

`update` runs the global search at onset, and again on every step whose previous
estimate was ambiguous (at this noise mostly "uncertain": the basin is wider than 2 cm),
or when the local minimum leaves its window; otherwise one local step.

{ev_table}

## What the error is made of

The same run, estimated from the true tau_ext (no observer lag), from the observer
without noise, and at less noise:

{sens_table}

The observer's first-order lag (1/K = {1e3 / OBSERVER_GAIN:g} ms) while the
contact slides costs a few millimetres; the sensor noise costs the rest.
"""


def _shade(ax, intervals) -> None:
    for on, off in intervals:
        ax.axvspan(on, off, color="0.9", zorder=0)


def _plot_fig8(path, model, samples, intervals) -> None:
    t = np.array([x.t for x in samples])
    fig, axes = plots.figure(2, 1, size=(7.0, 4.6), sharex=True)
    for ax in axes:
        _shade(ax, intervals)
    axes[0].plot(t, [x.s_true for x in samples], ".", color=plots.TRUE_COLOR, ms=2.5,
                 label="true")
    axes[0].plot(t, [x.s_est for x in samples], ".", color=plots.EST_COLOR, ms=2, label="estimate")
    for s in model.s_bounds[1:-1]:
        axes[0].axhline(s, color="0.7", lw=0.6, ls="--", zorder=0)
    axes[0].set_ylabel("s")
    axes[0].legend(fontsize=7, loc="upper left", markerscale=3)
    axes[1].plot(t, np.degrees([x.phi_true for x in samples]), ".", color=plots.TRUE_COLOR,
                 ms=2.5)
    axes[1].plot(t, np.degrees([x.phi_est for x in samples]), ".", color=plots.EST_COLOR, ms=2)
    axes[1].set_ylabel("phi [deg]")
    axes[1].set_ylim(-180, 180)
    axes[1].set_xlabel("t [s]")
    lo = min(on for on, _ in intervals) - 0.3 if intervals else t[0]
    hi = max(off for _, off in intervals) + 0.3 if intervals else t[-1]
    axes[1].set_xlim(max(lo, t[0]), min(hi, t[-1]))
    plots.save(fig, path)


def _plot_errors(path, samples, intervals, est, settle) -> None:
    t = np.array([x.t for x in samples])
    fig, axes = plots.figure(3, 1, size=(7.0, 5.6), sharex=True)
    for ax in axes:
        _shade(ax, intervals)
        for on, _ in intervals:
            ax.axvspan(on, on + settle, color="#ffd8a8", zorder=0)
    axes[0].plot(t, [x.tau_norm_true for x in samples], "-", color=plots.TRUE_COLOR, lw=1,
                 label="true")
    axes[0].plot(t, [x.tau_norm_measured for x in samples], "-", color=plots.EST_COLOR, lw=0.8,
                 label="measured")
    axes[0].axhline(est.thresholds.on, color="0.4", lw=0.8, ls=":")
    axes[0].axhline(est.thresholds.off, color="0.6", lw=0.8, ls=":")
    axes[0].set_ylabel("|tau_ext| [N m]")
    axes[0].legend(fontsize=7, loc="upper left")
    loc = np.array([x.location_error_mm for x in samples])
    axes[1].semilogy(t, np.maximum(loc, 1e-2), ".", color=plots.COLORS[0], ms=2)
    axes[1].set_ylabel("location error [mm]")
    axes[2].plot(t, [x.angle_error for x in samples], ".", color=plots.COLORS[1], ms=2)
    axes[2].set_ylabel("direction error [deg]")
    axes[2].set_xlabel("t [s]")
    lo = min(on for on, _ in intervals) - 0.3 if intervals else t[0]
    hi = max(off for _, off in intervals) + 0.3 if intervals else t[-1]
    axes[2].set_xlim(max(lo, t[0]), min(hi, t[-1]))
    plots.save(fig, path)
