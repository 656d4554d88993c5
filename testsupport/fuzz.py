"""Generated inputs into every public entry point of the estimator; counts what came back.

Hypothesis draws the inputs (arrays of any dtype, shape and value, Python scalars of any
type, huge integers, NaN, inf, subnormals, masked arrays, option dictionaries with unknown
names and wrong types) and each call is classed as

- valid: a result that passes the checks below (finite, in range, of the right shape), or
  the documented "no contact" None;
- EstimatorError: refused with the package's own error (ModelError included);
- other exception: anything else (must be zero);
- invalid result: returned, but NaN/inf, out of range, or an input that should have been
  refused was taken (must be zero);
- warned: a Python warning (RuntimeWarning overflow, ...) during the call (must be zero).

``update`` and the observer are also checked for state: a tracker / observer fed a
sequence with refused samples in it must give exactly what a twin fed only the accepted
samples gives. ``python -m benchmarks.fuzz`` runs them (10,000 per entry point and
robot); tests/test_hardening.py runs the same examples, fewer of them.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from estimator import (
    ContactEstimate,
    ContactEstimator,
    EstimatorError,
    EstimatorOptions,
    Landscape,
    MomentumObserver,
    RobotModel,
    tau_ext_from_dynamics,
)
from estimator.options import (
    DIRECT_ALGORITHMS,
    FORCE_MODELS,
    LOCAL_METHODS,
    MAX_CONE_SAMPLES,
    MAX_PROFILE_SAMPLES,
    MAX_TORQUE,
    METHODS,
)

REPO = Path(__file__).resolve().parents[1]
ROBOTS = ("lwr7", "planar4", "panda")
ENTRY_POINTS = ("estimate", "update", "objective", "landscape", "constructor", "observer",
                "dynamics")
OUTCOMES = ("valid", "EstimatorError", "other exception", "invalid result", "warned")


# ---------------------------------------------------------------------------- strategies
def weighted(*pairs):
    """Draw from strategy i with weight w_i: ``weighted((3, a), (1, b))``. (st.one_of of the
    same strategy repeated does not weight: hypothesis merges the repeats.)"""
    table = [s for w, s in pairs for _ in range(w)]
    return st.integers(0, len(table) - 1).flatmap(lambda i: table[i])


@functools.cache  # building a strategy costs more than drawing from it
def any_scalar():
    """Any single value a careless caller might pass for a number."""
    odd = [10**400, -(10**400), 2**64, np.float32(1.5), np.int64(3), np.bool_(True),
           np.float16("nan"), np.longdouble("1e4000"), np.datetime64("2020-01-01"),
           np.timedelta64(5, "s"), np.array(0.5), np.array([1.0]), float("nan"), 5e-324]
    return st.one_of(
        st.floats(), st.integers(), st.sampled_from(odd), st.booleans(), st.none(),
        st.text(max_size=5), st.binary(max_size=4), st.complex_numbers(),
    )


_DTYPES = st.one_of(hnp.scalar_dtypes(), hnp.unicode_string_dtypes(max_len=4),
                    hnp.byte_string_dtypes(max_len=4))


@functools.cache
def vectors(n: int, scale: float):
    """Inputs for an (n,) vector: mostly well-formed floats of size ``scale`` (so that the
    search runs), and every malformed kind."""
    good = hnp.arrays(np.float64, (n,), elements=st.floats(-scale, scale))
    edge = st.one_of(st.floats(-scale, scale), st.floats(),
                     st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, MAX_TORQUE, 1e9]))
    shapes = st.one_of(st.just((n,)), hnp.array_shapes(min_dims=0, max_dims=3, min_side=0,
                                                         max_side=n + 1))
    masked = st.builds(np.ma.masked_array, good, hnp.arrays(np.bool_, (n,)))
    malformed = st.one_of(
        hnp.arrays(np.float64, (n,), elements=edge),
        hnp.arrays(_DTYPES, shapes),
        st.lists(any_scalar(), min_size=n, max_size=n),
        st.lists(any_scalar(), min_size=n, max_size=n).map(lambda x: np.array(x, dtype=object)),
        st.lists(st.floats(-scale, scale), max_size=n + 2),
        masked, any_scalar(),
    )
    return weighted((3, good), (1, malformed))


@functools.cache
def sizes():
    """Inputs for a landscape's n_s / n_phi."""
    return weighted((8, st.integers(1, 48)), (1, st.integers(-3, 0)), (1, any_scalar()),
                    (1, st.sampled_from([10**7, 2**63, 1001, np.int64(8), 8.0])))


VALID_OPTIONS = dict(
    method=METHODS, grid_spacing=(0.002, 0.01, 1e-4), n_polish=(1, 4, 50),
    direct_maxeval=(10, 200, 5000), direct_algorithm=DIRECT_ALGORITHMS,
    direct_polish=(True, False), noise_std=(0.0, 0.05, 1e-155), min_torque=(0.0, 1e-3),
    onset_sigmas=(0.0, 5.0), release_ratio=(0.1, 0.6, 0.99), confidence=(0.5, 0.95, 0.999),
    cost_tol=(0.0, 1e-8), ambiguity_distance=(0.02, 1.0), max_candidates=(1, 8, 10**6),
    local_window=(0.05, 1.0), recheck_every=(0, 3), keep_samples=(True, False),
    local_method=LOCAL_METHODS, noise_from_residual=(True, False), force_model=FORCE_MODELS,
    friction=(0.0, 0.5, 3.0),
)
"""A few accepted values of each option (the rest of the draws are any_scalar())."""


@functools.cache
def arguments() -> dict:
    """The scalar arguments' strategies, built once."""
    return dict(
        method=weighted((4, st.none()), (1, st.sampled_from(METHODS)), (1, any_scalar())),
        s=weighted((3, st.floats(0, 1)), (1, any_scalar())),
        phi=weighted((3, st.floats(-10, 10)), (1, any_scalar())),
        dt=weighted((4, st.sampled_from([1e-3, 5e-3])), (1, any_scalar())),
        steps=st.integers(1, 5),
        pick=st.integers(0, 2),
        flag=st.booleans(),
    )


@functools.cache
def gains(n: int):
    return weighted((4, st.sampled_from([50.0, 10.0])), (1, any_scalar()), (1, vectors(n, 100.0)))


@functools.cache
def option_dicts():
    names = st.lists(st.sampled_from((*VALID_OPTIONS, "bogus")), unique=True, max_size=5)

    def values(keys):
        return st.fixed_dictionaries({
            k: weighted((3, st.sampled_from(VALID_OPTIONS.get(k, (1,)))), (1, any_scalar()))
            for k in keys
        })

    return names.flatmap(values)


# ---------------------------------------------------------------------------- context
@dataclass
class Context:
    """One robot and what the examples share: estimators and a known contact's torques."""

    name: str
    robot: RobotModel
    estimators: tuple[ContactEstimator, ...]
    q_good: np.ndarray  # [rad] (nq,) mid-range pose
    tau_good: np.ndarray  # [N m] (nv,) a 10 N radial push mid-backbone at q_good

    def __post_init__(self):
        n, tau = self.robot.nv, self.tau_good
        k = st.one_of(st.floats(0.05, 3), st.floats(-3, -0.05))
        near = k.map(lambda k: k * tau)  # torques a contact can make (zero: in ``tiny``)
        tiny = st.sampled_from([1e-300, 1e-160, 1e-100, 0.0]).map(lambda k: k * tau)
        self.q_strategy = weighted((1, st.just(self.q_good)), (3, vectors(n, 3.0)))
        self.tau_strategy = weighted((3, near), (1, tiny), (3, vectors(n, 50.0)))
        self.robot_strategy = st.sampled_from([self.robot] * 8 + ["lwr7.xml", None])


def make_context(name: str) -> Context:
    robot = RobotModel.from_mjcf(REPO / "assets" / name / f"{name}.xml")
    q = 0.5 * (robot.lower + robot.upper) + 0.2
    u = robot.direction(q, 0.7, 0.4)
    tau = robot.point_jacobian(q, 0.7).T @ (10.0 * u)
    ests = (
        ContactEstimator(robot),
        ContactEstimator(robot, method="direct", direct_maxeval=200, noise_std=0.05),
        ContactEstimator(robot, noise_std=1e-160, keep_samples=True, local_method="nlopt"),
    )
    return Context(name, robot, ests, q, tau)


# ---------------------------------------------------------------------------- checks
def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


def _well_formed(x, n: int) -> bool:
    """Would a careful reading of the input take it? (an (n,) float/int array, not masked)"""
    if isinstance(x, np.ma.MaskedArray):
        return False
    try:
        a = np.asarray(x)
    except (TypeError, ValueError, OverflowError):
        return False
    return a.dtype.kind in "fiu" and a.shape == (n,)


def estimate_problem(e, nv: int) -> str:
    """'' if ``e`` is None or a valid ContactEstimate, else what is wrong."""
    if e is None:
        return ""
    if not isinstance(e, ContactEstimate):
        return f"not a ContactEstimate: {type(e).__name__}"
    if not _finite(e.point, e.surface_point, e.force, e.tau_explained, e.s, e.phi, e.cost,
                   e.amplitude, e.tau_norm, e.interval, e.noise_std):
        return "non-finite field"
    if not (0 <= e.s <= 1 and 0 <= e.cost <= 2 and e.amplitude >= 0 and e.tau_explained.shape
            == (nv,)):
        return f"out of range: s={e.s}, cost={e.cost}, amplitude={e.amplitude}"
    if not (math.isnan(e.fit_pvalue) or 0 <= e.fit_pvalue <= 1):
        return f"fit_pvalue {e.fit_pvalue}"
    if any(not _finite(c.point, c.force, c.s, c.cost) for c in e.candidates):
        return "non-finite candidate"
    return ""


def options_problem(o: EstimatorOptions, given_options: dict, robot: RobotModel) -> str:
    """'' if the options hold what was given, with the documented types and bounds."""
    for f in fields(o):
        v = getattr(o, f.name)
        if f.name in given_options and v != given_options[f.name]:
            return f"{f.name}: holds {v!r}, given {given_options[f.name]!r}"
        kind = {"float": float, "int": int, "bool": bool, "str": str}[str(f.type)]
        if type(v) is not kind or (kind is float and not math.isfinite(v)):
            return f"{f.name}: holds {v!r} ({type(v).__name__})"
    cap = MAX_CONE_SAMPLES if o.force_model == "cone" else MAX_PROFILE_SAMPLES
    if robot.total_length / o.grid_spacing > cap:
        return f"grid_spacing {o.grid_spacing}: over the cost bound"
    return ""


def classify(call, check) -> tuple[str, str]:
    """Run ``call()``; (outcome, detail). ``check(result)`` returns '' or a problem."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem = check(call())
            outcome = ("invalid result", problem) if problem else ("valid", "")
        except EstimatorError as exc:
            outcome = ("EstimatorError", str(exc))
        except Exception as exc:  # noqa: BLE001 (the point: anything else is a finding)
            outcome = ("other exception", f"{type(exc).__name__}: {exc}")
    if caught and outcome[0] in ("valid", "EstimatorError"):
        outcome = ("warned", f"{caught[0].category.__name__}: {caught[0].message}")
    return outcome


# ---------------------------------------------------------------------------- examples
def _q_tau(ctx: Context, data):
    return data.draw(ctx.q_strategy, label="q"), data.draw(ctx.tau_strategy, label="tau_ext")


def example_estimate(ctx: Context, data) -> list[tuple[str, str]]:
    est = ctx.estimators[data.draw(arguments()["pick"], label="estimator")]
    q, tau = _q_tau(ctx, data)
    method = data.draw(arguments()["method"], label="method")
    nv = ctx.robot.nv

    def check(e):
        if not (_well_formed(q, nv) and _well_formed(tau, nv)):
            return "a malformed input was taken"
        return estimate_problem(e, nv)

    return [classify(lambda: est.estimate(q, tau, method), check)]


def example_update(ctx: Context, data) -> list[tuple[str, str]]:
    """A sequence of update() calls; a twin fed only the accepted ones must agree."""
    opts = ctx.estimators[data.draw(arguments()["pick"], label="estimator")].options
    est, twin = ContactEstimator(ctx.robot, opts), ContactEstimator(ctx.robot, opts)
    out = []
    nv = ctx.robot.nv
    for _ in range(data.draw(arguments()["steps"], label="steps")):
        q, tau = _q_tau(ctx, data)
        outcome = classify(lambda q=q, tau=tau: est.update(q, tau),
                           lambda e: estimate_problem(e, nv))
        if outcome[0] == "valid":
            e, t = est.last, twin.update(q, tau)
            if (e is None) != (t is None) or (e is not None and (e.s, e.cost) != (t.s, t.cost)):
                outcome = ("invalid result", "differs from a twin fed only accepted samples")
        out.append(outcome)
    return out


def example_objective(ctx: Context, data) -> list[tuple[str, str]]:
    q, tau = _q_tau(ctx, data)
    est = ctx.estimators[0]
    got = classify(lambda: est.objective(q, tau), lambda f: "" if callable(f) else "no function")
    if got[0] != "valid":
        return [got]
    cost = est.objective(q, tau)
    out = [got]
    for _ in range(data.draw(arguments()["steps"], label="points")):
        s = data.draw(arguments()["s"], label="s")
        phi = data.draw(arguments()["phi"], label="phi")

        def check(c, s=s):
            if not (isinstance(c, float) and 0 <= c <= 2):
                return f"cost {c!r}"
            number = isinstance(s, (int, float, np.number, np.ndarray)) and np.ndim(s) == 0
            return "" if number else f"took s={s!r}"

        out.append(classify(lambda s=s, phi=phi: cost(s, phi), check))
    return out


def example_landscape(ctx: Context, data) -> list[tuple[str, str]]:
    q, tau = _q_tau(ctx, data)
    n_s = data.draw(sizes(), label="n_s")
    n_phi = data.draw(sizes(), label="n_phi")

    def check(ls):
        if not isinstance(ls, Landscape) or ls.cost.shape != (int(n_phi), int(n_s)):
            return "wrong type or shape"
        if not _finite(ls.cost, ls.profile, ls.profile_phi):
            return "non-finite landscape"
        return "" if np.all((ls.cost >= 0) & (ls.cost <= 2)) else "cost outside [0, 2]"

    return [classify(lambda: ctx.estimators[0].landscape(q, tau, n_s, n_phi), check)]


def example_constructor(ctx: Context, data) -> list[tuple[str, str]]:
    opts = data.draw(option_dicts(), label="options")
    robot = data.draw(ctx.robot_strategy, label="robot")
    as_object = data.draw(arguments()["flag"], label="as EstimatorOptions")

    def call():
        if as_object:
            return ContactEstimator(robot, EstimatorOptions.from_dict(opts))
        return ContactEstimator(robot, **opts)

    def check(est):
        if not isinstance(est, ContactEstimator) or robot is not ctx.robot:
            return "not an estimator, or a bad robot taken"
        return options_problem(est.options, opts, ctx.robot)

    return [classify(call, check)]


def example_observer(ctx: Context, data) -> list[tuple[str, str]]:
    """An observer and a sequence of samples; a twin fed only the accepted ones must agree."""
    n = ctx.robot.nv
    gain = data.draw(gains(n), label="gain")
    dt = data.draw(arguments()["dt"], label="dt")
    made = classify(lambda: MomentumObserver(ctx.robot, gain, dt),
                    lambda o: "" if isinstance(o, MomentumObserver) else "not an observer")
    if made[0] != "valid":
        return [made]
    obs, twin = MomentumObserver(ctx.robot, gain, dt), MomentumObserver(ctx.robot, gain, dt)
    out = [made]
    for _ in range(data.draw(arguments()["steps"], label="samples")):
        q = data.draw(ctx.q_strategy, label="q")
        qd = data.draw(vectors(n, 5.0), label="qd")
        tau = data.draw(vectors(n, 50.0), label="tau_motor")

        def check(r, q=q, qd=qd, tau=tau):
            if not (isinstance(r, np.ndarray) and r.shape == (n,) and _finite(r)):
                return f"bad estimate {r!r}"
            if np.max(np.abs(r)) > MAX_TORQUE:
                return "estimate beyond MAX_TORQUE"
            return "" if np.array_equal(r, twin.update(q, qd, tau)) else "differs from twin"

        out.append(classify(lambda q=q, qd=qd, tau=tau: obs.update(q, qd, tau), check))
    return out


def example_dynamics(ctx: Context, data) -> list[tuple[str, str]]:
    n = ctx.robot.nv
    q = data.draw(ctx.q_strategy, label="q")
    qd, qdd = data.draw(vectors(n, 5.0), label="qd"), data.draw(vectors(n, 50.0), label="qdd")
    tau = data.draw(vectors(n, 50.0), label="tau_motor")

    def check(r):
        ok = isinstance(r, np.ndarray) and r.shape == (n,) and _finite(r)
        return "" if ok and np.max(np.abs(r)) <= MAX_TORQUE else f"bad tau_ext {r!r}"

    return [classify(lambda: tau_ext_from_dynamics(ctx.robot, q, qd, qdd, tau), check)]


EXAMPLES = {
    "estimate": example_estimate, "update": example_update, "objective": example_objective,
    "landscape": example_landscape, "constructor": example_constructor,
    "observer": example_observer, "dynamics": example_dynamics,
}


# ---------------------------------------------------------------------------- the run
def run(entry: str, ctx: Context, examples: int, seed_: int = 0):
    """(examples run, Counter of call outcomes, up to 5 (outcome, detail) findings)."""
    counts: Counter = Counter()
    findings: list[tuple[str, str]] = []
    n_run = [0]

    @seed(seed_)
    @settings(max_examples=examples, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def go(data):
        outcomes = EXAMPLES[entry](ctx, data)  # drawn in full: an overrun draw stops here
        n_run[0] += 1
        for outcome, detail in outcomes:
            counts[outcome] += 1
            if outcome not in ("valid", "EstimatorError") and len(findings) < 5:
                findings.append((outcome, detail[:200]))

    go()
    return n_run[0], counts, findings
