"""The simulated world of one stop: MuJoCo model and data, the joints' profile followers,
and simulated time. Deterministic for a (site, seed, stop)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from ..devices.camera_model import load_camera_model
from ..devices.hw.dynamixel_tables import RAD_S_PER_UNIT
from ..robot import Robot
from ..robot.actuator_profile import STREAM_HZ, ProfileFollower
from ..site import Site
from .canopy_contact import CanopyContacts
from .field import Field, generate_field
from .gripper_physics import R_WORLD_TOOL, GripperBench, in_the_jaws
from .kinematic_error import SimulatedArm, exact_arm
from .mjcf import CLIP_EXTENT_M, scene_mjcf

CONTROL_HZ = STREAM_HZ
# The arm counts as at rest below this joint speed (rad/s, m/s): with its setpoint still and
# nothing in contact, the world would not change if stepped, and time advances without it.
REST_SPEED = 1e-5
OUT_OF_VIEW_M = 100 * CLIP_EXTENT_M  # past the cameras' far planes (50 times the extent)


@dataclass(frozen=True)
class GraspRecord:
    """One closing of the gripper in the field: which berries it held, which it detached."""

    t_end: float
    berries: tuple[int, ...]
    detached: tuple[int, ...]


class SimWorld:
    def __init__(
        self,
        robot: Robot,
        site: Site,
        seed: int,
        stop: int = 0,
        field: Field | None = None,
        q0: np.ndarray | None = None,
        board=None,
        arm: SimulatedArm | None = None,
    ):
        # `robot` is the robot file the commands believe: its limits and the joints' units are
        # what the arm's ports speak; `arm` is what MuJoCo builds and steps (sim/kinematic_error.py)
        self.robot, self.site, self.seed, self.stop = robot, site, seed, stop
        self.arm = arm or exact_arm(robot)
        self.gain = self.arm.gain
        self._load_sensed = np.array([a.kind == "dynamixel" for a in self.robot.model.actuators])
        self._speed_read = _speed_read(robot)
        self.field = field or generate_field(site, seed, stop)
        self.global_model = load_camera_model(site.global_camera.model)
        self.eye_model = load_camera_model(site.eye_in_hand_camera.model)
        extras, assets = None, {}
        if board is not None:  # a calibration board (sim/calib_board.py)
            from .calib_board import TEXTURE_FILE, add_board, texture_png

            extras, assets = (lambda root: add_board(root, board)), {TEXTURE_FILE: texture_png(board)}
        self.mjcf = scene_mjcf(self.arm.robot.model, site, self.field, self.global_model, self.eye_model, extras)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf.robot, {**self.mjcf.robot_assets, **assets})
        self.data = mujoco.MjData(self.model)
        # the bush: drawn into every frame, never stepped (sim/mjcf.py SceneMJCF)
        self.canopy_model = mujoco.MjModel.from_xml_string(self.mjcf.canopy)
        self.canopy_data = mujoco.MjData(self.canopy_model)
        mujoco.mj_kinematics(self.canopy_model, self.canopy_data)
        names = robot.names
        self.qpos_adr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in names])
        self.dof_adr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in names])
        self.arm_act = np.array([self.model.actuator(n).id for n in names])
        self.finger_act = np.array([self.model.actuator(f"finger_{s}").id for s in ("left", "right")])
        self.finger_qpos = np.array(
            [self.model.jnt_qposadr[self.model.joint(f"finger_{s}").id] for s in ("left", "right")]
        )
        lo, hi = robot.limits
        q_start = robot.stowed if q0 is None else np.clip(q0, lo, hi)
        self.data.qpos[self.qpos_adr] = self.gain * q_start
        acts = robot.model.actuators
        self.profile = ProfileFollower(q_start, [a.max_speed for a in acts], [a.max_accel for a in acts], lo, hi)
        self.data.ctrl[self.arm_act] = self.gain * q_start
        self.steps_per_tick = max(1, int(round(1.0 / (CONTROL_HZ * self.model.opt.timestep))))
        self._trajectory = None  # (t0, times, path)
        self._servos_held: np.ndarray | None = None  # where stop_arm left the Dynamixel joints (NaN: a stepper)
        mujoco.mj_forward(self.model, self.data)
        # berries by their geoms in the canopy's model, and back
        self.berry_of_geom = np.full(self.canopy_model.ngeom, -1, int)
        self.geom_of_berry = np.array([self.canopy_model.geom(f"berry{b.id}").id for b in self.field.berries], int)
        self.berry_of_geom[self.geom_of_berry] = np.arange(len(self.field.berries))
        # the stepped bush (sim/mjcf.py canopy_bodies): its joints follow the arm's, in the
        # drawn copy's order; its berries collide with the arm until shed or held by the bench
        first = self.model.joint(self.canopy_model.joint(0).name).qposadr[0] if self.canopy_model.njnt else 0
        self.canopy_qpos = slice(int(first), int(first) + self.canopy_model.nq)
        self._posed = self.data.qpos[self.canopy_qpos].copy()
        self.stepped_berry_geom = np.array([self.model.geom(f"berry{b.id}").id for b in self.field.berries], int)
        self.contacts = CanopyContacts(
            self.model,
            f"{robot.names[0]}_link",
            self.stepped_berry_geom,
            [b.detach_force_n for b in self.field.berries],
            site.canopy.mechanics.arm_contact_threshold_n,
        )
        self.rng = np.random.default_rng([seed, stop, 0x5E75])
        # the arm's geoms that collide: what a handed-back berry must be clear of before it
        # collides again (_rejoin)
        self.arm_collider = np.flatnonzero(self.contacts.arm_geom & (self.model.geom_contype > 0))
        self.rejoining = np.zeros(0, int)  # berries the bench handed back, not yet clear of the arm
        self.gripper_bench: GripperBench | None = None
        self.picked: set[int] = set()  # berries detached and in the net
        self.skipped_ticks = 0  # control periods advanced without stepping (at_rest)
        self.grasps: list[GraspRecord] = []

    # -- time -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def tick(self) -> None:
        """One control period: setpoints move, then the physics runs to the next tick."""
        dt = self.steps_per_tick * self.model.opt.timestep
        if self._trajectory is not None:
            t0, times, path = self._trajectory
            t = self.time - t0 + dt
            if t >= times[-1]:
                self.profile.set_target(path[-1])
                self._trajectory = None
            else:
                self.profile.set_target(np.array([np.interp(t, times, path[:, k]) for k in range(path.shape[1])]))
        was = self.data.ctrl[self.arm_act].copy()
        self.profile.tick(dt)
        ctrl = self.gain * self.profile.q
        if self._servos_held is not None:
            ctrl = np.where(np.isnan(self._servos_held), ctrl, self.gain * self._servos_held)
        if self.at_rest():
            self.data.ctrl[self.arm_act] = ctrl
            self.data.time += dt  # stepping would change nothing: the gripper's bench is its own physics
            self.skipped_ticks += 1
        else:
            self._step(self.steps_per_tick, was, ctrl)
        if self.gripper_bench is not None:
            self.gripper_bench.step(dt)
            self.data.ctrl[self.finger_act] = self.gripper_bench.finger_position()
        if self.rejoining.size:
            self._rejoin()

    def _step(self, n: int, ctrl_from: np.ndarray, ctrl_to: np.ndarray) -> None:
        """n physics steps, the arm's setpoints moved from `ctrl_from` to `ctrl_to` over them
        (a stepper's driver moves the rotor pulse by pulse, not in 50 Hz jumps: a stiff joint
        would follow each jump at once and move in a staircase), the arm's contacts with the
        bush read after each step."""
        for i in range(1, n + 1):
            self.data.ctrl[self.arm_act] = ctrl_from + (ctrl_to - ctrl_from) * (i / n)
            mujoco.mj_step(self.model, self.data)
            if self.data.ncon:
                self._shed(self.contacts.after_step(self.model, self.data))
            else:
                self.contacts.quiet(self.time)

    def _shed(self, berries: list[int]) -> None:
        """Berries a contact knocked off: they stop colliding and drop out of every view."""
        if berries:
            self._collide(berries, False)
            for k in berries:
                self._hide(k)

    def _hide(self, k: int) -> None:
        # geom_pos is in its cluster's frame: this far along any direction is past every clip plane
        self.canopy_model.geom_pos[self.geom_of_berry[k]] = [0.0, 0.0, -OUT_OF_VIEW_M]
        self._posed[:] = np.nan  # posed again before the next frame

    def pose_canopy(self) -> None:
        """The drawn bush where the stepped one stands, before a frame."""
        q = self.data.qpos[self.canopy_qpos]
        if not np.array_equal(q, self._posed):
            self.canopy_data.qpos[:] = q
            mujoco.mj_kinematics(self.canopy_model, self.canopy_data)
            self._posed = q.copy()

    def at_rest(self) -> bool:
        """The arm still, its setpoint still, the fingers where their actuators hold them, and
        no contact in the scene: the next steps would reproduce this state."""
        return (
            self._trajectory is None
            and not self.profile.moving
            and self.data.ncon == 0
            and bool(np.abs(self.data.qvel).max() < REST_SPEED)
            and bool(np.all(np.abs(self.data.ctrl[self.finger_act] - self.data.qpos[self.finger_qpos]) < 1e-4))
        )

    def run_until(self, t: float) -> None:
        while self.time + 1e-9 < t:
            self.tick()

    # -- arm --------------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """What the encoders report (the robot file's units)."""
        return self.data.qpos[self.qpos_adr] / self.gain

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.dof_adr] / self.gain

    def joint_efforts(self) -> np.ndarray:
        """What the drives report of their load (the robot file's units): each Dynamixel
        joint's actuator force, as its Present Load gives it; NaN for a stepper, whose firmware
        reads none."""
        effort = self.data.actuator_force[self.arm_act] * self.gain
        return np.where(self._load_sensed, effort, np.nan)

    def command(self, q: np.ndarray) -> np.ndarray:
        self._trajectory = None
        self._resume()
        return self.profile.set_target(q)

    def follow(self, times, path) -> None:
        times, path = np.asarray(times, float), np.asarray(path, float)
        if path.ndim != 2 or path.shape != (len(times), 6) or np.any(np.diff(times) < 0):
            raise ValueError("a trajectory needs increasing times and a (len(times), 6) path")
        lo, hi = self.robot.limits
        self._resume()
        self._trajectory = (self.time, times, np.clip(path, lo, hi))

    def stop_arm(self) -> None:
        """The steppers decelerate on their pulses' profile; a Dynamixel told to hold takes
        its present position as its goal (devices/hw/dynamixel_arm.py), so a servo held back
        by a cane stops pushing it rather than press on towards a setpoint ahead of it."""
        self._trajectory = None
        self.profile.hold()
        self._servos_held = np.where(self._load_sensed, self.joint_positions(), np.nan)

    def _resume(self) -> None:
        """The next move starts where the held servos are (their profiles restart there)."""
        if self._servos_held is not None:
            q = np.where(np.isnan(self._servos_held), self.profile.q, self._servos_held)
            self.profile = ProfileFollower(q, self.profile.vmax, self.profile.amax, *self.robot.limits)
            self._servos_held = None

    def moving(self) -> bool:
        """Whether the arm's controllers would report it moving: a stream still running, a
        profile still under way (the stepper firmware's pulses, a servo's profile), or a joint
        whose drive reads a speed (devices/hw/arm.py asks the same). A ringing far below what
        the drives can read is stepped on as physics, not waited for: a host could not see it."""
        if self._trajectory is not None or self.profile.moving:
            return True
        return bool(np.any(np.abs(self.joint_velocities()) >= self._speed_read))

    def settle(self, timeout_s: float = 10.0) -> bool:
        end = self.time + timeout_s
        while self.moving() and self.time < end:
            self.tick()
        return not self.moving()

    def set_configuration(self, q: np.ndarray) -> None:
        """Place the arm at q at once (scene set-up, not motion)."""
        lo, hi = self.robot.limits
        q = np.clip(q, lo, hi)
        self.data.qpos[self.qpos_adr] = self.gain * q
        self.data.qvel[:] = 0
        self.profile = ProfileFollower(q, self.profile.vmax, self.profile.amax, lo, hi)
        self._servos_held = None
        self.data.ctrl[self.arm_act] = q
        self._trajectory = None
        mujoco.mj_forward(self.model, self.data)

    # -- the gripper's contact physics ------------------------------------------------------------
    def tool_pose(self) -> np.ndarray:
        """Where the tool really is (the simulated arm's, not the robot file's kinematics)."""
        return self.arm.robot.fk(self.data.qpos[self.qpos_adr])

    def begin_grasp(self, seed: int, unloaded_a: np.ndarray) -> None:
        """Hand the berries in the jaws, where the approach left them, to a gripper bench (see
        SimGripper); while it holds them they touch nothing in the world."""
        T = self.tool_pose()
        where = self.data.geom_xpos[self.stepped_berry_geom]
        left = [replace(b, p=where[k].copy()) for k, b in enumerate(self.field.berries) if b.id not in self.gone]
        contents = in_the_jaws(self.robot.model, T, left, self.field.clusters)
        gravity = R_WORLD_TOOL @ T[:3, :3].T @ self.model.opt.gravity
        self.gripper_bench = GripperBench(
            self.robot.model, seed, grasp=contents, gravity_world=gravity, unloaded_a=unloaded_a
        )
        held = [b.id for b in contents.berries]
        self._collide(held, False)
        self.rejoining = np.setdiff1d(self.rejoining, held)

    def end_grasp(self) -> None:
        bench, self.gripper_bench = self.gripper_bench, None
        if bench is None:
            return
        detached = [bb.berry.id for bb, on in zip(bench.berries, bench.attached) if not on]
        self.picked.update(detached)
        for k in detached:
            self._hide(k)
        attached = [bb.berry.id for bb, on in zip(bench.berries, bench.attached) if on]
        self.rejoining = np.union1d(self.rejoining, attached).astype(int)
        self._rejoin()
        self.grasps.append(GraspRecord(self.time, tuple(bb.berry.id for bb in bench.berries), tuple(detached)))

    def _rejoin(self) -> None:
        """Handed-back berries collide again once clear of the arm. The bench held them while
        the world's cluster, touching nothing, hung where its springs took it, so it may
        overlap the open jaws by several millimetres: colliding at once, that overlap would be
        a contact force no gripper exerts (in the bench the fingers opened off the berries)
        and would knock them off. In the field they stay on their stems until the gripper that
        surrounds them has backed off them; here too, and from then on they meet it again."""
        berries = self.stepped_berry_geom[self.rejoining]
        arm = self.arm_collider
        gap = (
            np.linalg.norm(self.data.geom_xpos[berries, None] - self.data.geom_xpos[None, arm], axis=2)
            - self.model.geom_rbound[berries, None]
            - self.model.geom_rbound[None, arm]
        )
        near = gap <= 0  # bounding spheres overlap: asked exactly
        clear = np.ones(len(berries), bool)
        for i, j in zip(*np.nonzero(near)):
            if clear[i] and mujoco.mj_geomDistance(self.model, self.data, int(berries[i]), int(arm[j]), 0.0, None) < 0:
                clear[i] = False
        self._collide(self.rejoining[clear], True)
        self.rejoining = self.rejoining[~clear]

    @property
    def gone(self) -> set[int]:
        """Berries off the bush: in the net, or knocked off by the arm (the contacts' log)."""
        return self.picked | self.contacts.log.shed.keys()

    def _collide(self, berries, on: bool) -> None:
        g = self.stepped_berry_geom[np.asarray(berries, int)]
        self.model.geom_contype[g] = 0
        self.model.geom_conaffinity[g] = 1 if on else 0

    # -- cameras ----------------------------------------------------------------------------
    def camera_pose(self, name: str) -> np.ndarray:
        """T_base_cam of a MuJoCo camera, in the OpenCV optical frame."""
        cam = self.model.camera(name).id
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = self.data.cam_xpos[cam]
        return T


def _speed_read(robot: Robot) -> np.ndarray:
    """Per joint, the least speed its drive reports as one: half a unit of a Dynamixel's Present
    Velocity (0.229 rev/min at the horn, rounded), in the joint's units; a stepper's firmware
    reports its pulses' rate, which the profile's own state gives, so its joint's physical speed
    is never read (inf)."""
    servos = {s.name: s for s in robot.model.bus.servos}
    return np.array(
        [
            0.5 * RAD_S_PER_UNIT * abs(servos[j.name].scale) if a.kind == "dynamixel" else np.inf
            for j, a in zip(robot.model.joints, robot.model.actuators)
        ]
    )
