"""Tracking the clusters of one scan across frames (SPEC 5.1 step 6): association by 3-D
distance between centroids; the set restarts at every scan. A scan's frames may come from
several wrist poses (harvest.scanning's side looks): a track's estimate is made from the union
of its frames' clouds, so that berries seen from one side only still count."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import ClusterShape
from .local_stage import LocalCluster, fused_shape

GATE_M = 0.04  # a detection farther than this from every track starts a new one


@dataclass
class Track:
    seen: list[LocalCluster] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return len(self.seen)

    @property
    def centroid(self) -> np.ndarray:
        return np.median([c.shape.centroid for c in self.seen], axis=0)

    def estimate(self) -> ClusterShape:
        return fused_shape(self.seen)


class ClusterTracker:
    def __init__(self, gate_m: float = GATE_M):
        self.gate_m = gate_m
        self.tracks: list[Track] = []

    def update(self, clusters: list[LocalCluster]) -> None:
        """Greedy nearest-first association of this frame's clusters to the tracks."""
        pairs = sorted(
            (
                (float(np.linalg.norm(c.shape.centroid - t.centroid)), i, j)
                for i, c in enumerate(clusters)
                for j, t in enumerate(self.tracks)
            )
        )
        used_c, used_t = set(), set()
        for d, i, j in pairs:
            if d > self.gate_m or i in used_c or j in used_t:
                continue
            self.tracks[j].seen.append(clusters[i])
            used_c.add(i)
            used_t.add(j)
        for i, c in enumerate(clusters):
            if i not in used_c:
                self.tracks.append(Track([c]))

    def nearest(self, p: np.ndarray, min_frames: int = 1) -> Track | None:
        """The track closest to a point (the scan's candidate region), seen in enough frames."""
        ok = [t for t in self.tracks if t.frames >= min_frames]
        return min(ok, key=lambda t: float(np.linalg.norm(t.centroid - p))) if ok else None
