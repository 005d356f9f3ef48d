"""Seeded generation of the bush section in front of the robot at one stop, with ground truth
for every berry and cluster. Positions in the arm base frame (m)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import Spread
from ..site import Site

MIN_DETACH_N = 0.05
LEAF_SHELL_M = 0.15
LEAF_THICKNESS_M = 0.0012  # a leaf's blade, as drawn (sim/mjcf.py leaf_mesh)


@dataclass
class Berry:
    id: int
    cluster: int
    p: np.ndarray  # centre
    diameter_m: float
    mature: bool
    semi_mature: bool  # drawn between green and blue; labelled immature (SPEC 4)
    detach_force_n: float


@dataclass
class Cluster:
    id: int
    cultivar: str
    top: np.ndarray  # where the stem (peduncle) leaves the branch
    axis: np.ndarray  # unit cluster axis s, pointing from the top down the cluster
    berries: list[int]
    centroid: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length_m: float = 0.0  # extent of the berries along the axis
    width_m: float = 0.0  # largest extent across it
    visible: dict = field(default_factory=dict)  # camera name -> bool, filled by the renderer


@dataclass
class Leaf:
    p: np.ndarray
    R: np.ndarray  # (3, 3): columns leaf length, width, normal
    length_m: float
    width_m: float


@dataclass
class Cane:
    p0: np.ndarray
    p1: np.ndarray
    radius_m: float


@dataclass
class Field:
    site: str
    seed: int
    stop: int
    hour: float
    berries: list[Berry]
    clusters: list[Cluster]
    leaves: list[Leaf]
    canes: list[Cane]
    twigs: list[Cane]
    ground_z_m: float

    def ground_truth(self) -> dict:
        """JSON-ready truth of the stop."""
        return {
            "site": self.site,
            "seed": self.seed,
            "stop": self.stop,
            "hour": self.hour,
            "clusters": [
                {
                    "id": c.id,
                    "cultivar": c.cultivar,
                    "centroid_m": c.centroid.tolist(),
                    "axis": c.axis.tolist(),
                    "length_m": c.length_m,
                    "width_m": c.width_m,
                    "n_mature": sum(self.berries[b].mature for b in c.berries),
                    "n_immature": sum(not self.berries[b].mature for b in c.berries),
                    "visible_global": bool(c.visible.get("global", False)),
                    "visible": dict(c.visible),
                }
                for c in self.clusters
            ],
            "berries": [
                {
                    "id": b.id,
                    "cluster": b.cluster,
                    "p_m": b.p.tolist(),
                    "diameter_m": b.diameter_m,
                    "maturity": "mature" if b.mature else ("semi-mature" if b.semi_mature else "immature"),
                    "detach_force_n": b.detach_force_n,
                }
                for b in self.berries
            ],
        }


def occupied(f: Field, points: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Per point (N, 3), whether a cane or a leaf (a disc LEAF_THICKNESS_M thick, as
    sim/mjcf.py draws it) of the bush at rest comes within `tolerance_m` of it: the truth a map
    of the canopy is scored against (the berries are kept apart from it, as the map keeps
    them)."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, float).reshape(-1, 3)
    out = np.zeros(len(p), bool)
    for c in f.canes:
        d = c.p1 - c.p0
        t = np.clip((p - c.p0) @ d / (d @ d), 0.0, 1.0)
        out |= np.linalg.norm(p - c.p0 - t[:, None] * d, axis=1) <= c.radius_m + tolerance_m
    tree = cKDTree(p)
    for leaf in f.leaves:
        near = tree.query_ball_point(leaf.p, leaf.length_m / 2 + tolerance_m)
        if near:
            local = (p[near] - leaf.p) @ leaf.R  # along its length, its width, its normal
            a, b = leaf.length_m / 2 + tolerance_m, leaf.width_m / 2 + tolerance_m
            inside = (local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0
            inside &= np.abs(local[:, 2]) <= LEAF_THICKNESS_M / 2 + tolerance_m
            out[np.asarray(near)[inside]] = True
    return out


def _draw(rng, s: Spread, low=None, high=None) -> float:
    v = rng.normal(s.mean, s.sd)
    if low is not None:
        v = max(low, v)
    if high is not None:
        v = min(high, v)
    return float(v)


def _unit(v):
    return v / np.linalg.norm(v)


def _cross(a, b) -> np.ndarray:
    """a x b for 3-vectors: np.cross's result to the bit, 20x faster on single vectors, which
    matters for the thousands of leaves of a stop (np.cross took 1.4 s of a stop's 2 s)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def frame_with_axis(axis) -> np.ndarray:
    """Two unit vectors perpendicular to axis (and to each other)."""
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    u = _unit(_cross(axis, helper))
    return np.column_stack([u, _cross(axis, u)])


def _cluster_berries(rng, n, d_mean, d_sd, axis):
    """Berries packed around the stem in rings of 2-4, each on a short pedicel; returns
    offsets from the cluster top and diameters."""
    uv = frame_with_axis(axis)
    offsets, diams = [], []
    t = 0.6 * d_mean
    ring_angle = rng.uniform(0, 2 * math.pi)
    while len(offsets) < n:
        k = min(int(rng.integers(2, 5)), n - len(offsets))
        radius = 0.55 * d_mean * rng.uniform(0.8, 1.15)
        for j in range(k):
            a = ring_angle + 2 * math.pi * j / k + rng.normal(0, 0.2)
            d = max(0.6 * d_mean, rng.normal(d_mean, d_sd))
            radial = uv @ np.array([math.cos(a), math.sin(a)]) * (radius if k > 1 else 0.2 * radius)
            offsets.append(axis * (t + rng.normal(0, 0.1 * d_mean)) + radial)
            diams.append(d)
        ring_angle += 2.4
        t += 0.8 * d_mean
    return np.array(offsets), np.array(diams)


def _sun_hour(rng, site: Site) -> float:
    lo, hi = site.light.hours
    return float(rng.uniform(lo, hi)) if hi > lo else lo


def generate_field(site: Site, seed: int, stop: int = 0) -> Field:
    """The bush section at stop `stop`; the same (site, seed, stop) gives the same field."""
    rng = np.random.default_rng([seed, stop, 0xC1A5])
    c = site.canopy
    ground = -site.platform_height_m
    y_lo, y_hi = -c.width_m / 2, c.width_m / 2

    canes = []
    for _ in range(int(rng.integers(c.canes_min, c.canes_max + 1))):
        base = np.array(
            [rng.uniform(c.front_x_m + 0.1 * c.depth_m, c.front_x_m + 0.9 * c.depth_m), rng.uniform(y_lo, y_hi), ground]
        )
        top = base + np.array([rng.normal(0, 0.1), rng.normal(0, 0.1), c.cluster_z_m[1] + 0.35 - ground])
        canes.append(Cane(base, top, c.cane_radius_m * rng.uniform(0.7, 1.2)))

    berries, clusters, twigs = [], [], []
    weights = np.array([cv.share for cv in site.cultivars])
    for cid in range(int(rng.integers(c.clusters_min, c.clusters_max + 1))):
        cv = site.cultivars[int(rng.choice(len(site.cultivars), p=weights / weights.sum()))]
        tilt = abs(_draw(rng, site.canopy.cluster_tilt_rad))
        heading = rng.uniform(0, 2 * math.pi)
        axis = _unit(
            np.array([math.sin(tilt) * math.cos(heading), math.sin(tilt) * math.sin(heading), -math.cos(tilt)])
        )
        top = np.array(
            [rng.uniform(c.front_x_m, c.front_x_m + c.depth_m), rng.uniform(y_lo, y_hi), rng.uniform(*c.cluster_z_m)]
        )
        n = int(rng.integers(cv.berries_min, cv.berries_max + 1))
        offsets, diams = _cluster_berries(rng, n, cv.berry_diameter_m.mean, cv.berry_diameter_m.sd, axis)
        p_mature = min(1.0, max(0.0, _draw(rng, cv.mature_fraction)))
        ids = []
        for off, d in zip(offsets, diams):
            mature = bool(rng.random() < p_mature)
            semi = (not mature) and bool(rng.random() < site.semi_mature_share)
            force = _draw(rng, site.detach_mature_n if mature else site.detach_immature_n, low=MIN_DETACH_N)
            b = Berry(len(berries), cid, top + off, float(d), mature, semi, force)
            berries.append(b)
            ids.append(b.id)
        cl = Cluster(cid, cv.name, top, axis, ids)
        P = np.array([berries[i].p for i in ids])
        r = np.array([berries[i].diameter_m / 2 for i in ids])
        cl.centroid = P.mean(axis=0)
        along = (P - cl.centroid) @ axis
        cl.length_m = float((along + r).max() - (along - r).min())
        across = P - cl.centroid - np.outer(along, axis)
        uv = frame_with_axis(axis)
        spans = [(across @ uv[:, k] + r).max() - (across @ uv[:, k] - r).min() for k in range(2)]
        cl.width_m = float(max(spans))
        clusters.append(cl)
        # the peduncle, up to the branch it hangs from
        twigs.append(Cane(top - axis * 0.01, top + np.array([rng.normal(0, 0.02), rng.normal(0, 0.02), 0.06]), 0.0015))

    # Foliage is densest on the outer shell of a bush: depth into the canopy is exponential
    # (mean LEAF_SHELL_M), from just outside the front face, so that the front hides what lies
    # behind it as a real bush does.
    leaves = []
    volume = c.width_m * c.depth_m * (c.cluster_z_m[1] + 0.25 - (c.cluster_z_m[0] - 0.15))
    for _ in range(int(rng.poisson(c.leaf_density_per_m3 * volume))):
        depth = min(c.depth_m + 0.05, rng.exponential(LEAF_SHELL_M))
        p = np.array(
            [
                c.front_x_m - 0.05 + depth,
                rng.uniform(y_lo - 0.1, y_hi + 0.1),
                rng.uniform(c.cluster_z_m[0] - 0.15, c.cluster_z_m[1] + 0.25),
            ]
        )
        normal = _unit(rng.normal(size=3))
        length_dir = _unit(_cross(normal, _unit(rng.normal(size=3))))
        L = _draw(rng, c.leaf_length_m, low=0.01)
        leaves.append(
            Leaf(p, np.column_stack([length_dir, _cross(normal, length_dir), normal]), L, L * c.leaf_width_ratio)
        )

    return Field(site.name, seed, stop, _sun_hour(rng, site), berries, clusters, leaves, canes, twigs, ground)


def bare_field(site: Site, seed: int) -> Field:
    """The site's ground with no bush on it: a calibration in the open."""
    return Field(site.name, seed, 0, float(site.light.solar_noon), [], [], [], [], [], -site.platform_height_m)
