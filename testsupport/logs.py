"""Generated joint-state logs with a known contact (t, q, qd, tau_ext chunks at 1 kHz), for
the analyzer's tests and ``benchmarks.analyze``: a 7-joint arm moving between two poses with
a 20 N push on link5 every 10 s (:func:`chunks`), or in contact all along but its first
0.6 s (:func:`contact_chunks`)."""

from __future__ import annotations

import numpy as np

from estimator import RobotModel

__all__ = ["BIAS", "DELTA", "Q0", "RATE", "chunks", "contact_chunks", "link5_push"]

RATE = 1000.0  # [Hz] of the generated logs
Q0 = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad]
BIAS = np.array([0.4, -0.7, 0.2, 0.5, -0.3, 0.25, -0.1])  # [N m]


DELTA = np.array([0.4, 0.2, -0.3, 0.3, 0.4, -0.2, 0.5])  # [rad] the moves between two poses


def chunks(seconds: float, robot: RobotModel, seed: int = 0, n: int = 4096):
    """(t, q, qd, tau_ext) chunks of the generated log: every 10 s, a 2 s move between two
    poses (smooth-step), 2 s still, a 20 N push on link5 for 2 s, 4 s still."""
    rng = np.random.default_rng(seed)
    total = int(seconds * RATE)
    k5 = next(i for i, s in enumerate(robot.segments) if s.body == "link5")
    s_push = 0.5 * (robot.s_bounds[k5] + robot.s_bounds[k5 + 1])
    for start in range(0, total, n):
        t = np.arange(start, min(start + n, total)) / RATE
        cycle, phase = np.divmod(t, 10.0)
        x = np.clip(phase / 2.0, 0.0, 1.0)  # progress of the move
        step = x**3 * (10 - 15 * x + 6 * x**2)
        dstep = np.where(phase < 2.0, 30 * x**2 * (1 - x) ** 2 / 2.0, 0.0)  # [1/s]
        sign = np.where(cycle % 2 == 0, 1.0, -1.0)  # there and back
        q = Q0 + np.where(sign[:, None] > 0, step[:, None], 1 - step[:, None]) * DELTA
        qd = (sign * dstep)[:, None] * DELTA
        tau = np.tile(BIAS, (len(t), 1)) + rng.normal(0.0, 0.02, (len(t), 7))
        for i in np.flatnonzero((phase >= 4.0) & (phase < 6.0)):
            J = robot.point_jacobian(q[i], s_push)
            tau[i] += J.T @ (20.0 * robot.direction(q[i], s_push, 0.0))
        yield t, q, qd, tau


def contact_chunks(seconds: float, robot: RobotModel, seed: int = 0, push: bool = True):
    """(t, q, qd, tau_ext) of a log in contact all along but its first 0.6 s (still: the
    tare's rest window): the arm moves slowly (0.1 rad sine) and a 20 N push on link5 (the
    same as :func:`chunks`'), or none (``push`` False: a contact-free log of the same
    motion)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE)) / RATE
    moving = t >= 0.6
    q = Q0 + 0.1 * np.sin(0.5 * np.where(moving, t - 0.6, 0.0))[:, None] * np.ones(7)
    qd = np.where(moving, 0.05 * np.cos(0.5 * (t - 0.6)), 0.0)[:, None] * np.ones(7)
    tau = np.tile(BIAS, (len(t), 1)) + rng.normal(0.0, 0.02, (len(t), 7))
    if push:
        k5 = next(i for i, s in enumerate(robot.segments) if s.body == "link5")
        s_push = 0.5 * (robot.s_bounds[k5] + robot.s_bounds[k5 + 1])
        for i in np.flatnonzero(moving):
            J = robot.point_jacobian(q[i], s_push)
            tau[i] += J.T @ (20.0 * robot.direction(q[i], s_push, 0.0))
    yield t, q, qd, tau


def link5_push(robot: RobotModel, mjcf, q: np.ndarray, force: float) -> np.ndarray:
    """[N m] (nv,) MuJoCo's joint torques (app.sim.StaticSim of ``mjcf``: not the estimator's
    model) of a ``force`` [N] push into link5's surface at its mid-length (the point at +x of
    the segment's frame, along -x), the arm at ``q`` [rad]."""
    from app.sim import StaticSim  # MuJoCo only where a test pushes

    state = robot.backbone(q)
    k = next(i for i, s in enumerate(robot.segments) if s.body == "link5")
    seg, R = robot.segments[k], state.R_world_segment[k]
    point = state.origin[k] + 0.5 * seg.length * R[:, 2] + seg.radius * R[:, 0]
    return StaticSim(mjcf).torques(q, point, -force * R[:, 0], "link5")
