"""``torque-contact watch`` and ``torque-contact publish``: the command lines of
:mod:`app.ros.watch` and :mod:`app.ros.publish`.

Exit codes: 0 done (Ctrl-C or SIGTERM ends a watch or a looping publish normally, outputs
written); 1 a robot, log or DDS setting that does not work (the reason on one line);
2 bad arguments.
"""

from __future__ import annotations

import argparse
import importlib.util
import signal
import sys
from pathlib import Path

from app.analyze.cli import _positive, add_estimation_arguments, add_log_arguments
from app.argtypes import int_in

__all__ = ["publish_main", "publish_parser", "watch_main", "watch_parser"]

_MISSING = ("the live source needs the cyclonedds package (pip install 'torque-contact[live]', "
            "or '[all]')")


def _common(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("DDS")
    g.add_argument("--domain-id", type=int_in(0, 232, "a domain id in 0..232"), default=None,
                   metavar="N", help="ROS 2 domain id (default: $ROS_DOMAIN_ID, else 0)")
    g.add_argument("--qos", choices=("sensor-data", "reliable"), default="sensor-data",
                   help="sensor-data: best effort (a best-effort reader matches every writer); "
                   "reliable: ROS 2's default profile")
    g.add_argument("--loopback", action="store_true",
                   help="keep DDS on 127.0.0.1 (unicast, no multicast): both ends on this "
                   "machine; otherwise CYCLONEDDS_URI says which network interface")


def watch_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="torque-contact watch",
        description="Watch a running ROS 2 arm's contacts: subscribes to its JointState "
        "topic(s) over DDS (no ROS installation), tares on the first seconds, prints each "
        "contact's onset and release (link, verdict, peak force) as it happens.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--robot", required=True, help="lwr7, planar4, panda, an MJCF .xml, a URDF "
                   ".urdf, or example-robot-data:<name> (as for `torque-contact analyze`)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="folder that a URDF's package:// mesh URIs resolve against")
    g = p.add_argument_group("topics and torques")
    g.add_argument("--topic", default="/joint_states",
                   help="JointState topic of positions (and efforts without --effort-topic)")
    g.add_argument("--effort-topic", default=None, help="separate JointState topic of the "
                   "efforts (franka_ros2: /franka_robot_state_broadcaster/external_joint_torques "
                   "with --topic .../measured_joint_states)")
    g.add_argument("--effort", choices=("auto", "external", "measured"), default="auto",
                   help="external: the effort is tau_ext; measured: measured joint torque "
                   "(tau_ext by the momentum observer); auto: franka_ros2's topic names say, "
                   "else external")
    g.add_argument("--observer-gain", type=_positive, default=50.0, help="observer gain [1/s]")
    g.add_argument("--rest-seconds", type=_positive, default=0.5, metavar="S",
                   help="[s] the tare window at the start: the arm still and untouched")
    _common(p)
    add_estimation_arguments(p, rate=False)
    g = p.add_argument_group("keeping up")
    g.add_argument("--max-lag", type=_positive, default=0.05, metavar="S",
                   help="[s] estimator time per batch of arrived samples; beyond it samples are "
                   "skipped (evenly, the newest always estimated) and counted")
    g.add_argument("--every-sample", action="store_true",
                   help="estimate every sample, even if it falls behind (it says so)")
    g.add_argument("--until-idle", type=_positive, default=None, metavar="S",
                   help="stop when no sample came for S seconds (after the first)")
    g = p.add_argument_group("outputs")
    g.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write DIR/live-estimates.csv and DIR/live.rrd (when the watch ends)")
    g.add_argument("--record-rate", type=_positive, default=10.0,
                   help="[Hz] steps logged to the recording (onsets and releases always); each "
                   "costs ~10-20 ms (arm, cost landscape), time the estimator does not get")
    g.add_argument("--rerun", choices=("spawn", "serve"), default=None,
                   help="stream the recording to a Rerun viewer: spawn one, or serve gRPC on "
                   "127.0.0.1 for `rerun --connect`")
    g.add_argument("--rerun-port", type=int_in(1, 65535, "a port in 1..65535"), default=9876)
    return p


def publish_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="torque-contact publish",
        description="Play a recorded log (CSV, rosbag2, MCAP) onto ROS 2 JointState topics "
        "over DDS at its recorded rate, for `torque-contact watch` or the app's --live view "
        "without a robot.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("log", type=Path, metavar="LOG", help="CSV file, rosbag2 folder or .mcap")
    p.add_argument("--robot", required=True, help="the robot the log was recorded on (its "
                   "joint names are matched and published)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR")
    add_log_arguments(p)
    for group in p._action_groups:  # the tare and effort options do not apply to a playback
        if group.title.startswith("what the torques mean"):
            for action in group._group_actions:
                action.help = argparse.SUPPRESS
            group.title, group.description = None, argparse.SUPPRESS
    g = p.add_argument_group("playback")
    g.add_argument("--to-topic", default="/joint_states", metavar="TOPIC",
                   help="topic to publish on")
    g.add_argument("--to-effort-topic", default=None, metavar="TOPIC",
                   help="publish efforts on this topic (positions on --to-topic)")
    g.add_argument("--speed", type=_positive, default=1.0, help="playback speed factor")
    g.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    g.add_argument("--stamp", choices=("log", "now"), default="log",
                   help="header stamps: the log's times, or the wall clock when sent")
    g.add_argument("--wait", type=float, default=None, metavar="S",
                   help="wait at most S seconds for a subscriber before playing (default: "
                   "as long as it takes; 0: do not wait)")
    _common(p)
    return p


def _dds_ready(args) -> str | None:
    """Why DDS cannot be used (None: it can); sets the loopback config when asked."""
    if importlib.util.find_spec("cyclonedds") is None:
        return _MISSING
    if args.loopback:
        from .qos import use_loopback

        use_loopback()
    return None


class _Signals:
    """Ctrl-C and SIGTERM call ``stop`` (a second Ctrl-C interrupts at once); the previous
    handlers come back on exit (a test may run the command in its own process)."""

    def __init__(self, stop):
        self.stop = stop

    def _handler(self, signum, frame):
        self.stop()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def __enter__(self):
        self.saved = [(s, signal.getsignal(s)) for s in (signal.SIGINT, signal.SIGTERM)]
        for s, _ in self.saved:
            signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, h in self.saved:
            signal.signal(s, h)


def _say(line: str) -> None:
    print(line, flush=True)


def watch_main(argv: list[str] | None = None) -> int:
    from app.analyze.cli import analysis_options

    parser = watch_parser()
    args = parser.parse_args(argv)
    why = _dds_ready(args)
    if why:
        print(f"torque-contact watch: {why}", file=sys.stderr)
        return 1
    from estimator import EstimatorError

    from .watch import Watch, WatchOptions

    args.tare, args.rest, args.rest_window = "none", [], 0.5  # the watch's own tare
    try:
        analysis = analysis_options(args, record_rate=args.record_rate)
        opts = WatchOptions(
            topic=args.topic, effort_topic=args.effort_topic, qos=args.qos,
            domain=args.domain_id, rest_seconds=args.rest_seconds, max_lag=args.max_lag,
            every_sample=args.every_sample, until_idle=args.until_idle, out=args.out,
            rerun=args.rerun, rerun_port=args.rerun_port,
        )
        watch = Watch(opts, analysis, say=_say)
    except (EstimatorError, ValueError) as exc:
        print(f"torque-contact watch: {exc}", file=sys.stderr)
        return 1
    try:
        with _Signals(watch.stop):
            watch.run()
    except EstimatorError as exc:
        print(f"torque-contact watch: {exc}", file=sys.stderr)
        return 1
    return 0


def publish_main(argv: list[str] | None = None) -> int:
    from app.analyze.cli import source_of
    from app.analyze.pipeline import cached_robot

    parser = publish_parser()
    args = parser.parse_args(argv)
    why = _dds_ready(args)
    if why:
        print(f"torque-contact publish: {why}", file=sys.stderr)
        return 1
    from estimator import EstimatorError

    from .publish import Publisher

    try:
        robot = cached_robot(args.robot, tuple(args.package_dir)).robot
        source = source_of(args.log, args)
        pub = Publisher(source, robot.joint_names, args.to_topic, args.to_effort_topic,
                        args.qos, args.domain_id, args.speed, args.loop, args.stamp, _say)
    except (EstimatorError, ValueError) as exc:
        print(f"torque-contact publish: {exc}", file=sys.stderr)
        return 1
    topics = args.to_topic + (f" + {args.to_effort_topic}" if args.to_effort_topic else "")
    try:
        with _Signals(pub.stop):
            if args.wait is None or args.wait > 0:
                _say(f"publish: waiting for a subscriber to {topics} on DDS domain {pub.domain}")
                if not pub.wait_for_subscriber(args.wait) and not pub.stopped:
                    _say(f"publish: no subscriber after {args.wait:g} s; playing anyway")
            _say(f"publish: playing {source.label} onto {topics} (domain {pub.domain}, QoS "
                 f"{args.qos}, speed {args.speed:g}{', looping' if args.loop else ''})")
            r = pub.run()
    except EstimatorError as exc:
        print(f"torque-contact publish: {exc}", file=sys.stderr)
        return 1
    finally:
        pub.close()
    _say(f"publish: {r.samples} samples in {r.wall_time:.3f} s (~{r.rate:.0f} Hz, {r.loops} "
         f"pass(es)); at most {1e3 * r.worst_late:.1f} ms behind schedule")
    return 0
