r"""One log in, contacts out: :func:`analyze_log`, a pure function of (log, options).

::

    log (CSV / rosbag2 / MCAP)  ->  chunks of (t, q, qd, effort), robot joint order
        -> tau_ext: the effort itself ("external"), or the momentum observer on the
           measured joint torques ("measured"; qd from the log or differentiated q)
        -> tare: minus the bias of the latest rest window (given or found)
        -> ContactEstimator.update per sample (detection with hysteresis, then tracking)
           at the log's rate or ``rate``
        -> contacts (start, end, links, ambiguity, peak force), a table, a Rerun recording

It reads the log twice when the tare must find its rest windows (a first pass keeps only
window statistics), so memory stays bounded on any log length. It prints nothing; the
command line (:mod:`app.analyze.cli`) does. Nothing in it depends on the process it runs
in: ``--jobs`` maps it over logs in worker processes, ``--scheduler`` over a Dask cluster
(:mod:`app.analyze.cluster`).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import math
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from estimator import (
    BackboneState,
    ContactEstimate,
    ContactEstimator,
    DetectionThresholds,
    EstimatorOptions,
    MomentumObserver,
    RobotModel,
    Verdict,
    Word,
    verdict,
)

from .logs import LogError, atomic_output
from .onset import MEASURED_FLOOR, ONSETS, Onset, measured_on, onset_of
from .outputs import EstimateTable, LogRecording
from .robot import LoadedRobot, load_robot
from .source import LogSource
from .tare import SETTLE_TIME_CONSTANTS, RestFinder, Tare, given_windows

__all__ = [
    "SETTLING",
    "AnalysisOptions",
    "ContactSummary",
    "LogResult",
    "analyze_log",
    "check_options",
    "effort_of",
    "tare_of",
    "tau_ext_stream",
]

EFFORTS = ("auto", "external", "measured")
TARES = ("auto", "none", "given")


@dataclass(frozen=True)
class AnalysisOptions:
    """How to analyze a log (all plain values: picklable for worker processes)."""

    robot: str = "lwr7"
    """Robot name or model file (see :func:`app.analyze.robot.load_robot`)."""
    package_dirs: tuple[str, ...] = ()
    """Folders for a URDF's package:// mesh URIs."""
    effort: str = "auto"
    """"external" (the effort is tau_ext), "measured" (measured joint torque: tau_ext by the
    momentum observer) or "auto" (the log's convention says; else external)."""
    observer_gain: float = 50.0
    """[1/s] Momentum observer gain (effort "measured")."""
    tare: str = "auto"
    """"auto" (find rest windows), "given" (``rest``) or "none"."""
    rest: tuple[tuple[float, float], ...] = ()
    """[s] Given rest windows (t_start, t_end)."""
    rest_window: float = 0.5
    """[s] Window length of the automatic tare."""
    still_tol: float = 2e-3
    """[rad] Position range of a still joint within a rest window."""
    rate: float | None = None
    """[Hz] Estimate at this rate (None: every sample)."""
    noise_std: float = 0.05
    """[N m] Per-joint noise of tau_ext (detection threshold, ambiguity tolerance)."""
    min_torque: float = 0.5
    """[N m] |tau_ext| below this is no contact, whatever the noise (unless the tare
    measured the rest: :mod:`app.analyze.onset`)."""
    onset_sigmas: float = 5.0
    """The unmeasured onset's margin over noise_std, in noise norms (the estimator's)."""
    onset: str = "auto"
    """"auto" (measured from the tare's rest windows when they measured it, else from
    noise_std and min_torque) or "fixed" (always from noise_std and min_torque)."""
    method: str = "profile"
    """Global search method of the estimator."""
    force_model: str = "normal"
    """"normal" or "cone" (the estimator's force model)."""
    table: Path | None = None
    """Table of estimates to write (.csv, or .parquet with pyarrow); None: none."""
    recording: Path | None = None
    """Rerun recording to write (.rrd); None: none."""
    record_rate: float = 30.0
    """[Hz] Steps logged to the recording (onsets and releases always)."""
    progress: bool = False
    """Show a progress bar (tqdm)."""

    def estimator_options(self) -> EstimatorOptions:
        """The estimator's options: the real-torques set of ``force_model``
        (``EstimatorOptions.for_real_torques``) with this noise level, min_torque, method."""
        return EstimatorOptions.for_real_torques(
            self.force_model, noise_std=self.noise_std, min_torque=self.min_torque,
            onset_sigmas=self.onset_sigmas, method=self.method)

    def estimator(self, robot: RobotModel) -> ContactEstimator:
        return ContactEstimator(robot, self.estimator_options())

    def unmeasured_onset(self, robot: RobotModel) -> float:
        """[N m] The unmeasured onset: max(min_torque, onset_sigmas * noise_std * sqrt(nv))."""
        o = self.estimator_options()
        return DetectionThresholds.from_noise(robot.nv, o.noise_std, o.min_torque,
                                              o.onset_sigmas, o.release_ratio).on

    def settle(self, effort: str) -> float:
        """[s] How long the torques need from the log's start before the tare and the
        detection use them: SETTLE_TIME_CONSTANTS / observer_gain for effort "measured"
        (the observer starts from zero), 0 otherwise."""
        return SETTLE_TIME_CONSTANTS / self.observer_gain if effort == "measured" else 0.0


@dataclass(frozen=True)
class ContactSummary:
    """One contact found: a stretch of detected samples."""

    start: float
    """[s] First detected sample."""
    end: float
    """[s] Last detected sample."""
    links: tuple[tuple[str, int], ...]
    """(body, samples) where the best estimate lay, most first."""
    candidate_links: tuple[str, ...]
    """Bodies of the rival candidates seen (beyond ``links``)."""
    ambiguous: float
    """Fraction of its estimates that were ambiguous."""
    kinds: tuple[str, ...]
    """Ambiguity kinds seen ("valley", "rival", "uncertain")."""
    peak_force: float
    """[N] Largest estimated force amplitude."""
    t_peak: float
    """[s] When it was."""
    steps: tuple[int, int]
    """(first, last) sample index (the recording's ``step`` timeline)."""
    words: tuple[tuple[str, int], ...] = ()
    """(verdict word, samples) over its estimates (:func:`estimator.verdict`), most first
    (a tie in the verdict's precedence order)."""
    reported: tuple[tuple[str, int], ...] = ()
    """(body, samples whose verdict reports it), most first (a tie: first seen first)."""

    @property
    def word(self) -> str:
        """The contact's verdict word: the most frequent of its samples' ("" none)."""
        return self.words[0][0] if self.words else ""

    def line(self) -> str:
        """One line: when, the word (with how many samples said each), where, the peak."""
        n = sum(k for _, k in self.words)
        said = ", ".join(f"{w} {k}" for w, k in self.words)
        links = ", ".join(f"{b} ({k})" for b, k in self.links)
        named = " ".join(b for b, _ in self.reported)
        return (f"{self.start:9.3f} - {self.end:9.3f} s  {self.word} ({said} of {n} samples); "
                f"best on {links}; links reported {named}; "
                f"peak {self.peak_force:.1f} N at {self.t_peak:.3f} s")


@dataclass(frozen=True)
class LogResult:
    """What one analysis found and wrote."""

    log: str
    """The log's label."""
    robot: str
    samples: int
    """Samples read."""
    estimated: int
    """Samples estimated (all, or those at ``rate``)."""
    duration: float
    """[s] Log time span."""
    effort: str
    """"external" or "measured", as analyzed."""
    tare: tuple = ()
    """The rest windows used (:class:`~app.analyze.tare.RestWindow`)."""
    contacts: tuple[ContactSummary, ...] = ()
    table: Path | None = None
    recording: Path | None = None
    wall_time: float = 0.0
    """[s] Wall time of the whole analysis."""
    notes: tuple[str, ...] = field(default=())
    """Things the user should know (e.g. the observer's settling)."""
    tare_refused: tuple[str, ...] = ()
    """Still windows the automatic tare refused, each "t0-t1 s: why"."""
    tare_note: str = ""
    """Why there is no tare ("" with one, or with ``--tare none``): no rest window found."""
    onset: Onset | None = None
    """The onset level used and where it comes from (None: not known)."""

    @property
    def throughput(self) -> float:
        """Samples per wall-clock second."""
        return self.samples / self.wall_time if self.wall_time > 0 else math.inf


@functools.lru_cache(maxsize=4)
def cached_robot(spec: str, package_dirs: tuple[str, ...] = ()) -> LoadedRobot:
    """:func:`~app.analyze.robot.load_robot`, once per process (mesh fits take seconds)."""
    return load_robot(spec, package_dirs)


def tau_ext_stream(source: LogSource, robot: RobotModel, effort: str,
                   observer_gain: float = 50.0) -> Iterator[tuple[np.ndarray, ...]]:
    """Chunks of (t [s] (n,), q [rad] (n, nq), tau_ext [N m] (n, nv)), before the tare."""
    if effort == "external":
        for c in source.chunks(robot.joint_names):
            yield c.t, c.q, c.effort
        return
    obs = MomentumObserver(robot, gain=observer_gain)
    t_prev, q_prev, qd_prev = None, None, np.zeros(robot.nv)
    for c in source.chunks(robot.joint_names):
        tau = np.empty_like(c.effort)
        for k in range(len(c)):
            dt = c.t[k] - t_prev if t_prev is not None else obs.dt
            if dt > 0:
                if np.any(obs.gain * dt >= 1.0):
                    raise LogError(f"{source.label}: sample interval {dt} s at t = {c.t[k]} s: "
                                   f"expected < 1 / observer gain = {1 / obs.gain.max()} s")
                obs.dt = float(dt)
            if c.qd is not None:
                qd = c.qd[k]
            else:
                qd = (c.q[k] - q_prev) / dt if (q_prev is not None and dt > 0) else qd_prev
            tau[k] = obs.update(c.q[k], qd, c.effort[k])
            t_prev, q_prev, qd_prev = c.t[k], c.q[k], qd
        yield c.t, c.q, tau


def effort_of(source: LogSource, robot: RobotModel, opts: AnalysisOptions) -> str:
    """"external" or "measured": the option, or for "auto" what the log's convention says
    (else external)."""
    if opts.effort != "auto":
        return opts.effort
    return source.effort_kind(robot.joint_names) or "external"


def tare_of(source: LogSource, robot: RobotModel, effort: str, opts: AnalysisOptions,
            stream=None) -> Tare:
    """The log's tare as ``opts`` asks (a first pass over the log for "auto" and "given";
    the analysis subtracts ``Tare.bias(t)`` from each sample's tau_ext). ``stream``: the
    log's :func:`tau_ext_stream` (an iterable of its chunks), if one is at hand."""
    if opts.tare == "none":
        return Tare(())
    if stream is None:
        stream = tau_ext_stream(source, robot, effort, opts.observer_gain)
    if opts.tare == "given":
        return given_windows(opts.rest, stream, robot.nv, opts.settle(effort))
    rule = (functools.partial(measured_on, floor=min(opts.min_torque, MEASURED_FLOOR))
            if opts.onset == "auto" else None)
    finder = RestFinder(robot.nv, opts.unmeasured_onset(robot), opts.rest_window,
                        opts.still_tol, opts.settle(effort), rule)
    for t, q, tau in stream:
        finder.feed(t, q, tau)
    return finder.tare()


REPLAY_FLOATS = 1 << 18
"""Numbers of (t, q, tau_ext) (2 MB) the tare's pass over a log keeps for the analysis' pass:
a log this short (17,476 samples of a 7-joint arm) is read once (a longer one's peak memory
holds this much more)."""


class _Replay:
    """:func:`tau_ext_stream` of a log as an iterable read more than once: the first pass
    read through keeps its chunks where they hold at most :data:`REPLAY_FLOATS` numbers, and
    the next passes hand them again (the same arrays: the passes only read them); a longer
    log is read anew each pass (``keep`` False: always)."""

    def __init__(self, source: LogSource, robot: RobotModel, effort: str, gain: float,
                 keep: bool = True):
        self.args = (source, robot, effort, gain)
        self._kept: list | None = None
        self._keep = keep

    def __iter__(self) -> Iterator[tuple[np.ndarray, ...]]:
        if self._kept is not None:
            yield from self._kept
            return
        kept: list | None = [] if self._keep else None
        size = 0
        for c in tau_ext_stream(*self.args):
            if kept is not None:
                size += c[0].size + c[1].size + c[2].size
                kept = kept if size <= REPLAY_FLOATS else None
                if kept is not None:
                    kept.append(c)
            yield c
        self._kept = kept  # read through: kept for the next pass (None: too long)


class _ContactLog:
    """Collects the contacts as the samples go by (a few numbers per contact)."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.done: list[ContactSummary] = []
        self._cur: dict | None = None

    def add(self, step: int, t: float, e: ContactEstimate | None,
            v: Verdict | None = None) -> None:
        """One sample's estimate (None: no contact) and its verdict (None: made here)."""
        if e is None:
            self._close()
            return
        v = v if v is not None else verdict(self.robot, e)
        c = self._cur
        if c is None:
            c = self._cur = dict(start=t, first=step, links=Counter(), cands=set(), amb=0, n=0,
                                 kinds=set(), peak=-1.0, t_peak=t, words=Counter(),
                                 reported=Counter())
        c.update(end=t, last=step, n=c["n"] + 1)
        c["links"][e.body] += 1
        c["words"][v.word] += 1
        reported = c["reported"]
        for b in v.links:  # Counter.update's counts, less its checks (a few links)
            reported[b] += 1
        c["cands"].update(e.candidate_bodies)
        if e.ambiguous:
            c["amb"] += 1
            c["kinds"].add(e.ambiguity)
        if e.amplitude > c["peak"]:
            c["peak"], c["t_peak"] = e.amplitude, t

    def _close(self) -> None:
        c, self._cur = self._cur, None
        if c is None:
            return
        self.done.append(ContactSummary(
            start=c["start"], end=c["end"], links=tuple(c["links"].most_common()),
            candidate_links=tuple(sorted(c["cands"] - set(c["links"]))),
            ambiguous=c["amb"] / c["n"], kinds=tuple(sorted(c["kinds"])),
            peak_force=float(c["peak"]), t_peak=c["t_peak"], steps=(c["first"], c["last"]),
            words=tuple(sorted(c["words"].items(), key=lambda x: (-x[1], list(Word).index(x[0])))),
            reported=tuple(c["reported"].most_common()),
        ))

    def finish(self) -> tuple[ContactSummary, ...]:
        self._close()
        return tuple(self.done)


def analyze_log(source: LogSource, opts: AnalysisOptions = AnalysisOptions()) -> LogResult:
    """Analyze one log; writes ``opts.table`` and ``opts.recording`` (all or nothing).

    Raises:
        LogError: a bad log or option (the message says what was expected and found).
        ModelError: a robot that does not load.
    """
    check_options(opts)
    t0 = time.perf_counter()
    robot = cached_robot(opts.robot, tuple(opts.package_dirs)).robot
    effort = effort_of(source, robot, opts)
    stream = _Replay(source, robot, effort, opts.observer_gain, keep=opts.tare != "none")
    tare = tare_of(source, robot, effort, opts, stream)
    onset = onset_of(tare, opts.unmeasured_onset(robot), opts.min_torque, opts.onset)
    run_opts = detecting(opts, onset)
    settle = opts.settle(effort)
    notes = (f"the observer settles over the log's first {settle:.3f} s (5 / gain): no "
             "tare and no detection before",) if settle else ()
    notes += (onset.why,)
    with _Outputs(opts, robot, source.label) as out:
        samples, estimated, span, contacts = _run(source.label, stream, robot, effort, tare,
                                                  run_opts, out)
        out.focus = _focus(contacts)
    return LogResult(
        log=source.label, robot=robot.name, samples=samples, estimated=estimated,
        duration=span, effort=effort, tare=tare.windows, contacts=contacts, table=opts.table,
        recording=opts.recording, wall_time=time.perf_counter() - t0, notes=notes,
        tare_refused=tare.refused, tare_note=no_rest_note(tare, opts, robot), onset=onset,
    )


def detecting(opts: AnalysisOptions, onset: Onset) -> AnalysisOptions:
    """``opts`` with the estimator's onset at ``onset`` where it was measured (min_torque =
    the measured onset, onset_sigmas 0), else ``opts``."""
    return (dataclasses.replace(opts, min_torque=onset.on, onset_sigmas=0.0)
            if onset.measured else opts)


def no_rest_note(tare: Tare, opts: AnalysisOptions, robot: RobotModel) -> str:
    """Why a log has no tare, for the summary's tare line and the app ("" with a tare, or
    with ``--tare none``)."""
    if tare.windows or opts.tare == "none":
        return ""
    return (f"no rest window found (still, quiet and level for {opts.rest_window:g} s): the "
            "rest bias stays in tau_ext, and a bias above the onset level "
            f"({opts.unmeasured_onset(robot):.3g} N m) reads as contact; give --rest "
            "T0:T1, or --tare none")


SETTLING = Verdict(Word.NO_CONTACT, (), "the observer settles: no detection yet", ())
"""The verdict of a sample while the observer settles (its table row: event "settling")."""


def check_options(opts: AnalysisOptions) -> None:
    """Raises LogError for an option outside what the analysis takes."""
    if opts.effort not in EFFORTS:
        raise LogError(f"effort: expected one of {EFFORTS}, got {opts.effort!r}")
    if opts.onset not in ONSETS:
        raise LogError(f"onset: expected one of {ONSETS}, got {opts.onset!r}")
    if opts.tare not in TARES:
        raise LogError(f"tare: expected one of {TARES}, got {opts.tare!r}")
    if opts.tare == "given" and not opts.rest:
        raise LogError("tare 'given': expected rest windows (--rest T0:T1), got none")
    if opts.rate is not None and not (math.isfinite(opts.rate) and opts.rate > 0):
        raise LogError(f"rate: expected a positive rate [Hz], got {opts.rate!r}")


def _focus(contacts: tuple[ContactSummary, ...]) -> tuple[int, int] | None:
    """Steps of the strongest contact (where the recording should open)."""
    if not contacts:
        return None
    return max(contacts, key=lambda c: c.peak_force).steps


def _progress(label: str, shown: bool):
    """A tqdm bar of samples (tqdm imported only where one is shown), else a no-op one."""
    if not shown:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(unit=" samples", desc=label, leave=False)


class _NoBar:
    """No progress bar (tqdm's calls, doing nothing)."""

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, n: int) -> None:
        pass


def _run(label: str, stream, robot, effort, tare: Tare, opts: AnalysisOptions, out: _Outputs):
    """Every sample of ``stream`` (the log's tau_ext_stream) through the estimator (at
    ``opts.rate``), into the contact log and the outputs. Returns (samples, estimated, log
    time span [s], contacts)."""
    steps = _Steps(opts.estimator(robot), robot)
    contacts = _ContactLog(robot)
    grid = _RateGrid(opts.rate)
    step, estimated, t_first, t_last = 0, 0, None, None
    settle = opts.settle(effort)
    with _progress(label, opts.progress) as bar:
        for t, q, tau_raw in stream:
            if not len(t):
                continue
            t_first = float(t[0]) if t_first is None else t_first
            t_last = float(t[-1])
            tau = tau_raw - tare.bias(t, robot.nv)
            ts = t.tolist()
            settled = 0 if not settle else bisect.bisect_left(ts, t_first + settle)
            for k in range(settled):  # the observer settles: no detection yet
                out.write(step + k, ts[k], q[k], tau[k], None, "settling", SETTLING)
            picked = grid.picks(ts, settled, t_first)
            steps.chunk(q, tau, picked)
            for k in picked:
                e, event, v = steps.update(k)
                contacts.add(step + k, ts[k], e, v)
                out.write(step + k, ts[k], q[k], tau[k], e, event, v)
            estimated += len(picked)
            step += len(t)
            bar.update(len(t))
    if step == 0:
        raise LogError(f"{label}: expected samples, found none")
    return step, estimated, t_last - t_first, contacts.finish()


class _RateGrid:
    """Which samples are estimated: every one (no rate), or the first at or after each point
    of the grid t_first + n / rate (within 1e-6 of a period)."""

    def __init__(self, rate: float | None):
        self.period = 1.0 / rate if rate else 0.0
        self.t_next = -math.inf

    def picks(self, ts: list[float], start: int, t_first: float) -> list[int]:
        """Indices from ``start`` of the chunk's times ``ts`` [s] that are estimated."""
        period = self.period
        if not period:
            return list(range(start, len(ts)))
        out, t_next, slack = [], self.t_next, -1e-6 * period
        for k in range(start, len(ts)):
            if ts[k] - t_next >= slack:
                t_next = t_first + (math.floor((ts[k] - t_first) / period + 1e-6) + 1) * period
                out.append(k)
        self.t_next = t_next
        return out


class _Steps:
    """The estimator's steps over a chunk's picked samples, with what it makes of them
    computed for many at once where that gives the same answers:

    * a sample below the onset level while no contact is tracked is no contact (the
      estimator's detector says the same: :class:`estimator.ContactDetector`, it is not
      asked);
    * the kinematics of the samples the estimator may need them for (|tau_ext| at or above
      the release level) in blocks of :data:`BLOCK` (``RobotModel.states_for``, the
      same bits as the robot's own; one state for a run of the same q, as the robot keeps
      its last), handed over with ``update(..., state=)``.
    """

    BLOCK = 128
    MARGIN = 1e-9  # relative: the vectorized norm may differ from the estimator's by ulps

    def __init__(self, est: ContactEstimator, robot: RobotModel):
        self.est, self.robot = est, robot
        th = est.thresholds
        self.below_on = th.on * (1.0 - self.MARGIN)  # surely not an onset
        self.below_off = th.off * (1.0 - self.MARGIN)  # surely no state needed
        self.none = verdict(robot, None)
        self._states: dict[int, BackboneState] = {}

    def chunk(self, q: np.ndarray, tau: np.ndarray, picked: list[int]) -> None:
        """The next chunk: q [rad] (n, nq), tared tau_ext [N m] (n, nv), picked indices."""
        self.q, self.tau, self._states = q, tau, {}
        norm = np.sqrt(np.einsum("ij,ij->i", tau, tau)).tolist()
        # q not finite: every sample to the estimator, which says what is wrong
        finite = bool(np.isfinite(q).all())
        self._quiet = [finite and x < self.below_on for x in norm]
        self._need = [k for k in picked if not norm[k] < self.below_off] if finite else []
        self._at = 0  # next index into _need not yet given a state

    def update(self, k: int) -> tuple[ContactEstimate | None, str, Verdict]:
        """(estimate, event, verdict) of sample k."""
        est = self.est
        if self._quiet[k] and not est.detector.active:
            return None, "", self.none
        state = self._states.pop(k, None)
        if state is None:
            state = self._block(k)
        e = est.update(self.q[k], self.tau[k], state=state)
        return e, est.last_event, verdict(self.robot, e) if e is not None else self.none

    def _block(self, k: int) -> BackboneState | None:
        """Sample k's state, with those of the next needing samples (a block)."""
        need, i = self._need, bisect.bisect_left(self._need, k, self._at)
        if i == len(need) or need[i] != k:
            return None
        ks = need[i:i + self.BLOCK]
        self._at = i + len(ks)
        qs = self.q[ks]
        bits = qs.view(np.int64)  # a still arm: the same q bits, one state (as the robot's)
        new = np.ones(len(ks), dtype=bool)
        new[1:] = (bits[1:] != bits[:-1]).any(axis=1)
        made = self.robot.states_for(qs[new])
        self._states = {j: made[r] for j, r in zip(ks, (np.cumsum(new) - 1).tolist(),
                                                   strict=True)}
        return self._states.pop(k)


class _Outputs:
    """The table and the recording of one analysis, written atomically."""

    def __init__(self, opts: AnalysisOptions, robot: RobotModel, name: str):
        self.opts, self.robot, self.name = opts, robot, name
        self.table: EstimateTable | None = None
        self.recording: LogRecording | None = None
        self.focus: tuple[int, int] | None = None
        self._atomic: list = []

    def __enter__(self) -> _Outputs:
        try:
            if self.opts.table is not None:
                tmp = self._enter(self.opts.table)
                self.table = EstimateTable(tmp, Path(self.opts.table).suffix == ".parquet")
            if self.opts.recording is not None:
                tmp = self._enter(self.opts.recording)
                self.recording = LogRecording(tmp, self.robot, self.opts.record_rate, self.name)
        except BaseException as exc:
            self.__exit__(type(exc), exc, None)
            raise
        return self

    def _enter(self, path) -> Path:
        a = atomic_output(path)
        self._atomic.append(a)
        return a.__enter__()

    def write(self, step: int, t: float, q, tau, e, event: str, v: Verdict) -> None:
        if self.table is not None:
            self.table.add(t, e, tau, event, v)
        if self.recording is not None:
            self.recording.log(step, t, q, tau, e, event, v)

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.table is not None:
            self.table.close()
        if self.recording is not None:
            self.recording.close(self.focus, discard=exc_type is not None)
        for a in self._atomic:
            a.__exit__(exc_type, exc, tb)
