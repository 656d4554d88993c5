"""reports/README.md: an index of the reports with their headline numbers."""

from __future__ import annotations

import json
from pathlib import Path

ORDER = ("planar", "slide", "timing", "sweep", "friction")
PAPER = {
    "planar": "Section 5.1, Figs. 3-4",
    "slide": "Section 5.2, Figs. 7-8",
    "timing": "Section 5.3, Fig. 9",
    "sweep": "Section 5.4, Figs. 13-14",
    "friction": "beyond the paper (it assumes no friction)",
}
REGENERATE = "python -m app.experiments all --out reports --seed 0"


def write_index(out: Path) -> Path:
    """Rebuild ``out/README.md`` from the ``summary.json`` of every report present."""
    out = Path(out)
    summaries = []
    for name in ORDER:
        f = out / name / "summary.json"
        if f.is_file():
            summaries.append(json.loads(f.read_text()))
    total = sum(s["wall_time_s"] for s in summaries)
    lines = [
        "# Reports: the paper's experiments, in simulation",
        "",
        "Likar & Zlajpah (2014), Section 5, redone on the MuJoCo models in `assets/` with the "
        "estimator of `estimator/`, and one experiment beyond it (friction). Regenerate all (about "
        f"{max(1, round(total / 60))} min on a shared 2-core CPU machine):",
        "",
        f"    {REGENERATE}",
        "",
        "One experiment: `python -m app.experiments planar` (or `slide`, `timing`, `sweep`); "
        "`--quick` for a reduced run, `--help` for every option. Each report states the "
        "command and seed that made it.",
        "",
        "| report | paper | made by | seed | time [s] |",
        "|---|---|---|---|---|",
    ]
    for s in summaries:
        lines.append(f"| [{s['name']}]({s['name']}/report.md) | {PAPER.get(s['name'], '')} | "
                     f"`{s['command']}` | {s['seed']} | {s['wall_time_s']:.1f} |")
    for s in summaries:
        lines += ["", f"## [{s['title']}]({s['name']}/report.md)", ""]
        lines += [f"- {h}" for h in s["headlines"]]
    lines += _franka_section(out)
    path = out / "README.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def _franka_section(out: Path) -> list[str]:
    """A pointer to the real-data report (``python -m app.franka.report``), if present."""
    f = out / "franka" / "summary.json"
    if not f.is_file():
        return []
    summary = json.loads(f.read_text())
    rows = {(r["setting"], r["aggregation"]): r for r in summary.get("shares", [])}
    lines = ["", "## [Franka Panda: 21 real touches](franka/report.md)", "",
             f"Made by `{summary['command']}` (not part of `all`: it needs the data of "
             "`../shared/data/franka_contacts`). Per noise setting, block mean:", ""]
    for setting in ("rest", "pooled", "rest+resid", "cone"):
        r = rows.get((setting, "mean"))
        if r:
            lines.append(
                f"- {setting}: links 4-7 true link best {100 * r['4-7']['best']:.0f} %, among "
                f"the candidates {100 * r['4-7']['among']:.0f} %; links 1-3 true or flagged "
                f"{100 * r['1-3']['flagged_or_true']:.0f} %"
            )
    return lines
