"""The hand-eye calibration rig (calib/handeye/rig.yaml): boards, where they are, where the
planner starts, and the encoders' noise."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import transforms as tf
from ..config import fail, mapping, number, read_yaml_mapping, unknown_keys, vector
from ..devices.handeye_file import CAMERAS
from ..paths import project_root
from .board import BoardSpec, board_from_mapping


@dataclass(frozen=True)
class CameraRig:
    camera: str
    board: BoardSpec
    home_q: np.ndarray  # (6,) rad / m
    view_distance_m: tuple[float, float]
    board_distance_m: float | None  # eye-in-hand: the stand's distance from the camera at home
    T_tool_board: np.ndarray | None  # eye-to-hand: the board on the gripper
    rotation_weight_mm_per_deg: float  # how the planner weighs the mount's rotation against translation

    def board_at_home(self, T_base_cam_home: np.ndarray) -> np.ndarray:
        """Eye-in-hand: T_base_board of a board facing the camera at home, centred on its axis."""
        w, h = self.board.size_m
        return T_base_cam_home @ tf.make(np.eye(3), [-w / 2, -h / 2, self.board_distance_m])


@dataclass(frozen=True)
class Rig:
    cameras: dict[str, CameraRig]
    sigma_q: np.ndarray  # (6,) per joint, rad / m
    max_view_angle_rad: float
    min_square_px: float
    source: Path


def default_rig_file() -> Path:
    return project_root() / "calib" / "handeye" / "rig.yaml"


def joints_si(robot, values_deg_mm) -> np.ndarray:
    return np.array(
        [v / 1000 if j.type == "prismatic" else math.radians(v) for v, j in zip(values_deg_mm, robot.model.joints)]
    )


def joints_deg_mm(robot, q) -> list[float]:
    return [float(v * 1000 if j.type == "prismatic" else math.degrees(v)) for v, j in zip(q, robot.model.joints)]


def load_rig(robot, path: Path | None = None) -> Rig:
    path = Path(path) if path else default_rig_file()
    doc = read_yaml_mapping(path, "calibration rig file")
    unknown_keys(
        path, "top level", doc, (*CAMERAS, "joint_noise_deg", "joint_noise_mm", "max_view_angle_deg", "min_square_px")
    )
    cams = {}
    for cam in CAMERAS:
        c = mapping(path, "top level", doc, cam)
        keys = (
            "board",
            "home",
            "view_distance_mm",
            "rotation_weight_mm_per_deg",
            "board_distance_mm" if cam == "eye-in-hand" else "board_on_tool",
        )
        unknown_keys(path, cam, c, keys)
        home = joints_si(robot, vector(path, cam, c, "home", 6))
        lo, hi = robot.limits
        if np.any(home < lo - 1e-9) or np.any(home > hi + 1e-9):
            raise fail(path, cam, "'home' lies outside the robot's joint limits")
        near, far = vector(path, cam, c, "view_distance_mm", 2)
        if not 0 < near < far:
            raise fail(path, cam, "view_distance_mm must be [near, far] with 0 < near < far")
        board = board_from_mapping(path, f"{cam}.board", mapping(path, cam, c, "board"))
        distance, T_tool_board = None, None
        if cam == "eye-in-hand":
            distance = number(path, cam, c, "board_distance_mm", low=50) / 1000
        else:
            m = mapping(path, cam, c, "board_on_tool")
            unknown_keys(path, f"{cam}.board_on_tool", m, ("centre_mm", "rpy_deg"))
            R = tf.rpy_matrix(*np.radians(vector(path, f"{cam}.board_on_tool", m, "rpy_deg", 3)))
            centre = np.array(vector(path, f"{cam}.board_on_tool", m, "centre_mm", 3)) / 1000
            w, h = board.size_m
            T_tool_board = tf.make(R, centre - R @ np.array([w / 2, h / 2, 0.0]))
        cams[cam] = CameraRig(
            cam,
            board,
            home,
            (near / 1000, far / 1000),
            distance,
            T_tool_board,
            number(path, cam, c, "rotation_weight_mm_per_deg", low=0),
        )
    noise_deg = number(path, "top level", doc, "joint_noise_deg", low=0)
    noise_mm = number(path, "top level", doc, "joint_noise_mm", low=0)
    sigma_q = np.array(
        [noise_mm / 1000 if j.type == "prismatic" else math.radians(noise_deg) for j in robot.model.joints]
    )
    return Rig(
        cams,
        sigma_q,
        math.radians(number(path, "top level", doc, "max_view_angle_deg", low=5, high=89)),
        number(path, "top level", doc, "min_square_px", low=4),
        path,
    )
