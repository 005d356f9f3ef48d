"""`clasp dexterity`: workspace and orientation dexterity maps (docs/robot.md)."""

from __future__ import annotations

import math
import time

import click
import numpy as np
from rich.table import Table

from ..errors import InputError
from ..report.dexterity_figure import dexterity_figure, disc_figure, disc_raster
from ..robot import load_robot
from ..robot.dexterity import (
    DexteritySettings,
    achievable,
    compute_map,
    convergence_uncertainty_pp,
    default_marks,
    lambert_disc,
    lambert_disc_inverse,
    neutral_axis,
    summarise,
)
from .kinematics import NUMBERS_MAY_BE_NEGATIVE
from .options import robot_option, run_outputs
from .output import counted_progress, emit_json, stderr, stdout
from .runs import new_run_dir, write_json

SUMMARY_ROWS = [
    ("volume_m3", "workspace volume", "m³", 3),
    ("reach_neutral_min_mm", "reach from pivot, neutral wrist: min", "mm", 1),
    ("reach_neutral_max_mm", "reach from pivot, neutral wrist: max", "mm", 1),
    ("reach_min_mm", "reach from pivot, wrist articulated: min", "mm", 1),
    ("reach_max_mm", "reach from pivot, wrist articulated: max", "mm", 1),
    ("rho_median", "rho median (volume-weighted)", "", 3),
    ("rho_q1", "rho first quartile", "", 3),
    ("rho_q3", "rho third quartile", "", 3),
    ("frac_rho_gt_20", "volume share with rho > 0.2", "", 3),
    ("region_inner_mean", "mean rho, inner band", "", 3),
    ("region_low_mean", "mean rho, below the low-Z line", "", 3),
    ("rho_uncertainty_pp", "rho sampling uncertainty (RMS)", "pp", 2),
    ("cells_reachable", "reachable cells", "", 0),
    ("seconds", "map time", "s", 1),
]


def settings_from(grid_mm, directions, wrist_step_deg, threads) -> DexteritySettings:
    return DexteritySettings(
        grid_m=grid_mm / 1000, directions=directions, wrist_step_rad=math.radians(wrist_step_deg), threads=threads
    )


def parse_marks(marks) -> list[tuple[float, float]]:
    out = []
    for text in marks:
        try:
            r, z = (float(v) for v in text.split(","))
        except ValueError:
            raise InputError(f"--mark takes R,Z in mm (e.g. 900,800), got {text!r}") from None
        out.append((r / 1000, z / 1000))
    if len(out) > 8:
        raise InputError("at most 8 --mark positions")
    return out


def run_map(robot, settings, label: str, quiet: bool):
    """The map with a progress bar on stderr, its summary and its sampling uncertainty."""
    t0 = time.perf_counter()
    with counted_progress(label, "cells", disable=quiet) as bar:
        task = bar.add_task("map", total=None)
        m = compute_map(robot, settings, progress=lambda done, total: bar.update(task, completed=done, total=total))
    seconds = time.perf_counter() - t0
    return m, seconds


def disc_for(robot, settings, r_m, z_m):
    """S(P) rasterised on the disc, and where the vertical and the radial direction land on it."""
    xy, inside = disc_raster()
    centre = neutral_axis(robot, r_m, z_m)
    dirs = lambert_disc_inverse(xy[inside], centre)
    marks = lambert_disc(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), centre)
    landmarks = {name: tuple(p) for name, p in zip(("vertical", "radial"), marks) if np.hypot(*p) > 0.05}
    return achievable(robot, r_m, z_m, dirs, settings), inside, landmarks


def rho_at(robot, settings, r_m, z_m) -> float:
    from .. import _native

    return float(achievable(robot, r_m, z_m, _native.fibonacci_hemisphere(settings.directions), settings).mean())


def print_summaries(columns: list[tuple[str, dict]]) -> None:
    table = Table(title="orientation dexterity")
    table.add_column("quantity")
    for name, _ in columns:
        table.add_column(name, justify="right")
    for key, label, unit, digits in SUMMARY_ROWS:
        cells = []
        for _, s in columns:
            v = s.get(key)
            cells.append("—" if v is None else f"{v:.{digits}f} {unit}".strip())
        table.add_row(label, *cells)
    stdout.print(table)


common = [
    click.option("--grid-mm", type=float, default=25.0, show_default=True, help="Cross-section cell size."),
    click.option("--directions", type=int, default=4000, show_default=True, help="Cluster-axis directions over RP^2."),
    click.option(
        "--wrist-step-deg",
        type=float,
        default=1.5,
        show_default=True,
        help="Sampling step of wrist roll and pitch when solving for alignment.",
    ),
    click.option("--threads", type=int, default=0, show_default=True, help="Worker threads (0: all cores)."),
    robot_option,
    run_outputs,
]


def with_common(f):
    for option in reversed(common):
        f = option(f)
    return f


@click.group("dexterity", invoke_without_command=True)
@with_common
@click.option(
    "--mark", "marks", multiple=True, metavar="R,Z", help="Position to show S(P) at, mm (repeatable, up to 3 drawn)."
)
@click.option(
    "--compare",
    "compare_file",
    type=click.Path(dir_okay=False, exists=True),
    default=None,
    help="A second robot file: both summaries side by side, both maps in one figure.",
)
@click.option(
    "--inner-mm",
    type=float,
    default=1000.0,
    show_default=True,
    help="Inner band: min reach to this distance from the pivot.",
)
@click.option("--low-z-mm", type=float, default=400.0, show_default=True, help="Low region: below this Z.")
@click.pass_context
def dexterity_group(
    ctx,
    grid_mm,
    directions,
    wrist_step_deg,
    threads,
    robot_file,
    out,
    name,
    as_json,
    marks,
    compare_file,
    inner_mm,
    low_z_mm,
):
    """Reachable cross-section and orientation dexterity rho(P) of the arm.

    Writes map.npz (per cell R, Z, reachable, rho), summary.json and dexterity.png.
    Example: clasp dexterity --grid-mm 25 --directions 4000
    """
    if ctx.invoked_subcommand:
        return
    settings = settings_from(grid_mm, directions, wrist_step_deg, threads)
    robots = [("robot", load_robot(robot_file))]
    if compare_file:
        robots.append(("compare", load_robot(compare_file)))
    folder = new_run_dir("dexterity", out, name, ctx.params)
    maps, summaries = [], []
    for label, robot in robots:
        m, seconds = run_map(robot, settings, f"{robot.model.name} ({label})", quiet=False)
        summary = summarise(robot, m, inner_mm=inner_mm, low_z_mm=low_z_mm)
        conv = convergence_uncertainty_pp(robot, m)
        summary.update(
            {
                "rho_uncertainty_pp": conv["rms_pp"],
                "rho_uncertainty": conv,
                "seconds": seconds,
                "robot_file": str(robot.model.source),
                "settings": {"grid_mm": grid_mm, "directions": directions, "wrist_step_deg": wrist_step_deg},
            }
        )
        maps.append((f"{robot.model.name}", m))
        summaries.append((robot.model.name if label == "robot" else f"{robot.model.name} (compare)", summary))
        suffix = "" if label == "robot" else "_compare"
        R_cells, Z_cells = m.positions()
        np.savez_compressed(
            folder / f"map{suffix}.npz",
            R_m=R_cells,
            Z_m=Z_cells,
            reachable=m.reachable,
            rho=m.rho,
            grid_m=settings.grid_m,
            directions=settings.directions,
            wrist_step_rad=settings.wrist_step_rad,
        )
    first_robot, first_map = robots[0][1], maps[0][1]
    mark_list = parse_marks(marks) or default_marks(first_map)
    discs = []
    for r_m, z_m in mark_list[:3]:
        raster, inside, landmarks = disc_for(first_robot, settings, r_m, z_m)
        discs.append((raster, inside, rho_at(first_robot, settings, r_m, z_m), landmarks))
    dexterity_figure(folder / "dexterity.png", maps, mark_list[:3], discs)
    result = dict(summaries[0][1])
    result["marks_mm"] = [[r * 1000, z * 1000] for r, z in mark_list[:3]]
    result["marks_rho"] = [d[2] for d in discs]
    if compare_file:
        result["compare"] = summaries[1][1]
    result["out"] = str(folder)
    write_json(folder / "summary.json", result)
    stderr.print(f"wrote {folder}/map.npz, summary.json, dexterity.png")
    if as_json:
        emit_json(result)
    else:
        print_summaries(summaries)


@dexterity_group.command("at", context_settings=NUMBERS_MAY_BE_NEGATIVE)
@click.argument("r_mm", type=float)
@click.argument("z_mm", type=float)
@with_common
@click.pass_context
def at(ctx, r_mm, z_mm, grid_mm, directions, wrist_step_deg, threads, robot_file, out, name, as_json):
    """Reachability, rho and S(P) at one position (R Z in mm): writes disc.png and summary.json.

    Example: clasp dexterity at 900 800
    """
    settings = settings_from(grid_mm, directions, wrist_step_deg, threads)
    robot = load_robot(robot_file)
    r_m, z_m = r_mm / 1000, z_mm / 1000
    from .. import _native

    dirs = _native.fibonacci_hemisphere(settings.directions)
    mask = achievable(robot, r_m, z_m, dirs, settings)
    reachable, _ = _native.dexterity_cells(robot.chain, np.array([[r_m, z_m]]), dirs[:1], settings.native())
    fine = DexteritySettings(settings.grid_m, 4 * settings.directions, settings.wrist_step_rad / 2, threads)
    rho_fine = rho_at(robot, fine, r_m, z_m)
    rho = float(mask.mean())
    folder = new_run_dir("dexterity", out, name or "at", ctx.params)
    raster, inside, landmarks = disc_for(robot, settings, r_m, z_m)
    disc_figure(folder / "disc.png", raster, inside, rho, (r_mm, z_mm), landmarks)
    result = {
        "R_mm": r_mm,
        "Z_mm": z_mm,
        "reachable": bool(reachable[0]),
        "rho": rho,
        "rho_uncertainty_pp": abs(rho - rho_fine) * 100,
        "rho_fine": rho_fine,
        "uncertainty_method": f"|rho - rho at {fine.directions} directions and half the wrist step|",
        "out": str(folder),
    }
    write_json(folder / "summary.json", result)
    stderr.print(f"wrote {folder}/disc.png, summary.json")
    if as_json:
        emit_json(result)
    else:
        stdout.print(
            f"P = (R {r_mm:g}, Z {z_mm:g}) mm: {'reachable' if result['reachable'] else 'NOT reachable'}, "
            f"rho = {rho:.3f} ± {result['rho_uncertainty_pp']:.2f} pp"
        )
