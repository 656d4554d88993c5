"""The robots this project ships, by name: where each one's model is, how a command-line
argument becomes a file, and each robot's profile (:class:`RobotProfile`: its home pose, the
camera the app starts with, its moving-arm scenario, its display names), in one place.

A new bundled robot is one entry of :data:`ROBOTS` and one of :data:`PROFILES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
"""The repository root (the folder that holds ``app/`` and ``assets/``)."""

ROBOTS: dict[str, Path] = {
    "lwr7": REPO_ROOT / "assets" / "lwr7" / "lwr7.xml",
    "planar4": REPO_ROOT / "assets" / "planar4" / "planar4.xml",
    "panda": REPO_ROOT / "assets" / "panda" / "panda.xml",
}
"""Known robot names and their MJCF files."""


@dataclass(frozen=True)
class MovingArm:
    """A robot's moving-arm scenario (:class:`app.sim.ObstacleScenario`): a joint trajectory
    into a vertical post, under computed-torque control."""

    times: tuple[float, ...]
    """[s] Times of the waypoints, increasing from 0."""
    waypoints: tuple[tuple[float, ...], ...]
    """[rad] (len(times), nq) Set points at :attr:`times` (minimum-jerk in between)."""
    post: tuple[float, float, float, float]
    """(x, y, radius, height) [m] of the post, standing on z = 0."""
    story: str
    """What the arm does, one line (the panel's hint)."""


@dataclass(frozen=True)
class RobotProfile:
    """What the app knows of one bundled robot beyond its MJCF file."""

    name: str
    """Key of :data:`ROBOTS`."""
    title: str
    """Display name ("KUKA LWR (7 joints)")."""
    home: tuple[float, ...]
    """[rad] (nq,) Start configuration: bent, so that most links can be located (a straight
    arm is singular)."""
    camera: tuple[tuple[float, float, float], tuple[float, float, float]]
    """(position, look_at) [m] of the camera a browser starts with."""
    moving: MovingArm | None
    """The moving-arm scenario (None: none, :attr:`no_moving` says why)."""
    no_moving: str = ""
    """Why there is no moving arm ("" where there is one)."""


# The lwr7 scene. The arm holds its forearm about horizontal (A2 + A4 = 1.5 rad) at
# z ~ 0.62-0.76 m and turns about A1 towards a post whose axis stands 0.42 m from the base
# axis, 0.55 rad (31.5 deg) around from +x. First touch is at A1 ~ 0.304 rad whatever the
# elbow pose, so each approach stops at A1 = 0.29 (about 6 mm short), then the set point
# presses on to A1 = 0.42, 0.12 rad into the post: the computed-torque loop yields and the
# post takes some 10-40 N. While pressing, the shoulder (A2) and elbow (A4) move so the
# forearm slides along the post: contact 1 slides from link 5 onto link 4 (elbow out) and
# down the post; contact 2 from link 4 back out over link 5 onto link 6 (elbow in) and up.
# Then A1 turns back and the arm lets go.
_A1_NEAR = 0.29  # [rad] A1 just short of the post (first touch at ~0.304)
_A1_PRESS = 0.42  # [rad] A1 set point while pressing, 0.12 rad past the first touch
_ELBOW_OUT = (0.10, 1.40)  # [rad] (A2, A4): elbow near the base axis, post meets link 5
_ELBOW_FAR = (0.70, 0.80)  # [rad] elbow far out, post meets link 4
_ELBOW_IN = (0.00, 1.50)  # [rad] elbow over the base, post meets link 6


def _lwr7_pose(a1: float, a2_a4: tuple[float, float]) -> tuple[float, ...]:
    """[rad] (7,) A pose with A1 and (A2, A4) given, the other joints at 0."""
    return (a1, a2_a4[0], 0.0, a2_a4[1], 0.0, 0.0, 0.0)


LWR7_MOVING = MovingArm(
    times=(0.0, 1.2, 2.0, 3.5, 4.3, 5.3, 6.1, 7.6, 8.4),
    waypoints=(
        _lwr7_pose(0.0, _ELBOW_OUT),  # rest
        _lwr7_pose(_A1_NEAR, _ELBOW_OUT),  # approach, stop short of the post
        _lwr7_pose(_A1_PRESS, _ELBOW_OUT),  # press: contact 1 begins (~1.40 s)
        _lwr7_pose(_A1_PRESS, _ELBOW_FAR),  # slide link 5 -> link 4, down the post
        _lwr7_pose(0.0, _ELBOW_FAR),  # turn back: release (~3.61 s)
        _lwr7_pose(_A1_NEAR, _ELBOW_FAR),  # approach again
        _lwr7_pose(_A1_PRESS, _ELBOW_FAR),  # press: contact 2 begins (~5.50 s)
        _lwr7_pose(_A1_PRESS, _ELBOW_IN),  # slide link 4 -> 5 -> 6, up the post
        _lwr7_pose(0.0, _ELBOW_IN),  # turn back: release (~7.71 s)
    ),
    post=(0.42 * math.cos(0.55), 0.42 * math.sin(0.55), 0.04, 1.0),
    story="The arm follows a trajectory into a post (ObstacleScenario), live",
)

# The Panda's scene, made the same way for its reach: the forearm held about horizontal at
# z ~ 0.5-0.6 m, A1 turns it towards a post 0.40 m from the base axis, 0.55 rad around from
# +x. With the elbow out (A2, A4, A6) = (0.3, -1.8, 2.1) the first touch is at A1 ~ 0.175
# rad on link5 (the wrist end of the forearm); with the elbow far, (0.6, -1.4, 2.0), at
# ~ 0.315 rad on link4 (the elbow end). Each approach stops short, then the set point
# presses 0.1 rad past the first touch (the computed-torque loop yields: 10-25 N), holds,
# and turns back.
_PANDA_OUT = (0.3, -1.8, 2.1)  # [rad] (A2, A4, A6): the post meets link5
_PANDA_FAR = (0.6, -1.4, 2.0)  # [rad] the post meets link4
_PANDA_PRESS = 0.1  # [rad] A1 past the first touch while pressing


def _panda_pose(a1: float, elbow: tuple[float, float, float]) -> tuple[float, ...]:
    """[rad] (7,) A pose with A1 and (A2, A4, A6) given, A3 = A5 = 0, A7 = 0.8."""
    return (a1, elbow[0], 0.0, elbow[1], 0.0, elbow[2], 0.8)


PANDA_MOVING = MovingArm(
    times=(0.0, 1.2, 2.0, 3.2, 4.0, 5.0, 5.8, 7.0, 7.8),
    waypoints=(
        _panda_pose(0.0, _PANDA_OUT),  # rest
        _panda_pose(0.16, _PANDA_OUT),  # approach, stop short of the post
        _panda_pose(0.175 + _PANDA_PRESS, _PANDA_OUT),  # press: contact 1 (link5, ~1.5 s)
        _panda_pose(0.175 + _PANDA_PRESS, _PANDA_OUT),  # hold
        _panda_pose(0.0, _PANDA_FAR),  # turn back: release (~3.3 s), elbow out far
        _panda_pose(0.30, _PANDA_FAR),  # approach again
        _panda_pose(0.315 + _PANDA_PRESS, _PANDA_FAR),  # press: contact 2 (link4, ~5.1 s)
        _panda_pose(0.315 + _PANDA_PRESS, _PANDA_FAR),  # hold
        _panda_pose(0.0, _PANDA_FAR),  # turn back: release (~7.1 s)
    ),
    post=(0.40 * math.cos(0.55), 0.40 * math.sin(0.55), 0.04, 1.0),
    story="The arm turns its forearm into a post twice, link5 then link4 "
    "(ObstacleScenario), live",
)

PROFILES: dict[str, RobotProfile] = {
    "lwr7": RobotProfile(
        name="lwr7",
        title="KUKA LWR (7 joints)",
        home=(0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1),
        camera=((1.0, -1.15, 0.95), (0.22, 0.05, 0.48)),
        moving=LWR7_MOVING,
    ),
    "planar4": RobotProfile(
        name="planar4",
        title="planar arm (4 joints)",
        home=(0.5, 0.7, -0.9, 0.8),
        camera=((0.3, -1.9, 0.7), (0.3, 0.0, 0.5)),
        moving=None,
        no_moving="planar4 moves in the vertical x-z plane, and the scenario's post is "
        "vertical: a link meets it side-on (a force normal to the link) only while the link "
        "stands vertical, elsewhere on the post's rim; it would need a bar across the plane, "
        "which ObstacleScenario does not build",
    ),
    "panda": RobotProfile(
        name="panda",
        title="Franka Panda (7 joints)",
        home=(0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8),
        camera=((0.85, -0.95, 0.85), (0.2, 0.0, 0.4)),  # a little closer: the Panda is compact
        moving=PANDA_MOVING,
    ),
}
"""The profile of each bundled robot (keys of :data:`ROBOTS`)."""

DEFAULT_CAMERA = ((1.0, -1.15, 0.95), (0.22, 0.05, 0.48))
"""(position, look_at) [m] for a robot without a profile (a planar one: planar4's)."""


def camera_of(profile: RobotProfile | None, planar: bool = False):
    """(position, look_at) [m] of the camera a browser starts with: the profile's; for
    another robot planar4's if it is planar, else :data:`DEFAULT_CAMERA`."""
    if profile is not None:
        return profile.camera
    return PROFILES["planar4"].camera if planar else DEFAULT_CAMERA


def profile_of(path: str | Path) -> RobotProfile | None:
    """The profile of the bundled robot whose MJCF file is ``path`` (None: another file)."""
    p = Path(path).resolve()
    for name, file in ROBOTS.items():
        if file.resolve() == p:
            return PROFILES[name]
    return None


class UnknownRobotError(ValueError):
    """A robot argument that is neither a known name nor an existing ``.xml`` file.

    The message lists the known names.
    """


def resolve_robot(name_or_path: str | Path) -> Path:
    """Turn a robot name (``"lwr7"``, ``"planar4"``, ``"panda"``) or an MJCF path into a path.

    Args:
        name_or_path: a key of :data:`ROBOTS`, or the path of an existing ``.xml`` file.

    Returns:
        The absolute path of the MJCF file.

    Raises:
        UnknownRobotError: the argument is not a known name and not an existing ``.xml``
            file, or it is a known name whose model file is missing (the message says
            which file).
    """
    known = ", ".join(sorted(ROBOTS))
    if not isinstance(name_or_path, (str, Path)):
        raise UnknownRobotError(
            f"robot: expected a name ({known}) or a path to an .xml file, "
            f"got {type(name_or_path).__name__} {name_or_path!r}"
        )
    key = str(name_or_path)
    if key in ROBOTS:
        path = ROBOTS[key]
        if not path.is_file():
            raise UnknownRobotError(
                f"robot {key!r} is known but its model file {path} does not exist yet "
                f"(known robots: {known})"
            )
        return path
    path = Path(name_or_path).expanduser()
    if path.suffix.lower() == ".xml" and path.is_file():
        return path.resolve()
    if path.suffix.lower() == ".xml":
        why = f"the file {str(path)!r} does not exist"
    elif path.exists():
        why = f"{str(path)!r} is not an .xml file"
    else:
        why = f"{key!r} is neither a known name nor an existing .xml file"
    raise UnknownRobotError(f"robot: {why}; expected one of: {known}, or a path to an MJCF .xml")
