"""How the arm's controllers follow a streamed trajectory: the host sends the path's sample for
each period (50 Hz) and every actuator heads for it on its own trapezoid (the stepper
firmware's stop-distance law, the Dynamixels' profile), re-planned as each setpoint comes. The
simulator runs this law; the motion planner predicts with it what the arm will really do, which
trails the plan by up to v^2 / 2a while a joint cruises."""

from __future__ import annotations

import numpy as np

from .._native import ProfileFollower, follow_setpoints
from ..devices.ports import STREAM_HZ

__all__ = ["STREAM_HZ", "ProfileFollower", "predicted_execution"]


def predicted_execution(times: np.ndarray, path: np.ndarray, vmax, amax, lower, upper, settle_s: float = 5.0):
    """What the controllers do when the path (from rest at its first sample) is streamed at
    STREAM_HZ, each period's setpoint the path's sample at the period's end as the simulator's
    world sends it: (tick times, joint positions) from the start until they have stopped at the
    path's end (or `settle_s` after it)."""
    dt = 1.0 / STREAM_HZ
    follower = ProfileFollower(path[0], vmax, amax, lower, upper)
    ticks = np.arange(dt, times[-1] + dt / 2, dt)
    setpoints = np.column_stack([np.interp(ticks, times, path[:, j]) for j in range(path.shape[1])])
    if len(ticks) and ticks[-1] < times[-1] - 1e-12:
        setpoints = np.vstack([setpoints, path[-1]])  # the last period's setpoint is the goal
    positions = follow_setpoints(follower, setpoints, dt, int(settle_s * STREAM_HZ))
    return dt * np.arange(len(positions)), positions
