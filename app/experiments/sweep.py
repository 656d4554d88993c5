"""Section 5.4: one fixed pose, contacts from base to flange, from four directions.

Like the paper's Figs. 13-14 (there a person pressed a force sensor on the real LWR at
points from the base to the end effector, and from four directions at one point): here
MuJoCo makes the torques of a radial force at every ``spacing`` of arc along the backbone,
from phi = 0, 90, 180 and 270 deg (geom frame), with seeded noise at 20 dB. The first
links are unobservable by construction: a radial force on link 1 makes no torque at all
(its axis is A1's), and on links 2-3 only A1 and A2 respond.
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
from app.truth import radial_contact
from estimator import ContactEstimator, RobotModel

from . import plots
from .common import (
    ExperimentError,
    angle_deg,
    check_count,
    check_positive,
    check_snr_db,
    explains,
    fmt,
    location_error_mm,
    md_table,
    progress,
    quantile,
    share,
)
from .common import write_report as _write

NAME = "sweep"
TITLE = "Contacts from base to flange, four directions (paper Section 5.4)"
LWR7_POSE = (0.2, 0.7, -0.3, -1.2, 0.3, 0.8, 0.0)  # [rad] (ours: the paper's pose is lost)
DIRECTIONS_DEG = (0.0, 90.0, 180.0, 270.0)
FORCE = 20.0  # [N]
SPACING = 0.025  # [m] arc length between contact points (full run)
DRAWS = 20  # noise draws per contact (full run)
NO_TORQUE = 1e-9  # [N m / N] |tau| / f below this: the force makes no torque at all


@dataclass(frozen=True)
class SweepTrial:
    """One noisy estimate of one sweep contact."""

    point: int
    """Index of the contact point along the backbone."""
    direction_deg: float
    """[deg] phi of the force, geom frame."""
    draw: int
    location_error_mm: float
    """[mm] Between the estimated and the true surface points (``app.metrics``); nan without
    an estimate."""
    angle_error: float
    """[deg] Angle between estimated and true force; nan without an estimate."""
    ambiguous: bool
    ambiguity: str
    """"valley", "rival", "uncertain", "" or "none" (no estimate)."""
    explained: bool
    """The truth is among the estimator's explanations (common.explains)."""


@dataclass(frozen=True)
class SweepCell:
    """All draws of one (point, direction)."""

    point: int
    s: float
    """Normalized backbone coordinate of the contact."""
    arc: float
    """[m] Arc length from the base."""
    link: str
    direction_deg: float
    no_torque: bool
    """The force makes no joint torque at all (|tau| / f < NO_TORQUE)."""
    median_error_mm: float
    """[mm] Median location error over the draws (nan if no torque)."""
    median_angle_deg: float
    """[deg] Median force direction error."""
    ambiguous_pct: float
    """[%] Share of draws flagged ambiguous."""
    kind: str
    """The most frequent ambiguity kind among the noisy draws ("" if none was ambiguous)."""
    structural: str
    """The ambiguity of the noise-free estimate: "valley" or "rival" mean the contact
    cannot be located whatever the noise; "" (or "uncertain") that it can."""

    @property
    def unobservable(self) -> bool:
        """No torque, or ambiguous without noise (a flat valley or an exact rival)."""
        return self.no_torque or self.structural in ("valley", "rival")

    @property
    def reason(self) -> str:
        """Why it is unobservable ("" if it is not)."""
        return "no torque" if self.no_torque else (self.structural if self.unobservable else "")


def _pose(robot: RobotModel) -> np.ndarray:
    """[rad] (nq,) The sweep's pose: LWR7_POSE for a 7-joint arm, else a spread of the range."""
    if robot.nq == len(LWR7_POSE):
        return np.array(LWR7_POSE, dtype=float)
    mid, half = 0.5 * (robot.lower + robot.upper), 0.5 * (robot.upper - robot.lower)
    return mid + 0.3 * half * (-1.0) ** np.arange(robot.nq)


def run_sweep(
    out: Path,
    *,
    robot: str | Path = "lwr7",
    quick: bool = False,
    seed: int = 0,
    snr_db: float = 20.0,
    draws: int | None = None,
    spacing: float | None = None,
    command: str = "",
    show_progress: bool | None = None,
):
    """Run the sweep and write ``out/sweep/report.md``.

    Args:
        out: output directory.
        robot: a spatial robot name or MJCF path (default lwr7).
        quick: 10 cm spacing and 2 draws.
        seed: seed of the noise.
        snr_db: [dB] noise level.
        draws: noise draws per contact (default 20, quick 2).
        spacing: [m] arc between contact points (default 0.025, quick 0.1).
        command: the command line, stated in the report.
        show_progress: tqdm bar (default: when not quick).

    Raises:
        UnknownRobotError: unknown robot name.
        ExperimentError: a planar robot, or bad counts / noise / spacing.
    """
    t_start = time.perf_counter()
    snr_db = check_snr_db(snr_db)
    draws = check_count("draws", draws if draws is not None else (2 if quick else DRAWS))
    spacing = check_positive("spacing", spacing if spacing is not None else
                             (0.1 if quick else SPACING), "m")
    path = resolve_robot(robot)
    model = RobotModel.from_mjcf(path)
    if model.is_planar:
        raise ExperimentError(
            f"sweep: expected a spatial robot (four force directions about each link), got "
            f"{path.name}, a planar one; use the planar experiment"
        )
    sim = StaticSim(path)
    q = _pose(model)
    rng = np.random.default_rng(seed)
    show = (not quick) if show_progress is None else show_progress
    L = model.total_length
    arcs = np.arange(0.5 * spacing, L, spacing)  # [m]
    if arcs.size == 0:
        raise ExperimentError(
            f"spacing: expected less than the backbone's {L:.3f} m, got {spacing}")

    cells: list[SweepCell] = []
    trials: list[SweepTrial] = []
    jobs = [(i, a, d) for i, a in enumerate(arcs) for d in DIRECTIONS_DEG]
    for i, arc, deg in progress(jobs, len(jobs), "sweep", show):
        cell, tr = _cell(sim, model, q, i, float(arc), deg, draws, snr_db, rng)
        cells.append(cell)
        trials += tr

    folder = Path(out) / NAME
    folder.mkdir(parents=True, exist_ok=True)
    _plot_errors(folder / "fig13_error_vs_s.png", model, cells)
    _plot_side(folder / "fig13_arm.png", model, q, cells)
    return _report(out, model, path, q, arcs, cells, trials, snr_db, draws, spacing, command,
                   seed, t_start)


def _cell(sim: StaticSim, model: RobotModel, q, i: int, arc: float, deg: float, draws: int,
          snr_db: float, rng) -> tuple[SweepCell, list[SweepTrial]]:
    """One point and direction: its noise-free estimate and ``draws`` noisy ones."""
    s = float(arc / model.total_length)
    k, t = model.locate(s)
    k = int(k)
    c = radial_contact(sim, model, q, k, float(t), math.radians(deg), FORCE)
    no_torque = float(np.linalg.norm(c.tau)) < NO_TORQUE * FORCE
    clean = None if no_torque else ContactEstimator(model).estimate(q, c.tau)
    tr = []
    for d in range(draws):
        if no_torque:
            break
        tau, sigma = add_noise(c.tau, snr_db=snr_db, rng=rng)
        e = ContactEstimator(model, noise_std=sigma).estimate(q, tau)
        if e is None:
            tr.append(SweepTrial(i, deg, d, math.nan, math.nan, False, "none", False))
            continue
        tr.append(SweepTrial(
            i, deg, d, location_error_mm(e.surface_point, c.surface_point),
            angle_deg(e.force, c.force), e.ambiguous, e.ambiguity, explains(e, c)))
    kinds = Counter(x.ambiguity for x in tr if x.ambiguous)
    cell = SweepCell(
        point=i, s=s, arc=float(arc), link=c.body, direction_deg=deg, no_torque=no_torque,
        median_error_mm=quantile((x.location_error_mm for x in tr), 0.5),
        median_angle_deg=quantile((x.angle_error for x in tr), 0.5),
        ambiguous_pct=share(x.ambiguous for x in tr) if tr else math.nan,
        kind=kinds.most_common(1)[0][0] if kinds else "",
        structural=clean.ambiguity if clean is not None else "",
    )
    return cell, tr


def _cell_text(c: SweepCell) -> str:
    if c.no_torque:
        return "no torque"
    text = fmt(c.median_error_mm)
    return f"{text} ({c.structural})" if c.unobservable else text


def _report(out, model, path, q, arcs, cells, trials, snr_db, draws, spacing, command, seed,
            t_start):
    by = {(c.point, c.direction_deg): c for c in cells}
    tail = {seg.body for seg in model.segments[3:]}  # links 4.. of a 7-link arm
    tail_name = f"{model.segments[3].body}-{model.segments[-1].body}" if len(
        model.segments) > 3 else "all"
    dir_table, dir_rows = _direction_table(cells, trials, by, tail, tail_name, snr_db)
    headlines = _headlines(model, cells, trials, by, tail, tail_name, dir_rows, snr_db)
    settings = (
        f"Robot `{path.name}` at q = {tuple(float(x) for x in q)} rad (fixed); a radial "
        f"{FORCE:g} N force every {1e3 * spacing:g} mm of arc from base to flange "
        f"({len(arcs)} points), from phi = {', '.join(f'{d:g}' for d in DIRECTIONS_DEG)} deg "
        f"(about each link's axis, geom frame); torques from MuJoCo (`StaticSim`); white "
        f"noise at {snr_db:g} dB, {draws} seeded draws per point and direction; "
        "`ContactEstimator(robot, noise_std=sigma).estimate(q, tau)`."
    )
    body = _body(snr_db, draws, dir_table, _link_table(model, cells, trials, snr_db),
                 _point_table(arcs, by))
    return _write(
        out, NAME, TITLE, command=command, seed=seed, wall_time=time.perf_counter() - t_start,
        settings=settings, body=body, headlines=headlines,
    )


def _point_table(arcs, by) -> str:
    """One row per contact point: its error per direction and why it is unobservable."""
    point_rows = []
    for i, arc in enumerate(arcs):
        row_cells = [by[(i, d)] for d in DIRECTIONS_DEG]
        first = row_cells[0]
        reasons = Counter(c.reason for c in row_cells if c.unobservable)
        flags = ", ".join(f"{r} ({n} of {len(row_cells)} directions)" if n < len(row_cells)
                          else f"{r} (all directions)" for r, n in reasons.items()) or "-"
        point_rows.append([fmt(first.s, 3), fmt(1e3 * arc, 0), first.link]
                          + [_cell_text(c) for c in row_cells] + [flags])
    point_table = md_table(
        ["s", "arc [mm]", "link"] + [f"error {d:g} deg [mm]" for d in DIRECTIONS_DEG]
        + ["unobservable"],
        point_rows,
    )
    return point_table


def _direction_table(cells, trials, by, tail, tail_name, snr_db) -> tuple[str, list]:
    """Per force direction (the table and its rows)."""
    dir_rows = []
    for d in DIRECTIONS_DEG:
        cs = [c for c in cells if c.direction_deg == d]
        tr = [t for t in trials if t.direction_deg == d]
        tr_tail = [t for t in tr if by[(t.point, d)].link in tail]
        dir_rows.append([
            f"{d:g}", fmt(len(cs)), fmt(sum(c.no_torque for c in cs)),
            fmt(sum(c.unobservable and not c.no_torque for c in cs)),
            fmt(share(t.ambiguous for t in tr_tail)),
            fmt(quantile((t.location_error_mm for t in tr_tail), 0.5)),
            fmt(quantile((t.location_error_mm for t in tr_tail), 0.9)),
            fmt(quantile((t.angle_error for t in tr_tail), 0.5)),
            fmt(share(t.explained for t in tr)),
        ])
    dir_table = md_table(
        ["direction [deg]", "points", "no torque", "valley / rival without noise",
         f"flagged ambiguous at {snr_db:g} dB, {tail_name} [%]",
         f"median error {tail_name} [mm]", f"p90 error {tail_name} [mm]",
         f"median angle error {tail_name} [deg]", "truth explained [%]"],
        dir_rows,
    )
    return dir_table, dir_rows


def _link_table(model, cells, trials, snr_db) -> str:
    """Per link."""
    link_rows = []
    for seg in model.segments:
        cs = [c for c in cells if c.link == seg.body]
        if not cs:
            continue
        pts = {c.point for c in cs}
        tr = [t for t in trials if t.point in pts]
        kinds = Counter(t.ambiguity for t in tr if t.ambiguous)
        link_rows.append([
            seg.body, fmt(len(pts)), fmt(share(c.no_torque for c in cs)),
            fmt(share(c.unobservable and not c.no_torque for c in cs)),
            fmt(share(t.ambiguous for t in tr)),
            ", ".join(f"{k} {n}" for k, n in kinds.most_common()) or "none",
            fmt(quantile((t.location_error_mm for t in tr), 0.5)),
            fmt(quantile((t.angle_error for t in tr), 0.5)),
            fmt(share(t.explained for t in tr)),
        ])
    link_table = md_table(
        ["link", "points", "no torque [% of point-directions]",
         "valley / rival without noise [% of point-directions]",
         f"flagged ambiguous at {snr_db:g} dB [% of estimates]",
         "ambiguity kinds", "median error [mm]", "median angle error [deg]",
         "truth explained [%]"],
        link_rows,
    )
    return link_table


def _headlines(model, cells, trials, by, tail, tail_name, dir_rows, snr_db) -> tuple:
    tr_tail = [t for t in trials if by[(t.point, t.direction_deg)].link in tail]
    head = [c for c in cells if c.link not in tail]
    return (
        f"{tail_name}: median location error "
        f"{fmt(quantile((t.location_error_mm for t in tr_tail), 0.5))} mm, p90 "
        f"{fmt(quantile((t.location_error_mm for t in tr_tail), 0.9))} mm, force direction "
        f"{fmt(quantile((t.angle_error for t in tr_tail), 0.5))} deg (median) at {snr_db:g} dB.",
        f"{model.segments[0].body}: no joint torque at all from a radial force "
        f"({sum(c.no_torque for c in cells)} of {len(cells)} point-directions make none).",
        f"Links before {model.segments[3].body if len(model.segments) > 3 else 'the tail'}: "
        f"{sum(c.unobservable for c in head)} of {len(head)} point-directions unobservable "
        "by construction (no torque, or a flat valley even without noise); "
        f"{sum(c.unobservable for c in cells if c.link in tail)} on {tail_name}.",
        "Per direction, median error on "
        f"{tail_name}: " + ", ".join(f"{r[0]} deg {r[5]} mm" for r in dir_rows) + ".",
        f"Truth among the estimator's explanations in "
        f"{fmt(share(t.explained for t in trials))} % of all {len(trials)} estimates.",
    )


def _body(snr_db, draws, dir_table, link_table, point_table) -> str:
    return f"""
## Error along the arm, per direction (like the paper's Figs. 13-14)

Median location error over the draws (distance between the estimated and the true surface
points, `app.metrics.location_error_mm`).
Hollow squares: unobservable by construction: the noise-free estimate is already
ambiguous (a flat "valley": too few joints respond; or an exact "rival"); an x at the
bottom: the force makes no torque at all. Dashed lines: segment boundaries. At
{snr_db:g} dB the estimator also flags most observable points "uncertain" (their basin
is wider than 2 cm at this noise); the tables give those shares.

![error vs s](fig13_error_vs_s.png)

Side view (x-z) of the arm with the contact points coloured by their median error over
the four directions; red x: a point where some direction is unobservable by construction.

![arm](fig13_arm.png)

## Per direction

{dir_table}

## Per link

{link_table}

## Every point

Median location error over {draws} draws; "(valley)": ambiguous even without noise (the
estimator reports the whole valley; the error is where in it the noise put the best
point); "no torque": the force makes no joint torque, there is nothing to estimate.
With noise, the estimates on such points are flagged "valley", or "uncertain" where the
best point falls just outside the flat stretch (the per-link table counts both).

{point_table}
"""


def _plot_errors(path, model, cells) -> None:
    fig, axes = plots.figure(len(DIRECTIONS_DEG), 1, size=(7.0, 6.4), sharex=True, sharey=True)
    floor = 0.3  # [mm] where "no torque" marks sit on the log axis
    for ax, d, color in zip(axes, DIRECTIONS_DEG, plots.COLORS, strict=False):
        cs = [c for c in cells if c.direction_deg == d]
        ok = [c for c in cs if not c.no_torque]
        s = np.array([c.s for c in ok])
        err = np.array([max(c.median_error_mm, floor) for c in ok])
        amb = np.array([c.unobservable for c in ok], dtype=bool)
        ax.semilogy(s, err, "-", color=color, lw=0.8)
        ax.semilogy(s[~amb], err[~amb], "o", color=color, ms=4)
        ax.semilogy(s[amb], err[amb], "s", mfc="none", mec=color, ms=5)
        nt = [c.s for c in cs if c.no_torque]
        ax.plot(nt, [floor] * len(nt), "x", color="0.3", ms=5)
        plots.mark_segments(ax, model, labels=ax is axes[0])
        ax.set_ylabel("error [mm]")
        ax.text(0.99, 0.9, f"phi = {d:g} deg", transform=ax.transAxes, ha="right", va="top",
                fontsize=8)
    axes[-1].set_xlabel("s (normalized distance from the base)")
    plots.save(fig, path)


def _plot_side(path, model, q, cells) -> None:
    basis = plots.plane_basis(model)
    fig, ax = plots.figure(1, 1, size=(4.6, 4.2))
    plots.draw_arm(ax, model, q, basis, color="0.7")
    pts, err, bad = [], [], []
    for i in sorted({c.point for c in cells}):
        cs = [c for c in cells if c.point == i]
        p = basis @ model.point(q, cs[0].s)
        pts.append(p)
        err.append(np.nanmedian([c.median_error_mm for c in cs]) if any(
            not c.no_torque for c in cs) else np.nan)
        bad.append(any(c.unobservable for c in cs))
    pts, err, bad = np.array(pts), np.array(err, dtype=float), np.array(bad)
    good = ~bad & np.isfinite(err)
    sc = ax.scatter(pts[good, 0], pts[good, 1], c=err[good], cmap="viridis", s=28, zorder=3,
                    vmin=0.0)
    ax.plot(pts[bad, 0], pts[bad, 1], "x", color="#d62728", ms=6, zorder=3)
    if good.any():
        fig.colorbar(sc, ax=ax, label="median error [mm]")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.margins(0.1)
    plots.save(fig, path)
