"""Sliced inference for small, dense berries (the global camera's): SAHI cuts the image into
overlapping square slices, each goes through the detector at the model's input scale, and the
boxes found on either side of a slice border are merged into one (SAHI's greedy non-maximum
merging by intersection over the smaller box).

The detector is this project's own (OnnxYolo on ONNX Runtime, or Ultralytics' predictor on a
.pt: anything with `boxes(rgb, imgsz, conf)`), handed to SAHI through its DetectionModel
interface, so that a sliced frame gets the same letterboxing, NMS and floor as a whole one."""

from __future__ import annotations

import numpy as np
from sahi.models.base import DetectionModel
from sahi.predict import get_sliced_prediction
from sahi.prediction import ObjectPrediction
from sahi.utils.compatibility import fix_full_shape_list, fix_shift_amount_list

from .detections import CLASSES

OVERLAP = 0.2  # of a slice's side, shared with its neighbour: a berry cut by one border is whole in the next
MERGE_METRIC, MERGE_THRESHOLD = "IOS", 0.5  # SAHI's defaults: half of the smaller box covered is one berry


class _SahiModel(DetectionModel):
    """A detector with `boxes(rgb, imgsz, conf)` as SAHI's DetectionModel."""

    def __init__(self, model, imgsz: int, conf: float):
        super().__init__(
            model=model,
            confidence_threshold=conf,
            image_size=imgsz,
            category_mapping={str(k): name for k, name in enumerate(CLASSES)},
        )

    def set_device(self, device=None) -> None:
        self.device = "cpu"  # SAHI's own asks PyTorch for one; ONNX Runtime sessions keep to the CPU here

    def set_model(self, model, **kwargs) -> None:
        self.model = model

    def perform_inference(self, image: np.ndarray) -> None:
        rgb = np.ascontiguousarray(image)
        self._original_predictions = self.model.boxes(rgb, self.image_size, self.confidence_threshold)

    def _create_object_prediction_list_from_original_predictions(self, shift_amount_list=None, full_shape_list=None):
        shift = fix_shift_amount_list(shift_amount_list or [[0, 0]])[0]
        full = fix_full_shape_list(full_shape_list)
        xyxy, cls, conf = self._original_predictions
        self._object_prediction_list_per_image = [
            [
                ObjectPrediction(
                    bbox=[float(v) for v in box],
                    category_id=int(c),
                    category_name=CLASSES[int(c)],
                    score=float(s),
                    shift_amount=shift,
                    full_shape=full[0] if full else None,
                )
                for box, c, s in zip(xyxy, cls, conf)
                if box[2] > box[0] and box[3] > box[1]  # SAHI refuses empty boxes
            ]
        ]


def sliced_boxes(
    model, rgb: np.ndarray, slice_px: int, imgsz: int, conf: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xyxy boxes in the image's pixels, class ids, confidences), as `model.boxes` gives them,
    from `slice_px`-square slices of `rgb`, each at input size `imgsz`, merged across borders."""
    result = get_sliced_prediction(
        rgb,
        _SahiModel(model, imgsz, conf),
        slice_height=slice_px,
        slice_width=slice_px,
        overlap_height_ratio=OVERLAP,
        overlap_width_ratio=OVERLAP,
        perform_standard_pred=False,  # no whole-image pass: that is what slicing replaces
        postprocess_type="GREEDYNMM",
        postprocess_match_metric=MERGE_METRIC,
        postprocess_match_threshold=MERGE_THRESHOLD,
        postprocess_class_agnostic=False,
        verbose=0,
    )
    found = result.object_prediction_list
    xyxy = np.array([p.bbox.to_xyxy() for p in found], float).reshape(-1, 4)
    cls = np.array([p.category.id for p in found], int)
    score = np.array([p.score.value for p in found], float)
    order = np.argsort(-score, kind="stable")
    return xyxy[order], cls[order], score[order]
