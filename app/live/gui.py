"""The control panel of one session: controls that record what the person wants, readouts.

Callbacks only *record* the latest value of a control in :class:`Inputs` (latest wins:
events that arrive faster than the app handles them are merged, never queued); the app's
single loop takes the batch, applies it to the :class:`app.live.session.Session` and calls
:meth:`Panel.show` with the resulting view. Values the loop writes back into controls
(after a snap, a reset, ...) come with ``client_id=None`` and are ignored by the callbacks.

The panel never reads the session: it is built from a
:class:`~app.live.records.PanelSetup` (:meth:`app.live.session.Session.setup`; the folders:
:mod:`app.live.panel_folders`) and drawn from each :class:`~app.live.records.View` (its
``controls``: what the controls show).

Works on ``server.gui`` (every browser shares the panel) or ``client.gui`` (one browser).
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np

from app.live import controls as C
from app.live import display, panel_folders
from app.live.controls import Control
from app.live.modes import IGNORABLE, MODE_CLASSES, ignores
from app.live.panel_live import show_live
from app.live.panel_text import (
    dependent_off,
    figure_caption,
    headline_of,
    intro,
    link_name,
    link_spans,
    log_intro,
    off_lines,
    pair_figure,
    two_line,
    who_line,
    why_html,
)
from app.live.presenter import VIEW_ONLY_LINE
from app.live.readouts import log_readouts, log_torque_table, readouts
from app.live.records import PanelSetup, View

__all__ = ["Inputs", "MODE_LABELS", "Panel"]

_headline = headline_of  # the names the tests know
_link_spans = link_spans
DRAG = C.DRAG_KEY
DRAGGING = "dragging"
MODE_LABELS = {cls.name: cls.label for cls in MODE_CLASSES}
"""The Mode dropdown's text of each session mode."""
FIGURE_WIDTH = panel_folders.FIGURE_WIDTH
PANEL_WIDTH = 320  # [px] the control panel, docked right (viser's "medium" width)
STRIP_HOLD = 0.5
"""[s of scenario time] On the moving arm the strip shows a new word once it has held this
long (12 frames at 30 Hz); the readouts show every frame's."""


class Inputs:
    """The latest value of every control changed since the loop last looked (thread-safe).

    Args:
        wake: set whenever something arrives, so the loop wakes up.
    """

    def __init__(self, wake: threading.Event | None = None):
        self._lock = threading.Lock()
        self._pending: dict = {}
        self.wake = wake or threading.Event()
        self.received = 0
        """Events received in total."""
        self.coalesced = 0
        """Events overwritten by a newer one before the loop took them."""
        self.dragging = False
        """A drag of the contact handle is in progress (the handle is left alone)."""
        self.turning = False
        """True while the person holds the force arrow's tail handle."""
        self.dragging2 = False
        """A drag of the second contact's handle is in progress."""

    def put(self, key, value) -> None:
        with self._lock:
            if key in self._pending:
                self.coalesced += 1
            self._pending[key] = value
            self.received += 1
        self.wake.set()

    def add(self, key, step: int) -> None:
        """Add ``step`` to a pending count (prev / next clicks add up instead of merging)."""
        with self._lock:
            if key in self._pending:
                self.coalesced += 1
            self._pending[key] = self._pending.get(key, 0) + int(step)
            self.received += 1
        self.wake.set()

    def take(self) -> dict:
        """All pending changes, and forget them."""
        with self._lock:
            out, self._pending = self._pending, {}
        return out

    def pending(self) -> bool:
        with self._lock:
            return bool(self._pending)


class Panel:
    """Folders of controls and readouts for one session.

    Args:
        gui: ``server.gui`` or ``client.gui``.
        setup: what the panel is built from (:meth:`app.live.session.Session.setup`: the
            robot, the modes that can run, the replay's and the log's offers, the controls'
            initial values).
        inputs: where the callbacks record changes.
        moving_available: whether the moving-arm scenario can run (default: whether the
            setup offers the moving mode).
        shared: whether every browser shares this panel (says so in the panel's text).
        gate: the server's :class:`app.live.guard.Gate`: every control is registered with it, so
            that only values its definition (:mod:`app.live.controls`) accepts get through.
        presenter: the :class:`app.live.presenter.Presenter` (presenter mode) or None. Then every
            control is sent out disabled, with a line saying "view only"; the presenter
            enables them for the browsers that drive.
    """

    def __init__(
        self,
        gui,
        setup: PanelSetup,
        inputs: Inputs,
        *,
        moving_available: bool | None = None,
        shared: bool = True,
        gate=None,
        presenter=None,
    ):
        if moving_available is False:
            setup = replace(setup, modes=tuple(m for m in setup.modes if m[0] != "moving"))
        self.gui = gui
        self.robot = setup.robot
        self.inputs = inputs
        self.gate = gate
        self.presenter = presenter
        self.mode_labels = dict(setup.modes)
        """Mode name -> its dropdown text (the modes this session offers)."""
        self.actual_disabled: dict[str, bool] = {}
        """uuid -> whether the session disables this control (presenter mode: the shared
        panel shows every control disabled; drivers get these states of their own)."""
        self._handles: dict[str, object] = {}
        self._keys: dict[str, object] = {}  # uuid -> the control's key
        self.settings_handles: dict[str, object] = {}
        """Setting key -> its control (the "Estimator and noise" folder, from the table)."""
        self._ignored = setup.controls.ignored
        self.who = who_line(presenter is not None, shared)
        if presenter is not None:
            self.role_line = gui.add_markdown(VIEW_ONLY_LINE)
        # Fixed at the top of the window: on screen whatever the panel does.
        self.status_strip = gui.add_html(display.status_html(display.Headline("", "")))
        self._strip_text = ""
        self._strip_shown: display.Headline | None = None
        self._strip_since: tuple | None = None  # (a new word, the scenario time it came)
        self.page_style = gui.add_html("")  # the projector preset's page style, or empty
        self.big = False
        """The projector preset: the page's and the figures' text larger."""
        self._links = link_spans(self.robot)
        panel_folders.build(self, gui, setup)
        self.commands: list = []
        """The keyboard shortcuts' command handles (none in presenter mode)."""
        if presenter is None:
            panel_folders.commands(self, gui)
        if presenter is not None:  # the shared panel as viewers see it
            for handle in self._handles.values():
                handle.disabled = True

    # ------------------------------------------------------------------ controls
    def _on(self, handle, control: Control, convert=lambda v: v):
        """Register ``handle`` and record its new values (``convert``-ed) in the inputs."""
        self._register(handle, control)
        key, put = control.key, self.inputs.put

        @handle.on_update
        async def _(event) -> None:
            if event.client_id is None:  # the loop wrote this value back
                return
            try:
                value = convert(handle.value)
            except (TypeError, ValueError):  # let the session reject it, with a message
                value = handle.value
            put(key, value)

        return handle

    def _click(self, handle, control: Control, value=True):
        """Register a button and record ``value`` in the inputs on each click."""
        self._register(handle, control)

        @handle.on_click
        async def _(event) -> None:
            self.inputs.put(control.key, value)

        return handle

    def _register(self, handle, control: Control) -> None:
        """Let ``control``'s values for ``handle`` through the gate; note its state."""
        uuid = handle._impl.uuid
        self._handles[uuid] = handle
        self._keys[uuid] = control.key
        self.actual_disabled[uuid] = bool(handle.disabled)
        if self.gate is not None:
            self.gate.add_control(handle, control, self.inputs)

    def controls(self) -> list:
        """The handles of every control (what the gate checks)."""
        return list(self._handles.values())

    def set_disabled(self, handle, disabled: bool) -> None:
        """Disable or enable a control (presenter mode: for the browsers that drive)."""
        uuid = handle._impl.uuid
        if self.presenter is None:
            if handle.disabled != disabled:  # an unchanged prop still costs viser's setter
                handle.disabled = disabled
        elif self.actual_disabled.get(uuid) != disabled:
            self.actual_disabled[uuid] = disabled
            self.presenter.restate_drivers()

    def _mode_labels(self) -> tuple[str, ...]:
        return tuple(self.mode_labels[m] for m in self._mode_keys)

    def set_projector(self, on: bool) -> None:
        """The projector preset on the page (panels, strip, why, figures) or off; the
        figures follow at the next :meth:`show`."""
        if bool(on) != self.big:
            self.big = bool(on)
            # Presenter mode: each browser's page is its own (app.live.ownview).
            css = display.projector_css(self.big and self.presenter is None)
            self.page_style.content = css
            self.page_style_copy.content = css.replace('id="tc-projector"',
                                                       'id="tc-projector-figure"')
            self._figure_key = "projector"  # the placeholder too is drawn again

    # ------------------------------------------------------------------ updates
    def _control_values(self, view: View) -> list[tuple[object, object]]:
        """(control, the value the view's state gives it) for every state control."""
        st, segs = view.controls, self.robot.segments
        c, c2 = st.contact, st.second
        pairs: list[tuple[object, object]] = [
            (self.magnitude, round(c.magnitude * 2) / 2),
            (self.phi, float(round(math.degrees(c.phi)))),
            (self.tilt, float(round(math.degrees(c.tilt)))),
            (self.segment, self._segment_options[c.segment]),
            (self.t_fraction, round(c.t / segs[c.segment].length, 2)),
        ]
        for i, sl in enumerate(self.joint_sliders):
            rev = self._joint_units[i]
            v = math.degrees(view.q[i]) if rev else view.q[i]
            pairs.append((sl, float(np.clip(round(v, 1 if rev else 3), sl.min, sl.max))))
        pairs += [(handle, C.setting(key).to_panel(getattr(st.settings, key)))
                  for key, handle in self.settings_handles.items()]
        pairs += [
            (self.second_on, st.second_on),
            (self.magnitude2, round(c2.magnitude * 2) / 2),
            (self.phi2, float(round(math.degrees(c2.phi)))),
            (self.segment2, self._segment_options[c2.segment]),
            (self.t_fraction2, round(c2.t / segs[c2.segment].length, 2)),
        ]
        return pairs

    def controls_differ(self, view: View) -> bool:
        """Whether any control shows another value than the view's state (a sync that
        ran between a control's message and its apply wrote the old value back)."""
        return any(h.value != v for h, v in self._control_values(view))

    def sync_controls(self, view: View) -> None:
        """Write the view's state into the controls (after snaps, resets, random...)."""
        for handle, value in self._control_values(view):
            if handle.value != value:  # viser skips an equal value too, after its setter
                handle.value = value
        self._moving = view.mode == "moving"
        self.play.label = "Stop moving arm" if self._moving else "Play moving arm"
        if view.mode in self._mode_keys:
            self.mode.value = self.mode_labels[view.mode]
        index = view.controls.replay_index
        if index is not None and self._replay_labels:
            self.touch.value = self._replay_labels[index]
        self.disable_ignored(view.controls.ignored)

    def disable_ignored(self, ignored: frozenset) -> None:
        """Disable the controls the current mode ignores (:attr:`app.live.modes.Mode.ignored`),
        enable the other ones any mode may ignore."""
        self._ignored = ignored
        refused = {C.SECOND_ON.key, C.TWO_CONTACTS.key} if self._two_why else set()
        refused |= self._dependent  # settings the other settings make do nothing
        for uuid, handle in self._handles.items():
            key = self._keys[uuid]
            if ignores(IGNORABLE, key):
                self.set_disabled(handle, ignores(ignored, key) or key in refused)

    def _show_off(self, view: View) -> None:
        """Disable the settings the others make do nothing (the budget under the profile
        search, the force model under DIRECT, the method under the cone) and say why at the
        top of the Estimator folder, with what the mode leaves off."""
        if view.controls is None:
            return
        off = dependent_off(view.controls.settings)
        dependent = frozenset(off)
        if self._two_why:  # the estimator refuses two contacts here (robot, cone)
            off[C.TWO_CONTACTS.key] = self._two_why
        labels = {k: C.setting(k).label for k in off}
        text = off_lines(view.mode, off, labels)
        if text != self._off_text:
            self.off_line.content = text
            self._off_text = text
        if dependent != self._dependent:
            self._dependent = dependent
            self.disable_ignored(view.controls.ignored)

    def _show_two_why(self, view: View) -> None:
        """The second contact's why-not line and switches, when the refusal changes (the
        cone model switched on or off)."""
        why = view.two_note if view.mode == "static" else self._two_why
        if why == self._two_why:
            return
        self._two_why = why
        self.two_why.content = two_line(why)
        self.disable_ignored(view.controls.ignored if view.controls else self._ignored)

    def show(self, view: View, *, update_ms: float | None = None) -> None:
        """Readouts, heat map and plots of a view."""
        texts = readouts(view)
        truth = view.truth if view.replay is None else None  # replay: the touched link's text
        for label, who in (("True link", truth), ("Est. link", view.estimate)):
            if who is not None:
                texts[label] = link_name(self.robot, who.segment)
        est = view.estimate
        if est is not None and len(est.contacts) > 1:
            texts["Est. link 2"] = link_name(self.robot, est.contacts[1].segment)
        for label, text in texts.items():
            box = self.readouts[label]
            if box.value != text:  # viser skips an equal value too, after its setter
                box.value = text
        if update_ms is not None:
            self.update_time.value = f"{update_ms:.1f}"
        self._show_why(view, texts, self._show_strip(view, texts))
        self._show_figure(view)
        caption = figure_caption(view)
        if caption != self._caption_text:
            self.caption.content = caption
            self._caption_text = caption
        self._show_two_why(view)
        self._show_off(view)
        note = ""
        if view.replay is not None:
            note = f"{view.replay.note}  \nSource: `{view.replay.source_file}`"
        if note != self._note_text:
            self.replay_note.content = note
            self._note_text = note
        if view.mode != self._intro_mode:
            self.intro.content = intro(view.mode, self.robot.name, self.who,
                                       self.presenter is None)
            self._intro_mode = view.mode
        self._show_errors(view)
        sim_time = "" if view.sim_time is None else f"{view.sim_time:.2f}"
        if self.sim_time.value != sim_time:  # cleared once the scenario stops
            self.sim_time.value = sim_time
        if view.log is not None and self.log_seek is not None:
            self._show_log(view)
        show_live(self, view)

    def _show_errors(self, view: View) -> None:
        """The errors over time (a zero line once when they are cleared)."""
        t, loc, ang, amp = view.history
        if len(t):
            self.errors_plot.data = (t, loc, ang, amp)
            self._errors_shown = True
        elif self._errors_shown:
            z = np.zeros(1)
            self.errors_plot.data = (z, z, z, z)
            self._errors_shown = False

    def _show_why(self, view: View, texts: dict[str, str], h: display.Headline) -> None:
        """The why in full under the mode row: the reason in short sentences (or the
        strip's line), the replay's touch, the contacts' count, the log's detection."""
        extra = []
        if view.message and view.message != texts["Reason"]:  # beside a reason of its own
            extra.append(("Note", view.message))
        if h.detail:
            extra.append(("Touch", h.detail))
        if view.max_contacts > 1:
            extra.append(("Contacts", texts["Contacts"]))
        if view.log is not None and view.estimate is not None:  # (else: the reason says it)
            extra.append(("Detection", log_readouts(view)["Detection"]))
        content = why_html(texts["Reason"], h.why, tuple(extra))
        if content != self._why_text:
            self.why.content = content
            self._why_text = content

    @property
    def headline(self) -> display.Headline | None:
        """The strip's headline as shown (None before the first): what framing keeps the
        arm clear of (app.live.follow.strip_top)."""
        return self._strip_shown

    def _show_strip(self, view: View, texts: dict[str, str]) -> display.Headline:
        """The status strip: written only when its text changes. Returns its headline.
        On the moving arm a new word waits :data:`STRIP_HOLD` of scenario time (its last
        headline shown till then), so that the strip does not flicker."""
        h = self._held(view, headline_of(view, texts))
        strip = display.status_html(h, FIGURE_WIDTH, PANEL_WIDTH)
        if strip != self._strip_text:
            self.status_strip.content = strip
            self.status_copy.content = display.status_html(
                h, FIGURE_WIDTH, PANEL_WIDTH, copy=True
            )
            self._strip_text = strip
        return h

    def _held(self, view: View, h: display.Headline) -> display.Headline:
        """The strip's headline under the hysteresis rule (:data:`STRIP_HOLD`)."""
        shown, t = self._strip_shown, view.sim_time
        if view.mode != "moving" or t is None or shown is None or h.word == shown.word:
            self._strip_shown, self._strip_since = h, None
            return h
        if self._strip_since is None or self._strip_since[0] != h.word:
            self._strip_since = (h.word, t)  # a new word: held from now
        if t - self._strip_since[1] >= STRIP_HOLD:
            self._strip_shown, self._strip_since = h, None
            return h
        return shown

    def _show_figure(self, view: View) -> None:
        """The landscape figure; a grey placeholder once when there is none (Landscape off,
        no torque), so no stale profile stays."""
        land = view.landscape
        if land is None:
            if self._figure_key is not None:
                self.figure.content = self._sized(
                    lambda big: display.landscape_svg(None, None, self._links, big=big))
                self._figure_key = None
            return
        rp, tr, est = view.replay, view.truth, view.estimate
        self.figure.content = self._sized(lambda big: display.landscape_svg(
            view.image,
            land,
            self._links,
            true_s=tr.s if tr is not None and rp is None else None,
            est_s=est.s if est is not None else None,
            true_span=rp.true_span if rp is not None else None,
            big=big,
        ) + (pair_figure(view, self._links, big) if view.pair_map is not None else ""))
        self._figure_key = view.update_id

    def _show_timeline(self, info) -> None:
        """The log's timeline (seconds, contacts, the current sample) and the contacts'
        menu (a new log: new options, registered with the gate)."""
        starts = tuple(c[0] for c in info.contacts)
        if starts != self._contact_starts or not self._timeline_text:
            self._contact_starts = starts
            options = (panel_folders.PICK if starts else "No contact found",) + tuple(
                f"Contact {n}: {a:.2f} to {b:.2f} s" for n, (_, _, a, b) in enumerate(
                    info.contacts, 1))
            self.log_contact.options = options
            self._register(self.log_contact, C.Control("log_contact", "Go to contact",
                                                       C.DROPDOWN, options=options))
        svg = self._sized(lambda big: display.timeline_svg(info, big))
        if svg != self._timeline_text:
            self.log_timeline.content = svg
            self._timeline_text = svg

    def _sized(self, draw) -> str:
        """A figure ``draw(big)`` at the projector preset's size or the normal one; both in
        presenter mode, where each browser picks its own (:func:`app.live.display.dual_figure`)."""
        if self.presenter is None:
            return draw(self.big)
        return display.dual_figure(draw(False), draw(True))

    def _show_log(self, view: View) -> None:
        """The timeline's position and the log readouts of a log view (a new log, e.g.
        another Franka touch, gets its own slider range)."""
        info = view.log
        if self._log_seek_control.hi != info.count - 1:
            self._log_seek_control = replace(C.LOG_SEEK, hi=float(info.count - 1))
            self._register(self.log_seek, self._log_seek_control)
            self.log_seek.max = float(info.count - 1)
            self.log_intro.content = log_intro(info)
        if (self._log_time_control.lo, self._log_time_control.hi) != info.span:
            lo, hi = info.span
            self._log_time_control = replace(C.LOG_TIME, lo=lo, hi=hi)
            self._register(self.log_time, self._log_time_control)
            self.log_time.min, self.log_time.max = lo, hi
        if self.log_seek.value != info.index:
            self.log_seek.value = float(info.index)
        self._log_playing = info.playing
        label = "Pause log" if info.playing else "Play log"
        if self.log_play.label != label:
            self.log_play.label = label
        self._show_timeline(info)
        for name, text in log_readouts(view).items():
            self.log_readouts[name].value = text
        table = log_torque_table(view)
        if table != self._log_table:
            self.log_torques.content = table
            self._log_table = table
