"""Contact onset and release from the size of the external torque, with hysteresis."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import EstimatorError, check_int, check_real
from .options import MAX_TORQUE


@dataclass(frozen=True)
class DetectionThresholds:
    r"""When a torque vector counts as a contact.

    ``on = max(min_torque, onset_sigmas * noise_std * sqrt(nv))``: the norm of pure noise
    is about ``noise_std * sqrt(nv)``, so ``onset_sigmas`` is a margin in noise norms.
    ``off = release_ratio * on`` (< on) so that a torque hovering at the threshold does not
    make the state chatter.

    Raises:
        EstimatorError: ``on`` not a finite real >= 0, or ``off`` not one in [0, on].
    """

    on: float
    """[N m] |tau_ext| above which a contact starts."""
    off: float
    """[N m] |tau_ext| below which an active contact ends."""

    def __post_init__(self):
        on = check_real("on", self.on, 0.0, unit="N m")
        off = check_real("off", self.off, 0.0, unit="N m")
        if off > on:
            raise EstimatorError(
                f"thresholds: expected 0 <= off <= on, got off={off!r}, on={on!r} [N m]"
            )
        object.__setattr__(self, "on", on)
        object.__setattr__(self, "off", off)

    @classmethod
    def from_noise(
        cls,
        nv: int,
        noise_std: float,
        min_torque: float,
        onset_sigmas: float = 5.0,
        release_ratio: float = 0.6,
    ) -> DetectionThresholds:
        """The thresholds of ``nv`` joints at the per-joint noise ``noise_std`` [N m] (the
        bounds of EstimatorOptions: finite, >= 0; release_ratio in (0, 1)).

        Raises:
            EstimatorError: an argument of the wrong type or out of range (NaN and inf
                included), naming it, what was expected and what came.
        """
        nv = check_int("nv", nv, 1)
        noise_std = check_real("noise_std", noise_std, 0.0, MAX_TORQUE, unit="N m")
        min_torque = check_real("min_torque", min_torque, 0.0, MAX_TORQUE, unit="N m")
        onset_sigmas = check_real("onset_sigmas", onset_sigmas, 0.0, 1e6)
        release_ratio = check_real("release_ratio", release_ratio, 0.0, 1.0, lo_open=True,
                                   hi_open=True)
        on = max(min_torque, onset_sigmas * noise_std * math.sqrt(nv))
        return cls(on=on, off=release_ratio * on)


class ContactDetector:
    """A two-threshold (Schmitt trigger) contact state.

    ``update(norm)`` returns the state after this sample; ``onset`` / ``release`` say
    whether this sample changed it.

    Raises:
        EstimatorError: ``thresholds`` not a DetectionThresholds; ``update`` of a norm that
            is not a finite real >= 0 (the state is left unchanged).
    """

    def __init__(self, thresholds: DetectionThresholds):
        if not isinstance(thresholds, DetectionThresholds):
            raise EstimatorError(
                f"thresholds: expected a DetectionThresholds, got {type(thresholds).__name__}"
            )
        self.thresholds = thresholds
        self.active = False
        self.onset = False
        self.release = False

    def update(self, tau_norm: float) -> bool:
        """The state after a sample of |tau_ext| = ``tau_norm`` [N m]."""
        tau_norm = check_real("tau_norm", tau_norm, 0.0, unit="N m")
        was = self.active
        if self.active:
            self.active = tau_norm >= self.thresholds.off
        else:
            self.active = tau_norm > self.thresholds.on
        self.onset = self.active and not was
        self.release = was and not self.active
        return self.active

    def reset(self) -> None:
        self.active = self.onset = self.release = False
