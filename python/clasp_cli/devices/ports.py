"""The ports: the few operations control and planning code may ask of a device, in SI units.
The simulator, the emulated devices and the real hardware implement the same ones."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, Sequence, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class JointState:
    t: float                 # s, from the backend's Clock
    q: np.ndarray            # (6,) rad / m, the robot file's joint order
    qd: np.ndarray           # (6,) rad/s / m/s
    moving: bool             # some joint is still following a command
    faults: tuple[str, ...] = ()


@dataclass(frozen=True)
class GripperState:
    t: float
    finger_position: np.ndarray   # (2,) m, each finger's travel from fully open
    finger_current: np.ndarray    # (2,) A, present current of the finger servos
    band_velocity: np.ndarray     # (2,) m/s, band surface speed
    faults: tuple[str, ...] = ()


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraFrame:
    t: float
    rgb: np.ndarray               # (H, W, 3) uint8
    depth_m: np.ndarray           # (H, W) float32, metric along the optical axis, NaN where missing
    intrinsics: Intrinsics
    T_base_cam: np.ndarray        # (4, 4) camera pose (OpenCV optical frame: x right, y down, z forward)
    extra: dict = field(default_factory=dict)  # backend extras (the simulator's segmentation)


@dataclass(frozen=True)
class ForceSample:
    t: float
    force_n: np.ndarray           # (3,) Fx Fy Fz
    torque_nm: np.ndarray         # (3,)


@runtime_checkable
class Clock(Protocol):
    def now(self) -> float: ...
    def sleep_until(self, t: float) -> None: ...


@runtime_checkable
class Arm(Protocol):
    def state(self) -> JointState: ...
    def command(self, q_target: np.ndarray) -> None:
        """Move every joint to q_target under the actuators' own profiles."""
    def follow(self, times: Sequence[float], path: np.ndarray) -> None:
        """Follow a joint trajectory: path[k] (6,) reached at times[k] (s from now)."""
    def stop(self) -> None: ...


@runtime_checkable
class Gripper(Protocol):
    def state(self) -> GripperState: ...
    def set_fingers(self, position_m: np.ndarray, current_limit_a: np.ndarray) -> None:
        """Goal position and goal current per finger (current-based position control)."""
    def set_bands(self, velocity_m_s: np.ndarray) -> None: ...
    def relax(self) -> None:
        """Torque off: the safe state."""


@runtime_checkable
class Camera(Protocol):
    name: str
    def intrinsics(self) -> Intrinsics: ...
    def grab(self) -> CameraFrame: ...


@runtime_checkable
class ForceSensor(Protocol):
    def read(self) -> ForceSample: ...
    def bias(self) -> None: ...
