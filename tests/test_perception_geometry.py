"""Cluster geometry and grasp planning (SPEC 2.2, 5.1, 5.2) on constructed cases."""

import math

import numpy as np
import pytest

from clasp_cli.devices.ports import Intrinsics
from clasp_cli.errors import InputError
from clasp_cli.perception.geometry import (
    axis_error_rad,
    backproject,
    cluster_shape,
    knn_inliers,
    project,
    stem_line,
    towards_centres,
)
from clasp_cli.perception.local_stage import RING_RADIUS_DIAMETERS, ROUND_RATIO, shape_from_views
from clasp_cli.planning.grasp import (
    APPROACH_SWINGS_DEG,
    HANGING,
    admissible,
    approach_axis,
    misalignment,
    plan_grasp,
    plan_grasp_or_hanging,
    roll_aligning,
)
from clasp_cli.robot.targets import scan_target

INTR = Intrinsics(640, 360, 460.0, 460.0, 320.0, 180.0)


def test_backprojection_round_trip_and_bad_depth():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.2, 1.5, (360, 640)).astype(np.float32)
    depth[::7, ::5] = np.nan
    pts = backproject(depth, INTR)
    assert len(pts) == np.isfinite(depth).sum()
    uv = project(pts, INTR)
    v, u = np.nonzero(np.isfinite(depth))
    assert np.allclose(uv, np.column_stack([u, v]), atol=1e-6)
    assert len(backproject(np.full((10, 10), np.nan), INTR)) == 0  # all-NaN: an empty cloud, no error
    with pytest.raises(InputError):
        cluster_shape(backproject(np.full((10, 10), np.nan), INTR))


def test_pca_axis_and_extent_with_noise_outliers_and_sign():
    rng = np.random.default_rng(1)
    axis = np.array([0.3, 0.2, -0.93])
    axis /= np.linalg.norm(axis)
    u = np.cross(axis, [1, 0, 0])
    u /= np.linalg.norm(u)
    t = rng.uniform(-0.04, 0.04, 400)  # length 80 mm
    r = rng.uniform(-0.012, 0.012, 400)  # width 24 mm along u
    pts = np.array([1.0, 0.1, 0.7]) + np.outer(t, axis) + np.outer(r, u) + rng.normal(0, 0.001, (400, 3))
    outliers = np.array([1.0, 0.1, 0.7]) + rng.normal(0, 0.3, (12, 3))
    cloud = np.vstack([pts, outliers])
    keep = knn_inliers(cloud)
    assert keep[:400].mean() > 0.97 and keep[400:].mean() < 0.2
    shape = cluster_shape(cloud[keep])
    assert math.degrees(axis_error_rad(shape.axis, axis)) < 2
    assert shape.axis[2] < 0  # sign chosen along the hanging direction
    assert shape.length_m == pytest.approx(0.08, abs=0.006) and shape.width_m == pytest.approx(0.024, abs=0.006)
    assert np.allclose(shape.centroid, [1.0, 0.1, 0.7], atol=0.004)
    assert axis_error_rad(axis, -axis) == pytest.approx(0.0, abs=1e-7)  # unoriented


def test_the_hanging_prior_leaves_elongated_clouds_and_steadies_round_ones():
    rng = np.random.default_rng(4)
    tilted = np.array([math.sin(math.radians(50)), 0.0, -math.cos(math.radians(50))])
    # a cluster six times longer than wide, tilted 50 deg: its own axis wins
    long = np.outer(rng.uniform(-0.03, 0.03, 60), tilted) + rng.normal(0, 0.003, (60, 3))
    with_prior = cluster_shape(long, hanging_prior=2.0)
    assert math.degrees(axis_error_rad(with_prior.axis, tilted)) < 6
    # a round cloud has no axis of its own: plain PCA picks noise, the prior hangs it
    errs_pca, errs_prior = [], []
    for _ in range(30):
        ball = rng.normal(0, 0.01, (12, 3))
        errs_pca.append(math.degrees(axis_error_rad(cluster_shape(ball).axis, [0, 0, 1])))
        errs_prior.append(math.degrees(axis_error_rad(cluster_shape(ball, hanging_prior=2.0).axis, [0, 0, 1])))
    assert np.median(errs_prior) < 25 < np.median(errs_pca)
    assert cluster_shape(ball, hanging_prior=2.0).axis[2] < 0  # oriented down, as without it


def _near_side_cluster(rng, tilt_deg, rings=5, per_ring=3, d=0.016, noise_m=0.001):
    """Berry centres on rings of radius 0.55 d about a stem tilted `tilt_deg` towards +y, the
    rings 0.8 d apart, and a camera 0.3 m away along -x: the centres it sees (those on the
    near half of their ring), the cluster's true centroid (of all its berries), its axis,
    and the camera."""
    axis = np.array([0.0, math.sin(math.radians(tilt_deg)), -math.cos(math.radians(tilt_deg))])
    u = np.cross(axis, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    top = np.array([0.6, 0.0, 0.4])
    centres = []
    for k in range(rings):
        a0 = rng.uniform(0, 2 * math.pi)
        for j in range(per_ring):
            a = a0 + 2 * math.pi * j / per_ring
            centres.append(top + axis * 0.8 * d * (k + 0.5) + 0.55 * d * (math.cos(a) * u + math.sin(a) * v))
    centres = np.array(centres)
    camera = top + np.array([-0.3, 0.0, -0.03])
    centroid = centres.mean(axis=0)
    radial = centres - centroid - np.outer((centres - centroid) @ axis, axis)
    seen = centres[radial @ (camera - centroid) > 0]
    seen = seen + rng.normal(0, noise_m, seen.shape)
    return seen, centroid, axis, camera


def test_the_stem_line_finds_the_axis_of_a_cluster_seen_from_one_side():
    rng = np.random.default_rng(7)
    # exact centres: the fit lands on the stem from a guess 15 deg off
    seen, centroid, axis, camera = _near_side_cluster(rng, 35, noise_m=0.0)
    guess = np.array([0.0, math.sin(math.radians(20)), -math.cos(math.radians(20))])
    fitted, on_stem = stem_line(seen, 0.55 * 0.016, guess, seen.mean(axis=0) + [0.008, 0, 0])
    assert math.degrees(axis_error_rad(fitted, axis)) < 0.5
    assert np.linalg.norm(np.cross(on_stem - centroid, axis)) < 0.0005  # on the true stem line
    # with 1 mm noise, over draws: well ahead of PCA, whose near-half cloud is hardly elongated
    errs_fit, errs_pca = [], []
    for _ in range(30):
        seen, centroid, axis, camera = _near_side_cluster(rng, rng.uniform(0, 50))
        shape = cluster_shape(seen, hanging_prior=2.0)
        fitted, _ = stem_line(seen, 0.55 * 0.016, shape.axis, shape.centroid + [0.008, 0, 0])
        errs_fit.append(math.degrees(axis_error_rad(fitted, axis)))
        errs_pca.append(math.degrees(axis_error_rad(shape.axis, axis)))
    assert np.median(errs_fit) < 5 and np.median(errs_fit) < 0.5 * np.median(errs_pca)


def test_a_one_sided_cluster_is_centred_on_its_stem_and_its_seen_extent():
    rng = np.random.default_rng(8)
    errs = []
    for _ in range(30):
        seen, centroid, axis, camera = _near_side_cluster(rng, rng.uniform(0, 50))
        box_diameter = 0.55 * 0.016 / RING_RADIUS_DIAMETERS
        shape = shape_from_views(seen, np.broadcast_to(camera, seen.shape), box_diameter)
        errs.append(np.linalg.norm(shape.centroid - centroid))
        assert shape.axis[2] < 0
    # the seen berries' mean lies 2/pi ring radii (5.6 mm) in front of the stem, and
    # off it along the stem as the rings' seen halves fall
    assert np.median(errs) < 0.0025


def test_surface_points_move_back_by_the_radius():
    p = np.array([[0.0, 0.0, 0.3], [0.1, 0.0, 0.5]])
    c = towards_centres(p, 0.007)
    assert np.allclose(np.linalg.norm(c - p, axis=1), 0.007)
    assert np.all(np.linalg.norm(c, axis=1) > np.linalg.norm(p, axis=1))


def test_scan_pose_is_140_mm_back_horizontal_and_facing():
    p = np.array([0.9, 0.4, 0.8])
    T = scan_target(p)
    radial = np.array([0.9, 0.4, 0.0]) / np.hypot(0.9, 0.4)
    assert np.linalg.norm(p - T[:3, 3]) == pytest.approx(0.14)
    assert T[2, 3] == pytest.approx(0.8)  # horizontal: same height
    assert np.allclose(T[:3, 2], radial)  # facing the region, away from the base
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3))


def test_beta_gamma_and_the_roll_that_zeroes_beta():
    R = np.eye(3)  # x_T, y_T, z_T along the base axes
    assert misalignment([0, 1, 0], R) == pytest.approx((0.0, 0.0))
    b, g = misalignment([1, 1, 0], R)  # half out of the neutral plane
    assert b == pytest.approx(math.radians(45)) and g == pytest.approx(0.0)
    b, g = misalignment([0, 1, 1], R)  # in the plane, tilted towards the approach
    assert b == pytest.approx(0.0) and g == pytest.approx(math.radians(45))
    assert misalignment([0, -1, 0], R) == pytest.approx((0.0, 0.0))  # unoriented
    s = np.array([0.2, -0.3, -0.93])
    s /= np.linalg.norm(s)
    z = approach_axis(s, [1.0, 0.2, 0.6])
    assert abs(np.dot(z, s)) < 1e-12 and np.dot(z, [1.0, 0.2, 0.0]) > 0
    Rt = roll_aligning(s, z)
    assert np.allclose(Rt.T @ Rt, np.eye(3)) and np.isclose(np.linalg.det(Rt), 1)
    assert misalignment(s, Rt) == pytest.approx((0.0, 0.0), abs=1e-9)  # z normal to s: the ideal s x y_T = 0
    z_tilted = np.array([1.0, 0.0, 0.3]) / np.linalg.norm([1.0, 0.0, 0.3])
    b, g = misalignment(s, roll_aligning(s, z_tilted))
    assert b == pytest.approx(0.0, abs=1e-9) and g > 0  # roll drives beta to 0; gamma is what z leaves


def test_admissibility_edges():
    g = c = 0.100
    assert admissible(0.08, 0.03, 0.0, 0.0, g, c).ok
    edge = math.asin((0.100 - 0.03) / 0.08)  # L sin(gamma) + W = c exactly: still admissible
    assert admissible(0.08, 0.03, 0.0, edge, g, c).ok
    late = admissible(0.08, 0.03, 0.0, edge + 0.01, g, c)
    assert not late.ok and "rolling region" in late.reasons[0]
    tilted = admissible(0.08, 0.03, math.radians(10), 0.0, g, c)
    assert not tilted.ok and any("neutral plane" in r for r in tilted.reasons)
    wide = admissible(0.05, 0.11, 0.0, 0.0, g, c)
    assert not wide.ok and any("opening" in r for r in wide.reasons)


def test_an_axis_the_wrist_cannot_follow_is_served_as_hanging(robot):
    """An estimated axis across the boom's line (y, sideways) leaves beta at about 45 deg, which
    the wrist's roll cannot zero: planned for the hanging axis instead, and said so. A servable
    axis, or a cluster out of reach, is left as planned."""
    centroid = np.array([0.9, 0.0, 0.7])
    plan, refused = plan_grasp_or_hanging(robot, centroid, np.array([0.0, 1.0, 0.0]), 0.06, 0.032, np.zeros(6), 0.08)
    assert plan.ok and refused is not None and "neutral plane" in refused
    beta, _ = misalignment(HANGING, robot.fk(plan.q_harvest)[:3, :3])
    assert beta <= math.radians(5)
    tilted = np.array([0.71, 0.0, -0.71])
    plan, refused = plan_grasp_or_hanging(robot, centroid, tilted, 0.06, 0.032, np.zeros(6), 0.08)
    assert plan.ok and refused is None and misalignment(tilted, robot.fk(plan.q_harvest)[:3, :3])[0] <= math.radians(5)
    far, refused = plan_grasp_or_hanging(
        robot, np.array([2.5, 0.0, 0.7]), np.array([0.0, 1.0, 0.0]), 0.06, 0.032, np.zeros(6), 0.08
    )
    assert not far.ok and refused is None and "out of reach" in far.reasons[0]


def test_a_blocked_approach_is_planned_anew_round_the_cluster_and_not_tried_again(robot):
    """The approach the planner took, excluded, gives another (a turn about the cluster axis),
    to the same harvest position; with every approach excluded, none is left. The arm's boom
    is the insertion, so task-mode IK pulls every turn back towards the boom's line: the
    reached approach axes differ by far less than the turns asked for."""
    centroid, s = np.array([0.9, 0.1, 0.7]), np.array([0.0, 0.0, -1.0])
    first = plan_grasp(robot, centroid, s, 0.06, 0.03, np.zeros(6), 0.08)
    assert first.ok and first.approach is not None
    second = plan_grasp(robot, centroid, s, 0.06, 0.03, np.zeros(6), 0.08, exclude=frozenset({first.approach}))
    assert second.ok and second.approach != first.approach
    T1, T2 = robot.fk(first.q_harvest), robot.fk(second.q_harvest)
    assert np.linalg.norm(T1[:3, 3] - T2[:3, 3]) <= robot.model.ik.position_m
    assert not np.allclose(first.q_harvest, second.q_harvest, atol=1e-3)  # another way in
    every = frozenset((swing, sign, "task") for swing in APPROACH_SWINGS_DEG for sign in (1.0, -1.0))
    none = plan_grasp(robot, centroid, s, 0.06, 0.03, np.zeros(6), 0.08, exclude=every)
    assert not none.ok and none.reasons == ("no approach left untried",)


def test_candidate_regions_group_by_radius():
    from clasp_cli.perception.global_stage import candidate_regions

    rng = np.random.default_rng(2)
    a = np.array([1.0, 0.0, 0.6]) + rng.normal(0, 0.01, (6, 3))
    b = np.array([1.1, 0.3, 0.9]) + rng.normal(0, 0.01, (5, 3))
    lone = np.array([[0.9, -0.4, 0.3]])
    regions = candidate_regions(np.vstack([a, b, lone]), radius_m=0.05, min_points=2)
    assert len(regions) == 2  # the lone point is no region
    centres = sorted((r.p_base for r in regions), key=lambda p: p[1])
    assert np.allclose(centres[0], a.mean(axis=0)) and np.allclose(centres[1], b.mean(axis=0))
    assert candidate_regions(np.zeros((0, 3))) == []


def test_a_berry_seen_through_leaves_is_placed_at_its_own_depth_not_the_leaves():
    from clasp_cli.devices.ports import CameraFrame
    from clasp_cli.perception.global_stage import BERRY_RADIUS_M, detection_points

    # Two 16 px berry boxes 1.2 m ahead (camera frame = base frame), each pixel with the ZED's
    # 18 mm of depth noise there: one in plain view with the next row's leaves 0.3 m behind
    # its corners; one whose central half is two thirds leaf, 0.25 m in front of it.
    rng = np.random.default_rng(4)
    depth = np.full((360, 640), 1.5, np.float32)
    plain, hidden = (100, 100, 115, 115), (300, 100, 315, 115)
    yy, xx = np.mgrid[100:116, 100:116]
    disc = (yy - 107.5) ** 2 + (xx - 107.5) ** 2 <= 8**2
    depth[100:116, 100:116][disc] = 1.2
    depth[100:116, 300:316] = 1.2
    depth[103:113, 303:310] = 0.95  # the leaf over 70 of the central half's 100 pixels
    depth += rng.normal(0, 0.018, depth.shape).astype(np.float32)
    frame = CameraFrame(0.0, np.zeros((360, 640, 3), np.uint8), depth, INTR, np.eye(4))
    pts, used = detection_points(frame, [plain, hidden])
    assert used == [0, 1]
    # each at the berry's surface moved back by its radius (along the ray: z within a few mm)
    assert np.allclose(pts[:, 2], 1.2 + BERRY_RADIUS_M, atol=0.02)
    # a box holding the leaf alone is the leaf's, wherever it is
    leaf, _ = detection_points(frame, [(303, 103, 309, 112)])
    assert abs(leaf[0, 2] - 0.95 - BERRY_RADIUS_M) < 0.03


def test_scan_planning_feasibility_reasons_and_order(robot):
    from clasp_cli.planning.scan import MOTION_WEIGHTS, STRICT_M, plan_scans

    q0 = np.array([0.0, 1.2, 0.1, 0.0, 0.0, 0.0])
    regions = [
        np.array([1.1, 0.3, 0.7]),  # reachable, the approach a few degrees from horizontal
        np.array([1.1, -0.4, 0.9]),  # too high for the wrist to level the approach (pitch stops at 20 deg)
        np.array([1.15, 0.0, 0.5]),  # exactly reachable
        np.array([-1.0, 0.0, 0.6]),  # behind the robot: the azimuth stops at -90 / 65 deg
        np.array([3.0, 0.0, 0.5]),
    ]  # far beyond the extension
    scans, rejected, tol = plan_scans(robot, regions, q0)
    assert tol == STRICT_M
    assert sorted(s.candidate for s in scans) == [0, 2]
    reasons = {r.candidate: r.reason for r in rejected}
    assert reasons[1].startswith("approach orientation not reachable")
    assert reasons[4].startswith("out of reach") and reasons[3].startswith("joint limits")
    assert all(s.approach_error_rad <= robot.model.ik.orientation_rad for s in scans)
    lo, hi = robot.limits
    for s in scans:
        assert s.position_error_m <= STRICT_M and np.all(s.q >= lo) and np.all(s.q <= hi)
    # greedy: the first visited is the nearest to where the arm is
    dist = {s.candidate: float(np.sum(MOTION_WEIGHTS * np.abs(s.q - q0))) for s in scans}
    assert scans[0].candidate == min(dist, key=dist.get)


def test_a_scannable_region_beyond_the_harvest_reach_is_not_visited(robot):
    from clasp_cli.planning.scan import plan_scans

    # 1.4 m out, 0.5 m up: the scan pose 140 mm nearer is within reach, the TCP at the region
    # itself (1.45 m from the pivot) is not (SPEC 1.1: reach up to about 1333 mm).
    far = np.array([1.4, 0.0, 0.5])
    scans, rejected, _ = plan_scans(robot, [far, np.array([1.15, 0.0, 0.5])], np.array([0.0, 1.2, 0.1, 0, 0, 0]))
    assert [s.candidate for s in scans] == [1]
    assert rejected[0].candidate == 0 and rejected[0].reason.startswith("region beyond the harvest reach")


def test_the_reach_window_boxes_the_pixels_in_reach_grown_by_the_margin():
    from clasp_cli.devices.ports import CameraFrame
    from clasp_cli.perception.global_stage import reach_window

    # a wall 1 m ahead of a camera at the base origin looking along +z (base frame = camera frame)
    frame = CameraFrame(0.0, np.zeros((360, 640, 3), np.uint8), np.full((360, 640), 1.0, np.float32), INTR, np.eye(4))
    # in reach: x between 0.1 and 0.3 m, y above -0.1 m: pixels u 366-458, v 134 on
    window = reach_window(frame, lambda p: (p[:, 0] >= 0.1) & (p[:, 0] <= 0.3) & (p[:, 1] >= -0.1), margin_m=0.02)
    grow = math.ceil(0.02 * 460)  # 20 mm at 1 m
    assert window == (366 - grow, 134 - grow, 458 + grow, 359)
    assert reach_window(frame, lambda p: np.zeros(len(p), bool)) is None
    holes = CameraFrame(0.0, frame.rgb, np.full((360, 640), np.nan, np.float32), INTR, np.eye(4))
    assert reach_window(holes, lambda p: np.ones(len(p), bool)) is None  # no depth: nothing known in reach


def test_the_oracle_keeps_the_labels_centred_in_a_window():
    from clasp_cli.devices.ports import CameraFrame
    from clasp_cli.perception.oracle import OracleDetector, OracleRates
    from clasp_cli.sim.render import BerryLabel

    labels = [BerryLabel(k, 0, True, (x, 10, x + 9, 19), 80, 1.0) for k, x in enumerate((0, 100, 200))]
    frame = CameraFrame(
        0.0,
        np.zeros((40, 300, 3), np.uint8),
        np.zeros((40, 300), np.float32),
        INTR,
        np.eye(4),
        extra={"labels": labels},
    )
    oracle = OracleDetector(OracleRates(0, 0, 0, 0))
    assert [d.berry for d in oracle.detect(frame, (90, 0, 299, 39))] == [1, 2]
    assert [d.berry for d in oracle.detect(frame)] == [0, 1, 2]


def test_a_cloud_as_long_as_it_is_wide_is_taken_to_hang_and_a_long_one_keeps_its_axis():
    """A few berries seen by several views fit rings about many lines: where the estimate is
    about as long as it is wide, its axis is noise and the cluster is taken to hang straight
    down (local_stage.ROUND_RATIO); a cluster clearly longer than wide keeps the stem's axis."""
    rng = np.random.default_rng(11)
    tilted = np.array([0.0, math.sin(math.radians(35)), -math.cos(math.radians(35))])
    # five berries on one ring about a tilted stem, seen twice with 1 mm of noise
    u, v = np.linalg.svd(tilted[None, :])[2][1:]
    ring = np.array([0.6, 0.4, 0.5]) + np.array(
        [0.55 * 0.016 * (math.cos(a) * u + math.sin(a) * v) for a in np.linspace(0, 2 * math.pi, 5, endpoint=False)]
    )
    seen = np.vstack([ring, ring]) + rng.normal(0, 0.001, (10, 3))
    camera = np.array([0.3, 0.4, 0.45])
    shape = shape_from_views(seen, np.broadcast_to(camera, seen.shape), 0.016)
    assert np.allclose(shape.axis, [0, 0, -1])
    # a long cluster, tilted the same, keeps its own axis
    seen, centroid, axis, camera = _near_side_cluster(rng, 35, noise_m=0.0005)
    shape = shape_from_views(seen, np.broadcast_to(camera, seen.shape), 0.55 * 0.016 / RING_RADIUS_DIAMETERS)
    assert shape.length_m > ROUND_RATIO * shape.width_m
    assert math.degrees(axis_error_rad(shape.axis, axis)) < 10
