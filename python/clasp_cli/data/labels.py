"""YOLO detection label files: one `class cx cy w h` line a box, normalised to the image."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_boxes(label_file: Path, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel boxes (N, 4) as x0, y0, x1, y1 and their classes (N,); no file is no boxes."""
    rows = (
        [list(map(float, line.split())) for line in label_file.read_text().splitlines() if line.strip()]
        if label_file.is_file()
        else []
    )
    a = np.array(rows, float).reshape(-1, 5)
    boxes = np.column_stack(
        [
            (a[:, 1] - a[:, 3] / 2) * w,
            (a[:, 2] - a[:, 4] / 2) * h,
            (a[:, 1] + a[:, 3] / 2) * w,
            (a[:, 2] + a[:, 4] / 2) * h,
        ]
    )
    return boxes, a[:, 0].astype(int)


def format_boxes(boxes: np.ndarray, classes: np.ndarray, w: int, h: int) -> str:
    """The label file's text for pixel boxes in a w x h image."""
    lines = [
        f"{int(c)} {(b[0] + b[2]) / 2 / w:.6f} {(b[1] + b[3]) / 2 / h:.6f} {(b[2] - b[0]) / w:.6f} "
        f"{(b[3] - b[1]) / h:.6f}"
        for b, c in zip(boxes, classes)
    ]
    return "\n".join(lines) + ("\n" if lines else "")
