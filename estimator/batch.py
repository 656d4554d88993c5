"""Kinematics of many configurations at once: :func:`states`, for a log's samples.

``RobotModel.backbone`` computes one configuration's :class:`~estimator.model.BackboneState`
(the segment frames and the bilinear pieces E, method.md) with a dozen small numpy calls
after the Pinocchio call. :func:`states` calls Pinocchio once per configuration and does the
numpy work for all of them in one pass per step, the same operations on the same operands
(bit for bit the same states: ``tests/test_batch.py``). Each state also carries the part of
a measurement that depends on the state alone (the Gram matrix of E, its share of the
polynomial coefficients and the scale, ``objective._gram``), computed the same way. CPU time
per configuration with that part, blocks of 128 (``python -m benchmarks.analyze_batch``,
2026-12-24, this shared 2-core machine): lwr7 61.5 -> 22.8 us, panda 76.7 -> 33.5 us,
planar4 53.9 -> 17.3 us, 0 of 15,360 states differ.

A state goes to the estimator with ``ContactEstimator.update(q, tau_ext, state=...)`` (or
``estimate``): it then takes the place of the robot's own kinematics for that q
(:func:`adopt`), and the answer is the one the estimator gives without it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import EstimatorError
from .model import _SKEW_MAP, BackboneState, RobotModel
from .objective import _H_TO_COEFFS, _TINY

__all__ = ["adopt", "states"]


def _check_qs(robot: RobotModel, qs) -> np.ndarray:
    """``qs`` as a finite float (n, nq) array of its own, or EstimatorError."""
    try:
        arr = np.array(qs, dtype=float)
    except (TypeError, ValueError) as exc:
        raise EstimatorError(f"qs: expected an (n, {robot.nq}) array of joint positions "
                             f"[rad], got {type(qs).__name__}") from exc
    if arr.ndim != 2 or arr.shape[1] != robot.nq:
        raise EstimatorError(f"qs: expected an (n, {robot.nq}) array of joint positions "
                             f"[rad], got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise EstimatorError("qs: expected finite joint positions [rad], got NaN or inf")
    return arr


def _pinocchio(robot: RobotModel, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T_world_joint (n, njoint, 4, 4), J (n, 6, nv)): the joints' placements and data.J
    of each configuration (one Pinocchio call each, as RobotModel._frames)."""
    model, data, joints = robot.model, robot.data, robot._joint_list
    n = len(qs)
    T = np.empty((n, len(joints), 4, 4))
    J = np.empty((n, 6, robot.nv))
    for i in range(n):
        pin.computeJointJacobians(model, data, qs[i])
        oMi = data.oMi.tolist()
        T[i] = [oMi[j].homogeneous for j in joints]
        J[i] = np.asarray(data.J).reshape(6, robot.nv)
    return T, J


def states(robot: RobotModel, qs) -> list[BackboneState]:
    """The :class:`BackboneState` of each configuration of ``qs`` (n, nq) [rad]: the same
    bits as ``robot.backbone(q)`` row by row (each state its own read-only arrays).

    Raises:
        EstimatorError: ``qs`` not a finite (n, nq) array.
    """
    qs = _check_qs(robot, qs)
    if len(qs) == 0:
        return []
    Tj, J = _pinocchio(robot, qs)
    if robot._seg_joint_index is not None:  # several segments on one joint
        Tj = Tj[:, robot._seg_joint_index]
    T = Tj @ robot._T_joint_frame  # (n, nseg, 4, 4) world <- segment start
    n, nseg, nv = len(qs), T.shape[1], robot.nv
    o, R = T[:, :, :3, 3], T[:, :, :3, :3]
    V, W = J[:, :3], J[:, 3:]  # (n, 3, nv) each
    S = o @ _SKEW_MAP  # (n, nseg, 9): [o]_x row-major (exact: one signed component each)
    Rxy = R[:, :, :, :2].transpose(0, 1, 3, 2)  # (n, nseg, 2, 3): x and y as rows
    E = np.empty((n, nseg, 4, nv))
    SW = (S.reshape(n, 3 * nseg, 3) @ W).reshape(n, nseg, 3, nv)
    np.matmul(Rxy, V[:, None] - SW, out=E[:, :, :2])
    np.matmul(Rxy, W[:, None], out=E[:, :, 2:])
    E *= robot._support_rows
    H = E @ E.transpose(0, 1, 3, 2)  # (n, nseg, 4, 4): measure's Gram matrix
    coeffs_H = H.reshape(n, nseg, 16) @ _H_TO_COEFFS
    # objective._gram's scale: max(Gaa + Gbb) over the segments' ends (the same operations)
    L = robot.lengths
    g = coeffs_H[:, :, 2:15:5] + coeffs_H[:, :, 4:15:5]  # (n, nseg, 3) powers of t
    g0 = g[:, :, 0]
    gL = g0 + L * g[:, :, 1] + L * L * g[:, :, 2]
    scale = np.maximum(np.maximum(g0, gL).max(axis=1), _TINY).tolist()
    mask = robot._support_mask
    out = []
    for i in range(n):  # each state its own arrays: a state kept does not keep the block
        qi, Ti, Ei, Ji = qs[i].copy(), T[i].copy(), E[i].copy(), J[i].copy()
        Hi, Ci = H[i].copy(), coeffs_H[i].copy()
        for a in (qi, Ti, Ei, Ji, Hi, Ci):
            a.setflags(write=False)
        st = BackboneState(q=qi, origin=Ti[:, :3, 3], R_world_segment=Ti[:, :3, :3],
                           E=Ei, V_world=Ji[:3], W_world=Ji[3:], support=mask)
        st.__dict__["_gram"] = (L, (Hi, Ci, scale[i]))  # objective._gram's
        out.append(st)
    return out


def adopt(robot: RobotModel, q: np.ndarray, state: BackboneState) -> None:
    """Make ``state`` the robot's kinematics for the checked ``q`` (its next
    ``backbone_checked(q)`` answer), as :func:`states` made it.

    Raises:
        EstimatorError: ``state`` not a BackboneState of this robot's shape, or of another q
            (not the same bits).
    """
    if not isinstance(state, BackboneState):
        raise EstimatorError(f"state: expected a BackboneState (estimator.batch.states), got "
                             f"{type(state).__name__}")
    nseg = len(robot.segments)
    if state.E.shape != (nseg, 4, robot.nv) or state.support is not robot._support_mask:
        raise EstimatorError(f"state: expected a state of this robot ({robot.name}: {nseg} "
                             f"segments, {robot.nv} joints), got one of another robot")
    if state.q.tobytes() != q.tobytes():
        raise EstimatorError(f"state: expected the state of q = {q.tolist()}, got that of "
                             f"q = {state.q.tolist()}")
    robot._last_state = state
