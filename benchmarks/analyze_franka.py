"""The 21 Franka touches analyzed as logs (app.analyze.franka adapter, tare from each touch's
rest rows) with the bundled panda and, when example-robot-data is installed, its panda URDF
(collision meshes fitted with cylinders): which link each names, against the touched one,
and the contact's verdict (estimator.verdict: the word most of its samples said, with how
many samples said it, and the links reported).

    python -m benchmarks.analyze_franka
"""

from __future__ import annotations

import argparse

from app.analyze import AnalysisOptions, analyze_log
from app.analyze.franka import franka_logs
from app.analyze.robot import ERD_PREFIX, erd_root, load_robot


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(
        prog="python -m benchmarks.analyze_franka",
        description="The 21 Franka touches analyzed as logs: the link each names, against the "
        "touched one, and each contact's verdict (word, samples, links reported).",
    ).parse_args(argv)
    robots = ["panda"] + ([ERD_PREFIX + "panda"] if erd_root() is not None else [])
    if len(robots) > 1:
        for fit in load_robot(robots[1]).fits:
            print(f"mesh fit {fit.line()}")
    logs = franka_logs()
    print(f"{'touch':8} {'link':>4}  " + "  ".join(f"{r:>60}" for r in robots))
    hits = [0] * len(robots)
    for lg in logs:
        cells = []
        for i, robot in enumerate(robots):
            opts = AnalysisOptions(robot=robot, tare="given", rest=(lg.rest,), noise_std=0.05)
            contacts = analyze_log(lg.source, opts).contacts
            links = [b for c in contacts for b, _ in c.links]
            best = links[0] if links else "-"
            hits[i] += best.endswith(f"link{lg.link}")
            said = "; ".join(f"{c.word} {c.words[0][1]}/{sum(k for _, k in c.words)}"
                             f" [{' '.join(b for b, _ in c.reported)}]" for c in contacts)
            cells.append(f"{best:>12} {said}")
        print(f"{lg.source.name:8} {lg.link:4d}  " + "  ".join(cells))
    print("touched link named first: " + ", ".join(
        f"{r} {h}/{len(logs)}" for r, h in zip(robots, hits, strict=True)))


if __name__ == "__main__":
    main()
