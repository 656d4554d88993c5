"""Frame cost of the app's log replay: a log of the lwr7 obstacle run (MuJoCo, after a
still rest) replayed through the session, one view per sample.

Prints the load time of the log (read twice: tare, then the samples), and the median / p95
of Session.step per frame for: seeks (a fresh global estimate each), and sequential steps
with Tracking on, each with the landscape (heat map) on and off; plus how many frames
found a contact.

    .venv/bin/python -m benchmarks.log_replay
    .venv/bin/python -m benchmarks.log_replay --frames 300
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from app.analyze import AnalysisOptions, log_source
from app.analyze.write import write_csv
from app.live.logmode import load_timeline
from app.live.session import Session
from app.robots import resolve_robot
from app.sim import ObstacleScenario
from app.sim.observed import momentum_observer
from estimator import RobotModel

REST = 600  # samples of still rest before the run: the tare's window


def write_run(folder: Path, robot: RobotModel) -> Path:
    """The obstacle run after a still rest, with a joint-torque bias: a CSV log."""
    steps = ObstacleScenario("lwr7", observer=momentum_observer(robot)).run(2.2)
    t = np.array([s.t for s in steps])
    q = np.array([s.q for s in steps])
    tau = np.concatenate([np.zeros((REST, 7)), [s.tau_ext_observed for s in steps]])
    rng = np.random.default_rng(0)
    tau = tau + 0.3 + rng.normal(0.0, 0.01, tau.shape)
    dt = t[1] - t[0]
    return write_csv(folder / "run.csv", robot.joint_names, [(
        np.concatenate([np.arange(REST) * dt, t + REST * dt]),
        np.concatenate([np.repeat(q[:1], REST, axis=0), q]), None, tau)])


def frames(session: Session, indices, sequential: bool) -> tuple[np.ndarray, int]:
    """[s] Session.step time per frame, and the frames with an estimate."""
    times, found = [], 0
    session.step({"log_seek": int(indices[0])})
    for i in indices[1:]:
        t0 = time.perf_counter()
        v = session.step({"log_step": 1} if sequential else {"log_seek": int(i)}).view
        times.append(time.perf_counter() - t0)
        found += v.estimate is not None
    return np.array(times), found


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per case")
    args = ap.parse_args(argv)
    robot = RobotModel.from_mjcf(resolve_robot("lwr7"))
    with tempfile.TemporaryDirectory() as tmp:
        path = write_run(Path(tmp), robot)
        t0 = time.perf_counter()
        tl = load_timeline(log_source(path), AnalysisOptions(robot="lwr7"), robot)
        print(f"load: {len(tl)} samples in {time.perf_counter() - t0:.3f} s (tare: {tl.tare})")
    start = len(tl) - args.frames - 1  # the touch, at the end of the run
    rng = np.random.default_rng(0)
    for landscape in (False, True):
        for tracking, sequential in ((False, False), (True, True)):
            s = Session("lwr7", log=tl)
            s.apply({"landscape": landscape, "tracking": tracking})
            idx = (np.arange(start, len(tl)) if sequential
                   else rng.integers(REST, len(tl), args.frames + 1))
            dt, found = frames(s, idx, sequential)
            what = "steps, tracking" if sequential else "seeks, global "
            print(f"{what} landscape {'on ' if landscape else 'off'}: median "
                  f"{1e3 * np.median(dt):6.2f} ms, p95 {1e3 * np.percentile(dt, 95):6.2f} ms "
                  f"over {len(dt)} frames ({found} with a contact)")


if __name__ == "__main__":
    main()
