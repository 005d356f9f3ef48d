"""The gripper test's trace: per finger, current against threshold and closure, with the
controller's states as bands."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..control.gripper import Trace  # noqa: E402

STATE_COLOURS = {
    "calibrate": "#eeeeee",
    "close": "#dbe9f6",
    "confirm": "#fde9c9",
    "harvest": "#d9f0d3",
    "vision": "#f3d9f0",
    "done": "#ffffff",
    "fault": "#f8c9c9",
}


def write_log(path: Path, trace: Trace) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "state", "current0_ma", "current1_ma", "threshold0_ma", "threshold1_ma", "alpha0", "alpha1"])
        for t, st, cur, th, a in zip(trace.t, trace.state, trace.current, trace.threshold, trace.alpha):
            th = np.where(np.isfinite(th), th * 1000, np.nan)
            w.writerow(
                [
                    f"{t:.3f}",
                    st,
                    f"{cur[0] * 1000:.2f}",
                    f"{cur[1] * 1000:.2f}",
                    f"{th[0]:.2f}",
                    f"{th[1]:.2f}",
                    f"{a[0]:.3f}",
                    f"{a[1]:.3f}",
                ]
            )


def trace_figure(path: Path, trace: Trace, title: str) -> None:
    t = np.array(trace.t)
    cur = np.array(trace.current) * 1000
    th = np.array(trace.threshold) * 1000
    th[~np.isfinite(th)] = np.nan
    alpha = np.array(trace.alpha)
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True, constrained_layout=True)
    starts = [0] + [k for k in range(1, len(trace.state)) if trace.state[k] != trace.state[k - 1]]
    for ax_i, ax in enumerate(axes):
        for a, b in zip(starts, starts[1:] + [len(t) - 1]):
            ax.axvspan(t[a], t[b], color=STATE_COLOURS.get(trace.state[a], "#ffffff"), lw=0)
        ax.plot(t, cur[:, ax_i], lw=0.8, color="#1f4e79", label="current")
        ax.plot(t, th[:, ax_i], lw=1.0, color="#c00000", ls="--", label="threshold")
        ax.set_ylabel(f"finger {ax_i}: current [mA]")
        ax2 = ax.twinx()
        ax2.plot(t, alpha[:, ax_i], lw=1.0, color="#2e7d32", label="closure alpha")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("closure alpha")
        if ax_i == 0:
            lines = ax.get_lines() + ax2.get_lines()
            handles = lines + [
                plt.Rectangle((0, 0), 1, 1, color=c) for s, c in STATE_COLOURS.items() if s in trace.state
            ]
            labels = [ln.get_label() for ln in lines] + [s for s in STATE_COLOURS if s in trace.state]
            ax.legend(handles, labels, fontsize=7, ncol=4, loc="upper left")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
