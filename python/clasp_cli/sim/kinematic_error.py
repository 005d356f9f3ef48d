"""The simulator's arm is not the robot file: a hand-built arm differs from its CAD table.

The simulator builds the arm it steps and renders from the robot file with a seeded error
drawn here, while every command goes on believing the file; so each tool that trusts the
nominal kinematics meets the error a real robot has (`clasp calib kinematics` is the tool that
finds it). Drawn per DH row, each a normal of the stated 1-sigma:

- joint zero offsets (theta of a revolute joint, d of the prismatic one): SIGMA_ZERO_RAD and
  SIGMA_ZERO_M. The steppers home on limit switches, the Dynamixel horns sit on splines; where
  a switch or a horn sits against the joint's zero is set at assembly, by eye against a mark,
  which is good to a few tenths of a degree (0.25 deg is 0.3 mm on a 70 mm horn).
- link lengths and offsets (a, and d of a revolute joint): SIGMA_LENGTH_M. The links are cut
  aluminium profiles and printed brackets; +/-0.5 mm per part is ordinary shop tolerance.
- axis misalignments (alpha, and theta of the prismatic joint, which turns its slide about the
  previous axis): SIGMA_TILT_RAD. A bearing seat 0.1 mm out across a 40 mm housing tilts its
  axis by 0.14 deg.
- the azimuth's timing-belt ratio (calib/robot.yaml calls its 1.0 a placeholder):
  SIGMA_BELT. A belt's pitch line does not sit exactly where the pulleys' tooth counts put
  it; 0.3% of ratio is 0.2 deg at the azimuth's 65 deg limit.
The magnitudes are reasoned from part tolerances, not measured on this arm; together they put
the tool some millimetres from where the file says (docs/simulator.md has the figure), the
uncalibrated accuracy of a hand-built arm of this size.

A belt-ratio error is a gain between what the encoder reports and how far the joint turned:
q_true = gain * q_reported. The world applies it at its joints (sim/world.py), so the motor
side, the profile and every reading stay in the robot file's units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..robot import Robot
from ..robot.model import RobotModel

SIGMA_ZERO_RAD = math.radians(0.25)
SIGMA_ZERO_M = 0.0005
SIGMA_LENGTH_M = 0.0005
SIGMA_TILT_RAD = math.radians(0.15)
SIGMA_BELT = 0.003
BELT_JOINT = "azimuth"  # the one joint on a timing belt (calib/robot.yaml's steppers)


@dataclass(frozen=True)
class SimulatedArm:
    """The arm the simulator steps: its true DH table and the joints' gains (true = gain x reported)."""

    robot: Robot
    gain: np.ndarray  # (6,)
    seed: int | None  # None: the robot file exactly

    def true_q(self, q_reported: np.ndarray) -> np.ndarray:
        return self.gain * np.asarray(q_reported, float)

    def reported_q(self, q_true: np.ndarray) -> np.ndarray:
        return np.asarray(q_true, float) / self.gain


def exact_arm(robot: Robot) -> SimulatedArm:
    return SimulatedArm(robot, np.ones(len(robot.model.joints)), None)


def true_model(model: RobotModel, seed: int) -> tuple[RobotModel, np.ndarray]:
    """The robot file's model with the error of `seed`, and the joints' gains."""
    rng = np.random.default_rng([seed, 0xD4E7])
    joints, gain = [], np.ones(len(model.joints))
    for i, j in enumerate(model.joints):
        zero, length, tilt_a, tilt_b = rng.normal(size=4)
        if j.type == "revolute":
            row = replace(
                j,
                theta=j.theta + zero * SIGMA_ZERO_RAD,
                d=j.d + length * SIGMA_LENGTH_M,
                a=j.a + rng.normal() * SIGMA_LENGTH_M,
                alpha=j.alpha + tilt_a * SIGMA_TILT_RAD,
            )
        else:
            row = replace(
                j,
                theta=j.theta + tilt_b * SIGMA_TILT_RAD,
                d=j.d + zero * SIGMA_ZERO_M,
                a=j.a + length * SIGMA_LENGTH_M,
                alpha=j.alpha + tilt_a * SIGMA_TILT_RAD,
            )
        if j.name == BELT_JOINT:
            gain[i] = 1.0 + rng.normal() * SIGMA_BELT
            # the joint's travel in true angle: the limit switches stop the motor, not the joint
            row = replace(row, lower=row.lower * gain[i], upper=row.upper * gain[i])
        joints.append(row)
    return replace(model, joints=tuple(joints)), gain


def simulated_arm(nominal: Robot, seed: int | None, believed: Robot | None = None) -> SimulatedArm:
    """The arm the simulator builds from a nominal robot file (exact with no seed), read
    through the believed file's gearing: where a calibrated file changes a joint's gearing (a
    stepper's belt, the extension servo's mm_per_rad), the joint moves by the nominal gearing
    and reports by the believed one."""
    if seed is None:
        arm = exact_arm(nominal)
    else:
        model, gain = true_model(nominal.model, seed)
        arm = SimulatedArm(Robot(model), gain, seed)
    if believed is None:
        return arm
    return replace(arm, gain=arm.gain * _gearing_ratio(nominal.model, believed.model))


def _gearing_ratio(nominal: RobotModel, believed: RobotModel) -> np.ndarray:
    """Per joint: how much further it truly moves per unit reported under the believed gearing
    than under the nominal (a stepper joint counts steps; a servo joint scales its angle)."""
    steps = [{j.name: j.steps_per_rev for j in m.steppers.joints} for m in (nominal, believed)]
    scale = [{s.name: s.scale for s in m.bus.servos} for m in (nominal, believed)]
    ratio = []
    for j in nominal.joints:
        if j.name in steps[0]:
            ratio.append(steps[1].get(j.name, steps[0][j.name]) / steps[0][j.name])
        elif j.name in scale[0]:
            ratio.append(scale[0][j.name] / scale[1].get(j.name, scale[0][j.name]))
        else:
            ratio.append(1.0)
    return np.array(ratio)
