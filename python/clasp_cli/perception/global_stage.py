"""The global stage (SPEC 5.1 step 1): from one global-camera frame and its detections,
candidate cluster regions p_i in the base frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from ..devices.ports import CameraFrame
from .geometry import backproject, project, towards_centres

BERRY_RADIUS_M = 0.0075  # surface to centre (SPEC 4's berries: 12-18 mm)
REGION_RADIUS_M = 0.06  # berries this close belong to one region (configurable)
# Depths in one box this far apart are different surfaces (a leaf in front of the berry): the
# ZED's depth noise is 18 mm (one sigma) at the 1.2 m the row's far side lies at.
SURFACE_GAP_M = 0.05
MIN_SURFACE_SHARE = 0.2  # of a box's central pixels with depth: less is a speck, not the berry


@dataclass(frozen=True)
class Candidate:
    p_base: np.ndarray  # (3,) region centre
    members: tuple[int, ...]  # indices of the detections it gathers


def reach_window(
    frame: CameraFrame, in_reach: Callable[[np.ndarray], np.ndarray], margin_m: float = REGION_RADIUS_M
) -> tuple[int, int, int, int] | None:
    """The part of a frame worth detecting in: the box (x0, y0, x1, y1, inclusive) round the
    pixels whose depth puts them where `in_reach` says the gripper can reach, grown by
    `margin_m` at their nearest depth (a region centred in reach gathers berries that far
    out); None when no pixel is in reach."""
    intr = frame.intrinsics
    p_cam = backproject(frame.depth_m, intr)
    ok = in_reach(p_cam @ frame.T_base_cam[:3, :3].T + frame.T_base_cam[:3, 3])
    if not ok.any():
        return None
    uv = np.rint(project(p_cam[ok], intr)).astype(int)  # the pixels again
    grow = int(np.ceil(margin_m * max(intr.fx, intr.fy) / float(p_cam[ok, 2].min())))
    h, w = frame.depth_m.shape
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    return max(0, int(u0) - grow), max(0, int(v0) - grow), min(w - 1, int(u1) + grow), min(h - 1, int(v1) + grow)


def berry_depth(z: np.ndarray) -> float:
    """The depth of the berry a box was drawn round, from the depths of the box's central half:
    of the surfaces they fall into (runs of depths without a gap of SURFACE_GAP_M), the farthest
    that holds MIN_SURFACE_SHARE of them. A leaf that hides part of the berry lies in front of
    it, while what lies behind the berry shows only outside its disc, which the central half
    leaves out."""
    z = np.sort(np.asarray(z, float))
    surfaces = np.split(z, np.flatnonzero(np.diff(z) > SURFACE_GAP_M) + 1)
    large = [s for s in surfaces if len(s) >= MIN_SURFACE_SHARE * len(z)]
    return float(np.median(large[-1] if large else z))


def detection_points(frame: CameraFrame, boxes, berry_radius_m: float = BERRY_RADIUS_M) -> tuple[np.ndarray, list[int]]:
    """A base-frame point per box with usable depth (the box centre at the berry's depth in the
    box's central half, moved back by the berry radius), and the indices of the boxes that
    gave one. The central half: a box drawn round a partly hidden berry also holds the leaves
    that hide it, nearer than the berry; its centre is most likely the berry itself. Where
    leaves still cover part of it, the berry is the farthest surface there (berry_depth): the
    median had put candidates 0.1-0.35 m short of their clusters, in front of the bush, on
    rays through a gap in the leaves (21 of the 180 candidates served on dev seeds 206-211)."""
    intr = frame.intrinsics
    pts, used = [], []
    for k, (x0, y0, x1, y1) in enumerate(boxes):
        qx, qy = (x1 - x0) // 4, (y1 - y0) // 4
        patch = frame.depth_m[y0 + qy : y1 - qy + 1, x0 + qx : x1 - qx + 1]
        z = patch[np.isfinite(patch)]
        if z.size == 0:
            continue  # no depth there (an edge hole, out of range): the box gives no point
        depth = berry_depth(z)
        u, v = (x0 + x1) / 2, (y0 + y1) / 2  # the box centre (inclusive pixel bounds)
        p_cam = np.array([(u - intr.cx) * depth / intr.fx, (v - intr.cy) * depth / intr.fy, depth])
        p_cam = towards_centres(p_cam[None], berry_radius_m)[0]
        pts.append(frame.T_base_cam[:3, :3] @ p_cam + frame.T_base_cam[:3, 3])
        used.append(k)
    return (np.array(pts) if pts else np.zeros((0, 3))), used


def candidate_regions(points: np.ndarray, radius_m: float = REGION_RADIUS_M, min_points: int = 1) -> list[Candidate]:
    """Connected groups of points closer than `radius_m` (single linkage), as regions."""
    p = np.asarray(points, float)
    if len(p) == 0:
        return []
    parent = list(range(len(p)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in cKDTree(p).query_pairs(radius_m):
        parent[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(p)):
        groups.setdefault(root(i), []).append(i)
    return [Candidate(p[idx].mean(axis=0), tuple(idx)) for idx in groups.values() if len(idx) >= min_points]


def global_candidates(frame: CameraFrame, detections, radius_m: float = REGION_RADIUS_M) -> list[Candidate]:
    """Candidate regions from the mature detections of a global frame (members index detections)."""
    mature = [k for k, d in enumerate(detections) if d.cls == 1]
    pts, used = detection_points(frame, [detections[k].box for k in mature])
    regions = candidate_regions(pts, radius_m)
    return [Candidate(c.p_base, tuple(mature[used[m]] for m in c.members)) for c in regions]


def candidate_recall(candidates: list[Candidate], clusters_visible: list[np.ndarray], match_m: float = 0.08) -> float:
    """Share of the clusters the global camera sees that some candidate lies within match_m of."""
    if not clusters_visible:
        return 1.0
    if not candidates:
        return 0.0
    c = np.array([k.p_base for k in candidates])
    return float(np.mean([np.min(np.linalg.norm(c - g, axis=1)) <= match_m for g in clusters_visible]))
