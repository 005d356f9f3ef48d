"""The bush pushes back: canes bend as beams, clusters shed the berries a contact pulls harder
than their pedicels hold, the arm's contacts are collision events, and the drawn bush stands
where the stepped one does."""

from __future__ import annotations

from dataclasses import replace
from xml.etree import ElementTree as ET

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from clasp_cli.harvest.arm_moves import ArmMover
from clasp_cli.harvest.flow import APPROACH_STANDOFF_M, OWN_MARGIN_M
from clasp_cli.harvest.scanning import MATCH_REGION_M, clear_scan_pose
from clasp_cli.perception.canopy_map import BERRY, FREE, OCCUPIED, VOXEL_M, CanopyMap, row_box
from clasp_cli.planning.clearance import ArmBody, OwnCluster, SweptClearance, TransitClearance
from clasp_cli.planning.grasp import plan_grasp
from clasp_cli.planning.scan import plan_scans
from clasp_cli.robot.targets import SCAN_STANDOFF_M
from clasp_cli.sim.adapters import SimCamera
from clasp_cli.sim.canopy_contact import CanopyContacts
from clasp_cli.sim.canopy_physics import beam_deflection_m
from clasp_cli.sim.field import Cane, Field, generate_field
from clasp_cli.sim.mjcf import ARM_COLLISION, BUSH_COLLISION, cane_chain, canopy_bodies
from clasp_cli.sim.snapshot import scan_configuration
from clasp_cli.sim.world import SimWorld


def _scene(build, pusher_radius: float, pusher_start: np.ndarray, pusher_quat: str = "1 0 0 0"):
    """A model with what `build` adds to its world body and a kinematic capsule (a mocap
    body, as stiff as the arm under its servos) that the test moves."""
    root = ET.Element("mujoco")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep="0.002", integrator="implicitfast")
    world = ET.SubElement(root, "worldbody")
    build(world)
    pusher = ET.SubElement(
        world, "body", name="pusher", mocap="true", pos=" ".join(map(str, pusher_start)), quat=pusher_quat
    )
    ET.SubElement(pusher, "geom", type="capsule", fromto="0 0 -0.15 0 0 0.15", size=str(pusher_radius), **ARM_COLLISION)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    return model, mujoco.MjData(model)


def _move(model, data, start, end, seconds, hold_s=0.0, each_step=None):
    """The pusher from start to end at a steady speed, then held there."""
    steps = int(seconds / model.opt.timestep)
    for k in range(steps + int(hold_s / model.opt.timestep)):
        data.mocap_pos[0] = start + (end - start) * min(1.0, (k + 1) / steps)
        mujoco.mj_step(model, data)
        if each_step is not None:
            each_step()


def _push_force(model, data) -> np.ndarray:
    """The world-frame force of every contact on the pusher's geom, summed (on the pusher)."""
    total, f = np.zeros(3), np.zeros(6)
    pusher_geom = model.body("pusher").geomadr[0]
    for i in range(data.ncon):
        c = data.contact[i]
        mujoco.mj_contactForce(model, data, i, f)
        fw = c.frame.reshape(3, 3).T @ f[:3]  # on geom2, from geom1
        total += fw if c.geom2 == pusher_geom else -fw
    return total


@pytest.mark.parametrize("radius_mm", [7.0, 12.0])  # a young cane and an old one (sim/field.py's range)
def test_a_cane_pushed_at_a_point_deflects_as_the_beam_formula_says(tifton, radius_mm):
    mech = tifton.canopy.mechanics
    length, at = 1.2, 0.8  # the push 4 segments up: the chain's midpoint joints are 1.6% short there
    cane = Cane(np.zeros(3), np.array([0.0, 0.0, length]), radius_mm / 1000)
    r_push, depth = 0.03, 0.02
    start = np.array([-(cane.radius_m + r_push + 0.01), 0.0, at])
    across = "0.7071068 0.7071068 0 0"  # the capsule lying along y, across the cane
    model, data = _scene(lambda w: cane_chain(w, "cane", cane, mech, BUSH_COLLISION), r_push, start, across)
    end = start + np.array([0.01 + depth, 0.0, 0.0])
    _move(model, data, start, end, seconds=1.0, hold_s=6.0)
    force = -_push_force(model, data)  # on the cane
    # where the cane's axis is at height `at`: in the segment whose joint lies below it
    seg = length / mech.cane_segments
    i = int(at / seg - 0.5)
    body = model.body(f"cane_{i}").id
    point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ np.array([0.0, 0.0, at - (i + 0.5) * seg])
    deflection = point[0]
    assert force[0] > 0.05  # it pushed
    assert deflection == pytest.approx(beam_deflection_m(force[0], at, mech.cane_modulus_pa, cane.radius_m), rel=0.05)
    assert abs(point[1]) < 1e-3 * deflection + 1e-6  # bent in the plane it was pushed in


def _one_cluster_field(site, seed: int = 3) -> tuple[Field, object]:
    f = generate_field(site, seed)
    c = max(f.clusters, key=lambda c: len(c.berries))
    return replace(f, clusters=[c], canes=[], twigs=[], leaves=[]), c


def _sweep(site, detach_n: np.ndarray):
    """A forearm-sized capsule swept sideways through the cluster at its centroid's height:
    the berries shed, and the strongest contact force each berry felt while on the cluster
    (read apart from the monitor, contact by contact)."""
    f, c = _one_cluster_field(site)
    start = c.centroid + np.array([0.0, -0.12, 0.0])
    model, data = _scene(lambda w: canopy_bodies(w, site, f), 0.03, start)
    geoms = np.array([model.geom(f"berry{i}").id for i in c.berries])
    contacts = CanopyContacts(model, "pusher", geoms, detach_n, threshold_n=3.0)
    shed: list[int] = []
    pull = np.zeros(len(geoms))
    f6 = np.zeros(6)

    def each_step():
        for i in range(data.ncon):
            k = np.flatnonzero((geoms == data.contact[i].geom1) | (geoms == data.contact[i].geom2))
            if k.size:
                mujoco.mj_contactForce(model, data, i, f6)
                pull[k[0]] = max(pull[k[0]], np.linalg.norm(f6[:3]))
        for k in contacts.after_step(model, data):
            model.geom_contype[geoms[k]] = model.geom_conaffinity[geoms[k]] = 0
            shed.append(k)

    _move(model, data, start, start + np.array([0.0, 0.24, 0.0]), seconds=1.2, hold_s=0.3, each_step=each_step)
    return shed, pull, contacts.log


def test_a_swept_cluster_loses_the_berries_the_contact_pulls_off_and_keeps_the_others(tifton):
    f, c = _one_cluster_field(tifton)
    n = len(c.berries)
    _, pull, _ = _sweep(tifton, np.full(n, 1e3))  # nothing comes off: how hard each was pulled
    touched = np.flatnonzero(pull > 0.05)
    assert touched.size >= 4
    weak = touched[::2]
    detach = np.full(n, 3 * pull.max())  # more than any contact gave
    detach[weak] = 0.3 * pull[weak]
    shed, pull_again, log = _sweep(tifton, detach)
    assert len(shed) == len(set(shed))  # each once
    assert set(shed) == set(np.flatnonzero(pull_again > detach).tolist())  # those pulled past their force
    assert set(shed) <= set(weak.tolist())  # no berry that held more than any contact gave
    assert len(shed) >= len(weak) / 2  # the others only when the cluster swung away from the forearm
    assert log.stretches or log.touching  # the forearm's contact was recorded


def test_berries_handed_back_inside_the_jaws_stay_on_until_the_gripper_has_backed_off_them(robot, tifton):
    """The bench holds a grasp while the world's berries touch nothing; handed back with the
    world's fingers still through them (the most the two can disagree), they are not knocked
    off by that overlap, and collide with the arm again once it has backed off them."""
    from clasp_cli.sim.adapters import SimGripper

    f, c = _one_cluster_field(tifton)
    # the world numbers its berries 0..n-1: the cluster's alone, numbered anew
    berries = [replace(f.berries[k], id=j, cluster=0) for j, k in enumerate(c.berries)]
    c = replace(c, id=0, berries=list(range(len(berries))))
    f = replace(f, berries=berries, clusters=[c])
    plan = plan_grasp(robot, c.centroid, c.axis, c.length_m, c.width_m, np.zeros(6), APPROACH_STANDOFF_M)
    w = SimWorld(robot, tifton, seed=3, field=f, q0=plan.q_harvest)
    SimGripper(w).set_fingers(np.full(2, robot.model.gripper.finger_stroke_m), np.full(2, 1.0))
    held = [bb.berry.id for bb in w.gripper_bench.berries]
    w.run_until(w.time + 1.5)  # the fingers close on the bench's berries, and through the world's
    w.end_grasp()
    assert held and w.rejoining.size, "no berry overlapped the closed jaws: nothing tested"
    w.data.ctrl[w.finger_act] = 0.0
    w.command(plan.q_approach - np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0]))
    w.run_until(w.time + 3.0)
    assert not w.contacts.log.shed, "berries knocked off by the hand-back"
    assert w.rejoining.size == 0 and np.all(w.model.geom_conaffinity[w.stepped_berry_geom[held]] == 1)


def test_the_drawn_bush_stands_where_the_stepped_one_does(robot, tifton):
    w = SimWorld(robot, tifton, seed=5)
    cane = w.model.joint("cane0_2x")
    w.data.qpos[cane.qposadr[0]] = 0.2  # a cane bent over at its third joint
    ball = w.model.joint("cluster0").qposadr[0]
    w.data.qpos[ball : ball + 4] = [np.cos(0.3), np.sin(0.3), 0.0, 0.0]  # a cluster swung aside
    mujoco.mj_kinematics(w.model, w.data)
    w.pose_canopy()
    for name in ("cane0_5", "cluster0"):
        stepped, drawn = w.data.body(name).xpos, w.canopy_data.body(name).xpos
        assert np.allclose(stepped, drawn, atol=1e-12)
    moved = w.canopy_data.geom(f"berry{w.field.clusters[0].berries[-1]}").xpos
    assert not np.allclose(moved, w.field.berries[w.field.clusters[0].berries[-1]].p, atol=1e-3)


def _bare_field_ahead_of_the_tool(robot, tifton):
    """An empty field, the arm's start in it, and the point 12 cm ahead of the tool along its
    approach axis z_T, with the tool's pose there."""
    field = replace(generate_field(tifton, 2), berries=[], clusters=[], leaves=[], twigs=[], canes=[])
    q = np.array([0.0, 0.1, 0.05, 0.0, 0.0, 0.0])
    T = SimWorld(robot, tifton, seed=2, field=field, q0=q).tool_pose()
    return field, q, T[:3, 3] + 0.12 * T[:3, 2], T


def test_the_arm_driven_into_a_thick_cane_is_a_collision_event_on_the_cane(robot, tifton):
    """A cane placed across the tool's path as the extension drives out: the arm strikes it."""
    field, q, p, _ = _bare_field_ahead_of_the_tool(robot, tifton)
    cane = Cane(np.array([p[0], p[1], field.ground_z_m]), np.array([p[0], p[1], p[2] + 0.4]), 0.015)
    w = SimWorld(robot, tifton, seed=2, field=replace(field, canes=[cane]), q0=q)
    w.command(q + np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0]))
    w.run_until(w.time + 3.0)
    events = w.contacts.log.events(w.contacts.log.since(-1.0))
    assert events, "the arm went through a 30 mm cane"
    assert {e.struck for e in events} == {"cane"}
    assert max(e.peak_n for e in events) > tifton.canopy.mechanics.arm_contact_threshold_n


def test_a_watched_move_stops_on_the_extensions_load_where_it_meets_a_cane(robot, tifton):
    """The insertion driven into a thick cane lying across the jaws 12 cm ahead, watched as the
    aware planner's approach is: the extension's load (its servo's Present Load; on the
    simulator its actuator's force) passes the robot file's contact limit, the arm stops and
    the servo holds where it is, so the cane takes well under the unwatched move's push, which
    presses on at the servo's stall. In free space the same watched move runs to its end."""
    from types import SimpleNamespace

    from clasp_cli.sim.adapters import SimArm, SimClock

    field, q, p, T = _bare_field_ahead_of_the_tool(robot, tifton)
    q_to = q + np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    x = T[:3, 0]  # the cane along the closure axis, across the jaws
    canes = [Cane(p - 0.15 * x, p + 0.15 * x, 0.015)]
    ext = robot.model.actuators[2]
    assert robot.model.joints[2].name == "extension" and ext.contact_effort < ext.stall_effort

    def run(field, watch):
        w = SimWorld(robot, tifton, seed=2, field=field, q0=q)
        dev = SimpleNamespace(arm=SimArm(w), clock=SimClock(w))
        mover = ArmMover(robot, "fast")
        arrived = mover.follow(dev, mover.plan_short(q, q_to), watch=watch)
        w.run_until(w.time + 0.5)
        events = w.contacts.log.events(w.contacts.log.since(-1.0))
        return arrived, mover.contact, max((e.peak_n for e in events), default=0.0)

    watched, unwatched = run(replace(field, canes=canes), True), run(replace(field, canes=canes), False)
    assert not watched[0] and not unwatched[0]  # the cane holds both short of the goal
    assert watched[1].startswith("extension") and float(watched[1].split()[1]) > ext.contact_effort
    assert unwatched[1] is None and unwatched[2] > 0.9 * ext.stall_effort  # pressed on at the stall
    # stopped at the first reading past the limit: the push never came halfway on to the stall
    assert watched[2] < (ext.contact_effort + ext.stall_effort) / 2, (watched, unwatched)
    assert run(field, True)[:2] == (True, None)


def test_the_wrist_ends_behind_the_palm_and_leaves_the_jaws_open(robot, tifton):
    """The jaws are where the cluster goes: the last link stops at the palm's back face."""
    w = SimWorld(robot, tifton, seed=1, q0=np.array([0.2, 0.3, 0.1, 0.2, -0.3, 0.4]))
    tool = w.data.body("tool")
    R, t = tool.xmat.reshape(3, 3), tool.xpos
    g = w.data.geom("wrist_yaw_geom")
    axis = g.xmat.reshape(3, 3)[:, 2]
    half, radius = w.model.geom("wrist_yaw_geom").size[1], w.model.geom("wrist_yaw_geom").size[0]
    ends = [R.T @ (g.xpos + s * half * axis - t) for s in (-1, 1)]
    assert max(e[2] for e in ends) + radius <= -robot.model.gripper.palm_back_m + 1e-9


def _surface_points(model, data, g, rng, n=300) -> np.ndarray:
    """Points spread over a capsule's, sphere's or box's surface, in the world frame."""
    size, R, centre = model.geom_size[g], data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        p = rng.uniform(-1, 1, (n, 3)) * size
        face = rng.integers(0, 3, n)
        p[np.arange(n), face] = np.sign(p[np.arange(n), face]) * size[face]
    else:
        u = rng.normal(size=(n, 3))
        p = size[0] * u / np.linalg.norm(u, axis=1, keepdims=True)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            p[:, 2] += rng.uniform(-size[1], size[1], n)
    return centre + p @ R.T


def test_the_planners_arm_body_covers_every_link_the_simulated_arm_can_strike_the_bush_with(robot, tifton):
    """The map-checked planner sees the arm as ArmBody's samples; the simulator's arm is its
    collision geoms. At arm configurations drawn across the joint range, 95% of each geom's
    surface out in the bush (past the elevation joint: the shoulder stands on the platform,
    off the row) lies within a voxel of a sample: a link the samples leave out (the wrist,
    from its last joint to the palm, until stop 47) would sweep berries the planner cannot
    see."""
    world = SimWorld(robot, tifton, seed=1)
    model, data = world.model, world.data
    arm = model.body_rootid[model.geom_bodyid] == model.body("azimuth_link").id
    names = [model.geom(g).name for g in range(model.ngeom)]
    out_in_bush = [
        g for g in np.flatnonzero(arm & (model.geom_contype > 0)) if names[g] not in ("azimuth_geom", "elevation_geom")
    ]
    assert {"extension_beam", "wrist_yaw_geom", "palm", "band_left", "band_right"} <= {names[g] for g in out_in_bush}
    body = ArmBody(robot, tifton.eye_in_hand_camera.T, VOXEL_M)
    rng, (lo, hi) = np.random.default_rng(3), robot.limits
    arm_qpos = [model.jnt_qposadr[model.joint(j.name).id] for j in robot.model.joints]
    for q in rng.uniform(lo, hi, (20, len(lo))):
        data.qpos[arm_qpos] = q
        mujoco.mj_kinematics(model, data)
        tree = cKDTree(body.points(q))
        for g in out_in_bush:
            distance, _ = tree.query(_surface_points(model, data, g, rng))
            assert np.percentile(distance, 95) < VOXEL_M, names[g]


def test_the_aware_planner_goes_round_a_thick_cane_across_the_straight_approach(robot, tifton):
    """A cluster with a 24 mm cane standing on its straight approach line, behind the approach
    pose where the wrist and forearm pass: the map the global frame and a look build shows the
    cane, and the aware planner turns the approach so that its swept volume clears it."""
    field = generate_field(tifton, 4)
    reach = [c for c in field.clusters if scan_configuration(robot, c.centroid) is not None]
    c = reach[0]
    bare = replace(field, canes=[], leaves=[])
    length, width = c.length_m, c.width_m
    straight = plan_grasp(robot, c.centroid, c.axis, length, width, np.zeros(6), APPROACH_STANDOFF_M)
    assert straight.ok
    T = robot.fk(straight.q_harvest)
    p = T[:3, 3] - 0.18 * T[:3, 2]  # 18 cm back along the approach: the wrist and forearm's path
    cane = Cane(np.array([p[0], p[1], bare.ground_z_m]), np.array([p[0], p[1], p[2] + 0.5]), 0.012)
    w = SimWorld(robot, tifton, seed=4, field=replace(bare, canes=[cane]))
    cmap = CanopyMap(row_box(tifton.canopy))
    glob = SimCamera(w, "global", labels=False)
    eye = SimCamera(w, "eye_in_hand", scale=0.5, labels=False)
    try:
        cmap.integrate(glob.grab())
        w.set_configuration(scan_configuration(robot, c.centroid))
        cmap.integrate(eye.grab())
    finally:
        glob.close()
        eye.close()
    clearance = SweptClearance(
        robot,
        cmap.obstacles_at,
        tifton.eye_in_hand_camera.T,
        APPROACH_STANDOFF_M,
        OwnCluster(c.centroid, c.axis, length, width, OWN_MARGIN_M),
        cmap.voxel_m,
    )
    aware = plan_grasp(robot, c.centroid, c.axis, length, width, np.zeros(6), APPROACH_STANDOFF_M, clearance)
    assert aware.ok

    def in_cane(q):  # swept samples inside the true cane (its axis within its radius)
        pts = clearance.points(q)
        return int(np.sum(np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]) < cane.radius_m))

    assert in_cane(straight.q_harvest) > 0  # the straight approach would strike it
    assert in_cane(aware.q_harvest) == 0
    assert clearance.cost(aware.q_harvest) < clearance.cost(straight.q_harvest)


def test_a_neighbours_berries_in_the_jaws_way_count_and_the_served_clusters_own_do_not(robot, tifton):
    """The map's berry points: the served cluster's own (inside its estimated capsule) are what
    the gripper is meant to meet; a neighbour's, 45 mm beside it along the closure axis, is in
    the jaws' way (they open 116 mm across). The sphere the clearance used to leave out
    (max(L, W) / 2 + 30 mm about the centroid) held the neighbour too, and the planner could
    not see it."""
    centroid, s, length, width = np.array([0.9, 0.1, 0.7]), np.array([0.0, 0.0, -1.0]), 0.05, 0.03
    plan = plan_grasp(robot, centroid, s, length, width, np.zeros(6), APPROACH_STANDOFF_M)
    assert plan.ok
    x_T = robot.fk(plan.q_harvest)[:3, 0]
    own = [centroid + s * t + x_T * 0.012 * side for t in (-0.02, 0.0, 0.02) for side in (-1, 1)]
    neighbour = [centroid + 0.045 * x_T + s * t for t in (-0.015, 0.0, 0.015)]
    assert max(np.linalg.norm(p - centroid) for p in neighbour) < max(length, width) / 2 + 0.03

    def cost(berries):
        cmap = CanopyMap(row_box(tifton.canopy))  # nothing seen: every voxel unknown but the berries
        cmap.berry_points = list(berries)
        cluster = OwnCluster(centroid, s, length, width, OWN_MARGIN_M)
        clearance = SweptClearance(
            robot, cmap.obstacles_at, tifton.eye_in_hand_camera.T, APPROACH_STANDOFF_M, cluster, cmap.voxel_m
        )
        return clearance.cost(plan.q_harvest)

    assert cost(own) == cost([])
    assert cost(own + neighbour) > cost(own)


class _BlobMap:
    """A map of 2 cm voxels, free but for one occupied ball: the transit tests' known scene."""

    voxel_m = 0.02

    def __init__(self, centre, radius_m):
        self.centre, self.radius_m = np.asarray(centre, float), radius_m
        self.origin, self.n = self.centre - 0.6, 60  # a 1.2 m cube round the ball

    def index(self, points):
        ijk = np.floor((np.asarray(points, float).reshape(-1, 3) - self.origin) / self.voxel_m).astype(int)
        return ijk, np.all((ijk >= 0) & (ijk < self.n), axis=1)

    def centres(self, ijk):
        return self.origin + (np.asarray(ijk) + 0.5) * self.voxel_m

    def states_at(self, points):
        inside = np.linalg.norm(np.asarray(points) - self.centre, axis=1) <= self.radius_m
        return np.where(inside, OCCUPIED, FREE).astype(np.uint8)

    state_at = states_at
    berry_met = CanopyMap.berry_met
    obstacles_at = CanopyMap.obstacles_at
    berry_points: list = []


def _transit_over(robot, tifton, blob):
    body = ArmBody(robot, tifton.eye_in_hand_camera.T, blob.voxel_m)
    return TransitClearance(body, blob.states_at, blob.index, blob.centres, blob.berry_met)


@pytest.mark.parametrize("motion", ["fast", "staged"])
def test_a_transit_swings_retracted_past_what_the_map_shows(robot, tifton, motion):
    """A swing between two poses 25 cm out, with an occupied ball where the tool passes
    mid-swing at that extension: SPEC 5.3's move (retracted only to the nearer end) sweeps it;
    the map-checked transit swings the arm retracted far enough that the tool keeps out of
    the ball by more than the gripper's least half-size (its fingertips' reach ahead of the
    tool point), and still ends where it was sent."""
    mover = ArmMover(robot, motion)
    q_from, q_to = np.array([-0.5, 0.3, 0.25, 0.0, -0.3, 0.0]), np.array([0.4, 0.3, 0.25, 0.0, -0.3, 0.0])
    plain = mover.plan_large(q_from, q_to)
    mid = robot.fk(plain.path[np.argmin(np.abs(plain.path[:, 0] - (q_from[0] + q_to[0]) / 2))])[:3, 3]
    blob = _BlobMap(mid, 0.05)
    mover.transit = _transit_over(robot, tifton, blob)
    assert mover.transit.cost(plain.path) > 0
    chosen = mover.plan_transit(q_from, q_to)
    assert mover.transit.cost(chosen.path) == 0
    tool = robot.frame_origins(chosen.path)[:, -1]
    assert np.linalg.norm(tool - blob.centre, axis=1).min() > blob.radius_m + robot.model.gripper.finger_height_m / 2
    swinging = np.abs(chosen.path[:, 0] - (q_from[0] + q_to[0]) / 2) < 0.05
    assert chosen.path[swinging, 2].max() < q_from[2] - 0.05  # retracted deeper than SPEC 5.3's move
    np.testing.assert_allclose(chosen.path[-1], q_to, atol=1e-9)


def test_with_a_map_the_stages_blend_as_far_as_the_map_shows_clear(robot, tifton):
    """Fast motion with the map judges a transit's blends on the map, not on the corridor
    that stands in for it: from far out on one side to close in on the other, the corridor
    admits only part of an overlap (the fully blended gripper would sweep sideways). On a map
    clear of everything the transit takes the quickest move of all, the corridor's blend
    slower; with a ball where that quickest move's tool passes, a move clear of the ball."""
    mover = ArmMover(robot, "fast")
    a, b = np.array([-0.6, 0.5, 0.39, 0.0, 0.0, 0.0]), np.array([0.6, 0.5, 0.05, 0.0, 0.0, 0.0])
    cornered = mover.plan_large(a, b)  # the corridor's blend, no map
    mover.transit = _transit_over(robot, tifton, _BlobMap(np.array([5.0, 5.0, 5.0]), 0.0))
    quickest = mover.plan_transit(a, b)
    assert quickest.duration < cornered.duration - 0.3
    tool = robot.frame_origins(quickest.path)[:, -1]
    # where the quickest move's tool strays farthest from the corridor's path
    away = np.linalg.norm(tool[:, None] - robot.frame_origins(cornered.path)[None, :, -1], axis=2).min(axis=1)
    ball = _BlobMap(tool[np.argmax(away)], 0.04)
    assert away.max() > 0.1
    mover.transit = _transit_over(robot, tifton, ball)
    chosen = mover.plan_transit(a, b)
    assert mover.transit.cost(chosen.path) == 0 and mover.transit.cost(quickest.path) > 0
    np.testing.assert_allclose(chosen.path[-1], b, atol=1e-9)


def test_a_transit_by_one_detected_berry_costs_more_than_one_through_a_ball_of_leaves(robot, tifton):
    """A leaf bends aside, a brushed berry falls: the same swing through an occupied ball of
    leaves 8 cm across costs less than past one detected berry of another cluster, though
    the ball fills more of the voxels swept than the berry's neighbourhood does."""
    q_from, q_to = np.array([-0.2, 0.3, 0.25, 0.0, -0.3, 0.0]), np.array([0.2, 0.3, 0.25, 0.0, -0.3, 0.0])
    path = ArmMover(robot, "fast").plan_large(q_from, q_to).path
    mid = robot.fk(path[len(path) // 2])[:3, 3]
    leaves, berry = _BlobMap(mid, 0.04), _BlobMap(mid, 0.0)
    berry.berry_points = [mid]

    def transit(blob):
        body = ArmBody(robot, tifton.eye_in_hand_camera.T, blob.voxel_m)
        return TransitClearance(body, blob.obstacles_at, blob.index, blob.centres, blob.berry_met)

    leafy, by_berry = transit(leaves), transit(berry)
    assert by_berry.berries_met(path) == 1
    assert np.sum(leafy.swept(path) == OCCUPIED) > np.sum(by_berry.swept(path) == BERRY) > 0
    assert by_berry.cost(path) > leafy.cost(path)


def test_a_path_sweeps_newly_only_what_its_start_does_not_already_meet(robot, tifton):
    """The side looks' check: standing still in an occupied ball sweeps nothing new; moving
    through one does."""
    q = np.array([0.0, 0.3, 0.2, 0.0, -0.3, 0.0])
    tool = robot.fk(q)[:3, 3]
    here = _transit_over(robot, tifton, _BlobMap(tool, 0.05))
    assert here.cost(q[None]) > 0 and here.newly_occupied(np.stack([q, q])) == 0
    q_far = q.copy()
    q_far[0] += 0.6
    path = ArmMover(robot, "fast").plan_large(q_far, q).path  # ends in the ball, starts clear of it
    assert here.newly_occupied(path) > 0


def test_a_scan_pose_whose_move_would_brush_a_neighbours_berries_is_turned_clear_of_them(robot, tifton):
    """A neighbouring cluster's detected berries where a finger would stand at a region's
    scan pose: the move there brushes them, and the pose taken instead (20 deg off the scan
    approach) brushes none, still 140 mm from the region and facing it. With nothing in the
    way the planned pose is kept."""
    region = np.array([1.15, 0.0, 0.5])
    q_from = np.array([0.0, 1.2, 0.1, 0.0, 0.0, 0.0])
    (scan,), _, _ = plan_scans(robot, [region], q_from)
    blob = _BlobMap(region, 0.0)
    mover = ArmMover(robot, "fast")
    mover.transit = _transit_over(robot, tifton, blob)
    own = lambda p: np.linalg.norm(p - region, axis=1) <= MATCH_REGION_M  # noqa: E731

    def berries_met(q):
        return mover.transit.berries_met(mover.plan_transit(q_from, q).path, own)

    assert clear_scan_pose(robot, region, scan.q, berries_met) == (pytest.approx(scan.q), (0.0, 0.0), 0)
    T_scan = robot.fk(scan.q)
    finger = T_scan[:3, 3] + 0.06 * T_scan[:3, 0]  # a finger's outer face at the planned pose
    blob.berry_points = [finger + d * T_scan[:3, 1] for d in (-0.02, 0.0, 0.02)]
    assert berries_met(scan.q) == 3
    q, offset, met = clear_scan_pose(robot, region, scan.q, berries_met)
    assert met == 0 and offset != (0.0, 0.0) and berries_met(q) == 0
    T = robot.fk(q)
    to_region = region - T[:3, 3]
    assert np.linalg.norm(to_region) == pytest.approx(SCAN_STANDOFF_M, abs=0.015)
    assert np.degrees(np.arccos(T[:3, 2] @ to_region / np.linalg.norm(to_region))) < 10


def test_the_move_on_from_an_approach_pose_goes_back_out_by_the_scan_pose_where_that_brushes_fewer(robot, tifton):
    """Fast motion's retreat leaves the arm at the served cluster's approach pose. Where the
    move from there to the stow (or the next scan pose) brushes a detected berry that the way
    back out by the cluster's scan pose does not, the arm goes by the scan pose; with nothing
    in the way, or not at an approach pose, it goes straight on."""
    from types import SimpleNamespace

    from clasp_cli.devices.ports import JointState
    from clasp_cli.harvest.flow import HarvestFlow, HarvestSettings

    region = np.array([1.15, 0.0, 0.5])
    (scan,), _, _ = plan_scans(robot, [region], np.array([0.0, 1.2, 0.1, 0.0, 0.0, 0.0]))
    q_approach = scan.q + [0.0, 0.0, 0.12, 0.0, 0.0, 0.0]  # 120 mm further in along the boom
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(motion="fast"), [])
    blob = _BlobMap(region, 0.0)
    flow.mover.transit = transit = _transit_over(robot, tifton, blob)
    at_approach = SimpleNamespace(state=lambda: JointState(0.0, q_approach, np.zeros(6), moving=False))
    flow.dev = SimpleNamespace(arm=at_approach)
    stow = robot.stowed

    def met(q_from, q_to):
        return transit.berries_met(flow.mover.plan_transit(q_from, q_to).path)

    flow.came_by = scan.q
    moves, said = flow._way_out(stow)
    assert [q for _, q in moves] == [pytest.approx(stow)] and said == ""
    # a detected berry where the tool passes on the straight way to the stow, but not on the
    # way by the scan pose: the scene
    for q in flow.mover.plan_transit(q_approach, stow).path[::5]:
        blob.berry_points = [robot.fk(q)[:3, 3]]
        if met(q_approach, stow) and not met(q_approach, scan.q) + met(scan.q, stow):
            break
    else:
        pytest.fail("no point on the straight way that the way by the scan pose keeps clear of")
    flow.came_by = scan.q
    moves, said = flow._way_out(stow)
    assert [q for _, q in moves] == [pytest.approx(scan.q), pytest.approx(stow)]
    assert said == "out by the last cluster's scan pose: brushing 0 detected berries, not 1"
    assert flow.came_by is None  # once: the next move starts at the stow
    assert [q for _, q in flow._way_out(stow)[0]] == [pytest.approx(stow)]


def test_the_wrist_search_looks_from_the_poses_that_brush_nothing_first(robot):
    """SPEC 5.1's wrist search with nothing in view: it looks from every pose the arm can
    take, those whose move is not clear last, each group in SPEC 5.1's order."""
    from clasp_cli.devices.ports import CameraFrame, Intrinsics
    from clasp_cli.harvest.scanning import WRIST_SEARCH_DEG, wrist_search
    from clasp_cli.robot.targets import natural_roll, scan_target

    region = np.array([1.15, 0.0, 0.5])
    (scan,), _, _ = plan_scans(robot, [region], np.array([0.0, 1.2, 0.1, 0.0, 0.0, 0.0]))
    poses = []
    for pitch, yaw in WRIST_SEARCH_DEG:
        target = scan_target(region, roll_rad=natural_roll(robot), yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        res = robot.ik(target, q0=scan.q, mode="pose")
        if res.position_error_m <= 0.015:
            poses.append(np.array(res.q))
    assert len(poses) >= 4
    brushing = poses[:2]  # say the first two brush a neighbour
    frame = CameraFrame(
        0.0,
        np.zeros((48, 64, 3), np.uint8),
        np.ones((48, 64), np.float32),
        Intrinsics(64, 48, 50, 50, 32, 24),
        np.eye(4),
    )

    class Blind:
        def grab(self):
            return frame

        def detect(self, frame, window=None):
            return []

    moved = []
    found = wrist_search(
        robot,
        moved.append,
        lambda: scan.q,
        Blind(),
        Blind(),
        region,
        clear=lambda q: not any(np.allclose(q, b) for b in brushing),
    )
    assert found == (None, None)
    assert len(moved) == len(poses)
    expected = poses[2:] + brushing
    assert all(np.allclose(m, e) for m, e in zip(moved, expected))


def test_the_first_wrist_search_look_is_along_the_global_cameras_line_of_sight(robot, tifton):
    """The leaves the global camera saw the region's berries past are not on its line of
    sight: at the offset sight_offset_deg gives, the eye-in-hand camera looks along that line,
    at the region. A line the wrist cannot look along within 40 deg gives none."""
    from clasp_cli.harvest.scanning import sight_offset_deg
    from clasp_cli.robot.targets import natural_roll, scan_target

    T_tool_cam = tifton.eye_in_hand_camera.T
    zed = tifton.global_camera.T[:3, 3]
    for region in (np.array([1.0, 0.0, 0.6]), np.array([1.1, 0.4, 0.3])):
        pitch, yaw = sight_offset_deg(robot, region, zed, T_tool_cam)
        T_cam = scan_target(region, roll_rad=natural_roll(robot), yaw_rad=np.radians(yaw), pitch_rad=np.radians(pitch))
        T_cam = T_cam @ T_tool_cam
        sight = (region - zed) / np.linalg.norm(region - zed)
        assert np.degrees(np.arccos(min(1.0, T_cam[:3, 2] @ sight))) < 2.0
        to_region = region - T_cam[:3, 3]
        miss = np.linalg.norm(to_region - (to_region @ T_cam[:3, 2]) * T_cam[:3, 2])
        assert miss < 0.01  # the axis passes the region: it is where it meets z_T, the scan's standoff ahead
    assert sight_offset_deg(robot, np.array([1.0, 0.0, 0.6]), np.array([1.0, 0.0, 2.0]), T_tool_cam) is None
