"""``python -m app`` / ``torque-contact``: the browser app.

Starts a viser server (default http://127.0.0.1:8080), prints its URL and runs until
Ctrl-C or SIGTERM, then shuts down cleanly (recording closed, port released; a second
Ctrl-C while it shuts down is ignored). A ``--host`` that is not an address of this machine
is refused at once (exit code 2). On a host other than loopback the shared session starts
in presenter mode (:mod:`app.presenter`): the server prints a control URL with a key, and
only browsers that open it may drive; ``--open-control`` lets everyone drive.
``--replay-franka`` starts on the Panda in the Franka replay mode (real recorded touches);
it exits with code 2 and says why when the franka_contacts data is missing. ``--log FILE``
starts in the log replay (:mod:`app.live.logmode`): the log is read and tared by
:mod:`app.analyze` with the same options as ``torque-contact analyze``; a log or robot that
cannot be read exits with code 2 and the reason. ``--live`` starts in the live view of a
ROS 2 robot's JointState topics (:mod:`app.live.livefeed`: ``torque-contact watch``'s
pipeline on a thread; the DDS options of :func:`add_live_arguments`); a topic, domain or
robot that does not work exits with code 2 and the reason. ``torque-contact analyze ...``
is the command line of :mod:`app.analyze.cli`.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import signal
import sys
from pathlib import Path

from app.argtypes import int_in
from app.live.netaddr import HostError, check_host, is_loopback
from app.robots import ROBOTS, UnknownRobotError, resolve_robot


def _snr(text: str) -> float | None:
    if text.strip().lower() in ("off", "none", "inf"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number of dB or 'off', got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number of dB, got {text!r}")
    return value


_port = int_in(0, 65535, "a port number in 0..65535")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="torque-contact",
        description=(
            "Live browser app: touch a simulated robot arm, watch the contact estimator "
            "(Likar & Zlajpah 2014) locate the touch from joint torques alone."
        ),
        epilog="Subcommand: `torque-contact analyze LOG... --robot ROBOT` analyzes recorded "
        "logs (CSV, rosbag2, MCAP) without the browser: contacts found, a table of estimates "
        "and a Rerun recording per log; see `torque-contact analyze --help`.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    _add_server_arguments(p)
    _add_start_arguments(p)
    _add_session_arguments(p)
    from app.analyze.cli import add_estimation_arguments, add_log_arguments

    # The analysis' own definitions: --log reads logs as `torque-contact analyze` does.
    add_log_arguments(p, when=" (--log)")
    add_estimation_arguments(p, rate=False, when=" (--log)")
    add_live_arguments(p)
    return p


def _add_server_arguments(p: argparse.ArgumentParser) -> None:
    """Where the server listens: --host, --port."""
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (0.0.0.0 lets other machines on the network in; an "
        "address that is not on this machine is refused)",
    )
    p.add_argument(
        "--port",
        type=_port,
        default=8080,
        help="port to listen on (0: any free port; if the port is taken the next free one is used "
        "and the printed URL says which)",
    )


def _add_start_arguments(p: argparse.ArgumentParser) -> None:
    """What the app starts on: --robot, --replay-franka, --log."""
    p.add_argument(
        "--robot",
        default=argparse.SUPPRESS,  # lwr7, or panda with --replay-franka (parse_args)
        help=f"robot: one of {', '.join(sorted(ROBOTS))}, or the path of an MJCF .xml "
        "whose links are cylinder/capsule geoms (default: lwr7; panda with --replay-franka)",
    )
    p.add_argument(
        "--replay-franka",
        action="store_true",
        help="start in the Franka replay: the 21 real touches on a Franka Panda "
        "(shared/data/franka_contacts, or $TORQUE_CONTACT_FRANKA_DATA) in their recorded "
        "poses with the estimate of each; implies --robot panda",
    )
    p.add_argument(
        "--log",
        type=Path,
        default=None,
        metavar="FILE",
        help="start in the log replay: a CSV file, rosbag2 folder or .mcap file recorded on "
        "--robot (an MJCF robot: a name above or an .xml), played on a timeline with the "
        "estimate of every sample; the log options below say how to read it (as for "
        "`torque-contact analyze`)",
    )


def _add_session_arguments(p: argparse.ArgumentParser) -> None:
    """How the session runs: noise, seed, recording, who may drive."""
    p.add_argument(
        "--snr-db",
        type=_snr,
        default=40.0,
        metavar="DB",
        help="initial sensor noise as a signal-to-noise ratio in dB "
        "(sigma = rms(tau) / 10^(DB/20)); 'off' starts without noise",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the noise and of the random contacts (reproducible sessions)",
    )
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="PATH.rrd",
        help="record what the session shows to a Rerun file (per-client mode: one "
        "file per browser, PATH-client<ID>.rrd); open it with `rerun PATH.rrd`",
    )
    p.add_argument(
        "--per-client",
        action="store_true",
        help="give every browser its own arm, contact and estimator; by default all "
        "browsers share one session (a teacher's drag shows up for the class)",
    )
    p.add_argument(
        "--control-key",
        default=None,
        metavar="KEY",
        help="presenter mode with this key (letters, digits, '-', '_'): only browsers that "
        "open the printed control URL may change the shared session, the others watch. On by "
        "default, with a random key, when --host is not a loopback address",
    )
    p.add_argument(
        "--open-control",
        action="store_true",
        help="no presenter mode: every browser may drive the shared session, on any --host",
    )
    p.add_argument("--verbose", action="store_true", help="print viser's connection messages")


def add_live_arguments(p: argparse.ArgumentParser) -> None:
    """``--live`` and the DDS options (as ``torque-contact watch`` has them); the topics,
    the effort and the estimation come from the log options (--topic, --effort-topic,
    --effort, --noise-std, ...)."""
    from app.analyze.cli import _positive

    g = p.add_argument_group("live from a robot (--live)")
    g.add_argument("--live", action="store_true",
                   help="start in the live view: the robot's JointState topic(s) over DDS "
                   "(--topic, default /joint_states; --effort-topic), estimated as "
                   "`torque-contact watch` does, paused and scrubbed over the last minutes")
    g.add_argument("--domain-id", "--domain", dest="domain_id", default=None, metavar="N",
                   type=int_in(0, 232, "a domain id in 0..232"),
                   help="ROS 2 domain id (default: $ROS_DOMAIN_ID, else 0)")
    g.add_argument("--qos", choices=("sensor-data", "reliable"), default="sensor-data",
                   help="reader QoS: sensor-data (best effort: matches every writer) or reliable")
    g.add_argument("--loopback", action="store_true",
                   help="keep DDS on 127.0.0.1 (unicast, no multicast); otherwise "
                   "CYCLONEDDS_URI says which network interface")
    g.add_argument("--rest-seconds", type=_positive, default=0.5, metavar="S",
                   help="[s] the tare window at the start: the arm still and untouched")
    g.add_argument("--max-lag", type=_positive, default=0.05, metavar="S",
                   help="[s] estimator time per batch of arrived samples; beyond it samples "
                   "are skipped and counted (the panel shows the count)")
    g.add_argument("--live-window", type=_positive, default=180.0, metavar="S",
                   help="[s] how far back the live view can be scrubbed")


def live_feed(args: argparse.Namespace):
    """The started :class:`app.live.livefeed.LiveFeed` of ``--live`` (its lines printed).

    Raises:
        ReplayDataMissing: no cyclonedds, or a robot / option / topic that does not work.
    """
    if importlib.util.find_spec("cyclonedds") is None:
        raise ReplayDataMissing("--live: the live source needs the cyclonedds package (pip "
                                "install 'torque-contact[live]', or '[all]')")
    from app.analyze.cli import analysis_options
    from estimator import EstimatorError

    if args.loopback:
        from app.ros.qos import use_loopback

        use_loopback()
    from app.live.livefeed import LiveFeed
    from app.ros.watch import WatchOptions

    args.tare, args.rest, args.rest_window = "none", [], 0.5  # the watch's own tare
    try:
        opts = WatchOptions(topic=args.topic or "/joint_states", effort_topic=args.effort_topic,
                            qos=args.qos, domain=args.domain_id, rest_seconds=args.rest_seconds,
                            max_lag=args.max_lag)
        feed = LiveFeed(opts, analysis_options(args), window=args.live_window,
                        say=lambda line: print(f"torque-contact: live: {line}", flush=True))
    except (EstimatorError, ValueError) as exc:
        raise ReplayDataMissing(f"--live: {exc}") from exc
    return feed.start()


class ReplayDataMissing(Exception):
    """--replay-franka without its data, or a --log that cannot be read (main exits with
    code 2)."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, checked: exits with code 2 (argparse) on a bad argument.

    Raises:
        ReplayDataMissing: ``--replay-franka`` and the franka_contacts data is not there.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "robot", None) is None:
        args.robot = "panda" if args.replay_franka else "lwr7"
    try:
        path = resolve_robot(args.robot)
    except UnknownRobotError as exc:
        parser.error(str(exc))
    if args.log is not None and args.replay_franka:
        parser.error("--log: the log replay and --replay-franka are two starts: give one")
    if args.live and (args.log is not None or args.replay_franka):
        parser.error("--live: the live view, --log and --replay-franka are three starts: give one")
    if args.replay_franka and path.resolve() != ROBOTS["panda"].resolve():
        parser.error(
            f"--replay-franka replays touches recorded on a Franka Panda: it needs --robot "
            f"panda (or no --robot), got --robot {args.robot}"
        )
    try:
        check_host(args.host)
    except HostError as exc:
        parser.error(str(exc))
    _control(parser, args)
    if args.record is not None and importlib.util.find_spec("app.recording") is None:
        parser.error("--record: the Rerun recorder (app/recording/recorder.py) is not installed")
    if args.replay_franka:
        from app.franka.data import FrankaDataError, load_touches

        try:
            load_touches()
        except FrankaDataError as exc:
            raise ReplayDataMissing(f"--replay-franka: {exc}") from exc
    return args


def _control(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Set ``args.control_key``: the given key, a new one (presenter mode by default off
    loopback), or None (open control)."""
    from app.live.presenter import Presenter, new_key

    if args.control_key is not None:
        if args.open_control or args.per_client:
            other = "--open-control" if args.open_control else "--per-client"
            parser.error(f"--control-key: presenter mode cannot go with {other}")
        try:
            Presenter(args.control_key)
        except ValueError as exc:
            parser.error(f"--{exc}")
    elif not (args.open_control or args.per_client or is_loopback(args.host)):
        args.control_key = new_key()


def app_kwargs(args: argparse.Namespace) -> dict:
    """Keyword arguments of :class:`app.server.ContactApp` for parsed arguments."""
    return dict(
        robot=args.robot,
        host=args.host,
        port=args.port,
        snr_db=args.snr_db,
        seed=args.seed,
        per_client=args.per_client,
        record=args.record,
        verbose=args.verbose,
        replay=args.replay_franka,
        control_key=args.control_key,
        log=getattr(args, "timeline", None),
        live=getattr(args, "live_feed", None),
    )


def load_log(args: argparse.Namespace):
    """The :class:`app.live.logmode.LogTimeline` of ``--log`` on ``--robot``.

    Raises:
        ReplayDataMissing: the log or the robot cannot be read (the LogError's or
            ModelError's message).
    """
    from app.analyze.cli import analysis_options, source_of
    from app.live.logmode import load_timeline
    from estimator import EstimatorError, RobotModel

    try:
        robot = RobotModel.from_mjcf(resolve_robot(args.robot))
        return load_timeline(source_of(args.log, args), analysis_options(args), robot)
    except EstimatorError as exc:
        raise ReplayDataMissing(f"--log {args.log}: {exc}") from exc


def main(argv: list[str] | None = None) -> int:
    from app.recording.stop import install

    # First: SIGINT / SIGTERM while starting are remembered, not lost in an import (the
    # server's own handlers take over once it runs).
    stop = install()
    try:
        return _main(stop, sys.argv[1:] if argv is None else argv)
    finally:
        stop.restore()


def _main(stop, argv: list[str]) -> int:
    if argv[:1] == ["analyze"]:  # `torque-contact analyze ...`: app/analyze/cli.py
        from app.analyze.cli import run as analyze_run

        return analyze_run(stop, argv[1:])
    if argv[:1] in (["watch"], ["publish"]):  # the live ROS 2 source: app/ros/cli.py
        from app.ros import cli as ros_cli

        return (ros_cli.watch_main if argv[0] == "watch" else ros_cli.publish_main)(argv[1:])
    try:
        args = parse_args(argv)
        args.timeline = load_log(args) if args.log is not None else None
        args.live_feed = live_feed(args) if args.live else None
    except ReplayDataMissing as exc:
        print(f"torque-contact: {exc}", file=sys.stderr)
        return 2
    from app.live.server import ContactApp  # imports viser, mujoco: after --help / argument errors

    try:
        app = ContactApp(**app_kwargs(args))
    except OSError as exc:
        print(f"torque-contact: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        _stop_live(args)
        return 1
    except ValueError as exc:  # bad input: a robot model that does not load (ModelError), ...
        print(f"torque-contact: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        print(f"torque-contact: {exc}", file=sys.stderr)
        _stop_live(args)
        return 1

    if stop:  # a signal while starting: stop before serving (a recording has no step)
        app.close()
        _stop_live(args)
        if args.record is not None:
            args.record.unlink(missing_ok=True)
        print(f"torque-contact: {stop.name} while starting: stopped, no recording written",
              file=sys.stderr)
        return stop.exit_code

    def on_signal(signum, frame):
        # Ask the loop to end between two steps (a KeyboardInterrupt raised at any point
        # could land inside the Rerun writer and leave its file unfinished); a second
        # Ctrl-C interrupts at once.
        app.stop()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if stop:  # one came between the check above and these handlers
        app.stop()
    _announce(args, app)
    try:
        app.run()
    except KeyboardInterrupt:
        pass
    finally:
        # Shutting down takes about a second (recorders, the server thread): a Ctrl-C now
        # would only leave a traceback and perhaps an unfinished recording.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print("torque-contact: stopping", flush=True)
        app.close()
        _stop_live(args)
        if app.errors:
            print(
                f"torque-contact: {len(app.errors)} error(s) during the session; the last:\n"
                f"{app.errors[-1]}",
                file=sys.stderr,
            )
        print("torque-contact: stopped", flush=True)
    return 0


def _stop_live(args: argparse.Namespace) -> None:
    if getattr(args, "live_feed", None) is not None:
        args.live_feed.stop()


def _announce(args: argparse.Namespace, app) -> None:
    mode = "per-client sessions" if args.per_client else "one shared session"
    if args.replay_franka:
        mode += ", Franka replay"
    if args.log is not None:
        tl = args.timeline
        mode += f", log replay of {tl.label} ({tl.samples} samples, tare: {tl.tare})"
    if args.live:
        mode += f", live from {args.live_feed.label}"
    if app.presenter is not None:
        mode += ", presenter mode"
    print(f"torque-contact: {args.robot}, {mode}; open {app.url}  (Ctrl-C to stop)", flush=True)
    for url in app.urls[1:]:
        print(f"torque-contact: from other machines: {url}", flush=True)
    if app.presenter is not None:
        why = "--control-key" if is_loopback(args.host) else f"--host {args.host} is not loopback"
        controls = "\n".join(f"    {app.presenter.control_url(url)}" for url in app.urls)
        print(
            f"torque-contact: presenter mode ({why}): browsers that open the URLs above watch; "
            "to drive, open a control URL below (keep it to yourself; --open-control lets "
            f"everyone drive):\n{controls}",
            flush=True,
        )


if __name__ == "__main__":
    sys.exit(main())
