"""Rigid transforms as 4x4 matrices, and the small vocabulary calibration needs of them."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def make(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def from_vec(v: np.ndarray) -> np.ndarray:
    """(6,) [rotation vector (rad), translation (m)] to a transform."""
    return make(Rotation.from_rotvec(v[:3]).as_matrix(), v[3:6])


def to_vec(T: np.ndarray) -> np.ndarray:
    return np.r_[Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]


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
    return Rotation.from_matrix(R).as_quat()   # scipy's order: x, y, z, w


def from_quaternion_xyzw(q, t) -> np.ndarray:
    return make(Rotation.from_quat(q).as_matrix(), t)
