"""Candidate estimator settings for real torques, side by side (prints figures, asserts nothing).

    python -m benchmarks.real_torques                 # stress mix (all links) and Franka touches
    python -m benchmarks.real_torques --n 300 --part stress

Settings (fixed before any run; ``model_error`` in degrees): ``normal`` (today's default),
``normal+2``, ``normal+4`` (the normal model with that ``model_error``; 4 deg is the Panda's
level by the stress bench's rule, assets/panda/README.md), ``cone`` and ``cone+0.5``,
``cone+1``, ``cone+2`` (``force_model="cone"``, friction 0.5, with that ``model_error``);
every other option its default (``noise_from_residual`` on).

**stress**: the "real" mix of testsupport/stress_truth.py over *every moving link* (not links
4-7): a push of 10-30 N tilted within the cone of mu 0.5, the shell +-5 mm off the modelled
radius, a bias of 0.03 N m per joint, 30 dB noise (the estimator told that sigma), detection
off. Per setting and robot, % of contacts: ``link`` the true link among the answer's links
(app.franka.estimates.candidate_links: best, candidates, interval, valleys, a coaxial pair);
``links`` links per answer (mean); ``<=2`` answers naming at most two links; ``best`` the
best's link is the true one; ``ident`` answers the estimator does not call a flat valley
(no "valley" reason: enough joints respond to tell where along the arm), ``links id`` and
``best id`` over those; link, links and best for the contacts on links 4-7, and ``link``
for links 1-3.

**franka**: the 21 bundled Franka touches, each as a log (its rest rows, then its touch rows),
through ``app.analyze.analyze_log`` with analyze's defaults (``AnalysisOptions(robot="panda")``:
automatic tare, noise 0.05 N m, min_torque 0.5 N m, ``update()`` on every sample), only the
estimator's options replaced by the setting's. Per setting: ``det`` touches with a detected
contact; on links 4-7 ``best`` touches whose most frequent best link is the true one,
``inset`` the true link among the per-sample reported links (candidate_links) over all
detected samples, ``links`` reported links per detected sample (mean); on links 1-3
``true|flag`` touches whose most frequent best link is the true one or whose detected samples
are mostly flagged (ambiguous, or any reason); ``s`` the wall seconds of the 21 analyses.

**Choosing the default** (issue 20, wave 3; rule and candidates fixed before their run):
candidates ``normal``, ``normal+1``, ``normal+2``, ``cone``, ``cone+1``, ``cone0.3``,
``cone0.3+1`` (``cone0.3``: friction 0.3), run as ``python -m benchmarks.real_torques --n 300
--seed 2 --settings normal normal+1 normal+2 cone cone+1 cone0.3 cone0.3+1``.

1. Eligible: the true link covered (``link``) >= 95 % on both robots' stress mix (all links),
   and on the Franka touches no fewer detected touches and no lower ``true or flagged 1-3``
   than ``normal``.
2. Among the eligible, the fewest links per answer (``links``, mean of the two robots); within
   0.1 link, the higher Franka ``inset 4-7``, then the higher stress ``best`` (mean).
3. None eligible: the highest coverage on the worse robot.
4. Speed gate for ``analyze`` (long logs, ``update()`` on every sample): a setting whose 21
   Franka analyses take more than 5x ``normal``'s in the same run is not made analyze's
   default; the best setting by 1-3 that passes the gate is, and the other one is one flag
   away (README says which and why).
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from app.analyze import AnalysisOptions, analyze_log
from app.analyze.franka import franka_logs
from app.franka.estimates import candidate_links, link_of
from estimator import ContactEstimator, RobotModel
from testsupport.stress_truth import ROBOTS, Truth

SETTINGS = {
    "normal": {},
    "normal+2": {"model_error": math.radians(2.0)},
    "normal+4": {"model_error": math.radians(4.0)},
    "cone": {"force_model": "cone"},
    "cone+0.5": {"force_model": "cone", "model_error": math.radians(0.5)},
    "cone+1": {"force_model": "cone", "model_error": math.radians(1.0)},
    "cone+2": {"force_model": "cone", "model_error": math.radians(2.0)},
    # wave 3 candidates (issue 20), fixed before their run: the rule is in the module
    # docstring ("choosing the default")
    "normal+1": {"model_error": math.radians(1.0)},
    "cone0.3": {"force_model": "cone", "friction": 0.3},
    "cone0.3+1": {"force_model": "cone", "friction": 0.3, "model_error": math.radians(1.0)},
}


def stress_rows(name: str, n: int, seed: int, settings: dict) -> None:
    """The stress mix over every moving link of one robot, each setting on the same cases."""
    robot = RobotModel.from_mjcf(ROBOTS[name])
    truth = Truth(ROBOTS[name], robot, min_link=1)
    rng = np.random.default_rng([seed, 20])
    cases = [truth.case("real", rng) for _ in range(n)]
    low = sum(c.link <= 3 for c in cases)
    print(f"\n## stress, {name}: {n} 'real' contacts on every moving link ({low} on links 1-3)")
    print("| setting | link | links | <=2 | best | ident | links id | best id | link 4-7 | "
          "links 4-7 | best 4-7 | link 1-3 | ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for sname, opts in settings.items():
        rows, ms = [], []
        for c in cases:
            est = ContactEstimator(robot, noise_std=c.sigma, onset_sigmas=0.0, **opts)
            t0 = time.perf_counter()
            e = est.estimate(c.q, c.tau)
            ms.append(1e3 * (time.perf_counter() - t0))
            links = candidate_links(robot, e)
            valley = any(x.code == "valley" for x in e.reasons)
            rows.append((c.link, c.link in links, len(links), link_of(e.body) == c.link,
                         not valley))
        r = np.array(rows, dtype=float)
        hi, lo, ok = r[:, 0] >= 4, r[:, 0] <= 3, r[:, 4] > 0

        def pct(x):
            return f"{100 * np.mean(x):.0f}" if len(x) else "-"

        print(f"| {sname} | {pct(r[:, 1])} | {r[:, 2].mean():.2f} | {pct(r[:, 2] <= 2)} | "
              f"{pct(r[:, 3])} | {pct(ok)} | {r[ok, 2].mean():.2f} | {pct(r[ok, 3])} | "
              f"{pct(r[hi, 1])} | {r[hi, 2].mean():.2f} | {pct(r[hi, 3])} | "
              f"{pct(r[lo, 1])} | {np.median(ms):.1f} |", flush=True)


_SEEN: list = []  # (estimate or None) of every update() of the analysis running now


class _RecordingEstimator(ContactEstimator):
    """A ContactEstimator that keeps every update()'s estimate in _SEEN."""

    def update(self, q, tau_ext):
        e = super().update(q, tau_ext)
        _SEEN.append(e)
        return e


@dataclass(frozen=True)
class _Options(AnalysisOptions):
    """analyze's options with the estimator's replaced by a setting's (``extra``)."""

    extra: tuple = ()

    def estimator(self, robot: RobotModel) -> ContactEstimator:
        kw = dict(noise_std=self.noise_std, min_torque=self.min_torque, method=self.method,
                  force_model=self.force_model, onset_sigmas=self.onset_sigmas)
        kw.update(dict(self.extra))
        return _RecordingEstimator(robot, **kw)


def franka_rows(settings: dict) -> None:
    """The Franka touches through analyze_log, per setting."""
    logs = franka_logs()
    print(f"\n## franka: {len(logs)} touches through analyze_log (defaults, robot panda)")
    print("| setting | det | best 4-7 | inset 4-7 | links 4-7 | true or flagged 1-3 | "
          "s | misses |")
    print("|---|---|---|---|---|---|---|---|")
    for sname, opts in settings.items():
        det, best_hi, n_hi, inset, nlinks, tf_lo, n_lo, misses = 0, 0, 0, [], [], 0, 0, []
        t0 = time.perf_counter()
        for lg in logs:
            _SEEN.clear()
            res = analyze_log(lg.source, _Options(robot="panda", extra=tuple(opts.items())))
            robot = RobotModel.from_mjcf(ROBOTS["panda"])
            seen = [e for e in _SEEN if e is not None]
            det += bool(res.contacts)
            counts = Counter(link_of(e.body) for e in seen)
            best = counts.most_common(1)[0][0] if counts else None
            sets = [candidate_links(robot, e) for e in seen]
            flagged = sum(bool(e.ambiguous or e.reasons) for e in seen)
            if lg.link >= 4:
                n_hi += 1
                best_hi += best == lg.link
                inset += [lg.link in s for s in sets]
                nlinks += [len(s) for s in sets]
                ok = best == lg.link
            else:
                n_lo += 1
                ok = bool(seen) and (best == lg.link or flagged >= 0.5 * len(seen))
                tf_lo += ok
            if not ok or not res.contacts:
                misses.append(f"{lg.source.name}(link {lg.link}: best {best}, "
                              f"{len(seen)} samples)")
        print(f"| {sname} | {det}/{len(logs)} | {100 * best_hi / max(n_hi, 1):.0f} | "
              f"{100 * np.mean(inset):.0f} | {np.mean(nlinks):.2f} | "
              f"{100 * tf_lo / max(n_lo, 1):.0f} | {time.perf_counter() - t0:.0f} | "
              f"{'; '.join(misses)} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200, help="stress contacts per robot (default 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--part", choices=("all", "stress", "franka"), default="all")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    args = ap.parse_args(argv)
    settings = {k: SETTINGS[k] for k in args.settings}
    if args.part in ("all", "stress"):
        for name in args.robots:
            stress_rows(name, args.n, args.seed, settings)
    if args.part in ("all", "franka"):
        franka_rows(settings)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
