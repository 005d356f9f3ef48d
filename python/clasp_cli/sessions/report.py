"""The evaluation's report from its results table: per site and variant, the success rate
with its Wilson interval, mature harvested and immature detached with cluster-bootstrap
intervals, the arm's collisions and the berries it knocked off, time per cluster by phase and
throughput; for every two variants on the same
seeds, the paired difference in success (paired bootstrap over seeds, McNemar on the clusters
both presented) and a sentence that says it."""

from __future__ import annotations

from collections import Counter, defaultdict
from itertools import combinations

import numpy as np

from .stats import bootstrap_ratio, mcnemar, paired_bootstrap, wilson


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def variant_figures(rows: list[dict]) -> dict:
    """The figures of one site and variant, from its rows."""
    sessions = [r for r in rows if r["kind"] == "session"]
    ok = [r for r in sessions if r["status"] == "ok"]
    presented = [r for r in rows if r["kind"] == "cluster" and r["presented"]]
    grasped = [r for r in presented if r["grasped"]]
    n, k = len(presented), len(grasped)
    mature = (sum(r["mature_harvested"] for r in grasped), sum(r["mature_total"] for r in grasped))
    immature = (sum(r["immature_detached"] for r in grasped), sum(r["immature_total"] for r in grasped))
    gripping = sum(r["gripping_s"] or 0 for r in grasped)
    sim_seconds = sum(r["sim_seconds"] or 0 for r in ok)
    return {
        "sessions": len(sessions),
        "sessions_failed": len(sessions) - len(ok),
        "seeds": sorted({r["seed"] for r in ok}),
        "clusters_presented": n,
        "clusters_grasped": k,
        "success_rate": k / n if n else None,
        "success_ci95": list(wilson(k, n)) if n else None,
        "mature_harvested_frac": mature[0] / mature[1] if mature[1] else None,
        "mature_ci95": _ci([r["mature_harvested"] for r in grasped], [r["mature_total"] for r in grasped]),
        "immature_detached_frac": immature[0] / immature[1] if immature[1] else None,
        "immature_ci95": _ci([r["immature_detached"] for r in grasped], [r["immature_total"] for r in grasped]),
        "not_grasped": dict(Counter(r["reason_class"] for r in presented if not r["grasped"]).most_common()),
        **_coverage(ok),
        **_canopy([r for r in rows if r["kind"] == "cluster"]),
        "approach_replans": int(sum(r.get("approach_replans") or 0 for r in rows if r["kind"] == "cluster")),
        "cycle_s_median": _median(r["t_end"] - r["t_start"] for r in presented),
        "cycle_s_mean": float(np.mean([r["t_end"] - r["t_start"] for r in presented])) if presented else None,
        "time_per_cluster_s": {
            "perception_median": _median(r["perception_s"] for r in presented),
            "motion_median": _median(r["motion_s"] for r in presented),
            "transit_median": _median(r.get("transit_s") for r in presented),
            "gripping_median": _median(r["gripping_s"] for r in grasped),
        },
        "berries_per_min": mature[0] / (gripping / 60) if gripping > 0 else None,
        "berries_per_min_overall": mature[0] / (sim_seconds / 60) if sim_seconds > 0 else None,
    }


def _coverage(sessions: list[dict]) -> dict:
    """Mature berries harvested over those within reach, pooled over the sessions, with a
    session-bootstrap interval; clusters within reach that no candidate presented."""
    known = [r for r in sessions if r.get("mature_in_reach") is not None]
    inside = sum(r["mature_in_reach"] for r in known)
    return {
        "mature_coverage_frac": sum(r["mature_harvested_in_reach"] for r in known) / inside if inside else None,
        "coverage_ci95": _ci([r["mature_harvested_in_reach"] for r in known], [r["mature_in_reach"] for r in known]),
        "clusters_in_reach": sum(r["clusters_in_reach"] for r in known) if known else None,
        "clusters_missed": sum(r["clusters_missed"] for r in known) if known else None,
    }


def _canopy(clusters: list[dict]) -> dict:
    """What the arm met in the bush, pooled over every served cluster: collision events, and
    the berries knocked off outside the grasp over those on the presented clusters, with a
    session-bootstrap interval. None where the rows predate the pushing bush."""
    known = [r for r in clusters if r.get("arm_contacts") is not None]
    if not known:
        keys = ("arm_contacts", "arm_contacts_per_cluster", "collateral_mature_lost", "collateral_immature_lost")
        return dict.fromkeys((*keys, "collateral_lost_frac", "collateral_ci95"))
    per_session: dict = defaultdict(lambda: [0, 0])
    for r in known:
        per_session[r["session"]][0] += r["collateral_mature"] + r["collateral_immature"]
        if r["presented"]:
            per_session[r["session"]][1] += r["mature_total"] + r["immature_total"]
    lost, berries = (list(x) for x in zip(*per_session.values()))
    events = sum(r["arm_contacts"] for r in known)
    return {
        "arm_contacts": int(events),
        "arm_contacts_per_cluster": events / len(known),
        "collateral_mature_lost": int(sum(r["collateral_mature"] for r in known)),
        "collateral_immature_lost": int(sum(r["collateral_immature"] for r in known)),
        "collateral_lost_frac": sum(lost) / sum(berries) if sum(berries) else None,
        "collateral_ci95": _ci(lost, berries),
    }


def _ci(num, den) -> list[float] | None:
    ci = bootstrap_ratio(num, den)
    return list(ci) if ci else None


def per_seed_success(rows: list[dict]) -> dict[int, tuple[int, int]]:
    """seed -> (grasped, presented) of the sessions that ran."""
    counts = {s: [0, 0] for s in sorted({r["seed"] for r in rows if r["kind"] == "session" and r["status"] == "ok"})}
    for r in rows:
        if r["kind"] == "cluster" and r["presented"] and r["seed"] in counts:
            counts[r["seed"]][0] += int(r["grasped"])
            counts[r["seed"]][1] += 1
    return {s: (g, p) for s, (g, p) in counts.items()}


def paired(a_name: str, a_rows: list[dict], b_name: str, b_rows: list[dict]) -> dict | None:
    """B against A on the seeds both ran: the difference in success rate (points) with its
    paired-bootstrap interval, McNemar's p on the clusters both presented, and the sentence."""
    a, b = per_seed_success(a_rows), per_seed_success(b_rows)
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    diff = paired_bootstrap(
        [a[s][0] for s in seeds], [a[s][1] for s in seeds], [b[s][0] for s in seeds], [b[s][1] for s in seeds]
    )
    if diff is None:
        return None
    outcome = {}
    for r in a_rows:
        if r["kind"] == "cluster" and r["presented"]:
            outcome[(r["seed"], r["stop"], r["truth_cluster"])] = [r["grasped"], None]
    for r in b_rows:
        if r["kind"] == "cluster" and r["presented"] and (r["seed"], r["stop"], r["truth_cluster"]) in outcome:
            outcome[(r["seed"], r["stop"], r["truth_cluster"])][1] = r["grasped"]
    both = [v for v in outcome.values() if v[1] is not None]
    only_a = sum(x and not y for x, y in both)
    only_b = sum(y and not x for x, y in both)
    point, low, high = (100 * x for x in diff)
    more = "more" if point >= 0 else "fewer"
    sentence = (
        f"{b_name} grasps {abs(point):.1f} points {more} than {a_name}, 95% CI {low:.1f} to {high:.1f}, "
        f"on {len(seeds)} paired seeds"
    )
    return {
        "a": a_name,
        "b": b_name,
        "seeds": len(seeds),
        "success_diff_points": point,
        "success_diff_ci95": [low, high],
        "clusters_paired": len(both),
        "only_a_grasped": only_a,
        "only_b_grasped": only_b,
        "mcnemar_p": mcnemar(only_a, only_b),
        "sentence": sentence,
    }


def build_report(rows: list[dict]) -> dict:
    """Per site: each variant's figures, and every pair of its variants compared."""
    groups: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        groups[r["site"]][r["variant"]].append(r)
    report = {}
    for site, variants in groups.items():
        comparisons = [paired(a, variants[a], b, variants[b]) for a, b in combinations(sorted(variants), 2)]
        report[site] = {
            "variants": {name: variant_figures(v) for name, v in sorted(variants.items())},
            "paired": [c for c in comparisons if c is not None],
        }
    return report
