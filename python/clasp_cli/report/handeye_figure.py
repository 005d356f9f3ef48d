"""The hand-eye figure: how the methods compare (errors against the truth on the simulator,
A X = X B misfit otherwise) and how each view fared (corners found, PnP fit)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def handeye_figure(path: Path, s: dict) -> None:
    fig, (ax_r, ax_t, ax_v) = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    used = {n: m for n, m in s["methods"].items() if not m["discarded"]}
    names = list(used)
    truth = "rot_err_deg" in s
    rot = [used[n]["rot_err_deg" if truth else "ax_xb_rot_deg"] for n in names]
    trans = [used[n]["trans_err_mm" if truth else "ax_xb_trans_mm"] for n in names]
    colours = ["#c0392b" if n == s["method"] else "#7f8c8d" for n in names]
    y = np.arange(len(names))
    ax_r.barh(y, rot, color=colours)
    ax_t.barh(y, trans, color=colours)
    for ax in (ax_r, ax_t):
        ax.set_yticks(y, names, fontsize=8)
        ax.invert_yaxis()
        ax.grid(axis="x", alpha=0.3)
    what = "error against the true mount" if truth else "A X = X B misfit (mean over view pairs)"
    ax_r.set_xlabel(f"rotation [deg]: {what}")
    ax_t.set_xlabel(f"translation [mm]: {what}")
    views = s["views"]
    k = np.arange(len(views))
    corners = [v["corners"] for v in views]
    ax_v.bar(k, corners, color=["#bdc3c7" if v["rejected"] else "#2980b9" for v in views])
    ax_v.set_xlabel("view (grey: rejected)")
    ax_v.set_ylabel("corners found")
    ax2 = ax_v.twinx()
    rms = [np.nan if v["pnp_rms_px"] is None else v["pnp_rms_px"] for v in views]
    ax2.plot(k, rms, "o", color="#e67e22", ms=4)
    ax2.set_ylabel("PnP reprojection RMS [px]", color="#e67e22")
    fig.suptitle(f"{s['camera']}: {s['frame']} by {s['method']} from {s['poses_used']} of {s['poses']} views")
    fig.savefig(path, dpi=110)
    plt.close(fig)
