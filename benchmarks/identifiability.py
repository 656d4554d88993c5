"""What is achievable at all: the identifiability oracle beside the estimator, per link.

    python -m benchmarks.identifiability                   # stress mix (both robots), touches
    python -m benchmarks.identifiability --n 300 --seed 2 --part stress --setting cone+1

The oracle (:mod:`app.franka.oracle`) knows the truth's model and uses none of the
estimator's code: on which links does *some* force of that model explain the measured torque
within the noise? Then no method can tell those links apart on that measurement: an answer
that covers the true link must name them all (to the test's 95 %), and a "best link" among
links that explain the torque equally well is a guess.

**stress**: the same cases as ``benchmarks.real_torques`` (testsupport/stress_truth.py, mix
"real", every moving link, same seed): a push of 10-30 N tilted within the cone of mu 0.5,
the shell +-5 mm off the modelled radius, a bias of 0.03 N m per joint (random sign), 30 dB
noise. The oracle's model is exactly that: forces in the cone of mu 0.5, the radius within
+-5 mm, any point of the geom's inner 90 %; a link explains the torque when its smallest
|residual|^2 is within the 95 % quantile of what the truth's own bias and noise leave at the
true point, sigma^2 * ncx2.ppf(0.95, nv, nv * 0.03^2 / sigma^2) (so the true link is in the
set in >= 95 %, up to the search's grid). Per true link, % of contacts: ``cov`` the true
link in the oracle's set, ``links`` links in it (mean), ``<=2`` sets of at most two links,
``only`` the set is the true link alone, ``best`` the oracle's smallest residual is on the
true link (what a method with the true model would name); then the estimator under
``--setting`` (benchmarks.real_torques.SETTINGS) on the same cases: ``cov``, ``links``,
``<=2``, ``best``.

**franka**: every bundled touch (block mean of Delta tau at the rest pose, noise the rest
rows' level propagated to the mean, app.franka.estimates.rest_noise_of_mean). There is no
true model of a real arm: the oracle uses the Panda MJCF, the cone of mu 0.5 and +-5 mm.
Per touch: ``|tau|`` and its margin in noise norms (analyze's default onset: 5 noise norms
of its default 0.05 N m, 0.66 N m), the residual angle asin(sqrt(res / |tau|^2)) the true
link's best force leaves (deg), the links whose best force explains the torque at least as
well as the true link's, within the noise (res <= res_true + sigma^2 chi2_2(0.95): the
estimator's rival test), and the oracle's best link.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.stats import chi2, ncx2

from app.franka.estimates import candidate_links, link_of
from app.franka.oracle import link_fits
from estimator import ContactEstimator, RobotModel
from testsupport.stress_truth import REAL_BIAS, ROBOTS, Truth, geoms_by_link

from .real_torques import SETTINGS

ANALYZE_ONSET = 5.0 * 0.05 * math.sqrt(7)
"""[N m] analyze's default onset on the Panda (5 noise norms of 0.05 N m, 7 joints)."""


def stress_oracle(name: str, n: int, seed: int, setting: str) -> list[tuple]:
    """Per contact (link, oracle set, oracle best, estimator links, estimator best link)."""
    robot = RobotModel.from_mjcf(ROBOTS[name])
    truth = Truth(ROBOTS[name], robot, min_link=1)
    geoms = geoms_by_link(truth)
    rng = np.random.default_rng([seed, 20])
    rows = []
    for _ in range(n):
        c = truth.case("real", rng)
        nv = len(c.tau)
        thr = c.sigma**2 * ncx2.ppf(0.95, nv, nv * REAL_BIAS**2 / c.sigma**2)
        fits = link_fits(truth.m, truth.d, geoms, c.q, c.tau)
        e = ContactEstimator(robot, noise_std=c.sigma, onset_sigmas=0.0,
                             **SETTINGS[setting]).estimate(c.q, c.tau)
        rows.append((c.link, fits.within(thr), fits.best(), candidate_links(robot, e),
                     link_of(e.body)))
    return rows


def _cells(rows: list[tuple]) -> list[str]:
    def pct(x):
        return f"{100 * np.mean(x):.0f}" if len(x) else "-"

    link = [r[0] for r in rows]
    o_set, o_best, e_set, e_best = ([r[i] for r in rows] for i in (1, 2, 3, 4))
    return [str(len(rows)),
            pct([k in s for k, s in zip(link, o_set, strict=True)]),
            f"{np.mean([len(s) for s in o_set]):.2f}", pct([len(s) <= 2 for s in o_set]),
            pct([s == (k,) for k, s in zip(link, o_set, strict=True)]),
            pct([k == b for k, b in zip(link, o_best, strict=True)]),
            pct([k in s for k, s in zip(link, e_set, strict=True)]),
            f"{np.mean([len(s) for s in e_set]):.2f}", pct([len(s) <= 2 for s in e_set]),
            pct([k == b for k, b in zip(link, e_best, strict=True)])]


def stress_table(name: str, rows: list[tuple], setting: str) -> None:
    print(f"\n## stress, {name}: oracle (true model) beside the estimator ({setting}), "
          f"{len(rows)} contacts")
    print("| link | n | oracle cov | oracle links | oracle <=2 | oracle only | oracle best | "
          "est cov | est links | est <=2 | est best |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    groups = [(str(k), [r for r in rows if r[0] == k]) for k in sorted({r[0] for r in rows})]
    groups += [("1-3", [r for r in rows if r[0] <= 3]), ("4-7", [r for r in rows if r[0] >= 4]),
               ("all", rows)]
    for label, rs in groups:
        if rs:
            print(f"| {label} | " + " | ".join(_cells(rs)) + " |", flush=True)


def touch_oracle(touch, truth: Truth, geoms: dict) -> dict:
    """The oracle's figures for one Franka touch (see the module docstring)."""
    from app.franka.estimates import rest_noise_of_mean

    tau = np.asarray(touch.delta_tau_mean, dtype=float)
    sigma = rest_noise_of_mean(touch)
    fits = link_fits(truth.m, truth.d, geoms, touch.q, tau)
    res_true = fits.residual[touch.link]
    rivals = fits.within(res_true + sigma**2 * chi2.ppf(0.95, 2))
    norm = float(np.linalg.norm(tau))
    angle = {k: math.degrees(math.asin(min(1.0, math.sqrt(max(r, 0.0)) / norm)))
             for k, r in fits.residual.items()}
    return {"tau": norm, "sigma": sigma, "margin": norm / (sigma * math.sqrt(len(tau))),
            "angle_true": angle[touch.link], "rivals": rivals, "best": fits.best(),
            "angle_best": angle[fits.best()]}


def franka_table() -> None:
    from app.franka.data import load_touches

    robot = RobotModel.from_mjcf(ROBOTS["panda"])
    truth = Truth(ROBOTS["panda"], robot, min_link=1)
    geoms = geoms_by_link(truth)
    print(f"\n## franka: the oracle per touch (Panda MJCF, cone mu 0.5, +-5 mm; analyze's "
          f"default onset {ANALYZE_ONSET:.2f} N m)")
    print("| touch | link | abs tau N m | margin | true link's angle deg | links as good "
          "| oracle best (deg) |")
    print("|---|---|---|---|---|---|---|")
    for t in load_touches():
        o = touch_oracle(t, truth, geoms)
        print(f"| {t.source_file.rsplit('/', 1)[-1]} | {t.link} | {o['tau']:.2f} | "
              f"{o['margin']:.0f} | {o['angle_true']:.1f} | "
              f"{' '.join(map(str, o['rivals']))} | {o['best']} ({o['angle_best']:.1f}) |",
              flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="stress contacts per robot (default 100)")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--part", choices=("all", "stress", "franka"), default="all")
    ap.add_argument("--setting", default="cone", choices=list(SETTINGS))
    args = ap.parse_args(argv)
    if args.part in ("all", "stress"):
        for name in args.robots:
            stress_table(name, stress_oracle(name, args.n, args.seed, args.setting),
                         args.setting)
    if args.part in ("all", "franka"):
        franka_table()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
