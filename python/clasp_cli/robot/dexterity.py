"""Workspace and orientation dexterity (SPEC 3) over the native core.

The (R, Z) cross-section is sampled on a square grid; each cell centre P gets reachable and
rho(P) = |S(P)| / 2 pi, estimated as the share of a uniform set of cluster-axis directions
that some configuration reaching P aligns the band axis y_T with (see
cpp/include/clasp/dexterity.hpp for how alignment is solved). Statistics weigh each cell by
the volume it sweeps about the base axis over the azimuth range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import _native
from ..errors import InputError
from .robot import Robot

DEFAULT_GRID_M = 0.025
DEFAULT_DIRECTIONS = 4000
DEFAULT_WRIST_STEP_RAD = math.radians(1.5)
CHUNKS = 60  # progress updates over a map


@dataclass(frozen=True)
class DexteritySettings:
    grid_m: float = DEFAULT_GRID_M
    directions: int = DEFAULT_DIRECTIONS
    wrist_step_rad: float = DEFAULT_WRIST_STEP_RAD
    threads: int = 0

    def __post_init__(self):
        if not (0.001 <= self.grid_m <= 0.5):
            raise InputError(f"the grid must be between 1 and 500 mm, got {self.grid_m * 1000:g} mm")
        if not (10 <= self.directions <= 1_000_000):
            raise InputError(f"directions must be between 10 and 1000000, got {self.directions}")
        if not (math.radians(0.05) <= self.wrist_step_rad <= math.radians(20)):
            raise InputError(
                f"the wrist step must be between 0.05 and 20 deg, got {math.degrees(self.wrist_step_rad):g}"
            )

    def native(self) -> "_native.DexterityOptions":
        o = _native.DexterityOptions()
        o.wrist_step = self.wrist_step_rad
        o.threads = self.threads
        return o


@dataclass
class DexterityMap:
    R_m: np.ndarray  # (nR,) cell centres
    Z_m: np.ndarray  # (nZ,)
    reachable: np.ndarray  # (nZ, nR) bool
    rho: np.ndarray  # (nZ, nR), NaN where unreachable
    settings: DexteritySettings
    azimuth_range_rad: float
    pivot_m: np.ndarray  # elevation pivot (frame-1 origin), base frame

    def cell_volume_m3(self) -> np.ndarray:
        """Volume each cell sweeps about the base axis over the azimuth range, (nZ, nR)."""
        g = self.settings.grid_m
        return np.broadcast_to(self.azimuth_range_rad * self.R_m[None, :] * g * g, self.reachable.shape)

    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        return np.meshgrid(self.R_m, self.Z_m)


def elevation_pivot(robot: Robot) -> np.ndarray:
    return robot.frames(np.clip(np.zeros(6), *robot.limits))[1][:3, 3]


def reach(robot: Robot, settings: DexteritySettings) -> dict:
    """TCP distance from the elevation pivot (m): neutral wrist, and with wrist articulation."""
    return _native.reach_range(robot.chain, settings.native())


def compute_map(
    robot: Robot, settings: DexteritySettings, progress: Callable[[int, int], None] | None = None
) -> DexterityMap:
    """The dexterity map of the cross-section. progress(done, total) is called between chunks."""
    g = settings.grid_m
    pivot = elevation_pivot(robot)
    r = reach(robot, settings)
    lo, hi = robot.limits
    R = (np.arange(int(math.ceil(r["max_m"] / g))) + 0.5) * g
    z0 = math.floor((pivot[2] - r["max_m"]) / g) * g
    Z = z0 + (np.arange(int(math.ceil(2 * r["max_m"] / g)) + 1) + 0.5) * g
    RR, ZZ = np.meshgrid(R, Z)
    # Only cells whose centre can lie in the spherical shell about the pivot are solved.
    dist = np.hypot(RR - pivot[0], ZZ - pivot[2])
    candidates = np.flatnonzero((dist >= r["min_m"] - g) & (dist <= r["max_m"] + g))
    directions = _native.fibonacci_hemisphere(settings.directions)
    positions = np.column_stack([RR.ravel()[candidates], ZZ.ravel()[candidates]])
    reachable = np.zeros(RR.size, bool)
    rho = np.full(RR.size, np.nan)
    options = settings.native()
    chunks = np.array_split(np.arange(len(candidates)), min(CHUNKS, max(1, len(candidates))))
    done = 0
    for chunk in chunks:
        ok, values = _native.dexterity_cells(robot.chain, positions[chunk], directions, options)
        idx = candidates[chunk]
        reachable[idx] = ok
        rho[idx] = np.where(ok, values, np.nan)
        done += len(chunk)
        if progress:
            progress(done, len(candidates))
    return DexterityMap(R, Z, reachable.reshape(RR.shape), rho.reshape(RR.shape), settings, float(hi[0] - lo[0]), pivot)


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    order = np.argsort(values)
    v, w = values[order], weights[order]
    cum = np.cumsum(w) - 0.5 * w  # each sample sits at the middle of its weight
    return float(np.interp(q * w.sum(), cum, v))


def convergence_uncertainty_pp(robot: Robot, m: DexterityMap, cells: int = 48) -> dict:
    """How far the map's rho is from a finer sampling (half the wrist step, four times the
    directions) on a spread sample of reachable cells, in percentage points."""
    RR, ZZ = m.positions()
    idx = np.flatnonzero(m.reachable.ravel())
    if idx.size == 0:
        return {"rms_pp": 0.0, "max_pp": 0.0, "cells": 0}
    pick = idx[np.linspace(0, idx.size - 1, min(cells, idx.size)).round().astype(int)]
    fine = DexteritySettings(
        m.settings.grid_m, 4 * m.settings.directions, m.settings.wrist_step_rad / 2, m.settings.threads
    )
    _, rho_fine = _native.dexterity_cells(
        robot.chain,
        np.column_stack([RR.ravel()[pick], ZZ.ravel()[pick]]),
        _native.fibonacci_hemisphere(fine.directions),
        fine.native(),
    )
    diff = (m.rho.ravel()[pick] - rho_fine) * 100
    return {
        "rms_pp": float(np.sqrt(np.mean(diff**2))),
        "max_pp": float(np.max(np.abs(diff))),
        "mean_pp": float(np.mean(diff)),
        "cells": int(pick.size),
        "fine_directions": fine.directions,
        "fine_wrist_step_deg": math.degrees(fine.wrist_step_rad),
    }


def summarise(robot: Robot, m: DexterityMap, inner_mm: float = 1000.0, low_z_mm: float = 400.0) -> dict:
    """Volume-weighted statistics of a map (SPEC 3), lengths in mm where the key says so."""
    r = reach(robot, m.settings)
    w = m.cell_volume_m3()[m.reachable]
    rho = m.rho[m.reachable]
    RR, ZZ = m.positions()
    dist = np.hypot(RR - m.pivot_m[0], ZZ - m.pivot_m[2])[m.reachable]
    z = ZZ[m.reachable]

    def region_mean(mask: np.ndarray) -> float | None:
        return float(np.average(rho[mask], weights=w[mask])) if mask.any() else None

    out = {
        "volume_m3": float(w.sum()),
        "reach_min_mm": r["min_m"] * 1000,
        "reach_max_mm": r["max_m"] * 1000,
        "reach_neutral_min_mm": r["neutral_min_m"] * 1000,
        "reach_neutral_max_mm": r["neutral_max_m"] * 1000,
        "cells_reachable": int(m.reachable.sum()),
    }
    if rho.size:
        out.update(
            {
                "rho_median": weighted_quantile(rho, w, 0.5),
                "rho_q1": weighted_quantile(rho, w, 0.25),
                "rho_q3": weighted_quantile(rho, w, 0.75),
                "rho_mean": float(np.average(rho, weights=w)),
                "frac_rho_gt_20": float(w[rho > 0.2].sum() / w.sum()),
                "region_inner_mean": region_mean(dist <= inner_mm / 1000),
                "region_low_mean": region_mean(z < low_z_mm / 1000),
            }
        )
    out["regions"] = {
        "inner": f"reach_min to {inner_mm:g} mm from the elevation pivot",
        "low": f"Z below {low_z_mm:g} mm",
    }
    return out


def default_marks(m: DexterityMap) -> list[tuple[float, float]]:
    """Three positions spread through the workspace: reachable cells nearest to the inner,
    middle and outer radius at the pivot height's median reachable Z band."""
    RR, ZZ = m.positions()
    ok = m.reachable
    if not ok.any():
        return []
    dist = np.hypot(RR - m.pivot_m[0], ZZ - m.pivot_m[2])
    d_lo, d_hi = dist[ok].min(), dist[ok].max()
    elev = np.arctan2(RR - m.pivot_m[0], ZZ - m.pivot_m[2])  # from the vertical
    e_mid = np.median(elev[ok])
    marks = []
    for frac, de in ((0.1, -0.35), (0.5, 0.0), (0.9, 0.35)):
        target_d = d_lo + frac * (d_hi - d_lo)
        cost = np.where(ok, np.abs(dist - target_d) + 0.3 * np.abs(elev - (e_mid + de)), np.inf)
        i = np.unravel_index(np.argmin(cost), cost.shape)
        marks.append((float(RR[i]), float(ZZ[i])))
    return marks


def achievable(robot: Robot, R_m: float, Z_m: float, directions: np.ndarray, settings: DexteritySettings) -> np.ndarray:
    return _native.achievable_directions(robot.chain, R_m, Z_m, directions, settings.native())


def neutral_axis(robot: Robot, R_m: float, Z_m: float) -> np.ndarray:
    """The gripper axis z_T of a configuration reaching (R, 0, Z) with the wrist neutral; the
    direction from the elevation pivot where the neutral wrist cannot reach it."""
    lo, hi = robot.limits
    wrist = np.clip(np.zeros(3), lo[3:], hi[3:])
    for s in _native.solve_shoulder(robot.chain, np.array([R_m, 0.0, Z_m]), wrist):
        q = np.concatenate([s, wrist])
        if lo[1] <= q[1] <= hi[1] and lo[2] <= q[2] <= hi[2]:
            return robot.fk(q)[:3, 2]
    v = np.array([R_m, 0.0, Z_m]) - elevation_pivot(robot)
    return v / np.linalg.norm(v)


def lambert_disc(directions: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Lambert azimuthal equal-area projection of RP^2 about `centre`, scaled to the unit
    disc: a direction along the centre maps to 0, one perpendicular to it to the rim; equal
    solid angles map to equal areas (the hemisphere's 2 pi sr fill the disc's pi)."""
    c = centre / np.linalg.norm(centre)
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    d = np.where((d @ c)[:, None] < 0, -d, d)  # s ~ -s: take the representative facing c
    helper = np.array([0.0, 0.0, 1.0]) if abs(c[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, c)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    r = np.linalg.norm(d - c, axis=1) / math.sqrt(2.0)  # the chord is 2 sin(theta / 2); rim at sqrt(2)
    phi = np.arctan2(d @ e2, d @ e1)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def lambert_disc_inverse(xy: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Directions of points of the unit disc (the inverse of lambert_disc)."""
    c = centre / np.linalg.norm(centre)
    helper = np.array([0.0, 0.0, 1.0]) if abs(c[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, c)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    r = np.clip(np.hypot(xy[:, 0], xy[:, 1]) * math.sqrt(2.0), 0.0, math.sqrt(2.0))
    cos_t = 1.0 - r**2 / 2.0
    sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, 1.0))
    phi = np.arctan2(xy[:, 1], xy[:, 0])
    return cos_t[:, None] * c + sin_t[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
