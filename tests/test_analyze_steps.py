"""The analyzer's estimation pass (issue 24: kinematics in blocks handed to the estimator,
samples below the onset while nothing is tracked not handed to it, a short log read once)
against the plain path written here: the log read again for the analysis, every estimated
sample to ``ContactEstimator.update`` and ``verdict``, the rate grid as the analyzer's loop
was written before; the tables compared byte for byte."""

from __future__ import annotations

import dataclasses
import math

import pytest

import app.analyze.pipeline as pipeline
from app.analyze import AnalysisOptions, analyze_log, log_source
from app.analyze.onset import onset_of
from app.analyze.outputs import EstimateTable, estimate_row
from app.analyze.pipeline import SETTLING, cached_robot, detecting, effort_of, tare_of
from app.analyze.source import LogSource
from app.analyze.write import write_csv
from estimator import verdict
from testsupport.logs import chunks, contact_chunks


def _reference_table(source, opts: AnalysisOptions, path) -> None:
    """The table of the plain path (see the module docstring) written to ``path``."""
    robot = cached_robot(opts.robot).robot
    effort = effort_of(source, robot, opts)
    tare = tare_of(source, robot, effort, opts)  # a pass of its own
    onset = onset_of(tare, opts.unmeasured_onset(robot), opts.min_torque, opts.onset)
    est = detecting(opts, onset).estimator(robot)
    period = 1.0 / opts.rate if opts.rate else 0.0
    settle = opts.settle(effort)
    t_next, t_first = -math.inf, None
    table = EstimateTable(path, parquet=False)
    for t, q, tau_raw in pipeline.tau_ext_stream(source, robot, effort, opts.observer_gain):
        tau = tau_raw - tare.bias(t, robot.nv)
        for k in range(len(t)):
            t0 = float(t[0]) if t_first is None else t_first
            if settle and t[k] < t0 + settle:
                table.write(estimate_row(float(t[k]), None, tau[k], "settling", SETTLING))
                continue
            if t[k] - t_next >= -1e-6 * period:
                if period:
                    t_next = t0 + (math.floor((t[k] - t0) / period + 1e-6) + 1) * period
                e = est.update(q[k], tau[k])
                table.write(estimate_row(float(t[k]), e, tau[k], est.last_event,
                                         verdict(robot, e)))
        if len(t):
            t_first = float(t[0]) if t_first is None else t_first
    table.close()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    robot = cached_robot("lwr7").robot
    d = tmp_path_factory.mktemp("logs")
    return {"pushes": write_csv(d / "pushes.csv", robot.joint_names, chunks(12.0, robot)),
            "contact": write_csv(d / "contact.csv", robot.joint_names,
                                 contact_chunks(1.2, robot))}


@pytest.fixture
def reads(monkeypatch):
    """How many times a log was read from its start."""
    count = [0]
    chunks_of = LogSource.chunks

    def counted(self, names):
        count[0] += 1
        return chunks_of(self, names)

    monkeypatch.setattr(LogSource, "chunks", counted)
    return count


@pytest.mark.parametrize("log, changes", [
    ("pushes", {}),  # onsets and releases: 2 s pushes every 10 s, a rest between
    ("pushes", {"rate": 100.0}),
    ("contact", {"effort": "measured"}),  # the observer settles first: settling rows
    ("contact", {"tare": "none", "rate": 333.0}),
], ids=["pushes", "pushes-100Hz", "measured", "no-tare-333Hz"])
def test_the_analysis_writes_the_plain_paths_table(logs, reads, tmp_path, log, changes):
    opts = dataclasses.replace(AnalysisOptions(robot="lwr7", noise_std=0.02),
                               table=tmp_path / "t.csv", **changes)
    source = log_source(logs[log])
    result = analyze_log(source, opts)
    assert reads[0] == 1  # a short log: read once (the tare's pass kept, or no tare)
    assert result.contacts
    _reference_table(source, opts, tmp_path / "ref.csv")
    assert (tmp_path / "t.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_a_long_log_is_read_again_with_the_same_answers(logs, reads, tmp_path, monkeypatch):
    source = log_source(logs["pushes"])
    opts = AnalysisOptions(robot="lwr7", noise_std=0.02, table=tmp_path / "once.csv")
    once = analyze_log(source, opts)
    assert reads[0] == 1
    monkeypatch.setattr(pipeline, "REPLAY_FLOATS", 10_000)  # the log holds 12,000 x 15
    twice = analyze_log(source, dataclasses.replace(opts, table=tmp_path / "twice.csv"))
    assert reads[0] == 3
    assert [c.line() for c in once.contacts] == [c.line() for c in twice.contacts]
    assert (tmp_path / "once.csv").read_bytes() == (tmp_path / "twice.csv").read_bytes()
