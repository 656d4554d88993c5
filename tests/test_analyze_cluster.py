"""``analyze --scheduler tcp://HOST:PORT`` (issue 24): the per-log function on a Dask
distributed cluster gives what ``--jobs`` gives. The test starts a LocalCluster on
127.0.0.1 (two worker processes); both runs analyze the same logs (two good, one
undecodable), and their printed results, exit codes and tables are compared, the
recordings read back row for row (less their wall-clock fields)."""

from __future__ import annotations

import re
import warnings
from collections import Counter

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")
pytest.importorskip("rosbags")

from test_analyze_hostile import NAMES, run_cli, samples  # noqa: E402

from app.analyze.write import write_csv  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None)
    try:
        yield lc.scheduler_address
    finally:
        lc.close()


def _logs(tmp_path):
    t, q, qd, tau = samples(300)
    tau = tau.copy()
    tau[150:] *= 3.0  # a stronger push halfway
    good = [write_csv(tmp_path / "a.csv", NAMES, [(t, q, qd, tau)]),
            write_csv(tmp_path / "b.csv", NAMES, [(t + 5.0, q + 0.05, qd, tau[::-1])])]
    bad = tmp_path / "bad.csv"
    bad.write_bytes(good[0].read_bytes().replace(b"0.5", b"0\xff5", 1))
    return [*good, bad]


def _lines(text: str) -> list[str]:
    """Printed lines without the wall-clock figure and the output folder."""
    text = re.sub(r"; [0-9.]+ samples/s", "", text)
    return sorted(re.sub(r"/o[12]/", "/o/", line) for line in text.splitlines())


def _rows(path) -> Counter:
    from rerun.chunk import RrdReader

    rows = Counter()
    for chunk in RrdReader(path).stream():
        b = chunk.to_record_batch()
        names = [n for n in b.schema.names if n not in ("rerun.controls.RowId", "log_time")
                 and "solve_time" not in str(chunk.entity_path)
                 and not n.startswith("RecordingInfo")]
        cols = {n: b.column(n).to_pylist() for n in names}
        for i in range(chunk.num_rows):
            rows[(str(chunk.entity_path), repr([(n, cols[n][i]) for n in names]))] += 1
    return rows


def test_a_cluster_gives_what_jobs_gives(cluster, tmp_path, capsys):
    logs = _logs(tmp_path)
    rc1, out1, err1 = run_cli(*logs, "--jobs", "2", "--out", tmp_path / "o1", capsys=capsys)
    rc2, out2, err2 = run_cli(*logs, "--scheduler", cluster, "--out", tmp_path / "o2",
                              capsys=capsys)
    assert rc1 == rc2 == 2  # the bad log, named
    assert "Traceback" not in err1 + err2
    assert _lines(err1) == _lines(err2)
    assert err2.strip().splitlines()[-1].endswith("1 of 3 logs could not be analyzed: bad.csv")
    assert _lines(out1) == _lines(out2) and "a.csv: 300 samples" in out2
    names = sorted(p.name for p in (tmp_path / "o1").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "o2").iterdir()) == [
        "a-estimates.csv", "a.rrd", "b-estimates.csv", "b.rrd"]
    for stem in ("a", "b"):
        table = f"{stem}-estimates.csv"
        assert (tmp_path / "o1" / table).read_bytes() == (tmp_path / "o2" / table).read_bytes()
        assert _rows(tmp_path / "o1" / f"{stem}.rrd") == _rows(tmp_path / "o2" / f"{stem}.rrd")
    assert np.loadtxt(tmp_path / "o2" / "a-estimates.csv", delimiter=",", skiprows=1,
                      usecols=0).shape == (300,)


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    import socket

    from app.analyze import cluster as c

    monkeypatch.setattr(c, "CONNECT_TIMEOUT", 2.0)
    with socket.socket() as s:  # a port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rc, out, err = run_cli(_logs(tmp_path)[0], "--scheduler", f"tcp://127.0.0.1:{port}",
                           "--out", tmp_path / "o", capsys=capsys)
    assert rc == 2 and out == "" and "Traceback" not in err
    assert f"--scheduler tcp://127.0.0.1:{port}: cannot reach a Dask scheduler there" in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
