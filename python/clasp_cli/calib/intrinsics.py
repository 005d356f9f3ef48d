"""ChArUco camera calibration (`clasp calib intrinsics DIR`), for cameras whose factory
intrinsics are not trusted: DIR holds board.yaml and images/*.png (a capture folder will do);
the result is an intrinsics.yaml a capture folder takes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import ClaspError, InputError
from .board import BoardDetector, load_board
from .capture_folder import CameraCalibration

MIN_VIEWS, MIN_CORNERS = 5, 12


@dataclass
class IntrinsicsResult:
    calibration: CameraCalibration
    rms_px: float
    per_view_rms_px: dict[str, float]
    rejected: dict[str, str]


def calibrate_intrinsics(folder: Path, fix_distortion: bool = False) -> IntrinsicsResult:
    folder = Path(folder)
    board = load_board(folder / "board.yaml")
    images = sorted((folder / "images").glob("*.png")) + sorted((folder / "images").glob("*.jpg"))
    if not images:
        raise InputError(f"{folder}/images: no .png or .jpg images")
    det = BoardDetector(board)
    cv_board = board.cv_board()
    obj, img, names, rejected, size = [], [], [], {}, None
    for path in images:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            rejected[path.name] = "not a readable image"
            continue
        if size is None:
            size = gray.shape[::-1]
        elif gray.shape[::-1] != size:
            rejected[path.name] = f"{gray.shape[1]} x {gray.shape[0]} px, unlike the first image"
            continue
        view = det.detect(gray)
        if len(view.ids) < MIN_CORNERS:
            rejected[path.name] = f"{len(view.ids)} corners found (fewer than {MIN_CORNERS})"
            continue
        o, i = cv_board.matchImagePoints(view.corners_px.reshape(-1, 1, 2).astype(np.float32), view.ids.reshape(-1, 1))
        obj.append(o.astype(np.float32))
        img.append(i.astype(np.float32))
        names.append(path.name)
    if len(obj) < MIN_VIEWS:
        raise ClaspError(
            f"{folder}: {len(obj)} usable views (need {MIN_VIEWS}); rejected: "
            + "; ".join(f"{k}: {v}" for k, v in rejected.items())
        )
    flags = cv2.CALIB_FIX_K3
    if fix_distortion:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    per_view = {}
    for name, o, i, r, t in zip(names, obj, img, rvecs, tvecs):
        uv, _ = cv2.projectPoints(o, r, t, K, dist)
        per_view[name] = float(np.sqrt(np.mean((uv.reshape(-1, 2) - i.reshape(-1, 2)) ** 2)))
    return IntrinsicsResult(
        CameraCalibration(size[0], size[1], K, dist.reshape(-1)[:5]), float(rms), per_view, rejected
    )
