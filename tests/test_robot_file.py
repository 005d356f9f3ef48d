"""calib/robot.yaml validation: every fault names the file, the row and the field."""

import copy

import pytest
import yaml

from clasp_cli.errors import ConfigError
from clasp_cli.robot import load_robot
from conftest import ROOT

GOOD = yaml.safe_load((ROOT / "calib" / "robot.yaml").read_text())


def write(tmp_path, doc):
    path = tmp_path / "robot.yaml"
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


def broken(change):
    doc = copy.deepcopy(GOOD)
    change(doc)
    return doc


@pytest.mark.parametrize(
    "change, expected",
    [
        (lambda d: d["joints"][2].pop("d_mm"), ["joints[2] (extension)", "missing key 'd_mm'"]),
        (
            lambda d: d["joints"][0].__setitem__("a_mm", "zero"),
            ["joints[0] (azimuth)", "'a_mm' must be a finite number"],
        ),
        (
            lambda d: d["joints"][4].__setitem__("lower_deg", 30),
            ["joints[4] (wrist_pitch)", "'lower_deg' (30) is greater than 'upper_deg' (20)"],
        ),
        (lambda d: d["joints"][1].__setitem__("type", "helical"), ["joints[1] (elevation)", "'type' must be one of"]),
        (
            lambda d: d["joints"][3].__setitem__("alpah_deg", 90),
            ["joints[3] (wrist_roll)", "unknown key 'alpah_deg'", "did you mean 'alpha_deg'"],
        ),
        (lambda d: d["joints"][2].__setitem__("lower_deg", 0), ["joints[2] (extension)", "unknown key 'lower_deg'"]),
        (lambda d: d["joints"][5].__setitem__("sign", 2), ["joints[5] (wrist_yaw)", "'sign' must be 1 or -1"]),
        (lambda d: d["joints"].pop(), ["joints", "6 joints, found 5"]),
        (lambda d: d["ik"].__setitem__("travel_joint", "wrist_yaw"), ["ik", "must be a prismatic joint"]),
        (lambda d: d["ik"].__setitem__("travel_joint", "elbow"), ["ik", "names no joint"]),
        (lambda d: d["ik"].__setitem__("scale_position_mm", -1), ["ik", "must be positive"]),
        (lambda d: d.pop("ik"), ["missing key 'ik'"]),
        (lambda d: d["actuators"].pop("elevation"), ["actuators", "missing actuator for joint 'elevation'"]),
        (
            lambda d: d["actuators"]["extension"].__setitem__("max_speed_deg_s", 5),
            ["actuators.extension", "unknown key 'max_speed_deg_s'"],
        ),
        (  # the stepper firmware's arithmetic overflowed on it and its watchdog stop hunted
            lambda d: d["actuators"]["azimuth"].__setitem__("max_accel_deg_s2", 1.0e8),
            ["actuators.azimuth", "'max_accel_deg_s2' = 1e+08 is outside"],
        ),
        (lambda d: d["actuators"]["wrist_yaw"].pop("stall_torque_nm"), ["actuators.wrist_yaw", "stall_torque_nm"]),
        (lambda d: d["actuators"]["elevation"].pop("max_jerk_deg_s3"), ["actuators.elevation", "max_jerk_deg_s3"]),
        (
            lambda d: d["actuators"]["wrist_roll"].__setitem__("max_jerk_deg_s3", 0),
            ["actuators.wrist_roll", "'max_jerk_deg_s3' = 0 is outside"],
        ),
        (
            lambda d: d["actuators"]["extension"].__setitem__("stall_force_n", -80),
            ["actuators.extension", "'stall_force_n' = -80 is outside"],
        ),
        (  # a contact limit at or past the stall is never reached: the move would press on
            lambda d: d["actuators"]["extension"].__setitem__("contact_force_n", 120),
            ["actuators.extension", "'contact_force_n' = 120 is outside"],
        ),
        (  # the stepper firmware reports no load to compare with it
            lambda d: d["actuators"]["elevation"].__setitem__("contact_torque_nm", 5),
            ["actuators.elevation", "a stepper reports no load"],
        ),
        (
            lambda d: d["actuators"]["azimuth"].__setitem__("kind", "hydraulic"),
            ["actuators.azimuth", "'kind' must be one of"],
        ),
        (lambda d: d["gripper"].__setitem__("opening_mm", -5), ["gripper", "'opening_mm' = -5 is outside"]),
        (  # an OverflowError traceback before
            lambda d: d["gripper"].__setitem__("opening_mm", 10**400),
            ["gripper", "'opening_mm' is an integer of 401 digits"],
        ),
    ],
)
def test_malformed_robot_file_names_file_row_and_field(tmp_path, change, expected):
    path = write(tmp_path, broken(change))
    with pytest.raises(ConfigError) as err:
        load_robot(path)
    message = str(err.value)
    assert str(path) in message
    for part in expected:
        assert part in message


def test_not_yaml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_robot(write(tmp_path, "joints: [unclosed"))
    with pytest.raises(ConfigError, match="not found"):
        load_robot(tmp_path / "nope.yaml")


def test_a_variant_robot_file_changes_the_kinematics(tmp_path):
    # No DH value is hard-coded: a longer extension reaches further.
    doc = copy.deepcopy(GOOD)
    doc["joints"][2]["upper_mm"] = 600
    longer = load_robot(write(tmp_path, doc))
    lo, hi = longer.limits
    assert hi[2] == pytest.approx(0.6)
    assert longer.fk([0, 0, 0.6, 0, 0, 0])[2, 3] == pytest.approx(1.16903 + 0.6, abs=1e-6)


def test_mount_roll_needs_a_last_row_that_it_can_fold_into(tmp_path):
    doc = yaml.safe_load((ROOT / "calib" / "robot.yaml").read_text())
    doc["joints"][5]["a_mm"] = 10
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="mount_roll_deg"):
        load_robot(path)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d["bus"]["servos"]["wrist_yaw"].__setitem__("id", 3), "id 3 is used twice"),
        (lambda d: d["bus"]["servos"]["wrist_yaw"].__setitem__("mode", 5), "no operating mode 5"),
        (
            lambda d: d["bus"]["servos"].__setitem__("elbow", {"id": 20, "model": "XC330-M288", "mode": 3}),
            "bus.servos.elbow",
        ),
        (lambda d: d["steppers"]["joints"]["elevation"].__setitem__("axis", 0), "two joints on one axis"),
        (lambda d: d["steppers"]["joints"]["azimuth"].__setitem__("gear", 47), "gear"),
    ],
)
def test_bus_and_stepper_sections_are_validated(tmp_path, change, message):
    doc = yaml.safe_load((ROOT / "calib" / "robot.yaml").read_text())
    change(doc)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=message):
        load_robot(path)


def test_stepper_gearing_from_the_robot_file(robot):
    steps = {j.name: j.steps_per_rev for j in robot.model.steppers.joints}
    assert steps == {"azimuth": 400 * 47, "elevation": 400 * 40}  # SPEC 1.2: 47:1 (+ belt), 40:1 worm


def test_a_robot_file_that_is_not_text_is_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "robot.yaml"
    path.write_bytes(b"\xff\xfe\x00binary")
    res = subprocess.run(
        [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", "robot", "show", "--robot", str(path)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "not UTF-8 text" in res.stderr
