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


def _total(values) -> int | None:
    v = [x for x in values if x is not None]
    return int(sum(v)) if v else None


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
        # blocked approaches planned anew (--planner aware); None in a session recorded before
        "approach_replans": _total([c.get("approach_replans") for c in clusters]),
        "time_per_cluster_s": {
            "total_median": _median(per_cluster_s),
            "perception_median": _median([c["perception_s"] for c in clusters]),
            "motion_median": _median([c["motion_s"] for c in clusters]),
            "transit_median": _median([c.get("transit_s") for c in clusters]),
            "gripping_median": _median([c["gripping_s"] for c in grasped]),
        },
        **coverage_summary(coverage if has_truth else None),
        **canopy_summary(clusters, presented, has_truth),
        "centroid_err_mm_median": _median([c["centroid_err_mm"] for c in presented]),
        "axis_err_deg_median": _median([c["axis_err_deg"] for c in presented]),
        "sim_seconds": sim_seconds,
        "wall_seconds": wall_seconds,
        "field_trial": FIELD_TRIAL,
    }


def canopy_summary(clusters: list[dict], presented: list[dict], has_truth: bool) -> dict:
    """What the arm met in the bush over every served cluster (the simulator's): collision
    events, the strongest contact, and the berries knocked off outside the grasp, as a share
    of the berries on the presented clusters. None where nothing knows it (the robot, or a
    session recorded before the bush could push back)."""
    known = [c for c in clusters if c.get("arm_contacts") is not None]
    if not has_truth or not known:
        keys = ("arm_contacts", "max_arm_contact_n", "collateral_mature_lost", "collateral_immature_lost")
        return dict.fromkeys((*keys, "collateral_lost_frac"))
    lost_m = int(sum(c["collateral_mature"] for c in known))
    lost_i = int(sum(c["collateral_immature"] for c in known))
    berries = sum(c["mature_total"] + c["immature_total"] for c in presented)
    return {
        "arm_contacts": int(sum(c["arm_contacts"] for c in known)),
        "max_arm_contact_n": float(max(c["max_arm_contact_n"] for c in known)),
        "collateral_mature_lost": lost_m,
        "collateral_immature_lost": lost_i,
        "collateral_lost_frac": (lost_m + lost_i) / berries if berries else 0.0,
    }


def reason_class(reason: str) -> str:
    """Reasons carry numbers; their class is the text before the first bracket or colon."""
    return (reason or "unknown").split(" (")[0].split(":")[0].strip()
