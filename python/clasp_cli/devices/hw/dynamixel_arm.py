"""The arm's Dynamixel joints (the extension and the wrist) on the bus, in the robot file's
joint units, with the actuators' speed and acceleration limits as the servos' profiles. The
azimuth and elevation are steppers on the Arduino (the firmware's stepper link); the Arm port
joins the two."""

from __future__ import annotations

import math

import numpy as np

from .dynamixel import DynamixelBus
from .dynamixel_tables import ACCEL_UNIT_REV_MIN2, VELOCITY_UNIT_RPM


class DynamixelJoints:
    def __init__(self, bus: DynamixelBus, robot_model):
        self.bus = bus
        joints = {j.name: (i, j) for i, j in enumerate(robot_model.joints)}
        self.names = [s.name for s in robot_model.bus.servos if s.name in joints]
        self.index = {n: joints[n][0] for n in self.names}
        self.limits = {n: (joints[n][1].lower, joints[n][1].upper) for n in self.names}
        self.actuators = {n: robot_model.actuators[joints[n][0]] for n in self.names}

    def configure(self) -> None:
        """Modes, then each servo's profile from its joint's speed and acceleration limits."""
        self.bus.configure()
        vel, acc = {}, {}
        for n in self.names:
            a, scale = self.actuators[n], self.bus.servos[n].scale
            rev_s = a.max_speed / scale / (2 * math.pi)
            vel[n] = max(1, int(rev_s * 60 / VELOCITY_UNIT_RPM))
            acc[n] = max(1, int(a.max_accel / scale / (2 * math.pi) * 3600 / ACCEL_UNIT_REV_MIN2))
        self.bus.write_goals("profile_acceleration", acc)
        self.bus.write_goals("profile_velocity", vel)

    def state(self) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
        """Positions, velocities, and loads at the joint (N m or N: Present Load as a
        fraction of the servo's maximum, times the robot file's stall effort at the joint)."""
        fb = self.bus.feedback(self.names)
        loads = {n: fb[n].load * self.actuators[n].stall_effort if fb[n].load is not None else math.nan for n in fb}
        return {n: fb[n].position for n in self.names}, {n: fb[n].velocity for n in self.names}, loads

    def command(self, targets: dict[str, float]) -> dict[str, float]:
        """Goal positions, clipped to the joint limits; returns what was sent."""
        sent = {n: float(np.clip(v, *self.limits[n])) for n, v in targets.items()}
        self.bus.write_goals("goal_position", {n: self.bus.ticks(n, v) for n, v in sent.items()})
        return sent

    def hold(self) -> None:
        """Stop where they are."""
        positions, _, _ = self.state()
        self.command(positions)
