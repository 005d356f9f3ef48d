"""How much of the canopy an approach would sweep through, on the robot's map of it
(perception/canopy_map.py): the collision-aware planner's measure.

The swept volume of SPEC 5.3's straight insertion, sampled at the map's voxel size:
- the gripper (fingers, palm and the open jaws between them) along z_T, from `standoff_m`
  back to the harvest pose;
- the forearm, the extension's beam from where it leaves the elevation joint to the wrist: it
  slides along itself, so what it sweeps is where it ends;
- the eye-in-hand camera where it ends.
Samples near the target cluster are left out (the gripper is meant to meet it). An occupied
voxel (a cane, a leaf, a neighbouring cluster's berry: CanopyMap.obstacles_at) costs 1, an
unknown one UNKNOWN_COST (it may hide a cane as well as air)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..perception.canopy_map import OCCUPIED, UNKNOWN

PLANNERS = ("straight", "aware")
UNKNOWN_COST = 0.25
BEAM_START_M = 0.25  # the beam's near end past the elevation joint (sim/mjcf.py draws it so)
BEAM_RADIUS_M = 0.03
CAMERA_HALF_M = 0.03


class SweptClearance:
    def __init__(
        self,
        robot,
        states_at: Callable[[np.ndarray], np.ndarray],
        T_tool_cam: np.ndarray,
        standoff_m: float,
        keep_out: tuple[np.ndarray, float],
        step_m: float,
    ):
        self.robot, self.states_at, self.T_tool_cam = robot, states_at, T_tool_cam
        self.standoff_m, self.keep_out, self.step_m = standoff_m, keep_out, step_m
        g = robot.model.gripper
        half_x = g.opening_m / 2 + 0.008  # the fingers' outer faces
        z_back = -(standoff_m + g.finger_height_m / 2 + 0.027)  # the palm's back face at the approach pose
        axes = [
            np.arange(-half_x, half_x + 1e-9, step_m),
            np.arange(-g.band_contact_length_m / 2, g.band_contact_length_m / 2 + 1e-9, step_m),
            np.arange(z_back, g.finger_height_m / 2 + 1e-9, step_m),
        ]
        self._gripper = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        c = np.arange(-CAMERA_HALF_M, CAMERA_HALF_M + 1e-9, step_m)
        self._camera = np.stack(np.meshgrid(c, c, c, indexing="ij"), axis=-1).reshape(-1, 3)

    def points(self, q_harvest: np.ndarray) -> np.ndarray:
        """The swept volume's samples in the base frame, the keep-out sphere left out."""
        frames = self.robot.frames(q_harvest)
        T = frames[-1]
        gripper = self._gripper @ T[:3, :3].T + T[:3, 3]
        T_cam = T @ self.T_tool_cam
        camera = self._camera @ T_cam[:3, :3].T + T_cam[:3, 3]
        start = frames[2][:3, 3] + BEAM_START_M * frames[2][:3, 2]
        end = frames[5][:3, 3]
        n = max(2, int(np.linalg.norm(end - start) / self.step_m) + 1)
        axis = start + np.linspace(0.0, 1.0, n)[:, None] * (end - start)
        u = (end - start) / max(np.linalg.norm(end - start), 1e-9)
        a = np.cross(u, [0.0, 0.0, 1.0] if abs(u[2]) < 0.9 else [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(u, a)
        ring = [BEAM_RADIUS_M * (np.cos(t) * a + np.sin(t) * b) for t in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
        beam = np.concatenate([axis] + [axis + r for r in ring])
        p = np.concatenate([gripper, beam, camera])
        centre, radius = self.keep_out
        return p[np.linalg.norm(p - centre, axis=1) > radius]

    def cost(self, q_harvest: np.ndarray) -> float:
        s = self.states_at(self.points(q_harvest))
        return float(np.sum(s == OCCUPIED) + UNKNOWN_COST * np.sum(s == UNKNOWN))
