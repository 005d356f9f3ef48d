"""`--detector oracle|yolo`: the detectors the cameras' frames go through."""

from __future__ import annotations

from ..errors import InputError
from ..site import DetectorSettings, Site
from .detections import CameraDetectors
from .oracle import OracleDetector

DETECTORS = ("oracle", "yolo")


def camera_detectors(name: str, site: Site, seed: int) -> CameraDetectors:
    """The oracle (the simulator's labels at SPEC 4's miss rates) serves both cameras from one
    random stream; the learned model runs on each camera at the site's input size."""
    if name == "oracle":
        oracle = OracleDetector(seed=seed)
        return CameraDetectors(oracle, oracle)
    if name != "yolo":
        raise InputError(f"unknown detector {name!r}: one of {', '.join(DETECTORS)}")
    s = site.detector
    if s is None:
        raise InputError(f"{site.source}: no detector section (weights, conf, imgsz), which --detector yolo needs")
    if not s.weights.is_file():
        raise InputError(f"{s.weights}: no such detector weights (models/README.md says how to make them)")
    return CameraDetectors(camera_detector(s, "global"), camera_detector(s, "eye_in_hand"))


def camera_detector(settings: DetectorSettings, camera: str, model=None):
    """The learned detector as the harvest runs it on `camera`: the site's weights, input size,
    confidence floor and slicing (`model`: the weights already loaded). The global stage's
    input is the reach window, of a new shape at every stop."""
    from .yolo_detector import YoloDetector

    s = settings
    return YoloDetector(
        s.weights,
        s.imgsz[camera],
        s.conf[camera],
        model=model,
        slice_px=s.slice_px.get(camera),
        varying_shapes=camera == "global",
    )
