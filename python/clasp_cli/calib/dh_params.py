"""The arm's kinematic parameters as unknowns: which DH values a calibration may change, the
changed table as a robot model, and its batched forward kinematics (robot/chain.py).

A parameter is a correction to one value of a DH row (theta, d, a, alpha; calib/robot.yaml's
convention) or to a joint's gain: the joint turns (1 + gain) times as far as its encoder says.
Gains are for the joints whose gearing is a belt (the steppers' `belt`, the extension's
`mm_per_rad`): their ratio is measured, not counted in teeth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..robot.chain import Chain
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


def changed_chain(model: RobotModel, params: list[Param], delta: np.ndarray) -> Chain:
    return Chain.of(*changed_model(model, params, delta))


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
