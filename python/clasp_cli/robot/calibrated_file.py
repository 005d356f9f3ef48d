"""Writing a calibrated robot file beside the nominal one: the nominal file's text with the
DH rows, and the gearing of the belts a calibration measured, replaced; every changed value
commented with its uncertainty and where it came from; `nominal:` naming the file it was
solved from (the simulator builds its arm from that one, sim/kinematic_error.py).

The nominal text is kept line for line elsewhere, so the calibrated file reads like the file a
person wrote, and a diff against the nominal shows the calibration and nothing else.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..errors import ClaspError
from .model import RobotModel

ROW_FIELDS = ("theta_offset_deg", "d_mm", "a_mm", "alpha_deg")


@dataclass(frozen=True)
class Change:
    joint: str
    key: str  # a DH row key (ROW_FIELDS), or "gain"
    value: float  # the new value in the file's unit; for a gain, the new joint gain (1 + correction)
    sigma: float  # in the same unit (for a gain: of the gain)


def _number(v: float) -> str:
    return f"{v:.4f}".rstrip("0").rstrip(".") if abs(v) > 1e-12 else "0"


def _row_value(model: RobotModel, i: int, key: str) -> float:
    j = model.joints[i]
    if key == "theta_offset_deg":  # the gripper's mounting roll is folded into the last row's theta
        roll = model.gripper.mount_roll if i == len(model.joints) - 1 else 0.0
        return math.degrees(j.theta - roll)
    if key == "alpha_deg":
        return math.degrees(j.alpha)
    return (j.d if key == "d_mm" else j.a) * 1000


def changes(nominal: RobotModel, calibrated: RobotModel, gain, sigmas: dict[tuple[str, str], float]) -> list[Change]:
    """What differs between two tables (values in the file's units), with the sigmas given by
    (joint, key) in those units."""
    out = []
    for i, j in enumerate(nominal.joints):
        for key in ROW_FIELDS:
            new, old = _row_value(calibrated, i, key), _row_value(nominal, i, key)
            if abs(new - old) > 1e-9:
                out.append(Change(j.name, key, new, sigmas.get((j.name, key), float("nan"))))
        if abs(gain[i] - 1.0) > 1e-12:
            out.append(Change(j.name, "gain", float(gain[i]), sigmas.get((j.name, "gain"), float("nan"))))
    return out


def _replace_row(text: str, joint: str, key: str, value: float) -> str:
    row = re.compile(rf"^(\s*- \{{name: {re.escape(joint)},.*?\b{key}: )(-?[0-9.eE+-]+)", re.M)
    new, n = row.subn(lambda m: m.group(1) + _number(value), text, count=1)
    if n != 1:
        raise ValueError(f"no row for joint {joint} with {key} in the nominal file")
    return new


def _replace_belt(text: str, model: RobotModel, joint: str, gain: float) -> str:
    """A joint that turns `gain` times as far as the file says per step: its belt (a stepper
    joint) or its mm_per_rad (the extension's servo) takes the correction."""
    if joint in {s.name for s in model.steppers.joints}:
        pattern, scale = rf"^(\s*{re.escape(joint)}:\s*\{{[^}}]*\bbelt: )(-?[0-9.eE+-]+)", 1 / gain
    else:
        pattern, scale = rf"^(\s*{re.escape(joint)}:\s*\{{[^}}]*\bmm_per_rad: )(-?[0-9.eE+-]+)", gain
    rx = re.compile(pattern, re.M)
    m = rx.search(text)
    if m is None:
        raise ValueError(f"no gearing line for joint {joint} in the nominal file")
    value = float(m.group(2)) * scale
    return text[: m.start(2)] + f"{value:.6f}" + text[m.end(2) :]


def _comment(c: Change) -> str:
    known = not math.isnan(c.sigma)
    if c.key == "gain":
        sigma = f" (1 sigma {c.sigma * 1e6:.0f} ppm)" if known else ""
        return f"#   {c.joint} turns x{c.value:.6f} of what its gearing said{sigma}"
    sigma = f" (1 sigma {c.sigma:.4f} {c.key.rsplit('_', 1)[1]})" if known else ""
    return f"#   {c.joint}.{c.key} = {_number(c.value)}{sigma}"


def write_calibrated(
    nominal: RobotModel,
    calibrated: RobotModel,
    gain,
    sigmas,
    path: Path,
    source: str,
    held: list[str],
    handeye: dict[str, Path] | None = None,
) -> list[Change]:
    """Write the calibrated file at `path` (atomically), naming the hand-eye results solved with
    it (camera -> file); returns what changed."""
    text = Path(nominal.source).read_text()
    found = changes(nominal, calibrated, gain, sigmas)
    last = nominal.joints[-1].name
    if nominal.gripper.mount_roll and any(c.joint == last and c.key in ("a_mm", "alpha_deg") for c in found):
        raise ClaspError(
            f"the calibration changed {last}'s a or alpha, which the gripper's mounting roll needs at 0 "
            "(robot/model.py _mount_gripper): no camera capture determines that row; hold it"
        )
    for c in found:
        text = (
            _replace_belt(text, nominal, c.joint, c.value)
            if c.key == "gain"
            else _replace_row(text, c.joint, c.key, c.value)
        )
    here = Path(path).resolve().parent
    rel = os.path.relpath(Path(nominal.source).resolve(), here)
    mounts = [f"  {camera}: {os.path.relpath(Path(f).resolve(), here)}" for camera, f in (handeye or {}).items()]
    head = [
        f"# Calibrated by `clasp calib kinematics` from {source}",
        f"# on {datetime.now(timezone.utc).isoformat(timespec='seconds')}; the nominal table is {rel}.",
        "# Changed values (the rest are the nominal file's):",
        *[_comment(c) for c in found],
        "# Held at the nominal value (these captures do not determine them):",
        *[f"#   {', '.join(held[k : k + 4])}" for k in range(0, len(held), 4)],
        f"nominal: {rel}",
        *(
            [
                "# the hand-eye results solved with this table (they replace the site's mounts' with --robot):",
                "handeye:",
            ]
            + mounts
            if mounts
            else []
        ),
        "",
    ]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(head) + text)
    tmp.replace(path)
    return found
