"""`clasp perceive`: perception and grasp planning alone, scored against the simulator."""

from __future__ import annotations

import click
from rich.progress import Progress
from rich.table import Table

from ..errors import InputError
from ..perception.detector_choice import camera_detectors
from ..robot import load_robot
from .options import (
    backend_option,
    detector_option,
    kinematic_error_option,
    open_backend,
    robot_option,
    run_outputs,
    seed_option,
    side_look_yaws,
    side_looks_option,
    site_option,
)
from .output import emit_json, stderr, stdout
from .recording import open_recording, recording_options
from .runs import new_run_dir, write_json


@click.command("perceive")
@site_option()
@backend_option(["sim"], help="Scoring needs the simulator's ground truth.")
@seed_option
@click.option("--stops", type=click.IntRange(1), default=3, show_default=True)
@detector_option
@robot_option
@kinematic_error_option
@side_looks_option
@recording_options
@run_outputs
@click.pass_context
def perceive_command(
    ctx,
    site,
    backend,
    seed,
    stops,
    detector,
    robot_file,
    kinematic_error,
    side_looks,
    view,
    no_record,
    out,
    name,
    as_json,
):
    """Global scan, scan poses, local scans and grasp plans on simulated stops, no harvesting.

    Example: clasp perceive --site tifton --seed 3 --stops 4
    """
    from ..harvest.perceive import perceive, perceive_summary
    from ..report.perception_figures import cloud_figure, error_histograms, scan_figure
    from ..site import load_site, with_robot_mounts

    robot = load_robot(robot_file)
    site_ = with_robot_mounts(load_site(site), robot.model)
    folder = new_run_dir("perceive", out, name or site, ctx.params)
    viewer = open_recording(robot, folder, view, no_record)
    with Progress(console=stderr, transient=True) as bar:
        task = bar.add_task("stops", total=stops)
        res = perceive(
            robot,
            site_,
            open_backend(backend, robot, site_, seed=seed, kinematic_error=kinematic_error),
            camera_detectors(detector, site_, seed),
            stops,
            folder,
            on_stop=lambda k: bar.advance(task),
            side_looks_deg=side_look_yaws(side_looks),
            viewers=(viewer,) if viewer else (),
        )
    if viewer is not None:
        viewer.close()
    summary = perceive_summary(res)
    write_json(folder / "summary.json", summary)
    if not summary["clusters"]:
        raise InputError(f"no candidate at {stops} stop(s) matched a cluster: nothing to score (try more --stops)")
    if res.figure_inputs:
        frame, dets, cloud, shape, truth = max(res.figure_inputs, key=lambda f: len(f[2]))
        scan_figure(folder / "scan.png", frame, dets, shape, truth)
        cloud_figure(folder / "cloud.png", cloud, shape, truth)
        seen = [s for s in summary["scans"] if s["centroid_err_mm"] is not None]
        error_histograms(folder / "errors.png", [s["centroid_err_mm"] for s in seen], [s["axis_err_deg"] for s in seen])
    rrd = ", session.rrd" if viewer is not None and not no_record else ""
    stderr.print(f"wrote {folder}/summary.json{rrd}, scan.png, cloud.png, errors.png, clouds/*.ply")
    if as_json:
        emit_json({**summary, "out": str(folder)})
        return
    t = Table(title=f"perception, {site} seed {seed}, {stops} stops")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("target", justify="right")

    def f(v, fmt):
        return "-" if v is None else fmt.format(v)

    t.add_row("clusters scanned (matched to truth)", str(summary["clusters"]), "")
    t.add_row("candidate recall (global camera, in reach)", f(summary["candidate_recall"], "{:.1%}"), "")
    t.add_row("candidate precision (on a true cluster)", f(summary["candidate_precision"], "{:.1%}"), "")
    t.add_row("local detection rate", f(summary["local_detect_rate"], "{:.1%}"), "")
    t.add_row(
        "centroid error median / p90",
        f"{f(summary['centroid_err_mm_median'], '{:.1f}')} / {f(summary['centroid_err_mm_p90'], '{:.1f}')} mm",
        "<= 5 mm",
    )
    t.add_row(
        "axis error median / p90",
        f"{f(summary['axis_err_deg_median'], '{:.1f}')} / {f(summary['axis_err_deg_p90'], '{:.1f}')} deg",
        "<= 10 deg",
    )
    t.add_row(
        "width error mean / median / sd",
        f"{f(summary['width_err_mm_mean'], '{:+.1f}')} / "
        f"{f(summary['width_err_mm_median'], '{:+.1f}')} / "
        f"{f(summary['width_err_mm_sd'], '{:.1f}')} mm",
        "",
    )
    t.add_row(
        "canopy map in the approach corridors: occupied precision / recall / truth unknown",
        f"{f(summary['map_occupied_precision'], '{:.0%}')} / {f(summary['map_occupied_recall'], '{:.0%}')} / "
        f"{f(summary['map_true_unknown_frac'], '{:.0%}')}",
        "",
    )
    t.add_row("grasps planned", str(summary["planned"]), "")
    for k, v in summary["rejected"].items():
        t.add_row(f"  rejected: {k}", str(v), "")
    stdout.print(t)
