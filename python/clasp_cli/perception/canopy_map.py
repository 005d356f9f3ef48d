"""The canopy as the robot has seen it: free, occupied and unknown space in the base frame,
fused from the depth of the views the robot already takes (the global frame, each look), with
the detected berries' points kept apart from the rest.

Open3D's UniformTSDFVolume holds a truncated signed distance and a weight per voxel of a cube
over the bush. Each frame's depth is integrated along its rays: a voxel a ray passed through
is free (distance positive), one within `trunc` behind a surface is occupied, and one no ray
reached, or only more than `trunc` behind a surface, stays unknown. A voxel holding a surface
counts as occupied too (SURFACE_TSDF). Pixels inside a detected
berry's box are left out of the volume and give that berry's point instead: the berries are
not canopy (the voxels whose centres those pixels see stay as other rays leave them, often
unknown), and a planner takes them as obstacles apart (obstacles_at)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..devices.ports import CameraFrame

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
BERRY = 3  # obstacles_at: near a detected berry (a planner weighs it apart: a brushed berry falls)
VOXEL_M = 0.02  # a cane is 14-24 mm across, a berry 12-18 mm, a leaf 60 mm long
TRUNC_VOXELS = 2.0  # the occupied band behind a surface, in voxels (Open3D's usual 2-3)
MAX_DEPTH_M = 3.0  # depth beyond this is the next row or the sky, not this bush
BERRY_REACH_VOXELS = 1.0  # a swept point this near a detected berry's point would brush it
# a voxel is occupied from the surface half a voxel in front of its centre on (the voxel that
# holds a leaf's surface, not only those behind it), in the volume's tsdf units (of trunc)
SURFACE_TSDF = 0.5 / TRUNC_VOXELS


@dataclass(frozen=True)
class MapBox:
    """The cube the map covers: its low corner (base frame) and its edge."""

    origin: np.ndarray
    edge_m: float

    @classmethod
    def around(cls, low: np.ndarray, high: np.ndarray) -> MapBox:
        low, high = np.asarray(low, float), np.asarray(high, float)
        edge = float(np.max(high - low))
        return cls(low - (edge - (high - low)) / 2, edge)


ROW_MARGIN_M = (0.25, 0.1, 0.3, 0.35)  # before the row's face, beside it, below and above its clusters


def row_box(canopy) -> MapBox:
    """The cube over the row in front of the robot, from the site's description of it
    (`canopy`: its face, depth, width and the heights its clusters hang at)."""
    front, side, below, above = ROW_MARGIN_M
    low = np.array([canopy.front_x_m - front, -canopy.width_m / 2 - side, canopy.cluster_z_m[0] - below])
    high = np.array(
        [canopy.front_x_m + canopy.depth_m + side, canopy.width_m / 2 + side, canopy.cluster_z_m[1] + above]
    )
    return MapBox.around(low, high)


@functools.cache
def open3d():
    """Open3D, imported on first use: about 1 s (several on a loaded machine), which no command
    that makes no map should pay. A harvest calls this before its first stop opens: the import
    holds the main thread, and a signal during it breaks the import instead of stopping safely."""
    import open3d as o3d

    return o3d


@dataclass
class CanopyMap:
    box: MapBox
    voxel_m: float = VOXEL_M
    berry_points: list = field(default_factory=list)  # base-frame points of detected berries
    looks: int = 0

    def __post_init__(self):
        o3d = open3d()
        self.n = int(np.ceil(self.box.edge_m / self.voxel_m))
        self._volume = o3d.pipelines.integration.UniformTSDFVolume(
            self.n * self.voxel_m,
            self.n,
            TRUNC_VOXELS * self.voxel_m,
            o3d.pipelines.integration.TSDFVolumeColorType.NoColor,
            self.box.origin.reshape(3, 1),
        )
        self._states: np.ndarray | None = None

    def integrate(self, frame: CameraFrame, berry_boxes=()) -> None:
        """One frame's depth into the map; the pixels of `berry_boxes` (x0, y0, x1, y1,
        inclusive) give berry points instead."""
        depth = np.nan_to_num(np.asarray(frame.depth_m, np.float32), nan=0.0)
        depth[(depth < 0) | (depth > MAX_DEPTH_M)] = 0.0
        k = frame.intrinsics
        for x0, y0, x1, y1 in berry_boxes:
            patch = depth[y0 : y1 + 1, x0 : x1 + 1]
            seen = patch[patch > 0]
            if seen.size:
                z = float(np.median(seen))
                u, v = (x0 + x1) / 2, (y0 + y1) / 2
                p_cam = np.array([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z, 1.0])
                self.berry_points.append((frame.T_base_cam @ p_cam)[:3])
            patch[:] = 0.0
        o3d = open3d()
        h, w = depth.shape
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.zeros((h, w, 3), np.uint8)),
            o3d.geometry.Image(depth),
            depth_scale=1.0,
            depth_trunc=MAX_DEPTH_M,
            convert_rgb_to_intensity=False,
        )
        intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, k.fx, k.fy, k.cx, k.cy)
        self._volume.integrate(rgbd, intrinsic, np.linalg.inv(frame.T_base_cam))
        self._states = None
        self.looks += 1

    def states(self) -> np.ndarray:
        """(n, n, n) UNKNOWN, FREE or OCCUPIED, indexed [ix, iy, iz] from the box's origin."""
        if self._states is None:
            tw = np.asarray(self._volume.extract_volume_tsdf())  # z fastest, then y, then x
            tsdf, weight = tw[:, 0], tw[:, 1]
            s = np.full(tsdf.shape, UNKNOWN, np.uint8)
            s[weight > 0] = FREE
            s[(weight > 0) & (tsdf <= SURFACE_TSDF)] = OCCUPIED
            self._states = s.reshape(self.n, self.n, self.n)
        return self._states

    def index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Voxel indices (k, 3) of points and whether each lies inside the map."""
        ijk = np.floor((np.asarray(points, float).reshape(-1, 3) - self.box.origin) / self.voxel_m).astype(int)
        inside = np.all((ijk >= 0) & (ijk < self.n), axis=1)
        return ijk, inside

    def state_at(self, points: np.ndarray) -> np.ndarray:
        """The state of the voxel at each point (UNKNOWN outside the map)."""
        ijk, inside = self.index(points)
        out = np.full(len(ijk), UNKNOWN, np.uint8)
        s = self.states()
        out[inside] = s[ijk[inside, 0], ijk[inside, 1], ijk[inside, 2]]
        return out

    def obstacles_at(self, points: np.ndarray, spared=None) -> np.ndarray:
        """state_at, with the voxels of the detected berries (and their neighbours: a berry is
        most of a voxel across, its cluster more) BERRY: for a planner, a neighbouring cluster
        is something to go round, since a brushed berry falls. `spared(points)` marks berries
        that are no obstacle (the served cluster's own)."""
        out = self.state_at(points)
        out[self.berry_met(points, spared) >= 0] = BERRY
        return out

    def berry_met(self, points: np.ndarray, spared=None) -> np.ndarray:
        """Per point, the index (into berry_points) of a detected berry it would brush (within
        BERRY_REACH_VOXELS), or -1; the berries `spared(points)` marks are left out."""
        points = np.asarray(points, float).reshape(-1, 3)
        out = np.full(len(points), -1)
        berries = np.asarray(self.berry_points).reshape(-1, 3)
        keep = np.flatnonzero(~spared(berries)) if spared is not None and len(berries) else np.arange(len(berries))
        if len(keep) and len(points):
            from scipy.spatial import cKDTree

            near, k = cKDTree(berries[keep]).query(points)
            hit = near <= BERRY_REACH_VOXELS * self.voxel_m
            out[hit] = keep[k[hit]]
        return out

    def centres(self, ijk: np.ndarray) -> np.ndarray:
        return self.box.origin + (np.asarray(ijk) + 0.5) * self.voxel_m
