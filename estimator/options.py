"""EstimatorOptions: every setting of ContactEstimator as one frozen, validated value.

The one place that lists the allowed names (:data:`METHODS`, :data:`FORCE_MODELS`,
:data:`LOCAL_METHODS`, :data:`DIRECT_ALGORITHMS`) and the bounds on what one estimate may
cost; the app, the experiments and the command lines import them from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .errors import EstimatorError, check_bool, check_choice, check_int, check_real

METHODS = ("profile", "direct")
"""Global searches: the profile (phi eliminated exactly) or nlopt DIRECT (the paper's)."""
FORCE_MODELS = ("normal", "cone")
"""The paper's normal force, or the experimental friction cone."""
LOCAL_METHODS = ("profile", "nlopt")
"""Tracking steps: the profile in a window, or nlopt SLSQP (the paper's FMINCON step)."""
DIRECT_ALGORITHMS = ("DIRECT", "DIRECT_L")
"""nlopt's DIRECT variants: Jones' original, or the locally biased one."""

# Bounds on what one estimate may cost, checked at construction. Each is about a second of
# one core and a few hundred MB at most; the defaults are far below.
MAX_PROFILE_SAMPLES = 200_000
"""Most profile samples per estimate: backbone length / ``grid_spacing`` (normal model)."""
MAX_CONE_SAMPLES = 4_000
"""Most profile samples per estimate with ``force_model="cone"`` (each costs ~500 of the
normal model's: a phi grid and zoom rounds on the cone's surface)."""
MAX_DIRECT_EVALS = 100_000
"""Largest ``direct_maxeval``."""
MAX_POLISH = 1_000
"""Largest ``n_polish``."""
MAX_LANDSCAPE_CELLS = 1_000_000
"""Largest ``n_s * n_phi`` of ``ContactEstimator.landscape``."""
MAX_TORQUE = 1e8
"""[N m] No robot joint sees this; larger torques (and noise levels) are unit errors and
would overflow squares."""


@dataclass(frozen=True)
class EstimatorOptions:
    """ContactEstimator's settings. Validated on construction (``dataclasses.replace``
    validates again): each field's type and range, and their combination; a bad one raises
    EstimatorError naming the option, what was expected and what came. Numbers are stored as
    float / int, flags as bool."""

    method: str = "profile"
    """Global search, one of :data:`METHODS`: "profile" (phi eliminated exactly, dense profile
    over s, polished minima) or "direct" (nlopt DIRECT over (s, phi), the paper's method)."""
    grid_spacing: float = 0.002
    """[m] Arc spacing of the profile's samples; backbone length / grid_spacing is bounded by
    :data:`MAX_PROFILE_SAMPLES` (:data:`MAX_CONE_SAMPLES` for the cone model)."""
    n_polish: int = 4
    """How many of the profile's best grid minima are polished, 1..:data:`MAX_POLISH`."""
    direct_maxeval: int = 1000
    """Evaluation budget of DIRECT, 10..:data:`MAX_DIRECT_EVALS`."""
    direct_algorithm: str = "DIRECT"
    """One of :data:`DIRECT_ALGORITHMS`."""
    direct_polish: bool = True
    """Follow DIRECT by a local gradient polish (nlopt SLSQP)."""
    noise_std: float = 0.0
    """[N m] Standard deviation of the noise on each tau_ext component, 0..:data:`MAX_TORQUE`.
    Sets the detection threshold and the ambiguity tolerance. 0 = noise-free."""
    min_torque: float = 1e-3
    """[N m] |tau_ext| below this is "no contact", whatever the noise."""
    onset_sigmas: float = 5.0
    """Contact starts above ``onset_sigmas * noise_std * sqrt(nv)``, in [0, 1e6] (0: at
    ``min_torque``)."""
    release_ratio: float = 0.6
    """An active contact ends below ``release_ratio`` times the onset level, in (0, 1)."""
    confidence: float = 0.95
    """Of the noise test for rival explanations (chi-square, 2 dof), in (0, 1). The test is
    conservative (tests/test_roundtrip.py checks the coverage)."""
    cost_tol: float = 1e-8
    """Absolute cost margin within which explanations count as equal, in [0, 2] (the cost's
    range)."""
    ambiguity_distance: float = 0.02
    """[m] Rivals closer than this to the best are the same contact (> 0)."""
    max_candidates: int = 8
    """At most this many candidates are reported (>= 1: 0 would switch ambiguity off)."""
    local_window: float = 0.05
    """[m] Half-width, in arc length, of the tracking window around the previous estimate
    (> 0); the window's samples are the global grid's."""
    recheck_every: int = 0
    """While tracking, run a global search every this many steps (0: never)."""
    keep_samples: bool = False
    """Fill ``ContactEstimate.samples`` for the profile method too (DIRECT's samples are
    always kept); costs a full phi evaluation of the grid."""
    local_method: str = "profile"
    """The tracking step, one of :data:`LOCAL_METHODS`: "profile" (the profile's samples in
    the window and a parabola, exact in phi) or "nlopt" (SLSQP over (s, phi) with the
    analytic gradient in a box around the last solution: the paper's FMINCON step)."""
    noise_from_residual: bool = True
    """Raise the noise level used for the ambiguity tolerance to the one the fit's own
    residual implies, ``|tau_ext - tau_explained| / sqrt(nv - p)`` (p = 3 fitted numbers; 2
    on a planar arm). Where the model holds nothing changes; where it does not (tangential
    forces, shells that are not cylinders) this keeps the candidate set honest. The best
    estimate does not change. False: judge with ``noise_std`` alone."""
    force_model: str = "normal"
    """One of :data:`FORCE_MODELS`: "normal" (the paper's: only the normal component acts;
    the radius drops out) or "cone" (experimental: the force may lean off the normal by up to
    atan(friction); five fitted numbers instead of three; tracking steps are global ones;
    profile() and landscape() still show the normal model). The cone needs method
    "profile"."""
    friction: float = 0.5
    """The friction coefficient of the "cone" model, finite >= 0 (0.5: chosen a priori, a
    hand on a painted shell)."""
    model_error: float = 0.0
    """[rad] The angle by which the model's own error turns a true contact's torque away from
    its best explanation at the true point (friction, shells that are not cylinders, link
    lengths, a contact patch: see ``benchmarks/stress.py``), in [0, pi/2). It widens the rival
    tolerance by 1 - cos(model_error) (``ambiguity.rival_tolerance``) on top of the noise; the
    best estimate does not change. 0: an ideal model, as in simulation with the estimator's
    own geometry; for a real arm pass the robot's level, chosen by the stress bench's rule
    (its assets README)."""
    max_force: float = 300.0
    """[N] An amplitude above this is not a plausible touch: the estimate carries the
    "implausible_force" reason (the least-squares force grows without bound toward a joint
    axis, where the lever arm vanishes). 300 N, a priori: above what a hand pushes (ISO/TS
    15066 quasi-static limits, 65-280 N by body region). > 0; ``math.inf``: no bound."""

    max_contacts: int = 1
    """How many simultaneous contacts an estimate may explain the torques with: 1 (the
    paper's single contact) or 2 (``estimator.pair``: a second normal force where one
    cannot explain the torques, by the test of ``split_significance``). 2 needs the normal
    force model and a robot with a degree of freedom left for the two-contact fit test:
    nv >= 7 (six fitted numbers: two points, two 2-D forces), nv >= 5 on a planar arm
    (four); ContactEstimator refuses it otherwise."""
    split_significance: float = 1e-3
    """The one-vs-two test's level, in (0, 1) (``max_contacts=2``): one contact is kept
    unless its fit test rejects it, P(chi2_{nv-3} > |tau_ext - tau_1|^2 / noise_std^2) <
    ``split_significance``; two are reported only when their own fit test then passes,
    P(chi2_{nv-6} > |tau_ext - tau_2|^2 / noise_std^2) >= ``split_significance``. With
    ``noise_std`` 0: "fits" is cost <= ``cost_tol``."""

    def __post_init__(self):
        for name, check in _CHECKS.items():
            object.__setattr__(self, name, check(name, getattr(self, name)))
        if self.force_model == "cone" and self.method != "profile":
            raise EstimatorError(
                f"method: the friction cone has its own search (force_model 'cone'), expected "
                f"'profile', got {self.method!r}"
            )
        if self.max_contacts == 2 and self.force_model != "normal":
            raise EstimatorError(
                f"max_contacts: two contacts need force_model 'normal', got "
                f"{self.force_model!r} (expected max_contacts=1 with the cone)"
            )

    @classmethod
    def for_real_torques(cls, force_model: str = "cone", **overrides) -> EstimatorOptions:
        """The settings for torques of a real arm with that force model (:func:`real_torques`:
        :data:`REAL_TORQUES` for the cone, :data:`REAL_TORQUES_NORMAL` for the normal
        model), other options and ``overrides`` (e.g. ``noise_std``) as given:
        ``EstimatorOptions.for_real_torques(noise_std=0.05)``. Raises EstimatorError for an
        unknown or bad option or force model."""
        return cls.from_dict({**real_torques(force_model), **overrides})

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, options: dict) -> EstimatorOptions:
        """EstimatorOptions(**options), with an EstimatorError (not a TypeError) for an
        unknown name."""
        unknown = sorted(set(options) - set(cls.names()), key=str)
        if unknown:
            raise EstimatorError(f"options: expected names from {cls.names()}, got {unknown}")
        return cls(**options)


REAL_TORQUES = {"force_model": "cone", "friction": 0.3, "model_error": 0.0,
                "noise_from_residual": True}
"""The default for torques of a real arm (``EstimatorOptions.for_real_torques()``): the
friction cone with friction 0.3, no extra ``model_error``, the residual-implied noise level
on. Used by the Franka replay and the Franka report, one estimate per touch. Chosen on the
stress bench over *every moving link* (not links 4-7) and the Franka touches through
``analyze_log``, by the rule fixed before the run (``benchmarks/real_torques.py``'s docstring,
"Choosing the default"): ``python -m benchmarks.real_torques --n 300 --seed 2 --settings
normal normal+1 normal+2 cone cone+1 cone0.3 cone0.3+1``. The cones cover the true link in
99-100 % (lwr7, panda), the normal model in 83-84 % on lwr7 (not eligible); among the cones
friction 0.3 names the fewest links (3.03 / 2.35 an answer; friction 0.5: 3.08 / 2.48, within
0.1) and the true link in the per-sample set of the Franka touches on links 4-7 in 100 %
(0.5: 92 %). The cone fails the rule's speed gate for ``analyze`` (7-19x the normal model's
time on the 21 touches): analyze and the log replay use :data:`REAL_TORQUES_NORMAL` by
default, this one with ``--force-model cone`` (README, "Which default applies where")."""

REAL_TORQUES_NORMAL = {"force_model": "normal", "model_error": math.radians(2.0),
                       "noise_from_residual": True}
"""The real-torques setting of the normal model, for long logs (``analyze``, the log
replay): ``model_error`` 2 deg, the residual-implied noise level on. By the same rule's
step 3 among the settings that pass the speed gate (the normal model with ``model_error``
0 / 1 / 2 deg): the highest coverage on the worse robot, 84 % on lwr7 (0 and 1 deg: 83 %),
96 % on panda."""


def real_torques(force_model: str = "cone") -> dict:
    """The real-torques option set of a force model (a new dict): :data:`REAL_TORQUES` for
    "cone", :data:`REAL_TORQUES_NORMAL` for "normal"; EstimatorError for another name."""
    check_choice("force_model", force_model, FORCE_MODELS)
    return dict(REAL_TORQUES if force_model == "cone" else REAL_TORQUES_NORMAL)


def _choice(choices):
    return lambda name, x: check_choice(name, x, choices)


def _real(lo, hi=float("inf"), unit="", **openness):
    return lambda name, x: check_real(name, x, lo, hi, unit=unit, **openness)


def _int(lo, hi=None):
    return lambda name, x: check_int(name, x, lo, hi)


_CHECKS = {
    "method": _choice(METHODS),
    "grid_spacing": _real(0.0, unit="m", lo_open=True),
    "n_polish": _int(1, MAX_POLISH),
    "direct_maxeval": _int(10, MAX_DIRECT_EVALS),
    "direct_algorithm": _choice(DIRECT_ALGORITHMS),
    "direct_polish": check_bool,
    "noise_std": _real(0.0, MAX_TORQUE, unit="N m"),
    "min_torque": _real(0.0, MAX_TORQUE, unit="N m"),
    "onset_sigmas": _real(0.0, 1e6),
    "release_ratio": _real(0.0, 1.0, lo_open=True, hi_open=True),
    "confidence": _real(0.0, 1.0, lo_open=True, hi_open=True),
    "cost_tol": _real(0.0, 2.0),
    "ambiguity_distance": _real(0.0, unit="m", lo_open=True),
    "max_candidates": _int(1),
    "local_window": _real(0.0, unit="m", lo_open=True),
    "recheck_every": _int(0),
    "keep_samples": check_bool,
    "local_method": _choice(LOCAL_METHODS),
    "noise_from_residual": check_bool,
    "force_model": _choice(FORCE_MODELS),
    "friction": _real(0.0),
    "model_error": _real(0.0, math.pi / 2, unit="rad", hi_open=True),
    "max_contacts": _int(1, 2),
    "split_significance": _real(0.0, 1.0, lo_open=True, hi_open=True),
    "max_force": lambda name, x: (
        math.inf if isinstance(x, float) and x == math.inf
        else check_real(name, x, 0.0, 1e9, lo_open=True, unit="N")
    ),
}
