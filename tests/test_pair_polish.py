"""The two-contact search's batching (estimator.pairfit, estimator.pair): a seed's polish is
the same, bit for bit, whichever seeds share its batch, and the continuations across a
segment end, run in the seeds' batch as each seed ends, are what the two-pass search (all
seeds, then a second polish of the continuations of the 8 best) finds. The references here
are written out in the test (the two-pass search as it was before the batching), on MuJoCo
pushes (testsupport.pair_truth); exact equality is the claim (benchmarks.pair --base
compares whole answers the same way, with a 1e-9 float tolerance)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LWR7, PANDA
from estimator import ContactEstimator, RobotModel, pair, pairfit
from testsupport.pair_truth import PairTruth


def _cases(path, n, seed=0):
    """n (estimator, measurement) of two MuJoCo pushes 5 cm or more apart, random poses."""
    truth, est = PairTruth(path), ContactEstimator(RobotModel.from_mjcf(path), max_contacts=2)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = truth.random_q(rng)
        cs = [truth.contact(q, int(rng.choice(truth.cyl)), rng.uniform(0.1, 0.9),
                            rng.uniform(-np.pi, np.pi), rng.uniform(10.0, 30.0))
              for _ in range(2)]
        if np.linalg.norm(cs[0].axis_point - cs[1].axis_point) < 0.05:
            continue
        tau = truth.torques(q, cs)
        if np.linalg.norm(tau) > 1e-6:
            out.append((est, est.judge.measured(q, tau)))
    return out


def _seeds(est, meas):
    """The search's seeds: (segments (m, 2), s (m, 2), lo, hi)."""
    grid = est.judge.pair_grid
    C = pair.grid_landscape(est.robot, meas, grid, est.ambiguity_distance)
    idx = pair.seeds(C, grid, pair.N_SEEDS, pair.SEED_RADIUS * float(np.max(np.diff(grid.s))))
    k = grid.segment[idx]
    lo, hi = pairfit.segment_box(est.robot, k)
    return k, grid.s[idx], lo, hi


def _continuations(robot, k, s, lo, hi, cost):
    """The seeds of the second pass of the two-pass search (as estimator.pair had it)."""
    ks, ss = [], []
    at_end = (s <= lo + 1e-12) | (s >= hi - 1e-12)
    best = np.argsort(cost, kind="stable")[: pairfit.N_CONTINUE]
    for m, c in zip(*np.nonzero(at_end[best]), strict=True):
        m = best[m]
        step = -1 if s[m, c] <= lo[m, c] + 1e-12 else 1
        nk = int(k[m, c]) + step
        if 0 <= nk < len(robot.segments):
            kk, sn = k[m].copy(), s[m].copy()
            kk[c] = nk
            sn[c] = robot.s_bounds[nk + 1] if step < 0 else robot.s_bounds[nk]
            ks.append(kk)
            ss.append(sn)
    return np.array(ks, dtype=int).reshape(-1, 2), np.array(ss).reshape(-1, 2)


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_a_seed_polishes_the_same_alone_and_in_a_batch(path):
    for est, meas in _cases(path, 3):
        k, s0, lo, hi = _seeds(est, meas)
        s, cost, evals = pairfit.polish(est.robot, meas, k, s0, lo, hi)
        alone = [pairfit.polish(est.robot, meas, k[i : i + 1], s0[i : i + 1], lo[i : i + 1],
                                hi[i : i + 1]) for i in range(len(k))]
        assert np.array_equal(s, np.concatenate([a[0] for a in alone]))
        assert np.array_equal(cost, np.concatenate([a[1] for a in alone]))
        assert evals == sum(a[2] for a in alone)


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_the_continuations_in_the_batch_are_the_two_pass_search(path):
    went_on = 0
    for est, meas in _cases(path, 6, seed=1):
        robot = est.robot
        k, s0, lo, hi = _seeds(est, meas)
        s, cost, ev = pairfit.polish(robot, meas, k, s0, lo, hi)  # the first pass
        k2, s2 = _continuations(robot, k, s, lo, hi, cost)
        lo2, hi2 = pairfit.segment_box(robot, k2)
        s2, cost2, ev2 = pairfit.polish(robot, meas, k2, s2, lo2, hi2)  # the second
        rows = pairfit.polish_rows(robot, meas, k, s0, lo, hi, go_on=True)
        M = len(k)
        take = np.concatenate([np.arange(M), rows.continued(
            np.argsort(rows.cost()[:M], kind="stable")[: pairfit.N_CONTINUE])])
        assert np.array_equal(rows.k[take], np.concatenate([k, k2]))
        assert np.array_equal(rows.s[take], np.concatenate([s, s2]))
        assert np.array_equal(rows.cost()[take], np.concatenate([cost, cost2]))
        assert int(rows.evals[take].sum()) == ev + ev2
        went_on += len(k2)
    assert went_on > 0  # the cases do cross segment ends


def test_the_gram_blocks_are_the_full_product_s():
    rng = np.random.default_rng(3)
    for K in (116, 159, 400):  # lwr7's and the Panda's pair grids, and one cut in row blocks
        U = rng.normal(size=(K, 7, 2))
        flat = U.transpose(1, 2, 0).reshape(7, 2 * K)
        W = np.ascontiguousarray(flat.T) @ flat
        blocks = pair._gram_blocks(U)
        for got, want in zip(blocks, (W[:K, :K], W[:K, K:], W[K:, :K], W[K:, K:]),
                             strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)  # sums of 7 products


@pytest.mark.parametrize("path", [LWR7, PANDA])
def test_a_settled_seed_is_a_minimum_in_its_box(path):
    """Each seed the polish settles before its last step is a minimum of the pair profile in
    its box: no move of either coordinate by 1e-4 or 1e-3 (in s, about 0.1 and 1 mm, kept
    in the box, the other coordinate fixed) lowers the cost, computed by pair_columns and
    fit (the least squares on their own), by more than 1e-6 of it plus 1e-15 (the polish
    stops at a gain under 1e-6 of |r|^2, or at an exact fit, |r|^2 < pairfit.F_EXACT).
    A seed on an end of its box has its other coordinate at its own minimum: it is not
    left part way along the edge (pairfit._bounded)."""
    on_edge = 0
    for est, meas in _cases(path, 3, seed=2):
        robot = est.robot
        k, s0, lo, hi = _seeds(est, meas)
        rows = pairfit.polish_rows(robot, meas, k, s0, lo, hi, go_on=False)
        settled = rows.evals < 5 + 5 * pairfit.LM_STEPS
        for i in np.nonzero(settled)[0]:
            s, c = rows.s[i], rows.cost()[i]
            trials = []
            for d in (1e-4, -1e-4, 1e-3, -1e-3):
                for j in (0, 1):
                    t = s.copy()
                    t[j] = np.clip(t[j] + d, lo[i, j], hi[i, j])
                    trials.append(t)
            trials = np.array(trials)
            kk = np.repeat(k[i][None], len(trials), axis=0)
            near, _ = pairfit.fit(meas, pair.pair_columns(robot, meas, kk, trials))
            assert np.all(near >= c - 1e-6 * c - 1e-15), (i, s, c, near.min())
            on_edge += bool(np.any((s <= lo[i]) | (s >= hi[i])))
    assert on_edge > 0  # the cases do have seeds on a box's end
