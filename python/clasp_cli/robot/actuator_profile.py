"""How the arm's controllers follow a streamed trajectory: the host sends a setpoint for each
period (50 Hz) and every actuator heads for it on its own trapezoid (the stepper firmware's
stop-distance law, the Dynamixels' profile), re-planned as each setpoint comes. A joint so led
moves at the speed from which it could just stop at the setpoint, sqrt(2 a e): streamed the
path itself it trails it by v^2 / 2a while it cruises. The simulator runs this law; the motion
planner inverts it (`leading_setpoints`: the path plus v|v| / 2a, so that the joint's speed is
the path's own) and predicts with it what the arm will really do."""

from __future__ import annotations

import numpy as np

from .._native import ProfileFollower, follow_setpoints
from ..devices.ports import STREAM_HZ

__all__ = ["STREAM_HZ", "ProfileFollower", "leading_setpoints", "predicted_execution"]


def leading_setpoints(path: np.ndarray, velocities: np.ndarray, amax, lower, upper) -> np.ndarray:
    """What to stream so that the controllers execute `path` (sampled with its `velocities`):
    each sample led by the distance the joint needs to stop from the path's speed there, so
    that the law's speed sqrt(2 a e) is that speed. A path within the actuators' limits is then
    followed to within a period's step, instead of trailing by v^2 / 2a."""
    return np.clip(path + velocities * np.abs(velocities) / (2 * np.asarray(amax, float)), lower, upper)


def predicted_execution(times: np.ndarray, streamed: np.ndarray, vmax, amax, lower, upper, settle_s: float = 5.0):
    """What the controllers do when these setpoints (from rest at the first) are streamed at
    STREAM_HZ, each period's setpoint the one for the period's end as the simulator's world
    sends it: (tick times, joint positions) from the start until they have stopped at the last
    (or `settle_s` after it)."""
    dt = 1.0 / STREAM_HZ
    follower = ProfileFollower(streamed[0], vmax, amax, lower, upper)
    ticks = np.arange(dt, times[-1] + dt / 2, dt)
    setpoints = np.column_stack([np.interp(ticks, times, streamed[:, j]) for j in range(streamed.shape[1])])
    if len(ticks) and ticks[-1] < times[-1] - 1e-12:
        setpoints = np.vstack([setpoints, streamed[-1]])  # the last period's setpoint is the goal
    positions = follow_setpoints(follower, setpoints, dt, int(settle_s * STREAM_HZ))
    return dt * np.arange(len(positions)), positions
