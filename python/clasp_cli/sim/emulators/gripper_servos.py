"""The gripper's four XC330 servos emulated with the simulator's gripper physics behind them:
goal positions, goal currents and band velocities written on the wire drive a simulated
Gripper port (a bench alone, or the gripper in the field world); its finger travel and motor
currents come back as Present Position and Present Current."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...devices.hw.dynamixel import RAD_PER_TICK, RAD_S_PER_UNIT
from ...devices.hw.dynamixel_gripper import BANDS, FINGERS
from ...devices.hw.dynamixel_tables import CURRENT_UNIT_A, TICKS_PER_REV, model
from ..adapters import BenchGripper
from ..gripper_physics import GripperBench
from .dynamixel_chain import DynamixelChain, EmulatedServo, profile_plant

ZERO = TICKS_PER_REV // 2


class GripperPlant:
    """Registers to a simulated Gripper port and back; `step(dt)` advances its physics."""

    def __init__(self, gripper, step: Callable[[float], None], robot_model, ids: dict[str, int]):
        self.gripper, self.step, self.ids = gripper, step, ids
        self.finger_scale = robot_model.gripper.finger_m_per_rad
        self.band_scale = robot_model.gripper.band_m_per_rad
        self.relaxed = False

    def __call__(self, servos: list[EmulatedServo], dt: float) -> None:
        by = {s.id: s for s in servos}
        fingers = [by[self.ids[n]] for n in FINGERS]
        bands = [by[self.ids[n]] for n in BANDS]
        if not any(s.get("torque_enable") for s in fingers):
            if not self.relaxed:
                self.gripper.relax()
                self.relaxed = True
        else:
            self.relaxed = False
            goal = np.array(
                [max(0.0, (s.get("goal_position") - ZERO) * RAD_PER_TICK * self.finger_scale) for s in fingers]
            )
            self.gripper.set_fingers(goal, np.array([s.get("goal_current") * CURRENT_UNIT_A for s in fingers]))
        speed = max(
            abs(s.get("goal_velocity")) * RAD_S_PER_UNIT * self.band_scale if s.get("torque_enable") else 0.0
            for s in bands
        )
        self.gripper.set_bands(np.full(2, speed))
        self.step(dt)
        st = self.gripper.state()
        for s, x, a in zip(fingers, st.finger_position, st.finger_current):
            s.set_present("present_position", int(round(x / self.finger_scale / RAD_PER_TICK)) + ZERO)
            s.set_present("present_current", int(round(a / CURRENT_UNIT_A)))
        for s, v in zip(bands, st.band_velocity):
            s.set_present("present_velocity", int(round(v / self.band_scale / RAD_S_PER_UNIT)))


def gripper_chain(robot_model, bench: GripperBench) -> DynamixelChain:
    """The four gripper servos with a bench (a cluster or a sphere) between the fingers."""
    entries = {s.name: s for s in robot_model.bus.servos}
    servos = [EmulatedServo(entries[n].id, model(entries[n].model)) for n in (*FINGERS, *BANDS)]
    return DynamixelChain(
        servos,
        GripperPlant(BenchGripper(bench), bench.step, robot_model, {n: entries[n].id for n in (*FINGERS, *BANDS)}),
    )


def robot_chain(robot_model, gripper, step: Callable[[float], None]) -> DynamixelChain:
    """All the robot's servos: the arm's on the default profile plant, the gripper's on a
    simulated Gripper port."""
    entries = {s.name: s for s in robot_model.bus.servos}
    servos = [EmulatedServo(e.id, model(e.model)) for e in entries.values()]
    gripper_ids = {n: entries[n].id for n in (*FINGERS, *BANDS)}
    plant = GripperPlant(gripper, step, robot_model, gripper_ids)

    def both(all_servos, dt):
        profile_plant([s for s in all_servos if s.id not in gripper_ids.values()], dt)
        plant([s for s in all_servos if s.id in gripper_ids.values()], dt)

    return DynamixelChain(servos, both)
