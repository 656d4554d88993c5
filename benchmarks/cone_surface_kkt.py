"""Probe (issue 20): the best force on the friction cone's surface by its KKT conditions,
beside estimator.cone_surface.on_surface's azimuth search, on on_surface's real inputs.

    python -m benchmarks.cone_surface_kkt --capture /tmp/cs_calls.pkl   # record the inputs
    python -m benchmarks.cone_surface_kkt --calls /tmp/cs_calls.pkl [--rounds 3] [--ref 400]

--capture runs the cone model's estimate() on the mix of benchmarks/cone.py's issue (lwr7 and
panda, 20 contacts each over all links, 20 deg off the normal, clean and 20 dB) and records
every on_surface call (Vo, a0, mu). The comparison prints, point by point, how the KKT
answer's cosine differs from the search's, both against a dense scan of the azimuth on
--ref points, and both timed call by call, interleaved (median, p95, per point).

The KKT solve (kkt_on_surface): min_w w^T H w - 2 e.w over the cone K = {|(w1, w2)| <= mu
w0} is convex; where the least-squares force leaves K the optimum is on its surface with
(H + lam J) w = e, w^T J w = 0, lam >= 0, J = diag(-mu^2, 1, 1). In the basis of the pencil
(H, J) (v_i^T H v_j = delta_ij, v_i^T J v_i = -1 / r_i, r_1 = lam1 > 0 > r_2 >= r_3 the
roots of det(H + lam J)) w = sum_i b_i r_i / (r_i - lam) v_i, b_i = v_i.e, and w^T J w = 0
is T1 = T23 with T1 = lam1 b1^2 / (lam1 - lam)^2 and T23 = sum_{2,3} |r_i| b_i^2 /
(lam - r_i)^2. One root below lam1 (the double cone's best, either nappe) and one above (the
other nappe's) or none (its apex): with c = sqrt(lam1) |b1|, lam1 - lam = c / sqrt(T23)
below and lam - lam1 = c / sqrt(T23) above, both Newton on an increasing concave function
from the left end (c / sqrt(T23) is a power mean of order -2 of affine functions of lam, or
of tau = 1 / lam above), so the steps never overshoot; and the pole's component of w,
b1 lam1 / (lam1 - lam) = +-sqrt(lam1 T23), stays finite where b1 vanishes (the hard case).
The nappe w0 > 0 is kept; its azimuth takes POLISH Newton steps on the cosine.
"""

from __future__ import annotations

import argparse
import pickle
import time

import numpy as np

from estimator import cone_surface as cs

NEWTON = 8  # most Newton steps on either secular function
POLISH = 1  # Newton steps on the azimuth after the KKT point's


def pencil(Vo: np.ndarray, mu: float):
    """Roots r (3, M) of det(H + r J) (r[0] the positive one) and the H-normal vectors
    v (3 roots, 3, M) of the pencil, with k = v^T J v (3, M) (= -1 / r)."""
    A, B, C, D, E, F = Vo[:6]
    m = mu * mu
    c00, c01, c02 = D * F - E * E, C * E - B * F, B * E - C * D
    c11, c22 = A * F - C * C, A * D - B * B
    p0, p1, p2 = A * c00 + B * c01 + C * c02, c11 + c22 - m * c00, A - m * (D + F)
    a, b, c = -p2 / m, -p1 / m, -p0 / m
    Q = (a * a - 3 * b) / 9
    R = (2 * a * a * a - 9 * a * b + 27 * c) / 54
    sq = np.sqrt(np.maximum(Q, 0.0))
    th = np.arccos(np.clip(R / np.maximum(sq * sq * sq, 1e-300), -1.0, 1.0))
    r = -2 * sq * np.cos((th + np.array([[2 * np.pi], [4 * np.pi], [0.0]])) / 3) - a / 3
    for _ in range(2):  # Newton on the cubic from each
        f = p0 + r * (p1 + r * (p2 - m * r))
        df = p1 + r * (2 * p2 - 3 * m * r)
        r = r - f / np.where(df != 0, df, 1.0)
    Ap, Dp, Fp = A - m * r, D + r, F + r  # (3, M) H + r J's diagonal at each root
    adj = np.stack([Dp * Fp - E * E, C * E - B * Fp, B * E - C * Dp,
                    Ap * Fp - C * C, B * C - Ap * E, Ap * Dp - B * B])  # (6, 3, M)
    cols = adj[[[0, 1, 2], [1, 3, 4], [2, 4, 5]]]  # (col, comp, 3, M)
    k = np.argmax(np.abs(adj[[0, 3, 5]]), axis=0)  # (3, M) the largest column
    v = np.take_along_axis(cols, k[None, None], axis=0)[0]  # (comp, 3, M)
    s = -m * v[0] * v[0] + v[1] * v[1] + v[2] * v[2]  # v^T J v
    v = v / np.sqrt(np.abs(r * s))  # v^T H v = -r v^T J v = 1
    return r, v.transpose(1, 0, 2), -1.0 / r, s * r < 0


def kkt_force(Vo: np.ndarray, mu: float):
    """The KKT force w (3, M) of the nappe w0 > 0 (module doc), and whether it was found."""
    r, v, _, sane = pencil(Vo, mu)
    b = np.einsum("rcm,cm->rm", v, Vo[6:])  # (3, M) b_i = v_i . e
    lam1, s = r[0], -r[1:]  # s (2, M) > 0
    a = s * b[1:] ** 2
    c1 = np.sqrt(lam1) * np.abs(b[0])
    sgn = np.where(b[0] >= 0, 1.0, -1.0)
    # below lam1 in lam: K = c1 / h(lam) + lam - lam1, h = sqrt(sum a / (lam + s)^2);
    # above in tau = 1 / lam: L = c1 / k(tau) + lam1 tau - 1, k = sqrt(sum a / (1 + s tau)^2)
    # (both sides side by side in arrays of 2 M: denominators p + q z)
    one = np.ones_like(lam1)
    p0, q0 = np.concatenate([s[0], one]), np.concatenate([one, s[0]])
    p1, q1 = np.concatenate([s[1], one]), np.concatenate([one, s[1]])
    a0, a1, c = np.tile(a[0], 2), np.tile(a[1], 2), np.tile(c1, 2)
    alpha, beta = np.concatenate([one, lam1]), np.concatenate([lam1, one])
    z = np.zeros(2 * len(lam1))
    for _ in range(NEWTON):
        t0, t1 = 1.0 / (p0 + q0 * z), 1.0 / (p1 + q1 * z)
        u0, u1 = a0 * t0 * t0, a1 * t1 * t1
        S = u0 + u1
        rs = 1.0 / np.sqrt(S)
        f = c * rs + alpha * z - beta
        df = alpha + c * rs * (u0 * t0 * q0 + u1 * t1 * q1) / S
        z = z - np.minimum(f, 0.0) / df
    t0, t1 = 1.0 / (p0 + q0 * z), 1.0 / (p1 + q1 * z)
    S = a0 * t0 * t0 + a1 * t1 * t1
    f = c / np.sqrt(S) + alpha * z - beta
    conv = (np.abs(f) <= 1e-9 * beta).reshape(2, -1)
    S, z = S.reshape(2, -1), z.reshape(2, -1)
    h = np.sqrt(S)  # h(lam) below; k(tau) above
    lam_lo, tau = z[0], z[1]
    y_lo = np.stack([sgn * np.sqrt(lam1) * h[0], *(b[1:] * -s / (-s - lam_lo))])
    y_hi = np.stack([-sgn * np.sqrt(lam1) * h[1] * tau,
                     *(b[1:] * s * tau / (1 + s * tau))])
    w_lo = np.einsum("rm,rcm->cm", y_lo, v)
    w_hi = np.einsum("rm,rcm->cm", y_hi, v)
    below = c1 / np.sqrt((a / (s * s)).sum(axis=0)) < lam1  # K(0) < 0: a root below lam1
    above = c1 / np.sqrt(a.sum(axis=0)) < 1.0  # L(0) < 0: a root above
    first = below & (w_lo[0] > 0)
    w = np.where(first, w_lo, w_hi)
    found = sane.all(axis=0) & np.where(first, conv[0], above & conv[1] & (w_hi[0] > 0))
    return w, found


def kkt_on_surface(Vo: np.ndarray, a0: np.ndarray, mu: float):
    """(cos (M,), w (3, M), found (M,)) as on_surface's, from kkt_force."""
    with np.errstate(all="ignore"):
        w, found = kkt_force(Vo, mu)
        az = np.arctan2(w[2], w[1])
        Wz = Vo.T @ cs.surface_map(mu)
        floor = cs._D_FLOOR * Wz[:, 6]
        for _ in range(POLISH):
            _, g1, g2, n = cs._score(Wz, az, floor, derivatives=True)
            step = np.where((g2 < 0) & (n > 0), -g1 / g2, 0.0)
            az = az + np.clip(np.nan_to_num(step), -cs.MAX_STEP, cs.MAX_STEP)
        _, _, _, n, d = cs._score(Wz, az, floor, values=True)
        r, w = cs._best_force(n, d, np.cos(az), np.sin(az), Vo[0], Vo[6], mu)
    return r, w, found


def scan(Vo: np.ndarray, mu: float, n_az: int = 100_000) -> np.ndarray:
    """The best cosine over n_az azimuths and the normal force (M,), by brute force."""
    A, B, C, D, E, F, e0, e1, e2 = Vo
    out = np.empty(Vo.shape[1])
    az = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    W = np.stack([np.ones_like(az), mu * np.cos(az), mu * np.sin(az)])
    for i in range(Vo.shape[1]):
        H = np.array([[A[i], B[i], C[i]], [B[i], D[i], E[i]], [C[i], E[i], F[i]]])
        n = Vo[6:, i] @ W
        d = np.einsum("ia,ij,ja->a", W, H, W)
        best = np.where(n > 0, n / np.sqrt(np.maximum(d, 1e-300)), 0.0).max()
        out[i] = max(best, e0[i] / np.sqrt(A[i]) if e0[i] > 0 else 0.0)
    return np.minimum(out, 1.0)


def capture(path: str) -> None:
    """Record every on_surface call of the cone's estimate() on the mix (module doc)."""
    from app.robots import ROBOTS
    from estimator import ContactEstimator, RobotModel, cone
    from testsupport.contacts import make_contacts, noisy

    calls = []
    inner = cone.on_surface

    def record(Vo, a0, mu):
        calls.append((Vo.copy(), a0.copy(), mu))
        return inner(Vo, a0, mu)

    cone.on_surface = record
    try:
        for name in ("lwr7", "panda"):
            robot = RobotModel.from_mjcf(ROBOTS[name])
            contacts = make_contacts(name, 20, 0, tilt=np.radians(20))
            rng = np.random.default_rng(1)
            for snr in (None, 20):
                for q, tau, _ in contacts:
                    t, sigma = noisy(tau, rng, snr) if snr else (tau, 0.0)
                    ContactEstimator(robot, noise_std=sigma, force_model="cone").estimate(q, t)
    finally:
        cone.on_surface = inner
    with open(path, "wb") as f:
        pickle.dump(calls, f)
    print(f"{len(calls)} calls, {sum(len(c[1]) for c in calls)} points -> {path}")


def compare(path: str, rounds: int, n_ref: int) -> None:
    """Cosines point by point, a dense scan on n_ref points, and interleaved timings."""
    with open(path, "rb") as f:
        calls = pickle.load(f)
    r_s, r_k, ok, live_calls = [], [], [], []
    for Vo, a0, mu in calls:
        with np.errstate(all="ignore"):
            r_s.append(cs.on_surface(Vo, a0, mu)[0])
        live = Vo[6] + mu * np.hypot(Vo[7], Vo[8]) > 0  # elsewhere cos 0 exactly (both)
        r, found = np.zeros(len(a0)), np.zeros(len(a0), bool)
        r[live], _, found[live] = kkt_on_surface(Vo[:, live], a0[live], mu)
        r_k.append(r)
        ok.append(found)
        live_calls.append((Vo[:, live], a0[live], mu))
    r_s, r_k, ok = np.concatenate(r_s), np.concatenate(r_k), np.concatenate(ok)
    n_live = sum(len(c[1]) for c in live_calls)
    d = r_k - r_s
    print(f"points {len(d)}, {n_live} where a force of the cone has e.w > 0; KKT found {ok.sum()}")
    for tol in (1e-14, 1e-12, 1e-9, 1e-6):
        print(f"  where found, |diff| > {tol:g}: KKT higher {((d > tol) & ok).sum()}, lower "
              f"{((d < -tol) & ok).sum()}")
    if n_ref:
        Vall = np.concatenate([c[0] for c in calls], axis=1)
        pick = np.flatnonzero(ok)
        idx = np.random.default_rng(0).choice(pick, min(n_ref, len(pick)), replace=False)
        ref = scan(Vall[:, idx], calls[0][2])
        for name, r in (("search", r_s[idx]), ("KKT", r_k[idx])):
            short = ref - r
            print(f"  vs a 1e5-azimuth scan on {len(idx)} points found: {name} below by > 1e-9 "
                  f"at {(short > 1e-9).sum()}, largest {short.max():.2e}, above by "
                  f"{-short.min():.2e} at most")
    t_s, t_k = [], []
    for _ in range(rounds):
        for (Vo, a0, mu), (Vl, al, _) in zip(calls, live_calls, strict=True):
            t0 = time.perf_counter()
            with np.errstate(all="ignore"):
                cs.on_surface(Vo, a0, mu)
            t1 = time.perf_counter()
            if len(al):
                kkt_on_surface(Vl, al, mu)
            t2 = time.perf_counter()
            t_s.append(t1 - t0)
            t_k.append(t2 - t1)
    n_pts = sum(len(c[1]) for c in calls) * rounds
    for name, t in (("search", t_s), ("KKT", t_k)):
        t = 1e6 * np.array(t)
        print(f"  {name:6s} per call median {np.median(t):6.0f} us, p95 "
              f"{np.percentile(t, 95):6.0f} us; {t.sum() / n_pts:.2f} us a point; "
              f"{t.sum() / 1e3 / (rounds * 80):.2f} ms an estimate")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--capture", help="record on_surface's inputs on the mix to this file")
    ap.add_argument("--calls", help="compare on the inputs recorded in this file")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--ref", type=int, default=400, help="points checked by a dense scan")
    args = ap.parse_args()
    if args.capture:
        capture(args.capture)
    if args.calls:
        compare(args.calls, args.rounds, args.ref)


if __name__ == "__main__":
    main()
