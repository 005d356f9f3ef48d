"""The stepper firmware: its portable core on the host, the sketch built for the Mega 2560, and
the built ELF running in simavr, driven through the host driver over its UART."""

import contextlib
import math
import os
import subprocess
import time

import numpy as np
import pytest

from clasp_cli.devices.hw.stepper_link import StepperJoints, StepperLink, frame, stepper_axes
from clasp_cli.errors import DeviceError
from clasp_cli.robot import load_robot
from clasp_cli.sim.emulators.stepper_board import StepperBoard, build
from conftest import ROOT

FW = ROOT / "firmware"
STEPS_PER_REV = (400 * 47, 400 * 40)  # azimuth 47:1 (belt 1:1) and elevation 40:1, 400 pulses per motor turn
SWITCH_AT = (-30000, -300)  # steps at which each axis's limit switch closes


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The core's host tests, the firmware and the simavr host, built as CI builds them."""
    out = tmp_path_factory.mktemp("fw")
    elf, sim = build(out)
    assert elf.is_file() and elf.with_suffix(".hex").is_file()  # what CI builds for the board
    core = out / "test_core"
    subprocess.run(
        [
            "g++",
            "-std=c++17",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsanitize=address,undefined",
            "-I",
            str(FW / "arduino" / "clasp_steppers"),
            "-o",
            str(core),
            str(FW / "arduino" / "tests" / "test_core.cpp"),
            str(FW / "arduino" / "clasp_steppers" / "steppers_core.cpp"),
        ],
        check=True,
    )
    return core, out


def test_the_portable_core_passes_its_host_tests(built):
    core, _ = built
    res = subprocess.run([str(core)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout
    assert " 0 failed" in res.stdout


@pytest.fixture()
def board(built):
    _, out = built
    with StepperBoard(STEPS_PER_REV, SWITCH_AT, build_dir=out) as b:
        link = StepperLink(b.port)
        yield b, link
        link.ser.close()


AXES = stepper_axes(load_robot().model)  # the robot file's gearing, limits and speeds


def wait_still(link, seconds=8.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        _, axes = link.status()  # the heartbeat, at about 50 Hz
        if not any(a.moving for a in axes):
            return axes
        time.sleep(0.02)
    raise AssertionError("still moving")


def test_moves_in_joint_units_with_the_encoders_following(board):
    _, link = board
    joints = StepperJoints(link, AXES)
    joints.configure()
    joints.command({"azimuth": 0.2, "elevation": 0.1})
    assert joints.state()[2]  # the firmware's own flag: short of the target
    axes = wait_still(link)
    pos, _, moving = joints.state()
    assert not moving
    assert pos["azimuth"] == pytest.approx(0.2, abs=1e-3) and pos["elevation"] == pytest.approx(0.1, abs=1e-3)
    expected = axes[0].steps * 4096 // STEPS_PER_REV[0] % 4096
    assert abs(axes[0].encoder - expected) <= 2  # the AS5600 through the multiplexer, over I2C
    with pytest.raises(DeviceError, match="LIMIT"):
        link.request("MOV", 0, 10**6)  # the firmware's own soft limit
    azimuth = next(a for a in AXES if a.name == "azimuth")
    assert joints.command({"azimuth": 5.0})["azimuth"] == pytest.approx(azimuth.upper)  # the host clips first


def test_malformed_lines_are_answered_and_never_acted_on(board):
    _, link = board
    StepperJoints(link, AXES).configure()
    link.ser.write(b"17 MOV 0 2000*00\n")  # wrong checksum
    link.ser.write(b"\x00\xff garbage\n")
    link.ser.write(frame("18 MOV 0 4x00"))
    time.sleep(0.2)
    replies = [ln for ln in link._lines(time.monotonic() + 0.3)]
    assert any("ERR CHECKSUM" in r for r in replies) and any("18 ERR ARGS" in r for r in replies)
    assert not any(a.moving for a in link.status()[1])


def test_a_line_too_long_or_holding_a_nul_is_refused_whole(board):
    """Through the sketch's UART: 136 bytes whose first 95 are a valid MOV used to be cut there
    and acted on; a NUL inside a line made its head a line; a third axis was 'ERR COMMAND'."""
    _, link = board
    StepperJoints(link, AXES).configure()
    head = frame("21 MOV 0 500" + " " * 80).rstrip(b"\n")
    assert len(head) == 95
    link.ser.write(head + b"x" * 41 + b"\n")
    link.ser.write(frame("22 STP").rstrip(b"\n") + b"\x00garbage\n")
    link.ser.write(frame("23 MOV 2 100"))
    time.sleep(0.3)
    replies = list(link._lines(time.monotonic() + 0.3))
    assert any("ERR TOOLONG" in r for r in replies), replies
    assert any("ERR FORMAT" in r for r in replies) and not any(r.startswith("22 OK") for r in replies)
    assert any(r.startswith("23 ERR ARGS") for r in replies)
    axes = link.status()[1]
    assert not any(a.moving for a in axes) and axes[0].steps == 0


def test_the_host_refuses_what_the_firmware_cannot_represent(board):
    import dataclasses

    _, link = board
    wild = [dataclasses.replace(a, max_accel=a.max_accel * 1e6) if a.name == "azimuth" else a for a in AXES]
    with pytest.raises(DeviceError, match="azimuth.*acceleration"):
        StepperJoints(link, wild).configure()


def test_the_watchdog_stops_both_axes_when_the_host_falls_silent(board):
    _, link = board
    StepperJoints(link, AXES).configure()
    link.request("MOV", 0, 3000)  # about 2 s at full speed
    time.sleep(1.0)  # silence
    joints = StepperJoints(link, AXES)
    with pytest.raises(DeviceError, match="WATCHDOG"):
        joints.state()  # the fault reaches the host as one clear error
    axes = wait_still(link)
    assert 0 < axes[0].steps < 3000


def test_emergency_stop_and_stall(board):
    proc, link = board
    StepperJoints(link, AXES).configure()
    link.request("MOV", 0, 3000)
    time.sleep(0.3)
    link.request("EST")
    estopped, axes = link.status()
    assert estopped and not axes[0].moving
    with pytest.raises(DeviceError, match="ESTOP"):
        link.request("MOV", 0, 0)
    link.request("RST")
    link.request("MOV", 0, -3000)
    time.sleep(0.2)
    proc.send("jam 0")  # the motor turns no more
    end = time.monotonic() + 3
    while not any(e.startswith("STALL 0") for e in link.events) and time.monotonic() < end:
        link.status()
        time.sleep(0.02)
    assert any(e.startswith("STALL 0") for e in link.events)
    assert link.status()[1][0].stalled
    with pytest.raises(DeviceError, match="STALLED"):
        link.request("MOV", 0, 0)


def test_a_torn_encoder_reading_is_not_a_stall(board):
    """The AS5600 latches neither byte of its angle: read while the shaft turns past a
    256-count boundary, the two bytes disagree by 256 counts (21 deg). The firmware reads again
    rather than stopping the arm for a stall that is not there (a false STALL ended emulated
    harvests now and then)."""
    proc, link = board
    StepperJoints(link, AXES).configure()
    for axis in (0, 1):
        link.request("MOV", axis, 1500)
        time.sleep(0.2)
        proc.send(f"tear {axis}")
        wait_still(link)
    assert not any(e.startswith("STALL") for e in link.events), link.events
    assert not any(a.stalled for a in link.status()[1])


def test_homing_finds_the_switch(board):
    _, link = board
    StepperJoints(link, AXES).configure()
    link.request("HOM", 1)
    end = time.monotonic() + 15
    while not any(e.startswith("HOMED 1") for e in link.events) and time.monotonic() < end:
        link.status()
        time.sleep(0.02)
    _, axes = link.status()
    assert any(e.startswith("HOMED 1") for e in link.events)
    elevation = next(a for a in AXES if a.name == "elevation")
    assert axes[1].steps == math.ceil(elevation.lower * elevation.steps_per_rad) and axes[1].limit  # the soft min


def test_a_controller_that_does_not_answer_is_one_clear_error():
    master, slave = os.openpty()  # a port with nothing behind it
    try:
        link = StepperLink(os.ttyname(slave), timeout_s=0.1)
        with pytest.raises(DeviceError, match="did not answer STA"):
            link.status()
        link.ser.close()
    finally:
        os.close(master)
        os.close(slave)


@contextlib.contextmanager
def hardware_arm(board):
    """The Arm port over the firmware in simavr (azimuth, elevation) and the emulated
    Dynamixel chain (extension, wrist)."""
    from clasp_cli.devices.hw.arm import HardwareArm
    from clasp_cli.devices.hw.clock import WallClock
    from clasp_cli.devices.hw.dynamixel import DynamixelBus
    from clasp_cli.devices.hw.dynamixel_arm import DynamixelJoints
    from clasp_cli.devices.hw.dynamixel_gripper import servo_specs
    from clasp_cli.devices.hw.dynamixel_tables import model
    from clasp_cli.sim.emulators.dynamixel_chain import DynamixelChain, EmulatedServo

    _, link = board
    robot = load_robot()
    steppers = StepperJoints(link, AXES)
    steppers.configure()
    with DynamixelChain([EmulatedServo(s.id, model(s.model)) for s in robot.model.bus.servos]) as chain:
        bus = DynamixelBus(
            chain.port, robot.model.bus.baud, servo_specs(robot.model, [s.name for s in robot.model.bus.servos])
        )
        bus.connect()
        dyn = DynamixelJoints(bus, robot.model)
        dyn.configure()
        arm = HardwareArm(robot.names, steppers, dyn, WallClock())
        try:
            yield robot, arm
        finally:
            arm.stop()
            bus.close()


def test_the_arm_port_on_both_controllers(board):
    """A staged trajectory streamed at 50 Hz arrives."""
    from clasp_cli.planning.motion import staged_move

    with hardware_arm(board) as (robot, arm):
        q0 = arm.state().q
        goal = np.array([0.15, 0.1, 0.05, 0.1, -0.2, 0.1])
        lo, hi = robot.limits
        acts = robot.model.actuators
        traj = staged_move(np.clip(q0, lo, hi), goal, [a.max_speed for a in acts], [a.max_accel for a in acts], lo, hi)
        arm.follow(traj.times, traj.path)
        end = time.monotonic() + traj.duration + 5
        while time.monotonic() < end and (arm.state().moving or np.abs(arm.state().q - goal).max() > 2e-3):
            time.sleep(0.05)
        assert np.abs(arm.state().q - goal).max() < 2e-3 and not arm.fault
        # the loads: the Dynamixels' Present Load at the joint, none from the stepper firmware
        effort = arm.state().effort
        steppers = [a.kind == "stepper" for a in acts]
        assert np.all(np.isnan(effort[steppers])) and np.all(np.isfinite(effort[np.logical_not(steppers)]))


def test_a_fast_move_on_both_controllers_executes_the_plan(board):
    """A blended, jerk-limited move's led setpoints streamed to the firmware in simavr and the
    emulated Dynamixels: at every reading the joints are near where the plan puts them (the
    firmware and the servos' profiles run the law the setpoints were led for), far nearer than
    the plan streamed as it is would leave them on the joints that trail most."""
    from clasp_cli.planning.fast_motion import Limits, fast_move
    from clasp_cli.robot.actuator_profile import predicted_execution

    with hardware_arm(board) as (robot, arm):
        lo, hi = robot.limits
        limits = Limits.of(robot.model)
        goal = np.array([0.2, 0.15, 0.06, 0.15, -0.2, 0.1])
        tr = fast_move(robot, np.clip(arm.state().q, lo, hi), goal, limits).trajectory
        t0 = time.monotonic()
        arm.follow(tr.times, tr.streamed)
        readings = []
        while time.monotonic() - t0 < tr.duration + 1.0:
            readings.append((time.monotonic() - t0, arm.state().q))
            time.sleep(0.02)
        t = np.array([r[0] for r in readings])
        q = np.array([r[1] for r in readings])
        plan = np.column_stack([np.interp(t, tr.times, tr.path[:, k]) for k in range(6)])
        times, unled = predicted_execution(tr.times, tr.path, limits.v, limits.a, lo, hi)
        trail = np.abs(np.column_stack([np.interp(t, times, unled[:, k]) for k in range(6)]) - plan).max(axis=0)
        err = np.abs(q - plan).max(axis=0)
        assert np.all(err < 0.02), err  # the stream's 20 ms phase and the wall clock's jitter included
        assert err[1] < trail[1] / 2, (err, trail)  # the elevation: the slowest, the one that trails most
        assert np.abs(q[-1] - goal).max() < 2e-3 and not arm.fault


class HeldUpLine:
    """A serial line whose reply comes while the host is held up (a collector pass) right
    after a first read that found nothing."""

    def __init__(self, reply: bytes, hold_s: float):
        self.reply, self.hold_s, self.reads = reply, hold_s, 0

    @property
    def in_waiting(self):
        return len(self.reply) if self.reads else 0

    def write(self, data):
        pass

    def read(self, n):
        self.reads += 1
        if self.reads == 1:
            time.sleep(self.hold_s)
            return b""
        out, self.reply = self.reply[:n], self.reply[n:]
        return out


def test_a_reply_that_came_while_the_host_was_held_up_is_still_read():
    link = StepperLink.__new__(StepperLink)
    link.ser = HeldUpLine(frame("1 OK 7"), hold_s=0.05)
    link.timeout_s, link.seq, link.events, link.garbled, link._buffer = 0.02, 0, [], 0, b""
    assert link.request("STA") == ["7"]
