"""One stop seen by both cameras: the world, a frame from each camera, the berry labels and
which clusters each camera sees. What `clasp sim field|view|dataset` are made of."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..devices.ports import CameraFrame
from ..planning.scan import RELAXED_M
from ..robot import Robot
from ..robot.targets import SCAN_STANDOFF_M, natural_roll, scan_target
from ..site import Site
from .adapters import SimCamera
from .render import cluster_visibility
from .world import SimWorld


def scan_configuration(
    robot: Robot,
    p_cluster: np.ndarray,
    standoff_m: float = SCAN_STANDOFF_M,
    yaw_rad: float = 0.0,
    pitch_rad: float = 0.0,
):
    """A configuration at SPEC 2.2's scan pose before a cluster (with yaw/pitch offsets), as
    the harvest takes one (pose mode at the arm's natural roll, within 15 mm and eps_R); None
    where the arm cannot take it."""
    res = robot.ik(scan_target(p_cluster, standoff_m, natural_roll(robot), yaw_rad, pitch_rad), mode="pose")
    ok = res.position_error_m <= RELAXED_M and res.orientation_error_rad <= robot.model.ik.orientation_rad
    return np.array(res.q) if ok else None


@dataclass
class Snapshot:
    world: SimWorld
    frames: dict[str, CameraFrame]
    visible: dict[str, dict[int, bool]]
    eye_in_hand_target: int | None  # the cluster the eye-in-hand view was taken of

    def ground_truth(self) -> dict:
        truth = self.world.field.ground_truth()
        truth["visible_global_fraction"] = (
            float(np.mean([c["visible_global"] for c in truth["clusters"]])) if truth["clusters"] else 0.0
        )
        truth["eye_in_hand_target"] = self.eye_in_hand_target
        truth["cameras"] = {
            name: {
                "T_base_cam": f.T_base_cam.tolist(),
                "intrinsics": vars(f.intrinsics),
                "labels": len(f.extra["labels"]),
            }
            for name, f in self.frames.items()
        }
        return truth


def _look(world: SimWorld, which: str, seed: int, scale: float, frames: dict, visible: dict) -> None:
    """Grab one camera's frame and mark which clusters it sees."""
    cam = SimCamera(world, which, seed=seed, scale=scale)
    try:
        frames[which] = cam.grab()
    finally:
        cam.close()
    visible[which] = cluster_visibility(world.field, frames[which].extra["labels"])
    for c in world.field.clusters:
        c.visible[which] = visible[which][c.id]


def take_snapshot(
    robot: Robot, site: Site, seed: int, stop: int = 0, scale: float = 1.0, eye_cluster: int | None = None
) -> Snapshot:
    """Render the stop from the global camera (arm stowed upright, q = 0) and from the
    eye-in-hand camera at a scan pose before one cluster (the nearest the global camera
    sees, unless `eye_cluster` is given)."""
    world = SimWorld(robot, site, seed, stop)
    frames, visible = {}, {}
    _look(world, "global", 0, scale, frames, visible)
    order = sorted(world.field.clusters, key=lambda c: np.linalg.norm(c.centroid[:2]))
    candidates = [c for c in order if eye_cluster is None and visible["global"][c.id]] + [
        c for c in order if eye_cluster is None or c.id == eye_cluster
    ]
    target = None
    for c in candidates:
        q = scan_configuration(robot, c.centroid)
        if q is not None:
            world.set_configuration(q)
            target = c.id
            break
    _look(world, "eye_in_hand", 1, scale, frames, visible)
    return Snapshot(world, frames, visible, target)
