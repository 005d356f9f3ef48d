"""The exported detector (`clasp detect export`, an Ultralytics YOLO .onnx) on ONNX Runtime
alone: Ultralytics' predict pipeline for a detect model, step for step, in NumPy and OpenCV.

Why not Ultralytics' predictor on the .onnx, as `clasp detect eval` and `predict` use it:
importing it brings PyTorch in (1.3 s), loading the model through it another 1.3 s, and each
frame pays 5 ms of its Python and tensors on top of ONNX Runtime's 34 ms (an eye-in-hand frame
at imgsz 896, bench/README.md). A harvest session runs about 265 frames through it. The steps
below are those of Ultralytics 8.4.190 (LetterBox with `auto` for a dynamic-shape model, RGB
over 255, per-class NMS, scale_boxes), and tests/test_shipped_detector.py holds their boxes to
the predictor's on the same frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError

# Ultralytics' predict defaults
IOU = 0.7
MAX_DET = 300
MAX_NMS = 30000
CLASS_OFFSET_PX = 7680  # boxes of different classes shifted this far apart never overlap in NMS
PAD_VALUE = 114


class OnnxYolo:
    """A detect model's session; `threads` bounds ONNX Runtime's intra-op pool (its default
    spans every core whatever OMP_NUM_THREADS says). `arena`: keep ONNX Runtime's memory
    arena, which serves inputs of one shape faster but holds the largest input's memory."""

    def __init__(self, path: Path, threads: int | None = None, arena: bool = True):
        import onnxruntime

        options = onnxruntime.SessionOptions()
        # ONNX Runtime keeps a memory plan for every input shape it has seen, and the global
        # stage's reach windows differ in shape at every stop: without the plans a 25-cluster
        # session peaked at 1.49 GB instead of 1.95, at the same speed and with the same
        # boxes. The arena keeps the largest input's working memory: an eye-in-hand frame costs
        # 34 ms with it and 45 without, but a 25-stop session's reach windows raised its
        # high-water mark from stop to stop (bench/README.md), so the global camera's session
        # goes without (detector_choice).
        options.enable_mem_pattern = False
        options.enable_cpu_mem_arena = arena
        if threads:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
        try:
            self.session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - ONNX Runtime raises its own types for a bad file
            raise InputError(f"{path}: not an ONNX model ONNX Runtime can load ({str(exc).splitlines()[0]})") from None
        meta = self.session.get_modelmeta().custom_metadata_map
        if meta.get("task") != "detect":
            raise InputError(f"{path}: not an exported YOLO detect model (its metadata says task={meta.get('task')!r})")
        self.stride = int(meta.get("stride", 32))
        self.end2end = meta.get("end2end") == "True"  # NMS-free head: (1, max_det, 6) rows
        self.input = self.session.get_inputs()[0]
        self.dynamic = not all(isinstance(d, int) for d in self.input.shape[2:])

    def boxes(self, rgb: np.ndarray, imgsz: int, conf: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xyxy boxes in the image's pixels, class ids, confidences) of an RGB image, highest
        confidence first, as Ultralytics' predict gives them at this input size and floor."""
        size = max(int(np.ceil(imgsz / self.stride)) * self.stride, self.stride)
        if not self.dynamic:
            size = self.input.shape[2]
        x, shape = self._letterbox(rgb, size)
        out = self.session.run(None, {self.input.name: x})[0][0]
        rows = out[out[:, 4] > conf][:MAX_DET] if self.end2end else _nms(out, conf)
        xyxy = _scale_boxes(shape, rows[:, :4].copy(), rgb.shape[:2])
        return xyxy, rows[:, 5].astype(int), rows[:, 4]

    def _letterbox(self, rgb: np.ndarray, size: int) -> tuple[np.ndarray, tuple[int, int]]:
        """Resized to fit `size`, padded to the smallest multiple of the stride around it (the
        whole square for a fixed-shape model), centred; as the model's (1, 3, H, W) input."""
        h, w = rgb.shape[:2]
        r = min(size / h, size / w)
        new_w, new_h = max(round(w * r), 1), max(round(h * r), 1)
        dw, dh = size - new_w, size - new_h
        if self.dynamic:
            dw, dh = dw % self.stride, dh % self.stride
        dw, dh = dw / 2, dh / 2
        img = rgb if (w, h) == (new_w, new_h) else cv2.resize(rgb, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
        top, bottom, left, right = round(dh - 0.1), round(dh + 0.1), round(dw - 0.1), round(dw + 0.1)
        img = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(PAD_VALUE,) * 3)
        x = np.ascontiguousarray(img.transpose(2, 0, 1))[None].astype(np.float32)
        x /= np.float32(255)
        return x, img.shape[:2]


def _nms(pred: np.ndarray, conf: float) -> np.ndarray:
    """(4 + classes, anchors) raw predictions to (n, 6) rows (x0, y0, x1, y1, confidence,
    class), each box's best class above `conf`, per-class NMS at IoU 0.7."""
    x = pred[:, pred[4:].max(axis=0) > conf].T
    if not len(x):
        return np.zeros((0, 6), np.float32)
    xy, half = x[:, :2], x[:, 2:4] / 2
    cls = x[:, 4:].argmax(axis=1)
    rows = np.column_stack([xy - half, xy + half, x[np.arange(len(x)), 4 + cls], cls.astype(np.float32)])
    if len(rows) > MAX_NMS:
        rows = rows[np.argsort(-rows[:, 4], kind="stable")[:MAX_NMS]]
    kept = _suppress(rows[:, :4] + rows[:, 5:6] * CLASS_OFFSET_PX, rows[:, 4], IOU)
    return rows[kept[:MAX_DET]]


def _suppress(boxes: np.ndarray, scores: np.ndarray, iou: float) -> np.ndarray:
    """Greedy NMS as torchvision's CPU kernel does it: by falling score, a box removes the
    later ones overlapping it by more than `iou` (float32 areas, the threshold compared in
    double precision)."""
    order = np.argsort(-scores, kind="stable")
    x0, y0, x1, y1 = boxes[order].T
    area = (x1 - x0) * (y1 - y0)
    suppressed = np.zeros(len(order), bool)
    kept = []
    for i in range(len(order)):
        if suppressed[i]:
            continue
        kept.append(order[i])
        w = np.maximum(np.float32(0), np.minimum(x1[i], x1[i + 1 :]) - np.maximum(x0[i], x0[i + 1 :]))
        h = np.maximum(np.float32(0), np.minimum(y1[i], y1[i + 1 :]) - np.maximum(y0[i], y0[i + 1 :]))
        inter = w * h
        overlap = inter / (area[i] + area[i + 1 :] - inter)
        suppressed[i + 1 :] |= overlap.astype(np.float64) > iou
    return np.array(kept, int)


def _scale_boxes(input_shape: tuple[int, int], xyxy: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray:
    """Boxes at the model's input back to the image's pixels (the letterbox undone), clipped."""
    gain = min(input_shape[0] / image_shape[0], input_shape[1] / image_shape[1])
    new_h, new_w = (max(round(s * gain), 1) for s in image_shape)
    pad_x, pad_y = round((input_shape[1] - new_w) / 2 - 0.1), round((input_shape[0] - new_h) / 2 - 0.1)
    xyxy[:, [0, 2]] = (xyxy[:, [0, 2]] - pad_x) / (new_w / image_shape[1])
    xyxy[:, [1, 3]] = (xyxy[:, [1, 3]] - pad_y) / (new_h / image_shape[0])
    xyxy[:, [0, 2]] = xyxy[:, [0, 2]].clip(0, image_shape[1])
    xyxy[:, [1, 3]] = xyxy[:, [1, 3]].clip(0, image_shape[0])
    return xyxy
