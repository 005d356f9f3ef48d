"""A cluster between the fingers: it gives way to a push (it hangs from its top), and a grip
that only one finger found it in is re-centred along x_T and tried again."""

import dataclasses

import mujoco
import numpy as np
import pytest

from clasp_cli.control.gripper import GripperController
from clasp_cli.control.harvest import HarvestMachine, Phase
from clasp_cli.harvest.grip import grip_params
from clasp_cli.harvest.gripper_cycle import run_cycle
from clasp_cli.planning.grasp import grasp_target, recentring_shift
from clasp_cli.robot import load_robot
from clasp_cli.robot.model import FINGER_SIDES_X
from clasp_cli.sim.adapters import BenchClock, BenchGripper
from clasp_cli.sim.field import generate_field
from clasp_cli.sim.gripper_physics import (
    CLUSTER_SWAY_N_PER_M,
    K_F_N_PER_A,
    R_WORLD_TOOL,
    GraspContents,
    GripperBench,
    hand_aligned,
)
from clasp_cli.site import load_site


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def lab_cluster():
    field = generate_field(load_site("lab"), 2, 0)
    c = max(field.clusters, key=lambda c: c.width_m)
    return hand_aligned(c, [field.berries[i] for i in c.berries])


def shifted(contents: GraspContents, dx: float, dz: float = 0.0) -> GraspContents:
    """The same cluster `dx` along x_T and `dz` along z_T: the TCP placed that far off it."""
    d = np.array([dx, 0.0, dz])
    return GraspContents(
        contents.berries, contents.p_tool + d, contents.width_m, {k: v + d for k, v in contents.tops_tool.items()}
    )


def test_a_cluster_gives_way_to_a_push_by_its_sway_stiffness(robot, lab_cluster):
    bench = GripperBench(robot.model, 1, grasp=lab_cluster)
    bodies = [bb.body for bb in bench.berries]
    start = bench.data.xipos[bodies].mean(axis=0).copy()
    push = 0.1  # N, small: the cluster turns a few degrees, where the spring is linear
    for _ in range(1500):
        bench.data.xfrc_applied[:] = 0
        bench.data.xfrc_applied[bodies, :3] = R_WORLD_TOOL @ np.array([push / len(bodies), 0, 0])
        mujoco.mj_step(bench.model, bench.data)
    moved = R_WORLD_TOOL.T @ (bench.data.xipos[bodies].mean(axis=0) - start)
    # pushed along x_T at its centroid, the cluster moves about push / stiffness that way
    assert moved[0] == pytest.approx(push / CLUSTER_SWAY_N_PER_M, rel=0.3)
    assert all(bb.attached for bb in bench.berries)  # a push is no pull: nothing came off


def test_recentring_shift_moves_towards_the_finger_that_found_the_cluster():
    # finger 0 met it 30 mm into its 49 mm stroke, 20 mm from the middle: a 16 mm cluster wholly
    # on that side is centred at least 8 mm out (its width) and, if rigid, 10 mm (the span)
    assert recentring_shift([True, False], [0.030, 0.049], 0.100, 0.016) == pytest.approx(FINGER_SIDES_X[0] * 0.010)
    assert recentring_shift([False, True], [0.049, 0.040], 0.100, 0.030) == pytest.approx(FINGER_SIDES_X[1] * 0.015)
    assert recentring_shift([True, True], [0.03, 0.03], 0.100, 0.03) is None
    assert recentring_shift([False, False], [0.049, 0.049], 0.100, 0.03) is None


def grip(robot, contents, seed=3):
    bench = GripperBench(robot.model, seed, grasp=contents)
    ctl = GripperController(grip_params(robot, load_site("lab")))
    positions = []
    run_cycle(
        BenchGripper(bench),
        BenchClock(bench),
        ctl,
        bench.vision_count,
        20.0,
        on_tick=lambda s, cmd: positions.append(s.finger_position),
    )
    return ctl, np.median(positions[-25:], axis=0)


def test_an_off_centre_cluster_is_found_again_after_one_recentring(robot, lab_cluster):
    off = FINGER_SIDES_X[1] * (lab_cluster.width_m / 2 + 0.004)  # wholly on finger 1's side of the middle
    ctl, positions = grip(robot, shifted(lab_cluster, off))
    assert ctl.termination == "empty" and ctl.contact.tolist() == [False, True]
    shift = recentring_shift(ctl.contact, positions, robot.model.gripper.opening_m, lab_cluster.width_m)
    assert np.sign(shift) == np.sign(off) and abs(shift) < abs(off) + 0.01
    ctl, _ = grip(robot, shifted(lab_cluster, off - shift))  # the TCP moved by shift: the cluster by -shift
    assert ctl.termination in ("current", "vision")  # bilateral contact, then a harvest


def test_grasp_target_swung_about_the_axis_stays_normal_and_aligned():
    s = np.array([0.3, 0.1, -0.9])
    s /= np.linalg.norm(s)
    c = np.array([1.1, 0.2, 0.6])
    straight = grasp_target(s, c)[:3, :3]
    for swing in np.radians([-30, 10, 25]):
        R = grasp_target(s, c, swing_rad=swing)[:3, :3]
        assert abs(R[:, 2] @ s) < 1e-9  # z_T still normal to s
        assert abs(R[:, 0] @ s) < 1e-9  # beta = 0: s in the neutral plane
        assert np.degrees(np.arccos(R[:, 2] @ straight[:, 2])) == pytest.approx(abs(np.degrees(swing)))


def test_machine_recentres_then_grasps_or_retreats():
    m = HarvestMachine()
    for o in [
        "candidates",
        "scan poses",
        "next",
        "arrived",
        "cluster seen",
        "estimated",
        "planned",
        "at harvest pose",
        "off centre",
        "re-centred",
        "contact",
    ]:
        m.report(0.0, o, "why")
    assert m.state == Phase.HARVEST
    m = HarvestMachine()
    for o in [
        "candidates",
        "scan poses",
        "next",
        "arrived",
        "cluster seen",
        "estimated",
        "planned",
        "at harvest pose",
        "off centre",
        "blocked",
    ]:
        m.report(0.0, o, "why")
    assert m.state == Phase.RETREAT


def rolled_gravity(roll_deg: float) -> np.ndarray:
    """Gravity in the tool frame with the gripper rolled about z_T from upright (y_T up)."""
    r = np.radians(roll_deg)
    return 9.81 * np.array([np.sin(r), -np.cos(r), 0.0])


@pytest.mark.parametrize("roll_deg", [-25.0, 20.0])
def test_open_fingers_draw_the_current_that_holds_their_weight(robot, roll_deg):
    from clasp_cli.sim.gripper_physics import holding_current

    bench = GripperBench(robot.model, 5, gravity_world=R_WORLD_TOOL @ rolled_gravity(roll_deg), unloaded_a=np.zeros(2))
    bench.set_fingers(np.zeros(2), np.full(2, 0.030))
    bench.step(0.5)
    measured = np.mean([bench.finger_current() for _ in range(200)], axis=0)
    # the physics' actuator force and the open-finger formula the field's gripper reports agree
    assert measured == pytest.approx(holding_current(rolled_gravity(roll_deg)), abs=0.0015)
    assert np.sign(measured[0]) == -np.sign(measured[1])  # one finger is held back, the other up


def band_normals(robot, contents, **bench_options):
    """One controller cycle on `contents`: the controller and each tick's (left, right) force
    the bands pulled with (what the physics passed to traction)."""
    import clasp_cli.sim.gripper_physics as gp

    normals = []
    original = gp.traction
    gp.traction = lambda n, d, grip=1.0: (normals.append(n), original(n, d, grip))[1]
    try:
        bench = GripperBench(robot.model, 3, grasp=contents, **bench_options)
        ctl = GripperController(grip_params(robot, load_site("lab")))
        run_cycle(BenchGripper(bench), BenchClock(bench), ctl, bench.vision_count, 20.0)
    finally:
        gp.traction = original
    return ctl, np.array(normals).reshape(-1, 2)


def test_a_rolled_gripper_squeezes_with_its_setpoint_on_both_sides(robot, lab_cluster):
    """Signed currents: mu_i measured in the pose takes the fingers' weight in, so both bands
    press the cluster with K_F x offset however the wrist is rolled."""
    ctl, n = band_normals(robot, lab_cluster, gravity_world=R_WORLD_TOOL @ rolled_gravity(25.0))
    assert ctl.termination in ("current", "vision")
    assert np.median(n, axis=0) == pytest.approx(np.full(2, K_F_N_PER_A * ctl.p.current_offset_a), rel=0.12)


def test_a_cluster_astride_the_band_edges_is_pulled_by_the_servo_force_alone(robot, lab_cluster):
    """A cluster pushed deep into the jaws, its centre just inside the bands' palm-side edge:
    the berries beyond the edge press on the band box's end face (a contact along z_T), which
    the closing finger does not feel. The bands pull with the servo's force, as they do on a
    cluster that lies wholly between their faces."""
    deep = -(robot.model.gripper.finger_height_m / 2 - 0.0025)
    ctl, n = band_normals(robot, shifted(lab_cluster, 0.0, deep))
    assert ctl.termination in ("current", "vision")
    assert np.median(n, axis=0) == pytest.approx(np.full(2, K_F_N_PER_A * ctl.p.current_offset_a), rel=0.12)


def test_each_band_twists_the_berries_it_pulls_off_in_turn(robot, lab_cluster):
    """A band shares its rolling between the berries it pulls hard enough: with every berry
    loose (no detachment force) and needing R seconds of rolling, two bands free at most 2 t / R
    berries in t seconds, however many they touch."""
    bench = GripperBench(robot.model, 4, grasp=lab_cluster)
    roll_off = 0.5
    for bb in bench.berries:
        bb.berry = dataclasses.replace(bb.berry, detach_force_n=0.0)
        bb.roll_off_s = roll_off
    bench.set_fingers(np.full(2, robot.model.gripper.finger_stroke_m), bench.mu_true + 0.015)
    bench.step(0.6)
    touching = {int(geom) for side, geom, n in zip(*bench._contacts()) if n > 0}
    assert len(touching & {bb.geom for bb in bench.berries}) > 4  # more than the bound below
    bench.set_bands(bench.band_speed)
    step = 0.05
    for k in range(1, 81):
        bench.step(step)
        detached = sum(not bb.attached for bb in bench.berries)
        assert detached <= 2 * k * step / roll_off
    assert detached >= 3  # and they do come off
