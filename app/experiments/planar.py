"""Section 5.1: contacts along every link of the 4-DOF planar arm, at 20 dB noise.

For each pose, each link, each position along it: a radial (in-plane normal) force from
MuJoCo, several seeded noise draws, one global estimate per draw (``estimate``, the
default profile search, with ``noise_std`` set to the draw's sigma). Link 1 is unobservable
by construction: only joint 1 responds, so every point of link 1 (and the base of link 2)
explains the torques equally well; the estimator must call it a "valley".
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.robots import resolve_robot
from app.sim import StaticSim, add_noise
from app.truth import Truth, radial_contact
from estimator import ContactEstimator, RobotModel

from . import plots
from .common import (
    ExperimentError,
    check_count,
    check_snr_db,
    explains,
    fmt,
    location_error_mm,
    md_table,
    progress,
    quantile,
    share,
    write_report,
)

NAME = "planar"
TITLE = "Planar 4-DOF arm: contacts along every link (paper Section 5.1)"
POSES = (  # [rad] (4,) planar4 poses (ours: the paper's are lost)
    (0.5, -0.9, 0.8, -0.6),
    (-0.4, 1.2, -0.9, 0.7),
)
FRACTIONS = (0.1, 0.3, 0.5, 0.7, 0.9)
"""Contact positions along each link, as fractions of its cylinder's length."""
FORCE = 10.0  # [N]
DRAWS = 20  # noise draws per contact (full run)
EXTRA_SNR_DB = (26.0, 40.0)  # [dB] the noise table's other levels (26 dB ~ sigma = rms/20)
ARROW_SCALE = 0.012  # [m / N] drawn arrow length per newton
ARROW_CLIP = 2.0  # drawn arrows are at most this many times the true force


@dataclass(frozen=True)
class PlanarTrial:
    """One noisy estimate of one planar contact."""

    pose: int
    """Index into the poses."""
    link: str
    """MJCF body touched."""
    fraction: float
    """Position along the link's cylinder, 0 = its base end."""
    s_true: float
    """Normalized backbone coordinate of the truth."""
    draw: int
    """Noise draw."""
    s_est: float
    """Estimated s (nan when there was no estimate)."""
    location_error_mm: float
    """[mm] Between the estimated and the true surface points (``app.metrics``; nan when
    there was no estimate)."""
    amplitude_error: float
    """[%] 100 |f_est - f| / f."""
    wrong_side: bool
    """The estimated force points to the other side of the link (F_est . F < 0)."""
    ambiguous: bool
    """The estimator flagged the estimate ambiguous."""
    ambiguity: str
    """Its kind: "valley", "rival", "uncertain" or ""."""
    covered: bool
    """The truth is among the explanations the estimator gave (see common.explains)."""


@dataclass(frozen=True)
class LinkRow:
    """Errors of all trials on one link."""

    link: str
    contacts: int
    trials: int
    median_error_mm: float
    """[mm] Median location error."""
    p90_error_mm: float
    """[mm] 90th percentile location error."""
    median_amplitude_error_pct: float
    """[%] Median amplitude error."""
    wrong_side_pct: float
    """[%] Share of trials with the force on the wrong side."""
    ambiguous_pct: float
    """[%] Share of trials flagged ambiguous."""
    kinds: str
    """The ambiguity kinds seen, with counts."""
    covered_pct: float
    """[%] Share of trials whose explanations hold the truth."""


def _pose(robot: RobotModel, i: int) -> np.ndarray:
    """[rad] (nq,) Pose i: the planar4 poses, or a spread of the joint range otherwise."""
    if robot.nq == 4:
        return np.array(POSES[i], dtype=float)
    mid, half = 0.5 * (robot.lower + robot.upper), 0.5 * (robot.upper - robot.lower)
    sign = (-1.0) ** (np.arange(robot.nq) + i)
    return mid + 0.25 * half * sign


def _estimate_all(model, contacts, snr_db, draws, rng, bar):
    """Noisy estimates of every contact: (trials, first-draw estimates, first-draw taus)."""
    trials: list[PlanarTrial] = []
    shown: dict[tuple[int, int, float], object] = {}
    noisy0: dict[tuple[int, int, float], np.ndarray] = {}
    for p, k, frac, c in bar:
        q = _pose(model, p)
        for d in range(draws):
            tau, sigma = add_noise(c.tau, snr_db=snr_db, rng=rng)
            e = ContactEstimator(model, noise_std=sigma).estimate(q, tau)
            if d == 0:
                shown[(p, k, frac)] = e
                noisy0[(p, k, frac)] = tau
            if e is None:
                trials.append(PlanarTrial(p, c.body, frac, c.s, d, math.nan, math.nan,
                                          math.nan, False, False, "none", False))
                continue
            trials.append(
                PlanarTrial(
                    pose=p, link=c.body, fraction=frac, s_true=c.s, draw=d, s_est=e.s,
                    location_error_mm=location_error_mm(e.surface_point, c.surface_point),
                    amplitude_error=100.0 * abs(e.amplitude - FORCE) / FORCE,
                    wrong_side=bool(e.force @ c.force < 0),
                    ambiguous=e.ambiguous, ambiguity=e.ambiguity,
                    covered=explains(e, c),
                )
            )
    return trials, shown, noisy0


def run_planar(
    out: Path,
    *,
    robot: str | Path = "planar4",
    quick: bool = False,
    seed: int = 0,
    snr_db: float = 20.0,
    draws: int | None = None,
    fractions=None,
    command: str = "",
    show_progress: bool | None = None,
):
    """Run the planar experiment and write ``out/planar/report.md``.

    Args:
        out: output directory.
        robot: a planar robot name or MJCF path (default planar4).
        quick: one pose, three positions per link, three draws (a few seconds).
        seed: seed of the noise.
        snr_db: [dB] noise level, ``sigma = rms(tau) / 10**(snr_db/20)``.
        draws: noise draws per contact (default 20, quick 3).
        fractions: contact positions along each link (fractions of its length; default
            0.1, 0.3, 0.5, 0.7, 0.9). Values outside [0, 1] put the point off the robot.
        command: the command line, stated in the report.
        show_progress: tqdm bar (default: when not quick).

    Returns:
        The written Report.

    Raises:
        UnknownRobotError: unknown robot name.
        ExperimentError: a spatial robot, or bad counts / noise.
        SimError: a contact point off the robot.
    """
    t_start = time.perf_counter()
    snr_db = check_snr_db(snr_db)
    draws = check_count("draws", draws if draws is not None else (3 if quick else DRAWS))
    if fractions is None:
        fractions = (0.1, 0.5, 0.9) if quick else FRACTIONS
    fractions = _check_fractions(fractions)
    path, model = _planar_model(robot)
    n_poses = 1 if quick else len(POSES)
    rng = np.random.default_rng(seed)
    show = (not quick) if show_progress is None else show_progress
    # Ground truth first: an off-robot point fails here, before any estimate.
    contacts = _contacts(StaticSim(path), model, n_poses, fractions)
    bar = progress(contacts, len(contacts), f"planar {snr_db:g} dB", show)
    trials, shown, noisy0 = _estimate_all(model, contacts, snr_db, draws, rng, bar)
    sensitivity = _sensitivity(model, contacts, trials, snr_db, draws, rng, show)
    rows = _link_rows(model, trials)
    folder = Path(out) / NAME
    folder.mkdir(parents=True, exist_ok=True)
    _plot_arm(folder / "fig3_forces.png", model, n_poses, contacts, shown)
    profiled = _plot_profiles(folder / "fig4_profiles.png", model, contacts, shown, noisy0)
    settings = _settings(path, model, n_poses, fractions, snr_db, draws)
    return write_report(
        out, NAME, TITLE, command=command, seed=seed,
        wall_time=time.perf_counter() - t_start, settings=settings,
        body=_body(rows, sensitivity, profiled, draws),
        headlines=_headlines(model, trials, rows, sensitivity, snr_db),
    )


def _check_fractions(fractions) -> tuple[float, ...]:
    """The contact positions as finite floats, or ExperimentError."""
    fractions = tuple(float(f) for f in fractions)
    if not fractions or not all(math.isfinite(f) for f in fractions):
        raise ExperimentError(f"fractions: expected finite numbers, got {fractions!r}")
    return fractions


def _planar_model(robot) -> tuple[Path, RobotModel]:
    """The robot's MJCF and model, or ExperimentError for a spatial robot."""
    path = resolve_robot(robot)
    model = RobotModel.from_mjcf(path)
    if not model.is_planar:
        raise ExperimentError(
            f"planar: expected a planar robot (all joint axes parallel), got {path.name}, "
            "a spatial one; use the sweep experiment for spatial robots"
        )
    return path, model


def _contacts(sim: StaticSim, model: RobotModel, n_poses: int, fractions):
    """(pose, segment, fraction, Truth) of every contact, sides alternating."""
    contacts: list[tuple[int, int, float, Truth]] = []
    for p in range(n_poses):
        q = _pose(model, p)
        for k, seg in enumerate(model.segments):
            for i, frac in enumerate(fractions):
                phi = 0.0 if (k + i) % 2 == 0 else math.pi  # alternate sides
                contacts.append(
                    (p, k, frac, radial_contact(sim, model, q, k, frac * seg.length, phi, FORCE))
                )
    return contacts


def _sensitivity(model, contacts, trials, snr_db, draws, rng, show) -> list[list[str]]:
    """The same contacts at lower noise: how much of the error is the measurement's."""
    sensitivity = []
    for level in dict.fromkeys((snr_db, *EXTRA_SNR_DB)):
        tr = trials if level == snr_db else _estimate_all(
            model, contacts, level, draws, rng,
            progress(contacts, len(contacts), f"planar {level:g} dB", show))[0]
        obs = [t for t in tr if t.link != model.segments[0].body]
        sensitivity.append([
            fmt(level), fmt(quantile((t.location_error_mm for t in obs), 0.5)),
            fmt(quantile((t.location_error_mm for t in obs), 0.9)),
            fmt(quantile((t.amplitude_error for t in obs), 0.5)),
            fmt(share(t.ambiguous for t in obs)), fmt(share(t.covered for t in obs)),
        ])
    return sensitivity


def _link_rows(model: RobotModel, trials) -> list[LinkRow]:
    """The errors of every link's trials."""
    rows = []
    for seg in model.segments:
        tr = [t for t in trials if t.link == seg.body]
        kinds = Counter(t.ambiguity for t in tr if t.ambiguous)
        rows.append(
            LinkRow(
                link=seg.body,
                contacts=len({(t.pose, t.fraction) for t in tr}),
                trials=len(tr),
                median_error_mm=quantile((t.location_error_mm for t in tr), 0.5),
                p90_error_mm=quantile((t.location_error_mm for t in tr), 0.9),
                median_amplitude_error_pct=quantile((t.amplitude_error for t in tr), 0.5),
                wrong_side_pct=share(t.wrong_side for t in tr),
                ambiguous_pct=share(t.ambiguous for t in tr),
                kinds=", ".join(f"{k} {n}" for k, n in kinds.most_common()) or "none",
                covered_pct=share(t.covered for t in tr),
            )
        )
    return rows


def _headlines(model, trials, rows, sensitivity, snr_db) -> tuple[str, ...]:
    obs_trials = [t for t in trials if t.link != model.segments[0].body]
    first = rows[0]
    return (
        f"Links 2-{len(rows)}: median location error "
        f"{fmt(quantile((t.location_error_mm for t in obs_trials), 0.5))} mm, p90 "
        f"{fmt(quantile((t.location_error_mm for t in obs_trials), 0.9))} mm at {snr_db:g} dB "
        f"({len(obs_trials)} estimates).",
        f"Median amplitude error on links 2-{len(rows)}: "
        f"{fmt(quantile((t.amplitude_error for t in obs_trials), 0.5))} %; force on the wrong "
        f"side in {fmt(share(t.wrong_side for t in obs_trials))} % of them.",
        f"{first.link} (only joint 1 responds): flagged ambiguous in {fmt(first.ambiguous_pct)} % "
        f"of its estimates ({first.kinds}).",
        f"The estimator's explanations (interval, valleys, candidates) held the truth in "
        f"{fmt(share(t.covered for t in obs_trials))} % of the estimates on links "
        f"2-{len(rows)}; at {EXTRA_SNR_DB[-1]:g} dB the median error is {sensitivity[-1][1]} mm.",
    )


def _settings(path: Path, model: RobotModel, n_poses: int, fractions, snr_db, draws) -> str:
    return (
        f"Robot `{path.name}`; {n_poses} pose(s) "
        f"{', '.join(str(tuple(float(x) for x in _pose(model, p))) for p in range(n_poses))} "
        f"rad; {len(fractions)} contacts per link at fractions {fractions} of each cylinder; "
        f"{FORCE:g} N in-plane normal forces, sides alternating; torques from MuJoCo "
        f"(`StaticSim`, `mj_applyFT`); white noise at {snr_db:g} dB "
        f"(sigma = rms(tau)/10^(dB/20)), {draws} seeded draws per contact; "
        "`ContactEstimator(robot, noise_std=sigma).estimate(q, tau)` (profile search)."
    )


def _body(rows, sensitivity, profiled, draws) -> str:
    table = md_table(
        ["link", "contacts", "estimates", "median error [mm]", "p90 error [mm]",
         "median amplitude error [%]", "wrong side [%]", "ambiguous [%]",
         "truth explained [%]", "ambiguity kinds"],
        [[r.link, fmt(r.contacts), fmt(r.trials), fmt(r.median_error_mm), fmt(r.p90_error_mm),
          fmt(r.median_amplitude_error_pct), fmt(r.wrong_side_pct), fmt(r.ambiguous_pct),
          fmt(r.covered_pct), r.kinds] for r in rows],
    )
    noise_table = md_table(
        ["SNR [dB]", "median error [mm]", "p90 error [mm]", "median amplitude error [%]",
         "ambiguous [%]", "truth explained [%]"],
        sensitivity,
    )
    prof_table = md_table(
        ["contact", "true s", "estimated s", "location error [mm]", "ambiguity", "valleys (s)"],
        profiled,
    )
    return f"""
## Errors per link

Location error: distance between the estimated and the true surface points (where the
force enters the link; `app.metrics.location_error_mm`, the app's definition). Amplitude
error: |f_est - f| / f. "Ambiguous": the estimator says another explanation 2 cm or more
away fits within the noise; "valley" means a flat stretch of the
objective (too few joints respond), "rival" a separate minimum, "uncertain" a basin wider
than 2 cm at this noise. "Truth explained": the truth is among the explanations the
estimator reports: its s lies in the estimate's `interval` (the stretch of s around the
best that fits within the noise) or in a valley, or a reported candidate is within 2 cm
of it.

{table}

On link 1 only joint 1 sees the force, so one torque value is all there is: every point
of link 1 (and the start of link 2) explains it, with a different amplitude. The location
and amplitude errors of link 1 measure where along that valley the noise put the
minimum, not an estimator failure; the estimator's answer there is the valley itself.
Where the noise puts the best point just past the valley's end, on the base of link 2,
the estimator names the kind "uncertain" instead of "valley"; its interval then still
spans the whole of link 1.

## How much of it is the noise (links 2-{len(rows)})

The same contacts and estimator at lower noise levels ({draws} draws each). 26 dB is
sigma = rms(tau)/20, the "amplitude SNR of 20" reading of the paper's "SNR 20".

{noise_table}

With four joints, n - 1 = 3 numbers fix s (and the side), so at 20 dB the error is some
centimetres: the measurement, not the search, sets it (the estimator says so by marking
the estimates "uncertain").

## The arm, true and estimated forces (like the paper's Fig. 3)

Black: true force (arrow head at the contact point on the surface); orange: estimate from
the first noise draw; an orange band: the valley of an ambiguous estimate.

![forces](fig3_forces.png)

## The objective over s (like the paper's Fig. 4)

The profile: the best 1 - cos(angle(tau_ext, tau_u)) over the force direction at each s
(the planar arm's direction is the segment normal, so this is the objective itself),
first noise draw, pose 0. Dashed lines: segment boundaries; green: true s; orange dot: the
estimate; grey band: its interval (what fits within the noise); orange band: a valley.

{prof_table}

![profiles](fig4_profiles.png)
"""


def _arrow(ax, basis, head_world, force, color, dashed=False) -> None:
    """A force arrow whose head is at the contact point; its drawn length is clipped at
    ARROW_CLIP times the true force (valley estimates can be huge)."""
    f = float(np.linalg.norm(force))
    if f == 0:
        return
    shown = force * min(1.0, ARROW_CLIP * FORCE / f)
    head = basis @ head_world
    tail = basis @ (head_world - ARROW_SCALE * shown)
    ax.annotate("", head, tail, arrowprops=dict(arrowstyle="->", color=color, lw=1.2,
                                                ls="--" if dashed else "-"))


def _plot_arm(path, model, n_poses, contacts, shown) -> None:
    basis = plots.plane_basis(model)
    fig, axes = plots.figure(1, n_poses, size=(3.2 * n_poses, 4.2))
    axes = np.atleast_1d(axes)
    reach = ARROW_SCALE * ARROW_CLIP * FORCE + float(model.radii.max())
    for p, ax in enumerate(axes):
        q = _pose(model, p)
        plots.draw_arm(ax, model, q, basis)
        st = model.backbone(q)
        ends = np.concatenate([st.origin, st.origin + model.lengths[:, None]
                               * st.R_world_segment[:, :, 2]]) @ basis.T
        lo, hi = ends.min(axis=0) - reach, ends.max(axis=0) + reach
        for pp, k, frac, c in contacts:
            if pp != p:
                continue
            _arrow(ax, basis, c.surface_point, c.force, plots.TRUE_COLOR)
            e = shown[(p, k, frac)]
            if e is None:
                continue
            for s_lo, s_hi in e.valleys if e.ambiguous else ():
                pts = np.array([basis @ model.point(q, s) for s in np.linspace(s_lo, s_hi, 30)])
                ax.plot(pts[:, 0], pts[:, 1], color=plots.EST_COLOR, lw=7, alpha=0.3, zorder=0)
            _arrow(ax, basis, e.surface_point, e.force, plots.EST_COLOR, dashed=e.ambiguous)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_title(f"pose {p}: q = {tuple(round(float(x), 2) for x in q)} rad", fontsize=8)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
    plots.save(fig, path)


def _plot_profiles(path, model, contacts, shown, noisy0):
    """Profiles of up to three contacts of pose 0 (links 1, 3, last); returns table rows."""
    want = [(0, 0), (0, min(2, len(model.segments) - 1)), (0, len(model.segments) - 1)]
    picks = []
    for p, k in dict.fromkeys(want):
        cands = [(pp, kk, f, c) for pp, kk, f, c in contacts if pp == p and kk == k]
        if cands:
            picks.append(cands[len(cands) // 2])
    fig, axes = plots.figure(len(picks), 1, size=(7.0, 1.9 * len(picks) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    rows = []
    for ax, (p, k, frac, c) in zip(axes, picks, strict=True):
        q = _pose(model, p)
        tau = noisy0[(p, k, frac)]
        e = shown[(p, k, frac)]
        prof = ContactEstimator(model).profile(q, tau)
        ax.semilogy(prof.s, np.maximum(prof.cost, 1e-12), color=plots.COLORS[0], lw=1)
        plots.mark_segments(ax, model, labels=ax is axes[0])
        ax.axvline(c.s, color="green", lw=1.2)
        label = f"{c.body} at {frac:.2f}"
        if e is not None:
            ax.axvspan(*e.interval, color="0.5", alpha=0.15)
            for lo, hi in e.valleys:
                ax.axvspan(lo, hi, color=plots.EST_COLOR, alpha=0.2)
            ax.plot(e.s, max(e.cost, 1e-12), "o", color=plots.EST_COLOR, ms=5)
            rows.append([label, fmt(c.s, 3), fmt(e.s, 3),
                         fmt(location_error_mm(e.surface_point, c.surface_point)),
                         e.ambiguity or "none",
                         ", ".join(f"{lo:.3f}-{hi:.3f}" for lo, hi in e.valleys) or "none"])
        ax.set_ylabel("1 - cos")
        ax.text(0.01, 0.05, label, transform=ax.transAxes, fontsize=8)
    axes[-1].set_xlabel("s (normalized distance from the base)")
    plots.save(fig, path)
    return rows
