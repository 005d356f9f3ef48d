"""How much of the canopy a motion would sweep through, on the robot's map of it
(perception/canopy_map.py): the collision-aware planner's measure.

The arm's body, sampled at the map's voxel size (ArmBody):
- the gripper (fingers, palm and the open jaws between them);
- the forearm, the extension's beam from where it leaves the elevation joint to the wrist;
- the wrist, from its last joint to the palm's back (the link a transit swings widest);
- the eye-in-hand camera.
Two motions are measured on it:
- SPEC 5.3's straight insertion (SweptClearance): the gripper swept along z_T from
  `standoff_m` back to the harvest pose; the beam slides along itself, so what it sweeps is
  where it ends, and the camera too. Samples inside the served cluster's own volume (OwnCluster)
  are left out, and so are its berries' points: the gripper is meant to meet them. Its
  neighbours' berries, beside it in the jaws' way, count.
- A large move's path (TransitClearance): the body at each sample, every voxel it passes
  through counted once.
An occupied voxel (a cane, a leaf: CanopyMap.obstacles_at) costs 1, one by a neighbouring
cluster's detected berry BERRY_COST (a leaf bends aside and a cane pushes back, but a brushed
berry falls), an unknown one UNKNOWN_COST (it may hide a cane as well as air)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..perception.canopy_map import BERRY, OCCUPIED, UNKNOWN
from ..robot.model import FINGER_THICKNESS_M

PLANNERS = ("straight", "aware")
UNKNOWN_COST = 0.25
BERRY_COST = 25.0
BEAM_START_M = 0.25  # the beam's near end past the elevation joint (sim/mjcf.py draws it so)
BEAM_RADIUS_M = 0.03
WRIST_RADIUS_M = 0.02  # the last wrist link's (sim/mjcf.py ARM_RADIUS_M)
CAMERA_HALF_M = 0.03


def _grid(*axes) -> np.ndarray:
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _span(low: float, high: float, step_m: float) -> np.ndarray:
    """From `low` to `high`, both ends included, no more than `step_m` apart."""
    return np.linspace(low, high, int(np.ceil((high - low) / step_m - 1e-9)) + 1)


class ArmBody:
    """The arm's samples in the base frame at a configuration; `reach_back_m` stretches the
    gripper's box back along -z_T (an insertion's sweep)."""

    def __init__(self, robot, T_tool_cam: np.ndarray, step_m: float, reach_back_m: float = 0.0):
        self.robot, self.T_tool_cam, self.step_m = robot, T_tool_cam, step_m
        g = robot.model.gripper
        half_x = g.opening_m / 2 + FINGER_THICKNESS_M  # the fingers' outer faces
        z_back = -(reach_back_m + g.palm_back_m)
        self._gripper = _grid(
            _span(-half_x, half_x, step_m),
            _span(-g.band_contact_length_m / 2, g.band_contact_length_m / 2, step_m),
            _span(z_back, g.finger_height_m / 2, step_m),
        )
        c = _span(-CAMERA_HALF_M, CAMERA_HALF_M, step_m)
        self._camera = _grid(c, c, c)

    def points(self, q: np.ndarray) -> np.ndarray:
        return self.points_along(np.asarray(q, float)[None])

    def points_along(self, path: np.ndarray) -> np.ndarray:
        """The samples at every configuration of a path (S, 6), all together (M, 3)."""
        frames = np.stack([self.robot.frames(q) for q in path])  # (S, 7, 4, 4)
        T = frames[:, -1]
        gripper = np.einsum("sij,pj->spi", T[:, :3, :3], self._gripper) + T[:, None, :3, 3]
        T_cam = T @ self.T_tool_cam
        camera = np.einsum("sij,pj->spi", T_cam[:, :3, :3], self._camera) + T_cam[:, None, :3, 3]
        beam_start = frames[:, 2, :3, 3] + BEAM_START_M * frames[:, 2, :3, 2]
        palm_back = T[:, :3, 3] - self.robot.model.gripper.palm_back_m * T[:, :3, 2]
        beam = self._link(beam_start, frames[:, 5, :3, 3], BEAM_RADIUS_M)
        wrist = self._link(frames[:, 5, :3, 3], palm_back, WRIST_RADIUS_M)
        return np.concatenate([gripper, beam, wrist, camera], axis=1).reshape(-1, 3)

    def _link(self, start: np.ndarray, end: np.ndarray, radius: float) -> np.ndarray:
        """A link's axis from `start` to `end` (S, 3) each, and six lines round it at its
        radius, at the longest link's spacing for every sample."""
        span = end - start
        length = np.linalg.norm(span, axis=1)
        n = max(2, int(length.max() / self.step_m) + 1)
        axis = start[:, None] + np.linspace(0.0, 1.0, n)[None, :, None] * span[:, None]
        u = span / np.maximum(length, 1e-9)[:, None]
        up = np.where(np.abs(u[:, 2:3]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
        a = np.cross(u, up)
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        b = np.cross(u, a)
        turns = np.linspace(0, 2 * np.pi, 6, endpoint=False)
        ring = radius * (np.cos(turns)[None, :, None] * a[:, None] + np.sin(turns)[None, :, None] * b[:, None])
        return np.concatenate([axis] + [axis + ring[:, k, None] for k in range(len(turns))], axis=1)


def _cost(states: np.ndarray) -> float:
    return float(
        np.sum(states == OCCUPIED) + BERRY_COST * np.sum(states == BERRY) + UNKNOWN_COST * np.sum(states == UNKNOWN)
    )


class OwnCluster:
    """The served cluster's volume as estimated: a capsule along its axis, `margin_m` beyond
    its half length and half width (what the estimate may be off by)."""

    def __init__(self, centroid, axis, length_m: float, width_m: float, margin_m: float):
        self.centroid, self.axis = np.asarray(centroid, float), np.asarray(axis, float) / np.linalg.norm(axis)
        self.half_length, self.radius = length_m / 2 + margin_m, width_m / 2 + margin_m

    def contains(self, points: np.ndarray) -> np.ndarray:
        d = np.asarray(points, float).reshape(-1, 3) - self.centroid
        along = np.clip(d @ self.axis, -self.half_length, self.half_length)
        return np.linalg.norm(d - along[:, None] * self.axis, axis=1) <= self.radius


class SweptClearance:
    """`obstacles_at(points, spared)`: the map's states, with the berries `spared` marks left
    out of its obstacles (perception/canopy_map.py CanopyMap.obstacles_at)."""

    def __init__(
        self,
        robot,
        obstacles_at: Callable[..., np.ndarray],
        T_tool_cam: np.ndarray,
        standoff_m: float,
        own: OwnCluster,
        step_m: float,
    ):
        self.obstacles_at, self.own = obstacles_at, own
        self.body = ArmBody(robot, T_tool_cam, step_m, reach_back_m=standoff_m)

    def points(self, q_harvest: np.ndarray) -> np.ndarray:
        """The swept volume's samples in the base frame, the served cluster's own volume left out."""
        p = self.body.points(q_harvest)
        return p[~self.own.contains(p)]

    def cost(self, q_harvest: np.ndarray) -> float:
        return _cost(self.obstacles_at(self.points(q_harvest), self.own.contains))


class TransitClearance:
    """A large move's sweep over the map: the voxels the body passes through along the path,
    each counted once. `voxels_of(points)` gives the map's voxel indices (k, 3) and whether
    each lies in the map: outside the map's box there is no canopy (perception/canopy_map.py
    row_box: the box holds the row and margins round it), so only voxels inside count.
    `berry_met(points, spared)` gives the detected berry each point would brush, or -1
    (CanopyMap.berry_met)."""

    def __init__(self, body: ArmBody, states_at, voxels_of, centres_of, berry_met):
        self.body, self.states_at, self.voxels_of, self.centres_of = body, states_at, voxels_of, centres_of
        self.berry_met = berry_met

    def berries_met(self, path: np.ndarray, spared=None) -> int:
        """How many detected berries (less those `spared` marks) the body brushes along the path."""
        met = self.berry_met(self.body.points_along(self._samples(path)), spared)
        return len(np.unique(met[met >= 0]))

    def cost(self, path: np.ndarray) -> float:
        return _cost(self.swept(path))

    def swept(self, path: np.ndarray) -> np.ndarray:
        """The state of each voxel the body passes through along the path."""
        points = self.body.points_along(self._samples(path))
        ijk, inside = self.voxels_of(points)
        # each voxel once: its indices (inside the map, so 0 <= i < 2^20) packed into one integer
        key = np.unique((ijk[inside] << [40, 20, 0]).sum(axis=1))
        swept = (key[:, None] >> [40, 20, 0]) & 0xFFFFF
        return self.states_at(self.centres_of(swept)) if len(swept) else np.zeros(0, np.uint8)

    def newly_occupied(self, path: np.ndarray) -> int:
        """Occupied voxels (a detected berry's too) the path sweeps that the body at its start
        does not already meet."""
        swept, at_start = self.swept(path), self.swept(path[:1])
        return int(np.isin(swept, (OCCUPIED, BERRY)).sum() - np.isin(at_start, (OCCUPIED, BERRY)).sum())

    def _samples(self, path: np.ndarray) -> np.ndarray:
        """The path thinned to about a voxel of tool travel between samples (and its ends)."""
        tool = self.body.robot.frame_origins(path)[:, -1]
        travel = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tool, axis=0), axis=1))])
        marks = np.arange(0.0, travel[-1] + 1e-9, self.body.step_m)
        keep = np.unique(np.concatenate([np.searchsorted(travel, marks), [len(path) - 1]]).clip(0, len(path) - 1))
        return path[keep]
