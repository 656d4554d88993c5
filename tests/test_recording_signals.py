"""Recordings that survive a crash, and SIGINT / SIGTERM at any moment (issue 25).

A writer killed with SIGKILL at random moments leaves a file that reads back (rerun SDK,
no footer) every step it had flushed, as a prefix of its steps; the flush interval is
0.1 s by default (the loss in seconds is benchmarks/recording_crash.py's figure: wall
clock). ``python -m app.recording`` and ``app --record`` signalled at random moments end
with 128 + N (or 0 once the app serves), never a traceback, with a file that verifies or,
before the first step, a line that says so and no file. "Any moment" starts at the
command's first instruction (the handlers' install): before it the interpreter is still
starting (site, the venv's import hooks: tens of ms) and Python's own handler is in place.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from app.recording.recorder import RunRecorder  # noqa: E402
from app.recording.stop import Stopped, StopRequest, install  # noqa: E402
from testsupport.recordings import steps_in  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RERUN_BIN = Path(sys.executable).with_name("rerun")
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
    with RunRecorder(sys.argv[1], robot, landscape_shape=(16, 32)) as rec:
        print("open", rec.flush_interval, flush=True)
        for i in range(100000):
            rec.log_step(i, q=q, tau_measured=tau, estimate=est.update(q, tau))
            print(i, rec.steps_flushed, flush=True)
            time.sleep(0.005)
""")


def test_the_default_flush_interval_is_a_tenth_of_a_second(tmp_path):
    from app.recording.recorder import RunRecorder as R

    assert R.__init__.__kwdefaults__["flush_interval"] == 0.1  # [s]: <= 0.2 s lost on a kill


@pytest.mark.slow
def test_kill9_at_random_moments_leaves_every_flushed_step(tmp_path):
    script = tmp_path / "writer.py"
    script.write_text(WRITER.format(repo=str(REPO),
                                    model=str(REPO / "assets/planar4/planar4.xml")))
    rng = np.random.default_rng(25)
    for n_lines in rng.integers(1, 120, size=4):  # kill after this many steps were printed
        path = tmp_path / "killed.rrd"
        path.unlink(missing_ok=True)
        proc = subprocess.Popen([sys.executable, str(script), str(path)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        flushed, seen = 0, 0
        try:
            for line in proc.stdout:
                word, value = line.split()
                if word == "open":
                    assert float(value) == 0.1
                    continue
                flushed, seen = int(value), seen + 1
                if seen >= n_lines:
                    break
            proc.kill()
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        got = steps_in(path)
        assert got == list(range(len(got))), "the steps read back are a prefix"
        assert len(got) >= flushed, f"killed after {seen} steps: {len(got)} < {flushed} flushed"


def test_stop_request_remembers_and_raises_only_where_told():
    stop = StopRequest()
    stop(signal.SIGTERM, None)  # outside interruptible(): remembered only
    assert stop and stop.name == "SIGTERM" and stop.exit_code == 128 + signal.SIGTERM
    with pytest.raises(Stopped):
        stop.check()
    fresh = StopRequest()
    with pytest.raises(Stopped), fresh.interruptible():
        fresh(signal.SIGINT, None)
    import pickle

    # A second signal while the first Stopped is being handled (cleanup, a worker
    # formatting its result) is remembered, not raised inside that handling.
    twice = StopRequest()
    with twice.interruptible():
        with pytest.raises(Stopped):
            twice(signal.SIGTERM, None)
        twice(signal.SIGINT, None)  # returns: remembered only
    assert twice.signum == signal.SIGINT
    assert pickle.loads(pickle.dumps(Stopped(signal.SIGINT))).signum == signal.SIGINT
    before = signal.getsignal(signal.SIGINT)
    installed = install()
    assert signal.getsignal(signal.SIGINT) is installed
    installed.restore()
    assert signal.getsignal(signal.SIGINT) is before


def test_a_recording_stopped_before_its_first_step_leaves_no_file(tmp_path):
    from app.recording.cli import record

    stop = StopRequest()
    stop(signal.SIGINT, None)
    path = tmp_path / "none.rrd"
    with pytest.raises(Stopped):
        record("planar", path, steps=3, progress=False, stop=stop)
    assert not path.exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_first_instruction(pid: int, timeout: float = 60.0) -> None:
    """Until the process catches SIGTERM (``app.recording.stop.install``, the command's
    first instruction; before it the interpreter is still starting: site, the venv's path
    hooks)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return
        caught = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:"))
                     .split()[1], 16)
        if caught & (1 << (signal.SIGTERM - 1)):
            return
        time.sleep(0.002)


def _signal_at(args: list[str], sig: int, delay: float, path: Path) -> tuple[int, str]:
    proc = subprocess.Popen(
        [sys.executable, *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_for_first_instruction(proc.pid)
    time.sleep(delay)
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"{signal.Signals(sig).name} at {delay:.2f} s was ignored: {out[-2000:]}")
    return proc.returncode, out


def _file_verifies(path: Path) -> bool:
    store = RrdReader(path).store()  # raises without the footer
    if RERUN_BIN.exists():
        done = subprocess.run([str(RERUN_BIN), "rrd", "verify", str(path)],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr[-2000:]
    return store is not None


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recording_command_signalled_at_random_moments(tmp_path, sig):
    rng = np.random.default_rng(int(sig))
    for delay in (0.0, *rng.uniform(0.05, 7.0, size=2)):  # [s] after the first instruction
        path = tmp_path / "run.rrd"
        path.unlink(missing_ok=True)
        rc, out = _signal_at(["-m", "app.recording", "sweep", "--steps", "3000", "--out",
                              str(path), "--quiet"], sig, float(delay), path)
        assert rc == 128 + sig and "Traceback" not in out, (delay, out[-2000:])
        if path.exists():
            assert "is complete" in out, out
            assert _file_verifies(path)
        else:
            assert "no file written" in out, out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_app_record_signalled_at_random_moments(tmp_path, sig):
    rng = np.random.default_rng(100 + int(sig))
    for delay in (0.0, *rng.uniform(0.05, 6.0, size=1)):  # [s] after the first instruction
        path = tmp_path / "app.rrd"
        path.unlink(missing_ok=True)
        rc, out = _signal_at(["-m", "app", "--port", str(_free_port()), "--record", str(path)],
                             sig, float(delay), path)
        assert "Traceback" not in out, (delay, out[-2000:])
        if "while starting" in out:
            assert rc == 128 + sig and not path.exists(), (delay, out[-2000:])
        else:
            assert rc == 0 and "torque-contact: stopped" in out, (delay, out[-2000:])
            assert _file_verifies(path)


def test_recorder_closes_and_compacts_to_the_same_rows(tmp_path, monkeypatch):
    """compact() (what close() does to a recording open longer than COMPACT_AFTER) merges
    the chunks of frequent flushes: a smaller file, the same rows, no temporary file."""
    from app.recording import recorder as module

    monkeypatch.setattr(module, "COMPACT_AFTER", float("inf"))  # close() leaves it as written
    from estimator import ContactEstimator, RobotModel

    robot = RobotModel.from_mjcf(REPO / "assets" / "planar4" / "planar4.xml")
    est = ContactEstimator(robot)
    q, tau = np.array([0.5, -0.7, 0.9, -0.6]), np.array([3.0, 2.0, 1.0, 0.5])
    path = tmp_path / "c.rrd"
    with RunRecorder(path, robot, landscape_shape=(16, 32), flush_interval=0.0) as rec:
        for i in range(30):
            rec.log_step(i, q=q, tau_measured=tau, estimate=est.update(q, tau))
    before = path.read_bytes()
    copy = tmp_path / "copy.rrd"
    copy.write_bytes(before)
    if not module.compact(copy):
        pytest.skip("no rerun command in this environment")
    assert copy.stat().st_size < len(before)  # 30 flushes of ~40 entities merged
    assert steps_in(copy) == steps_in(path) == list(range(30))
    assert not list(tmp_path.glob(".*"))  # no temporary file left
