"""The learned berry detector on camera frames: YOLO26n through Ultralytics' predictor, on ONNX
Runtime when given the exported .onnx (2-3x faster than PyTorch on this CPU, bench/detect.py)
or on PyTorch with the .pt."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from ..devices.ports import CameraFrame
from .detections import Detection
from .yolo import ready_model


class YoloDetector:
    """`model`: these weights already loaded by another YoloDetector (one model, several input
    sizes: a dynamic .onnx serves every camera)."""

    def __init__(self, weights: Path, imgsz: int, conf: float = 0.25, device: str = "cpu", model=None):
        self.weights, self.imgsz, self.conf, self.device = Path(weights), imgsz, conf, device
        if model is None:
            with contextlib.redirect_stdout(sys.stderr):   # Ultralytics prints; stdout is for --json
                model = ready_model(str(self.weights), imgsz, device)
        self.model = model

    def detect(self, frame: CameraFrame) -> list[Detection]:
        h, w = frame.rgb.shape[:2]
        bgr = np.ascontiguousarray(frame.rgb[..., ::-1])     # Ultralytics takes arrays as OpenCV's BGR
        with contextlib.redirect_stdout(sys.stderr):
            res = self.model.predict(bgr, imgsz=self.imgsz, conf=self.conf, device=self.device, verbose=False)[0]
        out = []
        for (x0, y0, x1, y1), c, s in zip(res.boxes.xyxy.cpu().numpy(), res.boxes.cls.cpu().numpy().astype(int),
                                         res.boxes.conf.cpu().numpy()):
            # edges to inclusive pixel indices, as the labels and the depth projection use them
            box = (max(0, int(np.floor(x0))), max(0, int(np.floor(y0))),
                   min(w - 1, int(np.ceil(x1)) - 1), min(h - 1, int(np.ceil(y1)) - 1))
            if box[2] >= box[0] and box[3] >= box[1]:
                out.append(Detection(box, int(c), float(s)))
        return out
