"""What a stop left on the bush, as a grower counts it (the success rate counts presented
clusters only, as the field trial's does): the true clusters within the arm's reach, those no
candidate presented, and their mature berries against those harvested. Simulator only: the
robot knows no truth."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

COVERAGE_FIELDS = ("clusters_in_reach", "clusters_missed", "mature_in_reach", "mature_harvested_in_reach")


@dataclass(frozen=True)
class StopCoverage:
    clusters_in_reach: int
    clusters_missed: int  # within reach, presented by no candidate
    mature_in_reach: int  # on the clusters within reach when the stop opened, detected or not
    mature_harvested_in_reach: int

    def row(self) -> dict:
        return asdict(self)


def stop_coverage(truth, reach, presented: set[int]) -> StopCoverage:
    """A stop's coverage: `truth` its field and net (FieldTruth), `reach` the arm's reach map
    (a cluster is within reach where its centroid is), `presented` the true clusters served."""
    clusters = list(truth.clusters)
    inside = reach.contains(np.array([c.centroid for c in clusters]).reshape(-1, 3)) if clusters else []
    mine = [c for c, ok in zip(clusters, inside) if ok]
    mature = [b for c in mine for b in (truth.berries[i] for i in c.berries) if b.mature]
    return StopCoverage(
        len(mine),
        sum(c.id not in presented for c in mine),
        len(mature),
        sum(b.id in truth.picked for b in mature),
    )


def coverage_summary(rows: list[dict] | None) -> dict:
    """The session's coverage from its stops' rows: the counts summed, and the mature berries
    harvested over those within reach (None without rows: no truth, or no stop finished)."""
    if not rows:
        return {**dict.fromkeys(COVERAGE_FIELDS), "mature_coverage_frac": None}
    total = {k: int(sum(r[k] for r in rows)) for k in COVERAGE_FIELDS}
    inside = total["mature_in_reach"]
    return {**total, "mature_coverage_frac": total["mature_harvested_in_reach"] / inside if inside else None}
