"""The gripper's four XC330 servos emulated with the gripper bench's physics behind them:
goal positions, goal currents and band velocities written on the wire drive the bench; its
finger travel and motor currents come back as Present Position and Present Current."""

from __future__ import annotations

import numpy as np

from ...devices.hw.dynamixel import RAD_PER_TICK, RAD_S_PER_UNIT
from ...devices.hw.dynamixel_tables import TICKS_PER_REV, model
from ..gripper_physics import GripperBench
from .dynamixel_chain import DynamixelChain, EmulatedServo

ZERO = TICKS_PER_REV // 2


class BenchPlant:
    def __init__(self, bench: GripperBench, robot_model, ids: dict[str, int]):
        self.bench, self.ids = bench, ids
        self.finger_scale = robot_model.gripper.finger_m_per_rad
        self.band_scale = robot_model.gripper.band_m_per_rad

    def __call__(self, servos: list[EmulatedServo], dt: float) -> None:
        by = {s.id: s for s in servos}
        fingers = [by[self.ids[n]] for n in ("finger_left", "finger_right")]
        bands = [by[self.ids[n]] for n in ("band_left", "band_right")]
        on = [bool(s.get("torque_enable")) for s in fingers]
        goal = np.array([(s.get("goal_position") - ZERO) * RAD_PER_TICK * self.finger_scale if t else 0.0
                         for s, t in zip(fingers, on)])
        current = np.array([s.get("goal_current") * 0.001 if t else 0.0 for s, t in zip(fingers, on)])
        self.bench.set_fingers(np.clip(goal, 0.0, None), np.where(on, current, self.bench.mu_true))
        speed = max(abs(s.get("goal_velocity")) * RAD_S_PER_UNIT * self.band_scale if s.get("torque_enable") else 0.0
                    for s in bands)
        self.bench.set_bands(speed)
        self.bench.step(dt)
        travel, amps = self.bench.finger_position(), self.bench.finger_current()
        for s, x, a in zip(fingers, travel, amps):
            s.set_present("present_position", int(round(x / self.finger_scale / RAD_PER_TICK)) + ZERO)
            s.set_present("present_current", int(round(a * 1000)))
        for s in bands:
            s.set_present("present_velocity", int(round(speed / self.band_scale / RAD_S_PER_UNIT)) if speed else 0)


def gripper_chain(robot_model, bench: GripperBench) -> DynamixelChain:
    entries = {s.name: s for s in robot_model.bus.servos}
    names = ("finger_left", "finger_right", "band_left", "band_right")
    servos = [EmulatedServo(entries[n].id, model(entries[n].model)) for n in names]
    return DynamixelChain(servos, BenchPlant(bench, robot_model, {n: entries[n].id for n in names}))
