"""The report's two figures: confusion.png (best link per aggregation, the shares) and
residual_angle.png (per touch)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .analysis import AGGREGATIONS, N_FIT, FrankaReport
from .findings import confusion

__all__ = ["write_plots"]


def write_plots(rep: FrankaReport, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.8), dpi=80,
                             gridspec_kw={"width_ratios": [1, 1, 1.5]})
    for ax, agg in zip(axes[:2], AGGREGATIONS, strict=True):
        # The best estimate does not depend on noise_std: one matrix per aggregation.
        sel = [r for r in rep.rows if r.setting == "rest" and r.aggregation == agg]
        m = confusion(sel)[:, 1:]
        ax.imshow(m, cmap="Blues", vmin=0, vmax=3)
        for a in range(7):
            for b in range(7):
                if m[a, b]:
                    ax.text(b, a, str(m[a, b]), ha="center", va="center", fontsize=9,
                            color="white" if m[a, b] >= 2 else "black")
        ax.set_xticks(range(7), [str(k) for k in range(1, 8)], fontsize=8)
        ax.set_yticks(range(7), [str(k) for k in range(1, 8)], fontsize=8)
        ax.set_title(f"best link, {agg} (any noise)", fontsize=9)
        ax.set_xlabel("estimated link", fontsize=8)
        ax.set_ylabel("true link", fontsize=8)
    ax = axes[2]
    labels = [f"{s['setting']}\n{s['aggregation']}" for s in rep.shares]
    x = np.arange(len(labels))
    width = 0.2
    for i, (group, key, color) in enumerate([
        ("1-3", "best", "#9ecae1"), ("1-3", "among", "#3182bd"),
        ("4-7", "best", "#fdae6b"), ("4-7", "among", "#e6550d"),
    ]):
        ax.bar(x + (i - 1.5) * width, [100 * s[group][key] for s in rep.shares], width,
               color=color, label=f"links {group} {key}")
    ax.axhline(75, color="k", lw=0.8, ls=":")
    ax.axhline(95, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("share of touches [%]", fontsize=8)
    ax.set_title("true link best / among candidates (targets 75 %, 95 % on 4-7)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "confusion.png")
    plt.close(fig)

    prim = [r for r in rep.rows if r.setting == "rest" and r.aggregation == "mean"]
    x = np.arange(len(prim))
    fig, ax = plt.subplots(figsize=(9.0, 3.6), dpi=80)
    colors = ["#2ca02c" if r.correct else "#ff7f0e" if r.among else "#d62728" for r in prim]
    ax.bar(x, [r.angle_deg for r in prim], color=colors)
    ax.plot(x, [r.true_link_angle_deg for r in prim], "k_", ms=14, mew=2)
    noise = [math.degrees(math.atan(r.sigma * math.sqrt(7 - N_FIT) / r.tau_norm)) for r in prim]
    ax.plot(x, noise, "b.")
    handles = [
        Patch(color="#2ca02c", label="best estimate: true link"),
        Patch(color="#ff7f0e", label="best estimate: true link among candidates"),
        Patch(color="#d62728", label="best estimate: true link missed"),
        plt.Line2D([], [], color="k", marker="_", ms=14, mew=2, ls="",
                   label="best anywhere on the true link"),
        plt.Line2D([], [], color="b", marker=".", ls="", label="rest noise angle"),
    ]
    ax.set_yscale("log")
    ax.set_ylim(top=80.0)
    ax.set_xticks(x, [f"{r.touch}\n({r.link}->{r.est_link})" for r in prim], fontsize=6)
    ax.set_ylabel("residual angle [deg]")
    ax.set_title("residual angle per touch (rest noise, block mean); x: touch (true -> est. link)",
                 fontsize=8)
    ax.legend(handles=handles, fontsize=6, loc="upper left", ncol=2)
    fig.tight_layout()
    fig.savefig(out / "residual_angle.png")
    plt.close(fig)
