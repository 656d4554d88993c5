"""RobotModel: a Pinocchio model plus the backbone of cylinder axes (method.md, "Parameters").

The backbone is one straight segment per cylinder/capsule geom of a moving body, along
that geom's local z axis, in kinematic order. ``s`` in [0, 1] is the arc length along the
concatenated segments divided by their total length. Gaps between segments (a link whose
cylinder does not start where the previous one ended) are not counted in ``s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from .errors import EstimatorError, ModelError, check_vector
from .results import filled

# Joint axes closer than this (sin of the angle between them) count as parallel.
_PARALLEL_TOL = 1e-9
# (3, 9) o -> [o]_x flattened row-major: entries (0,1), (0,2), (1,2), (1,0), (2,0), (2,1) hold
# -o2, o1, -o0, o2, -o1, o0 (each a single signed component: the product is exact).
_SKEW_MAP = np.zeros((3, 9))
_SKEW_MAP[[2, 1, 0, 2, 1, 0], [1, 2, 5, 3, 6, 7]] = [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]
# (w x o)_i = w_a o_b - w_b o_a with (a, b) = (1, 2), (2, 0), (0, 1): the products w_a o_b
# (i = 0, 1, 2) then w_b o_a, from w[_CROSS_W] and o[_CROSS_O].
_CROSS_W, _CROSS_O = np.array([1, 2, 0, 2, 0, 1]), np.array([2, 0, 1, 1, 2, 0])


@dataclass(frozen=True)
class Segment:
    """One straight piece of the backbone: the axis of one cylinder geom."""

    index: int
    """Position in the backbone, 0 = nearest the base."""
    body: str
    """MJCF name of the body that carries the geom."""
    geom: str
    """MJCF name of the geom."""
    joint_id: int
    """Pinocchio id of the joint the body moves with."""
    T_joint_segment: pin.SE3
    """Segment start frame in the joint frame; its z axis runs along the segment."""
    length: float
    """[m] Length of the cylinder axis."""
    radius: float
    """[m] Cylinder radius."""
    s_start: float
    """Normalized backbone coordinate of the segment's start, in [0, 1)."""
    s_end: float
    """Normalized backbone coordinate of the segment's end, in (0, 1]."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class BackboneState:
    """Everything the objective needs about the backbone at one configuration q.

    For segment k with world frame axes x, y, z and origin o, the linear Jacobian of the
    axis point at offset t [m] is ``J_lin(t) = J_lin - [t z]_x J_ang`` (method.md), so the
    torque of a unit radial force is bilinear in (cos phi, sin phi) x (1, t):
    ``tau_u = cos(phi) (a_x + t b_y) + sin(phi) (a_y - t b_x)``.

    Its arrays are read-only: the robot hands the same state again for a repeated q
    (RobotModel.backbone_checked).
    """

    q: np.ndarray
    """[rad] (nq,) The configuration."""
    origin: np.ndarray
    """[m] (nseg, 3) Segment start points, world frame."""
    R_world_segment: np.ndarray
    """(nseg, 3, 3) Columns: the force reference axes x, y and the segment axis z, world."""
    E: np.ndarray
    """(nseg, 4, nv) Rows a_x, a_y, b_x, b_y (method.md) [N m / N] and [N m / (N m)]."""
    V_world: np.ndarray
    """(3, nv) Linear part of every joint's world-frame motion subspace (velocity at the
    world origin)."""
    W_world: np.ndarray
    """(3, nv) Joint axes, world frame (angular part)."""
    support: np.ndarray
    """(nseg, nv) 1 where joint j moves segment k's body."""

    @property
    def J_lin(self) -> np.ndarray:
        """(nseg, 3, nv) Linear Jacobian of each segment's start point, world-aligned.

        ``W x o`` column by column as np.cross forms it, ``w1 o2 - w2 o1`` and so on (each
        product rounded, then the difference), for every segment at once: np.cross's bits
        without its per-call set-up (tests/test_model.py)."""
        products = (self.W_world.take(_CROSS_W, axis=0)[None]
                    * self.origin.take(_CROSS_O, axis=1)[:, :, None])  # (nseg, 6, nv)
        WxO = products[:, :3] - products[:, 3:]
        WxO += self.V_world
        WxO *= self.support[:, None, :]
        return WxO

    @property
    def J_ang(self) -> np.ndarray:
        """(nseg, 3, nv) Angular Jacobian of each segment's body, world-aligned."""
        return self.W_world[None] * self.support[:, None, :]


def _check_mjcf(path) -> Path:
    """``path`` as a Path to a readable MJCF file (an XML <mujoco> root with a <worldbody>),
    or ModelError saying what came instead."""
    if not isinstance(path, (str, Path)):
        raise ModelError(f"robot model: expected a path to an MJCF file, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ModelError(f"robot model: expected an MJCF file, got a directory {str(path)!r}")
    if not path.is_file():
        raise ModelError(f"robot model: expected an MJCF file, but {str(path)!r} does not exist")
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError, ValueError) as exc:
        raise ModelError(
            f"robot model {str(path)!r}: expected an MJCF (XML) file, got one that does not "
            f"parse as XML: {exc}"
        ) from exc
    if root.tag != "mujoco":
        raise ModelError(
            f"robot model {str(path)!r}: expected an MJCF file (root element <mujoco>), got "
            f"root element <{root.tag}>" + (" (a URDF?)" if root.tag == "robot" else "")
        )
    if root.find("worldbody/body") is None and root.find(".//include") is None:
        raise ModelError(
            f"robot model {str(path)!r}: expected a <worldbody> with jointed bodies, got no "
            "<body> (an empty model)"
        )
    return path


class RobotModel:
    """A robot for contact estimation: Pinocchio kinematics and the backbone.

    Build it with :meth:`from_mjcf`. The instance owns a ``pin.Data``; it is not
    thread-safe (give each thread its own RobotModel).
    """

    def __init__(self, model: pin.Model, segments: list[dict], name: str, source: Path | None):
        if not segments:
            raise ModelError(
                f"{source or name}: expected at least one cylinder or capsule geom on a moving "
                "body, found none"
            )
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = source
        self.nq = model.nq
        self.nv = model.nv
        if self.nq != self.nv:
            odd = [f"{model.names[j]} ({model.joints[j].shortname()})"
                   for j in range(1, model.njoints) if model.joints[j].nq != model.joints[j].nv]
            raise ModelError(
                f"{source or name}: expected revolute/prismatic joints only (nq == nv; no free "
                f"base, no ball joint), got nq={self.nq}, nv={self.nv}: {', '.join(odd)}"
            )
        lengths = np.array([seg["length"] for seg in segments])
        self.total_length = float(lengths.sum())  # [m]
        bounds = np.concatenate([[0.0], np.cumsum(lengths)]) / self.total_length
        bounds[-1] = 1.0
        self.segments: tuple[Segment, ...] = tuple(
            Segment(
                index=k,
                body=seg["body"],
                geom=seg["geom"],
                joint_id=seg["joint_id"],
                T_joint_segment=seg["placement"],
                length=seg["length"],
                radius=seg["radius"],
                s_start=float(bounds[k]),
                s_end=float(bounds[k + 1]),
            )
            for k, seg in enumerate(segments)
        )
        self.s_bounds = bounds  # (nseg + 1,)
        self.s_bounds.setflags(write=False)
        self._s_bounds_list = bounds.tolist()
        self.lengths = lengths  # [m] (nseg,)
        self.lengths.setflags(write=False)
        self.radii = np.array([seg.radius for seg in self.segments])  # [m] (nseg,)
        self.radii.setflags(write=False)
        # Which velocity indices move each segment's body: (nseg, nv) of 0/1.
        mask = np.zeros((len(self.segments), self.nv))
        for k, seg in enumerate(self.segments):
            for j in model.supports[seg.joint_id]:
                if j > 0:
                    jm = model.joints[j]
                    mask[k, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        self._support_mask = mask
        self._support_rows = mask[:, None, :]  # (nseg, 1, nv): E's rows masked at once
        # Segment placements as arrays for vectorized composition.
        # Several segments may ride one joint (the Panda: 21 on 7): read each joint's pose once.
        self._joint_list = sorted({int(seg.joint_id) for seg in self.segments})
        index = [self._joint_list.index(int(seg.joint_id)) for seg in self.segments]
        # None: segment k rides the k-th joint of _joint_list (one segment per joint).
        self._seg_joint_index = None if index == list(range(len(index))) else np.array(index)
        self._T_joint_seg = np.array([seg.T_joint_segment.homogeneous for seg in self.segments])
        self.joint_names = tuple(model.names[j] for j in range(1, model.njoints))
        self.lower = np.array(model.lowerPositionLimit, dtype=float)  # [rad] (nq,)
        self.upper = np.array(model.upperPositionLimit, dtype=float)  # [rad] (nq,)
        self.plane_normal = self._find_plane_normal()
        self.is_planar = self.plane_normal is not None
        self._T_joint_frame = self._force_frames()
        self._last_state: BackboneState | None = None  # backbone_checked's last answer

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mjcf(cls, path: str | Path) -> RobotModel:
        """Load a robot from an MJCF file.

        Every cylinder or capsule geom of a body that moves (has a joint on its path to
        the world) becomes one backbone segment along the geom's local +z axis, from
        ``-halflength`` to ``+halflength``. Segments are ordered by body (kinematic order)
        and, within a body, by their order in the file.

        Raises:
            ModelError: the path is not a file, the file is not MJCF (XML with a <mujoco>
                root and a <worldbody>), Pinocchio cannot read it, it has no joint, a joint
                other than hinge / slide (a free base, a ball), or no such geom.
        """
        path = _check_mjcf(path)
        try:
            model = pin.buildModelFromMJCF(str(path))
            geom_model = pin.buildGeomFromMJCF(model, str(path), pin.GeometryType.VISUAL)
        except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
            raise ModelError(
                f"robot model {str(path)!r}: Pinocchio could not read it: {exc}"
            ) from exc
        if model.nv == 0:
            raise ModelError(
                f"robot model {str(path)!r}: expected at least one hinge or slide joint, got none"
            )
        segments = _cylinder_segments(model, geom_model, path)
        return cls(model, segments, name=path.stem, source=path)

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        package_dirs: Sequence[str | Path] = (),
        lock_joints: Sequence[str] = (),
        fit_mesh: Callable[[str, np.ndarray], MeshCylinder | None] | None = None,
    ) -> RobotModel:
        """Load a robot from a URDF file (Pinocchio's parser, collision geometry).

        Collision cylinders and capsules become backbone segments as in :meth:`from_mjcf`.
        A link whose collision geometry is only meshes gets one segment per mesh from
        ``fit_mesh(mesh_path, scale)`` (the caller's cylinder fit, in the mesh's frame);
        without ``fit_mesh`` such links are left out.

        Args:
            path: the URDF file.
            package_dirs: folders that ``package://`` mesh URIs are resolved against (the
                URDF's own folder is searched last).
            lock_joints: joints to lock at 0 (a gripper's fingers), removed from the model.
            fit_mesh: the mesh fit, see :class:`MeshCylinder`.

        Raises:
            ModelError: the file is missing or does not parse, a locked joint does not
                exist, no segment results.
        """
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"robot model: expected a URDF file, but {str(path)!r} does not exist")
        _check_urdf_sizes(path)
        try:
            model = pin.buildModelFromUrdf(str(path))
            dirs = [str(d) for d in (*package_dirs, path.parent)]  # relative mesh paths too
            geom_model = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
            )
        except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
            raise ModelError(
                f"robot model {str(path)!r}: Pinocchio could not read it: {exc}"
            ) from exc
        if lock_joints:
            missing = [n for n in lock_joints if not model.existJointName(n)]
            if missing:
                names = [model.names[j] for j in range(1, model.njoints)]
                raise ModelError(f"{path}: lock_joints: expected joints of {names}, got {missing}")
            ids = [model.getJointId(n) for n in lock_joints]
            model, geom_model = pin.buildReducedModel(model, geom_model, ids, pin.neutral(model))
        if model.nv == 0:
            raise ModelError(
                f"robot model {str(path)!r}: expected at least one hinge or slide joint, got none"
            )
        segments = _cylinder_segments(model, geom_model, path)
        if fit_mesh is not None:
            segments += _mesh_segments(model, geom_model, segments, fit_mesh)
            segments.sort(key=lambda seg: seg["order"])
        return cls(model, segments, name=path.stem, source=path)

    def _find_plane_normal(self) -> np.ndarray | None:
        """The common joint axis (world) if every joint is revolute about parallel axes."""
        q0 = pin.neutral(self.model)
        pin.computeJointJacobians(self.model, self.data, q0)
        W = self._jacobian()[3:]  # (3, nv) joint axes in world
        if np.any(np.linalg.norm(W, axis=0) < 0.5):  # a prismatic joint
            return None
        n = W[:, 0] / np.linalg.norm(W[:, 0])
        if np.any(np.linalg.norm(np.cross(W.T, n), axis=1) > _PARALLEL_TOL):
            return None
        R = self._frames(q0, self._T_joint_seg)[:, :3, :3]
        if np.any(np.abs(R[:, :, 2] @ n) > 1e-9):  # a segment leaves the plane
            return None
        return n

    def _force_frames(self) -> np.ndarray:
        """(nseg, 4, 4) Each segment's force reference frame in its joint's frame: the geom
        frame, or on a planar arm (x, y, z) = (n x z, n, z) with n the plane normal.

        Every joint turns about an axis parallel to n, so n has the same coordinates
        R_world_joint^T n in a joint's frame at every q: the planar frame is fixed to the
        joint as the geom's is (read at the neutral q, where _find_plane_normal left the
        kinematics)."""
        if self.plane_normal is None:
            return self._T_joint_seg
        T = self._T_joint_seg.copy()
        R_world_joint = np.array([self.data.oMi[j].rotation for j in self._joint_list])
        index = range(len(T)) if self._seg_joint_index is None else self._seg_joint_index
        for k, i in enumerate(index):
            n = R_world_joint[i].T @ self.plane_normal
            z = T[k, :3, 2]
            T[k, :3, :3] = np.stack([np.cross(n, z), n, z], axis=1)
        return T

    # ------------------------------------------------------------------ kinematics
    def check_q(self, q) -> np.ndarray:
        """Return q as a finite (nq,) array or raise EstimatorError."""
        return check_vector("q", q, self.nq)

    def _frames(self, q: np.ndarray, T_joint_frame: np.ndarray) -> np.ndarray:
        """(nseg, 4, 4) World placements of T_joint_frame's frames (the geom's or the planar
        one, in the joint's frame); fills data.J."""
        pin.computeJointJacobians(self.model, self.data, q)
        oMi = self.data.oMi.tolist()  # one call for the placements' wrappers (read at once)
        T_world_joint = np.array([oMi[j].homogeneous for j in self._joint_list])
        if self._seg_joint_index is not None:  # several segments on one joint
            T_world_joint = T_world_joint.take(self._seg_joint_index, axis=0)
        return T_world_joint @ T_joint_frame  # (nseg, 4, 4) world <- segment start

    def _jacobian(self) -> np.ndarray:
        """(6, nv) data.J as a 2-D array (eigenpy hands a one-joint robot's 6 x 1 as (6,))."""
        return np.asarray(self.data.J).reshape(6, self.nv)

    def backbone(self, q) -> BackboneState:
        r"""Segment frames and the bilinear pieces E at configuration q.

        With V, W the world-frame motion subspace (data.J), the linear Jacobian of a body
        point o is ``V + W x o`` column-wise; ``a_x = x^T (V - [o]_x W)``, ``b_x = x^T W``
        (likewise for y), masked to the joints that move the segment's body.
        """
        return self.backbone_checked(self.check_q(q))

    def backbone_checked(self, q: np.ndarray) -> BackboneState:
        """:meth:`backbone` of a q that is already a finite float (nq,) array of its own
        (check_q's answer), kept as the state's ``q``.

        The last state is kept: a q with the same bits as its ``q`` (an arm at rest while
        the contact moves) gets that state again. Its arrays are read-only."""
        last = self._last_state
        if last is not None and last.q.tobytes() == q.tobytes():
            return last
        q.setflags(write=False)
        self._last_state = state = self._backbone(q)
        return state

    def _backbone(self, q: np.ndarray) -> BackboneState:
        """The state at q (backbone_checked's work), its arrays read-only (views of read-only
        arrays are)."""
        T = self._frames(q, self._T_joint_frame)
        T.setflags(write=False)
        o, R = T[:, :3, 3], T[:, :3, :3]
        nseg, nv = len(T), self.nv
        J = self._jacobian()  # data.J itself (column-major), overwritten by the next call
        V, W = J[:3], J[3:]  # (3, nv) each
        S = o @ _SKEW_MAP  # (nseg, 9): [o]_x row-major, S @ w = o x w
        Rxy = R[:, :, :2].transpose(0, 2, 1)  # (nseg, 2, 3): x and y as rows
        # Rows a_x, a_y: x^T (V + W x o) = x^T (V - [o]_x W); rows b_x, b_y: x^T W.
        E = np.empty((nseg, 4, nv))
        np.matmul(Rxy, V - (S.reshape(3 * nseg, 3) @ W).reshape(nseg, 3, nv), out=E[:, :2])
        np.matmul(Rxy, W, out=E[:, 2:])
        E *= self._support_rows
        E.setflags(write=False)
        J = np.array(J, order="C")  # the state's own copy, row-major as numpy's default
        J.setflags(write=False)
        return filled(BackboneState, dict(  # every field: straight into the instance
            q=q, origin=o, R_world_segment=R, E=E, V_world=J[:3], W_world=J[3:],
            support=self._support_mask,
        ))

    def locate(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Map backbone coordinates s (any shape) to (segment index, axial offset t [m])."""
        try:
            arr = np.asarray(s)
        except (TypeError, ValueError, OverflowError) as exc:  # ragged
            raise EstimatorError(f"s: expected values in [0, 1], got {type(s).__name__}") from exc
        if arr.dtype.kind not in "fiu":  # strings would be parsed, bools taken as 0 / 1
            raise EstimatorError(f"s: expected values in [0, 1], got dtype {arr.dtype}")
        s = arr.astype(float)
        if np.any(~np.isfinite(s)) or np.any(s < 0.0) or np.any(s > 1.0):
            raise EstimatorError(f"s: expected values in [0, 1], got {s}")
        k = np.clip(np.searchsorted(self.s_bounds, s, side="right") - 1, 0, len(self.segments) - 1)
        t = (s - self.s_bounds[k]) * self.total_length
        return k, np.minimum(np.maximum(t, 0.0), self.lengths[k])

    def s_of(self, segment: int, t: float) -> float:
        """Backbone coordinate of the point at offset t [m] along a segment."""
        # s_bounds as Python floats: the same sum as the array's element's, without numpy's
        # scalar arithmetic (the polish's and the tracking step's hot path).
        return float(self._s_bounds_list[segment] + t / self.total_length)

    def point(self, q, s: float, state: BackboneState | None = None) -> np.ndarray:
        """[m] (3,) World position of the backbone point at s."""
        state = state or self.backbone(q)
        k, t = self.locate(s)
        return state.origin[k] + t * state.R_world_segment[k, :, 2]

    def point_jacobian(self, q, s: float, state: BackboneState | None = None) -> np.ndarray:
        """(3, nv) Linear Jacobian of the backbone point at s (fixed to its link), world."""
        state = state or self.backbone(q)
        k, t = self.locate(s)
        z = state.R_world_segment[k, :, 2]
        J_ang = state.W_world * state.support[k]
        J_lin = (state.V_world + np.cross(state.W_world.T, state.origin[k]).T) * state.support[k]
        return J_lin - np.cross(t * z, J_ang.T).T

    def direction(self, q, s: float, phi: float, state: BackboneState | None = None) -> np.ndarray:
        """(3,) Unit force direction u(s, phi) = cos(phi) x + sin(phi) y of the segment at s."""
        state = state or self.backbone(q)
        k, _ = self.locate(s)
        R = state.R_world_segment[k]
        return np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]

    def segment_at(self, s: float) -> Segment:
        """The segment that holds backbone coordinate s."""
        k, _ = self.locate(s)
        return self.segments[int(k)]

    def __repr__(self) -> str:
        kind = "planar" if self.is_planar else "spatial"
        return (
            f"RobotModel({self.name!r}, nv={self.nv}, {len(self.segments)} segments, "
            f"{self.total_length:.3f} m backbone, {kind})"
        )

    # ------------------------------------------------------------------ many at once
    def states_for(self, qs) -> list[BackboneState]:
        """The :class:`BackboneState` of each configuration of ``qs`` (n, nq) [rad]: one
        Pinocchio call each, the numpy work of :meth:`backbone` for all at once (the same
        operations on the same operands: the same bits row by row, tests/test_batch.py),
        each state its own read-only arrays. Hand one to the estimator with
        ``ContactEstimator.update(q, tau_ext, state=...)`` (:meth:`keep_state`).

        Raises:
            EstimatorError: ``qs`` not a finite (n, nq) array.
        """
        try:
            qs = np.array(qs, dtype=float)
        except (TypeError, ValueError) as exc:
            raise EstimatorError(f"qs: expected an (n, {self.nq}) array of joint positions "
                                 f"[rad], got {type(qs).__name__}") from exc
        if qs.ndim != 2 or qs.shape[1] != self.nq or not np.isfinite(qs).all():
            raise EstimatorError(f"qs: expected a finite (n, {self.nq}) array of joint "
                                 f"positions [rad], got shape {qs.shape}"
                                 + ("" if qs.ndim != 2 or np.isfinite(qs).all() else
                                    " with NaN or inf"))
        n, nseg, nv, joints = len(qs), len(self.segments), self.nv, self._joint_list
        Tj, J = np.empty((n, len(joints), 4, 4)), np.empty((n, 6, nv))
        for i in range(n):  # _frames and _jacobian of each q
            pin.computeJointJacobians(self.model, self.data, qs[i])
            oMi = self.data.oMi.tolist()
            Tj[i] = [oMi[j].homogeneous for j in joints]
            J[i] = self._jacobian()
        if self._seg_joint_index is not None:
            Tj = Tj[:, self._seg_joint_index]
        T = Tj @ self._T_joint_frame  # (n, nseg, 4, 4); then _backbone's steps, batched
        o, R, V, W = T[:, :, :3, 3], T[:, :, :3, :3], J[:, :3], J[:, 3:]
        Rxy = R[:, :, :, :2].transpose(0, 1, 3, 2)
        E = np.empty((n, nseg, 4, nv))
        SW = ((o @ _SKEW_MAP).reshape(n, 3 * nseg, 3) @ W).reshape(n, nseg, 3, nv)
        np.matmul(Rxy, V[:, None] - SW, out=E[:, :, :2])
        np.matmul(Rxy, W[:, None], out=E[:, :, 2:])
        E *= self._support_rows
        out = []
        for i in range(n):  # its own arrays: a state kept does not keep the whole block
            qi, Ti, Ei, Ji = qs[i].copy(), T[i].copy(), E[i].copy(), J[i].copy()
            for a in (qi, Ti, Ei, Ji):
                a.setflags(write=False)
            out.append(BackboneState(q=qi, origin=Ti[:, :3, 3], R_world_segment=Ti[:, :3, :3],
                                     E=Ei, V_world=Ji[:3], W_world=Ji[3:],
                                     support=self._support_mask))
        return out

    def keep_state(self, state: BackboneState) -> None:
        """Make ``state`` (one of :meth:`states_for`'s) the robot's last: the next
        ``backbone_checked`` of a q with the bits of ``state.q`` hands it, as after
        ``backbone(q)``. Raises EstimatorError for a state not of this robot."""
        if not isinstance(state, BackboneState) or state.support is not self._support_mask:
            raise EstimatorError(f"state: expected a BackboneState of this robot ({self.name}, "
                                 f"RobotModel.states_for), got "
                                 + ("one of another robot" if isinstance(state, BackboneState)
                                    else type(state).__name__))
        self._last_state = state


@dataclass(frozen=True)
class MeshCylinder:
    """A cylinder fitted to a collision mesh, in the mesh's own frame (scale applied)."""

    T_mesh_cylinder: pin.SE3
    """The cylinder's centre frame; its z axis runs along the cylinder."""
    length: float
    """[m] Length along z."""
    radius: float
    """[m]"""


def _check_urdf_sizes(path: Path) -> None:
    """ModelError for a collision cylinder / capsule with a non-finite or non-positive
    size (urdfdom drops such an element with a warning: the link would vanish)."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return  # Pinocchio's own parse reports it
    for link in root.iter("link"):
        for geom in link.findall("collision/geometry/*"):
            for attr in ("radius", "length"):
                text = geom.get(attr)
                try:
                    ok = text is None or (math.isfinite(float(text)) and float(text) > 0)
                except ValueError:
                    ok = False
                if not ok:
                    raise ModelError(f"{path}: link {link.get('name')!r}: {geom.tag} {attr}="
                                     f"{text!r}: expected a finite size > 0 [m]")


def _cylinder_segments(model: pin.Model, geom_model: pin.GeometryModel, path: Path) -> list[dict]:
    """One segment dict per cylinder/capsule geom on a moving body, in kinematic order."""
    segments = []
    for go in geom_model.geometryObjects:
        kind = type(go.geometry).__name__
        if kind not in ("Cylinder", "Capsule") or go.parentJoint == 0:
            continue
        half = float(go.geometry.halfLength)
        radius = float(go.geometry.radius)
        if not (0 < half < math.inf and 0 < radius < math.inf):
            raise ModelError(f"{path}: geom {go.name!r}: expected a finite size > 0 [m], got "
                             f"radius {radius:g}, half-length {half:g}")
        segments.append(_segment(model, go, go.placement, half, radius, len(segments)))
    segments.sort(key=lambda seg: seg["order"])
    return segments


def _segment(model: pin.Model, go, T_joint_centre: pin.SE3, half: float, radius: float,
             n: int) -> dict:
    # Move the geom frame from the cylinder's centre to its base end.
    placement = T_joint_centre * pin.SE3(np.eye(3), np.array([0.0, 0.0, -half]))
    return dict(
        body=model.frames[go.parentFrame].name,
        geom=go.name,
        joint_id=int(go.parentJoint),
        placement=placement,
        length=2.0 * half,
        radius=radius,
        order=(int(go.parentJoint), n),
    )


def _mesh_segments(model, geom_model, segments: list[dict], fit_mesh) -> list[dict]:
    """Segments fitted to the mesh geoms of the links that have no cylinder."""
    have = {seg["body"] for seg in segments}
    out = []
    for go in geom_model.geometryObjects:
        body = model.frames[go.parentFrame].name
        is_mesh = type(go.geometry).__name__.startswith(("BVHModel", "Convex"))
        if go.parentJoint == 0 or body in have or not is_mesh:
            continue  # boxes and spheres (meshPath "BOX", ...) are not fitted
        fit = fit_mesh(str(go.meshPath), np.array(go.meshScale, dtype=float))
        if fit is None:
            continue
        if not (fit.length > 0 and fit.radius > 0):
            raise ModelError(f"mesh {go.meshPath!r}: fitted cylinder has non-positive size")
        out.append(_segment(model, go, go.placement * fit.T_mesh_cylinder, 0.5 * fit.length,
                            fit.radius, len(segments) + len(out)))
    return out
