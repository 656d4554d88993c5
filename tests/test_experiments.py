"""The experiment reports (app/experiments): each command runs, writes its tables with the
expected columns and finite numbers, and bad parameters give clear errors.

The four ``--quick`` runs share one output folder (a module fixture, a few seconds).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from app.experiments import (
    EXPERIMENTS,
    ExperimentError,
    build_parser,
    main,
    run_planar,
    run_sweep,
)
from app.robots import UnknownRobotError
from app.sim import SimError


def parse_tables(markdown: str) -> list[list[dict[str, str]]]:
    """Every GitHub markdown table in the text, as lists of {header: cell} rows."""
    tables, block = [], []
    for line in [*markdown.splitlines(), ""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
            continue
        if len(block) >= 2 and set("".join(block[1])) <= set("-:"):
            header = block[0]
            tables.append([dict(zip(header, row, strict=True)) for row in block[2:]])
        block = []
    return tables


def table_with(tables, column: str) -> list[dict[str, str]]:
    """The first table that has this column."""
    for t in tables:
        if t and column in t[0]:
            return t
    columns = [list(t[0]) for t in tables if t]
    raise AssertionError(f"no table with column {column!r}; columns: {columns}")


def number(cell: str) -> float:
    """A table cell as a finite float (the leading number of cells like '12.3 (valley)')."""
    m = re.match(r"^-?\d+(\.\d+)?", cell)
    assert m, f"expected a number, got {cell!r}"
    x = float(m.group(0))
    assert math.isfinite(x), cell
    return x


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reports")
    for name in EXPERIMENTS:
        assert main([name, "--quick", "--out", str(out), "--no-progress"]) == 0
    return out


def read(reports: Path, name: str) -> tuple[str, list]:
    text = (reports / name / "report.md").read_text()
    return text, parse_tables(text)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_report_states_command_and_seed_and_has_small_plots(reports, name):
    text, _ = read(reports, name)
    head = "\n".join(text.splitlines()[:4])
    assert f"Made by `python -m app.experiments {name} --quick --out {reports}" in head
    assert "(seed 0)" in head
    images = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)
    assert images, "a report has plots"
    for img in images:
        f = reports / name / img
        assert f.is_file(), img
        assert 1_000 < f.stat().st_size < 150_000, (img, f.stat().st_size)


def test_planar_table_per_link_flags_link1_as_a_valley(reports):
    _, tables = read(reports, "planar")
    rows = table_with(tables, "median error [mm]")
    assert [r["link"] for r in rows] == ["link1", "link2", "link3", "link4"]
    for r in rows:
        for col in ("median error [mm]", "p90 error [mm]", "median amplitude error [%]",
                    "ambiguous [%]", "truth explained [%]"):
            number(r[col])
    link1 = rows[0]
    assert number(link1["ambiguous [%]"]) == 100.0  # only joint 1 responds: unobservable
    assert "valley" in link1["ambiguity kinds"]
    for r in rows[1:]:  # observable links: centimetres at 20 dB, right side of the link
        assert number(r["median error [mm]"]) < 100.0
        assert number(r["wrong side [%]"]) == 0.0
    noise = table_with(tables, "SNR [dB]")
    errs = [number(r["median error [mm]"]) for r in noise]
    assert errs == sorted(errs, reverse=True), "less noise, smaller error"


def test_slide_errors_detection_and_search_tables(reports):
    _, tables = read(reports, "slide")
    rows = table_with(tables, "median location error [mm]")
    assert [r["contact"].split(" (")[0] for r in rows] == ["contact 1", "contact 2",
                                                           "all contacts"]
    for r in rows:
        for col in ("median location error [mm]", "p95 location error [mm]",
                    "median direction error [deg]", "p95 direction error [deg]"):
            number(r[col])
        assert number(r["median direction error [deg]"]) < 5.0
    det = table_with(tables, "onset delay [ms]")
    assert len(det) == 2
    for r in det:
        assert 0.0 <= number(r["onset delay [ms]"]) <= 100.0
        assert 0.0 <= number(r["release delay [ms]"]) <= 100.0
    steps = table_with(tables, "step kind")
    assert {r["step kind"] for r in steps} == {"onset", "global", "local"}
    assert number(next(r for r in steps if r["step kind"] == "onset")["steps"]) == 2
    sens = table_with(tables, "input")
    assert number(sens[0]["median location error [mm]"]) < 1.0  # true tau_ext, no noise


def test_timing_tables_compare_every_method(reports):
    text, tables = read(reports, "timing")
    clean = table_with(tables, "time median [ms]")  # the first: without noise
    assert len([t for t in tables if t and "time median [ms]" in t[0]]) == 2
    names = [r["method"] for r in clean]
    assert names[:2] == ["DIRECT 5 it (scipy)", "DIRECT 15 it (scipy)"]
    assert any("combined" in n for n in names) and any("default" in n for n in names)
    for r in clean:
        for col in ("evaluations (median)", "time median [ms]", "time p95 [ms]", "rate [Hz]",
                    "location error [mm]", "angle error [deg]"):
            number(r[col])
        assert r["30 Hz"] in ("yes", "no") and r["1 kHz"] in ("yes", "no")
    by = {r["method"]: r for r in clean}
    d5, d15 = by["DIRECT 5 it (scipy)"], by["DIRECT 15 it (scipy)"]
    assert number(d15["evaluations (median)"]) > number(d5["evaluations (median)"])
    default = next(r for r in clean if r["method"].startswith("default"))
    assert number(default["location error [mm]"]) < 1.0  # noise-free: exact
    assert "## Per method, at 20 dB" in text


def test_sweep_marks_the_unobservable_links(reports):
    _, tables = read(reports, "sweep")
    per_dir = table_with(tables, "direction [deg]")
    assert [r["direction [deg]"] for r in per_dir] == ["0", "90", "180", "270"]
    for r in per_dir:
        assert number(r["no torque"]) >= 1  # link 1
        number(next(v for k, v in r.items() if k.startswith("median error")))
    per_link = table_with(tables, "no torque [% of point-directions]")
    link1 = next(r for r in per_link if r["link"] == "link1")
    assert number(link1["no torque [% of point-directions]"]) == 100.0
    for r in per_link:
        if r["link"] in ("link2", "link3"):  # only A1, A2 respond: a valley
            assert number(r["valley / rival without noise [% of point-directions]"]) == 100.0
        if r["link"] in ("link4", "link5", "link6", "link7"):
            number(r["median error [mm]"])
    points = table_with(tables, "error 0 deg [mm]")
    assert any(r["error 0 deg [mm]"] == "no torque" for r in points)
    for r in points:
        if r["link"] in ("link4", "link5"):
            number(r["error 90 deg [mm]"])


def test_friction_tilt_breaks_the_normal_force_model(reports):
    """A normal push is found exactly; a tilted one leaves a residual the model cannot absorb;
    judging with the residual (the default) never reports a smaller set than the noise alone."""
    _, tables = read(reports, "friction")
    rows = table_with(tables, "tilt [deg]")
    assert sorted({r["tilt [deg]"] for r in rows}, key=float) == ["0", "5", "10", "20", "30"]
    by = {(r["tilt [deg]"], r["noise"]): r for r in rows}
    exact = by[("0", "none")]
    assert number(exact["location error median [mm]"]) == 0.0
    assert number(exact["right link [%]"]) == 100.0
    assert number(exact["truth in set [%]"]) == 100.0
    assert number(by[("30", "none")]["residual angle median [deg]"]) > 1.0
    for r in rows:
        assert number(r["truth in set, noise_from_residual [%]"]) >= number(r["truth in set [%]"])


def test_index_lists_the_four_reports(reports):
    text = (reports / "README.md").read_text()
    for name in EXPERIMENTS:
        assert f"({name}/report.md)" in text
    assert "python -m app.experiments all" in text


def test_same_seed_same_numbers(tmp_path):
    a = run_planar(tmp_path / "a", quick=True, seed=3, show_progress=False).path.read_text()
    b = run_planar(tmp_path / "b", quick=True, seed=3, show_progress=False).path.read_text()
    def strip(text):  # the first line holds the wall time
        return [line for line in text.splitlines() if not line.startswith("Made by")]

    assert strip(a) == strip(b)


def test_help_explains_every_option():
    text = build_parser().format_help()
    for opt in ("--out", "--quick", "--seed", "--snr-db", "--robot", "--draws", "--fractions",
                "--spacing", "--noise-std", "--every", "--tracks", "--steps", "--contacts",
                "--no-progress"):
        assert opt in text


# ---------------------------------------------------------------------------- bad input
def test_unknown_robot_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(UnknownRobotError, match="lwr7"):
        run_sweep(tmp_path, robot="no_such_robot", quick=True)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--quick", "--robot", "no_such_robot", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "no_such_robot" in err and "lwr7" in err and "planar4" in err


def test_snr_db_must_be_a_number(tmp_path, capsys):
    for bad in ("abc", "nan", "inf"):
        with pytest.raises(SystemExit) as exc:
            main(["planar", "--quick", "--snr-db", bad, "--out", str(tmp_path)])
        assert exc.value.code == 2
        assert "--snr-db" in capsys.readouterr().err
    with pytest.raises(ExperimentError, match="snr_db"):
        run_planar(tmp_path, quick=True, snr_db="20")
    with pytest.raises(ExperimentError, match="snr_db"):
        run_sweep(tmp_path, quick=True, snr_db=math.nan)
    assert not (tmp_path / "planar").exists()  # nothing written before the check


def test_contact_point_off_the_robot(tmp_path, capsys):
    with pytest.raises(SimError, match="off the robot"):
        run_planar(tmp_path, quick=True, fractions=(0.5, 1.6))
    with pytest.raises(SystemExit) as exc:
        main(["planar", "--quick", "--fractions", "0.5,1.6", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "off the robot" in capsys.readouterr().err


def test_wrong_kind_of_robot_and_bad_counts(tmp_path, capsys):
    with pytest.raises(ExperimentError, match="planar robot"):
        run_planar(tmp_path, robot="lwr7", quick=True)
    with pytest.raises(ExperimentError, match="spatial robot"):
        run_sweep(tmp_path, robot="planar4", quick=True)
    with pytest.raises(ExperimentError, match="spacing"):
        run_sweep(tmp_path, quick=True, spacing=-0.01)
    with pytest.raises(SystemExit) as exc:
        main(["slide", "--quick", "--robot", "planar4", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err  # the robot profile's reason: planar4 has no moving arm
    assert "planar4" in err and "post" in err
    with pytest.raises(SystemExit):
        main(["all", "--robot", "lwr7", "--out", str(tmp_path)])
    assert "--robot" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["timing", "--tracks", "0", "--out", str(tmp_path)])
    assert "--tracks" in capsys.readouterr().err
