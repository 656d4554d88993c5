"""The panel's read-only fields: their labels, hover hints and texts, from a view alone."""

from __future__ import annotations

import math

import numpy as np

from app.live.records import View

__all__ = [
    "LOG_READOUT_LABELS",
    "LOG_UNKNOWN",
    "NONE_TEXT",
    "READOUT_HINTS",
    "READOUT_LABELS",
    "REPLAY_UNKNOWN",
    "log_readouts",
    "log_torque_table",
    "readouts",
]

READOUT_LABELS = (
    "Status",
    "Reason",
    "True link",
    "True s",
    "True φ (deg)",
    "True |F| (N)",
    "Est. link",
    "Est. s",
    "Est. φ (deg)",
    "Est. |F| (N)",
    "Location error (mm)",
    "Direction error (deg)",
    "Amplitude error (%)",
    "Contacts",
    "True link 2",
    "Est. link 2",
    "Est. s 2",
    "Est. |F| 2 (N)",
    "Location error 2 (mm)",
    "Direction error 2 (deg)",
    "Cost",
    "Residual angle (deg)",
    "Evaluations",
    "Solve time (ms)",
    "Noise σ (N m)",
    "Event",
    "Update #",
)
"""Labels of the read-only fields, in panel order (see :func:`readouts`)."""

READOUT_HINTS = {
    "Status": "The estimate's verdict and its reason codes: MODEL DOES NOT FIT (the fit test "
    "rejects the force model; or an implausible force at one place), AMBIGUOUS (valley: too "
    "few joints respond; rival: another stretch of the arm fits within the noise; uncertain: "
    "the best's basin is wider than 2 cm; coaxial: link k or k + 1; or several links), "
    "LOCATED (one link), NO CONTACT or ERROR",
    "True s": "Backbone coordinate of the true contact: 0 at the base, 1 at the tip",
    "True φ (deg)": "Direction of the radial force about the link axis (segment frame x, y)",
    "Location error (mm)": "Distance between the true and the estimated surface points",
    "Direction error (deg)": "Angle between the true and the estimated force",
    "Amplitude error (%)": "(|F_est| - |F_true|) / |F_true|",
    "Cost": "1 - cos(angle between measured and explained joint torques)",
    "Residual angle (deg)": "Angle between the measured and the explained joint torques, "
    "arccos(1 - cost)",
    "Evaluations": "Objective evaluations the search spent",
    "Noise σ (N m)": "Standard deviation of the noise on each joint torque",
    "Event": "Tracking: onset (global search), local (tracking step), global (fallback), "
    "release; two contacts: second_onset, second_release",
    "Contacts": "How many contacts the estimate explains the torques with, and how the "
    "one-vs-two test chose (two-contact estimator only)",
    "Location error 2 (mm)": "The second estimated contact against the nearest true one",
}
"""Hover hints of the readouts."""

NONE_TEXT = "—"
REPLAY_UNKNOWN = "unknown (real data)"
"""Readouts that need the true point or force, in the Franka replay (only the link is known)."""
LOG_UNKNOWN = "unknown (log)"
"""Readouts that need a truth, in the log replay."""
_TRUTH_LABELS = (
    "True s",
    "True φ (deg)",
    "True |F| (N)",
    "Location error (mm)",
    "Direction error (deg)",
    "Amplitude error (%)",
)


def readouts(view: View) -> dict[str, str]:
    """The text of every readout field for a view (keys: :data:`READOUT_LABELS`)."""
    out = dict.fromkeys(READOUT_LABELS, NONE_TEXT)
    out["Status"] = view.status_text
    out["Reason"] = "; ".join(x for x in (view.reason, view.message) if x)  # verdict, note
    tr, e = view.truth, view.estimate
    if tr is not None:
        out["True link"] = f"{tr.body} (segment {tr.segment})"
        out["True s"] = f"{tr.s:.4f}"
        out["True φ (deg)"] = f"{math.degrees(tr.phi):.1f}"
        out["True |F| (N)"] = f"{tr.magnitude:.2f}"
    if e is not None:
        out["Est. link"] = f"{e.body} (segment {e.segment})"
        out["Est. s"] = f"{e.s:.4f}"
        out["Est. φ (deg)"] = f"{math.degrees(e.phi):.1f}"
        out["Est. |F| (N)"] = f"{e.amplitude:.2f}"
        out["Cost"] = f"{e.cost:.3g}"
        out["Residual angle (deg)"] = f"{e.residual_angle_deg:.2f}"
        out["Evaluations"] = str(e.evaluations)
        out["Solve time (ms)"] = f"{1e3 * e.solve_time:.2f}"
    if view.errors is not None:
        loc, ang, amp = view.errors
        out["Location error (mm)"] = f"{loc:.1f}"
        out["Direction error (deg)"] = f"{ang:.1f}"
        out["Amplitude error (%)"] = f"{amp:+.1f}"
    _second_readouts(view, out)
    if not view.noise_on:
        out["Noise σ (N m)"] = "off"
    else:
        out["Noise σ (N m)"] = f"{view.sigma:.3g}" if view.sigma > 0 else "0 (no torque to scale)"
    rp = view.replay
    if rp is not None:  # real data: only the touched link is known
        out["True link"] = f"{rp.true_body} (link {rp.true_link}, touched)"
        for label in _TRUTH_LABELS:
            out[label] = REPLAY_UNKNOWN
        out["Noise σ (N m)"] = f"{view.sigma:.3g} (measured at rest)"
    if view.log is not None:  # a log: no truth, at most the touched link
        for label in _TRUTH_LABELS:
            out[label] = LOG_UNKNOWN
        touched = view.log.touched
        out["True link"] = f"{touched} (touched)" if touched else LOG_UNKNOWN
        out["Noise σ (N m)"] = f"{view.sigma:.3g} ({view.log.noise_source})"
    if view.live is not None:  # a running robot: no truth
        for label in (*_TRUTH_LABELS, "True link"):
            out[label] = LOG_UNKNOWN.replace("log", "live")
        out["Noise σ (N m)"] = f"{view.sigma:.3g} (--noise-std)"
    out["Event"] = view.event or NONE_TEXT
    out["Update #"] = str(view.update_id)
    return out


def _second_readouts(view: View, out: dict[str, str]) -> None:
    """The two-contact readouts: how many contacts, the second truth and estimate."""
    e = view.estimate
    if view.max_contacts == 1:
        out["Contacts"] = "1 (single-contact estimator)"
    elif e is not None:
        n = len(e.contacts)
        out["Contacts"] = f"{n} of at most 2" + (f": {e.selection}" if e.selection else "")
    if len(view.truths) > 1:
        tr = view.truths[1]
        out["True link 2"] = f"{tr.body} (segment {tr.segment}), |F| {tr.magnitude:.2f} N"
    if e is not None and len(e.contacts) > 1:
        c = e.contacts[1]
        out["Est. link 2"] = f"{c.body} (segment {c.segment})"
        out["Est. s 2"] = f"{c.s:.4f}"
        out["Est. |F| 2 (N)"] = f"{c.amplitude:.2f}"
        err = view.contact_errors[1] if len(view.contact_errors) > 1 else None
        if err is not None:
            out["Location error 2 (mm)"] = f"{err[0]:.1f}"
            out["Direction error 2 (deg)"] = f"{err[1]:.1f}"


LOG_READOUT_LABELS = ("Log time (s)", "Log sample", "Detection")
"""Labels of the log replay's read-only fields (see :func:`log_readouts`)."""


def log_readouts(view: View) -> dict[str, str]:
    """The log replay's readouts of a log view (keys: :data:`LOG_READOUT_LABELS`)."""
    info = view.log
    norm = float(np.linalg.norm(view.tau_measured))
    detected = view.estimate is not None
    return {
        "Log time (s)": f"{info.time:.3f} (log {info.span[0]:.3f} to {info.span[1]:.3f})",
        "Log sample": f"{info.sample} of {info.samples}",
        "Detection": (
            "no contact: the observer settles (no detection yet)" if info.settling else
            f"{'CONTACT' if detected else 'no contact'}: |τ_ext| = {norm:.3g} N m, onset "
            f"above {view.threshold:.3g} N m"
            + ("; untared: no rest window found" if info.tare.startswith("NONE") else "")
        ),
    }


def log_torque_table(view: View) -> str:
    """Markdown table of the measured (tared) and the explained joint torques [N m]."""
    tau = np.asarray(view.tau_measured)
    est = view.estimate
    explained = est.tau_explained if est is not None else None
    rows = ["| joint | measured (N m) | explained (N m) |", "|---|---:|---:|"]
    for j, x in enumerate(tau):
        y = NONE_TEXT if explained is None else f"{explained[j]:+.3f}"
        rows.append(f"| {j + 1} | {x:+.3f} | {y} |")
    return "\n".join(rows)
