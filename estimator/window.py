"""The one-basin analysis of a tracking window (``window_basin``): the tracker's plain local
step judges the best's basin on the window's samples alone, as ``ambiguity.analyze`` judges
it on the whole profile (the basin at the noise level, its flat valleys, their far ends or
the basin's far ends as candidates), or says it cannot (the basin reaches the window's edge,
or a rival lies in it). Its hot path in Python floats where that gives numpy's bits
(tests/test_window_speed.py)."""

from __future__ import annotations

import math

import numpy as np

from .ambiguity import (
    AmbiguityResult,
    bodies_text,
    flat_runs,
    joined_segments,
    nearest_samples,
    sample_distances,
    select_candidates,
)
from .model import RobotModel
from .objective import Measurement
from .search import (
    LAST_INNER,
    ZOOM_POINTS,
    Point,
    ProfileGrid,
    normal_point,
    profile_at,
    unit_list,
    zoom_vertex,
)


def window_polish(robot: RobotModel, win: ProfileGrid, point: Point,
                  evals: int = 0) -> tuple[Point, int]:
    """(Point, ``evals`` + its evaluations): the window's best grid minimum polished on
    its bracket as search.polish_minima(robot, win, 1) polishes it (its neighbours on its
    own segment, the bracket's ZOOM_POINTS offsets, the parabola through the lowest and
    its neighbours, the vertex kept where no worse), kept where no worse than ``point``
    (local_search's answer). The zoom's samples are evaluated one at a time, from the one
    nearest ``point`` downhill to a local minimum of the zoom (about 4-6 evaluations
    instead of 33): polish's answer (to rounding) wherever the profile has one minimum on
    the bracket, as a basin sampled at the grid spacing has; elsewhere another zoom
    minimum's, still no worse than ``point``. local_search's one parabola through the grid
    samples stops short on a sharp noise-free basin (the clean Panda: cost up to 7e-8
    where the polish reaches 1e-15)."""
    # The lowest sample (the first of a tie): the window's lowest grid minimum (local_search
    # has left the window's inner edges to the fallback), without grid_minima's arrays.
    i = int(win.cost.argmin())
    if not win.valid.item(i):
        return point, evals
    seg, t_all, last = win.segment, win.t, len(win.cost) - 1
    k = seg.item(i)
    a = t_all.item(i - 1) if i > 0 and seg.item(i - 1) == k else t_all.item(i)
    b = t_all.item(i + 1) if i < last and seg.item(i + 1) == k else t_all.item(i)
    d = b - a
    if not d > 0.0:
        return point, evals
    u, meas, row = unit_list(ZOOM_POINTS), win.meas, {}

    def at(m: int) -> float:
        c = row.get(m)
        if c is None:
            c = row[m] = profile_at(meas, k, a + d * u[m])[0]
        return c

    guess = (point.t - a) / d if point.segment == k else 0.5
    m = min(max(round(guess * (ZOOM_POINTS - 1)), 0), ZOOM_POINTS - 1)
    # Downhill to the first of a tie, as argmin finds it on a unimodal row: to the left on
    # <=, else to the right on < (one way: the sample it came from is higher).
    cm, top = at(m), ZOOM_POINTS - 1
    if m > 0 and at(m - 1) <= cm:
        while m > 0 and at(m - 1) <= cm:
            m -= 1
            cm = row[m]
    else:
        while m < top and at(m + 1) < cm:
            m += 1
            cm = row[m]
    j = 1 if m < 1 else LAST_INNER if m > LAST_INNER else m
    t = zoom_vertex(a, b, u, j, at(j - 1), at(j), at(j + 1))  # search.polish's, its fallback
    c, phi, amp = profile_at(meas, k, t)
    if c > cm:
        t = a + d * u[m]
        c, phi, amp = profile_at(meas, k, t)
    evals += len(row) + 1 + (t == a + d * u[m])
    if c <= point.cost:
        point = normal_point(k, t, robot.s_of(k, t), phi, amp, c)
    return point, evals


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
    starts, stops = _window_flat(cb, sb, b0, tol_flat)
    # Positions [m] only where a distance is asked: the stretches within the tolerance
    # outside the basin, the basin's ends and the flat stretches' ends.
    # (every sample of the basin holds ``ok``: the rest of its count lies outside)
    if np.count_nonzero(ok) > b1 - b0 + 1:
        out_i = ok.nonzero()[0].tolist()
        out_i = [i for i in out_i if i < b0 or i > b1]
    else:
        out_i = []
    pos = _window_positions(meas.state, prof, best)
    # A stretch far from the best: a rival (many samples: numpy's form, the same bits).
    if (_any_far(meas.state, prof, best, out_i, distance) if len(out_i) > _SCALAR_MAX
            else any(pos(i)[1] >= distance for i in out_i)):
        return None
    (P0, d0), (P1, d1) = pos(b0), pos(b1)
    ends_d = [d0, d1]
    r = len(starts)
    p_start, p_stop = [pos(i) for i in starts], [pos(i) for i in stops]
    run_d = [d for _, d in p_start] + [d for _, d in p_stop]
    span = [_norm3(b[0], a[0]) for a, b in zip(p_start, p_stop, strict=True)]
    interval = (min(float(prof.s[b0]), best.s), max(float(prof.s[b1]), best.s))
    cands: list[tuple[Point, str]] = []
    valleys, parts = [], []
    for j, (i0, i1, length) in enumerate(zip(starts, stops, span, strict=True)):
        if length < distance:
            continue
        valleys.append((float(prof.s[i0]), float(prof.s[i1])))
        cands.extend((prof.point(robot, i), "valley_end")
                     for i, d in ((i0, run_d[j]), (i1, run_d[r + j])) if d >= distance)
        parts.append(("valley",
            f"flat valley: the torques fit equally well along {length * 100:.0f} cm of "
            f"{bodies_text(robot, seg[i0 : i1 + 1])} (too few joints respond there "
            f"to fix the point)"))
    if not valleys and (ends_d[0] >= distance or ends_d[1] >= distance):
        cands = [(prof.point(robot, i), "interval_end") for i, d in zip((b0, b1), ends_d,
                                                                        strict=True)
                 if d >= distance]
        parts.append(("uncertain",
            f"uncertain: within the noise the torques fit along "
            f"{_norm_np(P1, P0) * 100:.0f} cm of {_basin_bodies(robot, sb)}"))
    kind = "valley" if valleys else "uncertain" if cands else ""
    return AmbiguityResult(select_candidates(robot, cands, max_candidates), tuple(valleys),
                           interval, "; ".join(text for _, text in parts), kind, tuple(parts))


def _window_flat(cb: np.ndarray, sb: np.ndarray, b0: int, tol_flat: float):
    """window_basin's flat stretches of the basin from b0 (costs ``cb``, segments ``sb``):
    runs of samples within tol_flat of their segment's floor, consecutive samples joined
    (ambiguity.flat_runs on the basin, every pair linked), as (starts, stops) lists."""
    runs = flat_runs(sb, cb, None, 0, len(cb) - 1, tol_flat)
    return [a + b0 for a, _ in runs], [b + b0 for _, b in runs]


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
        return int(nearest_samples(prof, [p])[0])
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
    # A segment boundary inside [lo, hi] that the join test does not bridge ends it sooner
    # (none where both ends lie on one segment: a window's segments never decrease).
    if seg[lo] == seg[hi]:
        return _run_or_none(lo, hi, n, grid_ends)
    cut = (seg[lo + 1 : hi + 1] != seg[lo:hi]).nonzero()[0] + lo  # boundary i -- i + 1
    joined = joined_segments(robot, state) if len(cut) else None
    for i in cut.tolist():
        if not joined[int(seg[i])]:
            if i < i_best:
                lo = i + 1
            elif hi > i:
                hi = i
    return _run_or_none(lo, hi, n, grid_ends)


def _run_or_none(lo: int, hi: int, n: int, grid_ends: tuple[bool, bool]):
    """(lo, hi), or None where the run reaches an end of the window of n samples that is not
    an end of the grid."""
    if (lo == 0 and not grid_ends[0]) or (hi == n - 1 and not grid_ends[1]):
        return None
    return lo, hi


def _window_positions(state, prof: ProfileGrid, best: Point):
    """i -> ([m] (x, y, z) backbone point of window sample i, [m] its distance from the best
    point), in scalar arithmetic: numpy's elementwise products and sums per component, the
    squares summed left to right as np.add.reduce sums a row of three (the same bits).
    Each segment's origin and axis are read once."""
    axes: dict[int, tuple] = {}

    def axis(k: int) -> tuple:
        a = axes.get(k)
        if a is None:
            a = axes[k] = (*state.origin[k].tolist(), *state.R_world_segment[k, :, 2].tolist())
        return a

    ox, oy, oz, zx, zy, zz = axis(best.segment)
    t = best.t
    bx, by, bz = ox + t * zx, oy + t * zy, oz + t * zz
    seg, ts = prof.segment, prof.t

    def pos(i: int) -> tuple[tuple[float, float, float], float]:
        ox, oy, oz, zx, zy, zz = axis(int(seg[i]))
        t = float(ts[i])
        x, y, z = ox + t * zx, oy + t * zy, oz + t * zz
        dx, dy, dz = x - bx, y - by, z - bz
        return (x, y, z), math.sqrt(dx * dx + dy * dy + dz * dz)

    return pos


_SCALAR_MAX = 16  # samples outside the basin placed in Python floats, at most


def _any_far(state, prof: ProfileGrid, best: Point, idx: list[int], distance: float) -> bool:
    """Whether a window sample of ``idx`` lies ``distance`` [m] or more from the best point:
    _window_positions' distances in numpy (analyze's sample_distances: the same operations
    elementwise, the squares summed left to right), for many samples at once."""
    return bool(np.count_nonzero(sample_distances(state, prof, best, idx)[1] >= distance))


def _basin_bodies(robot: RobotModel, sb: np.ndarray) -> str:
    """bodies_text of a basin's segments ``sb`` (never decreasing): its one body where the
    basin lies on one segment."""
    k0 = int(sb[0])
    return robot.segments[k0].body if k0 == int(sb[-1]) else bodies_text(robot, sb)


def _norm3(a: tuple, b: tuple) -> float:
    """[m] |a - b| of two 3-vectors: window_positions' arithmetic."""
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _norm_np(a: tuple, b: tuple) -> float:
    """[m] np.linalg.norm(a - b) of two 3-vectors, less its calls: the sqrt of the
    difference's dot with itself, as np.linalg.norm computes a vector's norm."""
    x = np.array([a[0] - b[0], a[1] - b[1], a[2] - b[2]])  # np.subtract's differences
    return math.sqrt(float(x.dot(x)))
