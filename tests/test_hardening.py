"""Issue 11, estimator part: every bad input refused with an EstimatorError that names the
input, what was expected and what came; a documented "no contact" answer where the torque
is nothing; no state spoiled by a refused sample. Each case below failed before (an
OverflowError, a silent wrong answer, NaN, a foreign exception); the property tests at the
end run testsupport/fuzz.py's generated examples (fewer than its 10,000)."""

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import LWR7, REPO
from estimator import (
    ContactEstimator,
    EstimatorError,
    EstimatorOptions,
    ModelError,
    MomentumObserver,
    RobotModel,
    tau_ext_from_dynamics,
)
from estimator.ambiguity import chi2_sf
from estimator.options import MAX_PROFILE_SAMPLES
from testsupport import fuzz

ROBOT = RobotModel.from_mjcf(LWR7)
EST = ContactEstimator(ROBOT)
Q = np.array([0.3, 0.6, -0.2, -1.1, 0.4, 0.8, 0.1])  # [rad] a bent pose
# [N m] a 10 N radial push at s = 0.7 (J^T F from the model's own Jacobian)
TAU = ROBOT.point_jacobian(Q, 0.7).T @ (10.0 * ROBOT.direction(Q, 0.7, 0.4))


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """No RuntimeWarning (overflow, invalid value) may escape any call here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ---------------------------------------------------------------------------- arrays
BAD_VECTORS = [
    ([10**400] + [0] * 6, "an integer too large for a float"),
    (Q.astype(str), "got dtype <U"),
    (Q.astype("S8"), r"got dtype \|S8"),
    (np.arange(7).astype("datetime64[D]"), r"got dtype datetime64\[D\]"),
    (np.arange(7).astype("timedelta64[s]"), r"got dtype timedelta64\[s\]"),
    (Q + 1j, "got dtype complex128"),
    (np.array(list(Q), dtype=object), "of dtype object"),
    (np.ma.masked_array(Q, mask=[1, 0, 0, 0, 0, 0, 0]), "masked array"),
    (np.ones(7, dtype=bool), "got dtype bool"),
    (["0.1"] * 7, "got dtype <U"),
]


@pytest.mark.parametrize("x, match", BAD_VECTORS)
def test_q_and_tau_of_a_wrong_dtype_are_refused_naming_the_dtype(x, match):
    """Before: 10**400 raised OverflowError; the rest were taken (strings parsed, dates as day
    counts, the imaginary part or the mask dropped) and gave an estimate."""
    want = r"expected real numbers \(a float or integer array\) of shape \(7,\), "
    with pytest.raises(EstimatorError, match=rf"q: {want}.*{match}"):
        EST.estimate(x, TAU)
    with pytest.raises(EstimatorError, match=rf"tau_ext: {want}.*{match}"):
        EST.update(Q, x)
    with pytest.raises(EstimatorError, match=rf"qd: {want}.*{match}"):
        MomentumObserver(ROBOT).update(Q, x, np.zeros(7))


# ---------------------------------------------------------------------------- options
@pytest.mark.parametrize(
    "options, match",
    [
        (dict(release_ratio=1.5), r"release_ratio: expected a real number in \(0, 1\), got 1.5"),
        (dict(release_ratio=math.nan), r"release_ratio: expected .* in \(0, 1\), got nan"),
        (dict(direct_maxeval=math.inf), r"direct_maxeval: expected an integer in \[10, 100000\]"),
        (dict(direct_maxeval="100"), r"direct_maxeval: expected an integer .*, got str '100'"),
        (dict(n_polish=math.nan), r"n_polish: expected an integer in \[1, 1000\], got float"),
        (dict(n_polish=True), r"n_polish: expected an integer .*, got bool True"),
        (dict(noise_std="0.1"), r"noise_std: expected a real number .*, got str '0.1'"),
        (dict(confidence="0.9"), r"confidence: expected a real number in \(0, 1\), got str"),
        (dict(onset_sigmas=math.nan), r"onset_sigmas: expected a real number in \[0, 1e\+06\]"),
        (dict(onset_sigmas=-1.0), r"onset_sigmas: expected .*, got -1.0"),
        (dict(recheck_every=-1), r"recheck_every: expected an integer >= 0, got int -1"),
        (dict(max_candidates=0), r"max_candidates: expected an integer >= 1, got int 0"),
        (dict(keep_samples="no"), r"keep_samples: expected True or False, got str 'no'"),
        (dict(friction=10**400), r"friction: expected .*, got an integer too large for a float"),
        (dict(grid_spacing=np.timedelta64(2, "ms")), r"grid_spacing: expected .*timedelta64"),
        (dict(bogus=1), r"options: expected names from \(.*\), got \['bogus'\]"),
    ],
)
def test_an_option_of_a_wrong_type_or_range_is_refused_naming_it(options, match):
    """Before: plain ValueError / TypeError / OverflowError, or accepted (max_candidates=0
    switched ambiguity off; recheck_every=-1 and onset_sigmas NaN were taken)."""
    with pytest.raises(EstimatorError, match=match):
        ContactEstimator(ROBOT, **options)


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(grid_spacing=1e-7), r"grid_spacing: expected at most MAX_PROFILE_SAMPLES = 200000"),
        (dict(grid_spacing=1e-8), r"grid_spacing >= 5.34e-06 m for the normal model"),
        (dict(grid_spacing=1e-5, force_model="cone"), r"MAX_CONE_SAMPLES = 4000"),
        (dict(direct_maxeval=10**7), r"direct_maxeval: expected an integer in \[10, 100000\]"),
    ],
)
def test_settings_that_would_exhaust_the_machine_are_refused_naming_the_bound(options, match):
    """Before: grid_spacing=1e-7 took 7 s and 2.4 GB per estimate, 1e-8 a MemoryError, the
    cone at 1e-5 likewise, direct_maxeval=1e7 over a minute."""
    with pytest.raises(EstimatorError, match=match):
        ContactEstimator(ROBOT, **options)


def test_the_finest_accepted_grid_stays_within_its_bound():
    est = ContactEstimator(ROBOT, grid_spacing=1.01 * ROBOT.total_length / MAX_PROFILE_SAMPLES)
    n_samples = len(est.profile(Q, TAU).s)
    # make_grid puts both ends of each segment on the grid: at most one extra per segment.
    assert n_samples <= MAX_PROFILE_SAMPLES + len(ROBOT.segments)


def test_options_are_one_frozen_value_taken_as_an_object_or_as_keywords():
    opts = EstimatorOptions(noise_std=0.05, direct_maxeval=np.int64(300), method="direct")
    assert type(opts.direct_maxeval) is int and type(opts.noise_std) is float
    est = ContactEstimator(ROBOT, opts)
    assert est.options is opts and est.method == "direct" and est.direct_maxeval == 300
    assert ContactEstimator(ROBOT, noise_std=0.05, direct_maxeval=300, method="direct").options \
        == opts
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.noise_std = 1.0
    with pytest.raises(EstimatorError, match="release_ratio"):
        dataclasses.replace(opts, release_ratio=2.0)  # replace validates again
    with pytest.raises(EstimatorError, match="got both"):
        ContactEstimator(ROBOT, opts, noise_std=0.1)
    with pytest.raises(EstimatorError, match="expected an EstimatorOptions or None, got dict"):
        ContactEstimator(ROBOT, {"noise_std": 0.1})


def test_the_method_list_is_written_once():
    """app/, benchmarks/ and estimator/ take METHODS / FORCE_MODELS from estimator.options."""
    literals = ('("profile", "direct")', '("normal", "cone")', '("profile", "nlopt")')
    hits = [
        f"{path.relative_to(REPO)}: {lit}"
        for folder in ("app", "benchmarks", "estimator")
        for path in sorted((REPO / folder).rglob("*.py"))
        if path.name != "options.py"
        for lit in literals
        if lit in path.read_text()
    ]
    assert hits == []


# ---------------------------------------------------------------------------- fit p-value
@pytest.mark.parametrize("noise_std", [1e-3, 1e-100, 1e-150, 1e-155, 1e-200, 1e-300, 5e-324])
def test_a_large_residual_is_rejected_at_any_noise_level(noise_std):
    """Before: at noise_std <= 1e-155 the residual over the noise overflowed and a 56 deg
    residual came back fit_pvalue = 1.0, model_fits = True."""
    tau = np.random.default_rng(0).normal(size=7)  # no single normal force makes this
    e = ContactEstimator(ROBOT, noise_std=noise_std).estimate(Q, tau)
    assert e.residual_angle_deg > 30
    assert e.fit_pvalue == 0.0 and not e.model_fits


def test_chi2_survival_is_right_far_in_the_tail():
    """Before: exp(-x/2) times an overflowing sum gave nan, read as 1.0."""
    assert chi2_sf(math.inf, 4) == 0.0 and chi2_sf(math.inf, 5) == 0.0
    assert chi2_sf(1e308, 6) == 0.0
    assert chi2_sf(2e6, 200) == 0.0
    for x, dof in [(2000.0, 200), (1200.0, 7), (900.0, 4), (50.0, 2)]:
        assert chi2_sf(x, dof) == pytest.approx(scipy.stats.chi2.sf(x, dof), rel=1e-9)


# ---------------------------------------------------------------------------- observer
def _twin_check(bad_sample, match):
    """An observer given good, bad (refused), good samples agrees exactly with one given the
    good ones only."""
    obs, twin = MomentumObserver(ROBOT), MomentumObserver(ROBOT)
    good = [(Q + 0.01 * k, np.full(7, 0.1 * k), np.full(7, k)) for k in range(3)]
    for sample in good[:2]:
        obs.update(*sample)
        twin.update(*sample)
    with pytest.raises(EstimatorError, match=match):
        obs.update(*bad_sample)
    assert np.array_equal(obs.update(*good[2]), twin.update(*good[2]))


@pytest.mark.parametrize(
    "bad, match",
    [
        ((Q, np.full(7, 1e300), np.zeros(7)), r"qd: expected magnitudes <= 1000, got 1e\+300"),
        ((Q, np.zeros(7), np.full(7, 1e300)), r"tau_motor: expected magnitudes <= 1e\+08"),
        ((np.full(7, np.nan), np.zeros(7), np.zeros(7)), "q: expected finite values"),
        ((Q, np.r_[np.inf, np.zeros(6)], np.zeros(7)), "qd: expected finite values"),
    ],
)
def test_the_observer_refuses_an_absurd_sample_and_is_not_poisoned(bad, match):
    """Before: qd = 1e300 returned inf/NaN and every later ordinary sample stayed NaN."""
    _twin_check(bad, match)


def test_the_dynamics_path_refuses_what_would_give_inf():
    """Before: qd = 1e300 gave tau_ext all NaN."""
    z = np.zeros(7)
    with pytest.raises(EstimatorError, match=r"qd: expected magnitudes <= 1000"):
        tau_ext_from_dynamics(ROBOT, Q, np.full(7, 1e300), z, z)
    with pytest.raises(EstimatorError, match=r"qdd: expected magnitudes <= 1e\+06"):
        tau_ext_from_dynamics(ROBOT, Q, z, np.full(7, 1e300), z)


def test_observer_settings_of_a_wrong_type_are_refused():
    with pytest.raises(EstimatorError, match=r"gain: expected real numbers .*, got dtype <U2"):
        MomentumObserver(ROBOT, gain="50")
    with pytest.raises(EstimatorError, match=r"gain: expected a real number > 0 \[1/s\]"):
        MomentumObserver(ROBOT, gain=-1)
    with pytest.raises(EstimatorError, match=r"dt: expected a real number > 0 \[s\], got nan"):
        MomentumObserver(ROBOT, dt=math.nan)
    # Found by benchmarks/fuzz.py: the stability check's product overflowed with a warning.
    with pytest.raises(EstimatorError, match=r"gain \* dt: expected < 1 .*, got \[inf"):
        MomentumObserver(ROBOT, gain=1e308, dt=10.0)


# ---------------------------------------------------------------------------- objective, landscape
@pytest.mark.parametrize(
    "s, phi, match",
    [
        (0.5, math.nan, r"phi: expected a finite real number \[rad\], got nan"),
        (0.5, math.inf, r"phi: expected a finite real number \[rad\], got inf"),
        ("0.95", 0.1, r"s: expected a real number in \[0, 1\], got str '0.95'"),
        (True, 0.1, r"s: expected a real number in \[0, 1\], got bool True"),
        (0.5, 10**400, r"phi: expected .*, got an integer too large for a float"),
    ],
)
def test_the_objective_function_refuses_bad_points(s, phi, match):
    """Before: phi NaN or inf gave cost 1.0, s = "0.95" was parsed."""
    cost = EST.objective(Q, TAU)
    with pytest.raises(EstimatorError, match=match):
        cost(s, phi)
    assert cost(np.float64(0.7), np.array(0.4)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("s", ["0.5", None, 10**400, [0.2, "x"]])
def test_robot_locate_refuses_what_is_not_a_coordinate(s):
    """Before: a plain ValueError / TypeError / OverflowError from numpy."""
    with pytest.raises(EstimatorError, match=r"s: expected values in \[0, 1\]"):
        ROBOT.locate(s)


@pytest.mark.parametrize(
    "n_s, n_phi, match",
    [
        (-1, 8, r"n_s: expected an integer in \[1, 1000000\], got int -1"),
        (math.nan, 8, r"n_s: expected an integer .*, got float nan"),
        (16, "8", r"n_phi: expected an integer .*, got str '8'"),
        (16, 8.0, r"n_phi: expected an integer .*, got float 8.0"),
        (10**4, 10**3, r"n_s \* n_phi: expected at most MAX_LANDSCAPE_CELLS = 1000000"),
    ],
)
def test_landscape_sizes_are_checked(n_s, n_phi, match):
    """Before: plain ValueError / TypeError from numpy."""
    with pytest.raises(EstimatorError, match=match):
        EST.landscape(Q, TAU, n_s, n_phi)


@pytest.mark.parametrize("scale", [1e-300, 1e-200])
def test_a_torque_that_underflows_is_no_contact_everywhere(scale):
    """Before: estimate gave None but profile, objective and landscape a flat cost with
    RuntimeWarnings. Now: None from estimate and update, the zero-torque EstimatorError from
    the others, with min_torque 0 too, and no warning (the fixture makes them errors). Any
    |tau_ext| <= TINY_TORQUE (1e-100 N m) counts as no torque."""
    tau = scale * TAU
    for est in (EST, ContactEstimator(ROBOT, min_torque=0.0)):
        assert est.estimate(Q, tau) is None and est.update(Q, tau) is None
        for call in (est.profile, est.objective, est.landscape):
            with pytest.raises(EstimatorError, match=r"expected a nonzero torque.*no contact"):
                call(Q, tau)


# ---------------------------------------------------------------------------- model files
CAPSULE = '<geom name="g1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.05"/>'


def _mjcf(tmp_path: Path, body: str, name: str = "m.xml") -> Path:
    path = tmp_path / name
    path.write_text(f"<mujoco><worldbody>{body}</worldbody></mujoco>")
    return path


@pytest.mark.parametrize("joint", ['type="hinge" axis="0 0 1"', 'type="slide" axis="0 0 1"'])
def test_a_one_joint_robot_works(tmp_path, joint):
    """Before: a hinge raised IndexError while loading, a slide a numpy matmul error on
    every estimate. One torque cannot place a contact: the whole link is one flat valley, and
    the explained torque is the measured one."""
    robot = RobotModel.from_mjcf(_mjcf(tmp_path, f'<body name="l1"><joint name="j1" {joint}/>'
                                                 f"{CAPSULE}</body>"))
    assert robot.nv == 1
    e = ContactEstimator(robot, noise_std=0.01).estimate(np.zeros(1), np.array([2.0]))
    assert e.ambiguity == "valley" and e.valleys[0][1] - e.valleys[0][0] > 0.9
    np.testing.assert_allclose(e.tau_explained, [2.0], atol=1e-9)
    assert np.all(np.isfinite(MomentumObserver(robot).update(np.zeros(1), np.ones(1),
                                                             np.ones(1))))


@pytest.mark.parametrize(
    "text, match",
    [
        (f'<mujoco><worldbody><body name="b"><freejoint name="base"/>{CAPSULE}</body>'
         "</worldbody></mujoco>", r"no free base.*got nq=7, nv=6: base \(JointModelFreeFlyer\)"),
        (f'<mujoco><worldbody><body name="b"><joint name="j" type="ball"/>{CAPSULE}</body>'
         "</worldbody></mujoco>", r"got nq=4, nv=3: j \(JointModelSpherical\)"),
        ('<robot name="r"><link name="a"/></robot>',
         r"expected an MJCF file \(root element <mujoco>\), got root element <robot> \(a URDF"),
        ("<mujoco/>", r"expected a <worldbody> with jointed bodies, got no <body>"),
        (f'<mujoco><worldbody><body name="b">{CAPSULE}</body></worldbody></mujoco>',
         "expected at least one hinge or slide joint, got none"),
        ("", r"expected an MJCF \(XML\) file, got one that does not parse as XML"),
    ],
)
def test_an_unusable_model_file_is_a_model_error_saying_what_came(tmp_path, text, match):
    """Before: a free base, a non-MJCF XML and an empty model relayed Pinocchio's text."""
    path = tmp_path / "robot.xml"
    path.write_text(text)
    with pytest.raises(ModelError, match=match):
        RobotModel.from_mjcf(path)


def test_a_directory_named_like_a_model_is_not_reported_missing(tmp_path):
    (tmp_path / "x.xml").mkdir()
    with pytest.raises(ModelError, match="expected an MJCF file, got a directory"):
        RobotModel.from_mjcf(tmp_path / "x.xml")
    assert issubclass(ModelError, EstimatorError)


# ---------------------------------------------------------------------------- generated inputs
CONTEXTS = {name: fuzz.make_context(name) for name in fuzz.ROBOTS}


SUITE_EXAMPLES = {"lwr7": 150, "planar4": 40, "panda": 40}
"""Generated examples per entry point in the suite (benchmarks/fuzz.py runs 10,000 of them)."""


@pytest.mark.parametrize("robot", fuzz.ROBOTS)
@pytest.mark.parametrize("entry", fuzz.ENTRY_POINTS)
def test_generated_inputs_give_a_valid_answer_or_an_estimator_error(entry, robot):
    """Arrays of any dtype, shape and value, scalars of any type, option dictionaries with
    unknown names: each call gives a finite, in-range result, None (no contact) or an
    EstimatorError, without a warning; trackers and observers agree with twins fed only the
    accepted samples."""

    @settings(max_examples=SUITE_EXAMPLES[robot], deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def check(data):
        for outcome, detail in fuzz.EXAMPLES[entry](CONTEXTS[robot], data):
            assert outcome in ("valid", "EstimatorError"), f"{outcome}: {detail}"

    check()
