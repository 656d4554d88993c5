"""Searches over the backbone: the exact-in-phi profile, the paper's DIRECT, local tracking.

This is the only file that imports the optimizer library (nlopt).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import nlopt
import numpy as np

from .model import RobotModel
from .objective import (
    NOTHING_TOL,
    RANK_TOL,
    WORST_COST,
    Measurement,
    best_over_phi,
    bracket_profile,
    cost_and_gradient,
    cost_at,
    design_rows,
    pieces_at,
    profile_cost,
    profile_on_grid,
)

# Polish: samples per bracket (one dense round, then a parabola through the best three).
ZOOM_POINTS = 33
LAST_INNER = ZOOM_POINTS - 2  # the last sample with a neighbour on each side


@dataclass(frozen=True)
class Point:
    """One explanation of the measurement, in search coordinates."""

    segment: int
    t: float
    """[m] Offset along the segment axis."""
    s: float
    phi: float
    """[rad]"""
    amplitude: float
    """[N] >= 0: the normal component along u(phi)."""
    cost: float
    tangential: tuple[float, float] = (0.0, 0.0)
    """[N] Friction-cone model only: the force along the segment axis z and along z x u."""


def normal_point(segment: int, t: float, s: float, phi: float, amplitude: float,
                  cost: float) -> Point:
    """``Point(segment, t, s, phi, amplitude, cost)`` (no tangential part), filled."""
    p = _new(Point)  # results.filled's instance, less its field count check
    p.__dict__.update(segment=segment, t=t, s=s, phi=phi, amplitude=amplitude, cost=cost,
                      tangential=(0.0, 0.0))
    return p


_new = object.__new__


_LISTS: dict[int, tuple[np.ndarray, list]] = {}


def _as_list(a: np.ndarray) -> list:
    """``a.tolist()``, kept for the grids' own (read-only, never changed) arrays."""
    hit = _LISTS.get(id(a))
    if hit is not None and hit[0] is a:
        return hit[1]
    out = a.tolist()
    if not a.flags.writeable:
        if len(_LISTS) > 64:  # many grids come and go: start over
            _LISTS.clear()
        _LISTS[id(a)] = (a, out)
    return out


def segment_nearest(segment: np.ndarray, t_all: np.ndarray, k: int, t: float) -> int:
    """The index of the sample of segment k nearest offset t [m] (the first of a tie), among
    samples ordered by s (``segment`` (K,) int, ``t_all`` (K,) [m])."""
    lo, hi = segment.searchsorted(k, "left"), segment.searchsorted(k, "right")
    return int(lo + np.abs(t_all[lo:hi] - t).argmin())


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class ProfileGrid:
    """The profile sampled on the global grid (phi eliminated at every sample)."""

    meas: Measurement
    s: np.ndarray
    """(K,) Backbone coordinates of the samples, increasing."""
    segment: np.ndarray
    """(K,) int Segment of each sample."""
    t: np.ndarray
    """[m] (K,) Offset along its segment."""
    cost: np.ndarray
    """(K,) Best cost over phi."""
    valid: np.ndarray
    """(K,) bool, False where a force there makes no torque."""

    @cached_property
    def phi(self) -> np.ndarray:
        """[rad] (K,) The phi that attains the best cost (computed on first use)."""
        return best_over_phi(self.meas, self.segment, self.t)[1]

    @cached_property
    def amplitude(self) -> np.ndarray:
        """[N] (K,) The least-squares amplitude there (computed on first use)."""
        return best_over_phi(self.meas, self.segment, self.t)[2]

    def point(self, robot: RobotModel, i: int) -> Point:
        """Sample i as a Point."""
        return _point_at(robot, self.meas, int(self.segment[i]), float(self.t[i]))


class Grid(NamedTuple):
    """The profile's fixed samples along the backbone, ordered from base to tip."""

    segment: np.ndarray
    """(K,) int Segment of each sample."""
    t: np.ndarray
    """[m] (K,) Offset along its segment (both ends of every segment included)."""
    s: np.ndarray
    """(K,) Backbone coordinate, increasing."""
    design: np.ndarray
    """(nseg * 3, K) (1, t, t^2) in the rows of each sample's segment (objective.grid_pieces)."""


def make_grid(robot: RobotModel, spacing: float, min_per_segment: int = 8) -> Grid:
    """Sample offsets per segment (both ends included) at about ``spacing`` [m].

    Kept on the robot: every estimator of one robot and spacing shares the grid (its arrays
    read-only), and with it the tables kept for a grid's arrays (_as_list, _segment_starts,
    ambiguity._secant_table), warm from the first estimate of any of them."""
    kept = robot.__dict__.setdefault("_grids", {})
    key = (float(spacing), int(min_per_segment))
    if key in kept:
        return kept[key]
    if len(kept) >= 8:  # a sweep over many spacings: the oldest grid goes
        kept.pop(next(iter(kept)))
    ks, ts = [], []
    for seg in robot.segments:
        n = max(min_per_segment, int(np.ceil(seg.length / spacing)) + 1)
        ks.append(np.full(n, seg.index))
        ts.append(np.linspace(0.0, seg.length, n))
    k = np.concatenate(ks)
    t = np.concatenate(ts)
    s = robot.s_bounds[k] + t / robot.total_length
    design = np.zeros((3 * len(robot.segments), len(k)))
    cols = np.arange(len(k))
    for p in range(3):
        design[3 * k + p, cols] = t**p
    for a in (k, t, s, design):
        a.setflags(write=False)
    kept[key] = grid = Grid(k, t, s, design)
    return grid


def grid_rows(grid, a: int, b: int) -> tuple[int, int] | None:
    """The design rows that hold the segments of the grid's samples a .. b - 1
    (objective.design_rows; None: every row)."""
    seg = _as_list(grid.segment)
    return design_rows(grid.design.shape[0], seg[a], seg[b - 1] + 1)


def sample_profile(meas: Measurement, grid: Grid) -> ProfileGrid:
    cost, valid = profile_on_grid(meas, grid.design)
    return profile_grid(meas, grid.s, grid.segment, grid.t, cost, valid)


def profile_grid(meas: Measurement, s, segment, t, cost, valid) -> ProfileGrid:
    """``ProfileGrid(meas, s, segment, t, cost, valid)``, its fields straight into the
    instance (the generated __init__ sets each through object.__setattr__)."""
    prof = _new(ProfileGrid)
    prof.__dict__.update(meas=meas, s=s, segment=segment, t=t, cost=cost, valid=valid)
    return prof


def _points(robot: RobotModel, meas: Measurement, k: np.ndarray, t: np.ndarray) -> list[Point]:
    cost, phi, amp, _ = best_over_phi(meas, k, t)
    return [
        Point(int(kk), float(tt), robot.s_of(int(kk), float(tt)), float(p), float(a), float(c))
        for kk, tt, p, a, c in zip(k, t, phi, amp, cost, strict=True)
    ]


def polish(robot: RobotModel, meas: Measurement, k, lo, hi):
    """Minimize the profile on brackets [lo, hi] [m] of segments k ((M,) arrays or lists
    each), all at once.

    One dense round of ZOOM_POINTS samples per bracket, then a parabola through the best
    sample and its neighbours; the parabola's vertex is kept only where it is no worse.
    Returns (list of M Points, evaluations).
    """
    k_list = k if type(k) is list else k.tolist()
    lo_list = lo if type(lo) is list else lo.tolist()
    hi_list = hi if type(hi) is list else hi.tolist()
    lo, hi = np.array(lo_list, dtype=float), np.array(hi_list, dtype=float)
    cost = bracket_profile(meas, k_list, lo, hi, _unit_grid(ZOOM_POINTS))
    points, evals = [], cost.size
    # The vertices and their fallbacks in scalar arithmetic (a few brackets: cheaper than
    # numpy calls on arrays of four); offsets as the bracket's samples, lo + (hi - lo) u.
    u = unit_list(ZOOM_POINTS)
    for kk, a, b, row, i in zip(k_list, lo_list, hi_list, cost.tolist(),
                                cost.argmin(axis=1).tolist(), strict=True):
        j = 1 if i < 1 else LAST_INNER if i > LAST_INNER else i
        t = zoom_vertex(a, b, u, j, row[j - 1], row[j], row[j + 1])
        c, phi, amp = profile_at(meas, kk, t)
        evals += 1
        if c > row[i]:  # the vertex is worse than the best sample: keep that
            t = a + (b - a) * u[i]
            c, phi, amp = profile_at(meas, kk, t)
            evals += 1
        points.append(normal_point(kk, t, robot.s_of(kk, t), phi, amp, c))
    return points, evals


def zoom_vertex(a: float, b: float, u: list[float], j: int, c0: float, c1: float,
                c2: float) -> float:
    """[m] The vertex of the parabola through a zoom's samples j - 1, j, j + 1 (costs c0, c1,
    c2; offsets a + (b - a) u of the bracket [a, b] [m]), at most a step from sample j and
    inside the bracket: polish's, in scalar arithmetic (the clamps min(max(x, lo), hi) as
    comparisons: the builtins' results, nan included)."""
    d = b - a
    h = (a + d * u[1]) - (a + d * u[0])
    denom = c0 - 2.0 * c1 + c2
    shift = 0.0
    if denom > 0:
        shift = 0.5 * h * (c0 - c2) / denom
        shift = -h if -h > shift else shift
        shift = h if h < shift else shift
    t = (a + d * u[j]) + shift
    t = a if a > t else t
    return b if b < t else t


def grid_minima(prof: ProfileGrid) -> np.ndarray:
    """Indices of local minima of the sampled profile, each segment on its own.

    A plateau counts once (<= on the left, < on the right); segment ends compare with
    their inner neighbour only.
    """
    # The search and the ambiguity analysis both ask, of one profile: kept on it, with the
    # arrays it was found from (a profile's arrays are never changed in place).
    cached = prof.__dict__.get("_grid_minima")
    if cached is not None and cached[0] is prof.cost and cached[1] is prof.valid:
        return cached[2]
    c = prof.cost
    d = c[1:] - c[:-1]  # np.diff
    new_seg = _segment_starts(prof.segment)  # (K-1,) a boundary between i and i+1
    minimum = np.empty(len(c), dtype=bool)  # <= the previous sample ...
    minimum[0] = True
    np.less_equal(d, 0, out=minimum[1:])
    minimum[1:] |= new_seg
    lt_next = np.empty(len(c), dtype=bool)  # ... and < the next one
    lt_next[-1] = True
    np.greater(d, 0, out=lt_next[:-1])
    lt_next[:-1] |= new_seg
    minimum &= lt_next
    minimum &= prof.valid
    idx = minimum.nonzero()[0]
    idx.setflags(write=False)
    prof.__dict__["_grid_minima"] = (prof.cost, prof.valid, idx)
    return idx


_STARTS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _segment_starts(segment: np.ndarray) -> np.ndarray:
    """(K-1,) bool: segment[i + 1] != segment[i], kept for the grids' own (read-only, never
    changed) segment arrays, which every profile of a grid shares."""
    hit = _STARTS.get(id(segment))
    if hit is not None and hit[0] is segment:
        return hit[1]
    starts = segment[1:] != segment[:-1]
    if not segment.flags.writeable:
        if len(_STARTS) > 64:  # many grids come and go: start over
            _STARTS.clear()
        _STARTS[id(segment)] = (segment, starts)
    return starts


def profile_search(robot: RobotModel, meas: Measurement, grid, n_polish: int):
    """Global search on the profile: grid, then polish of the best ``n_polish`` grid minima.

    Returns (best Point, polished Points best first, ProfileGrid, evaluations).
    """
    prof = sample_profile(meas, grid)
    best, points, evals = polish_minima(robot, prof, n_polish)
    return best, points, prof, evals + len(prof.s)


def polish_minima(robot: RobotModel, prof: ProfileGrid, n_polish: int):
    """Polish the best ``n_polish`` grid minima of a sampled profile (valid samples only).

    Returns (best Point or None, polished Points best first, evaluations of the polish).
    """
    idx = grid_minima(prof)
    if len(idx) == 0:
        return None, [], 0
    sel = idx.take(prof.cost.take(idx).argsort()[:n_polish]).tolist()  # take: a fancy
    # index's values, at less cost
    # Each minimum's bracket: its neighbours on its own segment (itself at a segment's end),
    # gathered in one lookup and read as Python numbers.
    last = len(prof.s) - 1
    near = [j for i in sel for j in (max(i - 1, 0), i, min(i + 1, last))]
    seg, t = prof.segment.take(near).tolist(), prof.t.take(near).tolist()
    k, lo, hi = seg[1::3], [], []
    for m, kk in enumerate(k):
        lo.append(t[3 * m] if seg[3 * m] == kk else t[3 * m + 1])
        hi.append(t[3 * m + 2] if seg[3 * m + 2] == kk else t[3 * m + 1])
    points, evals = polish(robot, prof.meas, k, lo, hi)
    remember_nearest(prof, points, near, seg, t)
    points.sort(key=lambda p: p.cost)
    return points[0], points, evals


def remember_nearest(prof: ProfileGrid, points: list[Point], around: list[int],
                     seg: list | None = None, t: list | None = None) -> None:
    """Keep on ``prof`` the sample of its own segment nearest each polished point, from the
    three samples of its bracket (``around``: i - 1, i, i + 1 per point, clipped, flat;
    ``seg``, ``t``: their segments and offsets as lists, where the caller has them): the
    point lies between the outer two, so its nearest samples are among them, and they are
    looked at in ambiguity._nearest's order with its gaps (the first of a tie, a valid
    sample before an invalid one at the same place). ambiguity._nearest reads them; and
    segment_nearest's answer for the point (the first of a tie, validity aside), which
    nearest_of_segment reads."""
    if seg is None:
        seg, t = prof.segment[around].tolist(), prof.t[around].tolist()
    ok = prof.valid.take(around).tolist()
    known = prof.__dict__.setdefault("_nearest_of", {})
    for m, p in enumerate(points):
        best_i, best_gap = around[3 * m], math.inf
        near_i, near_gap = best_i, math.inf
        pk, pt = p.segment, p.t
        for c in range(3 * m, 3 * m + 3):
            if seg[c] != pk:
                continue
            d = abs(t[c] - pt)
            gap = d + (0.0 if ok[c] else 1e-12)
            if gap < best_gap:
                best_i, best_gap = around[c], gap
            if d < near_gap:
                near_i, near_gap = around[c], d
        if math.isfinite(best_gap):
            known[id(p)] = (p, best_i, near_i)


def nearest_of_segment(prof: ProfileGrid, p: Point) -> int:
    """``segment_nearest(prof.segment, prof.t, p.segment, p.t)``: kept by remember_nearest
    for a polished point of ``prof``, else looked up."""
    hit = prof.__dict__.get("_nearest_of", {}).get(id(p))
    if hit is not None and hit[0] is p:
        return hit[2]
    return segment_nearest(prof.segment, prof.t, p.segment, p.t)


def window_ranges(grid, spans, total_length: float, half: float) -> list[tuple[int, int]]:
    """The grid's samples within ``half`` [m] of arc of the spans (s_lo, s_hi), as sorted,
    merged index ranges [i0, i1) (overlapping or touching windows merge into one)."""
    pad = half / total_length
    s_all = grid.s
    n = len(s_all)
    spans = np.array(sorted(spans), dtype=float).reshape(-1, 2)
    starts = s_all.searchsorted(spans[:, 0] - pad, side="left").tolist()
    stops = s_all.searchsorted(spans[:, 1] + pad, side="right").tolist()
    out: list[list[int]] = []
    for i0, i1 in zip(starts, stops, strict=True):
        if i1 - i0 < 3:  # at least the three samples a minimum needs
            i0, i1 = max(min(i0, n - 3), 0), min(max(i1, i0 + 3), n)
        if out and i0 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], i1)
        else:
            out.append([i0, i1])
    return [(a, b) for a, b in out]


def windowed_profile(meas: Measurement, grid, ranges: list[tuple[int, int]]) -> ProfileGrid:
    """The profile on the grid's samples in the index ``ranges`` (window_ranges), as a
    ProfileGrid over the whole grid whose other samples are invalid (cost WORST_COST): the
    searches and the ambiguity analysis see only the windows, and no run of samples bridges
    the gap between two of them."""
    n = len(grid.s)
    # The ranges' columns of the design side by side (slices: no index gather).
    # Only the rows of the windows' segments (grid_rows: the same values).
    rows = grid_rows(grid, ranges[0][0], ranges[-1][1])
    full = grid.design if rows is None else grid.design[rows[0] : rows[1]]
    design = np.concatenate([full[:, a:b] for a, b in ranges], axis=1)
    win_cost, win_valid = profile_on_grid(meas, design, rows)
    cost = np.full(n, WORST_COST)
    valid = np.zeros(n, dtype=bool)
    i = 0
    for a, b in ranges:
        cost[a:b] = win_cost[i : i + b - a]
        valid[a:b] = win_valid[i : i + b - a]
        i += b - a
    return profile_grid(meas, grid.s, grid.segment, grid.t, cost, valid)


def near_profile(prof: ProfileGrid, best: Point, reach: float,
                 keep_idx: np.ndarray | None = None) -> ProfileGrid:
    """The samples of ``prof`` that can matter to the ambiguity analysis: those within
    ``reach`` of the best level (valid, cost <= level + reach, level = min(best cost, cost of
    the best's nearest sample)), that nearest sample and the samples ``keep_idx``, in order,
    with one invalid sample between stretches that were not consecutive so that no run of
    samples bridges a gap.

    ambiguity.analyze judges runs of samples below level + tol_rival and flat stretches
    within tol_flat of a candidate's cost, so with reach = tol_rival + tol_flat it finds the
    same answer on this profile as on the whole one (tests/test_fast_paths.py checks it), at a
    fraction of the samples.
    """
    return near_profile_with_source(prof, best, reach, keep_idx)[0]


def near_profile_with_source(prof: ProfileGrid, best: Point, reach: float,
                             keep_idx: np.ndarray | None = None):
    """near_profile, and (K',) int: the index in ``prof`` each of its samples comes from (a
    breaker: the sample after it), non-decreasing."""
    seg, t, cost = prof.segment, prof.t, prof.cost
    i_best = nearest_of_segment(prof, best)
    keep = prof.valid & (cost <= min(best.cost, float(cost[i_best])) + reach)
    keep[i_best] = True
    if keep_idx is not None:  # the nearest samples of polished minima (they lend their cost)
        keep[np.asarray(keep_idx, dtype=int)] = True
    idx = keep.nonzero()[0]
    gap = ((idx[1:] - idx[:-1]) > 1).nonzero()[0]  # a breaker goes after idx[gap]
    brk = gap + 1 + np.arange(len(gap))  # where the breakers land
    is_brk = np.zeros(len(idx) + len(gap), dtype=bool)
    is_brk[brk] = True
    src_i = np.empty(len(is_brk), dtype=idx.dtype)
    src_i[~is_brk] = idx
    src_i[brk] = idx[gap + 1]  # a breaker copies the next sample's place, invalid
    valid = prof.valid[src_i] & ~is_brk
    near_cost = np.where(is_brk, WORST_COST, cost[src_i])
    near = type(prof)(prof.meas, prof.s[src_i], seg[src_i], t[src_i], near_cost, valid,
                      **_extra_fields(prof, src_i))
    return near, src_i


def _extra_fields(prof: ProfileGrid, src_i: np.ndarray) -> dict:
    """Per-sample fields of a ProfileGrid subclass (the cone model's), taken at src_i."""
    extra = {}
    for name in getattr(prof, "PER_SAMPLE", ()):
        extra[name] = getattr(prof, name)[src_i]
    for name in getattr(prof, "SHARED", ()):
        extra[name] = getattr(prof, name)
    return extra


def open_window_edge(prof: ProfileGrid, ranges: list[tuple[int, int]], best: Point,
                     reach: float, margin: float) -> str:
    """Whether a window of a windowed profile may cut off a stretch that matters: an inner
    edge sample (not an end of the grid) within ``reach`` of the best's cost (a run of the
    ambiguity analysis may go on beyond it), or one that falls outward to within ``margin``
    of it (a basin beyond the window may be deeper than the best). Returns "edge" for the
    best's own window, "basin" for another window, "" when every window is closed."""
    n = len(prof.s)
    cost, valid = prof.cost, prof.valid
    i_best = int(prof.s.searchsorted(best.s))
    for a, b in ranges:
        for edge, inner, inside in ((a, a + 1, a > 0), (b - 1, b - 2, b < n)):
            if not (inside and valid[edge]):
                continue
            c = float(cost[edge])
            if c <= best.cost + reach or (c < float(cost[inner]) and c <= best.cost + margin):
                return "edge" if a <= i_best <= b else "basin"
    return ""


def local_search(robot: RobotModel, meas: Measurement, grid, s_prev: float, window: float):
    """Tracking step: the profile on the global grid's samples within +- ``window`` [m] of
    arc around s_prev, refined by the parabola through the best sample and its neighbours.

    The grid holds both ends of every segment, so the window crosses segment boundaries
    and the parabola never straddles one. Returns (Point, at_edge, evaluations, window);
    ``at_edge`` is True when the best sample is on an inner edge of the window (the
    contact may have left it); ``window`` is the window's samples as a ProfileGrid.
    """
    s_all = grid.s
    half = window / robot.total_length
    s_list = _as_list(s_all)  # bisect on Python floats: np.searchsorted's answers
    i0 = bisect.bisect_left(s_list, s_prev - half)
    i1 = bisect.bisect_right(s_list, s_prev + half)
    i0, i1 = min(i0, len(s_all) - 3), max(i1, i0 + 3)
    k, t = grid.segment[i0:i1], grid.t[i0:i1]
    rows = grid_rows(grid, i0, i1)  # the window's segments' rows alone: the same values
    design = grid.design if rows is None else grid.design[rows[0] : rows[1]]
    cost, valid = profile_on_grid(meas, design[:, i0:i1], rows)
    n = len(cost)
    i = int(cost.argmin())
    at_edge = (i == 0 and i0 > 0) or (i == n - 1 and i1 < len(s_all))
    # Parabola vertices through every three consecutive samples of one segment near the
    # best sample (two segments meet at a boundary sample: try both sides); the vertex with
    # the lowest predicted value is evaluated and kept if no worse than the best sample.
    lo = max(i - 3, 0)
    kl, tl, cl = k[lo : i + 4].tolist(), t[lo : i + 4].tolist(), cost[lo : i + 4].tolist()
    ib = i - lo
    best_pred, vertex = cl[ib], None
    for j in range(max(ib - 2, 1), min(ib + 3, len(cl) - 1)):
        if not (kl[j - 1] == kl[j] == kl[j + 1]):
            continue
        c0, c1, c2 = cl[j - 1], cl[j], cl[j + 1]
        denom = c0 - 2.0 * c1 + c2
        h = 0.5 * (tl[j + 1] - tl[j - 1])
        if denom > 0 and h > 0:
            # p(x) = c1 + (c2 - c0) x / 2h + denom x^2 / 2h^2, vertex clamped to the triple.
            x = 0.5 * h * (c0 - c2) / denom  # min(max(x, -h), h) as comparisons
            x = -h if -h > x else x
            x = h if h < x else x
            pred = c1 + 0.5 * (c2 - c0) * x / h + 0.5 * denom * (x / h) ** 2
            if pred < best_pred:
                best_pred = pred
                vertex = (kl[j], tl[j] + x)
    point = _point_at(robot, meas, kl[ib], tl[ib])
    if vertex is not None:
        at_vertex = _point_at(robot, meas, *vertex)
        if at_vertex.cost <= point.cost:
            point = at_vertex
    return point, at_edge, n + (2 if vertex else 1), profile_grid(meas, s_all[i0:i1], k, t,
                                                                   cost, valid)


def _point_at(robot: RobotModel, meas: Measurement, k: int, t: float) -> Point:
    """One profile point with its phi and amplitude in scalar arithmetic (the tracking step's
    and the candidates' hot path): the same closed forms as objective.best_over_phi."""
    cost, phi, amp = profile_at(meas, k, t)
    return normal_point(k, t, robot.s_of(k, t), phi, amp, cost)


def profile_at(meas: Measurement, k: int, t: float) -> tuple[float, float, float]:
    """(cost, phi [rad], amplitude [N]) of the profile at offset t [m] of segment k, in
    scalar arithmetic: objective.best_over_phi's closed forms."""
    va, vb, Gaa, Gab, Gbb = pieces_at(meas, k, t)
    gmax = Gaa if Gaa > Gbb else Gbb
    if not gmax > NOTHING_TOL * meas.scale:
        return WORST_COST, 0.0, 0.0
    det = Gaa * Gbb - Gab * Gab
    if det > RANK_TOL * gmax * gmax:
        w0 = (Gbb * va - Gab * vb) / det
        w1 = (Gaa * vb - Gab * va) / det
        cos2 = va * w0 + vb * w1
        # min(max(cos2, 0.0), 1.0) as comparisons (the builtins' results, nan included)
        cos2 = 0.0 if 0.0 > cos2 else cos2
        cost = 1.0 - math.sqrt(1.0 if 1.0 < cos2 else cos2)
        return cost, math.atan2(w1, w0), meas.tau_norm * math.hypot(w0, w1)
    tr = Gaa + Gbb  # rank one: the single-direction form
    g0, g1 = Gaa * va + Gab * vb, Gab * va + Gbb * vb
    cos2 = (g0 * g0 + g1 * g1) / (tr * tr * tr)
    cos2 = 0.0 if 0.0 > cos2 else cos2  # min(max(cos2, 0.0), 1.0), as above
    cost = 1.0 - math.sqrt(1.0 if 1.0 < cos2 else cos2)
    return cost, math.atan2(g1, g0), meas.tau_norm * math.hypot(g0, g1) / (tr * tr)


def local_nlopt_search(
    robot: RobotModel, meas: Measurement, s_prev: float, phi_prev: float, window: float
):
    """The paper's tracking step (FMINCON there): a gradient-based local search (nlopt SLSQP
    with the analytic gradient) over (s, phi) in a box of +- ``window`` [m] of arc and
    +- 0.5 rad around the previous solution; the box crosses segment boundaries. Planar arms
    search s alone (derivative-free BOBYQA on the profile). Returns (Point, at_edge, evals).
    """
    L = robot.total_length
    half = window / L
    lo_s, hi_s = max(0.0, s_prev - half), min(1.0, s_prev + half)
    count = [0]

    if robot.is_planar:

        def f(x, grad):
            count[0] += 1
            k, t = robot.locate(x[0])
            return float(profile_cost(meas, np.atleast_1d(k), np.atleast_1d(t))[0][0])

        x0, lb, ub = [s_prev], [lo_s], [hi_s]
    else:

        def f(x, grad):
            count[0] += 1
            k, t = robot.locate(x[0])
            c, g = cost_and_gradient(meas, int(k), float(t), x[1], L)
            if grad.size:
                grad[:] = g
            return c

        x0, lb, ub = [s_prev, phi_prev], [lo_s, phi_prev - 0.5], [hi_s, phi_prev + 0.5]
    x = _local_nlopt(f, np.array(x0), len(x0), lb, ub, L, width=np.inf)
    s_new = float(min(max(x[0], 0.0), 1.0))
    at_edge = (abs(s_new - lo_s) < 1e-9 and lo_s > 0) or (abs(s_new - hi_s) < 1e-9 and hi_s < 1)
    k, t = robot.locate(s_new)
    point = _points(robot, meas, np.array([k]), np.array([t]))[0]
    if not robot.is_planar:
        # Keep the searched phi's amplitude only if it is the profile's (it is, at a minimum).
        at_edge = at_edge or abs(x[1] - lb[1]) < 1e-9 or abs(x[1] - ub[1]) < 1e-9
    return point, at_edge, count[0] + 1


def _unit_grid(n: int, _cache: dict = {}) -> np.ndarray:  # noqa: B006 (a deliberate cache)
    if n not in _cache:
        _cache[n] = np.linspace(0.0, 1.0, n)
    return _cache[n]


def unit_list(n: int, _cache: dict = {}) -> list[float]:  # noqa: B006 (a deliberate cache)
    """_unit_grid(n) as a list of Python floats."""
    if n not in _cache:
        _cache[n] = _unit_grid(n).tolist()
    return _cache[n]


def direct_search(
    robot: RobotModel,
    meas: Measurement,
    maxeval: int,
    algorithm: str = "DIRECT",
    polish_local: bool = True,
):
    """The paper's global search: nlopt DIRECT over the (s, phi) box, then a local polish.

    Planar robots are searched over s alone (phi follows from the sign of the fit).
    Returns (Point, samples (N, 2) of (s, phi), evaluations).
    """
    bounds = list(robot.s_bounds)
    nseg = len(robot.segments)
    L = robot.total_length
    samples: list[tuple[float, float]] = []

    def locate(s: float) -> tuple[int, float]:
        k = min(max(bisect.bisect_right(bounds, s) - 1, 0), nseg - 1)
        return k, min(max((s - bounds[k]) * L, 0.0), float(robot.lengths[k]))

    if robot.is_planar:

        def f(x, grad):
            k, t = locate(x[0])
            c, phi, _, _ = best_over_phi(meas, np.array([k]), np.array([t]))
            samples.append((x[0], float(phi[0])))
            return float(c[0])

        dim, lb, ub = 1, [0.0], [1.0]
    else:

        def f(x, grad):
            k, t = locate(x[0])
            samples.append((x[0], x[1]))
            c, g = cost_and_gradient(meas, k, t, x[1], L)
            if grad.size:
                grad[:] = g
            return c

        dim, lb, ub = 2, [0.0, -np.pi], [1.0, np.pi]
    algo = {"DIRECT": nlopt.GN_DIRECT, "DIRECT_L": nlopt.GN_DIRECT_L}[algorithm]
    opt = nlopt.opt(algo, dim)
    opt.set_lower_bounds(lb)
    opt.set_upper_bounds(ub)
    opt.set_min_objective(f)
    opt.set_maxeval(int(maxeval))
    x0 = [0.5 * (a + b) for a, b in zip(lb, ub, strict=True)]
    x = opt.optimize(x0)
    if polish_local:
        x = _local_nlopt(f, x, dim, lb, ub, L)
    k, t = locate(float(x[0]))
    if robot.is_planar:
        point = _points(robot, meas, np.array([k]), np.array([t]))[0]
    else:
        phi = float(np.arctan2(np.sin(x[1]), np.cos(x[1])))
        cost = float(cost_at(meas, np.array([k]), np.array([t]), np.array([phi]))[0])
        # Least-squares amplitude along u(phi): f = |tau| cos |w| with |tau_u| from G.
        va, vb = meas.e[k, 0] + t * meas.e[k, 3], meas.e[k, 1] - t * meas.e[k, 2]
        P = np.array([np.cos(phi), np.sin(phi), -t * np.sin(phi), t * np.cos(phi)])
        norm2 = float(P @ meas.H[k] @ P)
        amp = meas.tau_norm * max(np.cos(phi) * va + np.sin(phi) * vb, 0.0) / max(norm2, 1e-300)
        point = Point(k, t, robot.s_of(k, t), phi, float(amp), cost)
    return point, np.array(samples).reshape(-1, 2), len(samples)


def _local_nlopt(f, x, dim, lb, ub, L, width=None):
    """A gradient-based (or, for 1-D, derivative-free) polish in a narrow box around x."""
    if width is None:
        width = np.array([0.02 / L, 0.2][:dim])  # +- 2 cm of arc, +- 0.2 rad
    lo = np.maximum(np.array(lb), np.asarray(x) - width)
    hi = np.minimum(np.array(ub), np.asarray(x) + width)
    opt = nlopt.opt(nlopt.LD_SLSQP if dim == 2 else nlopt.LN_BOBYQA, dim)
    opt.set_lower_bounds(lo.tolist())
    opt.set_upper_bounds(hi.tolist())
    opt.set_min_objective(f)
    opt.set_xtol_abs([1e-7] * dim)
    opt.set_maxeval(200)
    try:
        return opt.optimize(list(np.clip(x, lo, hi)))
    except (nlopt.RoundoffLimited, nlopt.runtime_error, RuntimeError, ValueError):
        return x
