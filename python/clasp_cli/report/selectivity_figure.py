"""The selectivity survey at a glance: per cluster, the shares of its mature and immature
berries detached (with the targets), and the throughput per cluster beside the field's."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TERMINATION_COLOURS = {
    "vision": "#1f77b4",
    "current": "#2ca02c",
    "emptied": "#9467bd",
    "stalled": "#8c564b",
    "empty": "#7f7f7f",
    "fault": "#d62728",
    "time limit": "#ff7f0e",
}


def selectivity_figure(
    path: Path, survey: dict, field_bpm: float, mature_target: float, immature_target: float
) -> None:
    rows = survey["rows"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    rng = np.random.default_rng(0)  # a little jitter: many clusters share a fraction
    for term, colour in TERMINATION_COLOURS.items():
        mine = [r for r in rows if r["termination"].split(":")[0] == term]  # "fault: timeout"
        if not mine:
            continue
        x = np.array([r["immature_detached"] / max(r["immature_total"], 1) for r in mine])
        y = np.array([r["mature_detached"] / max(r["mature_total"], 1) for r in mine])
        ax.scatter(
            x + rng.uniform(-0.005, 0.005, x.size),
            y + rng.uniform(-0.01, 0.01, y.size),
            s=18,
            color=colour,
            alpha=0.75,
            label=f"{term} ({len(mine)})",
        )
    ax.axhline(mature_target, color="k", ls="--", lw=0.8)
    ax.axvline(immature_target, color="k", ls="--", lw=0.8)
    ax.set_xlim(-0.02, max(0.25, ax.get_xlim()[1]))
    ax.set_ylim(-0.03, 1.05)
    ax.set_xlabel("immature berries detached (share of the cluster's)")
    ax.set_ylabel("mature berries detached (share of the cluster's)")
    ax.set_title(
        f"all clusters: mature {survey['mature_detached_frac']:.1%}, immature {survey['immature_detached_frac']:.1%}"
    )
    ax.legend(title="ended by", fontsize=8)
    bpm = [r["berries_per_min"] for r in rows]
    bx.hist(bpm, bins=np.arange(0, max(bpm + [field_bpm]) + 10, 10), color="#8fb3d9")
    bx.axvline(field_bpm, color="k", ls="--", lw=1, label=f"field trial {field_bpm:g}")
    bx.axvline(survey["berries_per_min"], color="#c00000", lw=1.2, label=f"pooled {survey['berries_per_min']:.1f}")
    bx.set_xlabel("mature berries per minute of harvest, per cluster")
    bx.set_ylabel("clusters")
    bx.yaxis.get_major_locator().set_params(integer=True)
    bx.legend(fontsize=8)
    fig.suptitle(f"hand-aligned selectivity survey: {survey['clusters']} clusters")
    fig.savefig(path, dpi=120)
    plt.close(fig)
