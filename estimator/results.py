"""The estimator's results: what an estimate says, as frozen dataclasses.

``ContactEstimate`` (the answer), ``Contact`` (one of its one or two contacts),
``Candidate`` (another place that fits about as well), ``Reason`` (a machine-readable doubt
with its sentence) and its codes, ``ReasonCode`` (a str enum: each member carries the
sentence that says what it means, gravest ambiguity first), ``Landscape`` and
``PairLandscape`` (the objective on grids, for plots). Nothing here computes an estimate:
numpy only, so that every other module of the package may import it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, fields

import numpy as np


def frozen(a) -> np.ndarray:
    """A read-only float copy of ``a``."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


_FIELD_COUNT: dict[type, int] = {}


def filled(cls, values: dict):
    """``cls(**values)`` for a frozen dataclass given every one of its fields: the values go
    straight into the instance's __dict__ (the generated __init__ sets each through
    object.__setattr__, the larger part of a small result's cost). With a field missing
    (defaults), through the class's __init__."""
    n = _FIELD_COUNT.get(cls)
    if n is None:
        n = _FIELD_COUNT[cls] = len(fields(cls))
    if len(values) != n:
        return cls(**values)
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


_LAZY = "_lazy"
"""The instance __dict__ key of a result's not yet computed fields: {field name: thunk}."""
_NONE: dict = {}


class Once:
    """A thunk that computes its value on the first call and hands the same value after
    (shared by the fields of two results that hold one value: an estimate's candidates and
    its own contact's)."""

    __slots__ = ("_make", "_value")

    def __init__(self, make):
        self._make = make

    def __call__(self):
        try:
            return self._value
        except AttributeError:
            self._value = value = self._make()
            self._make = None  # what it was made from may go
            return value


class _LazyField:
    """A dataclass field of a frozen result computed on first read (``filled_lazy``): a
    non-data descriptor, so that the value, once in the instance's __dict__, is read as any
    field's; instances made by the class's __init__ hold every value already."""

    def __init__(self, default):
        self.default = default

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self.default
        d = obj.__dict__
        lazy = d[_LAZY]
        make = lazy.get(self.name)
        if make is None:  # another thread read it first
            return d[self.name]
        d[self.name] = value = make()
        lazy.pop(self.name, None)  # what it was made from may go
        return value


def lazy_fields(cls, *names: str):
    """Let ``filled_lazy`` leave these fields of dataclass ``cls`` to be computed on first
    read. The class reads as before (``fields``, ``replace``, ``repr``, pickling: every
    field read through getattr, __getstate__ computes the rest)."""
    for name in names:
        attr = _LazyField(getattr(cls, name, None))  # None: a default_factory field
        attr.__set_name__(cls, name)
        setattr(cls, name, attr)
    cls.__getstate__ = _getstate
    return cls


def _getstate(self):
    """The instance's __dict__ with every lazy field computed (the thunks do not pickle; a
    name with a leading underscore is a shortcut to a property's value, not a field)."""
    for name in list(self.__dict__.get(_LAZY, ())):
        if not name.startswith("_"):
            getattr(self, name)
    state = dict(self.__dict__)
    state.pop(_LAZY, None)
    return state


def filled_lazy(cls, values: dict, lazy: dict):
    """``filled``, some fields given as thunks (``lazy``: {name: callable}, the class's
    ``lazy_fields``), each called on the field's first read. One more key a
    ContactEstimate reads where given: "_candidate_bodies" (its ``candidate_bodies``, the
    same values without making the candidates)."""
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    obj.__dict__[_LAZY] = lazy
    return obj


class ReasonCode(enum.StrEnum):
    """The code of a Reason, gravest ambiguity first (the order of ``ContactEstimate.reasons``).

    A str (``ReasonCode.RIVAL == "rival"``, ``str(code)`` is the plain word); ``sentence``
    says what it means. A new code goes here (its place sets its order) and its rule in
    estimator/reasons.py."""

    VALLEY = "valley", "a flat valley: too few joints respond, every point along it fits"
    RIVAL = "rival", "another stretch of the arm fits within the tolerance"
    UNCERTAIN = "uncertain", "the best's own basin is wider than ambiguity_distance"
    COAXIAL = "coaxial", ("at a link boundary where both links sit on one joint axis: link k "
                          "or k + 1, and the force makes no torque on that joint")
    MODEL_REJECTED = "model_rejected", ("the fit test rejects a normal force at one point "
                                        "within the sensor noise (fit_pvalue < 0.001)")
    IMPLAUSIBLE_FORCE = "implausible_force", ("the least-squares amplitude exceeds max_force: "
                                              "the explanation needs a lever arm near a joint "
                                              "axis")

    def __new__(cls, value: str, sentence: str):
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.sentence = sentence
        return obj


REASON_CODES: tuple[str, ...] = tuple(c.value for c in ReasonCode)
"""Every code a Reason can carry, gravest ambiguity first (ContactEstimate.reasons)."""
AMBIGUITY_KINDS = (ReasonCode.VALLEY, ReasonCode.RIVAL, ReasonCode.UNCERTAIN)
"""The codes that make an estimate ambiguous, gravest first (``ContactEstimate.ambiguity``)."""


@dataclass(frozen=True)
class Reason:
    """One machine-readable reason to doubt an estimate, with its sentence."""

    code: ReasonCode
    """The kind of doubt (a ReasonCode, a str: ``code == "rival"`` holds; its ``sentence``
    says what the code means)."""
    detail: str
    """Human-readable sentence."""
    bodies: tuple[str, ...] = ()
    """The MJCF bodies the reason names (the rival's, the valley's, the coaxial pair)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Candidate:
    """One explanation of the torques: a radial force at a backbone point."""

    s: float
    """Normalized backbone coordinate, [0, 1]."""
    phi: float
    """[rad] Force direction angle about the segment axis, in [-pi, pi)."""
    body: str
    """MJCF name of the touched body."""
    segment: int
    """Backbone segment index."""
    point: np.ndarray
    """[m] (3,) Point on the backbone (cylinder axis), world frame."""
    surface_point: np.ndarray
    """[m] (3,) Where the force enters the cylinder surface: point - radius * u."""
    force: np.ndarray
    """[N] (3,) Force on the robot, world frame."""
    cost: float
    """Objective 1 - cos(angle between measured and explained torque) at this point."""
    kind: str = "minimum"
    """"minimum" (a local minimum of the profile), "valley_end" (an end of a flat valley) or
    "interval_end" (an end of the best's basin within the noise)."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Contact(Candidate):
    """One of the contacts an estimate explains the torques with (``ContactEstimate.contacts``).
    ``cost`` is the whole estimate's."""

    amplitude: float = 0.0
    """[N] The force's normal component."""
    tau_explained: np.ndarray = field(default_factory=lambda: frozen(np.zeros(0)))
    """[N m] (nv,) The joint torques this contact's force makes."""
    ambiguous: bool = False
    """True when another place for this contact fits within the tolerance."""
    ambiguity: str = ""
    """Gravest kind for this contact: "valley", "rival", "uncertain" or "" (as
    ContactEstimate.ambiguity)."""
    candidates: tuple[Candidate, ...] = ()
    """Other places for this contact that fit about as well (for two contacts: valley and
    interval ends with the other contact fixed, and this contact's member of each rival
    pair)."""
    interval: tuple[float, float] = (0.0, 0.0)
    """(s_lo, s_hi) of this contact's stretch within the noise tolerance."""


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class ContactEstimate(Candidate):
    """The best explanation of one torque measurement, and how it was found."""

    amplitude: float = 0.0
    """[N] The force's normal component (= |force| for the normal force model)."""
    ambiguous: bool = False
    """True when another explanation 2 cm or more away fits within the tolerance."""
    reason: str = ""
    """Why the estimate is ambiguous (empty otherwise)."""
    ambiguity: str = ""
    """The gravest kind of ambiguity found: "valley" (a flat valley: too few joints respond),
    "rival" (another stretch of the arm fits within the noise), "uncertain" (the best's own
    basin is wider than ``ambiguity_distance`` at this noise), or "" (none)."""
    candidates: tuple[Candidate, ...] = ()
    """The other explanations that fit about as well, best first (valley ends included)."""
    valleys: tuple[tuple[float, float], ...] = ()
    """(s_lo, s_hi) of flat stretches of the profile at the best level."""
    interval: tuple[float, float] = (0.0, 0.0)
    """(s_lo, s_hi): the stretch around the best s that fits within the noise tolerance
    (a confidence interval of s; for a tracking step whose basin spans less than half the
    ambiguity distance, just (s, s))."""
    tau_explained: np.ndarray = field(default_factory=lambda: frozen(np.zeros(0)))
    """[N m] (nv,) Joint torques the estimated force makes."""
    tau_norm: float = 0.0
    """[N m] |tau_ext| of the measurement."""
    evaluations: int = 0
    """Objective evaluations spent (profile samples count one each)."""
    solve_time: float = 0.0
    """[s] Wall time of the search, kinematics included."""
    method: str = "profile"
    """"profile", "direct", "cone" (global searches), "local" (a tracking step), "pair" (a
    global two-contact estimate) or "pair_local" (a tracking step on a pair)."""
    force_model: str = "normal"
    """The force model that made it: "normal" (the paper's) or "cone" (the friction cone;
    its tracking steps too, whose ``method`` is "local")."""
    samples: np.ndarray = field(default_factory=lambda: frozen(np.zeros((0, 2))))
    """(N, 2) The (s, phi) points the search evaluated (the profile's grid at its best phi;
    filled for the profile method only with ``keep_samples=True``; a two-contact estimate
    keeps its one-contact search's). The "direct" method also samples the profile to judge
    ambiguity; ``evaluations`` and ``samples`` are DIRECT's own."""

    noise_std: float = 0.0
    """[N m] The per-joint noise level the ambiguity tolerance was judged with (the option,
    or the residual-implied level with ``noise_from_residual``)."""
    fit_pvalue: float = float("nan")
    """Goodness of fit of the normal-force model: P(chi2_{nv-p} > |tau_ext - tau_explained|^2
    / sigma^2) with sigma the ``noise_std`` option (the sensor noise) and p the fitted numbers
    (3; 2 on a planar arm). Below 0.001 the torques are not explained by a normal force at
    one point within the noise (friction, several contacts, a wrong model). nan when
    ``noise_std`` is 0 or for a tracking step whose basin spans less than half the
    ambiguity distance (the plain local step)."""

    reasons: tuple[Reason, ...] = ()
    """Every reason to doubt this estimate, machine-readable (``codes``), gravest ambiguity
    first; empty when the estimate stands as it is. Filled for global searches and for
    tracking steps of an ambiguous contact (judged as the global search judges); the plain
    local step (an unambiguous basin) carries "implausible_force" only."""

    contacts: tuple[Contact, ...] = ()
    """The contacts the torques are explained with, one or two (``max_contacts=2``), the
    strongest first; the top-level point, force and candidates are the first's. For one
    contact it holds that one (filled from this estimate's own fields)."""
    rival_pairs: tuple[tuple[Candidate, Candidate], ...] = ()
    """Two contacts: other pairs of points that explain the torques about as well, 2 cm or
    more away from the estimate's pair, best first."""
    selection: str = ""
    """With ``max_contacts=2``: how the number of contacts was chosen (the one-contact and
    the two-contact fit tests, ``split_significance``); empty otherwise."""

    def __post_init__(self):
        if not self.contacts:  # one contact: it is this estimate
            object.__setattr__(self, "contacts", (own_contact(vars(self)),))

    @property
    def codes(self) -> tuple[str, ...]:
        """The codes of ``reasons``, e.g. ("rival", "model_rejected")."""
        return tuple(r.code for r in self.reasons)

    @property
    def candidate_bodies(self) -> tuple[str, ...]:
        """The candidates' MJCF bodies, best first: ``tuple(c.body for c in candidates)``
        (where the estimate was made with a shortcut to them: without making the
        candidates)."""
        make = self.__dict__.get(_LAZY, _NONE).get("_candidate_bodies")
        if make is not None:
            return make()
        return tuple(c.body for c in self.candidates)

    @property
    def model_fits(self) -> bool:
        """False when ``fit_pvalue`` rejects the normal-force model at the 0.001 level."""
        return not (self.fit_pvalue < 1e-3)

    @property
    def residual_angle_deg(self) -> float:
        """[deg] Angle between measured and explained torque vectors."""
        return float(np.degrees(np.arccos(np.clip(1.0 - self.cost, -1.0, 1.0))))


@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class Landscape:
    """cost(s, phi) on a regular grid, for plots (the paper's Figs. 4 and 7)."""

    s: np.ndarray
    """(ns,) Backbone coordinates."""
    phi: np.ndarray
    """[rad] (nphi,)"""
    cost: np.ndarray
    """(nphi, ns) Objective, 1 - cos, in [0, 2]; 1 where a force makes no torque."""
    profile: np.ndarray
    """(ns,) Best cost over phi at each s (exact, phi eliminated in closed form)."""
    profile_phi: np.ndarray
    """[rad] (ns,) The phi that attains it."""
    boundaries: np.ndarray
    """(nseg + 1,) s of the segment boundaries."""
    force_model: str = "normal"
    """The force model of ``cost`` and ``profile``: "normal" or "cone"."""
    profile_normal: np.ndarray | None = None
    """(ns,) The normal model's profile at the same s (= ``profile`` for the normal model),
    so that the two models can be compared on the same torques."""


# The fields a one-contact estimate's Contact takes from the estimate (kind: "minimum").
CONTACT_FIELDS = ("s", "phi", "body", "segment", "point", "surface_point", "force", "cost",
                   "amplitude", "tau_explained", "ambiguous", "ambiguity", "candidates",
                   "interval")


def own_contact(values: dict, lazy: dict | None = None) -> Contact:
    """The Contact of a one-contact estimate with these field values: its own fields'
    (``lazy``: the estimate's thunks of fields that are not in ``values``, shared)."""
    if not lazy:
        return filled(Contact, {**{name: values[name] for name in CONTACT_FIELDS},
                                 "kind": "minimum"})
    return filled_lazy(Contact, {**{name: values[name] for name in CONTACT_FIELDS
                                    if name not in lazy}, "kind": "minimum"},
                       {name: make for name, make in lazy.items() if name in CONTACT_FIELDS})


lazy_fields(Contact, "candidates", "tau_explained")
lazy_fields(ContactEstimate, "candidates", "reasons", "tau_explained", "contacts")


def contact_count(est: ContactEstimate) -> int:
    """len(est.contacts), without making a one-contact estimate's lazy Contact (judge's)."""
    lazy = est.__dict__.get(_LAZY)
    if lazy is not None and "contacts" in lazy:
        return 1
    return len(est.contacts)


def contacts_view(est: ContactEstimate) -> tuple:
    """``est.contacts`` for reading body, candidates (``candidate_bodies``) and interval;
    for a one-contact estimate whose Contact is not made yet, (est,): that Contact would
    hold the estimate's own values of these (judge's, without making it)."""
    lazy = est.__dict__.get(_LAZY)
    if lazy is not None and "contacts" in lazy:
        return (est,)
    return est.contacts



@dataclass(frozen=True, eq=False)  # holds arrays: == is identity
class PairLandscape:
    """The pair profile over (s1, s2) on the two-contact search's coarse grid
    (``ContactEstimator.pair_landscape``): how well two normal forces at s1 and s2 explain
    the torques; on the grid itself, or resampled onto n uniform s (for an image)."""

    s: np.ndarray
    """(n,) Backbone coordinates of both axes, increasing: the grid's samples (n = K), or
    n uniform s in [0, 1]."""
    cost: np.ndarray
    """(n, n) Pair profile, 1 - cos in [0, 1], symmetric; 1 where the two points are closer
    than ``separation`` (one contact patch). Resampled: each cell the nearest grid sample's."""
    separation: float
    """[m] The least distance between the two points of a pair."""
    samples: int
    """K, the samples of the pair grid (about 128)."""

