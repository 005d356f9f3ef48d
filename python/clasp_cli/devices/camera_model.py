"""Camera models (calib/cameras/<model>.yaml): intrinsics and how their depth behaves."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..config import fail, mapping, number, read_yaml_mapping, text, unknown_keys
from ..paths import project_root
from .ports import Intrinsics


@dataclass(frozen=True)
class DepthModel:
    min_m: float
    max_m: float
    noise_a: float  # sigma(z) = noise_a z + noise_b z^2
    noise_b_per_m: float
    edge_jump_m: float
    edge_hole_probability: float

    def sigma_m(self, z_m):
        return self.noise_a * z_m + self.noise_b_per_m * z_m * z_m


@dataclass(frozen=True)
class CameraModel:
    model: str
    intrinsics: Intrinsics
    depth: DepthModel

    @property
    def vertical_fov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.intrinsics.height / 2 / self.intrinsics.fy))


def load_camera_model(model: str, folder: Path | None = None) -> CameraModel:
    path = (folder or project_root() / "calib" / "cameras") / f"{model}.yaml"
    doc = read_yaml_mapping(path, "camera file")
    unknown_keys(path, "top level", doc, ("model", "width", "height", "fx", "fy", "cx", "cy", "depth"))
    w, h = (int(number(path, "top level", doc, k, low=16, high=8192)) for k in ("width", "height"))
    fx, fy = (number(path, "top level", doc, k, low=1) for k in ("fx", "fy"))  # a focal length of pixels, not 0
    intr = Intrinsics(w, h, fx, fy, *(number(path, "top level", doc, k, low=0) for k in ("cx", "cy")))
    if abs(intr.fx - intr.fy) > 1e-6 * intr.fx or abs(intr.cx - (w - 1) / 2) > 0.5 or abs(intr.cy - (h - 1) / 2) > 0.5:
        # The renderer is a centred pinhole with square pixels (fovy only).
        raise fail(
            path,
            "top level",
            "the simulator needs fx = fy and the principal point at the image centre "
            "((width - 1) / 2, (height - 1) / 2: OpenCV's pixel convention)",
        )
    d = mapping(path, "top level", doc, "depth")
    keys = ("min_m", "max_m", "noise_a", "noise_b_per_m", "edge_jump_m", "edge_hole_probability")
    unknown_keys(path, "depth", d, keys)
    depth = DepthModel(*(number(path, "depth", d, k, low=0) for k in keys))
    if depth.min_m >= depth.max_m or depth.edge_hole_probability > 1:
        raise fail(path, "depth", "needs min_m < max_m and edge_hole_probability <= 1")
    return CameraModel(text(path, "top level", doc, "model"), intr, depth)
