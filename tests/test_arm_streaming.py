"""Streaming a trajectory to the arm's controllers, and waiting for a move that is late."""

import time

import numpy as np
import pytest

from clasp_cli.devices.hw.arm import HardwareArm
from clasp_cli.devices.ports import JointState
from clasp_cli.errors import ServoAlert
from clasp_cli.harvest.arm_moves import LATE_FACTOR, LATE_S, ArmMover
from clasp_cli.planning.motion import Trajectory

NAMES = ["azimuth", "elevation", "extension", "wrist_pitch", "wrist_yaw", "wrist_roll"]


class SlowJoints:
    """Controllers that take `answer_s` to take each goal (a loaded host, a slow line)."""

    def __init__(self, names, answer_s):
        self.names, self.axes, self.answer_s = names, {n: None for n in names}, answer_s
        self.goals: list[dict] = []

    def command(self, targets):
        time.sleep(self.answer_s)
        self.goals.append(dict(targets))
        return targets


def test_a_stream_slower_than_its_rate_skips_samples_and_ends_on_time():
    steppers, dynamixels = SlowJoints(NAMES[:2], 0.03), SlowJoints(NAMES[2:], 0.03)
    arm = HardwareArm(NAMES, steppers, dynamixels, clock=None)
    times = np.linspace(0.0, 1.0, 11)
    path = np.outer(times, np.ones(6))
    t0 = time.monotonic()
    arm.follow(times, path)
    arm._thread.join(timeout=5.0)
    took = time.monotonic() - t0
    # 51 samples at 50 Hz, 60 ms each to send: played one by one they would take 3 s
    assert took < 2.0
    assert len(steppers.goals) < 40
    assert steppers.goals[-1]["azimuth"] == 1.0 and dynamixels.goals[-1]["wrist_roll"] == 1.0


class AlertingJoints(SlowJoints):
    """A servo on the bus shuts down (an overload) while the stream sends its goals."""

    def command(self, targets):
        raise ServoAlert("finger_left (id 7) hardware error: overload", "finger_left", ["overload"])


def test_a_servo_alert_met_by_the_stream_reaches_the_caller_as_itself():
    """The harvest recovers a ServoAlert in its gripping phases (a reboot); met by the stream
    thread, it must reach the caller as a ServoAlert, not as a plain fault that ends the session."""
    arm = HardwareArm(NAMES, SlowJoints(NAMES[:2], 0.0), AlertingJoints(NAMES[2:], 0.0), clock=None)
    arm.follow(np.linspace(0.0, 1.0, 3), np.zeros((3, 6)))
    arm._thread.join(timeout=5.0)
    with pytest.raises(ServoAlert) as alert:
        arm.state()
    assert alert.value.servo == "finger_left" and alert.value.errors == ["overload"]


class VirtualClock:
    def __init__(self):
        self.t = 0.0

    def now(self):
        return self.t

    def sleep_until(self, t):
        self.t = max(self.t, t)


class TrailingArm:
    """An arm that never gets there on its own: it moves until it is stopped."""

    def __init__(self, clock):
        self.clock, self.stopped_at = clock, None

    def follow(self, times, path):
        pass

    def state(self):
        return JointState(self.clock.now(), np.zeros(6), np.zeros(6), self.stopped_at is None)

    def stop(self):
        self.stopped_at = self.clock.now()


class Dev:
    def __init__(self):
        self.clock = VirtualClock()
        self.arm = TrailingArm(self.clock)


def test_a_move_still_going_at_its_deadline_is_halted_not_left_running(robot):
    dev = Dev()
    traj = Trajectory(np.array([0.0, 2.0]), np.array([np.zeros(6), np.full(6, 0.3)]))
    assert not ArmMover(robot).follow(dev, traj)
    assert dev.arm.stopped_at is not None
    assert dev.arm.stopped_at >= LATE_FACTOR * traj.duration + LATE_S
