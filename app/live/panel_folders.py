"""How the panel's tabs and folders are built: one function per folder, each adding its
controls (from the control table, :mod:`app.live.controls`) to a :class:`app.live.gui.Panel`
from the session's :class:`~app.live.records.PanelSetup` alone.

Each function keeps the handles it makes on the panel (``panel.magnitude``, ...), registers
them (:meth:`app.live.gui.Panel._on`, the gate) and records inputs through the panel's
:class:`app.live.gui.Inputs`; none reads the session.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from app.live import controls as C
from app.live import display
from app.live.controls import DROPDOWN, JOINT_KEY, SLIDER, Control, add
from app.live.pagejs import page_script_html
from app.live.panel_live import live_folder
from app.live.panel_text import intro, joint_range, link_name, log_intro, two_line, why_html
from app.live.readouts import LOG_READOUT_LABELS, READOUT_HINTS, READOUT_LABELS
from app.live.records import PanelSetup

__all__ = ["build"]

FIGURE_WIDTH = 440  # [px] the docked landscape panel (the figure scales to it)
ERROR_COLOURS = (display.PALETTE["blue"], display.PALETTE["purple"], display.PALETTE["green"])
"""Location, direction, amplitude error lines (Okabe-Ito; none is the estimate's orange)."""
ERRORS_PADDING = (18, 10, 4, 4)
"""[px] The errors plot's padding (top, right, bottom, left) around its axes: a tick at the
top of an axis is drawn centred on it, half above the plot (uPlot's own top padding is 0
here, and cut the top ticks in half)."""


_HANDLE_NAMES = {"direct_maxeval": "budget", "snr_db": "snr", "landscape": "landscape_on"}
"""The panel attributes of the settings whose handle is not named by its key (older names
the tests read); every other setting's handle is ``panel.<key>``."""


def build(p, gui, setup: PanelSetup) -> None:
    """Every tab and folder of panel ``p`` on ``gui``, and the docked figure panel."""
    p.page_script = gui.add_html(page_script_html())  # hotkeys anywhere, timeline clicks
    tabs = gui.add_tab_group()
    with tabs.add_tab("Overview"):
        overview_tab(p, gui, setup)
    with tabs.add_tab("Contact"):
        contact_folder(p, gui, setup)
        second_folder(p, gui, setup)
    with tabs.add_tab("Estimator"):
        settings_folder(p, gui, setup)
    with tabs.add_tab("Joints"):
        joints_folder(p, gui, setup)
    with tabs.add_tab("Moving arm"):
        moving_folder(p, gui, setup)
    with tabs.add_tab("Replay"):
        replay_folder(p, gui, setup)
        if setup.log is None:  # a Franka touch as a log, where the touches are
            log_folder(p, gui, setup)
    with tabs.add_tab("View"):
        view_tab(p, gui)
    figure_panel(p, gui)


def overview_tab(p, gui, setup: PanelSetup) -> None:
    """What the app is, the mode, the status line and the readouts."""
    p.intro = gui.add_markdown(intro(setup.mode, setup.robot.name, p.who, p.presenter is None))
    p._intro_mode = setup.mode
    mode_row(p, gui, setup)
    p.why = gui.add_html(why_html(""))  # the why in full, wrapped (the strip has one line)
    p._why_text = ""
    if setup.log is not None:  # the log decides what is shown: its timeline before readouts
        log_folder(p, gui, setup)
    live_folder(p, gui, setup)  # --live: pause, scrub, keeping up, the timeline (up front too)
    with gui.add_folder("Readouts"):
        p.readouts = {
            label: gui.add_text(label, initial_value="", disabled=True,
                                hint=READOUT_HINTS.get(label))
            for label in READOUT_LABELS
        }
        p.update_time = gui.add_text(
            "Update time (ms)",
            initial_value="",
            disabled=True,
            hint="Server time of the previous update: inputs, simulation, estimate, "
            "landscape, scene and panel messages",
        )


def mode_row(p, gui, setup: PanelSetup) -> None:
    """The Mode dropdown: the modes this session can show."""
    p.replay_available, p.replay_message = setup.replay_available, setup.replay_message
    p._mode_keys = tuple(name for name, _ in setup.modes)
    mode = Control("mode", "Mode", DROPDOWN, options=p._mode_labels())
    p.mode = add(
        gui,
        mode,
        p.mode_labels[setup.mode],
        disabled=len(p._mode_keys) == 1,
        hint="Simulated contact: set a contact and watch the estimate. Moving arm: the "
        "obstacle scenario (lwr7, panda). Franka replay: real touches on a Panda "
        "(--robot panda, needs the franka_contacts data). Log replay: a recorded log "
        "on a timeline (--log FILE)",
    )
    p._on(p.mode, mode, lambda v: p._mode_keys[p._mode_labels().index(v)])
    p._replay_labels = setup.replay_labels


def contact_folder(p, gui, setup: PanelSetup) -> None:
    """The first contact: |F|, direction, tilt, link, place along it, random, reset."""
    robot, c = setup.robot, setup.controls.contact
    with gui.add_folder("Contact"):
        p.magnitude = p._on(add(gui, C.MAGNITUDE, c.magnitude, hint=C.MAGNITUDE.hint),
                            C.MAGNITUDE)
        p.phi = p._on(add(gui, C.PHI, round(math.degrees(c.phi)), hint=C.PHI.hint), C.PHI,
                      C.PHI.to_model)
        p.tilt = p._on(add(gui, C.TILT, 0.0, hint=C.TILT.hint), C.TILT, C.TILT.to_model)
        p._segment_options = tuple(link_name(robot, k) for k in range(len(robot.segments)))
        link = Control(C.SEGMENT_KEY, "Link", DROPDOWN, options=p._segment_options)
        p.segment = p._on(add(gui, link, p._segment_options[c.segment]), link,
                          lambda v: p._segment_options.index(v))
        p.t_fraction = p._on(
            add(gui, C.T_FRACTION, round(c.t / robot.segments[c.segment].length, 2)),
            C.T_FRACTION,
        )
        p._click(add(gui, C.RANDOM), C.RANDOM)
        p._click(add(gui, C.RESET, color="gray"), C.RESET)


def second_folder(p, gui, setup: PanelSetup) -> None:
    """The second contact: its switch, link, place, direction and |F| (its gizmo is in
    the scene); a line saying why it is off where the estimator refuses two."""
    robot, st = setup.robot, setup.controls
    c, why = st.second, st.two_refusal
    with gui.add_folder("Second contact"):
        p.two_why = gui.add_markdown(two_line(why))
        p.second_on = p._on(add(gui, C.SECOND_ON, st.second_on, disabled=bool(why),
                                hint=C.SECOND_ON.hint), C.SECOND_ON)
        link = Control(C.SEGMENT2_KEY, "Link₂", DROPDOWN, options=p._segment_options)
        p.segment2 = p._on(add(gui, link, p._segment_options[c.segment]), link,
                           lambda v: p._segment_options.index(v))
        p.t_fraction2 = p._on(
            add(gui, C.T_FRACTION2, round(c.t / robot.segments[c.segment].length, 2)),
            C.T_FRACTION2)
        p.phi2 = p._on(add(gui, C.PHI2, round(math.degrees(c.phi))), C.PHI2, C.PHI2.to_model)
        p.magnitude2 = p._on(add(gui, C.MAGNITUDE2, c.magnitude), C.MAGNITUDE2)
    p._two_why = why


def settings_folder(p, gui, setup: PanelSetup) -> None:
    """Every setting of the control table (:data:`app.live.controls.ESTIMATOR_GROUP`), its
    initial value the session's, its values recorded in the model's unit."""
    st = setup.controls
    with gui.add_folder("Estimator and noise"):
        p.off_line = gui.add_markdown("")  # why the disabled controls do nothing here
        p._off_text = ""
        p._dependent: frozenset = frozenset()
        for c in C.in_group(C.ESTIMATOR_GROUP):
            extra = {"hint": c.hint} if c.hint else {}
            if c.key == C.TWO_CONTACTS.key:
                extra["disabled"] = bool(st.two_refusal)
            handle = add(gui, c, c.to_panel(getattr(st.settings, c.key)), **extra)
            p.settings_handles[c.key] = p._on(handle, c, c.to_model)
            setattr(p, _HANDLE_NAMES.get(c.key, c.key), handle)


def joints_folder(p, gui, setup: PanelSetup) -> None:
    """One slider per joint (degrees or metres, inside its limits) and the random pose."""
    with gui.add_folder("Joints"):
        p.joint_sliders = []
        p._joint_units = []
        for i, j in enumerate(setup.joints):
            lo, hi, step, unit = joint_range(j)
            joint = Control((JOINT_KEY, i), f"{j.name} ({unit})", SLIDER, lo, hi, step)
            q = setup.q[i]
            value = float(np.clip(math.degrees(q) if j.revolute else q, lo, hi))
            sl = add(gui, joint, round(value, 1 if j.revolute else 3))
            p._on(sl, joint, math.radians if j.revolute else float)
            p.joint_sliders.append(sl)
            p._joint_units.append(j.revolute)
        p._click(add(gui, C.RANDOM_POSE), C.RANDOM_POSE)


def moving_folder(p, gui, setup: PanelSetup) -> None:
    """Play / stop, speed, loop and the scenario's time."""
    ok = "moving" in p._mode_keys
    with gui.add_folder("Moving arm", expand_by_default=ok):
        p.play = add(gui, C.PLAY, disabled=not ok, hint=setup.moving_hint)
        p._moving = False
        p._register(p.play, C.PLAY)

        @p.play.on_click
        async def _(event) -> None:
            p.inputs.put(C.PLAY.key, not p._moving)

        p.speed = p._on(add(gui, C.SPEED, setup.controls.moving_speed), C.SPEED)
        p.loop = p._on(add(gui, C.LOOP, setup.controls.moving_loop), C.LOOP)
        p.sim_time = gui.add_text("Scenario time (s)", initial_value="", disabled=True)


def replay_folder(p, gui, setup: PanelSetup) -> None:
    """The Franka replay's controls: touch dropdown, previous / next, the note (or why
    the replay is unavailable)."""
    labels, ok, inputs = p._replay_labels, p.replay_available, p.inputs
    with gui.add_folder("Franka replay", expand_by_default=ok):
        p.replay_info = gui.add_markdown(p.replay_message if ok else f"**{p.replay_message}**")
        options = labels if labels else ("(no data)",)
        touch = Control("touch", "Touch", DROPDOWN, options=options)
        index = setup.controls.replay_index
        p.touch = add(gui, touch, options[index if index is not None else 0], disabled=not ok,
                      hint="Recorded touch: the touched link, the source file and the joint "
                      "configuration number")
        if ok:
            p._register(p.touch, touch)

        @p.touch.on_update
        async def _(event) -> None:
            if event.client_id is None or p.touch.value not in labels:
                return
            inputs.put("touch", labels.index(p.touch.value))

        p.touch_prev = add(gui, C.TOUCH_PREV, disabled=not ok)
        p.touch_next = add(gui, C.TOUCH_NEXT, disabled=not ok)
        if ok:
            p._register(p.touch_prev, C.TOUCH_PREV)
            p._register(p.touch_next, C.TOUCH_NEXT)
        p.touch_prev.on_click(_stepper(inputs, C.TOUCH_PREV.key, -1))
        p.touch_next.on_click(_stepper(inputs, C.TOUCH_NEXT.key, +1))
        p.replay_note = gui.add_markdown("")
    p._note_text = ""


def _stepper(inputs, key, delta: int):
    """A click callback that adds ``delta`` to ``key``'s pending count (clicks add up)."""

    async def on_click(event) -> None:
        inputs.add(key, delta)

    return on_click


PICK = "Pick a contact"
"""The contacts menu's first option (the others seek to a contact)."""


def log_folder(p, gui, setup: PanelSetup) -> None:
    """The log replay's timeline (sample slider, play / pause, step back / forward,
    speed) and its readouts: time, sample, detection, measured vs explained torques.
    With a log (``--log FILE``), or the Franka touches (each one a log)."""
    p.log_seek = None
    info = setup.log
    if info is None and not p.replay_available:
        return
    inputs = p.inputs
    with gui.add_folder("Log replay", expand_by_default=True):
        p.log_timeline = gui.add_html("")  # in seconds, its contacts marked (display)
        p._timeline_text = ""
        span = info.span if info is not None else (0.0, 1.0)
        p._log_time_control = replace(C.LOG_TIME, lo=span[0], hi=span[1])
        p.log_time = p._on(gui.add_number(
            C.LOG_TIME.label, span[0], min=span[0], max=span[1], step=C.LOG_TIME.step,
            hint="Seek to a log time: type it, or click the timeline above"),
            p._log_time_control)
        p.log_contact = gui.add_dropdown("Go to contact", (PICK,),
                                         hint="Seek to a contact the detector found")
        p._contact_starts: tuple[int, ...] = ()

        @p.log_contact.on_update
        async def _(event) -> None:
            labels = p.log_contact.options
            if event.client_id is None or p.log_contact.value not in labels:
                return
            i = labels.index(p.log_contact.value) - 1  # the first option: PICK
            if 0 <= i < len(p._contact_starts):
                inputs.put(C.LOG_SEEK.key, float(p._contact_starts[i]))
                p.log_contact.value = PICK  # the same contact can be picked again

        p.log_intro = gui.add_markdown(
            log_intro(info) if info is not None else "Replay a Franka touch as a "
            "log: its rows on the timeline, tared from its rest rows."
        )
        if p.replay_available:
            p._click(add(gui, C.TOUCH_LOG, hint="The touch of *Franka replay* (else the "
                         "first), sample by sample"), C.TOUCH_LOG)
        count = info.count if info is not None else 2
        p._log_seek_control = replace(C.LOG_SEEK, hi=float(count - 1))
        p.log_seek = p._on(add(gui, p._log_seek_control, 0.0, hint="Timeline: the sample shown"),
                           p._log_seek_control, int)
        p.log_play = add(gui, C.LOG_PLAY, hint="Play at the log's rate x the speed")
        p._register(p.log_play, C.LOG_PLAY)
        p._log_playing = False

        @p.log_play.on_click
        async def _(event) -> None:
            inputs.put(C.LOG_PLAY.key, not p._log_playing)

        for control, delta in ((C.LOG_BACK, -1), (C.LOG_FORWARD, +1)):
            handle = add(gui, control)
            p._register(handle, control)
            handle.on_click(_stepper(inputs, control.key, delta))
        p.log_speed = p._on(add(gui, C.LOG_SPEED, 1.0), C.LOG_SPEED)
        p.log_readouts = {label: gui.add_text(label, initial_value="", disabled=True)
                          for label in LOG_READOUT_LABELS}
        p.log_torques = gui.add_markdown("")
    p._log_table = ""


def view_tab(p, gui) -> None:
    """Display settings of this browser's scene: link opacity, the projector preset, the
    camera."""
    p.opacity = p._on(add(gui, C.OPACITY, 0.8), C.OPACITY)
    p.projector = p._on(
        add(gui, C.PROJECTOR, False, hint="Thicker arrows, larger points and labels: "
            "readable on a projector from the back of the room"),
        C.PROJECTOR,
    )
    p._click(add(gui, C.FRAME, hint="Point the camera at the arm and the contact (hotkey F)"),
             C.FRAME)


def figure_panel(p, gui) -> None:
    """A panel docked at the left edge: the landscape figure and the errors over time,
    in view without scrolling."""
    p.figure_panel = gui.add_panel()
    with p.figure_panel.add_tab("Landscape"):
        # The strip's copy: on screen while the control panel is collapsed.
        p.status_copy = gui.add_html("")
        # The projector preset's page style, here too: a collapsed panel takes its own away.
        p.page_style_copy = gui.add_html("")
        p.figure = gui.add_html(display.landscape_svg(None, None, p._links))
        p.caption = gui.add_markdown("")  # what the figure draws (panel_text.figure_caption)
        p._caption_text = ""
    with p.figure_panel.add_tab("Errors over time"):
        errors_plot(p, gui)
    p.figure_panel.dock_left()
    p.figure_panel.set_width(FIGURE_WIDTH)
    p._figure_key = None


def errors_plot(p, gui) -> None:
    """The errors since the last onset: one axis per unit (mm, deg, %)."""
    z = np.zeros(1)
    units = ("location (mm)", "direction (deg)", "amplitude (%)")
    p.errors_plot = gui.add_uplot(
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
        padding=ERRORS_PADDING,
    )
    p._errors_shown = False


HOTKEYS = "R random contact, P play / stop the moving arm, N / B next / previous touch, " \
    "F frame the arm"
"""The keyboard shortcuts of :func:`commands`, as the panel's lines name them."""


def _play(p) -> None:
    """P: play or pause the log in the log replay, else play or stop the moving arm."""
    if p._intro_mode == "log" and p.log_seek is not None:
        p.inputs.put(C.LOG_PLAY.key, not p._log_playing)
    else:
        p.inputs.put(C.PLAY.key, not p._moving)


def commands(p, gui, owner: int | None = None) -> list:
    """Keyboard shortcuts (viser's command palette) for the common actions, on ``gui``
    (``owner``: a presenter's ``client.gui``, its commands its own at the gate). Returns
    the command handles (also kept in ``p.commands``)."""
    put, add_step = p.inputs.put, p.inputs.add
    made = []
    for label, key, action in (
        ("Random contact", "R", lambda: put(C.RANDOM.key, True)),
        ("Play / pause: the log in the log replay, else the moving arm", "P",
         lambda: _play(p)),
        ("Next touch (replay)", "N", lambda: add_step(C.TOUCH_NEXT.key, +1)),
        ("Previous touch (replay)", "B", lambda: add_step(C.TOUCH_PREV.key, -1)),
        ("Frame the arm", "F", lambda: put(C.FRAME.key, True)),
    ):
        cmd = gui.add_command(label, hotkey=key)
        if owner is None:  # a presenter's go with its browser (Presenter.left)
            p.commands.append(cmd)
        made.append(cmd)
        if p.gate is not None:
            p.gate.add_command(cmd, label, owner)

        @cmd.on_trigger
        async def _(event, action=action) -> None:
            action()

    return made
