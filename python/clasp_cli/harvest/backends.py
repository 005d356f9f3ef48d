"""The devices of one stop, whichever backend provides them, and the simulator's truth where
there is one (for scoring only: nothing in the loop's decisions reads it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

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
    # mature berries the eye-in-hand view counts on the gripped cluster; None: count them with
    # the detector on the eye-in-hand camera (the robot's way: scanning.mature_in_view)
    vision_count: Callable[[], int] | None
    truth: object | None = None       # the simulator's Field
    picked: set | None = None         # berry ids in the net (simulator)
    close: Callable[[], None] = lambda: None


def vision_counter(world, miss_rate: float) -> Callable[[], int]:
    """The detector's count of mature berries left on the gripped cluster, its misses included."""
    def count() -> int:
        bench = world.gripper_bench
        return bench.vision_count(miss_rate) if bench is not None else 0
    return count


def sim_cameras(world, site: Site, stop: int, eye_scale: float, labels: bool) -> list:
    """The global and the eye-in-hand camera, their frames posed by the site's hand-eye
    calibration where it has one (with the simulator's berry labels if `labels`)."""
    from ..sim.adapters import SimCamera
    return [SimCamera(world, "global", seed=stop, T_mount=site.global_camera.T_calibrated, labels=labels),
            SimCamera(world, "eye_in_hand", seed=stop, scale=eye_scale, T_mount=site.eye_in_hand_camera.T_calibrated,
                      labels=labels)]


# The simulated D435 renders at half its 1280 x 720 (640 x 360): perception's pixels per berry
# are the same as on the robot's frames at the detector's input size (the site's detector imgsz).
EYE_SCALE = 0.5


class _SimulatedField:
    """What the simulated and the emulated backend share: the site's field at (seed, stop)."""

    has_truth = True   # the simulator knows where every cluster is: sessions are scored against it

    def __init__(self, robot: Robot, site: Site, seed: int, eye_scale: float = EYE_SCALE, miss_rate: float = 0.2,
                 world_options: dict | None = None, labels: bool = True):
        self.robot, self.site, self.seed = robot, site, seed
        self.eye_scale, self.miss_rate = eye_scale, miss_rate
        self.world_options = world_options or {}   # SimWorld's: a bare field, a calibration board
        self.labels = labels   # frames carry berry labels: the oracle detector and scoring need them


class SimBackend(_SimulatedField):
    """Each stop a fresh simulated world of the site's field at (seed, stop)."""

    name = "sim"

    def open_stop(self, stop: int) -> StopDevices:
        from ..sim.adapters import SimArm, SimClock, SimGripper
        from ..sim.world import SimWorld
        world = SimWorld(self.robot, self.site, self.seed, stop, **self.world_options)
        cams = sim_cameras(world, self.site, stop, self.eye_scale, self.labels)

        def close() -> None:
            for c in cams:
                c.close()

        return StopDevices(stop, SimArm(world), SimGripper(world, seed=self.seed * 1000 + stop), cams[0], cams[1],
                           SimClock(world), vision_counter(world, self.miss_rate), world.field, world.picked, close)


class SyncedCamera:
    """A simulated camera on the emulated backend: the world shows the arm where the real
    drivers report it, at every frame (the world's own arm physics does not run there)."""

    def __init__(self, camera, world, arm):
        self.camera, self.world, self.arm = camera, world, arm
        self.name = camera.name

    def intrinsics(self):
        return self.camera.intrinsics()

    def grab(self):
        q = self.arm.state().q
        self.world.set_configuration(q)
        return self.camera.believed(self.camera.renderer.grab(self.camera.rng, with_labels=self.camera.labels), q)

    def close(self) -> None:
        self.camera.close()


class SyncedGripper:
    """The gripper through its real driver on the emulated backend; as a grasp begins, the
    world takes the arm's pose from the real drivers, so that what lies between the fingers
    is what lies there for the arm as it is."""

    def __init__(self, gripper, world, arm):
        self.gripper, self.world, self.arm = gripper, world, arm

    def state(self):
        return self.gripper.state()

    def set_fingers(self, position_m, current_limit_a) -> None:
        if self.world.gripper_bench is None and np.any(np.asarray(position_m) > 1e-4):
            self.world.set_configuration(self.arm.state().q)
        self.gripper.set_fingers(position_m, current_limit_a)

    def set_bands(self, velocity_m_s) -> None:
        self.gripper.set_bands(velocity_m_s)

    def relax(self) -> None:
        self.gripper.relax()


class EmulatedBackend(_SimulatedField):
    """The real drivers against the emulators, the simulator's physics behind them: the
    stepper firmware in simavr (azimuth, elevation), the robot's Dynamixel chain on a
    pseudo-terminal (extension, wrist, and the gripper with the field's contact physics), the
    simulated cameras following the arm. Wall time: a session runs in real time."""

    name = "emulated"

    def open_stop(self, stop: int) -> StopDevices:
        from ..sim.adapters import SimGripper
        from ..sim.emulators.gripper_servos import robot_chain
        from ..sim.emulators.stepper_board import StepperBoard
        from ..devices.hw.stepper_link import stepper_axes
        from ..sim.world import SimWorld
        m = self.robot.model
        world = SimWorld(self.robot, self.site, self.seed, stop, **self.world_options)
        axes = stepper_axes(m)
        board = StepperBoard(tuple(a.steps_per_rev for a in sorted(axes, key=lambda a: a.axis)))
        closers = [board.close]
        try:
            def step_gripper(dt):
                if world.gripper_bench is not None:
                    world.gripper_bench.step(dt)
            chain = robot_chain(m, SimGripper(world, seed=self.seed * 1000 + stop), step_gripper)
            closers.append(chain.close)
            arm, gripper, clock = robot_on_ports(self.robot, board.port, chain.port, closers)
            cams = [SyncedCamera(c, world, arm) for c in sim_cameras(world, self.site, stop, self.eye_scale, self.labels)]
            closers[1:1] = [c.close for c in cams]   # after the arm's safe stop
        except Exception:
            close_all(closers)
            raise
        return StopDevices(stop, arm, SyncedGripper(gripper, world, arm), cams[0], cams[1], clock,
                           vision_counter(world, self.miss_rate), world.field, world.picked, lambda: close_all(closers))


def close_all(closers) -> None:
    for close in closers:
        try:
            close()
        except Exception:  # closing down: report nothing more than what failed first
            pass


def robot_on_ports(robot: Robot, stepper_port: str, dynamixel_port: str, closers: list):
    """The arm and the gripper through the real drivers on two serial ports (the stepper
    controller, the Dynamixel adapter), whatever stands behind them; each device's close is
    put on `closers` as it opens, the arm's safe stop first."""
    from ..devices.hw.arm import HardwareArm
    from ..devices.hw.clock import WallClock
    from ..devices.hw.dynamixel import DynamixelBus
    from ..devices.hw.dynamixel_arm import DynamixelJoints
    from ..devices.hw.dynamixel_gripper import DynamixelGripper, servo_specs
    from ..devices.hw.stepper_link import StepperJoints, StepperLink, stepper_axes
    m = robot.model
    link = StepperLink(stepper_port, m.steppers.baud)
    closers.insert(0, link.close)
    steppers = StepperJoints(link, stepper_axes(m))
    steppers.configure()
    bus = DynamixelBus(dynamixel_port, m.bus.baud, servo_specs(m, [s.name for s in m.bus.servos]))
    bus.connect()
    closers.insert(0, bus.close)
    joints = DynamixelJoints(bus, m)
    joints.configure()
    clock = WallClock()
    arm = HardwareArm(robot.names, steppers, joints, clock)
    closers.insert(0, arm.stop)
    return arm, DynamixelGripper(bus, clock), clock


class HardwareBackend:
    """The robot: the stepper controller and the Dynamixel adapter on their serial ports, the
    D435 (and the ZED 2 when asked for) posed by the site's hand-eye calibration. Opens only
    the cameras a command needs. Wall time."""

    name = "hw"
    has_truth = False

    def __init__(self, robot: Robot, site: Site, stepper_port: str, dynamixel_port: str,
                 cameras: tuple[str, ...] = ("global", "eye_in_hand")):
        if not stepper_port or not dynamixel_port:
            raise InputError("the robot needs --steppers PORT (the Arduino) and --port PORT (the Dynamixel adapter)")
        self.robot, self.site, self.cameras = robot, site, cameras
        self.stepper_port, self.dynamixel_port = stepper_port, dynamixel_port

    def open_stop(self, stop: int) -> StopDevices:
        from ..devices.hw.realsense import RealSenseCamera
        from ..devices.hw.zed import ZedCamera
        closers: list = []
        try:
            arm, gripper, clock = robot_on_ports(self.robot, self.stepper_port, self.dynamixel_port, closers)
            T_tool_cam = self.site.eye_in_hand_camera.T_believed
            eye = glob = None
            if "eye_in_hand" in self.cameras:
                eye = RealSenseCamera(lambda: self.robot.fk(arm.state().q) @ T_tool_cam)
                closers.insert(1, eye.close)
            if "global" in self.cameras:
                glob = ZedCamera(self.site.global_camera.T_believed)
                closers.insert(1, glob.close)
        except Exception:
            close_all(closers)
            raise

        return StopDevices(stop, arm, gripper, glob, eye, clock, None, close=lambda: close_all(closers))


def backend_class(name: str) -> type:
    classes = {"sim": SimBackend, "emulated": EmulatedBackend, "hw": HardwareBackend}
    if name not in classes:
        raise InputError(f"unknown backend '{name}' ({', '.join(BACKENDS)})")
    return classes[name]


def make_backend(name: str, robot: Robot, site: Site, seed: int, stepper_port: str | None = None,
                 dynamixel_port: str | None = None, **options):
    """The simulated, emulated or robot backend by name; the robot's on its two serial ports."""
    if name == "hw":
        return HardwareBackend(robot, site, stepper_port, dynamixel_port)
    return backend_class(name)(robot, site, seed, **options)
