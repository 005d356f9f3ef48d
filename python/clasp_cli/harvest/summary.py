"""A harvest session's figures from its cluster rows (live or read back from session.db), with
the field trial's beside them (SPEC 7)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from .coverage import coverage_summary

FIELD_TRIAL = {"success_rate": 23 / 25, "gripper_berries_per_min": 32.0, "human_berries_per_min": 55.0}


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def is_presented(truth_cluster: int | None, has_truth: bool) -> bool:
    """A served candidate presents a cluster when the simulator matches it to one; on the
    robot nothing can tell a spurious candidate, so every one served counts."""
    return truth_cluster is not None or not has_truth


def summarise(
    clusters: list[dict],
    sim_seconds: float,
    wall_seconds: float,
    stops: int,
    has_truth: bool = True,
    coverage: list[dict] | None = None,
) -> dict:
    """The session's figures; `coverage`, the rows of the stops it finished (harvest/coverage.py)."""
    presented = [c for c in clusters if is_presented(c["truth_cluster"], has_truth)]
    attempted = [c for c in presented if c["outcome"] in ("grasped", "failed")]
    grasped = [c for c in presented if c["outcome"] == "grasped"]
    mature_on_grasped = sum(c["mature_total"] for c in grasped)
    harvested = sum(c["mature_harvested"] for c in grasped)
    immature_total = sum(c["immature_total"] for c in grasped)
    immature_detached = sum(c["immature_detached"] for c in grasped)
    gripping_s = sum(c["gripping_s"] for c in grasped)
    per_cluster_s = [c["t_end"] - c["t_start"] for c in clusters]
    cycle_s = [c["t_end"] - c["t_start"] for c in presented]  # a presented cluster's whole cycle
    skipped = Counter(reason_class(c["reason"]) for c in presented if c["outcome"] == "skipped")
    failed = Counter(reason_class(c["reason"]) for c in presented if c["outcome"] == "failed")
    return {
        "stops": stops,
        "clusters_served": len(clusters),
        "spurious_candidates": len(clusters) - len(presented),
        "clusters_presented": len(presented),
        "clusters_attempted": len(attempted),
        "clusters_grasped": len(grasped),
        "clusters_skipped": dict(skipped),
        "clusters_failed": dict(failed),
        "success_rate": len(grasped) / len(presented) if presented else 0.0,
        "mature_on_grasped": mature_on_grasped,
        "mature_harvested": harvested,
        "mature_harvested_frac": harvested / mature_on_grasped if mature_on_grasped else 0.0,
        "immature_on_grasped": immature_total,
        "immature_detached": immature_detached,
        "immature_detached_frac": immature_detached / immature_total if immature_total else 0.0,
        # per minute of gripping, as the field trial's 32 berries/min (gripper alone)
        "berries_per_min": harvested / (gripping_s / 60) if gripping_s > 0 else 0.0,
        # per minute of the whole session (moves, looks, stops), not of gripping alone
        "berries_per_min_overall": harvested / (sim_seconds / 60) if sim_seconds > 0 else 0.0,
        "cycle_s_median": _median(cycle_s),
        "cycle_s_mean": float(np.mean(cycle_s)) if cycle_s else None,
        "motion_s_median": _median([c["motion_s"] for c in presented]),
        "transit_s_median": _median([c.get("transit_s") for c in presented]),
        "time_per_cluster_s": {
            "total_median": _median(per_cluster_s),
            "perception_median": _median([c["perception_s"] for c in clusters]),
            "motion_median": _median([c["motion_s"] for c in clusters]),
            "transit_median": _median([c.get("transit_s") for c in clusters]),
            "gripping_median": _median([c["gripping_s"] for c in grasped]),
        },
        **coverage_summary(coverage if has_truth else None),
        "centroid_err_mm_median": _median([c["centroid_err_mm"] for c in presented]),
        "axis_err_deg_median": _median([c["axis_err_deg"] for c in presented]),
        "sim_seconds": sim_seconds,
        "wall_seconds": wall_seconds,
        "field_trial": FIELD_TRIAL,
    }


def reason_class(reason: str) -> str:
    """Reasons carry numbers; their class is the text before the first bracket or colon."""
    return (reason or "unknown").split(" (")[0].split(":")[0].strip()
