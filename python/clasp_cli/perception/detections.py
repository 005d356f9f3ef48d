"""What a detector gives per frame: berry boxes with a class and a score."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ..devices.ports import CameraFrame

CLASSES = ("immature", "mature")


@dataclass(frozen=True)
class Detection:
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (pixels, inclusive)
    cls: int  # 0 immature, 1 mature
    score: float
    berry: int = -1  # the simulator's berry id (ground truth, for evaluation only); -1 unknown


class Detector(Protocol):
    def detect(self, frame: CameraFrame, window: tuple[int, int, int, int] | None = None) -> list[Detection]:
        """Boxes in the frame, or in its window (x0, y0, x1, y1, inclusive pixels) alone."""


@dataclass(frozen=True)
class CameraDetectors:
    """The detector each camera's frames go through: one object may serve both, or each camera
    its own input size (berries are a few pixels wide in the global view, tens up close)."""

    global_camera: Detector
    eye_in_hand: Detector
