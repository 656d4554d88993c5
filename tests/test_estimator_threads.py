"""Issue 25: one ContactEstimator shared by threads silently returned different answers in
2.6 % of calls (its tracker, its robot model's last configuration and its caches are
shared state). It now refuses a call while another runs, with an EstimatorError that says
so; the answers it gives are those of a single thread. Real threads, no mocks."""

from __future__ import annotations

import sys
import threading

import numpy as np
import pytest

from conftest import LWR7
from estimator import ContactEstimator, EstimatorError, RobotModel

THREADS = 4
ROUNDS = 6


def _pushes(truth, n: int, seed: int):
    """n MuJoCo pushes (q, tau) at random points of random links."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q, g = truth.random_q(rng), int(rng.choice(truth.cyl))
        tau = truth.contact(q, g, rng.uniform(0.1, 0.9), rng.uniform(-np.pi, np.pi), 20.0).tau
        if np.linalg.norm(tau) > 0.1:
            out.append((q, tau))
    return out


@pytest.fixture
def _fast_switching():
    """Switch threads every microsecond (the default is 5 ms, longer than a call), so that
    calls overlap on every run, and restore the interval after."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(before)


def test_a_shared_estimator_refuses_concurrent_calls_and_never_mixes_answers(lwr7_truth,
                                                                           _fast_switching):
    robot = RobotModel.from_mjcf(LWR7)
    pushes = _pushes(lwr7_truth, 5, seed=41)
    # The single-thread answers, from an estimator and a robot model of their own.
    alone = ContactEstimator(RobotModel.from_mjcf(LWR7))
    reference = [alone.estimate(q, tau) for q, tau in pushes]
    shared = ContactEstimator(robot)
    start = threading.Barrier(THREADS)
    answers, refusals, other = [], [], []

    def work(k: int) -> None:
        start.wait()
        for r in range(ROUNDS):
            for j, (q, tau) in enumerate(pushes):
                try:
                    if (k + r) % 3 == 2:  # tracking and drawing share the estimator too
                        shared.update(q, tau)
                        shared.landscape(q, tau, n_s=64, n_phi=32)
                    else:
                        answers.append((j, shared.estimate(q, tau)))
                except EstimatorError as exc:
                    refusals.append(str(exc))
                except Exception as exc:  # noqa: BLE001 (collected: the test names it)
                    other.append(repr(exc))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert other == []
    assert refusals, "no call overlapped: the test proves nothing"
    assert all("one call at a time" in m and "not thread-safe" in m for m in refusals), refusals[0]
    assert answers  # some calls went through
    for j, e in answers:  # each is the single thread's answer, bit for bit
        ref = reference[j]
        assert (e.s, e.cost, e.body, e.ambiguity) == (ref.s, ref.cost, ref.body, ref.ambiguity)
        np.testing.assert_array_equal(e.point, ref.point)
        np.testing.assert_array_equal(e.force, ref.force)
    # The estimator still works alone after the contention.
    assert shared.estimate(*pushes[0]).s == reference[0].s


def test_calls_one_after_another_from_several_threads_are_fine(lwr7_truth):
    """The guard refuses overlap only: threads taking turns (joined one by one) all get
    the single thread's answer."""
    robot = RobotModel.from_mjcf(LWR7)
    q, tau = _pushes(lwr7_truth, 1, seed=42)[0]
    shared = ContactEstimator(robot)
    ref = ContactEstimator(RobotModel.from_mjcf(LWR7)).estimate(q, tau)
    got = []
    for _ in range(3):
        t = threading.Thread(target=lambda: got.append(shared.estimate(q, tau)))
        t.start()
        t.join()
    assert [e.s for e in got] == [ref.s] * 3
