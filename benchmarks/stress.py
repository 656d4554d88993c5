"""Stress bench: what a real arm adds to the torques, and how honest the answer stays.

    python -m benchmarks.stress                 # lwr7 and panda, 60 contacts a row (~2 min)
    python -m benchmarks.stress --n 300 --n-cone 0   # tighter, without the cone column
    python -m benchmarks.stress --robots panda

Truth is MuJoCo alone (mj_applyFT on a copy of the robot's MJCF). Each contact is a push of
10-30 N on a random point of a cylinder of links 4-7 (chosen in proportion to length) at a
random pose (80 % of the joint ranges), with one perturbation at a time and all together:

* ``cone``: the force leans off the inward normal, uniformly (by area) within a friction cone
  of mu = 0.5;
* ``bias``: a torque offset left after taring, 0.01-0.05 N m per joint, random sign;
* ``model``: the truth's arm differs from the estimator's model: each body offset longer or
  shorter by up to 2 mm, the cylinder radius off by up to 5 mm, and the force applied at a
  point up to 3 mm off that shell;
* ``patch``: the force spread over 9 points of a disc of 2-3 cm diameter on the surface,
  each along its own normal;
* ``noise20``, ``noise40``: white sensor noise at 20 / 40 dB (sigma = rms(tau) / 10^(dB/20));
* ``all``: cone + bias + model + patch + 40 dB noise; ``all20``: the same at 20 dB;
* ``two``: a second normal push of 10-30 N on links 4-7, 5 cm or more away, and 40 dB
  noise (the metrics judge the first push; its link counts when any contact names it).

The estimator is told the sensor noise (``noise_std`` = sigma where noise is added, else 0),
nothing else; detection is off (``onset_sigmas=0``: every contact is one). Settings, side by
side: ``default`` (today's defaults), ``tol`` (the normal model with ``model_error``, the
tolerance that carries model error) and ``cone`` (``force_model="cone"`` with the same
``model_error``); on the ``two`` and ``noise40`` rows also ``max2`` (``max_contacts=2``).

``model_error`` is chosen by a rule, on contacts of a separate seed (never on the Franka
touches): the smallest angle at which the true link is among the answer's links on 95 % of
that seed's ``all`` contacts (normal model). Each robot's level is printed first and
documented in its assets README. The cone column is that model as it is today (its own
defaults: the residual-implied noise level, no ``model_error``).

Metrics (links 4-7, % of contacts): ``link`` the true link among the answer's links (best,
candidates, noise interval, valleys: app.franka.report.candidate_links); ``best2``/``cand2``/
``any2`` the true axis point within 2 cm of the best, of the best or a candidate, of any of
those or the interval or a valley; ``links`` links per answer (mean); ``cm`` backbone covered
by the interval and the valleys (mean, cm); ``bestlink`` the best's link is the true one;
``loc`` median distance best - true axis point (mm); ``dir`` median angle between estimated
and true force (deg); ``ms`` median time of one ``estimate()``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from app.franka.report import candidate_links, link_of
from estimator import ContactEstimator, RobotModel
from testsupport.stress_truth import ROBOTS, Case, Truth

PERTURBATIONS = ("none", "cone", "bias", "model", "patch", "noise20", "noise40", "all", "all20",
                 "two")
NEAR = 0.02  # [m] "within 2 cm"
TARGET = 0.95  # link coverage the model_error rule asks for on the calibration seed


def model_error_level(robot: RobotModel, truth: Truth, n: int, seed: int,
                      target: float = TARGET) -> float:
    """[rad] The rule: the smallest ``model_error`` (bisection to 0.05 deg in [0, 30 deg])
    at which the true link is among the answer's links on ``target`` of n ``all`` contacts
    of a calibration seed (normal model; coverage grows with the tolerance)."""
    rng = np.random.default_rng(seed)
    cases = [truth.case("all", rng) for _ in range(n)]

    def coverage(kappa: float) -> float:
        return float(np.mean([evaluate(robot, c, {"model_error": kappa})["link"]
                              for c in cases]))

    if coverage(0.0) >= target:
        return 0.0
    lo, hi = 0.0, np.radians(30.0)
    while hi - lo > np.radians(0.05):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if coverage(mid) >= target else (mid, hi)
    return hi


def evaluate(robot: RobotModel, case: Case, opts: dict) -> dict:
    """One estimate and its figures against the truth."""
    est = ContactEstimator(robot, noise_std=case.sigma, onset_sigmas=0.0, **opts)
    t0 = time.perf_counter()
    e = est.estimate(case.q, case.tau)
    dt = time.perf_counter() - t0
    L = robot.total_length
    # Every contact's link counts (max_contacts=2: the second contact is no candidate).
    links = tuple(sorted(set(candidate_links(robot, e)) | {link_of(c.body) for c in e.contacts}))
    # Two contacts: the one nearest the judged push stands for the best.
    near = min(e.contacts, key=lambda c: float(np.linalg.norm(c.point - case.axis_point)))
    d_best = float(np.linalg.norm(near.point - case.axis_point))
    d_cand = min([d_best] + [float(np.linalg.norm(c.point - case.axis_point))
                             for c in e.candidates])
    spans = [e.interval, *e.valleys]
    d_span = min(max(lo - case.s, case.s - hi, 0.0) * L for lo, hi in spans)
    covered = sum((hi - lo) for lo, hi in _union(spans)) * L
    cosang = near.force @ case.force / (np.linalg.norm(near.force) * np.linalg.norm(case.force))
    return dict(
        link=case.link in links, best2=d_best <= NEAR, cand2=d_cand <= NEAR,
        any2=min(d_cand, d_span) <= NEAR, links=len(links), cm=100 * covered,
        bestlink=link_of(near.body) == case.link, loc=1000 * d_best,
        dir=float(np.degrees(np.arccos(np.clip(cosang, -1, 1)))), ms=1000 * dt,
    )


def _union(spans):
    out: list[list[float]] = []
    for lo, hi in sorted(spans):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return out


COLUMNS = ("link", "best2", "cand2", "any2", "links", "cm", "bestlink", "loc", "dir", "ms")
SHARES = ("link", "best2", "cand2", "any2", "bestlink")
MEDIANS = ("loc", "dir", "ms")


def summarize(rows: list[dict]) -> list[str]:
    out = []
    for c in COLUMNS:
        x = np.array([r[c] for r in rows], dtype=float)
        if c in SHARES:
            out.append(f"{100 * x.mean():.0f}")
        elif c in MEDIANS:
            out.append(f"{np.median(x):.1f}" if c != "ms" else f"{np.median(x):.2f}")
        else:
            out.append(f"{x.mean():.1f}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=60, help="contacts per perturbation (default 60)")
    ap.add_argument("--n-calib", type=int, default=400,
                    help="contacts of the calibration seed for model_error (default 400)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the evaluation contacts")
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--perturbations", nargs="+", default=list(PERTURBATIONS),
                    choices=list(PERTURBATIONS))
    ap.add_argument("--n-cone", type=int, default=15,
                    help="of those, how many the (slow) cone model runs on (default 15; 0: none)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    for name in args.robots:
        robot = RobotModel.from_mjcf(ROBOTS[name])
        truth = Truth(ROBOTS[name], robot)
        kappa = model_error_level(robot, truth, args.n_calib, args.seed + 1000)
        print(f"\n## {name}: model_error = {np.degrees(kappa):.2f} deg ({kappa:.4f} rad): "
              f"{100 * TARGET:.0f} % link coverage on {args.n_calib} 'all' contacts of seed "
              f"{args.seed + 1000}")
        settings = {"default": {}, "tol": {"model_error": kappa}}
        if args.n_cone > 0:
            settings["cone"] = {"force_model": "cone"}
        head = ["perturbation", "setting", *COLUMNS]
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for k, pert in enumerate(args.perturbations):
            rng = np.random.default_rng([args.seed, k])
            cases = [truth.case(pert, rng) for _ in range(args.n)]
            rows_settings = dict(settings)
            if pert in ("two", "noise40"):  # the two-contact estimator, on one and on two
                rows_settings["max2"] = {"max_contacts": 2}
            for sname, opts in rows_settings.items():
                use = cases[: args.n_cone] if sname == "cone" else cases
                rows = [evaluate(robot, c, opts) for c in use]
                print("| " + " | ".join([pert, sname, *summarize(rows)]) + " |", flush=True)
    print(f"\nlinks 4-7; {args.n} contacts per row ({min(args.n_cone, args.n)} for cone, the "
          f"first of the same); {time.perf_counter() - t_start:.0f} s in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
