"""Building tool targets from a position, an approach axis and a roll about it."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

SCAN_STANDOFF_M = 0.14  # SPEC 2.2: the scan pose sits 140 mm from the region, towards the base


def tool_target(p_base_m, approach, roll_rad: float) -> np.ndarray:
    """T_base_tool with origin p, z_T along `approach`, turned by `roll_rad` about z_T.

    At roll 0 the finger closure axis x_T is horizontal (perpendicular to z_T and to the base
    z axis; the base x axis when z_T is vertical), so y_T leans towards the base z axis as
    far as z_T allows. Positive roll turns x_T towards y_T.
    """
    z = np.asarray(approach, dtype=float)
    p = np.asarray(p_base_m, dtype=float)
    if z.shape != (3,) or p.shape != (3,) or not (np.all(np.isfinite(z)) and np.all(np.isfinite(p))):
        raise InputError("position and approach must be three finite numbers each")
    n = np.linalg.norm(z)
    if n < 1e-12:
        raise InputError("the approach axis must not be zero")
    z = z / n
    x = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, p
    return T


def natural_roll(robot) -> float:
    """The roll, in tool_target's convention, of the arm's straight wrist with the boom
    horizontal: the posture its wrist turns away from least (0 for the gripper mounted with y_T
    vertical, -90 deg for SPEC 1.1's bare last frame)."""
    lo, hi = robot.limits
    T = robot.fk(np.clip([0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0], lo, hi))
    x0 = tool_target(T[:3, 3], T[:3, 2], 0.0)[:3, :3]
    x_T = T[:3, 0]
    return math.atan2(float(x_T @ x0[:, 1]), float(x_T @ x0[:, 0]))


def scan_target(
    p_region, standoff_m: float = SCAN_STANDOFF_M, roll_rad: float = 0.0, yaw_rad: float = 0.0, pitch_rad: float = 0.0
) -> np.ndarray:
    """SPEC 2.2's scan pose: the tool `standoff_m` from the region along the horizontal from
    the base, facing it; yaw (about the vertical) and pitch (downwards) offsets turn the
    approach from there, as the wrist search of SPEC 5.1 does."""
    p = np.asarray(p_region, dtype=float)
    radial = np.array([p[0], p[1], 0.0])
    if np.linalg.norm(radial) < 1e-9:
        raise InputError("a region on the base axis has no horizontal direction from the base")
    radial /= np.linalg.norm(radial)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    approach = np.array([c * radial[0] - s * radial[1], s * radial[0] + c * radial[1], 0.0])
    approach = math.cos(pitch_rad) * approach + math.sin(pitch_rad) * np.array([0.0, 0.0, -1.0])
    return tool_target(p - standoff_m * approach, approach, roll_rad)
