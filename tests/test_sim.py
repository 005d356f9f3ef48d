"""The simulator: determinism, labels against camera geometry, visibility, depth noise, arm
motion within limits, the MJCF export, the ports, and the commands."""

import json

import mujoco
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from clasp_cli.cli.main import cli
from clasp_cli.devices import Arm, Camera, Clock, Gripper
from clasp_cli.errors import InputError
from clasp_cli.sim import render
from clasp_cli.sim.adapters import SimArm, SimCamera, SimClock, SimGripper
from clasp_cli.sim.field import generate_field
from clasp_cli.sim.mjcf import robot_mjcf
from clasp_cli.sim.render import CameraRenderer, cluster_visibility, project
from clasp_cli.sim.world import SimWorld
from clasp_cli.site import load_site
from conftest import assert_figure


@pytest.fixture(scope="module")
def lab():
    return load_site("lab")


def test_same_seed_same_field_and_images(robot, tifton, world, global_frame):
    a, b = generate_field(tifton, 5), generate_field(tifton, 5)
    assert json.dumps(a.ground_truth()) == json.dumps(b.ground_truth())
    assert json.dumps(generate_field(tifton, 6).ground_truth()) != json.dumps(a.ground_truth())
    again = SimCamera(SimWorld(robot, tifton, seed=5), "global")
    try:
        frame = again.grab()
    finally:
        again.close()
    assert np.array_equal(frame.rgb, global_frame.rgb)
    assert np.array_equal(frame.depth_m, global_frame.depth_m, equal_nan=True)
    assert [lab.box for lab in frame.extra["labels"]] == [lab.box for lab in global_frame.extra["labels"]]


def test_ground_truth_geometry(tifton):
    f = generate_field(tifton, 2)
    assert tifton.canopy.clusters_min <= len(f.clusters) <= tifton.canopy.clusters_max
    for c in f.clusters:
        n = len(c.berries)
        assert 5 <= n <= 25
        assert np.isclose(np.linalg.norm(c.axis), 1) and c.axis[2] < 0  # hanging down the stem
        P = np.array([f.berries[i].p for i in c.berries])
        assert np.allclose(c.centroid, P.mean(axis=0))
        assert c.length_m > 0 and c.width_m > 0
    mature = [b.detach_force_n for b in f.berries if b.mature]
    immature = [b.detach_force_n for b in f.berries if not b.mature]
    assert np.mean(mature) < np.mean(immature)  # SPEC 6: 0.66 vs 2.47 N


def test_boxes_agree_with_the_camera_model(robot, tifton, world, global_frame):
    """Mostly visible berries: the labelled box is the projected sphere (centre and diameter
    from the intrinsics and the pose), and the projected centre pixel shows that berry. Two
    fields, for enough berries at least 90% visible."""
    other = SimWorld(robot, tifton, seed=25)
    cam = SimCamera(other, "global")
    try:
        frames = [(world, global_frame), (other, cam.grab())]
    finally:
        cam.close()
    checked = centre_hits = 0
    for w, f in frames:
        intr = f.intrinsics
        for lab in f.extra["labels"]:
            if lab.visible_fraction < 0.9:
                continue
            b = w.field.berries[lab.berry]
            u, v, z = project(f.T_base_cam, intr, b.p[None])[0]
            x0, y0, x1, y1 = lab.box
            assert abs((x0 + x1 + 1) / 2 - u) < 1.5 and abs((y0 + y1 + 1) / 2 - v) < 1.5
            diameter_px = 2 * intr.fy * (b.diameter_m / 2) / z
            assert abs((x1 - x0 + 1) - diameter_px) < 2.5
            # a thin occluder (a peduncle) may still cover the centre of a 90%-visible berry
            centre_hits += f.extra["berry_map"][int(v), int(u)] == lab.berry
            checked += 1
        assert all(0.2 <= lab.visible_fraction <= 1 for lab in f.extra["labels"])
    assert checked >= 8
    assert centre_hits >= 0.8 * checked


def test_a_kept_render_context_draws_the_next_stop_as_a_new_one_would(robot, tifton):
    """A render context kept from one stop's model, its meshes uploaded again, draws another
    stop (other leaves) pixel for pixel as one made for it; a camera of another size, or a
    model with other textures, gets a context of its own."""

    def drop_kept():
        while render._kept:
            render._kept.pop().free()

    def frame(world, keep: bool):
        cam = CameraRenderer(world, "global", world.global_model, scale=0.25)
        try:
            return cam.grab(np.random.default_rng(0), with_labels=False)
        finally:
            cam.close()
            if not keep:
                drop_kept()

    drop_kept()
    first, second = SimWorld(robot, tifton, seed=9, stop=0), SimWorld(robot, tifton, seed=9, stop=3)
    frame(first, keep=True)
    kept = render._kept[0]
    reused = frame(second, keep=True)
    assert render._kept[0] is kept  # the same context served the second stop
    fresh = frame(second, keep=False)
    assert np.array_equal(reused.rgb, fresh.rgb) and not np.array_equal(reused.rgb, frame(first, keep=False).rgb)
    assert np.array_equal(reused.depth_m, fresh.depth_m, equal_nan=True)
    assert not render._kept
    other = mujoco.MjModel.from_xml_string(
        '<mujoco><asset><texture name="t" type="2d" builtin="checker" width="8" height="8"/></asset></mujoco>'
    )
    assert render.make_up(other) != kept.make_up == render.make_up(second.model) and kept.size != (64, 64)


def test_visibility_from_the_global_camera_is_near_the_surveyed_40_percent(robot, tifton):
    seen = []
    for stop in range(6):
        w = SimWorld(robot, tifton, seed=100, stop=stop)
        with CameraRenderer(w, "global", w.global_model) as cam:
            seen += list(cluster_visibility(w.field, cam.labels()).values())
    assert len(seen) >= 60
    assert 0.25 <= np.mean(seen) <= 0.55  # SPEC 7: 29 of 72 (40.3%); ~6 pp sampling error here


def test_depth_noise_follows_the_spec_figures(world):
    cam = CameraRenderer(world, "eye_in_hand", world.eye_model, scale=0.25)
    try:
        rng = np.random.default_rng(0)
        for z, rmse in ((0.30, 0.00313), (1.50, 0.02472)):  # SPEC 7
            noisy = cam.noisy_depth(np.full((200, 200), z, np.float32), rng)
            err = noisy[np.isfinite(noisy)] - z
            assert np.sqrt(np.mean(err**2)) == pytest.approx(rmse, rel=0.05)
        near = cam.noisy_depth(np.full((10, 10), 0.1, np.float32), rng)
        assert np.isnan(near).all()  # inside the D435's minimum range
    finally:
        cam.close()


def _moved_under(robot, lab, joint: str, loads) -> tuple[dict, float, float]:
    """How far the joint moves in 0.5 s under each load (times its stall torque) applied at
    it, the servo holding its setpoint; with the stall torque and the servo's stiffness."""
    k = [j.name for j in robot.model.joints].index(joint)
    stall = robot.model.actuators[k].stall_effort
    moved, w = {}, None
    for load in loads:
        w = SimWorld(robot, lab, seed=0)
        q0 = np.array([0.2, 0.6, 0.1, 0.0, -0.3, 0.0])
        w.set_configuration(q0)
        w.data.qfrc_applied[w.dof_adr[k]] = load * stall
        for _ in range(int(0.5 / w.model.opt.timestep)):
            mujoco.mj_step(w.model, w.data)
        moved[load] = abs(w.joint_positions()[k] - q0[k])
    kp = w.model.actuator_gainprm[w.arm_act[k], 0] * w.gain[k]  # per unit of the joint variable
    return moved, stall, kp


@pytest.mark.parametrize("joint", ["azimuth", "elevation"])
def test_a_stepper_joint_holds_a_load_below_its_stall_torque_and_slips_above_it(robot, lab, joint):
    """A stepper's rotor reaches its pull-out torque one full step (1.8 deg) behind its field:
    through the ~40:1 gearboxes of calib/robot.yaml's steppers, under a milliradian at the
    joint. Half the stall torque (robot.yaml's) applied at the joint moves it less than that;
    one and a half times the stall torque makes it slip well past it."""
    moved, _, _ = _moved_under(robot, lab, joint, (0.5, 1.5))
    full_step_at_joint = np.radians(1.8) / 40
    assert moved[0.5] < 0.5 * full_step_at_joint
    assert moved[1.5] > 10 * full_step_at_joint


@pytest.mark.parametrize("joint", ["extension", "wrist_pitch"])
def test_a_dynamixel_joint_pushes_no_harder_than_its_stall_torque(robot, lab, joint):
    """The Dynamixels' position servos are stiff, but the servo gives no more than its stall
    torque (calib/robot.yaml, from the e-manual; the extension's through its belt): half of it
    at the joint is held as the servo's stiffness says, one and a half times it drives the
    joint far past where that stiffness alone would stop it."""
    moved, stall, kp = _moved_under(robot, lab, joint, (0.5, 1.5))
    assert moved[0.5] < 1.5 * 0.5 * stall / kp
    assert moved[1.5] > 5 * 1.5 * stall / kp  # the extension runs into its end stop, 0.3 m on


def test_arm_reaches_targets_within_limits_and_speed(robot, lab):
    w = SimWorld(robot, lab, seed=0)
    arm, clock = SimArm(w), SimClock(w)
    lo, hi = robot.limits
    vmax = np.array([a.max_speed for a in robot.model.actuators])
    target = np.array([0.4, 1.0, 0.2, 0.3, -0.5, 0.6])
    sent = arm.command(target + np.array([0, 0, 1.0, 0, 0, 0]))  # extension asked beyond its limit
    assert sent[2] == pytest.approx(hi[2])
    target[2] = hi[2]
    qs = []
    while clock.now() < 12.0:
        clock.sleep_until(clock.now() + 0.02)
        qs.append(arm.state().q)
    qs = np.array(qs)
    assert np.all(qs >= lo - 2e-3) and np.all(qs <= hi + 2e-3)
    speed = np.abs(np.diff(qs, axis=0)) / 0.02
    assert np.all(speed.max(axis=0) <= vmax * 1.1)
    assert np.allclose(qs[-1], target, atol=2e-3)
    assert not arm.state().moving


def test_trajectory_following_and_stop(robot, lab):
    w = SimWorld(robot, lab, seed=0)
    arm, clock = SimArm(w), SimClock(w)
    path = np.array([[0, 0.3, 0.05, 0, 0, 0], [0.2, 0.5, 0.1, 0.1, -0.1, 0.1]])
    arm.follow([1.0, 6.0], path)
    clock.sleep_until(8.0)
    assert np.allclose(arm.state().q, path[-1], atol=2e-3)
    arm.command(np.zeros(6))
    clock.sleep_until(8.5)
    before = arm.state()
    arm.stop()
    clock.sleep_until(12.0)
    # a controlled stop: no farther than the setpoint's stopping distance from top speed
    # (vmax^2 / 2a) plus the servo's tracking lag, and not on to the target
    amax = np.array([a.max_accel for a in robot.model.actuators])
    vmax = np.array([a.max_speed for a in robot.model.actuators])
    assert np.all(np.abs(arm.state().q - before.q) <= vmax**2 / (2 * amax) + 0.02)
    assert arm.state().q[1] > 0.25
    with pytest.raises(InputError):
        arm.follow([0.0, 1.0], np.zeros((3, 6)))


def test_the_arm_reads_as_moving_where_its_drives_would_report_a_speed(robot, lab):
    """The host waits on what the controllers report (devices/hw/arm.py): a Dynamixel's
    Present Velocity comes in units of 0.229 rev/min at the horn (ROBOTIS e-Manual), 0.48 mm/s
    on the extension's 20 mm per radian of belt, 0.024 rad/s on a wrist joint; a stepper's
    firmware reports its pulses. A joint ringing under half a unit reads as still; the same
    speed on a stepper joint, whose pulses have stopped, is not read at all."""
    w = SimWorld(robot, lab, seed=0)
    names = [j.name for j in robot.model.joints]
    unit = 0.229 * 2 * np.pi / 60
    assert not w.moving()

    def reads_moving(joint, speed):
        k = names.index(joint)
        w.data.qvel[:] = 0.0
        w.data.qvel[w.dof_adr[k]] = speed * w.gain[k]
        return w.moving()

    assert not reads_moving("extension", 0.3 * unit * 0.02) and reads_moving("extension", 0.7 * unit * 0.02)
    assert not reads_moving("wrist_pitch", 0.3 * unit) and reads_moving("wrist_pitch", 0.7 * unit)
    assert not reads_moving("elevation", 0.05)
    w.data.qvel[:] = 0.0
    w.follow([0.0, 1.0], np.stack([w.joint_positions()] * 2))  # a stream still running
    assert w.moving()


def test_mjcf_export_matches_native_fk(robot, random_q):
    m = mujoco.MjModel.from_xml_string(robot_mjcf(robot.model))
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[m.joint(n).id] for n in robot.names]
    for q in random_q(10, seed=21):
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        T = robot.fk(q)
        assert np.allclose(d.site("tcp").xpos, T[:3, 3], atol=1e-9)
        assert np.allclose(d.site("tcp").xmat.reshape(3, 3), T[:3, :3], atol=1e-9)
    lo, hi = robot.limits
    for n, low, high in zip(robot.names, lo, hi):  # exactly: six digits put 65 deg 0.00023 deg short
        assert m.jnt_range[m.joint(n).id].tolist() == [low, high]


def test_sim_adapters_implement_the_ports(world):
    cam = SimCamera(world, "eye_in_hand", scale=0.25)
    try:
        assert isinstance(SimArm(world), Arm) and isinstance(SimGripper(world), Gripper)
        assert isinstance(SimClock(world), Clock) and isinstance(cam, Camera)
        frame = cam.grab()
        assert frame.rgb.shape == (180, 320, 3) and frame.depth_m.shape == (180, 320)
        assert frame.intrinsics.fx == pytest.approx(920 * 0.25)
    finally:
        cam.close()
    with pytest.raises(InputError):
        SimCamera(world, "zed-mini")


def test_frames_without_labels_render_no_segmentation_and_the_oracle_says_so(world):
    from clasp_cli.perception.oracle import OracleDetector

    with_labels, bare = SimCamera(world, "global", scale=0.25), SimCamera(world, "global", scale=0.25, labels=False)
    try:
        a, b = with_labels.grab(), bare.grab()
        assert "labels" in a.extra and "labels" not in b.extra and "berry_map" not in b.extra
        assert np.array_equal(a.rgb.shape, b.rgb.shape)
        with pytest.raises(InputError, match="labels"):
            OracleDetector().detect(b)
    finally:
        with_labels.close()
        bare.close()


def test_sim_field_command_json(tmp_path):
    result = CliRunner().invoke(
        cli,
        ["sim", "field", "--site", "lab", "--seed", "2", "--out", str(tmp_path / "f"), "--json"],
        catch_exceptions=False,
    )
    out = json.loads(result.stdout)
    assert out["clusters"] and 0 <= out["visible_global_fraction"] <= 1
    for key in ("id", "centroid_m", "axis", "length_m", "width_m", "n_mature", "n_immature", "visible_global"):
        assert key in out["clusters"][0]
    truth = json.loads((tmp_path / "f" / "truth.json").read_text())
    assert len(truth["berries"]) == out["berries"]
    assert_figure(tmp_path / "f" / "global.png", (640, 360))  # the cameras' previews
    assert_figure(tmp_path / "f" / "eye_in_hand.png", (320, 180))


def test_sim_dataset_is_yolo_and_atomic(tmp_path):
    out = tmp_path / "ds"
    args = [
        "sim",
        "dataset",
        "--site",
        "lab",
        "--images",
        "6",
        "--seed",
        "1",
        "--imgsz",
        "320",
        "--out",
        str(out),
        "--split",
        "0.5,0.5,0",
        "--json",
    ]
    summary = json.loads(CliRunner().invoke(cli, args, catch_exceptions=False).stdout)
    assert summary["images"] == 6
    data = yaml.safe_load((out / "data.yaml").read_text())
    assert data["names"] == {0: "immature", 1: "mature"}
    images = sorted((out / "images").rglob("*.jpg"))
    assert len(images) == 6
    boxes = 0
    for img in images:
        label = out / "labels" / img.parent.name / (img.stem + ".txt")
        for line in label.read_text().split("\n"):
            if line:
                cls, *xywh = line.split()
                assert cls in ("0", "1") and all(0 <= float(v) <= 1 for v in xywh)
                boxes += 1
    assert boxes > 0
    assert not list(tmp_path.glob(".ds.partial-*"))
    again = CliRunner().invoke(cli, args)
    assert again.exit_code != 0 and "already exists" in str(again.exception)
