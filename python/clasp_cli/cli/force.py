"""`clasp force sweep|analyze|detach` (docs/gripper.md)."""

from __future__ import annotations

from pathlib import Path

import click
from rich.table import Table

from ..errors import InputError
from ..robot import load_robot
from .options import (
    backend_option,
    dynamixel_port_option,
    json_option,
    netft_option,
    open_backend,
    out_option,
    robot_option,
    run_outputs,
    seed_option,
)
from .output import counted_progress, emit_json, stderr, stdout
from .runs import new_run_dir, write_json


def parse_offsets(text: str) -> list[float]:
    """'5:50:5' (start:stop:step, inclusive) or '5,10,20'."""
    try:
        if ":" in text:
            a, b, c = (float(v) for v in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / c)) + 1
            return [a + k * c for k in range(n)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"offsets take start:stop:step or a list, in mA (e.g. 5:50:5); got {text!r}") from None


def report(analysis: dict, folder: Path, as_json: bool) -> None:
    from ..report.force_figure import force_figure

    write_json(folder / "summary.json", analysis)
    force_figure(folder / "force.png", analysis)
    stderr.print(f"wrote {folder}/summary.json, force.png")
    if as_json:
        emit_json({**analysis, "out": str(folder)})
        return
    table = Table(title=f"force vs current offset (selective window {analysis['window_n']:.2f} N)")
    for col in ("diameter [mm]", "slope [N/mA]", "saturation [N]", "CV mean", "CV max", "recommended [mA]"):
        table.add_column(col, justify="right")
    for d, r in analysis["diameters"].items():
        rec = r["recommended_offset_ma"]
        table.add_row(
            d,
            f"{r['slope_n_per_ma']:.3f}",
            f"{r['saturation_n']:.2f}",
            f"{r['cv_mean']:.1%}",
            f"{r['cv_max']:.1%}",
            "—" if rec is None else f"{rec:.1f}",
        )
    stdout.print(table)


@click.group("force")
def force_group():
    """Gripper force characterisation (docs/gripper.md)."""


@force_group.command("sweep")
@backend_option()
@dynamixel_port_option
@netft_option
@click.option("--diameters", default="23,30,35", show_default=True, help="Sphere diameters, mm.")
@click.option("--offsets", default="5:50:5", show_default=True, help="Current offsets, mA (start:stop:step or a list).")
@click.option("--reps", type=int, default=3, show_default=True)
@seed_option
@click.option(
    "--pose-grid", is_flag=True, help="Also the wrist pitch x roll grid at 30 mm and 30 mA (docs/gripper.md)."
)
@robot_option
@run_outputs
@click.pass_context
def sweep_command(ctx, backend, port, netft, diameters, offsets, reps, seed, pose_grid, robot_file, out, name, as_json):
    """Grip a sphere on the force sensor at each offset, roll, record Fz; fit and plot.

    Writes trials.csv (the `force analyze` layout), summary.json and force.png. On `emulated`
    the trials run through the Dynamixel and Net F/T drivers against their emulators (in real
    time); on `hw` against the gripper and the Nano17, asking for each sphere in turn.
    Example: clasp force sweep --diameters 23,30,35 --offsets 5:50:5 --reps 3
    """
    from ..force.analysis import analyse
    from ..force.sweep import sweep
    from ..site import load_site

    ds = [float(v) for v in diameters.split(",")]
    offs = parse_offsets(offsets)
    if reps < 2:
        raise InputError("--reps must be at least 2 (repeatability needs repeated grasps)")
    robot = load_robot(robot_file)

    def place(d_m: float) -> None:
        click.confirm(
            f"place the {d_m * 1000:g} mm sphere on the sensor, then go on", default=True, abort=True, err=True
        )

    rigs = open_backend(backend, robot, load_site("lab"), port=port, netft=netft, place=place)
    if pose_grid and not rigs.turns_gravity:
        raise InputError("--pose-grid turns gravity on the simulated bench; on hardware, pose the wrist by hand")
    with rigs.open_force_rig() as rig:
        folder = new_run_dir("force", out, name or "sweep", ctx.params)
        with counted_progress("trials") as bar:
            task = bar.add_task("trials", total=len(ds) * len(offs) * reps)
            trials = sweep(
                rig, ds, offs, reps, seed, folder, progress=lambda done, total: bar.update(task, completed=done)
            )
        analysis = analyse(trials)
        if pose_grid:
            from ..force.sweep import pose_grid as run_pose_grid
            from ..report.force_figure import pose_grid_figure

            with stderr.status("pose grid"):
                analysis["pose_grid"] = run_pose_grid(rig, 0.030, 0.030, seed)
            pose_grid_figure(folder / "pose_grid.png", analysis["pose_grid"])
    report(analysis, folder, as_json)


@force_group.command("analyze")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@out_option
@json_option
@click.pass_context
def analyze_command(ctx, folder, out, as_json):
    """The sweep analysis on recorded trials (CSV: time_s, fx_n..tz_nm, offset_ma, diameter_mm, repetition).

    Example: clasp force analyze runs/force/sweep
    """
    from ..force.analysis import analyse, read_trials

    report(analyse(read_trials(Path(folder))), new_run_dir("force", out, "analyze", ctx.params), as_json)


@force_group.command("detach")
@click.argument("csv_file", type=click.Path(dir_okay=False, exists=True))
@json_option
def detach_command(csv_file, as_json):
    """Detachment-force statistics per maturity from clipper measurements (CSV: maturity, force_n)."""
    from ..force.analysis import detachment_stats

    stats = detachment_stats(Path(csv_file))
    if as_json:
        emit_json(stats)
        return

    def n(v):
        return "-" if v is None else f"{v:.2f}"

    for k in ("mature", "immature"):
        s = stats[k]
        stdout.print(f"{k}: n={s['n']}, mean {n(s['mean_n'])} N, sd {n(s['sd_n'])} N")
    if "window_n" in stats:
        stdout.print(f"ratio {stats['ratio']:.1f}, selective window {stats['window_n']:.2f} N")
    else:
        stdout.print(stats["window_note"])
