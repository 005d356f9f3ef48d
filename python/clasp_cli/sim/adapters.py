"""The device ports on the simulated world: what control code sees of the simulator."""

from __future__ import annotations

import numpy as np

from ..devices.ports import CameraFrame, GripperState, Intrinsics, JointState
from ..errors import InputError
from .render import CameraRenderer
from .world import SimWorld


class SimClock:
    """Simulated time: sleeping runs the physics (as fast as the machine allows)."""

    def __init__(self, world: SimWorld):
        self.world = world

    def now(self) -> float:
        return self.world.time

    def sleep_until(self, t: float) -> None:
        self.world.run_until(t)


class SimArm:
    def __init__(self, world: SimWorld):
        self.world = world

    def state(self) -> JointState:
        w = self.world
        return JointState(w.time, w.joint_positions(), w.joint_velocities(), w.moving())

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
    """Finger position servos on the world; finger current and band drive come with the
    gripper physics (issue 7), until then current reads as 0 and the bands as still."""

    def __init__(self, world: SimWorld):
        self.world = world

    def state(self) -> GripperState:
        w = self.world
        return GripperState(w.time, w.data.qpos[w.finger_qpos].copy(), np.zeros(2), np.zeros(2))

    def set_fingers(self, position_m: np.ndarray, current_limit_a: np.ndarray) -> None:
        w = self.world
        half = w.robot.model.gripper.opening_m / 2 - 0.004
        w.data.ctrl[w.finger_act] = np.clip(np.asarray(position_m, float), 0.0, half)

    def set_bands(self, velocity_m_s: np.ndarray) -> None:
        pass  # the bands are surfaces until the gripper physics lands (issue 7)

    def relax(self) -> None:
        w = self.world
        w.data.ctrl[w.finger_act] = 0.0


class SimCamera:
    """A camera port over a renderer; `seed` makes the depth noise repeatable."""

    def __init__(self, world: SimWorld, which: str, seed: int = 0, scale: float = 1.0):
        if which not in ("global", "eye_in_hand"):
            raise InputError(f"no camera '{which}' in the simulator (global, eye_in_hand)")
        self.name = which
        model = world.global_model if which == "global" else world.eye_model
        self.renderer = CameraRenderer(world, which, model, scale)
        self.rng = np.random.default_rng([world.seed, world.stop, seed, 0 if which == "global" else 1])

    def intrinsics(self) -> Intrinsics:
        return self.renderer.intrinsics()

    def grab(self) -> CameraFrame:
        return self.renderer.grab(self.rng)

    def close(self) -> None:
        self.renderer.close()
