"""The landscape and profile views of a recording's full steps in columns (``send_columns``,
one call per entity and kind of row): what :meth:`app.recording.RunRecorder.log_views` logs
at each step, the same entities, components and values (a landscape of the normal force
model, as :class:`app.analyze.record.LogRecording`'s recorder computes).

:func:`landscape_view` runs at the step (the cost image as float16 and the profile curve:
64 kB a step held); :func:`send_views` sends the held steps' views with the block."""

from __future__ import annotations

import numpy as np
import rerun as rr

from app.recording import RunRecorder
from app.recording.layout import (
    EST_COLOR,
    LINE,
    MARKER,
    RIVAL_COLOR,
    SAMPLE_COLOR,
    SAMPLE_MARKER,
    VALLEY_COLOR,
)
from estimator import ContactEstimate

__all__ = ["landscape_view", "send_views"]

_PROFILE_COLOR = (230, 230, 230)
_INTERVAL = rr.components.Radius.ui_points(3.0)


def landscape_view(recorder: RunRecorder, q: np.ndarray, tau: np.ndarray,
                   e: ContactEstimate | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(cost image (n_phi, n_s) float16, profile curve (n_s, 2) pixels) of a full step, or
    None where log_views clears them (no estimate, or tau [N m] all zero)."""
    if e is None or not np.any(tau):
        return None
    landscape = recorder._landscape_for(q, tau)
    curve = np.column_stack([recorder._x(landscape.s), recorder._y_profile(landscape.profile)])
    return landscape.cost.astype(np.float16), curve


def _send(path: str, index, cols, rec) -> None:
    rr.send_columns(path, index, cols, recording=rec)


def _clear(paths, index, n: int, rec) -> None:
    if n:
        cols = rr.Clear.columns(is_recursive=[False] * n)
        for path in paths:
            _send(path, index, cols, rec)


def send_views(recorder: RunRecorder, views: list, es: list, index_at) -> None:
    """The views of the held full steps: ``views`` (each :func:`landscape_view`'s answer),
    ``es`` their estimates (None: none), ``index_at`` the time columns at given positions in
    these lists."""
    rec = recorder.rec
    drawn = [i for i, v in enumerate(views) if v is not None]
    bare = [i for i, v in enumerate(views) if v is None]
    _clear(("landscape/cost", "profile/curve", "profile/normal"), index_at(bare), len(bare), rec)
    if drawn:
        n_phi, n_s = recorder.landscape_shape
        n, at = len(drawn), index_at(drawn)
        _send("landscape/cost", at, rr.DepthImage.columns(
            buffer=[views[i][0].tobytes() for i in drawn],
            format=[rr.components.ImageFormat(width=n_s, height=n_phi,
                                              channel_datatype="F16")] * n,
            meter=[1.0] * n, colormap=["viridis"] * n, depth_range=[(0.0, 1.0)] * n,
            draw_order=[0.0] * n), rec)
        _send("profile/curve", at, rr.LineStrips2D.columns(
            strips=[views[i][1] for i in drawn], colors=[_PROFILE_COLOR] * n,
            radii=[LINE] * n), rec)
        _clear(("profile/normal",), at, n, rec)
    hit = [i for i, e in enumerate(es) if e is not None]
    if hit:
        _send_markers(recorder, [es[i] for i in hit], lambda js: index_at([hit[j] for j in js]))


def _points(recorder: RunRecorder, path: str, at, pts: list[np.ndarray], style: dict,
            labels: list | None = None) -> None:
    """Points2D rows: each row's points (and labels) with one of each ``style`` field."""
    rec, n = recorder.rec, len(pts)
    cols = rr.Points2D.columns(positions=np.concatenate(pts).reshape(-1, 2),
                               **({"labels": [x for xs in labels for x in xs]}
                                  if labels is not None else {}))
    _send(path, at, cols.partition([len(p) for p in pts]), rec)
    _send(path, at, rr.Points2D.columns(**{k: [v] * n for k, v in style.items()}), rec)


def _send_markers(recorder: RunRecorder, es: list[ContactEstimate], index_at) -> None:
    """The estimate's markers on the views (log_views' _log_estimate_2d), rows with one."""
    rec, x, y = recorder.rec, recorder._x, recorder._y
    n = len(es)
    sampled = [i for i, e in enumerate(es) if len(e.samples)]
    _clear(("landscape/samples",), index_at([i for i in range(n) if not len(es[i].samples)]),
           n - len(sampled), rec)
    if sampled:
        _points(recorder, "landscape/samples", index_at(sampled),
                [np.column_stack([x(es[i].samples[:, 0]), y(es[i].samples[:, 1])])
                 for i in sampled],
                {"colors": SAMPLE_COLOR, "radii": SAMPLE_MARKER, "draw_order": 30.0})
    rivals = [i for i, e in enumerate(es) if e.candidates]
    _clear(("landscape/candidates",), index_at([i for i in range(n) if not es[i].candidates]),
           n - len(rivals), rec)
    if rivals:
        _points(recorder, "landscape/candidates", index_at(rivals),
                [np.column_stack([x([c.s for c in es[i].candidates]),
                                  y([c.phi for c in es[i].candidates])]) for i in rivals],
                {"colors": RIVAL_COLOR[:3], "radii": MARKER, "show_labels": False,
                 "draw_order": 40.0},
                labels=[[c.kind for c in es[i].candidates] for i in rivals])
    at = index_at(range(n))
    _send("landscape/estimate", at, rr.Points2D.columns(
        positions=[[x(e.s), y(e.phi)] for e in es], colors=[EST_COLOR] * n, radii=[MARKER] * n,
        labels=["estimate"] * n, show_labels=[False] * n, draw_order=[50.0] * n), rec)
    h = 0.5 * recorder.landscape_shape[0]
    xe = [float(x(e.s)) for e in es]
    _send("profile/estimate", at, rr.LineStrips2D.columns(
        strips=[[[v, 0.0], [v, h]] for v in xe], colors=[EST_COLOR] * n, radii=[LINE] * n,
        labels=["estimate"] * n, show_labels=[False] * n), rec)
    y0 = float(recorder._y_profile(0.0)) + 0.02 * h
    _send("profile/interval", at, rr.LineStrips2D.columns(
        strips=[[[x(e.interval[0]) - 0.5, y0], [x(e.interval[1]) + 0.5, y0]] for e in es],
        colors=[EST_COLOR] * n, radii=[_INTERVAL] * n), rec)
    valleys = [i for i, e in enumerate(es) if e.valleys]
    _clear(("profile/valleys",), index_at([i for i in range(n) if not es[i].valleys]),
           n - len(valleys), rec)
    if valleys:
        strips = [[[[x(a), y0 + 0.03 * h], [x(b), y0 + 0.03 * h]] for a, b in es[i].valleys]
                  for i in valleys]
        vat = index_at(valleys)
        _send("profile/valleys", vat, rr.LineStrips2D.columns(
            strips=[s for ss in strips for s in ss]).partition([len(ss) for ss in strips]), rec)
        _send("profile/valleys", vat, rr.LineStrips2D.columns(
            colors=[VALLEY_COLOR] * len(valleys), radii=[_INTERVAL] * len(valleys)), rec)
