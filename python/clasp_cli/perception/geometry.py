"""Cluster geometry from depth (SPEC 5.1 steps 4-5): pixels to 3-D points, a local
k-nearest-neighbour outlier filter, and PCA for the cluster's axis, centroid, length, width.

numpy/scipy rather than Open3D here: a cloud is a few hundred points, and scipy's cKDTree
and an SVD do it in well under a millisecond with no extra dependency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from ..devices.ports import Intrinsics
from ..errors import InputError


def backproject(depth_m: np.ndarray, intr: Intrinsics, mask: np.ndarray | None = None) -> np.ndarray:
    """Camera-frame points (OpenCV: x right, y down, z forward) of the pixels with valid depth
    (inside `mask` when given), (N, 3)."""
    depth = np.asarray(depth_m, dtype=float)
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= np.asarray(mask, bool)
    v, u = np.nonzero(valid)
    z = depth[v, u]
    return np.column_stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z])


def project(points_cam: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Pixel coordinates (u, v) of camera-frame points (OpenCV's: pixel k's centre at k)."""
    p = np.asarray(points_cam, float)
    return np.column_stack([intr.fx * p[:, 0] / p[:, 2] + intr.cx, intr.fy * p[:, 1] / p[:, 2] + intr.cy])


def towards_centres(points_cam: np.ndarray, berry_radius_m: float) -> np.ndarray:
    """Visible surface points sit about a radius in front of their berry's centre: push them
    back along the viewing ray."""
    p = np.asarray(points_cam, float)
    rays = p / np.linalg.norm(p, axis=1, keepdims=True)
    return p + berry_radius_m * rays


def knn_inliers(points: np.ndarray, k: int = 8, spread: float = 3.0) -> np.ndarray:
    """Statistical outlier removal: keep points whose mean distance to their k nearest
    neighbours is within `spread` robust standard deviations (1.4826 MAD) of the median. The
    median and MAD, unlike the mean and sd, are not dragged by the outliers themselves."""
    p = np.asarray(points, float)
    if len(p) <= k:
        return np.ones(len(p), bool)
    d, _ = cKDTree(p).query(p, k=k + 1)
    mean = d[:, 1:].mean(axis=1)
    med = np.median(mean)
    mad = 1.4826 * np.median(np.abs(mean - med))
    return mean <= med + spread * max(mad, 1e-12)


@dataclass(frozen=True)
class ClusterShape:
    centroid: np.ndarray  # (3,)
    axis: np.ndarray  # (3,) unit, the leading principal direction (sign: see cluster_shape)
    length_m: float  # extent along the axis
    width_m: float  # largest extent across it
    points: int


def cluster_shape(points: np.ndarray, down=(0.0, 0.0, -1.0), hanging_prior: float = 0.0) -> ClusterShape:
    """PCA of a cluster cloud. Axes are unoriented (s ~ -s); the sign returned points along
    `down` (clusters hang), so that repeated estimates agree.

    `hanging_prior` > 0 adds the belief that clusters hang along `down` to the cloud's
    covariance, weighed as that many times its second principal variance: a clearly elongated
    cloud keeps its own axis, a roundish one (a few berries, a short cluster), whose leading
    direction is noise, leans to hanging."""
    p = np.asarray(points, float)
    if len(p) < 3 or not np.all(np.isfinite(p)):
        raise InputError(f"a cluster needs at least 3 finite points, got {len(p)}")
    c = p.mean(axis=0)
    scatter = (p - c).T @ (p - c)
    w, v = np.linalg.eigh(scatter)  # ascending: v[:, 2] leads
    if hanging_prior > 0:
        d = np.asarray(down, float) / np.linalg.norm(down)
        w, v = np.linalg.eigh(scatter + hanging_prior * w[1] * np.outer(d, d))
    axis = v[:, 2] if np.dot(v[:, 2], down) >= 0 else -v[:, 2]
    along = (p - c) @ axis
    across = p - c - np.outer(along, axis)
    width = max(np.ptp(across @ v[:, 1]), np.ptp(across @ v[:, 0]))
    return ClusterShape(c, axis, float(np.ptp(along)), float(width), len(p))


def stem_line(
    points: np.ndarray, ring_radius_m: float, axis0: np.ndarray, point0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The stem a cluster's berries hang around: the line (unit axis, a point on it) whose
    distance to every berry centre is nearest `ring_radius_m`, by least squares from the
    guess (axis0, point0). A one-sided view (the near half of the rings) fixes such a line
    where PCA cannot: PCA needs the berries' spread along the stem to dominate, a ring of a
    known radius needs three berries on it. The fit is local, moving the line across axis0
    only (its four degrees of freedom): a few berries also fit rings about other lines, and
    the guess is what chooses among them."""
    p = np.asarray(points, float)
    s0 = np.asarray(axis0, float) / np.linalg.norm(axis0)
    u, v = np.linalg.svd(s0[None, :])[2][1:]  # the plane across axis0

    def line(x):
        s = s0 + x[0] * u + x[1] * v
        return s / np.linalg.norm(s), point0 + x[2] * u + x[3] * v

    def residuals(x):
        s, c = line(x)
        rel = p - c
        return np.linalg.norm(rel - np.outer(rel @ s, s), axis=1) - ring_radius_m

    return line(least_squares(residuals, np.zeros(4)).x)


def axis_error_rad(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two unoriented axes, in [0, pi/2]."""
    cos = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.arccos(min(1.0, cos)))
