"""Choosing the arm poses of a hand-eye capture: every pose inside the joint limits, the whole
board in view from a sensible distance and angle (judged with the nominal mounts), and the
set chosen for what it tells the bundle adjustment: greedily, the pose that most lowers the
predicted error of the mount, given the encoders' noise. That favours diverse rotations, which
fix the answer far more than the number of views does; the wrist alone turns little, so
azimuth and elevation move too. Picking for rotation spread alone gave 2x the error in trials."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .. import transforms as tf
from ..devices.ports import Intrinsics
from .bundle import Bundle, View, point_error_mm, rotation_sigma_deg, translation_sigma_mm
from .kinematics import Folder, JointSolve
from .rig import CameraRig

CANDIDATES = 6000
IMAGE_MARGIN_PX = 30
PLAN_SIGMA_PX = 0.1  # the corners' noise the planner assumes
TARGET_AXIS_SPREAD_DEG = 30.0  # relative rotations wanted about each camera axis
# how far from home the base joints may go when sampling (the wrist uses its full range)
AZIMUTH_SPAN_RAD, ELEVATION_SPAN_RAD, EXTENSION_SPAN_M = math.radians(30), math.radians(22), 0.25


@dataclass
class Plan:
    camera: str
    poses: np.ndarray  # (N, 6) rad / m, in visiting order
    axis_spread_deg: np.ndarray  # (3,) the largest relative rotation about camera x, y, z
    distances_m: np.ndarray  # (N,) camera to board centre, nominal
    view_angles_deg: np.ndarray  # (N,)
    predicted_position_mm: float  # 1 sigma at the working distance, if the noise is as the rig says
    predicted_translation_mm: float
    warnings: list[str] = field(default_factory=list)


class ViewModel:
    """Where the board appears for a configuration, with the nominal mounts."""

    def __init__(
        self,
        robot,
        rig: CameraRig,
        intr: Intrinsics,
        T_mount_nominal: np.ndarray,
        max_angle_rad: float,
        min_square_px: float,
    ):
        self.robot, self.rig, self.intr = robot, rig, intr
        self.max_angle_rad, self.min_square_px = max_angle_rad, min_square_px
        self.T_mount = T_mount_nominal  # T_tool_cam (eye-in-hand) or T_base_cam (eye-to-hand)
        self.corners = rig.board.corners_board()
        # the board's nominal pose: in the base frame (eye-in-hand) or the tool frame (eye-to-hand)
        if rig.camera == "eye-in-hand":
            self.T_board = rig.board_at_home(robot.fk(rig.home_q) @ T_mount_nominal)
        else:
            self.T_board = rig.T_tool_board

    def T_cam_board(self, q: np.ndarray) -> np.ndarray:
        T = self.robot.fk(q)
        if self.rig.camera == "eye-in-hand":
            return tf.inv(T @ self.T_mount) @ self.T_board
        return tf.inv(self.T_mount) @ T @ self.T_board

    def judge(self, q: np.ndarray) -> tuple[bool, float, float]:
        """(board fully in view, large enough and not too oblique; distance m; view angle rad)."""
        C = self.T_cam_board(q)
        p = self.corners @ C[:3, :3].T + C[:3, 3]
        w, h = self.rig.board.size_m
        centre = C[:3, :3] @ np.array([w / 2, h / 2, 0]) + C[:3, 3]
        distance = float(np.linalg.norm(centre))
        # the board's front faces -z_board: the angle between the view ray and that normal
        angle = float(np.arccos(np.clip(-(C[:3, 2] @ (-centre / distance)), -1, 1)))
        square_px = self.intr.fx * self.rig.board.square_m * math.cos(angle) / distance
        if np.any(p[:, 2] <= 0.05) or angle > self.max_angle_rad or square_px < self.min_square_px:
            return False, distance, angle
        u = self.intr.fx * p[:, 0] / p[:, 2] + self.intr.cx
        v = self.intr.fy * p[:, 1] / p[:, 2] + self.intr.cy
        m = IMAGE_MARGIN_PX
        inside = (
            u.min() >= m and v.min() >= m and u.max() <= self.intr.width - 1 - m and v.max() <= self.intr.height - 1 - m
        )
        near, far = self.rig.view_distance_m
        return bool(inside and near <= distance <= far), distance, angle


def axis_spread_deg(rotations: np.ndarray) -> np.ndarray:
    """The largest relative rotation about each camera axis over all pairs of views
    (components of the relative rotation vector in the camera frame)."""
    from scipy.spatial.transform import Rotation

    best = np.zeros(3)
    for i in range(len(rotations)):
        rel = (
            Rotation.from_matrix(rotations[i] @ np.swapaxes(rotations[i + 1 :], 1, 2)).as_rotvec()
            if i + 1 < len(rotations)
            else np.zeros((0, 3))
        )
        if len(rel):
            best = np.maximum(best, np.abs(np.degrees(rel)).max(axis=0))
    return best


def _candidates(robot, home: np.ndarray, rng: np.random.Generator, n: int, widen: float = 1.0) -> np.ndarray:
    lo, hi = robot.limits
    span = np.array([AZIMUTH_SPAN_RAD, ELEVATION_SPAN_RAD, EXTENSION_SPAN_M, *(hi[3:] - lo[3:]) / 2])
    span[:3] *= widen
    q = home + rng.uniform(-1, 1, (n, 6)) * span
    q[:, 3:] = rng.uniform(lo[3:], hi[3:], (n, 3))
    return np.clip(q, lo, hi)


def _visiting_order(poses: np.ndarray, vmax: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Nearest next pose by the slowest joint's travel time, from `start`."""
    left, order, here = list(range(len(poses))), [], start
    while left:
        k = min(left, key=lambda i: float(np.max(np.abs(poses[i] - here) / vmax)))
        order.append(k)
        left.remove(k)
        here = poses[k]
    return poses[order]


def view_information(robot, view: ViewModel, q: np.ndarray, sigma_q: np.ndarray) -> np.ndarray:
    """(12, 12) information one view gives on the mount X and the board Y, its own joint
    correction marginalised out: the bundle adjustment's Jacobian at the nominal answer, on the
    corners where the nominal mounts put them."""
    C = view.T_cam_board(q)
    K, dist = view.intr.matrix(), np.zeros(5)
    uv, _ = cv2.projectPoints(view.corners, cv2.Rodrigues(C[:3, :3])[0], C[:3, 3], K, dist)
    b = Bundle(
        robot,
        view.rig.camera,
        [View(q, np.arange(len(view.corners)), uv.reshape(-1, 2))],
        view.corners,
        K,
        dist,
        sigma_q,
        PLAN_SIGMA_PX,
    )
    J = b.jacobian(np.zeros(18), b.views, view.T_mount, view.T_board, True)
    H = J.T @ J
    return H[:12, :12] - H[:12, 12:] @ np.linalg.solve(H[12:, 12:], H[12:, :12])


def _most_informative(robot, view, candidates, first, n_poses, sigma_q, working_distance_m):
    """Greedy choice: each next pose the one that most lowers the predicted errors of the mount
    (position at the working distance, translation, rotation); returns the chosen indices and
    the predicted covariance of X."""
    info = np.array([view_information(robot, view, q, sigma_q) for q in candidates])
    H = np.eye(12) + info[first]  # a prior of 1 m and 1 rad: nothing against the views, but the first sums invert
    chosen = [first]
    p = np.array([0.0, 0.0, working_distance_m])
    for _ in range(n_poses - 1):
        cov = np.linalg.inv(H[None] + info)[:, :6, :6]
        score = np.array(
            [
                point_error_mm(view.T_mount, c, p) ** 2
                + translation_sigma_mm(c) ** 2
                + (rotation_sigma_deg(c) * view.rig.rotation_weight_mm_per_deg) ** 2
                for c in cov
            ]
        )
        score[chosen] = np.inf
        score[~np.isfinite(score)] = np.inf
        k = int(np.argmin(score))
        chosen.append(k)
        H = H + info[k]
    return chosen, np.linalg.inv(H)[:6, :6]


def plan_poses(
    robot, rig: CameraRig, view: ViewModel, n_poses: int, sigma_q: np.ndarray, working_distance_m: float, seed: int = 0
) -> Plan:
    if n_poses < 3:
        raise ValueError("a hand-eye capture needs at least 3 poses")
    rng = np.random.default_rng([seed, 0xCA1B])
    cands = np.vstack([rig.home_q[None], _candidates(robot, rig.home_q, rng, CANDIDATES)])
    ok, ang = [], []
    for q in cands:
        visible, _, a = view.judge(q)
        if visible:
            ok.append(q)
            ang.append(a)
    warnings = []
    if len(ok) < n_poses:
        raise ValueError(
            f"only {len(ok)} of {len(cands)} sampled poses see the whole board: move the board or "
            "the home pose (calib/handeye/rig.yaml)"
        )
    ok = np.array(ok)
    chosen, cov_X = _most_informative(robot, view, ok, int(np.argmin(ang)), n_poses, sigma_q, working_distance_m)
    poses = _visiting_order(ok[chosen], np.array([a.max_speed for a in robot.model.actuators]), rig.home_q)
    rots = np.array([view.T_cam_board(q)[:3, :3] for q in poses])
    spread = axis_spread_deg(rots)
    for axis, s in zip("xyz", spread):
        if s < TARGET_AXIS_SPREAD_DEG:
            warnings.append(
                f"low diversity: relative rotations about the camera's {axis} axis reach only {s:.0f} deg "
                f"(want {TARGET_AXIS_SPREAD_DEG:.0f}); expect a less certain result"
            )
    judged = [view.judge(q) for q in poses]
    return Plan(
        rig.camera,
        poses,
        spread,
        np.array([j[1] for j in judged]),
        np.degrees([j[2] for j in judged]),
        point_error_mm(view.T_mount, cov_X, np.array([0.0, 0.0, working_distance_m])),
        translation_sigma_mm(cov_X),
        warnings,
    )


# -- poses for the kinematics -----------------------------------------------------------------
KINEMATIC_CANDIDATES = 3000
# half the candidates range as far as for the mount alone, half this much further in the base
# joints: the wide ones excite the table, but a camera on the gripper keeps few of them in view
KINEMATIC_WIDEN = 2.5


@dataclass
class KinematicPlan:
    camera: str
    poses: np.ndarray  # (N, 6) to fit, in visiting order
    held_out: np.ndarray  # (M, 6) to check the result on: visible poses the choice did not pick
    params: list  # calib/dh_params.Param, the candidates the choice was made for
    # per parameter, its predicted 1 sigma after these poses (and any taken before) in units of
    # its prior, with the unit prior counted: 1 is nothing learned, 1/3 is the solve's threshold
    sigma_x_prior: np.ndarray


def pose_information(robot, view: ViewModel, params, q: np.ndarray, sigma_q: np.ndarray) -> np.ndarray:
    """(P + 12, P + 12) information one view gives on the table's parameters (scaled by their
    priors), the mount and the board, its own joint correction marginalised out."""
    C = view.T_cam_board(q)
    K = view.intr.matrix()
    uv, _ = cv2.projectPoints(view.corners, cv2.Rodrigues(C[:3, :3])[0], C[:3, 3], K, np.zeros(5))
    views = [View(q, np.arange(len(view.corners)), uv.reshape(-1, 2))]
    folder = Folder(
        "plan", view.rig.camera, views, [], view.corners, K, np.zeros(5), PLAN_SIGMA_PX, view.T_mount, view.T_board
    )
    solve = JointSolve(robot.model, params, [folder], sigma_q)
    J = solve.jacobian(np.zeros(solve.n))
    J[:, : len(params)] *= np.array([p.prior for p in params])
    H = J.T @ J
    k = len(params) + 12
    return H[:k, :k] - H[:k, k:] @ np.linalg.solve(H[k:, k:], H[k:, :k])


def _parameter_information(H: np.ndarray, n_p: int) -> np.ndarray:
    """The parameters' block of the information with the mount and board marginalised, (..., P, P)."""
    Hpp, Hpn, Hnn = H[..., :n_p, :n_p], H[..., :n_p, n_p:], H[..., n_p:, n_p:]
    return Hpp - Hpn @ np.linalg.solve(Hnn, np.swapaxes(Hpn, -1, -2))


def plan_kinematic_poses(
    robot,
    rig: CameraRig,
    view: ViewModel,
    params,
    n_poses: int,
    n_held_out: int,
    sigma_q: np.ndarray,
    seed: int = 0,
    taken: np.ndarray | None = None,
) -> KinematicPlan:
    """Poses chosen for the parameters' observability: greedily, the pose that most raises the
    determinant of the parameters' information (D-optimal design, each parameter counted in
    units of its prior, a unit prior on each so that a parameter no pose can see does not
    decide the choice); then, for checking, visible poses drawn at random from the rest.
    With `taken` (poses already captured) the choice adds to what they tell."""
    if n_poses < 3:
        raise ValueError("a kinematic capture needs at least 3 poses")
    rng = np.random.default_rng([seed, 0xC1A7])
    half = KINEMATIC_CANDIDATES // 2
    cands = np.vstack(
        [
            rig.home_q[None],
            _candidates(robot, rig.home_q, rng, half),
            _candidates(robot, rig.home_q, rng, half, KINEMATIC_WIDEN),
        ]
    )
    ok = np.array([q for q in cands if view.judge(q)[0]])
    if len(ok) < n_poses + n_held_out:
        raise ValueError(
            f"only {len(ok)} of {len(cands)} sampled poses see the whole board (want {n_poses + n_held_out}): move "
            "the board or the home pose (calib/handeye/rig.yaml)"
        )
    n_p = len(params)
    info = np.array([pose_information(robot, view, params, q, sigma_q) for q in ok])
    H = np.zeros((n_p + 12, n_p + 12))
    H[:n_p, :n_p] = np.eye(n_p)
    H[n_p:, n_p:] = np.eye(12) * 1e-6  # a prior of 1000 m and rad: the first sums invert
    for q in [] if taken is None else taken:
        H = H + pose_information(robot, view, params, q, sigma_q)
    chosen = []
    for _ in range(n_poses):
        score = np.linalg.slogdet(_parameter_information(H[None] + info, n_p))[1]
        score[chosen] = -np.inf
        k = int(np.argmax(score))
        chosen.append(k)
        H = H + info[k]
    rest = np.setdiff1d(np.arange(len(ok)), chosen)
    held = ok[rng.choice(rest, n_held_out, replace=False)] if n_held_out else np.zeros((0, 6))
    vmax = np.array([a.max_speed for a in robot.model.actuators])
    poses = _visiting_order(ok[chosen], vmax, rig.home_q)
    held = _visiting_order(held, vmax, poses[-1]) if len(held) else held
    sigma = np.sqrt(np.diag(np.linalg.inv(_parameter_information(H, n_p))))
    return KinematicPlan(rig.camera, poses, held, list(params), sigma)
