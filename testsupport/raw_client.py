"""A viser client without a browser: enough of viser 1.1.1's websocket protocol (msgpack
messages in; zstd-compressed msgpack frames out) to read the app's panel, set its controls,
drag its handles, and send what no browser would. The server tests, the guard tests and
``benchmarks.app_load`` / ``benchmarks.app_latency`` drive the app with it."""

from __future__ import annotations

import asyncio
import socket
import time
from dataclasses import dataclass, field

import msgspec
import viser
import websockets
import zstandard


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def decode_frame(frame: bytes) -> list[dict]:
    """The messages in one server frame (binary buffers are left out)."""
    n = int.from_bytes(frame[:8], "little")
    c = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + c], max_output_size=n)
    return msgspec.msgpack.decode(inner)["messages"]


@dataclass
class RawClient:
    """A viser client without a browser: enough of the protocol to drag and read readouts."""

    url: str
    labels: dict[str, str] = field(default_factory=dict)
    """GUI label -> uuid."""
    values: dict[str, object] = field(default_factory=dict)
    """uuid -> latest value."""
    positions: dict[str, tuple] = field(default_factory=dict)
    """scene node name -> latest position."""
    owners: dict[str, str] = field(default_factory=dict)
    """scene node name -> owner stamp (echoed in interaction messages)."""
    update_times: list[float] = field(default_factory=list)
    """Arrival times of "Update #" readout changes."""
    update_ids: list[int] = field(default_factory=list)
    """The "Update #" values received (the server's count of updates it made)."""
    messages: int = 0
    bytes: int = 0
    replay_done: bool = False
    ws: object = None

    async def connect(self) -> None:
        self.ws = await websockets.connect(
            self.url.replace("http://", "ws://"),
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
        )
        await self.send(
            "ViewerCameraMessage",
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=(1.0, -1.0, 1.0),
            fov=1.0,
            near=0.01,
            far=100.0,
            image_height=720,
            image_width=1280,
            look_at=(0.0, 0.0, 0.5),
            up_direction=(0.0, 0.0, 1.0),
        )

    async def send(self, type_: str, **fields) -> None:
        await self.ws.send(msgspec.msgpack.encode({"type": type_, **fields}))

    def _handle(self, m: dict) -> None:
        t = m["type"]
        if t.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
            label = m["props"].get("label")
            if label:
                self.labels[label] = m["uuid"]
            if "value" in m:
                self.values[m["uuid"]] = m["value"]
        elif t == "GuiUpdateMessage" and "value" in m["updates"]:
            self.values[m["uuid"]] = m["updates"]["value"]
            if m["uuid"] == self.labels.get("Update #"):
                self.update_times.append(time.perf_counter())
                try:
                    self.update_ids.append(int(m["updates"]["value"]))
                except (TypeError, ValueError):
                    pass
        elif t == "SetPositionMessage":
            self.positions[m["name"]] = tuple(m["position"])
        elif t == "TransformControlsMessage":
            self.owners[m["name"]] = m.get("owner", "")
        elif t == "ReplayDoneMessage":
            self.replay_done = True

    async def pump(self, until: float, once: bool = False) -> None:
        """Receive until perf_counter() passes ``until`` (or the socket closes); with
        ``once``, return after the first frame."""
        while time.perf_counter() < until:
            wait = min(0.2, max(until - time.perf_counter(), 0.001))
            try:
                frame = await asyncio.wait_for(self.ws.recv(), timeout=wait)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            self.bytes += len(frame)
            for m in decode_frame(frame):
                self.messages += 1
                self._handle(m)
            if once:
                return

    def value(self, label: str):
        return self.values.get(self.labels.get(label, ""), None)

    async def wait_for(self, predicate, timeout: float = 10.0) -> bool:
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            if predicate():
                return True
            await self.pump(min(end, time.perf_counter() + 0.05), once=True)
        return predicate()

    async def set_gui(self, label: str, value) -> None:
        await self.send("GuiUpdateMessage", uuid=self.labels[label], updates={"value": value})

    async def click(self, label: str) -> None:
        await self.set_gui(label, True)

    async def drag(self, position, phase: str = "update", name: str = "/contact_handle") -> None:
        owner = self.owners.get(name, "")
        if phase == "start":
            await self.send("TransformControlsDragStartMessage", name=name, owner=owner)
        if phase in ("start", "update", "end"):
            await self.send(
                "TransformControlsUpdateMessage",
                name=name,
                wxyz=(1.0, 0.0, 0.0, 0.0),
                position=tuple(float(x) for x in position),
                owner=owner,
            )
        if phase == "end":
            await self.send("TransformControlsDragEndMessage", name=name, owner=owner)

    async def close(self) -> None:
        if self.ws is not None:
            await self.ws.close()
