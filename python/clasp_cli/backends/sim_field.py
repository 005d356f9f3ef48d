"""What the simulated and the emulated backend share: the site's field at (seed, stop), its
cameras, the gripper bench for hand-aligned tests, camera frames and the calibration rig's
scene. The simulator's truth comes with every stop (for scoring only)."""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from .. import transforms as tf
from ..devices.ports import CameraFrame, GripperLoad
from ..errors import InputError
from .base import FROM_SITE, Backend, CalibrationScene, check_camera

# The simulated D435 renders at half its 1280 x 720 (640 x 360): perception's pixels per berry
# are the same as on the robot's frames at the detector's input size (the site's detector imgsz).
EYE_SCALE = 0.5
VISION_MISS_RATE = 0.2  # the eye-in-hand count of mature berries misses this share (SPEC 4)
BOARD_PX_PER_SQUARE = 128  # the simulated board's print: finer than any view's pixels
BOARD_MARGIN_SQUARES = 0.5
# how far the simulated rig sits from its description (a stand placed by hand, a plate
# screwed on): the calibration must not depend on either being exact
STAND_ERROR_M, STAND_ERROR_RAD = 0.02, math.radians(3)
PLATE_ERROR_M, PLATE_ERROR_RAD = 0.003, math.radians(1)


class SimulatedField(Backend):
    has_truth = True

    def __init__(self, robot, site, options=None):
        super().__init__(robot, site, options)
        self._fields: dict = {}  # (seed) -> the field at stop 0: a selectivity survey grips all its clusters
        self._arm = None

    @property
    def arm(self):
        """The arm the simulator builds (sim/kinematic_error.py): the nominal robot file with
        the site's error, or the one the options name. A calibrated robot file changes what the
        commands believe, never the simulated arm: that is built from the file it was solved from."""
        if self._arm is None:
            from ..robot import load_robot
            from ..sim.kinematic_error import simulated_arm

            seed = self.options.kinematic_error
            if seed == FROM_SITE:
                seed = self.site.kinematic_error if self.site is not None else None
            nominal = self.robot.model.nominal
            self._arm = simulated_arm(load_robot(nominal) if nominal else self.robot, seed, self.robot)
        return self._arm

    def _world(self, stop: int, calibration: CalibrationScene | None):
        from ..sim.world import SimWorld

        return SimWorld(
            self.robot,
            self.site,
            self.options.seed,
            stop,
            arm=self.arm,
            **(calibration.world_options if calibration else {}),
        )

    def _cameras(self, world, stop: int, eye_scale: float | None = None, labels: bool | None = None) -> list:
        """The global and the eye-in-hand camera, their frames posed by the site's hand-eye
        calibration where it has one."""
        from ..sim.adapters import SimCamera

        labels = self.options.labels if labels is None else labels
        scale = self.options.eye_scale if eye_scale is None else eye_scale
        return [
            SimCamera(world, "global", seed=stop, T_mount=self.site.global_camera.T_calibrated, labels=labels),
            SimCamera(
                world,
                "eye_in_hand",
                seed=stop,
                scale=scale,
                T_mount=self.site.eye_in_hand_camera.T_calibrated,
                labels=labels,
            ),
        ]

    def _vision_counter(self, world):
        """The detector's count of mature berries left on the gripped cluster, its misses included."""

        def count() -> int:
            bench = world.gripper_bench
            return bench.vision_count(VISION_MISS_RATE) if bench is not None else 0

        return count

    def _truth(self, world):
        from ..sim.adapters import SimTruth

        return SimTruth(world.field, world.picked, world.contacts.log)

    # -- the gripper on its own ----------------------------------------------------------
    def _field(self, seed: int):
        """The field at (seed, stop 0), made once."""
        from ..sim.field import generate_field

        if seed not in self._fields:
            self._fields[seed] = generate_field(self.site, seed, stop=0)
        return self._fields[seed]

    def field_clusters(self, seed: int) -> int:
        return len(self._field(seed).clusters)

    def _bench(self, load: GripperLoad):
        """The gripper bench with the load between its fingers, what was put there and its width."""
        from ..sim.gripper_physics import GripperBench, hand_aligned

        if load.cluster is None:
            return GripperBench(self.robot.model, load.seed, sphere_d_m=load.sphere_d_m), None, None
        field = self._field(load.seed)
        if not 0 <= load.cluster < len(field.clusters):
            raise InputError(f"cluster {load.cluster} does not exist at this stop (0..{len(field.clusters) - 1})")
        c = field.clusters[load.cluster]
        bench = GripperBench(
            self.robot.model,
            load.seed * 1009 + load.cluster,
            grasp=hand_aligned(c, [field.berries[i] for i in c.berries]),
        )
        held = {"id": c.id, "cultivar": c.cultivar, "length_mm": c.length_m * 1000, "width_mm": c.width_m * 1000}
        return bench, held, c.width_m

    # -- frames for the detector -------------------------------------------------------------
    def frames(self, camera: str, count: int) -> Iterator[CameraFrame]:
        """The global camera's view of each stop, or the eye-in-hand camera posed at a scan
        pose before each cluster in turn (the views the harvest's local stage gets); frames
        keep the simulator's labels (tests score the boxes against them)."""
        from ..sim.snapshot import scan_configuration
        from ..sim.world import SimWorld

        check_camera(camera)
        made, stop = 0, 0
        while made < count:
            world = SimWorld(self.robot, self.site, self.options.seed, stop, arm=self.arm)
            glob, eye = self._cameras(world, stop, EYE_SCALE, labels=True)
            try:
                if camera == "global":
                    yield glob.grab()
                    made += 1
                else:
                    for cluster in world.field.clusters:
                        q = scan_configuration(self.robot, cluster.centroid)
                        if q is None:
                            continue
                        world.set_configuration(q)
                        yield eye.grab()
                        made += 1
                        if made == count:
                            break
            finally:
                glob.close()
                eye.close()
            stop += 1
            if stop > 10 * count:
                raise InputError(f"the simulated arm reached no cluster in {stop} stops at site {self.site.name}")

    # -- the calibration rig -----------------------------------------------------------------
    def calibration_scene(self, setup, seed: int) -> CalibrationScene:
        """Bare ground, the board where the rig puts it (give or take the hand's placement),
        and the true mount to compare with."""
        from ..sim.calib_board import BoardPlacement
        from ..sim.field import bare_field

        rng = np.random.default_rng([seed, 0xB0A2D])
        board = setup.rig.board
        margin = BOARD_MARGIN_SQUARES * board.square_m
        extent = (-margin, -margin, board.size_m[0] + margin, board.size_m[1] + margin)
        image = board.image(BOARD_PX_PER_SQUARE, BOARD_MARGIN_SQUARES)
        if setup.camera == "eye-in-hand":
            T = setup.view_model(self.robot).T_board @ _jitter(rng, STAND_ERROR_M, STAND_ERROR_RAD)
            placement = BoardPlacement(image, extent, "world", T)
        else:
            placement = BoardPlacement(
                image, extent, "tool", setup.rig.T_tool_board @ _jitter(rng, PLATE_ERROR_M, PLATE_ERROR_RAD)
            )
        options = {"field": bare_field(self.site, seed), "board": placement, "q0": setup.rig.home_q}
        return CalibrationScene(options, setup.T_nominal)


def _jitter(rng, meters: float, radians: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return tf.from_vec(np.r_[axis / np.linalg.norm(axis) * rng.uniform(0, radians), rng.uniform(-1, 1, 3) * meters])
