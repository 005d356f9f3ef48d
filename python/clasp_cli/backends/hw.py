"""The robot: the stepper controller and the Dynamixel adapter on their serial ports, the
D435 and the ZED 2 posed by the site's hand-eye calibration, the Net F/T on the network. Wall
time. `robot_on_ports` is the robot's bring-up on two serial ports, whatever stands behind
them (the emulated backend puts the emulators there)."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import numpy as np

from ..devices.ports import CameraFrame, ForceRig, GripperLoad, GripperRig, StopDevices
from ..errors import InputError
from ..robot import Robot
from .base import CAMERAS, Backend, CalibrationScene, check_camera, close_all


def robot_on_ports(robot: Robot, stepper_port: str, dynamixel_port: str, closers: list):
    """The arm and the gripper through the real drivers on two serial ports (the stepper
    controller, the Dynamixel adapter); each device's close is put on `closers` as it opens,
    the arm's safe stop first."""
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


@contextmanager
def gripper_on_bus(robot_model, port: str) -> Iterator[tuple]:
    """(gripper, clock) of the gripper's four servos on a Dynamixel port; their torque is off
    again on the way out."""
    from ..devices.hw.clock import WallClock
    from ..devices.hw.dynamixel import DynamixelBus
    from ..devices.hw.dynamixel_gripper import BANDS, FINGERS, DynamixelGripper, servo_specs

    bus = DynamixelBus(port, robot_model.bus.baud, servo_specs(robot_model, (*FINGERS, *BANDS)))
    bus.connect()
    try:
        bus.configure()
        clock = WallClock()
        yield DynamixelGripper(bus, clock), clock
    finally:
        bus.close()


def band_speed_m_s() -> float:
    """The bands' surface speed in a force trial: the controller's."""
    from ..control.gripper import GripperParams

    return GripperParams().band_speed_m_s


class HardwareBackend(Backend):
    """Opens only the devices a command needs; each port is asked for where it is needed."""

    name = "hw"

    def _needs(self, value: str | None, what: str) -> str:
        if not value:
            raise InputError(f"--backend hw needs {what}")
        return value

    def open_stop(
        self, stop: int, cameras: tuple[str, ...] = CAMERAS, calibration: CalibrationScene | None = None
    ) -> StopDevices:
        from ..devices.hw.realsense import RealSenseCamera
        from ..devices.hw.zed import ZedCamera

        steppers = self._needs(self.options.steppers, "--steppers PORT (the Arduino)")
        port = self._needs(self.options.port, "--port PORT (the Dynamixel adapter)")
        closers: list = []
        try:
            arm, gripper, clock = robot_on_ports(self.robot, steppers, port, closers)
            T_tool_cam = self.site.eye_in_hand_camera.T_believed
            eye = glob = None
            if "eye_in_hand" in cameras:
                eye = RealSenseCamera(lambda: self.robot.fk(arm.state().q) @ T_tool_cam)
                closers.insert(1, eye.close)
            if "global" in cameras:
                glob = ZedCamera(self.site.global_camera.T_believed)
                closers.insert(1, glob.close)
        except Exception:
            close_all(closers)
            raise
        return StopDevices(stop, arm, gripper, glob, eye, clock, None, close=lambda: close_all(closers))

    @contextmanager
    def open_gripper(self, load: GripperLoad) -> Iterator[GripperRig]:
        """A person holds the cluster; no eye-in-hand detector is wired to the gripper alone."""
        with gripper_on_bus(self.robot.model, self._needs(self.options.port, "--port (the Dynamixel adapter)")) as (
            gripper,
            clock,
        ):
            yield GripperRig(gripper, clock, vision_count=None)

    @contextmanager
    def open_force_rig(self) -> Iterator[ForceRig]:
        from ..devices.hw.netft import NetFT, read_calibration
        from ..force.device_trials import trial_on_devices

        port = self._needs(self.options.port, "--port (the Dynamixel adapter)")
        host = self._needs(self.options.netft, "--netft (the Net F/T box)")
        stroke = self.robot.model.gripper.finger_stroke_m
        with (
            gripper_on_bus(self.robot.model, port) as (gripper, clock),
            NetFT(host, read_calibration(f"http://{host}/netftapi2.xml")) as sensor,
        ):

            def place(d_m: float) -> None:
                self.options.place(d_m)
                sensor.bias()

            def trial(d_m, offset_a, seed, gravity_world):
                return trial_on_devices(gripper, clock, sensor, stroke, offset_a, band_speed_m_s())

            yield ForceRig(place, trial)

    def frames(self, camera: str, count: int) -> Iterator[CameraFrame]:
        check_camera(camera)
        if camera == "eye_in_hand":
            from ..devices.hw.realsense import RealSenseCamera

            cam = RealSenseCamera(lambda: np.eye(4))  # the pose does not matter to boxes
        else:
            from ..devices.hw.zed import ZedCamera

            cam = ZedCamera(np.eye(4))
        try:
            for _ in range(count):
                yield cam.grab()
        finally:
            cam.close()

    @contextmanager
    def dynamixel_port(self) -> Iterator[str]:
        yield self._needs(self.options.port, "--port (e.g. /dev/ttyUSB0)")

    @contextmanager
    def stepper_port(self) -> Iterator[str | None]:
        yield self.options.steppers

    @contextmanager
    def netft(self) -> Iterator[tuple[str, int, str] | None]:
        """--netft HOST or HOST:PORT (the RDT port; the calibration comes from the box's web page)."""
        from ..devices.hw.netft import RDT_PORT

        given = self.options.netft
        if not given:
            yield None
            return
        host, sep, port = given.rpartition(":")
        if not sep:
            host, port = given, str(RDT_PORT)
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise InputError(f"--netft takes HOST or HOST:PORT, got {given!r}")
        yield host, int(port), f"http://{host}/netftapi2.xml"
