"""Reading and validating calib/robot.yaml into a RobotModel (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from ..config import fail, number, read_yaml_mapping, text, unknown_keys

JOINT_TYPES = ("revolute", "prismatic")
ROW_KEYS = ("name", "type", "theta_offset_deg", "sign", "d_mm", "a_mm", "alpha_deg")
LIMIT_KEYS = {"revolute": ("lower_deg", "upper_deg"), "prismatic": ("lower_mm", "upper_mm")}
IK_KEYS = {
    "travel_joint": str,
    "straight_wrist_joint": str,
    "scale_position_mm": float,
    "scale_orientation_deg": float,
    "scale_travel_axis_deg": float,
    "scale_straight_wrist_deg": float,
}


@dataclass(frozen=True)
class JointSpec:
    """One DH row in SI units (m, rad); limits in the joint variable."""

    name: str
    type: str
    theta: float
    sign: float
    d: float
    a: float
    alpha: float
    lower: float
    upper: float


@dataclass(frozen=True)
class IKScales:
    travel_joint: int
    straight_wrist_joint: int
    position_m: float
    orientation_rad: float
    travel_axis_rad: float
    straight_wrist_rad: float


@dataclass(frozen=True)
class ActuatorSpec:
    """How a joint is driven; speed, acceleration and jerk in the joint variable (rad or m per
    s, s^2, s^3), stall effort at the joint (N m, or N for a prismatic joint)."""

    kind: str  # stepper | dynamixel
    model: str
    max_speed: float
    max_accel: float
    max_jerk: float
    stall_effort: float
    # the load beyond which a move has met something (the mover stops it: harvest/arm_moves.py);
    # inf where none is watched (a stepper reports no load)
    contact_effort: float = math.inf


# Which side of the closure axis x_T each finger servo sits on (finger 0 = left, 1 = right):
# a finger closes towards the other, so finger i moves along -FINGER_SIDES_X[i] x_T.
FINGER_SIDES_X = (1.0, -1.0)


# The gripper's body beyond what the robot file gives: each finger's plate, and the palm that
# closes the jaws' back PALM_GAP_M behind the bands (the simulator draws them so, and the
# collision-aware planner sweeps them).
FINGER_THICKNESS_M = 0.008
PALM_GAP_M = 0.003
PALM_HALF_THICKNESS_M = 0.012


@dataclass(frozen=True)
class GripperSpec:
    opening_m: float
    band_contact_length_m: float
    finger_height_m: float
    finger_model: str
    band_model: str
    band_gearing: float
    mount_roll: float  # rad, the gripper turned about z_T on the last joint's flange
    finger_m_per_rad: float  # band-surface travel per radian of the finger servo
    band_m_per_rad: float  # band-surface travel per radian of the band servo (gearing x roller)

    @property
    def palm_back_m(self) -> float:
        """How far behind the TCP (along -z_T) the palm's back face lies."""
        return self.finger_height_m / 2 + PALM_GAP_M + 2 * PALM_HALF_THICKNESS_M

    @property
    def finger_stroke_m(self) -> float:
        """Each finger's travel from open until the bands all but meet in the middle."""
        return self.opening_m / 2 - 0.001


@dataclass(frozen=True)
class RobotModel:
    name: str
    joints: tuple[JointSpec, ...]
    ik: IKScales
    actuators: tuple[ActuatorSpec, ...]
    gripper: GripperSpec
    bus: "BusSpec"
    steppers: "StepperSpec"
    source: Path
    nominal: Path | None = None  # a calibrated file's nominal table (`clasp calib kinematics`)
    # a calibrated file's hand-eye results, solved with its table: (camera, file) pairs (a
    # tuple, not a dict: models are hashed as cache keys)
    handeye: tuple[tuple[str, Path], ...] = ()


def _joint(path: Path, index: int, row) -> JointSpec:
    where = f"joints[{index}]"
    if not isinstance(row, dict):
        raise fail(path, where, "each joint must be a mapping")
    name = row.get("name")
    if not isinstance(name, str) or not name:
        raise fail(path, where, "'name' must be a non-empty string")
    where = f"joints[{index}] ({name})"
    jtype = row.get("type")
    if jtype not in JOINT_TYPES:
        raise fail(path, where, f"'type' must be one of {', '.join(JOINT_TYPES)}, got {jtype!r}")
    lower_key, upper_key = LIMIT_KEYS[jtype]
    unknown_keys(path, where, row, (*ROW_KEYS, lower_key, upper_key))
    sign = number(path, where, row, "sign")
    if sign not in (1.0, -1.0):
        raise fail(path, where, f"'sign' must be 1 or -1, got {row['sign']!r}")
    lower = number(path, where, row, lower_key)
    upper = number(path, where, row, upper_key)
    if lower > upper:
        raise fail(path, where, f"'{lower_key}' ({lower:g}) is greater than '{upper_key}' ({upper:g})")
    to_si = math.radians if jtype == "revolute" else (lambda mm: mm / 1000.0)
    return JointSpec(
        name=name,
        type=jtype,
        theta=math.radians(number(path, where, row, "theta_offset_deg")),
        sign=sign,
        d=number(path, where, row, "d_mm") / 1000.0,
        a=number(path, where, row, "a_mm") / 1000.0,
        alpha=math.radians(number(path, where, row, "alpha_deg")),
        lower=to_si(lower),
        upper=to_si(upper),
    )


def _ik(path: Path, section, joints: tuple[JointSpec, ...]) -> IKScales:
    if not isinstance(section, dict):
        raise fail(path, "ik", "must be a mapping")
    unknown_keys(path, "ik", section, IK_KEYS)
    names = [j.name for j in joints]

    def joint_index(key: str) -> int:
        if key not in section:
            raise fail(path, "ik", f"missing key '{key}'")
        if section[key] not in names:
            raise fail(path, "ik", f"'{key}' names no joint: {section[key]!r} (joints: {', '.join(names)})")
        return names.index(section[key])

    travel = joint_index("travel_joint")
    if joints[travel].type != "prismatic":
        raise fail(path, "ik", f"'travel_joint' must be a prismatic joint, '{joints[travel].name}' is not")
    scales = {}
    for key in ("scale_position_mm", "scale_orientation_deg", "scale_travel_axis_deg", "scale_straight_wrist_deg"):
        value = number(path, "ik", section, key)
        if value <= 0:
            raise fail(path, "ik", f"'{key}' must be positive, got {value:g}")
        scales[key] = value
    return IKScales(
        travel_joint=travel,
        straight_wrist_joint=joint_index("straight_wrist_joint"),
        position_m=scales["scale_position_mm"] / 1000.0,
        orientation_rad=math.radians(scales["scale_orientation_deg"]),
        travel_axis_rad=math.radians(scales["scale_travel_axis_deg"]),
        straight_wrist_rad=math.radians(scales["scale_straight_wrist_deg"]),
    )


ACTUATOR_KINDS = ("stepper", "dynamixel")
# Physically sensible bounds for an actuator of this arm: its fastest joint, an XC430 without
# load, turns at about 640 deg/s; no joint here accelerates near 20,000 deg/s^2 (or mm/s^2).
MAX_SPEED = {"deg": 720.0, "mm": 2000.0}
MAX_ACCEL = {"deg": 20000.0, "mm": 20000.0}
# and none reaches its acceleration limit in under a millisecond
MAX_JERK = {"deg": 2.0e7, "mm": 2.0e7}
# and no actuator of it holds more than a few hundred N m (or N)
STALL_KEY = {"deg": "stall_torque_nm", "mm": "stall_force_n"}
CONTACT_KEY = {"deg": "contact_torque_nm", "mm": "contact_force_n"}
MAX_STALL = {"deg": 500.0, "mm": 5000.0}


def _actuators(path: Path, section, joints: tuple[JointSpec, ...]) -> tuple[ActuatorSpec, ...]:
    if not isinstance(section, dict):
        raise fail(path, "actuators", "must be a mapping of joint name to actuator")
    unknown_keys(path, "actuators", section, [j.name for j in joints])
    out = []
    for j in joints:
        where = f"actuators.{j.name}"
        a = section.get(j.name)
        if not isinstance(a, dict):
            raise fail(path, "actuators", f"missing actuator for joint '{j.name}'")
        unit = "deg" if j.type == "revolute" else "mm"
        speed_key, accel_key, jerk_key = f"max_speed_{unit}_s", f"max_accel_{unit}_s2", f"max_jerk_{unit}_s3"
        stall_key, contact_key = STALL_KEY[unit], CONTACT_KEY[unit]
        unknown_keys(path, where, a, ("kind", "model", speed_key, accel_key, jerk_key, stall_key, contact_key))
        to_si = math.radians if j.type == "revolute" else (lambda mm: mm / 1000.0)
        kind = text(path, where, a, "kind", ACTUATOR_KINDS)
        stall = number(path, where, a, stall_key, low=1e-3, high=MAX_STALL[unit])
        if contact_key in a and kind == "stepper":
            raise fail(path, where, f"'{contact_key}': a stepper reports no load to watch")
        out.append(
            ActuatorSpec(
                kind,
                text(path, where, a, "model"),
                to_si(number(path, where, a, speed_key, low=1e-6, high=MAX_SPEED[unit])),
                to_si(number(path, where, a, accel_key, low=1e-6, high=MAX_ACCEL[unit])),
                to_si(number(path, where, a, jerk_key, low=1e-6, high=MAX_JERK[unit])),
                stall,
                number(path, where, a, contact_key, low=1e-3, high=stall, default=math.inf),
            )
        )
    return tuple(out)


def _gripper(path: Path, g) -> GripperSpec:
    if not isinstance(g, dict):
        raise fail(path, "gripper", "must be a mapping")
    keys = (
        "opening_mm",
        "band_contact_length_mm",
        "finger_height_mm",
        "finger_model",
        "band_model",
        "band_gearing",
        "mount_roll_deg",
        "finger_mm_per_rad",
        "band_roller_radius_mm",
    )
    unknown_keys(path, "gripper", g, keys)
    return GripperSpec(
        opening_m=number(path, "gripper", g, "opening_mm", low=1) / 1000,
        band_contact_length_m=number(path, "gripper", g, "band_contact_length_mm", low=1) / 1000,
        finger_height_m=number(path, "gripper", g, "finger_height_mm", low=1) / 1000,
        finger_model=text(path, "gripper", g, "finger_model"),
        band_model=text(path, "gripper", g, "band_model"),
        band_gearing=number(path, "gripper", g, "band_gearing", low=1e-6),
        mount_roll=math.radians(number(path, "gripper", g, "mount_roll_deg")) if "mount_roll_deg" in g else 0.0,
        finger_m_per_rad=number(path, "gripper", g, "finger_mm_per_rad", low=1e-6) / 1000,
        band_m_per_rad=number(path, "gripper", g, "band_gearing", low=1e-6)
        * number(path, "gripper", g, "band_roller_radius_mm", low=1e-6)
        / 1000,
    )


@dataclass(frozen=True)
class BusServo:
    name: str
    id: int
    model: str
    mode: int
    scale: float  # joint unit (m or rad) per radian of the servo


@dataclass(frozen=True)
class BusSpec:
    baud: int
    servos: tuple[BusServo, ...]

    def servo(self, name: str) -> BusServo:
        return next(s for s in self.servos if s.name == name)


GRIPPER_SERVOS = ("finger_left", "finger_right", "band_left", "band_right")


@dataclass(frozen=True)
class StepperJoint:
    name: str
    axis: int
    steps_per_rev: int  # of the joint: pulses per motor turn x gearbox x belt


@dataclass(frozen=True)
class StepperSpec:
    baud: int
    joints: tuple[StepperJoint, ...]


def _entries(path: Path, section: str, doc, key: str, fields: tuple[str, ...], names):
    """A section of the form {baud, KEY: {name: {fields}}}: (name, where, entry) for each,
    every name among `names` and every entry a mapping of known fields."""
    if not isinstance(doc, dict):
        raise fail(path, section, "must be a mapping")
    unknown_keys(path, section, doc, ("baud", key))
    entries = doc.get(key)
    if not isinstance(entries, dict) or not entries:
        raise fail(path, section, f"'{key}' must map names to {{{', '.join(fields)}}}")
    for name, e in entries.items():
        where = f"{section}.{key}.{name}"
        if name not in names:
            raise fail(path, where, f"not one of {', '.join(names)}")
        if not isinstance(e, dict):
            raise fail(path, where, "must be a mapping")
        unknown_keys(path, where, e, fields)
        yield name, where, e


def _steppers(path: Path, st, joints: tuple[JointSpec, ...]) -> StepperSpec:
    out = []
    for name, where, e in _entries(
        path, "steppers", st, "joints", ("axis", "pulses_per_motor_rev", "gearbox", "belt"), [j.name for j in joints]
    ):
        steps = (
            number(path, where, e, "pulses_per_motor_rev", low=1)
            * number(path, where, e, "gearbox", low=1e-6)
            * number(path, where, e, "belt", low=1e-6)
        )
        out.append(StepperJoint(name, int(number(path, where, e, "axis", low=0, high=1)), int(round(steps))))
    if len({j.axis for j in out}) != len(out):
        raise fail(path, "steppers", "two joints on one axis")
    return StepperSpec(int(number(path, "steppers", st, "baud", low=9600)), tuple(out))


def _bus(path: Path, b, joints: tuple[JointSpec, ...], gripper: GripperSpec) -> BusSpec:
    from ..devices.hw.dynamixel_tables import MODELS

    known = {j.name: j for j in joints}
    out, ids = [], set()
    for name, where, e in _entries(
        path, "bus", b, "servos", ("id", "model", "mode", "mm_per_rad"), [*known, *GRIPPER_SERVOS]
    ):
        dxl_id = int(number(path, where, e, "id", low=0, high=252))
        if dxl_id in ids:
            raise fail(path, where, f"id {dxl_id} is used twice")
        ids.add(dxl_id)
        model = text(path, where, e, "model", tuple(MODELS))
        mode = int(number(path, where, e, "mode"))
        if mode not in MODELS[model].modes:
            raise fail(path, where, f"{model} has no operating mode {mode} (it has {MODELS[model].modes})")
        if "mm_per_rad" in e:
            scale = number(path, where, e, "mm_per_rad", low=1e-6) / 1000
        elif name.startswith("finger_"):
            scale = gripper.finger_m_per_rad
        elif name.startswith("band_"):
            scale = gripper.band_m_per_rad
        elif known[name].type == "prismatic":
            raise fail(path, where, "a prismatic joint needs mm_per_rad")
        else:
            scale = 1.0
        out.append(BusServo(name, dxl_id, model, mode, scale))
    return BusSpec(int(number(path, "bus", b, "baud", low=9600)), tuple(out))


def _mount_gripper(path: Path, joints: tuple[JointSpec, ...], roll: float) -> tuple[JointSpec, ...]:
    """The tool frame is the last DH frame turned by the gripper's mounting roll about its z.
    For a last row with a = 0 and alpha = 0, Rz(theta) Tz(d) Rz(roll) = Rz(theta + roll) Tz(d):
    the roll folds into that row's theta offset, and every consumer of the chain (native
    kinematics, dexterity, URDF, MJCF) sees the mounted gripper."""
    if roll == 0.0:
        return joints
    last = joints[-1]
    if last.type != "revolute" or abs(last.a) > 1e-12 or abs(last.alpha) > 1e-12:
        raise fail(
            path, "gripper.mount_roll_deg", "needs a last joint that is revolute with a_mm = 0 and alpha_deg = 0"
        )
    return (*joints[:-1], replace(last, theta=last.theta + roll))


def read_robot_model(path: Path) -> RobotModel:
    """Parse and validate a robot file; every problem is a ConfigError naming file, row and field."""
    path = Path(path)
    doc = read_yaml_mapping(path, "robot file")
    keys = ("name", "joints", "ik", "actuators", "gripper", "bus", "steppers", "nominal", "handeye")
    unknown_keys(path, "top level", doc, keys)
    rows = doc.get("joints")
    if not isinstance(rows, list) or len(rows) != 6:
        count = len(rows) if isinstance(rows, list) else "no"
        raise fail(path, "joints", f"the arm needs a list of 6 joints, found {count}")
    joints = tuple(_joint(path, i, row) for i, row in enumerate(rows))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise fail(path, "joints", "joint names must be unique")
    for key in ("ik", "actuators", "gripper", "bus", "steppers"):
        if key not in doc:
            raise fail(path, "top level", f"missing key '{key}'")
    gripper = _gripper(path, doc["gripper"])
    return RobotModel(
        name=text(path, "top level", doc, "name") if "name" in doc else path.stem,
        joints=_mount_gripper(path, joints, gripper.mount_roll),
        ik=_ik(path, doc["ik"], joints),
        actuators=_actuators(path, doc["actuators"], joints),
        gripper=gripper,
        bus=_bus(path, doc["bus"], joints, gripper),
        steppers=_steppers(path, doc["steppers"], joints),
        source=path,
        nominal=_nominal(path, doc),
        handeye=_handeye(path, doc),
    )


HANDEYE_CAMERAS = ("eye-in-hand", "eye-to-hand")


def _handeye(path: Path, doc) -> tuple[tuple[str, Path], ...]:
    """The hand-eye results a calibration solved with this table (relative to this file)."""
    if "handeye" not in doc:
        return ()
    m = doc["handeye"]
    if not isinstance(m, dict) or not m:
        raise fail(path, "handeye", "must map a camera (eye-in-hand, eye-to-hand) to its hand-eye result file")
    unknown_keys(path, "handeye", m, HANDEYE_CAMERAS)
    out = {}
    for camera in m:
        out[camera] = path.parent / text(path, "handeye", m, camera)
        if not out[camera].is_file():
            raise fail(path, f"handeye.{camera}", f"{out[camera]} does not exist")
    return tuple(out.items())


def _nominal(path: Path, doc) -> Path | None:
    """The nominal file a calibrated one was solved from (relative to the calibrated file)."""
    if "nominal" not in doc:
        return None
    nominal = path.parent / text(path, "top level", doc, "nominal")
    if not nominal.is_file():
        raise fail(path, "nominal", f"{nominal} does not exist (the robot file this one was calibrated from)")
    if nominal.resolve() == path.resolve():
        raise fail(path, "nominal", "names this file itself")
    return nominal
