"""The saved hand-eye result, calib/handeye/<camera>.yaml: what `clasp calib handeye solve`
writes and the site file points at (cameras.<camera>.handeye). Frames are named, units stated
and the quaternion order labelled in the file itself."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from .. import transforms as tf
from ..config import fail, read_yaml_mapping, text, unknown_keys, vector
from ..paths import project_root

CAMERAS = ("eye-in-hand", "eye-to-hand")
FRAME_NAME = {"eye-in-hand": "T_flange_cam", "eye-to-hand": "T_base_cam"}


def handeye_file(camera: str) -> Path:
    return project_root() / "calib" / "handeye" / f"{camera}.yaml"


def save_result(result, path: Path, source: str) -> None:
    """Write a solve's HandEyeResult (atomically)."""
    X = result.X
    name = FRAME_NAME[result.camera]
    target = (
        "the flange (the robot file's tool frame {T})" if result.camera == "eye-in-hand" else "the arm's base frame"
    )
    doc = {
        "camera": result.camera,
        "frame": name,
        "meaning": f"maps points in the camera's optical frame (x right, y down, z forward) to {target}",
        "units": "metres; quaternion unit-norm",
        "translation_m": [round(float(v), 7) for v in X[:3, 3]],
        "quaternion_xyzw": [round(float(v), 9) for v in tf.quaternion_xyzw(X[:3, :3])],
        "method": result.method,
        "poses_used": result.poses_used,
        "uncertainty": {
            "rotation_deg_1sigma": round(result.rot_sigma_deg, 5),
            "translation_mm_1sigma": round(result.trans_sigma_mm, 4),
            "working_distance_m": round(result.working_distance_m, 4),
            "position_mm_1sigma_at_working_distance": round(result.position_error_mm, 4),
        },
        "reprojection_rms_px": round(result.methods[result.method]["reprojection_rms_px"], 4),
        "source": source,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(
        f"# Hand-eye calibration ({result.camera}): written by `clasp calib handeye solve`\n"
        + yaml.safe_dump(doc, sort_keys=False)
    )
    tmp.replace(path)


def load_result(path: Path, camera: str) -> np.ndarray:
    """The saved transform (T_flange_cam or T_base_cam)."""
    doc = read_yaml_mapping(path, "hand-eye calibration")
    keys = (
        "camera",
        "frame",
        "meaning",
        "units",
        "translation_m",
        "quaternion_xyzw",
        "method",
        "poses_used",
        "uncertainty",
        "reprojection_rms_px",
        "source",
        "created",
    )
    unknown_keys(path, "top level", doc, keys)
    if text(path, "top level", doc, "camera", CAMERAS) != camera:
        raise fail(path, "camera", f"is a calibration of the {doc['camera']} camera, not the {camera} one")
    if text(path, "top level", doc, "frame") != FRAME_NAME[camera]:
        raise fail(path, "frame", f"must be {FRAME_NAME[camera]}")
    q = np.array(vector(path, "top level", doc, "quaternion_xyzw", 4))
    if abs(np.linalg.norm(q) - 1) > 1e-4:
        raise fail(path, "quaternion_xyzw", "is not a unit quaternion")
    return tf.from_quaternion_xyzw(q, vector(path, "top level", doc, "translation_m", 3))
