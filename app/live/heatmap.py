"""The objective landscape as an RGB image: a viridis colour map and markers drawn in numpy.

No matplotlib: this runs on every drag event. The image has ``s`` (0 at the base, 1 at the
tip) left to right and ``phi`` from +pi (top row) down to -pi (bottom row). The colour is
the angle between the measured and the explained torque vectors, ``arccos(1 - cost)``, on a
square-root scale from 0 (dark: explains the torques) to 180 degrees (bright): the root
spreads out the few degrees around the minima where the interesting structure is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["VIRIDIS", "cost_colours", "blank_image", "colormap", "landscape_image", "pixel_of"]

# matplotlib's viridis at 0, 0.1, ..., 1 (8-bit), interpolated to 256 entries.
_VIRIDIS_STOPS = np.array(
    [
        (68, 1, 84),
        (72, 36, 117),
        (65, 68, 135),
        (53, 95, 141),
        (42, 120, 142),
        (33, 145, 140),
        (34, 168, 132),
        (68, 191, 112),
        (122, 209, 81),
        (189, 223, 38),
        (253, 231, 37),
    ],
    dtype=float,
)
VIRIDIS = (
    np.stack(
        [
            np.interp(np.linspace(0, 1, 256), np.linspace(0, 1, 11), _VIRIDIS_STOPS[:, c])
            for c in range(3)
        ],
        axis=1,
    )
    .round()
    .astype(np.uint8)
)
"""(256, 3) uint8 viridis look-up table."""


TRUE_COLOUR = (255, 255, 255)
"""The true contact's ring (white, with a black rim: the 3D view's near-black would vanish
in the dark minima)."""
ESTIMATE_COLOUR = (255, 130, 0)
"""The estimate's cross: orange, as the estimated force arrow in the 3D view."""
CANDIDATE_COLOUR = (255, 150, 200)
SAMPLE_COLOUR = (20, 20, 20)
BOUNDARY_COLOUR = (235, 235, 235)


def colormap(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(..., 3) uint8 viridis colours of ``values`` scaled from [lo, hi] (clipped; NaN: grey)."""
    v = np.asarray(values, dtype=float)
    idx = np.clip((v - lo) / (hi - lo) * 255.0, 0, 255)
    out = VIRIDIS[np.nan_to_num(idx, nan=0).astype(np.intp)]
    out[~np.isfinite(v)] = 128
    return out


def cost_colours(cost: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 colours of objective values (1 - cos of the torque angle, in [0, 2])."""
    angle = np.degrees(np.arccos(np.clip(1.0 - np.asarray(cost, dtype=float), -1.0, 1.0)))
    return colormap(np.sqrt(angle / 180.0), 0.0, 1.0)


def blank_image(height: int, width: int, shade: int = 200) -> np.ndarray:
    """(height, width, 3) uint8 plain grey image (shown when there is no landscape)."""
    return np.full((height, width, 3), shade, dtype=np.uint8)


def pixel_of(s, phi, height: int, width: int, upscale: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (row, col) of (s, phi) points in an image of the landscape grid (upscaled).

    The grid has ``n_s = width / upscale`` samples ``s = linspace(0, 1, n_s)`` and
    ``n_phi = height / upscale`` samples ``phi = -pi + j 2 pi / n_phi`` (the estimator's
    Landscape), drawn with phi = +pi at the top: a grid sample lands in its own cell.
    phi is wrapped into [-pi, pi).
    """
    n_s, n_phi = width / upscale, height / upscale
    s = np.asarray(s, dtype=float)
    phi = (np.asarray(phi, dtype=float) + np.pi) % (2 * np.pi) - np.pi
    col = np.floor((s * (n_s - 1) + 0.5) * upscale)
    row = np.floor((n_phi - 0.5 - (phi + np.pi) / (2 * np.pi) * n_phi) * upscale)
    return (
        np.clip(row, 0, height - 1).astype(np.intp),
        np.clip(col, 0, width - 1).astype(np.intp),
    )


def _put(img: np.ndarray, rows, cols, colour, alpha: float = 1.0) -> None:
    rows, cols = np.asarray(rows), np.asarray(cols)
    ok = (rows >= 0) & (rows < img.shape[0]) & (cols >= 0) & (cols < img.shape[1])
    rows, cols = rows[ok], cols[ok]
    if alpha >= 1.0:
        img[rows, cols] = colour
    else:
        old = img[rows, cols].astype(float)
        img[rows, cols] = (old * (1 - alpha) + np.asarray(colour, float) * alpha).astype(np.uint8)


def _cross(img, r, c, colour, size: int) -> None:
    d = np.arange(-size, size + 1)
    for w in (-1, 0, 1):  # 3 px thick
        _put(img, r + d, c + d + w, colour)
        _put(img, r + d, c - d + w, colour)


def _ring(img, r, c, colour, radius: int) -> None:
    a = np.linspace(0, 2 * np.pi, 8 * radius, endpoint=False)
    for rr in (radius - 1, radius, radius + 1):
        _put(
            img,
            np.round(r + rr * np.sin(a)).astype(int),
            np.round(c + rr * np.cos(a)).astype(int),
            colour,
        )


def landscape_image(
    cost: np.ndarray,
    boundaries: Sequence[float] = (),
    samples: np.ndarray | None = None,
    true_point: tuple[float, float] | None = None,
    estimate: tuple[float, float] | None = None,
    candidates: Sequence[tuple[float, float]] = (),
    true_span: tuple[float, float] | None = None,
    upscale: int = 2,
    max_samples: int = 1500,
) -> np.ndarray:
    """The heat map with its markers.

    Args:
        cost: (n_phi, n_s) objective on a grid with phi ascending from -pi (row 0) and s
            ascending from 0 (column 0), as in ``estimator.Landscape.cost``.
        boundaries: s of the segment boundaries (drawn as light vertical lines).
        samples: (N, 2) (s, phi) points the search evaluated (small dark dots; at most
            ``max_samples`` of them, evenly thinned).
        true_point: (s, phi) of the true contact (white ring).
        estimate: (s, phi) of the estimate (red cross).
        candidates: (s, phi) of rival explanations (pink crosses).
        true_span: (s_lo, s_hi) of the touched link when only the link is known (the
            Franka replay): white bars along the top and bottom edges over that stretch.
        upscale: each grid cell becomes ``upscale x upscale`` pixels.

    Returns:
        (upscale * n_phi, upscale * n_s, 3) uint8 RGB, phi = +pi in the top row.
    """
    img = cost_colours(np.asarray(cost)[::-1])  # top row = largest phi
    if upscale > 1:
        img = np.repeat(np.repeat(img, upscale, axis=0), upscale, axis=1)
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    rows_all = np.arange(h)
    for b in boundaries:
        _, c = pixel_of(b, 0.0, h, w, upscale)
        _put(img, rows_all, np.full(h, c), BOUNDARY_COLOUR, alpha=0.7)
    if samples is not None and len(samples):
        samples = np.asarray(samples, dtype=float)
        if len(samples) > max_samples:
            samples = samples[:: int(np.ceil(len(samples) / max_samples))]
        r, c = pixel_of(samples[:, 0], samples[:, 1], h, w, upscale)
        _put(img, r, c, SAMPLE_COLOUR, alpha=0.75)
    for s, phi in candidates:
        r, c = pixel_of(s, phi, h, w, upscale)
        _cross(img, int(r), int(c), CANDIDATE_COLOUR, 3)
    if true_span is not None:
        _, c0 = pixel_of(true_span[0], 0.0, h, w, upscale)
        _, c1 = pixel_of(true_span[1], 0.0, h, w, upscale)
        cols = np.arange(int(c0), int(c1) + 1)
        bar = max(3, h // 40)
        for r0 in (0, h - bar - 1):
            for r in range(r0, r0 + bar + 1):  # white bar with a black rim
                edge = r in (r0, r0 + bar)
                _put(img, np.full(len(cols), r), cols, (0, 0, 0) if edge else TRUE_COLOUR)
    if true_point is not None:
        r, c = pixel_of(*true_point, h, w, upscale)
        _ring(img, int(r), int(c), (0, 0, 0), 8)
        _ring(img, int(r), int(c), TRUE_COLOUR, 6)
    if estimate is not None:
        r, c = pixel_of(*estimate, h, w, upscale)
        _cross(img, int(r), int(c), ESTIMATE_COLOUR, 5)
    return img
