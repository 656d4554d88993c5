r"""The ground truth of a contact: one type, one backbone projection, one radial-contact builder.

- :class:`Truth`: a known contact (a simulated one), in the estimator's coordinates (body,
  segment, s, t, phi) and in the world (axis point, surface point, force), with the joint
  torques that made it when known. The app, the recordings and the experiments score their
  estimates against it with :mod:`app.metrics` (location error: between surface points).
- :func:`project`: a world point onto the backbone (the cylinder axes) of one body or of the
  whole arm: ``(segment, t, s, axis point, distance)``.
- :func:`from_world`: the truth of a force at a world point on a body (a simulator's
  contact), through :func:`project`.
- :func:`radial_contact`: a force of ``f`` [N] at ``(segment, t, phi)``, its pose taken from
  MuJoCo's geoms and its torques from ``mujoco.mj_applyFT`` (:class:`app.sim.StaticSim`):
  an independent path from the estimator's Pinocchio kinematics.

Conventions (``../shared/reference/method.md``): segment k is a cylinder of radius ``r_k``
around ``origin_k + t z_k``, ``t`` in ``[0, length_k]`` [m]; the force angle ``phi`` gives
``u = cos(phi) x_k + sin(phi) y_k`` (the segment frame is the MJCF geom's, moved to the
cylinder's base end); a radial force ``f u`` enters the surface at ``axis - r_k u``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from estimator import BackboneState, RobotModel
from estimator.errors import check_vector

if TYPE_CHECKING:  # annotations only: the truth type and the projection need no MuJoCo
    from app.sim import StaticSim

__all__ = ["Projection", "Truth", "TruthError", "from_world", "project", "radial_contact"]


class TruthError(ValueError):
    """A bad ground truth: the message says what was expected and what came."""


def _ro(name: str, x, size: int | None) -> np.ndarray:
    """``x`` as a finite read-only float copy of shape (size,) (None: any 1-D length)."""
    if size is None:
        if np.ndim(x) != 1:
            raise TruthError(f"{name}: expected a 1-D vector, got shape {np.shape(x)}")
        size = len(x)
    a = check_vector(name, x, size, error=TruthError).astype(float, copy=True)
    a.setflags(write=False)
    return a


def _real(name: str, x, lo: float = -math.inf, hi: float = math.inf, unit: str = "") -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not (
        math.isfinite(x) and lo <= x <= hi
    ):
        span = f" in [{lo:g}, {hi:g}]" if math.isfinite(lo) or math.isfinite(hi) else ""
        raise TruthError(f"{name}: expected a finite number{span}{unit}, got {x!r}")
    return float(x)


def _wrap(phi: float) -> float:
    return float((phi + math.pi) % (2.0 * math.pi) - math.pi)


@dataclass(frozen=True)
class Truth:
    """A known contact, to score an estimate against (arrays read-only copies)."""

    body: str
    """MJCF name of the touched body."""
    segment: int
    """Backbone segment index of the touched cylinder."""
    s: float
    """Normalized backbone coordinate of the axis point, [0, 1]."""
    t: float
    """[m] Offset of the axis point along the segment from its base end, >= 0."""
    phi: float
    """[rad] Force angle in the segment frame (``u = cos phi x + sin phi y``), wrapped to
    [-pi, pi): the inward normal at the surface point for :func:`radial_contact` (a tilted
    force leans away from it); for :func:`from_world`, the direction of the force's part
    normal to the axis (of the inward normal when the force is zero)."""
    axis_point: np.ndarray
    """[m] (3,) The point on the cylinder axis, world frame."""
    surface_point: np.ndarray
    """[m] (3,) Where the force enters the surface, world frame (what the location error
    is measured to)."""
    force: np.ndarray
    """[N] (3,) Force on the robot, world frame."""
    tau: np.ndarray | None = None
    """[N m] (nv,) The joint torques it makes, when known (``mj_applyFT``), else None."""

    def __post_init__(self):
        if not isinstance(self.body, str) or not self.body:
            raise TruthError(f"Truth.body: expected an MJCF body name, got {self.body!r}")
        if isinstance(self.segment, bool) or not isinstance(self.segment, numbers.Integral) or (
            self.segment < 0
        ):
            raise TruthError(f"Truth.segment: expected an index >= 0, got {self.segment!r}")
        object.__setattr__(self, "segment", int(self.segment))
        object.__setattr__(self, "s", _real("Truth.s", self.s, 0.0, 1.0))
        object.__setattr__(self, "t", _real("Truth.t", self.t, 0.0, math.inf, " [m]"))
        object.__setattr__(self, "phi", _wrap(_real("Truth.phi", self.phi, unit=" [rad]")))
        for name in ("axis_point", "surface_point", "force"):
            object.__setattr__(self, name, _ro(f"Truth.{name}", getattr(self, name), 3))
        if self.tau is not None:
            object.__setattr__(self, "tau", _ro("Truth.tau", self.tau, None))

    @property
    def magnitude(self) -> float:
        """[N] |F|."""
        return float(np.linalg.norm(self.force))


@dataclass(frozen=True)
class Projection:
    """A world point's nearest point on the backbone (segment ends clamp)."""

    segment: int
    """Index of the nearest segment (ties: the lower index)."""
    t: float
    """[m] Offset of the nearest axis point along that segment, in [0, length]."""
    s: float
    """Normalized backbone coordinate of that axis point, [0, 1]."""
    axis_point: np.ndarray
    """[m] (3,) The nearest axis point, world frame."""
    distance: float
    """[m] From the point to the axis point (about the radius for a surface point)."""


def project(
    robot: RobotModel, q, point, *, body: str | None = None, state: BackboneState | None = None,
) -> Projection:
    """The nearest backbone point to ``point`` [m] (3,) at ``q`` [rad] (nq,).

    Each segment's axis is the line segment ``origin_k + t z_k``, ``t`` in ``[0, length_k]``;
    the point is projected onto each (the offset clamped to the segment) and the nearest wins.

    Args:
        robot: the estimator's model.
        q: [rad] (nq,) configuration.
        point: [m] (3,) world point.
        body: only this MJCF body's segments (None: the whole backbone).
        state: ``robot.backbone(q)`` when the caller has it.

    Raises:
        TruthError: a bad point, or a body without a backbone segment (the message lists
            those that have one).
    """
    p = _ro("point", point, 3)
    ks = [k for k, seg in enumerate(robot.segments) if body is None or seg.body == body]
    if not ks:
        bodies = sorted({seg.body for seg in robot.segments})
        raise TruthError(
            f"body: expected a body with a backbone segment, one of {bodies}; got {body!r}"
        )
    state = state if state is not None else robot.backbone(q)
    o = state.origin[ks]  # [m] (n, 3)
    z = state.R_world_segment[ks, :, 2]  # (n, 3)
    t = np.clip(np.einsum("ki,ki->k", p - o, z), 0.0, robot.lengths[ks])  # [m] (n,)
    foot = o + t[:, None] * z  # [m] (n, 3)
    dist = np.linalg.norm(p - foot, axis=1)
    i = int(np.argmin(dist))
    k = ks[i]
    return Projection(segment=k, t=float(t[i]), s=robot.s_of(k, float(t[i])),
                      axis_point=_ro("axis_point", foot[i], 3), distance=float(dist[i]))


def from_world(
    robot: RobotModel, q, body: str, point, force, *, tau=None,
    state: BackboneState | None = None,
) -> Truth:
    """The truth of ``force`` [N] (3,) on ``body`` at the world point ``point`` [m] (3,)
    (a simulator's contact): the point's :func:`project` ion onto that body's segments,
    phi the direction of the force in that segment's (x, y) axes (of the point's inward
    normal when the force is zero). ``point`` is kept as the surface point."""
    p = _ro("point", point, 3)
    f = _ro("force", force, 3)
    state = state if state is not None else robot.backbone(q)
    pr = project(robot, q, p, body=body, state=state)
    R = state.R_world_segment[pr.segment]
    inward = f if np.any(f) else pr.axis_point - p
    phi = float(np.arctan2(inward @ R[:, 1], inward @ R[:, 0]))
    return Truth(body=body, segment=pr.segment, s=pr.s, t=pr.t, phi=phi,
                 axis_point=pr.axis_point, surface_point=p, force=f, tau=tau)


def radial_contact(
    sim: StaticSim, robot: RobotModel, q, segment: int, t: float, phi: float, f: float,
    *, tilt: float = 0.0, toward: float = 0.5 * math.pi,
) -> Truth:
    r"""A force of ``f`` [N] at offset ``t`` [m] along segment ``segment``, angle ``phi``.

    The cylinder's pose comes from MuJoCo (``StaticSim.body_geoms``), the torques from
    ``StaticSim.torques`` (``mj_applyFT``); only the segment's body/geom names and, for a
    planar robot, the plane normal come from the estimator's model. The force is radial,
    ``f u``, unless ``tilt`` turns it off the inward normal:
    ``f (cos(tilt) u + sin(tilt) (cos(toward) z + sin(toward) z x u))``.

    Args:
        sim: MuJoCo of the same MJCF as ``robot``.
        robot: the estimator's model (segment names, s, the planar frame).
        q: [rad] (nq,) configuration.
        segment: backbone segment index.
        t: [m] axial offset from the segment's base end, in [0, length] (a point beyond
            the cylinder's ends is refused by ``StaticSim.torques``).
        phi: [rad] force angle (method.md's u(phi)).
        f: [N] |F| >= 0.
        tilt: [rad] angle from the inward normal (0: radial, the method's assumption).
        toward: [rad] the tangent it tilts toward: 0 along the axis z, pi/2 around it
            (``z x u``, the app's tilt slider).

    Raises:
        TruthError: a bad argument (segment, t, phi, f, tilt, toward), or the segment's geom
            is not in MuJoCo's model.
        SimError: the point is off the robot (``StaticSim.torques``).
    """
    if isinstance(segment, bool) or not isinstance(segment, numbers.Integral) or not (
        0 <= segment < len(robot.segments)
    ):
        raise TruthError(
            f"segment: expected an index in [0, {len(robot.segments)}), got {segment!r}"
        )
    seg = robot.segments[int(segment)]
    t = _real("t", t, unit=" [m]")  # beyond [0, length]: MuJoCo says "off the robot"
    phi, f = _real("phi", phi, unit=" [rad]"), _real("f", f, 0.0, math.inf, " [N]")
    tilt, toward = _real("tilt", tilt, unit=" [rad]"), _real("toward", toward, unit=" [rad]")
    geoms = {g.name: g for g in sim.body_geoms(seg.body, q)}
    if seg.geom not in geoms:
        raise TruthError(f"segment {segment}: expected MuJoCo geom {seg.geom!r} on body "
                       f"{seg.body!r}, found {sorted(geoms)}")
    g = geoms[seg.geom]
    R = g.R_world_geom  # (3, 3) columns x, y, z (axis), world
    z = R[:, 2]
    if robot.is_planar:
        y = np.asarray(robot.plane_normal, dtype=float)
        x = np.cross(y, z)
    else:
        x, y = R[:, 0], R[:, 1]
    axis = g.pos + (t - g.half_length) * z  # [m] (3,)
    u = math.cos(phi) * x + math.sin(phi) * y
    surface = axis - g.radius * u
    tangent = math.cos(toward) * z + math.sin(toward) * np.cross(z, u)
    force = f * (math.cos(tilt) * u + math.sin(tilt) * tangent)  # [N] (3,)
    tau = sim.torques(q, surface, force, seg.body)
    return Truth(body=seg.body, segment=int(segment), s=robot.s_of(int(segment), t), t=t,
                 phi=phi, axis_point=axis, surface_point=surface, force=force, tau=tau)
