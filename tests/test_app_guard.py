"""The server's boundary (app.live.guard) and presenter mode (app.live.presenter), as browsers meet
them: a real viser server in-process, raw websocket clients that speak viser's protocol
(testsupport.raw_client.RawClient), one of them sending what no browser would."""

import asyncio
import logging
import math
import time
from dataclasses import dataclass, field

import msgspec
import numpy as np
import pytest
import websockets
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st

from app.live.controls import (
    BUTTON,
    CHECKBOX,
    DROPDOWN,
    MAGNITUDE,
    OPACITY,
    SLIDER,
    Control,
    Refused,
)
from app.live.presenter import Presenter
from app.live.server import ContactApp
from testsupport.raw_client import RawClient


@dataclass
class Spy(RawClient):
    """A RawClient that keeps every message it receives, each control's disabled state and
    each markdown's text, and the raw (decompressed) bytes of every frame."""

    seen: list = field(default_factory=list)
    disabled: dict = field(default_factory=dict)
    markdown: dict = field(default_factory=dict)
    raw: list = field(default_factory=list)

    def _handle(self, m: dict) -> None:
        self.seen.append(m)
        props = m.get("props") if isinstance(m.get("props"), dict) else m.get("updates")
        if isinstance(props, dict) and "uuid" in m:
            if "disabled" in props:
                self.disabled[m["uuid"]] = props["disabled"]
            if "_markdown" in props:
                self.markdown[m["uuid"]] = props["_markdown"]
        super()._handle(m)

    async def pump(self, until: float, once: bool = False) -> None:
        while time.perf_counter() < until:
            wait = min(0.2, max(until - time.perf_counter(), 0.001))
            try:
                frame = await asyncio.wait_for(self.ws.recv(), timeout=wait)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            n = int.from_bytes(frame[:8], "little")
            c = int.from_bytes(frame[8:16], "little")
            inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + c], max_output_size=n)
            self.raw.append(inner)
            for m in msgspec.msgpack.decode(inner)["messages"]:
                self.messages += 1
                self._handle(m)
            if once:
                return

    def values_of(self, label: str) -> list:
        uuid = self.labels.get(label)
        return [
            m["updates"]["value"]
            for m in self.seen
            if m["type"] == "GuiUpdateMessage"
            and m["uuid"] == uuid
            and "value" in m.get("updates", {})
        ]


async def _connect(url: str) -> Spy:
    c = Spy(url)
    await c.connect()
    ok = await c.wait_for(
        lambda: c.replay_done and "Link opacity" in c.labels and "/contact_handle" in c.owners
    )
    assert ok, "the panel never arrived"
    return c


async def _settle(*clients, seconds: float = 0.6) -> None:
    """Receive on every client for a while (what the server sends meanwhile arrives)."""
    end = time.perf_counter() + seconds
    await asyncio.gather(*(c.pump(end) for c in clients))


def _bad_numbers(messages: list[dict]) -> list:
    """Every non-finite float anywhere in ``messages``."""
    out = []

    def walk(x):
        if isinstance(x, float) and not math.isfinite(x):
            out.append(x)
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, (list, tuple)):
            for v in x:
                walk(v)

    walk(messages)
    return out


# ---------------------------------------------------------------------------- definitions
CONTROLS = [
    MAGNITUDE,
    OPACITY,
    Control("segment", "Link", DROPDOWN, options=("0: a", "1: b")),
    Control("tracking", "Tracking", CHECKBOX),
    Control("reset", "Reset", BUTTON),
]
ANYTHING = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.binary(max_size=8),
    st.lists(st.floats(), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@settings(max_examples=500, deadline=None)
@given(value=ANYTHING, k=st.integers(0, len(CONTROLS) - 1))
def test_a_control_accepts_only_its_own_kind_of_value(value, k):
    """Any value whatever: accepted in the control's range (a slider's clamped, finite) or
    Refused with the control's label; never another exception."""
    control = CONTROLS[k]
    try:
        got, note = control.check(value)
    except Refused as exc:
        assert control.label in str(exc)
        return
    if control.kind == SLIDER:
        assert isinstance(got, float) and control.lo <= got <= control.hi
        assert (note != "") == (got != value)
    elif control.kind == DROPDOWN:
        assert got in control.options
    elif control.kind == CHECKBOX:
        assert got is value and isinstance(got, bool)
    else:
        assert got is True


def test_slider_refusals_name_what_was_expected():
    cases = [(float("nan"), "finite"), ("3", "number"), (True, "number"), ([1, 2], "number")]
    for bad, want in cases:
        with pytest.raises(Refused, match=want):
            OPACITY.check(bad)
    assert OPACITY.check(7.0) == (1.0, "Link opacity clamped to [0.1, 1] (got 7)")


# ---------------------------------------------------------------------------- over the wire
def test_garbage_from_one_browser_reaches_no_other_and_logs_one_line_each(
    running, caplog, capfd
):
    """One client sends malformed values for controls, readouts, gizmos and messages the
    app does not use: each is refused with one log line and no traceback; the other client
    receives no bad value; the sender's control is put back; nothing changes."""
    app = running()
    b = app.shared()
    caplog.set_level(logging.INFO)
    before = (b.session.contact, b.session.q.copy(), b.session.settings)

    async def scenario():
        a = await _connect(app.url)
        other = await _connect(app.url)
        await _settle(a, other)
        n_seen = len(other.seen)
        f, opacity = a.labels["|F| (N)"], a.labels["Link opacity"]
        owner = a.owners["/contact_handle"]
        bad_gui = [
            (opacity, {"value": float("nan")}),
            (opacity, {"value": "abc"}),
            (opacity, {"value": [1, 2]}),
            (opacity, {"value": None}),
            (opacity, {"value": True}),
            (f, {"value": float("inf")}),
            (a.labels["Link"], {"value": "no such link"}),
            (a.labels["Tracking (update)"], {"value": "yes"}),
            (a.labels["Reset"], {"value": False}),
            (a.labels["Est. s"], {"value": "hacked"}),  # a readout
            ("no-such-uuid", {"value": 1.0}),
            (f, {"label": "pwned"}),
            (f, {"value": 10.0, "disabled": True}),
        ]
        for uuid, updates in bad_gui:
            await a.send("GuiUpdateMessage", uuid=uuid, updates=updates)
        pose = dict(name="/contact_handle", owner=owner)
        bad_gizmo = [
            dict(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.1, 0.2)),
            dict(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.1, float("nan"), 0.3)),
            dict(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1e9, 0.0, 0.0)),
            dict(wxyz=(1.0, 0.0, 0.0), position=(0.1, 0.2, 0.3)),
        ]
        for fields in bad_gizmo:
            await a.send("TransformControlsUpdateMessage", **pose, **fields)
        await a.send("TransformControlsDragStartMessage", name="/nope", owner=owner)
        await a.send("GuiFormSubmitMessage", uuid=f)  # a kind the app does not use
        await a.send("CommandTriggerMessage", uuid="no-such-command")  # not a shortcut's
        await a.set_gui("|F| (N)", 1e9)  # clamped, not refused
        await _settle(a, other, seconds=1.0)
        # Messages viser cannot even decode close their connection: one line each.
        junks = (
            b"\x00\xffgarbage",
            "a text frame",
            {"type": "NoSuchMessage"},
            {"type": "GuiUpdateMessage"},
            dict(type="TransformControlsUpdateMessage", **pose, wxyz=(1, 0, 0, 0), position="abc"),
        )
        for junk in junks:
            c = Spy(app.url)
            await c.connect()
            await c.ws.send(junk if not isinstance(junk, dict) else msgspec.msgpack.encode(junk))
            await c.pump(time.perf_counter() + 1.0)
        # The app still serves: a good value from the same client gets through.
        await a.set_gui("Link opacity", 0.5)
        await _settle(a, other, seconds=1.0)
        later = other.seen[n_seen:]
        assert _bad_numbers(later) == []
        text = repr(later)
        assert "pwned" not in text and "hacked" not in text and "no such link" not in text
        assert other.values_of("|F| (N)")[-1] == 100.0 and 1e9 not in other.values_of("|F| (N)")
        assert other.value("Link opacity") == 0.5
        assert a.values_of("Link opacity")[:1] == [0.8]  # the NaN was put back at once
        assert np.all(np.isfinite(other.positions["/contact_handle"]))
        for c in (a, other):
            await c.close()
        return len(bad_gui) + len(bad_gizmo) + 3

    refused = asyncio.run(scenario())
    assert app.gate.refused == refused
    assert app.errors == []
    s = b.session
    assert s.contact.magnitude == 100.0  # the one accepted change (clamped)
    assert (s.contact.segment, s.contact.t, s.contact.phi) == (
        before[0].segment, before[0].t, before[0].phi
    )
    assert np.array_equal(s.q, before[1]) and s.settings == before[2]
    lines = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert all(r.exc_info is None for r in caplog.records)
    guard = [r for r in lines if r.name == "app.live.guard"]
    closed = [r for r in lines if r.name.startswith("websockets")]
    assert len(guard) == refused, [r.getMessage() for r in guard]
    assert len(closed) == 5, [r.getMessage() for r in closed]
    assert all("unreadable message" in r.getMessage() for r in closed)
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err and "never retrieved" not in out + err
    assert "Traceback" not in caplog.text and "never retrieved" not in caplog.text


def test_per_client_sessions_are_checked_too(running, caplog):
    app = running(per_client=True)

    async def scenario():
        a = await _connect(app.url)
        await a.set_gui("Link opacity", float("nan"))
        await a.send(
            "TransformControlsUpdateMessage", name="/contact_handle",
            owner=a.owners["/contact_handle"], wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0),
        )
        await _settle(a, seconds=1.0)
        assert _bad_numbers(a.seen) == []
        await a.close()

    asyncio.run(scenario())
    assert app.gate.refused == 2 and app.errors == []
    end = time.perf_counter() + 10  # the browser left: the gate forgets its controls
    while time.perf_counter() < end and (app.gate._controls or app.gate._gizmos):
        time.sleep(0.05)
    assert not app.gate._controls and not app.gate._gizmos


# ---------------------------------------------------------------------------- presenter mode
KEY = "test-Key_0123456789abcdef"


def test_presenter_drives_viewers_watch_and_their_changes_are_refused(running):
    app = running(control_key=KEY)
    b = app.shared()
    assert app.control_url == f"{app.url}/?websocket={app.url.replace('http', 'ws')}/control/{KEY}"
    line = b.panel.role_line._impl.uuid

    async def scenario():
        p = await _connect(f"{app.url}/control/{KEY}")
        v1 = await _connect(app.url)
        v2 = await _connect(f"{app.url}/control/{KEY[:-1]}x")  # a wrong key: a viewer
        f = p.labels["|F| (N)"]
        assert await p.wait_for(lambda: p.disabled.get(f) is False)
        assert await p.wait_for(lambda: "Presenter: you drive" in p.markdown.get(line, ""))
        for v, n in ((v1, 1), (v2, 2)):
            assert await v.wait_for(
                lambda v=v, n=n: f"You are viewer {n}" in v.markdown.get(line, "")
            )
            assert "View only, the presenter drives" in v.markdown[line]
            assert v.disabled[f] is True and v.disabled[v.labels["Reset"]] is True
        # A viewer's slider, button and drag change nothing and reach no one.
        magnitude, contact = b.session.contact.magnitude, b.session.contact
        await v1.set_gui("|F| (N)", 55.0)
        await v1.click("Random contact")
        target = b.last_view.truth.surface_point + np.array([0.0, 0.0, -0.1])
        await v1.drag(target, "start")
        await v1.drag(target, "end")
        await _settle(p, v1, v2, seconds=1.0)
        assert b.session.contact == contact and b.session.contact.magnitude == magnitude
        assert 55.0 not in p.values_of("|F| (N)") + v2.values_of("|F| (N)")
        assert v1.values_of("|F| (N)")[-1] == magnitude  # its slider was put back
        assert app.gate.refused == 6  # slider, button; drag start, 2 updates, end
        # The presenter's change reaches both viewers.
        await p.set_gui("|F| (N)", 42.0)
        for v in (v1, v2):
            assert await v.wait_for(lambda v=v: v.value("|F| (N)") == 42.0)
        assert b.session.contact.magnitude == 42.0
        # Handing over to viewer 1, then taking control back.
        assert await p.wait_for(lambda: "Who drives" in p.labels)
        assert "Who drives" not in v1.labels and "Who drives" not in v2.labels
        await p.set_gui("Who drives", "Viewer 1")
        assert await v1.wait_for(lambda: v1.disabled.get(f) is False)
        assert "You drive" in v1.markdown[line]
        await v1.set_gui("|F| (N)", 30.0)
        assert await v2.wait_for(lambda: v2.value("|F| (N)") == 30.0)
        await v2.set_gui("|F| (N)", 31.0)  # still a viewer
        menu = p.labels["Who drives"]  # the presenter's own control: a driver may not use it
        await v1.send("GuiUpdateMessage", uuid=menu, updates={"value": "Everyone"})
        await _settle(p, v1, v2)
        assert b.session.contact.magnitude == 30.0 and app.presenter.handed == 1
        await p.set_gui("Who drives", "Presenter only")
        assert await v1.wait_for(lambda: v1.disabled.get(f) is True)
        await v1.set_gui("|F| (N)", 20.0)
        await _settle(p, v1, v2)
        assert b.session.contact.magnitude == 30.0
        # The key never went to a viewer (nor back to the presenter).
        for c in (p, v1, v2):
            assert not any(KEY.encode() in raw for raw in c.raw)
            await c.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_presenter_mode_is_for_the_shared_session_and_keys_are_checked():
    with pytest.raises(ValueError, match="per_client"):
        ContactApp("lwr7", port=0, per_client=True, control_key=KEY)
    for bad in ("", "a b", "key/with/slash", "ключ"):
        with pytest.raises(ValueError, match="control key"):
            Presenter(bad)
    pr = Presenter(KEY)
    assert pr.is_key_path(f"/control/{KEY}") and pr.is_key_path(f"/control/{KEY}?x=1")
    assert not pr.is_key_path("/") and not pr.is_key_path(f"/control/{KEY}x")


# ---------------------------------------------------------------------------- the gate itself
@pytest.fixture(scope="module")
def gated():
    app = ContactApp("lwr7", port=0, seed=0)
    yield app
    app.close()


@settings(max_examples=1000, deadline=None)
@given(k=st.integers(0, 10**6), value=ANYTHING, extra=st.booleans(), pos=ANYTHING)
def test_the_gate_lets_through_only_values_a_control_takes(gated, k, value, extra, pos):
    """Generated GUI updates and gizmo poses straight into Gate.admit: it never raises; a
    GUI update it admits carries only a value its control accepts unchanged; an admitted
    pose is finite, (3,) and (4,)."""
    from viser import _messages

    from app.live.guard import REACH

    gate = gated.gate
    uuids = sorted(gate._controls)
    uuid = uuids[k % len(uuids)]
    control = gate._controls[uuid][0]
    updates = {"value": value, **({"label": "x"} if extra else {})}
    msg = _messages.GuiUpdateMessage(uuid, updates)
    if gate.admit(0, msg, loud=False):
        assert set(msg.updates) == {"value"}
        assert control.check(msg.updates["value"]) == (msg.updates["value"], "")
    name = gated.shared().scene.handle.name  # the server's scene: owner stamp ""
    drag = _messages.TransformControlsUpdateMessage(name, (1.0, 0.0, 0.0, 0.0), pos)
    if gate.admit(0, drag, loud=False):
        p = np.asarray(pos, dtype=float)
        assert p.shape == (3,) and np.all(np.isfinite(p)) and np.max(np.abs(p)) <= REACH


@pytest.mark.parametrize(
    "control, value",
    [
        (Control("segment", "Link", DROPDOWN, options=("link1", "link2")), "no such link"),
        (Control("magnitude", "|F| (N)", SLIDER, 0.0, 100.0, 0.5), "pwned"),
        (Control("tracking", "Tracking", CHECKBOX), "hacked"),
    ],
)
def test_a_refusal_shown_to_every_browser_does_not_quote_the_senders_value(control, value):
    """The shared panel's note of a refusal says what was expected, not what came: one
    browser's text must never reach the others (the server's log keeps the whole line)."""
    with pytest.raises(Refused) as info:
        control.check(value)
    assert value in str(info.value)  # the log line names it
    shared = info.value.shared()
    assert value not in shared and shared.startswith(f"{control.label}: expected")
