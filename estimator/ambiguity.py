r"""Which other explanations fit the torques about as well as the best one.

Two kinds of ambiguity (method.md, "What can and cannot be located"):

- a *flat valley*: the profile is flat around the minimum because the responding joints
  are too few (an LWR's first links: two equations for s, phi and f). The profile is then
  constant to rounding whatever the noise, so flatness is judged with a tight tolerance;
- an *uncertain* point: the best's own basin is wider than the ambiguity distance at the
  noise level (judged with the noise-aware tolerance below): its ends are reported;
- a *rival minimum*: another stretch of the backbone (usually another segment) fits within
  the noise. Judged with the noise-aware tolerance

      tol = tol_abs + 0.5 * chi2_2(p) * (noise_std / |tau_ext|)^2

  from cost = 1 - cos(theta) ~ theta^2 / 2 and the likelihood-ratio test on (s, phi):
  theta^2 differences of noise-only origin are ~ chi2 with 2 dof times sigma^2/|tau|^2.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from .model import RobotModel
from .objective import Measurement
from .search import Point, ProfileGrid, grid_minima, polish

# [m] Segments whose ends are closer than this form one continuous stretch of backbone
# (the Panda model leaves 1 mm between the cylinders that meet at a joint).
JOIN_GAP = 5e-3


@dataclass(frozen=True)
class AmbiguityResult:
    candidates: tuple[tuple[Point, str], ...]
    """Rival explanations (Point, kind) best first; kind "minimum", "valley_end" or
    "interval_end" (an end of the best's own basin at the noise level)."""
    valleys: tuple[tuple[float, float], ...]
    """(s_lo, s_hi) of each flat stretch at the best cost level (the best's own first)."""
    interval: tuple[float, float]
    """(s_lo, s_hi) of the best's basin within the noise tolerance: where the contact can be."""
    reason: str
    """Human-readable; empty when not ambiguous."""
    kind: str
    """"valley", "rival", "uncertain" (gravest first) or ""."""
    parts: tuple[tuple[str, str], ...] = ()
    """(code, sentence) per kind found: "valley", "uncertain", "rival"."""


def chi2_sf(x: float, dof: int) -> float:
    """P(X > x) for X ~ chi-square with ``dof`` degrees of freedom (closed forms, no scipy).

    Even dof 2m: exp(-x/2) sum_{i<m} (x/2)^i / i!; odd dof 2m+1: erfc(sqrt(x/2)) +
    exp(-x/2) sum_{i<m} (x/2)^(i+1/2) / Gamma(i+3/2).
    """
    if dof < 1:
        raise ValueError(f"dof: expected >= 1, got {dof}")
    if x <= 0:
        return 1.0
    if math.isinf(x):
        return 0.0
    h = 0.5 * x
    if dof % 2 == 0:  # terms in log space: (x/2)^i alone would overflow for large x
        log_h = math.log(h)
        return min(1.0, sum(math.exp(-h + i * log_h - math.lgamma(i + 1)) for i in range(dof // 2)))
    total = math.erfc(math.sqrt(h))
    for i in range(dof // 2):
        total += math.exp(-h + (i + 0.5) * math.log(h) - math.lgamma(i + 1.5))
    return min(1.0, total)


def rival_tolerance(tau_norm: float, noise_std: float, confidence: float, tol_abs: float,
                    model_error: float = 0.0):
    """(tol_rival, tol_flat): cost margins for a rival minimum and for a flat valley.

    ``model_error`` [rad] is the angle by which the model's own error (friction, shells
    that are not cylinders, link lengths, a contact patch) turns a true contact's torque
    away from its best explanation at the true point: the truth's cost can exceed the
    best's by 1 - cos(model_error) whatever the noise, so that much is added to the rival
    tolerance (not to the flatness of valleys, which is a matter of rounding).
    """
    chi2_2 = -2.0 * np.log1p(-confidence)  # chi-square quantile, 2 dof, closed form
    tol_noise = 0.5 * chi2_2 * (noise_std / tau_norm) ** 2
    tol_model = 1.0 - math.cos(model_error)
    return tol_abs + tol_noise + tol_model, tol_abs + 1e-3 * tol_noise


def analyze(
    robot: RobotModel,
    meas: Measurement,
    prof: ProfileGrid,
    best: Point,
    polished: list[Point],
    *,
    tol_rival: float,
    tol_flat: float,
    distance: float,
    max_candidates: int,
    refine: bool = True,
    nearest=None,
) -> AmbiguityResult:
    """Find rival minima and flat valleys on the sampled profile around the best point.

    ``refine``: polish the grid minima the search left that may reach the tolerance (the
    normal model's profile only: the polish evaluates that profile). ``nearest``: the
    samples of ``prof`` nearest [best, *polished] (nearest_samples), where the caller has
    them (with ``refine=False``)."""
    state = meas.state
    z = state.R_world_segment[:, :, 2]
    P = state.origin[prof.segment] + prof.t[:, None] * z[prof.segment]  # [m] (K, 3)
    best_xyz = state.origin[best.segment] + best.t * z[best.segment]
    # Consecutive samples are connected inside a segment, and across a boundary when the
    # two segments meet (within JOIN_GAP) at this q.
    ends = state.origin + robot.lengths[:, None] * z
    gap = ends[:-1] - state.origin[1:]
    joined = np.concatenate((np.einsum("ij,ij->i", gap, gap) < JOIN_GAP**2, [False]))
    seg = prof.segment
    link = (seg[1:] == seg[:-1]) | joined[seg[:-1]]  # (K-1,) sample i -- i+1

    def runs(mask: np.ndarray) -> list[tuple[int, int]]:
        """Maximal [i0, i1] stretches of connected samples where mask holds."""
        joint = mask[:-1] & mask[1:] & link  # i and i+1 in one run
        starts = (mask & ~np.concatenate(([False], joint))).nonzero()[0]
        ends = (mask & ~np.concatenate((joint, [False]))).nonzero()[0]
        return list(zip(starts.tolist(), ends.tolist(), strict=True))

    # A basin narrower than the grid (noise-free, a sharp minimum) may have no sample within
    # the tolerance although its polished minimum fits exactly: each polished point lends
    # its cost to its nearest sample, so that every polished minimum within the tolerance
    # forms a run of its own.
    cost = prof.cost.copy()
    if refine:
        limit = best.cost + tol_rival
        polished = [*polished, *_unpolished_minima(robot, prof, [best, *polished], limit)]
        nearest = None
    if nearest is None:
        nearest = _nearest(prof, [best, *polished])
    i_best, *near = nearest.tolist()
    for p, i in zip([best, *polished], [i_best, *near], strict=True):
        if p.cost < cost[i]:
            cost[i] = p.cost
    level = min(best.cost, float(cost[i_best]))

    cands: list[tuple[Point, str]] = []
    valleys: list[tuple[float, float]] = []
    reasons: list[tuple[str, str]] = []

    def as_point(i: int) -> Point:
        return prof.point(robot, i)

    def far(i: int) -> bool:
        return bool(dist[i] >= distance)

    dist = np.linalg.norm(P - best_xyz, axis=1)  # [m] (K,) from the best point

    # 1. The best's own basin at the noise level: where the contact can be.
    ok = prof.valid & (cost <= level + tol_rival)
    ok[i_best] = True
    ok_runs = runs(ok)
    b0, b1 = next((r for r in ok_runs if r[0] <= i_best <= r[1]), (i_best, i_best))
    interval = (min(float(prof.s[b0]), best.s), max(float(prof.s[b1]), best.s))
    if float(dist.max()) < 0.49 * distance:
        # Every sample is within half the distance of the best (with a margin for rounding):
        # no run reaches a far sample (no rival, no interval end) and no flat stretch spans
        # the distance (no valley). The usual unambiguous answer, without the steps below.
        return AmbiguityResult((), (), interval, "", "", ())

    # 2. Flat valleys inside the basin: stretches where the profile stays within tol_flat
    # of its own minimum on that segment (noise may tilt the basin so that the best lies
    # just beside the valley, never inside it).
    in_basin = np.zeros(len(seg), dtype=bool)
    in_basin[b0 : b1 + 1] = ok[b0 : b1 + 1]
    floor = np.full(len(robot.segments), np.inf)
    np.minimum.at(floor, seg[in_basin], cost[in_basin])
    flat = in_basin & (cost <= floor[seg] + tol_flat)
    for i0, i1 in runs(flat):
        if np.linalg.norm(P[i1] - P[i0]) < distance:
            continue
        valleys.append((float(prof.s[i0]), float(prof.s[i1])))
        for i in (i0, i1):
            if far(i):
                cands.append((as_point(i), "valley_end"))
        reasons.append(("valley",
            f"flat valley: the torques fit equally well along "
            f"{np.linalg.norm(P[i1] - P[i0]) * 100:.0f} cm of {_bodies(robot, seg[i0 : i1 + 1])} "
            f"(too few joints respond there to fix the point)"
        ))
    if not valleys and (far(b0) or far(b1)):
        for i in (b0, b1):
            if far(i):
                cands.append((as_point(i), "interval_end"))
        reasons.append(("uncertain",
            f"uncertain: within the noise the torques fit along "
            f"{np.linalg.norm(P[b1] - P[b0]) * 100:.0f} cm of {_bodies(robot, seg[b0 : b1 + 1])}"
        ))

    # 3. Rival minima elsewhere, within the noise tolerance.
    rivals: list[Point] = []
    for i0, i1 in ok_runs:
        # A run that starts within ``distance`` of the best (across a gap the join test
        # does not bridge) can still reach far from it: its far part is the rival.
        far_i = i0 + (dist[i0 : i1 + 1] >= distance).nonzero()[0]
        if i0 == b0 or len(far_i) == 0:
            continue
        i_min = int(far_i[cost[far_i].argmin()])
        inside = [p for p, i in zip(polished, near, strict=True)
                  if i0 <= i <= i1 and dist[i] >= distance]
        p = min(inside, key=lambda p: p.cost) if inside else as_point(i_min)
        cands.append((p, "minimum"))
        flat_here = runs(prof.valid & (cost <= p.cost + tol_flat))
        for j0, j1 in flat_here:
            if j0 <= i_min <= j1 and np.linalg.norm(P[j1] - P[j0]) >= distance:
                valleys.append((float(prof.s[j0]), float(prof.s[j1])))
                cands.extend([(as_point(j0), "valley_end"), (as_point(j1), "valley_end")])
        rivals.append(p)
    if rivals:
        bodies = list(dict.fromkeys(robot.segments[p.segment].body for p in rivals))
        reasons.append(("rival",
            f"rival minima on {', '.join(bodies)} (best rival cost "
            f"{min(p.cost for p in rivals):.2e} vs {best.cost:.2e}, within the noise "
            f"tolerance {tol_rival:.1e})"
        ))
    kinds = {k for _, k in cands}
    kind = ("valley" if valleys else "rival" if "minimum" in kinds
            else "uncertain" if kinds else "")
    return AmbiguityResult(
        _select(robot, cands, max_candidates), tuple(valleys), interval,
        "; ".join(text for _, text in reasons), kind, tuple(reasons),
    )


def window_basin(robot: RobotModel, meas: Measurement, prof: ProfileGrid, best: Point, *,
                 tol_rival: float, tol_flat: float, distance: float, max_candidates: int,
                 grid_ends: tuple[bool, bool] = (False, False)) -> AmbiguityResult | None:
    """``analyze`` for a tracking window that holds the best's basin alone: the basin at
    the noise level and the flat valleys inside it (their far ends "valley_end"
    candidates: "valley"; else the basin's far ends "interval_end": "uncertain"), judged on
    the window's samples ``prof`` (consecutive grid samples) as analyze judges them, the
    best lending its cost to its nearest sample.

    None where this cannot judge and the caller must run the whole analysis: the basin
    reaches an end of the window (it may go on beyond; not where that end is the grid's
    own: ``grid_ends`` says which are), or another stretch within the tolerance lies far
    from the best (a rival)."""
    seg, cost = prof.segment, prof.cost
    i_best = _window_nearest(prof, best)
    level = min(best.cost, float(cost[i_best]))
    ok = prof.valid & (cost <= level + tol_rival)
    ok[i_best] = True
    basin = _window_run(robot, meas.state, seg, ok, i_best, grid_ends)
    if basin is None:
        return None
    b0, b1 = basin
    # The flat stretches inside the basin: within tol_flat of the basin's floor on their
    # own segment (the best lending its cost to its sample); the basin's samples are sorted
    # by segment, so each segment's share is one slice.
    cb = cost[b0 : b1 + 1].copy()
    cb[i_best - b0] = level
    sb = seg[b0 : b1 + 1]
    cut = (sb[1:] != sb[:-1]).nonzero()[0] + 1
    floor = np.empty(len(cb))
    for a, b in zip([0, *cut.tolist()], [*cut.tolist(), len(cb)], strict=True):
        floor[a:b] = cb[a:b].min()
    flat = cb <= floor + tol_flat
    flat_brk = (~(flat[1:] & flat[:-1])).nonzero()[0]
    starts = np.concatenate(([0], flat_brk + 1))
    stops = np.concatenate((flat_brk, [len(cb) - 1]))
    keep = flat[starts]
    starts, stops = starts[keep] + b0, stops[keep] + b0
    # Positions [m] only where a distance is asked: the stretches within the tolerance
    # outside the basin, the basin's ends and the flat stretches' ends.
    outside = ok.copy()
    outside[b0 : b1 + 1] = False
    out_i = outside.nonzero()[0]
    m, r = len(out_i), len(starts)
    idx = np.concatenate((out_i, [b0, b1], starts, stops))
    P, dist = _window_distances(meas.state, prof, best, idx)
    if (dist[:m] >= distance).any():
        return None
    ends_d = dist[m : m + 2].tolist()  # b0, b1
    P0, P1 = P[m], P[m + 1]
    chord = P[m + 2 + r :] - P[m + 2 : m + 2 + r]  # [m] (r, 3) across each flat stretch
    span = np.sqrt(np.add.reduce(chord * chord, axis=1))  # [m] np.linalg.norm's own sum
    run_d = dist[m + 2 :]
    interval = (min(float(prof.s[b0]), best.s), max(float(prof.s[b1]), best.s))
    cands: list[tuple[Point, str]] = []
    valleys, parts = [], []
    for j, (i0, i1, length) in enumerate(zip(starts.tolist(), stops.tolist(), span.tolist(),
                                             strict=True)):
        if length < distance:
            continue
        valleys.append((float(prof.s[i0]), float(prof.s[i1])))
        cands.extend((prof.point(robot, i), "valley_end")
                     for i, d in ((i0, run_d[j]), (i1, run_d[r + j])) if d >= distance)
        parts.append(("valley",
            f"flat valley: the torques fit equally well along {length * 100:.0f} cm of "
            f"{_bodies(robot, _runs_of(seg[i0 : i1 + 1]))} (too few joints respond there "
            f"to fix the point)"))
    if not valleys and (ends_d[0] >= distance or ends_d[1] >= distance):
        cands = [(prof.point(robot, i), "interval_end") for i, d in zip((b0, b1), ends_d,
                                                                        strict=True)
                 if d >= distance]
        parts.append(("uncertain",
            f"uncertain: within the noise the torques fit along "
            f"{np.linalg.norm(P1 - P0) * 100:.0f} cm of {_bodies(robot, _runs_of(sb))}"))
    kind = "valley" if valleys else "uncertain" if cands else ""
    return AmbiguityResult(_select(robot, cands, max_candidates), tuple(valleys), interval,
                           "; ".join(text for _, text in parts), kind, tuple(parts))


def _window_nearest(prof: ProfileGrid, p: Point) -> int:
    """_nearest's answer for one point of a window of consecutive grid samples: the point's
    own segment has a sample next to its place in s (two, where segments meet), so only the
    two samples on either side of that place are looked at, in the same order and with the
    same tie rules."""
    j = int(prof.s.searchsorted(p.s))
    a, b = max(j - 2, 0), min(j + 2, len(prof.s))
    best_i, best_gap = a, math.inf
    for i, k, t, ok in zip(range(a, b), prof.segment[a:b].tolist(), prof.t[a:b].tolist(),
                           prof.valid[a:b].tolist(), strict=True):
        gap = (abs(t - p.t) if k == p.segment else math.inf) + (0.0 if ok else 1e-12)
        if gap < best_gap:
            best_i, best_gap = i, gap
    if not math.isfinite(best_gap):  # not a point of this window's segments: the full search
        return int(_nearest(prof, [p])[0])
    return best_i


def _window_run(robot: RobotModel, state, seg: np.ndarray, ok: np.ndarray, i_best: int,
                grid_ends: tuple[bool, bool]) -> tuple[int, int] | None:
    """[b0, b1]: the run of connected samples where ``ok`` holds around i_best (connected
    as in analyze: within a segment, or across a boundary where the segments meet within
    JOIN_GAP), or None where it reaches an end of the window that is not an end of the grid
    (``grid_ends``: the first, the last sample)."""
    n = len(seg)
    # Candidate ends: the nearest samples that fail ``ok`` on either side.
    bad = (~ok).nonzero()[0]
    k = int(bad.searchsorted(i_best))
    lo = int(bad[k - 1]) + 1 if k > 0 else 0
    hi = int(bad[k]) - 1 if k < len(bad) else n - 1
    # A segment boundary inside [lo, hi] that the join test does not bridge ends it sooner.
    cut = (seg[lo + 1 : hi + 1] != seg[lo:hi]).nonzero()[0] + lo  # boundary i -- i + 1
    for i in cut.tolist():
        if not _joined(robot, state, int(seg[i])):
            if i < i_best:
                lo = i + 1
            elif hi > i:
                hi = i
    if (lo == 0 and not grid_ends[0]) or (hi == n - 1 and not grid_ends[1]):
        return None
    return lo, hi


def _joined(robot: RobotModel, state, k: int) -> bool:
    """Whether segment k's end meets segment k + 1's start within JOIN_GAP (analyze's join
    test, for one boundary, in scalar arithmetic)."""
    if k + 1 >= len(robot.segments):
        return False
    length = float(robot.lengths[k])
    g = [o + length * z - o1 for o, z, o1 in zip(state.origin[k].tolist(),
                                                  state.R_world_segment[k, :, 2].tolist(),
                                                  state.origin[k + 1].tolist(), strict=True)]
    return g[0] * g[0] + g[1] * g[1] + g[2] * g[2] < JOIN_GAP**2


def _window_distances(state, prof: ProfileGrid, best: Point, idx: np.ndarray):
    """([m] (M, 3) backbone points of samples ``idx``, [m] (M,) their distances from the
    best point)."""
    k = prof.segment[idx]
    z = state.R_world_segment[k, :, 2]
    P = state.origin[k] + prof.t[idx][:, None] * z
    zb = state.R_world_segment[best.segment, :, 2]
    best_xyz = state.origin[best.segment] + best.t * zb
    d = P - best_xyz
    return P, np.sqrt(np.add.reduce(d * d, axis=1))  # np.linalg.norm's own sum, less its calls


def _runs_of(segs: np.ndarray) -> list[int]:
    """The segments of a sorted run of samples, each once, in order."""
    return list(dict.fromkeys(segs.tolist()))


# [m] A point this close to a joint axis lies on it (model geometry, exact to rounding).
ON_AXIS = 1e-6


def coaxial_boundary(robot: RobotModel, meas: Measurement, best: Point, distance: float):
    """The link boundary near the best point where both links' cylinders sit on the axis of
    the joint between them, or None.

    There a radial force crosses that joint's axis, so it makes no torque on it: the same
    force at the boundary is explained by the parent link and by the child link alike
    (link k or k + 1). Returns (parent body, child body, 1-based joint) when the best point
    is within ``distance`` of such a boundary.
    """
    coaxial = _coaxial_joints(robot, meas.state)
    state = meas.state
    segs = robot.segments
    for a in (best.segment - 1, best.segment):
        j = coaxial.get(a)
        if j is None:
            continue
        b = a + 1
        # Scalar arithmetic on 3-vectors: the point's distance to the two boundary ends.
        o, z = state.origin, state.R_world_segment[:, :, 2]
        best_xyz = [p + best.t * d for p, d in zip(o[best.segment].tolist(),
                                                   z[best.segment].tolist(), strict=True)]
        end_a = [p + robot.lengths[a] * d for p, d in zip(o[a].tolist(), z[a].tolist(),
                                                          strict=True)]
        ea = [p - x for p, x in zip(end_a, best_xyz, strict=True)]
        eb = [p - x for p, x in zip(o[b].tolist(), best_xyz, strict=True)]
        if min(math.sqrt(ea[0] * ea[0] + ea[1] * ea[1] + ea[2] * ea[2]),
               math.sqrt(eb[0] * eb[0] + eb[1] * eb[1] + eb[2] * eb[2])) < distance:
            return segs[a].body, segs[b].body, j + 1
    return None


_COAXIAL: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _coaxial_joints(robot: RobotModel, state) -> dict[int, int]:
    """{a: j}: the boundaries between segment a and a + 1 (two bodies) where all four ends
    of the two cylinders lie on the axis of joint j (0-based), the child's own joint.

    Whether a point fixed to the parent or to the child lies on the axis of the joint
    between them does not depend on q (the axis is fixed in both bodies), so it is read once
    per robot, from the first state seen."""
    found = _COAXIAL.get(robot)
    if found is None:
        found = {}
        z = state.R_world_segment[:, :, 2]
        segs = robot.segments
        for a in range(len(segs) - 1):
            b = a + 1
            if segs[a].body == segs[b].body:
                continue
            ends = np.array([state.origin[a], state.origin[a] + robot.lengths[a] * z[a],
                             state.origin[b], state.origin[b] + robot.lengths[b] * z[b]])
            j = int(np.flatnonzero(state.support[b])[-1])  # the child's own joint (0-based)
            v = state.V_world[:, j] + np.cross(state.W_world[:, j], ends)  # [m/rad] (4, 3)
            if np.max(np.linalg.norm(v, axis=1)) <= ON_AXIS:
                found[a] = j
        _COAXIAL[robot] = found
    return found


def _select(robot: RobotModel, cands: list[tuple[Point, str]], n: int):
    """At most n candidates, best first, every body among them named before a body's second
    candidate is kept (valley ends on one link must not crowd out a rival on another)."""
    cands = sorted(cands, key=lambda c: c[0].cost)
    seen: set[str] = set()
    first, rest = [], []
    for c in cands:
        body = robot.segments[c[0].segment].body
        (rest if body in seen else first).append(c)
        seen.add(body)
    keep = {id(c) for c in (first + rest)[:n]}
    return tuple(c for c in cands if id(c) in keep)


_WINDOW = np.arange(-2, 3)[None, :]
# A basin's bound this far (relative) below sqrt(2 * the best's cost) may hold a deeper
# minimum: far above rounding, far below any cost difference that matters (2e-9 of the cost).
_BELOW = 1e-9


def _unpolished_minima(robot, prof: ProfileGrid, exclude: list[Point], limit: float,
                       exclude_idx=None, floor: float | None = None):
    """The grid minima the search did not polish and whose basin may reach ``limit``,
    polished now (search.polish on the bracket of its neighbours).

    A basin narrower than the grid (an exact rival without noise) has no sample near its
    floor. Which basins may reach ``limit``: with r = sqrt(2 cost) (the relative residual,
    convex across a basin: sqrt(floor + a x^2)), the secant through two samples on one
    side, extended across the bracket, lies below r there; a basin is polished where that
    bound falls to sqrt(2 limit). With ``floor`` (the best's cost), a minimum whose sample
    is within the limit is polished too where its bound falls below sqrt(2 floor): a basin
    deeper than the best between two samples. Returns the polished Points.
    """
    seg, t, cost = prof.segment, prof.t, prof.cost
    n = len(seg)
    idx = grid_minima(prof)
    threshold = math.sqrt(2.0 * limit)
    if floor is None:
        # A minimum whose own sample is within the limit is seen by the grid already.
        idx = idx[cost[idx] > limit]
    else:
        # ... but its basin may still fall below the best between its samples: polished
        # where the bound falls below sqrt(2 floor), by more than rounding (a plateau at the
        # best's level, flat to rounding, has nothing deeper to show).
        deeper = math.sqrt(2.0 * max(floor, 0.0)) * (1.0 - _BELOW)
        threshold = np.where(cost[idx] > limit, threshold, deeper)
    if len(idx) == 0:
        return []
    # The +-2 neighbours of each minimum (clipped at the grid's ends), gathered once.
    w = np.minimum(np.maximum(idx[:, None] + _WINDOW, 0), n - 1)  # (M, 5)
    S, T = seg[w], t[w]
    R = np.sqrt(2.0 * np.maximum(cost[w], 0.0))

    def extend(a, b, c):  # value at T[:, c] of the line through columns a, b (b between)
        h = T[:, b] - T[:, a]
        h = np.where(h == 0.0, np.inf, h)  # a clipped index at the grid's ends: no bound
        return R[:, b] + (R[:, b] - R[:, a]) * (T[:, c] - T[:, b]) / h

    has_lo = (idx > 0) & (S[:, 1] == S[:, 2])
    has_hi = (idx < n - 1) & (S[:, 3] == S[:, 2])
    inner = np.minimum(extend(1, 2, 3), extend(3, 2, 1))
    last = extend(0, 1, 2)  # a segment's last sample: bracket [t[i-1], t[i]]
    first = extend(4, 3, 2)
    bound = np.where(has_lo & has_hi, inner, np.where(has_lo, last, first))
    keep = ~(bound > threshold)  # nan (no bound) polishes
    if not keep.any():  # no basin reaches the limit: no nearest lookups
        return []
    # The minima the search polished already (the nearest samples of ``exclude``).
    done = np.zeros(n, dtype=bool)
    done[_nearest(prof, exclude) if exclude_idx is None else exclude_idx] = True
    keep &= ~done[idx]
    if not keep.any():
        return []
    lo = np.where(has_lo, T[:, 1], T[:, 2])[keep]
    hi = np.where(has_hi, T[:, 3], T[:, 2])[keep]
    return polish(robot, prof.meas, S[keep, 2], lo, hi)[0]


def _nearest(prof: ProfileGrid, points: list[Point]) -> np.ndarray:
    """(M,) int: per point, the index of the nearest sample of the point's own segment."""
    n = len(prof.s)
    seg, t_all, valid = prof.segment, prof.t, prof.valid
    # Samples are sorted by s; a segment's end and the next one's start share an s, so the
    # nearest same-segment sample is among the two on either side of the insertion point.
    # A reduced profile (search.near_profile) adds breakers that repeat a sample's s, so
    # look a little wider (insertion point - 4 to + 3), and fall back to the whole segment
    # where that finds none. M is a handful of points: scalar Python on the window is
    # cheaper than numpy calls on (M, 8) arrays.
    pos = np.searchsorted(prof.s, [p.s for p in points]).tolist()
    out = []
    for p, j in zip(points, pos, strict=True):
        a, b = min(max(j - 4, 0), n - 1), min(j + 3, n - 1) + 1
        k, t = p.segment, p.t
        best_i, best_gap = a, math.inf
        for i, kk, ti, ok in zip(range(a, b), seg[a:b].tolist(), t_all[a:b].tolist(),
                                 valid[a:b].tolist(), strict=True):
            # An exact tie goes to a valid sample: search.near_profile's breakers copy the
            # place of the sample after them, invalid.
            gap = (abs(ti - t) if kk == k else math.inf) + (0.0 if ok else 1e-12)
            if gap < best_gap:
                best_i, best_gap = i, gap
        if not math.isfinite(best_gap):
            same = np.flatnonzero(seg == k)
            if len(same):
                best_i = int(same[np.argmin(np.abs(t_all[same] - t) + 1e-12 * ~valid[same])])
        out.append(best_i)
    return np.array(out, dtype=np.intp)


def nearest_on_near(near: ProfileGrid, src: np.ndarray, best_idx: int, keep_idx: np.ndarray,
                    points: list[Point]) -> np.ndarray:
    """nearest_samples(near, points) for a reduced profile (search.near_profile_with_source's
    ``near`` and ``src``) from the points' nearest samples of the whole profile (best_idx for
    points[0], keep_idx for the rest): a point's nearest sample is kept in ``near`` (its
    nearest among fewer samples), the real sample after any breaker that copies its place.
    A sample the reduction left out (the best's, where near_profile chose another) is looked
    up on ``near`` itself."""
    idx = np.concatenate(([best_idx], keep_idx)).astype(np.intp)
    pos = np.searchsorted(src, idx, side="right") - 1
    lost = (pos < 0) | (src[np.maximum(pos, 0)] != idx)
    if lost.any():
        redo = np.flatnonzero(lost)
        pos[redo] = _nearest(near, [points[i] for i in redo.tolist()])
    return pos


def nearest_samples(prof: ProfileGrid, points: list[Point]) -> np.ndarray:
    """(M,) int: per point, the index of the nearest sample of its own segment."""
    return _nearest(prof, points) if points else np.zeros(0, dtype=int)


def unpolished_minima(robot, prof: ProfileGrid, exclude: list[Point], limit: float,
                      exclude_idx=None, floor: float | None = None):
    """The grid minima of ``prof`` the search did not polish whose basin may reach ``limit``,
    polished (what ``analyze(refine=True)`` adds; run it on the whole profile before
    ``search.near_profile`` and pass ``refine=False``). ``exclude_idx``: the nearest samples
    of ``exclude`` (``nearest_samples(prof, exclude)``) where the caller has them.
    ``floor``: the best's cost; the minima within the limit whose basin may fall below it
    are polished too (one of them may be the global minimum)."""
    return _unpolished_minima(robot, prof, exclude, limit, exclude_idx, floor)


def _bodies(robot: RobotModel, segs: np.ndarray) -> str:
    names: list[str] = []
    for k in segs:
        b = robot.segments[int(k)].body
        if not names or names[-1] != b:
            names.append(b)
    return ", ".join(names)
