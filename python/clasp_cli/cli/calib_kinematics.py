"""`clasp calib kinematics`: the arm's DH table, with the camera mounts, from hand-eye captures."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
from rich.table import Table

from .. import transforms as tf
from ..backends import backend_class
from ..calib.dh_params import parameters
from ..devices.handeye_file import CAMERAS
from ..errors import InputError
from ..paths import project_root
from ..robot import load_robot
from .calib import CAMERA_CHOICE, _capture, _setup, rig_option
from .options import (
    backend_option,
    json_option,
    kinematic_error_option,
    name_option,
    out_option,
    robot_option,
    seed_option,
    site_option,
)
from .output import emit_json, stderr, stdout
from .runs import new_run_dir, write_json
from .signals import Stopped, held, stop_on_signals


def _sim_captures(
    robot, site, rig_file, cameras, params, poses, holdout, backend, seed, noise_deg, kinematic_error, folder
):
    """Plan each camera's poses for the kinematics, capture the fitted ones (with the encoders'
    noise) and the held-out ones (without) with the rig set up once; the folders and the truth."""
    from ..calib.handeye import make_kinematic_plan
    from ..calib.kinematic_workflow import SimTruth

    fit, held, mounts, arm = [], [], {}, None
    for camera in cameras:
        _, site_obj, setup = _setup(None, site, rig_file, camera, robot)
        plan = make_kinematic_plan(robot, setup, params, poses, holdout, seed)
        fit.append(folder / f"{camera}-fit")
        held.append(folder / f"{camera}-held-out")
        T_true, be = _capture(
            robot,
            site_obj,
            setup,
            [(plan.poses, fit[-1], True), (plan.held_out, held[-1], False)],
            backend,
            seed,
            noise_deg,
            kinematic_error=kinematic_error,
        )
        mounts[camera], arm = T_true, be.arm
    return fit, held, SimTruth(arm.robot.model, arm.gain, mounts)


def _solve(robot, site, rig_file, params_set, fit_dirs, validate_dirs, truth=None):
    from ..calib.kinematic_workflow import read_folders, summary
    from ..calib.kinematics import calibrate

    setups = {c: _setup(None, site, rig_file, c, robot)[2] for c in CAMERAS}
    with stderr.status(f"reading {len(fit_dirs)} capture folders (board detection, the nominal hand-eye solve)"):
        folders = read_folders(robot, setups, fit_dirs, validate_dirs)
    sigma_q = setups["eye-in-hand"].sigma_q
    with stderr.status(
        f"solving the table, {len(folders)} mounts and boards from {sum(len(f.views) for f in folders)} views"
    ):
        cal = calibrate(robot.model, parameters(robot.model, params_set), folders, sigma_q)
    return cal, folders, summary(cal, folders, robot.model, truth)


def _write_files(robot, cal, folders, s, run: Path, save: bool, source: str) -> list[str]:
    """The calibrated robot file and the hand-eye results solved with it, which it names: in the
    run folder, and with --save beside the nominal ones (calib/)."""
    from ..calib.kinematic_workflow import handeye_results
    from ..devices.handeye_file import save_result
    from ..robot.calibrated_file import write_calibrated

    sigmas = {}
    for p, row in zip(cal.params, s["params"]):
        if row["sigma"] is not None:
            joint, key = p.name.split(".")
            sigmas[(joint, "gain" if p.field == "gain" else key)] = row["sigma"] * (1e-6 if p.field == "gain" else 1)
    results = handeye_results(cal, folders)
    places = [(run / "robot.calibrated.yaml", run / "handeye", "{camera}.yaml")]
    if save:
        places.append(
            (
                Path(robot.model.source).with_name("robot.calibrated.yaml"),
                project_root() / "calib" / "handeye",
                "{camera}.calibrated.yaml",
            )
        )
    written = []
    for robot_path, folder, pattern in places:
        files = {camera: folder / pattern.format(camera=camera) for camera in results}
        for camera, result in results.items():
            save_result(result, files[camera], f"clasp calib kinematics, solved with {robot_path.name}: {source}")
        write_calibrated(
            robot.model, cal.model, cal.gain, sigmas, robot_path, source, [p.name for p in cal.held], files
        )
        written += [str(robot_path), *map(str, files.values())]
    return written


MORE_POSES = 10


def _more_poses(robot, site, rig_file, cal, folders, run: Path, seed: int) -> dict:
    """Where values were held for want of excitation: per camera, MORE_POSES poses chosen to add
    most to what its folder's poses tell (plan files for `clasp calib handeye capture --plan`)."""
    import yaml

    from ..calib.handeye import kinematic_plan_doc, make_kinematic_plan

    if not cal.weak:
        return {}
    out = {}
    for f in folders:
        setup = _setup(None, site, rig_file, f.camera, robot)[2]
        plan = make_kinematic_plan(robot, setup, cal.params, MORE_POSES, 0, seed, np.array([v.q for v in f.views]))
        path = run / f"more-poses-{f.camera}.yaml"
        path.write_text(yaml.safe_dump(kinematic_plan_doc(robot, plan, plan.poses), sort_keys=False))
        weak = {p.name for p in cal.weak}
        out[f.camera] = {
            "plan": str(path),
            # predicted 1 sigma in units of the prior, with the folder's poses and these
            "sigma_x_prior_after": {
                p.name: round(float(v), 3) for p, v in zip(plan.params, plan.sigma_x_prior) if p.name in weak
            },
        }
    return out


def _show(s: dict, as_json: bool, run: Path, written: list[str]) -> None:
    if as_json:
        emit_json({**s, "out": str(run), "written": written})
        return
    sim = any("truth" in p for p in s["params"])
    table = Table(title="kinematic calibration: corrections to the robot file")
    for c in ["parameter", "estimate", "1 sigma", *(["truth"] if sim else [])]:
        table.add_column(c, justify="right")
    for p in s["params"]:
        if not p["identifiable"]:
            continue
        row = [p["name"], f"{p['estimate']:+.4f} {p['unit']}", f"{p['sigma']:.4f}"]
        if sim:
            row.append(f"{p['truth']:+.4f}")
        table.add_row(*row)
    stdout.print(table)
    stdout.print(f"held (not determined by these poses): {', '.join(s['held']) or 'none'}")
    for camera, more in s["more_poses"].items():
        stdout.print(
            f"[yellow]weakly excited:[/] {', '.join(s['weak'])}; {camera}: {more['plan']} adds poses for them "
            "(capture them and solve again)"
        )
    if s["tcp_rms_mm_after"] is not None:
        stdout.print(
            f"held-out tool position ({s['held_out_views']} views): {s['tcp_rms_mm_before']:.2f} mm RMS with the "
            f"nominal table, {s['tcp_rms_mm_after']:.2f} mm calibrated"
        )
    stdout.print(
        f"reprojection RMS {s['reprojection_rms_px_before']:.3f} px nominal, "
        f"{s['reprojection_rms_px']:.3f} px calibrated"
    )
    if "handeye_rot_err_deg" in s:
        stdout.print(
            f"mounts against the simulator's (worst camera): {s['handeye_rot_err_deg_before']:.3f} deg / "
            f"{s['handeye_trans_err_mm_before']:.2f} mm nominal, {s['handeye_rot_err_deg']:.3f} deg / "
            f"{s['handeye_trans_err_mm']:.2f} mm calibrated"
        )
    stderr.print("wrote " + ", ".join(written))


@click.command("kinematics")
@click.argument("folders", nargs=-1, type=click.Path(file_okay=False))
@click.option(
    "--params",
    "params_set",
    type=click.Choice(["offsets", "dh", "full"]),
    default="full",
    show_default=True,
    help="offsets: each joint's zero; dh: every DH value; full: dh and the belts' gains.",
)
@click.option(
    "--validate",
    "validate_dirs",
    multiple=True,
    type=click.Path(file_okay=False),
    help="A held-out capture folder (one per camera; the board not moved since the fit's capture).",
)
@click.option(
    "--save/--no-save",
    default=None,
    help="Write calib/robot.calibrated.yaml and calib/handeye/<camera>.calibrated.yaml "
    "(default: with FOLDERS yes, on the simulator no).",
)
@backend_option(
    ["sim", "emulated"], help="Without FOLDERS: plan, capture and solve here, against the simulator's truth."
)
@click.option("--camera", type=click.Choice([*CAMERA_CHOICE.choices, "both"]), default="both", show_default=True)
@click.option("--poses", type=click.IntRange(3), default=30, show_default=True, help="Poses to fit, per camera.")
@click.option("--holdout", type=click.IntRange(0), default=20, show_default=True, help="Held-out poses, per camera.")
@click.option(
    "--joint-noise-deg",
    type=float,
    default=0.1,
    show_default=True,
    help="Encoder noise on the fitted poses (simulator).",
)
@click.option(
    "--repeats",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="Repeated captures (seeds SEED, SEED+1, ...): the run-to-run spread.",
)
@seed_option
@kinematic_error_option
@site_option(help="Site (its camera mounts are the nominal ones).")
@rig_option
@robot_option
@out_option
@name_option
@json_option
@click.pass_context
def kinematics_command(
    ctx,
    folders,
    params_set,
    validate_dirs,
    save,
    backend,
    camera,
    poses,
    holdout,
    joint_noise_deg,
    repeats,
    seed,
    kinematic_error,
    site,
    rig_file,
    robot_file,
    out,
    name,
    as_json,
):
    """Calibrate the arm's DH table, the camera mounts and the board poses together.

    With FOLDERS (hand-eye capture folders, either camera): solve, check on --validate folders.
    Without: plan poses for the kinematics, capture and solve on the simulator, against its truth.
    Writes runs/calib/kinematics/<name>/: result.json, kinematics.png, robot.calibrated.yaml,
    handeye/<camera>.yaml; with --save also calib/robot.calibrated.yaml (use it with --robot).
    Example: clasp calib kinematics --camera both --poses 30 --holdout 20 --seed 1
    """
    from ..report.kinematics_figure import kinematics_figure

    robot = load_robot(robot_file)
    run = new_run_dir("calib/kinematics", out, name or ("folders" if folders else f"sim-{seed}"), ctx.params)
    try:
        with stop_on_signals() as came:
            if folders:
                if repeats > 1:
                    raise click.UsageError("--repeats is for captures made here (without FOLDERS)")
                fit, checks = [Path(f) for f in folders], [Path(d) for d in validate_dirs]
                cal, fs, s = _solve(robot, site, rig_file, params_set, fit, checks)
                save, source = save is not False, " ".join(folders)
            else:
                if not backend_class(backend).has_truth:
                    raise InputError("without capture folders this command captures on the simulator (--backend sim)")
                cameras = CAMERAS if camera == "both" else (camera,)
                runs = []
                for r in range(repeats):
                    where = run / (f"repeat-{r}" if repeats > 1 else "capture")
                    fit, checks, truth = _sim_captures(
                        robot,
                        site,
                        rig_file,
                        cameras,
                        parameters(robot.model, params_set),
                        poses,
                        holdout,
                        backend,
                        seed + r,
                        joint_noise_deg,
                        kinematic_error,
                        where,
                    )
                    runs.append(_solve(robot, site, rig_file, params_set, fit, checks, truth))
                    if repeats > 1:
                        write_json(where / "result.json", runs[-1][2])
                cal, fs, s = runs[0]
                if repeats > 1:
                    s = {**s, "repeats": _spread([r[2] for r in runs], seed)}
                save, source = bool(save), f"simulator: clasp calib kinematics --seed {seed}"
            with held(came):  # the calibrated table and the mounts solved with it: all or none
                written = _write_files(robot, cal, fs, s, run, save, source)
            s["more_poses"] = _more_poses(robot, site, rig_file, cal, fs, run, seed)
            write_json(run / "result.json", s)
            kinematics_figure(run / "kinematics.png", s)
    except Stopped as exc:
        # every pose captured so far is kept (poses.yaml is rewritten atomically after each)
        stderr.print(f"[yellow]stopped: {exc}; the captures so far are in {run}[/yellow]", soft_wrap=True)
        ctx.exit(exc.exit_code)
    written[:0] = [str(run / "result.json"), str(run / "kinematics.png")]
    _show(s, as_json, run, written)


SPREAD_KEYS = (
    "tcp_rms_mm_before",
    "tcp_rms_mm_after",
    "handeye_rot_err_deg",
    "handeye_trans_err_mm",
    "reprojection_rms_px",
)


def _mean_sd(values) -> dict:
    v = np.asarray(values, float)
    return {"values": v.tolist(), "mean": float(v.mean()), "sd": float(v.std(ddof=1))}


def _spread(summaries: list[dict], seed: int) -> dict:
    """Over repeated captures: each figure's values, mean and standard deviation, and each
    parameter's estimates' standard deviation (the run-to-run spread)."""
    out = {"seeds": list(range(seed, seed + len(summaries)))}
    for key in SPREAD_KEYS:
        v = [s[key] for s in summaries if s.get(key) is not None]
        if v:
            out[key] = _mean_sd(v)
    mounts = {}
    for camera in summaries[0]["mounts"]:
        T = np.array([s["mounts"][camera]["T"] for s in summaries])
        mean = tf.average(T)
        e = np.array([tf.errors(t, mean) for t in T])
        mounts[camera] = {
            **{
                key: _mean_sd([s["mounts"][camera][key] for s in summaries])
                for key in summaries[0]["mounts"][camera]
                if not key.startswith("T")
            },
            "rot_spread_deg_rms": float(np.sqrt(np.mean(e[:, 0] ** 2))),
            "trans_spread_mm_rms": float(np.sqrt(np.mean(e[:, 1] ** 2))),
        }
    out["mounts"] = mounts
    out["params_sd"] = {
        p["name"]: float(np.std([s["params"][k]["estimate"] for s in summaries], ddof=1))
        for k, p in enumerate(summaries[0]["params"])
        if all(s["params"][k]["identifiable"] for s in summaries)
    }
    return out
