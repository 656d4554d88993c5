"""The control panel of one session: controls that record what the person wants, readouts.

Callbacks only *record* the latest value of a control in :class:`Inputs` (latest wins:
events that arrive faster than the app handles them are merged, never queued); the app's
single loop takes the batch, applies it to the :class:`app.live.session.Session` and calls
:meth:`Panel.show` with the resulting view. Values the loop writes back into controls
(after a snap, a reset, ...) come with ``client_id=None`` and are ignored by the callbacks.

Works on ``server.gui`` (every browser shares the panel) or ``client.gui`` (one browser).
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np

from app.live import controls as C
from app.live import display, pairmap
from app.live.controls import (
    BUDGET,
    DRAG_KEY,
    DROPDOWN,
    FORCE_MODEL,
    FRAME,
    JOINT_KEY,
    LANDSCAPE,
    LOG_BACK,
    LOG_FORWARD,
    LOG_PLAY,
    LOG_SEEK,
    LOG_SPEED,
    LOOP,
    MAGNITUDE,
    METHOD,
    NOISE_ON,
    OPACITY,
    PHI,
    PLAY,
    PROJECTOR,
    RANDOM,
    RANDOM_POSE,
    RESET,
    SEGMENT_KEY,
    SLIDER,
    SNR,
    SPEED,
    T_FRACTION,
    TILT,
    TOUCH_LOG,
    TOUCH_NEXT,
    TOUCH_PREV,
    TRACKING,
    Control,
    add,
)
from app.live.modes import IGNORABLE, ignores
from app.live.presenter import VIEW_ONLY_LINE
from app.live.session import (
    LOG_READOUT_LABELS,
    READOUT_HINTS,
    READOUT_LABELS,
    Session,
    View,
    log_readouts,
    log_torque_table,
    readouts,
)

__all__ = ["Inputs", "MODE_LABELS", "Panel"]

DRAG = DRAG_KEY
DRAGGING = "dragging"
MODE_LABELS = {
    "static": "Simulated contact",
    "moving": "Moving arm",
    "replay": "Franka replay",
    "log": "Log replay",
}
"""The Mode dropdown's text of each session mode."""
FIGURE_WIDTH = 440  # [px] the docked landscape panel (the figure scales to it)
PANEL_WIDTH = 320  # [px] the control panel, docked right (viser's "medium" width)
ERROR_COLOURS = (display.PALETTE["blue"], display.PALETTE["purple"], display.PALETTE["green"])
"""Location, direction, amplitude error lines (Okabe-Ito; none is the estimate's orange)."""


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


def _joint_range(j) -> tuple[float, float, float, str]:
    """(min, max, step, unit) of a joint's slider, inside the joint's limits."""
    if j.revolute:
        lo = math.ceil(math.degrees(j.lower) * 10) / 10
        hi = math.floor(math.degrees(j.upper) * 10) / 10
        return lo, hi, 0.1, "deg"
    lo = math.ceil(j.lower * 1000) / 1000
    hi = math.floor(j.upper * 1000) / 1000
    return lo, hi, 0.001, "m"


def _who(presenter: bool, shared: bool) -> str:
    if presenter:
        return "everyone connected sees the same arm; the presenter moves it"
    if shared:
        return "everyone connected sees and moves the same arm"
    return "this browser has its own arm"


_LEGEND = (
    "Black arrow: true force; orange: estimate; pink: rival explanations; cyan line: "
    "where along the arm the contact could be (flat valleys, the noise interval)."
)


def _intro(mode: str, robot: str, who: str, hotkeys: bool = True) -> str:
    """The Overview's first lines: what this mode shows and what the person can do
    (``hotkeys``: the keyboard shortcuts exist, i.e. not in presenter mode)."""
    if mode == "replay":
        keys = " (hotkeys N / B)" if hotkeys else ""
        what = (
            f"**{robot}, Franka replay**: recorded touches on a real Panda. Pick a touch in "
            f"*Replay*{keys}; the touched link is highlighted, only the link is known (no "
            "true point or force). Orange arrow: the estimate."
        )
    elif mode == "log":
        what = (
            f"**{robot}, log replay**: a recorded log on a timeline (*Log replay*: the Sample "
            "slider, play / pause, step). The arm in its logged pose; only the torques are "
            "known (no true point or force). Orange arrow: the estimate of each sample."
        )
    elif mode == "moving":
        keys = ", hotkey P" if hotkeys else ""
        what = (
            f"**{robot}, moving arm**: the arm follows a trajectory into a post; the "
            f"estimator tracks the contact live (*Moving arm*: play / stop{keys}). " + _LEGEND
        )
    else:
        keys = " (hotkey R: random contact)" if hotkeys else ""
        what = (
            f"**{robot}**: drag the gizmo on the arm (it snaps onto the surface), or use "
            f"*Contact*{keys}. " + _LEGEND
        )
    return f"{what} Session: {who}."


def _link_spans(robot) -> list[tuple[str, float, float]]:
    """(body name, s_lo, s_hi) of each body along the backbone (a body's segments merged):
    the one name the figure uses for a link."""
    out: list[tuple[str, float, float]] = []
    b = robot.s_bounds
    for k, seg in enumerate(robot.segments):
        if out and out[-1][0] == seg.body:
            out[-1] = (seg.body, out[-1][1], float(b[k + 1]))
        else:
            out.append((seg.body, float(b[k]), float(b[k + 1])))
    return out


def _link_name(robot, k: int) -> str:
    """A segment's name as the panel writes it everywhere: its body's name, with the
    segment number only where the body has several (e.g. the Panda's link5)."""
    body = robot.segments[k].body
    if sum(seg.body == body for seg in robot.segments) > 1:
        return f"{body} (segment {k})"
    return body


def _headline(view: View, texts: dict[str, str]) -> display.Headline:
    """The status strip's word and line for a view (replay: right or wrong link, and why)."""
    est = view.estimate
    codes = est.codes if est is not None else ()
    where = f"on {est.body}" if est is not None else ""  # the body: the figure's link names
    count = 0 if view.max_contacts == 1 or est is None else len(est.contacts)
    if count == 2:
        where = "on " + " and ".join(c.body for c in est.contacts)
        locs = [f"{e[0]:.0f}" for e in view.contact_errors if e is not None]
        if len(locs) == 2:
            where += f": {locs[0]} and {locs[1]} mm from the nearest truth"
    elif view.errors is not None:
        where += (
            f": {texts['Location error (mm)']} mm and {texts['Direction error (deg)']}° "
            "from the truth"
        )
    rp = view.replay
    if rp is None:
        return display.headline(view.status, view.reason, codes, where, count)
    detail = f"touch {rp.index + 1}/{rp.count}: {rp.true_body} touched"
    if est is not None and rp.estimated_link == rp.true_link:
        where, detail = f"on {est.body}, the touched link (right)", ""
    elif est is not None:
        where = f"on {est.body}, but {rp.true_body} was touched (wrong link)"
        detail = f"touch {rp.index + 1}/{rp.count}: estimate on {est.body}, {rp.true_body} touched"
        lo, hi = rp.true_span
        if any(a <= hi and b >= lo for a, b in [*est.valleys, est.interval] if b > a):
            detail += "; the touched link lies inside the flat stretch"
    h = display.headline(view.status, view.reason, codes, where)
    if h.word == "LOCATED" and not detail:
        return h
    return display.Headline(h.word, h.why, detail)


def _two_line(why: str) -> str:
    """The second contact folder's first line: what it does, or why it is off."""
    if why:
        return f"**Unavailable here:** {why}"
    return ("A second push with its own gizmo; both true forces are black, the estimates "
            "orange (labelled estimate 1 / 2), rival pairs pink.")


def _pair_figure(view: View, links) -> str:
    """The (s1, s2) landscape of a view with two estimated contacts (its SVG)."""
    est = view.estimate
    a, b = est.contacts[0], est.contacts[1]
    truths = view.truths
    return display.pair_svg(
        pairmap.pair_image(view.pair_map), links,
        true_pairs=((truths[0].s, truths[1].s),) if len(truths) == 2 else (),
        estimate=(a.s, b.s),
        rivals=tuple((x.s, y.s) for x, y in est.rival_pairs),
    )


def _log_intro(info) -> str:
    """The log replay folder's first line: the log, its length, effort and tare."""
    kept = "" if info.count == info.samples else f" ({info.count} on the timeline)"
    return (
        f"**{info.label}**: {info.samples} samples{kept} over "
        f"{info.span[1] - info.span[0]:.3f} s, effort {info.effort}; tare: {info.tare}. The "
        "arm in its logged pose, the estimate of each sample."
    )


def _stepper(inputs: Inputs, key, delta: int):
    """A click callback that adds ``delta`` to ``key``'s pending count (clicks add up)."""

    async def on_click(event) -> None:
        inputs.add(key, delta)

    return on_click


class Panel:
    """Folders of controls and readouts for one session.

    Args:
        gui: ``server.gui`` or ``client.gui``.
        session: the session (read for ranges, initial values and whether the Franka
            replay can run).
        inputs: where the callbacks record changes.
        moving_available: whether the moving-arm scenario can run for this robot.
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
        session: Session,
        inputs: Inputs,
        *,
        moving_available: bool,
        shared: bool = True,
        gate=None,
        presenter=None,
    ):
        self.gui = gui
        self.session = session
        self.inputs = inputs
        robot = session.robot
        self.gate = gate
        self.presenter = presenter
        self.actual_disabled: dict[str, bool] = {}
        """uuid -> whether the session disables this control (presenter mode: the shared
        panel shows every control disabled; drivers get these states of their own)."""
        self._handles: dict[str, object] = {}
        self._keys: dict[str, object] = {}  # uuid -> the control's key

        self.who = _who(presenter is not None, shared)
        if presenter is not None:
            self.role_line = gui.add_markdown(VIEW_ONLY_LINE)
        # Fixed at the top of the window: on screen whatever the panel does.
        self.status_strip = gui.add_html(display.status_html(display.Headline("", "")))
        self._strip_text = ""
        self._links = _link_spans(robot)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Overview"):
            self._overview_tab(gui, session, moving_available)
            if session.log is not None:  # the log decides what is shown: its timeline up front
                self._log_folder(gui, session)
        with tabs.add_tab("Contact"):
            self._contact_folder(gui, session, moving_available)
        with tabs.add_tab("Estimator"):
            self._estimator_folder(gui, session, moving_available)
        with tabs.add_tab("Joints"):
            self._joints_folder(gui, session, moving_available)
        with tabs.add_tab("Moving arm"):
            self._moving_folder(gui, session, moving_available)
        with tabs.add_tab("Replay"):
            self._replay_folder(gui, session, inputs.put)
            if session.log is None:  # a Franka touch as a log, where the touches are
                self._log_folder(gui, session)
        with tabs.add_tab("View"):
            self._view_tab(gui)
        self._figure_panel(gui, session, moving_available)
        self.commands: list = []
        """The keyboard shortcuts' command handles (none in presenter mode)."""
        if presenter is None:
            self._commands(gui)
        if presenter is not None:  # the shared panel as viewers see it
            for handle in self._handles.values():
                handle.disabled = True

    def _overview_tab(self, gui, session: Session, moving_available: bool) -> None:
        """What the app is, the mode, the status line and the readouts."""
        self.intro = gui.add_markdown(
            _intro(session.mode, session.robot.name, self.who, self.presenter is None)
        )
        self._intro_mode = session.mode
        self._mode_row(gui, session, moving_available)
        self._readouts_folder(gui, session, moving_available)

    def _view_tab(self, gui) -> None:
        """Display settings of this browser's scene: link opacity, the projector preset, the
        camera."""
        self.opacity = self._on(add(gui, OPACITY, 0.8), OPACITY)
        self.projector = self._on(
            add(gui, PROJECTOR, False, hint="Thicker arrows, larger points and labels: "
                "readable on a projector from the back of the room"),
            PROJECTOR,
        )
        self._click(add(gui, FRAME, hint="Point the camera at the arm and the contact "
                        "(hotkey F)"), FRAME)

    def _figure_panel(self, gui, session: Session, moving_available: bool) -> None:
        """A panel docked at the left edge: the landscape figure and the errors over time,
        in view without scrolling."""
        self.figure_panel = gui.add_panel()
        with self.figure_panel.add_tab("Landscape"):
            # The strip's copy: on screen while the control panel is collapsed.
            self.status_copy = gui.add_html("")
            self.figure = gui.add_html(display.landscape_svg(None, None, self._links))
            gui.add_markdown(
                "Heat map: dark = the torques are explained (0°), bright = not (180°, √ "
                "scale). Black dots: samples the search evaluated; white ring: true "
                "contact (replay: white bars over the touched link); orange ×: estimate; "
                "pink ×: rivals. Two contacts estimated: the (s₁, s₂) map below it (the "
                "best pair of forces at each pair of points)."
            )
        with self.figure_panel.add_tab("Errors over time"):
            self._errors_folder(gui, session, moving_available)
        self.figure_panel.dock_left()
        self.figure_panel.set_width(FIGURE_WIDTH)
        self._figure_key = None

    def _commands(self, gui) -> None:
        """Keyboard shortcuts (viser's command palette) for the common actions."""
        put, add_step = self.inputs.put, self.inputs.add
        for label, key, action in (
            ("Random contact", "R", lambda: put(RANDOM.key, True)),
            ("Play / stop the moving arm", "P", lambda: put("moving", not self._moving)),
            ("Next touch (replay)", "N", lambda: add_step("touch_step", +1)),
            ("Previous touch (replay)", "B", lambda: add_step("touch_step", -1)),
            ("Frame the arm", "F", lambda: put(FRAME.key, True)),
        ):
            cmd = gui.add_command(label, hotkey=key)
            self.commands.append(cmd)
            if self.gate is not None:
                self.gate.add_command(cmd, label)

            @cmd.on_trigger
            async def _(event, action=action) -> None:
                action()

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


    def _mode_row(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's mode part."""
        self.replay_available, self.replay_message = session.replay_status()
        self._mode_keys = tuple(
            m
            for m, ok in (
                ("static", True),
                ("moving", moving_available),
                ("replay", self.replay_available),
                ("log", session.log is not None or self.replay_available),
            )
            if ok
        )
        mode = Control("mode", "Mode", DROPDOWN, options=self._mode_labels())
        self.mode = add(
            gui,
            mode,
            MODE_LABELS[session.mode],
            disabled=len(self._mode_keys) == 1,
            hint="Simulated contact: set a contact and watch the estimate. Moving arm: the "
            "obstacle scenario (lwr7). Franka replay: real touches on a Panda "
            "(--robot panda, needs the franka_contacts data). Log replay: a recorded log "
            "on a timeline (--log FILE)",
        )
        self._on(self.mode, mode, lambda v: self._mode_keys[self._mode_labels().index(v)])
        self._replay_labels = session.replay_labels()

    def _readouts_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's readouts part."""
        with gui.add_folder("Readouts"):
            self.readouts = {
                label: gui.add_text(
                    label, initial_value="", disabled=True, hint=READOUT_HINTS.get(label)
                )
                for label in READOUT_LABELS
            }
            self.update_time = gui.add_text(
                "Update time (ms)",
                initial_value="",
                disabled=True,
                hint="Server time of the previous update: inputs, simulation, estimate, "
                "landscape, scene and panel messages",
            )

    def _contact_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's contact part."""
        robot = session.robot
        c = session.contact
        with gui.add_folder("Contact"):
            self.magnitude = self._on(
                add(gui, MAGNITUDE, c.magnitude, hint="Force magnitude; 0 = no contact"),
                MAGNITUDE,
            )
            self.phi = self._on(
                add(
                    gui,
                    PHI,
                    round(math.degrees(c.phi)),
                    hint="Force direction about the link axis (turns the point around the link)",
                ),
                PHI,
                math.radians,
            )
            self.tilt = self._on(
                add(
                    gui,
                    TILT,
                    0.0,
                    hint="Turn the force away from radial within the plane normal to the link: "
                    "breaks the method's assumption (frictionless, radial force)",
                ),
                TILT,
                math.radians,
            )
            self._segment_options = tuple(
                _link_name(robot, k) for k in range(len(robot.segments))
            )
            link = Control(SEGMENT_KEY, "Link", DROPDOWN, options=self._segment_options)
            self.segment = self._on(
                add(gui, link, self._segment_options[c.segment]),
                link,
                lambda v: self._segment_options.index(v),
            )
            self.t_fraction = self._on(
                add(gui, T_FRACTION, round(c.t / robot.segments[c.segment].length, 2)),
                T_FRACTION,
            )
            self._click(add(gui, RANDOM), RANDOM)
            self._click(add(gui, RESET, color="gray"), RESET)
        self._second_folder(gui, session)

    def _second_folder(self, gui, session: Session) -> None:
        """The second contact: its switch, link, place, direction and |F| (its gizmo is in
        the scene); a line saying why it is off where the estimator refuses two."""
        robot, c = session.robot, session.second
        why = session.two_refusal()
        with gui.add_folder("Second contact"):
            self.two_why = gui.add_markdown(_two_line(why))
            self.second_on = self._on(
                add(gui, C.SECOND_ON, session.second_on, disabled=bool(why),
                    hint="A second push (its own gizmo): both are simulated, the estimator "
                    "runs with max_contacts=2"), C.SECOND_ON)
            link = Control(C.SEGMENT2_KEY, "Link₂", DROPDOWN, options=self._segment_options)
            self.segment2 = self._on(add(gui, link, self._segment_options[c.segment]), link,
                                     lambda v: self._segment_options.index(v))
            self.t_fraction2 = self._on(
                add(gui, C.T_FRACTION2, round(c.t / robot.segments[c.segment].length, 2)),
                C.T_FRACTION2)
            self.phi2 = self._on(add(gui, C.PHI2, round(math.degrees(c.phi))), C.PHI2,
                                 math.radians)
            self.magnitude2 = self._on(add(gui, C.MAGNITUDE2, c.magnitude), C.MAGNITUDE2)
        self._two_why = why

    def _estimator_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's estimator part."""
        st = session.settings
        with gui.add_folder("Estimator and noise"):
            self.method = self._on(
                add(
                    gui,
                    METHOD,
                    st.method,
                    hint="profile: phi eliminated exactly; direct: the paper's DIRECT over "
                    "(s, phi)",
                ),
                METHOD,
            )
            self.force_model = self._on(
                add(
                    gui,
                    FORCE_MODEL,
                    st.force_model,
                    hint="normal: the paper's (no friction, the radius drops out); cone: "
                    "experimental, the force may lean off the normal (friction 0.5); "
                    "slower (its heat map most)",
                ),
                FORCE_MODEL,
            )
            self.budget = self._on(
                add(gui, BUDGET, st.direct_maxeval, hint="DIRECT objective evaluations"),
                BUDGET,
                int,
            )
            self.tracking = self._on(
                add(
                    gui,
                    TRACKING,
                    st.tracking,
                    hint="On: est.update (global on onset, then local steps). Off: est.estimate",
                ),
                TRACKING,
            )
            self.noise_on = self._on(add(gui, NOISE_ON, st.noise_on), NOISE_ON)
            self.snr = self._on(
                add(gui, SNR, st.snr_db, hint="sigma = rms(tau) / 10^(SNR/20); 20 dB: rms/10"),
                SNR,
            )
            self.landscape_on = self._on(
                add(gui, LANDSCAPE, st.landscape, hint="Compute the heat map and profile"),
                LANDSCAPE,
            )
            self.two_contacts = self._on(
                add(gui, C.TWO_CONTACTS, st.two_contacts, disabled=bool(session.two_refusal()),
                    hint="max_contacts=2 with one simulated contact too: one should stay one "
                    "(on anyway while the second contact is)"),
                C.TWO_CONTACTS,
            )

    def _errors_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The errors since the last onset: one axis per unit (mm, deg, %)."""
        z = np.zeros(1)
        units = ("location (mm)", "direction (deg)", "amplitude (%)")
        self.errors_plot = gui.add_uplot(
            data=(z, z, z, z),
            series=(
                {"label": "t (s)"},
                *(
                    {"label": u, "stroke": c, "width": 2, "scale": u.split()[0]}
                    for u, c in zip(units, ERROR_COLOURS, strict=True)
                ),
            ),
            scales={"x": {"time": False}, **{u.split()[0]: {"auto": True} for u in units}},
            axes=(
                {"label": "t since onset (s)"},
                *(
                    {"label": u, "scale": u.split()[0], "stroke": c, "side": side}
                    for u, c, side in zip(units, ERROR_COLOURS, (3, 1, 1), strict=True)
                ),
            ),
            title="Errors since the last onset (tracking mode, moving arm)",
            aspect=1.3,
        )
        self._errors_shown = False

    def _joints_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's joints part."""
        with gui.add_folder("Joints"):
            self.joint_sliders = []
            self._joint_units = []
            for i, j in enumerate(session.joints):
                lo, hi, step, unit = _joint_range(j)
                joint = Control((JOINT_KEY, i), f"{j.name} ({unit})", SLIDER, lo, hi, step)
                value = float(
                    np.clip(math.degrees(session.q[i]) if j.revolute else session.q[i], lo, hi)
                )
                sl = add(gui, joint, round(value, 1 if j.revolute else 3))
                self._on(sl, joint, math.radians if j.revolute else float)
                self.joint_sliders.append(sl)
                self._joint_units.append(j.revolute)
            self._click(add(gui, RANDOM_POSE), RANDOM_POSE)

    def _moving_folder(self, gui, session: Session, moving_available: bool) -> None:
        """The panel's moving arm part."""
        with gui.add_folder("Moving arm", expand_by_default=moving_available):
            self.play = add(
                gui,
                PLAY,
                disabled=not moving_available,
                hint="The arm follows a trajectory into a post (ObstacleScenario), live"
                if moving_available
                else "Needs --robot lwr7 (the scenario is made for it)",
            )
            self._moving = False
            self._register(self.play, PLAY)

            @self.play.on_click
            async def _(event) -> None:
                self.inputs.put("moving", not self._moving)

            self.speed = self._on(add(gui, SPEED, 1.0), SPEED)
            self.loop = self._on(add(gui, LOOP, True), LOOP)
            self.sim_time = gui.add_text("Scenario time (s)", initial_value="", disabled=True)

    def _log_folder(self, gui, session: Session) -> None:
        """The log replay's timeline (sample slider, play / pause, step back / forward,
        speed) and its readouts: time, sample, detection, measured vs explained torques.
        With a log (``--log FILE``), or the Franka touches (each one a log)."""
        self.log_seek = None
        log = session.log
        if log is None and not self.replay_available:
            return
        inputs = self.inputs
        with gui.add_folder("Log replay", expand_by_default=True):
            self.log_intro = gui.add_markdown(
                _log_intro(log.info()) if log is not None else "Replay a Franka touch as a "
                "log: its rows on the timeline, tared from its rest rows."
            )
            if self.replay_available:
                self._click(add(gui, TOUCH_LOG, hint="The touch of *Franka replay* (else the "
                                "first), sample by sample"), TOUCH_LOG)
            count = len(log.timeline) if log is not None else 2
            self._log_seek_control = replace(LOG_SEEK, hi=float(count - 1))
            self.log_seek = self._on(
                add(gui, self._log_seek_control, 0.0, hint="Timeline: the sample shown"),
                self._log_seek_control, int,
            )
            self.log_play = add(gui, LOG_PLAY, hint="Play at the log's rate x the speed")
            self._register(self.log_play, LOG_PLAY)
            self._log_playing = False

            @self.log_play.on_click
            async def _(event) -> None:
                inputs.put(LOG_PLAY.key, not self._log_playing)

            for control, delta in ((LOG_BACK, -1), (LOG_FORWARD, +1)):
                handle = add(gui, control)
                self._register(handle, control)
                handle.on_click(_stepper(inputs, control.key, delta))
            self.log_speed = self._on(add(gui, LOG_SPEED, 1.0), LOG_SPEED)
            self.log_readouts = {
                label: gui.add_text(label, initial_value="", disabled=True)
                for label in LOG_READOUT_LABELS
            }
            self.log_torques = gui.add_markdown("")
        self._log_table = ""

    def _show_log(self, view: View) -> None:
        """The timeline's position and the log readouts of a log view (a new log, e.g.
        another Franka touch, gets its own slider range)."""
        info = view.log
        if self._log_seek_control.hi != info.count - 1:
            self._log_seek_control = replace(LOG_SEEK, hi=float(info.count - 1))
            self._register(self.log_seek, self._log_seek_control)
            self.log_seek.max = float(info.count - 1)
            self.log_intro.content = _log_intro(info)
        if self.log_seek.value != info.index:
            self.log_seek.value = float(info.index)
        self._log_playing = info.playing
        label = "Pause log" if info.playing else "Play log"
        if self.log_play.label != label:
            self.log_play.label = label
        for name, text in log_readouts(view).items():
            self.log_readouts[name].value = text
        table = log_torque_table(view)
        if table != self._log_table:
            self.log_torques.content = table
            self._log_table = table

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
        return tuple(MODE_LABELS[m] for m in self._mode_keys)

    def _replay_folder(self, gui, session: Session, put) -> None:
        """The Franka replay's controls: touch dropdown, previous / next, the note (or why
        the replay is unavailable)."""
        labels = self._replay_labels
        ok = self.replay_available
        inputs = self.inputs
        with gui.add_folder("Franka replay", expand_by_default=ok):
            if ok:
                self.replay_info = gui.add_markdown(self.replay_message)
            else:
                self.replay_info = gui.add_markdown(f"**{self.replay_message}**")
            options = labels if labels else ("(no data)",)
            touch = Control("touch", "Touch", DROPDOWN, options=options)
            self.touch = add(
                gui,
                touch,
                options[session.replay_index if session.replay_index is not None else 0],
                disabled=not ok,
                hint="Recorded touch: the touched link, the source file and the joint "
                "configuration number",
            )

            if ok:
                self._register(self.touch, touch)

            @self.touch.on_update
            async def _(event) -> None:
                if event.client_id is None or self.touch.value not in labels:
                    return
                put("touch", labels.index(self.touch.value))

            self.touch_prev = add(gui, TOUCH_PREV, disabled=not ok)
            self.touch_next = add(gui, TOUCH_NEXT, disabled=not ok)
            if ok:
                self._register(self.touch_prev, TOUCH_PREV)
                self._register(self.touch_next, TOUCH_NEXT)

            @self.touch_prev.on_click
            async def _(event) -> None:
                inputs.add("touch_step", -1)

            @self.touch_next.on_click
            async def _(event) -> None:
                inputs.add("touch_step", +1)

            self.replay_note = gui.add_markdown("")
        self._note_text = ""

    # ------------------------------------------------------------------ updates
    def _control_values(self, session: Session) -> list[tuple[object, object]]:
        """(control, the value the session's state gives it) for every state control."""
        c = session.contact
        pairs: list[tuple[object, object]] = [
            (self.magnitude, round(c.magnitude * 2) / 2),
            (self.phi, float(round(math.degrees(c.phi)))),
            (self.tilt, float(round(math.degrees(c.tilt)))),
            (self.segment, self._segment_options[c.segment]),
            (self.t_fraction, round(c.t / session.robot.segments[c.segment].length, 2)),
        ]
        for i, sl in enumerate(self.joint_sliders):
            rev = self._joint_units[i]
            v = math.degrees(session.q[i]) if rev else session.q[i]
            pairs.append((sl, float(np.clip(round(v, 1 if rev else 3), sl.min, sl.max))))
        st = session.settings
        pairs += [
            (self.method, st.method),
            (self.force_model, st.force_model),
            (self.budget, st.direct_maxeval),
            (self.tracking, st.tracking),
            (self.noise_on, st.noise_on),
            (self.snr, st.snr_db),
            (self.landscape_on, st.landscape),
            (self.two_contacts, st.two_contacts),
            (self.second_on, session.second_on),
        ]
        c2 = session.second
        pairs += [
            (self.magnitude2, round(c2.magnitude * 2) / 2),
            (self.phi2, float(round(math.degrees(c2.phi)))),
            (self.segment2, self._segment_options[c2.segment]),
            (self.t_fraction2, round(c2.t / session.robot.segments[c2.segment].length, 2)),
        ]
        return pairs

    def controls_differ(self, session: Session) -> bool:
        """Whether any control shows another value than the session's state (a sync that
        ran between a control's message and its apply wrote the old value back)."""
        return any(h.value != v for h, v in self._control_values(session))

    def sync_controls(self, session: Session) -> None:
        """Write the session's state into the controls (after snaps, resets, random...)."""
        for handle, value in self._control_values(session):
            if handle.value != value:  # viser skips an equal value too, after its setter
                handle.value = value
        self._moving = session.moving
        self.play.label = "Stop moving arm" if session.moving else "Play moving arm"
        if session.mode in self._mode_keys:
            self.mode.value = MODE_LABELS[session.mode]
        if session.replay_index is not None and self._replay_labels:
            self.touch.value = self._replay_labels[session.replay_index]
        self.disable_ignored(session.ignored)

    def disable_ignored(self, ignored: frozenset) -> None:
        """Disable the controls the current mode ignores (:attr:`app.live.modes.Mode.ignored`),
        enable the other ones any mode may ignore."""
        refused = {C.SECOND_ON.key, C.TWO_CONTACTS.key} if self._two_why else set()
        for uuid, handle in self._handles.items():
            key = self._keys[uuid]
            if ignores(IGNORABLE, key):
                self.set_disabled(handle, ignores(ignored, key) or key in refused)

    def _show_two_why(self, view: View) -> None:
        """The second contact's why-not line and switches, when the refusal changes (the
        cone model switched on or off)."""
        why = view.two_note if view.mode == "static" else self._two_why
        if why == self._two_why:
            return
        self._two_why = why
        self.two_why.content = _two_line(why)
        self.disable_ignored(self.session.ignored)

    def show(self, view: View, *, update_ms: float | None = None) -> None:
        """Readouts, heat map and plots of a view."""
        texts = readouts(view)
        truth = view.truth if view.replay is None else None  # replay: the touched link's text
        for label, who in (("True link", truth), ("Est. link", view.estimate)):
            if who is not None:
                texts[label] = _link_name(self.session.robot, who.segment)
        est = view.estimate
        if est is not None and len(est.contacts) > 1:
            texts["Est. link 2"] = _link_name(self.session.robot, est.contacts[1].segment)
        for label, text in texts.items():
            box = self.readouts[label]
            if box.value != text:  # viser skips an equal value too, after its setter
                box.value = text
        if update_ms is not None:
            self.update_time.value = f"{update_ms:.1f}"
        self._show_strip(view, texts)
        self._show_figure(view)
        self._show_two_why(view)
        note = ""
        if view.replay is not None:
            note = f"{view.replay.note}  \nSource: `{view.replay.source_file}`"
        if note != self._note_text:
            self.replay_note.content = note
            self._note_text = note
        if view.mode != self._intro_mode:
            self.intro.content = _intro(
                view.mode, self.session.robot.name, self.who, self.presenter is None
            )
            self._intro_mode = view.mode
        t, loc, ang, amp = view.history
        if len(t):
            self.errors_plot.data = (t, loc, ang, amp)
            self._errors_shown = True
        elif self._errors_shown:
            z = np.zeros(1)
            self.errors_plot.data = (z, z, z, z)
            self._errors_shown = False
        sim_time = "" if view.sim_time is None else f"{view.sim_time:.2f}"
        if self.sim_time.value != sim_time:  # cleared once the scenario stops
            self.sim_time.value = sim_time
        if view.log is not None and self.log_seek is not None:
            self._show_log(view)

    def _show_strip(self, view: View, texts: dict[str, str]) -> None:
        """The status strip: written only when its text changes."""
        h = _headline(view, texts)
        strip = display.status_html(h, FIGURE_WIDTH, PANEL_WIDTH)
        if strip != self._strip_text:
            self.status_strip.content = strip
            self.status_copy.content = display.status_html(
                h, FIGURE_WIDTH, PANEL_WIDTH, copy=True
            )
            self._strip_text = strip

    def _show_figure(self, view: View) -> None:
        """The landscape figure; a grey placeholder once when there is none (Landscape off,
        no torque), so no stale profile stays."""
        land = view.landscape
        if land is None:
            if self._figure_key is not None:
                self.figure.content = display.landscape_svg(None, None, self._links)
                self._figure_key = None
            return
        rp, tr, est = view.replay, view.truth, view.estimate
        self.figure.content = display.landscape_svg(
            view.image,
            land,
            self._links,
            true_s=tr.s if tr is not None and rp is None else None,
            est_s=est.s if est is not None else None,
            true_span=rp.true_span if rp is not None else None,
        ) + (_pair_figure(view, self._links) if view.pair_map is not None else "")
        self._figure_key = view.update_id
