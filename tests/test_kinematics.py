"""Forward kinematics, Jacobian and travel axis against SPEC 1.1, typed in independently."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import SPEC_LIMITS_DEG_MM, si_to_deg_mm, spec_frames


def test_robot_file_limits_are_spec_limits(robot):
    lo, hi = robot.limits
    got = [(a, b) for a, b in zip(si_to_deg_mm(lo), si_to_deg_mm(hi))]
    assert np.allclose(got, SPEC_LIMITS_DEG_MM)


def test_tcp_at_zero_is_spec_sanity_figure(robot):
    p_mm = robot.fk(np.zeros(6))[:3, 3] * 1000
    assert np.allclose(p_mm, [-36.69, 0.0, 1169.03], atol=0.01)


def test_fk_and_frames_match_independent_dh(robot, random_q):
    # The tool frame is SPEC 1.1's last frame turned by the gripper's mounting roll about z_T.
    roll = robot.model.gripper.mount_roll
    mount = np.eye(4)
    mount[:2, :2] = [[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]]
    for q in random_q(200):
        ref = spec_frames(si_to_deg_mm(q))
        ref[-1] = ref[-1] @ mount
        T = robot.fk(q)
        assert np.allclose(T[:3, :3], ref[-1][:3, :3], atol=1e-12)
        assert np.allclose(T[:3, 3] * 1000, ref[-1][:3, 3], atol=1e-9)
        F = robot.frames(q)
        assert F.shape == (7, 4, 4)
        for mine, theirs in zip(F, ref):
            assert np.allclose(mine[:3, 3] * 1000, theirs[:3, 3], atol=1e-9)
            assert np.allclose(mine[:3, :3], theirs[:3, :3], atol=1e-12)


def test_radial_reach_with_neutral_wrist_spans_spec_figures(robot):
    pivot = np.array([0, 0, 0.23278])
    reach = []
    for d3 in (0.0, 0.396):
        for th2 in (-0.2, 0.7, 1.5):  # the elevation does not change the distance from its own axis
            q = np.array([0.3, th2, d3, 0, 0, 0])
            reach.append(np.linalg.norm(robot.fk(q)[:3, 3] - pivot) * 1000)
    assert min(reach) == pytest.approx(937, abs=1.0)
    assert max(reach) == pytest.approx(1333, abs=1.0)


def test_jacobian_matches_finite_differences(robot, random_q):
    h = 1e-7
    for q in random_q(30, seed=1):
        J = robot.jacobian(q)
        T0 = robot.fk(q)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            T1 = robot.fk(q + dq)
            v = (T1[:3, 3] - T0[:3, 3]) / h
            w = Rotation.from_matrix(T1[:3, :3] @ T0[:3, :3].T).as_rotvec() / h
            assert np.allclose(J[:3, i], v, atol=1e-5)
            assert np.allclose(J[3:, i], w, atol=1e-5)


def test_travel_axis_is_direction_of_extension(robot, random_q):
    for q in random_q(30, seed=2):
        dq = np.zeros(6)
        dq[2] = 1e-6
        fd = (robot.fk(q + dq)[:3, 3] - robot.fk(q)[:3, 3]) / 1e-6
        assert np.allclose(robot.travel_axis(q), fd / np.linalg.norm(fd), atol=1e-7)


def test_travel_axis_equals_approach_only_with_straight_wrist(robot):
    q = np.array([0.2, 0.5, 0.1, 0.0, 0.0, 0.4])
    assert np.allclose(robot.travel_axis(q), robot.fk(q)[:3, 2], atol=1e-12)
    q[4] = math.radians(-30)
    assert not np.allclose(robot.travel_axis(q), robot.fk(q)[:3, 2], atol=1e-3)


@pytest.mark.parametrize("bad", [np.zeros(5), np.array([0, 0, np.nan, 0, 0, 0])])
def test_bad_configuration_is_an_input_error(robot, bad):
    from clasp_cli.errors import InputError

    with pytest.raises(InputError):
        robot.fk(bad)
