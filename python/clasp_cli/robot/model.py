"""Reading and validating calib/robot.yaml into a RobotModel (SI units)."""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..errors import ConfigError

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
class RobotModel:
    name: str
    joints: tuple[JointSpec, ...]
    ik: IKScales
    source: Path


def _fail(path: Path, where: str, message: str) -> ConfigError:
    return ConfigError(f"{path}: {where}: {message}")


def _unknown_keys(path: Path, where: str, given: dict, allowed) -> None:
    for key in given:
        if key not in allowed:
            near = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise _fail(path, where, f"unknown key '{key}'{hint}")


def _number(path: Path, where: str, mapping: dict, key: str) -> float:
    if key not in mapping:
        raise _fail(path, where, f"missing key '{key}'")
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(path, where, f"'{key}' must be a finite number, got {value!r}")
    return float(value)


def _joint(path: Path, index: int, row) -> JointSpec:
    where = f"joints[{index}]"
    if not isinstance(row, dict):
        raise _fail(path, where, "each joint must be a mapping")
    name = row.get("name")
    if not isinstance(name, str) or not name:
        raise _fail(path, where, "'name' must be a non-empty string")
    where = f"joints[{index}] ({name})"
    jtype = row.get("type")
    if jtype not in JOINT_TYPES:
        raise _fail(path, where, f"'type' must be one of {', '.join(JOINT_TYPES)}, got {jtype!r}")
    lower_key, upper_key = LIMIT_KEYS[jtype]
    _unknown_keys(path, where, row, (*ROW_KEYS, lower_key, upper_key))
    sign = _number(path, where, row, "sign")
    if sign not in (1.0, -1.0):
        raise _fail(path, where, f"'sign' must be 1 or -1, got {row['sign']!r}")
    lower = _number(path, where, row, lower_key)
    upper = _number(path, where, row, upper_key)
    if lower > upper:
        raise _fail(path, where, f"'{lower_key}' ({lower:g}) is greater than '{upper_key}' ({upper:g})")
    to_si = math.radians if jtype == "revolute" else (lambda mm: mm / 1000.0)
    return JointSpec(
        name=name,
        type=jtype,
        theta=math.radians(_number(path, where, row, "theta_offset_deg")),
        sign=sign,
        d=_number(path, where, row, "d_mm") / 1000.0,
        a=_number(path, where, row, "a_mm") / 1000.0,
        alpha=math.radians(_number(path, where, row, "alpha_deg")),
        lower=to_si(lower),
        upper=to_si(upper),
    )


def _ik(path: Path, section, joints: tuple[JointSpec, ...]) -> IKScales:
    if not isinstance(section, dict):
        raise _fail(path, "ik", "must be a mapping")
    _unknown_keys(path, "ik", section, IK_KEYS)
    names = [j.name for j in joints]

    def joint_index(key: str) -> int:
        if key not in section:
            raise _fail(path, "ik", f"missing key '{key}'")
        if section[key] not in names:
            raise _fail(path, "ik", f"'{key}' names no joint: {section[key]!r} (joints: {', '.join(names)})")
        return names.index(section[key])

    travel = joint_index("travel_joint")
    if joints[travel].type != "prismatic":
        raise _fail(path, "ik", f"'travel_joint' must be a prismatic joint, '{joints[travel].name}' is not")
    scales = {}
    for key in ("scale_position_mm", "scale_orientation_deg", "scale_travel_axis_deg", "scale_straight_wrist_deg"):
        value = _number(path, "ik", section, key)
        if value <= 0:
            raise _fail(path, "ik", f"'{key}' must be positive, got {value:g}")
        scales[key] = value
    return IKScales(
        travel_joint=travel,
        straight_wrist_joint=joint_index("straight_wrist_joint"),
        position_m=scales["scale_position_mm"] / 1000.0,
        orientation_rad=math.radians(scales["scale_orientation_deg"]),
        travel_axis_rad=math.radians(scales["scale_travel_axis_deg"]),
        straight_wrist_rad=math.radians(scales["scale_straight_wrist_deg"]),
    )


def read_robot_model(path: Path) -> RobotModel:
    """Parse and validate a robot file; every problem is a ConfigError naming file, row and field."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: robot file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}".splitlines()[0]) from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: the robot file must be a mapping with 'name', 'joints' and 'ik'")
    _unknown_keys(path, "top level", doc, ("name", "joints", "ik"))
    rows = doc.get("joints")
    if not isinstance(rows, list) or len(rows) != 6:
        count = len(rows) if isinstance(rows, list) else "no"
        raise _fail(path, "joints", f"the arm needs a list of 6 joints, found {count}")
    joints = tuple(_joint(path, i, row) for i, row in enumerate(rows))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise _fail(path, "joints", "joint names must be unique")
    if "ik" not in doc:
        raise _fail(path, "top level", "missing key 'ik'")
    return RobotModel(name=str(doc.get("name", path.stem)), joints=joints, ik=_ik(path, doc["ik"], joints), source=path)
