"""The server's boundary: every message a browser sends is checked before viser acts on it.

viser 1.1.1 applies a GUI value and relays it to every other browser *before* the app's
callback runs (``viser/_gui_api.py``, ``_handle_gui_updates``: ``sync_cb`` first, then the
callbacks), and does the same with a gizmo's pose (``_scene_api.py``,
``_handle_transform_controls_updates``). A check in the app's callbacks comes too late: one
browser's ``NaN`` has reached the others by then. So :class:`Gate` wraps viser's dispatch of
incoming messages (the server's and each connection's ``_handle_incoming_message``) and
lets a message through only if

* it is one of the kinds this app uses (camera, GUI value, gizmo drag); others are refused;
* a GUI update changes only ``value``, of a control registered with :meth:`Gate.add_control`
  (readouts and text are not), and :meth:`app.live.controls.Control.check` accepts the value (a
  slider's out-of-range value is clamped in the message, so every browser gets the clamped
  one; the sender gets it back);
* a gizmo pose is a finite point (3,) within :data:`REACH` and a finite quaternion (4,);
* in presenter mode (:class:`app.live.presenter.Presenter`), the sender may drive.

A refused message costs one log line (logger ``app.live.guard``), never a traceback, and the
sender's control or gizmo is put back. Failures inside viser's handlers (a message that
does not decode, a field of the wrong type) surface as "Task exception was never
retrieved" from the event loop (``viser/infra/_infra.py`` runs each incoming message as an
un-awaited task) or as "connection handler failed" from websockets: :meth:`Gate.install`
turns both into one line as well.

Before any of that, the size of a message: viser 1.1.1 starts its websockets server with
``max_size=50 * 1024 * 1024`` (``viser/infra/_infra.py``, ``start_server``: "to allow large
messages, e.g. via client.get_render()", which this app never calls), so a browser could
make the server buffer and decode 50 MB per message. :func:`capped_server` starts viser's
server with :data:`MAX_MESSAGE` instead: websockets reads a frame's length from its header
and closes the connection (code 1009, one log line) before buffering a byte of a larger
payload. Every connection is checked for that cap when it opens (:meth:`Gate._on_connect`
lowers it there if viser's start ever bypasses :func:`capped_server`), and the largest
message received so far is kept (:attr:`Gate.largest_incoming`).

A refused message changes nothing anyone sees: no update of the session (no new noise
sample, no new estimate), no note in the shared Reason readout; the sender's own control or
gizmo is put back (a message to that browser only) and the server logs one line.

The wrapping uses viser 1.1.1 internals (``ViserServer._websock_server``, the connections'
``_handle_incoming_message``, ``_live_connections``); ``tests/test_app_guard.py`` fails if
they change.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import warnings

import viser
from viser import _messages
from websockets.exceptions import ConnectionClosed
from websockets.frames import CloseCode

from app.live.controls import Control, Refused, _short

__all__ = ["Gate", "MAX_CLIENTS", "MAX_CLIENT_SESSIONS", "MAX_MESSAGE", "REACH", "capped_server"]

REACH = 10.0  # [m] a gizmo position farther than this from the origin is refused
MAX_MESSAGE = 4 * 1024
"""[bytes] The largest message a browser may send. The largest a real browser sends this
app is a camera message of 231 B (measured in Chromium, presenter and viewer pages: gizmo
drags, sliders, number boxes, buttons, the presenter's menu, orbiting; then a gizmo update
128 B, a GUI value 90 B); tests/test_browser_presenter.py checks that a real browser's
largest stays under an eighth of this. 4 KiB leaves room for longer dropdown options and is
12,800 times below viser's 50 MB."""
MAX_CLIENTS = 200
"""Browsers at once (shared session; a lecture hall): one more is closed at once (code 1013,
"try again later") with one log line. An open connection costs the server about 0.3 MB
(measured: 50 raw clients, +16 MB), so strangers cannot grow it past about 60 MB by
connecting; a browser that came with the presenter's key always gets in."""
MAX_CLIENT_SESSIONS = 32
"""Browsers at once with ``per_client``: each has its own session (MuJoCo, estimator,
landscape), a few MB or more each."""
log = logging.getLogger("app.live.guard")

_GIZMO_MESSAGES = (
    _messages.TransformControlsUpdateMessage,
    _messages.TransformControlsDragStartMessage,
    _messages.TransformControlsDragEndMessage,
)


_SERVE_LOCK = threading.Lock()


def capped_server(max_message: int = MAX_MESSAGE, **kwargs) -> viser.ViserServer:
    """``viser.ViserServer(**kwargs)`` whose websockets server takes messages of at most
    ``max_message`` bytes (viser 1.1.1 passes ``max_size=50 MB`` to
    ``websockets.asyncio.server.serve`` inside its server thread; that call is given
    ``max_message`` instead while the server starts: ``ViserServer`` returns only once it
    listens). Raises RuntimeError if viser started its server some other way."""
    import websockets.asyncio.server as ws_server

    used = []
    with _SERVE_LOCK:
        serve = ws_server.serve

        def capped(*args, **kw):
            kw["max_size"] = max_message
            used.append(kw["max_size"])
            return serve(*args, **kw)

        ws_server.serve = capped
        try:
            server = viser.ViserServer(**kwargs)
        finally:
            ws_server.serve = serve
    if not used:
        server.stop()
        raise RuntimeError(
            "capped_server: viser did not start its websockets server through "
            "websockets.asyncio.server.serve (expected viser 1.1.1's start_server): the cap "
            "on incoming messages would not apply"
        )
    return server


class Gate:
    """Checks each incoming message of one viser server (see the module docstring).

    Args:
        server: the viser server (not started elsewhere yet: messages are gated from the
            first connection on).
        presenter: who may drive (presenter mode), or None: everyone may.
        max_message: [bytes] the cap on an incoming message (the server's, from
            :func:`capped_server`; a connection above it is lowered to it).
        max_clients: browsers at once; one more is closed when it connects (a presenter,
            who came with the key, is not counted and always gets in).
    """

    def __init__(self, server, presenter=None, max_message: int = MAX_MESSAGE,
                 max_clients: int = MAX_CLIENTS):
        self.server = server
        self.presenter = presenter
        self.refused = 0
        """Messages refused so far."""
        self.notes: list[str] = []
        """The last refusals' lines (at most 50), newest last."""
        self._lock = threading.Lock()
        self._controls: dict[str, tuple[Control, object, object, int | None]] = {}
        self._gizmos: dict[tuple[str, str], object] = {}
        self._commands: dict[str, tuple[str, int | None]] = {}
        """uuid -> (label, owner) of a keyboard-shortcut command (owner: the one browser
        whose command it is, None: everyone's)."""
        self.connections: dict[int, object] = {}
        """client id -> viser's connection (``queue_message`` reaches that browser only)."""
        self.paths: dict[int, str] = {}
        """client id -> the path its websocket asked for (carries a presenter's key)."""
        self.max_message = int(max_message)
        """[bytes] The cap on an incoming message (as :func:`capped_server` was given)."""
        self.largest_incoming = 0
        """[bytes] The largest message received so far (any connection)."""
        self.max_clients = int(max_clients)
        self.counted: set[int] = set()
        """Client ids of the open connections that count against :attr:`max_clients`."""
        self.turned_away = 0
        """Connections closed because :attr:`max_clients` were open."""
        self.away: set[int] = set()
        """Client ids of turned-away connections not yet gone (no session is made for them)."""
        self.install()

    # ------------------------------------------------------------------ registration
    def add_control(self, handle, control: Control, inputs=None, owner: int | None = None
                    ) -> None:
        """Accept values for ``handle`` (a viser GUI input) as ``control`` defines them;
        ``inputs`` (an :class:`app.live.gui.Inputs`) gets a ``"note"`` when a value was
        clamped (a change everyone sees), so the session's readouts say why. A refused value
        gets none: it changes nothing. ``owner``: a browser's own control (its
        ``client.gui``, :mod:`app.live.ownview`): that browser may change it, viewer or not,
        and no other may."""
        with self._lock:
            self._controls[handle._impl.uuid] = (control, handle, inputs, owner)

    def remove_control(self, handle) -> None:
        """Forget a control (or a command, :meth:`add_command`)."""
        with self._lock:
            self._controls.pop(handle._impl.uuid, None)
            self._commands.pop(handle._impl.uuid, None)

    def add_command(self, handle, label: str, owner: int | None = None) -> None:
        """Accept triggers of a command (a keyboard shortcut, ``gui.add_command``): from
        any browser, or (``owner``) from that browser only. In presenter mode a command must
        have an owner, a presenter (its own ``client.gui``): a trigger carries no control to
        check a role against."""
        if self.presenter is not None and owner not in self.presenter.presenters:
            raise ValueError(f"add_command: in presenter mode a command belongs to a "
                             f"presenter's browser, got owner {owner!r}")
        with self._lock:
            self._commands[handle._impl.uuid] = (label, owner)

    def remove_gizmos(self, owner_id: str) -> None:
        """Forget the gizmos of a scene (a per-client session that ended)."""
        with self._lock:
            for key in [k for k in self._gizmos if k[0] == owner_id]:
                del self._gizmos[key]

    def add_gizmo(self, handle, owner_id: str) -> None:
        """Accept drags of a transform-controls ``handle`` of the scene whose owner stamp is
        ``owner_id`` (``""``: the server's scene; a client id: that client's)."""
        with self._lock:
            self._gizmos[(owner_id, handle.name)] = handle

    # ------------------------------------------------------------------ wiring
    def install(self) -> None:
        ws = self.server._websock_server
        _wrap(ws, self, loud=True)
        ws.on_client_connect(self._on_connect)
        ws.on_client_disconnect(self._on_disconnect)
        loop = ws._background_event_loop
        loop.call_soon_threadsafe(loop.set_exception_handler, _loop_exception)
        # viser's decoder warns (two lines on stderr) before it fails on a field of the
        # wrong shape; the refusal's own line says it.
        warnings.filterwarnings(
            "ignore", message=r"\[viser\] .* does not match annotation", category=UserWarning
        )
        server_log = logging.getLogger("websockets.server")
        if not any(isinstance(f, _OneLine) for f in server_log.filters):
            server_log.addFilter(_OneLine())

    def _on_connect(self, conn) -> None:
        # Runs before viser reads the connection's first message.
        _wrap(conn, self, loud=False)
        cid = conn.client_id
        live = self.server._websock_server._live_connections.get(cid)
        path = ""
        if live is not None and getattr(live, "request", None) is not None:
            path = live.request.path
        if live is not None:
            self._limit(live, cid)
        if self.presenter is None or not self.presenter.is_key_path(path):
            with self._lock:
                full = len(self.counted) >= self.max_clients
                if not full:
                    self.counted.add(cid)
            if full and live is not None:
                # No viewer number, no role: viser tears the connection down as it closes.
                self.turned_away += 1
                self.away.add(cid)
                log.warning("closed the connection of client %s: %d browsers are connected "
                            "(the most at once)", cid, self.max_clients)
                asyncio.ensure_future(live.close(CloseCode.TRY_AGAIN_LATER, "too many browsers"))
                return
        with self._lock:
            self.connections[cid] = conn
            self.paths[cid] = path
        if self.presenter is not None:
            self.presenter.joined(cid, path)

    def _limit(self, live, cid: int) -> None:
        """Hold one websocket connection to :attr:`max_message` (already so when the server
        came from :func:`capped_server`), count the size of what it receives, and say in
        one line when it was closed for a message over the cap."""
        protocol = live.protocol
        if protocol.max_message_size is None or protocol.max_message_size > self.max_message:
            protocol.max_message_size = self.max_message
        recv = live.recv

        async def counted(*args, **kwargs):
            try:
                raw = await recv(*args, **kwargs)
            except ConnectionClosed as exc:
                if exc.sent is not None and exc.sent.code == CloseCode.MESSAGE_TOO_BIG:
                    self.refused += 1
                    log.warning("closed the connection of client %s: a message over %d bytes "
                                "(%s)", cid, self.max_message, exc.sent.reason[:80])
                raise
            if len(raw) > self.largest_incoming:
                self.largest_incoming = len(raw)
            return raw

        live.recv = counted  # viser's consumer calls connection.recv() for each message

    def _on_disconnect(self, conn) -> None:
        cid = conn.client_id
        with self._lock:
            self.connections.pop(cid, None)
            self.paths.pop(cid, None)
            self.counted.discard(cid)
            self.away.discard(cid)
        if self.presenter is not None:
            self.presenter.left(cid)

    def who(self, client_id: int) -> str:
        """A browser as people name it: "viewer N (client C)" in presenter mode (N: the
        number its own page shows), else "client C"."""
        n = self.presenter.viewer_number(client_id) if self.presenter is not None else None
        return f"client {client_id}" if n is None else f"viewer {n} (client {client_id})"

    def send(self, client_id: int, message) -> None:
        """Queue ``message`` for one browser only (nothing if it has left)."""
        conn = self.connections.get(client_id)
        if conn is not None:
            conn.queue_message(message)

    # ------------------------------------------------------------------ the check
    def admit(self, client_id: int, message, loud: bool) -> bool:
        """Whether ``message`` from ``client_id`` may reach viser's handlers. ``loud``: this
        is the first of the two dispatches that see each message (log, put back, note)."""
        try:
            self._check(client_id, message, loud)
            return True
        except Refused as exc:
            if loud:
                self._refuse(client_id, message, str(exc))
            return False
        except Exception as exc:  # a check that fails refuses; it must not stop the server
            if loud:
                self._refuse(client_id, message, f"{type(exc).__name__}: {exc}")
            return False

    def _check(self, client_id: int, message, loud: bool) -> None:
        if isinstance(message, _messages.ViewerCameraMessage):
            _camera(message)
            return
        if isinstance(message, _messages.GuiUpdateMessage):
            self._gui(client_id, message, loud)
            return
        if isinstance(message, _GIZMO_MESSAGES):
            self._gizmo(client_id, message)
            return
        if isinstance(message, _messages.CommandTriggerMessage):
            if not isinstance(message.uuid, str) or message.uuid not in self._commands:
                raise Refused(f"command {_short(message.uuid)}: not a command of this app")
            label, owner = self._commands[message.uuid]
            if owner is not None and owner != client_id:
                raise Refused(f"command {label}: another browser's (a presenter's hotkey)")
            return
        raise Refused(f"{type(message).__name__}: not a message this app takes")

    def _gui(self, client_id: int, message, loud: bool) -> None:
        entry = self._controls.get(message.uuid) if isinstance(message.uuid, str) else None
        if entry is None:
            raise Refused(f"GUI update of {_short(message.uuid)}: not a control of this app")
        control, handle, inputs, owner = entry
        updates = message.updates
        if not isinstance(updates, dict) or set(updates) != {"value"}:
            keys = sorted(map(str, updates)) if isinstance(updates, dict) else _short(updates)
            raise Refused(f"{control.label}: expected an update of its value, got {keys}")
        try:
            if owner is not None and owner != client_id:
                raise Refused(f"{control.label}: another browser's own view")
            if self.presenter is not None and owner is None:
                self.presenter.check_may_change(client_id, control)
            value, note = control.check(updates["value"])
        except Refused:
            if loud:  # the sender's control only: nothing reaches the session or the others
                self._put_back(client_id, handle)
            raise
        if note:
            updates["value"] = value  # every browser (and viser's handle) gets this one
            if loud:
                log.info("client %s: %s", client_id, note)
                self.send(client_id, _messages.GuiUpdateMessage(message.uuid, {"value": value}))
                if inputs is not None:
                    inputs.put("note", note)

    def _gizmo(self, client_id: int, message) -> None:
        name, owner = message.name, message.owner
        if not isinstance(name, str) or not isinstance(owner, str):
            raise Refused(f"gizmo drag: expected a node name, got {_short(name)}")
        handle = self._gizmos.get((owner, name))
        if handle is None:
            raise Refused(f"gizmo drag of {_short(name)}: not a gizmo of this app")
        if self.presenter is not None:
            try:
                self.presenter.check_may_change(client_id, None)
            except Refused:
                self._put_gizmo_back(client_id, handle, owner)
                raise
        if isinstance(message, _messages.TransformControlsUpdateMessage):
            _vector(message.position, 3, f"{name} position", REACH)
            _vector(message.wxyz, 4, f"{name} orientation", 1e3)

    # ------------------------------------------------------------------ refusals
    def _refuse(self, client_id: int, message, why: str) -> None:
        self.refused += 1
        line = f"refused a message from {self.who(client_id)}: {why}"
        self.notes.append(line)
        del self.notes[:-50]
        log.warning(line)
        if isinstance(message, _GIZMO_MESSAGES):
            handle = self._gizmos.get((message.owner, message.name))
            if handle is not None:
                self._put_gizmo_back(client_id, handle, message.owner)

    def _put_back(self, client_id: int, handle) -> None:
        """The sender's control shows the server's value again."""
        self.send(client_id, _messages.GuiUpdateMessage(handle._impl.uuid, {"value": handle.value}))

    def _put_gizmo_back(self, client_id: int, handle, owner: str) -> None:
        msg = _messages.SetPositionMessage(handle.name, tuple(float(x) for x in handle.position))
        msg.owner = owner
        self.send(client_id, msg)


def _wrap(interface, gate: Gate, loud: bool) -> None:
    """Route ``interface``'s incoming messages through ``gate.admit``."""
    inner = interface._handle_incoming_message

    async def gated(client_id, message) -> None:
        if gate.admit(client_id, message, loud):
            await inner(client_id, message)

    interface._handle_incoming_message = gated


def _vector(value, n: int, what: str, bound: float) -> None:
    """Refused unless ``value`` is n finite numbers within +-bound (plain Python: a few
    microseconds, for every drag message)."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise Refused(f"{what}: expected {n} numbers, got {_short(value)}")
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise Refused(f"{what}: expected {n} numbers, got {_short(value)}")
        try:
            fine = math.isfinite(x) and abs(x) <= bound
        except OverflowError:  # an int too large for a float
            fine = False
        if not fine:
            raise Refused(f"{what}: expected finite numbers within +-{bound:g}, got "
                          f"{_short(value)}")


def _camera(message) -> None:
    """A browser's camera (its own view only, but viser keeps and relays parts of it)."""
    _vector(message.wxyz, 4, "camera orientation", 1e3)
    for name in ("position", "look_at", "up_direction"):
        _vector(getattr(message, name), 3, f"camera {name}", 1e6)
    for name in ("fov", "near", "far", "image_height", "image_width"):
        x = getattr(message, name)
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise Refused(f"camera {name}: expected a finite number, got {_short(x)}")


def _loop_exception(loop, context) -> None:
    """viser's event loop: an exception in a message task is one line, not a traceback."""
    exc = context.get("exception")
    if exc is None:
        log.warning("event loop: %s", context.get("message", "an error"))
        return
    if isinstance(exc, asyncio.CancelledError):
        return
    log.warning("refused a client message (viser failed on it): %s: %s", type(exc).__name__,
                _first_line(exc))
    log.debug("the exception in full", exc_info=exc)  # --verbose-style debugging only


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else "(no message)"


class _OneLine(logging.Filter):
    """websockets' "connection handler failed" (a message viser could not decode) as one
    line without its traceback."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            record.msg = "closed a connection that sent an unreadable message: %s: %s"
            record.args = (type(exc).__name__, _first_line(exc))
            record.exc_info = None
            record.exc_text = None
            record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True
