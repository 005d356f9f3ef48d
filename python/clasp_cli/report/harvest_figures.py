"""A harvest session's figures: the timeline of stops, clusters and gripper cycles (like the
field trial's figure), and the outcome and timing charts."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

OUTCOME_COLOURS = {"grasped": "#2e7d32", "failed": "#c62828", "skipped": "#9e9e9e", "missed": "#90a4ae"}
GRIPPER_COLOURS = {
    "calibrate": "#bdbdbd",
    "close": "#90caf9",
    "confirm": "#1e88e5",
    "harvest": "#43a047",
    "vision": "#fdd835",
    "done": "#6d4c41",
    "fault": "#e53935",
}


def _stop_offsets(stops: list[dict]) -> dict[int, float]:
    """Session time at which each stop began: stops are separate worlds, each from t = 0."""
    offsets, t = {}, 0.0
    for s in stops:
        offsets[s["stop"]] = t
        t += (s["t_end"] or 0.0) + 5.0
    return offsets


def timeline_figure(path: Path, session: dict) -> None:
    stops, clusters, samples = session["stops"], session["clusters"], session["gripper_samples"]
    off = _stop_offsets(stops)
    fig, ax = plt.subplots(figsize=(12, 3.6))
    for s in stops:
        t0 = off[s["stop"]]
        ax.barh(2, (s["t_end"] or 0.0), left=t0, height=0.6, color="#cfd8dc", edgecolor="#546e7a")
        ax.text(t0 + 1, 2, f"stop {s['stop']}", va="center", fontsize=7)
    for c in clusters:
        t0 = off.get(c["stop"], 0.0)
        ax.barh(
            1,
            c["t_end"] - c["t_start"],
            left=t0 + c["t_start"],
            height=0.6,
            color=OUTCOME_COLOURS.get(c["outcome"], "#000"),
            edgecolor="white",
        )
    if samples:
        st = np.array([off.get(r["stop"], 0.0) + r["t"] for r in samples])
        states = [r["state"] for r in samples]
        start = 0
        for i in range(1, len(states) + 1):
            if i == len(states) or states[i] != states[start] or st[i] - st[i - 1] > 0.1:
                ax.barh(
                    0,
                    st[i - 1] - st[start] + 0.02,
                    left=st[start],
                    height=0.6,
                    color=GRIPPER_COLOURS.get(states[start], "#000"),
                )
                start = i
    ax.set_yticks([0, 1, 2], ["gripper", "clusters", "stops"])
    ax.set_xlabel("session time (s, simulated time on the simulator)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in OUTCOME_COLOURS.values()]
    handles += [plt.Rectangle((0, 0), 1, 1, color=c) for c in GRIPPER_COLOURS.values()]
    ax.legend(
        handles,
        [*OUTCOME_COLOURS, *GRIPPER_COLOURS],
        ncol=10,
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.25),
        frameon=False,
    )
    ax.set_title("harvest timeline: stops, clusters (by outcome), gripper cycles (by controller state)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def outcome_figure(path: Path, summary: dict, clusters: list[dict]) -> None:
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    reasons = {
        **{f"skipped: {k}": v for k, v in summary["clusters_skipped"].items()},
        **{f"failed: {k}": v for k, v in summary["clusters_failed"].items()},
    }
    labels = ["grasped", *reasons]
    values = [summary["clusters_grasped"], *reasons.values()]
    colours = [OUTCOME_COLOURS["grasped"]] + [
        OUTCOME_COLOURS["skipped" if k.startswith("skipped") else "failed"] for k in reasons
    ]
    title = (
        f"success {summary['success_rate'] * 100:.0f}% of {summary['clusters_presented']} "
        f"(field trial {summary['field_trial']['success_rate'] * 100:.0f}%)"
    )
    if summary.get("mature_coverage_frac") is not None:  # the simulator's truth: what no candidate presented
        labels.append("within reach, not presented")
        values.append(summary["clusters_missed"])
        colours.append(OUTCOME_COLOURS["missed"])
        title += f"\nmature coverage {summary['mature_coverage_frac'] * 100:.0f}% of {summary['mature_in_reach']}"
    if summary.get("arm_contacts") is not None:  # the simulator's: what the arm met in the bush
        title += (
            f"\n{summary['arm_contacts']} arm collisions, "
            f"{summary['collateral_lost_frac'] * 100:.1f}% of berries knocked off"
        )
    a.barh(labels, values, color=colours)
    a.invert_yaxis()
    a.set_xlabel("clusters")
    a.set_title(title, fontsize=10)
    served = [c for c in clusters if c["truth_cluster"] is not None]
    # the phases are disjoint: motion is every arm move, of which the transit to the scan pose
    # is drawn apart; perception is the looking between moves
    parts = np.array(
        [
            [c["perception_s"], c["motion_s"] - (c.get("transit_s") or 0.0), c.get("transit_s") or 0.0, c["gripping_s"]]
            for c in served
        ]
    ).reshape(-1, 4)
    x = np.arange(len(parts))
    bottom = np.zeros(len(parts))
    names = ("perception", "motion at the cluster", "transit", "gripping")
    for j, (name, colour) in enumerate(zip(names, ("#7e57c2", "#29b6f6", "#0277bd", "#66bb6a"))):
        b.bar(x, parts[:, j] if len(parts) else [], bottom=bottom, color=colour, label=name)
        bottom += parts[:, j] if len(parts) else 0
    b.set_xlabel("presented cluster")
    b.set_ylabel("time (s)")
    b.set_title("time per cluster by phase", fontsize=10)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
