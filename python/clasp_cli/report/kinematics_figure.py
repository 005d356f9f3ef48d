"""The kinematic calibration's figure: each determined parameter's correction with its 1-sigma
interval (and the simulator's truth), and the held-out tool error before and after."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def kinematics_figure(path: Path, s: dict) -> None:
    fig, (ax_p, ax_t) = plt.subplots(1, 2, figsize=(13, 5), constrained_layout=True, width_ratios=(2, 1))
    rows = [p for p in s["params"] if p["identifiable"]]
    y = np.arange(len(rows))
    # in units of each parameter's 1 sigma would hide the sizes: show each in its unit, with its unit in the label
    est = np.array([p["estimate"] for p in rows])
    sig = np.array([p["sigma"] for p in rows])
    ax_p.errorbar(est, y, xerr=sig, fmt="o", color="#2980b9", capsize=3, label="estimate, 1 sigma")
    if rows and "truth" in rows[0]:
        ax_p.plot([p["truth"] for p in rows], y, "x", color="#c0392b", label="simulator's truth")
    ax_p.set_yticks(y, [f"{p['name']} [{p['unit']}]" for p in rows], fontsize=8)
    ax_p.invert_yaxis()
    ax_p.axvline(0, color="k", lw=0.5)
    ax_p.grid(axis="x", alpha=0.3)
    ax_p.set_xlabel("correction to the robot file (each in its row's unit)")
    ax_p.legend(loc="lower right", fontsize=8)
    held = ", ".join(s["held"]) or "none"
    ax_p.set_title(f"held at the file's value: {held}", fontsize=7, wrap=True)
    labels, values = [], []
    for key, label in (("tcp_rms_mm_before", "nominal table"), ("tcp_rms_mm_after", "calibrated")):
        if s.get(key) is not None:
            labels.append(label)
            values.append(s[key])
    ax_t.bar(labels, values, color=["#7f8c8d", "#27ae60"][: len(values)])
    ax_t.set_ylabel(f"held-out tool position error, RMS of {s['held_out_views']} views [mm]")
    ax_t.grid(axis="y", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
