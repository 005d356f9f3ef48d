"""The devices of one stop, whichever backend provides them, and the simulator's truth where
there is one (for scoring only: nothing in the loop's decisions reads it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..devices.ports import Arm, Camera, Clock, Gripper
from ..errors import InputError
from ..robot import Robot
from ..site import Site

BACKENDS = ("sim", "emulated", "hw")


@dataclass
class StopDevices:
    stop: int
    arm: Arm
    gripper: Gripper
    global_camera: Camera
    eye_camera: Camera
    clock: Clock
    vision_count: Callable[[], int]   # mature berries the eye-in-hand view counts on the gripped cluster
    truth: object | None = None       # the simulator's Field
    picked: set | None = None         # berry ids in the net (simulator)
    close: Callable[[], None] = lambda: None


class SimBackend:
    """Each stop a fresh simulated world of the site's field at (seed, stop)."""

    name = "sim"

    def __init__(self, robot: Robot, site: Site, seed: int, eye_scale: float = 0.5, miss_rate: float = 0.2):
        self.robot, self.site, self.seed = robot, site, seed
        self.eye_scale, self.miss_rate = eye_scale, miss_rate

    def open_stop(self, stop: int) -> StopDevices:
        from ..sim.adapters import SimArm, SimCamera, SimClock, SimGripper
        from ..sim.world import SimWorld
        world = SimWorld(self.robot, self.site, self.seed, stop)
        cams = [SimCamera(world, "global", seed=stop), SimCamera(world, "eye_in_hand", seed=stop, scale=self.eye_scale)]

        def count() -> int:
            # The detector's count of mature berries left on the gripped cluster (its misses included).
            bench = world.gripper_bench
            return bench.vision_count(self.miss_rate) if bench is not None else 0

        def close() -> None:
            for c in cams:
                c.close()

        return StopDevices(stop, SimArm(world), SimGripper(world, seed=self.seed * 1000 + stop), cams[0], cams[1],
                           SimClock(world), count, world.field, world.picked, close)


def make_backend(name: str, robot: Robot, site: Site, seed: int):
    if name == "sim":
        return SimBackend(robot, site, seed)
    if name not in BACKENDS:
        raise InputError(f"unknown backend '{name}' ({', '.join(BACKENDS)})")
    raise InputError(f"the {name} backend needs the Dynamixel, stepper and camera drivers (issues 8 and 9), "
                     "not yet here; use --backend sim")
