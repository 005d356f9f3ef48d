"""The capture folder: the documented input of `clasp calib handeye solve`, written by
`clasp calib handeye capture` and writable by hand for captures made elsewhere.

    DIR/capture.yaml     camera (eye-in-hand | eye-to-hand), robot (its name in the robot file),
                         backend, created; free-form notes allowed under `notes`
    DIR/board.yaml       the ChArUco board (calib/board.py's keys: squares_x, squares_y,
                         square_mm, marker_mm, dictionary, legacy_pattern)
    DIR/intrinsics.yaml  width, height, fx, fy, cx, cy (pixels, OpenCV's convention: pixel k's
                         centre at k) and distortion: [k1, k2, p1, p2, k3]
    DIR/poses.yaml       poses: a list of {image: images/000.png, joints: {<joint>_deg: ..,
                         <prismatic joint>_mm: ..}}, joint names as in the robot file
    DIR/images/*.png     one image per pose

poses.yaml is rewritten (atomically) after every pose, so an interrupted capture keeps every
pose it took.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import cv2
import numpy as np
import yaml

from ..config import fail, mapping, number, read_yaml_mapping, text, unknown_keys
from ..devices.handeye_file import CAMERAS
from ..devices.ports import Intrinsics
from ..errors import InputError
from .board import BoardSpec, board_doc, load_board


@dataclass(frozen=True)
class CameraCalibration:
    width: int
    height: int
    K: np.ndarray  # (3, 3)
    dist: np.ndarray  # (5,)

    @classmethod
    def from_intrinsics(cls, intr: Intrinsics, dist=None) -> CameraCalibration:
        return cls(intr.width, intr.height, intr.matrix(), np.zeros(5) if dist is None else np.asarray(dist, float))

    def doc(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": float(self.K[0, 0]),
            "fy": float(self.K[1, 1]),
            "cx": float(self.K[0, 2]),
            "cy": float(self.K[1, 2]),
            "distortion": [float(d) for d in self.dist],
        }


@dataclass(frozen=True)
class PoseEntry:
    image: str  # relative to the folder
    q: np.ndarray  # (6,) rad / m


@dataclass(frozen=True)
class Capture:
    folder: Path
    camera: str
    robot: str
    board: BoardSpec
    calibration: CameraCalibration
    poses: list[PoseEntry]


def _atomic_yaml(path: Path, doc) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    os.replace(tmp, path)


def joint_keys(robot) -> list[str]:
    return [f"{j.name}_mm" if j.type == "prismatic" else f"{j.name}_deg" for j in robot.model.joints]


class CaptureWriter:
    def __init__(
        self,
        folder: Path,
        camera: str,
        robot,
        board: BoardSpec,
        calibration: CameraCalibration,
        backend: str,
        notes: dict | None = None,
    ):
        self.folder, self.robot = Path(folder), robot
        (self.folder / "images").mkdir(parents=True, exist_ok=True)
        _atomic_yaml(
            self.folder / "capture.yaml",
            {
                "camera": camera,
                "robot": robot.model.name,
                "backend": backend,
                "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "notes": notes or {},
            },
        )
        _atomic_yaml(self.folder / "board.yaml", board_doc(board))
        _atomic_yaml(self.folder / "intrinsics.yaml", calibration.doc())
        self.poses: list[dict] = []
        _atomic_yaml(self.folder / "poses.yaml", {"poses": self.poses})

    def add(self, rgb: np.ndarray, q: np.ndarray) -> str:
        name = f"images/{len(self.poses):03d}.png"
        if not cv2.imwrite(str(self.folder / name), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise InputError(f"{self.folder / name}: could not be written")
        joints = {
            k: float(v * 1000 if k.endswith("_mm") else math.degrees(v)) for k, v in zip(joint_keys(self.robot), q)
        }
        self.poses.append({"image": name, "joints": joints})
        _atomic_yaml(self.folder / "poses.yaml", {"poses": self.poses})
        return name


def read_capture(folder: Path, robot) -> Capture:
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such capture folder")
    head = read_yaml_mapping(folder / "capture.yaml", "capture description")
    unknown_keys(folder / "capture.yaml", "top level", head, ("camera", "robot", "backend", "created", "notes"))
    camera = text(folder / "capture.yaml", "top level", head, "camera", CAMERAS)
    robot_name = text(folder / "capture.yaml", "top level", head, "robot")
    if robot_name != robot.model.name:
        raise InputError(
            f"{folder}/capture.yaml: captured with robot '{robot_name}', but the robot file is "
            f"'{robot.model.name}' (--robot)"
        )
    board = load_board(folder / "board.yaml")
    path = folder / "intrinsics.yaml"
    k = read_yaml_mapping(path, "intrinsics file")
    unknown_keys(path, "top level", k, ("width", "height", "fx", "fy", "cx", "cy", "distortion"))
    w, h = (int(number(path, "top level", k, key, low=16)) for key in ("width", "height"))
    fx, fy, cx, cy = (number(path, "top level", k, key, low=0) for key in ("fx", "fy", "cx", "cy"))
    dist = k.get("distortion", [0.0] * 5)
    if not isinstance(dist, list) or len(dist) not in (4, 5, 8) or not all(isinstance(d, (int, float)) for d in dist):
        raise fail(path, "top level", "'distortion' must be a list of 4, 5 or 8 numbers (OpenCV's order)")
    calib = CameraCalibration(w, h, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), np.array(dist, float))
    path = folder / "poses.yaml"
    doc = read_yaml_mapping(path, "pose list")
    if not isinstance(doc.get("poses"), list):
        raise fail(path, "top level", "'poses' must be a list")
    keys = joint_keys(robot)
    poses = []
    for i, p in enumerate(doc["poses"]):
        where = f"poses[{i}]"
        if not isinstance(p, dict):
            raise fail(path, where, "must be a mapping with 'image' and 'joints'")
        unknown_keys(path, where, p, ("image", "joints"))
        joints = mapping(path, where, p, "joints")
        unknown_keys(path, f"{where}.joints", joints, keys)
        q = np.array([number(path, f"{where}.joints", joints, key) for key in keys])
        q = np.where([key.endswith("_mm") for key in keys], q / 1000, np.radians(q))
        poses.append(PoseEntry(text(path, where, p, "image"), q))
    return Capture(folder, camera, robot_name, board, calib, poses)


def load_image(capture: Capture, entry: PoseEntry) -> np.ndarray:
    """The pose's image as 8-bit grey; InputError naming the file when it is missing or corrupt."""
    path = capture.folder / entry.image
    if not path.is_file():
        raise InputError(f"{path}: missing")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: not a readable image (corrupt or not an image format)")
    if img.shape != (capture.calibration.height, capture.calibration.width):
        raise InputError(
            f"{path}: {img.shape[1]} x {img.shape[0]} px, but intrinsics.yaml is for "
            f"{capture.calibration.width} x {capture.calibration.height}"
        )
    return img
