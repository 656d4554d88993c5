"""The server's memory under hostile traffic: ``python -m app`` started as its own process on
a free loopback port (presenter mode: every raw client here is a viewer, as a stranger on
the network would be), its resident memory read from /proc/PID/status.

Before the cap (viser's own 50 MB limit), eight 49 MB messages at once took the server from
about 216 to 2,380 MB, and it stayed there."""

from __future__ import annotations

import asyncio
import os
import re
import signal
import subprocess
import sys
import time

import msgspec
import pytest
import websockets

from app.live.guard import MAX_MESSAGE
from conftest import REPO
from testsupport.raw_client import RawClient, free_port

KEY = "memory-test-key_0123456789"
BIG = 49 * 1024 * 1024  # [bytes] one message, just under viser's 50 MB
RSS_BOUND = 64.0
"""[MB] What the server's RSS may grow by over the whole attack. A message over the cap is
closed at its frame header (nothing buffered); the flood's messages are at most 4 KiB and
websockets holds at most 16 a connection before it stops reading (its max_queue); what
stays is the log lines' and the loop's transient allocations (measured: a few MB). Before
the cap the big messages alone added about 2,160 MB."""


def rss_mb(pid: int) -> float:
    """[MB] Resident set size of a process (VmRSS in /proc/PID/status, kB)."""
    text = open(f"/proc/{pid}/status").read()
    return int(re.search(r"VmRSS:\s+(\d+) kB", text).group(1)) / 1024


def _start(port: int, log_path) -> subprocess.Popen:
    log = open(log_path, "w")  # noqa: SIM115 (closed with the process)
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "--port", str(port), "--host", "127.0.0.1",
         "--control-key", KEY],
        cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"},
    )
    end = time.time() + 120
    while time.time() < end:
        if proc.poll() is not None:
            raise AssertionError(f"the server exited: {log_path.read_text()}")
        if "open http://" in log_path.read_text():
            return proc
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("the server did not start within 120 s")


async def _panel(url: str) -> RawClient:
    c = RawClient(url)
    await c.connect()
    ok = await c.wait_for(lambda: c.replay_done and "|F| (N)" in c.labels, timeout=60)
    assert ok, "the panel never arrived"
    return c


async def _one_big_message(url: str) -> int | None:
    """Connect, send one 49 MB message, return the close code the server sent."""
    c = RawClient(url)
    await c.connect()
    huge = msgspec.msgpack.encode(
        {"type": "GuiUpdateMessage", "uuid": "x", "updates": {"value": "A" * BIG}}
    )
    try:
        await c.ws.send(huge)
    except websockets.ConnectionClosed:
        pass
    try:
        await asyncio.wait_for(c.ws.wait_closed(), timeout=30)
    except TimeoutError:
        await c.close()
        return None
    return c.ws.close_code


async def _flood(url: str, seconds: float, uuid: str) -> int:
    """As fast as the socket takes them: refused GUI updates of a real control (a viewer
    may not drive), refused unknown kinds padded to just under the cap, and camera
    messages (accepted, a viewer's own view). Returns the messages sent."""
    c = RawClient(url)
    await c.connect()
    pad = "p" * (MAX_MESSAGE - 200)
    kinds = [
        msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid,
                                "updates": {"value": 55.0}}),
        msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": pad,
                                "updates": {"value": 1.0}}),
        msgspec.msgpack.encode(dict(
            type="ViewerCameraMessage", wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, -1.0, 1.0),
            fov=1.0, near=0.01, far=100.0, image_height=720, image_width=1280,
            look_at=(0.0, 0.0, 0.5), up_direction=(0.0, 0.0, 1.0))),
    ]
    assert all(len(k) <= MAX_MESSAGE for k in kinds)
    sent = 0
    end = time.perf_counter() + seconds
    try:
        while time.perf_counter() < end:
            await c.ws.send(kinds[sent % len(kinds)])
            sent += 1
            if sent % 200 == 0:  # keep reading what the server sends (a client that does)
                await c.pump(time.perf_counter() + 0.001, once=True)
    finally:
        await c.close()
    return sent


@pytest.mark.slow
def test_big_messages_and_a_flood_leave_the_servers_memory_bounded(tmp_path):
    port = free_port()
    log_path = tmp_path / "server.log"
    proc = _start(port, log_path)
    url = f"http://127.0.0.1:{port}"
    figures = {}
    try:

        async def scenario():
            honest = await _panel(url)
            await honest.pump(time.perf_counter() + 2.0)  # settle: the first updates, probe
            figures["rss0"] = rss_mb(proc.pid)
            codes = await asyncio.gather(*(_one_big_message(url) for _ in range(8)))
            figures["codes"] = codes
            await honest.pump(time.perf_counter() + 1.0)
            figures["rss_big"] = rss_mb(proc.pid)
            uuid = honest.labels["|F| (N)"]
            sent = await asyncio.gather(*(_flood(url, 4.0, uuid) for _ in range(4)),
                                        honest.pump(time.perf_counter() + 4.0))
            figures["flood"] = sum(sent[:4])
            await honest.pump(time.perf_counter() + 2.0)
            figures["rss_flood"] = rss_mb(proc.pid)
            late = await _panel(url)  # the server still serves a newcomer
            await late.close()
            await honest.close()

        asyncio.run(scenario())
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    text = log_path.read_text()
    print(f"\nRSS {figures['rss0']:.0f} MB before; {figures['rss_big']:.0f} MB after 8 x 49 MB; "
          f"{figures['rss_flood']:.0f} MB after a flood of {figures['flood']} messages from "
          "4 clients in 4 s")
    assert figures["codes"] == [1009] * 8  # "message too big", closed at the frame header
    assert figures["rss_big"] - figures["rss0"] <= RSS_BOUND
    assert figures["rss_flood"] - figures["rss0"] <= RSS_BOUND
    assert text.count("a message over 4096 bytes") == 8
    assert "Traceback" not in text and "never retrieved" not in text
    assert "torque-contact: stopped" in text


def test_one_browser_too_many_is_turned_away_but_the_presenter_always_gets_in(running, caplog):
    """With room for 3 browsers: a 4th is closed at once (1013) with one log line and takes
    no viewer number; the presenter (the key) gets in though 3 are there; when one leaves
    the next gets in."""
    import logging

    app = running(control_key=KEY, max_clients=3)
    caplog.set_level(logging.INFO)

    async def scenario():
        viewers = [await _panel(app.url) for _ in range(3)]
        extra = RawClient(app.url)
        try:  # its first message may meet the close already
            await extra.connect()
        except websockets.exceptions.ConnectionClosed:
            pass
        await asyncio.wait_for(extra.ws.wait_closed(), timeout=10)
        assert extra.ws.close_code == 1013
        presenter = await _panel(f"{app.url}/control/{KEY}")
        assert len(app.presenter.presenters) == 1
        assert sorted(app.presenter.viewers.values()) == [1, 2, 3]
        await viewers.pop().close()
        end = time.perf_counter() + 10
        while time.perf_counter() < end and len(app.presenter.viewers) > 2:
            await asyncio.sleep(0.05)
        viewers.append(await _panel(app.url))
        assert sorted(app.presenter.viewers.values()) == [1, 2, 4]  # 3 left; none for the 4th
        for c in (*viewers, presenter):
            await c.close()

    asyncio.run(scenario())
    away = [r for r in caplog.records if "browsers are connected" in r.getMessage()]
    assert len(away) == 1 and app.gate.turned_away == 1
    assert app.errors == []


def _message_of(size: int) -> bytes:
    """A GUI update for no control of the app, exactly ``size`` bytes of msgpack."""

    def encode(n):
        return msgspec.msgpack.encode(
            {"type": "GuiUpdateMessage", "uuid": "u" * n, "updates": {"value": 1.0}})

    n = size - (len(encode(1000)) - 1000)  # (a str16 header for 256..65535 characters)
    out = encode(n)
    assert len(out) == size
    return out


def test_the_cap_is_exact_a_message_of_max_message_bytes_is_read_one_more_closes(running):
    app = running()

    async def scenario():
        c = await _panel(app.url)
        (live,) = app.server._websock_server._live_connections.values()
        assert live.protocol.max_message_size == MAX_MESSAGE
        refused = app.gate.refused
        await c.ws.send(_message_of(MAX_MESSAGE))  # read, then refused by the gate
        assert await c.wait_for(lambda: app.gate.refused == refused + 1)
        assert app.gate.largest_incoming == MAX_MESSAGE
        await c.ws.send(_message_of(MAX_MESSAGE + 1))
        await asyncio.wait_for(c.ws.wait_closed(), timeout=10)
        assert c.ws.close_code == 1009
        end = time.perf_counter() + 10  # the server's recv raises after the close is sent
        while time.perf_counter() < end and app.gate.refused < refused + 2:
            await asyncio.sleep(0.02)
        assert app.gate.largest_incoming == MAX_MESSAGE and app.gate.refused == refused + 2

    asyncio.run(scenario())
    assert app.errors == []
