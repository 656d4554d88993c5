"""Tests of app/franka/report.py and app/franka/replay.py on the real Franka Panda touches.

Everything here needs the real extract in ``../shared/data/franka_contacts`` (or
``$TORQUE_CONTACT_FRANKA_DATA``) and is skipped, with a message saying so, when it is absent;
only the command-line error test runs in any clone.

What is asserted, and why:

* Physics of the data: a force on link k torques joints 1..k only, so the block-mean Delta tau
  of every joint beyond the touched link is below 0.05 N m (the data's README: at most
  0.034 N m).
* The estimator never places a touch on a link beyond the last joint j* with significant
  torque (|mean Delta tau_j| > 5 sigma_j, sigma_j the per-joint rest std of the same touch
  propagated to the block mean), except where the normal-force model legitimately allows it.
  A force on link b > j* must make (almost) no torque on the quiet joints j*+1..b. Coaxial
  cylinders (a radial force on a cylinder coaxial with joint b makes no torque on it), a
  force line through an axis (the Panda's J5/J6 wrist centre) or parallel to it do that
  exactly; a touch near a joint's own axis does it approximately. So, for the best estimate
  on the block mean:
    (a) on every quiet joint j*+1..b the estimate's own torque agrees with the measurement
        within the significance threshold (it invents no torque where the data has none);
    (b) at most one of those joints is quiet by a nonzero moment arm (>= 0.5 mm); every other
        one must be torque-free by geometry (arm < 0.5 mm). Without this, "one link beyond"
        could be stretched over any number of links by small coincidental arms.
  Per-row estimates are not held to this: single rows carry up to 0.18 N m of noise on the
  distal joints, and the report shows it.
* The command runs, writes its files, and its tables have the expected columns and finite
  numbers; the shares it states equal a recount from its own per-touch rows, from the
  markdown tables and from touches.csv independently.
"""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from app.franka.data import CSV_NAME, ENV_VAR, default_data_dir, load_touches

REPO_ROOT = Path(__file__).resolve().parents[1]
PANDA = REPO_ROOT / "assets" / "panda" / "panda.xml"

DISTAL_TOL = 0.05  # [N m] README: largest distal |mean dtau| is 0.034 N m
SIGNIFICANT_SIGMAS = 5.0  # joint j is significant above this many input sigmas of joint j
FREE_ARM = 5e-4  # [m] moment arm below which a force is torque-free on a joint by geometry

SETTINGS = ("rest", "pooled", "rest+resid", "model", "default", "cone")
AGGREGATIONS = ("mean", "rows")
EXPECTED_ROW_COLUMNS = [
    "touch", "true link", "est. link", "verdict", "ambiguous", "reasons", "candidate links", "s",
    "cost", "angle [deg]", "true-link angle [deg]", "to true link [cm]", "torque-free joints",
    "amplitude [N]", "|resid| [N m]", "|dtau| [N m]", "sigma [N m]", "margin", "GOF p",
    "last sig. joint", "agree", "note",
]
NUMERIC_COLUMNS = [
    "s", "cost", "angle [deg]", "true-link angle [deg]", "to true link [cm]", "amplitude [N]",
    "|resid| [N m]", "|dtau| [N m]", "sigma [N m]", "margin", "agree",
]
EXPECTED_SHARE_COLUMNS = [
    "noise", "aggregation", "1-3 best", "1-3 among", "1-3 flagged or true", "4-7 best",
    "4-7 among", "4-7 links/answer", "target 4-7", "target 1-3",
]
REASON_CODES = {"valley", "rival", "uncertain", "coaxial", "model_rejected", "implausible_force"}


# --- fixtures --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_dir() -> Path:
    folder = default_data_dir()
    if not (folder / CSV_NAME).is_file():
        pytest.skip(
            f"real Franka data not found at {folder / CSV_NAME} (the franka_contacts extract "
            f"beside the repository, ../shared/data/franka_contacts; set {ENV_VAR} to run these)"
        )
    return folder


@pytest.fixture(scope="module")
def touches(real_dir):
    return load_touches(real_dir)


@pytest.fixture(scope="module")
def robot():
    from estimator import RobotModel

    return RobotModel.from_mjcf(PANDA)


@pytest.fixture(scope="module")
def report_dir(real_dir, tmp_path_factory) -> Path:
    """The command, run once as a person runs it, into a temporary folder."""
    out = tmp_path_factory.mktemp("franka_report")
    proc = subprocess.run(
        [sys.executable, "-m", "app.franka.report", "--data", str(real_dir), "--out", str(out)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out / 'report.md'}" in proc.stdout
    return out


def parse_tables(text: str) -> dict[str, list[dict[str, str]]]:
    """Every markdown table of a report, keyed by the nearest heading or bold line above."""
    tables: dict[str, list[dict[str, str]]] = {}
    title, lines = "", text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#") or (line.startswith("**") and line.endswith("**")):
            title = line.strip("#* ").strip()
        if line.startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in line.strip("|").split(" | ")]
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("| "):
                cells = [c.strip() for c in lines[i].strip().strip("|").split(" | ")]
                assert len(cells) == len(header), f"{title}: ragged row {lines[i]!r}"
                rows.append(dict(zip(header, cells, strict=True)))
                i += 1
            tables[title] = rows
            continue
        i += 1
    return tables


@pytest.fixture(scope="module")
def tables(report_dir) -> dict[str, list[dict[str, str]]]:
    return parse_tables((report_dir / "report.md").read_text(encoding="utf-8"))


def per_touch_tables(tables) -> dict[tuple[str, str], list[dict[str, str]]]:
    return {(s, a): tables[f"noise {s}, {a}"] for s in SETTINGS for a in AGGREGATIONS}


def links_of(cell: str) -> set[int]:
    return set() if cell == "-" else {int(k) for k in cell.split()}


def recount(rows) -> dict[str, tuple[int, int, int, int, float]]:
    """(best, among, flagged or true, n, links per answer) per link group, from per-touch
    rows (flagged: ambiguous or any reason code)."""
    out = {}
    for group, keep in (("1-3", lambda k: k <= 3), ("4-7", lambda k: k >= 4)):
        sel = [r for r in rows if keep(int(r["true link"]))]
        best = sum(r["est. link"] == r["true link"] for r in sel)
        among = sum(int(r["true link"]) in links_of(r["candidate links"]) | {int(r["est. link"])}
                    for r in sel)
        amb = sum(r["est. link"] == r["true link"] or r["ambiguous"].startswith("yes")
                  or r["reasons"] != "-" for r in sel)
        links = sum(len(links_of(r["candidate links"]) | {int(r["est. link"])}) for r in sel)
        out[group] = (best, among, amb, len(sel), links / len(sel))
    return out


def fraction(cell: str) -> tuple[int, int]:
    """'33 % (3/9)' -> (3, 9), checking the percentage agrees with the fraction."""
    m = re.fullmatch(r"(\d+) % \((\d+)/(\d+)\)", cell)
    assert m, f"share cell {cell!r}"
    pct, k, n = (int(g) for g in m.groups())
    assert pct == round(100 * k / n), cell
    return k, n


# --- physics of the data and of the estimate ---------------------------------------------------


def test_distal_joints_carry_near_zero_torque(touches):
    assert len(touches) == 21
    for t in touches:
        distal = np.abs(t.delta_tau_mean[t.link:])
        assert np.all(distal <= DISTAL_TOL), (
            f"{t.source_file} (link {t.link}): distal |mean dtau| {np.round(distal, 3)} N m "
            f"exceeds {DISTAL_TOL} N m"
        )


def _distinct(rows: np.ndarray) -> np.ndarray:
    return np.unique(rows, axis=0)


def _thresholds(t) -> np.ndarray:
    """[N m] (7,) 5 sigma of the block mean per joint, computed here from the raw blocks."""
    rest = _distinct(t.tau_rest)
    n_rest, n_touch = len(rest), len(_distinct(t.delta_tau))
    sigma = rest.std(axis=0, ddof=1) * math.sqrt(1.0 / n_touch + 1.0 / n_rest)
    return SIGNIFICANT_SIGMAS * sigma


def _rms_rest(t) -> float:
    return float(np.sqrt(np.mean(_distinct(t.tau_rest).std(axis=0, ddof=1) ** 2)))


def test_best_estimate_is_never_beyond_the_last_significant_joint(touches, robot):
    from estimator import ContactEstimator

    checked_beyond = 0
    for t in touches:
        thr = _thresholds(t)
        sig = np.flatnonzero(np.abs(t.delta_tau_mean) > thr)
        j_star = int(sig[-1]) + 1 if len(sig) else 0
        # The physics test above implies the data never points beyond the touched link.
        assert j_star >= 1
        estimates = [
            ContactEstimator(robot, noise_std=sigma, onset_sigmas=0.0).estimate(
                t.q, t.delta_tau_mean)
            for sigma in (1e-3, _rms_rest(t), 0.3)
        ]
        e = estimates[0]
        assert e is not None, t.source_file
        # The best estimate does not depend on the noise level (only the candidates do).
        for other in estimates[1:]:
            assert other.body == e.body and abs(other.s - e.s) < 1e-12, t.source_file
        b = int(e.body.removeprefix("panda_link"))
        quiet = range(j_star + 1, b + 1)  # 1-based joints the data calls quiet, up to b
        if not quiet:
            continue
        checked_beyond += 1
        what = f"{t.source_file}: best on link {b}, last significant joint {j_star}"
        # (a) no invented torque on the quiet joints.
        for j in quiet:
            gap = abs(e.tau_explained[j - 1] - t.delta_tau_mean[j - 1])
            assert gap <= thr[j - 1], f"{what}: J{j} explained vs measured differ by {gap:.3f}"
        # (b) at most one quiet joint by a nonzero moment arm; the rest by geometry.
        arms = [abs(e.tau_explained[j - 1]) / e.amplitude for j in quiet]  # [m]
        assert sum(a >= FREE_ARM for a in arms) <= 1, (
            f"{what}: moment arms {np.round(np.array(arms) * 1e3, 2)} mm on J{list(quiet)}"
        )
    # The check is not vacuous: on this data some best estimates do lie beyond j*.
    assert checked_beyond >= 1


def test_coaxial_cylinders_make_no_torque_on_their_joint(robot, touches):
    from app.franka.report import coaxial_joints

    coax = coaxial_joints(robot, touches[0].q)
    by_geom = {s.geom: c for s, c in zip(robot.segments, coax, strict=True)}
    # One per link on the Panda model: the cylinder that runs along the link's own joint axis.
    assert by_geom["panda_link1_column"] == (1,)
    assert by_geom["panda_link5_forearm"] == (5,)
    assert by_geom["panda_link7_flange"] == (7,)
    assert sum(bool(c) for c in coax) == 7
    # And indeed: any radial force there makes zero torque on that joint.
    state = robot.backbone(touches[3].q)
    for k, joints in enumerate(coax):
        for j in joints:
            assert np.max(np.abs(state.E[k, :, j - 1])) < 1e-12, robot.segments[k].geom


# --- the command -------------------------------------------------------------------------------


def test_help_explains_every_option_smoke():
    proc = subprocess.run(
        [sys.executable, "-m", "app.franka.report", "--help"], cwd=REPO_ROOT,
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0
    for option in ("--data", "--out", "--robot"):
        assert option in proc.stdout


def test_missing_data_exits_with_a_clear_message(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "app.franka.report", "--data", str(tmp_path / "nowhere"),
         "--out", str(tmp_path / "out")],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert "not found" in proc.stderr and "nowhere" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_report_files_and_the_command_at_the_top(report_dir, real_dir):
    text = (report_dir / "report.md").read_text(encoding="utf-8")
    first = text.splitlines()[:4]
    assert first[0].startswith("# ")
    assert f"Made by: `python -m app.franka.report --data {real_dir} --out {report_dir}`" in first
    for png in ("confusion.png", "residual_angle.png"):
        data = (report_dir / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and 5_000 < len(data) < 300_000, png
    for name in ("touches.csv", "summary.json"):
        assert (report_dir / name).is_file()
    # The findings name the touches the model cannot explain, with their residuals.
    assert "## Findings" in text and "rejects the model" in text
    assert "coaxial" in text.lower()


def test_per_touch_tables_have_the_expected_columns_and_finite_numbers(tables, touches):
    names = sorted(Path(t.source_file).stem for t in touches)
    for (setting, agg), rows in per_touch_tables(tables).items():
        what = f"noise {setting}, {agg}"
        assert len(rows) == 21, what
        assert list(rows[0]) == EXPECTED_ROW_COLUMNS, what
        assert sorted(r["touch"].strip("`") for r in rows) == names, what
        for r in rows:
            assert 1 <= int(r["true link"]) <= 7 and 1 <= int(r["est. link"]) <= 7, what
            assert int(r["est. link"]) in links_of(r["candidate links"]), (what, r["touch"])
            assert r["ambiguous"] == "no" or re.fullmatch(
                r"yes \((valley|rival|uncertain)\)", r["ambiguous"]), (what, r["ambiguous"])
            codes = set() if r["reasons"] == "-" else set(r["reasons"].split())
            assert codes <= REASON_CODES, (what, r["reasons"])
            values = {c: float(r[c]) for c in NUMERIC_COLUMNS}
            assert all(math.isfinite(v) for v in values.values()), (what, r["touch"], values)
            assert 0.0 <= values["s"] <= 1.0
            assert 0.0 <= values["cost"] <= 2.0
            assert 0.0 <= values["angle [deg]"] <= 180.0
            assert values["true-link angle [deg]"] >= values["angle [deg]"] - 0.05
            assert values["amplitude [N]"] > 0 and values["sigma [N m]"] > 0
            assert 0.0 < values["agree"] <= 1.0
            assert 0 <= int(r["last sig. joint"]) <= 7
            if setting == "rest+resid":
                assert r["GOF p"] == "nan"
            else:
                assert 0.0 <= float(r["GOF p"]) <= 1.0
            # The angle is the cost's, as the estimator defines it.
            assert math.isclose(
                values["angle [deg]"], math.degrees(math.acos(1.0 - values["cost"])),
                abs_tol=0.02,
            ) or values["cost"] < 1e-6


def test_shares_equal_a_recount_of_the_per_touch_rows(tables, report_dir):
    shares = tables["Shares"]
    assert list(shares[0]) == EXPECTED_SHARE_COLUMNS
    assert {(r["noise"], r["aggregation"]) for r in shares} == {
        (s, a) for s in SETTINGS for a in AGGREGATIONS}
    per_touch = per_touch_tables(tables)
    summary = {(s["setting"], s["aggregation"]): s
               for s in json.loads((report_dir / "summary.json").read_text())["shares"]}
    for r in shares:
        key = (r["noise"], r["aggregation"])
        counts = recount(per_touch[key])
        for group in ("1-3", "4-7"):
            best, among, amb, n, links = counts[group]
            assert fraction(r[f"{group} best"]) == (best, n), key
            assert fraction(r[f"{group} among"]) == (among, n), key
            if group == "1-3":
                assert fraction(r["1-3 flagged or true"]) == (amb, n), key
            else:
                assert float(r["4-7 links/answer"]) == pytest.approx(links, abs=0.005), key
            js = summary[key][group]
            assert js["n"] == n
            assert math.isclose(js["best"], best / n) and math.isclose(js["among"], among / n)
        b47, a47, _, n47, l47 = counts["4-7"]
        met = b47 >= 0.75 * n47 and a47 >= 0.95 * n47 and l47 <= 2.0
        assert r["target 4-7"] == ("met" if met else "not met")
        _, _, amb13, n13, _ = counts["1-3"]
        assert r["target 1-3"] == ("met" if amb13 == n13 else "not met")


def test_touches_csv_agrees_with_the_markdown_tables(tables, report_dir):
    with (report_dir / "touches.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 21 * len(SETTINGS) * len(AGGREGATIONS)
    per_touch = per_touch_tables(tables)
    by_key = defaultdict(dict)
    for r in rows:
        by_key[(r["setting"], r["aggregation"])][r["touch"]] = r
    for key, md_rows in per_touch.items():
        for m in md_rows:
            c = by_key[key][m["touch"].strip("`")]
            assert c["link"] == m["true link"] and c["est_link"] == m["est. link"]
            assert links_of(c["candidate_links"] or "-") == links_of(m["candidate links"])
            assert math.isclose(float(c["angle_deg"]), float(m["angle [deg]"]), abs_tol=0.006)
            assert (c["ambiguous"] == "True") == m["ambiguous"].startswith("yes")


def test_confusion_tables_recount_the_rows(tables):
    per_touch = per_touch_tables(tables)
    for agg in AGGREGATIONS:
        conf = [(title, rows) for title, rows in tables.items()
                if title.startswith(f"{agg}; noise ")]
        assert conf, agg
        covered = set()
        for title, rows in conf:
            settings = title.removeprefix(f"{agg}; noise ").split(", ")
            covered |= set(settings)
            for setting in settings:
                m = np.zeros((7, 7), dtype=int)
                for r in per_touch[(setting, agg)]:
                    m[int(r["true link"]) - 1, int(r["est. link"]) - 1] += 1
                shown = np.array([[0 if r[str(k)] == "." else int(r[str(k)])
                                   for k in range(1, 8)] for r in rows])
                assert np.array_equal(shown, m), (title, setting)
        assert covered == set(SETTINGS)


# --- the replay data ---------------------------------------------------------------------------


def test_replay_items_match_the_report(touches, robot, tables):
    import dataclasses

    from app.franka.replay import ReplayItem, replay_items

    items = replay_items(robot=robot, data=touches)
    assert [it.touch for it in items] == touches
    rows = {r["touch"].strip("`"): r for r in tables["noise default, mean"]}
    for it in items:
        assert isinstance(it, ReplayItem)
        assert it.true_body == f"panda_link{it.touch.link}"
        assert it.estimate is not None
        row = rows[Path(it.touch.source_file).stem]
        assert it.estimate.body == f"panda_link{row['est. link']}"
        assert f"true link {it.touch.link}" in it.note
        assert np.all(np.isfinite(it.estimate.surface_point))
        for c in it.estimate.candidates:
            assert np.all(np.isfinite(c.point)) and c.body.startswith("panda_link")
    with pytest.raises(dataclasses.FrozenInstanceError):
        items[0].note = "changed"  # type: ignore[misc]
