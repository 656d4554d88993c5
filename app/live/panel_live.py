"""The panel's live folder (``--live``): pause / follow, the scrub slider, the readouts of
the sample shown and of keeping up, and the scrolling timeline of |tau_ext| and |F|.

:func:`live_folder` builds it on a :class:`app.live.gui.Panel` from the session's
:class:`~app.live.records.PanelSetup`; :func:`show_live` writes a live view into it;
:func:`live_readouts` are its texts (no viser: tests read them).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from app.live import display
from app.live.controls import add
from app.live.modes.live import LIVE_BACK, LIVE_PAUSE, TIMELINE_SECONDS
from app.live.records import PanelSetup, View

__all__ = ["LIVE_READOUT_LABELS", "live_folder", "live_readouts", "show_live"]

LIVE_READOUT_LABELS = ("Live sample", "Live detection", "Keeping up", "Transport", "Latency (ms)",
                       "Source says")
"""Labels of the live folder's read-only fields (see :func:`live_readouts`)."""


def live_folder(p, gui, setup: PanelSetup) -> None:
    """The live view's folder on panel ``p`` (nothing without a live source)."""
    p.live_pause = None
    info = setup.live
    if info is None:
        return
    inputs = p.inputs
    window = float(min(info.window, LIVE_BACK.hi))
    with gui.add_folder("Live (ROS 2)", expand_by_default=True):
        gui.add_markdown(
            f"**Live** from `{info.label}`: the watch's estimate of each sample as it "
            f"arrives. *Pause live* holds the sample shown; *Seconds back* scrubs back from "
            f"the pause over the buffered minutes.")
        p.live_pause = add(gui, LIVE_PAUSE, hint="Hold the sample shown (samples keep "
                           "arriving and are buffered); click again to follow the newest")
        p._register(p.live_pause, LIVE_PAUSE)
        p._live_following = True

        @p.live_pause.on_click
        async def _(event) -> None:
            inputs.put(LIVE_PAUSE.key, p._live_following)  # following: pause; else follow

        p._live_back_control = replace(LIVE_BACK, hi=window)
        p.live_back = p._on(add(gui, p._live_back_control, 0.0,
                                hint="Seconds before the pause of the sample shown (moving "
                                "it pauses)"), p._live_back_control)
        p.live_readouts = {label: gui.add_text(label, initial_value="", disabled=True)
                           for label in LIVE_READOUT_LABELS}
        z = np.zeros(1)
        p.live_plot = gui.add_uplot(
            data=(z, z, z),
            series=(
                {"label": "t (s)"},
                {"label": "|τ_ext| (N m)", "stroke": display.PALETTE["blue"], "width": 2,
                 "scale": "Nm"},
                {"label": "|F| est. (N)", "stroke": display.ESTIMATE_HEX, "width": 2,
                 "scale": "N"},
            ),
            scales={"x": {"time": False}, "Nm": {"auto": True}, "N": {"auto": True}},
            axes=({"label": "s before the sample shown"},
                  {"label": "|τ_ext| (N m)", "scale": "Nm", "side": 3},
                  {"label": "|F| (N)", "scale": "N", "side": 1}),
            title=f"Live timeline: the last {TIMELINE_SECONDS:g} s",
            aspect=2.0,
        )
    p._live_texts = {}
    p._live_plot_key = None


def live_readouts(view: View) -> dict[str, str]:
    """The live folder's texts of a live view (keys: :data:`LIVE_READOUT_LABELS`)."""
    info = view.live
    c = info.counts
    where = "following" if info.following else f"paused, {info.back:.1f} s back"
    if info.step < 0:
        sample = f"none yet ({'tare window filling' if c.samples else 'waiting'}); {where}"
        detection = "no estimate yet"
    else:
        sample = f"t = {info.time:.3f} s, sample {info.step}; {where}"
        norm = float(np.linalg.norm(view.tau_measured))
        detection = (f"{'CONTACT' if view.estimate is not None else 'no contact'}: "
                     f"|τ_ext| = {norm:.3g} N m, onset above {view.threshold:.3g} N m")
    behind = (f"{c.skipped} skipped (estimator behind)" if c.skipped
              else "nothing skipped")
    thinned = f"; {c.thinned} not kept in the buffer" if c.thinned else ""
    lag = "" if info.lag is None else f"{1e3 * info.lag:.1f} estimate to this view; " + (
        f"{1e3 * info.stamp_lag:.0f} stamp to estimate" if abs(info.stamp_lag) < 60.0
        else "stamp to estimate unknown (the publisher's clock is not this one's)")
    said = c.error or (c.lines[-1] if c.lines else "")
    return {
        "Live sample": sample,
        "Live detection": detection,
        "Keeping up": f"{c.estimated} of {c.samples} estimated, {behind}{thinned}; "
                      f"{info.span:.0f} s buffered",
        "Transport": f"{c.lost} lost, {c.rejected} rejected, {c.restarts} restarts, "
                     f"{c.stalls} stalls",
        "Latency (ms)": lag,
        "Source says": said,
    }


def show_live(p, view: View) -> None:
    """Write a live view into the folder: the button's label, the slider, the readouts,
    the timeline (only what changed)."""
    if getattr(p, "live_pause", None) is None or view.live is None:
        return
    info = view.live
    p._live_following = info.following
    label = "Pause live" if info.following else "Follow live"
    if p.live_pause.label != label:
        p.live_pause.label = label
    if p.live_back.value != round(info.back, 1):
        p.live_back.value = round(info.back, 1)
    for name, text in live_readouts(view).items():
        if p._live_texts.get(name) != text:
            p.live_readouts[name].value = text
            p._live_texts[name] = text
    key = (info.step, info.following, info.back)
    t, tau, f = info.timeline
    if key != p._live_plot_key and len(t):
        p.live_plot.data = (t, tau, f)
        p._live_plot_key = key
