"""The gripper and a clock for a backend: the simulated bench, emulated XC330s with the bench
behind them (the real driver on a pseudo-terminal, wall time), or the real gripper."""

from __future__ import annotations

from contextlib import contextmanager

from ..errors import InputError
from ..robot.model import RobotModel
from ..sim.adapters import BenchClock, BenchGripper
from ..sim.gripper_physics import GripperBench


@contextmanager
def gripper_on(backend: str, robot_model: RobotModel, bench: GripperBench | None, port: str | None = None):
    """Yields (gripper, clock); the servos' torque is off again on the way out."""
    if backend == "sim":
        yield BenchGripper(bench), BenchClock(bench)
        return
    from ..devices.hw.clock import WallClock
    from ..devices.hw.dynamixel import DynamixelBus
    from ..devices.hw.dynamixel_gripper import BANDS, FINGERS, DynamixelGripper, servo_specs
    specs = servo_specs(robot_model, (*FINGERS, *BANDS))
    if backend == "emulated":
        from ..sim.emulators.gripper_servos import gripper_chain
        with gripper_chain(robot_model, bench) as chain:
            bus = DynamixelBus(chain.port, robot_model.bus.baud, specs)
            yield from _on_bus(bus, DynamixelGripper, WallClock)
        return
    if not port:
        raise InputError("--backend hw needs --port (the Dynamixel adapter)")
    yield from _on_bus(DynamixelBus(port, robot_model.bus.baud, specs), DynamixelGripper, WallClock)


def _on_bus(bus, gripper_type, clock_type):
    bus.connect()
    try:
        bus.configure()
        clock = clock_type()
        yield gripper_type(bus, clock), clock
    finally:
        bus.close()
