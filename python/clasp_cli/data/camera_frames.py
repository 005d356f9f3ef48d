"""Frames for `clasp detect predict --camera`: from the robot's cameras, or from the simulator,
where the eye-in-hand camera is posed at a scan pose before each cluster in turn (the views the
harvest's local stage gets) and the global camera looks at the row from its mount."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..devices.ports import CameraFrame
from ..errors import InputError
from ..robot import Robot
from ..site import Site

CAMERAS = ("global", "eye_in_hand")


def _sim_frames(camera: str, robot: Robot, site: Site, seed: int, frames: int) -> Iterator[CameraFrame]:
    from ..harvest.backends import EYE_SCALE, sim_cameras
    from ..sim.snapshot import scan_configuration
    from ..sim.world import SimWorld
    made, stop = 0, 0
    while made < frames:
        world = SimWorld(robot, site, seed, stop)
        glob, eye = sim_cameras(world, site, stop, EYE_SCALE, labels=True)   # the truth beside the boxes (tests score them)
        try:
            if camera == "global":
                yield glob.grab()
                made += 1
            else:
                for cluster in world.field.clusters:
                    q = scan_configuration(robot, cluster.centroid)
                    if q is None:
                        continue
                    world.set_configuration(q)
                    yield eye.grab()
                    made += 1
                    if made == frames:
                        break
        finally:
            glob.close()
            eye.close()
        stop += 1
        if stop > 10 * frames:
            raise InputError(f"the simulated arm reached no cluster in {stop} stops at site {site.name}")


def _robot_frames(camera: str, frames: int) -> Iterator[CameraFrame]:
    if camera == "eye_in_hand":
        from ..devices.hw.realsense import RealSenseCamera
        cam = RealSenseCamera(lambda: np.eye(4))       # the pose does not matter to boxes
    else:
        from ..devices.hw.zed import ZedCamera
        cam = ZedCamera(np.eye(4))
    try:
        for _ in range(frames):
            yield cam.grab()
    finally:
        cam.close()


def camera_frames(camera: str, backend: str, robot: Robot, site: Site, seed: int, frames: int) -> Iterator[CameraFrame]:
    """`frames` frames from `camera` on the simulator (`sim`) or the robot (`hw`)."""
    if camera not in CAMERAS:
        raise InputError(f"unknown camera {camera!r}: one of {', '.join(CAMERAS)}")
    if frames < 1:
        raise InputError("--frames must be at least 1")
    if backend == "sim":
        return _sim_frames(camera, robot, site, seed, frames)
    if backend == "hw":
        return _robot_frames(camera, frames)
    raise InputError(f"unknown backend {backend!r}: sim or hw")
