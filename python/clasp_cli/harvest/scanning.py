"""The perception steps of the harvest (SPEC 5.1) on the camera ports: the global scan's
candidate regions, and the local scan's tracked clusters at a scan pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..devices.ports import Camera, CameraFrame
from ..perception.geometry import ClusterShape
from ..perception.global_stage import Candidate, global_candidates
from ..perception.local_stage import local_clusters
from ..perception.tracking import ClusterTracker

LOCAL_FRAMES = 3          # frames per look; "several consecutive frames" (SPEC 5.1 step 3)
MATCH_REGION_M = 0.10     # a tracked cluster this close to the candidate region is the one scanned
# The wrist search (SPEC 5.1 step 3): (pitch, yaw) offsets from the scan approach, up to 40 deg.
WRIST_SEARCH_DEG = ((20, 0), (-20, 0), (0, 20), (0, -20), (40, 0), (-40, 0), (0, 40), (0, -40))


@dataclass
class GlobalScan:
    frame: CameraFrame
    detections: list
    candidates: list[Candidate]


def global_scan(camera: Camera, detector) -> GlobalScan:
    frame = camera.grab()
    detections = detector.detect(frame)
    return GlobalScan(frame, detections, global_candidates(frame, detections))


@dataclass
class LocalLook:
    frames: list[CameraFrame]
    detections: list[list]
    tracker: ClusterTracker

    def cluster_near(self, p_region: np.ndarray) -> ClusterShape | None:
        track = self.tracker.nearest(p_region, min_frames=2 if len(self.frames) > 1 else 1)
        if track is None or np.linalg.norm(track.centroid - p_region) > MATCH_REGION_M:
            return None
        return track.estimate()


def local_look(camera: Camera, detector, frames: int = LOCAL_FRAMES, tracker: ClusterTracker | None = None) -> LocalLook:
    """Several eye-in-hand frames through the detector into tracked clusters (base frame)."""
    tracker = tracker or ClusterTracker()
    look = LocalLook([], [], tracker)
    for _ in range(frames):
        frame = camera.grab()
        dets = [d for d in detector.detect(frame)]
        look.frames.append(frame)
        look.detections.append(dets)
        tracker.update([c.shape for c in local_clusters(frame, dets)])
    return look
