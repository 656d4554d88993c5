"""Recordings that survive a crash, and signals at any moment (issue 25).

``python -m benchmarks.recording_crash [--kills 20] [--signals 8] [--seed 0]``

1. kill -9 at random moments: a writer logs planar4 steps through :class:`RunRecorder`
   (default flush interval) and prints each step's time after ``log_step`` returns; it is
   killed at a random moment 0-2 s into its run. The file is read back with the rerun SDK
   (``RrdReader.stream``, no footer needed). Figures: files that read back, steps present as
   a prefix, and the *loss*: how long before the kill the earliest missing step was logged
   (median, p95, max [s]; the target is <= 0.2 s).
2. SIGINT / SIGTERM at random moments 0-8 s after start of ``python -m app.recording sweep``
   and ``python -m app --record``: counts of tracebacks, signals ignored (still running 60 s
   later), files that verify (``rerun rrd verify``), runs that ended before their first step
   with no file, and exit codes.

Wall-clock figures: run it on an idle machine for the loss numbers.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from testsupport.recordings import steps_in

REPO = Path(__file__).resolve().parents[1]
RERUN = Path(sys.executable).with_name("rerun")
WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, {repo!r})
    from app.recording import RunRecorder
    from estimator import ContactEstimator, RobotModel
    robot = RobotModel.from_mjcf({model!r})
    est = ContactEstimator(robot)
    q = np.array([0.5, -0.7, 0.9, -0.6])
    tau = np.array([3.0, 2.0, 1.0, 0.5])
    print("ready", time.monotonic(), flush=True)
    with RunRecorder(sys.argv[1], robot, landscape_shape=(16, 32)) as rec:
        for i in range(100000):
            rec.log_step(i, q=q, tau_measured=tau, estimate=est.update(q, tau))
            print(i, time.monotonic(), flush=True)
            time.sleep(0.005)
""")


def kill_once(tmp: Path, delay: float) -> tuple[bool, bool, float, int]:
    """(read back, steps a prefix, loss [s], steps logged) of one kill -9 ``delay`` s after
    the first step."""
    script = tmp / "writer.py"
    script.write_text(WRITER.format(repo=str(REPO), model=str(REPO / "assets/planar4/planar4.xml")))
    path = tmp / "killed.rrd"
    path.unlink(missing_ok=True)
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    logged: dict[int, float] = {}
    t_kill = None
    for line in proc.stdout:
        word, t = line.split()
        if word != "ready":
            logged[int(word)] = float(t)
            if t_kill is None:
                t_kill = float(t) + delay
        if t_kill is not None and time.monotonic() >= t_kill:
            break
    proc.kill()
    t_kill = time.monotonic()
    rest = proc.stdout.read()  # steps printed before the kill landed
    for line in rest.splitlines():
        if line and line.split()[0] != "ready":
            logged[int(line.split()[0])] = float(line.split()[1])
    proc.wait()
    try:
        got = steps_in(path)
    except Exception:  # a file that does not read back
        return False, False, float("inf"), len(logged)
    prefix = got == list(range(len(got)))
    missing = [t for i, t in logged.items() if i not in set(got)]
    loss = t_kill - min(missing) if missing else 0.0
    return True, prefix, loss, len(logged)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def signal_once(cmd: str, sig: int, delay: float, tmp: Path) -> str:
    """What one signal ``delay`` s after start did: "verified", "no file", "traceback",
    "ignored", "bad file" or "rc N"."""
    path = tmp / "sig.rrd"
    path.unlink(missing_ok=True)
    args = (["-m", "app.recording", "sweep", "--steps", "3000", "--out", str(path), "--quiet"]
            if cmd == "recording" else
            ["-m", "app", "--port", str(_free_port()), "--record", str(path)])
    proc = subprocess.Popen([sys.executable, *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(delay)
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return "ignored"
    if "Traceback" in out:
        return "traceback"
    ok_rc = (128 + sig,) if cmd == "recording" else (0, 128 + sig)
    if proc.returncode not in ok_rc:
        return f"rc {proc.returncode}"
    if not path.exists():
        return "no file"
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True)
    return "verified" if verify.returncode == 0 else "bad file"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=20)
    p.add_argument("--signals", type=int, default=8, help="per command and signal")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        res = [kill_once(tmp, float(rng.uniform(0.0, 2.0))) for _ in range(args.kills)]
        read = sum(r[0] for r in res)
        prefix = sum(r[1] for r in res)
        loss = np.array([r[2] for r in res if r[0]])
        print(f"kill -9 at {args.kills} random moments 0-2 s after the first step "
              f"(seed {args.seed}): {read}/{args.kills} files read back, {prefix} hold a "
              f"prefix of the steps; loss [s] median {np.median(loss):.3f}, p95 "
              f"{np.percentile(loss, 95):.3f}, max {loss.max():.3f} (target <= 0.2); steps "
              f"logged per run median {int(np.median([r[3] for r in res]))}")
        for cmd in ("recording", "app"):
            for sig in (signal.SIGINT, signal.SIGTERM):
                outcomes = [signal_once(cmd, sig, float(rng.uniform(0.0, 8.0)), tmp)
                            for _ in range(args.signals)]
                counts = {k: outcomes.count(k) for k in sorted(set(outcomes))}
                print(f"{'python -m app.recording' if cmd == 'recording' else 'app --record'}"
                      f" {signal.Signals(sig).name} at {args.signals} random moments 0-8 s: "
                      f"{counts}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(main())
