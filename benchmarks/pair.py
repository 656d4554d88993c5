"""Two contacts at once: the two-contact estimator against MuJoCo truth and an independent scan.

    python -m benchmarks.pair                 # lwr7 and panda, 100 cases a row (~3-5 min)
    python -m benchmarks.pair --n 40 --robots panda

Truth is MuJoCo alone (testsupport.pair_truth: two mj_applyFT forces). A *double* is two
pushes of 10-30 N along the inward normal at random points of the cylinders of the moving
links (each cylinder chosen in proportion to its length), 5 cm or more apart, at a random
pose (80 % of the joint ranges); a *single* is one such push. Rows:

* ``noise-free doubles``: an independent scan (PairTruth, MuJoCo Jacobians and scipy
  only) says which ones one force explains exactly (relative residual <= 1e-6; then one
  contact is the parsimonious answer, and the estimator should give it), and which of the
  others have an exact rival pair 2 cm or more from the truth, with forces of at most
  300 N (every pair of a 5 mm axis grid by SVD least squares, grid minima polished).
  ``flagged``: of the doubles with an exact pair (a rival or the truth itself) 2.5 cm or
  more from the estimate's pair (the estimator's 2 cm plus 5 mm, as tests/test_rivals.py),
  the share the estimate calls ambiguous (target 100 %); ``5 mm``: of those without a
  rival, the share whose two estimated points are both within 5 mm of the true axis points
  (target >= 95 %); the misses are checked by MuJoCo alone (PairTruth.residual_at): an
  estimate at another exact pair under 2 cm from the truth is counted apart;
  ``ms``: median / p95 of the global estimates that gave two contacts, wall clock and this
  process's CPU time (the machine may be shared) (target <= 20 ms).
* ``40 dB``: white noise sigma = rms(tau) / 100, told to the estimator (``noise_std``).
  ``right``: singles estimated as one contact, doubles as two (target >= 95 % each). Only
  singles that make a torque count (a push on the LWR's first link makes none). Only
  doubles where each contact makes at least 20 % of |tau| count (a push on a link where
  no joint responds is no second contact); the count of those left out is printed. Of
  those, the share one force explains within the noise (the independent scan's best
  one-force residual r1 on the noise-free torques, (r1 / sigma)^2 below the one-contact
  test's chi-square quantile): two contacts cannot be told from one there, by design; the
  target applies to the others.
* Side by side, on the same double torques: the one-contact estimator (today's default,
  ``max_contacts=1``): its best point within 5 mm of either true point, and how often its
  fit test says one force cannot explain the torques (``model_rejected``, 40 dB).
* ``single path``: median ms of ``estimate()`` with ``max_contacts=1`` on the singles
  (compare with ``python -m benchmarks.estimator`` on the main branch).

``--base TREE`` instead runs two trees side by side (benchmarks.pair_side: a subprocess
each, ABBA-interleaved, the same jobs): ``--n`` noise-free doubles and ``--n`` 40 dB doubles
per robot (the rows' own doubles, the same seed), the two-contact estimate of each timed
in both trees, and the answers compared (every discrete field equal, floats within 1e-9).
Prints median / p95 [ms] of wall clock, thread CPU and process CPU over the estimates that
gave two contacts in both trees, base / new, and the count of different answers::

    python -m benchmarks.pair --base /work/wt-base --n 40

The contact particle filter peer's published figures are printed beside them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from estimator import ContactEstimator, RobotModel
from testsupport.pair_truth import PairTruth, pair_distance
from testsupport.stress_truth import ROBOTS

PEER = ("contact particle filter (peer, 7-DOF arm, two contacts): 8.7-9.6 s an update, "
        "37-90 mm error")
SEPARATION = 0.05  # [m] true contacts at least this far apart
FAR = 0.025  # [m] an exact pair this far from the estimate must be flagged (2 cm + 5 mm)
SHARE = 0.2  # a double counts at 40 dB when each contact makes this share of |tau|
CHI2_4_999 = 18.4668  # chi-square quantile, 4 dof (nv - 3), 1 - 1e-3 (split_significance)


def _push(truth: PairTruth, q, rng):
    L = np.array([2 * truth.m.geom_size[g][1] for g in truth.cyl])
    g = int(rng.choice(truth.cyl, p=L / L.sum()))
    return truth.contact(q, g, rng.uniform(0.05, 0.95), rng.uniform(-np.pi, np.pi),
                         rng.uniform(10.0, 30.0))


def double(truth: PairTruth, rng):
    """(q, two TrueContacts) 5 cm or more apart that make some torque."""
    q = truth.random_q(rng)
    while True:
        cs = [_push(truth, q, rng), _push(truth, q, rng)]
        if (np.linalg.norm(cs[0].axis_point - cs[1].axis_point) >= SEPARATION
                and np.linalg.norm(truth.torques(q, cs)) > 1e-6):
            return q, cs


def _noisy(tau, rng, snr_db=40.0):
    sigma = float(np.sqrt(np.mean(tau**2))) / 10 ** (snr_db / 20)
    return tau + rng.normal(0.0, sigma, tau.shape), sigma


def noise_free(robot, truth, n, rng) -> dict:
    est2 = ContactEstimator(robot, max_contacts=2)
    est1 = ContactEstimator(robot)
    rows = []
    for _ in range(n):
        q, cs = double(truth, rng)
        tau = truth.torques(q, cs)
        T = np.array([c.axis_point for c in cs])
        t0, c0 = time.perf_counter(), time.process_time()
        e = est2.estimate(q, tau)
        ms, cpu = 1e3 * (time.perf_counter() - t0), 1e3 * (time.process_time() - c0)
        one_ok = truth.one_explains(q, tau)
        exact = [p for p, _ in truth.exact_pairs(q, tau)] if not one_ok else []
        rival = any(pair_distance(p, T) >= 0.02 for p in exact)
        P = np.array([c.point for c in e.contacts])
        err = pair_distance(P, T) if len(P) == 2 else np.inf
        # Must be flagged: an exact explanation (the truth included) FAR from the estimate.
        must = len(P) == 2 and any(pair_distance(p, P) >= FAR for p in [*exact, T])
        e1 = est1.estimate(q, tau)
        one = min(np.linalg.norm(e1.point - t) for t in T)
        other = (len(P) == 2 and 0.005 < err < 0.02
                 and truth.residual_at(q, tau, P) < 1e-9)  # another exact pair, under 2 cm
        rows.append((one_ok, rival, e.ambiguous, err, ms, one, len(e.contacts), must, cpu,
                     other))
    r = np.array(rows, dtype=float)
    one_ok, riv, must = r[:, 0] > 0, r[:, 1] > 0, r[:, 7] > 0
    clear = ~one_ok & ~riv
    two = r[:, 6] == 2
    return {"n": n, "one": one_ok.mean(), "one_chosen": (~two[one_ok]).mean(),
            "rivals": riv.mean(), "must": must.mean(),
            "flagged": r[must, 2].mean() if must.any() else np.nan,
            "n_clear": int(clear.sum()),
            "5mm": (r[clear, 3] <= 0.005).mean() if clear.any() else np.nan,
            "other": int((r[clear, 9] > 0).sum()),
            "ms": np.median(r[two, 4]), "p95": np.percentile(r[two, 4], 95),
            "cpu": np.median(r[two, 8]), "cpu95": np.percentile(r[two, 8], 95),
            "one_5mm": (r[:, 5] <= 0.005).mean()}


def at_40db(robot, truth, n, rng) -> dict:
    right1, right2, rejected1, skipped, ms1, within = [], [], [], 0, [], []
    while len(right1) < n:
        q = truth.random_q(rng)
        c = _push(truth, q, rng)
        if np.linalg.norm(c.tau) < 1e-6:  # a push no joint feels (the base link)
            continue
        tau, sigma = _noisy(c.tau, rng)
        e = ContactEstimator(robot, noise_std=sigma, max_contacts=2).estimate(q, tau)
        right1.append(e is not None and len(e.contacts) == 1)
        one = ContactEstimator(robot, noise_std=sigma)
        t0 = time.perf_counter()
        one.estimate(q, tau)
        ms1.append(1e3 * (time.perf_counter() - t0))
    while len(right2) < n:
        q, cs = double(truth, rng)
        tau0 = truth.torques(q, cs)
        if min(np.linalg.norm(c.tau) for c in cs) < SHARE * np.linalg.norm(tau0):
            skipped += 1
            continue
        tau, sigma = _noisy(tau0, rng)
        e = ContactEstimator(robot, noise_std=sigma, max_contacts=2).estimate(q, tau)
        right2.append(e is not None and len(e.contacts) == 2)
        # One force explains it within the noise: its best noise-free residual passes the
        # one-contact test at that noise (independent scan).
        r1 = truth.single_residual(q, tau0) * np.linalg.norm(tau0)
        within.append((r1 / sigma) ** 2 < CHI2_4_999)
        e1 = ContactEstimator(robot, noise_std=sigma).estimate(q, tau)
        rejected1.append(e1 is not None and "model_rejected" in e1.codes)
    within, right2 = np.array(within), np.array(right2)
    return {"single_right": np.mean(right1), "double_right": np.mean(right2),
            "within": within.mean(), "n_sep": int((~within).sum()),
            "sep_right": right2[~within].mean() if (~within).any() else np.nan,
            "skipped": skipped, "one_rejects": np.mean(rejected1), "ms1": np.median(ms1)}


def _jobs(name: str, truth: PairTruth, n: int, rng) -> list:
    """[(kind, job)]: n noise-free and n 40 dB doubles as pair_side jobs."""
    path = str(Path(ROBOTS[name]).resolve())
    jobs = []
    for kind in ("clean", "40 dB"):
        for _ in range(n):
            q, cs = double(truth, rng)
            tau, sigma = truth.torques(q, cs), 0.0
            if kind != "clean":
                tau, sigma = _noisy(tau, rng)
            jobs.append((kind, [path, q.tolist(), tau.tolist(), sigma]))
    return jobs


def _cost_points(a: dict):
    """(cost, points (n, 3)) of a pair_side answer (each contact's floats: s, point, force,
    cost, ...)."""
    per = len(a["floats"]) // a["n"]
    f = np.array(a["floats"]).reshape(a["n"], per)
    return float(f[0, 7]), f[:, 1:4]


def _tally(res: list, diff: list) -> str:
    """What the different answers ``diff`` [(job, why)] of ``res`` [(base, new)] are: a
    count of contacts or an ambiguity kind changed, and of the others (the same count and
    kinds) how many have a cost above base's by more than 1e-9 (a better minimum missed)
    or below it, and how far the estimates' points moved (pair distance, the larger of
    the two point distances; those that moved by FAR or more: how many both trees flag
    as ambiguous, a rival pair or a valley)."""
    changed, worse, better, moved, far_flagged = 0, 0, 0, [], 0
    for i, _ in diff:
        a, b = res[i][0]["a"], res[i][1]["a"]
        if a["n"] != b["n"] or a["kinds"] != b["kinds"] or a["n"] == 0:
            changed += 1
            continue
        (ca, pa), (cb, pb) = _cost_points(a), _cost_points(b)
        worse += cb > ca + 1e-9
        better += cb < ca - 1e-9
        d = pair_distance(pa, pb) if a["n"] == 2 else float(np.linalg.norm(pa - pb))
        moved.append(float(d))
        far_flagged += d >= FAR and a["kinds"][-1] in ("rival", "valley")
    far = f"{1e3 * max(moved):.3g}" if moved else "-"
    n_far = sum(d >= FAR for d in moved)
    return (f"{changed} with another contact count or ambiguity kind; of the other "
            f"{len(diff) - changed}: cost higher by > 1e-9 {worse}, lower {better}; the "
            f"points moved by at most {far} mm, {n_far} by {1e3 * FAR:.0f} mm or more "
            f"({far_flagged} of them flagged, a rival pair or a valley, in both trees)")


def compare(args) -> int:
    """--base: the two trees' two-contact estimates side by side (module doc)."""
    from benchmarks import pair_side

    new = Path(__file__).resolve().parent.parent
    print(f"base {args.base.resolve()}  vs  new {new}: two-contact estimate() (max_contacts=2, "
          f"default options), {args.n} noise-free and {args.n} 40 dB doubles per robot, "
          f"ABBA-interleaved")
    for name in args.robots:
        jobs = _jobs(name, PairTruth(ROBOTS[name]), args.n, np.random.default_rng(args.seed))
        t0 = time.perf_counter()
        res = pair_side.side_by_side(args.base, new, [j for _, j in jobs])
        diff = [(i, d) for i, (b, w) in enumerate(res)
                if (d := pair_side.differences(b["a"], w["a"]))]
        both = [(b, w) for b, w in res if b["a"]["n"] == 2 and w["a"]["n"] == 2]
        print(f"\n{name}: {len(both)} of {len(res)} estimates two contacts in both trees; "
              f"{len(res) - len(diff)} answers the same, {len(diff)} different "
              f"({time.perf_counter() - t0:.0f} s)")
        for i, d in diff[:10]:
            print(f"  job {i} ({jobs[i][0]}): {d}")
        if diff:
            print(f"{name}: the different answers, new against base: {_tally(res, diff)}")
        for clock, col in (("wall", 0), ("thread CPU", 1), ("process CPU", 2)):
            tb = 1e3 * np.array([b["t"][col] for b, _ in both])
            tn = 1e3 * np.array([w["t"][col] for _, w in both])
            if len(tb):
                mb, pb, mn, pn = (np.median(tb), np.percentile(tb, 95), np.median(tn),
                                  np.percentile(tn, 95))
                print(f"{name}: {clock:11s} [ms] median / p95: base {mb:6.1f} / {pb:6.1f}, "
                      f"new {mn:6.1f} / {pn:6.1f}; base/new {mb / mn:4.2f}x / {pb / pn:4.2f}x")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="cases per row and robot")
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS),
                    help="robots to run")
    ap.add_argument("--seed", type=int, default=0, help="random seed")
    ap.add_argument("--base", type=Path, default=None,
                    help="a tree to run side by side with this one (timing and answers)")
    args = ap.parse_args(argv)
    if args.base is not None:
        return compare(args)
    print(PEER)
    for name in args.robots:
        robot, truth = RobotModel.from_mjcf(ROBOTS[name]), PairTruth(ROBOTS[name])
        rng = np.random.default_rng(args.seed)
        a = noise_free(robot, truth, args.n, rng)
        b = at_40db(robot, truth, args.n, rng)
        print(f"\n{name}: noise-free doubles (n={a['n']}): one contact explains them exactly "
              f"in {100 * a['one']:.0f} % (one chosen in {100 * a['one_chosen']:.0f} % of those); "
              f"an exact rival pair >= 2 cm from the truth in {100 * a['rivals']:.0f} %; an exact "
              f"pair >= {100 * FAR:.1f} cm from the estimate in {100 * a['must']:.0f} %, flagged "
              f"{100 * a['flagged']:.0f} % of those (target 100 %); neither (n={a['n_clear']}): "
              f"both points within 5 mm {100 * a['5mm']:.0f} % (target >= 95 %; of the misses, "
              f"{a['other']} at another exact pair under 2 cm from the truth); "
              f"two-contact estimates {a['ms']:.1f} ms median, {a['p95']:.1f} ms p95 wall, "
              f"{a['cpu']:.1f} / {a['cpu95']:.1f} ms CPU (target <= 20 ms)")
        print(f"{name}: one-contact estimator on the same torques: best within 5 mm of a true "
              f"point {100 * a['one_5mm']:.0f} %")
        print(f"{name}: 40 dB (n={args.n} each): singles as one {100 * b['single_right']:.0f} %, "
              f"doubles as two {100 * b['double_right']:.0f} % ({b['skipped']} doubles with a "
              f"contact under {100 * SHARE:.0f} % of |tau| left out); one force explains "
              f"{100 * b['within']:.0f} % of the doubles within the noise; of the others "
              f"(n={b['n_sep']}) as two {100 * b['sep_right']:.0f} % (target >= 95 %); "
              f"one-contact estimator: model_rejected on {100 * b['one_rejects']:.0f} % of "
              f"the doubles")
        print(f"{name}: single path (max_contacts=1, 40 dB singles): {b['ms1']:.2f} ms median")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
