"""The force-characterisation figure (SPEC 6): force versus current offset per diameter with
the detachment bands overlaid."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..force.analysis import IMMATURE, MATURE  # noqa: E402


def force_figure(path: Path, analysis: dict) -> None:
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for name, spread, colour in (
        ("mature detachment", MATURE, "#3b4cc0"),
        ("immature detachment", IMMATURE, "#5a9e2f"),
    ):
        ax.axhspan(
            spread.mean - spread.sd, spread.mean + spread.sd, color=colour, alpha=0.15, label=f"{name} (mean ± sd)"
        )
    for d, r in analysis["diameters"].items():
        o, f = np.array(r["trial_offsets_ma"]), np.array(r["forces_n"])
        (line,) = ax.plot(
            r["offsets_ma"],
            r["mean_n"],
            "-o",
            ms=4,
            label=f"{d} mm: {r['slope_n_per_ma']:.3f} N/mA, sat {r['saturation_n']:.2f} N",
        )
        ax.plot(o, f, ".", color=line.get_color(), alpha=0.4)
        if r["recommended_offset_ma"] is not None:
            ax.axvline(r["recommended_offset_ma"], color=line.get_color(), ls=":", lw=1)
    ax.axhline(
        analysis["target_force_n"],
        color="k",
        ls="--",
        lw=0.8,
        label=f"widest-margin force {analysis['target_force_n']:.2f} N",
    )
    ax.set_xlabel("servo current offset [mA]")
    ax.set_ylabel("pulling force, single side [N]")
    ax.legend(fontsize=7, loc="lower right")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def pose_grid_figure(path: Path, grid: dict) -> None:
    f = np.array(grid["force_n"])
    fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
    im = ax.imshow(f, origin="lower", cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(grid["roll_deg"])), grid["roll_deg"])
    ax.set_yticks(range(len(grid["pitch_deg"])), grid["pitch_deg"])
    for i in range(f.shape[0]):
        for j in range(f.shape[1]):
            ax.text(j, i, f"{f[i, j]:.2f}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel("wrist roll [deg]")
    ax.set_ylabel("wrist pitch [deg]")
    ax.set_title(
        f"{grid['diameter_mm']:g} mm at {grid['offset_ma']:g} mA: varies by {grid['variation_n']:.2f} N "
        f"({grid['variation_frac']:.0%})",
        fontsize=9,
    )
    fig.colorbar(im, ax=ax, label="pulling force [N]")
    fig.savefig(path, dpi=130)
    plt.close(fig)
