"""One exit-code convention for bad input (issue 25): ``torque-contact analyze``,
``torque-contact --log`` / ``--robot`` and ``python -m app.recording`` each exit with
:data:`app.analyze.cli.BAD_INPUT` (2, argparse's own code for a bad argument) on a bad
argument, a log that cannot be read, a robot model that does not load or an output in the
way, with one line naming what was expected and what came, and no traceback."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from app.analyze.cli import BAD_INPUT
from conftest import REPO

NON_UTF8 = b"t,q_J1,q_J2,q_J3,q_J4,tau_J1,tau_J2,tau_J3,tau_J4\n0,1,\xff,0,0,0,0,0,0\n"
# An MJCF whose one body has no joint: ModelError ("expected at least one hinge or slide").
NO_JOINT = ('<mujoco><worldbody><body name="a"><geom type="cylinder" size="0.05 0.1"/>'
            "</body></worldbody></mujoco>")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "bad.csv").write_bytes(NON_UTF8)
    (d / "nojoint.xml").write_text(NO_JOINT)
    (d / "afile").write_text("x")
    return d


def _cases(d, port):
    log, model = str(d / "bad.csv"), str(d / "nojoint.xml")
    return {
        "analyze: a non-UTF-8 log": (
            ("app.analyze", log, "--robot", "planar4", "--out", str(d / "o")), "byte 0xff"),
        "app --log: the same log": (
            ("app", "--log", log, "--robot", "planar4", "--port", str(port)), "byte 0xff"),
        "analyze: a robot without joints": (
            ("app.analyze", log, "--robot", model, "--out", str(d / "o")), "hinge or slide"),
        "app --robot: the same robot": (
            ("app", "--robot", model, "--port", str(port)), "hinge or slide"),
        "analyze: --out a file": (
            ("app.analyze", log, "--robot", "planar4", "--out", str(d / "afile")), "afile"),
        "app.recording: --out a folder": (("app.recording", "planar", "--out", str(d)),
                                          "expected a .rrd file path"),
        "app.recording: --steps -3": (("app.recording", "planar", "--steps", "-3"),
                                      "expected a positive integer"),
        "analyze: --jobs 0": (("app.analyze", log, "--robot", "planar4", "--jobs", "0"),
                              "--jobs"),
    }


@pytest.mark.parametrize("case", list(_cases(REPO, 0)))
def test_bad_input_exits_with_the_same_code_and_one_line(case, bad):
    args, says = _cases(bad, _free_port())[case]
    r = _run(*args)
    assert r.returncode == BAD_INPUT == 2, f"{case}: rc {r.returncode}: {r.stderr}"
    assert "Traceback" not in r.stderr, r.stderr
    assert says in r.stderr, r.stderr
    assert not (bad / "o").exists() or not any((bad / "o").iterdir())
