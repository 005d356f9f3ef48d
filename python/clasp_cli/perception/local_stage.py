"""The local stage (SPEC 5.1 steps 4-5): eye-in-hand detections through the aligned depth
into per-cluster clouds of berry centres, then each cluster's centroid, axis, L and W in the
base frame, from one frame's cloud or from the union of several frames' (views')."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..devices.ports import CameraFrame
from .geometry import ClusterShape, cluster_shape, knn_inliers, stem_line, towards_centres
from .global_stage import candidate_regions

CLUSTER_GAP_M = 0.03  # berry centres closer than this (about two diameters) belong to one cluster
# Berries hang on short pedicels around the stem, their centres on rings about 0.55 diameters
# from it; the boxes' diameters come out 12.5% small (occluded edges: median over 72 clusters
# of seeds 1-4, shipped detector), so the rings' radius is 0.63 box diameters.
RING_RADIUS_DIAMETERS = 0.63
# A line in space has four degrees of freedom: fewer centres than this fit it exactly or not
# at all, and the cluster keeps its PCA axis.
STEM_FIT_MIN_CENTRES = 5
# Without a stem fit: visible berries hang about this many diameters in front of the
# cluster's centre. 0.55 left the centroid 2.8 mm beyond the truth along the line of sight
# (median over 33 clusters of seeds 1-4, shipped detector); 0.40 takes that bias out.
NEAR_SIDE_FACTOR = 0.40
# The belief that clusters hang, against the cloud's second principal variance (cluster_shape):
# on oracle clouds of seeds 1-3 (211) the median axis error falls from 14.9 to 12.5 deg and the
# p90 from 68 to 44 deg; the clouds whose own axis was worse than hanging straight down were
# the roundish ones (leading / second variance under 3). The stem fit starts from this axis.
HANGING_PRIOR = 2.0
# A cloud about as long as it is wide has no axis of its own (a few berries, seen by several
# views: the stem fit's line through them is one of many): it is taken to hang straight down,
# as clusters do within 25 +/- 15 deg. On dev seeds 200-214 (`clasp perceive --stops 3`, 117
# clusters, shipped detector) the 17 estimates with L < 1.1 W had a median axis error of 57 deg
# (p75 66), hanging 25 (p75 42); all clusters' p90 fell from 49 to 28 deg, the median stayed 5.9.
# Ratios of 1.2 and 1.3 gave p90 33.
ROUND_RATIO = 1.1
DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class LocalCluster:
    shape: ClusterShape  # in the base frame
    detections: tuple[int, ...]  # the detections it was made of
    centres: np.ndarray  # (N, 3) the berry centres it was made of, base frame
    camera: np.ndarray  # (3,) where the camera was, base frame
    diameter_m: float  # the berries' mean diameter, from their boxes


def berry_centres(frame: CameraFrame, boxes) -> tuple[np.ndarray, list[int], list[float]]:
    """One centre per box (camera frame): the box's central-half depth pixels, each moved back
    along its ray by the berry radius estimated from the box size, then their median; with the
    boxes that gave one and the diameters estimated."""
    intr = frame.intrinsics
    centres, used, diameters = [], [], []
    for k, (x0, y0, x1, y1) in enumerate(boxes):
        qx, qy = (x1 - x0) // 4, (y1 - y0) // 4
        vs, us = np.mgrid[y0 + qy : y1 - qy + 1, x0 + qx : x1 - qx + 1]
        z = frame.depth_m[vs, us]
        ok = np.isfinite(z)
        if not ok.any():
            continue
        z, us, vs = z[ok], us[ok], vs[ok]
        pts = np.column_stack([(us - intr.cx) * z / intr.fx, (vs - intr.cy) * z / intr.fy, z])
        radius = (x1 - x0 + 1) * float(np.median(z)) / (2 * intr.fx)
        centres.append(np.median(towards_centres(pts, radius), axis=0))
        used.append(k)
        diameters.append(2 * radius)
    return (np.array(centres) if centres else np.zeros((0, 3))), used, diameters


def shape_from_views(centres: np.ndarray, cameras: np.ndarray, diameter_m: float) -> ClusterShape:
    """A cluster's shape from berry centres (base frame) seen from the camera positions
    `cameras` (one row per centre)."""
    shape = cluster_shape(centres, hanging_prior=HANGING_PRIOR)
    # The cameras see the near side: the stem, and the cluster's centre, lie behind it.
    rays = shape.centroid - cameras
    ray = np.mean(rays / np.linalg.norm(rays, axis=1, keepdims=True), axis=0)
    ray /= np.linalg.norm(ray)
    near_side = shape.centroid + NEAR_SIDE_FACTOR * diameter_m * ray
    if len(centres) >= STEM_FIT_MIN_CENTRES:
        # Over 72 clusters of seeds 1-4 (shipped detector) the stem fit takes the median axis
        # error from 11.3 to 6.1 deg (p90 29 to 22); on seeds 5-6 (35), 12.9 to 7.1.
        radius = RING_RADIUS_DIAMETERS * diameter_m
        axis, on_stem = stem_line(centres, radius, shape.axis, shape.centroid + radius * ray)
        axis = axis if axis[2] <= 0 else -axis  # pointing down, as cluster_shape's
    else:
        axis, on_stem = shape.axis, near_side
    found = _along(centres, axis, on_stem, diameter_m, shape.points)
    if found.length_m < ROUND_RATIO * found.width_m:
        return _along(centres, DOWN, near_side, diameter_m, shape.points)
    return found


def _along(centres: np.ndarray, axis: np.ndarray, on_stem: np.ndarray, diameter_m: float, points: int) -> ClusterShape:
    """The cluster's shape about a stem along `axis` through `on_stem`."""
    # Along the stem the centre is the middle of the seen extent, not the seen berries' mean:
    # rings are evenly spaced down the stem, and one seen in full pulls the mean where one
    # seen by a single berry does not (median centroid error 5.0 to 3.9 mm on seeds 1-4,
    # 5.6 to 4.1 on seeds 5-6, with the stem fit).
    along = centres @ axis
    centroid = on_stem + ((along.min() + along.max()) / 2 - on_stem @ axis) * axis
    # PCA spans berry centres; the cluster's extent reaches a radius beyond them on each
    # side. Across the axis only the near side is seen, so the width is taken from the
    # berries' distance to the axis: berries sit on rings about the stem; the upper quartile
    # of the distances is the outer rings' radius (the largest is inflated by depth noise,
    # the median pulled in by the front berries, whose centres come out nearer the axis than
    # they are).
    rel = centres - centroid
    radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    width = 2 * float(np.percentile(radial, 75)) + diameter_m
    return ClusterShape(centroid, axis, float(np.ptp(along)) + diameter_m, width, points)


def fused_shape(seen: list[LocalCluster]) -> ClusterShape:
    """One cluster's shape from the union of the clouds it was seen as (frames, views)."""
    centres = np.vstack([c.centres for c in seen])
    cameras = np.vstack([np.broadcast_to(c.camera, c.centres.shape) for c in seen])
    diameter = float(np.average([c.diameter_m for c in seen], weights=[len(c.centres) for c in seen]))
    return shape_from_views(centres, cameras, diameter)


def local_clusters(
    frame: CameraFrame, detections, gap_m: float = CLUSTER_GAP_M, min_berries: int = 3
) -> list[LocalCluster]:
    """Clusters seen in one eye-in-hand frame, in the base frame."""
    centres, used, diameters = berry_centres(frame, [d.box for d in detections])
    if len(centres) == 0:
        return []
    R, t = frame.T_base_cam[:3, :3], frame.T_base_cam[:3, 3]
    base = centres @ R.T + t
    out = []
    for group in candidate_regions(base, gap_m, min_points=min_berries):
        pts = base[list(group.members)]
        keep = knn_inliers(pts, k=min(4, len(pts) - 1))
        if keep.sum() < min_berries:
            continue
        d_mean = float(np.mean([diameters[m] for m in group.members]))
        shape = shape_from_views(pts[keep], np.broadcast_to(t, pts[keep].shape), d_mean)
        out.append(
            LocalCluster(
                shape, tuple(used[m] for m, kept in zip(group.members, keep) if kept), pts[keep], t.copy(), d_mean
            )
        )
    return out
