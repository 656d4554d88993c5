"""Record a contact-estimation run to a Rerun file: ``python -m app.recording SCENARIO``.

Scenarios (each step: ``ContactEstimator.update`` on the measured torques, then
:meth:`app.recording.RunRecorder.log_step` with the landscape, the truth and the event):

* ``slide``: the lwr7 arm of :class:`app.sim.ObstacleScenario` (1 kHz control) pushes into a
  post twice and slides along it. The estimator runs on the momentum observer's tau_ext at
  every ``--every``-th control step (default 30: 33 Hz, the paper's rate), and each of those
  steps is recorded; the steps in between are simulated but neither estimated nor recorded.
* ``sweep``: the lwr7 arm at a fixed pose; a 20 N radial contact moves from the base
  (s = 0) to the flange (s = 1) while its direction turns 1.5 times about the link.
  Torques from MuJoCo (:class:`app.sim.StaticSim`) plus noise.
* ``planar``: the planar4 arm swaying slowly; a 15 N in-plane contact sweeps each link in
  turn, base to tip, pushing from alternate sides. Torques from MuJoCo plus noise.
* ``two``: the lwr7 arm at a fixed pose, two pushes: a 20 N push on link5 holds throughout;
  a second of 15 N arrives on link7 after a quarter of the run, slides along it while its
  direction turns, and leaves for the last quarter. Torques: the two forces' mj_applyFT
  torques summed, plus noise; the estimator runs with ``max_contacts=2`` and the
  recording holds both contacts and the (s1, s2) pair landscape.

Noise (``--snr-db``): white, with one sigma for the whole run, ``sigma = rms / 10^(dB/20)``
where rms is taken over the run's noise-free contact torques (as ``add_noise`` does for a
single vector, MATLAB's awgn 'measured'); the estimator is told that sigma.

SIGINT (Ctrl-C) and SIGTERM at any moment (:mod:`app.recording.stop`, installed as the
command's first instruction): while recording, the run ends after the current step and the
file is closed with its footer (``rerun rrd verify`` accepts it), holding every step so far;
before the first step, the command says so in one line and leaves no file. Either way the
exit code is 128 + the signal's number. A kill -9 (or a crash) leaves a file without its
footer that reads back every step but those of the last ``flush_interval`` (0.1 s).

Exit codes: 0 recorded; 2 bad input (arguments, an output path that cannot be written);
128 + N stopped by signal N.
"""

from __future__ import annotations

import argparse
import math
import sys
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from app.argtypes import int_in
from app.recording.recorder import RunRecorder
from app.recording.stop import Stopped, StopRequest, install
from app.robots import REPO_ROOT, resolve_robot
from app.sim import ObstacleScenario, Post, StaticSim, add_noise
from app.sim.observed import momentum_observer
from app.truth import Truth, from_world, radial_contact
from estimator import ContactEstimator, RobotModel

SCENARIOS = ("slide", "sweep", "planar", "two")
DEFAULT_SNR_DB = {"slide": None, "sweep": 20.0, "planar": 20.0, "two": 60.0}
"""[dB] Noise added when --snr-db is not given (None: none; the slide's observer adds its own
lag error)."""
DEFAULT_STEPS = {"slide": None, "sweep": 200, "planar": 200, "two": 120}
"""Recorded steps when --steps is not given (slide: the whole run, about 300 steps)."""
OBSERVER_NOISE_STD = 0.02
"""[N m] Noise level the slide's estimator assumes without added noise: the observer's
residual in free motion is ~0.005 N m (median), a few 0.01 N m while it settles."""
SWEEP_Q = (0.4, 0.7, 0.3, -1.1, 0.5, 0.9, 0.2)
"""[rad] The lwr7 pose of the sweep: every link away from the joint axes."""
PLANAR_Q = (0.5, -0.7, 0.9, -0.6)
"""[rad] The planar4 pose the planar scenario sways about."""
TWO_Q = (0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1)
"""[rad] The lwr7 pose of the two-push scenario (the app's home pose: a pair on link5 and
link7 is located there)."""


@dataclass(frozen=True)
class Sample:
    """One step to estimate and record."""

    q: np.ndarray  # [rad] (nq,)
    tau_clean: np.ndarray  # [N m] (nv,) noise-free external torques
    truth: Truth | None
    sim_time: float | None = None  # [s]
    tau_measured: np.ndarray | None = None  # [N m] (nv,) if the source gives one (observer)
    second: Truth | None = None  # a second true contact (the two-push scenario)


def _sigma(taus: list[np.ndarray], snr_db: float | None) -> float:
    """[N m] One noise sigma for a run: rms over its nonzero torques / 10^(dB/20)."""
    if snr_db is None or math.isinf(snr_db):
        return 0.0
    live = [t for t in taus if np.any(t)]
    if not live:
        return 0.0
    rms = float(np.sqrt(np.mean(np.square(np.concatenate(live)))))
    return rms / 10.0 ** (snr_db / 20.0)


def _radial(robot: RobotModel, sim: StaticSim, q, s: float, phi: float, f: float) -> Sample:
    """A radial force f [N] at backbone coordinate s, direction phi (app.truth's builder)."""
    k, t = robot.locate(s)
    truth = radial_contact(sim, robot, q, int(k), float(t), phi, f)
    return Sample(q=q, tau_clean=truth.tau, truth=truth)


def slide_samples(
    every: int, steps: int | None, progress: bool
) -> tuple[RobotModel, list[Sample], Post]:
    """The ObstacleScenario run, every ``every``-th control step, and its post."""
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    scenario = ObstacleScenario("lwr7", observer=momentum_observer(robot))
    out = []
    for st in scenario.run(progress=progress)[::every]:
        truth = None
        if st.in_contact:
            truth = from_world(robot, st.q, st.contact_body, st.contact_point,
                               st.contact_force)
        out.append(Sample(q=st.q, tau_clean=st.tau_ext_true, truth=truth, sim_time=st.t,
                          tau_measured=st.tau_ext_observed))
    return robot, out[:steps], scenario.post


def sweep_samples(steps: int) -> tuple[RobotModel, list[Sample]]:
    """lwr7 at SWEEP_Q, a 20 N contact from s = 0 to s = 1, turning 1.5 times."""
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    sim = StaticSim("lwr7")
    q = np.array(SWEEP_Q)
    out = []
    for i, s in enumerate(np.linspace(0.0, 1.0, steps)):
        phi = float(np.angle(np.exp(1j * (-np.pi + 3.0 * np.pi * i / max(steps - 1, 1)))))
        out.append(_radial(robot, sim, q, float(s), phi, 20.0))
    return robot, out


def planar_samples(steps: int) -> tuple[RobotModel, list[Sample]]:
    """planar4 swaying about PLANAR_Q; a 15 N contact sweeps each link, sides alternating."""
    robot = RobotModel.from_mjcf(resolve_robot("planar4"))
    sim = StaticSim("planar4")
    nseg = len(robot.segments)
    per = max(-(-steps // nseg), 1)  # ceil: every link gets its share, the total is cut to steps
    q0 = np.array(PLANAR_Q)
    out = []
    for k, seg in enumerate(robot.segments):
        margin = 0.02 * (seg.s_end - seg.s_start)
        for j, s in enumerate(np.linspace(seg.s_start + margin, seg.s_end - margin, per)):
            i = k * per + j
            q = q0 + 0.25 * np.sin(2.0 * np.pi * i / (nseg * per) + np.arange(robot.nq))
            phi = 0.0 if k % 2 == 0 else np.pi
            out.append(_radial(robot, sim, q, float(s), float(phi), 15.0))
    return robot, out[:steps]


def two_samples(steps: int) -> tuple[RobotModel, list[Sample]]:
    """lwr7 at TWO_Q: 20 N on link5 throughout; 15 N on link7 in the middle half, sliding
    from 10 % to 90 % of the link while its direction turns half a turn."""
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    sim = StaticSim("lwr7")
    q = np.array(TWO_Q)
    ka, kb = 4, 6
    La, Lb = robot.segments[ka].length, robot.segments[kb].length
    first = radial_contact(sim, robot, q, ka, 0.5 * La, 0.6, 20.0)
    on, off = steps // 4, steps - steps // 4
    out = []
    for i in range(steps):
        second = None
        if on <= i < off:
            x = (i - on) / max(off - on - 1, 1)
            second = radial_contact(sim, robot, q, kb, (0.1 + 0.8 * x) * Lb,
                                    1.0 + np.pi * x, 15.0)
        tau = first.tau + (second.tau if second is not None else 0.0)
        out.append(Sample(q=q, tau_clean=tau, truth=first, second=second))
    return robot, out


def record(
    scenario: str,
    out: Path,
    *,
    seed: int = 0,
    snr_db: float | None = None,
    steps: int | None = None,
    every: int = 30,
    landscape_shape: tuple[int, int] = (64, 128),
    progress: bool = True,
    stop: StopRequest | None = None,
) -> dict:
    """Simulate, estimate and record one scenario; returns a summary (steps recorded, sigma,
    file). A set ``stop`` ends the run after the current step (the file is complete); a
    signal before the first step raises :class:`~app.recording.stop.Stopped` and leaves no
    file."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario: expected one of {SCENARIOS}, got {scenario!r}")
    if steps is not None and steps < 1:
        raise ValueError(f"steps: expected >= 1, got {steps}")
    if every < 1:
        raise ValueError(f"every: expected >= 1, got {every}")
    n = steps if steps is not None else DEFAULT_STEPS[scenario]
    with stop.interruptible() if stop is not None else nullcontext():
        robot, samples, post = _samples(scenario, n, every, progress)
    sigma = _sigma([smp.tau_clean for smp in samples], snr_db)
    rng = np.random.default_rng(seed)
    noise_std = math.hypot(sigma, OBSERVER_NOISE_STD) if scenario == "slide" else sigma
    two = scenario == "two"
    estimator = ContactEstimator(robot, noise_std=noise_std, keep_samples=True,
                                 max_contacts=2 if two else 1)
    name = f"{scenario} ({robot.name}, {'no added noise' if sigma == 0 else f'{snr_db:g} dB'})"
    stop = stop if stop is not None else StopRequest()  # a request that never comes
    stop.check()
    done = 0
    with RunRecorder(out, robot, recording_name=name, landscape_shape=landscape_shape) as rec:
        if post is not None:
            rec.log_obstacle("post", center=post.pos, radius=post.radius, length=post.height)
        rec.log_event(
            f"{scenario}: {robot.name}, {len(samples)} steps, noise sigma {sigma:.4g} N m, "
            f"seed {seed}"
        )
        for i, smp in enumerate(tqdm(samples, desc=f"recording {scenario}", unit="step",
                                     disable=not progress)):
            tau = smp.tau_measured if smp.tau_measured is not None else smp.tau_clean
            if sigma > 0:
                tau, _ = add_noise(tau, sigma=sigma, rng=rng)
            est = estimator.update(smp.q, tau)
            rec.log_step(i, q=smp.q, tau_measured=tau, estimate=est, sim_time=smp.sim_time,
                         truth=smp.truth, event=estimator.last_event,
                         second_truth=smp.second, pair_landscape=two)
            done = i + 1
            if stop:
                break
    if done == 0:  # a signal before the first step: no file
        Path(out).unlink(missing_ok=True)
        stop.check()
    return {"file": Path(out), "steps": done, "sigma": sigma}


def _samples(scenario: str, n: int | None, every: int, progress: bool):
    """(robot, samples, post or None) of a scenario."""
    if scenario == "slide":
        return slide_samples(every, n, progress)
    if scenario == "sweep":
        return (*sweep_samples(n), None)
    if scenario == "planar":
        return (*planar_samples(n), None)
    return (*two_samples(n), None)


def _snr(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number of dB or 'inf', got {text!r}"
        ) from None
    if math.isnan(value):
        raise argparse.ArgumentTypeError("expected a number of dB or 'inf', got nan")
    return value


_positive = int_in(1)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m app.recording",
        description="Simulate a contact scenario, run the contact estimator on it and write "
        "a Rerun recording (open it with: .venv/bin/rerun FILE.rrd).",
    )
    p.add_argument(
        "scenario", choices=SCENARIOS,
        help="slide: lwr7 pushing into a post and sliding along it (momentum observer); "
        "sweep: lwr7 at a fixed pose, a contact moved from base to flange; "
        "planar: planar4 arm, a contact sweeping each link; two: lwr7, a push on link5 "
        "held and a second sliding along link7 (two-contact estimator)",
    )
    p.add_argument("--out", type=Path, default=None,
                   help="the .rrd file to write (default: recordings/SCENARIO.rrd)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise generator (default 0)")
    p.add_argument(
        "--snr-db", type=_snr, default=None,
        help="noise: signal-to-noise ratio in dB over the run's contact torques "
        "(sigma = rms / 10^(dB/20)); 'inf' for none (default: 20 for sweep and planar, "
        "60 for two, none for slide)",
    )
    p.add_argument(
        "--steps", type=_positive, default=None,
        help="number of recorded steps (default: sweep and planar 200, two 120; slide the "
        "whole run, about 300 at --every 30)",
    )
    p.add_argument(
        "--every", type=_positive, default=30,
        help="slide only: estimate and record every N-th 1 kHz control step (default 30, "
        "33 Hz)",
    )
    p.add_argument(
        "--landscape", type=_positive, nargs=2, default=(64, 128), metavar=("N_PHI", "N_S"),
        help="size of the recorded cost image (default 64 128: 16 kB a step before "
        "compression)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """The command line (installs its own signal handlers; :func:`run` takes installed ones)."""
    stop = install()
    try:
        return run(stop, argv)
    finally:
        stop.restore()


def run(stop: StopRequest, argv: list[str] | None = None) -> int:
    """The command line with ``stop`` already handling SIGINT and SIGTERM."""
    try:
        stop.check()  # a signal during the imports
        args = parser().parse_args(argv)
    except Stopped:
        print(f"{stop.name}: stopped before recording: no file written", file=sys.stderr)
        return stop.exit_code
    out = args.out or REPO_ROOT / "recordings" / f"{args.scenario}.rrd"
    snr = args.snr_db if args.snr_db is not None else DEFAULT_SNR_DB[args.scenario]
    if out.is_dir() or (out.parent.exists() and not out.parent.is_dir()):
        print(f"python -m app.recording: --out {out}: expected a .rrd file path, it is "
              f"{'a folder' if out.is_dir() else 'under a file'}", file=sys.stderr)
        return 2
    try:
        summary = record(
            args.scenario, out, seed=args.seed, snr_db=snr, steps=args.steps, every=args.every,
            landscape_shape=tuple(args.landscape), progress=not args.quiet, stop=stop,
        )
    except Stopped:
        print(f"{stop.name}: stopped before the first step: no file written", file=sys.stderr)
        return stop.exit_code
    except OSError as exc:
        print(f"python -m app.recording: --out {out}: cannot write it: {exc}", file=sys.stderr)
        return 2
    if stop:
        print(f"{stop.name}: stopped after {summary['steps']} steps; {summary['file']} is "
              "complete", file=sys.stderr)
        return stop.exit_code
    size = summary["file"].stat().st_size
    print(f"wrote {summary['file']} ({summary['steps']} steps, noise sigma "
          f"{summary['sigma']:.4g} N m, {size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
