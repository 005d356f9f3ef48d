"""Building tool targets from a position, an approach axis and a roll about it."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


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
