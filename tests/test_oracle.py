"""The identifiability oracle (app/franka/oracle.py) against answers known without it."""

from __future__ import annotations

import numpy as np
import pytest

from app.franka.oracle import link_fits
from estimator import RobotModel
from testsupport.stress_truth import ROBOTS, Truth, geoms_by_link


@pytest.fixture(scope="module")
def truth():
    robot = RobotModel.from_mjcf(ROBOTS["panda"])
    return Truth(ROBOTS["panda"], robot, min_link=1)


def _cases(truth, pert, n, seed):
    rng = np.random.default_rng(seed)
    return [truth.case(pert, rng) for _ in range(n)]


def test_a_noise_free_push_is_explained_exactly_on_its_own_link(truth):
    """A normal push ("none") and one tilted within mu 0.5 ("cone"), no noise: the true
    link's residual is ~0 (the grid search's reach: 1e-4 of |tau|^2, a point within 0.3 mm
    and 0.6 deg of the true one)."""
    geoms = geoms_by_link(truth)
    for pert in ("none", "cone"):
        for c in _cases(truth, pert, 4, 11):
            fits = link_fits(truth.m, truth.d, geoms, c.q, c.tau)
            assert fits.residual[c.link] <= 1e-4 * fits.tau_sq, (pert, c.link)


def test_a_proximal_link_leaves_the_distal_joints_torque_unexplained(truth):
    """A force on link j moves joints 1..j only: its residual is at least the torque on the
    joints beyond j (exactly that on link 1, whose one joint any force round it can match)."""
    geoms = geoms_by_link(truth)
    for c in _cases(truth, "none", 4, 12):
        fits = link_fits(truth.m, truth.d, geoms, c.q, c.tau)
        for j, r in fits.residual.items():
            assert r >= float(c.tau[j:] @ c.tau[j:]) * (1 - 1e-9) - 1e-12, j
        tail = float(c.tau[1:] @ c.tau[1:])
        assert fits.residual[1] == pytest.approx(tail, rel=1e-3, abs=1e-9)


def test_the_oracle_set_covers_the_true_link_on_the_real_mix(truth):
    """The benchmark's test on the "real" mix (bias 0.03 N m, 30 dB): the true link is within
    the 95 % quantile of its own bias and noise in >= 95 % of 40 contacts, less a margin of
    3 contacts for the sample (binomial sd of 40 x 0.05: 1.4)."""
    from scipy.stats import ncx2

    geoms = geoms_by_link(truth)
    hits = 0
    cases = _cases(truth, "real", 40, 13)
    for c in cases:
        nv = len(c.tau)
        thr = c.sigma**2 * ncx2.ppf(0.95, nv, nv * 0.03**2 / c.sigma**2)
        hits += c.link in link_fits(truth.m, truth.d, geoms, c.q, c.tau).within(thr)
    assert hits >= 0.95 * len(cases) - 3


def test_the_cone_fit_is_the_minimum_over_the_cone():
    """_cone_fit against a brute force over the cone (a dense grid of directions within
    mu, the best non-negative amplitude along each): never above it by more than the brute
    force's rounding (1e-9 of |tau|^2; the brute force's grid: 1 deg round the cone, mu / 60
    inward), and below it by at most that grid's error (1e-3 of |tau|^2); a rank-one
    A (a force on link 1: only joint 1 moves) included."""
    from app.franka.oracle import _cone_fit

    rng = np.random.default_rng(3)
    mu = 0.5
    rho, a = np.meshgrid(np.linspace(0, mu, 60), np.linspace(0, 2 * np.pi, 360, endpoint=False))
    dirs = np.stack([np.ones(rho.size), (rho * np.cos(a)).ravel(), (rho * np.sin(a)).ravel()])
    As = [rng.normal(size=(7, 3)) for _ in range(20)]
    one = np.zeros((7, 3))
    one[0, 2] = -0.065
    for A in [*As, one]:
        tau = rng.normal(size=7)
        got = float(_cone_fit(A[None], tau, mu)[0])
        V = A @ dirs
        f = np.maximum(0.0, (tau @ V) / np.maximum(np.einsum("jm,jm->m", V, V), 1e-300))
        brute = float(np.min(np.sum((tau[:, None] - V * f) ** 2, axis=0)))
        assert got <= brute + 1e-9 * float(tau @ tau)
        assert got >= brute - 1e-3 * float(tau @ tau)


def test_the_benchmark_prints_its_per_link_table_smoke():
    """``python -m benchmarks.identifiability`` on two contacts: the table and its rows."""
    import subprocess
    import sys

    from testsupport.stress_truth import REPO

    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.identifiability", "--n", "2", "--part", "stress",
         "--robots", "panda", "--setting", "normal"],
        cwd=REPO, capture_output=True, text=True, timeout=300, check=True).stdout
    assert "| link | n | oracle cov |" in out and "| all | 2 |" in out
