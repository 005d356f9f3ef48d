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


def at_scale(imgsz: int, side_px: int, frame_side_px: int) -> int:
    """The input size that gives `side_px` of a frame whose long side goes in at `imgsz` the
    same scale (a multiple of the stride, 32)."""
    return max(32, int(np.ceil(imgsz * side_px / frame_side_px / 32)) * 32)


@lru_cache(maxsize=4)
def _loaded(weights: Path, mtime_ns: int, imgsz: int, device: str, threads: int | None, arena: bool):
    """The model loaded once per process and file version (an evaluation's worker runs session
    after session with the same weights); predictions do not change it."""
    if weights.suffix == ".onnx" and device == "cpu":
        return OnnxYolo(weights, threads, arena)
    with contextlib.redirect_stdout(sys.stderr):
        return UltralyticsYolo(weights, imgsz, device)


class YoloDetector:
    """`model`: these weights already loaded by another YoloDetector (one model, several input
    sizes: a dynamic .onnx serves every camera). `slice_px`: cut what is detected in into
    slices of this side (perception/sliced.py), each at the frame's scale; None: whole.
    `varying_shapes`: inputs of a new shape at nearly every call (the global stage's reach
    windows), for which ONNX Runtime keeps no arena (OnnxYolo)."""

    def __init__(
        self,
        weights: Path,
        imgsz: int,
        conf: float = 0.25,
        device: str = "cpu",
        model=None,
        slice_px: int | None = None,
        varying_shapes: bool = False,
    ):
        self.weights, self.imgsz, self.conf, self.device = Path(weights), imgsz, conf, device
        self.slice_px = slice_px
        if model is None:
            weights = self.weights.resolve()
            mtime = weights.stat().st_mtime_ns
            model = _loaded(weights, mtime, imgsz, device, detector_threads(), not varying_shapes)
        self.model = model
        self._last: tuple[tuple, list[Detection]] | None = None

    def boxes(
        self, rgb: np.ndarray, window: tuple[int, int, int, int] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xyxy boxes in the image's pixels, class ids, confidences) in `rgb`, or in its
        `window` (x0, y0, x1, y1, inclusive) alone. The crop goes in at the image's scale
        (imgsz shrunk with it), so a berry keeps its size in pixels at the model's input, and
        so does each slice where the detector slices. Inference time grows faster than the
        pixels: the tifton global frame at 3840 took 6.1 s, an 800 x 575 crop of it 1.0 s."""
        h, w = rgb.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w - 1, h - 1)
        crop = np.ascontiguousarray(rgb[y0 : y1 + 1, x0 : x1 + 1])
        sliced = self.slice_px is not None and max(crop.shape[:2]) > self.slice_px
        side = self.slice_px if sliced else max(crop.shape[:2])
        imgsz = self.imgsz if side == max(h, w) else at_scale(self.imgsz, side, max(h, w))
        if sliced:
            from .sliced import sliced_boxes

            xyxy, cls, conf = sliced_boxes(self.model, crop, self.slice_px, imgsz, self.conf)
        else:
            xyxy, cls, conf = self.model.boxes(crop, imgsz, self.conf)
        return np.asarray(xyxy, float).reshape(-1, 4) + [x0, y0, x0, y0], np.asarray(cls, int), np.asarray(conf)

    def detect(self, frame: CameraFrame, window: tuple[int, int, int, int] | None = None) -> list[Detection]:
        """boxes() as Detections, their edges as inclusive pixel indices of the frame (as the
        labels and the depth projection use them)."""
        h, w = frame.rgb.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w - 1, h - 1)
        # A frame the same as the last one, pixel for pixel (the camera still, the scene too:
        # a look's second frame often is), gets the same boxes without the model's time.
        crop = frame.rgb[y0 : y1 + 1, x0 : x1 + 1]
        key = (window, hashlib.blake2b(np.ascontiguousarray(crop).tobytes(), digest_size=16).digest())
        if self._last is not None and self._last[0] == key:
            return list(self._last[1])
        out = []
        for (bx0, by0, bx1, by1), c, s in zip(*self.boxes(frame.rgb, window)):
            box = (
                max(x0, int(np.floor(bx0))),
                max(y0, int(np.floor(by0))),
                min(x1, int(np.ceil(bx1)) - 1),
                min(y1, int(np.ceil(by1)) - 1),
            )
            if box[2] >= box[0] and box[3] >= box[1]:
                out.append(Detection(box, int(c), float(s)))
        self._last = (key, out)
        return list(out)
