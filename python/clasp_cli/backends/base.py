"""What every backend offers, and the options a command gives it. A backend opens the ports a
service needs; a backend that cannot (the simulator has no serial ports, the robot does not
build a cluster between its fingers) says so in one line."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from ..devices.ports import CameraFrame, ForceRig, GripperLoad, GripperRig, StopDevices
from ..errors import InputError
from ..robot import Robot
from ..site import Site

CAMERAS = ("global", "eye_in_hand")
FROM_SITE = "site"  # BackendOptions.kinematic_error: the site's own


@dataclass(frozen=True)
class BackendOptions:
    """What a command passes on from its options; each backend reads the fields it needs."""

    seed: int = 0  # the simulated field's
    steppers: str | None = None  # the stepper controller's serial port (the robot)
    port: str | None = None  # the Dynamixel adapter's serial port (the robot)
    netft: str | None = None  # the Net F/T box's host (the robot)
    labels: bool = True  # simulated frames carry berry labels (the oracle and scoring read them)
    eye_scale: float = 0.5  # simulated D435 frames at this share of 1280 x 720 (see sim_field.EYE_SCALE)
    place: Callable[[float], None] = lambda d_m: None  # ask a person to place the next sphere (the robot's force rig)
    inject: object | None = None  # sim.faults.FaultInjector: the emulated backend injects its fault
    # the simulated arm's kinematic error (sim/kinematic_error.py): a seed, None for the robot
    # file exactly, FROM_SITE for the site's (Site.kinematic_error)
    kinematic_error: int | str | None = FROM_SITE


@dataclass(frozen=True)
class CalibrationScene:
    """How the simulator sets up the calibration rig: world options (bare ground, the board)
    and the true camera mount the result is compared with."""

    world_options: dict
    T_true: np.ndarray


class Backend:
    """Base of the backends: each capability a backend lacks answers with an InputError."""

    name = "?"
    has_truth = False  # knows where every cluster is: sessions are scored against it
    exact_joints = False  # joint readings carry no encoder noise (a calibration capture adds the rig's)
    turns_gravity = False  # the force rig can turn gravity about the gripper (the wrist-pose grid)

    def __init__(self, robot: Robot, site: Site | None, options: BackendOptions | None = None):
        self.robot, self.site, self.options = robot, site, options or BackendOptions()

    def _lacks(self, what: str) -> InputError:
        return InputError(f"the {self.name} backend has no {what}")

    def open_stop(
        self, stop: int, cameras: tuple[str, ...] = CAMERAS, calibration: CalibrationScene | None = None
    ) -> StopDevices:
        """The arm, gripper, cameras and clock of one stop (with the calibration rig's scene)."""
        raise self._lacks("stops")

    def calibration_scene(self, setup, seed: int) -> CalibrationScene | None:
        """The simulated rig for a hand-eye set-up; None where the rig is real."""
        return None

    @contextmanager
    def open_gripper(self, load: GripperLoad) -> Iterator[GripperRig]:
        raise self._lacks("gripper rig")
        yield

    @contextmanager
    def open_force_rig(self) -> Iterator[ForceRig]:
        raise self._lacks("force rig")
        yield

    def field_clusters(self, seed: int) -> int:
        """How many clusters the field has at (seed, stop 0): what open_gripper can hand-align."""
        raise self._lacks("simulated field")

    def frames(self, camera: str, count: int) -> Iterator[CameraFrame]:
        """`count` frames of a camera, as perception gets them."""
        raise self._lacks("cameras")

    @contextmanager
    def dynamixel_port(self) -> Iterator[str]:
        """The serial port the robot's Dynamixel chain answers on."""
        raise self._lacks("Dynamixel bus (use --backend emulated or hw)")
        yield

    @contextmanager
    def stepper_port(self) -> Iterator[str | None]:
        """The stepper controller's serial port; None where none was given."""
        raise self._lacks("stepper controller (use --backend emulated or hw)")
        yield

    @contextmanager
    def netft(self) -> Iterator[tuple[str, int, str] | None]:
        """(host, port, calibration source) of the Net F/T box; None where none was given."""
        raise self._lacks("force sensor (use --backend emulated or hw)")
        yield


def check_camera(camera: str) -> None:
    if camera not in CAMERAS:
        raise InputError(f"unknown camera {camera!r}: one of {', '.join(CAMERAS)}")


def close_all(closers) -> None:
    for close in closers:
        try:
            close()
        except Exception:  # noqa: BLE001 - closing down: report nothing more than what failed first
            pass
