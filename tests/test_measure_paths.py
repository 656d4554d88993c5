"""The per-call kinematics and measurement (issue 24): the backbone's E and J_lin, the
measurement's H, e, coefficients and scale, and the cone model's measurement, each against
an independent path (Pinocchio's own LOCAL frame Jacobians, Python floats), and the faster
formulations against the ones they replaced, bit for bit (the golden records hold them at
tolerance 0 on the whole mix)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import LWR7, PANDA, PLANAR4
from estimator import RobotModel
from estimator.cone import _E_SRC, _E_TGT, _H_SRC, _H_STARTS, _H_TGT, _gamma_table, cone_measure
from estimator.objective import measure


@pytest.fixture(scope="module", params=[LWR7, PANDA, PLANAR4], ids=["lwr7", "panda", "planar4"])
def robot(request):
    return RobotModel.from_mjcf(request.param)


def _cases(robot: RobotModel, n: int, seed: int):
    """n seeded (q [rad], tau_ext [N m]): any pose, torques of 1e-3 .. 1e3 N m."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-3, 3, robot.nq), rng.normal(size=robot.nv) * 10 ** rng.uniform(-3, 3)


def _frame_jacobians(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """(nseg, 6, nv) Pinocchio's LOCAL Jacobian of each segment's force frame (a frame added
    to a copy of the model at the segment's placement on its joint): linear rows first."""
    model = robot.model.copy()
    fids = [model.addFrame(pin.Frame(f"segment{k}", seg.joint_id,
                                     pin.SE3(np.array(robot._T_joint_frame[k])),
                                     pin.FrameType.OP_FRAME))
            for k, seg in enumerate(robot.segments)]
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL).reshape(6, robot.nv)
                     for f in fids])


def test_E_and_J_lin_are_pinocchios_frame_jacobians(robot):
    # E's rows a_x, a_y, b_x, b_y are rows 0, 1, 3, 4 of the segment frame's LOCAL Jacobian;
    # R^T J_lin and R^T J_ang are its linear and angular rows. Same numbers by another
    # float path: a few ulps of the largest entry (|J| <= ~1.5 m / rad here).
    for q, _ in _cases(robot, 40, 1):
        st = robot.backbone(q)
        JF = _frame_jacobians(robot, q)
        RT = st.R_world_segment.transpose(0, 2, 1)
        assert np.allclose(st.E, JF[:, [0, 1, 3, 4]], rtol=0, atol=1e-14)
        assert np.allclose(RT @ st.J_lin, JF[:, :3], rtol=0, atol=1e-14)
        assert np.allclose(RT @ st.J_ang, JF[:, 3:], rtol=0, atol=1e-14)
        off = st.support == 0  # the joints that do not move a segment: exact zeros
        assert not np.any(st.E[np.broadcast_to(off[:, None, :], st.E.shape)])


def test_J_lin_has_np_cross_bits(robot):
    for q, _ in _cases(robot, 60, 2):
        st = robot.backbone(q)
        WxO = np.cross(st.W_world.T[None], st.origin[:, None, :]).transpose(0, 2, 1)
        want = (st.V_world[None] + WxO) * st.support[:, None, :]
        assert st.J_lin.tobytes() == want.tobytes()


def test_measurement_against_python_floats(robot):
    # H and e from E row by row (math.fsum: correctly rounded, so within an ulp or two of
    # the products' sums), the coefficients from their definitions, the scale as the
    # largest Gaa + Gbb at the segment ends g0 + L g1 + (L L) g2 in Python floats: exact.
    L = robot.lengths.tolist()
    for q, tau in _cases(robot, 20, 3):
        meas = measure(robot.backbone(q), tau, robot.lengths)
        E = meas.state.E.tolist()
        m = (tau / math.sqrt(math.fsum(x * x for x in tau))).tolist()
        top = max(1.0, float(np.abs(meas.H).max()))
        for k, Ek in enumerate(E):
            H = [[math.fsum(a * b for a, b in zip(Ek[i], Ek[j], strict=True)) for j in range(4)]
                 for i in range(4)]
            e = [math.fsum(a * b for a, b in zip(Ek[i], m, strict=True)) for i in range(4)]
            assert np.allclose(meas.H[k], H, rtol=0, atol=4e-16 * top)
            assert np.allclose(meas.e[k], e, rtol=0, atol=4e-16 * max(1.0, max(map(abs, e))))
            c = meas.coeffs[k]  # (3, 5): powers 1, t, t^2 of va, vb, Gaa, Gab, Gbb
            h, v = meas.H[k], meas.e[k]
            assert c[:, 0].tolist() == [v[0], v[3], 0.0] and c[:, 1].tolist() == [v[1], -v[2], 0.0]
            assert c[:, 2].tolist() == [h[0, 0], 2 * h[0, 3], h[3, 3]]
            assert c[:, 4].tolist() == [h[1, 1], -2 * h[1, 2], h[2, 2]]
            assert c[:, 3].tolist() == [h[0, 1], h[1, 3] - h[0, 2], -h[2, 3]]
        ends = []
        for k in range(len(E)):
            g0, g1, g2 = (float(meas.coeffs[k, p, 2] + meas.coeffs[k, p, 4]) for p in range(3))
            ends += [g0, g0 + L[k] * g1 + L[k] * L[k] * g2]
        assert meas.scale == max(ends)


def test_e_is_the_batched_products_bits(robot):
    for q, tau in _cases(robot, 60, 4):
        meas = measure(robot.backbone(q), tau, robot.lengths)
        assert meas.e.tobytes() == (meas.state.E @ meas.m).tobytes()


def _cone_measure_before(robot, state, tau_ext):
    """cone_measure as it was (main 4a952a0): np.linalg.norm, a concatenation, a batched R6 m."""
    tau_norm = float(np.linalg.norm(tau_ext))
    m = tau_ext / tau_norm
    R = state.R_world_segment
    R6 = np.concatenate([R.transpose(0, 2, 1) @ state.J_lin, R.transpose(0, 2, 1) @ state.J_ang],
                        axis=1)
    Q = R6 @ R6.transpose(0, 2, 1)
    qv = R6 @ m
    scale = float(max(np.einsum("kii->k", Q).max(), np.finfo(float).tiny))
    G = _gamma_table(np.asarray(robot.radii, dtype=float))
    X = (G @ Q @ G.transpose(0, 2, 1)).reshape(-1, 324)
    table = np.zeros((len(robot.radii), 162))
    table[:, _H_TGT] = np.add.reduceat(X[:, _H_SRC], _H_STARTS, axis=1)
    table[:, _E_TGT] = (G @ qv[..., None])[..., 0][:, _E_SRC]
    table = np.ascontiguousarray(table.reshape(-1, 3, 9, 6).transpose(1, 2, 0, 3))
    return dict(tau_norm=tau_norm, Q=Q, q=qv, R6=R6, scale=scale, table=table)


def test_cone_measurement_has_the_former_bits_and_pinocchios_r6(robot):
    for i, (q, tau) in enumerate(_cases(robot, 60, 5)):
        st = robot.backbone(q)
        cm = cone_measure(robot, st, tau)
        for name, want in _cone_measure_before(robot, st, tau).items():
            got = getattr(cm, name)
            assert np.asarray(got).tobytes() == np.asarray(want).tobytes(), name
        if i < 10:  # R6: the segment frames' LOCAL Jacobians
            assert np.allclose(cm.R6, _frame_jacobians(robot, q), rtol=0, atol=1e-14)
