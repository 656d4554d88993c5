"""The realistic mix's inputs, for the benchmarks (benchmarks.mix, cone, speed) and the tests:
MuJoCo pushes on every link's cylinder (``make_contacts``), white noise at a signal-to-noise
ratio (``noisy``), and a contact sliding along a link while the arm moves (``sliding_track``,
the estimator's own twin's torques). ``push_torque`` is benchmarks/golden.py's, written again
here on purpose: golden.py records other trees (run as a script with their package first on
the path) and so imports nothing of this tree but the estimator."""

from __future__ import annotations

import re

import mujoco
import numpy as np

from app.robots import ROBOTS

CYLINDRICAL = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


def link_number(body: str) -> int:
    """The link number a body name ends with ("panda_link5" -> 5)."""
    m = re.search(r"(\d+)$", body)
    return int(m.group(1)) if m else 0


def push_torque(m, d, q, g, rng, tilt: float, f: float) -> np.ndarray:
    """[N m] (nv,) MuJoCo's joint torques of a push of f [N] on geom g at q: a random point
    of its middle 90 %, a random direction normal to the axis, tilted by ``tilt`` [rad]
    toward a random tangent (rng draws: place, phi, tangent)."""
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    R = d.geom_xmat[g].reshape(3, 3)
    radius, half = m.geom_size[g][:2]
    axis = d.geom_xpos[g] + rng.uniform(-0.9, 0.9) * half * R[:, 2]
    phi = rng.uniform(-np.pi, np.pi)
    u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
    gamma = rng.uniform(-np.pi, np.pi)
    tangent = np.cos(gamma) * R[:, 2] + np.sin(gamma) * np.cross(R[:, 2], u)
    direction = np.cos(tilt) * u + np.sin(tilt) * tangent
    tau = np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, f * direction, np.zeros(3), axis - radius * u,
                      m.geom_bodyid[g], tau)
    return tau



def make_contacts(name: str, n: int, seed: int, links=None, tilt: float = 0.0, f: float = 20.0):
    """n contacts (q, tau, body) from MuJoCo alone, on cylinders of the given link numbers
    (all when None); ``tilt`` [rad] leans the force off the normal toward a random tangent."""
    m = mujoco.MjModel.from_xml_path(str(ROBOTS[name]))
    d = mujoco.MjData(m)
    geoms = []
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        if (int(m.geom_type[g]) in CYLINDRICAL and m.body_jntnum[m.geom_bodyid[g]] > 0
                and (links is None or link_number(body) in links)):
            geoms.append((g, body))
    rng = np.random.default_rng(seed)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    out = []
    while len(out) < n:
        q = 0.5 * (lo + hi) + 0.4 * (hi - lo) * rng.uniform(-1, 1, m.nq)
        g, body = geoms[rng.integers(len(geoms))]
        tau = push_torque(m, d, q, g, rng, tilt, f)
        if np.linalg.norm(tau) > 1e-3 * f:
            out.append((q, tau, body))
    return out


def noisy(tau, rng, snr_db=20.0):
    sigma = float(np.sqrt(np.mean(tau**2)) / 10 ** (snr_db / 20))
    return tau + rng.normal(0.0, sigma, tau.shape), sigma


def sliding_track(twin, q0, body, snr_db, rng, steps, static=False):
    """(sigma [N m], [(q, tau), ...]): a contact sliding 1 mm and 0.5 deg a step from a random
    point of link ``body`` (``twin``'s own torques, 15 N), the arm moving every joint by up to
    2e-4 rad a step from ``q0`` (or still with ``static``); seeded noise at ``snr_db`` (sigma
    = rms(tau) / 10^(snr/20) of the first step; None or 0: clean)."""
    seg = rng.choice([sg for sg in twin.segments if sg.body == body])
    s0 = seg.s_start + rng.uniform(0.1, 0.9) * (seg.s_end - seg.s_start)
    phi0 = rng.uniform(-np.pi, np.pi)
    s_dir = 1.0 if s0 < 0.5 else -1.0
    dq = np.zeros_like(q0) if static else rng.uniform(-2e-4, 2e-4, q0.shape)
    tau0 = twin.point_jacobian(q0, s0).T @ (15.0 * twin.direction(q0, s0, phi0))
    sigma = float(np.sqrt(np.mean(tau0**2)) / 10 ** (snr_db / 20)) if snr_db else 0.0
    track = []
    for i in range(steps):
        q = q0 + i * dq
        s = s0 + s_dir * i * 1e-3 / twin.total_length
        phi = phi0 + np.radians(0.5) * i
        tau = twin.point_jacobian(q, s).T @ (15.0 * twin.direction(q, s, phi))
        if sigma:
            tau = tau + rng.normal(0.0, sigma, tau.shape)
        track.append((q, tau))
    return sigma, track
