"""The perception steps of the harvest (SPEC 5.1) on the camera ports: the global scan's
candidate regions, and the local scan's tracked clusters at a scan pose."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..devices.ports import Camera, CameraFrame
from ..perception.detections import CLASSES
from ..perception.geometry import ClusterShape
from ..perception.global_stage import Candidate, global_candidates, reach_window
from ..perception.local_stage import LocalCluster, local_clusters
from ..perception.tracking import ClusterTracker, Track
from ..planning.reach import HarvestReach
from ..planning.scan import RELAXED_M
from ..robot.targets import natural_roll, scan_target

LOCAL_FRAMES = 3  # frames per look at most: "several consecutive frames" (SPEC 5.1 step 3)
MATCH_REGION_M = 0.10  # a tracked cluster this close to the candidate region is the one scanned
# The wrist search (SPEC 5.1 step 3): (pitch, yaw) offsets from the scan approach, up to 40 deg.
WRIST_SEARCH_DEG = ((20, 0), (-20, 0), (0, 20), (0, -20), (40, 0), (-40, 0), (0, 40), (0, -40))
# Side looks (beyond SPEC 5.1): one look sees the near third of a cluster (a median 5 of 16
# berries), whose mean scatters along the axis by about 7 mm. Looks from yaw offsets about the
# cluster, at the scan's standoff, see other berries; their frames join the scan's tracks. One
# frame each: a second frame from the same pose adds depth noise averaging, not berries, and a
# frame costs about 0.65 s of wall time in the simulator (two renders and the detector).
SIDE_LOOK_YAW_DEG = (25.0, -25.0)
SIDE_LOOK_FRAMES = 1


@dataclass
class GlobalScan:
    frame: CameraFrame
    detections: list
    candidates: list[Candidate]
    window: tuple[int, int, int, int] | None  # the part of the frame detected in (None: all, or none in reach)


def global_scan(camera: Camera, detector, reach: HarvestReach | None = None) -> GlobalScan:
    """One global frame's candidate regions; given `reach`, from the part of the frame the
    gripper can reach alone (a region beyond it would be rejected by plan_scans anyway)."""
    frame = camera.grab()
    window = reach_window(frame, reach.contains) if reach is not None else None
    if reach is not None and window is None:
        return GlobalScan(frame, [], [], None)
    detections = detector.detect(frame, window)
    return GlobalScan(frame, detections, global_candidates(frame, detections), window)


def mature_in_view(camera: Camera, detector) -> int:
    """One eye-in-hand frame's count of mature berries (SPEC 5.4's vision check on the robot:
    the gripper has opened, the cluster hangs in front of the camera)."""
    return sum(CLASSES[d.cls] == "mature" for d in detector.detect(camera.grab()))


@dataclass
class LocalLook:
    frames: list[CameraFrame]
    detections: list[list]
    clusters: list[list[LocalCluster]]  # per frame
    tracker: ClusterTracker
    offset_deg: tuple[float, float] = (0.0, 0.0)  # (pitch, yaw) of the wrist from the scan approach

    def track_near(self, p_region: np.ndarray) -> Track | None:
        track = self.tracker.nearest(p_region)
        if track is None or np.linalg.norm(track.centroid - p_region) > MATCH_REGION_M:
            return None
        return track

    def cluster_near(self, p_region: np.ndarray) -> ClusterShape | None:
        track = self.track_near(p_region)
        return track.estimate() if track is not None else None


def local_look(
    camera: Camera, detector, p_region: np.ndarray | None = None, frames: int = LOCAL_FRAMES, offset_deg=(0.0, 0.0)
) -> LocalLook:
    """Eye-in-hand frames through the detector into tracked clusters (base frame): `frames`
    of them, or, given `p_region`, until a cluster near it is seen (at most `frames`)."""
    look = LocalLook([], [], [], ClusterTracker(), tuple(offset_deg))
    for _ in range(frames):
        look_again(look, camera, detector, 1)
        if p_region is not None and look.track_near(p_region) is not None:
            break
    return look


def look_again(look: LocalLook, camera: Camera, detector, frames: int = 1) -> None:
    """More frames into the same look and its tracks (from wherever the camera is now)."""
    for _ in range(frames):
        frame = camera.grab()
        dets = detector.detect(frame)
        found = local_clusters(frame, dets)
        look.frames.append(frame)
        look.detections.append(dets)
        look.clusters.append(found)
        look.tracker.update(found)


def wrist_search(
    robot,
    move_to: Callable[[np.ndarray], object],
    q_now: Callable[[], np.ndarray],
    camera: Camera,
    detector,
    p_region: np.ndarray,
) -> tuple[ClusterShape | None, LocalLook | None]:
    """SPEC 5.1 step 3: step the wrist through pitch and yaw offsets from the scan approach, up
    to 40 deg, looking again at each, until a cluster near the region is in view."""
    roll = natural_roll(robot)
    for pitch, yaw in WRIST_SEARCH_DEG:
        target = scan_target(p_region, roll_rad=roll, yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=q_now(), mode="pose")
        if res.position_error_m > RELAXED_M:
            continue
        move_to(np.array(res.q))
        look = local_look(camera, detector, p_region, offset_deg=(pitch, yaw))
        shape = look.cluster_near(p_region)
        if shape is not None:
            return shape, look
    return None, None


def side_looks(
    robot,
    move_to: Callable[[np.ndarray], object],
    q_now: Callable[[], np.ndarray],
    camera: Camera,
    detector,
    look: LocalLook,
    shape: ClusterShape,
    yaws_deg=SIDE_LOOK_YAW_DEG,
    clear: Callable[[np.ndarray], bool] = lambda q: True,
) -> tuple[ClusterShape, int]:
    """Look at the cluster estimated as `shape` again from yaw offsets about it (beside the
    look's own), into the look's tracks; the fused estimate and how many side looks were
    taken (a pose the arm cannot take within RELAXED_M is left out, and one the move to which
    is not `clear`). The camera orbits the cluster at the scan's standoff, near the space the
    scan pose was planned in: `move_to` may be a short straight move rather than SPEC 5.3's
    staged one."""
    pitch, yaw0 = look.offset_deg
    roll = natural_roll(robot)
    taken = 0
    for yaw in yaws_deg:
        target = scan_target(shape.centroid, roll_rad=roll, yaw_rad=np.radians(yaw0 + yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=q_now(), mode="pose")
        if res.position_error_m > RELAXED_M or not clear(np.array(res.q)):
            continue
        move_to(np.array(res.q))
        look_again(look, camera, detector, SIDE_LOOK_FRAMES)
        taken += 1
    fused = look.cluster_near(shape.centroid) if taken else None
    return (fused or shape), taken
