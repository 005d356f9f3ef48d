"""Inverse kinematics: round trips, limits, unreachable targets, batch, the published method."""

import math

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from clasp_cli import _native
from clasp_cli.errors import InputError
from clasp_cli.robot.targets import tool_target


def pose_errors(robot, q, T):
    Tq = robot.fk(q)
    return (
        np.linalg.norm(Tq[:3, 3] - T[:3, 3]),
        np.linalg.norm(Rotation.from_matrix(T[:3, :3].T @ Tq[:3, :3]).as_rotvec()),
    )


def inside(robot, q):
    lo, hi = robot.limits
    return bool(np.all(q >= lo) and np.all(q <= hi))


def test_pose_mode_round_trips_exactly(robot, random_q):
    Q = random_q(300, seed=3)
    for q in Q:
        T = robot.fk(q)
        res = robot.ik(T)
        assert res.success, res
        pe, oe = pose_errors(robot, res.q, T)
        assert pe <= 1e-6 and oe <= math.radians(1e-3)  # 1e-3 mm, 1e-3 deg
        assert inside(robot, res.q)
        assert res.reason == "ok"


def test_pose_mode_warm_start_near_solution_takes_one_start(robot, random_q):
    q = random_q(1, seed=4)[0]
    res = robot.ik(robot.fk(q), q0=q + 1e-3)
    assert res.success and res.starts == 1


def test_task_mode_is_exact_when_the_wrist_is_straight(robot, random_q):
    # With wrist roll and pitch at 0, u(q) = z_T and th5 = 0: all four blocks can vanish.
    Q = random_q(50, seed=5)
    Q[:, 3:5] = 0
    for q in Q:
        T = robot.fk(q)
        res = robot.ik(T, mode="task")
        assert res.success
        assert res.cost < 1e-8
        assert res.position_error_m < 1e-6


def test_task_mode_trades_accuracy_for_the_travel_axis_on_general_targets(robot, random_q):
    errs = []
    for q in random_q(40, seed=6):
        res = robot.ik(robot.fk(q), mode="task")
        assert inside(robot, res.q)
        errs.append(math.degrees(res.orientation_error_rad))
    assert np.median(errs) > 1.0  # the issue measured a median 17 deg; pose mode gives 0


def _scipy_reference(robot, T):
    """SPEC 2.1's residual solved by scipy trf from the native task mode's own starts."""
    s = robot.model.ik
    lo, hi = robot.limits

    def residual(q):
        F = robot.frames(q)
        Tq = F[-1]
        u = F[s.travel_joint][:3, 2] * robot.model.joints[s.travel_joint].sign
        return np.concatenate(
            [
                (T[:3, 3] - Tq[:3, 3]) / s.position_m,
                Rotation.from_matrix(T[:3, :3].T @ Tq[:3, :3]).as_rotvec() / s.orientation_rad,
                (u - T[:3, 2]) / s.travel_axis_rad,
                [q[s.straight_wrist_joint] / s.straight_wrist_rad],
            ]
        )

    return min(
        float(
            np.sum(least_squares(residual, np.clip(q0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf").fun ** 2)
        )
        for q0 in _native.task_starts(robot.chain, T, None)
    )


def test_task_objective_no_worse_than_scipy_trf(robot, random_q):
    for q in random_q(4, seed=7):
        T = robot.fk(q)
        res = robot.ik(T, mode="task")
        best_scipy = _scipy_reference(robot, T)
        assert res.cost <= best_scipy * (1 + 1e-5) + 1e-9


def test_out_of_reach_target(robot):
    T = tool_target([3.0, 0.0, 0.5], [1, 0, 0], 0.0)
    for mode in ("pose", "task"):
        res = robot.ik(T, mode=mode)
        assert not res.success
        assert res.reason == "out of reach"
        assert inside(robot, res.q)


def test_target_behind_azimuth_limit_is_joint_limits(robot):
    # Within the radial shell, but at azimuth 180 deg (outside [-90, 65]) and too low behind
    # the robot for the elevation to lean back to it (it stops at -15 deg).
    q = np.array([0.0, 1.2, 0.2, 0, 0, 0])
    T = robot.fk(q)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    res = robot.ik(flip @ T)
    assert not res.success and res.reason == "joint limits"
    assert inside(robot, res.q)


def test_reachable_position_with_impossible_orientation(robot):
    q = np.array([0.0, 0.5, 0.2, 0, 0, 0])
    T = robot.fk(q)
    T_back = T.copy()
    T_back[:3, :3] = T[:3, :3] @ Rotation.from_euler("x", 180, degrees=True).as_matrix()  # approach reversed
    res = robot.ik(T_back)
    assert not res.success
    assert res.reason == "orientation not achievable"
    assert inside(robot, res.q)


@pytest.mark.parametrize(
    "mutate",
    [
        lambda T: T.__setitem__((0, 3), np.nan),
        lambda T: T.__setitem__((0, 0), 2.0),
        lambda T: T.__setitem__((3, 0), 1.0),
    ],
)
def test_bad_targets_are_rejected(robot, mutate):
    T = robot.fk(np.zeros(6))
    mutate(T)
    with pytest.raises(InputError):
        robot.ik(T)
    with pytest.raises(InputError):
        robot.ik_batch(np.stack([robot.fk(np.zeros(6)), T]))


def test_batch_agrees_with_single_calls_and_stays_in_limits(robot, random_q):
    Q = random_q(400, seed=8)
    T = np.array([robot.fk(q) for q in Q])
    T[::7, 0, 3] += 2.0  # some unreachable targets in between
    Qb, ok = robot.ik_batch(T, threads=2)
    assert Qb.shape == (400, 6) and ok.shape == (400,)
    lo, hi = robot.limits
    assert np.all(Qb >= lo) and np.all(Qb <= hi)
    for i in range(0, 400, 25):
        assert robot.ik(T[i]).success == ok[i]
    assert not ok[::7].any()
    reachable = np.ones(400, bool)
    reachable[::7] = False
    assert ok[reachable].all()


def test_batch_warm_starts(robot, random_q):
    Q = random_q(20, seed=9)
    T = np.array([robot.fk(q) for q in Q])
    Qb, ok = robot.ik_batch(T, q0=Q)
    assert ok.all()
    Qb, ok = robot.ik_batch(T, q0=Q[0])
    assert ok.all()
    with pytest.raises(InputError):
        robot.ik_batch(T, q0=Q[:3])


def test_closed_form_shoulder_reaches_the_point(robot, random_q):
    for q in random_q(50, seed=10):
        p = robot.fk(q)[:3, 3]
        sols = _native.solve_shoulder(robot.chain, p, q[3:])
        assert len(sols) >= 1
        # one of the branches is the configuration we started from
        assert min(np.linalg.norm(s - q[:3]) for s in sols) < 1e-9
        for s in sols:
            assert np.allclose(robot.fk(np.concatenate([s, q[3:]]))[:3, 3], p, atol=1e-9)


def test_tool_target_frame():
    T = tool_target([1, 2, 3], [0, 2, 0], math.radians(30))
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
    assert np.allclose(R[:, 2], [0, 1, 0])
    # roll 0 puts x_T horizontal; 30 deg turns it out of the horizontal by 30 deg
    assert math.degrees(math.asin(abs(R[2, 0]))) == pytest.approx(30)


def test_residual_jacobian_matches_finite_differences(robot, random_q):
    # The analytic derivative of the axis-angle block (left Jacobian inverse) and of the
    # travel-axis block, against central differences of the residual itself.
    options = robot.ik_options("task")
    targets = [robot.fk(q) for q in random_q(10, seed=12)]
    for q, T in zip(random_q(10, seed=13), targets):
        r, J = _native.task_residual(robot.chain, T, q, options)
        assert np.isclose(np.sum(r**2), robot.task_objective(T, q))
        h = 1e-6
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            fd = (
                _native.task_residual(robot.chain, T, q + dq, options)[0]
                - _native.task_residual(robot.chain, T, q - dq, options)[0]
            ) / (2 * h)
            assert np.allclose(J[:, i], fd, rtol=1e-5, atol=1e-5), (i, J[:, i], fd)


def test_bounded_parameter_jacobian_matches_finite_differences(robot, random_q):
    # Pose mode solves over x with q = centre + half * sin(x): the chain rule's cos factor,
    # checked against central differences of the residual in x.
    options = robot.ik_options("pose")
    lo, hi = robot.limits
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    for q, T in zip(random_q(10, seed=21), [robot.fk(q) for q in random_q(10, seed=22)]):
        x = np.arcsin(np.clip((q - centre) / half, -0.98, 0.98))
        r, J = _native.pose_residual_bounded(robot.chain, T, x, options)
        assert np.linalg.norm(r) > 0  # a general target: the residual is not trivially zero
        h = 1e-6
        for i in range(6):
            dx = np.zeros(6)
            dx[i] = h
            fd = (
                _native.pose_residual_bounded(robot.chain, T, x + dx, options)[0]
                - _native.pose_residual_bounded(robot.chain, T, x - dx, options)[0]
            ) / (2 * h)
            assert np.allclose(J[:, i], fd, rtol=1e-5, atol=1e-4), (i, J[:, i], fd)


@pytest.mark.parametrize("mode", ["pose", "task"])
def test_absurd_targets_fail_with_a_reason_and_finite_joints(robot, mode):
    T = np.eye(4)
    T[:3, 3] = [1e160, 0, 0]
    runs = [robot.ik(T, mode=mode) for _ in range(2)]
    for res in runs:
        assert not res.success and res.reason == "out of reach"
        assert np.all(np.isfinite(res.q)) and np.isfinite(res.position_error_m)
        lo, hi = robot.limits
        assert np.all(res.q >= lo) and np.all(res.q <= hi)
    assert np.array_equal(runs[0].q, runs[1].q)  # nothing uninitialised: the same answer twice


def test_ik_json_is_valid_json_for_an_absurd_target():
    import json

    from click.testing import CliRunner

    from clasp_cli.cli.main import cli

    def no_constants(name):
        raise AssertionError(f"{name} is not JSON")

    res = CliRunner().invoke(cli, ["ik", "1e160", "0", "0", "--approach", "1", "0", "0", "--json"])
    assert res.exit_code == 1
    out = json.loads(res.stdout, parse_constant=no_constants)
    assert out["success"] is False and out["reason"] == "out of reach" and out["cost"] is None


@pytest.mark.parametrize("call", ["task_objective", "task_residual", "task_starts", "ik"])
def test_a_3x3_array_is_refused_where_a_pose_is_expected(robot, call):
    fn = getattr(_native, call)
    args = {
        "task_objective": (np.eye(3), np.zeros(6)),
        "task_residual": (np.eye(3), np.zeros(6)),
        "task_starts": (np.eye(3), None),
        "ik": (np.eye(3), None),
    }[call]
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        fn(robot.chain, *args)
