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
SIGHT_TOL_DEG = 2.0  # how near the global camera's line of sight a look along it must come
# Where the move to a scan pose would brush a detected berry of another cluster (the aware
# planner), the scan approaches tried instead: the wrist search's first ring, 20 deg off.
CLEAR_SCAN_OFFSETS_DEG = WRIST_SEARCH_DEG[:4]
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


def clear_scan_pose(
    robot, p_region: np.ndarray, q_planned: np.ndarray, berries_met: Callable[[np.ndarray], int]
) -> tuple[np.ndarray, tuple[float, float], int]:
    """The scan pose to take for a region: the planned one, or where the move there would
    brush detected berries of other clusters (`berries_met(q)`: how many the move to q
    brushes), the pose at the first of CLEAR_SCAN_OFFSETS_DEG that the arm takes (within
    RELAXED_M) and that brushes fewer, none if one does. Its (pitch, yaw) offset from the scan
    approach, and the berries its move brushes."""
    best = (berries_met(q_planned), np.asarray(q_planned, float), (0.0, 0.0))
    roll = natural_roll(robot)
    for pitch, yaw in CLEAR_SCAN_OFFSETS_DEG:
        if best[0] == 0:
            break
        target = scan_target(p_region, roll_rad=roll, yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=q_planned, mode="pose")
        if res.position_error_m > RELAXED_M:
            continue
        met = berries_met(np.array(res.q))
        if met < best[0]:
            best = (met, np.array(res.q), (float(pitch), float(yaw)))
    return best[1], best[2], best[0]


def sight_offset_deg(robot, p_region: np.ndarray, seen_from: np.ndarray, T_tool_cam: np.ndarray):
    """The (pitch, yaw) offset from the scan approach at which the eye-in-hand camera looks at
    the region along the line it was seen on from `seen_from` (the global camera): the one
    line known to pass the leaves. None where that takes more than the wrist search's 40 deg."""
    from scipy.optimize import least_squares

    sight = np.asarray(p_region, float) - np.asarray(seen_from, float)
    sight /= np.linalg.norm(sight)
    roll, limit = natural_roll(robot), np.radians(max(max(map(abs, o)) for o in WRIST_SEARCH_DEG))

    def camera_axis(x):
        return (scan_target(p_region, roll_rad=roll, pitch_rad=x[0], yaw_rad=x[1]) @ T_tool_cam)[:3, 2]

    fit = least_squares(lambda x: camera_axis(x) - sight, [0.0, 0.0], bounds=([-limit] * 2, [limit] * 2))
    if np.degrees(np.arccos(np.clip(camera_axis(fit.x) @ sight, -1, 1))) > SIGHT_TOL_DEG:
        return None
    return float(np.degrees(fit.x[0])), float(np.degrees(fit.x[1]))


def wrist_search(
    robot,
    move_to: Callable[[np.ndarray], object],
    q_now: Callable[[], np.ndarray],
    camera: Camera,
    detector,
    p_region: np.ndarray,
    clear: Callable[[np.ndarray], bool] = lambda q: True,
    sight_deg: tuple[float, float] | None = None,
) -> tuple[ClusterShape | None, LocalLook | None]:
    """SPEC 5.1 step 3: step the wrist through pitch and yaw offsets from the scan approach, up
    to 40 deg, looking again at each, until a cluster near the region is in view: first the
    offset `sight_deg` (sight_offset_deg: along the global camera's line of sight), then SPEC
    5.1's. The poses the move to which is not `clear` (judged from the scan pose) come after
    the others, each group in that order: a cluster the search must find is worth a brush,
    but not before the poses that brush nothing have been looked from."""
    roll = natural_roll(robot)
    q_scan, poses = q_now(), []
    for pitch, yaw in ([sight_deg] if sight_deg is not None else []) + list(WRIST_SEARCH_DEG):
        target = scan_target(p_region, roll_rad=roll, yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=q_scan, mode="pose")
        if res.position_error_m <= RELAXED_M:
            poses.append(((pitch, yaw), np.array(res.q)))
    poses.sort(key=lambda pose: not clear(pose[1]))
    for offset, q in poses:
        move_to(q)
        look = local_look(camera, detector, p_region, offset_deg=offset)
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
