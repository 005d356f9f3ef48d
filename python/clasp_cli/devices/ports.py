"""The ports: the few operations control and planning code may ask of a device, in SI units.
The simulator, the emulated devices and the real hardware implement the same ones."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ContextManager, Protocol, Sequence, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class JointState:
    t: float  # s, from the backend's Clock
    q: np.ndarray  # (6,) rad / m, the robot file's joint order
    qd: np.ndarray  # (6,) rad/s / m/s
    moving: bool  # some joint is still following a command
    faults: tuple[str, ...] = ()
    # (6,) N m / N: the load each joint's drive reports (a Dynamixel's Present Load), NaN for a
    # joint whose drive reports none (the steppers); None from a port that reads no loads
    effort: np.ndarray | None = None


@dataclass(frozen=True)
class GripperState:
    t: float
    finger_position: np.ndarray  # (2,) m, each finger's travel from fully open
    finger_current: np.ndarray  # (2,) A, present current of the finger servos
    band_velocity: np.ndarray  # (2,) m/s, band surface speed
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
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, metric along the optical axis, NaN where missing
    intrinsics: Intrinsics
    T_base_cam: np.ndarray  # (4, 4) camera pose (OpenCV optical frame: x right, y down, z forward)
    extra: dict = field(default_factory=dict)  # backend extras (the simulator's segmentation)


@dataclass(frozen=True)
class ForceSample:
    t: float
    force_n: np.ndarray  # (3,) Fx Fy Fz
    torque_nm: np.ndarray  # (3,)


@runtime_checkable
class Clock(Protocol):
    def now(self) -> float: ...
    def sleep_until(self, t: float) -> None: ...


STREAM_HZ = 50.0  # the rate an Arm streams a followed trajectory's samples to its controllers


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

    def recover(self, servo: str) -> None:
        """Bring back a servo that shut down on a hardware error (errors.ServoAlert), its
        configuration restored; a DeviceError where that cannot be done."""


@runtime_checkable
class Camera(Protocol):
    name: str

    def intrinsics(self) -> Intrinsics: ...
    def grab(self) -> CameraFrame: ...


@runtime_checkable
class ForceSensor(Protocol):
    def read(self) -> ForceSample: ...
    def bias(self) -> None: ...


@runtime_checkable
class FieldTruth(Protocol):
    """What the simulator knows of the field at a stop, for scoring only: nothing in the
    harvest's decisions reads it. `clusters` and `berries` are the simulator's own records
    (id, centroid, axis, width_m, berries; id, mature); `picked` holds the berry ids in the net;
    `canopy`, what the arm met in the bush (sim/canopy_contact.py's CanopyLog: collision events
    and the berries it knocked off)."""

    clusters: list
    berries: list
    picked: set
    canopy: object

    def visible(self, frame: CameraFrame) -> dict[int, bool]:
        """Per cluster id: whether the frame shows enough of its berries to count as seen."""

    def occupied(self, points: np.ndarray, tolerance_m: float) -> np.ndarray:
        """Per point, whether a cane or a leaf of the bush at rest comes within tolerance_m of it."""


@dataclass
class StopDevices:
    """The devices of one stop, whichever backend opened them."""

    stop: int
    arm: Arm
    gripper: Gripper
    global_camera: Camera | None
    eye_camera: Camera | None
    clock: Clock
    # mature berries the eye-in-hand view counts on the gripped cluster; None: count them with
    # the detector on the eye-in-hand camera (the robot's way: harvest.scanning.mature_in_view)
    vision_count: Callable[[], int] | None
    truth: FieldTruth | None = None
    close: Callable[[], None] = lambda: None


@dataclass(frozen=True)
class GripperLoad:
    """What is to lie between the fingers: built by the simulator, placed by a person on the
    robot. A hand-aligned cluster of the site's field at (seed, stop 0), a sphere, or nothing."""

    seed: int = 0
    cluster: int | None = None
    sphere_d_m: float | None = None


@dataclass
class GripperRig:
    """The gripper alone with what lies between its fingers: built by the simulator, placed by
    a person on the robot (then `held` and `detached` are None and a person counts)."""

    gripper: Gripper
    clock: Clock
    vision_count: Callable[[], int] | None  # None: no eye-in-hand count on this rig
    held: dict | None = None  # the cluster put there: id, cultivar, length_mm, width_mm
    width_m: float | None = None  # its true width
    detached: Callable[[], dict] | None = None  # mature/immature detached and their totals


@dataclass
class ForceRig:
    """The gripper over the force sensor, a sphere between the fingers (SPEC 6's trial):
    `place(d_m)` readies the next sphere (a person on the robot), `trial(d_m, offset_a, seed,
    gravity_world)` grips, rolls and returns {"t", "fz"} at the sensor's rate."""

    place: Callable[[float], None]
    trial: Callable[..., dict]


class Stops(Protocol):
    """What the harvest and perception services ask of a backend: each stop's devices."""

    has_truth: bool

    def open_stop(self, stop: int) -> StopDevices: ...


class GripperRigs(Protocol):
    """What the gripper services ask of a backend: the gripper with a load between its
    fingers, and how many clusters a simulated field offers for hand alignment."""

    def open_gripper(self, load: GripperLoad) -> ContextManager[GripperRig]: ...
    def field_clusters(self, seed: int) -> int: ...


class ForceRigs(Protocol):
    def open_force_rig(self) -> ContextManager[ForceRig]: ...
