"""Kinematic calibration as a workflow: capture folders into the joint solve's input, held-out
folders to check it on, the simulator's capture with its truth, and the report.

Held-out views check the table the way a user can: the tool where the calibrated table puts
it at the recorded joints, against the tool the board shows through the solved mount and
board. On the simulator the held-out poses are recorded without the encoders' simulated
noise, so the check measures the table and not the encoders (with 0.1 deg of noise on five
joints the recorded joints alone put the tool about 2 mm off at this arm's reach); the fitted
poses keep it, as the calibration must cope with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import transforms as tf
from ..errors import InputError
from ..robot.model import JointSpec
from ..robot.urdf import row_fixed_transform
from .bundle import point_error_mm, rotation_sigma_deg, translation_sigma_mm
from .capture_folder import read_capture
from .dh_params import Chain
from .kinematics import Folder, KinematicCalibration, held_out_tcp_errors_m
from .solve import HandEyeResult, ViewCheck, corner_sigma_px, detect_views, solve


def read_folders(robot, setups: dict, fit_dirs: list[Path], validate_dirs: list[Path]) -> list[Folder]:
    """Each fit folder's usable views with a start for its mount and board (the hand-eye solve
    with the nominal table), and the held-out views of the validation folder of its camera."""
    held: dict[str, list] = {}
    for d in validate_dirs:
        cap = read_capture(d, robot)
        if cap.camera in held:
            raise InputError(f"{d}: a second validation folder of the {cap.camera} camera (give one per camera)")
        held[cap.camera] = [(v, C) for v, C in detect_views(cap)[1]]
    folders, cameras = [], []
    for d in fit_dirs:
        cap = read_capture(d, robot)
        if cap.camera in cameras and cap.camera in held:
            raise InputError(
                f"{d}: two fit folders of the {cap.camera} camera and a validation folder: which board set-up "
                "does it check? Give one fit folder per camera with --validate"
            )
        cameras.append(cap.camera)
        setup = setups[cap.camera]
        start = solve(cap, robot, setup.sigma_q, setup.working_distance_m, setup.T_nominal)
        checks, kept = detect_views(cap)
        folders.append(
            Folder(
                str(d),
                cap.camera,
                [v for v, _ in kept],
                held.get(cap.camera, []),
                cap.board.corners_board(),
                cap.calibration.K,
                cap.calibration.dist,
                corner_sigma_px(checks),
                start.X,
                start.Y,
                setup.working_distance_m,
            )
        )
    missing = set(held) - set(cameras)
    if missing:
        raise InputError(f"validation folders of {', '.join(sorted(missing))} but no fit folder of that camera")
    return folders


METHOD = "kinematic-calibration"


def handeye_results(cal: KinematicCalibration, folders: list[Folder]) -> dict[str, HandEyeResult]:
    """Each camera's mount as the joint solve found it with the calibrated table, in the hand-eye
    result's form (devices/handeye_file.py), with its uncertainty from the joint solve."""
    out = {}
    for k, f in enumerate(folders):
        sol = cal.calibrated
        X, cov = sol.X[k], sol.cov_X[k]
        out[f.camera] = HandEyeResult(
            f.camera,
            X,
            METHOD,
            [ViewCheck(f"view {i}") for i in range(len(f.views))],
            {METHOD: {"reprojection_rms_px": sol.reprojection_rms_px, "discarded": None}},
            rotation_sigma_deg(cov),
            translation_sigma_mm(cov),
            f.working_distance_m,
            point_error_mm(X, cov, np.array([0.0, 0.0, f.working_distance_m])),
            sol.dq[k],
            [],
            sol.Y[k],
        )
    return out


# -- the simulator's truth ---------------------------------------------------------------------
@dataclass(frozen=True)
class SimTruth:
    """The simulated arm's table and gains, and each camera's true mount on it."""

    model: object  # RobotModel
    gain: np.ndarray
    mounts: dict[str, np.ndarray]  # camera -> T_tool_cam on the true tool, or T_base_cam


def equivalent_mount(camera: str, truth: SimTruth, model) -> np.ndarray:
    """The true mount in the frames a table makes: what no capture can see of the table (the
    first row's zero and height for a camera off the arm, the last row for one on it) moves
    into the mount, so a table holding those values at the file's has this mount as its truth."""
    if camera == "eye-in-hand":
        # the last row is Rz(theta + q) M with M = Tz(d) Tx(a) Rx(alpha)
        t, m = truth.model.joints[-1], model.joints[-1]
        M_true, M = _row(0, t.d, t.a, t.alpha), _row(0, m.d, m.a, m.alpha)
        return tf.inv(M) @ _row(t.theta - m.theta, 0, 0, 0) @ M_true @ truth.mounts[camera]
    t, m = truth.model.joints[0], model.joints[0]
    return tf.inv(_row(t.theta - m.theta, t.d - m.d, 0, 0)) @ truth.mounts[camera]


def _row(theta, d, a, alpha) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha): a DH row's fixed part (robot/urdf.py)."""
    return row_fixed_transform(JointSpec("", "revolute", theta, 1.0, d, a, alpha, 0.0, 0.0))


# -- the report ------------------------------------------------------------------------------------
def _display(p, value_si: float) -> float:
    return value_si / p.per_unit


def true_corrections(cal: KinematicCalibration, truth: SimTruth, nominal_model) -> np.ndarray:
    """Per candidate parameter, the simulated arm's difference from the file, SI."""
    out = []
    for p in cal.params:
        if p.field == "gain":
            out.append(truth.gain[p.joint] - 1.0)
        else:
            out.append(getattr(truth.model.joints[p.joint], p.field) - getattr(nominal_model.joints[p.joint], p.field))
    return np.array(out)


def _only(sol, k: int):
    """A solution's mount and board of folder k alone (for a per-camera figure)."""
    return replace(sol, X=[sol.X[k]], Y=[sol.Y[k]], dq=[sol.dq[k]], cov_X=[sol.cov_X[k]])


def _tcp(folders, model, gain, sol) -> np.ndarray:
    return held_out_tcp_errors_m(folders, Chain.of(model, gain), sol) * 1000


def summary(cal: KinematicCalibration, folders: list[Folder], nominal_model, truth: SimTruth | None = None) -> dict:
    """JSON-ready: each parameter's estimate, sigma and whether the poses determine it; the
    held-out tool error before and after; the reprojection; on the simulator the mounts'
    errors against the true ones and each parameter's truth."""
    before = _tcp(folders, nominal_model, np.ones(6), cal.nominal)
    after = _tcp(folders, cal.model, cal.gain, cal.calibrated)
    truths = true_corrections(cal, truth, nominal_model) if truth else None
    params = []
    for k, p in enumerate(cal.params):
        row = {
            "name": p.name,
            "unit": p.unit,
            "identifiable": bool(cal.identifiability.identifiable[k]),
            "information_x_prior": round(float(cal.identifiability.information[k]), 3),
            "estimate": _display(p, cal.estimate[k]),
            "sigma": None if math.isnan(cal.sigma[k]) else _display(p, cal.sigma[k]),
        }
        if truths is not None:
            row["truth"] = _display(p, truths[k])
        params.append(row)

    def rms(v):
        return float(np.sqrt(np.mean(v**2))) if len(v) else None

    out = {
        "params": params,
        "held": [p.name for p in cal.held],
        "weak": [p.name for p in cal.weak],
        "singular_values": [float(s) for s in cal.identifiability.singular_values],
        "folders": [
            {"folder": f.name, "camera": f.camera, "views": len(f.views), "held_out_views": len(f.held_out)}
            for f in folders
        ],
        "tcp_rms_mm_before": rms(before),
        "tcp_rms_mm_after": rms(after),
        "tcp_max_mm_before": float(before.max()) if len(before) else None,
        "tcp_max_mm_after": float(after.max()) if len(after) else None,
        "held_out_views": int(len(after)),
        "reprojection_rms_px": cal.calibrated.reprojection_rms_px,
        "reprojection_rms_px_before": cal.nominal.reprojection_rms_px,
        "mounts": {},
    }
    for k, f in enumerate(folders):
        entry = {"T": cal.calibrated.X[k].tolist(), "T_before": cal.nominal.X[k].tolist()}
        if f.held_out:
            entry["tcp_rms_mm_before"] = rms(_tcp([f], nominal_model, np.ones(6), _only(cal.nominal, k)))
            entry["tcp_rms_mm_after"] = rms(_tcp([f], cal.model, cal.gain, _only(cal.calibrated, k)))
        if truth is not None and f.camera in truth.mounts:
            entry["rot_err_deg"], entry["trans_err_mm"] = tf.errors(
                cal.calibrated.X[k], equivalent_mount(f.camera, truth, cal.model)
            )
            entry["rot_err_deg_before"], entry["trans_err_mm_before"] = tf.errors(
                cal.nominal.X[k], equivalent_mount(f.camera, truth, nominal_model)
            )
        out["mounts"][f.camera if f.camera not in out["mounts"] else f"{f.camera}:{k}"] = entry
    errs = [m for m in out["mounts"].values() if "rot_err_deg" in m]
    if errs:
        out["handeye_rot_err_deg"] = max(m["rot_err_deg"] for m in errs)
        out["handeye_trans_err_mm"] = max(m["trans_err_mm"] for m in errs)
        out["handeye_rot_err_deg_before"] = max(m["rot_err_deg_before"] for m in errs)
        out["handeye_trans_err_mm_before"] = max(m["trans_err_mm_before"] for m in errs)
    return out
