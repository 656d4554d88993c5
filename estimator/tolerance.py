"""The ambiguity tolerances' statistics: the chi-square survival function, the margins.

"Fits about as well" is a margin on the cost 1 - cos: the noise's share from a chi-square
quantile on the angle, the model error's, and an absolute floor (estimator.ambiguity and
the fit tests of estimator.judge and estimator.multi use them).
"""

from __future__ import annotations

import math

import numpy as np


def chi2_sf(x: float, dof: int) -> float:
    """P(X > x) for X ~ chi-square with ``dof`` degrees of freedom (closed forms, no scipy).

    Even dof 2m: exp(-x/2) sum_{i<m} (x/2)^i / i!; odd dof 2m+1: erfc(sqrt(x/2)) +
    exp(-x/2) sum_{i<m} (x/2)^(i+1/2) / Gamma(i+3/2).
    """
    if dof < 1:
        raise ValueError(f"dof: expected >= 1, got {dof}")
    if x <= 0:
        return 1.0
    if math.isinf(x):
        return 0.0
    h = 0.5 * x
    if dof % 2 == 0:  # terms in log space: (x/2)^i alone would overflow for large x
        log_h = math.log(h)
        return min(1.0, sum(math.exp(-h + i * log_h - math.lgamma(i + 1)) for i in range(dof // 2)))
    total = math.erfc(math.sqrt(h))
    for i in range(dof // 2):
        total += math.exp(-h + (i + 0.5) * math.log(h) - math.lgamma(i + 1.5))
    return min(1.0, total)


_CHI2_2: dict[float, float] = {}


def rival_tolerance(tau_norm: float, noise_std: float, confidence: float, tol_abs: float,
                    model_error: float = 0.0):
    """(tol_rival, tol_flat): cost margins for a rival minimum and for a flat valley.

    ``model_error`` [rad] is the angle by which the model's own error (friction, shells
    that are not cylinders, link lengths, a contact patch) turns a true contact's torque
    away from its best explanation at the true point: the truth's cost can exceed the
    best's by 1 - cos(model_error) whatever the noise, so that much is added to the rival
    tolerance (not to the flatness of valleys, which is a matter of rounding).
    """
    chi2_2 = _CHI2_2.get(confidence)
    if chi2_2 is None:  # chi-square quantile, 2 dof, closed form (kept per confidence)
        chi2_2 = _CHI2_2[confidence] = -2.0 * np.log1p(-confidence)
    tol_noise = 0.5 * chi2_2 * (noise_std / tau_norm) ** 2
    tol_model = 1.0 - math.cos(model_error)
    return tol_abs + tol_noise + tol_model, tol_abs + 1e-3 * tol_noise
