"""A DH table's forward kinematics on arrays, many configurations at once."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import RobotModel


@dataclass(frozen=True)
class Chain:
    """A DH table as arrays: rows (6, 4) of theta, d, a, alpha; which joints are revolute; signs;
    gains. The native core's forward kinematics (robot/robot.py) in NumPy, batched, for the
    calibration's many evaluations of changed tables."""

    rows: np.ndarray
    revolute: np.ndarray
    sign: np.ndarray
    gain: np.ndarray

    @classmethod
    def of(cls, model: RobotModel, gain: np.ndarray | None = None) -> Chain:
        return cls(
            np.array([[j.theta, j.d, j.a, j.alpha] for j in model.joints]),
            np.array([j.type == "revolute" for j in model.joints]),
            np.array([j.sign for j in model.joints]),
            np.ones(len(model.joints)) if gain is None else np.asarray(gain, float),
        )

    def fk(self, Q: np.ndarray) -> np.ndarray:
        """T_base_tool for each configuration, (N, 4, 4)."""
        Q = np.atleast_2d(Q)
        n = len(Q)
        T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        for i in range(len(self.rows)):
            theta, d, a, alpha = self.rows[i]
            move = self.sign[i] * self.gain[i] * Q[:, i]
            th = theta + move if self.revolute[i] else np.full(n, theta)
            dd = np.full(n, d) if self.revolute[i] else d + move
            ct, st, ca, sa = np.cos(th), np.sin(th), math.cos(alpha), math.sin(alpha)
            A = np.zeros((n, 4, 4))
            A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
            A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
            A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, dd
            A[:, 3, 3] = 1.0
            T = T @ A
        return T
