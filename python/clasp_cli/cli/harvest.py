"""`clasp harvest`: the autonomous harvest loop (docs/harvest.md), and `clasp harvest report DIR`."""

from __future__ import annotations

import time
from pathlib import Path

import click
from rich.live import Live as RichLive
from rich.table import Table

from ..errors import ClaspError, InputError
from ..harvest.arm_moves import MOTIONS
from ..planning.clearance import PLANNERS
from ..robot import load_robot
from .options import (
    backend_option,
    detector_option,
    dynamixel_port_option,
    json_option,
    kinematic_error_option,
    open_backend,
    robot_option,
    run_outputs,
    seed_option,
    side_look_yaws,
    side_looks_option,
    site_option,
    stepper_port_option,
)
from .output import emit_json, stderr, stdout
from .recording import open_recording, recording_options
from .runs import new_run_dir, write_json
from .signals import stop_on_signals


def _live_table(live) -> Table:
    t = Table(show_header=False, box=None)
    t.add_row("stop", str(live.stop))
    t.add_row("cluster", f"{live.cluster} of {live.clusters_at_stop}")
    t.add_row("state", live.state)
    t.add_row("global detections", str(live.detections))
    t.add_row("finger currents", f"{live.currents_ma[0]:.1f} / {live.currents_ma[1]:.1f} mA")
    t.add_row("presented / grasped", f"{live.presented} / {live.grasped}")
    t.add_row("mature berries harvested", str(live.harvested))
    return t


def write_report(folder: Path, cause: str | None = None) -> dict:
    """summary.json, clusters.csv and the figures from a session database; `cause`, how the
    session ended where its records could not take it (the disk full)."""
    import csv
    import json

    from ..backends import backend_class
    from ..harvest.records import read_session
    from ..harvest.summary import summarise
    from ..report.harvest_figures import outcome_figure, timeline_figure

    session = read_session(folder)
    s = session["session"]
    # a session that never ended (killed) ran until its records were last written, not until now
    wall = (s["ended_wall"] or s.get("last_wall") or s["started_wall"]) - s["started_wall"]
    sim_seconds = (
        s["sim_seconds"] if s["sim_seconds"] is not None else sum((st["t_end"] or 0) for st in session["stops"])
    )
    summary = summarise(
        session["clusters"],
        sim_seconds,
        wall,
        len(session["stops"]),
        has_truth=backend_class(s["backend"]).has_truth,
        coverage=session["coverage"],
    )
    summary["interrupted"] = cause or (
        json.loads(s["summary"]).get("interrupted") if s["summary"] else "session did not end"
    )
    write_json(folder / "summary.json", summary)
    if session["clusters"]:
        with open(folder / "clusters.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=[k for k in session["clusters"][0] if k != "session"])
            w.writeheader()
            for c in session["clusters"]:
                w.writerow({k: v for k, v in c.items() if k != "session"})
    timeline_figure(folder / "timeline.png", session)
    outcome_figure(folder / "outcomes.png", summary, session["clusters"])
    return summary


def print_summary(summary: dict, clusters: list[dict]) -> None:
    t = Table(title="harvest")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("field trial", justify="right")
    ft = summary["field_trial"]
    t.add_row(
        "clusters presented / attempted / grasped",
        f"{summary['clusters_presented']} / {summary['clusters_attempted']} / {summary['clusters_grasped']}",
        "25 / - / 23",
    )
    t.add_row("success rate", f"{summary['success_rate'] * 100:.0f}%", f"{ft['success_rate'] * 100:.0f}%")
    t.add_row("mature harvested on grasped", f"{summary['mature_harvested_frac'] * 100:.0f}%", "")
    t.add_row("immature detached on grasped", f"{summary['immature_detached_frac'] * 100:.1f}%", "")
    t.add_row(
        "berries per minute of gripping",
        f"{summary['berries_per_min']:.0f}",
        f"{ft['gripper_berries_per_min']:.0f} (person {ft['human_berries_per_min']:.0f})",
    )
    for k, v in {**summary["clusters_skipped"], **summary["clusters_failed"]}.items():
        t.add_row(f"  not grasped: {k}", str(v), "")
    if summary["mature_coverage_frac"] is not None:  # the simulator's truth: what the bush kept
        t.add_row(
            "mature coverage (harvested of those within reach)",
            f"{summary['mature_coverage_frac'] * 100:.0f}% of {summary['mature_in_reach']}",
            "",
        )
        t.add_row(
            "clusters within reach / presented by no candidate",
            f"{summary['clusters_in_reach']} / {summary['clusters_missed']}",
            "72 surveyed, 29 in view",
        )
    if summary["arm_contacts"] is not None:  # the simulator's: what the arm met in the bush
        t.add_row(
            "arm collision events / strongest contact",
            f"{summary['arm_contacts']} / {summary['max_arm_contact_n']:.1f} N",
            "",
        )
        t.add_row(
            "berries knocked off by the arm: mature / immature",
            f"{summary['collateral_mature_lost']} / {summary['collateral_immature_lost']}"
            f" ({summary['collateral_lost_frac'] * 100:.1f}% of presented)",
            "",
        )
    if summary["approach_replans"]:
        t.add_row("blocked approaches planned anew", str(summary["approach_replans"]), "")
    tp = summary["time_per_cluster_s"]
    phases = ("perception_median", "motion_median", "transit_median", "gripping_median")
    t.add_row(
        "median s per cluster: perception / motion (transit) / gripping",
        "{} / {} ({}) / {}".format(*("-" if tp[k] is None else f"{tp[k]:.1f}" for k in phases)),
        "",
    )
    cycle = summary["cycle_s_median"]
    t.add_row("median cycle per presented cluster", "-" if cycle is None else f"{cycle:.1f} s", "")
    t.add_row("mature berries per minute of session", f"{summary['berries_per_min_overall']:.1f}", "")
    t.add_row("simulated / wall time", f"{summary['sim_seconds']:.0f} s / {summary['wall_seconds']:.0f} s", "")
    stdout.print(t)


@click.group("harvest", invoke_without_command=True)
@site_option()
@backend_option()
@seed_option
@click.option("--stops", type=click.IntRange(1), default=8, show_default=True, help="Most stops to visit.")
@click.option("--clusters", type=click.IntRange(1), default=None, help="Stop once this many clusters were presented.")
@detector_option
@stepper_port_option
@dynamixel_port_option
@robot_option
@kinematic_error_option
@side_looks_option
@click.option(
    "--motion",
    type=click.Choice(MOTIONS),
    default=MOTIONS[0],
    show_default=True,
    help="fast: Ruckig's jerk-limited moves, stages blended, clusters in the order of least travel; "
    "staged: SPEC 5.3 as written (docs/motion.md).",
)
@click.option(
    "--planner",
    type=click.Choice(PLANNERS),
    default=PLANNERS[0],
    show_default=True,
    help="aware: of the approaches SPEC 5.2 admits, the one whose insertion sweeps the least of the canopy "
    "map the stop's views built, each large move swung at the extension that sweeps the least of it, and "
    "scan poses turned off the neighbouring clusters' detected berries; "
    "straight: the approach of least swing, SPEC 5.3's moves (docs/harvest.md).",
)
@click.option(
    "--inject",
    metavar="FAULT[@SECONDS]",
    default=None,
    help="Emulated backend: inject one fault of the fault matrix (sim/faults.py) this many seconds in.",
)
@recording_options
@run_outputs
@click.pass_context
def harvest_group(
    ctx,
    site,
    backend,
    seed,
    stops,
    clusters,
    detector,
    steppers,
    port,
    robot_file,
    kinematic_error,
    side_looks,
    motion,
    planner,
    inject,
    view,
    no_record,
    out,
    name,
    as_json,
):
    """The autonomous harvest loop, stop after stop (simulator by default).

    Example: clasp harvest --site tifton --seed 1 --clusters 25
    On the robot: clasp harvest --backend hw --steppers /dev/ttyACM0 --port /dev/ttyUSB0
    A fault: clasp harvest --backend emulated --stops 1 --clusters 1 --inject dxl-overload --json
    """
    if ctx.invoked_subcommand is not None:
        return
    from ..harvest.loop import HarvestRun, HarvestSettings
    from ..harvest.records import SessionRecords
    from ..perception.detector_choice import camera_detectors
    from ..site import load_site, with_robot_mounts

    injector = _injector(inject, backend)
    robot = load_robot(robot_file)
    site_ = with_robot_mounts(load_site(site), robot.model)
    # the learned detector needs no simulator labels: one render a frame fewer
    backend_ = open_backend(
        backend,
        robot,
        site_,
        seed=seed,
        steppers=steppers,
        port=port,
        labels=detector == "oracle",
        inject=injector,
        kinematic_error=kinematic_error,
    )
    if detector == "oracle" and not backend_.has_truth:
        raise InputError("the oracle detector reads the simulator's labels: on the robot use --detector yolo")
    det = camera_detectors(detector, site_, seed)
    folder = new_run_dir("harvest", out, name or site, ctx.params)
    records = SessionRecords(folder / "session.db")
    wall0 = time.time()
    records.begin(folder.name, site, backend, seed, ctx.params, wall0)
    if injector is not None:
        injector.records = records
    settings = HarvestSettings(
        stops=stops, clusters=clusters, side_looks_deg=side_look_yaws(side_looks), motion=motion, planner=planner
    )
    viewer = open_recording(robot, folder, view, no_record)
    run = HarvestRun(robot, site_, backend_, det, records, settings, viewers=(viewer,) if viewer else ())
    stderr.print(f"recording to {folder}/session.db" + (" and session.rrd" if viewer and not no_record else ""))
    fault: ClaspError | None = None
    try:
        with (
            stop_on_signals() as came,
            RichLive(_live_table(run.live), console=stderr, refresh_per_second=4, transient=True) as display,
        ):
            run.on_update = lambda live: display.update(_live_table(live))
            run.run()
    except ClaspError as exc:  # already in the safe stop: report what was done, then the one line
        fault = exc
    finally:
        from ..harvest.summary import summarise

        rows = [c.row() for c in run.result.clusters]
        partial = summarise(
            rows, run.result.sim_seconds, time.time() - wall0, run.result.stops_done, has_truth=backend_.has_truth
        )
        partial["interrupted"] = run.result.interrupted
        records.end(time.time(), run.result.sim_seconds, partial)
        records.close()
        if viewer is not None:
            viewer.close()
    summary = write_report(folder, run.result.interrupted if records.failed else None)
    if run.result.interrupted:
        stderr.print(f"[yellow]safe stop: {run.result.interrupted}[/yellow]; everything so far is recorded")
    rrd = ", session.rrd" if viewer is not None and not no_record else ""
    stderr.print(f"wrote {folder}/session.db{rrd}, summary.json, clusters.csv, timeline.png, outcomes.png")
    if as_json:
        emit_json({**summary, "out": str(folder), **(_fault_report(injector) if injector else {})})
    else:
        print_summary(summary, rows)
    if fault is not None:
        raise fault
    if "signum" in came:
        ctx.exit(128 + came["signum"])  # 130 for SIGINT, 143 for SIGTERM: the session did not finish


def _injector(inject: str | None, backend: str):
    if inject is None:
        return None
    if backend != "emulated":
        raise InputError("--inject works on the emulated backend's devices: add --backend emulated")
    from ..sim.faults import FaultInjector, parse_inject

    return FaultInjector(*parse_inject(inject))


def _fault_report(injector) -> dict:
    """The injected fault, and whether the devices ended at rest (the emulators' own view)."""
    state = injector.final_state
    return {"fault": injector.report(), "stopped_safely": bool(state.get("at_rest")), "final_state": state}


@harvest_group.command("report")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@json_option
def report_command(folder, as_json):
    """Re-render a session's summary, cluster table and figures from its session.db.

    Example: clasp harvest report runs/harvest/tifton
    """
    from ..harvest.records import read_session

    summary = write_report(Path(folder))
    stderr.print(f"wrote {folder}/summary.json, clusters.csv, timeline.png, outcomes.png")
    if as_json:
        emit_json({**summary, "out": str(folder)})
    else:
        print_summary(summary, read_session(Path(folder))["clusters"])


@harvest_group.command("view")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
def view_command(folder):
    """Open a session's Rerun recording (FOLDER/session.rrd) in the Rerun viewer.

    Example: clasp harvest view runs/harvest/tifton
    """
    import subprocess
    import sys

    from ..harvest.viewer_log import rerun_available

    rrd = Path(folder) / "session.rrd"
    if not rrd.is_file():
        raise InputError(f"{folder}: no session.rrd (the session ran with --no-record, or without rerun-sdk)")
    if not rerun_available():
        raise InputError("the viewer comes with the Rerun SDK: pip install rerun-sdk")
    subprocess.Popen([sys.executable, "-m", "rerun", str(rrd)])
    stderr.print(f"opening {rrd} in the Rerun viewer")


@harvest_group.command("export")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@click.option("--mcap", "as_mcap", is_flag=True, required=True, help="Write FOLDER/session.mcap (the only format yet).")
@click.option("--out", "out_file", type=click.Path(dir_okay=False), default=None, help="Another file to write.")
@json_option
def export_command(folder, as_mcap, out_file, as_json):
    """A session as MCAP for Foxglove and ROS 2: joint states, camera images, detections and
    transitions, from FOLDER/session.rrd and session.db.

    Example: clasp harvest export runs/harvest/tifton --mcap
    """
    from ..harvest.mcap_export import export_mcap

    path, counts = export_mcap(Path(folder), Path(out_file) if out_file else None)
    if as_json:
        emit_json({"out": str(path), "messages": counts})
        return
    stderr.print(f"wrote {path}: " + ", ".join(f"{topic} {n}" for topic, n in sorted(counts.items())))
