"""`clasp calib handeye [plan|capture|solve]` and `clasp calib intrinsics`: placing the
cameras in the arm's frames."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import yaml
from rich.table import Table

from ..backends import backend_class
from ..backends.base import FROM_SITE
from ..errors import InputError
from ..robot import load_robot
from .options import (
    backend_option,
    dynamixel_port_option,
    json_option,
    kinematic_error_option,
    open_backend,
    options,
    robot_option,
    run_outputs,
    seed_option,
    site_option,
    stepper_port_option,
)
from .output import counted_progress, emit_json, stderr, stdout
from .runs import new_run_dir, write_json

CAMERA_CHOICE = click.Choice(["eye-in-hand", "eye-to-hand"])
camera_option = click.option("--camera", type=CAMERA_CHOICE, help="eye-in-hand (the D435) or eye-to-hand (the ZED 2).")
site_flag = site_option(help="Site (its camera mounts are the nominal ones).")
rig_option = click.option(
    "--rig",
    "rig_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Calibration rig file (default calib/handeye/rig.yaml).",
)


# what every command that writes a run folder takes: site, rig, robot, where to write
run_options = options(site_flag, rig_option, robot_option, run_outputs)


def _setup(robot_file, site, rig_file, camera, robot=None):
    from ..calib.handeye import camera_setup
    from ..calib.rig import load_rig
    from ..site import load_site

    robot = robot or load_robot(robot_file)
    site_obj = load_site(site)
    return robot, site_obj, camera_setup(site_obj, load_rig(robot, rig_file), camera)


def _progress(label: str):
    return counted_progress(label, "views", transient=True)


def _capture(
    robot,
    site,
    setup,
    captures: list[tuple[np.ndarray, Path, bool]],
    backend: str,
    seed: int,
    joint_noise_deg: float | None,
    ports: tuple[str | None, str | None] = (None, None),
    kinematic_error=FROM_SITE,
):
    """Capture on the simulator, the emulated devices or the robot (`ports`: the stepper
    controller's and the Dynamixel adapter's): each (poses, folder, with the encoders' noise)
    in turn, the rig set up once. Returns the true mount where there is one, and the backend."""
    from ..calib.handeye import SIM_CAMERA, capture, sim_joint_noise

    steppers, port = ports
    be = open_backend(
        backend, robot, site, seed=seed, steppers=steppers, port=port, eye_scale=1.0, kinematic_error=kinematic_error
    )
    scene = be.calibration_scene(setup, seed)
    noise = sim_joint_noise(robot, setup, joint_noise_deg) if be.exact_joints else None
    dev = be.open_stop(0, cameras=(SIM_CAMERA[setup.camera],), calibration=scene)
    try:
        for poses, folder, noisy in captures:
            with _progress(f"capturing {setup.camera} on {backend} into {folder}") as bar:
                task = bar.add_task("", total=len(poses))
                problems = capture(
                    dev,
                    robot,
                    setup,
                    poses,
                    folder,
                    backend,
                    noise if noisy else None,
                    seed,
                    lambda k, n, bar=bar, task=task: bar.update(task, completed=k),
                )
            for p in problems:
                stderr.print(f"[yellow]warning:[/] {p}")
    finally:
        dev.arm.stop()
        dev.close()
    return (None if scene is None else scene.T_true), be


def _solve(robot, setup, folder: Path, truth=None, cap=None):
    from ..calib.capture_folder import read_capture
    from ..calib.handeye import summary
    from ..calib.solve import solve

    cap = cap or read_capture(folder, robot)
    if cap.camera != setup.camera:
        raise InputError(f"{folder}: a capture of the {cap.camera} camera, not the {setup.camera} one")
    with stderr.status(f"solving {len(cap.poses)} views (closed forms, then the bundle adjustment)"):
        result = solve(cap, robot, setup.sigma_q, setup.working_distance_m, setup.T_nominal)
    return result, summary(result, truth)


def _show(s: dict, folder: Path, as_json: bool) -> None:
    from ..report.handeye_figure import handeye_figure

    write_json(folder / "result.json", s)
    handeye_figure(folder / "handeye.png", s)
    stderr.print(f"wrote {folder}/result.json, handeye.png")
    for v in s["views"]:
        if v["rejected"]:
            stderr.print(f"[yellow]view rejected:[/] {v['image']}: {v['rejected']}")
    for w in s["warnings"]:
        stderr.print(f"[yellow]warning:[/] {w}")
    for name, m in s["methods"].items():
        if m.get("unreliable"):
            stderr.print(f"[yellow]* unreliable:[/] {name}: {m['unreliable']}")
    if as_json:
        emit_json({**s, "out": str(folder)})
        return
    truth = "rot_err_deg" in s
    table = Table(title=f"{s['camera']}: {s['frame']} from {s['poses_used']} of {s['poses']} views")
    cols = ["method", "AX=XB rot [deg]", "AX=XB trans [mm]", "reproj. RMS [px]"]
    if truth:
        cols += ["rot err [deg]", "trans err [mm]", "at work dist. [mm]"]
    for c in cols:
        table.add_column(c, justify="right")
    for name, m in s["methods"].items():
        if m["discarded"]:
            table.add_row(name, m["discarded"], *[""] * (len(cols) - 2))
            continue
        label = f"{name} *" if m.get("unreliable") else name
        row = [label, f"{m['ax_xb_rot_deg']:.3f}", f"{m['ax_xb_trans_mm']:.2f}", f"{m['reprojection_rms_px']:.3f}"]
        if truth:
            row += [f"{m['rot_err_deg']:.4f}", f"{m['trans_err_mm']:.3f}", f"{m['point_err_mm']:.3f}"]
        table.add_row(*row, style="bold" if name == s["method"] else "yellow" if m.get("unreliable") else None)
    stdout.print(table)
    u = s["uncertainty"]
    stdout.print(
        f"{s['method']}: 1 sigma {u['rotation_deg_1sigma']:.3f} deg, {u['translation_mm_1sigma']:.2f} mm; "
        f"{u['position_mm_1sigma_at_working_distance']:.2f} mm at the working distance "
        f"({u['working_distance_m'] * 1000:.0f} mm)"
    )


def _save(result, camera: str, source: str, to: str | None) -> None:
    from ..devices.handeye_file import handeye_file, save_result

    path = Path(to) if to else handeye_file(camera)
    save_result(result, path, source)
    stderr.print(f"saved {path}")


@click.group("calib")
def calib_group():
    """Camera calibration: intrinsics and hand-eye."""


@calib_group.group("handeye", invoke_without_command=True)
@backend_option()
@camera_option
@seed_option
@click.option("--poses", type=int, default=15, show_default=True)
@click.option(
    "--joint-noise-deg",
    type=float,
    default=0.1,
    show_default=True,
    help="Encoder noise added to the recorded joints (simulator).",
)
@click.option("--save", is_flag=True, help="Also save the result to calib/handeye/<camera>.yaml.")
@kinematic_error_option
@run_options
@click.pass_context
def handeye_group(
    ctx,
    backend,
    camera,
    seed,
    poses,
    joint_noise_deg,
    save,
    kinematic_error,
    site,
    rig_file,
    robot_file,
    out,
    name,
    as_json,
):
    """Hand-eye calibration. Without a subcommand: plan, capture and solve in one go on the
    simulator (or the emulated devices), compared with the simulator's true mount.

    Writes runs/calib/handeye/<name>/: capture/ (the capture folder), result.json, handeye.png.
    Example: clasp calib handeye --backend sim --camera eye-in-hand --seed 3
    """
    if ctx.invoked_subcommand is not None:
        return
    if camera is None:
        raise click.UsageError("--camera is needed (eye-in-hand or eye-to-hand)")
    if not backend_class(backend).has_truth:
        raise InputError("on the robot, run the steps one by one: plan, capture --backend hw, solve")
    from ..calib.handeye import make_plan
    from ..calib.kinematic_workflow import SimTruth, equivalent_mount

    robot, site_obj, setup = _setup(robot_file, site, rig_file, camera)
    folder = new_run_dir("calib/handeye", out, name or f"{camera}-{backend}-{seed}", ctx.params)
    plan = make_plan(robot, setup, poses, seed)
    for w in plan.warnings:
        stderr.print(f"[yellow]warning:[/] {w}")
    T_true, be = _capture(
        robot,
        site_obj,
        setup,
        [(plan.poses, folder / "capture", True)],
        backend,
        seed,
        joint_noise_deg,
        kinematic_error=kinematic_error,
    )
    # on an arm that is not the robot file, the true mount in the file's frames (what the
    # solve can at best find; calib/kinematic_workflow.py)
    truth = equivalent_mount(camera, SimTruth(be.arm.robot.model, be.arm.gain, {camera: T_true}), robot.model)
    result, s = _solve(robot, setup, folder / "capture", truth)
    _show(s, folder, as_json)
    if save:
        _save(
            result,
            camera,
            f"simulator: clasp calib handeye --backend {backend} --camera {camera} --seed {seed} "
            f"--poses {poses} --joint-noise-deg {joint_noise_deg:g}",
            None,
        )


@handeye_group.command("plan")
@camera_option
@click.option("--poses", type=int, default=20, show_default=True)
@click.option(
    "--for",
    "purpose",
    type=click.Choice(["mount", "kinematics"]),
    default="mount",
    show_default=True,
    help="mount: poses for the camera's mount; kinematics: for the table's parameters (clasp calib kinematics).",
)
@click.option(
    "--holdout", type=click.IntRange(0), default=20, show_default=True, help="--for kinematics: held-out poses."
)
@seed_option
@run_options
@click.pass_context
def plan_command(ctx, camera, poses, purpose, holdout, seed, site, rig_file, robot_file, out, name, as_json):
    """Choose diverse poses that see the whole board, each inside the joint limits.

    Writes runs/calib/plan/<name>/plan.yaml (joints in deg and mm), the input of `capture --plan`;
    --for kinematics also held-out.yaml, the poses to capture into the --validate folder.
    Example: clasp calib handeye plan --camera eye-in-hand --poses 20
    """
    from ..calib.handeye import make_plan, plan_doc

    if camera is None:
        raise click.UsageError("--camera is needed")
    robot, _, setup = _setup(robot_file, site, rig_file, camera)
    if purpose == "kinematics":
        _plan_for_kinematics(ctx, robot, setup, poses, holdout, seed, out, name, as_json)
        return
    plan = make_plan(robot, setup, poses, seed)
    folder = new_run_dir("calib/plan", out, name or camera, ctx.params)
    doc = plan_doc(robot, plan)
    (folder / "plan.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    stderr.print(f"wrote {folder}/plan.yaml")
    for w in plan.warnings:
        stderr.print(f"[yellow]warning:[/] {w}")
    if as_json:
        emit_json(
            {
                **doc,
                "distances_m": plan.distances_m.tolist(),
                "view_angles_deg": plan.view_angles_deg.tolist(),
                "out": str(folder),
            }
        )
        return
    stdout.print(
        f"{len(plan.poses)} poses; relative rotations up to {plan.axis_spread_deg[0]:.0f} / "
        f"{plan.axis_spread_deg[1]:.0f} / {plan.axis_spread_deg[2]:.0f} deg about the camera's x / y / z; "
        f"board {plan.distances_m.min() * 1000:.0f}-{plan.distances_m.max() * 1000:.0f} mm away, "
        f"at most {plan.view_angles_deg.max():.0f} deg off its normal; predicted 1 sigma "
        f"{plan.predicted_translation_mm:.2f} mm in translation, {plan.predicted_position_mm:.2f} mm at the "
        "working distance"
    )


def _plan_for_kinematics(ctx, robot, setup, poses, holdout, seed, out, name, as_json) -> None:
    from ..calib.dh_params import parameters
    from ..calib.handeye import kinematic_plan_doc, make_kinematic_plan

    plan = make_kinematic_plan(robot, setup, parameters(robot.model, "full"), poses, holdout, seed)
    folder = new_run_dir("calib/plan", out, name or f"{setup.camera}-kinematics", ctx.params)
    fit, held = kinematic_plan_doc(robot, plan, plan.poses), kinematic_plan_doc(robot, plan, plan.held_out)
    (folder / "plan.yaml").write_text(yaml.safe_dump(fit, sort_keys=False))
    if len(plan.held_out):
        (folder / "held-out.yaml").write_text(yaml.safe_dump(held, sort_keys=False))
    stderr.print(f"wrote {folder}/plan.yaml" + (", held-out.yaml" if len(plan.held_out) else ""))
    if as_json:
        emit_json({**fit, "held_out": held["poses"], "out": str(folder)})
        return
    weak = [p.name for p, v in zip(plan.params, plan.sigma_x_prior) if v > 1 / 3]
    stdout.print(
        f"{len(plan.poses)} poses to fit, {len(plan.held_out)} held out; values these poses are predicted to "
        f"leave above 1/3 of their prior: {', '.join(weak) or 'none'}"
    )


@handeye_group.command("capture")
@camera_option
@backend_option()
@click.option(
    "--plan",
    "plan_file",
    type=click.Path(dir_okay=False, exists=True),
    default=None,
    help="A plan.yaml from `plan` (default: plan one now).",
)
@click.option("--poses", type=int, default=20, show_default=True, help="Poses when planning now.")
@seed_option
@click.option(
    "--joint-noise-deg",
    type=float,
    default=0.1,
    show_default=True,
    help="Encoder noise added to the recorded joints (simulator).",
)
@stepper_port_option
@dynamixel_port_option
@site_flag
@rig_option
@robot_option
@kinematic_error_option
@click.option("--out", type=click.Path(file_okay=False), required=True, help="The capture folder to write.")
def capture_command(
    camera,
    backend,
    plan_file,
    poses,
    seed,
    joint_noise_deg,
    steppers,
    port,
    site,
    rig_file,
    robot_file,
    kinematic_error,
    out,
):
    """Move through the plan, settle, and record an image and the joints at each pose.

    Writes the capture folder (capture.yaml, board.yaml, intrinsics.yaml, poses.yaml, images/):
    see python/clasp_cli/calib/capture_folder.py for the format. On hw: the arm through the
    stepper controller (--steppers) and the Dynamixel bus (--port), the D435 or the ZED 2.
    Example: clasp calib handeye capture --camera eye-in-hand --out runs/calib/cap1
    """
    from ..calib.handeye import make_plan, read_plan

    if camera is None:
        raise click.UsageError("--camera is needed")
    robot, site_obj, setup = _setup(robot_file, site, rig_file, camera)
    q = read_plan(Path(plan_file), robot, camera) if plan_file else make_plan(robot, setup, poses, seed).poses
    _capture(
        robot,
        site_obj,
        setup,
        [(q, Path(out), True)],
        backend,
        seed,
        joint_noise_deg,
        (steppers, port),
        kinematic_error,
    )
    stderr.print(f"wrote the capture folder {out} ({len(q)} poses)")


@handeye_group.command("solve")
@click.argument("folder", type=click.Path(file_okay=False))
@click.option("--save/--no-save", default=True, show_default=True, help="Save to calib/handeye/<camera>.yaml.")
@click.option("--save-to", type=click.Path(dir_okay=False), default=None, help="Save there instead.")
@run_options
@click.pass_context
def solve_command(ctx, folder, save, save_to, site, rig_file, robot_file, out, name, as_json):
    """Detect, PnP, every closed form, then the joint-aware bundle adjustment (the result).

    Writes runs/calib/solve/<name>/result.json and handeye.png, and calib/handeye/<camera>.yaml.
    Example: clasp calib handeye solve runs/calib/cap1
    """
    from ..calib.capture_folder import read_capture

    robot = load_robot(robot_file)
    cap = read_capture(Path(folder), robot)
    _, _, setup = _setup(robot_file, site, rig_file, cap.camera, robot)
    result, s = _solve(robot, setup, Path(folder), cap=cap)
    run = new_run_dir("calib/solve", out, name or Path(folder).name, ctx.params)
    _show(s, run, as_json)
    if save or save_to:
        _save(result, cap.camera, str(folder), save_to)


@calib_group.command("intrinsics")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@click.option("--no-distortion", is_flag=True, help="Fit a pinhole only (fx, fy, cx, cy).")
@click.option(
    "--write",
    "write_to",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the intrinsics.yaml here (default FOLDER/intrinsics.yaml).",
)
@json_option
def intrinsics_command(folder, no_distortion, write_to, as_json):
    """ChArUco camera calibration from FOLDER/board.yaml and FOLDER/images/.

    Writes FOLDER/intrinsics.yaml (the capture folder's format).
    Example: clasp calib intrinsics runs/calib/cap1 --write runs/calib/d435-intrinsics.yaml
    """
    from ..calib.intrinsics import calibrate_intrinsics

    res = calibrate_intrinsics(Path(folder), no_distortion)
    path = Path(write_to) if write_to else Path(folder) / "intrinsics.yaml"
    path.write_text(yaml.safe_dump(res.calibration.doc(), sort_keys=False))
    for name, why in res.rejected.items():
        stderr.print(f"[yellow]view rejected:[/] {name}: {why}")
    stderr.print(f"wrote {path}")
    out = {
        **res.calibration.doc(),
        "rms_px": res.rms_px,
        "per_view_rms_px": res.per_view_rms_px,
        "rejected": res.rejected,
        "out": str(path),
    }
    if as_json:
        emit_json(out)
        return
    c = res.calibration.doc()
    stdout.print(
        f"fx {c['fx']:.2f}  fy {c['fy']:.2f}  cx {c['cx']:.2f}  cy {c['cy']:.2f}  distortion "
        f"{', '.join(f'{d:.4f}' for d in c['distortion'])}; RMS {res.rms_px:.3f} px over "
        f"{len(res.per_view_rms_px)} views"
    )
