"""The perception steps of the harvest (SPEC 5.1) on the camera ports: the global scan's
candidate regions, and the local scan's tracked clusters at a scan pose."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..devices.ports import Camera, CameraFrame
from ..perception.detections import CLASSES
from ..perception.geometry import ClusterShape
from ..perception.global_stage import Candidate, global_candidates
from ..perception.local_stage import LocalCluster, local_clusters
from ..perception.tracking import ClusterTracker
from ..planning.scan import RELAXED_M
from ..robot.targets import natural_roll, scan_target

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


def mature_in_view(camera: Camera, detector) -> int:
    """One eye-in-hand frame's count of mature berries (SPEC 5.4's vision check on the robot:
    the gripper has opened, the cluster hangs in front of the camera)."""
    return sum(CLASSES[d.cls] == "mature" for d in detector.detect(camera.grab()))


@dataclass
class LocalLook:
    frames: list[CameraFrame]
    detections: list[list]
    clusters: list[list[LocalCluster]]   # per frame
    tracker: ClusterTracker

    def cluster_near(self, p_region: np.ndarray) -> ClusterShape | None:
        track = self.tracker.nearest(p_region, min_frames=2 if len(self.frames) > 1 else 1)
        if track is None or np.linalg.norm(track.centroid - p_region) > MATCH_REGION_M:
            return None
        return track.estimate()


def local_look(camera: Camera, detector, frames: int = LOCAL_FRAMES, tracker: ClusterTracker | None = None) -> LocalLook:
    """Several eye-in-hand frames through the detector into tracked clusters (base frame)."""
    tracker = tracker or ClusterTracker()
    look = LocalLook([], [], [], tracker)
    for _ in range(frames):
        frame = camera.grab()
        dets = detector.detect(frame)
        found = local_clusters(frame, dets)
        look.frames.append(frame)
        look.detections.append(dets)
        look.clusters.append(found)
        tracker.update([c.shape for c in found])
    return look


def wrist_search(robot, move_to: Callable[[np.ndarray], object], q_now: Callable[[], np.ndarray], camera: Camera,
                 detector, p_region: np.ndarray) -> tuple[ClusterShape | None, LocalLook | None]:
    """SPEC 5.1 step 3: step the wrist through pitch and yaw offsets from the scan approach, up
    to 40 deg, looking again at each, until a cluster near the region is in view."""
    roll = natural_roll(robot)
    for pitch, yaw in WRIST_SEARCH_DEG:
        target = scan_target(p_region, roll_rad=roll, yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=q_now(), mode="pose")
        if res.position_error_m > RELAXED_M:
            continue
        move_to(np.array(res.q))
        look = local_look(camera, detector)
        shape = look.cluster_near(p_region)
        if shape is not None:
            return shape, look
    return None, None
