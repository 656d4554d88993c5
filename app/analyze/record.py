"""The Rerun recording of an analyzed log: the app's entities and blueprint
(:class:`app.recording.RunRecorder`), with what a review needs logged at the record rate in
columns (``rerun.send_columns``, one call per entity, kind of row and block) instead of one
``log`` call per entity and step.

Two kinds of recorded step:

* a *full* step (what :meth:`RunRecorder.log_step` logs: every entity, the cost landscape
  computed and drawn): the first step, every onset, release and other estimator event but
  "local" and "global", and, in contact, one step every :data:`LANDSCAPE_PERIOD` of log
  time;
* a *column* step, at ``rate`` [Hz] between them: the arm (segment transforms, backbone),
  the measured and explained torques, the estimate's point, force arrow, rival arrows and s
  interval on the arm, and the scalar plots (s, phi, |F|, cost, evaluations, solve time).
  The landscape and profile views keep the last full step's image and markers; the text
  log gets every line a full step would (ambiguity start, graver, end; a switch to global
  search).

Both kinds are held and sent every :data:`BLOCK` steps, each row at its own step and time
(sim_time as the log call had it: rounded to the nanosecond at a full step, truncated at a
column step), so the file holds what per-step ``log`` calls wrote (entities, components,
values): a full step's landscape is computed at the step (:mod:`app.analyze.views`), its
clears, styles and views are sent with the block. On a 3 s in-contact log (6 full steps,
89 steps) that is ~30 sends instead of ~270 ``log`` calls.

Memory: at most :data:`BLOCK` steps are held on the Python side, of them at most
:data:`FULL_BLOCK` full steps (a full step's cost image as float16: 64 kB). The file is flushed
every 1 s of wall time, not every 0.1 s as the app's recordings are (a failed or killed
analysis removes its file anyway), so it has few chunks and is not compacted at close
(``rerun rrd optimize`` would make it ~15 % smaller, for ~0.4 s of a 3 s log's analysis).
The process' resident memory still grows with a long in-contact log, none of it ours: the
Python heap (tracemalloc, numpy included) and pyarrow's pool stay flat, and without a
recording it is flat; it is native memory of the Rerun SDK (0.41, its mimalloc heap), from
the full steps and the column sends both. About half was pages its allocator keeps after
they are freed: where the process has not imported rerun yet, the recording sets
``MIMALLOC_PURGE_DELAY=0`` (unless set), which returns them at once: 0.40-0.48 -> 0.19 MB
per second of in-contact log (200 s at ``--rate 100``; linear to 550 s before; the same CPU
time; the app's 30 Hz full steps: ~2 MB/s).
When closed, the blueprint's time panel is set to loop over the strongest contact, so a
viewer opening the file lands on it.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from estimator import ContactEstimate, RobotModel, Verdict

from .logs import LogError

__all__ = ["BLOCK", "FULL_BLOCK", "FULL_EVENTS", "LANDSCAPE_PERIOD", "LogRecording"]

LANDSCAPE_PERIOD = 0.5
"""[s] of log time between two full steps (landscape and profile) while in contact."""
BLOCK = 1024
"""Steps held before they are sent."""
FULL_BLOCK = 64
"""Full steps held before they are sent (4 MB of cost images)."""
FULL_EVENTS = ("onset", "release", "second_onset", "second_release")
"""Estimator events that make a full step (and are always recorded, whatever the rate)."""


class LogRecording:
    """A Rerun recording of an analyzed log, decimated to ``rate`` [Hz] (see the module
    docstring for what each recorded step holds). Call :meth:`log` for every estimated
    sample, then :meth:`close`."""

    def __init__(self, path: Path, robot: RobotModel, rate: float, name: str):
        if "rerun" not in sys.modules:  # read once, when the SDK's allocator starts
            os.environ.setdefault("MIMALLOC_PURGE_DELAY", "0")
        from app.recording import RunRecorder

        if not (math.isfinite(rate) and rate > 0):
            raise LogError(f"record rate: expected a positive rate [Hz], got {rate!r}")
        self.recorder = RunRecorder(path, robot, recording_name=name, flush_interval=1.0)
        self.robot = robot
        self.period = 1.0 / rate  # [s]
        self._next = self._next_full = -math.inf
        self._had_estimate: bool | None = None
        self._rows: list[tuple] = []
        self._full_held = 0
        self.steps = 0
        """Steps recorded (full and column)."""
        self.full_steps = 0
        """Full steps recorded (each with a landscape when in contact)."""

    def log(self, step: int, t: float, q, tau, e: ContactEstimate | None, event: str,
            v: Verdict | None = None) -> None:
        """One estimated sample: step index, t [s], q [rad] (nq,), tau [N m] (nv,) tared
        tau_ext, the estimate (None: no contact), the estimator's last event and the
        estimate's verdict (None: made where needed)."""
        if t < self._next and event not in FULL_EVENTS:
            return
        self._next = t + self.period
        self.steps += 1
        full = (event in FULL_EVENTS or event not in ("local", "global", "")
                or (e is not None) != self._had_estimate
                or (e is not None and t >= self._next_full))
        self._had_estimate = e is not None
        q, tau = np.array(q, dtype=float), np.array(tau, dtype=float)
        views = None
        if full:  # the landscape now (64 kB held), sent with the block (app.analyze.views)
            from .views import landscape_view

            views = landscape_view(self.recorder, q, tau, e)
            self.full_steps += 1
            self._full_held += 1
            self._next_full = t + LANDSCAPE_PERIOD
        self._rows.append((step, t, q, tau, e, self.recorder.event_lines(event, e, v), full,
                           views))
        if len(self._rows) >= BLOCK or self._full_held >= FULL_BLOCK:
            self._send()

    def _send(self) -> None:
        """Send the held steps: one send_columns per entity (and kind of row). Each row
        carries its own step and time, so the viewer places them as had they been logged
        one by one (the full steps' views were, in :meth:`log`)."""
        rows, self._rows, self._full_held = self._rows, [], 0
        if not rows:
            return
        import rerun as rr

        rec = self.recorder.rec
        for step, t, _, _, _, lines, _, _ in rows:
            if lines:
                rec.set_time("step", sequence=int(step))
                rec.set_time("sim_time", duration=float(t))
                for text, level in lines:
                    self.recorder.log_event(text, level)
        steps = np.array([r[0] for r in rows], dtype=np.int64)
        # [ns] sim_time as each kind of step had it: TimeColumn's conversion of seconds
        # (truncated) at the column steps, set_time's (rounded) at the full steps
        times = (np.array([r[1] for r in rows], dtype=float) * 1e9).astype("timedelta64[ns]")
        for i, r in enumerate(rows):
            if r[6]:
                times[i] = np.timedelta64(round(1e9 * float(r[1])), "ns")

        def index(rows_at):
            """The time columns at the rows ``rows_at`` (indices into ``rows``)."""
            return [rr.TimeColumn("step", sequence=steps[rows_at]),
                    rr.TimeColumn("sim_time", duration=times[rows_at])]

        every = slice(None)
        states = self.robot.states_for(np.array([r[2] for r in rows]))
        origin = np.array([s.origin for s in states])  # (n, nseg, 3)
        R = np.array([s.R_world_segment for s in states])  # (n, nseg, 3, 3)
        for k in range(origin.shape[1]):
            rr.send_columns(f"world/arm/segment_{k}", index(every), rr.Transform3D.columns(
                translation=origin[:, k], mat3x3=R[:, k]), recording=rec)
        ends = origin + self.robot.lengths[None, :, None] * R[:, :, :, 2]
        strips = np.stack([origin, ends], axis=2).reshape(-1, 2, 3)  # (n nseg, 2, 3)
        rr.send_columns("world/arm/backbone", index(every), rr.LineStrips3D.columns(
            strips=strips).partition([origin.shape[1]] * len(rows)), recording=rec)
        nv = self.robot.nv
        tau = np.array([r[3] for r in rows])
        rr.send_columns("plots/torque/measured", index(every), rr.Scalars.columns(
            scalars=tau.ravel()).partition([nv] * len(rows)), recording=rec)
        hit = [i for i, r in enumerate(rows) if r[4] is not None]
        if hit:
            self._send_estimates([rows[i] for i in hit], [states[i] for i in hit],
                                 lambda at: index([hit[j] for j in at]))
        full = [i for i, r in enumerate(rows) if r[6]]
        if full:
            from .views import send_views

            self._send_clears([rows[i][4] is None for i in full], index, np.array(full))
            send_views(self.recorder, [rows[i][7] for i in full], [rows[i][4] for i in full],
                       lambda at: index([full[j] for j in at]))

    def _send_clears(self, bare: list[bool], index, full: np.ndarray) -> None:
        """The recursive clears of the full steps ``full`` (row indices; ``bare``: which of
        them have no estimate), as RunRecorder.log_step logs them: the truths' and the
        second contact's entities at each, the estimate's at those without one."""
        import rerun as rr

        from app.recording.contacts import CONTACTS_ENTITIES, SECOND_TRUTH_ENTITIES
        from app.recording.recorder import ESTIMATE_ENTITIES, TRUTH_ENTITIES

        rec = self.recorder.rec
        none = full[np.array(bare)]
        for paths, at in ((ESTIMATE_ENTITIES, none), (TRUTH_ENTITIES, full),
                          (SECOND_TRUTH_ENTITIES + CONTACTS_ENTITIES, full)):
            if len(at):
                clear = rr.Clear.columns(is_recursive=[True] * len(at))
                for path in paths:
                    rr.send_columns(path, index(at), clear, recording=rec)

    def _send_estimates(self, rows: list[tuple], states, index_at) -> None:
        """The estimate's columns at the held steps that have one (``rows``; ``index_at``:
        the time columns at given positions in ``rows``)."""
        import rerun as rr

        from app.recording.layout import EST_COLOR, RIVAL_COLOR, VALLEY_COLOR

        rec, k, nv = self.recorder.rec, self.recorder.force_scale, self.robot.nv
        es = [r[4] for r in rows]
        n = len(es)
        index = index_at(range(n))
        rr.send_columns("plots/torque/explained", index, rr.Scalars.columns(
            scalars=np.concatenate([e.tau_explained for e in es])).partition([nv] * n),
            recording=rec)
        for path, values in (
            ("plots/s/estimate", [e.s for e in es]),
            ("plots/phi/estimate", [e.phi for e in es]),
            ("plots/force/estimate", [e.amplitude for e in es]),
            ("plots/search/cost", [e.cost for e in es]),
            ("plots/search/evaluations", [float(e.evaluations) for e in es]),
            ("plots/search/solve_time_ms", [1000.0 * e.solve_time for e in es]),
        ):
            rr.send_columns(path, index, rr.Scalars.columns(scalars=np.array(values, float)),
                            recording=rec)
        P = np.array([e.surface_point for e in es])
        F = k * np.array([e.force for e in es])
        rr.send_columns("world/estimate/point", index, rr.Points3D.columns(positions=P),
                        recording=rec)
        rr.send_columns("world/estimate/force", index, rr.Arrows3D.columns(
            origins=P - F, vectors=F, labels=[f"estimate {e.amplitude:.1f} N" for e in es]),
            recording=rec)
        # A full step logs its rivals with their colour and radius, or clears them (none);
        # a column step sends its rivals (none: an empty batch).
        full = [i for i, r in enumerate(rows) if r[6]]
        bare = [i for i in full if not es[i].candidates]
        drawn = [i for i in range(n) if not (rows[i][6] and not es[i].candidates)]
        at = index_at(drawn)
        cands = [c for i in drawn for c in es[i].candidates]
        CF = k * np.array([c.force for c in cands]).reshape(-1, 3)
        CP = np.array([c.surface_point for c in cands]).reshape(-1, 3)
        rr.send_columns("world/estimate/candidates", at, rr.Arrows3D.columns(
            origins=CP - CF, vectors=CF).partition([len(es[i].candidates) for i in drawn]),
            recording=rec)
        strips, colors, lengths = [], [], []
        for e, state in zip(es, states, strict=True):
            spans = [e.interval, *e.valleys]
            strips += [self.recorder.backbone_points(state, a, b) for a, b in spans]
            colors += [EST_COLOR] + [VALLEY_COLOR] * len(e.valleys)
            lengths.append(len(spans))
        rr.send_columns("world/estimate/interval", index, rr.LineStrips3D.columns(
            strips=strips, colors=colors).partition(lengths), recording=rec)
        if not full:
            return
        # The full steps' styles (what their log calls add to the column steps' fields).
        styled = [i for i in full if es[i].candidates]
        for path, cols, rows_at in (
            ("world/estimate/point", rr.Points3D.columns(
                colors=[EST_COLOR] * len(full), radii=[0.012] * len(full)), full),
            ("world/estimate/force", rr.Arrows3D.columns(
                colors=[EST_COLOR] * len(full), radii=[0.006] * len(full)), full),
            ("world/estimate/candidates", rr.Arrows3D.columns(
                colors=[RIVAL_COLOR] * len(styled), radii=[0.003] * len(styled)), styled),
            ("world/estimate/candidates", rr.Clear.columns(
                is_recursive=[False] * len(bare)), bare),
            ("world/estimate/interval", rr.LineStrips3D.columns(
                radii=[0.004] * len(full)), full),
        ):
            if rows_at:
                rr.send_columns(path, index_at(rows_at), cols, recording=rec)

    def close(self, focus: tuple[int, int] | None, discard: bool = False) -> None:
        """Send what is held and close the file; ``focus`` = (first, last) step of the
        contact to land on. ``discard``: the file is to be removed (a failed or stopped
        analysis): close it without sending or compacting."""
        if discard:
            self.recorder.close(compact_file=False)
            return
        self._send()
        if focus is not None:
            import rerun as rr
            import rerun.blueprint as rrb

            bp = self.recorder.blueprint()
            bp.time_panel = rrb.TimePanel(
                state="expanded", timeline="step",
                time_selection=rr.encodings.AbsoluteTimeRange(int(focus[0]), int(focus[1])),
                loop_mode="selection", play_state="playing",
            )
            self.recorder.rec.send_blueprint(bp, make_active=True, make_default=True)
        self.recorder.close(compact_file=False)

