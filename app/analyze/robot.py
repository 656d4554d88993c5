"""Robots for the analysis: the bundled MJCF robots by name, an MJCF or URDF file, or a robot
that the optional ``example-robot-data`` package ships (``example-robot-data:panda``).

URDF links whose collision geometry is only meshes get a cylinder fitted with trimesh (the
smallest enclosing cylinder, ``trimesh.bounds.minimum_cylinder``); :class:`MeshFit` reports
per link how well it fits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from app.robots import ROBOTS
from estimator import ModelError, RobotModel
from estimator.model import MeshCylinder

__all__ = ["ERD_PREFIX", "ERD_ROBOTS", "LoadedRobot", "MeshFit", "erd_root", "load_robot"]

ERD_PREFIX = "example-robot-data:"
ERD_ROBOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "z1": ("z1_description/urdf/z1.urdf", ("jointGripper",)),
    "xarm": ("xarm_description/urdf/xarm7.urdf", ()),
    "so_arm": ("so_arm_description/urdf/so101.urdf", ("gripper",)),
}
"""example-robot-data robots by name: (URDF under robots/, joints locked at 0)."""
_SURFACE_SAMPLES = 2000  # points sampled on a mesh surface for the fit report


@dataclass(frozen=True)
class MeshFit:
    """How well a fitted cylinder stands for one collision mesh."""

    mesh: str
    """Path of the mesh file."""
    radius: float
    """[m] Fitted radius."""
    length: float
    """[m] Fitted length."""
    volume_ratio: float
    """Mesh volume / cylinder volume (1: the mesh fills the cylinder)."""
    mean_distance: float
    """[m] Mean distance of points on the mesh surface to the cylinder's surface."""
    max_distance: float
    """[m] Largest such distance."""

    def line(self) -> str:
        return (f"{Path(self.mesh).name}: r = {1000 * self.radius:.0f} mm, "
                f"l = {1000 * self.length:.0f} mm, volume {100 * self.volume_ratio:.0f} % of "
                f"the cylinder, surface distance mean {1000 * self.mean_distance:.1f} mm, "
                f"max {1000 * self.max_distance:.1f} mm")


@dataclass(frozen=True)
class LoadedRobot:
    """A robot model and how its segments were made."""

    robot: RobotModel
    fits: tuple[MeshFit, ...] = ()
    """One per mesh-fitted segment (empty for MJCF and cylinder-only URDF)."""


class _MeshFitter:
    """The ``fit_mesh`` callback of RobotModel.from_urdf, keeping a report of each fit."""

    def __init__(self):
        self.fits: list[MeshFit] = []

    def __call__(self, mesh_path: str, scale: np.ndarray) -> MeshCylinder | None:
        import trimesh

        mesh = trimesh.load(mesh_path, force="mesh")
        mesh.apply_scale(scale)
        if len(mesh.vertices) < 4:
            return None
        cyl = trimesh.bounds.minimum_cylinder(mesh)
        T = np.asarray(cyl["transform"], dtype=float)  # mesh <- cylinder centre, z along
        radius, length = float(cyl["radius"]), float(cyl["height"])
        pts = trimesh.sample.sample_surface(mesh, _SURFACE_SAMPLES, seed=0)[0]
        local = (pts - T[:3, 3]) @ T[:3, :3]  # in the cylinder frame
        d_side = np.abs(radius - np.linalg.norm(local[:, :2], axis=1))
        d_cap = np.abs(0.5 * length - np.abs(local[:, 2]))
        dist = np.minimum(d_side, d_cap)
        volume = float(mesh.volume) if mesh.is_volume else float(mesh.convex_hull.volume)
        self.fits.append(MeshFit(
            mesh=mesh_path, radius=radius, length=length,
            volume_ratio=volume / (np.pi * radius**2 * length),
            mean_distance=float(dist.mean()), max_distance=float(dist.max()),
        ))
        return MeshCylinder(T_mesh_cylinder=pin.SE3(T[:3, :3], T[:3, 3]), length=length,
                            radius=radius)


def erd_root() -> Path | None:
    """``share/example-robot-data/robots`` of the installed example-robot-data, or None."""
    import importlib.metadata  # here: ~20 ms of a start-up that asks for no such robot

    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            full = Path(str(f.locate()))
            while full.name != "robots":
                full = full.parent
            return full
    return None


def load_robot(spec: str | Path, package_dirs: tuple[str | Path, ...] = ()) -> LoadedRobot:
    """A robot by name (lwr7, planar4, panda, ``example-robot-data:<name>``) or file
    (.xml MJCF, .urdf URDF).

    Raises:
        ModelError: unknown name, missing file or package, a model that does not load.
    """
    key = str(spec)
    if key in ROBOTS:
        return LoadedRobot(RobotModel.from_mjcf(ROBOTS[key]))
    if key.startswith(ERD_PREFIX):
        return _erd_robot(key[len(ERD_PREFIX):])
    path = Path(spec).expanduser()
    if path.suffix.lower() == ".xml":
        return LoadedRobot(RobotModel.from_mjcf(path))
    if path.suffix.lower() == ".urdf":
        return _urdf(path, (*package_dirs, path.parent, path.parent.parent), ())
    raise ModelError(
        f"robot: expected one of {sorted(ROBOTS)}, {ERD_PREFIX}<{'|'.join(ERD_ROBOTS)}>, or a "
        f".xml (MJCF) / .urdf file, got {key!r}"
    )


def _urdf(path: Path, package_dirs, lock) -> LoadedRobot:
    fitter = _MeshFitter()
    robot = RobotModel.from_urdf(path, package_dirs=package_dirs, lock_joints=lock,
                                 fit_mesh=fitter)
    return LoadedRobot(robot, tuple(fitter.fits))


def _erd_robot(name: str) -> LoadedRobot:
    if name not in ERD_ROBOTS:
        raise ModelError(f"robot: expected {ERD_PREFIX}<one of {sorted(ERD_ROBOTS)}>, "
                         f"got {ERD_PREFIX}{name}")
    root = erd_root()
    if root is None:
        raise ModelError(
            f"robot {ERD_PREFIX}{name}: the example-robot-data package is not installed "
            "(pip install 'torque-contact[robots]')"
        )
    rel, lock = ERD_ROBOTS[name]
    # package://example-robot-data/robots/... resolves against the prefix's share folder.
    return _urdf(root / rel, (root.parent.parent,), lock)
