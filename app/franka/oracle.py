"""What the torques allow at best: on which links *some* force of a model explains them.

An identifiability oracle, independent of the estimator's code (MuJoCo's Jacobians, its own
search): for one measurement (q, tau) and every link, the smallest squared residual
``min |tau - J_p(q)^T F|^2`` over points p on the link's cylinder geoms (offset t along the
axis within the geom's inner 90 %, angle phi all round, radius the geom's +- ``dr``) and
forces F in the friction cone of ``mu`` about the inward normal (any magnitude). A link whose
minimum is within the noise *explains* the torques: no method that uses this model can tell
it from the touched link on this measurement. So

* the set of links that explain the torques is a lower bound on what an answer covering the
  true link must name (a link with few joints above it leaves a torque on those joints only:
  a force on link 2 of a 7-joint arm moves two numbers, and whole stretches of links 1-3
  produce them);
* where another link explains the torques as well as the touched one, a "best link" is a
  guess between them.

``python -m benchmarks.identifiability`` prints it per link on the stress mix and per Franka
touch; the Franka report (app/franka/report) quotes it touch by touch. Units: metres,
newtons, N m; ``tau`` (nv,).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["LinkFits", "link_fits", "model_geoms"]

T_STEP = 0.005
"""[m] Axial grid step of the coarse search."""
PHI_STEPS = 36
"""Angles round the cylinder of the coarse search (10 deg)."""
CONE_STEPS = 72
"""Azimuths of the cone's boundary (5 deg)."""


@dataclass(frozen=True)
class LinkFits:
    """The smallest squared residual [N^2 m^2] per link (link number -> value)."""

    residual: dict
    """link -> min |tau - J^T F|^2 over the link's points and the cone's forces."""
    tau_sq: float
    """|tau|^2, the residual of no force."""

    def within(self, threshold: float) -> tuple[int, ...]:
        """The links whose residual is at most ``threshold`` [N^2 m^2], sorted."""
        return tuple(sorted(k for k, r in self.residual.items() if r <= threshold))

    def best(self) -> int:
        """The link of the smallest residual."""
        return min(self.residual, key=self.residual.get)


def _cone_fit(A: np.ndarray, tau: np.ndarray, mu: float) -> np.ndarray:
    """(N,) min |tau - A_n x|^2 over x = (f_n, f_z, f_c) in the cone
    sqrt(f_z^2 + f_c^2) <= mu f_n, for A (N, nv, 3): the unconstrained least squares if it
    lies in the cone, else the best ray of the cone's boundary (or no force)."""
    G = np.einsum("nji,njk->nik", A, A)
    b = np.einsum("nji,j->ni", A, tau)
    x = np.linalg.solve(G + 1e-12 * np.eye(3), b[..., None])[..., 0]
    tt = float(tau @ tau)
    free = tt - np.einsum("ni,ni->n", x, b)
    inside = (x[:, 0] >= 0) & (np.hypot(x[:, 1], x[:, 2]) <= mu * x[:, 0])
    a = np.linspace(0.0, 2 * np.pi, CONE_STEPS, endpoint=False)
    explained, a_best = _rays(A, tau, mu, np.broadcast_to(a, (len(A), len(a))))
    step = a[1] - a[0]
    for _ in range(4):  # finer about the best ray: 5 deg / 4^4, an error ~1e-6 of |tau|^2
        near = a_best[:, None] + np.linspace(-step, step, 9)[None]
        more, a_more = _rays(A, tau, mu, near)
        better = more > explained
        explained, a_best = np.where(better, more, explained), np.where(better, a_more, a_best)
        step /= 4
    edge = tt - explained
    return np.where(inside, np.maximum(free, 0.0), edge)


def _rays(A: np.ndarray, tau: np.ndarray, mu: float, a: np.ndarray) -> tuple:
    """((N,) the most of |tau|^2 a ray of the cone's boundary explains, (N,) its azimuth)
    over azimuths a (N, M), the best amplitude >= 0 along each ray."""
    rays = np.stack([np.ones_like(a), mu * np.cos(a), mu * np.sin(a)], axis=1)  # (N, 3, M)
    V = np.einsum("nji,nim->njm", A, rays)
    vt = np.einsum("njm,j->nm", V, tau)
    vv = np.einsum("njm,njm->nm", V, V)
    gain = np.where(vt > 0, vt**2 / np.maximum(vv, 1e-300), 0.0)
    k = np.argmax(gain, axis=1)
    idx = np.arange(len(a))
    return gain[idx, k], a[idx, k]


def _geom_fit(m, d, g: int, tau: np.ndarray, mu: float, dr: float,
              t_lim: tuple[float, float], t: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(len(t)*len(phi)*3,) residuals of the cone fits at the grid (t, phi, r0 - dr, r0,
    r0 + dr) of geom g (MuJoCo's posed data d)."""
    half, r0 = m.geom_size[g][1], m.geom_size[g][0]
    R = d.geom_xmat[g].reshape(3, 3)
    z = R[:, 2]
    base = d.geom_xpos[g] - half * z
    body = int(m.geom_bodyid[g])
    jp0, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jp0, jr, body)
    xb = d.xpos[body]
    tt, pp, rr = np.meshgrid(np.clip(t, *t_lim), phi,
                             np.maximum(0.005, r0 + np.array([-dr, 0.0, dr])), indexing="ij")
    tt, pp, rr = tt.ravel(), pp.ravel(), rr.ravel()
    u = np.cos(pp)[:, None] * R[:, 0] + np.sin(pp)[:, None] * R[:, 1]  # (N, 3) inward force
    p = base + tt[:, None] * z - rr[:, None] * u  # the point on the shell
    # J_p = J_0 + omega x (p - x_body), per joint: (N, 3, nv)
    Jp = jp0[None] + np.cross(jr.T[None], (p - xb)[:, None, :]).transpose(0, 2, 1)
    B = np.stack([u, np.broadcast_to(z, u.shape), np.cross(z, u)], axis=2)  # (N, 3, 3)
    A = np.einsum("nkj,nki->nji", Jp, B)  # (N, nv, 3): torque of the local force
    return _cone_fit(A, tau, mu), tt, pp


def _geom_min(m, d, g: int, tau: np.ndarray, mu: float, dr: float) -> float:
    """Coarse grid over the geom's inner 90 %, then two finer grids about the best point."""
    half = m.geom_size[g][1]
    lim = (0.05 * 2 * half, 0.95 * 2 * half)
    n_t = max(4, int(np.ceil((lim[1] - lim[0]) / T_STEP)) + 1)
    t = np.linspace(*lim, n_t)
    phi = np.linspace(-np.pi, np.pi, PHI_STEPS, endpoint=False)
    res, tt, pp = _geom_fit(m, d, g, tau, mu, dr, lim, t, phi)
    step_t, step_p = t[1] - t[0], phi[1] - phi[0]
    for _ in range(2):
        i = int(np.argmin(res))
        t = tt[i] + np.linspace(-step_t, step_t, 9)
        phi = pp[i] + np.linspace(-step_p, step_p, 9)
        fine, ft, fp = _geom_fit(m, d, g, tau, mu, dr, lim, t, phi)
        res, tt, pp = (np.concatenate([res, fine]), np.concatenate([tt, ft]),
                       np.concatenate([pp, fp]))
        step_t, step_p = step_t / 4, step_p / 4
    return float(res.min())


_CYLINDERS = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


def model_geoms(path, segment_geoms, link_of) -> tuple:
    """(MuJoCo model, data, link -> geom ids) of an MJCF: its cylinder and capsule geoms
    named in ``segment_geoms`` (the estimator's segments), grouped by ``link_of(body name)``
    (links >= 1)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    geoms: dict = {}
    for g in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        if int(m.geom_type[g]) not in _CYLINDERS or name not in segment_geoms:
            continue
        link = link_of(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]))
        if link >= 1:
            geoms.setdefault(link, []).append(g)
    return m, mujoco.MjData(m), geoms


def link_fits(m, d, geoms: dict, q: np.ndarray, tau: np.ndarray, mu: float = 0.5,
              dr: float = 0.005) -> LinkFits:
    """Every link's smallest residual for (q, tau).

    Args:
        m, d: a MuJoCo model of the arm and a data of it (d is posed at q here).
        geoms: link number -> MuJoCo geom ids of its cylinders / capsules.
        q: [rad] (nq,); tau: [N m] (nv,) the torques to explain.
        mu: friction coefficient of the cone (0: the normal force only).
        dr: [m] the shell's radius may be off the geom's by up to this.
    """
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    tau = np.asarray(tau, dtype=float)
    res = {k: min(_geom_min(m, d, g, tau, mu, dr) for g in gs) for k, gs in geoms.items()}
    return LinkFits(residual=res, tau_sq=float(tau @ tau))
