"""Beyond the paper: how the normal-force model fails when a push is not normal.

The method assumes no friction: the force is normal to the link. A person's hand pushes with
some tangential part, and the real Franka touches (``reports/franka``) are explained by the
normal-force model only to about a degree of residual angle, far above their sensor noise.
This experiment measures, with an independent truth, what a tangential part does: MuJoCo's
torques (``StaticSim``) of a force tilted by an angle beta from the inward normal toward a
random tangent direction (axial and circumferential mixed), at random poses and points of
lwr7 links 4-7, noise-free and with noise. A tilt beta is what a friction coefficient
mu = tan(beta) allows at most (beta 30 deg: mu 0.58).
"""

from __future__ import annotations

import math
import time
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
    angle_deg,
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

NAME = "friction"
TILTS_DEG = (0.0, 5.0, 10.0, 20.0, 30.0)
FORCE = 20.0  # [N]


@dataclass(frozen=True)
class Trial:
    """One tilted contact and what the estimator made of it."""

    tilt_deg: float
    noisy: bool
    location_error_mm: float
    """[mm] Between the estimated and the true surface points (``app.metrics``)."""
    direction_error_deg: float
    """Angle between the estimated and the true (tilted) force."""
    right_link: bool
    residual_deg: float
    """The estimate's residual angle between measured and explained torques."""
    flagged: bool
    covered: bool
    """The true axis point lies in the reported set (interval, valleys, within 2 cm of a
    candidate)."""
    covered_resid: bool
    """The same with ``noise_from_residual=True`` (the estimator's default); the other
    columns judge with the sensor noise alone (``noise_from_residual=False``)."""
    cone_error_mm: float
    """[mm] Location error of the experimental friction-cone model (friction 0.5)."""


HEADERS = ("tilt [deg]", "mu = tan(tilt)", "noise", "n", "location error median [mm]",
           "p90 [mm]", "direction error median [deg]", "right link [%]",
           "residual angle median [deg]", "flagged [%]", "truth in set [%]",
           "truth in set, noise_from_residual [%]", "location error, cone model [mm]")


def _check_robot(robot) -> tuple[Path, RobotModel]:
    """The robot's MJCF and model, or ExperimentError for a planar or short arm."""
    path = resolve_robot(robot)
    model = RobotModel.from_mjcf(path)
    if model.is_planar or len(model.segments) < 4:
        raise ExperimentError(
            f"robot: expected a spatial arm with at least 4 cylinder links, got {path.name} "
            f"({'planar' if model.is_planar else len(model.segments)} segments)"
        )
    return path, model


def _tilted(sim: StaticSim, model: RobotModel, rng, beta: float) -> tuple[np.ndarray, Truth]:
    """A random pose and a 20 N push on one of the last four links, tilted by ``beta``
    [rad] from the inward normal toward a random mix of axial and circumferential."""
    q = 0.5 * (model.lower + model.upper) + 0.4 * (model.upper - model.lower) * (
        rng.uniform(-1, 1, model.nq))
    k = int(rng.choice(list(range(len(model.segments) - 4, len(model.segments)))))
    t = float(rng.uniform(0.1, 0.9)) * model.segments[k].length
    phi = float(rng.uniform(-math.pi, math.pi))
    gamma = float(rng.uniform(-math.pi, math.pi))
    return q, radial_contact(sim, model, q, k, t, phi, FORCE, tilt=beta, toward=gamma)


def _trial(model: RobotModel, q, c: Truth, tilt: float, noisy: bool, tau, sigma) -> Trial:
    """Estimate one measurement three ways: sensor noise only, the default, the cone."""
    e = ContactEstimator(model, noise_std=sigma, noise_from_residual=False).estimate(q, tau)
    e2 = ContactEstimator(model, noise_std=sigma).estimate(q, tau)
    ec = ContactEstimator(model, noise_std=sigma, force_model="cone").estimate(q, tau)
    cone_err = math.nan if ec is None else location_error_mm(ec.surface_point, c.surface_point)
    if e is None:
        return Trial(tilt, noisy, math.nan, math.nan, False, math.nan, False, False, False,
                     cone_err)
    return Trial(
        tilt_deg=tilt, noisy=noisy,
        location_error_mm=location_error_mm(e.surface_point, c.surface_point),
        direction_error_deg=angle_deg(e.force, c.force), right_link=e.body == c.body,
        residual_deg=e.residual_angle_deg, flagged=e.ambiguous, covered=explains(e, c),
        covered_resid=explains(e2, c), cone_error_mm=cone_err,
    )


def _trials(path: Path, model: RobotModel, n: int, snr_db: float, rng, bar) -> list[Trial]:
    """Every tilt's ``n`` contacts, each estimated noise-free and with noise."""
    sim = StaticSim(path)
    trials: list[Trial] = []
    it = iter(bar)
    for tilt in TILTS_DEG:
        for _ in range(n):
            next(it, None)
            q, c = _tilted(sim, model, rng, math.radians(tilt))
            for noisy in (False, True):
                tau, sigma = add_noise(c.tau, snr_db=snr_db, rng=rng) if noisy else (c.tau, 0.0)
                trials.append(_trial(model, q, c, tilt, noisy, tau, sigma))
    bar.close()
    return trials


def _rows(by: dict, snr_db: float) -> list[list[str]]:
    """One table row per (tilt, noise)."""
    rows = []
    for (tilt, noisy), sel in by.items():
        rows.append([
            fmt(tilt, 0), fmt(math.tan(math.radians(tilt)), 2),
            f"{snr_db:g} dB" if noisy else "none", str(len(sel)),
            fmt(quantile([x.location_error_mm for x in sel], 0.5)),
            fmt(quantile([x.location_error_mm for x in sel], 0.9)),
            fmt(quantile([x.direction_error_deg for x in sel], 0.5)),
            fmt(share(x.right_link for x in sel)),
            fmt(quantile([x.residual_deg for x in sel], 0.5), 2),
            fmt(share(x.flagged for x in sel)),
            fmt(share(x.covered for x in sel)),
            fmt(share(x.covered_resid for x in sel)),
            fmt(quantile([x.cone_error_mm for x in sel], 0.5)),
        ])
    return rows


def _plot(folder: Path, by: dict, snr_db: float) -> Path:
    """tilt.png: location error and residual angle against the tilt."""
    fig, axes = plots.figure(1, 2, size=(8.0, 3.2))
    for noisy, style in ((False, "-"), (True, "--")):
        label = f"{snr_db:g} dB" if noisy else "no noise"
        med = [quantile([x.location_error_mm for x in by[(b, noisy)]], 0.5) for b in TILTS_DEG]
        p90 = [quantile([x.location_error_mm for x in by[(b, noisy)]], 0.9) for b in TILTS_DEG]
        res = [quantile([x.residual_deg for x in by[(b, noisy)]], 0.5) for b in TILTS_DEG]
        axes[0].plot(TILTS_DEG, med, style, color=plots.COLORS[0], marker="o",
                     label=f"median, {label}")
        axes[0].plot(TILTS_DEG, p90, style, color=plots.COLORS[1], marker=".",
                     label=f"p90, {label}")
        axes[1].plot(TILTS_DEG, res, style, color=plots.COLORS[2], marker="o", label=label)
    axes[0].set_xlabel("tilt from the normal [deg]")
    axes[0].set_ylabel("location error [mm]")
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("tilt from the normal [deg]")
    axes[1].set_ylabel("residual angle, median [deg]")
    axes[1].legend(fontsize=7)
    folder.mkdir(parents=True, exist_ok=True)
    return plots.save(fig, folder / "tilt.png")


def _headlines(by: dict, snr_db: float) -> list[str]:
    def med(tilt, noisy, field):
        return quantile([getattr(x, field) for x in by[(tilt, noisy)]], 0.5)

    return [
        "Noise-free, a normal push is found exactly "
        f"({fmt(med(0.0, False, 'location_error_mm'), 2)} mm); tilted by 10 / 20 / 30 deg "
        "the median location error is "
        f"{fmt(med(10.0, False, 'location_error_mm'))} / "
        f"{fmt(med(20.0, False, 'location_error_mm'))} / "
        f"{fmt(med(30.0, False, 'location_error_mm'))} mm.",
        f"Residual angle (median, noise-free) at 5 / 10 / 20 deg tilt: "
        f"{fmt(med(5.0, False, 'residual_deg'), 2)} / {fmt(med(10.0, False, 'residual_deg'), 2)}"
        f" / {fmt(med(20.0, False, 'residual_deg'), 2)} deg: a tilt leaves a residual the "
        "normal-force model cannot absorb.",
        f"Truth in the reported set at 20 deg tilt, {snr_db:g} dB: "
        f"{fmt(share(x.covered for x in by[(20.0, True)]))} % with the sensor noise only, "
        f"{fmt(share(x.covered_resid for x in by[(20.0, True)]))} % with noise_from_residual "
        "(the default).",
        "The experimental friction-cone model (force_model='cone', friction 0.5) puts the "
        f"surface point within {fmt(med(10.0, False, 'cone_error_mm'))} / "
        f"{fmt(med(20.0, False, 'cone_error_mm'))} mm (median) at 10 / 20 deg tilt, against "
        f"{fmt(med(10.0, False, 'location_error_mm'))} / "
        f"{fmt(med(20.0, False, 'location_error_mm'))} mm for the normal model; at 0 deg "
        f"{fmt(med(0.0, False, 'cone_error_mm'))} mm (it fits five numbers from seven torques).",
    ]


def _body(by: dict, snr_db: float, n: int, png: Path) -> str:
    rows = _rows(by, snr_db)
    return "\n\n".join([
        "## Results per tilt",
        md_table(HEADERS, rows),
        f"![tilt]({png.name})",
        "Left: location error against the tilt of the force from the link's normal; right: "
        "the estimate's residual angle (measured vs explained torques). The real Franka "
        "touches of `reports/franka` show a median residual of about a degree with sensor "
        "noise a fraction of that: in this experiment that is what a tilt of roughly 5-10 deg "
        "leaves, i.e. a modest tangential part of the hand's push.",
        "## How it was made",
        "Per tilt, " + str(n) + " contacts: a random pose (joints within 80 % of their range "
        "about the middle), a random cylinder of the last four links, a random point "
        "(10-90 % of its length) and direction about the axis; the force (20 N) is tilted "
        "from the inward normal toward a random mix of the axial and circumferential "
        "directions; MuJoCo's mj_applyFT at the surface point gives the torques. Each contact "
        f"is estimated noise-free and with white noise at {snr_db:g} dB, the noise level "
        "given to the estimator, once judging ambiguity with that sensor noise alone "
        "(noise_from_residual=False; all columns but the last two) and once with the default "
        "noise_from_residual=True (the column after), and with the experimental "
        "friction-cone force model (force_model='cone', friction 0.5: the last column). "
        "Location errors are between the estimated and the true surface points "
        "(`app.metrics.location_error_mm`, the app's definition).",
    ])


def run_friction(
    out: Path,
    *,
    robot: str | Path = "lwr7",
    quick: bool = False,
    seed: int = 0,
    snr_db: float = 40.0,
    contacts: int | None = None,
    command: str = "",
    show_progress: bool | None = None,
):
    """Run the tilt sweep and write ``out/friction/report.md``.

    Args:
        out: output directory.
        robot: a 7-joint spatial robot name or MJCF path (default lwr7: links 4-7 are its
            last four segments).
        quick: 8 contacts per tilt.
        seed: seed of poses, contacts, tangent directions and noise.
        snr_db: [dB] noise of the noisy half (default 40: a good torque sensor).
        contacts: contacts per tilt (default 60).
        command: the command line, stated in the report.
        show_progress: a progress bar (default: when not quick).
    """
    t_start = time.perf_counter()
    snr_db = check_snr_db(snr_db)
    n = check_count("contacts", contacts if contacts is not None else (8 if quick else 60))
    path, model = _check_robot(robot)
    total = len(TILTS_DEG) * n
    bar = progress(range(total), total, "friction", enabled=not quick if show_progress is None
                   else show_progress)
    trials = _trials(path, model, n, snr_db, np.random.default_rng(seed), bar)
    by = {(tilt, noisy): [x for x in trials if x.tilt_deg == tilt and x.noisy == noisy]
          for tilt in TILTS_DEG for noisy in (False, True)}
    png = _plot(Path(out) / NAME, by, snr_db)
    settings = (f"Robot {path.name}; {n} contacts per tilt over tilts {TILTS_DEG} deg; "
                f"noise {snr_db:g} dB for the noisy half; 20 N.")
    return write_report(out, NAME, "Tangential forces: the normal-force model under tilted "
                        "pushes (beyond the paper)", command=command, seed=seed,
                        wall_time=time.perf_counter() - t_start, settings=settings,
                        body=_body(by, snr_db, n, png), headlines=_headlines(by, snr_db))
