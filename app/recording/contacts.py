"""Per-step streams of :class:`~app.recording.recorder.RunRecorder` beyond one contact: the
second true contact, both estimated contacts and the (s1, s2) pair landscape
(:func:`log_contacts`), and the text log's lines for an estimator event and an ambiguity
(:func:`event_lines`). Module functions, so that the recorder class stays one screenful of
streams; they log through the recorder's ``rec`` (a ``rerun.RecordingStream``)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from app.metrics import location_error_mm
from estimator import ContactEstimate, ContactEstimator, RobotModel, Verdict, Word, verdict

from .layout import EST_COLOR, MARKER, RIVAL_COLOR, TRUE_COLOR

__all__ = ["CONTACTS_ENTITIES", "SECOND_TRUTH_ENTITIES", "event_lines",
           "log_contacts", "log_pair", "verdict_line"]

SECOND_TRUTH_ENTITIES = ("world/truth/second", "plots/s/true_2")
CONTACTS_ENTITIES = ("world/estimate/contacts", "plots/s/estimate_2",
                     "plots/error/location_2_mm", "pair_landscape")


def log_contacts(rec: rr.RecordingStream, robot: RobotModel, force_scale: float, q, tau,
                 e: ContactEstimate | None, truths, pair_landscape: bool) -> None:
    """Two contacts: the second truth, both estimated contacts ("estimate 1 / 2"), the
    second's s and its location error against the nearest truth, the pair landscape;
    each cleared when absent. ``truths`` = (first, second), each a Truth or None;
    ``force_scale`` [m / N]."""
    k = force_scale
    second = truths[1]
    if second is None:
        for path in SECOND_TRUTH_ENTITIES:
            rec.log(path, rr.Clear(recursive=True))
    else:
        p = second.surface_point
        rec.log("world/truth/second", rr.Arrows3D(
            origins=[p - k * second.force], vectors=[k * second.force], colors=TRUE_COLOR,
            radii=0.006, labels=[f"true 2: {second.magnitude:.1f} N"], show_labels=False))
        rec.log("plots/s/true_2", rr.Scalars(second.s))
    two = e is not None and len(e.contacts) > 1
    if not two:
        for path in CONTACTS_ENTITIES:
            rec.log(path, rr.Clear(recursive=True))
        return
    P = np.array([c.surface_point for c in e.contacts])
    F = np.array([c.force for c in e.contacts])
    names = [f"estimate {i + 1}: {c.amplitude:.1f} N" for i, c in enumerate(e.contacts)]
    rec.log("world/estimate/contacts", rr.Arrows3D(
        origins=P - k * F, vectors=k * F, colors=EST_COLOR, radii=0.006, labels=names))
    rec.log("plots/s/estimate_2", rr.Scalars(e.contacts[1].s))
    known = [t for t in truths if t is not None]
    if known:
        c = e.contacts[1]
        d = min(location_error_mm(c.surface_point, t.surface_point) for t in known)
        rec.log("plots/error/location_2_mm", rr.Scalars(d))
    if pair_landscape:
        log_pair(rec, robot, q, tau, e, known)


def log_pair(rec: rr.RecordingStream, robot: RobotModel, q, tau, e: ContactEstimate,
             truths) -> None:
    """The pair profile image (s1 right, s2 up, log10 cost in viridis) with the true and
    estimated pairs marked (where s1 < s2) and the rival pairs."""
    pm = ContactEstimator(robot).pair_landscape(q, tau, n=160)  # 160 x 160 cells
    n = len(pm.s)  # coloured as landscape/cost: 8 + log10 cost, 1e-8 dark .. 1 bright
    depth = (8.0 + np.log10(np.clip(pm.cost.T, 1e-8, 1.0)))[::-1].astype(np.float16)
    rec.log("pair_landscape/cost", rr.DepthImage(
        depth, meter=1.0, colormap="viridis", depth_range=(0.0, 8.0)))

    def xy(pairs):
        return [[n * min(a, b), n * (1.0 - max(a, b))] for a, b in pairs]

    marks = (("truth", [(truths[0].s, truths[1].s)] if len(truths) > 1 else [], TRUE_COLOR),
             ("estimate", [(e.contacts[0].s, e.contacts[1].s)], EST_COLOR),
             ("rivals", [(a.s, b.s) for a, b in e.rival_pairs], RIVAL_COLOR[:3]))
    for name, pairs, colour in marks:
        path = f"pair_landscape/{name}"
        if pairs:
            rec.log(path, rr.Points2D(xy(pairs), colors=colour, radii=MARKER, draw_order=50.0))
        else:
            rec.log(path, rr.Clear(recursive=False))


def event_lines(robot: RobotModel, event: str | None, e: ContactEstimate | None,
                word: str, v: Verdict | None = None) -> tuple[list[tuple[str, str]], str]:
    """The text log's (text, level) lines for one step, and the verdict word to carry to
    the next (``word``: the verdict word logged last, "" after a step without contact).

    ``event`` is the estimator's ``last_event``: "onset", "release", "second_onset",
    "second_release" are told in words, "global" only as a switch from tracking, "local"
    and "" not at all, anything else verbatim. The estimate's verdict
    (:func:`estimator.verdict`: the word every surface says) is logged when its word
    changes (the sentence's numbers change every step); ``v``: that verdict, where the
    caller has it (else made here)."""
    lines: list[tuple[str, str]] = []
    if event == "onset" and e is not None:
        lines.append((f"contact onset: {e.body}, s = {e.s:.3f}, |F| = {e.amplitude:.1f} N "
                      f"({e.method} search, {e.evaluations} evaluations)", "INFO"))
    elif event == "onset":
        lines.append(("contact onset", "INFO"))
    elif event == "release":
        lines.append(("contact released", "INFO"))
    elif event == "second_onset" and e is not None:
        lines.append(("second contact onset: " + " and ".join(
            f"{c.body} (s = {c.s:.3f}, {c.amplitude:.1f} N)" for c in e.contacts), "INFO"))
    elif event == "second_release" and e is not None:
        lines.append((f"second contact released: one contact explains the torques, "
                      f"{e.body} (s = {e.s:.3f})", "INFO"))
    elif event == "global" and word in ("", Word.LOCATED):
        # After an ambiguous estimate the estimator searches globally every step: only a
        # switch from tracking is news.
        where = f": {e.body}, s = {e.s:.3f}" if e is not None else ""
        lines.append((f"switch to global search (tracking lost){where}", "INFO"))
    elif event and event not in ("local", "global"):
        lines.append((str(event), "INFO"))
    v = None if e is None else v if v is not None else verdict(robot, e)
    if v is not None and v.word != word:
        lines.append((verdict_line(v), "INFO" if v.word == Word.LOCATED else "WARN"))
    return lines, (v.word if v is not None else "")


def verdict_line(v: Verdict) -> str:
    """The events line of a verdict: "WORD: sentence (links a b)"."""
    return f"{v.text} (links {v.links_text})"
