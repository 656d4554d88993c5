"""RobotModel: the backbone, point Jacobians (finite differences and MuJoCo), model errors."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import LWR7, PLANAR4, assert_close
from estimator import ModelError, RobotModel


@pytest.fixture(scope="module", params=[LWR7, PLANAR4], ids=["lwr7", "planar4"])
def robot(request):
    return RobotModel.from_mjcf(request.param)


def test_backbone_follows_the_cylinder_geoms_in_kinematic_order(robot):
    m = mujoco.MjModel.from_xml_path(str(robot.source))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, robot.nq)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    st = robot.backbone(q)
    names = [f"link{i}" for i in range(1, len(robot.segments) + 1)]
    assert [s.body for s in robot.segments] == names
    for k, seg in enumerate(robot.segments):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, seg.geom)
        R = d.geom_xmat[g].reshape(3, 3)
        half = m.geom_size[g][1]
        # The segment starts at the geom's -z end and runs along +z (1e-12: rounding).
        assert_close(st.origin[k], d.geom_xpos[g] - half * R[:, 2], 1e-12, "segment origin")
        assert_close(st.R_world_segment[k][:, 2], R[:, 2], 1e-12, "segment axis")
        assert seg.length == pytest.approx(2 * half, abs=1e-15)
        assert seg.radius == pytest.approx(m.geom_size[g][0], abs=1e-15)
    assert robot.s_bounds[0] == 0.0 and robot.s_bounds[-1] == 1.0
    assert np.all(np.diff(robot.s_bounds) > 0)


def test_planar_arms_are_recognized(robot):
    assert robot.is_planar == (robot.name == "planar4")
    if robot.is_planar:
        assert_close(np.abs(robot.plane_normal), [0, 1, 0], 1e-12, "plane normal")


def test_locate_round_trip(robot):
    s = np.linspace(0, 1, 101)
    k, t = robot.locate(s)
    back = np.array([robot.s_of(int(kk), float(tt)) for kk, tt in zip(k, t, strict=True)])
    assert_close(back, s, 1e-12, "s -> (k, t) -> s")


def test_point_jacobian_matches_finite_differences(robot):
    """J(q, s) of a point fixed to its link vs central differences of its position."""
    rng = np.random.default_rng(0)
    h = 1e-6  # [rad]; central differences: error O(h^2) ~ 1e-12, rounding ~ 1e-10
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, robot.nq)
        s = rng.uniform(0, 1)
        k, t = robot.locate(s)
        J = robot.point_jacobian(q, s)
        num = np.zeros_like(J)
        seg = robot.segments[int(k)]
        for j in range(robot.nv):
            dq = np.zeros(robot.nq)
            dq[j] = h
            # The point's body-fixed coordinates stay the same: use the segment frame.
            p = []
            for sign in (1, -1):
                st = robot.backbone(q + sign * dq)
                p.append(st.origin[k] + t * st.R_world_segment[k][:, 2])
            num[:, j] = (p[0] - p[1]) / (2 * h)
        assert_close(J, num, 1e-7, f"dp/dq on {seg.body}")


def test_point_jacobian_matches_mujoco_mj_jac(robot):
    m = mujoco.MjModel.from_xml_path(str(robot.source))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, robot.nq)
        s = rng.uniform(0, 1)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        p = robot.point(q, s)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.segment_at(s).body)
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, None, p, body)
        # Both are exact; 1e-12 allows for rounding in two different kinematics codes.
        assert_close(robot.point_jacobian(q, s), jacp, 1e-12, "J vs mj_jac")


def test_pinocchio_and_mujoco_agree_on_kinematics(robot):
    m = mujoco.MjModel.from_xml_path(str(robot.source))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(-2, 2, robot.nq)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pin.forwardKinematics(robot.model, robot.data, q)
        pin.updateFramePlacements(robot.model, robot.data)
        for seg in robot.segments:
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, seg.body)
            f = robot.model.getFrameId(seg.body)
            oMf = robot.data.oMf[f]
            assert_close(oMf.translation, d.xpos[b], 1e-12, f"{seg.body} position")
            assert_close(oMf.rotation, d.xmat[b].reshape(3, 3), 1e-12, f"{seg.body} rotation")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        RobotModel.from_mjcf(tmp_path / "nope.xml")


def test_model_without_cylinders_is_a_clear_error(tmp_path):
    f = tmp_path / "boxes.xml"
    f.write_text(
        '<mujoco><worldbody><body name="a"><joint name="j" type="hinge" axis="0 0 1"/>'
        '<geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ModelError, match="cylinder or capsule"):
        RobotModel.from_mjcf(f)


def test_unreadable_file_is_a_clear_error(tmp_path):
    f = tmp_path / "junk.xml"
    f.write_text("this is not MJCF")
    with pytest.raises(ModelError, match=r"expected an MJCF \(XML\) file, got one that does not"):
        RobotModel.from_mjcf(f)


def test_a_repeated_configuration_gets_the_kept_state_and_any_other_its_own(robot):
    """backbone(q) keeps its last state: the same bits of q get that state again (read-only,
    so no caller can change it for the next), a q one ulp away, or another q in between,
    gets the state a fresh model computes (every field bit for bit)."""
    fresh = RobotModel.from_mjcf(robot.source)
    rng = np.random.default_rng(8)
    q = rng.uniform(-1, 1, robot.nq)
    st = robot.backbone(q)
    assert robot.backbone(q.copy()) is st
    for a in (st.q, st.origin, st.R_world_segment, st.E, st.V_world, st.W_world):
        assert not a.flags.writeable
    with pytest.raises(ValueError):
        st.E[0, 0, 0] = 1.0
    q_next = q.copy()
    q_next[-1] = np.nextafter(q_next[-1], np.inf)
    for q_new in (q_next, rng.uniform(-1, 1, robot.nq), q):
        st_new = robot.backbone(q_new)
        ref = fresh.backbone(q_new)
        assert st_new is not st  # one kept state: q again after another is computed anew
        for name in ("q", "origin", "R_world_segment", "E", "V_world", "W_world"):
            assert np.array_equal(getattr(st_new, name), getattr(ref, name))
