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
from dataclasses import dataclass

import numpy as np

from .model import RobotModel
from .objective import Measurement
from .search import (
    Point,
    ProfileGrid,
    grid_minima,
    nearest_of_segment,
    polish,
    remember_nearest,
)
from .tolerance import chi2_sf as chi2_sf  # the ambiguity tolerances' statistics, re-exported
from .tolerance import rival_tolerance as rival_tolerance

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


def analyze(robot: RobotModel, meas: Measurement, prof: ProfileGrid, best: Point,
            polished: list[Point], *, tol_rival: float, tol_flat: float, distance: float,
            max_candidates: int, refine: bool = True, nearest=None) -> AmbiguityResult:
    """Find rival minima and flat valleys on the sampled profile around the best point.

    ``refine``: polish the grid minima the search left that may reach the tolerance (the
    normal model's profile only: the polish evaluates that profile). ``nearest``: the
    samples of ``prof`` nearest [best, *polished] (nearest_samples), where the caller has
    them (with ``refine=False``)."""
    state = meas.state
    seg = prof.segment
    P, dist = sample_distances(state, prof, best)  # [m] (K, 3), (K,) from the best point
    # Consecutive samples are connected inside a segment, and across a boundary when the
    # two segments meet (within JOIN_GAP) at this q.
    link = (seg[1:] == seg[:-1]) | joined_segments(robot, state)[seg[:-1]]  # (K-1,) i -- i+1

    def span(i0: int, i1: int) -> float:
        """[m] Straight distance between samples i0 and i1."""
        return math.dist(P[i0].tolist(), P[i1].tolist())

    # A basin narrower than the grid (noise-free, a sharp minimum) may have no sample within
    # the tolerance although its polished minimum fits exactly: each polished point lends
    # its cost to its nearest sample, so that every polished minimum within the tolerance
    # forms a run of its own.
    if refine:
        limit = best.cost + tol_rival
        polished = [*polished, *_unpolished_minima(robot, prof, [best, *polished], limit)]
        nearest = None
    if nearest is None:
        nearest = _nearest(prof, [best, *polished])
    i_best, *near = nearest.tolist()
    cost = _lent_costs(prof, [best, *polished], [i_best, *near])
    level = min(best.cost, float(cost[i_best]))

    dist_l = dist.tolist()

    def far(i: int) -> bool:
        return dist_l[i] >= distance

    # 1. The best's own basin at the noise level: where the contact can be.
    ok = prof.valid & (cost <= level + tol_rival)
    ok[i_best] = True
    ok_runs = _runs(ok, link)
    b0, b1 = next((r for r in ok_runs if r[0] <= i_best <= r[1]), (i_best, i_best))
    interval = (min(float(prof.s[b0]), best.s), max(float(prof.s[b1]), best.s))
    if max(dist_l) < 0.49 * distance:
        # Every sample is within half the distance of the best (with a margin for rounding):
        # no run reaches a far sample (no rival, no interval end) and no flat stretch spans
        # the distance (no valley). The usual unambiguous answer, without the steps below.
        return AmbiguityResult((), (), interval, "", "", ())

    # 2. Flat valleys inside the basin, else the basin's far ends.
    cands, valleys, reasons = _basin_kinds(robot, prof, cost, link[b0:b1], b0, b1, span,
                                           far, tol_flat, distance)

    # 3. Rival minima elsewhere, within the noise tolerance.
    rivals = _rival_runs(robot, prof, cost, link, ok_runs, b0, dist, dist_l, polished, near,
                         cands, valleys, span, distance, tol_flat)
    if rivals:
        reasons.append(_rival_part(robot, rivals, best, tol_rival))
    kinds = {k for _, k in cands}
    kind = ("valley" if valleys else "rival" if "minimum" in kinds
            else "uncertain" if kinds else "")
    return AmbiguityResult(
        select_candidates(robot, cands, max_candidates), tuple(valleys), interval,
        "; ".join(text for _, text in reasons), kind, tuple(reasons),
    )


def sample_distances(state, prof: ProfileGrid, best: Point,
                     idx=None) -> tuple[np.ndarray, np.ndarray]:
    """([m] (K, 3) positions o + t z of ``prof``'s samples (those of ``idx`` where given),
    [m] (K,) their distances from ``best``'s point), world frame: the rows gathered with
    ``take`` (the fancy index's rows, at less cost) and each row's squares summed left to
    right as np.add.reduce sums a row of three (the same bits; the columns' adds cost less:
    tests/test_judge_speed.py)."""
    z = state.R_world_segment[:, :, 2]
    seg, t = (prof.segment, prof.t) if idx is None else (prof.segment[idx], prof.t[idx])
    P = state.origin.take(seg, axis=0) + t[:, None] * z.take(seg, axis=0)
    d = P - (state.origin[best.segment] + best.t * z[best.segment])
    d *= d
    return P, np.sqrt(d[:, 0] + d[:, 1] + d[:, 2])


def _runs(mask: np.ndarray, link: np.ndarray) -> list[tuple[int, int]]:
    """Maximal [i0, i1] stretches of connected samples (``link`` (K-1,): i -- i+1) where
    ``mask`` (K,) holds."""
    joint = mask[:-1] & mask[1:] & link  # i and i+1 in one run
    starts = (mask & ~np.concatenate(([False], joint))).nonzero()[0]
    ends = (mask & ~np.concatenate((joint, [False]))).nonzero()[0]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _rival_part(robot: RobotModel, rivals: list[Point], best: Point, tol_rival: float):
    """The ("rival", sentence) part of rival minima."""
    bodies = list(dict.fromkeys(robot.segments[p.segment].body for p in rivals))
    return ("rival", f"rival minima on {', '.join(bodies)} (best rival cost "
                     f"{min(p.cost for p in rivals):.2e} vs {best.cost:.2e}, within the noise "
                     f"tolerance {tol_rival:.1e})")


def _rival_runs(robot: RobotModel, prof: ProfileGrid, cost: np.ndarray, link: np.ndarray,
                ok_runs, b0: int, dist: np.ndarray, dist_l: list[float], polished: list[Point],
                near: list[int], cands: list, valleys: list, span, distance: float,
                tol_flat: float):
    """The rival minima of analyze's step 3: each run within the tolerance other than the
    best's (``b0`` its start) that reaches ``distance`` [m] from the best (``dist`` (K,),
    ``dist_l`` the same as a list), its lowest far point (a polished one where the run
    holds one) appended to ``cands``, and its flat stretch (a valley, with its ends) to
    ``valleys`` and ``cands``. Returns the rivals' Points."""
    rivals: list[Point] = []
    for i0, i1 in ok_runs:
        # A run that starts within ``distance`` of the best (across a gap the join test
        # does not bridge) can still reach far from it: its far part is the rival.
        if i0 == b0 or max(dist_l[i0 : i1 + 1]) < distance:
            continue
        far_i = i0 + (dist[i0 : i1 + 1] >= distance).nonzero()[0]
        i_min = int(far_i[cost[far_i].argmin()])
        inside = [p for p, i in zip(polished, near, strict=True)
                  if i0 <= i <= i1 and dist_l[i] >= distance]
        p = min(inside, key=lambda p: p.cost) if inside else prof.point(robot, i_min)
        cands.append((p, "minimum"))
        flat_here = _run_around(i_min, p.cost + tol_flat, cost, prof.valid, link)
        if flat_here is not None and span(*flat_here) >= distance:
            j0, j1 = flat_here
            valleys.append((float(prof.s[j0]), float(prof.s[j1])))
            cands.extend([(prof.point(robot, j0), "valley_end"),
                          (prof.point(robot, j1), "valley_end")])
        rivals.append(p)
    return rivals


def _lent_costs(prof: ProfileGrid, points: list[Point], idx: list[int]) -> np.ndarray:
    """(K,) ``prof.cost`` with each point's cost lent to its nearest sample ``idx`` where it
    is lower (a basin narrower than the grid then has a sample at its floor)."""
    cost = prof.cost.copy()
    for p, i in zip(points, idx, strict=True):
        if p.cost < cost[i]:
            cost[i] = p.cost
    return cost

def _run_around(i: int, level: float, cost: np.ndarray, valid: np.ndarray,
                link: np.ndarray) -> tuple[int, int] | None:
    """The maximal run [j0, j1] of connected valid samples with cost <= ``level`` that
    holds sample i, or None where sample i is not one of them: grown from i in scalar
    arithmetic (such a run is a few samples; a valley's, a few dozen), each element read as
    a Python scalar (``item``: float(cost[j]) and bool(valid[j]), less the numpy scalars)."""
    c, v, lk = cost.item, valid.item, link.item
    if not (v(i) and c(i) <= level):
        return None
    j0, j1, last = i, i, len(cost) - 1
    stop = max(i - _SCALAR_RUNS, 0)
    while j0 > stop and lk(j0 - 1) and v(j0 - 1) and c(j0 - 1) <= level:
        j0 -= 1
    if j0 == stop > 0 and lk(j0 - 1) and v(j0 - 1) and c(j0 - 1) <= level:
        # A long run (a valley's): the rest of its left part in numpy passes, the same test.
        go = link[:j0] & valid[:j0] & (cost[:j0] <= level)  # j may join j + 1, j < j0
        bad = (~go).nonzero()[0]
        j0 = int(bad[-1]) + 1 if len(bad) else 0
    stop = min(i + _SCALAR_RUNS, last)
    while j1 < stop and lk(j1) and v(j1 + 1) and c(j1 + 1) <= level:
        j1 += 1
    if j1 == stop < last and lk(j1) and v(j1 + 1) and c(j1 + 1) <= level:
        go = link[j1:] & valid[j1 + 1 :] & (cost[j1 + 1 :] <= level)  # j + 1 joins j >= j1
        bad = (~go).nonzero()[0]
        j1 = j1 + int(bad[0]) if len(bad) else last
    return j0, j1


def _basin_kinds(robot: RobotModel, prof: ProfileGrid, cost: np.ndarray, link,
                 b0: int, b1: int, span, far, tol_flat: float, distance: float):
    """analyze's step 2 on the best's basin, the run [b0, b1] of ``prof`` (every sample of
    it within the tolerance; ``cost`` with the polished points' costs lent; ``link``
    (b1 - b0,) bool: samples i and i + 1 connected, for i in [b0, b1), or None: all are):
    flat valleys
    inside it, stretches where the profile stays within tol_flat of its own minimum on
    that segment (noise may tilt the basin so that the best lies just beside the valley,
    never inside it), their far ends "valley_end" candidates; else the basin's far ends
    "interval_end" (uncertain). ``span(i0, i1)`` [m] and ``far(i)`` measure on ``prof``'s
    samples. Returns (candidates, valleys, (code, sentence) parts), lists to extend."""
    seg = prof.segment
    cands: list[tuple[Point, str]] = []
    valleys: list[tuple[float, float]] = []
    reasons: list[tuple[str, str]] = []
    for i0, i1 in flat_runs(seg, cost, link, b0, b1, tol_flat):
        if i0 == i1:  # one sample (a basin's floor): no length, below any distance (> 0)
            continue
        length = span(i0, i1)
        if length < distance:
            continue
        valleys.append((float(prof.s[i0]), float(prof.s[i1])))
        for i in (i0, i1):
            if far(i):
                cands.append((prof.point(robot, i), "valley_end"))
        reasons.append(("valley",
            f"flat valley: the torques fit equally well along "
            f"{length * 100:.0f} cm of {bodies_text(robot, seg[i0 : i1 + 1])} "
            f"(too few joints respond there to fix the point)"
        ))
    if not valleys and (far(b0) or far(b1)):
        for i in (b0, b1):
            if far(i):
                cands.append((prof.point(robot, i), "interval_end"))
        reasons.append(("uncertain",
            f"uncertain: within the noise the torques fit along "
            f"{span(b0, b1) * 100:.0f} cm of {bodies_text(robot, seg[b0 : b1 + 1])}"
        ))
    return cands, valleys, reasons


def lone_basin(robot: RobotModel, meas: Measurement, prof: ProfileGrid, best: Point,
               polished: list[Point], nearest: np.ndarray, *, tol_rival: float,
               tol_flat: float, distance: float, max_candidates: int):
    """``analyze``'s answer, read off the whole profile without reducing it, where every
    sample within the tolerance forms one run: the best's basin, and no rival. None where
    that does not hold (or where search.near_profile would see another sample as the
    best's): the caller runs the whole analysis.

    ``nearest``: the samples of ``prof`` nearest [best, *polished] (nearest_samples). The
    same samples are within the tolerance as on the reduced profile (each point lends its
    cost to its nearest sample; near_profile keeps every sample within reach of the best
    level and those nearest samples), and the same run is the basin, so the answer is the
    one analyze gives there (tests/test_fast_paths.py compares them)."""
    seg, t, valid = prof.segment, prof.t, prof.valid
    idx = nearest.tolist()
    cost = _lent_costs(prof, [best, *polished], idx)
    i_best = idx[0]
    i_near = nearest_of_segment(prof, best)  # near_profile's nearest sample
    level = min(best.cost, float(cost[i_best]))
    if i_near != i_best or level + tol_rival > min(best.cost, float(prof.cost[i_near])) + (
            tol_rival + tol_flat):
        return None
    ok = valid & (cost <= level + tol_rival)
    ok[i_best] = True
    inside = ok.nonzero()[0]
    b0, b1 = int(inside[0]), int(inside[-1])
    if b1 - b0 + 1 != len(inside):  # more than one stretch: a rival may be among them
        return None
    state = meas.state
    k0, k1 = int(seg[b0]), int(seg[b1])
    if k0 != k1:  # the samples are linked where each boundary between its segments joins
        joined = joined_segments(robot, state)
        if not all(joined[k0:k1].tolist()):  # two segments that do not meet: two runs
            return None
    link = None  # every pair of the basin's samples linked (the usual basin: one segment)
    # Positions [m] of the few samples asked about, in scalar arithmetic (the products and
    # sums analyze computes per component): o + t z of the sample's segment.
    origin, z = state.origin.tolist(), state.R_world_segment[:, :, 2].tolist()

    def at(i: int) -> list[float]:
        k, ti = int(seg[i]), float(t[i])
        return [o + ti * d for o, d in zip(origin[k], z[k], strict=True)]

    best_xyz = [o + best.t * d for o, d in zip(origin[best.segment], z[best.segment],
                                              strict=True)]

    def span(i0: int, i1: int) -> float:
        return math.dist(at(i0), at(i1))

    def far(i: int) -> bool:
        d = [a - b for a, b in zip(at(i), best_xyz, strict=True)]
        return math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) >= distance

    cands, valleys, reasons = _basin_kinds(robot, prof, cost, link, b0, b1, span, far,
                                           tol_flat, distance)
    interval = (min(float(prof.s[b0]), best.s), max(float(prof.s[b1]), best.s))
    kind = "valley" if valleys else "uncertain" if cands else ""
    return AmbiguityResult(
        select_candidates(robot, cands, max_candidates), tuple(valleys), interval,
        "; ".join(text for _, text in reasons), kind, tuple(reasons),
    )


def joined_segments(robot: RobotModel, state) -> np.ndarray:
    """(nseg,) bool: segment k's end meets segment k + 1's start within JOIN_GAP at this q
    (False for the last). Kept on the state: each estimate asks it of one state."""
    cached = state.__dict__.get("_joined")
    if cached is not None:
        return cached
    z = state.R_world_segment[:, :, 2]
    gap = state.origin[:-1] + robot.lengths[:-1, None] * z[:-1] - state.origin[1:]
    joined = np.zeros(len(state.origin), dtype=bool)
    joined[:-1] = (gap * gap).sum(axis=1) < JOIN_GAP**2
    object.__setattr__(state, "_joined", joined)
    return joined


# flat_runs groups at most this many flat samples in scalar arithmetic (more: numpy's).
_SCALAR_RUNS = 24


def flat_runs(seg: np.ndarray, cost: np.ndarray, link: np.ndarray | None, b0: int, b1: int,
               tol_flat: float) -> list[tuple[int, int]]:
    """The runs of connected samples in [b0, b1] (``link`` (b1 - b0,) bool: i and i + 1
    connected; None: every pair connected) whose cost is within ``tol_flat`` of the floor
    of their own segment's samples in [b0, b1] (index pairs into the whole profile)."""
    c, sg = cost[b0 : b1 + 1], seg[b0 : b1 + 1]
    if sg[0] == sg[-1]:  # the usual basin: one segment
        flat = c <= float(c[c.argmin()]) + tol_flat  # c.min(), less the method's call
    else:
        flat = np.empty(len(c), dtype=bool)
        cuts = [0, *(np.flatnonzero(sg[1:] != sg[:-1]) + 1).tolist(), len(c)]
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):  # each segment's samples
            ca = c[a:b]
            np.less_equal(ca, float(ca[ca.argmin()]) + tol_flat, out=flat[a:b])
    # The flat samples are few (each segment's floor) or a valley's stretch (a hundred and
    # more): grouped in scalar arithmetic on Python lists (an array's element read costs
    # more than the whole list's conversion).
    nz = flat.nonzero()[0]
    if len(nz) > _SCALAR_RUNS:  # a valley's stretch: its breaks found in a few numpy passes
        new = np.empty(len(nz), dtype=bool)  # nz[j] starts a run
        new[0] = True
        np.not_equal(nz[1:] - nz[:-1], 1, out=new[1:])
        if link is not None:
            new[1:] |= ~link[nz[1:] - 1]
        last_of = np.empty(len(nz), dtype=bool)  # nz[j] ends one
        last_of[:-1] = new[1:]
        last_of[-1] = True
        return list(zip((nz[new] + b0).tolist(), (nz[last_of] + b0).tolist(), strict=True))
    runs: list[tuple[int, int]] = []
    lk = link.tolist() if link is not None else None
    start = last = -2
    for i in nz.tolist():
        if i != last + 1 or (lk is not None and not lk[i - 1]):  # a new run (i - 1 not
            # flat, or not linked)
            if last >= 0:
                runs.append((start + b0, last + b0))
            start = i
        last = i
    if last >= 0:
        runs.append((start + b0, last + b0))
    return runs

def select_candidates(robot: RobotModel, cands: list[tuple[Point, str]], n: int):
    """At most n candidates, best first, every body among them named before a body's second
    candidate is kept (valley ends on one link must not crowd out a rival on another)."""
    cands = sorted(cands, key=lambda c: c[0].cost)
    if len(cands) <= n:  # every one kept: the sorted list itself
        return tuple(cands)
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
# [cost] The cost's own rounding (1 - sqrt(cos^2) near cos = 1, a few ulps of 1 and the
# closed form's cancellations): a basin is deeper than the best only by more than this, so a
# noise-free plateau at cost 0 (a flat valley) is not polished minimum by minimum for
# differences of rounding (seen up to 2e-14 on such plateaus; 1e-12 is 1e-4 of the smallest
# rival tolerance, cost_tol). In r = sqrt(2 cost) it is COST_ROUND / r, at most
# sqrt(2 COST_ROUND) = 1.4e-6 near r = 0 (a plateau at cost 0).
COST_ROUND = 1e-12


_SECANT_A = np.array([1, 3, 0, 4])  # the secants' first columns ...
_SECANT_B = np.array([2, 2, 1, 3])  # ... their second ...
_SECANT_C = np.array([3, 1, 2, 2])  # ... and the column they are extended to
_SECANTS: dict[int, tuple] = {}


def _secant_table(seg: np.ndarray, t: np.ndarray):
    """Per sample i of a grid (segments ``seg``, offsets ``t`` [m]): the clipped window
    i - 2 .. i + 2 (K, 5); whether sample i has a neighbour of its own segment below and
    above (K,) bool; and the two secants that bound a basin at i (_unpolished_minima):
    (K, 4) grid indices (A_x, A_y, B_x, B_y) of the secants' samples and (K, 2, 2) their
    steps [m] ((T_c - T_b) of x and y, then h = T_b - T_a of x and y, inf where h is 0: a
    clipped index at the grid's ends gives no slope). The two are (1, 2, 3) and (3, 2, 1)
    of the window for an inner sample, (0, 1, 2) twice for a segment's last, (4, 3, 2)
    twice for its first. Kept for the grids' own (read-only, never changed) arrays, which
    every profile of a grid shares."""
    hit = _SECANTS.get(id(t))
    if hit is not None and hit[0] is t and hit[1] is seg:
        return hit[2]
    n = len(t)
    i = np.arange(n)
    win = np.minimum(np.maximum(i[:, None] + _WINDOW, 0), n - 1)
    T, S = t[win], seg[win]
    h = T[:, _SECANT_B] - T[:, _SECANT_A]
    steps = np.stack([T[:, _SECANT_C] - T[:, _SECANT_B], np.where(h == 0.0, np.inf, h)],
                     axis=1)  # (K, 2, 4): the four secants
    has_lo = (i > 0) & (S[:, 1] == S[:, 2])
    has_hi = (i < n - 1) & (S[:, 3] == S[:, 2])
    # The two secants whose lower value bounds the basin (the same one twice at an end).
    pick = np.where((has_lo & has_hi)[:, None], [0, 1], np.where(has_lo[:, None], 2, 3))
    rows = i[:, None]
    ab = np.concatenate((win[rows, _SECANT_A[pick]], win[rows, _SECANT_B[pick]]), axis=1)
    st = steps[rows[:, :, None], np.arange(2)[None, :, None], pick[:, None, :]]  # (K, 2, 2)
    out = (win, has_lo, has_hi, ab, np.ascontiguousarray(st))
    if not (t.flags.writeable or seg.flags.writeable):
        if len(_SECANTS) > 64:  # many grids come and go: start over
            _SECANTS.clear()
        _SECANTS[id(t)] = (t, seg, out)
    return out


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
    idx = grid_minima(prof)
    threshold = math.sqrt(2.0 * limit)
    if floor is None:
        # A minimum whose own sample is within the limit is seen by the grid already.
        idx = idx[cost[idx] > limit]
    else:
        # ... but its basin may still fall below the best between its samples: polished
        # where the bound falls below sqrt(2 floor), by more than rounding (a plateau at the
        # best's level, flat to rounding, has nothing deeper to show).
        r_floor = math.sqrt(2.0 * max(floor, 0.0))
        # The cost's rounding in r: COST_ROUND / r where r is large (dr = dcost / r), at most
        # sqrt(2 COST_ROUND) where r is near 0.
        r_round = min(math.sqrt(2.0 * COST_ROUND), COST_ROUND / max(r_floor, 1e-300))
        deeper = r_floor * (1.0 - _BELOW) - r_round
        threshold = np.where(cost.take(idx) > limit, threshold, deeper)
    if len(idx) == 0:
        return []
    # The secants, through samples (a, b) extended to c, as extend(a, b, c) of the window
    # i - 2 .. i + 2: (1, 2, 3) and (3, 2, 1) bound an inner minimum (the lower of the two),
    # (0, 1, 2) a segment's last sample (bracket [t[i-1], t[i]]), (4, 3, 2) a segment's
    # first; the grid's own table holds each sample's two (one twice) and their steps.
    win, has_lo, has_hi, ab, st = _secant_table(seg, t)
    R = cost.take(ab.take(idx, axis=0))  # (M, 4): A_x, A_y, B_x, B_y (take: fewer calls')
    np.maximum(R, 0.0, out=R)
    R *= 2.0
    np.sqrt(R, out=R)  # r = sqrt(2 cost)
    Rb = R[:, 2:]
    ext = Rb - R[:, :2]  # Rb + (Rb - Ra) (T_c - T_b) / h, in that order
    steps = st.take(idx, axis=0)
    ext *= steps[:, 0]
    ext /= steps[:, 1]
    ext += Rb
    keep = ~(np.minimum(ext[:, 0], ext[:, 1]) > threshold)  # nan (no bound) polishes
    if not np.count_nonzero(keep):  # no basin reaches the limit: no nearest lookups
        return []
    # The minima the search polished already (the nearest samples of ``exclude``).
    # The kept minima's samples (a few: looked up as Python ints), their windows looked up
    # once, not all M.
    done = _nearest(prof, exclude) if exclude_idx is None else np.asarray(exclude_idx)
    done = set(done.tolist())
    ik = [i for i in idx[keep].tolist() if i not in done]
    if not ik:
        return []
    ik = np.array(ik, dtype=np.intp)
    wk = win.take(ik, axis=0)  # (m, 5)
    T = t.take(wk)
    lo = np.where(has_lo.take(ik), T[:, 1], T[:, 2])
    hi = np.where(has_hi.take(ik), T[:, 3], T[:, 2])
    points = polish(robot, prof.meas, seg.take(ik), lo, hi)[0]
    remember_nearest(prof, points, wk[:, 1:4].ravel().tolist())
    return points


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
    known = prof.__dict__.get("_nearest_of", {})  # the polish's (search.remember_nearest)
    out = []
    missed = []  # the points the polish did not keep, looked up below
    for p in points:
        hit = known.get(id(p))
        if hit is not None and hit[0] is p:
            out.append(hit[1])
        else:
            out.append(-1)
            missed.append(p)
    if not missed:
        return np.array(out, dtype=np.intp)
    pos = iter(prof.s.searchsorted([p.s for p in missed]).tolist())
    for m, p in enumerate(points):
        if out[m] >= 0:
            continue
        j = next(pos)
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
        out[m] = best_i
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
    pos = src.searchsorted(idx, side="right") - 1
    lost = (pos < 0) | (src[np.maximum(pos, 0)] != idx)
    if np.count_nonzero(lost):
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


def bodies_text(robot: RobotModel, segs: np.ndarray) -> str:
    """The bodies of segments ``segs`` (ordered by s) in order, each named once."""
    names: list[str] = []
    for k in dict.fromkeys(np.asarray(segs).tolist()):
        b = robot.segments[k].body
        if not names or names[-1] != b:
            names.append(b)
    return ", ".join(names)
