r"""The onset level of one log: measured from its rest windows when the tare measured them.

Rule (fixed before it was tested, issue 20): with ``onset`` "auto" and at least one rest
window of the tare that measured its residual (:attr:`RestWindow.measured`: at least
MIN_GAP_SAMPLES samples), the onset is

    on = max(floor, max over those windows of (ONSET_NOISE_NORMS * noise_w + level_w))

where ``noise_w`` [N m] is the RMS of |tau - bias_w| over the window (the rest residual's
norm after the tare), ``level_w`` the larger of its drift and jump (how far its level moved
within the window, :func:`~app.analyze.tare.level_of`), and ``floor`` = min(min_torque,
MEASURED_FLOOR). Otherwise (no tare, no measured window, or ``onset`` "fixed") the onset is
the estimator's own, max(min_torque, onset_sigmas * noise_std * sqrt(nv)), and the summary
says so. The release level stays release_ratio times the onset.

Why: ``min_torque`` (0.5 N m) stands for the rest bias and model error that nobody measured
(the Panda's ~0.7 N m at rest before a tare). A tare that measured the rest window has
measured what is left of them: the noise (5 noise norms: the chance that pure noise of 7
joints crosses it is below 1e-30 a sample) and the level's movement over the window (a bias
that drifts that much may have drifted that much more by the touch). MEASURED_FLOOR is a
chosen floor, not a measured one: a torque under 0.1 N m is not called a contact whatever
the rest says (a tenth of the Panda's unmeasured rest bias, and 0.2 N m under the weakest
touch of the Franka extract). Limit: the rest window measures the arm at rest; a model error
that grows with speed is not in it (it reads as contact on a moving arm if it exceeds the
onset: ``--onset fixed`` then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .tare import Tare

__all__ = ["MEASURED_FLOOR", "ONSET_NOISE_NORMS", "ONSETS", "Onset", "measured_on", "onset_of"]

ONSET_NOISE_NORMS = 5.0
"""The measured onset's margin over the rest residual, in its RMS norms."""
MEASURED_FLOOR = 0.1
"""[N m] The least onset a measured rest window may give (a chosen floor)."""
ONSETS = ("auto", "fixed")


@dataclass(frozen=True)
class Onset:
    """The onset level a log is analyzed at, and where it comes from."""

    on: float
    """[N m] |tau_ext| above which a contact starts."""
    measured: bool
    """Whether the tare's rest windows gave it (else: noise_std and min_torque)."""
    why: str
    """One sentence: the figures it comes from."""


def measured_on(noise: float, level: float, floor: float = MEASURED_FLOOR) -> float:
    """[N m] The onset one rest window measures: max(floor, ONSET_NOISE_NORMS * noise +
    level) (nan when it measured nothing)."""
    on = ONSET_NOISE_NORMS * noise + level
    return max(floor, on) if math.isfinite(on) else math.nan


def onset_of(tare: Tare, fixed_on: float, min_torque: float, mode: str = "auto") -> Onset:
    """The onset of a log with ``tare``: measured (see the module docstring) or
    ``fixed_on`` [N m] (the estimator's, from noise_std and min_torque [N m])."""
    windows = [w for w in tare.windows if w.measured]
    if mode == "fixed" or not windows:
        why = ("--onset fixed" if mode == "fixed" else
               "no rest window measured the residual" if tare.windows else
               "no rest window: no tare")
        return Onset(fixed_on, False, f"onset {fixed_on:.3g} N m from --noise-std and "
                     f"--min-torque ({why}: the unmeasured floor)")
    w = max(windows, key=lambda x: ONSET_NOISE_NORMS * x.noise + x.level)
    floor = min(min_torque, MEASURED_FLOOR)
    on = measured_on(w.noise, w.level, floor)
    return Onset(on, True, f"onset {on:.3g} N m measured at rest ({w.t_start:.3f}-"
                 f"{w.t_end:.3f} s: {ONSET_NOISE_NORMS:g} x residual {w.noise:.3f} + level "
                 f"{w.level:.3f} N m, floor {floor:.3g} N m; unmeasured it would be "
                 f"{fixed_on:.3g} N m)")
