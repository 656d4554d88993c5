"""Presenter mode of the shared session: one person drives, the class watches.

The server makes (or is given) a key and prints a control URL that carries it::

    http://HOST:PORT/?websocket=ws://HOST:PORT/control/KEY

viser's page connects its websocket to the address in ``?websocket=``, path included
(``viser/client/src/App.tsx``), and the server sees that path in the websocket handshake
(:attr:`app.live.guard.Gate.paths`): a browser whose path is ``/control/KEY`` is a presenter
(compared with :func:`hmac.compare_digest`). Every other browser is a viewer: it gets the
same scene and panel, its controls are disabled and a line says "view only, the presenter
drives"; it still orbits its own camera. The gate refuses a viewer's state-changing
messages at the server (viser 1.1.1 leaves the number box beside a disabled slider
editable: what a viewer types there is refused and the box shows the server's value
again). The key is never sent to any browser (a presenter's page already has it in its
address).

In the shared panel every control goes out disabled, with the viewers' line; each driver
then gets its own messages (:meth:`viser.infra.WebsockClientConnection.queue_message`)
that enable the controls the session allows and say who drives. A browser gets those only
once viser has sent it the panel (its broadcast cursor is past the backlog it found on
connecting), or the page would drop them; they are sent twice, half a second apart, as a
margin for the two message streams of a connection reaching the page in either order.

A presenter's panel has a *Presenter* folder of its own (``client.gui``): "Who drives"
hands control to everyone or to one viewer, and "Presenter only" takes it back. A viewer is
named by a number it keeps while it stays: 1, 2, 3, ... in order of arrival, never reused
and never renumbered when another leaves; its own line says "You are viewer N", and the
menu's "Viewer N" is that browser. A viewer that leaves drops out of the menu (if it drove,
control goes back to the presenters).
"""

from __future__ import annotations

import hmac
import secrets
import string
import threading
import time

from viser import _messages

from app.live.controls import DROPDOWN, Control, Refused
from app.live.panel_folders import HOTKEYS, commands

__all__ = ["CONTROL_PATH", "Presenter", "new_key"]

CONTROL_PATH = "/control/"
KEY_CHARACTERS = set(string.ascii_letters + string.digits + "-_")  # URL-safe as they are
RESEND_AFTER = 0.5  # [s] the per-browser role messages go out again after this
PRESENTER_ONLY = "Presenter only"
EVERYONE = "Everyone"
VIEW_ONLY_LINE = (
    "**View only, the presenter drives.** You can orbit the camera and set *Your view* at "
    "the end of this panel (your page's size, your links' opacity); the controls follow the "
    "presenter."
)


def new_key() -> str:
    """An unguessable key (128 bits, URL-safe)."""
    return secrets.token_urlsafe(16)


class Presenter:
    """Who may change the shared session: presenters (came with the key), and whom they
    hand control to.

    Args:
        key: the control key (non-empty, URL-safe characters).
    """

    def __init__(self, key: str):
        if not isinstance(key, str) or not key or not set(key) <= KEY_CHARACTERS:
            raise ValueError(
                f"control key: expected letters, digits, '-' or '_', got {key!r:.40}"
            )
        self._key = key.encode()
        self._lock = threading.Lock()
        self.presenters: set[int] = set()
        self.viewers: dict[int, int] = {}
        """client id -> viewer number (1, 2, 3, ... in order of arrival; never reused)."""
        self._next_number = 1
        self.handed: int | str | None = None
        """None: presenters only; EVERYONE; or the client id of the viewer handed control."""
        self._pending: dict[int, list] = {}  # cid -> [backlog_last, sends_left, next_time]
        self._backlog: dict[int, int] = {}
        self.gate = None
        self.panel = None
        self.server = None
        self.menus: dict[int, object] = {}
        """presenter client id -> its "Who drives" dropdown."""
        self.hotkeys: dict[int, list] = {}
        """presenter client id -> its keyboard shortcuts' command handles (its own)."""
        self.wake = threading.Event()

    # ------------------------------------------------------------------ set-up
    def attach(self, server, gate, panel) -> None:
        """Start acting on ``server``'s shared ``panel`` (messages through ``gate``)."""
        self.server, self.gate, self.panel = server, gate, panel

    def control_path(self) -> str:
        return CONTROL_PATH + self._key.decode()

    def control_url(self, url: str) -> str:
        """The presenter's address for a viewing ``url`` (http://HOST:PORT)."""
        ws = url.replace("https://", "wss://").replace("http://", "ws://")
        return f"{url}/?websocket={ws}{self.control_path()}"

    # ------------------------------------------------------------------ who is who
    def is_key_path(self, path: str) -> bool:
        given = path.partition("?")[0]
        return hmac.compare_digest(given.encode(), self.control_path().encode())

    def joined(self, cid: int, path: str) -> None:
        """A websocket opened (called by the gate before its first message is read)."""
        backlog = self.server._websock_server._broadcast_buffer.message_counter - 1
        with self._lock:
            if self.is_key_path(path):
                self.presenters.add(cid)
            else:
                self.viewers[cid] = self._next_number
                self._next_number += 1
            self._backlog[cid] = backlog
            self._pending[cid] = [backlog, 2, 0.0]
        self.wake.set()

    def left(self, cid: int) -> None:
        with self._lock:
            self.presenters.discard(cid)
            self.viewers.pop(cid, None)
            self._pending.pop(cid, None)
            self._backlog.pop(cid, None)
            self.menus.pop(cid, None)
            hotkeys = self.hotkeys.pop(cid, [])
            if self.handed == cid:
                self.handed = None
        if self.gate is not None:
            for cmd in hotkeys:
                self.gate.remove_control(cmd)
        self.wake.set()

    def may_drive(self, cid: int) -> bool:
        return cid in self.presenters or self.handed == EVERYONE or self.handed == cid

    def check_may_change(self, cid: int, control: Control | None) -> None:
        """Raises Refused when ``cid`` may not change ``control`` (None: the scene)."""
        if control is not None and control.presenter_only:
            if cid not in self.presenters:
                raise Refused(f"{control.label}: only a presenter may change it")
            return
        if not self.may_drive(cid):
            what = control.label if control is not None else "the contact gizmo"
            raise Refused(f"{what}: viewer {self.viewer_number(cid)} watches (the presenter "
                          "drives)")

    def viewer_number(self, cid: int) -> int | None:
        """The number of a viewer (what its line shows), None for a presenter."""
        return self.viewers.get(cid)

    # ------------------------------------------------------------------ handing over
    def choices(self) -> tuple[str, ...]:
        with self._lock:
            return (PRESENTER_ONLY, EVERYONE) + tuple(
                f"Viewer {n}" for n in sorted(self.viewers.values())
            )

    def hand_over(self, choice: str) -> None:
        """Give control to ``choice`` (one of :meth:`choices`); the roles go out again."""
        with self._lock:
            if choice == EVERYONE:
                self.handed = EVERYONE
            elif choice.startswith("Viewer "):  # by its number: None if it has left
                by_number = {n: cid for cid, n in self.viewers.items()}
                self.handed = by_number.get(_number(choice))
            else:
                self.handed = None
            for cid in self._pending.keys() | set(self._backlog):
                self._restate(cid)
        self.wake.set()

    def _restate(self, cid: int) -> None:
        self._pending[cid] = [self._backlog.get(cid, -1), 2, 0.0]

    def restate_drivers(self) -> None:
        """The controls' enabled state changed (a mode switch): tell the drivers."""
        with self._lock:
            for cid in list(self._backlog):
                if self.may_drive(cid):
                    self._restate(cid)

    # ------------------------------------------------------------------ the loop's part
    def busy(self) -> bool:
        """Whether some browser still waits for its role messages (or a menu to appear)."""
        with self._lock:
            return bool(self._pending) or any(c not in self.menus for c in self.presenters)

    def tick(self, now: float | None = None) -> None:
        """Send each browser that needs it its role (the loop calls this every pass)."""
        now = time.monotonic() if now is None else now
        self._menus()
        cursors = self.server._websock_server._broadcast_buffer.generator_cursors
        with self._lock:
            due = [
                cid
                for cid, (backlog, left, at) in self._pending.items()
                if left > 0 and now >= at and cursors.get(cid, -1) >= backlog
            ]
            for cid in due:
                p = self._pending[cid]
                p[1] -= 1
                p[2] = now + RESEND_AFTER
                if p[1] <= 0:
                    del self._pending[cid]
        for cid in due:
            self._send_role(cid)

    def _send_role(self, cid: int) -> None:
        panel = self.panel
        if panel is None:
            return
        drive = self.may_drive(cid)
        for uuid, disabled in panel.actual_disabled.items():
            self.gate.send(
                cid, _messages.GuiUpdateMessage(uuid, {"disabled": disabled or not drive})
            )
        line = _messages.GuiUpdateMessage(panel.role_line._impl.uuid, {"_markdown": self.line(cid)})
        self.gate.send(cid, line)

    def line(self, cid: int) -> str:
        """What browser ``cid``'s role line says."""
        if cid in self.presenters:
            return (
                "**Presenter: you drive.** Everyone connected sees your changes; hand control "
                f"over under *Presenter*. Hotkeys (yours alone): {HOTKEYS}."
            )
        n = self.viewer_number(cid)
        if self.handed == EVERYONE:
            return f"**Everyone drives** (handed over by the presenter). You are viewer {n}."
        if self.handed == cid:
            return f"**You drive**: the presenter handed control to you (viewer {n})."
        return f"{VIEW_ONLY_LINE} You are viewer {n}."

    def _menus(self) -> None:
        """A "Who drives" dropdown for each presenter that has connected, its options kept
        up to date with the viewers."""
        if self.server is None:
            return
        clients = self.server.get_clients()
        choices = self.choices()
        for cid in list(self.presenters):
            client = clients.get(cid)
            if client is None:
                continue
            menu = self.menus.get(cid)
            if menu is None:
                menu = self._make_menu(client, choices)
                self.menus[cid] = menu
                if self.panel is not None:  # this presenter's own shortcuts
                    self.hotkeys[cid] = commands(self.panel, client.gui, owner=cid)
            elif tuple(menu.options) != choices:
                current = menu.value if menu.value in choices else PRESENTER_ONLY
                menu.options = choices
                menu.value = current
                self.gate.add_control(menu, _menu_control(choices))

    def _make_menu(self, client, choices):
        with client.gui.add_folder("Presenter"):
            menu = client.gui.add_dropdown(
                "Who drives",
                choices,
                initial_value=PRESENTER_ONLY,
                hint="Hand control to everyone or to one viewer (each viewer's top line shows "
                "its number); 'Presenter only' takes it back",
            )
        self.gate.add_control(menu, _menu_control(choices))

        @menu.on_update
        async def _(event) -> None:
            if event.client_id is None:
                return
            self.hand_over(menu.value)
            for other in self.menus.values():  # every presenter's menu shows the choice
                if other is not menu:
                    other.value = menu.value

        return menu


def _number(choice: str) -> int | None:
    """N of "Viewer N" (None for anything else)."""
    tail = choice[len("Viewer "):]
    return int(tail) if tail.isascii() and tail.isdigit() else None


def _menu_control(choices: tuple[str, ...]) -> Control:
    return Control(None, "Who drives", DROPDOWN, options=choices, presenter_only=True)
