"""Where the arm can scan and harvest a cluster (plan_scans' tests: SPEC 2.2's scan pose, SPEC
2.1's harvest pose): a coarse map of the arm's cross-section about its azimuth axis, to tell
which points of a view are worth a detector's time."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.ndimage import binary_dilation

from ..robot import Robot, RobotModel
from ..robot.targets import natural_roll, scan_target
from .scan import RELAXED_M, plan_scans

GRID_M = 0.05  # 4 s to map; at 2.5 cm (four times that) the tifton global window moved 25 px at most


class HarvestReach:
    """The points plan_scans would take as regions (relaxed to RELAXED_M). Both its targets
    (the camera facing the region, the gripper approaching it, horizontally from the base)
    turn with the azimuth joint, which turns the whole arm about the base's z axis: the
    answer depends on (R, Z) alone, within the azimuth's limits. The map is grown by a
    cell: a cell whose centre is out of reach may not be all out of reach."""

    def __init__(self, robot: Robot, grid_m: float = GRID_M):
        lengths = sum(abs(j.d) + abs(j.a) for j in robot.model.joints)
        longest = lengths + sum(j.upper for j in robot.model.joints if j.type == "prismatic")
        self.grid_m = grid_m
        self.R = np.arange(0.0, longest + grid_m, grid_m)
        self.Z = np.arange(-longest, longest + grid_m, grid_m)
        roll, q0 = natural_roll(robot), np.clip(np.zeros(6), *robot.limits)
        lower, upper = robot.limits
        self.azimuth = (float(lower[0]), float(upper[0]))
        reached = np.zeros((len(self.Z), len(self.R)), bool)
        cells = [(i, j) for j in range(1, len(self.R)) for i in range(len(self.Z))]  # R = 0: no horizontal approach
        points = [np.array([self.R[j], 0.0, self.Z[i]]) for i, j in cells]
        # the harvest pose's single task-mode solve first, for every cell at once on both
        # cores: it rules out most cells for a tenth of plan_scans' time (three pose-mode
        # solves, then the same)
        targets = np.array([scan_target(p, 0.0, roll) for p in points])
        _, _, position_error, _ = robot.ik_batch(targets, q0=q0, mode="task", with_errors=True)
        for (i, j), p, error in zip(cells, points, position_error):
            reached[i, j] = error <= RELAXED_M and bool(plan_scans(robot, [p], q0)[0])
        self.reached = binary_dilation(reached)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Per base-frame point (N, 3), whether the gripper can reach it."""
        p = np.asarray(points, float).reshape(-1, 3)
        i = np.round((p[:, 2] - self.Z[0]) / self.grid_m).astype(int)
        j = np.round(np.hypot(p[:, 0], p[:, 1]) / self.grid_m).astype(int)
        inside = (i >= 0) & (i < len(self.Z)) & (j < len(self.R))
        out = np.zeros(len(p), bool)
        out[inside] = self.reached[i[inside], j[inside]]
        # the azimuth joint's angle is the point's bearing; a cell's width of slack at its range
        slack = self.grid_m / np.maximum(np.hypot(p[:, 0], p[:, 1]), self.grid_m)
        bearing = np.arctan2(p[:, 1], p[:, 0])
        return out & (bearing >= self.azimuth[0] - slack) & (bearing <= self.azimuth[1] + slack)


@lru_cache(maxsize=4)
def reach_map(model: RobotModel) -> HarvestReach:
    """The map of this robot model, made once per process (seconds of IK): an evaluation's
    worker runs session after session on the same robot."""
    return HarvestReach(Robot(model))
