"""Bad logs: a LogError that names the file, what was expected and what was found; no
table or recording is left behind, not even a partial one."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from app.analyze import AnalysisOptions, LogError, analyze_log, log_source  # noqa: E402
from app.analyze.cli import main  # noqa: E402
from app.analyze.write import write_bag, write_csv  # noqa: E402

NAMES = ("A1", "A2", "A3", "A4", "A5", "A6", "A7")
N = 200  # samples of the small logs


def samples(n: int = N):
    """A still lwr7 with a constant torque: (t [s], q [rad], qd, tau [N m]), 1 kHz."""
    t = np.arange(n) * 1e-3
    q = np.tile([0.1, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0], (n, 1))
    return t, q, np.zeros((n, 7)), np.tile([0.0, 2.0, 0.0, 1.0, 0.0, 0.3, 0.0], (n, 1))


def analyze_to(folder, path, **kw):
    opts = AnalysisOptions(robot="lwr7", tare="none", table=folder / "out" / "est.csv",
                           recording=folder / "out" / "run.rrd", **kw)
    return analyze_log(log_source(path), opts)


def assert_nothing_written(folder):
    out = folder / "out"
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())


def test_missing_topic_names_the_topics_found(tmp_path):
    bag = write_bag(tmp_path / "bag", NAMES, [samples()], topic="/joint_states")
    with pytest.raises(LogError, match=r"expected a topic '/nope', found topics "
                                       r"\{'/joint_states': 'sensor_msgs/msg/JointState'\}"):
        analyze_log(log_source(bag, topic="/nope"), AnalysisOptions(robot="lwr7", tare="none"))


def test_bag_of_another_message_type_says_what_it_holds(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    String = ts.types["std_msgs/msg/String"]
    with Writer(tmp_path / "bag", version=8) as w:
        conn = w.add_connection("/chatter", String.__msgtype__, typestore=ts)
        w.write(conn, 1, ts.serialize_cdr(String(data="hi"), String.__msgtype__))
    with pytest.raises(LogError, match=r"expected a sensor_msgs/msg/JointState topic, found "
                                       r"topics \{'/chatter': 'std_msgs/msg/String'\}"):
        analyze_to(tmp_path, tmp_path / "bag")
    with pytest.raises(LogError, match=r"topic '/chatter': expected sensor_msgs/msg/JointState, "
                                       r"found std_msgs/msg/String"):
        analyze_log(log_source(tmp_path / "bag", topic="/chatter"),
                    AnalysisOptions(robot="lwr7", tare="none"))
    assert_nothing_written(tmp_path)


@pytest.mark.parametrize("fmt", ["csv", "bag"])
def test_joint_names_that_do_not_match_list_both_sides(fmt, tmp_path):
    names = ("J1", "J2", "J3", "J4", "J5", "J6", "J7")
    path = (write_csv(tmp_path / "x.csv", names, [samples()]) if fmt == "csv"
            else write_bag(tmp_path / "bag", names, [samples()]))
    with pytest.raises(LogError, match=r"expected the robot's joints \['A1', .*found \['J1', "
                                       r".*no match for \['A1'"):
        analyze_to(tmp_path, path)
    assert_nothing_written(tmp_path)


def test_nan_row_names_the_sample_and_leaves_no_output(tmp_path):
    t, q, qd, tau = samples()
    tau[150, 3] = np.nan  # late: the outputs are already being written
    path = write_csv(tmp_path / "nan.csv", NAMES, [(t, q, qd, tau)])
    with pytest.raises(LogError, match=r"sample 150 \(t = 0\.15 s\): expected finite effort "
                                       r"values, found \[0\.0, 2\.0, 0\.0, nan"):
        analyze_to(tmp_path, path)
    assert_nothing_written(tmp_path)


def test_time_going_backwards_is_refused(tmp_path):
    t, q, qd, tau = samples()
    t[120] = t[100]
    path = write_csv(tmp_path / "b.csv", NAMES, [(t, q, qd, tau)])
    with pytest.raises(LogError, match=r"sample 120: expected time not to go backwards, found "
                                       r"t = 0\.1 s after t = 0\.119 s"):
        analyze_to(tmp_path, path)
    assert_nothing_written(tmp_path)


def test_a_bag_received_out_of_stamp_order_is_read_in_stamp_order(tmp_path):
    """Receive order is not stamp order (a valid bag): the samples come sorted by stamp."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from app.analyze.baglog import read_bag

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS, Header = ts.types["sensor_msgs/msg/JointState"], ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    t, q, qd, tau = samples()
    q = q + np.arange(N)[:, None] * 1e-4  # each sample's q tells which message it was
    order = list(range(N))
    order[100:130] = order[100:130][::-1]  # 30 messages received in reverse
    with Writer(tmp_path / "bag", version=8) as w:
        conn = w.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        for i, k in enumerate(order):
            msg = JS(header=Header(stamp=Time(sec=1, nanosec=k * 10**6), frame_id=""),
                     name=list(NAMES), position=q[k], velocity=qd[k], effort=tau[k])
            w.write(conn, 10**9 + i * 10**6, ts.serialize_cdr(msg, JS.__msgtype__))
    chunks = list(read_bag(tmp_path / "bag", NAMES)[1])
    got_t = np.concatenate([c.t for c in chunks])
    got_q = np.concatenate([c.q for c in chunks])
    assert np.allclose(got_t, 1.0 + t, rtol=0, atol=1e-9)  # [s] sorted by stamp
    assert np.array_equal(got_q, q)  # and each stamp with its own message's values
    result = analyze_to(tmp_path, tmp_path / "bag")
    assert result.samples == N


def test_truncated_csv_says_so(tmp_path):
    path = write_csv(tmp_path / "cut.csv", NAMES, [samples()])
    text = path.read_text()
    path.write_text(text[: len(text) // 2])  # cut mid-row
    with pytest.raises(LogError, match=r"cut\.csv: last line \(.*\): expected it to end with a "
                                       r"line break, it does not: a truncated file\?"):
        analyze_to(tmp_path, path)
    path.write_text(text[: len(text) // 2].rsplit(",", 1)[0] + "\n")  # a row cut short
    with pytest.raises(LogError, match=r"expected at least 22 fields, found \d+ \(a truncated"):
        analyze_to(tmp_path, path)
    assert_nothing_written(tmp_path)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_truncated_bag_says_so(storage, tmp_path):
    bag = write_bag(tmp_path / "bag", NAMES, [samples(2000)], storage=storage)
    (data,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    raw = data.read_bytes()
    data.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(LogError, match=r"expected a readable rosbag2/MCAP log, found a damaged "
                                       r"or truncated file"):
        analyze_to(tmp_path, bag)
    assert_nothing_written(tmp_path)


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(LogError, match="it does not exist"):
        log_source(tmp_path / "nope.csv")
    (tmp_path / "x.bin").write_bytes(b"")
    with pytest.raises(LogError, match=r"got suffix '\.bin'"):
        log_source(tmp_path / "x.bin")


def test_command_line_reports_a_bad_log_and_goes_on_with_the_good_one(tmp_path, capsys):
    good = write_csv(tmp_path / "good.csv", NAMES, [samples()])
    t, q, qd, tau = samples()
    tau[5, 0] = np.nan
    bad = write_csv(tmp_path / "bad.csv", NAMES, [(t, q, qd, tau)])
    rc = main([str(good), str(bad), "--robot", "lwr7", "--out", str(tmp_path / "out"),
               "--tare", "none", "--no-progress"])
    out, err = capsys.readouterr()
    assert rc == 2  # bad input
    assert "bad.csv: " in err and "expected finite effort values" in err
    assert err.strip().splitlines()[-1].endswith("1 of 2 logs could not be analyzed: bad.csv")
    assert "good.csv: 200 samples" in out
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "good-estimates.csv", "good.rrd"]
