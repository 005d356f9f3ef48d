"""`clasp detect eval --site S --camera C`: a camera's detector evaluated the way the harvest
runs it (the site's weights, that camera's input size, confidence floor and slicing), over a
dataset split streamed one image at a time, so that its memory is one frame's whatever the
split's size or the input size. The table is the published one (evaluation.table) over the
boxes at or above the floor: the boxes the loop gets. A dataset holds no depth, so the global
camera's reach window (which needs it) is not applied: its frames are evaluated whole, or in
slices where the site slices them."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np
import yaml

from ..errors import InputError
from ..perception.detections import CLASSES
from ..perception.detector_choice import camera_detector
from ..site import Site
from .labels import read_boxes
from .streamed_metrics import StreamedMetrics

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


def split_images(data: Path, split: str) -> list[tuple[Path, Path]]:
    """(image, label file) of a YOLO dataset's split, in name order."""
    try:
        doc = yaml.safe_load(Path(data).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"{data}: not a readable data.yaml ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get(split), str):
        raise InputError(f"{data}: no '{split}' folder named (a YOLO data.yaml: path, train, val, test, names)")
    root = Path(doc.get("path") or Path(data).parent)
    folder = root / doc[split]
    if not folder.is_dir():
        raise InputError(f"{data}: the {split} images folder {folder} does not exist")
    images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not images:
        raise InputError(f"{folder}: no images")
    return [(p, p.parents[2] / "labels" / p.parent.name / f"{p.stem}.txt") for p in images]


def _rgb(path: Path) -> np.ndarray:
    """Decoded by OpenCV, as Ultralytics' validator reads a dataset (and without PIL, whose
    open Ultralytics patches to look for a HEIF plugin when a file is not an image)."""
    try:
        bgr = cv2.imdecode(np.fromfile(path, np.uint8), cv2.IMREAD_COLOR)
    except (OSError, cv2.error) as exc:
        raise InputError(f"{path}: not an image that can be read ({str(exc).strip().splitlines()[-1]})") from None
    if bgr is None:
        raise InputError(f"{path}: not an image that can be read (OpenCV decodes no picture from it)")
    return np.ascontiguousarray(bgr[..., ::-1])


def _labels(path: Path, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        boxes, cls = read_boxes(path, w, h)
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a YOLO label file, 'class cx cy w h' a line ({exc})") from None
    if len(cls) and (cls.min() < 0 or cls.max() >= len(CLASSES) or not np.isfinite(boxes).all()):
        raise InputError(f"{path}: a class outside 0..{len(CLASSES) - 1} or a box that is not a number")
    return boxes, cls


def evaluate_camera(
    site: Site, camera: str, data: Path, split: str, progress: Callable[[int, int], None] | None = None
) -> dict:
    if site.detector is None:
        raise InputError(f"{site.source}: no detector section (weights, conf, imgsz) to evaluate")
    if not site.detector.weights.is_file():
        raise InputError(f"{site.detector.weights}: no such detector weights (models/README.md says how to make them)")
    items = split_images(data, split)
    detector = camera_detector(site.detector, camera)
    floor = site.detector.conf[camera]
    metrics = StreamedMetrics(confusion_conf=floor)
    for k, (image, label_file) in enumerate(items):
        rgb = _rgb(image)
        true_boxes, true_cls = _labels(label_file, rgb.shape[1], rgb.shape[0])
        metrics.add(*detector.boxes(rgb), true_boxes, true_cls)
        if progress:
            progress(k + 1, len(items))
    return {
        **metrics.result(),
        "mature_recall_at_floor": metrics.recall_at(floor, CLASSES.index("mature")),
        "split": split,
        "camera": camera,
        "site": site.name,
        "model": str(site.detector.weights),
        "imgsz": site.detector.imgsz[camera],
        "conf": floor,
        "slice_px": site.detector.slice_px.get(camera),
    }
