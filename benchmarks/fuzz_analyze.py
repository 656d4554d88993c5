"""Fuzz of the log analyzer (issue 25): hypothesis over CSV text, ROS 2 bag fields and
command-line arguments, each input judged by a reference written here, apart from the
analyzer.

``python -m benchmarks.fuzz_analyze [--csv 5000] [--bag 3000] [--cli 2000] [--seed 0]``

For every example: the analyzer (``analyze_log``; ``torque-contact analyze`` in-process for
the arguments) either returns, or raises an EstimatorError (LogError / ModelError), or
exits through argparse. The reference says whether the input is well-formed (and how many
samples it holds). Counted:

* tracebacks: any other exception, or a RuntimeWarning (overflow, invalid value);
* silently accepted: the reference calls it malformed, the analyzer returned (rc 0);
* wrongly refused: the reference calls it well-formed, the analyzer refused it;
* wrong answers: accepted both ways, with another number of samples.

The target is 0 of each. The reference's rules (the analyzer's documented contract): CSV
as Python's csv module reads it, UTF-8 (a leading BOM allowed), every line ends with a line
break, fields under 128 KiB, the default layout's columns (qd_ all or none), numbers as
Python's float() reads them, finite, |t| <= 9.2e9 s, |q|, |qd| <= 1e4, |tau| <= 1e6 N m,
time non-decreasing, at least one sample. Bags: one JointState topic, each array one value
per name (velocity may be empty), every robot joint named, values finite and within the
same limits (velocity too where a message has it), samples in stamp order (any receive
order within 4096 messages). Arguments: see :func:`_bad_argument`.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import re
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from app.analyze import AnalysisOptions, analyze_log, log_source
from app.analyze.cli import main as analyze_main
from app.analyze.write import write_csv
from estimator import EstimatorError
from estimator.options import MAX_TORQUE

ROBOT = "planar4"
JOINTS = ("J1", "J2", "J3", "J4")
LIMIT = {"t": 9.2e9, "q": 1e4, "qd": 1e4, "tau": 1e6}
BOM = b"\xef\xbb\xbf"
GOOD_EFFORT = 3.0  # [N m] largest |effort| of the argument fuzz's log (see fuzz())
TOKENS = ["nan", "inf", "-inf", "1e300", "-1e300", "", "abc", "1.2.3", "1e", "--1", "0x10",
          " 2.5 ", "+3", "1e10", "9.3e9", "-0.0", "1e-320", "NaN", "Infinity", "1,5", '"1"',
          "1e6", "1000001", "\u0661\u0662"]


class Tally:
    def __init__(self, name: str):
        self.name = name
        self.n = self.tracebacks = self.silent = self.refused_ok = self.wrong = 0
        self.accepted = self.refused = 0
        self.examples: list[str] = []

    def add(self, kind: str, detail: str) -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        if len(self.examples) < 5:
            self.examples.append(f"{kind}: {detail[:300]}")

    def line(self) -> str:
        return (f"{self.name}: {self.n} examples ({self.accepted} accepted, {self.refused} "
                f"refused): {self.tracebacks} tracebacks, {self.silent} silently accepted "
                f"malformed, {self.refused_ok} wrongly refused, {self.wrong} wrong answers")


def _run(path: Path, tally: Tally, expected, what: str) -> None:
    """Analyze ``path``; judge against ``expected`` (a sample count, or a reason string)."""
    tally.n += 1
    opts = AnalysisOptions(robot=ROBOT, tare="none", table=path.parent / "out" / "t.csv")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            result = analyze_log(log_source(path), opts)
    except EstimatorError as exc:
        tally.refused += 1
        if "\n" in str(exc):
            tally.add("tracebacks", f"{what}: a multi-line error: {exc}")
        elif not isinstance(expected, str):
            tally.add("refused_ok", f"{what}: {exc}")
        return
    except Exception as exc:  # noqa: BLE001 (what the fuzz is for)
        tally.add("tracebacks", f"{what}: {type(exc).__name__}: {exc}")
        return
    tally.accepted += 1
    if isinstance(expected, str):
        tally.add("silent", f"{what}: the reference says {expected}; analyzed "
                            f"{result.samples} samples")
    elif result.samples != expected:
        tally.add("wrong", f"{what}: {result.samples} samples, expected {expected}")


# ---------------------------------------------------------------------- CSV
def reference_csv(data: bytes):
    """The number of samples of a well-formed default-layout CSV, else why not (a string)."""
    if data.startswith(BOM):
        data = data[3:]
    if not data:
        return "empty"
    if not data.endswith((b"\n", b"\r")):
        return "no final line break"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return "not UTF-8"
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        return f"csv: {exc}"
    if not rows or not rows[0]:
        return "no header"
    header = [c.strip() for c in rows[0]]
    need = {"t": ["t"], "q": [f"q_{j}" for j in JOINTS], "tau": [f"tau_{j}" for j in JOINTS]}
    qd = [f"qd_{j}" for j in JOINTS]
    if any(c.startswith("qd_") for c in header):
        need["qd"] = qd
    if not all(c in header for cols in need.values() for c in cols):
        return "columns"
    if any(c.startswith(("q_", "tau_", "qd_")) and c not in sum(need.values(), []) + qd
           for c in header):
        return "an unknown joint column"
    idx = {k: [header.index(c) for c in cols] for k, cols in need.items()}
    width = 1 + max(i for v in idx.values() for i in v)
    n, t_last = 0, -math.inf
    for row in rows[1:]:
        if not row:
            continue
        if len(row) < width:
            return "a short row"
        for k, cols in idx.items():
            for i in cols:
                try:
                    x = float(row[i])
                except ValueError:
                    return "not a number"
                if not (math.isfinite(x) and abs(x) <= LIMIT[k]):
                    return f"{k} out of range"
        t = float(row[idx["t"][0]])
        if t < t_last:
            return "time backwards"
        t_last, n = t, n + 1
    return n if n else "no samples"


@st.composite
def csv_bytes(draw) -> bytes:
    n = draw(st.integers(1, 6))
    with_qd = draw(st.booleans())
    t = np.cumsum(draw(st.lists(st.floats(0.0, 0.01), min_size=n, max_size=n)))
    vals = st.floats(-3.0, 3.0, allow_nan=False)
    q = np.array(draw(st.lists(st.lists(vals, min_size=4, max_size=4), min_size=n, max_size=n)))
    tau = 5.0 * np.array(draw(st.lists(st.lists(vals, min_size=4, max_size=4), min_size=n,
                                       max_size=n)))
    header = ["t", *[f"q_{j}" for j in JOINTS], *([f"qd_{j}" for j in JOINTS] if with_qd else []),
              *[f"tau_{j}" for j in JOINTS]]
    rows = [[repr(float(t[i])), *map(repr, q[i].tolist()),
             *(["0.0"] * 4 if with_qd else []), *map(repr, tau[i].tolist())] for i in range(n)]
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["field", "field", "drop_col", "swap", "giant", "blank",
                                     "text"]))
        r = draw(st.integers(0, n - 1))
        c = draw(st.integers(0, len(header) - 1))
        if kind in ("field", "giant") and c >= len(rows[r]):
            continue
        if kind == "field":
            rows[r][c] = draw(st.sampled_from(TOKENS) | st.text(max_size=4))
        elif kind == "drop_col" and len(header) > 1:
            del header[c]
            for row in rows:
                if c < len(row):
                    del row[c]
        elif kind == "swap" and n > 1:
            r2 = draw(st.integers(0, n - 1))
            rows[r], rows[r2] = rows[r2], rows[r]
        elif kind == "giant":
            rows[r][c] = "1" * 140_000
        elif kind == "blank":
            rows.insert(r, [])
        elif kind == "text":
            rows[r] = draw(st.text(max_size=12)).split(",")
    text = "\n".join(",".join(row) for row in [header, *rows]) + "\n"
    data = text.encode("utf-8", "surrogatepass")
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(["insert", "truncate", "bom", "no_newline", "crlf"]))
        pos = draw(st.integers(0, len(data)))
        if kind == "insert":
            b = draw(st.sampled_from([b"\xff", b"\x00", b'"', b",", b"\n", b"\r", BOM, b"\xc3"])
                     | st.binary(min_size=1, max_size=2))
            data = data[:pos] + b + data[pos:]
        elif kind == "truncate":
            data = data[:pos]
        elif kind == "bom":
            data = BOM + data
        elif kind == "no_newline":
            data = data.rstrip(b"\r\n")
        else:
            data = data.replace(b"\n", b"\r\n")
    return data


# ---------------------------------------------------------------------- bags
@st.composite
def bag_messages(draw) -> list[dict]:
    m = draw(st.integers(1, 8))
    value = (st.floats(-3.0, 3.0) | st.sampled_from([math.nan, math.inf, 1e300, -1e7, 2e4]))
    tidy = draw(st.booleans())  # half the examples: every message well-formed
    msgs = []
    for i in range(m):
        names = list(draw(st.permutations(JOINTS)))
        if draw(st.integers(0, 9)) == 0:
            names.append("finger")
        if not tidy and draw(st.integers(0, 9)) == 0:
            names.pop(0)  # a robot joint missing
        k = len(names)

        def arr(empty_ok: bool, k=k):
            lengths = [k] * 8 + ([] if tidy else [k + 1, max(k - 1, 0)])
            n = draw(st.sampled_from(lengths + ([0] * 3 if empty_ok else [])))
            clean = tidy or draw(st.integers(0, 4)) > 0
            vals = st.floats(-3.0, 3.0) if clean else value
            return draw(st.lists(vals, min_size=n, max_size=n))

        stamp = draw(st.sampled_from([None, "zero"]) | st.floats(0.5, 5.0))
        msgs.append(dict(names=names, position=arr(False), velocity=arr(True),
                         effort=arr(False), stamp=(1.0 + 0.001 * i) if stamp is None
                         else 0.0 if stamp == "zero" else stamp, recv=1.0 + 0.001 * i))
    return msgs


def reference_bag(msgs: list[dict]):
    for msg in msgs:
        k = len(msg["names"])
        if not set(JOINTS) <= set(msg["names"]):
            return "a joint missing"
        if len(msg["position"]) != k or len(msg["effort"]) != k:
            return "array length"
        if len(msg["velocity"]) not in (0, k):
            return "velocity length"
        order = [msg["names"].index(j) for j in JOINTS]
        for what, lim in (("position", 1e4), ("velocity", 1e4), ("effort", 1e6)):
            vals = [msg[what][i] for i in order] if msg[what] else []
            if not all(math.isfinite(x) and abs(x) <= lim for x in vals):
                return f"{what} out of range"
    return len(msgs)


def write_fuzz_bag(path: Path, msgs: list[dict]) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS, Header = ts.types["sensor_msgs/msg/JointState"], ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=8) as w:
        conn = w.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        for msg in msgs:
            ns = int(round(msg["stamp"] * 1e9))
            js = JS(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                    name=msg["names"], position=np.array(msg["position"], float),
                    velocity=np.array(msg["velocity"], float),
                    effort=np.array(msg["effort"], float))
            w.write(conn, int(msg["recv"] * 1e9), ts.serialize_cdr(js, JS.__msgtype__))


# ---------------------------------------------------------------------- arguments
TEMPLATES = ["q_{name}", "tau_{name}", "{0}{k}", "{}", "{name}{k}", "A{k}", "pos{k:02d}", "q{j}",
             "{k.x}",
             "q{k", "{name!r}", "q", "{x}", "{{name}}", "{name:>3}", "{j}{k}", "{k:q}"]
NUMBERS = ["1", "0", "-1", "nan", "inf", "abc", "100", "1e-9", "1e9", "", "0.5"]


def _template_ok(tpl: str) -> bool:
    """The reference rule for a column template: {name} alone (no spec, no conversion), or
    {j} / {k} with an integer format spec; literal braces doubled."""
    fields = re.findall(r"\{([^{}]*)\}", tpl.replace("{{", "").replace("}}", ""))
    rest = re.sub(r"\{[^{}]*\}", "", tpl.replace("{{", "").replace("}}", ""))
    if not fields or "{" in rest or "}" in rest:
        return False
    names = {f.split(":")[0] for f in fields}
    if names == {"name"}:
        return all(f == "name" for f in fields)
    if not names <= {"j", "k"} or any("!" in f for f in fields):
        return False
    try:
        tpl.format(j=0, k=1)
    except (ValueError, TypeError, IndexError, KeyError):
        return False
    return True


def _positive_ok(text: str) -> bool:
    try:
        x = float(text)
    except ValueError:
        return False
    return math.isfinite(x) and x > 0


def _bad_argument(opts: dict, out_kind: str) -> str | None:
    """Why the reference calls an argument set bad (None: good)."""
    for key in ("--q-columns", "--effort-columns"):
        if key in opts and not _template_ok(opts[key]):
            return f"{key} {opts[key]!r}"
    for key in ("--rate", "--record-rate", "--observer-gain", "--torque-scale"):
        if key in opts and not _positive_ok(opts[key]):
            return f"{key} {opts[key]!r}"
    for key in ("--noise-std", "--min-torque"):
        if key in opts:
            try:
                x = float(opts[key])
            except ValueError:
                return f"{key} {opts[key]!r}"
            if not (math.isfinite(x) and 0 <= x <= MAX_TORQUE):
                return f"{key} {opts[key]!r}"
    if "--torque-scale" in opts and float(opts["--torque-scale"]) * GOOD_EFFORT > LIMIT["tau"]:
        return f"--torque-scale {opts['--torque-scale']!r}: the log's effort beyond 1e6 N m"
    if "--jobs" in opts and not (opts["--jobs"].isdigit() and int(opts["--jobs"]) >= 1):
        return f"--jobs {opts['--jobs']!r}"
    if out_kind in ("file", "devnull"):
        return f"--out a {out_kind}"
    if opts.get("--robot", ROBOT) != ROBOT:
        return "robot"
    if opts.get("--time-unit", "s") not in ("s", "ms", "us", "ns"):
        return "time unit"
    for key in ("--q-columns", "--effort-columns"):  # the log has q_<joint> and tau_<joint>
        if key in opts and opts[key] not in ("q_{name}", "tau_{name}"):
            return f"{key}: columns the log does not have"
    return None


@st.composite
def argument_sets(draw) -> tuple[dict, str]:
    opts: dict[str, str] = {}
    for key, values in (("--q-columns", TEMPLATES), ("--effort-columns", TEMPLATES),
                        ("--rate", NUMBERS), ("--record-rate", NUMBERS),
                        ("--observer-gain", NUMBERS), ("--torque-scale", NUMBERS),
                        ("--noise-std", NUMBERS), ("--min-torque", NUMBERS),
                        ("--jobs", ["1", "0", "-2", "x"]),
                        ("--robot", [ROBOT, "nope", "/dev/null", "x.urdf"]),
                        ("--time-unit", ["s", "ms", "minutes"])):
        if draw(st.integers(0, 5)) == 0:
            opts[key] = draw(st.sampled_from(values) | st.text(max_size=4)) \
                if key.endswith("columns") else draw(st.sampled_from(values))
    return opts, draw(st.sampled_from(["dir", "dir", "dir", "file", "devnull", "new"]))


def run_cli(tmp: Path, log: Path, opts: dict, out_kind: str, tally: Tally) -> None:
    tally.n += 1
    out = {"dir": tmp / f"o{tally.n}", "new": tmp / f"n{tally.n}" / "deeper",
           "file": tmp / "afile", "devnull": Path("/dev/null")}[out_kind]
    (tmp / "afile").touch()
    argv = [str(log), "--robot", opts.get("--robot", ROBOT), "--tare", "none", "--no-progress",
            "--no-recording", "--out", str(out)]
    for k, v in opts.items():
        if k != "--robot":
            argv += [k, v]
    bad = _bad_argument(opts, out_kind)
    err = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err), \
                warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            rc = analyze_main(argv)
    except SystemExit as exc:
        rc = exc.code
    except Exception as exc:  # noqa: BLE001
        tally.add("tracebacks", f"{argv}: {type(exc).__name__}: {exc}")
        return
    if "Traceback" in err.getvalue() or "unexpected" in err.getvalue():
        tally.add("tracebacks", f"{argv}: {err.getvalue()[-300:]}")
        return
    if rc == 0:
        tally.accepted += 1
        if bad:
            tally.add("silent", f"{argv}: the reference says {bad}, rc 0")
    else:
        tally.refused += 1
        if not bad:
            tally.add("refused_ok", f"{argv}: rc {rc}: {err.getvalue().strip()[-300:]}")


# ---------------------------------------------------------------------- main
def fuzz(n_csv: int, n_bag: int, n_cli: int, seed_value: int) -> list[Tally]:
    tallies = [Tally("CSV text"), Tally("bag fields"), Tally("arguments")]
    common = dict(database=None, deadline=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        count = iter(range(10**9))

        @seed(seed_value)
        @settings(max_examples=max(n_csv, 1), **common)
        @given(csv_bytes())
        def csv_case(data):
            path = tmp / f"c{next(count)}.csv"
            path.write_bytes(data)
            _run(path, tallies[0], reference_csv(data), f"CSV {data[:200]!r}")
            path.unlink()

        @seed(seed_value)
        @settings(max_examples=max(n_bag, 1), **common)
        @given(bag_messages())
        def bag_case(msgs):
            path = tmp / f"b{next(count)}"
            write_fuzz_bag(path, msgs)
            _run(path, tallies[1], reference_bag(msgs), f"bag {msgs}")

        log = write_csv(tmp / "good.csv", JOINTS, [(
            np.arange(5) * 1e-3, np.tile([0.5, -0.7, 0.9, -0.6], (5, 1)), None,
            np.tile([3.0, 2.0, 1.0, 0.5], (5, 1)))])

        @seed(seed_value)
        @settings(max_examples=max(n_cli, 1), **common)
        @given(argument_sets())
        def cli_case(case):
            run_cli(tmp, log, case[0], case[1], tallies[2])

        for case, n in ((csv_case, n_csv), (bag_case, n_bag), (cli_case, n_cli)):
            if n:
                case()
    return tallies


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", type=int, default=5000, help="CSV examples")
    p.add_argument("--bag", type=int, default=3000, help="bag examples")
    p.add_argument("--cli", type=int, default=2000, help="argument examples")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    tallies = fuzz(args.csv, args.bag, args.cli, args.seed)
    total = sum(t.n for t in tallies)
    for t in tallies:
        print(t.line())
        for e in t.examples:
            print(f"    {e}")
    bad = {k: sum(getattr(t, k) for t in tallies)
           for k in ("tracebacks", "silent", "refused_ok", "wrong")}
    print(f"total: {total} examples in {time.perf_counter() - t0:.0f} s (seed {args.seed}): "
          f"{bad['tracebacks']} tracebacks, {bad['silent']} silently accepted malformed "
          f"inputs, {bad['refused_ok']} wrongly refused, {bad['wrong']} wrong answers")
    return 0 if not any(bad.values()) else 1


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(main())
