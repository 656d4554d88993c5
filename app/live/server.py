"""The app: a viser server, its sessions, and the one loop that acts on them.

Shared mode (the default): one :class:`~app.live.session.Session` drawn on ``server.scene`` /
``server.gui``; every browser gets the full scene and panel on connect, and whatever one
person does (a teacher dragging the contact) everyone sees. Per-client mode: each browser
gets its own session, scene and panel (``client.scene`` / ``client.gui``), made when it
connects and dropped when it leaves.

Threads: viser's callbacks only record inputs (:class:`app.live.gui.Inputs`, latest wins). One
loop (:meth:`ContactApp.run`, or :meth:`ContactApp.step` in tests) owns every session: it
takes each session's pending inputs, applies them, updates, and draws the view inside
``atomic()``. When idle it probes which links can be located at the current pose. In the
moving-arm mode, and while a log plays, it ticks at 30 Hz. With ``replay=True``
(``--replay-franka``) every session starts in the Franka replay (real Panda touches,
:mod:`app.franka.replay`); with ``log=`` (``--log FILE``) in the log replay
(:mod:`app.live.logmode`); with ``live=`` (``--live``) in the live view of one shared
:class:`app.live.livefeed.LiveFeed` (it ticks at 30 Hz while it shows).

Every message a browser sends passes :class:`app.live.guard.Gate` before viser acts on it: a
value outside its control's definition (:mod:`app.live.controls`) is refused (one log line) and
never reaches the session or another browser. With ``control_key`` (presenter mode,
:mod:`app.live.presenter`) only browsers that came with the key may change the shared session.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from app.live.controls import DRAG2_KEY, FRAME, PROJECTOR, self_synced
from app.live.follow import follow, follow_due, strip_top
from app.live.framing import frame
from app.live.guard import MAX_CLIENT_SESSIONS, MAX_CLIENTS, MAX_MESSAGE, Gate, capped_server
from app.live.gui import Inputs, Panel
from app.live.netaddr import browser_urls, check_host
from app.live.ownview import OwnViews
from app.live.presenter import Presenter
from app.live.scene import ArmScene, camera_frame
from app.live.session import LANDSCAPE_SIZE, Session, View
from app.recording.stop import StopFlag
from app.robots import camera_of

__all__ = ["Binding", "ContactApp", "MOVING_RATE"]

MOVING_RATE = 30.0  # [Hz] frames of the moving-arm mode (the paper's rate)
NOTE_HOLD = 0.5  # [s] a refused or clamped value's note stays in the Reason this long
IDLE_PROBE_DELAY = 0.15  # [s] a pose must rest this long before the observability probe runs

log = logging.getLogger(__name__)


@dataclass
class Binding:
    """A session and what shows it: scene, panel, inputs, an optional recorder."""

    session: Session
    scene: ArmScene
    panel: Panel
    inputs: Inputs
    owner: object
    """``server`` or the ``ClientHandle`` (for ``atomic()``)."""
    client_id: int | None
    recorder: object | None = None
    last_view: View | None = None
    last_input: float = 0.0
    last_probe: float = 0.0
    note: str = ""
    """The gate's latest note (a refused or clamped value) and when it came [s, monotonic]."""
    note_time: float = 0.0
    followed: dict = field(default_factory=dict)
    """client id -> the points of interest and labels its camera was last checked against
    (app.live.follow)."""
    framed: dict = field(default_factory=dict)
    """client id -> when its camera was last framed to follow [s, monotonic]."""
    sizes: dict = field(default_factory=dict)
    """client id -> its 3D view's width as the loop last saw it [px]."""
    label_state: tuple = ()
    """The 3D labels as the loop last saw them (shown, text, scale)."""
    follow_at: float = 0.0
    """When to look again at a camera that was framed too recently [s, monotonic; 0: no]."""
    stage_times: deque = field(default_factory=lambda: deque(maxlen=2000))
    """(apply, session stages..., scene, gui, total) per update [s], for benchmarks."""


def _follow_drag(handle, inputs: Inputs, key, held: str) -> None:
    """A contact handle's drags into ``inputs``: its position under ``key``, the
    ``inputs.<held>`` flag True while it is held (the scene then leaves it where the person
    holds it), and a "drag_end" on release. async: phases arrive in order (viser runs async
    callbacks on its loop)."""

    @handle.on_update
    async def _(event) -> None:
        if event.phase == "start":
            setattr(inputs, held, True)
        inputs.put(key, np.array(handle.position, dtype=float))
        if event.phase == "end":
            setattr(inputs, held, False)
            inputs.put("drag_end", True)


class ContactApp:
    """The browser app.

    Args:
        robot: robot name or MJCF path.
        host, port: where the viser server listens.
        snr_db: initial noise level [dB] (None: noise off).
        seed: seeds noise and random contacts.
        per_client: one session per browser instead of one shared session.
        record: path of a Rerun ``.rrd`` file to record to (per-client: one file per
            browser, ``NAME-client<ID>.rrd``).
        verbose: let viser print its connection messages.
        replay: start every session in the Franka replay (needs ``robot="panda"`` and the
            franka_contacts data; :class:`app.live.session.ReplayUnavailable` otherwise, raised
            before a port opens).
        replay_data: the franka_contacts folder or csv (default: the data's default place).
        log: a :class:`app.live.logmode.LogTimeline`: every session starts in its replay.
        control_key: presenter mode (shared session only): only browsers that open
            :attr:`control_url` (which carries this key) may change anything; the others
            watch (:mod:`app.live.presenter`). None: every browser may drive.
        live: a started :class:`app.live.livefeed.LiveFeed` (``--live``): every session starts
            in the live view of it (one feed for all; the caller stops it).
        max_clients: browsers at once (None: :data:`app.live.guard.MAX_CLIENTS`, or
            :data:`~app.live.guard.MAX_CLIENT_SESSIONS` per client); one more is turned away.

    Every message from a browser passes :class:`app.live.guard.Gate` first: values outside a
    control's definition never reach the session or another browser.
    """

    def __init__(
        self,
        robot: str | Path = "lwr7",
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        snr_db: float | None = 40.0,
        seed: int = 0,
        per_client: bool = False,
        record: str | Path | None = None,
        verbose: bool = False,
        replay: bool = False,
        replay_data: str | Path | None = None,
        control_key: str | None = None,
        log=None,
        max_clients: int | None = None,
        live=None,
    ):
        if control_key is not None and per_client:
            raise ValueError(
                "control_key: presenter mode is for the shared session; with per_client=True "
                "every browser drives its own arm (expected control_key=None)"
            )
        self.presenter = Presenter(control_key) if control_key is not None else None
        self.own_views: OwnViews | None = None
        """Each browser's own view (presenter mode: :mod:`app.live.ownview`)."""
        self.robot = robot
        self.replay = bool(replay)
        self.replay_data = replay_data
        self.log = log
        self.live = live
        self.snr_db = snr_db
        self.seed = int(seed)
        self.per_client = bool(per_client)
        self.record = Path(record) if record is not None else None
        self.errors: list[str] = []
        """Tracebacks of exceptions the loop caught (it keeps running)."""
        self._stop = StopFlag()  # set by the SIGTERM handler too: no lock
        self._wake = threading.Event()
        self._loop_thread: threading.Thread | None = None
        self._lock = threading.Lock()  # guards _joined / _left
        self._joined: list = []
        self._left: list[int] = []
        self.bindings: dict[object, Binding] = {}
        self.updates = 0
        # Fail early (bad robot) before a server opens a port.
        probe = Session(robot, snr_db=snr_db, seed=seed, replay_data=replay_data, log=log,
                        live=live)
        if self.replay:
            probe.start_replay()
        self.moving_available = _moving_available(probe)
        check_host(host)  # an address not on this machine: fail now, not hang in viser
        # Incoming messages capped far below viser's 50 MB (app.live.guard.MAX_MESSAGE).
        self.server = capped_server(MAX_MESSAGE, host=host, port=port, verbose=verbose)
        self.host, self.port = host, self.server.get_port()
        if self.presenter is not None:
            self.presenter.server, self.presenter.wake = self.server, self._wake
        cap = MAX_CLIENT_SESSIONS if self.per_client else MAX_CLIENTS
        self.gate = Gate(self.server, self.presenter, MAX_MESSAGE,
                         cap if max_clients is None else max_clients)
        self._configure_page(probe)
        if self.per_client:
            self.server.on_client_connect(self._on_connect)
            self.server.on_client_disconnect(self._on_disconnect)
        else:
            self.bindings[None] = self._bind(self.server, None, probe)
            if self.presenter is not None:
                shared = self.bindings[None]
                self.presenter.attach(self.server, self.gate, shared.panel)
                self.own_views = OwnViews(self.server, self.gate, self.presenter, shared.scene)

    def _configure_page(self, probe: Session) -> None:
        """The scene's lights, the panel's theme and the initial camera (the robot
        profile's)."""
        sc = self.server.scene
        sc.configure_environment_map(None)  # faster first frame under software GL
        sc.configure_default_lights(enabled=True, cast_shadow=False)
        # Without the environment map the default lights leave the links dark.
        sc.add_light_hemisphere(
            "/lights/hemisphere",
            sky_color=(255, 255, 255),
            ground_color=(120, 120, 130),
            intensity=1.6,
        )
        # Medium: room for the docked landscape panel and the 3D view at 1280 x 720.
        self.server.gui.configure_theme(control_width="medium", show_share_button=False)
        self.server.gui.main_panel.dock_right()
        cam = self.server.initial_camera
        cam.position, cam.look_at = camera_of(probe.profile, probe.robot.is_planar)

    @property
    def url(self) -> str:
        """The address to open on this machine (``[::1]``-style for IPv6)."""
        return browser_urls(self.host, self.port)[0]

    @property
    def urls(self) -> list[str]:
        """Every address a browser can open (all interfaces for 0.0.0.0 / ::)."""
        return browser_urls(self.host, self.port)

    @property
    def control_url(self) -> str | None:
        """The presenter's address (presenter mode), None otherwise."""
        return None if self.presenter is None else self.presenter.control_url(self.url)

    # ------------------------------------------------------------------ sessions
    def _on_connect(self, client) -> None:
        with self._lock:
            self._joined.append(client)
        self._wake.set()

    def _on_disconnect(self, client) -> None:
        with self._lock:
            self._left.append(client.client_id)
        self._wake.set()

    def _bind(self, owner, client_id, session: Session | None = None) -> Binding:
        if session is None:
            session = Session(
                self.robot,
                snr_db=self.snr_db,
                seed=self.seed + (client_id or 0),
                replay_data=self.replay_data,
                log=self.log,
                live=self.live,
            )
            if self.replay:
                session.start_replay()
        inputs = Inputs(self._wake)
        scene = ArmScene(owner.scene, session)
        panel = Panel(
            owner.gui,
            session.setup(),
            inputs,
            moving_available=self.moving_available,
            shared=client_id is None,
            gate=self.gate,
            presenter=self.presenter if client_id is None else None,
        )
        self.gate.add_gizmo(scene.tip_handle, owner.scene._owner_id)
        for handle, key, held in ((scene.handle, "drag", "dragging"),
                                  (scene.handle2, DRAG2_KEY, "dragging2")):
            self.gate.add_gizmo(handle, owner.scene._owner_id)
            _follow_drag(handle, inputs, key, held)

        tip = scene.tip_handle

        @tip.on_update
        async def _(event) -> None:
            if event.phase == "start":
                inputs.turning = True
            inputs.put("turn", np.array(tip.position, dtype=float))
            if event.phase == "end":
                inputs.turning = False
                # Once more after the hold is released, so that an update the loop may
                # already have taken (still "turning") is followed by one that puts the
                # handle back at the new arrow's tail.
                inputs.put("turn", np.array(tip.position, dtype=float))

        recorder = self._recorder(session, client_id)
        b = Binding(
            session=session,
            scene=scene,
            panel=panel,
            inputs=inputs,
            owner=owner,
            client_id=client_id,
            recorder=recorder,
        )
        self._update(b, {}, first=True)
        return b

    def _recorder(self, session: Session, client_id: int | None):
        if self.record is None:
            return None
        from app.recording import RunRecorder  # lazily: rerun is only needed with --record

        path = self.record
        if client_id is not None:
            path = path.with_name(f"{path.stem}-client{client_id}{path.suffix or '.rrd'}")
        name = "shared session" if client_id is None else f"client {client_id}"
        return RunRecorder(
            path,
            session.robot,
            application_id="torque-contact",
            recording_name=f"{session.robot.name} app, {name}",
            landscape_shape=LANDSCAPE_SIZE,
        )

    # ------------------------------------------------------------------ one update
    def _update(self, b: Binding, changes: dict, first: bool = False) -> View:
        t0 = time.perf_counter()
        s = b.session
        changes.pop("drag_end", None)
        opacity = changes.pop("opacity", None)
        projector = changes.pop(PROJECTOR.key, None)
        frame = changes.pop(FRAME.key, None)
        mode_before = b.last_view.mode if b.last_view is not None else None
        note = changes.pop("note", None)  # the gate refused or clamped a value
        now = time.monotonic()
        if note:
            b.note, b.note_time = note, now
        elif b.note and now - b.note_time < NOTE_HOLD and not s.message:
            # The gate puts its note before viser hands the (clamped) value to the callback:
            # when the loop takes the two in separate passes, the value's pass would clear
            # the Reason before anyone could read it. Hold the note a moment.
            note = b.note
        if note:  # shown with the batch's own problems
            s.message = note
        out = s.step(changes)
        view, problems = out.view, [*out.problems, *([note] if note else [])]
        if note and out.problems:
            view = replace(view, message="; ".join(problems))
        t2 = time.perf_counter()
        t1 = t0 + view.timings.get("apply", 0.0)
        if b.recorder is not None:
            try:
                _log_changes(b, changes, problems, out.events)
            except Exception:
                self.errors.append(traceback.format_exc())
        with b.owner.atomic():
            if opacity is not None:
                b.scene.set_opacity(float(opacity))
            if projector is not None:
                b.scene.set_projector(bool(projector))
                b.panel.set_projector(bool(projector))
            if first or s.observability is not None:
                b.scene.show_observability(s.observability.status if s.observability else None)
            b.scene.show(view, dragging=b.inputs.dragging, turning=b.inputs.turning,
                         dragging2=b.inputs.dragging2)
            t3 = time.perf_counter()
            # Controls follow the state unless this batch came from those controls alone. A
            # sync can also have run between another control's message and its apply (viser
            # sets a control's value before the callback records it), writing the old value
            # back for every browser: once nothing is pending, any control that disagrees
            # with the state is written again, so no update is lost.
            if (
                first
                or view.message
                or _needs_sync(changes, problems)
                or out.events
                or view.mode == "moving"
                or (not b.inputs.pending() and b.panel.controls_differ(view))
            ):
                b.panel.sync_controls(view)
            prev = b.stage_times[-1][-1] if b.stage_times else None
            b.panel.show(view, update_ms=None if prev is None else 1e3 * prev)
        t4 = time.perf_counter()
        b.stage_times.append(
            (
                t1 - t0,
                view.timings.get("sim", 0.0),
                view.timings.get("estimate", 0.0),
                view.timings.get("landscape", 0.0) + view.timings.get("image", 0.0),
                t3 - t2,
                t4 - t3,
                t4 - t0,
            )
        )
        b.last_view = view
        if first and b.client_id is None:
            self._frame_initial(view)
        elif first or frame or view.mode != mode_before:
            self._frame_cameras(b, view)
        else:
            self._follow(b, view)
        self.updates += 1
        if b.recorder is not None:
            self._log(b, view)
        return view

    def _frame_initial(self, view: View) -> None:
        """The camera a new browser starts with: the arm and the contact in view."""
        cam = self.server.initial_camera
        cam.position, cam.look_at = camera_frame(view, cam.fov)

    def _frame_cameras(self, b: Binding, view: View) -> None:
        """Point the cameras of the browsers showing ``b`` at the arm and the contact (the
        Frame command, a mode change)."""
        if b.client_id is None:  # and the browsers that connect later
            self._frame_initial(view)
        clients = [b.owner] if b.client_id is not None else self.server.get_clients().values()
        for client in clients:
            try:
                cam = client.camera
                position, look_at = frame(view, cam, b.scene, strip_top(b, cam))  # labels too
                client.camera.position = position
                client.camera.look_at = look_at
            except (AssertionError, ValueError):  # not yet sent its first camera
                continue

    def _follow(self, b: Binding, view: View) -> None:
        """Frame the cameras that lost the contact or the estimate (:func:`follow`)."""
        if b.inputs.dragging or b.inputs.turning or b.inputs.dragging2:
            return  # the person's own hand moves them
        clients = [b.owner] if b.client_id is not None else self.server.get_clients().values()
        follow(b, view, clients)

    def _log(self, b: Binding, view: View) -> None:
        try:
            b.recorder.log_step(
                view.update_id,
                q=view.q,
                tau_measured=view.tau_measured,
                estimate=view.estimate,
                sim_time=view.sim_time,
                truth=view.truth,
                landscape=view.landscape if view.landscape is not None else False,
                event=view.event if view.event in _TRACKING_EVENTS else None,
                second_truth=view.truths[1] if len(view.truths) > 1 else None,
                pair_landscape=view.pair_map is not None,
            )
        except Exception:  # a recorder failure must not stop the app
            self.errors.append(traceback.format_exc())
            b.recorder = None

    # ------------------------------------------------------------------ the loop
    def step(self, timeout: float = 0.0) -> int:
        """One pass of the loop: wait up to ``timeout`` [s] for input, then act on every
        session with pending input (or a playing scenario). Returns the updates made."""
        moving = any(b.session.animating for b in self.bindings.values())
        if moving:
            timeout = min(timeout, 1.0 / MOVING_RATE)
        follow = [b.follow_at for b in self.bindings.values() if b.follow_at]
        if follow:  # a camera to look at again (app.live.follow)
            timeout = min(timeout, max(0.0, min(follow) - time.monotonic()))
        if self.presenter is not None and (self.presenter.busy() or self.own_views.busy()):
            timeout = min(timeout, 0.05)  # roles wait for each browser's panel to go out
        if timeout > 0:
            self._wake.wait(timeout)
        self._wake.clear()
        with self._lock:
            joined, self._joined = self._joined, []
            left, self._left = self._left, []
        for cid in left:
            b = self.bindings.pop(cid, None)
            if b is not None:
                for handle in [*b.panel.controls(), *b.panel.commands]:
                    self.gate.remove_control(handle)
                self.gate.remove_gizmos(str(cid))
            if b is not None and b.recorder is not None:
                b.recorder.close()
        for client in joined:
            if client.client_id in left or client.client_id in self.gate.away:
                continue  # gone, or turned away (too many browsers)
            try:
                self.bindings[client.client_id] = self._bind(client, client.client_id)
            except Exception:
                self.errors.append(traceback.format_exc())
                log.exception("could not set up client %s", client.client_id)
        if self.presenter is not None:
            try:
                self.presenter.tick()
                self.own_views.tick()
            except Exception:
                self.errors.append(traceback.format_exc())
                log.exception("presenter roles failed")
        n = 0
        now = time.perf_counter()
        for b in list(self.bindings.values()):
            changes = b.inputs.take()
            if changes:
                b.last_input = now
            if changes or b.session.animating:
                try:
                    self._update(b, changes)
                    n += 1
                except Exception:
                    self.errors.append(traceback.format_exc())
                    log.exception("update failed")
        for b in list(self.bindings.values()):  # a camera framed too recently, a new
            clients = [b.owner] if b.client_id is not None else list(
                self.server.get_clients().values())
            if b.last_view is not None and follow_due(b, clients):  # browser, new labels
                self._follow(b, b.last_view)
        # Idle: probe which links can be located, once the pose has rested a moment.
        for b in list(self.bindings.values()):
            s = b.session
            if b.inputs.pending() or now - b.last_input < IDLE_PROBE_DELAY:
                continue
            busy = s.moving or s.mode == "live"  # a pose that changes by itself
            if s.observability_stale() and (not busy or now - b.last_probe > 0.5):
                try:
                    b.last_probe = now
                    s.probe_observability()
                    with b.owner.atomic():
                        b.scene.show_observability(s.observability.status)
                except Exception:
                    self.errors.append(traceback.format_exc())
                    log.exception("observability probe failed")
        return n

    def run(self) -> None:
        """Run the loop until :meth:`stop` (or Ctrl-C in the caller)."""
        self._loop_thread = threading.current_thread()
        while not self._stop.is_set():
            self.step(timeout=0.25)

    def stop(self) -> None:
        """End the loop after its current step; safe from a signal handler. Only another
        thread wakes the loop: on its own thread (a handler's) nothing waits, and the wake
        event's set could wait forever for the lock an interrupted wait/clear holds."""
        self._stop.set()
        if threading.current_thread() is not self._loop_thread:
            self._wake.set()

    def close(self) -> None:
        self.stop()
        for b in self.bindings.values():
            if b.recorder is not None:
                try:
                    b.recorder.close()
                except Exception:
                    self.errors.append(traceback.format_exc())
                b.recorder = None
        self.server.stop()

    # ------------------------------------------------------------------ helpers for tests
    def shared(self) -> Binding:
        """The shared binding (shared mode) or the first client's."""
        return next(iter(self.bindings.values()))


_TRACKING_EVENTS = ("onset", "release", "global", "local", "second_onset", "second_release")
_SELF_SYNCED = self_synced()


def _log_changes(b: Binding, changes: dict, problems: list[str], events: tuple[str, ...]
                 ) -> None:
    """Mode changes and rejected inputs as text-log lines of ``b``'s recording."""
    s = b.session
    if "reset" in events:
        b.recorder.log_event("reset: home pose, default contact and settings", "INFO")
    if "moving_started" in events:
        post = s.scenario.post
        b.recorder.log_obstacle(
            "post", center=post.pos, radius=post.radius, length=post.height
        )
        b.recorder.log_event("moving arm: obstacle scenario started", "INFO")
    if "moving_stopped" in events:
        b.recorder.log_event("moving arm stopped", "INFO")
    if "replay_stopped" in events or "replay_touch" in events:
        if s.replay_index is None:
            b.recorder.log_event("Franka replay stopped", "INFO")
        else:
            info = s.replay_info()
            b.recorder.log_event(f"Franka replay: {info.label}: {info.note}", "INFO")
    for key in ("method", "tracking", "noise_on", "snr_db", "direct_maxeval"):
        if key in changes:
            b.recorder.log_event(f"{key} = {getattr(s.settings, key)!r}", "INFO")
    for p in problems:
        b.recorder.log_event(f"input rejected: {p}", "WARN")


def _needs_sync(changes: dict, problems: list[str]) -> bool:
    """Whether the controls must be rewritten from the state after this batch (a snap, a
    reset, a random contact or a rejected value changed what they show)."""
    if problems:
        return True
    for key in changes:
        if isinstance(key, tuple):  # a joint slider: the contact moves but no control does
            continue
        if key not in _SELF_SYNCED:
            return True
    return False


def _moving_available(session: Session) -> bool:
    return not session.modes["moving"].unavailable()
