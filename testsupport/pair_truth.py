"""Two-contact ground truth from MuJoCo alone, and an independent scan for exact rival pairs.

``PairTruth.torques`` sums two ``mujoco.mj_applyFT`` forces (each on a cylinder's surface,
along its inward normal). ``PairTruth.exact_pairs`` finds every pair of axis points where
two forces across the axes make the torques exactly, by a path that shares no code with
the estimator: MuJoCo point Jacobians at each geom's axis ends (the point Jacobian is affine
along the axis), every pair of a dense axis grid solved by SVD least squares, each grid
minimum polished by scipy's bounded least squares. The two-contact benchmark and
tests/test_pair.py judge the estimator with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

CYLINDRICAL = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
SCAN_STEP = 0.005
"""[m] Axis spacing of the brute-force pair grid."""
EXACT = 1e-6
"""|tau - J^T F| / |tau| at or below this is an exact explanation."""
MAX_FORCE = 300.0
"""[N] A rival pair needing a larger force is no plausible touch (the estimator's
``max_force``): near a joint axis the least-squares force grows without bound, and such
'exact' pairs are found by neither a sensor nor the estimator's regularized fit."""


@dataclass(frozen=True, eq=False)  # holds arrays
class TrueContact:
    """One true contact: a force along the inward normal of a cylinder's surface."""

    geom: int
    """MuJoCo geom id."""
    body: str
    """MJCF name of the touched body."""
    axis_point: np.ndarray
    """[m] (3,) The point on the cylinder axis the force's line crosses, world frame."""
    surface_point: np.ndarray
    """[m] (3,) Where the force is applied (axis point - radius * u)."""
    force: np.ndarray
    """[N] (3,) Force on the robot, world frame."""
    tau: np.ndarray
    """[N m] (nv,) Its joint torques, mj_applyFT."""


class PairTruth:
    """MuJoCo truth for contacts on the cylinders of a robot's moving bodies."""

    def __init__(self, path: Path):
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        self.nv = int(self.m.nv)
        self.cyl = [g for g in range(self.m.ngeom) if int(self.m.geom_type[g]) in CYLINDRICAL
                    and self.m.body_jntnum[self.m.geom_bodyid[g]] > 0]

    def _pose(self, q) -> None:
        self.d.qpos[:] = q
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)  # mj_jac needs it

    def random_q(self, rng: np.random.Generator, shrink: float = 0.8) -> np.ndarray:
        """[rad] (nq,) Uniform within ``shrink`` of each joint's range around its middle."""
        lo, hi = self.m.jnt_range[:, 0], self.m.jnt_range[:, 1]
        return 0.5 * (lo + hi) + shrink * 0.5 * (hi - lo) * rng.uniform(-1, 1, self.m.nq)

    def contact(self, q, g: int, frac: float, phi: float, f: float) -> TrueContact:
        """A push of f [N] on geom g at fraction ``frac`` of its axis, along the inward normal
        u = cos(phi) x + sin(phi) y of the geom frame."""
        m, d = self.m, self.d
        self._pose(q)
        R = d.geom_xmat[g].reshape(3, 3)
        radius, half = m.geom_size[g][0], m.geom_size[g][1]
        axis = d.geom_xpos[g] + (frac * 2 * half - half) * R[:, 2]
        u = np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
        surface = axis - radius * u
        qfrc = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, f * u, np.zeros(3), surface, int(m.geom_bodyid[g]), qfrc)
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        return TrueContact(g, body, axis.copy(), surface, f * u, qfrc)

    def torques(self, q, contacts) -> np.ndarray:
        """[N m] (nv,) Joint torques of several true contacts: the sum of their mj_applyFT
        torques (each computed on its own, as MuJoCo adds them into one qfrc)."""
        return np.sum([c.tau for c in contacts], axis=0)

    def _axes(self, q):
        """Per geom: (axis start (3,), axis unit z (3,), length, J0, J1) with J the (nv, 2)
        torques of unit forces along the geom's x, y at the axis start and end."""
        m, d = self.m, self.d
        self._pose(q)
        out = []
        for g in self.cyl:
            R = d.geom_xmat[g].reshape(3, 3)
            half = float(m.geom_size[g][1])
            base = d.geom_xpos[g] - half * R[:, 2]
            J = []
            for t in (0.0, 2 * half):
                jacp = np.zeros((3, m.nv))
                mujoco.mj_jac(m, d, jacp, None, base + t * R[:, 2], int(m.geom_bodyid[g]))
                J.append(jacp.T @ R[:, :2])
            out.append((base.copy(), R[:, 2].copy(), 2 * half, J[0], J[1]))
        return out

    def single_residual(self, q, tau, step: float = 2e-4) -> float:
        """The smallest |tau - J^T F| / |tau| of one force across one axis: per geom, the
        least squares over a dense axis grid, the best sample polished by a bounded scalar
        minimization."""
        from scipy.optimize import minimize_scalar

        tau = np.asarray(tau, dtype=float)
        tn = float(np.linalg.norm(tau))
        best = np.inf
        for _, _, L, J0, J1 in self._axes(q):
            def resid(t, L=L, J0=J0, J1=J1):
                A = J0 + (np.atleast_1d(t)[:, None, None] / L) * (J1 - J0)
                w = np.linalg.pinv(A, rcond=1e-12) @ tau
                return np.linalg.norm(np.einsum("kij,kj->ki", A, w) - tau, axis=1) / tn

            ts = np.linspace(0.0, L, max(3, int(L / step) + 1))
            r = resid(ts)
            i = int(np.argmin(r))
            lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
            res = minimize_scalar(lambda t, f=resid: float(f(t)[0]), bounds=(lo, hi),
                                  method="bounded", options={"xatol": 1e-10})
            best = min(best, float(r[i]), float(res.fun))
        return best

    def one_explains(self, q, tau, rel: float = EXACT) -> bool:
        """Whether one force across one axis makes tau exactly (relative residual <= rel)."""
        return self.single_residual(q, tau) <= rel

    def residual_at(self, q, tau, points) -> float:
        """|tau - J^T F| / |tau| of the best forces across the axes at the given axis points
        (k, 3) [m] (each on the cylinder axis nearest it; MuJoCo Jacobians, SVD least
        squares): 0 when normal forces there make tau exactly."""
        axes = self._axes(q)
        cols = []
        for p in np.asarray(points, dtype=float):
            dist = []
            for base, z, L, _, _ in axes:
                t = float(np.clip((p - base) @ z, 0.0, L))
                dist.append(np.linalg.norm(base + t * z - p))
            g = self.cyl[int(np.argmin(dist))]
            jacp = np.zeros((3, self.m.nv))
            mujoco.mj_jac(self.m, self.d, jacp, None, p, int(self.m.geom_bodyid[g]))
            cols.append(jacp.T @ self.d.geom_xmat[g].reshape(3, 3)[:, :2])
        A = np.concatenate(cols, axis=1)
        tau = np.asarray(tau, dtype=float)
        x = np.linalg.lstsq(A, tau, rcond=None)[0]
        return float(np.linalg.norm(A @ x - tau) / np.linalg.norm(tau))

    def exact_pairs(self, q, tau, separation: float = 0.02, step: float = SCAN_STEP,
                    rel: float = EXACT, n_polish: int = 60, max_force: float = MAX_FORCE):
        """Every pair of axis points (``separation`` [m] or more apart) whose two forces, each
        at most ``max_force`` [N], make tau with |tau - J^T F| / |tau| <= rel. Returns
        [(points (2, 3) [m], relative residual)], one per polished grid minimum (a flat
        valley gives many)."""
        from scipy.optimize import least_squares

        axes = self._axes(q)
        tau = np.asarray(tau, dtype=float)
        tn = float(np.linalg.norm(tau))
        gi, ts = [], []
        for i, (_, _, L, _, _) in enumerate(axes):
            n = max(3, int(np.ceil(L / step)) + 1)
            gi += [i] * n
            ts += list(np.linspace(0.0, L, n))
        gi, ts = np.array(gi), np.array(ts)

        def cols(g, t):
            base, z, L, J0, J1 = axes[g]
            return J0 + (t / L) * (J1 - J0), base + t * z

        C = np.array([cols(g, t)[0] for g, t in zip(gi, ts, strict=True)])  # (K, nv, 2)
        P = np.array([cols(g, t)[1] for g, t in zip(gi, ts, strict=True)])  # (K, 3)
        K = len(gi)
        i, j = np.triu_indices(K, 1)
        keep = np.linalg.norm(P[i] - P[j], axis=1) >= separation
        i, j = i[keep], j[keep]
        res = np.full((K, K), np.inf)
        for a in range(0, len(i), 20000):  # chunks: (chunk, nv, 4) SVDs
            A = np.concatenate([C[i[a:a + 20000]], C[j[a:a + 20000]]], axis=2)
            x = np.linalg.pinv(A, rcond=1e-12) @ tau
            r = np.linalg.norm(np.einsum("kij,kj->ki", A, x) - tau, axis=1) / tn
            res[i[a:a + 20000], j[a:a + 20000]] = r
        pad = np.pad(res, 1, constant_values=np.inf)
        nb = np.min([pad[1 + di:1 + di + K, 1 + dj:1 + dj + K] for di in (-1, 0, 1)
                     for dj in (-1, 0, 1) if (di, dj) != (0, 0)], axis=0)
        mi, mj = np.nonzero((res <= nb) & np.isfinite(res))
        order = np.argsort(res[mi, mj])[:n_polish]
        out = []
        for a, b in zip(mi[order], mj[order], strict=True):
            ga, gb = int(gi[a]), int(gi[b])

            def fun(x, ga=ga, gb=gb):
                A = np.concatenate([cols(ga, x[0])[0], cols(gb, x[1])[0]], axis=1)
                f = np.linalg.pinv(A, rcond=1e-12) @ tau
                return (A @ f - tau) / tn

            x0 = np.array([ts[a], ts[b]])
            r0 = res[a, b]
            if r0 > rel:
                ub = [axes[ga][2], axes[gb][2]]
                sol = least_squares(fun, x0, bounds=([0.0, 0.0], ub), xtol=1e-15, ftol=1e-15,
                                    gtol=1e-15, max_nfev=200)
                r1 = float(np.linalg.norm(sol.fun))
                if r1 < r0:
                    x0, r0 = sol.x, r1
            pts = np.array([cols(ga, x0[0])[1], cols(gb, x0[1])[1]])
            A = np.concatenate([cols(ga, x0[0])[0], cols(gb, x0[1])[0]], axis=1)
            F = np.linalg.pinv(A, rcond=1e-12) @ tau  # [N] (4,) both forces' components
            plausible = max(np.hypot(F[0], F[1]), np.hypot(F[2], F[3])) <= max_force
            if r0 <= rel and plausible and np.linalg.norm(pts[0] - pts[1]) >= separation:
                out.append((pts, float(r0)))
        return out


def pair_distance(P, Q) -> float:
    """[m] Distance between unordered pairs of points (2, 3): the larger point distance
    under the better matching."""
    P, Q = np.asarray(P), np.asarray(Q)
    d = np.linalg.norm(P[:, None] - Q[None], axis=-1)
    return float(min(max(d[0, 0], d[1, 1]), max(d[0, 1], d[1, 0])))
