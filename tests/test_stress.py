"""The stress bench's perturbations are the stated sizes, and its command runs (smoke)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from estimator import RobotModel
from testsupport.stress_truth import BIAS, MU, ROBOTS, Truth

REPO = ROBOTS["lwr7"].parents[2]


@pytest.fixture(scope="module")
def truth():
    robot = RobotModel.from_mjcf(ROBOTS["lwr7"])
    return Truth(ROBOTS["lwr7"], robot)


def test_the_bias_is_within_its_stated_range_per_joint(truth):
    clean = truth.case("none", np.random.default_rng(4))
    biased = truth.case("bias", np.random.default_rng(4))  # same contact, then the bias
    offset = np.abs(biased.tau - clean.tau)
    assert np.all(offset >= BIAS[0] - 1e-12) and np.all(offset <= BIAS[1] + 1e-12)


def test_the_cone_force_leans_at_most_atan_mu_off_the_normal(truth):
    rng = np.random.default_rng(5)
    for _ in range(20):
        normal = truth.case("none", np.random.default_rng(rng.integers(1 << 30)))
        seed = int(rng.integers(1 << 30))
        leaning = truth.case("cone", np.random.default_rng(seed))
        same = truth.case("none", np.random.default_rng(seed))  # its normal part
        f_n = np.linalg.norm(same.force)
        tangential = leaning.force - same.force
        assert np.linalg.norm(tangential) <= MU * f_n + 1e-9
        assert abs(tangential @ same.force) < 1e-9 * f_n**2  # across the normal
        assert normal.link >= 4


def test_noise_is_at_the_stated_snr(truth):
    rng = np.random.default_rng(6)
    ratios = []
    for _ in range(200):
        c = truth.case("noise20", rng)
        ratios.append(c.sigma / np.sqrt(np.mean(c.tau**2)))
    assert np.median(ratios) == pytest.approx(0.1, rel=0.1)  # 20 dB: sigma = rms / 10


def test_the_stress_command_prints_its_tables_smoke():
    r = subprocess.run(
        [sys.executable, "-m", "benchmarks.stress", "--n", "3", "--n-calib", "8", "--n-cone",
         "1", "--robots", "lwr7", "--perturbations", "none", "all"],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "## lwr7: model_error =" in r.stdout
    rows = [line for line in r.stdout.splitlines() if line.startswith("| all |")]
    assert [line.split(" | ")[1] for line in rows] == ["default", "tol", "cone"]
