"""Fast arm motion (`--motion fast`): Ruckig's jerk-limited moves inside every limit, stages
blended only inside the corridor, the controllers' profile law predicting what the arm does,
and the order of least travel."""

import itertools

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

from clasp_cli.errors import InputError
from clasp_cli.planning.cluster_order import EXACT_MAX, order_time, travel_order
from clasp_cli.planning.fast_motion import (
    CLEARANCE_M,
    TRANSFER,
    JointProfile,
    Limits,
    fast_move,
    jerk_limited,
    staged_profiles,
)
from clasp_cli.planning.motion import trapezoid_time
from clasp_cli.robot.actuator_profile import ProfileFollower, predicted_execution

H = 1e-3  # s: the dense sampling the limits are checked at


@pytest.fixture(scope="module")
def limits(robot):
    return Limits.of(robot.model)


def random_moves(robot, n, seed=0):
    lo, hi = robot.limits
    rng = np.random.default_rng(seed)
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(n)]


def assert_within_limits(positions, limits, lo, hi):
    """A k-th finite difference over step h is the k-th derivative averaged over a B-spline
    kernel, so it can never exceed that derivative's bound: sampled densely, each must lie
    within the speed, acceleration and jerk limits (with float rounding's slack)."""
    assert np.all(positions >= lo - 1e-9) and np.all(positions <= hi + 1e-9)
    for k, bound in ((1, limits.v), (2, limits.a), (3, limits.j)):
        d = np.abs(np.diff(positions, n=k, axis=0)) / H**k
        assert np.all(d.max(axis=0) <= bound * (1 + 1e-6) + 1e-6), (k, d.max(axis=0), bound)


def test_every_sample_of_a_fast_move_is_inside_the_joint_speed_acceleration_and_jerk_limits(robot, limits):
    lo, hi = robot.limits
    overlaps = set()
    for a, b in random_moves(robot, 12):
        move = fast_move(robot, a, b, limits)
        overlaps.add(move.overlap)
        t = np.arange(0.0, move.profiles.duration + H, H)
        assert_within_limits(move.profiles.positions(t), limits, lo, hi)
        assert np.allclose(move.trajectory.path[0], a) and np.allclose(move.trajectory.path[-1], b)
        short = JointProfile(a, b, tuple(range(6)), limits)
        assert_within_limits(short.positions(np.arange(0.0, short.duration + H, H)), limits, lo, hi)
    assert len(overlaps) > 1  # the draw met both blended and staged moves


def test_the_sampled_profile_is_ruckigs_own_trajectory(robot, limits):
    """The phases evaluated in NumPy agree with the library's at_time at every sample."""
    a, b = random_moves(robot, 1, seed=3)[0]
    profile = JointProfile(a, b, tuple(range(6)), limits)
    inp = InputParameter(6)
    inp.current_position, inp.target_position = list(a), list(b)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(limits.v), list(limits.a), list(limits.j)
    reference = Trajectory(6)
    Ruckig(6).calculate(inp, reference)
    t = np.linspace(0.0, reference.duration, 97)
    expected = np.array([reference.at_time(x)[0] for x in t])
    assert np.abs(profile.positions(t) - expected).max() < 1e-9


def test_a_synchronised_move_takes_the_slowest_joints_time_and_tends_to_the_trapezoid_without_a_jerk_limit(
    robot, limits
):
    """Time-optimal: with the jerk unbounded, Ruckig's move lasts exactly the slowest joint's
    rest-to-rest trapezoid (the textbook formula); with the jerk bounded it lasts longer."""
    a, b = random_moves(robot, 1, seed=5)[0]
    trapezoid = max(trapezoid_time(d, v, acc) for d, v, acc in zip(b - a, limits.v, limits.a))
    free = Limits(limits.v, limits.a, limits.j * 1e6)
    assert jerk_limited(a, b, free, *robot.limits).duration == pytest.approx(trapezoid, rel=1e-3)
    assert jerk_limited(a, b, limits, *robot.limits).duration > trapezoid


@pytest.mark.parametrize("blend", [True, False])
def test_a_swing_retracted_deeper_than_either_end_goes_in_and_out_within_the_limits(robot, limits, blend):
    """The collision-aware transit's swing at the extension fully in (harvest/arm_moves.py):
    the extension retracts and extends again in one move, every sample within the limits
    (no jump to the retracted value), and the shoulder swings only while it is fully in."""
    lo, hi = robot.limits
    for a, b in random_moves(robot, 6, seed=3):
        a[2], b[2] = 0.2, 0.3
        move = fast_move(robot, a, b, limits, retract=lo[2], blend=blend)
        t = np.arange(0.0, move.profiles.duration + H, H)
        q = move.profiles.positions(t)
        assert_within_limits(q, limits, lo, hi)
        assert np.allclose(move.trajectory.path[0], a) and np.allclose(move.trajectory.path[-1], b)
        if not blend:
            j = list(TRANSFER)
            left, arrived = np.abs(q[:, j] - a[j]).max(axis=1) > 1e-9, np.abs(q[:, j] - b[j]).max(axis=1) < 1e-9
            swinging = left & ~arrived
            assert swinging.any() and np.all(np.abs(q[swinging, 2] - lo[2]) < 1e-9)


def test_a_wrist_nudge_between_a_retraction_and_its_extension_is_planned(robot, limits):
    """The transit planner asks for a retraction on every large move, the wrist search's too:
    a transfer stage far shorter than the corridor's sampling (a milliradian of wrist) is
    still planned, within the limits, and ends where it was sent."""
    lo, hi = robot.limits
    a = np.array([0.1, 0.8, 0.3, 0.0, -0.2, 0.0])
    b = a + [0.0, 0.0, 0.0, 0.0, 0.001, 0.0]
    move = fast_move(robot, a, b, limits, retract=lo[2])
    q = move.profiles.positions(np.arange(0.0, move.profiles.duration + H, H))
    assert_within_limits(q, limits, lo, hi)
    assert np.allclose(move.trajectory.path[-1], b) and q[:, 2].min() < a[2] - 0.2


def test_stages_keep_spec_5_3s_order_when_they_run_in_turn(robot, limits):
    """Overlap 0: the shoulder and wrist move only while the extension is retracted, and the
    extension extends only after they have arrived."""
    lo, hi = robot.limits
    a, b = np.array([0.0, 0.3, 0.3, 0.0, 0.0, 0.0]), np.array([0.5, 0.6, 0.2, 0.2, -0.3, 0.1])
    staged = staged_profiles(a, b, limits)
    t = np.arange(0.0, staged.duration + H, H)
    q = staged.positions(t)
    swinging = np.any(np.abs(q[:, list(TRANSFER)] - a[list(TRANSFER)]) > 1e-9, axis=1)
    assert np.all(q[swinging, 2] <= b[2] + 1e-9)
    assert_within_limits(q, limits, lo, hi)


def tool_points(robot, path):
    return robot.frame_origins(path)[:, 6]


def test_a_swing_from_full_extension_is_not_blended_into_a_sideways_sweep(robot, limits):
    """From far out on one side to close in on the other: overlapping the stages fully would
    swing the still-extended gripper sideways through the canopy. The blend taken stays within
    the corridor (near the staged path's sweep, or no farther out than its retracted swing),
    which the full overlap leaves by far."""
    a = np.array([-0.6, 0.5, 0.39, 0.0, 0.0, 0.0])
    b = np.array([0.6, 0.5, 0.05, 0.0, 0.0, 0.0])
    move = fast_move(robot, a, b, limits)
    staged = staged_profiles(a, b, limits)
    staged_tool = tool_points(robot, staged.positions(np.arange(0.0, staged.duration, 0.01)))
    mid_swing = np.array([staged.starts[1] + 0.5 * staged.stages[1].duration])
    swing_radius = np.linalg.norm(tool_points(robot, staged.positions(mid_swing))[0, :2])

    def strays(points):
        """How far the points beyond the retracted swing's radius lie from the staged sweep."""
        out = np.linalg.norm(points[:, :2], axis=1) > swing_radius + 1e-3
        if not out.any():
            return 0.0
        return np.linalg.norm(points[out][:, None] - staged_tool[None], axis=2).min(axis=1).max()

    full = staged.overlapped(1.0)
    assert strays(tool_points(robot, full.positions(np.arange(0.0, full.duration, 0.01)))) > 0.15
    assert 0.0 < move.overlap < 1.0 and move.trajectory.duration < staged.duration
    assert strays(tool_points(robot, move.trajectory.path)) <= CLEARANCE_M + 0.01


def test_a_short_reposition_is_blended_and_faster_than_its_stages_in_turn(robot, limits):
    a = np.array([0.1, 0.4, 0.10, 0.0, 0.0, 0.0])
    b = np.array([0.15, 0.45, 0.05, 0.1, -0.1, 0.05])
    move = fast_move(robot, a, b, limits)
    assert move.overlap > 0
    assert move.trajectory.duration < staged_profiles(a, b, limits).duration - 0.2


def test_moves_outside_the_limits_or_not_finite_are_refused(robot, limits):
    lo, hi = robot.limits
    with pytest.raises(InputError, match="outside the joint limits"):
        fast_move(robot, np.zeros(6), hi + 0.1, limits)
    with pytest.raises(InputError, match="6 finite"):
        fast_move(robot, np.full(6, np.nan), np.zeros(6), limits)
    with pytest.raises(InputError, match="no trajectory"):
        jerk_limited(np.zeros(6), np.full(6, np.inf), limits, *robot.limits)


def test_the_profile_law_trails_a_cruising_setpoint_by_v2_over_2a(limits):
    """A setpoint moving at a joint's top speed is followed at v^2 / 2a behind it, the
    stop-distance law's signature (the firmware's and the Dynamixels' profile), and the
    follower comes to rest on the last setpoint without overshoot."""
    v, a = limits.v, limits.a
    f = ProfileFollower(np.zeros(6), v, a, np.full(6, -100.0), np.full(6, 100.0))
    dt = 0.001
    for k in range(1, 20001):
        f.set_target(v * k * dt)
        f.tick(dt)
    lag = v * 20.0 - f.q
    assert np.allclose(lag, v**2 / (2 * a), rtol=0.02)
    goal = v * 20.0
    peak = f.q.copy()
    for _ in range(20000):
        f.set_target(goal)
        f.tick(dt)
        peak = np.maximum(peak, f.q)
    assert np.allclose(f.q, goal) and not f.moving and np.all(peak <= goal + 1e-12)


def test_led_setpoints_make_the_simulated_arm_execute_the_plan(robot, limits):
    """Streamed a fast move's led setpoints, the simulator's arm (its joints' servos in
    MuJoCo on the profile law) is where the plan says within 10 mrad or mm at every tick, and
    near where the planner predicted; streamed the plan itself, it would trail by up to v^2 / 2a
    (the law's own prediction, which the led stream removes)."""
    from clasp_cli.sim.adapters import SimArm, SimClock
    from clasp_cli.sim.world import SimWorld
    from clasp_cli.site import load_site

    world = SimWorld(robot, load_site("lab"), seed=0)
    arm, clock = SimArm(world), SimClock(world)
    lo, hi = robot.limits
    move = fast_move(robot, arm.state().q.clip(lo, hi), np.array([0.4, 0.6, 0.15, 0.2, -0.4, 0.3]), limits)
    tr = move.trajectory
    times, predicted = predicted_execution(tr.times, tr.streamed, limits.v, limits.a, lo, hi)
    _, unled = predicted_execution(tr.times, tr.path, limits.v, limits.a, lo, hi)
    t0 = clock.now()
    arm.follow(tr.times, tr.streamed)
    executed = []
    for t in times[1:]:
        clock.sleep_until(t0 + t)
        executed.append(arm.state().q)
    executed = np.array(executed)
    plan = np.column_stack([np.interp(times[1:], tr.times, tr.path[:, k]) for k in range(6)])
    assert np.abs(executed - plan).max() < 0.01
    assert np.abs(executed - predicted[1:]).max() < 0.015  # the MuJoCo servos' own lag on the law's
    assert times[-1] <= tr.duration + 0.05  # arrived with the plan, not v^2 / 2a late
    trail = np.abs(unled[1 : len(plan) + 1] - plan[: len(unled) - 1]).max(axis=0)
    assert trail[1] > 0.05 and np.all(trail <= limits.v**2 / (2 * limits.a) + 1e-3)


def brute_force_order(from_start, between):
    n = len(from_start)
    return min(itertools.permutations(range(n)), key=lambda p: order_time(list(p), from_start, between))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7])
def test_the_order_of_least_travel_is_the_brute_forces(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        from_start, between = rng.uniform(0.5, 5, n), rng.uniform(0.5, 5, (n, n))  # asymmetric, like moves
        order = travel_order(from_start, between)
        assert sorted(order) == list(range(n))
        best = brute_force_order(from_start, between)
        assert order_time(order, from_start, between) == pytest.approx(order_time(list(best), from_start, between))


def test_beyond_the_exact_size_every_pose_is_still_visited_once():
    n = EXACT_MAX + 3
    rng = np.random.default_rng(0)
    order = travel_order(rng.uniform(1, 2, n), rng.uniform(1, 2, (n, n)))
    assert sorted(order) == list(range(n))
