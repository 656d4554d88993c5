"""Load test of the browser app: 10 clients drag the contact at once.

Starts ``python -m app`` as a subprocess on a free loopback port and connects raw
websocket clients that speak viser's protocol (msgpack messages; the server's frames are
zstd-compressed msgpack plus binary buffers) instead of browsers: each sends a camera
message (viser counts a client as connected only then), then drags the contact handle
along a small circle at ``--rate`` Hz (``TransformControlsDragStart/Update`` messages, as
the browser's gizmo sends them) and counts the updates of the "Update #" readout it
receives. Reported per client: updates per second seen, messages and bytes received, and
every error or traceback the server printed. Bounded in time (``--duration``, default
60 s, split between the modes run).

    .venv/bin/python -m benchmarks.app_load                    # shared, then per-client
    .venv/bin/python -m benchmarks.app_load --mode per-client --duration 20

Loopback only: the server listens on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from testsupport.raw_client import RawClient, free_port

REPO = Path(__file__).resolve().parents[1]


async def _drive(client: RawClient, index: int, duration: float, rate: float) -> None:
    await client.connect()
    ok = await client.wait_for(
        lambda: (
            client.replay_done
            and "Update #" in client.labels
            and "/contact_handle" in client.owners
        ),
        timeout=20.0,
    )
    if not ok:
        raise RuntimeError(f"client {index}: the app's panel never arrived")
    base = np.array(client.positions.get("/contact_handle", (0.3, 0.0, 0.7)))
    start = time.perf_counter()
    end = start + duration
    client.update_times.clear()
    client.update_ids.clear()
    k = 0
    await client.drag(base, "start")
    while time.perf_counter() < end:
        a = 2 * math.pi * (k / (rate * 2.0) + index / 10)  # one circle per 2 s
        await client.drag(base + 0.06 * np.array([math.cos(a), math.sin(a), 0.3 * math.sin(2 * a)]))
        k += 1
        await client.pump(min(end, start + k / rate))
    await client.drag(base, "end")
    await client.pump(time.perf_counter() + 0.3)


def _start_server(port: int, per_client: bool, log_path: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "app", "--port", str(port), "--host", "127.0.0.1"]
    if per_client:
        cmd.append("--per-client")
    log = open(log_path, "w")  # noqa: SIM115 (closed with the process)
    proc = subprocess.Popen(
        cmd,
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    end = time.time() + 60
    while time.time() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited: {log_path.read_text()}")
        if "open http://" in log_path.read_text():
            return proc
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not start within 60 s")


def _server_errors(text: str) -> list[str]:
    lines = text.splitlines()
    return [
        ln for ln in lines if re.search(r"Traceback|Error|Exception", ln) and "0 error" not in ln
    ]


def run_mode(per_client: bool, clients: int, duration: float, rate: float) -> dict:
    port = free_port()
    log_path = Path(tempfile.mkstemp(prefix="app_load_", suffix=".log")[1])
    proc = _start_server(port, per_client, log_path)
    url = f"http://127.0.0.1:{port}"
    raws = [RawClient(url) for _ in range(clients)]
    failures: list[str] = []
    try:

        async def all_clients():
            results = await asyncio.gather(
                *(_drive(c, i, duration, rate) for i, c in enumerate(raws)), return_exceptions=True
            )
            for i, r in enumerate(results):
                if isinstance(r, BaseException):
                    failures.append(f"client {i}: {r!r}")
            await asyncio.gather(*(c.close() for c in raws), return_exceptions=True)

        asyncio.run(all_clients())
    finally:
        proc.send_signal(2)  # Ctrl-C: the app shuts down cleanly
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            failures.append("server did not stop within 15 s of Ctrl-C")
    text = log_path.read_text()
    rates = [len(c.update_times) / duration for c in raws]
    # Updates the server made for what each client saw (its "Update #" went up by this):
    # more than the client saw when viser merged several into one ~60 Hz frame.
    made = [
        (c.update_ids[-1] - c.update_ids[0]) / duration if len(c.update_ids) > 1 else 0.0
        for c in raws
    ]
    return dict(
        mode="per-client" if per_client else "shared",
        clients=clients,
        duration=duration,
        drag_rate=rate,
        rates=rates,
        made=made,
        messages=[c.messages for c in raws],
        bytes=[c.bytes for c in raws],
        failures=failures,
        server_errors=_server_errors(text),
        exit_code=proc.returncode,
        stopped_cleanly="torque-contact: stopped" in text,
    )


def report(r: dict) -> None:
    print(
        f"\n== {r['mode']} session: {r['clients']} raw websocket clients dragging at "
        f"{r['drag_rate']:g} Hz for {r['duration']:.0f} s =="
    )
    for i, (rate, made, msgs, b) in enumerate(
        zip(r["rates"], r["made"], r["messages"], r["bytes"], strict=True)
    ):
        print(
            f"  client {i}: {rate:6.1f} updates/s seen (server made {made:6.1f}/s for it), "
            f"{msgs / r['duration']:6.0f} msg/s, {b / r['duration'] / 1e3:6.1f} kB/s"
        )
    rates = np.array(r["rates"])
    print(
        f"  updates/s per client: min {rates.min():.1f}, median {np.median(rates):.1f}, "
        f"max {rates.max():.1f}"
    )
    print(
        f"  server errors: {len(r['server_errors'])}"
        + "".join(f"\n    {e}" for e in r["server_errors"][:10])
    )
    print(f"  client failures: {len(r['failures'])}" + "".join(f"\n    {e}" for e in r["failures"]))
    print(f"  server exit code {r['exit_code']}, clean shutdown: {r['stopped_cleanly']}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument(
        "--duration",
        type=float,
        default=60.0,
        help="total seconds of dragging, split between the modes run",
    )
    p.add_argument("--clients", type=int, default=10, help="clients dragging at once")
    p.add_argument("--rate", type=float, default=30.0, help="drag events per second per client")
    p.add_argument(
        "--mode",
        choices=("shared", "per-client", "both"),
        default="both",
        help="shared session, one session per client, or both in turn",
    )
    args = p.parse_args(argv)
    modes = {"shared": [False], "per-client": [True], "both": [False, True]}[args.mode]
    per = args.duration / len(modes)
    bad = False
    for per_client in modes:
        r = run_mode(per_client, args.clients, per, args.rate)
        report(r)
        bad |= bool(r["server_errors"] or r["failures"] or not r["stopped_cleanly"])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
