"""An independent brute force of the friction-cone model's global minimum (tests/test_cone.py,
benchmarks/cone.py): nothing of estimator/cone.py, only the robot's joint motion subspaces.

For every point of a fine grid over the backbone (s) and the normal angle phi, the surface
point p = o + t z - r u, its linear Jacobian J(p) = (V_j + W_j x p) over the joints that move
its link, and the torques of the three unit forces u, z, z x u. The best force in the cone
|(f_z, f_c)| <= mu f_n at that point, in closed forms batched over all points: the
least-squares force where it lies inside the cone; otherwise the best on the cone's boundary,
the force (1, mu cos a, mu sin a) scaled by its closed-form amplitude, over a grid of boundary
angles a, then Newton steps in a (finite differences) from the grid's best; and the normal
force alone (the cone's axis). The grid's best cells are then polished in (s, phi) by
Nelder-Mead on the same point cost, so the reference is the minimum itself, not a grid
value above it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

N_BOUNDARY = 96  # boundary angles of the brute force (3.75 deg)
NEWTON = 6  # Newton steps in the boundary angle
N_POLISHED = 3  # grid minima (1 cm or more apart) polished in (s, phi)


def unit_torques(robot, state, k: np.ndarray, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(..., 3, nv) Torques of unit forces along u, z, z x u at surface points (k, t, phi)."""
    R = state.R_world_segment[k]  # (..., 3, 3)
    x, y, z = R[..., 0], R[..., 1], R[..., 2]
    c, s = np.cos(phi)[..., None], np.sin(phi)[..., None]
    u = c * x + s * y
    r = np.asarray(robot.radii)[k][..., None]
    p = state.origin[k] + t[..., None] * z - r * u  # (..., 3)
    V, W = state.V_world.T, state.W_world.T  # (nv, 3)
    J = (V + np.cross(W, p[..., None, :])) * state.support[k][..., None]  # (..., nv, 3)
    dirs = np.stack([u, z, np.cross(z, u)], axis=-2)  # (..., 3, 3)
    return dirs @ np.swapaxes(J, -1, -2)  # (..., 3, nv)


def best_cos(G: np.ndarray, m: np.ndarray, mu: float) -> np.ndarray:
    """(...) The best cosine between m (nv,) (unit) and the torque of a force in the cone,
    for unit-force torques G (..., 3, nv)."""
    H = G @ np.swapaxes(G, -1, -2)  # (..., 3, 3)
    e = G @ m  # (..., 3)
    tr = np.trace(H, axis1=-2, axis2=-1)
    valid = tr > 1e-12 * max(float(tr.max(initial=0.0)), 1e-300)
    Hr = H + (1e-12 * tr + 1e-300)[..., None, None] * np.eye(3)
    w = np.linalg.solve(Hr, e[..., None])[..., 0]
    wHw = np.einsum("...i,...ij,...j->...", w, H, w)
    ls = np.where(wHw > 0, np.einsum("...i,...i->...", e, w) / np.sqrt(np.abs(wHw) + 1e-300), 0)
    inside = (w[..., 0] > 0) & (w[..., 1] ** 2 + w[..., 2] ** 2 <= mu * mu * w[..., 0] ** 2)
    a = np.linspace(0.0, 2 * np.pi, N_BOUNDARY, endpoint=False)

    def on_boundary(a):  # a (..., n) -> cos (..., n)
        Wa = np.stack([np.ones_like(a), mu * np.cos(a), mu * np.sin(a)], axis=-1)  # (..., n, 3)
        n = np.einsum("...ai,...i->...a", Wa, e)
        d = np.einsum("...ai,...ij,...aj->...a", Wa, H, Wa)
        return np.where((n > 0) & (d > 0), n / np.sqrt(np.abs(d) + 1e-300), 0.0)

    grid = on_boundary(np.broadcast_to(a, (*e.shape[:-1], N_BOUNDARY)))
    j = np.argmax(grid, axis=-1)
    best, ab = np.take_along_axis(grid, j[..., None], -1)[..., 0], a[j]
    h = 1e-4
    for _ in range(NEWTON):
        f = on_boundary(np.stack([ab - h, ab, ab + h], axis=-1))
        d1, d2 = (f[..., 2] - f[..., 0]) / (2 * h), (f[..., 2] - 2 * f[..., 1] + f[..., 0]) / h**2
        step = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, -1.0), 0.0)
        ab = ab + np.clip(step, -0.5 * (2 * np.pi / N_BOUNDARY), 0.5 * (2 * np.pi / N_BOUNDARY))
        best = np.maximum(best, on_boundary(ab[..., None])[..., 0])
    normal = np.where(H[..., 0, 0] > 0, e[..., 0] / np.sqrt(np.abs(H[..., 0, 0]) + 1e-300), 0.0)
    cos = np.where(inside, np.maximum(ls, normal), np.maximum(best, normal))
    return np.where(valid, np.minimum(cos, 1.0), 0.0)


def reference_minimum(robot, q, tau, mu: float = 0.5, ds: float = 1e-3, n_phi: int = 240):
    """(cost, s, phi) of the cone model's global minimum at (q, tau): the brute force every
    ``ds`` [m] of backbone and 360 / n_phi deg, its N_POLISHED best grid minima polished."""
    state = robot.backbone(q)
    m = tau / np.linalg.norm(tau)
    s = np.linspace(0.0, 1.0, int(robot.total_length / ds) + 1)
    k, t = robot.locate(s)
    phi = np.linspace(-np.pi, np.pi, n_phi, endpoint=False)
    cost = np.empty((len(s), n_phi))
    for i in range(0, len(s), 64):  # in blocks: the arrays stay small
        kk, tt = k[i:i + 64, None], t[i:i + 64, None]
        G = unit_torques(robot, state, np.broadcast_to(kk, (len(kk), n_phi)),
                         np.broadcast_to(tt, (len(kk), n_phi)).astype(float),
                         np.broadcast_to(phi, (len(kk), n_phi)))
        cost[i:i + 64] = 1.0 - best_cos(G, m, mu)
    row = cost.min(axis=1)
    order = np.argsort(row)
    starts: list[int] = []
    for i in order:
        if all(abs(s[i] - s[j]) * robot.total_length >= 0.01 for j in starts):
            starts.append(int(i))
        if len(starts) == N_POLISHED:
            break

    def point_cost(x):
        sx = float(np.clip(x[0], 0.0, 1.0))
        kx, tx = robot.locate(np.array([sx]))
        G = unit_torques(robot, state, kx, tx.astype(float), np.array([x[1]]))
        return float(1.0 - best_cos(G, m, mu)[0])

    best = (float(row[order[0]]), float(s[order[0]]), float(phi[np.argmin(cost[order[0]])]))
    for i in starts:
        x0 = np.array([s[i], phi[np.argmin(cost[i])]])
        res = minimize(point_cost, x0, method="Nelder-Mead",
                       options=dict(xatol=1e-7, fatol=1e-13, initial_simplex=np.array(
                           [x0, x0 + [ds / robot.total_length, 0], x0 + [0, 2 * np.pi / n_phi]])))
        if res.fun < best[0]:
            best = (float(res.fun), float(np.clip(res.x[0], 0, 1)), float(res.x[1]))
    return best
