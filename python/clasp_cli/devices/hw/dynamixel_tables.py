"""Dynamixel Protocol 2.0 control tables of the servos on this robot (ROBOTIS e-Manual).

The X-series share addresses; what differs is which items exist and which operating modes a
model accepts. XC430 and 2XC430 have no current sensing: address 126 is Present Load there
(0.1 % per unit), never a current; Current Limit and Goal Current exist on the XC330 only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import ConfigError


@dataclass(frozen=True)
class Item:
    address: int
    size: int
    eeprom: bool = False
    writable: bool = True
    signed: bool = False


ITEMS = {
    "model_number": Item(0, 2, True, False),
    "firmware_version": Item(6, 1, True, False),
    "id": Item(7, 1, True),
    "baud_rate": Item(8, 1, True),
    "return_delay_time": Item(9, 1, True),
    "drive_mode": Item(10, 1, True),
    "operating_mode": Item(11, 1, True),
    "homing_offset": Item(20, 4, True, signed=True),
    "current_limit": Item(38, 2, True),
    "velocity_limit": Item(44, 4, True),
    "max_position_limit": Item(48, 4, True),
    "min_position_limit": Item(52, 4, True),
    "shutdown": Item(63, 1, True),
    "torque_enable": Item(64, 1),
    "led": Item(65, 1),
    "status_return_level": Item(68, 1),
    "hardware_error_status": Item(70, 1, writable=False),
    "bus_watchdog": Item(98, 1, signed=True),  # 20 ms units; 0 off, -1 tripped (goals read-only until 0 is written)
    "goal_current": Item(102, 2, signed=True),
    "goal_velocity": Item(104, 4, signed=True),
    "profile_acceleration": Item(108, 4),
    "profile_velocity": Item(112, 4),
    "goal_position": Item(116, 4, signed=True),
    "moving": Item(122, 1, writable=False),
    "present_current": Item(126, 2, writable=False, signed=True),  # Present Load on XC430 / 2XC430
    "present_velocity": Item(128, 4, writable=False, signed=True),
    "present_position": Item(132, 4, writable=False, signed=True),
    "present_input_voltage": Item(144, 2, writable=False),
    "present_temperature": Item(146, 1, writable=False),
}
TABLE_SIZE = 147
# Sync read block: Present Current/Load, Velocity, Position (126..135).
FEEDBACK_ADDRESS, FEEDBACK_SIZE = 126, 10

GOALS = ("goal_current", "goal_velocity", "goal_position")
BUS_WATCHDOG_UNIT_S = 0.020
BUS_WATCHDOG_TRIPPED = -1

MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED, MODE_CURRENT_POSITION, MODE_PWM = 0, 1, 3, 4, 5, 16
TICKS_PER_REV = 4096
VELOCITY_UNIT_RPM = 0.229
RAD_S_PER_UNIT = VELOCITY_UNIT_RPM * 2 * math.pi / 60  # Present Velocity's unit at the horn
ACCEL_UNIT_REV_MIN2 = 214.577  # Profile Acceleration: rev/min^2 per unit
CURRENT_UNIT_A = 0.001  # XC330: 1 mA per unit
LOAD_UNIT = 0.001  # XC430: 0.1 % of the maximum per unit

# Hardware Error Status bits
HW_INPUT_VOLTAGE, HW_OVERHEATING, HW_ENCODER, HW_ELECTRICAL_SHOCK, HW_OVERLOAD = 0, 2, 3, 4, 5
HW_ERROR_NAMES = {
    HW_INPUT_VOLTAGE: "input voltage",
    HW_OVERHEATING: "overheating",
    HW_ENCODER: "motor encoder",
    HW_ELECTRICAL_SHOCK: "electrical shock",
    HW_OVERLOAD: "overload",
}


@dataclass(frozen=True)
class Model:
    name: str
    number: int
    modes: tuple[int, ...]
    has_current: bool

    def has(self, item: str) -> bool:
        return self.has_current or item not in ("current_limit", "goal_current")


MODELS = {
    m.name: m
    for m in (
        Model(
            "XC330-M288",
            1240,
            (MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED, MODE_CURRENT_POSITION, MODE_PWM),
            True,
        ),
        Model("XC430-W150", 1070, (MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED, MODE_PWM), False),
        Model("2XC430-W250", 1160, (MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED, MODE_PWM), False),
    )
}
MODEL_BY_NUMBER = {m.number: m for m in MODELS.values()}


def model(name: str) -> Model:
    if name not in MODELS:
        raise ConfigError(f"unknown Dynamixel model '{name}' (known: {', '.join(MODELS)})")
    return MODELS[name]


def hardware_errors(status: int) -> list[str]:
    return [name for bit, name in HW_ERROR_NAMES.items() if status & (1 << bit)]
