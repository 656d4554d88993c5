"""The command lines under the hand of a careless user: addresses that are not on this
machine, a second Ctrl-C while the app shuts down, recordings stopped by SIGINT / SIGTERM.
Real subprocesses; nothing is sent to any address but loopback (an address that is not on
this machine is refused by a local bind, EADDRNOTAVAIL)."""

import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from conftest import REPO
from testsupport.raw_client import free_port

RERUN = Path(sys.executable).with_name("rerun")
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _default_sigint():
    # A shell's background job inherits SIGINT ignored; restore it as under Ctrl-C.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(*args) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ENV,
        preexec_fn=_default_sigint,
    )
    proc.lines = queue.Queue()  # a reader thread: waiting for a line never blocks a test

    def read():
        for line in proc.stdout:
            proc.lines.put(line)
        proc.lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    return proc


def _read_until(proc: subprocess.Popen, marker: str, timeout: float = 60.0) -> list[str]:
    """Lines of ``proc``'s output up to the first that holds ``marker``."""
    lines, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            line = proc.lines.get(timeout=max(end - time.monotonic(), 0.01))
        except queue.Empty:
            break
        if line is None:
            break
        lines.append(line)
        if marker in line:
            return lines
    raise AssertionError(f"{marker!r} never came: {''.join(lines)[-2000:]}")


def _finish(proc: subprocess.Popen, timeout: float = 30.0) -> str:
    """Wait for ``proc`` to end (killed past ``timeout``); the rest of its output."""
    try:
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    out = []
    while (line := proc.lines.get(timeout=10)) is not None:
        out.append(line)
    return "".join(out)


def _verified(path: Path) -> None:
    """The file is complete: ``rerun rrd verify`` and the reader that needs its footer."""
    from rerun.chunk import RrdReader

    r = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    RrdReader(path).store()  # raises without the footer


# ---------------------------------------------------------------------------- --host
def test_a_host_not_on_this_machine_fails_at_once_with_exit_code_2():
    r = subprocess.run([sys.executable, "-m", "app", "--host", "10.255.255.1"], cwd=REPO,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "10.255.255.1 is not an address of this machine" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("host", ["", "  ", "no-such-host.invalid"])
def test_an_empty_or_unknown_host_is_refused(host):
    r = subprocess.run([sys.executable, "-m", "app", "--host", host], cwd=REPO,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "--host" in r.stderr and "Traceback" not in r.stderr
    assert ("expected an address" if not host.strip() else "not an address") in r.stderr


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _ipv6_loopback(), reason="no IPv6 loopback on this machine")
def test_ipv6_loopback_prints_a_url_a_browser_opens():
    port = free_port()
    proc = _start("app", "--host", "::1", "--port", str(port))
    try:
        line = _read_until(proc, "open http")[-1]
        assert f"open http://[::1]:{port}" in line and "presenter" not in line
        with urllib.request.urlopen(f"http://[::1]:{port}/", timeout=10) as page:
            assert page.status == 200
        proc.send_signal(signal.SIGINT)
    finally:
        out = _finish(proc)
    assert proc.returncode == 0 and "Traceback" not in out


def _ip_addresses() -> list[str]:
    """This machine's non-loopback IPv4 addresses as `ip -4 -o addr show` lists them (an
    independent path from app.live.netaddr's ioctl), in interface order; [] without `ip`."""
    import shutil
    import subprocess

    if shutil.which("ip") is None:
        return []
    out = subprocess.run(["ip", "-4", "-o", "addr", "show"], capture_output=True, text=True,
                         timeout=10).stdout
    addrs = []
    for line in out.splitlines():
        addr = line.split()[3].split("/")[0]
        if not addr.startswith("127.") and addr not in addrs:
            addrs.append(addr)
    return addrs


def test_lan_addresses_are_the_kernels_non_loopback_ipv4_addresses():
    from app.live.netaddr import lan_addresses

    if not _ip_addresses():
        pytest.skip("no `ip` command or no non-loopback IPv4 address on this machine")
    assert lan_addresses() == _ip_addresses()


def test_every_interface_prints_openable_urls_and_starts_in_presenter_mode():
    port = free_port()
    proc = _start("app", "--host", "0.0.0.0", "--port", str(port))
    try:
        lines = _read_until(proc, "/control/")
        text = "".join(lines)
        assert f"open http://127.0.0.1:{port}" in text and "presenter mode" in text
        assert "--open-control" in text
        control = lines[-1].strip()
        assert control.startswith(f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}"
                                  "/control/")
        assert len(control.rsplit("/", 1)[1]) >= 20  # secrets.token_urlsafe(16): 22 characters
        # For other machines: the LAN addresses first (the kernel's, as `ip` lists them),
        # before the host name; printed only (the tests connect to loopback alone).
        others = [ln.split("from other machines: ", 1)[1].strip() for ln in lines
                  if "from other machines: " in ln]
        lan = _ip_addresses()
        if lan:
            assert others[: len(lan)] == [f"http://{a}:{port}" for a in lan], (others, lan)
        for url in (f"http://127.0.0.1:{port}/", control):  # loopback only
            with urllib.request.urlopen(url, timeout=10) as page:
                assert page.status == 200
        proc.send_signal(signal.SIGINT)
    finally:
        out = _finish(proc)
    assert proc.returncode == 0 and "Traceback" not in out


def test_open_control_and_per_client_turn_presenter_mode_off():
    from app.__main__ import parse_args

    assert parse_args(["--host", "0.0.0.0"]).control_key is not None
    assert parse_args(["--host", "0.0.0.0", "--open-control"]).control_key is None
    assert parse_args(["--host", "0.0.0.0", "--per-client"]).control_key is None
    assert parse_args([]).control_key is None
    assert parse_args(["--control-key", "abc_DEF-1"]).control_key == "abc_DEF-1"
    for bad in (["--control-key", "a/b"], ["--control-key", "k", "--per-client"],
                ["--control-key", "k", "--open-control"]):
        with pytest.raises(SystemExit) as exc:
            parse_args(bad)
        assert exc.value.code == 2


# ---------------------------------------------------------------------------- signals
def test_a_second_ctrl_c_during_shutdown_leaves_no_traceback(tmp_path):
    path = tmp_path / "twice.rrd"
    proc = _start("app", "--port", str(free_port()), "--record", str(path))
    try:
        _read_until(proc, "open http")
        proc.send_signal(signal.SIGINT)
        _read_until(proc, "stopping", timeout=20)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
    finally:
        out = _finish(proc)
    assert proc.returncode == 0, out
    assert "torque-contact: stopped" in out and "Traceback" not in out
    assert "KeyboardInterrupt" not in out
    _verified(path)


def test_the_app_records_a_complete_file_on_sigterm(tmp_path):
    path = tmp_path / "term.rrd"
    proc = _start("app", "--port", str(free_port()), "--record", str(path))
    try:
        _read_until(proc, "open http")
        proc.send_signal(signal.SIGTERM)
    finally:
        out = _finish(proc)
    assert proc.returncode == 0 and "Traceback" not in out, out
    _verified(path)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_app_record_ends_a_signalled_run_with_a_complete_file(sig, tmp_path):
    """``python -m app.recording``: a signal mid-run stops it after the current step; the file
    has its footer and holds every step up to there."""
    from rerun.chunk import RrdReader

    path = tmp_path / "run.rrd"
    proc = _start("app.recording", "sweep", "--steps", "3000", "--out", str(path), "--quiet")
    try:
        end = time.monotonic() + 120
        while not (path.exists() and path.stat().st_size > 200_000) and time.monotonic() < end:
            time.sleep(0.1)  # the recorder flushes once a second: some steps are written
        assert proc.poll() is None, "the run ended before it was signalled"
        proc.send_signal(sig)
    finally:
        out = _finish(proc, timeout=60)
    assert proc.returncode == 128 + sig, out
    assert signal.Signals(sig).name in out and "is complete" in out and "Traceback" not in out
    _verified(path)
    steps = {
        c.entity_path for c in RrdReader(path).stream()
    }
    assert "/plots/torque/measured" in steps
