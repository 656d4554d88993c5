"""The stress bench's truth: MuJoCo contacts on links 4-7 of a robot (mj_applyFT on a copy of
its MJCF), with the perturbations a real arm adds (``benchmarks.stress`` describes each):
a friction cone, a bias left after taring, model error, a contact patch, sensor noise, a
second push; and "real": a tilt within the cone of mu 0.5, the shell +-5 mm off the modelled
radius, a bias of 0.03 N m per joint (random sign) and 30 dB noise (the mix issue 20 chooses
the default for real torques on, over every moving link with ``min_link=1``).
``benchmarks.stress``, ``benchmarks.real_torques`` and tests/test_stress.py use it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from app.franka.estimates import link_of
from estimator import RobotModel

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {"lwr7": REPO / "assets" / "lwr7" / "lwr7.xml",
          "panda": REPO / "assets" / "panda" / "panda.xml"}
MU = 0.5  # friction coefficient of the cone perturbation
BIAS = (0.01, 0.05)  # [N m] per-joint offset magnitude after taring
LENGTH_ERR = 0.002  # [m] body offsets longer/shorter by up to this
RADIUS_ERR = 0.005  # [m] cylinder radius off by up to this
SHELL_ERR = 0.003  # [m] the force's point off the (perturbed) shell by up to this
REAL_BIAS = 0.03  # [N m] per-joint offset of the "real" mix (random sign)
PATCH = (0.02, 0.03)  # [m] diameter of the contact patch
PATCH_POINTS = 9
CYL = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


@dataclass(frozen=True)
class Case:
    """One perturbed contact and its truth."""

    q: np.ndarray  # [rad] (nq,)
    tau: np.ndarray  # [N m] (nv,) what the estimator sees
    sigma: float  # [N m] the sensor noise added (0: none)
    link: int  # the touched link
    s: float  # the truth's backbone coordinate in the estimator's (nominal) model
    axis_point: np.ndarray  # [m] (3,) true axis point (centre of the patch), world
    force: np.ndarray  # [N] (3,) total true force


class Truth:
    """MuJoCo contacts on links 4-7 of one robot, with the perturbations above."""

    def __init__(self, path: Path, robot: RobotModel, min_link: int = 4):
        """``min_link``: contacts on links >= this (4: links 4-7; 1: every moving link)."""
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        self.body_pos0 = self.m.body_pos.copy()
        self.seg = {s.geom: s for s in robot.segments}
        self.L = robot.total_length
        name = lambda g: mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
        body = lambda g: mujoco.mj_id2name(  # noqa: E731
            self.m, mujoco.mjtObj.mjOBJ_BODY, self.m.geom_bodyid[g])
        self.geoms = [g for g in range(self.m.ngeom) if int(self.m.geom_type[g]) in CYL
                      and name(g) in self.seg and link_of(body(g)) >= min_link]
        self.names = {g: name(g) for g in self.geoms}
        self.links = {g: link_of(body(g)) for g in self.geoms}
        lengths = np.array([2 * self.m.geom_size[g][1] for g in self.geoms])
        self.p_geom = lengths / lengths.sum()

    def case(self, pert: str, rng: np.random.Generator) -> Case:
        m, d = self.m, self.d
        on = ({"cone", "bias", "model", "patch"} if pert.startswith("all")
              else {"cone", "shell", "bias"} if pert == "real" else {pert})
        db = (20.0 if pert in ("noise20", "all20") else 30.0 if pert == "real"
              else 40.0 if pert in ("noise40", "all", "two") else None)
        lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
        q = 0.5 * (lo + hi) + 0.4 * (hi - lo) * rng.uniform(-1, 1, m.nq)
        g = int(rng.choice(self.geoms, p=self.p_geom))
        half, radius = m.geom_size[g][1], m.geom_size[g][0]
        t = rng.uniform(0.05, 0.95) * 2 * half
        phi = rng.uniform(-np.pi, np.pi)
        f_n = rng.uniform(10.0, 30.0)
        m.body_pos[:] = self.body_pos0
        if "model" in on:
            self._perturb_lengths(rng)
            radius = max(0.005, radius + rng.uniform(-RADIUS_ERR, RADIUS_ERR))
        if "shell" in on:  # the shell +-5 mm off the modelled cylinder, nothing else
            radius = max(0.005, radius + rng.uniform(-RADIUS_ERR, RADIUS_ERR))
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        R = d.geom_xmat[g].reshape(3, 3)
        z = R[:, 2]
        base = d.geom_xpos[g] - half * z
        w_z, w_c = 0.0, 0.0
        if "cone" in on:
            a, rad = rng.uniform(0, 2 * np.pi), MU * np.sqrt(rng.uniform())
            w_z, w_c = rad * np.cos(a), rad * np.sin(a)
        if "patch" in on:
            rho = 0.5 * rng.uniform(*PATCH) * np.sqrt(rng.uniform(size=PATCH_POINTS))
            ang = rng.uniform(0, 2 * np.pi, PATCH_POINTS)
            offs = list(zip(rho * np.cos(ang), rho * np.sin(ang) / radius, strict=True))
        else:
            offs = [(0.0, 0.0)]
        tau = np.zeros(m.nv)
        F_total = np.zeros(3)
        for dt, dphi in offs:  # axial offset [m], angle about the axis [rad]
            u = np.cos(phi + dphi) * R[:, 0] + np.sin(phi + dphi) * R[:, 1]
            point = base + (t + dt) * z - radius * u
            if "model" in on:
                point = point + SHELL_ERR * rng.uniform() * _unit(rng.normal(size=3))
            F = f_n / len(offs) * (u + w_z * z + w_c * np.cross(z, u))
            mujoco.mj_applyFT(m, d, F, np.zeros(3), point, m.geom_bodyid[g], tau)
            F_total += F
        axis_point = base + t * z
        if pert == "two":
            tau = tau + self._second_push(rng, axis_point)
        m.body_pos[:] = self.body_pos0
        if "bias" in on:
            size = REAL_BIAS if pert == "real" else rng.uniform(*BIAS, m.nv)
            tau = tau + rng.choice([-1.0, 1.0], m.nv) * size
        sigma = 0.0
        if db is not None:
            sigma = float(np.sqrt(np.mean(tau**2)) / 10 ** (db / 20))
            tau = tau + rng.normal(0.0, sigma, m.nv)
        seg = self.seg[self.names[g]]
        return Case(q, tau, sigma, self.links[g], seg.s_start + t / self.L, axis_point, F_total)

    def _second_push(self, rng: np.random.Generator, first: np.ndarray) -> np.ndarray:
        """[N m] (nv,) A second normal push of 10-30 N on links 4-7, its axis point 5 cm or
        more from ``first`` (mj_applyFT at the posed data)."""
        m, d = self.m, self.d
        while True:
            g = int(rng.choice(self.geoms, p=self.p_geom))
            half, radius = m.geom_size[g][1], m.geom_size[g][0]
            R = d.geom_xmat[g].reshape(3, 3)
            axis = d.geom_xpos[g] + (rng.uniform(0.05, 0.95) * 2 - 1) * half * R[:, 2]
            phi = rng.uniform(-np.pi, np.pi)
            if np.linalg.norm(axis - first) >= 0.05:
                break
        u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
        tau = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, rng.uniform(10.0, 30.0) * u, np.zeros(3), axis - radius * u,
                          m.geom_bodyid[g], tau)
        return tau

    def _perturb_lengths(self, rng: np.random.Generator) -> None:
        """Every moving body's offset in its parent, longer or shorter by up to 2 mm."""
        for b in range(1, self.m.nbody):
            p = self.body_pos0[b]
            n = float(np.linalg.norm(p))
            if n > 1e-9:
                self.m.body_pos[b] = p * (1.0 + rng.uniform(-LENGTH_ERR, LENGTH_ERR) / n)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def geoms_by_link(truth: Truth) -> dict:
    """link -> the truth's cylinder geoms on it."""
    out: dict = {}
    for g in truth.geoms:
        out.setdefault(truth.links[g], []).append(g)
    return out
