"""Tracking the clusters of one scan across frames (SPEC 5.1 step 6): association by 3-D
distance between centroids; the set restarts at every scan."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import ClusterShape

GATE_M = 0.04   # a detection farther than this from every track starts a new one


@dataclass
class Track:
    shapes: list[ClusterShape] = field(default_factory=list)

    @property
    def centroid(self) -> np.ndarray:
        return np.median([s.centroid for s in self.shapes], axis=0)

    def estimate(self) -> ClusterShape:
        """The fused estimate: median centroid, L and W; the axis as the leading eigenvector
        of the summed outer products (axes are unoriented, so their signs must not cancel)."""
        axes = np.array([s.axis for s in self.shapes])
        w, v = np.linalg.eigh(axes.T @ axes)
        axis = v[:, -1] if v[2, -1] <= 0 else -v[:, -1]   # hanging direction, as cluster_shape orients it
        return ClusterShape(self.centroid, axis, float(np.median([s.length_m for s in self.shapes])),
                            float(np.median([s.width_m for s in self.shapes])),
                            int(sum(s.points for s in self.shapes)))


class ClusterTracker:
    def __init__(self, gate_m: float = GATE_M):
        self.gate_m = gate_m
        self.tracks: list[Track] = []

    def update(self, shapes: list[ClusterShape]) -> None:
        """Greedy nearest-first association of this frame's clusters to the tracks."""
        pairs = sorted(((float(np.linalg.norm(s.centroid - t.centroid)), i, j)
                        for i, s in enumerate(shapes) for j, t in enumerate(self.tracks)))
        used_s, used_t = set(), set()
        for d, i, j in pairs:
            if d > self.gate_m or i in used_s or j in used_t:
                continue
            self.tracks[j].shapes.append(shapes[i])
            used_s.add(i)
            used_t.add(j)
        for i, s in enumerate(shapes):
            if i not in used_s:
                self.tracks.append(Track([s]))

    def nearest(self, p: np.ndarray, min_frames: int = 1) -> Track | None:
        """The track closest to a point (the scan's candidate region), seen in enough frames."""
        ok = [t for t in self.tracks if len(t.shapes) >= min_frames]
        return min(ok, key=lambda t: float(np.linalg.norm(t.centroid - p))) if ok else None
