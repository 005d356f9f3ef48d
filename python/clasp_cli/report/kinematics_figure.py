"""The kinematic calibration's figure: each determined parameter's correction with its 1-sigma
interval (and the simulator's truth), one panel per unit, and the held-out tool error before
and after, per camera."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

UNITS = ("deg", "mm", "ppm")


def kinematics_figure(path: Path, s: dict) -> None:
    rows = {u: [p for p in s["params"] if p["identifiable"] and p["unit"] == u] for u in UNITS}
    units = [u for u in UNITS if rows[u]]
    heights = [max(1, len(rows[u])) for u in units] or [1]
    fig = plt.figure(figsize=(13, 2 + 0.32 * sum(heights)), constrained_layout=True)
    grid = fig.add_gridspec(max(1, len(units)), 2, width_ratios=(2, 1), height_ratios=heights)
    for k, u in enumerate(units):
        ax = fig.add_subplot(grid[k, 0])
        y = np.arange(len(rows[u]))
        ax.errorbar(
            [p["estimate"] for p in rows[u]],
            y,
            xerr=[p["sigma"] for p in rows[u]],
            fmt="o",
            color="#2980b9",
            capsize=3,
            label="estimate, 1 sigma",
        )
        if "truth" in rows[u][0]:
            ax.plot([p["truth"] for p in rows[u]], y, "x", color="#c0392b", label="simulator's truth")
        ax.set_yticks(y, [p["name"] for p in rows[u]], fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.5)
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlabel(f"correction to the robot file [{u}]", fontsize=8)
        if k == 0:
            ax.legend(loc="best", fontsize=7)
            ax.set_title("held at the file's value: " + (", ".join(s["held"]) or "none"), fontsize=7, wrap=True)
    ax_t = fig.add_subplot(grid[:, 1])
    cameras = [c for c, m in s["mounts"].items() if m.get("tcp_rms_mm_after") is not None]
    x = np.arange(len(cameras))
    for offset, key, label, colour in (
        (-0.2, "before", "nominal table", "#7f8c8d"),
        (0.2, "after", "calibrated", "#27ae60"),
    ):
        ax_t.bar(x + offset, [s["mounts"][c][f"tcp_rms_mm_{key}"] for c in cameras], 0.4, color=colour, label=label)
    ax_t.set_xticks(x, cameras)
    ax_t.set_ylabel("held-out tool position error, RMS [mm]")
    ax_t.grid(axis="y", alpha=0.3)
    ax_t.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
