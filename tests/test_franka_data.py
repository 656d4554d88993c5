"""Tests of app/franka/data.py: the franka_contacts loader and its rest-bias subtraction.

Two kinds of tests:

* on small csv files written here (they run in any clone): exact bias subtraction, ordering,
  read-only results, and clear errors for a missing folder / file / column / number;
* on the real extract in ``../shared/data/franka_contacts`` (skipped when it is absent): every
  number is recomputed independently from the raw csv with the csv module and ``math.fsum``,
  and checked against the facts and the per-touch table of the data's README.md.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from app.franka.data import (
    CSV_NAME,
    ENV_VAR,
    FrankaDataError,
    Touch,
    default_data_dir,
    load_touches,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
Q_COLS = [f"q{j}" for j in range(7)]
TAU_COLS = [f"tau_ext{j}" for j in range(7)]
HEADER = [
    "sample_id",
    "link",
    "source_file",
    "row_index",
    "time",
    "phase",
    *Q_COLS,
    *TAU_COLS,
    "label",
]

TOL_EXACT = 1e-12  # [rad] / [N m]: same floats, summed in another order


# --- small csv files written by the tests ---------------------------------------------------


def write_csv(path: Path, rows: list[dict], header: list[str] = HEADER) -> Path:
    """Writes rows (dicts keyed by column) to a csv at path and returns the path."""
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def make_row(
    link: int, source: str, row_index: int, phase: str, q: list[float], tau: list[float]
) -> dict:
    """One csv row: q [rad] (7,), tau [N m] (7,)."""
    row = {
        "sample_id": row_index,
        "link": link,
        "source_file": source,
        "row_index": row_index,
        "time": 0.005 * row_index,
        "phase": phase,
        "label": int(phase == "touch"),
    }
    row.update({c: repr(float(v)) for c, v in zip(Q_COLS, q, strict=True)})
    row.update({c: repr(float(v)) for c, v in zip(TAU_COLS, tau, strict=True)})
    return row


def small_rows() -> list[dict]:
    """Three touches with numbers whose bias and deltas are easy to state by hand.

    Listed out of order on purpose: link 6 before link 2, and 'b11_7' before 'b1_4'.
    """
    rows = []
    # link 6, b11_7 (config 7): rest tau 1 and 3 -> bias 2 on every joint; touch tau 5 -> delta 3.
    rows += [make_row(6, "d/link6/b11_7.csv", 10, "rest", [0.1] * 7, [1.0] * 7)]
    rows += [make_row(6, "d/link6/b11_7.csv", 11, "rest", [0.3] * 7, [3.0] * 7)]
    rows += [make_row(6, "d/link6/b11_7.csv", 20, "touch", [0.2] * 7, [5.0] * 7)]
    # link 2, f1_3 (config 3): bias (0, 1, ..., 6); two touch rows, listed in reverse row order.
    ramp = [float(j) for j in range(7)]
    rows += [make_row(2, "d/link2/f1_3.csv", 101, "touch", [0.0] * 7, [j + 4.0 for j in ramp])]
    rows += [make_row(2, "d/link2/f1_3.csv", 100, "touch", [0.0] * 7, [j + 2.0 for j in ramp])]
    rows += [make_row(2, "d/link2/f1_3.csv", 50, "rest", [-1.0] * 7, ramp)]
    # link 6, b1_4 (config 4).
    rows += [make_row(6, "d/link6/b1_4.csv", 7, "rest", [0.0] * 7, [0.5] * 7)]
    rows += [make_row(6, "d/link6/b1_4.csv", 8, "touch", [0.0] * 7, [0.25] * 7)]
    return rows


def test_loader_orders_touches_and_subtracts_the_rest_bias(tmp_path):
    write_csv(tmp_path / CSV_NAME, small_rows())
    touches = load_touches(tmp_path)

    assert [(t.link, Path(t.source_file).name, t.config) for t in touches] == [
        (2, "f1_3.csv", 3),
        (6, "b1_4.csv", 4),
        (6, "b11_7.csv", 7),
    ]
    f13, b14, b117 = touches

    np.testing.assert_array_equal(b117.tau_bias, np.full(7, 2.0))
    np.testing.assert_array_equal(b117.delta_tau, np.full((1, 7), 3.0))
    np.testing.assert_array_equal(b117.delta_tau_mean, np.full(7, 3.0))
    np.testing.assert_allclose(b117.q, np.full(7, 0.2), rtol=0, atol=TOL_EXACT)
    assert b117.tau_rest.shape == (2, 7) and b117.q_touch.shape == (1, 7)

    ramp = np.arange(7.0)
    np.testing.assert_array_equal(f13.tau_bias, ramp)
    # Rows come back in row_index order: 100 (delta 2), then 101 (delta 4).
    np.testing.assert_array_equal(f13.tau_touch, np.stack([ramp + 2.0, ramp + 4.0]))
    np.testing.assert_array_equal(f13.delta_tau, np.stack([np.full(7, 2.0), np.full(7, 4.0)]))
    np.testing.assert_array_equal(f13.delta_tau_mean, np.full(7, 3.0))
    np.testing.assert_array_equal(f13.q, np.full(7, -1.0))

    np.testing.assert_array_equal(b14.delta_tau_mean, np.full(7, -0.25))


def test_touch_is_frozen_and_its_arrays_are_read_only(tmp_path):
    write_csv(tmp_path / CSV_NAME, small_rows())
    touch = load_touches(tmp_path)[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        touch.link = 3  # type: ignore[misc]
    for field in (
        "q",
        "q_touch",
        "tau_rest",
        "tau_touch",
        "tau_bias",
        "delta_tau",
        "delta_tau_mean",
    ):
        arr = getattr(touch, field)
        assert not arr.flags.writeable, field
        with pytest.raises(ValueError):
            arr[...] = 0.0


def test_touch_copies_its_inputs():
    tau_touch = np.ones((2, 7))  # [N m]
    touch = Touch.from_blocks(
        1, "x/g1_2.csv", np.zeros((1, 7)), np.zeros((2, 7)), np.zeros((1, 7)), tau_touch
    )
    tau_touch[:] = 9.0
    np.testing.assert_array_equal(touch.tau_touch, np.ones((2, 7)))
    assert touch.config == 2


def test_csv_file_itself_can_be_given(tmp_path):
    csv_path = write_csv(tmp_path / "other_name.csv", small_rows())
    assert len(load_touches(csv_path)) == 3


def test_environment_variable_overrides_the_default(tmp_path, monkeypatch):
    write_csv(tmp_path / CSV_NAME, small_rows())
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    assert default_data_dir() == tmp_path
    assert len(load_touches()) == 3
    # An explicit argument still wins over the variable.
    with pytest.raises(FrankaDataError):
        load_touches(tmp_path / "elsewhere")


def test_default_folder_is_shared_beside_the_repository(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert default_data_dir() == REPO_ROOT.parent / "shared" / "data" / "franka_contacts"


def test_missing_folder_gives_a_clear_error(tmp_path, monkeypatch):
    missing = tmp_path / "no_such_folder"
    with pytest.raises(FrankaDataError) as err:
        load_touches(missing)
    assert str(missing) in str(err.value) and CSV_NAME in str(err.value)

    monkeypatch.setenv(ENV_VAR, str(missing))
    with pytest.raises(FrankaDataError) as err:
        load_touches()
    assert str(missing) in str(err.value) and ENV_VAR in str(err.value)


def test_folder_without_the_csv_gives_a_clear_error(tmp_path):
    with pytest.raises(FrankaDataError) as err:
        load_touches(tmp_path)
    assert str(tmp_path / CSV_NAME) in str(err.value)


def test_missing_column_gives_a_clear_error(tmp_path):
    header = [c for c in HEADER if c != "tau_ext3"]
    csv_path = write_csv(tmp_path / CSV_NAME, small_rows(), header=header)
    with pytest.raises(FrankaDataError) as err:
        load_touches(tmp_path)
    assert "tau_ext3" in str(err.value) and str(csv_path) in str(err.value)


@pytest.mark.parametrize(
    ("column", "value", "expected"),
    [
        ("q3", "abc", "a number"),
        ("tau_ext0", "nan", "a finite number"),
        ("link", "two", "an integer"),
        ("link", "8", "1..7"),
        ("phase", "pressed", "rest"),
    ],
)
def test_bad_value_gives_a_clear_error(tmp_path, column, value, expected):
    rows = small_rows()
    rows[4][column] = value  # line 6 of the file (after the header)
    write_csv(tmp_path / CSV_NAME, rows)
    with pytest.raises(FrankaDataError) as err:
        load_touches(tmp_path)
    message = str(err.value)
    assert column in message and "line 6" in message and expected in message, message


def test_touch_without_rest_rows_gives_a_clear_error(tmp_path):
    rows = [
        r
        for r in small_rows()
        if not (r["source_file"].endswith("b1_4.csv") and r["phase"] == "rest")
    ]
    write_csv(tmp_path / CSV_NAME, rows)
    with pytest.raises(FrankaDataError) as err:
        load_touches(tmp_path)
    assert "b1_4.csv" in str(err.value) and "'rest'" in str(err.value)


# --- the real extract -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_dir() -> Path:
    """The real data folder, or a skip when this clone has no ../shared beside it."""
    folder = default_data_dir()
    if not (folder / CSV_NAME).is_file():
        pytest.skip(
            f"real Franka data not found at {folder / CSV_NAME} (set {ENV_VAR} to run these)"
        )
    return folder


@pytest.fixture(scope="module")
def real_touches(real_dir) -> list[Touch]:
    return load_touches(real_dir)


@pytest.fixture(scope="module")
def raw_blocks(real_dir) -> dict[str, dict]:
    """Independent reading of the raw csv: per source file, its link and plain-float rows."""
    blocks: dict[str, dict] = defaultdict(lambda: {"rest": [], "touch": []})
    with (real_dir / CSV_NAME).open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            block = blocks[row["source_file"]]
            block["link"] = int(row["link"])
            block[row["phase"]].append(
                (
                    int(row["row_index"]),
                    [float(row[c]) for c in Q_COLS],
                    [float(row[c]) for c in TAU_COLS],
                )
            )
    return dict(blocks)


def column_mean(rows: list[list[float]], j: int) -> float:
    """Mean of column j of a list of rows, by math.fsum."""
    return math.fsum(r[j] for r in rows) / len(rows)


def test_real_data_has_21_touches_3_per_link_493_rows(real_touches):
    assert len(real_touches) == 21
    per_link = defaultdict(int)
    for t in real_touches:
        per_link[t.link] += 1
    assert dict(per_link) == {k: 3 for k in range(1, 8)}
    n_rest = sum(len(t.tau_rest) for t in real_touches)
    n_touch = sum(len(t.tau_touch) for t in real_touches)
    assert (n_rest, n_touch, n_rest + n_touch) == (242, 251, 493)
    assert [t.link for t in real_touches] == sorted(t.link for t in real_touches)


def test_real_data_matches_an_independent_reading_of_the_csv(real_touches, raw_blocks):
    assert {t.source_file for t in real_touches} == set(raw_blocks)
    for t in real_touches:
        block = raw_blocks[t.source_file]
        assert t.link == block["link"]
        rest = sorted(block["rest"])
        touch = sorted(block["touch"])
        rest_q = [q for _, q, _ in rest]
        rest_tau = [tau for _, _, tau in rest]
        touch_tau = [tau for _, _, tau in touch]
        np.testing.assert_array_equal(t.tau_rest, np.array(rest_tau))
        np.testing.assert_array_equal(t.tau_touch, np.array(touch_tau))
        np.testing.assert_array_equal(t.q_touch, np.array([q for _, q, _ in touch]))
        bias = [column_mean(rest_tau, j) for j in range(7)]  # [N m]
        q_mean = [column_mean(rest_q, j) for j in range(7)]  # [rad]
        delta = [[tau[j] - bias[j] for j in range(7)] for tau in touch_tau]  # [N m]
        delta_mean = [column_mean(delta, j) for j in range(7)]  # [N m]
        np.testing.assert_allclose(t.tau_bias, bias, rtol=0, atol=TOL_EXACT)
        np.testing.assert_allclose(t.q, q_mean, rtol=0, atol=TOL_EXACT)
        np.testing.assert_allclose(t.delta_tau, delta, rtol=0, atol=TOL_EXACT)
        np.testing.assert_allclose(t.delta_tau_mean, delta_mean, rtol=0, atol=TOL_EXACT)


# README.md "Per-touch summary": file, config, rest rows, touch rows, mean |dtau| [N m],
# ||mean dtau|| [N m], largest joint (0-based index, signed value [N m]), distal [N m].
README_TABLE = [
    ("g1_2.csv", 2, 12, 12, 0.191, 1.18, 0, -1.18, 0.011),
    ("g1_5.csv", 5, 12, 11, 0.093, 0.57, 0, -0.57, 0.011),
    ("g2_8.csv", 8, 12, 11, 0.048, 0.28, 0, -0.28, 0.034),
    ("f1_3.csv", 3, 12, 12, 0.377, 2.54, 1, 2.54, 0.010),
    ("f3_6.csv", 6, 12, 12, 0.144, 0.93, 1, -0.93, 0.017),
    ("f5_8.csv", 8, 10, 12, 0.235, 1.47, 0, -1.47, 0.004),
    ("e1_3.csv", 3, 12, 12, 0.093, 0.54, 1, -0.53, 0.010),
    ("e3_5.csv", 5, 12, 12, 0.350, 1.74, 1, -1.46, 0.018),
    ("e4_7.csv", 7, 12, 12, 0.281, 1.27, 2, 1.08, 0.002),
    ("d1_4.csv", 4, 12, 12, 0.741, 2.89, 3, 2.31, 0.010),
    ("d3_6.csv", 6, 12, 12, 1.497, 6.57, 1, -5.90, 0.001),
    ("d5_1.csv", 1, 12, 12, 0.330, 1.97, 1, -1.96, 0.003),
    ("c3_5.csv", 5, 12, 12, 1.755, 7.75, 0, 6.10, 0.001),
    ("c7_2.csv", 2, 12, 12, 2.629, 10.14, 0, 6.28, 0.005),
    ("c8_8.csv", 8, 11, 12, 0.831, 3.75, 0, -2.68, 0.005),
    ("b1_4.csv", 4, 11, 12, 0.977, 5.22, 3, 5.12, 0.013),
    ("b6_1.csv", 1, 12, 12, 2.384, 10.52, 0, 8.39, 0.006),
    ("b11_7.csv", 7, 8, 12, 1.413, 6.22, 2, -5.21, 0.004),
    ("a1_3.csv", 3, 12, 12, 2.020, 6.85, 3, 3.96, 0.000),
    ("a4_1.csv", 1, 11, 13, 2.835, 13.00, 0, 9.63, 0.000),
    ("a6_6.csv", 6, 11, 12, 1.891, 7.36, 3, 6.28, 0.000),
]


def test_real_data_reproduces_the_readme_per_touch_table(real_touches):
    # Ordered by link, then by file name in natural order: the README table's order.
    assert [Path(t.source_file).name for t in real_touches] == [row[0] for row in README_TABLE]
    for t, (name, config, n_rest, n_touch, mean_abs, norm, j_max, v_max, distal) in zip(
        real_touches, README_TABLE, strict=True
    ):
        what = f"{name}"
        assert t.config == config, what
        assert (len(t.tau_rest), len(t.tau_touch)) == (n_rest, n_touch), what
        # The README rounds for display: 3 decimals (0.0005) or 2 decimals (0.005).
        assert abs(np.abs(t.delta_tau).mean() - mean_abs) <= 0.0005 + 1e-9, what
        assert abs(np.linalg.norm(t.delta_tau_mean) - norm) <= 0.005 + 1e-9, what
        j = int(np.argmax(np.abs(t.delta_tau_mean)))
        assert j == j_max, f"{what}: largest joint tau{j}, README says tau{j_max}"
        assert abs(t.delta_tau_mean[j] - v_max) <= 0.005 + 1e-9, what
        distal_max = float(np.max(np.abs(t.delta_tau_mean[t.link :]), initial=0.0))
        assert abs(distal_max - distal) <= 0.0005 + 1e-9, what


def test_real_data_distal_joints_feel_almost_nothing(real_touches):
    # A force on link k torques joints 1..k only; README: largest distal |mean dtau| 0.034 N m.
    worst = max(
        float(np.max(np.abs(t.delta_tau_mean[t.link :]), initial=0.0)) for t in real_touches
    )
    assert worst <= 0.034 + 0.001
    for t in real_touches:
        proximal = float(np.max(np.abs(t.delta_tau_mean[: t.link])))
        assert 0.25 <= proximal <= 10.0, f"{t.source_file}: largest proximal {proximal:.2f} N m"


# README.md configuration table: mean q [rad] of all rest rows of each configuration (4 decimals).
README_CONFIGS = {
    1: (0.0623, 0.6884, -0.0787, -1.6210, 0.0282, 2.2878, 0.8466),
    2: (0.0716, -0.3343, -0.1204, -2.8746, -0.0645, 2.5182, 0.7687),
    3: (1.0545, 0.3240, -0.3925, -2.1534, 0.8647, 2.4659, 0.5445),
    4: (1.2135, -0.2202, -0.0075, -2.6040, -0.1089, 2.4681, 0.8265),
    5: (0.8781, 0.7554, -0.2825, -1.6691, 0.1414, 2.4035, 1.0273),
    6: (-0.6092, -0.0575, -0.6666, -2.5947, -0.0557, 2.5079, 0.8763),
    7: (0.1730, -0.4875, -0.1114, -1.9464, 0.1335, 2.5955, 0.9453),
    8: (1.6757, 0.0522, 0.0300, -2.7524, 0.0343, 2.7664, 0.7692),
}


def test_real_data_configurations_match_the_readme(real_touches, raw_blocks):
    by_config = defaultdict(list)
    for t in real_touches:
        by_config[t.config].append(t)
    assert sorted(by_config) == sorted(README_CONFIGS)
    for config, touches in by_config.items():
        rest_q = [q for t in touches for _, q, _ in raw_blocks[t.source_file]["rest"]]
        mean_q = [column_mean(rest_q, j) for j in range(7)]  # [rad], all rest rows of the config
        np.testing.assert_allclose(mean_q, README_CONFIGS[config], rtol=0, atol=0.00005 + 1e-9)
        # Same number, same configuration: per-touch rest q agree to <= 6e-4 rad (README).
        q = np.array([t.q for t in touches])  # [rad], (n, 7)
        assert np.ptp(q, axis=0).max() <= 6e-4, f"config {config}"


def test_real_data_joints_barely_yield_under_the_pushes(real_touches):
    # README: the joints deflect by up to ~3e-3 rad between rest and touch.
    worst = max(float(np.max(np.abs(t.q_touch - t.q))) for t in real_touches)  # [rad]
    assert worst <= 3.5e-3
