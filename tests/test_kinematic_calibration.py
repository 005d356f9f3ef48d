"""Kinematic calibration: the simulated arm that is not the robot file, the batched kinematics
and projection the solve runs on, identifiability, recovery of a known table, the calibrated
robot file, and a capture-and-solve on the simulator."""

import json
import os
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
import yaml

from clasp_cli import transforms as tf
from clasp_cli.calib import handeye as he
from clasp_cli.calib.bundle import View
from clasp_cli.calib.dh_params import Chain, changed_model, parameters
from clasp_cli.calib.kinematics import Folder, calibrate, identifiability, project
from clasp_cli.calib.rig import load_rig
from clasp_cli.cli import main
from clasp_cli.errors import ClaspError, ConfigError
from clasp_cli.robot import Robot, load_robot
from clasp_cli.robot.calibrated_file import write_calibrated
from clasp_cli.robot.model import read_robot_model
from clasp_cli.sim.kinematic_error import simulated_arm
from clasp_cli.sim.world import SimWorld
from clasp_cli.site import load_site, with_robot_mounts
from conftest import ROOT


@pytest.fixture(scope="module")
def setup(robot):
    return he.camera_setup(load_site("tifton"), load_rig(robot), "eye-in-hand")


def _visible_poses(robot, setup, n, seed, only_joint=None):
    """Random poses around the rig's home that see the whole board (nominal mounts)."""
    rng = np.random.default_rng(seed)
    view, lo, hi = setup.view_model(robot), *robot.limits
    span = np.radians([25, 20, 0, 30, 40, 45])
    span[2] = 0.2
    out = []
    while len(out) < n:
        q = setup.rig.home_q.copy()
        if only_joint is None:
            q = q + rng.uniform(-1, 1, 6) * span
        else:
            q[only_joint] += rng.uniform(-1, 1) * span[only_joint]
        q = np.clip(q, lo, hi)
        if view.judge(q)[0]:
            out.append(q)
    return np.array(out)


def _folder(robot, setup, true_chain, poses, start_error=0.002):
    """Noiseless corners of the board as the true chain, the nominal mount and board show them."""
    view = setup.view_model(robot)
    K = setup.intrinsics.matrix()
    views = []
    for q in poses:
        C = tf.inv(true_chain.fk(q)[0] @ setup.T_nominal) @ view.T_board
        uv, _ = cv2.projectPoints(view.corners, cv2.Rodrigues(C[:3, :3])[0], C[:3, 3], K, np.zeros(5))
        views.append(View(q, np.arange(len(view.corners)), uv.reshape(-1, 2)))
    nudge = tf.from_vec(np.full(6, start_error))  # the solve starts off the answer
    return Folder(
        "synthetic",
        "eye-in-hand",
        views,
        [],
        view.corners,
        K,
        np.zeros(5),
        0.1,
        setup.T_nominal @ nudge,
        view.T_board @ nudge,
    )


def test_batched_kinematics_are_the_native_cores_on_changed_tables(robot, random_q):
    """The solve's NumPy forward kinematics against the C++ core, on the file and on a changed table."""
    Q = random_q(40, seed=3)
    assert np.abs(Chain.of(robot.model).fk(Q) - np.array([robot.fk(q) for q in Q])).max() < 1e-12
    params = parameters(robot.model, "dh")
    delta = np.random.default_rng(4).normal(size=len(params)) * 1e-3
    changed = Robot(changed_model(robot.model, params, delta)[0])
    assert np.abs(Chain.changed(robot.model, params, delta).fk(Q) - np.array([changed.fk(q) for q in Q])).max() < 1e-12


@pytest.mark.parametrize("terms", [4, 5, 8])
def test_projection_is_opencvs_with_its_distortion(terms):
    rng = np.random.default_rng(terms)
    p = rng.uniform([-0.3, -0.2, 0.4], [0.3, 0.2, 1.5], (200, 3))
    K = np.array([[910.0, 0, 641.2], [0, 905.0, 358.7], [0, 0, 1]])
    dist = rng.normal(size=terms) * 0.05
    uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, dist)
    assert np.abs(project(K, dist, p) - uv.reshape(-1, 2)).max() < 1e-9


def test_a_known_table_is_recovered_from_noiseless_views(robot, setup):
    """Change the table in parameters these poses determine; the solve finds the change to 1e-6
    and every other determined parameter unchanged, from a start off the mount and the board."""
    params = parameters(robot.model, "full")
    poses = _visible_poses(robot, setup, 25, seed=1)
    nominal = Chain.of(robot.model)
    ident = identifiability(robot.model, params, [_folder(robot, setup, nominal, poses)], setup.sigma_q)
    determined = [p.name for p, ok in zip(params, ident.identifiable) if ok]
    changed = [
        n
        for n in (
            "elevation.theta_offset_deg",
            "wrist_pitch.theta_offset_deg",
            "wrist_roll.alpha_deg",
            "azimuth.gain_ppm",
        )
        if n in determined
    ]
    assert len(changed) >= 3, determined
    truth = np.array([(0.004 if p.field == "gain" else 0.003) if p.name in changed else 0.0 for p in params])
    true_chain = Chain.changed(robot.model, params, truth)
    cal = calibrate(robot.model, params, [_folder(robot, setup, true_chain, poses)], setup.sigma_q)
    k = np.flatnonzero(cal.identifiability.identifiable)
    assert np.abs(cal.estimate[k] - truth[k]).max() < 1e-6
    # the file's table fits the corners only by bending the joints away from their readings
    assert cal.calibrated.reprojection_rms_px < 1e-6 and np.abs(cal.calibrated.dq[0]).max() < 1e-5
    assert np.abs(cal.nominal.dq[0]).max() > 1e-4


def test_what_the_poses_cannot_excite_is_named_and_held(robot, setup):
    """Only the azimuth turns: no wrist value, nothing of the extension can be told from the
    mount; and a camera on the gripper never sees the last row, however rich the poses."""
    params = parameters(robot.model, "dh")
    nominal = Chain.of(robot.model)
    one_joint = identifiability(
        robot.model,
        params,
        [_folder(robot, setup, nominal, _visible_poses(robot, setup, 15, 2, only_joint=0))],
        setup.sigma_q,
    )
    held = {p.name for p, ok in zip(params, one_joint.identifiable) if not ok}
    assert {p.name for p in params if p.name.split(".")[0] in ("wrist_roll", "wrist_pitch", "extension")} <= held
    rich = identifiability(
        robot.model, params, [_folder(robot, setup, nominal, _visible_poses(robot, setup, 25, 3))], setup.sigma_q
    )
    rich_held = {p.name for p, ok in zip(params, rich.identifiable) if not ok}
    assert {p.name for p in params if p.name.startswith("wrist_yaw.")} <= rich_held
    assert len(rich_held) < len(held)


def test_no_usable_views_is_one_clear_error(robot, setup):
    with pytest.raises(ClaspError, match="at least one capture folder"):
        calibrate(robot.model, parameters(robot.model, "offsets"), [], setup.sigma_q)


def test_the_calibrated_file_round_trips_and_the_simulator_reads_it(robot, tmp_path):
    # every value but the last row's, which no camera capture determines (the gripper's
    # mounting roll folds into that row, so the file keeps its a and alpha at 0)
    params = [p for p in parameters(robot.model, "full") if not p.name.startswith("wrist_yaw.")]
    delta = np.array(
        [{"theta": 0.002, "alpha": -0.001, "d": 0.0004, "a": -0.0003, "gain": 0.0021}[p.field] for p in params]
    )
    model, gain = changed_model(robot.model, params, delta)
    path = tmp_path / "robot.calibrated.yaml"
    found = write_calibrated(robot.model, model, gain, {}, path, "a test", ["wrist_yaw.d_mm"])
    assert len(found) == len(params)
    back = read_robot_model(path)
    assert back.nominal.resolve() == robot.model.source.resolve() and back.name == robot.model.name
    for j, k in zip(back.joints, model.joints):
        assert abs(j.theta - k.theta) < 1e-6 and abs(j.alpha - k.alpha) < 1e-6
        assert abs(j.d - k.d) < 1e-7 and abs(j.a - k.a) < 1e-7
    # the belt takes the azimuth's gain: the motor turns 1 / gain as many steps per joint turn
    steps = {j.name: j.steps_per_rev for j in back.steppers.joints}
    nominal_steps = {j.name: j.steps_per_rev for j in robot.model.steppers.joints}
    assert steps["azimuth"] == round(nominal_steps["azimuth"] / 1.0021)
    assert back.bus.servo("extension").scale == pytest.approx(
        robot.model.bus.servo("extension").scale * 1.0021, rel=1e-6
    )
    # a simulated arm with the error the file corrects reports through the corrected gearing
    believed = Robot(back)
    arm = simulated_arm(robot, None, believed)
    assert arm.gain[0] == pytest.approx(steps["azimuth"] / nominal_steps["azimuth"])
    assert arm.gain[2] == pytest.approx(1 / 1.0021, rel=1e-6)


def test_a_robot_file_naming_a_missing_nominal_is_refused(robot, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("nominal: nowhere.yaml\n" + robot.model.source.read_text())
    with pytest.raises(ConfigError, match="nominal.*does not exist"):
        read_robot_model(path)


def test_the_simulated_arm_is_not_the_robot_file(robot, tifton):
    """The world steps the erred table and reports through the belt's error; the believed pose
    (what the cameras' frames say) follows the file."""
    arm = simulated_arm(robot, tifton.kinematic_error)
    assert tifton.kinematic_error is not None and arm.gain[0] != 1.0
    world = SimWorld(robot, tifton, seed=0, arm=arm)
    q = np.radians([20, 40, 0, 5, -10, 15])
    q[2] = 0.2
    world.set_configuration(q)
    assert np.allclose(world.joint_positions(), q)
    assert np.allclose(world.data.qpos[world.qpos_adr], arm.gain * q)
    off_mm = np.linalg.norm(world.tool_pose()[:3, 3] - robot.fk(q)[:3, 3]) * 1000
    assert 0.5 < off_mm < 30
    exact = SimWorld(robot, tifton, seed=0, arm=simulated_arm(robot, None))
    exact.set_configuration(q)
    assert np.allclose(exact.tool_pose(), robot.fk(q))


@pytest.mark.parametrize("value", ["2.5", "-1", "abc"])
def test_a_bad_kinematic_error_is_one_line(value, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["calib", "kinematics", "--kinematic-error", value])
    assert exit_.value.code == 2 and "whole-number seed" in capsys.readouterr().err


def test_a_site_with_a_fractional_error_seed_is_refused(tmp_path):
    text = (load_site("tifton").source).read_text().replace("kinematic_error: 1", "kinematic_error: 2.5")
    path = tmp_path / "site.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="kinematic_error"):
        load_site(path)


def test_missing_capture_folder_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_:
        main(["calib", "kinematics", str(tmp_path / "nowhere"), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "no such capture folder" in err[0]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """A short plan-capture-solve on the simulated arm with tifton's error: its folder and result."""
    folder = tmp_path_factory.mktemp("kinematics")
    main(
        [
            "calib",
            "kinematics",
            "--camera",
            "eye-in-hand",
            "--poses",
            "14",
            "--holdout",
            "6",
            "--seed",
            "3",
            "--out",
            str(folder),
        ]
    )
    return folder, json.loads((folder / "result.json").read_text())


def test_capture_and_solve_on_the_simulator(sim_run):
    """The calibrated table puts held-out tools nearer where the board shows them, and the mount
    nearer the truth, than the file's table; the written file serves --robot."""
    folder, out = sim_run
    assert out["held_out_views"] == 6
    assert out["tcp_rms_mm_after"] < out["tcp_rms_mm_before"]
    assert out["handeye_rot_err_deg"] < out["handeye_rot_err_deg_before"]
    assert all("truth" in p for p in out["params"])
    assert {"wrist_yaw.d_mm", "wrist_yaw.theta_offset_deg"} <= set(out["held"])
    calibrated = load_robot(folder / "robot.calibrated.yaml")
    assert calibrated.model.nominal is not None
    assert (folder / "kinematics.png").stat().st_size > 10_000
    assert (folder / "handeye" / "eye-in-hand.yaml").is_file()
    # values held for want of excitation come with poses that would tell them
    assert out["weak"] and set(out["weak"]) <= set(out["held"])
    more = out["more_poses"]["eye-in-hand"]
    assert len(he.read_plan(more["plan"], calibrated, "eye-in-hand")) == 10
    assert set(more["sigma_x_prior_after"]) == set(out["weak"])


def test_capture_folders_solve_as_the_one_go_did(sim_run, tmp_path, capsys):
    """The same captures given as folders: the same table and the same held-out figure."""
    folder, first = sim_run
    fit, held = folder / "capture" / "eye-in-hand-fit", folder / "capture" / "eye-in-hand-held-out"
    calib_file = load_robot().model.source.with_name("robot.calibrated.yaml")
    shipped = (calib_file.stat().st_mtime_ns, calib_file.read_bytes())
    main(["calib", "kinematics", str(fit), "--validate", str(held), "--no-save", "--out", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["tcp_rms_mm_after"] == pytest.approx(first["tcp_rms_mm_after"], rel=1e-6)
    assert [p["estimate"] for p in out["params"]] == pytest.approx([p["estimate"] for p in first["params"]], abs=1e-9)
    assert (calib_file.stat().st_mtime_ns, calib_file.read_bytes()) == shipped  # --no-save left it


def test_a_validation_folder_without_its_fit_is_one_line(sim_run, tmp_path, capsys):
    folder, _ = sim_run
    held = folder / "capture" / "eye-in-hand-held-out"
    with pytest.raises(SystemExit) as exit_:
        main(
            [
                "calib",
                "kinematics",
                str(held),
                "--validate",
                str(held),
                "--validate",
                str(held),
                "--no-save",
                "--out",
                str(tmp_path),
            ]
        )
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "second validation folder" in err[0]


def test_the_shipped_calibrated_file_brings_its_own_mounts(robot):
    """calib/robot.calibrated.yaml serves --robot, names its nominal, and its hand-eye results
    (solved with its table) replace the site's, which were solved with the nominal one."""
    calibrated = load_robot(robot.model.source.with_name("robot.calibrated.yaml"))
    assert calibrated.model.nominal.resolve() == robot.model.source.resolve()
    site = load_site("tifton")
    mounted = with_robot_mounts(site, calibrated.model)
    for field, camera in (("eye_in_hand_camera", "eye-in-hand"), ("global_camera", "eye-to-hand")):
        assert getattr(mounted, field).handeye == dict(calibrated.model.handeye)[camera]
        assert not np.allclose(getattr(mounted, field).T_calibrated, getattr(site, field).T_calibrated)
    assert with_robot_mounts(site, robot.model) is site
    hash(calibrated.model)  # a cache key (planning/reach.py)


def test_a_plan_for_the_kinematics_tells_more_than_random_poses(robot, setup, tmp_path, capsys):
    """--for kinematics: the fitted and the held-out poses are plan files capture reads, every
    pose in view; the chosen poses determine the table better than as many random ones."""
    from clasp_cli.calib.plan import _parameter_information, pose_information

    main(
        [
            "calib",
            "handeye",
            "plan",
            "--camera",
            "eye-in-hand",
            "--for",
            "kinematics",
            "--poses",
            "12",
            "--holdout",
            "4",
            "--seed",
            "5",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    fit = he.read_plan(tmp_path / "plan.yaml", robot, "eye-in-hand")
    held = he.read_plan(tmp_path / "held-out.yaml", robot, "eye-in-hand")
    assert len(fit) == 12 and len(held) == 4 and len(out["held_out"]) == 4
    view = setup.view_model(robot)
    assert all(view.judge(q)[0] for q in np.vstack([fit, held]))
    assert min(np.abs(fit - h).max() for h in held) > 1e-6

    params = parameters(robot.model, "full")

    def logdet(poses):
        H = sum(pose_information(robot, view, params, q, setup.sigma_q) for q in poses)
        H[: len(params), : len(params)] += np.eye(len(params))  # the unit prior the planner counts with
        return np.linalg.slogdet(_parameter_information(H, len(params)))[1]

    random = [logdet(_visible_poses(robot, setup, 12, seed)) for seed in (11, 12, 13)]
    assert logdet(fit) > max(random)


def test_a_harvest_runs_with_the_calibrated_file(capsys, tmp_path):
    main(
        [
            "harvest",
            "--robot",
            str(load_robot().model.source.with_name("robot.calibrated.yaml")),
            "--stops",
            "1",
            "--clusters",
            "1",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert out["clusters_presented"] == 1


def test_the_spread_over_repeated_captures():
    """--repeats' summary: each figure's mean and sd, and how far each repeat's mount lies from
    their mean (a mount turned 0.1 deg either way spreads 0.1 deg)."""
    from scipy.spatial.transform import Rotation

    from clasp_cli.cli.calib_kinematics import _spread

    def summary(turn_deg, tcp):
        T = tf.make(Rotation.from_euler("z", turn_deg, degrees=True).as_matrix(), [0.1, 0.2, 0.3])
        return {
            "tcp_rms_mm_before": 2 * tcp,
            "tcp_rms_mm_after": tcp,
            "params": [{"name": "x", "estimate": tcp, "identifiable": True}],
            "mounts": {"eye-in-hand": {"T": T.tolist(), "tcp_rms_mm_after": tcp}},
        }

    out = _spread([summary(0.1, 1.0), summary(-0.1, 3.0)], seed=7)
    assert out["seeds"] == [7, 8]
    assert out["tcp_rms_mm_after"]["mean"] == pytest.approx(2.0) and out["tcp_rms_mm_after"]["sd"] == pytest.approx(
        2**0.5
    )
    mount = out["mounts"]["eye-in-hand"]
    assert mount["rot_spread_deg_rms"] == pytest.approx(0.1, rel=1e-3) and mount["trans_spread_mm_rms"] < 1e-9
    assert mount["tcp_rms_mm_after"]["mean"] == pytest.approx(2.0)
    assert out["params_sd"]["x"] == pytest.approx(2**0.5)


@pytest.mark.parametrize(
    "section, match",
    [
        ("handeye:\n  eye-in-hand: nowhere.yaml\n", "does not exist"),
        ("handeye:\n  the-third-eye: x.yaml\n", "the-third-eye"),
        ("handeye: [1, 2]\n", "must map a camera"),
    ],
)
def test_a_robot_files_handeye_section_is_validated(robot, tmp_path, section, match):
    path = tmp_path / "robot.yaml"
    path.write_text(section + robot.model.source.read_text())
    with pytest.raises(ConfigError, match=match):
        read_robot_model(path)


@pytest.mark.parametrize("signum, code, why", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "Ctrl-C")])
def test_a_signal_mid_capture_keeps_every_pose_taken_and_says_so_in_one_line(tmp_path, signum, code, why):
    """SIGTERM (timeout, systemd) used to kill the command with no word; Ctrl-C printed
    "aborted". Now either one is one line naming it and where the captures are, the exit code
    says which, and every pose captured so far is in poses.yaml, readable."""
    out = tmp_path / "k"
    args = ["calib", "kinematics", "--camera", "eye-in-hand", "--poses", "12", "--holdout", "3", "--seed", "1"]
    proc = subprocess.Popen(
        [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", *args, "--out", str(out)],
        env={**os.environ, "CLASP_ROOT": str(ROOT)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    poses = out / "capture" / "eye-in-hand-fit" / "poses.yaml"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if poses.exists() and len((yaml.safe_load(poses.read_text()) or {}).get("poses", [])) >= 2:
            break
        time.sleep(0.2)
    proc.send_signal(signum)
    rc, err = proc.wait(timeout=60), proc.stderr.read()
    assert rc == code, err[-2000:]  # what the command said, where it ended otherwise
    lines = [line for line in err.splitlines() if "stopped" in line]
    assert len(lines) == 1 and why in lines[0] and str(out) in lines[0]
    taken = yaml.safe_load(poses.read_text())["poses"]
    assert len(taken) >= 2 and all((poses.parent / p["image"]).is_file() for p in taken)
    assert not (out / "result.json").exists() and not (out / "robot.calibrated.yaml").exists()


def test_files_written_together_are_written_whole_when_a_signal_comes_between_them(tmp_path):
    """A signal inside a held block waits for the block's end: both files are written, then the
    command stops as the signal asked."""
    from clasp_cli.cli.signals import Stopped, held, stop_on_signals

    with pytest.raises(Stopped) as stopped:
        with stop_on_signals() as came:
            with held(came):
                (tmp_path / "table.yaml").write_text("first")
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                (tmp_path / "mounts.yaml").write_text("second")
    assert stopped.value.exit_code == 130
    assert (tmp_path / "table.yaml").read_text() == "first" and (tmp_path / "mounts.yaml").read_text() == "second"
