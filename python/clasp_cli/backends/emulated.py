"""The real drivers against the emulators, the simulator's physics behind them: the stepper
firmware in simavr (azimuth, elevation), the robot's Dynamixel chain on a pseudo-terminal
(extension, wrist, and the gripper with the field's contact physics), the Net F/T box on a
loopback UDP port, the simulated cameras following the arm. Wall time: a session runs in real
time."""

from __future__ import annotations

import tempfile
import time
from contextlib import contextmanager
from typing import Iterator

import numpy as np

from ..devices.ports import ForceRig, GripperLoad, GripperRig, StopDevices
from .base import CAMERAS, CalibrationScene, close_all
from .hw import band_speed_m_s, gripper_on_bus, robot_on_ports
from .sim_field import SimulatedField


class SyncedCamera:
    """A simulated camera on the emulated backend: the world shows the arm where the real
    drivers report it, at every frame (the world's own arm physics does not run there)."""

    def __init__(self, camera, world, arm):
        self.camera, self.world, self.arm = camera, world, arm
        self.name = camera.name
        self.streaming = True  # False: frames stop arriving (the fault matrix's camera-stops)

    def intrinsics(self):
        return self.camera.intrinsics()

    def grab(self):
        if not self.streaming:
            from ..devices.hw.realsense import WAIT_MS, no_frame

            time.sleep(WAIT_MS / 1000)  # the driver waits that long for a frame set
            raise no_frame(f"Frame didn't arrive within {WAIT_MS}")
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

    def recover(self, servo: str) -> None:
        self.gripper.recover(servo)


class EmulatedBackend(SimulatedField):
    name = "emulated"

    def open_stop(
        self, stop: int, cameras: tuple[str, ...] = CAMERAS, calibration: CalibrationScene | None = None
    ) -> StopDevices:
        from ..devices.hw.stepper_link import stepper_axes
        from ..sim.adapters import SimGripper
        from ..sim.emulators.gripper_servos import robot_chain
        from ..sim.emulators.stepper_board import StepperBoard

        m = self.robot.model
        world = self._world(stop, calibration)
        axes = stepper_axes(m)
        board = StepperBoard(tuple(a.steps_per_rev for a in sorted(axes, key=lambda a: a.axis)))
        closers = [board.close]
        try:

            def step_gripper(dt):
                if world.gripper_bench is not None:
                    world.gripper_bench.step(dt)

            chain = robot_chain(m, SimGripper(world, seed=self.options.seed * 1000 + stop), step_gripper)
            closers.append(chain.close)
            # the cameras' renderers before the bring-up: building them holds the interpreter,
            # and once the servos' bus watchdog is armed the heartbeat must not wait that long
            sim_cams = self._cameras(world, stop)
            closers[:0] = [c.close for c in sim_cams]
            arm, gripper, clock = robot_on_ports(self.robot, board.port, chain.port, closers)
            cams = [SyncedCamera(c, world, arm) for c in sim_cams]  # closed after the arm's safe stop
            if self.options.inject is not None:
                self._inject(m, chain, board, cams, arm, closers)
        except Exception:
            close_all(closers)
            raise
        return StopDevices(
            stop,
            arm,
            SyncedGripper(gripper, world, arm),
            cams[0],
            cams[1],
            clock,
            self._vision_counter(world),
            self._truth(world),
            lambda: close_all(closers),
        )

    def _inject(self, model, chain, board, cams, arm, closers: list) -> None:
        """Hand the stop's emulators to the fault injector, and have it look at them once the
        host has let go of the devices and before the emulators close."""
        from ..sim.faults import StopRig

        rig = StopRig(
            chain,
            board,
            {c.name: c for c in cams},
            (arm.io_lock, arm.dynamixels.bus.lock),
            {s.name: s.id for s in model.bus.servos},
        )
        self.options.inject.stop_opened(rig)
        closers.insert(closers.index(board.close), lambda: self.options.inject.stop_closing(rig))

    @contextmanager
    def open_gripper(self, load: GripperLoad) -> Iterator[GripperRig]:
        """Emulated XC330s with the bench behind them: the servos step it as wall time passes."""
        from ..sim.emulators.gripper_servos import gripper_chain

        bench, held, width_m = self._bench(load)
        with (
            gripper_chain(self.robot.model, bench) as chain,
            gripper_on_bus(self.robot.model, chain.port) as (gripper, clock),
        ):
            yield GripperRig(gripper, clock, bench.vision_count, held, width_m, bench.detached)

    @contextmanager
    def open_force_rig(self) -> Iterator[ForceRig]:
        """Each trial a fresh bench with its sphere, behind the emulated servos and Net F/T box."""
        from ..devices.hw.netft import NetFT, read_calibration
        from ..force.device_trials import trial_on_devices
        from ..force.sweep import FT_RATE_HZ
        from ..sim.emulators.gripper_servos import gripper_chain
        from ..sim.emulators.netft_box import NetFTBox
        from ..sim.gripper_physics import GripperBench

        model = self.robot.model

        def trial(d_m, offset_a, seed, gravity_world):
            bench = GripperBench(model, seed, sphere_d_m=d_m, gravity_world=gravity_world)

            def wrench():
                fz = bench.fz_log.fz[-1] if bench.fz_log.fz else 0.0
                return np.array([0.0, 0.0, fz, 0.0, 0.0, 0.0])

            with (
                NetFTBox(wrench, rate_hz=FT_RATE_HZ) as box,
                tempfile.TemporaryDirectory() as tmp,
                gripper_chain(model, bench) as chain,
                gripper_on_bus(model, chain.port) as (gripper, clock),
                NetFT(box.host, read_calibration(str(box.netftapi2_xml(tmp))), port=box.port) as sensor,
            ):
                return trial_on_devices(
                    gripper, clock, sensor, model.gripper.finger_stroke_m, offset_a, band_speed_m_s()
                )

        yield ForceRig(place=lambda d_m: None, trial=trial)

    @contextmanager
    def dynamixel_port(self) -> Iterator[str]:
        """The robot file's servos emulated on a pseudo-terminal."""
        from ..devices.hw.dynamixel_tables import model
        from ..sim.emulators.dynamixel_chain import DynamixelChain, EmulatedServo

        with DynamixelChain([EmulatedServo(s.id, model(s.model)) for s in self.robot.model.bus.servos]) as chain:
            yield chain.port

    @contextmanager
    def stepper_port(self) -> Iterator[str | None]:
        """The stepper firmware in simavr."""
        from ..sim.emulators.stepper_board import StepperBoard

        with StepperBoard() as board:
            yield board.port

    @contextmanager
    def netft(self) -> Iterator[tuple[str, int, str] | None]:
        """An unloaded Net F/T box on loopback, its calibration file written for the driver."""
        from ..sim.emulators.netft_box import NetFTBox

        with NetFTBox(lambda: np.zeros(6)) as box, tempfile.TemporaryDirectory() as tmp:
            yield box.host, box.port, str(box.netftapi2_xml(tmp))
