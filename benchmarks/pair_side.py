"""Two trees' two-contact estimates side by side (``python -m benchmarks.pair --base TREE``).

Each tree runs in its own subprocess (its root the working directory and first on the path,
so that its estimator package is the one imported: this file imports nothing of the project
at the top); both get the same jobs (q, tau_ext, noise_std), one job at a time, in
alternating order (ABBA), so that a busy machine slows both alike. A job answers its times
(wall clock, this thread's CPU, this process's CPU: OpenBLAS threads included) and the
answer: how many contacts, each contact's segment, s, point, force, cost, explained
torque, interval, ambiguity kind and candidate count, the rival pairs (segments, s) and the
evaluation count. The parent compares the two answers: every discrete field equal and every
float within 1e-9 (relative to max(1, |x|)) is *the same*; the others are listed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
FLOAT_TOL = 1e-9
"""Two answers' floats are the same within this, relative to max(1, |x|)."""


def _answer(e) -> dict:
    """The estimate's answer as JSON-able lists (None: no estimate)."""
    if e is None:
        return {"n": 0}
    cs = sorted(e.contacts, key=lambda c: c.s)
    return {
        "n": len(cs),
        "ints": [[c.segment, len(c.candidates)] for c in cs] + [[len(e.rival_pairs),
                                                                e.evaluations]],
        "kinds": [c.ambiguity for c in cs] + [e.ambiguity],
        "floats": [x for c in cs for x in (c.s, *c.point, *c.force, c.cost, c.amplitude,
                                           *c.tau_explained, *c.interval)],
        "rivals": sorted([sorted([m.segment, m.s] for m in r) for r in e.rival_pairs]),
    }


def worker() -> None:
    """Answer one job a line on stdin: (robot path, q, tau, noise_std) -> times, answer."""
    import numpy as np

    from estimator import ContactEstimator, RobotModel

    estimators: dict = {}
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        path, q, tau, sigma = json.loads(line)
        key = (path, sigma)
        if key not in estimators:
            estimators[key] = ContactEstimator(RobotModel.from_mjcf(path), max_contacts=2,
                                               noise_std=sigma)
            estimators[key].estimate(np.array(q), np.array(tau))  # warm: the first call's caches
        est = estimators[key]
        q, tau = np.array(q), np.array(tau)
        t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
        e = est.estimate(q, tau)
        times = (time.perf_counter() - t0, time.thread_time() - c0, time.process_time() - p0)
        print(json.dumps({"t": times, "a": _answer(e)}), flush=True)


class Tree:
    """One tree's worker subprocess."""

    def __init__(self, root: Path):
        env = {**os.environ, "PYTHONPATH": str(root)}
        self.root = root
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve())],
                                     cwd=root, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        if not self.proc.stdout.readline():
            raise SystemExit(f"pair --base: the worker of {root} ended before it was ready")

    def run(self, job) -> dict:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"pair --base: the worker of {self.root} ended on a job")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def differences(a: dict, b: dict) -> str:
    """"" where the answers a, b are the same, else what differs (one line)."""
    for key in ("n", "ints", "kinds"):
        if a.get(key) != b.get(key):
            return f"{key}: {a.get(key)} vs {b.get(key)}"
    if a["n"] == 0:
        return ""
    fa, fb = [*a["floats"], *_flat(a["rivals"])], [*b["floats"], *_flat(b["rivals"])]
    if len(fa) != len(fb):
        return f"rivals: {a['rivals']} vs {b['rivals']}"
    worst = max((abs(x - y) / max(1.0, abs(x)) for x, y in zip(fa, fb, strict=True)),
                default=0.0)
    return "" if worst <= FLOAT_TOL else f"floats differ by up to {worst:.2g}"


def _flat(rivals) -> list[float]:
    return [x for r in rivals for m in r for x in m]


def side_by_side(base: Path, new: Path, jobs: list) -> list[tuple[dict, dict]]:
    """[(base answer, new answer)] of each job, the two trees ABBA-interleaved."""
    trees = [Tree(base.resolve()), Tree(new.resolve())]
    out = []
    try:
        for j, job in enumerate(jobs):
            got: list = [None, None]
            for w in ((0, 1) if j % 2 == 0 else (1, 0)):
                got[w] = trees[w].run(job)
            out.append((got[0], got[1]))
    finally:
        for tr in trees:
            tr.close()
    return out


if __name__ == "__main__":
    if sys.path and Path(sys.path[0]).resolve() == HERE:
        sys.path.pop(0)  # this folder's estimator.py (a benchmark) would shadow the package
    worker()
