"""The Robot: the robot file bound to the native kinematics core. SI units (m, rad)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import _native
from ..errors import ConfigError, InputError
from ..paths import default_robot_file
from .model import RobotModel, read_robot_model

POSE_POSITION_TOL_M = 1e-6  # 1e-3 mm: "exact" in pose mode
POSE_ORIENTATION_TOL_RAD = math.radians(1e-3)


class Robot:
    """An arm: its model (from calib/robot.yaml) and the kinematics over it."""

    def __init__(self, model: RobotModel):
        self.model = model
        rows = []
        for j in model.joints:
            row = _native.DHRow()
            row.type = _native.JointType.revolute if j.type == "revolute" else _native.JointType.prismatic
            row.theta, row.d, row.a, row.alpha = j.theta, j.d, j.a, j.alpha
            row.sign, row.lower, row.upper = j.sign, j.lower, j.upper
            rows.append(row)
        try:
            self.chain = _native.Chain(rows, model.ik.travel_joint, model.ik.straight_wrist_joint)
        except ValueError as exc:
            raise ConfigError(f"{model.source}: {exc}") from None
        self._lo = np.array([j.lower for j in model.joints])
        self._hi = np.array([j.upper for j in model.joints])

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.model.joints]

    @property
    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint limits, rad or m per joint."""
        return self._lo.copy(), self._hi.copy()

    @property
    def stowed(self) -> np.ndarray:
        """The arm stowed: every joint at zero within its limits (upright, the extension in),
        where it rides while the platform drives and stands while the global camera looks."""
        return np.zeros(len(self.model.joints)).clip(self._lo, self._hi)

    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (6,):
            raise InputError(f"a configuration needs 6 joint values, got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("a configuration holds NaN or inf")
        return q

    def fk(self, q) -> np.ndarray:
        """Base-to-tool transform T_base_tool, (4, 4)."""
        return _native.fk(self.chain, self._q(q))

    def frames(self, q) -> np.ndarray:
        """Base-to-frame transforms, (7, 4, 4): the base, then the frame after each joint."""
        return _native.frames(self.chain, self._q(q))

    def frame_origins(self, Q) -> np.ndarray:
        """Where the base and each joint's frame are, for many configurations: (N, 7, 3)."""
        return _native.frame_origins(self.chain, np.atleast_2d(np.asarray(Q, dtype=float)))

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, 6) of the tool origin in the base frame: rows v (m), w (rad)."""
        return _native.jacobian(self.chain, self._q(q))

    def travel_axis(self, q) -> np.ndarray:
        """u(q): the unit vector in which the TCP moves as the extension joint extends."""
        return _native.travel_axis(self.chain, self._q(q))

    def ik_options(
        self,
        mode: str = "pose",
        position_tolerance_m: float | None = None,
        orientation_tolerance_rad: float | None = None,
        max_iterations: int | None = None,
    ):
        """Solver options for a mode; tolerances default to exact (pose) or to eps_p, eps_R (task)."""
        if mode not in ("pose", "task"):
            raise InputError(f"IK mode must be 'pose' or 'task', got {mode!r}")
        s = self.model.ik
        o = _native.IkOptions()
        o.mode = _native.IkMode.pose if mode == "pose" else _native.IkMode.task
        o.scale_position, o.scale_orientation = s.position_m, s.orientation_rad
        o.scale_travel_axis, o.scale_straight_wrist = s.travel_axis_rad, s.straight_wrist_rad
        pose = mode == "pose"
        o.position_tolerance = position_tolerance_m or (POSE_POSITION_TOL_M if pose else s.position_m)
        o.orientation_tolerance = orientation_tolerance_rad or (POSE_ORIENTATION_TOL_RAD if pose else s.orientation_rad)
        if max_iterations:
            o.max_iterations = int(max_iterations)
        return o

    def ik(self, T_target, q0=None, mode: str = "pose", **tolerances):
        """Solve for one tool pose. Never raises for an unreachable target: the result says
        success=False, holds the best attempt (inside the limits) and a reason."""
        options = self.ik_options(mode, **tolerances)
        T = np.asarray(T_target, dtype=float)
        if T.shape != (4, 4):
            raise InputError(f"a target must be a (4, 4) transform, got shape {T.shape}")
        try:
            return _native.ik(self.chain, T, None if q0 is None else self._q(q0), options)
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def ik_batch(self, T_targets, q0=None, mode: str = "pose", threads: int = 0, with_errors=False, **tolerances):
        """Solve many targets in parallel (GIL released). Returns (Q (N, 6), success (N,)), and
        with_errors, each solution's position error (m) and orientation error (rad) after them."""
        options = self.ik_options(mode, **tolerances)
        T = np.asarray(T_targets, dtype=float)
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise InputError(f"targets must be (N, 4, 4), got shape {T.shape}")
        try:
            Q, ok, position_error, orientation_error = _native.ik_batch(
                self.chain, T, None if q0 is None else np.asarray(q0, float), options, threads
            )
        except ValueError as exc:
            raise InputError(str(exc)) from None
        return (Q, ok, position_error, orientation_error) if with_errors else (Q, ok)

    def task_objective(self, T_target, q) -> float:
        """SPEC 2.1's objective ||r(q)||^2 of configuration q for a target."""
        return _native.task_objective(self.chain, np.asarray(T_target, float), self._q(q), self.ik_options("task"))


def load_robot(path: str | Path | None = None) -> Robot:
    """The robot of a robot file (default: calib/robot.yaml of this project)."""
    if path is None:
        path = default_robot_file()
        if not path.is_file():
            raise ConfigError(
                f"{path}: robot file not found (run from the project folder, set CLASP_ROOT "
                "to it, or pass --robot FILE)"
            )
    return Robot(read_robot_model(Path(path)))
