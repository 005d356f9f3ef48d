"""Hand-eye calibration: the closed forms, the bundle adjustment, board detection on rendered
images, the capture folder, and the whole workflow on the simulator against its true mount."""

import json
import math
import shutil

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clasp_cli import transforms as tf
from clasp_cli.backends import BackendOptions
from clasp_cli.backends.sim import SimBackend
from clasp_cli.calib import handeye as he
from clasp_cli.calib.board import BoardDetector
from clasp_cli.calib.bundle import Bundle, View
from clasp_cli.calib.capture_folder import read_capture
from clasp_cli.calib.closed_forms import Problem, _mark_unreliable, best, closed_forms, inverted_inputs
from clasp_cli.calib.plan import axis_spread_deg
from clasp_cli.calib.rig import load_rig
from clasp_cli.calib.solve import solve
from clasp_cli.cli import main
from clasp_cli.devices import handeye_file as hf
from clasp_cli.errors import ClaspError, ConfigError
from clasp_cli.harvest.flow import POSE_TOL_M
from clasp_cli.site import load_site

# A mount and a board pose chosen here, not read from the project's files.
X_TRUE = tf.make(Rotation.from_euler("xyz", [-36, 2, 178], degrees=True).as_matrix(), [0.004, 0.158, -0.083])
Y_TRUE = tf.make(Rotation.from_euler("xyz", [95, -3, -88], degrees=True).as_matrix(), [1.20, -0.12, 0.70])


def _random_flanges(rng, n, spread_deg):
    out = []
    for _ in range(n):
        R = Rotation.from_rotvec(rng.normal(size=3) * math.radians(spread_deg) / math.sqrt(3)).as_matrix()
        out.append(tf.make(R, rng.uniform(-0.2, 0.2, 3) + [0.9, 0, 0.8]))
    return np.array(out)


def _problem(camera, flanges, X, Y):
    G = flanges if camera == "eye-in-hand" else tf.inv(flanges)
    return Problem(camera, flanges, tf.inv(X) @ tf.inv(G) @ Y)


@pytest.mark.parametrize("camera", ["eye-in-hand", "eye-to-hand"])
def test_closed_forms_recover_a_known_mount_in_metres(camera):
    rng = np.random.default_rng(1)
    X = X_TRUE if camera == "eye-in-hand" else tf.make(X_TRUE[:3, :3], [-0.3, 0.35, 1.1])
    sols = closed_forms(_problem(camera, _random_flanges(rng, 12, 40), X, Y_TRUE))
    assert {s.method for s in sols} == {"tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"}
    for s in sols:
        assert s.discarded is None, (s.method, s.discarded)
        rot, trans = tf.errors(s.X, X)
        assert rot < 1e-3 and trans < 1e-2, (s.method, rot, trans)  # exact poses: exact answers
        assert s.residual_trans_mm < 1e-2
    # metres in, metres out: the translation is the mount's, not a thousandth or a thousand times it
    assert np.linalg.norm(best(sols).X[:3, 3]) == pytest.approx(np.linalg.norm(X[:3, 3]), rel=1e-4)


def test_a_closed_form_far_from_the_others_is_marked_unreliable():
    rng = np.random.default_rng(1)
    sols = closed_forms(_problem("eye-in-hand", _random_flanges(rng, 12, 40), X_TRUE, Y_TRUE))
    assert not any(s.unreliable for s in sols)  # exact poses: all agree
    off = sols[0]
    off.residual_rot_deg, off.residual_trans_mm = 5.5, 41.0  # Tsai's misfit on a standard simulated capture
    for s in sols:
        s.unreliable = None
    _mark_unreliable(sols)
    assert [s.method for s in sols if s.unreliable] == [off.method]
    assert "times the other closed forms' median" in off.unreliable


def test_small_relative_rotations_are_refused_not_answered_with_the_identity():
    rng = np.random.default_rng(2)
    sols = closed_forms(_problem("eye-in-hand", _random_flanges(rng, 10, 0.8), X_TRUE, Y_TRUE))
    assert all(s.discarded and "no closed form" in s.discarded for s in sols)
    with pytest.raises(ValueError, match="discarded"):
        best(sols)


def test_inverted_board_or_robot_poses_are_named():
    rng = np.random.default_rng(3)
    good = _problem("eye-in-hand", _random_flanges(rng, 12, 40), X_TRUE, Y_TRUE)
    assert inverted_inputs(good) is None
    bad_board = Problem("eye-in-hand", good.T_base_flange, tf.inv(good.T_cam_board))
    assert "board poses look inverted" in inverted_inputs(bad_board)
    bad_robot = Problem("eye-in-hand", tf.inv(good.T_base_flange), good.T_cam_board)
    assert "robot poses look inverted" in inverted_inputs(bad_robot)


def test_axis_spread_measures_relative_rotation_about_each_axis():
    R = [Rotation.from_euler("x", a, degrees=True).as_matrix() for a in (0, 10, 40)]
    spread = axis_spread_deg(np.array(R))
    assert spread[0] == pytest.approx(40, abs=1e-6) and spread[1] < 1e-6 and spread[2] < 1e-6


# -- the bundle adjustment on synthetic corners -------------------------------------------
@pytest.fixture(scope="module")
def setup(robot):
    site = load_site("tifton")
    return site, he.camera_setup(site, load_rig(robot), "eye-in-hand")


def _synthetic_views(robot, setup, seed, joint_noise, px_noise=0.03):
    rng = np.random.default_rng(seed)
    plan = he.make_plan(robot, setup, 15, seed)
    P = setup.rig.board.corners_board()
    K = setup.intrinsics.matrix()
    Y = setup.view_model(robot).T_board  # where the planner puts the board
    views, C = [], []
    for q in plan.poses:
        T = tf.inv(X_TRUE) @ tf.inv(robot.fk(q)) @ Y
        assert np.all((P @ T[:3, :3].T + T[:3, 3])[:, 2] > 0.2)
        uv, _ = cv2.projectPoints(P, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, np.zeros(5))
        uv = uv.reshape(-1, 2) + rng.normal(size=(len(P), 2)) * px_noise
        views.append(View(q + rng.normal(size=6) * joint_noise, np.arange(len(P)), uv))
        ok, rvec, tvec = cv2.solvePnP(P, uv, K, np.zeros(5), flags=cv2.SOLVEPNP_IPPE)
        C.append(tf.make(cv2.Rodrigues(rvec)[0], tvec))
    problem = Problem("eye-in-hand", np.array([robot.fk(v.q) for v in views]), np.array(C))
    return views, problem, P, K


def test_bundle_adjustment_recovers_the_mount_from_exact_joints(robot, setup):
    _, s = setup
    views, problem, P, K = _synthetic_views(robot, s, 0, np.zeros(6))
    start = best(closed_forms(problem))
    exact = s.sigma_q * 1e-3  # the prior says what is true here: the joints are exact
    res = Bundle(robot, "eye-in-hand", views, P, K, np.zeros(5), exact, sigma_px=0.03).solve(start.X, start.Y)
    rot, trans = tf.errors(res.X, X_TRUE)
    assert rot < 0.01 and trans < 0.1
    assert res.reprojection_rms_px < 0.05


def test_bundle_adjustment_beats_the_closed_forms_under_encoder_noise(robot, setup):
    """0.1 deg on every joint: the joint corrections undo most of it (SPEC of the issue:
    at least 2x better in translation than the best closed form)."""
    _, s = setup
    ba, cf = [], []
    for seed in range(3):
        views, problem, P, K = _synthetic_views(robot, s, seed, s.sigma_q)
        sols = [x for x in closed_forms(problem) if x.discarded is None]
        cf.append(min(tf.errors(x.X, X_TRUE)[1] for x in sols))
        start = best(sols)
        res = Bundle(robot, "eye-in-hand", views, P, K, np.zeros(5), s.sigma_q, sigma_px=0.03).solve(start.X, start.Y)
        ba.append(tf.errors(res.X, X_TRUE)[1])
        # the covariance is honest: the error is within 3 sigma of what it claims
        from clasp_cli.calib.bundle import translation_sigma_mm

        assert ba[-1] < 3 * translation_sigma_mm(res.cov_X) + 0.05
    assert np.mean(ba) < 0.5 * np.mean(cf), (ba, cf)
    assert np.mean(ba) < 0.5


# -- rendered images ----------------------------------------------------------------------
def test_board_corners_in_rendered_images_are_unbiased(robot, setup):
    site, s = setup
    backend = SimBackend(robot, site, BackendOptions(seed=4, eye_scale=1.0))
    scene = backend.calibration_scene(s, seed=4)
    dev = backend.open_stop(0, calibration=scene)
    det = BoardDetector(s.rig.board)
    board_T = scene.world_options["board"].T_parent_board
    P = s.rig.board.corners_board()
    plan = he.make_plan(robot, s, 6, 4)
    errors = []
    try:
        for q in plan.poses:
            dev.arm.world.set_configuration(q)
            frame = dev.eye_camera.grab()
            found = det.detect(frame.rgb)
            assert len(found.ids) >= 20
            T_true = dev.arm.world.camera_pose("eye_in_hand")  # frames carry the calibrated pose, not this
            p_cam = (P[found.ids] @ board_T[:3, :3].T + board_T[:3, 3] - T_true[:3, 3]) @ T_true[:3, :3]
            k = frame.intrinsics
            uv = np.column_stack([k.fx * p_cam[:, 0] / p_cam[:, 2] + k.cx, k.fy * p_cam[:, 1] / p_cam[:, 2] + k.cy])
            errors.append(found.corners_px - uv)
    finally:
        dev.close()
    e = np.concatenate(errors)
    assert np.all(np.abs(e.mean(axis=0)) < 0.05), e.mean(axis=0)  # no bias (a half-pixel convention error shows here)
    assert np.sqrt(np.mean(e**2)) < 0.2


# -- the capture folder and the workflow ------------------------------------------------------
@pytest.fixture(scope="module")
def sim_capture(robot, setup, tmp_path_factory):
    site, s = setup
    folder = tmp_path_factory.mktemp("capture") / "cap"
    # the hand-eye solve on an arm that is the robot file; on one that is not, see test_kinematics.py
    backend = SimBackend(robot, site, BackendOptions(seed=1, eye_scale=1.0, kinematic_error=None))
    scene = backend.calibration_scene(s, seed=1)
    truth = scene.T_true
    dev = backend.open_stop(0, calibration=scene)
    try:
        plan = he.make_plan(robot, s, 8, 1)
        problems = he.capture(dev, robot, s, plan.poses, folder, "sim", he.sim_joint_noise(robot, s, 0.1), seed=1)
    finally:
        dev.close()
    assert problems == []
    return folder, truth


def test_capture_folder_round_trip_and_solve(robot, setup, sim_capture):
    _, s = setup
    folder, truth = sim_capture
    cap = read_capture(folder, robot)
    assert cap.camera == "eye-in-hand" and len(cap.poses) == 8
    assert cap.calibration.K[0, 2] == pytest.approx(639.5)
    res = solve(cap, robot, s.sigma_q, s.working_distance_m, s.T_nominal)
    rot, trans = tf.errors(res.X, truth)
    assert res.poses_used == 8 and rot < 0.2 and trans < 1.5
    assert res.warnings == []


def test_missing_and_corrupt_images_are_named(robot, setup, sim_capture, tmp_path):
    _, s = setup
    folder = tmp_path / "cap"
    shutil.copytree(sim_capture[0], folder)
    (folder / "images" / "002.png").unlink()
    (folder / "images" / "005.png").write_bytes(b"\x89PNG not really")
    res = solve(read_capture(folder, robot), robot, s.sigma_q, s.working_distance_m, s.T_nominal)
    rejected = {v.image: v.rejected for v in res.views if v.rejected}
    assert set(rejected) == {"images/002.png", "images/005.png"}
    assert "missing" in rejected["images/002.png"] and "not a readable image" in rejected["images/005.png"]
    for name in ("000", "001", "003", "004"):
        (folder / "images" / f"{name}.png").unlink()
    with pytest.raises(ClaspError, match="images/000.png: .*missing"):
        solve(read_capture(folder, robot), robot, s.sigma_q, s.working_distance_m, s.T_nominal)


def test_saved_result_round_trip(tmp_path, robot, setup, sim_capture):
    _, s = setup
    res = solve(read_capture(sim_capture[0], robot), robot, s.sigma_q, s.working_distance_m, s.T_nominal)
    path = tmp_path / "eye-in-hand.yaml"
    hf.save_result(res, path, "test")
    assert np.allclose(hf.load_result(path, "eye-in-hand"), res.X, atol=1e-6)
    with pytest.raises(ConfigError, match="not the eye-to-hand"):
        hf.load_result(path, "eye-to-hand")


def test_intrinsics_from_the_capture(sim_capture, tmp_path, capsys):
    main(["calib", "intrinsics", str(sim_capture[0]), "--write", str(tmp_path / "k.yaml"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["fx"] == pytest.approx(920, rel=0.01) and out["fy"] == pytest.approx(920, rel=0.01)
    assert out["cx"] == pytest.approx(639.5, abs=3) and out["cy"] == pytest.approx(359.5, abs=3)
    assert out["rms_px"] < 0.3


@pytest.mark.parametrize("camera", ["eye-in-hand", "eye-to-hand"])
def test_sim_one_go_against_the_true_mount(camera, tmp_path, capsys):
    main(
        [
            "calib",
            "handeye",
            "--backend",
            "sim",
            "--camera",
            camera,
            "--seed",
            "2",
            "--poses",
            "10",
            "--kinematic-error",
            "none",
            "--out",
            str(tmp_path / camera),
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "bundle-adjustment" and out["poses_used"] >= 8
    assert out["rot_err_deg"] < 0.2 and out["trans_err_mm"] < (1.5 if camera == "eye-in-hand" else 3.0)
    for name in ("tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"):
        assert name in out["methods"]
        m = out["methods"][name]
        if m["discarded"]:
            continue
        # marked from the A X = X B misfit alone; the truth says whether the mark was deserved:
        # an answer that would put a berry further off than the harvest's arrival tolerance is unfit
        fit = m["rot_err_deg"] < 1.0 and m["point_err_mm"] < POSE_TOL_M * 1000
        assert fit != bool(m["unreliable"]), (name, m)
    assert (tmp_path / camera / "handeye.png").stat().st_size > 10_000


def test_plan_poses_are_reachable_diverse_and_read_back(robot, setup, tmp_path, capsys):
    _, s = setup
    main(["calib", "handeye", "plan", "--camera", "eye-in-hand", "--poses", "12", "--out", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert len(out["poses"]) == 12 and out["warnings"] == []
    assert min(out["axis_spread_deg"]) >= 30
    q = he.read_plan(tmp_path / "plan.yaml", robot, "eye-in-hand")
    lo, hi = robot.limits
    view = s.view_model(robot)
    for qi in q:
        assert np.all(qi >= lo - 1e-9) and np.all(qi <= hi + 1e-9)
        assert view.judge(qi)[0]  # the whole board in view, near enough, not too oblique
    with pytest.raises(ConfigError, match="not eye-to-hand"):
        he.read_plan(tmp_path / "plan.yaml", robot, "eye-to-hand")


@pytest.mark.parametrize("keep", ["identical", "two"])
def test_views_that_do_not_determine_the_mount_are_one_clear_error(robot, setup, sim_capture, tmp_path, keep):
    """Six views of one pose, or of two poses in turn: a ValueError (every closed form
    discarded) or a LinAlgError (SVD did not converge) traceback before."""
    import copy
    import shutil

    import yaml

    from clasp_cli.errors import ClaspError

    _, s = setup
    folder = tmp_path / "cap"
    shutil.copytree(sim_capture[0], folder)
    doc = yaml.safe_load((folder / "poses.yaml").read_text())
    doc["poses"] = [copy.deepcopy(doc["poses"][0 if keep == "identical" else k % 2]) for k in range(6)]
    (folder / "poses.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ClaspError, match="do not determine the mount"):
        solve(read_capture(folder, robot), robot, s.sigma_q, s.working_distance_m, s.T_nominal)


def test_a_yaw_only_plan_is_refused_as_one_axis(robot, setup, sim_capture, tmp_path):
    """Views whose every turn is about the azimuth: AX = XB leaves the mount's offset along it
    free, and the solve must say so rather than return a mount it cannot know."""
    import copy
    import shutil

    import yaml

    from clasp_cli.calib.solve import turn_axes_spread_deg
    from clasp_cli.errors import ClaspError

    _, s = setup
    folder = tmp_path / "cap"
    shutil.copytree(sim_capture[0], folder)
    doc = yaml.safe_load((folder / "poses.yaml").read_text())
    poses = []
    for k in range(6):
        pose = copy.deepcopy(doc["poses"][0])
        pose["joints"][f"{robot.names[0]}_deg"] += 4.0 * k  # the azimuth alone turns
        poses.append(pose)
    doc["poses"] = poses
    (folder / "poses.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ClaspError, match="turns about one axis only"):
        solve(read_capture(folder, robot), robot, s.sigma_q, s.working_distance_m, s.T_nominal)
    # the planner's own poses turn about several axes
    plan = he.make_plan(robot, s, 8, 1)
    assert turn_axes_spread_deg(np.array([robot.fk(q) for q in plan.poses])) > 20.0


@pytest.mark.parametrize("distance_m, ambiguous", [(0.35, False), (2.5, True)])
def test_a_far_small_board_whose_two_planar_poses_fit_alike_is_left_out(distance_m, ambiguous):
    """A 12 x 9 cm grid tilted 30 deg, its corners with 0.2 px of noise: near, perspective
    tells its tilt and IPPE's first pose is the true one; 2.5 m away it is nearly an
    orthographic view, where a plane's tilt and its mirror fit alike (the planar-pose
    ambiguity), and the view is refused rather than taken either way."""
    import cv2

    from clasp_cli.calib.solve import planar_pose

    K, dist = np.array([[900.0, 0, 640], [0, 900.0, 360], [0, 0, 1]]), np.zeros(5)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(4)), -1).reshape(-1, 2) * 0.03
    obj = np.column_stack([grid - grid.mean(0), np.zeros(len(grid))])
    rvec, tvec = np.array([np.radians(30), np.radians(10), 0.0]), np.array([0.05, -0.02, distance_m])
    px, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    px = px.reshape(-1, 2) + np.random.default_rng(0).normal(0, 0.2, (len(obj), 2))
    pose, why = planar_pose(obj, px, K, dist)
    if ambiguous:
        assert pose is None and why.startswith("ambiguous board pose")
    else:
        R = cv2.Rodrigues(pose[0])[0].T @ cv2.Rodrigues(rvec)[0]
        assert np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) < 2.0
