"""The analyzer's fuzz (benchmarks/fuzz_analyze.py), a few hundred examples: no traceback,
no malformed input accepted, no well-formed one refused, no wrong sample count. The full
run (10,000 examples) is the benchmark's."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("hypothesis")
pytest.importorskip("rosbags")

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_quick_fuzz_of_the_analyzer_finds_nothing():
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.fuzz_analyze", "--csv", "200", "--bag", "60",
         "--cli", "100", "--seed", "1"],
        cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("total: 360 examples"), out.stdout
    assert ("0 tracebacks, 0 silently accepted malformed inputs, 0 wrongly refused, 0 wrong "
            "answers") in last, out.stdout
    assert out.returncode == 0
