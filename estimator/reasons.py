"""The reason rules: when an estimate carries which Reason, for one contact and for two.

Every path that makes an estimate calls these: the global search and the judged tracking
steps of one contact (estimator.judge), the plain local step (``implausible_force`` only),
and the two-contact estimates (estimator.multi). ``ordered`` puts them in the order of
``ReasonCode`` (gravest ambiguity first), the one order there is.

Adding a reason touches three files: estimator/results.py (its ``ReasonCode`` member and
sentence; its place in the enum is its place in the order), this module (its rule, and a
call where one- and two-contact estimates collect their reasons: ``one_contact`` /
``two_contacts``), and tests/test_reasons.py (a case with a known answer).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterable

import numpy as np

from .model import RobotModel
from .objective import Measurement
from .results import REASON_CODES, Reason, ReasonCode
from .search import Point

FIT_LEVEL = 1e-3
"""The fit test's level: ``fit_pvalue`` below it is "model_rejected"."""

_CODE = {c.value: c for c in ReasonCode}  # ReasonCode(value), a dict's look-up

# The candidates' kind that stands for each ambiguity code (ambiguity.AmbiguityResult).
_KIND_OF = {"valley": "valley_end", "uncertain": "interval_end", "rival": "minimum"}


def ordered(reasons: Iterable[Reason]) -> tuple[Reason, ...]:
    """The reasons in ReasonCode's order (stable: the same code keeps its order)."""
    return tuple(sorted(reasons, key=lambda r: REASON_CODES.index(r.code)))


def bodies_of(robot: RobotModel, segments: Iterable[int]) -> tuple[str, ...]:
    """The MJCF bodies of these segments, each once, in order."""
    return tuple(dict.fromkeys(robot.segments[k].body for k in segments))


def ambiguity_kinds(robot: RobotModel, amb) -> list[Reason]:
    """One contact: a Reason per ambiguity kind found (``amb``: ambiguity.AmbiguityResult),
    naming the bodies of its candidates."""
    out = []
    for code, text in amb.parts if amb.candidates else ():
        segs = [c.segment for c, k in amb.candidates if k == _KIND_OF[code]]
        out.append(Reason(ReasonCode(code), text, bodies_of(robot, segs)))
    return out


def coaxial(robot: RobotModel, meas: Measurement, best: Point, distance: float) -> list[Reason]:
    """"coaxial" where the best point is within ``distance`` [m] of a link boundary whose
    two links sit on one joint axis (coaxial_boundary)."""
    coax = coaxial_boundary(robot, meas, best, distance)
    if coax is None:
        return []
    parent, child, joint = coax
    return [Reason(
        ReasonCode.COAXIAL, f"coaxial: {parent} or {child}: both sit on joint {joint}'s axis "
        f"here, and a force through that axis makes no torque on joint {joint}",
        (parent, child))]


def model_rejected(fit_p: float, dof: int) -> list[Reason]:
    """"model_rejected" where the fit test's p-value is below FIT_LEVEL."""
    if not fit_p < FIT_LEVEL:
        return []
    return [Reason(
        ReasonCode.MODEL_REJECTED, f"the torques are not those of one normal force at one point "
        f"within the sensor noise (fit p = {fit_p:.1e}, {dof} dof)")]


def implausible_force(amplitude: float, max_force: float, body: str,
                      why: str = " (a lever arm near a joint axis)") -> list[Reason]:
    """"implausible_force" where the amplitude [N] exceeds ``max_force`` [N]."""
    if not amplitude > max_force:
        return []
    return [Reason(
        ReasonCode.IMPLAUSIBLE_FORCE, f"implausible force: {amplitude:.0f} N exceeds "
        f"max_force {max_force:.0f} N{why}", (body,))]


def one_contact(robot: RobotModel, meas: Measurement, best: Point, amb, fit_p: float,
                dof: int, distance: float) -> tuple[Reason, ...]:
    """The judged reasons of one contact (a global search, a judged tracking step): the
    ambiguity kinds, the coaxial boundary, the fit test; ``implausible_force`` is added where
    the estimate is made (estimator.judge), on every step."""
    return ordered([*ambiguity_kinds(robot, amb), *coaxial(robot, meas, best, distance),
                    *model_rejected(fit_p, dof)])


def one_contact_codes(robot: RobotModel, meas: Measurement, best: Point, amb, fit_p: float,
                      dof: int, distance: float) -> tuple[ReasonCode, ...]:
    """The codes of ``one_contact``'s reasons, in their order: the same rules, no sentences
    (``dof`` only names the fit test's degrees of freedom in its sentence)."""
    codes = [_CODE[code] for code, _ in amb.parts] if amb.candidates else []
    if coaxial_boundary(robot, meas, best, distance) is not None:
        codes.append(ReasonCode.COAXIAL)
    if fit_p < FIT_LEVEL:
        codes.append(ReasonCode.MODEL_REJECTED)
    return tuple(sorted(codes, key=REASON_CODES.index))


def two_contacts(contacts, rival_pairs, max_force: float, judged: bool) -> tuple[Reason, ...]:
    """The reasons of a two-contact estimate: a contact's implausible force, and where its
    ambiguity was judged (``judged``: a global pair estimate) the flat valleys and wide
    basins along its contacts and its rival pairs."""
    out = [r for c in contacts for r in implausible_force(c.amplitude, max_force, c.body, "")]
    if not judged:
        return ordered(out)
    for code, what in ((ReasonCode.VALLEY, "a flat valley"),
                       (ReasonCode.UNCERTAIN, "a wide basin")):
        hit = [c for c in contacts if c.ambiguity == code or
               (code == "valley" and any(x.kind == "valley_end" for x in c.candidates))]
        if hit:
            out.append(Reason(code, f"{what} along contact {' and '.join(c.body for c in hit)}",
                              tuple(dict.fromkeys(c.body for c in hit))))
    if rival_pairs:
        names = ", ".join(f"{a.body} + {b.body}" for a, b in rival_pairs)
        bodies = tuple(dict.fromkeys(x.body for p in rival_pairs for x in p))
        out.append(Reason(ReasonCode.RIVAL, f"rival pairs explain the torques as well: {names}",
                          bodies))
    return ordered(out)


# [m] A point this close to a joint axis lies on it (model geometry, exact to rounding).
ON_AXIS = 1e-6


def coaxial_boundary(robot: RobotModel, meas: Measurement, best: Point, distance: float):
    """The link boundary near the best point where both links' cylinders sit on the axis of
    the joint between them, or None.

    There a radial force crosses that joint's axis, so it makes no torque on it: the same
    force at the boundary is explained by the parent link and by the child link alike
    (link k or k + 1). Returns (parent body, child body, 1-based joint) when the best point
    is within ``distance`` of such a boundary.
    """
    coaxial = _coaxial_joints(robot, meas.state)
    k = best.segment
    if k - 1 not in coaxial and k not in coaxial:
        return None
    state = meas.state
    segs = robot.segments
    # Scalar arithmetic on 3-vectors: the point's distance to the two boundary ends.
    o, R = state.origin, state.R_world_segment
    t = best.t
    (ox, oy, oz), (zx, zy, zz) = o[k].tolist(), R[k, :, 2].tolist()
    px, py, pz = ox + t * zx, oy + t * zy, oz + t * zz  # the best point [m]
    for a in (k - 1, k):
        j = coaxial.get(a)
        if j is None:
            continue
        b = a + 1
        length = float(robot.lengths[a])
        (ax, ay, az), (zx, zy, zz) = o[a].tolist(), R[a, :, 2].tolist()
        ex, ey, ez = ax + length * zx - px, ay + length * zy - py, az + length * zz - pz
        (bx, by, bz) = o[b].tolist()
        fx, fy, fz = bx - px, by - py, bz - pz
        if min(math.sqrt(ex * ex + ey * ey + ez * ez),
               math.sqrt(fx * fx + fy * fy + fz * fz)) < distance:
            return segs[a].body, segs[b].body, j + 1
    return None


_COAXIAL: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _coaxial_joints(robot: RobotModel, state) -> dict[int, int]:
    """{a: j}: the boundaries between segment a and a + 1 (two bodies) where all four ends
    of the two cylinders lie on the axis of joint j (0-based), the child's own joint.

    Whether a point fixed to the parent or to the child lies on the axis of the joint
    between them does not depend on q (the axis is fixed in both bodies), so it is read once
    per robot, from the first state seen."""
    found = _COAXIAL.get(robot)
    if found is None:
        found = {}
        z = state.R_world_segment[:, :, 2]
        segs = robot.segments
        for a in range(len(segs) - 1):
            b = a + 1
            if segs[a].body == segs[b].body:
                continue
            ends = np.array([state.origin[a], state.origin[a] + robot.lengths[a] * z[a],
                             state.origin[b], state.origin[b] + robot.lengths[b] * z[b]])
            j = int(np.flatnonzero(state.support[b])[-1])  # the child's own joint (0-based)
            v = state.V_world[:, j] + np.cross(state.W_world[:, j], ends)  # [m/rad] (4, 3)
            if np.max(np.linalg.norm(v, axis=1)) <= ON_AXIS:
                found[a] = j
        _COAXIAL[robot] = found
    return found
