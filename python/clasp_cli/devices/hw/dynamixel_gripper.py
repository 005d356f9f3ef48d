"""The Gripper port on the Dynamixel bus: two XC330 fingers in current-based position mode
and two XC330 bands in velocity mode."""

from __future__ import annotations

import numpy as np

from ...errors import DeviceError
from ..ports import GripperState
from .dynamixel import DynamixelBus, ServoSpec
from .dynamixel_tables import CURRENT_UNIT_A, model

FINGERS, BANDS = ("finger_left", "finger_right"), ("band_left", "band_right")


def servo_specs(robot_model, names) -> list[ServoSpec]:
    """The robot file's bus entries as driver specs."""
    return [ServoSpec(s.name, s.id, model(s.model), s.mode, s.scale) for s in robot_model.bus.servos if s.name in names]


class DynamixelGripper:
    def __init__(self, bus: DynamixelBus, clock):
        self.bus, self.clock = bus, clock

    def state(self) -> GripperState:
        fb = self.bus.feedback([*FINGERS, *BANDS])
        return GripperState(
            self.clock.now(),
            np.array([fb[f].position for f in FINGERS]),
            np.array([fb[f].current_a for f in FINGERS]),
            np.array([fb[b].velocity for b in BANDS]),
        )

    def set_fingers(self, position_m: np.ndarray, current_limit_a: np.ndarray) -> None:
        pos = np.clip(np.asarray(position_m, float), 0.0, None)
        self.bus.write_goals(
            "goal_current", {f: max(0, int(round(c / CURRENT_UNIT_A))) for f, c in zip(FINGERS, current_limit_a)}
        )
        self.bus.write_goals("goal_position", {f: self.bus.ticks(f, p) for f, p in zip(FINGERS, pos)})

    def set_bands(self, velocity_m_s: np.ndarray) -> None:
        self.bus.write_goals("goal_velocity", {b: self.bus.velocity_units(b, v) for b, v in zip(BANDS, velocity_m_s)})

    def relax(self) -> None:
        """The gripper's servos only: the arm's on the same bus go on holding."""
        self.bus.safe_stop([*FINGERS, *BANDS])

    def recover(self, servo: str) -> None:
        if servo not in (*FINGERS, *BANDS):
            raise DeviceError(f"{servo} is not one of the gripper's servos")
        self.bus.recover(servo)
