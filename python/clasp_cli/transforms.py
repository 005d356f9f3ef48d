"""Rigid transforms as 4x4 matrices and the small vocabulary the toolkit needs of them: made
from a rotation and a translation, a rotation vector, roll-pitch-yaw, a quaternion or a camera
looking at a point; inverted, averaged, compared."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import ConfigError


def make(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def from_vec(v: np.ndarray) -> np.ndarray:
    """(6,) [rotation vector (rad), translation (m)] to a transform."""
    return make(Rotation.from_rotvec(v[:3]).as_matrix(), v[3:6])


def inv(T: np.ndarray) -> np.ndarray:
    R, t = T[..., :3, :3], T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1
    return out


def rotation_deg(R: np.ndarray) -> float:
    """The angle of a rotation matrix, degrees."""
    c = (np.trace(R) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) between two transforms."""
    return rotation_deg(T_est[:3, :3].T @ T_true[:3, :3]), float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]) * 1000)


def average(Ts: np.ndarray) -> np.ndarray:
    """The mean of nearby transforms (chordal rotation mean, mean translation)."""
    Ts = np.asarray(Ts)
    return make(Rotation.from_matrix(Ts[:, :3, :3]).mean().as_matrix(), Ts[:, :3, 3].mean(axis=0))


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_quat()  # scipy's order: x, y, z, w


def from_quaternion_xyzw(q, t) -> np.ndarray:
    return make(Rotation.from_quat(q).as_matrix(), t)


def look_at(position, target) -> np.ndarray:
    """OpenCV camera pose at `position` looking at `target`, image x horizontal."""
    p, t = np.asarray(position, float), np.asarray(target, float)
    z = t - p
    norm = np.linalg.norm(z)
    if not norm > 1e-9:
        raise ConfigError("a camera cannot look at its own position (look_at_m equals xyz_m)")
    z /= norm
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        raise ConfigError("a camera cannot look straight up or down with look_at_m")
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = p
    return T


def rpy_matrix(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), angles in radians."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
