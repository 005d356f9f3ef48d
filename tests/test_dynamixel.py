"""The Dynamixel driver (dynamixel-sdk over pyserial) against the Protocol 2.0 emulator on a
pseudo-terminal: every instruction, stuffing, CRC errors, garbage, timeouts, a closed port and
an alert."""

import struct
import time

import numpy as np
import pytest

from clasp_cli.devices.hw.dynamixel import BUS_WATCHDOG_S, DynamixelBus, ServoSpec
from clasp_cli.devices.hw.dynamixel_tables import (
    ACCEL_UNIT_REV_MIN2,
    BUS_WATCHDOG_UNIT_S,
    HW_OVERLOAD,
    ITEMS,
    MODE_CURRENT_POSITION,
    MODE_EXTENDED,
    TICKS_PER_REV,
    VELOCITY_UNIT_RPM,
    model,
)
from clasp_cli.errors import DeviceError, ServoAlert
from clasp_cli.sim.emulators.dynamixel_chain import (
    ERR_CRC,
    ERR_DATA_RANGE,
    PARSER_RESET_S,
    DynamixelChain,
    EmulatedServo,
    crc16,
    packet,
    profile_plant,
    stuff,
    unstuff,
)

SERVOS = [
    ServoSpec("extension", 3, model("XC430-W150"), MODE_EXTENDED, 0.02),
    ServoSpec("finger_left", 7, model("XC330-M288"), MODE_CURRENT_POSITION, 0.031),
    ServoSpec("finger_right", 8, model("XC330-M288"), MODE_CURRENT_POSITION, 0.031),
]


def eventually(condition, timeout=1.0):
    """Sync and bulk writes get no reply: wait until the emulator has taken them."""
    end = time.time() + timeout
    while time.time() < end:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


@pytest.fixture()
def chain():
    c = DynamixelChain([EmulatedServo(s.id, s.model) for s in SERVOS])
    yield c
    c.close()


@pytest.fixture()
def bus(chain):
    b = DynamixelBus(chain.port, 1_000_000, SERVOS)
    b.connect()
    yield b
    b.close()


def test_crc_and_stuffing_follow_protocol_2():
    # the e-Manual's example: ping id 1 is FF FF FD 00 01 03 00 01 19 4E
    assert packet(1, 0x01) == bytes.fromhex("FFFFFD0001030001194E")
    assert crc16(bytes.fromhex("FFFFFD00010300 01".replace(" ", ""))) == 0x4E19
    body = bytes.fromhex("0374 00 FFFFFD 00".replace(" ", ""))
    assert stuff(body) == bytes.fromhex("0374 00 FFFFFDFD 00".replace(" ", "")) and unstuff(stuff(body)) == body


def test_scan_and_connect_find_every_servo(bus):
    found = bus.scan()
    assert found == {3: (1070, 52), 7: (1240, 52), 8: (1240, 52)}


def test_connect_reports_wrong_and_missing_servos(chain):
    wrong = [
        SERVOS[0],
        ServoSpec("finger_left", 7, model("XC430-W150"), 3),
        ServoSpec("band_left", 9, model("XC330-M288"), 1),
    ]
    with pytest.raises(DeviceError) as exc:
        DynamixelBus(chain.port, 1_000_000, wrong).connect()
    msg = str(exc.value)
    assert "finger_left (id 7): expected XC430-W150, found XC330-M288" in msg and "band_left (id 9" in msg
    assert "no answer" in msg


def test_modes_goals_and_feedback_through_sync_read_and_write(bus, chain):
    bus.configure()
    assert chain.servos[7].get("operating_mode") == MODE_CURRENT_POSITION and chain.servos[7].get("torque_enable") == 1
    bus.write_goals("profile_velocity", {n: 100 for n in ("extension", "finger_left", "finger_right")})
    bus.write_goals(
        "goal_position",
        {
            "extension": bus.ticks("extension", 0.05),
            "finger_left": bus.ticks("finger_left", 0.02),
            "finger_right": bus.ticks("finger_right", 0.01),
        },
    )
    bus.write_goals("goal_current", {"finger_left": 40, "finger_right": 35})
    assert eventually(lambda: chain.servos[7].get("goal_current") == 40)
    deadline = time.time() + 5
    while time.time() < deadline:
        fb = bus.feedback(["extension", "finger_left", "finger_right"])
        if abs(fb["extension"].position - 0.05) < 1e-3 and abs(fb["finger_left"].position - 0.02) < 1e-3:
            break
        time.sleep(0.02)
    assert fb["extension"].position == pytest.approx(0.05, abs=1e-3)
    assert fb["finger_right"].position == pytest.approx(0.01, abs=1e-3)
    assert fb["extension"].current_a is None and fb["finger_left"].current_a is not None  # XC430: no current sensing


def test_a_value_that_needs_stuffing_round_trips(bus, chain):
    value = 0x00FDFFFF  # little-endian bytes FF FF FD 00: stuffed on the wire
    bus._write(bus.servos["finger_left"], "goal_position", value)
    assert chain.servos[7].get("goal_position") == value
    assert bus.read("finger_left", "goal_position") == value


def test_refusals_are_one_clear_error_and_leave_the_torque_off(bus, chain):
    bus.torque(True)
    with pytest.raises(DeviceError, match="not available to target address"):
        bus._write(bus.servos["finger_left"], "operating_mode", 3)  # EEPROM while the torque is on
    assert all(s.get("torque_enable") == 0 for s in chain.servos.values())
    with pytest.raises(DeviceError, match="has no goal_current"):
        bus.write_goals("goal_current", {"extension": 10})  # XC430 has no current control
    bus.torque(False)
    with pytest.raises(DeviceError, match="out of range"):
        bus._write(bus.servos["extension"], "operating_mode", 5)  # no current-based mode on an XC430


def test_an_alert_names_the_servo_and_leaves_the_others_holding(bus, chain):
    bus.torque(True)
    chain.servos[8].shut_down(HW_OVERLOAD)
    with pytest.raises(ServoAlert, match=r"finger_right \(id 8\) hardware error: overload") as alert:
        bus.feedback(["finger_left", "finger_right"])
    assert (alert.value.servo, alert.value.errors) == ("finger_right", ["overload"])
    assert chain.servos[8].get("torque_enable") == 0  # it shut itself down
    assert chain.servos[7].get("torque_enable") == chain.servos[3].get("torque_enable") == 1  # the others hold
    with pytest.raises(DeviceError, match="torque"):
        bus._write(bus.servos["finger_right"], "torque_enable", 1)  # refused until rebooted


def test_recovery_reboots_the_servo_and_restores_its_configuration(bus, chain):
    """The most common complaint of Dynamixel gripper users: an overload needs a power cycle.
    The Reboot instruction clears it, and what configuration put in the servo's RAM (lost in
    the reboot) is written again, without which the servo would come back unprofiled."""
    bus.configure()
    bus.write_goals("profile_velocity", {"finger_right": 77})
    chain.servos[8].shut_down(HW_OVERLOAD)
    with pytest.raises(ServoAlert):
        bus.feedback(["finger_right"])
    bus.recover("finger_right")
    s = chain.servos[8]
    assert s.hardware_error == 0 and s.get("torque_enable") == 1
    assert s.get("operating_mode") == MODE_CURRENT_POSITION
    assert s.get("profile_velocity") == 77
    assert s.get("bus_watchdog") == round(BUS_WATCHDOG_S / BUS_WATCHDOG_UNIT_S)
    bus.feedback(["finger_left", "finger_right"])  # back on the bus
    chain.servos[8].shut_down(HW_OVERLOAD)
    chain.servos[8].reboot = lambda: None  # a fault the reboot does not clear (a burnt motor)
    with pytest.raises(ServoAlert):
        bus.recover("finger_right")
    bus.close()


def test_the_bus_watchdog_stops_the_servos_when_the_host_goes_silent(bus, chain):
    """Armed at configuration and fed by the heartbeat while the host is alive but quiet; a
    host that dies (here: its heartbeat stopped and nothing sent) leaves no servo driving."""
    bus.configure()
    band = chain.servos[3]
    band._set("operating_mode", 1)  # let the extension turn at a velocity, as a band does
    band._set("goal_velocity", 50)
    time.sleep(3 * BUS_WATCHDOG_S)  # quiet, but alive: the heartbeat keeps them going
    assert band.get("bus_watchdog") > 0 and band.get("goal_velocity") == 50
    bus._closing.set()  # the host dies: no heartbeat, no packet
    bus._heartbeat.join()
    assert eventually(lambda: band.get("bus_watchdog") == -1, timeout=3 * BUS_WATCHDOG_S)
    assert band.get("goal_velocity") == 0
    assert all(s.get("goal_position") == s.get("present_position") for s in chain.servos.values())
    result, error = bus.ph.write4ByteTxRx(bus.port, 3, ITEMS["goal_velocity"].address, 50)
    assert error == ERR_DATA_RANGE and band.get("goal_velocity") == 0  # goals are read-only until cleared


def test_the_heartbeat_reports_a_tripped_watchdog_at_the_next_call(bus, chain):
    bus.configure()
    with bus.lock:  # the host hangs: not even the heartbeat gets the bus
        time.sleep(2 * BUS_WATCHDOG_S)
    # at once, before the heartbeat's next beat may have run: the readings are not trusted
    with pytest.raises(DeviceError, match="bus watchdog stopped it"):
        bus.feedback(["finger_left"])
    bus.close()
    assert all(s.get("torque_enable") == 0 for s in chain.servos.values())


@pytest.mark.parametrize("kind", ["crc", "drop", "truncate"])
def test_one_damaged_status_packet_is_read_again(bus, chain, kind):
    bus.torque(True)
    chain.line.add(kind)
    fb = bus.feedback(["extension", "finger_left", "finger_right"])
    assert chain.line.applied[kind] == 1 and set(fb) == {"extension", "finger_left", "finger_right"}
    chain.line.add(kind, 6)  # both tries of one read lost: a fault, and the servos' torque off
    with pytest.raises(DeviceError, match="sync read"):
        bus.feedback(["extension", "finger_left", "finger_right"])
    assert all(s.get("torque_enable") == 0 for s in chain.servos.values())


def test_half_a_packet_then_silence_is_dropped_by_the_servos(bus, chain):
    """A real servo's receiver drops a partial packet after a silent gap; without that the
    next packet would be read as the rest of the broken one and be lost too."""
    ping = packet(7, 0x01)
    assert _raw_exchange(bus, ping[:6], wait=3 * PARSER_RESET_S) == b""
    reply = _raw_exchange(bus, ping)
    assert reply[4] == 7 and struct.unpack_from("<H", reply, 9)[0] == 1240
    bus.torque(True)
    chain.line.add("cut")  # the driver's read heard by halves: its retry, after the gap, is heard whole
    assert set(bus.feedback(["finger_left"])) == {"finger_left"}
    assert chain.line.applied["cut"] == 1


def test_a_silent_chain_times_out_and_a_closed_port_fails_cleanly(bus, chain):
    chain.silent = True
    with pytest.raises(DeviceError, match="(?i)no status packet|corrupt|timeout"):
        bus.feedback(["finger_left"])
    chain.silent = False
    bus.port.closePort()
    chain.close()
    with pytest.raises(DeviceError):
        DynamixelBus(chain.port, 1_000_000, SERVOS).connect()


def test_waiting_for_a_status_packet_does_not_spin(bus, chain):
    """The SDK polls its read until the packet timeout; the driver's port waits in select()
    instead, so a silent bus costs the host little CPU (spinning, it cost all of it)."""
    chain.silent = True
    wall, cpu = time.monotonic(), time.process_time()
    for _ in range(5):
        with pytest.raises(DeviceError):
            bus.feedback(["finger_left"])
    wall, cpu = time.monotonic() - wall, time.process_time() - cpu
    chain.silent = False
    assert wall > 0.3  # two tries and a safe stop of three servos, each ~34 ms, five times
    assert cpu < 0.3 * wall, (cpu, wall)


def _raw_exchange(bus, data: bytes, wait=0.05) -> bytes:
    bus.port.clearPort()
    bus.port.writePort(list(data))
    time.sleep(wait)
    return bytes(bus.port.readPort(1024))


def test_crc_errors_and_garbage_on_the_line(bus):
    bad = bytearray(packet(7, 0x01))
    bad[-1] ^= 0xFF
    reply = _raw_exchange(bus, bytes(bad))
    assert reply[:5] == bytes.fromhex("FFFFFD0007") and reply[8] == ERR_CRC
    reply = _raw_exchange(bus, b"\x00\x13\xff\xfd\xaa" + packet(7, 0x01))  # garbage, then a ping
    assert reply[4] == 7 and struct.unpack_from("<H", reply, 9)[0] == 1240


def test_bulk_read_and_write_through_the_sdk(bus, chain):
    import dynamixel_sdk as sdk

    bw = sdk.GroupBulkWrite(bus.port, bus.ph)
    assert bw.addParam(3, ITEMS["led"].address, 1, [1]) and bw.addParam(7, ITEMS["goal_current"].address, 2, [25, 0])
    assert bw.txPacket() == sdk.COMM_SUCCESS
    assert eventually(lambda: chain.servos[3].get("led") == 1 and chain.servos[7].get("goal_current") == 25)
    br = sdk.GroupBulkRead(bus.port, bus.ph)
    br.addParam(3, ITEMS["model_number"].address, 2)
    br.addParam(7, ITEMS["goal_current"].address, 2)
    assert br.txRxPacket() == sdk.COMM_SUCCESS
    assert br.getData(3, 0, 2) == 1070 and br.getData(7, ITEMS["goal_current"].address, 2) == 25


def test_gripper_test_runs_on_the_emulated_servos():
    from clasp_cli.backends import BackendOptions, GripperLoad, open_backend
    from clasp_cli.harvest.gripper_test import gripper_test
    from clasp_cli.robot import load_robot
    from clasp_cli.site import load_site

    robot, site = load_robot(), load_site("lab")
    res = gripper_test(
        robot,
        site,
        open_backend("emulated", robot, site, BackendOptions(seed=1)),
        GripperLoad(1, cluster=1),
        max_s=20.0,
    )
    tr = res.controller.trace
    assert res.summary["termination"] in ("vision", "current", "emptied")
    assert res.summary["mature_detached"] >= 1
    assert np.median(np.diff(tr.t)) < 0.05  # near the 50 Hz rate through the real driver


def test_devices_scan_and_check_on_the_emulated_bus():
    import json

    from click.testing import CliRunner

    from clasp_cli.cli.main import cli

    check = json.loads(CliRunner().invoke(cli, ["devices", "check", "--json"], catch_exceptions=False).stdout)
    assert check["ok"] and len(check["devices"]) == 10
    by_name = {d["name"]: d for d in check["devices"]}
    assert by_name["finger_left"]["model"] == "XC330-M288" and by_name["wrist_roll"]["model"] == "2XC430-W250"
    assert all(d["kind"] == "dynamixel" and d["ok"] and d["detail"] for d in check["devices"][:8])
    assert by_name["force_sensor"]["kind"] == "netft" and "streaming" in by_name["force_sensor"]["detail"]
    assert by_name["steppers"]["kind"] == "stepper" and "axis 1" in by_name["steppers"]["detail"]  # firmware in simavr
    scan = json.loads(CliRunner().invoke(cli, ["devices", "scan", "--json"], catch_exceptions=False).stdout)
    assert [d["id"] for d in scan["devices"]] == [3, 4, 5, 6, 7, 8, 9, 10]
    res = CliRunner().invoke(cli, ["devices", "check", "--backend", "hw"])
    assert res.exit_code != 0  # no port given: one clear error


def test_the_arms_dynamixel_joints_in_joint_units_with_limits():
    from clasp_cli.devices.hw.dynamixel_arm import DynamixelJoints
    from clasp_cli.devices.hw.dynamixel_gripper import servo_specs
    from clasp_cli.robot import load_robot

    robot = load_robot().model
    with DynamixelChain([EmulatedServo(s.id, model(s.model)) for s in robot.bus.servos]) as chain:
        bus = DynamixelBus(chain.port, robot.bus.baud, servo_specs(robot, [s.name for s in robot.bus.servos]))
        bus.connect()
        joints = DynamixelJoints(bus, robot)
        assert joints.names == ["extension", "wrist_roll", "wrist_pitch", "wrist_yaw"]
        joints.configure()
        assert chain.servos[3].get("operating_mode") == MODE_EXTENDED  # the belt needs several turns
        sent = joints.command({"extension": 0.05, "wrist_pitch": np.radians(-100), "wrist_yaw": 0.2})
        assert sent["wrist_pitch"] == pytest.approx(np.radians(-60))  # clipped to the robot file's limit

        def arrived():
            pos = joints.state()[0]
            return all(abs(pos[n] - v) < 2e-3 for n, v in sent.items())

        assert eventually(arrived, timeout=5.0)
        pos, _, _ = joints.state()
        assert pos["wrist_yaw"] == pytest.approx(0.2, abs=2e-3) and pos["wrist_pitch"] == pytest.approx(
            np.radians(-60), abs=2e-3
        )
        # Present Load is 0.1 % of the servo's maximum a unit (the XC430's e-manual): a quarter
        # of it on the extension is a quarter of the robot file's 80 N, signed as the joint moves
        ext = robot.actuators[[j.name for j in robot.joints].index("extension")]
        chain.servos[bus.servos["extension"].id].set_present("present_current", 250)
        _, _, loads = joints.state()
        sign = np.sign(bus.servos["extension"].scale)
        assert loads["extension"] == pytest.approx(sign * 0.25 * ext.stall_effort) and ext.stall_effort == 80
        bus.close()
        assert all(s.get("torque_enable") == 0 for s in chain.servos.values())  # torque off on exit


def test_the_hardware_gripper_test_path_on_a_port():
    """The robot's gripper rig drives whatever answers on the port: here the emulated servos
    with a hand-aligned cluster behind them; the harvest ends by current or the time limit (no
    eye-in-hand detector on this rig) and the person's count goes into the summary."""
    from clasp_cli.backends import BackendOptions, GripperLoad, open_backend
    from clasp_cli.harvest.gripper_test import gripper_test
    from clasp_cli.robot import load_robot
    from clasp_cli.sim.emulators.gripper_servos import gripper_chain
    from clasp_cli.sim.field import generate_field
    from clasp_cli.sim.gripper_physics import GripperBench, hand_aligned
    from clasp_cli.site import load_site

    robot, site = load_robot(), load_site("lab")
    field = generate_field(site, 1, 0)
    c = field.clusters[1]
    bench = GripperBench(robot.model, 3, grasp=hand_aligned(c, [field.berries[i] for i in c.berries]))
    with gripper_chain(robot.model, bench) as chain:
        hw = open_backend("hw", robot, site, BackendOptions(port=chain.port))
        res = gripper_test(
            robot,
            site,
            hw,
            GripperLoad(),
            6.0,
            count=lambda: {"mature_detached": 3, "mature_total": 4, "immature_detached": 0, "immature_total": 11},
        )
        assert all(s.get("torque_enable") == 0 for s in chain.servos.values())
    states = [t["to"] for t in res.summary["transitions"]]
    assert "harvest" in states and res.summary["termination"] in ("current", "time limit")
    assert res.summary["mature_detached"] == 3 and res.summary["duration_s"] > 0


def test_hands_on_commands_through_the_driver():
    import json

    from click.testing import CliRunner

    from clasp_cli.cli.main import cli

    def run(*args):
        res = CliRunner().invoke(cli, ["gripper", *args, "--backend", "emulated", "--json"], catch_exceptions=False)
        return json.loads(res.stdout)

    mu = run("calibrate")["mu_ma"]
    closed = run("close", "--seconds", "0.8")
    assert 20 <= min(mu) <= 30  # the XC330s' friction current, through the wire
    assert min(closed["finger_position_mm"]) > 20 and min(closed["finger_current_ma"]) > max(mu) + 10
    assert CliRunner().invoke(cli, ["gripper", "open", "--backend", "hw"]).exit_code != 0  # no port: one clear error


def test_devices_check_reports_dead_devices_and_exits_1(tmp_path):
    """A port that does not exist, a Net F/T that does not answer: every device on them is
    reported not ok and the command exits 1 (it printed "ok": true and exited 0)."""
    import json

    from click.testing import CliRunner

    from clasp_cli.cli.main import cli

    dead = str(tmp_path / "does-not-exist")
    res = CliRunner().invoke(
        cli, ["devices", "check", "--backend", "hw", "--port", dead, "--netft", "127.0.0.1:9", "--json"]
    )
    assert res.exit_code == 1, res.output
    report = json.loads(res.stdout)
    assert report["ok"] is False
    by_kind = {}
    for d in report["devices"]:
        by_kind.setdefault(d["kind"], []).append(d)
    assert len(by_kind["dynamixel"]) == 8 and not any(d["ok"] for d in by_kind["dynamixel"])
    assert not by_kind["netft"][0]["ok"] and by_kind["netft"][0]["id"] == "127.0.0.1:9"
    bad = CliRunner().invoke(cli, ["devices", "check", "--backend", "hw", "--port", dead, "--netft", "host:port"])
    assert bad.exit_code != 0 and "HOST:PORT" in str(bad.exception or bad.output)


@pytest.mark.parametrize("accel_units", [0, 50])
def test_an_emulated_servo_follows_its_profile_velocity_and_acceleration(accel_units):
    """A goal 1000 ticks away: the speed ramps at the profile acceleration up to the profile
    velocity and the servo stops on the goal without overshoot, in the rest-to-rest trapezoid's
    time (with acceleration 0 a step in speed, the e-manual's); every tick counts on the way,
    however small the steps (the encoder counts whole ticks)."""
    servo = EmulatedServo(3, model("XC430-W150"))
    servo.set_present("present_position", 0)
    for item, value in (("profile_velocity", 100), ("profile_acceleration", accel_units), ("torque_enable", 1)):
        servo.memory[ITEMS[item].address : ITEMS[item].address + ITEMS[item].size] = value.to_bytes(
            ITEMS[item].size, "little"
        )
    servo.memory[ITEMS["goal_position"].address : ITEMS["goal_position"].address + 4] = (1000).to_bytes(4, "little")
    v = 100 * VELOCITY_UNIT_RPM / 60 * TICKS_PER_REV  # ticks/s
    a = accel_units * ACCEL_UNIT_REV_MIN2 / 3600 * TICKS_PER_REV
    expected = 1000 / v + (v / a if a else 0.0)  # trapezoid: cruise time plus one ramp
    dt, t, positions = 0.0005, 0.0, []
    while servo.get("present_position") != 1000 and t < 3 * expected:
        profile_plant([servo], dt)
        positions.append(servo.get("present_position"))
        t += dt
    assert servo.get("present_position") == 1000 and max(positions) == 1000
    assert t == pytest.approx(expected, rel=0.03)
    if a:  # at the ramp's end the servo is half as far as a step in speed would have taken it
        ramp = int(round(v / a / dt))
        assert positions[ramp - 1] == pytest.approx(v * v / a / 2, abs=3)
