r"""The static simulator: the joint torques of a force at a point (``mj_applyFT``) and sensor
noise (see :mod:`app.sim`)."""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from app.robots import resolve_robot
from estimator.errors import check_vector

__all__ = [
    "GeomPose",
    "MujocoWarning",
    "SimError",
    "StaticSim",
    "add_noise",
    "point_geom_distance",
]


class SimError(ValueError):
    """Bad input to the simulator: the message says what was expected and what came."""


class MujocoWarning(RuntimeWarning):
    """A warning MuJoCo raised (unstable simulation, full contact buffer, ...)."""


def _route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to Python's ``warnings`` instead of ``MUJOCO_LOG.TXT``.

    Without a user handler MuJoCo appends every warning to ``MUJOCO_LOG.TXT`` in the
    current directory (usually the repository root). A handler someone else installed
    is left alone.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(
            lambda msg: warnings.warn(f"MuJoCo: {msg}", MujocoWarning, stacklevel=2)
        )


# ---------------------------------------------------------------------------- checks
def _vector(name: str, x, size: int) -> np.ndarray:
    """``x`` as a finite float64 array of shape ``(size,)``, or SimError."""
    return check_vector(name, x, size, error=SimError)


def _gains(name: str, x, size: int) -> np.ndarray:
    """Controller gains: a scalar or (size,) of finite values >= 0, as a read-only array."""
    try:
        arr = np.broadcast_to(np.asarray(x, dtype=np.float64), (size,))
    except (TypeError, ValueError) as exc:
        raise SimError(f"{name}: expected a scalar or shape ({size},) gains, got {x!r}") from exc
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0)):
        raise SimError(f"{name}: expected finite gains >= 0, got {arr}")
    return _readonly(arr)


def _readonly(x) -> np.ndarray:
    arr = np.array(x, dtype=np.float64)  # a copy: callers' arrays stay theirs
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------- geometry
_GEOM_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}


@dataclass(frozen=True)
class GeomPose:
    """A primitive geom of a body, posed in the world at one configuration."""

    name: str
    """MJCF name of the geom ('' if unnamed)."""
    kind: str
    """'cylinder', 'capsule', 'sphere' or 'box'."""
    pos: np.ndarray
    """[m] (3,) Geom centre, world frame."""
    R_world_geom: np.ndarray
    """(3, 3) Geom axes in world coordinates (columns); a cylinder's axis is column 2."""
    size: np.ndarray
    """[m] (3,) MuJoCo's geom size: cylinder/capsule (radius, half length, -),
    sphere (radius, -, -), box (half x, half y, half z)."""

    @property
    def radius(self) -> float:
        """[m] Radius (cylinder, capsule, sphere)."""
        return float(self.size[0])

    @property
    def half_length(self) -> float:
        """[m] Half length along the local z axis (cylinder, capsule); box: half z."""
        return float(self.size[1] if self.kind in ("cylinder", "capsule") else self.size[2])


def point_geom_distance(geom: GeomPose, point) -> float:
    """[m] Distance from a world point to a solid primitive geom; 0 on or inside it.

    Analytic per kind, in the geom frame with local point ``(x, y, z)``:
    cylinder ``hypot(max(rho - r, 0), max(|z| - h, 0))`` with ``rho = hypot(x, y)``;
    capsule: distance to the axis segment minus r; sphere ``|p| - r``; box: the norm of
    the positive part of ``|p| - half``.
    """
    p = geom.R_world_geom.T @ (np.asarray(point, dtype=float) - geom.pos)  # [m] (3,) geom frame
    size = geom.size
    if geom.kind == "cylinder":
        dr = max(math.hypot(p[0], p[1]) - size[0], 0.0)
        dz = max(abs(p[2]) - size[1], 0.0)
        return math.hypot(dr, dz)
    if geom.kind == "capsule":
        z = min(max(p[2], -size[1]), size[1])
        return max(math.hypot(p[0], p[1], p[2] - z) - size[0], 0.0)
    if geom.kind == "sphere":
        return max(float(np.linalg.norm(p)) - size[0], 0.0)
    if geom.kind == "box":
        return float(np.linalg.norm(np.maximum(np.abs(p) - size, 0.0)))
    raise SimError(
        f"geom {geom.name!r}: expected one of {sorted(set(_GEOM_KINDS.values()))}, "
        f"got kind {geom.kind!r}"
    )


# ---------------------------------------------------------------------------- static torques
class StaticSim:
    """Joint torques of a force at a point on a link, from MuJoCo alone.

    ``torques`` computes ``tau = J(q, p)^T F`` with ``mujoco.mj_applyFT`` after
    ``mj_kinematics`` and ``mj_comPos`` (what ``mj_jac`` needs); nothing of the estimator
    is used, so the two paths check each other.

    Args:
        robot_path: a robot name from :data:`app.robots.ROBOTS` or a path to an MJCF file.
    """

    def __init__(self, robot_path: str | Path):
        _route_mujoco_warnings()
        self.path = resolve_robot(robot_path)
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except ValueError as exc:  # mujoco raises ValueError on XML errors
            raise SimError(
                f"robot model {str(self.path)!r}: MuJoCo could not load it: {exc}"
            ) from exc
        self.data = mujoco.MjData(self.model)
        self.nq = int(self.model.nq)
        self.nv = int(self.model.nv)
        self.body_names: tuple[str, ...] = tuple(
            self.model.body(b).name for b in range(1, self.model.nbody)
        )
        self._q = self.model.qpos0.copy()  # [rad] (nq,) configuration the data is posed at
        self._pose(self._q)

    # -------------------------------------------------------------- helpers
    def _pose(self, q: np.ndarray) -> None:
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)  # mj_jac (inside mj_applyFT) needs subtree_com
        self._q = q.copy()

    def _check_q(self, q) -> np.ndarray:
        return _vector("q", q, self.nq)

    def body_id(self, body: str) -> int:
        """MuJoCo id of a body by MJCF name; SimError listing the bodies if unknown."""
        if not isinstance(body, str) or body not in self.body_names:
            raise SimError(f"body: expected one of {list(self.body_names)}, got {body!r}")
        return int(self.model.body(body).id)

    def body_geoms(self, body: str, q=None) -> tuple[GeomPose, ...]:
        """The primitive geoms (cylinder, capsule, sphere, box) of a body, posed in the world.

        Args:
            body: MJCF body name.
            q: [rad] (nq,) configuration; None keeps the last one used (initially qpos0).
        """
        b = self.body_id(body)
        if q is not None:
            self._pose(self._check_q(q))
        m, d = self.model, self.data
        out = []
        for g in np.flatnonzero(m.geom_bodyid == b):
            kind = _GEOM_KINDS.get(int(m.geom_type[g]))
            if kind is None:
                continue
            out.append(
                GeomPose(
                    name=m.geom(g).name,
                    kind=kind,
                    pos=_readonly(d.geom_xpos[g]),
                    R_world_geom=_readonly(d.geom_xmat[g].reshape(3, 3)),
                    size=_readonly(m.geom_size[g]),
                )
            )
        return tuple(out)

    def distance_to_body(self, body: str, point, q=None) -> float:
        """[m] Distance from a world point to the union of a body's primitive geoms (0 inside)."""
        point = _vector("point", point, 3)
        geoms = self.body_geoms(body, q)
        if not geoms:
            raise SimError(
                f"body {body!r}: expected at least one cylinder/capsule/sphere/box geom to "
                "check the point against, found none"
            )
        return min(point_geom_distance(g, point) for g in geoms)

    # -------------------------------------------------------------- the torques
    def torques(self, q, point, force, body: str, max_distance: float = 0.01) -> np.ndarray:
        """[N m] (nv,) Joint torques ``J^T F`` of a force F at a world point on a body.

        Args:
            q: [rad] (nq,) configuration.
            point: [m] (3,) application point, world frame; must lie on or inside the
                body's geoms, within ``max_distance``.
            force: [N] (3,) force acting on the robot, world frame.
            body: MJCF name of the body the point is fixed to.
            max_distance: [m] how far the point may be from the body's geoms.

        Raises:
            SimError: bad shapes, non-finite values, an unknown body (the message lists
                the bodies), or a point off the robot (the message gives the distance).
        """
        q = self._check_q(q)
        point = _vector("point", point, 3)
        force = _vector("force", force, 3)
        if not (
            isinstance(max_distance, numbers.Real)
            and math.isfinite(max_distance)
            and max_distance >= 0
        ):
            raise SimError(
                f"max_distance: expected a finite distance >= 0 [m], got {max_distance!r}"
            )
        b = self.body_id(body)
        self._pose(q)
        dist = self.distance_to_body(body, point)
        if dist > max_distance:
            raise SimError(
                f"point: expected a point on or inside body {body!r}'s geoms (within "
                f"max_distance={max_distance} m), got a point {dist:.4f} m away from them "
                f"(a point off the robot): {point}"
            )
        qfrc = np.zeros(self.nv)  # [N m] (nv,) mj_applyFT adds into it
        mujoco.mj_applyFT(self.model, self.data, force, np.zeros(3), point, b, qfrc)
        return qfrc


# ---------------------------------------------------------------------------- noise
def add_noise(
    tau,
    snr_db: float | None = None,
    sigma: float | None = None,
    rng: np.random.Generator | int | None = None,
) -> tuple[np.ndarray, float]:
    r"""White Gaussian noise on a torque vector, by SNR in dB or by a fixed sigma.

    By SNR: ``sigma = rms(tau) / 10**(snr_db / 20)`` with ``rms(tau) = sqrt(mean(tau**2))``,
    MATLAB's ``awgn(tau, snr_db, 'measured')`` (so 20 dB means sigma = rms / 10).

    Args:
        tau: [N m] (n,) noise-free torques.
        snr_db: [dB] signal-to-noise ratio, a finite real number.
        sigma: [N m] fixed standard deviation >= 0. Give at most one of snr_db, sigma;
            neither returns a copy of tau and sigma 0.
        rng: a seeded ``np.random.Generator`` (or an int seed); None draws fresh entropy
            (not reproducible).

    Returns:
        ``(tau_noisy [N m] (n,), sigma_used [N m])``.

    Raises:
        SimError: both snr_db and sigma given, a non-numeric / NaN / infinite snr_db, a
            negative or non-finite sigma, or a non-finite tau.
    """
    try:
        tau = np.asarray(tau, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SimError(f"tau: expected a numeric array [N m], got {type(tau).__name__}") from exc
    if tau.ndim != 1 or not np.all(np.isfinite(tau)):
        raise SimError(f"tau: expected a finite 1-D array [N m], got shape {tau.shape}: {tau}")
    if snr_db is not None and sigma is not None:
        raise SimError(
            f"noise: expected snr_db or sigma, not both; got snr_db={snr_db!r}, sigma={sigma!r}"
        )
    if snr_db is not None:
        if isinstance(snr_db, bool) or not isinstance(snr_db, numbers.Real) or not math.isfinite(
            snr_db
        ):
            raise SimError(
                f"snr_db: expected a finite real number of decibels (e.g. 20 for "
                f"sigma = rms/10; pass None for no noise), got {snr_db!r}"
            )
        rms = float(np.sqrt(np.mean(tau**2))) if tau.size else 0.0  # [N m]
        sigma_used = rms / 10.0 ** (float(snr_db) / 20.0)
    elif sigma is not None:
        if isinstance(sigma, bool) or not isinstance(sigma, numbers.Real) or not (
            math.isfinite(sigma) and sigma >= 0
        ):
            raise SimError(f"sigma: expected a finite standard deviation >= 0 [N m], got {sigma!r}")
        sigma_used = float(sigma)
    else:
        return tau.copy(), 0.0
    if not isinstance(rng, np.random.Generator):
        if rng is not None and (isinstance(rng, bool) or not isinstance(rng, numbers.Integral)):
            raise SimError(f"rng: expected a np.random.Generator, an int seed or None, got {rng!r}")
        rng = np.random.default_rng(rng)
    return tau + rng.normal(0.0, sigma_used, size=tau.shape), sigma_used
