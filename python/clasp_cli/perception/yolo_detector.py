"""The learned berry detector on camera frames: YOLO26n on ONNX Runtime when given the exported
.onnx (2-3x faster than PyTorch on this CPU, bench/detect.py; perception/onnx_yolo.py), or
through Ultralytics' predictor on PyTorch with the .pt."""

from __future__ import annotations

import contextlib
import hashlib
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..devices.ports import CameraFrame
from .detections import Detection
from .onnx_yolo import OnnxYolo
from .yolo import detector_threads, ready_model


class UltralyticsYolo:
    """A .pt through Ultralytics' predictor, with OnnxYolo's boxes()."""

    def __init__(self, weights: Path, imgsz: int, device: str):
        self.yolo, self.device = ready_model(str(weights), imgsz, device), device

    def boxes(self, rgb: np.ndarray, imgsz: int, conf: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bgr = np.ascontiguousarray(rgb[..., ::-1])  # Ultralytics takes arrays as OpenCV's BGR
        with contextlib.redirect_stdout(sys.stderr):  # Ultralytics prints; stdout is for --json
            b = self.yolo.predict(bgr, imgsz=imgsz, conf=conf, device=self.device, verbose=False)[0].boxes
        return b.xyxy.cpu().numpy(), b.cls.cpu().numpy().astype(int), b.conf.cpu().numpy()


@lru_cache(maxsize=4)
def _loaded(weights: Path, mtime_ns: int, imgsz: int, device: str, threads: int | None):
    """The model loaded once per process and file version (an evaluation's worker runs session
    after session with the same weights); predictions do not change it."""
    if weights.suffix == ".onnx" and device == "cpu":
        return OnnxYolo(weights, threads)
    with contextlib.redirect_stdout(sys.stderr):
        return UltralyticsYolo(weights, imgsz, device)


class YoloDetector:
    """`model`: these weights already loaded by another YoloDetector (one model, several input
    sizes: a dynamic .onnx serves every camera)."""

    def __init__(self, weights: Path, imgsz: int, conf: float = 0.25, device: str = "cpu", model=None):
        self.weights, self.imgsz, self.conf, self.device = Path(weights), imgsz, conf, device
        if model is None:
            weights = self.weights.resolve()
            model = _loaded(weights, weights.stat().st_mtime_ns, imgsz, device, detector_threads())
        self.model = model
        self._last: tuple[tuple, list[Detection]] | None = None

    def detect(self, frame: CameraFrame, window: tuple[int, int, int, int] | None = None) -> list[Detection]:
        """Boxes in the frame, or in its `window` (x0, y0, x1, y1, inclusive) alone: the crop
        goes in at the frame's scale (imgsz shrunk with it), so a berry keeps its size in
        pixels at the model's input. Inference time grows faster than the pixels: the
        tifton global frame at 3840 took 6.1 s, an 800 x 575 crop of it 1.0 s."""
        h, w = frame.rgb.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w - 1, h - 1)
        crop = frame.rgb[y0 : y1 + 1, x0 : x1 + 1]
        imgsz = self.imgsz
        if window is not None:
            imgsz = max(32, int(np.ceil(self.imgsz * max(crop.shape[:2]) / max(h, w) / 32)) * 32)
        # A frame the same as the last one, pixel for pixel (the camera still, the scene too:
        # a look's second frame often is), gets the same boxes without the model's time.
        key = (window, imgsz, hashlib.blake2b(crop.tobytes(), digest_size=16).digest())
        if self._last is not None and self._last[0] == key:
            return list(self._last[1])
        out = []
        for (bx0, by0, bx1, by1), c, s in zip(*self.model.boxes(np.ascontiguousarray(crop), imgsz, self.conf)):
            # edges to inclusive pixel indices of the whole frame, as the labels and the depth
            # projection use them
            box = (
                x0 + max(0, int(np.floor(bx0))),
                y0 + max(0, int(np.floor(by0))),
                x0 + min(crop.shape[1] - 1, int(np.ceil(bx1)) - 1),
                y0 + min(crop.shape[0] - 1, int(np.ceil(by1)) - 1),
            )
            if box[2] >= box[0] and box[3] >= box[1]:
                out.append(Detection(box, int(c), float(s)))
        self._last = (key, out)
        return list(out)
