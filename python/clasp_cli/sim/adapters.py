"""The device ports on the simulated world: what control code sees of the simulator."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..devices.ports import CameraFrame, GripperState, Intrinsics, JointState
from ..errors import DeviceError, InputError
from .canopy_contact import CanopyLog
from .field import Field, occupied
from .gripper_physics import CURRENT_NOISE_A, GripperBench, holding_current, unloaded_current
from .render import CameraRenderer, cluster_visibility
from .world import SimWorld

FRAME_PERIOD_S = 1 / 15  # both cameras at 15 fps with depth at full resolution


class SimClock:
    """Simulated time: sleeping runs the physics (as fast as the machine allows)."""

    def __init__(self, world: SimWorld):
        self.world = world

    def now(self) -> float:
        return self.world.time

    def sleep_until(self, t: float) -> None:
        self.world.run_until(t)


class SimTruth:
    """The FieldTruth port: the simulator's field at a stop and the berries in its net."""

    def __init__(self, field: Field, picked: set, canopy: CanopyLog):
        self.field, self.clusters, self.berries, self.picked = field, field.clusters, field.berries, picked
        self.canopy = canopy

    def visible(self, frame: CameraFrame) -> dict[int, bool]:
        return cluster_visibility(self.field, frame.extra["labels"])

    def occupied(self, points: np.ndarray, tolerance_m: float) -> np.ndarray:
        return occupied(self.field, points, tolerance_m)


class SimArm:
    def __init__(self, world: SimWorld):
        self.world = world

    def state(self) -> JointState:
        w = self.world
        return JointState(w.time, w.joint_positions(), w.joint_velocities(), w.moving(), (), w.joint_efforts())

    def command(self, q_target: np.ndarray) -> np.ndarray:
        """Returns the target actually commanded (clipped to the joint limits)."""
        q = np.asarray(q_target, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InputError("an arm target needs 6 finite joint values")
        return self.world.command(q)

    def follow(self, times, path) -> None:
        try:
            self.world.follow(times, path)
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def stop(self) -> None:
        self.world.stop_arm()


class SimGripper:
    """The gripper in the field. While the fingers are closed on something, its contact
    physics runs on a GripperBench that holds the berries in the jaws at the moment they began
    to close (true positions: the grasp as the approach really left it), stepped by the
    world's clock; the world's fingers mirror the bench's. When the fingers are open again the
    berries the bands detached leave the field (they are in the net)."""

    def __init__(self, world: SimWorld, seed: int = 0):
        self.world = world
        self.seed = seed
        self.cycles = 0
        self.unloaded_a = unloaded_current(np.random.default_rng([world.seed, seed, 0x6B2]))

    def state(self) -> GripperState:
        w, bench = self.world, self.world.gripper_bench
        if bench is None:  # open: the servos hold the fingers' weight (the bench does once closing)
            gravity_tool = w.tool_pose()[:3, :3].T @ w.model.opt.gravity
            current = self.unloaded_a + holding_current(gravity_tool) + w.rng.normal(0, CURRENT_NOISE_A, 2)
            return GripperState(w.time, w.data.qpos[w.finger_qpos].copy(), current, np.zeros(2))
        bands = np.full(2, bench.band_speed if bench.bands_on else 0.0)
        return GripperState(w.time, bench.finger_position(), bench.finger_current(), bands)

    def set_fingers(self, position_m: np.ndarray, current_limit_a: np.ndarray) -> None:
        w = self.world
        position = np.clip(np.asarray(position_m, float), 0.0, w.robot.model.gripper.finger_stroke_m)
        if w.gripper_bench is None and np.any(position > 1e-4):
            self.cycles += 1
            w.begin_grasp(self.seed * 7919 + self.cycles, self.unloaded_a)
        if w.gripper_bench is not None:
            w.gripper_bench.set_fingers(position, np.asarray(current_limit_a, float))
            if not np.any(position > 1e-4) and np.all(w.gripper_bench.finger_position() < 0.002):
                w.end_grasp()
        else:
            w.data.ctrl[w.finger_act] = position

    def set_bands(self, velocity_m_s: np.ndarray) -> None:
        if self.world.gripper_bench is not None:
            self.world.gripper_bench.set_bands(float(np.max(np.abs(velocity_m_s))))

    def relax(self) -> None:
        w = self.world
        if w.gripper_bench is not None:
            w.gripper_bench.set_bands(0.0)
            w.gripper_bench.set_fingers(np.zeros(2), w.gripper_bench.mu_true)
        w.data.ctrl[w.finger_act] = 0.0

    def recover(self, servo: str) -> None:
        raise DeviceError("the simulated gripper's servos never shut down: nothing to reboot")


class BenchGripper:
    """The Gripper port on a gripper bench alone (a cluster or sphere between the fingers)."""

    def __init__(self, bench: GripperBench):
        self.bench = bench

    def state(self) -> GripperState:
        b = self.bench
        return GripperState(
            float(b.data.time), b.finger_position(), b.finger_current(), np.full(2, b.band_speed if b.bands_on else 0.0)
        )

    def set_fingers(self, position_m: np.ndarray, current_limit_a: np.ndarray) -> None:
        self.bench.set_fingers(position_m, current_limit_a)

    def set_bands(self, velocity_m_s: np.ndarray) -> None:
        self.bench.set_bands(float(np.max(np.abs(velocity_m_s))))

    def relax(self) -> None:
        self.bench.set_bands(0.0)
        self.bench.set_fingers(np.zeros(2), self.bench.mu_true)

    def recover(self, servo: str) -> None:
        raise DeviceError("the simulated gripper's servos never shut down: nothing to reboot")


class BenchClock:
    """The bench's simulated time: sleeping steps its physics."""

    def __init__(self, bench: GripperBench):
        self.bench = bench

    def now(self) -> float:
        return float(self.bench.data.time)

    def sleep_until(self, t: float) -> None:
        if t > self.now():
            self.bench.step(t - self.now())


class SimCamera:
    """A camera port over a renderer; `seed` makes the depth noise repeatable. Frames carry the
    pose perception would work with: from `T_mount` (the site's hand-eye calibration: T_tool_cam
    on the arm, T_base_cam on the platform) and the arm's joints where given, else the true one."""

    def __init__(
        self,
        world: SimWorld,
        which: str,
        seed: int = 0,
        scale: float = 1.0,
        T_mount: np.ndarray | None = None,
        labels: bool = True,
    ):
        if which not in ("global", "eye_in_hand"):
            raise InputError(f"no camera '{which}' in the simulator (global, eye_in_hand)")
        self.name = which
        model = world.global_model if which == "global" else world.eye_model
        self.renderer = CameraRenderer(world, which, model, scale)
        self.rng = np.random.default_rng([world.seed, world.stop, seed, 0 if which == "global" else 1])
        self.T_mount = T_mount
        self.labels = labels  # frames carry the simulator's berry labels (CameraRenderer.grab)

    def intrinsics(self) -> Intrinsics:
        return self.renderer.intrinsics()

    def believed(self, frame: CameraFrame, q: np.ndarray) -> CameraFrame:
        """The frame with the pose that the calibration and the joints `q` give."""
        if self.T_mount is None:
            return frame
        T = self.renderer.world.robot.fk(q) @ self.T_mount if self.name == "eye_in_hand" else self.T_mount
        return replace(frame, T_base_cam=T)

    def grab(self) -> CameraFrame:
        """The next frame: a real camera delivers one per frame period, and the world runs on
        meanwhile (simulated time passes while the robot looks)."""
        world = self.renderer.world
        world.run_until(world.time + FRAME_PERIOD_S)
        return self.believed(self.renderer.grab(self.rng, with_labels=self.labels), world.joint_positions())

    def close(self) -> None:
        self.renderer.close()
