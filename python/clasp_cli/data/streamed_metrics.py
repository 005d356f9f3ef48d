"""Detection metrics gathered one image at a time, so that an evaluation holds one frame and its
boxes however large the frames or the input size: each image's predictions are matched to its
labels as Ultralytics' validator matches them (per IoU threshold 0.50:0.05:0.95, same class, the
best overlaps first, one to one), and only the matches, confidences and classes are kept. The
AP and the P/R/F1 at max F1 come from Ultralytics' ap_per_class, as `clasp detect eval`'s
published table does."""

from __future__ import annotations

import numpy as np

from ..perception.detections import CLASSES
from .evaluation import confusion, iou, per_true_column, table

IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)


def matched(pred_boxes, pred_cls, true_boxes, true_cls) -> np.ndarray:
    """(n_pred, 10) bool: prediction k is a true positive at IoU threshold j."""
    pb, tb = np.asarray(pred_boxes, float).reshape(-1, 4), np.asarray(true_boxes, float).reshape(-1, 4)
    out = np.zeros((len(pb), len(IOU_THRESHOLDS)), bool)
    if not len(pb) or not len(tb):
        return out
    overlaps = iou(tb, pb) * (np.asarray(true_cls)[:, None] == np.asarray(pred_cls)[None, :])
    for j, t in enumerate(IOU_THRESHOLDS):
        gt, pr = np.nonzero(overlaps >= t)
        if not len(gt):
            continue
        order = np.argsort(-overlaps[gt, pr], kind="stable")
        gt, pr = gt[order], pr[order]
        _, first = np.unique(pr, return_index=True)  # each prediction its best truth
        gt, pr = gt[first], pr[first]
        order = np.argsort(-overlaps[gt, pr], kind="stable")
        gt, pr = gt[order], pr[order]
        _, first = np.unique(gt, return_index=True)  # each truth its best remaining prediction
        out[pr[first], j] = True
    return out


class StreamedMetrics:
    """Feed it image by image (add), then read the table (result)."""

    def __init__(self, confusion_conf: float):
        self.confusion_conf = confusion_conf
        self.tp, self.conf, self.pred_cls, self.true_cls = [], [], [], []
        self.images = 0
        self.images_with = np.zeros(len(CLASSES), int)
        self.counts = np.zeros((len(CLASSES) + 1, len(CLASSES) + 1), int)

    def add(self, pred_boxes, pred_cls, pred_conf, true_boxes, true_cls) -> None:
        pred_cls, pred_conf, true_cls = (np.asarray(a).reshape(-1) for a in (pred_cls, pred_conf, true_cls))
        self.tp.append(matched(pred_boxes, pred_cls, true_boxes, true_cls))
        self.conf.append(pred_conf.astype(float))
        self.pred_cls.append(pred_cls.astype(int))
        self.true_cls.append(true_cls.astype(int))
        self.images += 1
        self.images_with += np.bincount(np.unique(true_cls), minlength=len(CLASSES))[: len(CLASSES)]
        confident = pred_conf >= self.confusion_conf
        boxes = np.asarray(pred_boxes, float).reshape(-1, 4)[confident]
        self.counts += confusion(boxes, pred_cls[confident], true_boxes, true_cls)

    def result(self) -> dict:
        from ultralytics.utils.metrics import ap_per_class

        tp, conf = np.concatenate(self.tp), np.concatenate(self.conf)
        pred_cls, true_cls = np.concatenate(self.pred_cls), np.concatenate(self.true_cls)
        p, r, ap50, ap = (np.zeros(len(CLASSES)) for _ in range(4))
        if len(true_cls):
            _, _, p_c, r_c, _, ap_c, present, *_ = ap_per_class(tp, conf, pred_cls, true_cls)
            for j, c in enumerate(present.astype(int)):
                p[c], r[c], ap50[c], ap[c] = p_c[j], r_c[j], ap_c[j, 0], ap_c[j].mean()
        instances = np.bincount(true_cls, minlength=len(CLASSES))[: len(CLASSES)]
        return {
            "classes": table(p, r, ap50, ap, instances, self.images_with, self.images),
            "confusion_counts": self.counts.tolist(),
            "confusion_per_true": per_true_column(self.counts).tolist(),
            "confusion_conf": self.confusion_conf,
        }

    def recall_at(self, floor: float, cls: int) -> float:
        """The share of class `cls`'s labels found (IoU >= 0.5) by a box at or above `floor`."""
        tp, conf = np.concatenate(self.tp), np.concatenate(self.conf)
        pred_cls, true_cls = np.concatenate(self.pred_cls), np.concatenate(self.true_cls)
        n = int(np.count_nonzero(true_cls == cls))
        return float(np.count_nonzero(tp[:, 0] & (conf >= floor) & (pred_cls == cls)) / n) if n else 0.0
