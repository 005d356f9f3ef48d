"""SPEC 6's force trial on the simulated bench alone: a sphere gripped at an offset above the
true unloaded current, rolled, Fz recorded at the sensor's rate. The bench is stepped in whole
phases, which is what makes a simulated sweep quick; the emulated and real rigs run the
protocol through the drivers (force.device_trials)."""

from __future__ import annotations

import numpy as np

from ..robot.model import RobotModel
from .gripper_physics import GripperBench


def bench_trial(
    robot: RobotModel,
    d_m: float,
    offset_a: float,
    seed: int,
    gravity_world,
    close_s: float,
    roll_s: float,
    rate_hz: float,
) -> dict:
    bench = GripperBench(robot, seed, sphere_d_m=d_m, gravity_world=gravity_world)
    bench.set_fingers(np.full(2, robot.gripper.finger_stroke_m), bench.mu_true + offset_a)
    bench.step(close_s)
    bench.set_bands(bench.band_speed)
    bench.step(roll_s)
    t, fz = np.array(bench.fz_log.t), np.array(bench.fz_log.fz)
    every = max(1, int(round(1.0 / (rate_hz * (t[1] - t[0])))))
    return {"t": t[::every], "fz": fz[::every]}
