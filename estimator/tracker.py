"""The tracker: ``ContactEstimator.update``'s state and its tracking steps.

``Tracker`` owns what a tracked contact remembers between steps: the contact detector (onset
and release with hysteresis), the last answer, the steps since the last global search, and
the watch state (the grid minima the last global search left outside the tracked windows,
followed as the arm moves, so that a rival appearing there sends the step to the judged
windows or the global search). The steps themselves: the local window of the profile (its
basin judged on the window, window.window_basin), the windowed step that judges every
window as the global search judges the whole profile, the cone model's and nlopt's local
steps, and, for a tracked pair, estimator.multi.track. Estimates are made by the judge
(estimator.judge).
"""

from __future__ import annotations

import bisect
import math
from functools import partial

import numpy as np

from . import ambiguity, cone, multi, search
from . import reasons as rules
from .detection import ContactDetector
from .judge import Judge, torque_norm
from .objective import WORST_COST, Measurement, profile_on_grid, scalar_cost
from .results import ContactEstimate, contact_count
from .window import window_basin, window_polish

# Grid samples on each side of a watched minimum that a tracking step looks at: the minimum
# follows the lowest of them (Tracker._watched_rival).
WATCH_REACH = 2
_WATCH_OFFSETS = tuple(range(-WATCH_REACH, WATCH_REACH + 1))
_WATCH_WALK = 8  # rounds of following a watched basin downhill per step, at most
# [cost] A segment's bound 1 - |m_S| must exceed the whole-profile look's limit by this much
# to be left unsampled (Tracker._look_profile): the computed profile's rounding, at most
# about 1e-6 where G is nearly singular (RANK_TOL 1e-10: cond(G) up to 1e10 times 1e-16).
LOOK_MARGIN = 1e-4


class Tracker:
    """The tracking state and steps of one ContactEstimator (``update``).

    Args:
        judge: the estimator's judge (robot, options, grids; makes the estimates).
        detector: the estimator's contact detector.
    """

    def __init__(self, judge: Judge, detector: ContactDetector):
        self.judge = judge
        self.robot = judge.robot
        self.options = judge.options
        self.grid = judge.grid
        self.detector = detector
        self.reset()

    def reset(self) -> None:
        """Forget the tracked contact (the next step starts with a global search)."""
        self.detector.reset()
        self.last: ContactEstimate | None = None
        """The last answer (None: no contact)."""
        self.steps_since_global = 0
        """Tracking steps since the last global search."""
        self.last_event = ""
        """What the last step did (ContactEstimator.update)."""
        self.last_fallback = ""
        """Why the last step fell back to the global search ("" where it did not)."""
        # The last global search's watched minima, as grid indices that follow their basins.
        self._watch_idx: np.ndarray = np.zeros(0, dtype=np.intp)
        self._watch_turn = 0  # which watched minimum a tracking step follows next
        self.watch_polished: Measurement | None = None  # its window step polished: _reaches

    def step(self, q: np.ndarray, tau_ext: np.ndarray, t0: float) -> ContactEstimate | None:
        """The tracking step of checked (q [rad] (nq,), tau_ext [N m] (nv,)), started at
        ``t0`` (time.perf_counter): ContactEstimator.update says what it does."""
        tau_norm = torque_norm(tau_ext)
        active = self.detector.update(tau_norm)
        if not active or tau_norm == 0.0:
            self.last_event = "release" if self.detector.release else ""
            self.last = None
            return None
        meas = self.judge.measured(q, tau_ext)
        prev = self.last
        self.last_fallback = ""
        if prev is not None and prev.ambiguity and not self._windowed:
            # The cone model's and nlopt's local steps watch nothing outside their window:
            # an ambiguous answer (a valley, a rival, an uncertain basin, whose rivals may
            # lie anywhere) needs the global view every step.
            self.last_fallback = "ambiguous"
        if (prev is not None and self.options.recheck_every > 0
                and self.steps_since_global >= self.options.recheck_every):
            self.last_fallback = "recheck"
        if not self.last_fallback and prev is not None and contact_count(prev) == 2:
            est, self.last_fallback = multi.track(self, meas, prev, t0)
            if est is not None:
                self.steps_since_global += 1
                self.last = est
                return est
        est = None
        if prev is not None and not self.last_fallback:
            est, self.last_fallback = self._local_step(meas, prev, t0)
            if (est is not None and self.options.max_contacts == 2
                    and not multi.fit_test(self.judge, meas, est.cost, 1)[0]):
                est, self.last_fallback = None, "second"  # one contact no longer fits
            if est is not None:
                self.steps_since_global += 1
                self.last_event = "local"
        if est is None:
            est, minima = self.judge.global_search(meas, self.options.method, t0)
            self._watch_idx = self._grid_samples(minima)
            self.steps_since_global = 0
            self.last_event = "onset" if prev is None else "global"
            if (prev is not None and est is not None
                    and contact_count(est) != contact_count(prev)):
                self.last_event = "second_onset" if contact_count(est) == 2 else "second_release"
        self.last = est
        return est

    @property
    def _windowed(self) -> bool:
        """Whether an ambiguous estimate tracks locally (the normal model's profile step)."""
        return self.options.force_model == "normal" and self.options.local_method == "profile"

    def _jumped(self, meas: Measurement, prev: ContactEstimate, cost: float) -> bool:
        """The local cost jumped: the contact moved too far or changed."""
        tol_rival, _ = self.judge.tolerances(meas.tau_norm)
        return cost > 2.0 * prev.cost + _jump_margin(tol_rival)

    def _local_step(self, meas: Measurement, prev: ContactEstimate, t0: float):
        """The tracking step of an estimate with no valley or rival (or of the cone model
        and nlopt: any estimate): the window around it (widened by the half-width of its
        interval; the profile's own step: _local_profile). Returns (estimate or None,
        fallback reason)."""
        window = self.options.local_window + self.robot.total_length * max(
            prev.s - prev.interval[0], prev.interval[1] - prev.s, 0.0)
        if self.options.force_model == "cone":  # its own local step, on its own grid
            return self._local_cone(meas, prev, window, t0)
        if self.options.local_method == "nlopt":
            point, at_edge, evals = search.local_nlopt_search(
                self.robot, meas, prev.s, prev.phi, window
            )
        else:
            return self._local_profile(meas, prev, t0)
        if at_edge:
            return None, "edge"
        if self._jumped(meas, prev, point.cost):
            return None, "jump"
        return self.judge.make(meas, point, "local", evals, t0), ""

    def _local_cone(self, meas: Measurement, prev: ContactEstimate, window: float, t0: float):
        """The cone model's tracking step (cone.cone_local), judged on its window as the
        global search judges the whole profile: the basin at the noise level and its flat
        valleys (window.window_basin: an "uncertain" interval keeps its ends as
        candidates), then the circumference. Falls back ("basin") where the window cannot
        judge: the basin reaches its edge, or another stretch within the tolerance lies in
        it far from the best."""
        cm = cone.cone_measure(self.robot, meas.state, meas.tau_ext)
        # The window exact within the ambiguity's reach; where that edges or jumps (a row
        # whose samples of phi hide a deeper minimum is refined only without it), exact.
        for reach in (self.judge.cone_reach(meas), None):
            point, at_edge, evals, win, ends = cone.cone_local(
                self.robot, cm, meas, self.judge.cone_grid, prev.s, window,
                self.options.friction, reach=reach)
            jumped = not at_edge and self._jumped(meas, prev, point.cost)
            if not (at_edge or jumped):
                break
        if at_edge:
            return None, "edge"
        if jumped:
            return None, "jump"
        dof, fit_p, noise, tol_rival, tol_flat = self.judge.fit(meas, point, cm)
        amb = window_basin(self.robot, meas, win, point, tol_rival=tol_rival,
                           tol_flat=tol_flat, distance=self.options.ambiguity_distance,
                           max_candidates=self.options.max_candidates, grid_ends=ends)
        if amb is None:
            return None, "basin"
        amb, _ = cone.circumference(self.robot, cm, point, amb, tol=tol_rival,
                                    distance=self.options.ambiguity_distance,
                                    mu=self.options.friction)
        why = partial(rules.one_contact, self.robot, meas, point, amb, fit_p, dof,
                      self.options.ambiguity_distance)  # judged when read (Judge.make)
        return self.judge.make(meas, point, "local", evals, t0, amb, None, noise, fit_p,
                          cone.cone_torque(cm, point), why), ""

    def _local_profile(self, meas: Measurement, prev: ContactEstimate, t0: float):
        """The profile's tracking step: the window around the previous estimate (its
        interval's middle; the interval's width and ``local_window`` on each side: a wide
        noise basin's minimum moves widely from step to step), judged with the one-basin
        analysis (window.window_basin) where the basin spreads to half the ambiguity
        distance; where that cannot judge (another stretch within the tolerance) or a
        minimum the last global search polished outside the window comes within twice the
        tolerance (a rival then out of it), the windowed step judges (_local_judged).

        A rival's step takes this path only where the rival has gone: every sample of the
        windowed step's other windows (around the interval, the candidates, the watched
        minima) more than twice the tolerance above the window's best and no window open
        (search.open_window_edge); otherwise (a first look on those windows alone:
        _rival_stays), and wherever this step would fall back, the windowed step judges.
        Returns (estimate or None, fallback reason)."""
        rival = prev.ambiguity == "rival"
        windows = None
        if rival:
            windows = self._judged_windows(meas, prev)
            if self._rival_stays(meas, prev, windows):
                return self._local_judged(meas, prev, t0, windows)
        lo, hi = min(prev.s, prev.interval[0]), max(prev.s, prev.interval[1])
        point, at_edge, evals, win = search.local_search(
            self.robot, meas, self.grid, 0.5 * (lo + hi),
            self.options.local_window + (hi - lo) * self.robot.total_length)
        fallback = "edge" if at_edge else "jump" if self._jumped(meas, prev, point.cost) else ""
        if not fallback:
            tol_rival, tol_flat = self.judge.fit_tolerances(meas, point, None)
            if prev.ambiguity and point.cost > prev.cost + 2.0 * tol_rival:
                fallback = "jump"  # the fit got worse beyond the noise: the landscape changed
        if fallback:
            return self._local_judged(meas, prev, t0) if rival else (None, fallback)
        L, distance = self.robot.total_length, self.options.ambiguity_distance
        # Before the watched minima: a rival that stays is judged whatever they say.
        if rival and not self._rival_gone(windows, win, point, tol_rival, tol_flat):
            return self._local_judged(meas, prev, t0, windows)
        if len(self._watch_idx) and self._watched_rival(meas, win, point.cost + 2.0 * tol_rival):
            return self._local_judged(meas, prev, t0, windows)
        if not self.options.noise_std or self.watch_polished is meas:
            point, evals = window_polish(self.robot, win, point, evals)  # as the global's
        spread = _spread(win, point, tol_rival)
        if spread * L < 0.49 * distance:  # the basin spans less than the distance: alone
            if self._unseen_rival(meas, point, point.cost + 2.0 * tol_rival, _seen(win), True):
                return None, "rival"
            return self.judge.make(meas, point, "local", evals, t0), ""
        grid_s = self.grid.s
        amb = window_basin(self.robot, meas, win, point, tol_rival=tol_rival,
                           tol_flat=tol_flat, distance=distance,
                           max_candidates=self.options.max_candidates,
                           grid_ends=(bool(win.s[0] <= grid_s[0]),
                                      bool(win.s[-1] >= grid_s[-1])))
        if amb is None:
            return self._local_judged(meas, prev, t0, windows)
        if not amb.candidates and self._unseen_rival(meas, point, point.cost + 2.0 * tol_rival,
                                                     _seen(win), True):
            return None, "rival"
        dof, fit_p, noise, _, _ = self.judge.fit(meas, point, None)
        why = partial(rules.one_contact, self.robot, meas, point, amb, fit_p, dof,
                      self.options.ambiguity_distance)  # judged when read (Judge.make)
        return self.judge.make(meas, point, "local", evals, t0, amb, None, noise, fit_p,
                          reasons=why), ""

    def _rival_stays(self, meas: Measurement, prev: ContactEstimate, windows) -> bool:
        """A first look, before the local window is searched: a sample of the windowed
        step's windows (``windows``: _judged_windows) outside the one that holds the best
        within twice the rival tolerance (the noise option's) of that window's best sample.
        True sends the step to the windowed judge at once; False is no verdict (the rival
        may still be there: _rival_gone decides)."""
        ranges, prof = windows
        i = int(prof.s.searchsorted(prev.s))
        a, b = next(((a, b) for a, b in ranges if a <= i < b), ranges[0])
        inside = prof.cost[a:b][prof.valid[a:b]]
        if len(inside) == 0:
            return False
        outside = prof.valid.copy()
        outside[a:b] = False
        limit = float(inside[inside.argmin()]) + 2.0 * self.judge.tolerances(meas.tau_norm)[0]
        return bool(np.count_nonzero(prof.cost[outside] <= limit))

    def _rival_gone(self, windows, win: search.ProfileGrid, point: search.Point,
                    tol_rival: float, tol_flat: float) -> bool:
        """Whether the windowed step's windows (``windows``: _judged_windows) hold no rival
        of ``point`` (the local window ``win``'s best) within twice the rival tolerance: no
        sample outside ``win`` within it, no basin narrower than the grid (an exact rival's,
        ambiguity.unpolished_minima) that reaches it half the ambiguity distance of arc or
        more away, and no window open (a stretch within reach, or a deeper basin, may go on
        beyond its edge: search.open_window_edge)."""
        ranges, prof = windows
        limit = point.cost + 2.0 * tol_rival
        out = prof.valid & ((prof.s < win.s[0]) | (prof.s > win.s[-1]))
        if np.count_nonzero(prof.cost[out] <= limit):
            return False
        reach = 0.49 * self.options.ambiguity_distance / self.robot.total_length
        sharp = ambiguity.unpolished_minima(self.robot, prof, [point], limit)
        if any(p.cost <= limit and abs(p.s - point.s) >= reach for p in sharp):
            return False
        return not search.open_window_edge(prof, ranges, point, reach=tol_rival + tol_flat,
                                           margin=_jump_margin(tol_rival))

    def _unseen_rival(self, meas: Measurement, point: search.Point, limit: float,
                      seen: list[tuple[float, float]], sharp_inside: bool) -> bool:
        """Before an unambiguous local answer: whether the whole profile holds a rival that
        the step did not look at, a sample within ``limit`` outside the stretches ``seen``
        ((s_lo, s_hi) of the windows it searched), or a basin narrower than the grid whose
        polished minimum is (ambiguity.unpolished_minima, as the global search finds an
        exact rival) half the ambiguity distance of arc or more from ``point``, outside
        ``seen`` or (``sharp_inside``: the windows were searched, not judged) anywhere.
        Such a rival sinks where no watched minimum was (a basin far above the best when
        the last global search ran, at a segment's end, while the arm moves); the global
        search then judges it.

        Only the segments that can hold a sample within the limit are sampled: a radial
        force on segment k makes no torque on the joints that do not move it, so its
        cosine with the measurement is at most |m_S| (m = tau_ext / |tau_ext| on the joints
        S that move k; an exact bound, the masked rows of E being exact zeros), and a
        segment whose bound 1 - |m_S| exceeds the limit by more than the profile's
        rounding (LOOK_MARGIN) holds neither such a sample nor such a basin."""
        prof = self._look_profile(meas, limit)
        if prof is None:
            return False
        # The samples within the limit (the best's basin, as a rule), looked up in the
        # stretches seen (lo <= s <= hi): in one stretch (the local step's window) all are
        # inside it where the lowest and the highest are (the grid's s sorted); in several,
        # each in Python floats.
        hits = prof.s[(prof.cost <= limit) & prof.valid]
        if len(seen) == 1:
            if len(hits) and (hits[0] < seen[0][0] or hits[-1] > seen[0][1]):
                return True
        elif any(not any(lo <= x <= hi for lo, hi in seen) for x in hits.tolist()):
            return True
        # Only the minima far from the best, and unjudged, are polished (the rest skipped):
        # the samples skipped as index ranges of the sorted grid (bisect).
        reach = 0.49 * self.options.ambiguity_distance / self.robot.total_length
        s_all = self._grid_s()
        skip = [_near_range(s_all, point.s, reach)]
        if not sharp_inside:
            skip += [(bisect.bisect_left(s_all, lo), bisect.bisect_right(s_all, hi))
                     for lo, hi in seen]
        exclude = (np.arange(*skip[0], dtype=np.intp) if len(skip) == 1 else
                   np.concatenate([np.arange(a, b, dtype=np.intp) for a, b in skip]))
        sharp = ambiguity.unpolished_minima(self.robot, prof, [point], limit,
                                            exclude_idx=exclude)
        return any(p.cost <= limit for p in sharp)

    def _look_profile(self, meas: Measurement, limit: float):
        """The whole-profile look's ProfileGrid (_unseen_rival): the profile on the samples
        of the segments whose bound 1 - |m_S| is within the limit (+ LOOK_MARGIN), the
        others invalid (cost WORST_COST); the whole profile where every segment is in; None
        where none is."""
        keep = [f <= limit + LOOK_MARGIN for f in _segment_floor(meas)]
        if all(keep):
            return search.sample_profile(meas, self.grid)
        if not any(keep):
            return None
        bounds = self._segment_bounds()
        ranges: list[list[int]] = []
        for k, kept in enumerate(keep):
            if kept:
                a, b = bounds[k], bounds[k + 1]
                if ranges and ranges[-1][1] == a:
                    ranges[-1][1] = b
                else:
                    ranges.append([a, b])
        grid = self.grid
        cost = np.full(len(grid.s), WORST_COST)
        valid = np.zeros(len(grid.s), dtype=bool)
        for a, b in ranges:  # one range (the segments beyond a joint), as a rule: a view
            rows = search.grid_rows(grid, a, b)  # its segments' rows alone: the same values
            design = grid.design if rows is None else grid.design[rows[0] : rows[1]]
            cost[a:b], valid[a:b] = profile_on_grid(meas, design[:, a:b], rows)
        return search.profile_grid(meas, grid.s, grid.segment, grid.t, cost, valid)

    def _segment_bounds(self) -> list[int]:
        """(nseg + 1,) the grid index where each segment's samples start, and the end."""
        b = self.__dict__.get("_seg_bounds")
        if b is None:
            seg = self.grid.segment
            b = self._seg_bounds = seg.searchsorted(np.arange(len(self.robot.segments) + 1)
                                                    ).tolist()
        return b

    def _grid_s(self) -> list[float]:
        """The grid's s as a Python list (read once)."""
        s_list = self.__dict__.get("_s_list")
        if s_list is None:
            s_list = self._s_list = self.grid.s.tolist()
        return s_list

    def _grid_samples(self, points) -> np.ndarray:
        """(M,) int: the grid sample nearest each (segment, t [m], s) of ``points`` on its
        own segment (the watched minima's places on the grid)."""
        grid = self.grid
        return np.array([search.segment_nearest(grid.segment, grid.t, k, t) for k, t, _ in points],
                        dtype=np.intp)

    def _watched_rival(self, meas: Measurement, win: search.ProfileGrid, limit: float) -> bool:
        """Whether a minimum the last global search watched, outside the local window
        ``win``, may now reach ``limit``: every watched minimum's sample within the limit;
        and one of them in turn (each every so many steps as there are), followed to the
        lowest of the grid's samples within WATCH_REACH of it on its segment (downhill
        beyond, while that is at the neighbourhood's edge) and judged there by that sample
        and the secant bound of its basin (a basin narrower than the grid, an exact rival's,
        as ambiguity.unpolished_minima bounds it) against sqrt(2 limit). The watched
        minima so follow their basins as the arm and the contact move: an exact rival's
        basin can move several millimetres a step while the contact moves one."""
        idx = self._watch_idx
        # The few samples asked about in Python floats (objective.scalar_cost: the values
        # profile_cost gives), the grid's arrays read as lists once per tracker; the watched
        # minima outside the window (inside: win judges them) found in them too.
        s_all = self._grid_s()
        lo, hi = float(win.s[0]), float(win.s[-1])
        idx_list = idx.tolist()
        out = [j for j, i in enumerate(idx_list) if s_all[i] < lo or s_all[i] > hi]
        if len(out) == 0:
            return False
        seg, t_all = self._grid_lists()
        floor = _segment_floor(meas)  # a segment above the limit holds no such sample
        for i in [idx_list[j] for j in out]:
            if floor[seg[i]] > limit + LOOK_MARGIN:
                continue
            c = scalar_cost(meas, seg[i], t_all[i])
            if (WORST_COST if c is None else c) <= limit:
                return True
        w = int(out[self._watch_turn % len(out)])
        self._watch_turn += 1
        last = len(seg) - 1
        for _ in range(_WATCH_WALK):
            i_w = int(idx[w])
            k_w = seg[i_w]
            col = _neighbourhood(i_w, last)
            c, own = [], []
            for i in col:
                ci = scalar_cost(meas, seg[i], t_all[i])
                c.append(WORST_COST if ci is None else ci)
                own.append(ci is not None and seg[i] == k_w)
            here = [j for j in range(len(col)) if own[j] and (j == 0 or col[j] != col[j - 1])]
            if not here:
                return False
            j = min(here, key=lambda j: c[j])
            idx[w] = col[j]
            if c[j] <= limit or _reaches(self, meas, (seg, t_all), c, col, own, j, limit):
                return True
            if not (j in (0, len(col) - 1) and self._goes_on(col[j], j == 0)):
                return False  # a minimum inside its neighbourhood: followed
        return False  # still downhill after the walk: followed on the next turn

    def _grid_lists(self) -> tuple[list[int], list[float]]:
        """The grid's segments and offsets [m] as Python lists (read once)."""
        lists = self.__dict__.get("_lists")
        if lists is None:
            lists = self._lists = (self.grid.segment.tolist(), self.grid.t.tolist())
        return lists

    def _goes_on(self, i: int, down: bool) -> bool:
        """Whether grid sample i has a neighbour of its own segment on that side."""
        seg = self.grid.segment
        j = i - 1 if down else i + 1
        return 0 <= j < len(seg) and seg[j] == seg[i]

    def _judged_windows(self, meas: Measurement, prev: ContactEstimate):
        """(index ranges, windowed ProfileGrid) of the windowed step: +- ``local_window``
        around the best's interval (widened by its width on each side), each valley, each
        candidate and each minimum the last global search polished."""
        lo, hi = min(prev.s, prev.interval[0]), max(prev.s, prev.interval[1])
        spans = [(2.0 * lo - hi, 2.0 * hi - lo),  # a wide noise basin moves widely: its width
                 *prev.valleys, *((c.s, c.s) for c in prev.candidates),
                 *((s, s) for s in self.grid.s[self._watch_idx].tolist())]
        ranges = search.window_ranges(self.grid, spans, self.robot.total_length,
                                      self.options.local_window)
        return ranges, search.windowed_profile(meas, self.grid, ranges)

    def _local_judged(self, meas: Measurement, prev: ContactEstimate, t0: float,
                      windows=None):
        """The tracking step of an ambiguous estimate (a valley, a rival, an uncertain
        basin): the profile in the windows of _judged_windows (``windows`` where the caller
        has them), polished and judged as the global search judges the whole profile, so
        that the answer carries the same kind, candidates and valleys as long as every
        sample within reach of the best lies inside the windows.

        Returns (estimate or None, fallback reason): "edge" where a window's edge sample
        could extend the best's basin (within reach of the best's level, or falling
        outward to within the jump margin of it), "basin" where a candidate's window shows
        that, "jump" where the cost jumped."""
        ranges, prof = windows if windows is not None else self._judged_windows(meas, prev)
        best, polished, evals = search.polish_minima(self.robot, prof, self.options.n_polish)
        if best is None:
            return None, "edge"
        if self._jumped(meas, prev, best.cost):
            return None, "jump"
        tol_rival, tol_flat = self.judge.fit_tolerances(meas, best, None)
        if best.cost > prev.cost + 2.0 * tol_rival:
            return None, "jump"  # the fit got worse beyond the noise: the landscape changed
        open_edge = search.open_window_edge(
            prof, ranges, best, reach=tol_rival + tol_flat,
            margin=_jump_margin(tol_rival))
        if open_edge:
            return None, open_edge
        evals += sum(b - a for a, b in ranges)
        est = self.judge.judge(meas, "local", best, polished, prof, None, evals, None, t0,
                               watch=False)[0]
        seen = [(float(self.grid.s[a]), float(self.grid.s[b - 1])) for a, b in ranges]
        if not est.ambiguous and self._unseen_rival(meas, best, best.cost + 2.0 * tol_rival,
                                                    seen, False):
            return None, "rival"
        return est, ""


def _reaches(tracker: Tracker, meas: Measurement, lists: tuple[list[int], list[float]],
             c: list, col: list[int], own: list[bool], j: int, limit: float) -> bool:
    """Whether the basin at grid sample col[j] (a watched minimum's lowest sample, of cost
    c[j] above ``limit``; ``lists``: Tracker._grid_lists) may reach ``limit``: its secant
    bound (_secant_bound) within sqrt(2 limit), and then the basin polished on its bracket
    (its neighbours on its own segment, itself at a segment's end; search.polish, as the
    windowed judge and the global search polish a grid minimum) within ``limit``; a step
    that goes on past it has its window step polished (window.window_polish) as the
    windowed judge's answer would be, noise told or not. The secant bound is loose where a
    basin is sharp (an exact rival's V, noise-free: polished 1e2-1e6 x above the limit on
    the Panda); the polish decides it."""
    seg, t_all = lists
    if _secant_bound(c, t_all, col, own, j) > math.sqrt(2.0 * max(limit, 0.0)):
        return False
    robot = tracker.robot
    tracker.watch_polished = meas  # this step's window step polished too, as the judge's
    i = col[j]
    lo = t_all[col[j - 1]] if j > 0 and own[j - 1] else t_all[i]
    hi = t_all[col[j + 1]] if j < len(col) - 1 and own[j + 1] else t_all[i]
    return search.polish(robot, meas, [seg[i]], [lo], [hi])[0][0].cost <= limit


def _jump_margin(tol_rival: float) -> float:
    """[1] The cost change read as a changed landscape (a jump of the local cost, a window
    edge that falls outward to within it): four rival tolerances, at least 1e-6."""
    return 4.0 * tol_rival + 1e-6


def _seen(win: search.ProfileGrid) -> list[tuple[float, float]]:
    """[(s_lo, s_hi)]: the stretch a local step's window looked at (Tracker._unseen_rival)."""
    return [(float(win.s[0]), float(win.s[-1]))]


def _spread(win: search.ProfileGrid, point: search.Point, tol_rival: float) -> float:
    """The largest |s - s_best| of the window's samples within the tolerance of ``point``
    (0 where none is): at the lowest or the highest of them (the window's s sorted, and
    s - s_best rounded monotone in s)."""
    near = (win.cost <= point.cost + tol_rival).nonzero()[0]
    if not len(near):
        return 0.0
    s_best = point.s
    return max(abs(float(win.s[near[0]]) - s_best), abs(float(win.s[near[-1]]) - s_best))


def _neighbourhood(i: int, last: int) -> list[int]:
    """The grid samples i - WATCH_REACH .. i + WATCH_REACH, clipped to [0, last]."""
    if WATCH_REACH <= i <= last - WATCH_REACH:  # no clipping: the plain range
        return list(range(i - WATCH_REACH, i + WATCH_REACH + 1))
    return [min(max(i + d, 0), last) for d in _WATCH_OFFSETS]


def _segment_floor(meas: Measurement) -> list[float]:
    """Per segment, a lower bound of the profile's cost on it: 1 - |m_S| (m = tau / |tau| on
    the joints S that move the segment; Tracker._unseen_rival says why), kept on the
    measurement."""
    floor = meas.__dict__.get("_segment_floor")
    if floor is None:
        m = meas.m
        floor = (1.0 - np.sqrt(meas.state.support @ (m * m))).tolist()
        meas.__dict__["_segment_floor"] = floor
    return floor


def _near_range(s_all: list[float], s0: float, reach: float) -> tuple[int, int]:
    """[j0, j1): the samples of the sorted ``s_all`` with abs(s - s0) < reach (the very
    test, in floats: the ends found by bisect, then moved onto it; the set is one stretch,
    rounded differences being monotone in s)."""
    n = len(s_all)
    j0 = bisect.bisect_left(s_all, s0 - reach)
    while j0 > 0 and abs(s_all[j0 - 1] - s0) < reach:
        j0 -= 1
    while j0 < n and not abs(s_all[j0] - s0) < reach:
        if s_all[j0] > s0:  # past s0 with none inside: empty
            return j0, j0
        j0 += 1
    j1 = max(j0, bisect.bisect_right(s_all, s0 + reach))
    while j1 < n and abs(s_all[j1] - s0) < reach:
        j1 += 1
    while j1 > j0 and not abs(s_all[j1 - 1] - s0) < reach:
        j1 -= 1
    return j0, j1


def _secant_bound(c: list, t_all: list, col: list, ok: list, j: int) -> float:
    """A lower bound of r = sqrt(2 cost) across the brackets of sample j (the lowest of a
    watched minimum's neighbourhood: costs ``c`` at the grid's samples ``col``, offsets
    ``t_all`` [m], ``ok`` on its own segment): the secants through j and a neighbour (or
    through the two neighbours on one side, where j has one side only) extended across j,
    as ambiguity.unpolished_minima bounds a basin; inf where the neighbourhood holds too
    few samples."""
    def ext(a: int, b: int, d: int) -> float:  # the line through a, b at t[d]
        ra, rb = math.sqrt(2.0 * max(c[a], 0.0)), math.sqrt(2.0 * max(c[b], 0.0))
        ta, tb, td = t_all[col[a]], t_all[col[b]], t_all[col[d]]
        return rb + (rb - ra) * (td - tb) / (tb - ta) if tb != ta else rb

    m = len(c)
    lo = j > 0 and ok[j - 1]
    hi = j < m - 1 and ok[j + 1]
    if lo and hi:
        return min(ext(j - 1, j, j + 1), ext(j + 1, j, j - 1))
    if lo and j > 1 and ok[j - 2]:
        return ext(j - 2, j - 1, j)
    if hi and j < m - 2 and ok[j + 2]:
        return ext(j + 2, j + 1, j)
    return math.inf
