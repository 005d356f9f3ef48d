"""The simulator (the embedded default): each stop a fresh MuJoCo world of the site's field at
(seed, stop), simulated time; the gripper and the force rig on the gripper bench alone."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

from ..devices.ports import ForceRig, GripperLoad, GripperRig, StopDevices
from .base import CAMERAS, CalibrationScene
from .sim_field import SimulatedField


class SimBackend(SimulatedField):
    name = "sim"
    exact_joints = True
    turns_gravity = True

    def open_stop(
        self, stop: int, cameras: tuple[str, ...] = CAMERAS, calibration: CalibrationScene | None = None
    ) -> StopDevices:
        from ..sim.adapters import SimArm, SimClock, SimGripper

        world = self._world(stop, calibration)
        cams = self._cameras(world, stop)

        def close() -> None:
            for c in cams:
                c.close()

        return StopDevices(
            stop,
            SimArm(world),
            SimGripper(world, seed=self.options.seed * 1000 + stop),
            cams[0],
            cams[1],
            SimClock(world),
            self._vision_counter(world),
            self._truth(world),
            close,
        )

    @contextmanager
    def open_gripper(self, load: GripperLoad) -> Iterator[GripperRig]:
        from ..sim.adapters import BenchClock, BenchGripper

        bench, held, width_m = self._bench(load)
        yield GripperRig(BenchGripper(bench), BenchClock(bench), bench.vision_count, held, width_m, bench.detached)

    @contextmanager
    def open_force_rig(self) -> Iterator[ForceRig]:
        from ..force.sweep import CLOSE_S, FT_RATE_HZ, ROLL_S
        from ..sim.force_bench import bench_trial

        model = self.robot.model

        def trial(d_m, offset_a, seed, gravity_world):
            return bench_trial(model, d_m, offset_a, seed, gravity_world, CLOSE_S, ROLL_S, FT_RATE_HZ)

        yield ForceRig(place=lambda d_m: None, trial=trial)
