"""`clasp fk` and `clasp ik`: the kinematics at the command line.

Joint values and positions are given in degrees and millimetres (the robot file's units);
--si switches both to radians and metres.
"""

from __future__ import annotations

import math

import click
import numpy as np
from rich.table import Table

from ..robot import load_robot
from ..robot.targets import tool_target
from .options import json_option, robot_option
from .output import emit_json, stdout

# Negative numbers are values here, not options.
NUMBERS_MAY_BE_NEGATIVE = {"ignore_unknown_options": True}


def _to_si(robot, values) -> np.ndarray:
    scale = [math.radians(1.0) if j.type == "revolute" else 1e-3 for j in robot.model.joints]
    return np.asarray(values, float) * np.array(scale)


def _from_si(robot, q) -> list[float]:
    return [math.degrees(v) if j.type == "revolute" else v * 1e3 for v, j in zip(q, robot.model.joints)]


def _units(robot, si: bool) -> list[str]:
    return [("rad" if si else "deg") if j.type == "revolute" else ("m" if si else "mm") for j in robot.model.joints]


def _pose_dict(T: np.ndarray, si: bool) -> dict:
    k = 1.0 if si else 1000.0
    return {
        "position_m" if si else "position_mm": [float(v) * k for v in T[:3, 3]],
        "x_axis": T[:3, 0].tolist(),
        "y_axis": T[:3, 1].tolist(),
        "z_axis": T[:3, 2].tolist(),
    }


@click.command("fk", context_settings=NUMBERS_MAY_BE_NEGATIVE)
@click.argument("q", nargs=6, type=float)
@click.option("--si", is_flag=True, help="Joint values in rad and m instead of deg and mm.")
@json_option
@robot_option
def fk_command(q, si, as_json, robot_file):
    """Tool pose for joint values Q1..Q6 (deg for revolute joints, mm for the extension).

    Example: clasp fk 0 0 0 0 0 0   (TCP at -36.69, 0, 1169.03 mm)
    """
    robot = load_robot(robot_file)
    q_si = np.asarray(q, float) if si else _to_si(robot, q)
    T = robot.fk(q_si)
    pose = _pose_dict(T, si)
    if as_json:
        emit_json({"q": list(q), "units": _units(robot, si), **pose})
        return
    unit = "m" if si else "mm"
    table = Table(title="tool pose T_base_tool", show_header=True)
    for col in ("", "x", "y", "z"):
        table.add_column(col, justify="right")
    table.add_row(f"position [{unit}]", *(f"{v:.3f}" if not si else f"{v:.6f}" for v in pose[f"position_{unit}"]))
    for name in ("x_axis", "y_axis", "z_axis"):
        table.add_row(name, *(f"{v:+.5f}" for v in pose[name]))
    stdout.print(table)


@click.command("ik", context_settings=NUMBERS_MAY_BE_NEGATIVE)
@click.argument("xyz", nargs=3, type=float)
@click.option("--approach", nargs=3, type=float, required=True, help="Approach axis z_T (any length).")
@click.option(
    "--roll",
    type=float,
    default=0.0,
    show_default=True,
    help="Roll about z_T (deg; rad with --si). 0: finger closure axis horizontal.",
)
@click.option(
    "--mode",
    type=click.Choice(["pose", "task"]),
    default="pose",
    show_default=True,
    help="pose: reach the pose exactly; task: the published weighted least squares (docs/robot.md).",
)
@click.option("--si", is_flag=True, help="Position in m and roll in rad (joints printed in rad and m).")
@json_option
@robot_option
def ik_command(xyz, approach, roll, mode, si, as_json, robot_file):
    """Joint values that put the TCP at X Y Z (mm) with the given approach axis and roll.

    Example: clasp ik 900 0 700 --approach 1 0 0 --roll 0 --mode task
    """
    robot = load_robot(robot_file)
    p = np.asarray(xyz, float) * (1.0 if si else 1e-3)
    T = tool_target(p, approach, roll if si else math.radians(roll))
    res = robot.ik(T, mode=mode)
    q_out = list(map(float, res.q)) if si else _from_si(robot, res.q)
    out = {
        "success": bool(res.success),
        "reason": res.reason,
        "mode": mode,
        "q": q_out,
        "units": _units(robot, si),
        "position_error_mm": res.position_error_m * 1e3,
        "orientation_error_deg": math.degrees(res.orientation_error_rad),
        "cost": res.cost,
        "iterations": res.iterations,
        "starts": res.starts,
    }
    if as_json:
        emit_json(out)
    else:
        table = Table(title=f"IK ({mode} mode): {'reached' if res.success else 'NOT reached: ' + res.reason}")
        table.add_column("joint")
        table.add_column("value", justify="right")
        for name, v, u in zip(robot.names, q_out, out["units"]):
            table.add_row(name, f"{v:.4f} {u}")
        table.add_row("position error", f"{out['position_error_mm']:.4g} mm")
        table.add_row("orientation error", f"{out['orientation_error_deg']:.4g} deg")
        stdout.print(table)
    if not res.success:
        raise SystemExit(1)
