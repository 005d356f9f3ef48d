"""`clasp robot show|urdf`: the robot model as a table, or exported."""

from __future__ import annotations

import math
from pathlib import Path

import click
from rich.table import Table

from ..robot import load_robot
from ..robot.urdf import robot_urdf
from .options import json_option, robot_option
from .output import emit_json, stderr, stdout


@click.group("robot")
def robot_group():
    """The robot model of calib/robot.yaml."""


@robot_group.command("show")
@json_option
@robot_option
def show(as_json, robot_file):
    """Print the DH table and joint limits (robot file units: mm, deg)."""
    robot = load_robot(robot_file)
    rows = []
    for j in robot.model.joints:
        rev = j.type == "revolute"
        to_unit = math.degrees if rev else (lambda v: v * 1e3)
        rows.append(
            {
                "name": j.name,
                "type": j.type,
                "theta_offset_deg": math.degrees(j.theta),
                "sign": j.sign,
                "d_mm": j.d * 1e3,
                "a_mm": j.a * 1e3,
                "alpha_deg": math.degrees(j.alpha),
                "lower": to_unit(j.lower),
                "upper": to_unit(j.upper),
                "limit_unit": "deg" if rev else "mm",
            }
        )
    if as_json:
        emit_json({"name": robot.model.name, "source": str(robot.model.source), "joints": rows})
        return
    table = Table(title=f"{robot.model.name}  ({robot.model.source})")
    for col in ("#", "joint", "type", "theta off [deg]", "sign", "d [mm]", "a [mm]", "alpha [deg]", "range"):
        table.add_column(col, justify="right" if col not in ("joint", "type") else "left")
    for i, r in enumerate(rows, 1):
        table.add_row(
            str(i),
            r["name"],
            r["type"],
            f"{r['theta_offset_deg']:g}",
            f"{r['sign']:+g}",
            f"{r['d_mm']:g}",
            f"{r['a_mm']:g}",
            f"{r['alpha_deg']:g}",
            f"[{r['lower']:g}, {r['upper']:g}] {r['limit_unit']}",
        )
    stdout.print(table)


@robot_group.command("urdf")
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Write here instead of stdout.")
@robot_option
def urdf(out, robot_file):
    """Export the arm as URDF (kinematics and limits).

    Example: clasp robot urdf --out clasp.urdf
    """
    write_or_print(robot_urdf(load_robot(robot_file).model), out)


def write_or_print(text: str, out: str | None) -> None:
    if out:
        Path(out).write_text(text)
        stderr.print(f"wrote {out}")
    else:
        click.echo(text, nl=False)


@robot_group.command("mjcf")
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Write here instead of stdout.")
@robot_option
def mjcf(out, robot_file):
    """Export the arm and gripper as MJCF (MuJoCo), with position servos on every joint.

    Example: clasp robot mjcf --out clasp.xml
    """
    from ..sim.mjcf import robot_mjcf

    write_or_print(robot_mjcf(load_robot(robot_file).model), out)
