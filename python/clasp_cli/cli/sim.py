"""`clasp sim field|view|dataset`: the simulated field, seen and rendered."""

from __future__ import annotations

from pathlib import Path

import click
from rich.table import Table

from ..robot import load_robot
from .options import json_option, name_option, out_option, robot_option, run_outputs, seed_option, site_option
from .output import counted_progress, emit_json, stderr, stdout
from .runs import new_run_dir, write_json

stop_option = click.option("--stop", type=int, default=0, show_default=True, help="Stop number at the site.")


@click.group("sim")
def sim_group():
    """The simulated robot in a blueberry field (MuJoCo)."""


@sim_group.command("field")
@site_option()
@seed_option
@stop_option
@robot_option
@run_outputs
@click.pass_context
def field(ctx, site, seed, stop, robot_file, out, name, as_json):
    """Generate one stop: ground truth (truth.json) and a preview from each camera.

    Example: clasp sim field --site tifton --seed 3
    """
    from ..report.sim_sheet import camera_preview
    from ..sim.snapshot import take_snapshot
    from ..site import load_site

    site_obj = load_site(site)
    folder = new_run_dir("sim", out, name or f"field-{site_obj.name}-{seed}-{stop}", ctx.params)
    with stderr.status("rendering the stop"):
        snap = take_snapshot(load_robot(robot_file), site_obj, seed, stop)
    truth = snap.ground_truth()
    write_json(folder / "truth.json", truth)
    for cam, frame in snap.frames.items():
        camera_preview(folder / f"{cam}.png", frame, f"{cam}: {site_obj.name} seed {seed} stop {stop}")
    stderr.print(f"wrote {folder}/truth.json, global.png, eye_in_hand.png")
    summary = {k: truth[k] for k in ("site", "seed", "stop", "hour", "visible_global_fraction", "eye_in_hand_target")}
    summary["clusters"] = [
        {
            k: c[k]
            for k in (
                "id",
                "centroid_m",
                "axis",
                "length_m",
                "width_m",
                "n_mature",
                "n_immature",
                "visible_global",
                "cultivar",
            )
        }
        for c in truth["clusters"]
    ]
    summary["berries"] = len(truth["berries"])
    summary["out"] = str(folder)
    if as_json:
        emit_json(summary)
        return
    table = Table(
        title=f"{site_obj.name}, seed {seed}, stop {stop}: {len(truth['clusters'])} clusters, "
        f"{summary['visible_global_fraction']:.0%} visible from the global camera"
    )
    for col in ("id", "cultivar", "centroid [mm]", "L x W [mm]", "mature", "immature", "global view"):
        table.add_column(col, justify="right")
    for c in summary["clusters"]:
        table.add_row(
            str(c["id"]),
            c["cultivar"],
            " ".join(f"{v * 1000:.0f}" for v in c["centroid_m"]),
            f"{c['length_m'] * 1000:.0f} x {c['width_m'] * 1000:.0f}",
            str(c["n_mature"]),
            str(c["n_immature"]),
            "seen" if c["visible_global"] else "hidden",
        )
    stdout.print(table)


@sim_group.command("view")
@site_option()
@seed_option
@stop_option
@robot_option
@out_option
@name_option
@click.pass_context
def view(ctx, site, seed, stop, robot_file, out, name):
    """A contact sheet of what each camera sees: RGB with boxes, depth, segmentation.

    Example: clasp sim view --site tifton --seed 3
    """
    from ..report.sim_sheet import contact_sheet
    from ..sim.snapshot import take_snapshot
    from ..site import load_site

    site_obj = load_site(site)
    folder = new_run_dir("sim", out, name or f"view-{site_obj.name}-{seed}-{stop}", ctx.params)
    with stderr.status("rendering the stop"):
        snap = take_snapshot(load_robot(robot_file), site_obj, seed, stop)
    contact_sheet(folder / "sheet.png", snap.frames, f"{site_obj.name}, seed {seed}, stop {stop}")
    stdout.print(f"wrote {folder / 'sheet.png'}")


def parse_split(text: str) -> tuple[float, float, float]:
    from ..errors import InputError

    try:
        parts = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--split takes three fractions, e.g. 0.7,0.2,0.1; got {text!r}") from None
    if len(parts) != 3:
        raise InputError(f"--split takes three fractions, e.g. 0.7,0.2,0.1; got {text!r}")
    return parts


@sim_group.command("dataset")
@site_option()
@seed_option
@robot_option
@click.option("--images", type=int, required=True, help="How many images to render.")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Dataset folder (must not exist).")
@click.option("--imgsz", type=int, default=1280, show_default=True, help="Image width in pixels (aspect kept).")
@click.option("--split", default="0.7,0.2,0.1", show_default=True, help="train,val,test fractions (by stop).")
@click.option(
    "--cameras",
    default="global,eye_in_hand",
    show_default=True,
    help="Which cameras' views to render (comma-separated).",
)
@json_option
def dataset(site, seed, robot_file, images, out, imgsz, split, cameras, as_json):
    """A YOLO detection dataset (immature, mature) from randomised simulated stops.

    Example: clasp sim dataset --site tifton --images 400 --seed 1 --out datasets/sim-tifton
    """
    from ..sim.dataset import write_dataset
    from ..site import load_site

    site_obj = load_site(site)
    with counted_progress("rendering", "images") as bar:
        task = bar.add_task("images", total=images)
        summary = write_dataset(
            load_robot(robot_file),
            site_obj,
            images,
            seed,
            Path(out),
            imgsz,
            parse_split(split),
            progress=lambda done, total: bar.update(task, completed=done),
            cameras=[c.strip() for c in cameras.split(",") if c.strip()],
        )
    stderr.print(f"wrote {out}/data.yaml, images/, labels/ ({summary['images']} images)")
    if as_json:
        emit_json(summary)
    else:
        table = Table(title=f"dataset {out}")
        for col in ("split", "images", "immature", "mature"):
            table.add_column(col, justify="right")
        for s, c in summary["splits"].items():
            table.add_row(s, str(c["images"]), str(c["immature"]), str(c["mature"]))
        stdout.print(table)
