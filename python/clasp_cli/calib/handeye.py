"""Hand-eye calibration as a workflow: a camera's set-up, the plan, the capture through the
ports (any backend), the saved result, and the simulator's rig with its known truth.

The flange frame is the robot file's tool frame {T} (the forward kinematics' last frame):
T_flange_cam maps points from the D435's optical frame to it; T_base_cam maps points from the
ZED 2's left optical frame to the arm's base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .. import transforms as tf
from ..config import fail, read_yaml_mapping, text, unknown_keys, vector
from ..devices.camera_model import load_camera_model
from ..devices.handeye_file import CAMERAS, FRAME_NAME
from ..devices.ports import Intrinsics
from ..errors import ClaspError, InputError
from ..harvest.arm_moves import ArmMover
from ..robot.targets import SCAN_STANDOFF_M
from .capture_folder import CameraCalibration, CaptureWriter
from .closed_forms import HAND_EYE_METHODS, ROBOT_WORLD_METHODS
from .plan import KinematicPlan, Plan, ViewModel, plan_kinematic_poses, plan_poses
from .rig import CameraRig, Rig, joints_deg_mm, joints_si
from .solve import HandEyeResult

SIM_CAMERA = {"eye-in-hand": "eye_in_hand", "eye-to-hand": "global"}  # the simulator's camera names
CLOSED_FORM_NAMES = (*HAND_EYE_METHODS, *ROBOT_WORLD_METHODS)
SETTLE_S = 0.5  # after arrival, before the image and the joint reading


@dataclass(frozen=True)
class Setup:
    camera: str
    rig: CameraRig
    intrinsics: Intrinsics
    T_nominal: np.ndarray  # the site's mount: T_tool_cam (eye-in-hand) or T_base_cam (eye-to-hand)
    working_distance_m: float  # camera to what it looks at while harvesting
    sigma_q: np.ndarray
    max_view_angle_rad: float
    min_square_px: float

    def view_model(self, robot) -> ViewModel:
        return ViewModel(robot, self.rig, self.intrinsics, self.T_nominal, self.max_view_angle_rad, self.min_square_px)


def camera_setup(site, rig: Rig, camera: str) -> Setup:
    if camera not in CAMERAS:
        raise InputError(f"unknown camera '{camera}' ({', '.join(CAMERAS)})")
    mount = site.eye_in_hand_camera if camera == "eye-in-hand" else site.global_camera
    if camera == "eye-in-hand":  # the scan pose's target, 140 mm ahead of the TCP
        p_cam = tf.inv(mount.T) @ np.array([0, 0, SCAN_STANDOFF_M, 1.0])
    else:  # the middle of the canopy section in front of the robot
        c = site.canopy
        p_base = np.array([c.front_x_m + c.depth_m / 2, 0.0, sum(c.cluster_z_m) / 2, 1.0])
        p_cam = tf.inv(mount.T) @ p_base
    return Setup(
        camera,
        rig.cameras[camera],
        load_camera_model(mount.model).intrinsics,
        mount.T,
        float(np.linalg.norm(p_cam[:3])),
        rig.sigma_q,
        rig.max_view_angle_rad,
        rig.min_square_px,
    )


# -- plans ---------------------------------------------------------------------------------
def plan_doc(robot, plan: Plan) -> dict:
    return {
        "camera": plan.camera,
        "robot": robot.model.name,
        "joint_order": [f"{j.name}_{'mm' if j.type == 'prismatic' else 'deg'}" for j in robot.model.joints],
        "axis_spread_deg": [round(float(s), 2) for s in plan.axis_spread_deg],
        "predicted_1sigma_mm": {
            "position_at_working_distance": round(plan.predicted_position_mm, 3),
            "translation": round(plan.predicted_translation_mm, 3),
        },
        "warnings": plan.warnings,
        "poses": [[round(v, 4) for v in joints_deg_mm(robot, q)] for q in plan.poses],
    }


def kinematic_plan_doc(robot, plan: KinematicPlan, poses: np.ndarray) -> dict:
    """A kinematic plan's poses (the fitted or the held-out ones) in the plan file's form."""
    return {
        "camera": plan.camera,
        "robot": robot.model.name,
        "for": "kinematics",
        "joint_order": [f"{j.name}_{'mm' if j.type == 'prismatic' else 'deg'}" for j in robot.model.joints],
        "sigma_x_prior": {p.name: round(float(v), 3) for p, v in zip(plan.params, plan.sigma_x_prior)},
        "warnings": [],
        "poses": [[round(v, 4) for v in joints_deg_mm(robot, q)] for q in poses],
    }


def read_plan(path: Path, robot, camera: str) -> np.ndarray:
    doc = read_yaml_mapping(path, "calibration plan")
    unknown_keys(
        path,
        "top level",
        doc,
        (
            "camera",
            "robot",
            "for",
            "joint_order",
            "axis_spread_deg",
            "predicted_1sigma_mm",
            "sigma_x_prior",
            "warnings",
            "poses",
        ),
    )
    if text(path, "top level", doc, "camera", CAMERAS) != camera:
        raise fail(path, "camera", f"the plan is for {doc['camera']}, not {camera}")
    if not isinstance(doc.get("poses"), list) or len(doc["poses"]) < 3:
        raise fail(path, "poses", "needs a list of at least 3 poses")
    lo, hi = robot.limits
    poses = []
    for i, p in enumerate(doc["poses"]):
        q = joints_si(robot, vector(path, "poses", {f"poses[{i}]": p}, f"poses[{i}]", 6))
        if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
            raise fail(path, f"poses[{i}]", "lies outside the robot's joint limits")
        poses.append(q)
    return np.array(poses)


def make_plan(robot, setup: Setup, n_poses: int, seed: int) -> Plan:
    try:
        return plan_poses(
            robot, setup.rig, setup.view_model(robot), n_poses, setup.sigma_q, setup.working_distance_m, seed
        )
    except ValueError as exc:
        raise ClaspError(str(exc)) from None


def make_kinematic_plan(
    robot, setup: Setup, params, n_poses: int, n_held_out: int, seed: int, taken: np.ndarray | None = None
) -> KinematicPlan:
    try:
        return plan_kinematic_poses(
            robot, setup.rig, setup.view_model(robot), params, n_poses, n_held_out, setup.sigma_q, seed, taken
        )
    except ValueError as exc:
        raise ClaspError(str(exc)) from None


# -- capture -------------------------------------------------------------------------------
def capture(
    dev,
    robot,
    setup: Setup,
    poses: np.ndarray,
    folder: Path,
    backend: str,
    joint_noise: np.ndarray | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] = lambda k, n: None,
) -> list[str]:
    """Visit the poses, settle, and record the image and the joints the arm reports (with
    simulated encoder noise added when `joint_noise` is given). Returns what went wrong."""
    camera = dev.eye_camera if setup.camera == "eye-in-hand" else dev.global_camera
    writer = CaptureWriter(
        folder,
        setup.camera,
        robot,
        setup.rig.board,
        CameraCalibration.from_intrinsics(camera.intrinsics()),
        backend,
        {"joint_noise_added": None if joint_noise is None else joints_deg_mm(robot, joint_noise)},
    )
    rng = np.random.default_rng([seed, 0x1015E])
    mover, problems = ArmMover(robot), []
    for k, q in enumerate(poses):
        progress(k, len(poses))
        if not mover.staged(dev, q):
            problems.append(f"pose {k}: the arm did not arrive; recorded where it stopped")
        dev.clock.sleep_until(dev.clock.now() + SETTLE_S)
        frame = camera.grab()
        q_read = dev.arm.state().q
        if joint_noise is not None:
            q_read = q_read + rng.normal(size=6) * joint_noise
        writer.add(frame.rgb, q_read)
    progress(len(poses), len(poses))
    return problems


# -- the simulator's encoders ----------------------------------------------------------------
def sim_joint_noise(robot, setup: Setup, revolute_deg: float) -> np.ndarray | None:
    """The encoder noise to add on the simulator: `revolute_deg` on the revolute joints, the
    rig's figure on the extension; None (exact joints) at 0."""
    if revolute_deg <= 0:
        return None
    return np.array(
        [s if j.type == "prismatic" else math.radians(revolute_deg) for s, j in zip(setup.sigma_q, robot.model.joints)]
    )


def summary(result: HandEyeResult, truth: np.ndarray | None = None) -> dict:
    """JSON-ready: the chosen result, every method's, the views, and the errors against the
    truth where there is one (the simulator)."""
    chosen = result.methods[result.method]
    out = {
        "camera": result.camera,
        "frame": FRAME_NAME[result.camera],
        "method": result.method,
        "T": result.X.tolist(),
        "poses_used": result.poses_used,
        "poses": len(result.views),
        "reprojection_rms_px": chosen["reprojection_rms_px"],
        "uncertainty": {
            "rotation_deg_1sigma": result.rot_sigma_deg,
            "translation_mm_1sigma": result.trans_sigma_mm,
            "working_distance_m": result.working_distance_m,
            "position_mm_1sigma_at_working_distance": result.position_error_mm,
        },
        "joint_corrections_rms_deg_mm": np.sqrt(np.mean(result.joint_corrections_deg_mm**2, axis=0)).tolist(),
        "views": [vars(v) for v in result.views],
        "methods": {},
        "warnings": result.warnings,
    }
    # how far off the truth a point on the optical axis at the working distance lands: what a
    # misplaced mount does to a berry. For eye-to-hand the mount is the camera's pose 1.5 m from
    # what it sees, and its rotation and translation errors partly cancel there (seed 2: Shah
    # 3.0 mm off in the mount, 1.6 mm at the berry).
    at_work = np.array([0.0, 0.0, result.working_distance_m, 1.0])

    def against_truth(T: np.ndarray) -> dict:
        rot, trans = tf.errors(T, truth)
        return {
            "rot_err_deg": rot,
            "trans_err_mm": trans,
            "point_err_mm": float(np.linalg.norm((T - truth) @ at_work) * 1000),
        }

    for name, row in result.methods.items():
        entry = {k: v for k, v in row.items() if k != "T"}
        if truth is not None and row.get("T") is not None:
            entry.update(against_truth(np.array(row["T"])))
        out["methods"][name] = entry
    if truth is not None:
        out.update(against_truth(result.X))
        closed = [
            m
            for n, m in out["methods"].items()
            if n in CLOSED_FORM_NAMES and "trans_err_mm" in m and m["discarded"] is None
        ]
        if closed:
            out["best_closed_form_trans_err_mm"] = min(m["trans_err_mm"] for m in closed)
    return out
