"""The oracle detector: boxes from the simulator's segmentation labels, with the learned
detector's misses and class confusions at configurable rates (defaults: SPEC 4's confusion
matrix on the test split), so that geometry can be judged apart from the detector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..devices.ports import CameraFrame
from ..errors import InputError
from .detections import Detection


@dataclass(frozen=True)
class OracleRates:
    miss_mature: float = 0.20  # SPEC 4: 20% of mature go to background
    miss_immature: float = 0.25  # 25% of immature
    confuse_mature: float = 0.03  # 3% of mature predicted immature
    confuse_immature: float = 0.03  # 3% of immature predicted mature

    def __post_init__(self):
        for name in ("miss_mature", "miss_immature", "confuse_mature", "confuse_immature"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise InputError(f"oracle rate {name} must be within [0, 1], got {v}")
        if self.miss_mature + self.confuse_mature > 1 or self.miss_immature + self.confuse_immature > 1:
            raise InputError("a class's miss and confusion rates add up to more than 1")


class OracleDetector:
    def __init__(self, rates: OracleRates = OracleRates(), seed: int = 0):
        self.rates = rates
        self.rng = np.random.default_rng([seed, 0x0AC1])

    def detect(self, frame: CameraFrame, window: tuple[int, int, int, int] | None = None) -> list[Detection]:
        """The labels' boxes with misses and confusions drawn; within `window` (x0, y0, x1,
        y1, inclusive), those whose centre lies in it."""
        if "labels" not in frame.extra:
            raise InputError("the oracle detector needs a simulator frame (segmentation labels)")
        out = []
        for lab in frame.extra["labels"]:
            if window is not None and not (
                window[0] <= (lab.box[0] + lab.box[2]) / 2 <= window[2]
                and window[1] <= (lab.box[1] + lab.box[3]) / 2 <= window[3]
            ):
                continue
            miss, confuse = (
                (self.rates.miss_mature, self.rates.confuse_mature)
                if lab.mature
                else (self.rates.miss_immature, self.rates.confuse_immature)
            )
            draw = self.rng.random()
            if draw < miss:
                continue
            cls = int(lab.mature)
            if draw < miss + confuse:
                cls = 1 - cls
            out.append(Detection(lab.box, cls, float(0.5 + 0.5 * lab.visible_fraction), lab.berry))
        return out
