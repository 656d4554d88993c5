"""The analyzer against a careful user's and a hostile file's worst (issue 25): every case a
one-line LogError / ModelError naming the file and the sample or field, or the correct
answer; outputs never overwrite each other or an earlier run; a batch finishes its good
logs; a signal leaves no temporary file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from app.analyze import AnalysisOptions, LogError, analyze_log, log_source  # noqa: E402
from app.analyze.cli import main  # noqa: E402
from app.analyze.csvlog import CsvLayout, read_csv  # noqa: E402
from app.analyze.write import write_bag, write_csv  # noqa: E402
from estimator import ModelError  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
NAMES = ("A1", "A2", "A3", "A4", "A5", "A6", "A7")
N = 200


def samples(n: int = N, t0: float = 0.0):
    """A still lwr7 with a constant torque: (t [s], q [rad], qd, tau [N m]), 1 kHz."""
    t = t0 + np.arange(n) * 1e-3
    q = np.tile([0.1, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0], (n, 1))
    return t, q, np.zeros((n, 7)), np.tile([0.0, 2.0, 0.0, 1.0, 0.0, 0.3, 0.0], (n, 1))


def run_cli(*args, capsys):
    rc = main([*map(str, args), "--robot", "lwr7", "--tare", "none", "--no-progress"])
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(err: str, *parts: str) -> None:
    """stderr is error lines only (no traceback), and one holds every part."""
    assert "Traceback" not in err, err
    assert any(all(p in line for p in parts) for line in err.splitlines()), err


def read(path, layout: CsvLayout | None = None):
    return list(read_csv(path, NAMES, layout or CsvLayout()))


# ---------------------------------------------------------------------- CSV text
def test_bytes_that_are_not_utf8_name_their_line_and_byte(tmp_path):
    path = write_csv(tmp_path / "x.csv", NAMES, [samples()])
    lines = path.read_bytes().split(b"\n")
    lines[150] = lines[150].replace(b",", b",\xff", 1)
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(LogError, match=r"x\.csv, line 151: expected UTF-8 text, found byte "
                                       r"0xff at column \d+"):
        read(path)


def test_a_field_over_128_kib_names_its_line(tmp_path):
    path = write_csv(tmp_path / "x.csv", NAMES, [samples()])
    text = path.read_text().split("\n")
    text[3] = "1" * 200_000 + text[3]
    path.write_text("\n".join(text))
    with pytest.raises(LogError, match=r"x\.csv, line 4: expected a CSV row, field larger than "
                                       r"field limit"):
        read(path)


def test_a_utf8_byte_order_mark_is_not_part_of_the_time_column(tmp_path):
    plain = write_csv(tmp_path / "plain.csv", NAMES, [samples()])
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = read(plain), read(bom)
    assert np.array_equal(a[0].t, b[0].t) and np.array_equal(a[0].effort, b[0].effort)


def test_a_last_row_cut_mid_number_is_refused(tmp_path):
    path = write_csv(tmp_path / "cut.csv", NAMES, [samples()])
    path.write_bytes(path.read_bytes()[:-4])  # "0.3\n" of the last row's last torque -> "0"
    with pytest.raises(LogError, match=r"cut\.csv: last line \('0\.199,.*'\.\.\.\): expected it "
                                       r"to end with a line break"):
        read(path)


@pytest.mark.parametrize("t0, unit", [(1e300, None), (1.7e12, None), (1.7e18, None)])
def test_times_beyond_the_recording_timeline_ask_for_their_unit(tmp_path, t0, unit):
    """t = 1e300, epoch milliseconds or nanoseconds read as seconds: one line naming the
    sample, no OverflowError from Rerun."""
    t, q, qd, tau = samples()
    path = write_csv(tmp_path / "epoch.csv", NAMES, [(t0 + t, q, qd, tau)])
    with pytest.raises(LogError, match=r"epoch\.csv: sample 0: expected \|time\| <= 9\.2e\+09 s, "
                                       r"found \[.*\] \(epoch milliseconds or nanoseconds\? give "
                                       r"the time unit: --time-unit\)"):
        read(path)


def test_epoch_milliseconds_with_their_unit_are_analyzed(tmp_path, capsys):
    t, q, qd, tau = samples()
    path = write_csv(tmp_path / "ms.csv", NAMES, [(1.7e12 + 1e3 * t, q, qd, tau)])
    rc, out, err = run_cli(path, "--time-unit", "ms", "--out", tmp_path / "o", capsys=capsys)
    assert rc == 0, err
    assert "ms.csv: 200 samples over 0.199 s" in out  # 1e3 * 0.199 ms


def test_effort_1e300_names_the_file_and_sample_without_a_warning(tmp_path):
    t, q, qd, tau = samples()
    tau[37, 2] = 1e300
    path = write_csv(tmp_path / "big.csv", NAMES, [(t, q, qd, tau)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (overflow) fails the test
        with pytest.raises(LogError, match=r"big\.csv: sample 37: expected \|effort\| <= 1e\+06 "
                                           r"N m, found \[0, 2, 1e\+300, 1, 0, 0\.3, 0\] \(a "
                                           r"unit or scale error\?\)"):
            analyze_log(log_source(path), AnalysisOptions(robot="lwr7", tare="none"))


@pytest.mark.parametrize("template", ["{0}{k}", "{}", "{name}{k}", "{k.x}", "q{k", "{name!r}",
                                      "q", "{x}"])
def test_column_templates_other_than_name_j_k_are_refused(tmp_path, template, capsys):
    path = write_csv(tmp_path / "x.csv", NAMES, [samples()])
    rc, out, err = run_cli(path, "--q-columns", template, "--out", tmp_path / "o", capsys=capsys)
    assert rc == 2
    one_line_error(err, "CsvLayout.q: expected a template whose fields are {name}, or {j} "
                   "and/or {k}", repr(template))


def test_a_template_with_a_format_spec_reads_its_columns(tmp_path):
    t, q, qd, tau = samples()
    path = tmp_path / "pad.csv"
    head = ["t", *[f"pos{k:02d}" for k in range(1, 8)], *[f"tau_{n}" for n in NAMES]]
    rows = [",".join(map(repr, [float(t[i]), *q[i].tolist(), *tau[i].tolist()])) for i in range(N)]
    path.write_text("\n".join([",".join(head), *rows]) + "\n")
    (chunk,) = read(path, CsvLayout(q="pos{k:02d}", qd=None))
    assert np.array_equal(chunk.q, q) and np.array_equal(chunk.effort, tau)


# ---------------------------------------------------------------------- bags
def _bag(path, n_position: int = 7, n_effort: int = 7):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS, Header = ts.types["sensor_msgs/msg/JointState"], ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    t, q, qd, tau = samples()
    with Writer(path, version=8) as w:
        conn = w.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        for k in range(N):
            extra = np.full(max(n_effort, n_position), 9.0)
            msg = JS(header=Header(stamp=Time(sec=1, nanosec=k * 10**6), frame_id=""),
                     name=list(NAMES), position=np.r_[q[k], extra][:n_position],
                     velocity=np.zeros(0), effort=np.r_[tau[k], extra][:n_effort])
            w.write(conn, 10**9 + k * 10**6, ts.serialize_cdr(msg, JS.__msgtype__))
    return path


@pytest.mark.parametrize("field, n_position, n_effort", [("effort", 7, 9), ("position", 8, 7),
                                                        ("effort", 7, 5)])
def test_joint_state_arrays_hold_one_value_per_name(tmp_path, field, n_position, n_effort):
    bag = _bag(tmp_path / "bag", n_position, n_effort)
    n = n_effort if field == "effort" else n_position
    with pytest.raises(LogError, match=rf"bag, topic /joint_states, message 0 \(t = 1 s\): "
                                       rf"expected 7 {field} values \(one per joint name\), "
                                       rf"found {n}"):
        analyze_log(log_source(bag), AnalysisOptions(robot="lwr7", tare="none"))


def test_a_bag_named_dot_writes_visible_files_named_after_its_folder(tmp_path):
    bag = write_bag(tmp_path / "mybag", NAMES, [samples()])
    out = subprocess.run(
        [sys.executable, "-m", "app.analyze", ".", "--robot", "lwr7", "--tare", "none",
         "--no-progress", "--out", str(tmp_path / "o")],
        cwd=bag, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO)})  # this checkout, run from the bag
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "mybag-estimates.csv", "mybag.rrd"]


# ---------------------------------------------------------------------- models
def test_a_urdf_or_mjcf_size_that_is_not_finite_and_positive_is_refused(tmp_path):
    from estimator import RobotModel

    urdf = (REPO / "tests" / "test_analyze_robots.py").read_text()
    text = urdf.split('URDF = """', 1)[1].split('"""', 1)[0]
    for radius in ("nan", "inf", "-0.05", "0", "abc"):
        (tmp_path / "a.urdf").write_text(
            text.format(link2=f'<cylinder radius="{radius}" length="0.4"/>'))
        with pytest.raises(ModelError, match=rf"a\.urdf: link 'link2': cylinder radius="
                                             rf"'{radius}': expected a finite size > 0 \[m\]"):
            RobotModel.from_urdf(tmp_path / "a.urdf")
    mjcf = (REPO / "assets" / "planar4" / "planar4.xml").read_text()
    for bad in ("nan 0.2", "inf 0.2", "0.04 inf", "0 0.2", "-0.04 0.2", "0.04 -0.2"):
        (tmp_path / "a.xml").write_text(mjcf.replace('size="0.04 0.2"', f'size="{bad}"', 1))
        with pytest.raises(ModelError, match=r"a\.xml: geom '[^']*link1[^']*': expected a finite "
                                             r"size > 0 \[m\], got radius"):
            RobotModel.from_mjcf(tmp_path / "a.xml")


# ---------------------------------------------------------------------- outputs
def test_same_stem_logs_get_distinct_outputs_and_a_rerun_needs_force(tmp_path, capsys):
    csv = write_csv(tmp_path / "run.csv", NAMES, [samples()])
    mcap = write_bag(tmp_path / "run", NAMES, [samples()], storage="mcap")
    (single,) = [p for p in mcap.iterdir() if p.suffix == ".mcap"]
    lone = tmp_path / "run.mcap"
    lone.write_bytes(single.read_bytes())
    out = tmp_path / "o"
    rc, text, err = run_cli(csv, lone, mcap, "--out", out, capsys=capsys)
    assert rc == 0, err
    names = sorted(p.name for p in out.iterdir())
    assert names == ["run-estimates.csv", "run.rrd", "run_csv-estimates.csv", "run_csv.rrd",
                     "run_mcap-estimates.csv", "run_mcap.rrd"]
    wrote = [ln for ln in text.splitlines() if "wrote" in ln]
    assert len(wrote) == len(set(wrote)) == 6
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, _, err = run_cli(csv, "--out", out, capsys=capsys)
    assert rc == 2
    one_line_error(err, "outputs: expected new files, found files that exist already "
                   "(--force overwrites them)", "o/run-estimates.csv, ")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing touched
    rc, _, err = run_cli(csv, "--out", out, "--force", capsys=capsys)
    assert rc == 0, err


@pytest.mark.parametrize("target", ["file", "/dev/null"])
def test_out_that_is_not_a_folder_is_one_line(tmp_path, target, capsys):
    path = write_csv(tmp_path / "x.csv", NAMES, [samples()])
    out = tmp_path / "afile" if target == "file" else Path(target)
    if target == "file":
        out.write_text("")
    rc, _, err = run_cli(path, "--out", out, capsys=capsys)
    assert rc == 2
    one_line_error(err, f"--out {out}: expected a folder, it is a file")


def test_a_batch_with_an_undecodable_log_finishes_the_good_ones_in_two_jobs(tmp_path, capsys):
    good = [write_csv(tmp_path / f"g{i}.csv", NAMES, [samples()]) for i in range(2)]
    bad = tmp_path / "bad.csv"
    bad.write_bytes(good[0].read_bytes().replace(b"0.5", b"0\xff5", 1))
    rc, out, err = run_cli(*good, bad, "--jobs", "2", "--out", tmp_path / "o", capsys=capsys)
    assert rc == 2
    one_line_error(err, "bad.csv: ", "expected UTF-8 text, found byte 0xff")
    assert err.strip().splitlines()[-1].endswith("1 of 3 logs could not be analyzed: bad.csv")
    assert "g0.csv: 200 samples" in out and "g1.csv: 200 samples" in out
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "g0-estimates.csv", "g0.rrd", "g1-estimates.csv", "g1.rrd"]


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_sigterm_mid_analysis_leaves_no_temporary_file(tmp_path, jobs):
    logs = [write_csv(tmp_path / f"long{i}.csv", NAMES, [samples(60_000)]) for i in range(2)]
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.analyze", *map(str, logs), "--robot", "lwr7", "--tare",
         "none", "--no-progress", "--out", str(out), "--jobs", str(jobs)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(out.glob(".*.partial")):
            time.sleep(0.05)  # an analysis is writing
        assert list(out.glob(".*.partial")), "no analysis started"
        proc.send_signal(signal.SIGTERM)
        stdout, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "SIGTERM: stopped" in err and "Traceback" not in err, err
    # No temporary file; a log whose analysis had finished before the signal (a fast one,
    # with --jobs 2) keeps its outputs, whole and reported; the interrupted one has none.
    left = sorted(p.name for p in out.iterdir())
    assert not [n for n in left if n.startswith(".")], left
    assert all(n in stdout for n in left), (left, stdout)
    assert len({n.split("-")[0].removesuffix(".rrd") for n in left}) < len(logs), left
