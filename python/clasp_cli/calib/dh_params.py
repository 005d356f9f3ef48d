"""The arm's kinematic parameters as unknowns: which DH values a calibration may change, the
forward kinematics of many configurations at once for a changed table, and the changed table
as a robot model.

A parameter is a correction to one value of a DH row (theta, d, a, alpha; calib/robot.yaml's
convention) or to a joint's gain: the joint turns (1 + gain) times as far as its encoder says.
Gains are for the joints whose gearing is a belt (the steppers' `belt`, the extension's
`mm_per_rad`): their ratio is measured, not counted in teeth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..robot.model import RobotModel

FIELDS = ("theta", "d", "a", "alpha")
GAIN = "gain"
# The size of error a hand-built arm's table may carry: what a parameter's information is
# measured against when judging whether the poses determine it.
PRIOR = {"theta": math.radians(0.5), "alpha": math.radians(0.5), "d": 0.001, "a": 0.001, GAIN: 0.005}
PARAM_SETS = ("offsets", "dh", "full")


@dataclass(frozen=True)
class Param:
    joint: int
    field: str  # theta | d | a | alpha | gain
    name: str  # "<joint>.<key>" with the robot file's key: elevation.theta_offset_deg

    @property
    def unit(self) -> str:
        return {"theta": "deg", "alpha": "deg", "d": "mm", "a": "mm", GAIN: "ppm"}[self.field]

    @property
    def per_unit(self) -> float:
        """SI per display unit."""
        return {"deg": math.radians(1), "mm": 1e-3, "ppm": 1e-6}[self.unit]

    @property
    def prior(self) -> float:
        return PRIOR[self.field]


FILE_KEY = {"theta": "theta_offset_deg", "d": "d_mm", "a": "a_mm", "alpha": "alpha_deg"}


def _zero_field(joint_type: str) -> str:
    return "theta" if joint_type == "revolute" else "d"


def belt_joints(model: RobotModel) -> list[int]:
    """The joints with a belt in their gearing: the steppers' joints and prismatic servo joints."""
    steppers = {j.name for j in model.steppers.joints}
    prismatic_servos = {s.name for s in model.bus.servos if s.name in {j.name for j in model.joints}}
    return [
        i
        for i, j in enumerate(model.joints)
        if j.name in steppers or (j.type == "prismatic" and j.name in prismatic_servos)
    ]


def parameters(model: RobotModel, which: str) -> list[Param]:
    """offsets: each joint's zero; dh: every value of every row; full: dh and the belts' gains."""
    if which not in PARAM_SETS:
        raise ValueError(f"--params must be one of {', '.join(PARAM_SETS)}, got {which!r}")
    out = []
    for i, j in enumerate(model.joints):
        fields = (_zero_field(j.type),) if which == "offsets" else FIELDS
        out += [Param(i, f, f"{j.name}.{FILE_KEY[f]}") for f in fields]
    if which == "full":
        out += [Param(i, GAIN, f"{model.joints[i].name}.gain_ppm") for i in belt_joints(model)]
    return out


@dataclass(frozen=True)
class Chain:
    """A DH table as arrays: rows (6, 4) of theta, d, a, alpha; which joints are revolute; signs;
    gains. The batched forward kinematics is the native core's (robot/robot.py) in NumPy, for
    the calibration's many evaluations of changed tables."""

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

    @classmethod
    def changed(cls, model: RobotModel, params: list[Param], delta: np.ndarray) -> Chain:
        return cls.of(*changed_model(model, params, delta))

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


def changed_model(model: RobotModel, params: list[Param], delta: np.ndarray) -> tuple[RobotModel, np.ndarray]:
    """The model with the corrections applied to its rows, and each joint's gain (1 + correction)."""
    joints = list(model.joints)
    gain = np.ones(len(joints))
    for p, v in zip(params, delta):
        if p.field == GAIN:
            gain[p.joint] += v
        else:
            joints[p.joint] = replace(joints[p.joint], **{p.field: getattr(joints[p.joint], p.field) + v})
    return replace(model, joints=tuple(joints)), gain
