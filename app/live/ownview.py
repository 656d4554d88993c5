"""Each browser's own view in presenter mode: its page's projector preset and its links'
opacity, whatever the presenter and the other browsers choose.

The shared session has one scene and one panel (``server.scene`` / ``server.gui``), so
every browser, presenter or viewer, gets a folder of its own, *Your view* (``client.gui``):

* **Projector display**: the projector preset's page (:func:`app.live.display.projector_css`:
  the panels', the strip's, the why's and the figures' text) in this browser only, through a
  style element in that folder. The figures carry both sizes in presenter mode
  (:func:`app.live.display.dual_figure`); the style shows one. The 3D arrows and labels
  follow the presenter's *View* tab (one scene for everyone).
* **Link opacity**: this browser's links, as :meth:`app.live.scene.ArmScene.node_opacities`
  draws them at its own base opacity, sent to it alone
  (:meth:`app.live.guard.Gate.send`). The shared scene sends every browser its colouring
  again whenever it changes (a replay's highlight, the probe, the presenter's opacity), on
  the broadcast stream, which may reach the page before or after the browser's own message:
  a browser's own opacities go out again :data:`RESEND` after each such change.

A viewer may change these controls (they are its own, registered at the gate with the
browser as their owner); no other browser may, and nothing reaches the session.
"""

from __future__ import annotations

import threading
import time

from viser import _messages

from app.live import controls as C
from app.live.display import projector_css

__all__ = ["OwnViews", "RESEND"]

RESEND = (0.1, 0.6)
"""[s] After a change of the shared colouring, a browser's own opacities go out again this
long after it (twice: the broadcast and the browser's own messages travel apart)."""


class OwnViews:
    """The *Your view* folders of the browsers of one shared, presenter-mode session.

    Args:
        server: the viser server.
        gate: its :class:`app.live.guard.Gate` (sends to one browser; checks the owners).
        presenter: the :class:`app.live.presenter.Presenter` (who is connected).
        scene: the shared :class:`app.live.scene.ArmScene`.
    """

    def __init__(self, server, gate, presenter, scene):
        self.server, self.gate, self.presenter, self.scene = server, gate, presenter, scene
        self._lock = threading.Lock()
        self.folders: dict[int, tuple] = {}
        """client id -> (projector checkbox, opacity slider, style element)."""
        self.projector: dict[int, bool] = {}
        """client id -> its page's projector preset."""
        self.opacity: dict[int, float] = {}
        """client id -> its own link opacity (absent: the shared one)."""
        self._pending: dict[int, dict] = {}
        self._due: dict[int, list[float]] = {}
        self._version = scene.colour_version

    def busy(self) -> bool:
        """Whether something waits to be sent (the loop then ticks soon)."""
        with self._lock:
            changed = self.scene.colour_version != self._version and bool(self.opacity)
            return bool(self._pending or self._due) or changed

    def tick(self, now: float | None = None) -> None:
        """Folders for new browsers, their changes applied, their opacities (re)sent."""
        now = time.monotonic() if now is None else now
        clients = self.server.get_clients()
        present = (self.presenter.presenters | set(self.presenter.viewers)) & set(clients)
        for cid in present - set(self.folders):
            self.folders[cid] = self._make(clients[cid])
        for cid in set(self.folders) - present:
            for handle in self.folders.pop(cid)[:2]:
                self.gate.remove_control(handle)
            self.projector.pop(cid, None)
            self.opacity.pop(cid, None)
        with self._lock:
            pending, self._pending = self._pending, {}
        for cid, changes in pending.items():
            if cid not in self.folders:
                continue
            if "projector" in changes:
                self.projector[cid] = bool(changes["projector"])
                self.folders[cid][2].content = projector_css(self.projector[cid])
            if "opacity" in changes:
                self.opacity[cid] = float(changes["opacity"])
                self._send(cid)
        if self.scene.colour_version != self._version:
            self._version = self.scene.colour_version
            with self._lock:
                for cid in self.opacity:
                    self._due[cid] = [now + d for d in RESEND]
        with self._lock:
            due = [cid for cid, at in self._due.items() if at and at[0] <= now]
            for cid in due:
                self._due[cid].pop(0)
                if not self._due[cid]:
                    del self._due[cid]
        for cid in due:
            self._send(cid)

    def _send(self, cid: int) -> None:
        """Browser ``cid``'s links at its own opacity (to it alone)."""
        if cid not in self.opacity:
            return
        for name, value in self.scene.node_opacities(self.opacity[cid]).items():
            self.gate.send(cid, _messages.SceneNodeUpdateMessage(name, {"opacity": value}))

    def _make(self, client) -> tuple:
        """The folder of one browser, its controls registered as its own at the gate."""
        cid = client.client_id
        with client.gui.add_folder("Your view"):
            client.gui.add_markdown(
                "This browser only: its page's size and its links' opacity (the 3D arrows "
                "and labels follow the presenter's *View* tab)."
            )
            projector = client.gui.add_checkbox(
                C.PROJECTOR.label, False,
                hint="This page larger, readable from the back of the room")
            opacity = client.gui.add_slider(
                C.OPACITY.label, C.OPACITY.lo, C.OPACITY.hi, C.OPACITY.step,
                float(self.scene.opacity), hint="This browser's links (lower shows the "
                "backbone better)")
            style = client.gui.add_html("")
        self.gate.add_control(projector, C.PROJECTOR, owner=cid)
        self.gate.add_control(opacity, C.OPACITY, owner=cid)
        for handle, key in ((projector, "projector"), (opacity, "opacity")):
            self._follow(handle, cid, key)
        return projector, opacity, style

    def _follow(self, handle, cid: int, key: str) -> None:
        @handle.on_update
        async def _(event) -> None:
            if event.client_id != cid:
                return
            with self._lock:
                self._pending.setdefault(cid, {})[key] = handle.value
            self.presenter.wake.set()
