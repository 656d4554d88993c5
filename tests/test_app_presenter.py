"""Presenter mode over the wire (a real viser server in-process, raw websocket clients):
viewers keep the number their own page shows across arrivals and departures, and the
presenter's "Viewer N" is the browser that says "viewer N"; a refused message changes
nothing that anyone sees, with one log line each."""

from __future__ import annotations

import asyncio
import logging
import re
from dataclasses import dataclass, field

import numpy as np
from test_app_guard import Spy, _settle

from app.live.presenter import EVERYONE, PRESENTER_ONLY

KEY = "presenter-test-key_0123456789"


@dataclass
class Page(Spy):
    """A Spy that also keeps each dropdown's options and every text its role line got."""

    options: dict = field(default_factory=dict)
    lines: list = field(default_factory=list)
    line_uuid: str = ""

    def _handle(self, m: dict) -> None:
        props = m.get("props") if isinstance(m.get("props"), dict) else m.get("updates")
        if isinstance(props, dict) and "uuid" in m:
            if "options" in props:
                self.options[m["uuid"]] = tuple(props["options"])
            if m["uuid"] == self.line_uuid and "_markdown" in props:
                self.lines.append(props["_markdown"])
        super()._handle(m)

    @property
    def line(self) -> str:
        return self.lines[-1] if self.lines else ""


async def _open(url: str, line_uuid: str) -> Page:
    c = Page(url, line_uuid=line_uuid)
    await c.connect()
    ok = await c.wait_for(lambda: c.replay_done and "|F| (N)" in c.labels and c.line)
    assert ok, "the panel never arrived"
    return c


def _viewer_numbers_in(lines: list[str]) -> set[str]:
    return {m for text in lines for m in re.findall(r"viewer (\d+)", text)}


def test_viewers_keep_their_numbers_and_viewer_n_is_the_browser_that_says_n(running):
    app = running(control_key=KEY)
    b = app.shared()
    line = b.panel.role_line._impl.uuid

    async def scenario():
        p = await _open(f"{app.url}/control/{KEY}", line)
        assert await p.wait_for(lambda: "Who drives" in p.labels)
        menu = p.labels["Who drives"]
        f = p.labels["|F| (N)"]

        async def menu_shows(*numbers):
            want = (PRESENTER_ONLY, EVERYONE) + tuple(f"Viewer {n}" for n in numbers)
            assert await p.wait_for(lambda: p.options.get(menu) == want), p.options.get(menu)

        v = {}
        for n in (1, 2, 3):
            v[n] = await _open(app.url, line)
            assert await v[n].wait_for(lambda n=n: f"You are viewer {n}." in v[n].line)
        await menu_shows(1, 2, 3)
        # Viewer 1 leaves: the others keep their numbers, the menu drops only "Viewer 1".
        await v.pop(1).close()
        await menu_shows(2, 3)
        # A newcomer gets a new number, never a freed one.
        v[4] = await _open(app.url, line)
        assert await v[4].wait_for(lambda: "You are viewer 4." in v[4].line)
        await menu_shows(2, 3, 4)
        await _settle(p, *v.values())
        for n, page in v.items():  # each page only ever said its own number
            assert _viewer_numbers_in(page.lines) == {str(n)}, page.lines
        # "Viewer 3" hands control to the browser whose page says "viewer 3".
        await p.set_gui("Who drives", "Viewer 3")
        assert await v[3].wait_for(lambda: v[3].disabled.get(f) is False)
        assert "You drive" in v[3].line and "(viewer 3)" in v[3].line
        await _settle(p, *v.values())
        assert v[2].disabled[f] is True and v[4].disabled[f] is True
        await v[3].set_gui("|F| (N)", 33.0)
        assert await p.wait_for(lambda: p.value("|F| (N)") == 33.0)
        await v[2].set_gui("|F| (N)", 34.0)  # still a viewer: refused
        await _settle(p, *v.values())
        assert b.session.contact.magnitude == 33.0
        # The driver leaves: control goes back to the presenters, the menu says so.
        await v.pop(3).close()
        await menu_shows(2, 4)
        assert await p.wait_for(lambda: p.value("Who drives") == PRESENTER_ONLY)
        assert app.presenter.handed is None
        await v[2].set_gui("|F| (N)", 35.0)
        await _settle(p, *v.values())
        assert b.session.contact.magnitude == 33.0
        for page in (p, *v.values()):
            await page.close()

    asyncio.run(scenario())
    assert app.errors == []


def test_a_refused_message_changes_nothing_anyone_sees_and_logs_one_line(running, caplog):
    """A viewer sends 700 messages the server refuses (its slider, a button, gizmo drags,
    the presenter's menu, an unknown control): the session makes no update (no new noise
    sample, no new estimate), the presenter and an honest viewer receive nothing at all,
    the hostile viewer only gets its own control put back, and the log has one line each."""
    app = running(control_key=KEY)
    b = app.shared()
    line = b.panel.role_line._impl.uuid
    caplog.set_level(logging.INFO)

    async def scenario():
        p = await _open(f"{app.url}/control/{KEY}", line)
        honest = await _open(app.url, line)
        hostile = await _open(app.url, line)
        assert await p.wait_for(lambda: "Who drives" in p.labels)
        menu = p.labels["Who drives"]
        await _settle(p, honest, hostile, seconds=1.5)
        assert b.session.settings.noise_on  # noise on: an update would draw new noise
        before = (app.updates, b.last_view.update_id, b.last_view.tau_measured.copy(),
                  b.session.contact, b.session.settings)
        seen = {id(c): len(c.seen) for c in (p, honest)}
        reason = honest.value("Reason")
        n_values = len(hostile.values_of("|F| (N)"))
        caplog.clear()
        owner = hostile.owners["/contact_handle"]
        target = tuple(b.last_view.truth.surface_point + np.array([0.0, 0.0, -0.1]))
        sent = 0
        for i in range(100):
            await hostile.set_gui("|F| (N)", 10.0 + i)
            await hostile.click("Random contact")
            await hostile.drag(target, "start")  # start, update
            await hostile.drag(target, "end")  # update, end
            await hostile.send("GuiUpdateMessage", uuid=menu, updates={"value": EVERYONE})
            sent += 7
        assert owner == hostile.owners["/contact_handle"]
        await _settle(p, honest, hostile, seconds=2.0)
        assert (app.updates, b.last_view.update_id) == before[:2]
        assert np.array_equal(b.last_view.tau_measured, before[2])
        assert (b.session.contact, b.session.settings) == before[3:]
        assert app.presenter.handed is None
        for c in (p, honest):
            assert c.seen[seen[id(c)]:] == [], c.seen[seen[id(c)]:][:5]
        assert honest.value("Reason") == reason
        put_back = hostile.values_of("|F| (N)")[n_values:]  # (viser merges repeats)
        assert put_back and set(put_back) == {before[3].magnitude}
        for c in (p, honest, hostile):
            await c.close()
        return sent

    sent = asyncio.run(scenario())
    guard = [r for r in caplog.records if r.name == "app.live.guard"]
    assert len(guard) == sent, len(guard)
    # Named as the hostile's own page names it: the second viewer to arrive, "viewer 2".
    assert all(r.getMessage().startswith("refused a message from viewer 2 (client ")
               for r in guard), guard[0].getMessage()
    assert any("viewer 2 watches" in r.getMessage() for r in guard)
    assert all(r.exc_info is None for r in caplog.records)
    assert app.errors == []
