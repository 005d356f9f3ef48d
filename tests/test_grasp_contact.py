"""A cluster between the fingers: it gives way to a push (it hangs from its top), and a grip
that only one finger found it in is re-centred along x_T and tried again."""

import dataclasses

import mujoco
import numpy as np
import pytest

from clasp_cli import _bands
from clasp_cli.control.gripper import GripperController
from clasp_cli.control.harvest import HarvestMachine, Phase
from clasp_cli.harvest.grip import grip_params
from clasp_cli.harvest.gripper_cycle import run_cycle
from clasp_cli.planning.grasp import grasp_target, recentring_shift
from clasp_cli.robot import load_robot
from clasp_cli.robot.model import FINGER_SIDES_X
from clasp_cli.sim.adapters import BenchClock, BenchGripper
from clasp_cli.sim.canopy_physics import CLUSTER_SWAY_N_PER_M
from clasp_cli.sim.field import generate_field
from clasp_cli.sim.gripper_physics import (
    K_F_N_PER_A,
    R_WORLD_TOOL,
    TIMESTEP,
    GraspContents,
    GripperBench,
    f_sat,
    hand_aligned,
    mu_eff,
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
    assert bench.attached.all()  # a push is no pull: nothing came off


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


def band_contacts(bench):
    """(band side, other geom, normal force) of the band contacts, read with MuJoCo's own
    mj_contactForce (not the bands' sum of pyramid edges), the share along x_T kept."""
    out = []
    for i in range(bench.data.ncon):
        c = bench.data.contact[i]
        for end in (0, 1):
            for side in (0, 1):
                if c.geom[end] == bench.band_geom[side] and c.efc_address >= 0:
                    f = np.zeros(6)
                    mujoco.mj_contactForce(bench.model, bench.data, i, f)
                    out.append((side, int(c.geom[1 - end]), f[0] * abs(c.frame[:3] @ R_WORLD_TOOL[:, 0])))
    return out


def band_normals(robot, contents, **bench_options):
    """One controller cycle on `contents`: the controller and, each tick the bands rolled,
    the (left, right) force pressing on their faces (band_contacts below)."""
    bench = GripperBench(robot.model, 3, grasp=contents, **bench_options)
    ctl = GripperController(grip_params(robot, load_site("lab")))
    normals = []

    def on_tick(_state, _command):
        if bench.bands_on:
            face = np.zeros(2)
            for side, _, n in band_contacts(bench):
                face[side] += max(n, 0.0)
            normals.append(face)

    run_cycle(BenchGripper(bench), BenchClock(bench), ctl, bench.vision_count, 20.0, on_tick=on_tick)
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
    loose (no detachment force), the two bands give at most 2 t seconds of rolling in t, so
    the berries freed by then needed no more than that between them, however many they touch."""
    loose = dataclasses.replace(
        lab_cluster, berries=[dataclasses.replace(b, detach_force_n=0.0) for b in lab_cluster.berries]
    )
    bench = GripperBench(robot.model, 4, grasp=loose)
    need = np.array([bb.roll_off_s for bb in bench.berries])
    bench.set_fingers(np.full(2, robot.model.gripper.finger_stroke_m), bench.mu_true + 0.015)
    bench.step(0.6)
    touching = {geom for _, geom, n in band_contacts(bench) if n > 0}
    assert len(touching & {bb.geom for bb in bench.berries}) > 4  # more than one band frees at once
    bench.set_bands(bench.band_speed)
    step = 0.05
    for k in range(1, 81):
        bench.step(step)
        freed = ~bench.attached
        assert need[freed].sum() <= 2 * k * step + 1e-9
    assert freed.sum() >= 3  # and they do come off


def test_the_bands_pull_the_sphere_by_the_traction_law_of_their_face_forces(robot):
    """Each band's pull is min(mu_eff(d) grip N, F_sat(d)) of the force N pressing on its face,
    as the contacts' forces are read by mj_contactForce before the step."""
    d = 0.023
    bench = GripperBench(robot.model, 5, sphere_d_m=d)
    bench.set_fingers(np.full(2, robot.model.gripper.finger_stroke_m), bench.mu_true + 0.02)
    bench.step(0.8)
    bench.set_bands(bench.band_speed)
    pulls = []
    for _ in range(40):
        bench.step(0.01)
        face = np.zeros(2)
        for side, geom, n in band_contacts(bench):
            if n > 0 and geom == bench.sphere_geom:
                face[side] += n
        expected = sum(min(mu_eff(d) * bench.grip * face[side], f_sat(d)) for side in (0, 1))
        _, pull = bench.bands.step(1, TIMESTEP)
        pulls.append((expected, pull[0]))
    expected, got = np.array(pulls).T
    assert expected.min() > 0.5  # the sphere is squeezed and pulled
    assert got == pytest.approx(expected, rel=1e-6)  # the edge sum is the contact's normal force
    _, pull = bench.bands.step(10, 0.0)
    assert not pull.any()  # bands that stand pull nothing


@pytest.mark.parametrize(
    "change, message",
    [
        ({"band_geom": (0, 10_000)}, "band or the sphere"),
        ({"sphere_geom": -2}, "band or the sphere"),
        ({"geom": [10_000]}, "not in the bench model"),
        ({"weld": [10_000]}, "not in the bench model"),
        ({"roll_off_s": [0.5, 0.5]}, "every berry"),
    ],
)
def test_the_bands_refuse_what_is_not_in_the_bench_model(robot, lab_cluster, change, message):
    bench = GripperBench(robot.model, 1, grasp=lab_cluster)
    berry = bench.berries[0]
    given = dict(
        band_geom=tuple(bench.band_geom),
        sphere_geom=-1,
        geom=[berry.geom],
        body=[berry.body],
        weld=[berry.weld],
        detach_force_n=[1.0],
        roll_off_s=[0.5],
        closing_axis=R_WORLD_TOOL[:, 0],
        down_band=-R_WORLD_TOOL[:, 1],
        mu=0.9,
        saturation_n=2.3,
    )
    with pytest.raises(ValueError, match=message):
        _bands.Bands(bench.model, bench.data, **{**given, **change})
    with pytest.raises(ValueError, match=">= 0"):
        bench.bands.step(-1, 0.0)


def test_a_small_cluster_centred_in_the_jaws_is_harvested(robot):
    """Tifton's six-berry cluster of seed 1 (30 mm wide), hand-aligned: the bands give around it,
    and the fingers reach full closure pressing it under the contact margin. Counted as held
    there, it is harvested; counted as nothing between the fingers, the grip ended empty."""
    from clasp_cli.backends import BackendOptions, GripperLoad, open_backend
    from clasp_cli.harvest.gripper_test import gripper_test

    site = load_site("tifton")
    rigs = open_backend("sim", robot, site, BackendOptions(seed=1))
    res = gripper_test(robot, site, rigs, GripperLoad(1, cluster=14), sweep=site.sweep).summary
    assert res["termination"] in ("vision", "current", "stalled")
    assert res["mature_detached"] >= 1
