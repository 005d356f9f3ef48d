"""Solving a capture folder: board detection and PnP per view (rejecting what cannot be
trusted, and saying why), every closed form, then the joint-aware bundle adjustment from the
best of them as the result, with its uncertainty and the checks that catch a wrong set-up."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .. import transforms as tf
from ..errors import ClaspError, InputError
from .board import BoardDetector
from .bundle import Bundle, View, point_error_mm, rotation_sigma_deg, translation_sigma_mm
from .capture_folder import Capture, load_image
from .closed_forms import Problem, Solution, ax_xb_residuals, best, closed_forms, inverted_inputs

MIN_CORNERS = 12
MAX_PNP_RMS_PX = 1.0
# A planar board seen far off and obliquely has two poses that fit its corners almost alike
# (IPPE returns both); a sub-pixel change in the image then picks the other, degrees away, and
# the closed forms take it as it comes. A view whose second pose fits less than this many times
# worse than its first is ambiguous and left out (a simulated eye-to-hand capture: 1.0-1.3 on
# the far view whose pose swung 4 deg between two renderings, 24 and more on the clear ones).
MIN_POSE_AMBIGUITY_RATIO = 2.0
MIN_VIEWS = 4
MIN_SIGMA_PX = 0.02  # corner noise is never taken as smaller than this
# AX = XB fixes the mount only from turns about two axes or more: with every turn about one
# axis, the mount's offset along it is free (Tsai and Lenz, 1989). Turns smaller than
# MIN_TURN_DEG are noise; axes closer than MIN_AXIS_SPREAD_DEG count as one.
MIN_TURN_DEG = 2.0
MIN_AXIS_SPREAD_DEG = 5.0
BUNDLE = "bundle-adjustment"
TRUSTED = "reprojection-only"  # the refinement that trusts the recorded joints


@dataclass
class ViewCheck:
    image: str
    corners: int = 0
    pnp_rms_px: float | None = None
    rejected: str | None = None


@dataclass
class HandEyeResult:
    camera: str
    X: np.ndarray  # T_flange_cam or T_base_cam
    method: str
    views: list[ViewCheck]
    methods: dict[str, dict]  # per method: transform, residuals, reprojection, discarded
    rot_sigma_deg: float
    trans_sigma_mm: float
    working_distance_m: float
    position_error_mm: float  # 1 sigma at the working distance along the optical axis
    joint_corrections_deg_mm: np.ndarray
    warnings: list[str] = field(default_factory=list)
    Y: np.ndarray | None = None  # the board: T_base_board (eye-in-hand) or T_tool_board (eye-to-hand)

    @property
    def poses_used(self) -> int:
        return sum(v.rejected is None for v in self.views)


def planar_pose(obj: np.ndarray, corners_px: np.ndarray, K: np.ndarray, dist: np.ndarray):
    """The board's pose from its corners by IPPE, (rvec, tvec) and None; or None and why not
    (no pose, or two that fit alike: MIN_POSE_AMBIGUITY_RATIO)."""
    n, rvecs, tvecs, errors = cv2.solvePnPGeneric(obj, corners_px, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not n:
        return None, "PnP failed"
    errors = np.ravel(errors)
    if n == 2 and errors[1] < MIN_POSE_AMBIGUITY_RATIO * errors[0]:
        return None, f"ambiguous board pose: two poses fit its corners alike ({errors[0]:.2f}, {errors[1]:.2f} px)"
    return (rvecs[0], tvecs[0]), None


def detect_views(capture: Capture, min_corners: int = MIN_CORNERS, max_rms_px: float = MAX_PNP_RMS_PX):
    """Per pose: its check, and (view, T_cam_board) for those kept."""
    det = BoardDetector(capture.board)
    corners3d = capture.board.corners_board()
    K, dist = capture.calibration.K, capture.calibration.dist
    checks, kept = [], []
    for entry in capture.poses:
        check = ViewCheck(entry.image)
        checks.append(check)
        try:
            img = load_image(capture, entry)
        except InputError as exc:
            check.rejected = str(exc)
            continue
        found = det.detect(img)
        check.corners = len(found.ids)
        if check.corners < min_corners:
            check.rejected = f"{check.corners} corners found (fewer than {min_corners})"
            continue
        obj = corners3d[found.ids]
        pose, why = planar_pose(obj, found.corners_px, K, dist)
        if pose is None:
            check.rejected = why
            continue
        rvec, tvec = cv2.solvePnPRefineLM(obj, found.corners_px, K, dist, *pose)
        uv, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        check.pnp_rms_px = float(np.sqrt(np.mean((uv.reshape(-1, 2) - found.corners_px) ** 2)))
        if check.pnp_rms_px > max_rms_px:
            check.rejected = f"PnP reprojection RMS {check.pnp_rms_px:.2f} px (above {max_rms_px} px)"
            continue
        kept.append((View(entry.q, found.ids, found.corners_px), tf.make(cv2.Rodrigues(rvec)[0], tvec)))
    return checks, kept


def corner_sigma_px(checks: list[ViewCheck]) -> float:
    """The corners' noise as the PnP fits show it (their RMS leaves 6 of 2n degrees of freedom)."""
    return max(MIN_SIGMA_PX, float(np.median([c.pnp_rms_px for c in checks if c.rejected is None])) * 1.1)


def _method_row(problem: Problem, bundle: Bundle, s: Solution) -> dict:
    row = {"discarded": s.discarded, "unreliable": s.unreliable}
    if s.X is not None:
        row.update(
            T=s.X.tolist(),
            ax_xb_rot_deg=s.residual_rot_deg,
            ax_xb_trans_mm=s.residual_trans_mm,
            reprojection_rms_px=bundle.rms_px(s.X, s.Y),
        )
    return row


def solve(
    capture: Capture,
    robot,
    sigma_q: np.ndarray,
    working_distance_m: float,
    T_nominal: np.ndarray | None = None,
    min_corners: int = MIN_CORNERS,
    max_rms_px: float = MAX_PNP_RMS_PX,
) -> HandEyeResult:
    """The mount from a capture folder; views that do not determine it (identical poses, two
    poses, turns about one axis only) are one ClaspError saying so, not a numerical traceback."""
    try:
        return _solve(capture, robot, sigma_q, working_distance_m, T_nominal, min_corners, max_rms_px)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ClaspError(
            f"{capture.folder}: these views do not determine the mount ({exc}); plan poses that turn the camera "
            "about two or more axes (clasp calib handeye plan)"
        ) from None


def turn_axes_spread_deg(T_base_flange: np.ndarray) -> float:
    """The widest angle between the axes the flange turns about, over every pair of views
    (each turn in the flange's frame, its sign ignored); 0 with fewer than two turns."""
    axes = []
    for i in range(len(T_base_flange)):
        for j in range(i + 1, len(T_base_flange)):
            rvec = cv2.Rodrigues(T_base_flange[i][:3, :3].T @ T_base_flange[j][:3, :3])[0].ravel()
            angle = np.linalg.norm(rvec)
            if angle > np.radians(MIN_TURN_DEG):
                axes.append(rvec / angle)
    if len(axes) < 2:
        return 0.0
    A = np.array(axes)
    return float(np.degrees(np.arccos(np.clip(np.abs(A @ A.T).min(), 0.0, 1.0))))


def _solve(capture, robot, sigma_q, working_distance_m, T_nominal, min_corners, max_rms_px) -> HandEyeResult:
    checks, kept = detect_views(capture, min_corners, max_rms_px)
    if len(kept) < MIN_VIEWS:
        why = "; ".join(f"{c.image}: {c.rejected}" for c in checks if c.rejected)
        raise ClaspError(
            f"{capture.folder}: only {len(kept)} usable views of {len(checks)} (need {MIN_VIEWS})"
            + (f": {why}" if why else "")
        )
    views = [v for v, _ in kept]
    T_base_flange = np.array([robot.fk(v.q) for v in views])
    spread = turn_axes_spread_deg(T_base_flange)
    if spread < MIN_AXIS_SPREAD_DEG:
        raise ClaspError(
            f"{capture.folder}: these views do not determine the mount: the flange turns about one axis only "
            f"(its turns' axes lie within {spread:.1f} deg of each other, a yaw-only plan); plan poses that "
            "turn the camera about two or more axes (clasp calib handeye plan)"
        )
    problem = Problem(capture.camera, T_base_flange, np.array([C for _, C in kept]))
    warnings = []
    flipped = inverted_inputs(problem)
    if flipped:
        warnings.append(flipped)
    solutions = closed_forms(problem)
    sigma_px = corner_sigma_px(checks)
    bundle = Bundle(
        robot,
        capture.camera,
        views,
        capture.board.corners_board(),
        capture.calibration.K,
        capture.calibration.dist,
        sigma_q,
        sigma_px,
    )
    methods = {s.method: _method_row(problem, bundle, s) for s in solutions}
    start = best(solutions)
    trusted = bundle.solve(start.X, start.Y, joint_correction=False)
    methods[TRUSTED] = {"discarded": None, "T": trusted.X.tolist(), "reprojection_rms_px": trusted.reprojection_rms_px}
    methods[TRUSTED]["ax_xb_rot_deg"], methods[TRUSTED]["ax_xb_trans_mm"] = ax_xb_residuals(problem, trusted.X)
    res = bundle.solve(start.X, start.Y, joint_correction=True)
    methods[BUNDLE] = {
        "discarded": None,
        "T": res.X.tolist(),
        "reprojection_rms_px": res.reprojection_rms_px,
        "started_from": start.method,
    }
    methods[BUNDLE]["ax_xb_rot_deg"], methods[BUNDLE]["ax_xb_trans_mm"] = ax_xb_residuals(problem, res.X)
    if T_nominal is not None:
        near = tf.errors(res.X, T_nominal)
        near_inv = tf.errors(tf.inv(res.X), T_nominal)
        if near_inv[0] + near_inv[1] / 10 < 0.5 * (near[0] + near[1] / 10):
            warnings.append(
                "the result looks inverted: its inverse is much nearer the nominal mount than it is "
                f"({near_inv[0]:.1f} deg / {near_inv[1]:.0f} mm against {near[0]:.1f} deg / {near[1]:.0f} mm)"
            )
    dq_units = np.array([1000.0 if j.type == "prismatic" else np.degrees(1.0) for j in robot.model.joints])
    return HandEyeResult(
        capture.camera,
        res.X,
        BUNDLE,
        checks,
        methods,
        rotation_sigma_deg(res.cov_X),
        translation_sigma_mm(res.cov_X),
        working_distance_m,
        point_error_mm(res.X, res.cov_X, np.array([0, 0, working_distance_m])),
        res.dq * dq_units,
        warnings,
        res.Y,
    )
