"""One verdict per estimate: the word, the reason codes, one sentence and the links reported.

Every surface that tells a person what an estimate means (the app's status strip and its
Status / Reason readouts, ``torque-contact analyze``'s summary and table, the Rerun
recordings, the Franka report) says it through :func:`verdict`, so that they cannot disagree.

The precedence, stated once (the README repeats it)::

    no estimate                                          -> NO CONTACT
    else the fit test rejects the model ("model_rejected") -> MODEL DOES NOT FIT
    else a reason "valley", "rival", "uncertain" or "coaxial",
         or more links reported than the contacts' own    -> AMBIGUOUS
    else the force is implausible ("implausible_force")    -> MODEL DOES NOT FIT
    else                                                 -> LOCATED (one link per contact)

A rejected fit comes first: where no force of the model explains the torques within the
noise, the place found is a best guess, however unique. "Ambiguous" next: the torques are
explained, but by more than one place (along a flat valley the best point may sit where
its force is implausible while another point of the valley needs a plausible one: the
valley is the story then). An implausible force at a unique place: the model does not
explain the torques with a plausible force. LOCATED means one link per contact and no
reason to doubt it.

The reported links (``Verdict.links``, MJCF body names) are, in this order and each once:
the contacts' own links (the best first), their candidates' links (best first), the pair a
"coaxial" reason names, the bodies of rival pairs, then every link the noise interval or a
flat valley covers, from the base to the tip (the estimator lists only a valley's ends, so
a link between them is only in ``valleys`` / ``interval``).
"""

from __future__ import annotations

import bisect
import enum
import weakref
from dataclasses import dataclass

from .errors import EstimatorError
from .model import RobotModel
from .results import ContactEstimate, ReasonCode, contact_count, contacts_view

__all__ = ["DOUBT_CODES", "Verdict", "Word", "verdict", "word_of"]


class Word(enum.StrEnum):
    """The verdict's word (a str: ``Word.LOCATED == "LOCATED"``), in precedence order."""

    NO_CONTACT = "NO CONTACT"
    MODEL_DOES_NOT_FIT = "MODEL DOES NOT FIT"
    AMBIGUOUS = "AMBIGUOUS"
    LOCATED = "LOCATED"


DOUBT_CODES = (ReasonCode.VALLEY, ReasonCode.RIVAL, ReasonCode.UNCERTAIN, ReasonCode.COAXIAL)
"""The codes that make the verdict AMBIGUOUS (without "model_rejected")."""


def word_of(codes, spread: bool = False) -> Word:
    """The word of an estimate with these reason codes (str) — the precedence of the module
    docstring; ``spread``: more links reported than the contacts' own, or the estimate's own
    ``ambiguous`` flag."""
    if ReasonCode.MODEL_REJECTED in codes:
        return Word.MODEL_DOES_NOT_FIT
    if spread or any(c in DOUBT_CODES for c in codes):
        return Word.AMBIGUOUS
    if ReasonCode.IMPLAUSIBLE_FORCE in codes:
        return Word.MODEL_DOES_NOT_FIT
    return Word.LOCATED

_SPREAD = "the noise interval reaches across a link boundary"
_FIT_WHY = ": friction, a second contact or a model error"


@dataclass(frozen=True)
class Verdict:
    """What one estimate means, in one word, its codes, one sentence and the links named."""

    word: Word
    """NO CONTACT, MODEL DOES NOT FIT, AMBIGUOUS or LOCATED (see the module's precedence)."""
    codes: tuple[ReasonCode, ...]
    """The estimate's reason codes, gravest ambiguity first (``ContactEstimate.codes``)."""
    sentence: str
    """One sentence: where, or why not (no trailing period)."""
    links: tuple[str, ...]
    """MJCF bodies reported, the best first (see the module docstring); () without one."""
    contacts: int = 0
    """Contacts the estimate explains the torques with (0: none, 1 or 2)."""

    @property
    def best(self) -> str:
        """The best estimate's body ("" without an estimate)."""
        return self.links[0] if self.links else ""

    @property
    def links_text(self) -> str:
        """The links, space-separated ("link5 link6"; "" without an estimate)."""
        return " ".join(self.links)

    @property
    def text(self) -> str:
        """``"WORD: sentence"``, the line the recordings and the logs write."""
        return f"{self.word}: {self.sentence}"

    @property
    def label(self) -> str:
        """The word with its codes, as the panel's Status readout writes it:
        ``"AMBIGUOUS (rival)"``, ``"MODEL DOES NOT FIT (model_rejected)"``, ``"LOCATED"``."""
        return f"{self.word} ({', '.join(self.codes)})" if self.codes else str(self.word)


def reported_links(robot: RobotModel, est: ContactEstimate) -> tuple[str, ...]:
    """The MJCF bodies an estimate reports, in the module docstring's order."""
    return _reported(robot, est, contacts_view(est), est.codes)


def _reported(robot: RobotModel, est: ContactEstimate, contacts: tuple,
              codes: tuple) -> tuple[str, ...]:
    """:func:`reported_links` with the estimate's ``contacts_view`` and codes read."""
    bodies = est.candidate_bodies
    if len(contacts) == 1 and contacts[0] is est:  # one contact: its own values are est's
        named = [est.body, *bodies]  # (+ bodies again: each name once, the order the same)
        spans = [est.interval, *est.valleys]  # (its own interval is est.interval)
    else:
        named = [c.body for c in contacts]
        for c in contacts:
            named += bodies if c is est else [x.body for x in c.candidates]
        named += bodies
        spans = [c.interval for c in contacts] + [est.interval, *est.valleys]
    if ReasonCode.COAXIAL in codes:
        named += [b for r in est.reasons if r.code == ReasonCode.COAXIAL for b in r.bodies]
    if est.rival_pairs:
        named += [x.body for pair in est.rival_pairs for x in pair]
    spans = [(lo, hi) for lo, hi in spans if hi > lo]
    if spans:
        starts, ends, segs = _segments(robot)
        covered: set[int] = set()
        for lo, hi in spans:  # segments with s_start <= hi and s_end >= lo (1e-12 slack)
            covered.update(range(bisect.bisect_left(ends, lo - 1e-12),
                                 bisect.bisect_right(starts, hi + 1e-12)))
        named += [segs[k] for k in sorted(covered)]
    return tuple(dict.fromkeys(named))


_SEGMENTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _segments(robot: RobotModel) -> tuple[list[float], list[float], list[str]]:
    """(s_start, s_end, body) of the robot's segments, base to tip (read once per robot)."""
    found = _SEGMENTS.get(robot)
    if found is None:
        segs = robot.segments
        found = _SEGMENTS[robot] = ([g.s_start for g in segs], [g.s_end for g in segs],
                                    [g.body for g in segs])
    return found


def _or(links) -> str:
    return " or ".join(links) if len(links) < 3 else ", ".join(links[:-1]) + " or " + links[-1]


def _where(est: ContactEstimate) -> str:
    if contact_count(est) == 2:
        return f"two contacts, on {est.contacts[0].body} and {est.contacts[1].body}"
    return f"on {est.body}"


def verdict(robot: RobotModel, est: ContactEstimate | None, no_contact: str = "") -> Verdict:
    """The verdict of one estimate (None: no contact detected) on ``robot``.

    Args:
        robot: the model the estimate was made on (its segments place the interval and the
            valleys on links).
        est: the estimate, or None.
        no_contact: NO CONTACT's sentence (default: "no contact detected").

    Returns:
        The :class:`Verdict`; the precedence of its word is the module docstring's.

    Raises:
        EstimatorError: ``robot`` not a RobotModel or ``est`` not a ContactEstimate (or None).
    """
    if est is None:
        return Verdict(Word.NO_CONTACT, (), no_contact or "no contact detected", (), 0)
    if not isinstance(est, ContactEstimate) or not isinstance(robot, RobotModel):
        raise EstimatorError(f"verdict: expected a RobotModel and a ContactEstimate or None, "
                             f"got {type(robot).__name__} and {type(est).__name__}")
    raw = est.codes
    codes = raw if all(type(c) is ReasonCode for c in raw) else tuple(map(ReasonCode, raw))
    contacts = contacts_view(est)
    links = _reported(robot, est, contacts, codes)
    n = contact_count(est)
    own = {c.body for c in contacts}
    others = tuple(b for b in links if b not in own)
    word = word_of(codes, spread=est.ambiguous or bool(others))
    if word == Word.MODEL_DOES_NOT_FIT:
        fit = next(c for c in codes if c in (ReasonCode.MODEL_REJECTED,
                                              ReasonCode.IMPLAUSIBLE_FORCE))
        if fit == ReasonCode.MODEL_REJECTED:
            force = ("force within the friction cone" if est.force_model == "cone"
                     else "normal force")
            why = (f"the torques are not those of one {force} at one point within the "
                   f"sensor noise (residual {est.residual_angle_deg:.1f} deg, fit p = "
                   f"{est.fit_pvalue:.1g}){_FIT_WHY}")
        else:
            why = next(r.detail for r in est.reasons if r.code == fit)
        also = f", also {' '.join(others)}" if others else ""
        return Verdict(word, codes, f"{why}; best guess {_where(est)}{also}", links, n)
    if word == Word.AMBIGUOUS:
        doubt = next((c for c in codes if c in DOUBT_CODES), None)
        why = doubt.sentence if doubt is not None else (est.reason or _SPREAD)
        if n == 1:
            where = f"on {_or(links)}" if len(links) > 1 else f"on {est.body}, not at one place"
        else:
            where = _where(est) + (f", or {' '.join(others)}" if others else "")
        odd = ([r.detail for r in est.reasons if r.code == ReasonCode.IMPLAUSIBLE_FORCE]
               if ReasonCode.IMPLAUSIBLE_FORCE in codes else [])
        return Verdict(word, codes, "; ".join([f"{where}: {why}", *odd[:1]]), links, n)
    return Verdict(word, codes, _where(est), links, n)
