"""`clasp eval harvest|report`: many harvest sessions on Ray, and their statistics."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import click
from rich.table import Table

from ..errors import InputError
from .options import json_option
from .output import counted_progress, emit_json, stderr, stdout
from .runs import new_run_dir, write_json
from .signals import stop_on_signals

REPORT_FILE = "report.json"


def run_session(spec, folder: str) -> dict:
    """One session in this process (a Ray worker's): `clasp harvest` into `folder`; its result,
    also written there: status 'ok' with the summary, or 'failed' with the error's line."""
    import io
    import json
    import os
    import time
    import traceback

    from ..heap import bound_heap_arenas
    from ..sessions.run import write_result
    from .main import cli

    bound_heap_arenas()  # a worker runs session after session (heap.py)
    where = Path(folder)
    where.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # the summary table: the folder has it
            code = cli.main(args=spec.harvest_args(where), standalone_mode=False)
        if isinstance(code, int) and code:
            raise RuntimeError(f"clasp harvest exited {code}")
        result = {"status": "ok", "error": None, "summary": json.loads((where / "summary.json").read_text())}
    except Exception as exc:  # the session failed: say why, and let the others run
        line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        result = {"status": "failed", "error": f"{type(exc).__name__}: {line}", "trace": traceback.format_exc()}
    result.update(wall_s=time.time() - t0, pid=os.getpid())
    write_result(where, result)
    return result


@click.group("eval")
def eval_group():
    """Evaluations over many sessions, with intervals (docs/evaluation.md)."""


@eval_group.command("harvest")
@click.option("--site", "sites", default="tifton", show_default=True, help="Site names, comma-separated.")
@click.option(
    "--seeds",
    default="1000:1019",
    show_default=True,
    help="Seeds: FIRST:LAST (both included) or a comma list. The evaluation range is 1000-1999 (README).",
)
@click.option("--clusters", type=click.IntRange(1), default=25, show_default=True, help="Clusters per session.")
@click.option("--stops", type=click.IntRange(1), default=25, show_default=True, help="Most stops per session.")
@click.option(
    "--variant",
    "variants",
    multiple=True,
    metavar="NAME=OPTIONS",
    help="A named set of clasp harvest options, e.g. oracle='--detector oracle'; repeat for more. "
    "Default: one variant, 'main', with none.",
)
@click.option("--workers", type=click.IntRange(1), default=None, help="Local Ray's workers (default: every core).")
@click.option("--address", default=None, help="Join this Ray cluster (or $RAY_ADDRESS) instead of a local Ray.")
@click.option("--out", type=click.Path(file_okay=False), default=None, help="The evaluation's folder.")
@click.option("--name", default=None, help="The folder's name under runs/eval/.")
@json_option
@click.pass_context
def harvest_command(ctx, sites, seeds, clusters, stops, variants, workers, address, out, name, as_json):
    """One harvest session per (site, seed, variant) as a Ray task; resumable.

    Example: clasp eval harvest --seeds 1000:1099 --clusters 25 --variant main= --variant oracle='--detector oracle'
    """
    from ..sessions.results import RESULTS_FILE, session_rows, write_results
    from ..sessions.run import finished, run_all
    from ..sessions.spec import Variant, inputs_hash, parse_seeds, parse_variant, plan

    parsed = [parse_variant(v) for v in variants] or [Variant("main", ())]
    site_names = [s.strip() for s in sites.split(",") if s.strip()]
    if not site_names:
        raise InputError("--site: name at least one site")
    from ..site import load_site

    for s in site_names:
        load_site(s)  # a bad site is one line now, not a failed session per seed
    specs = plan(site_names, parse_seeds(seeds), clusters, stops, parsed)
    named = [Path(w) for v in parsed for w in v.args if Path(w).is_file()]
    inputs = inputs_hash(named)
    folder = new_run_dir("eval", out, name or "harvest", ctx.params)
    placed = [(spec, folder / "sessions" / spec.folder_name(inputs)) for spec in specs]
    todo = [(spec, f) for spec, f in placed if finished(f) is None]  # the rest ran to their end before
    skipped = len(placed) - len(todo)
    results = {}
    with counted_progress("sessions", "done") as bar:
        task = bar.add_task("sessions", total=len(placed), completed=skipped)

        def on_end(spec, result, progress):
            results[spec] = result
            bar.update(task, completed=skipped + progress.done)
            if result["status"] != "ok":
                where = f"{spec.site} seed {spec.seed} {spec.variant.name}"
                stderr.print(f"[red]{where} failed ({progress.failed} so far): {result['error']}[/red]")

        interrupted, came = False, {}
        try:
            # Ray's driver prints what its nodes report (a worker that died) on stdout: stdout is for --json
            with contextlib.redirect_stdout(sys.stderr):
                run_all(todo, run_session, workers, address, on_end, signals=lambda: stop_on_signals(came))
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: what finished is kept and reported
            interrupted = True
    rows = []
    for spec, f in placed:
        result = results.get(spec) or finished(f)
        if result is not None:
            rows.extend(session_rows(spec, spec.key(inputs), f, result))
    if not rows:
        raise InputError("no session finished: nothing to report")
    write_results(folder / RESULTS_FILE, rows)
    report = _report(folder, rows)
    figures = {
        "sessions": len(placed),
        "sessions_run": len(results),
        "sessions_skipped": skipped,
        "sessions_failed": sum(r["status"] != "ok" for r in results.values()),
        "interrupted": interrupted,
        "inputs": inputs,
        "results": str(folder / RESULTS_FILE),
        **_headline(report),
        "out": str(folder),
    }
    write_json(folder / "evaluation.json", figures)
    if as_json:
        emit_json(figures)
    else:
        _print(report)
    if interrupted:
        stderr.print("[yellow]interrupted: the finished sessions are kept; run the same command to resume[/yellow]")
        ctx.exit(128 + came.get("signum", 2))  # 130 for SIGINT, 143 for SIGTERM


@eval_group.command("report")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@json_option
def report_command(folder, as_json):
    """The report and figures again from an evaluation's results.parquet.

    Example: clasp eval report runs/eval/harvest
    """
    from ..sessions.results import RESULTS_FILE, read_results

    path = Path(folder) / RESULTS_FILE
    if not path.is_file():
        raise InputError(f"{path}: no results here (clasp eval harvest writes them)")
    try:
        rows = read_results(path)
    except Exception as exc:  # pyarrow's own errors for a file that is not Parquet
        raise InputError(f"{path}: not a results table ({str(exc).splitlines()[0]})") from None
    report = _report(Path(folder), rows)
    if as_json:
        emit_json({**_headline(report), "results": str(path), "out": str(folder)})
    else:
        _print(report)


def _report(folder: Path, rows: list[dict]) -> dict:
    from ..report.eval_figures import evaluation_figures
    from ..sessions.report import build_report

    report = build_report(rows)
    write_json(folder / REPORT_FILE, report)
    names = evaluation_figures(folder, rows, report)
    stderr.print(f"wrote {folder}/results.parquet, {REPORT_FILE}, {', '.join(names)}")
    return report


def _headline(report: dict) -> dict:
    """--json's figures: those of the one site and variant at the top level, and each
    variant's under `variants` (site/variant) when there are several."""
    keys = ("success_rate", "success_ci95", "mature_harvested_frac", "mature_ci95", "immature_detached_frac")
    keys += ("immature_ci95", "mature_coverage_frac", "coverage_ci95", "clusters_missed")
    keys += ("clusters_presented", "clusters_grasped", "sessions_failed")
    keys += ("arm_contacts", "arm_contacts_per_cluster", "collateral_lost_frac", "collateral_ci95", "approach_replans")
    flat = {
        f"{site}/{name}": {k: v[k] for k in keys} for site, s in report.items() for name, v in s["variants"].items()
    }
    paired = [c for s in report.values() for c in s["paired"]]
    if len(flat) == 1:
        only = next(iter(flat.values()))
        return {**{k: v for k, v in only.items() if k != "sessions_failed"}, "paired": paired}
    return {"variants": flat, "paired": paired}


def _seconds(*values) -> str:
    return " / ".join("-" if v is None else f"{v:.1f} s" for v in values)


def _print(report: dict) -> None:
    for site, s in report.items():
        t = Table(title=f"evaluation: {site}")
        columns = ("variant", "sessions", "success (95% CI)", "mature harvested (95% CI)", "immature detached")
        more = ("mature coverage (95% CI)", "within reach, not presented", "collisions / cluster")
        more += ("knocked off (95% CI)", "median cycle / motion", "berries/min")
        for col in (*columns, *more):
            t.add_column(col)
        for name, v in s["variants"].items():
            t.add_row(
                name,
                f"{v['sessions']} ({v['sessions_failed']} failed)",
                _rate(v["success_rate"], v["success_ci95"]),
                _rate(v["mature_harvested_frac"], v["mature_ci95"]),
                _rate(v["immature_detached_frac"], v["immature_ci95"], 1),
                _rate(v["mature_coverage_frac"], v["coverage_ci95"]),
                "-" if v["clusters_missed"] is None else f"{v['clusters_missed']} of {v['clusters_in_reach']}",
                "-" if v["arm_contacts"] is None else f"{v['arm_contacts_per_cluster']:.2f}",
                _rate(v["collateral_lost_frac"], v["collateral_ci95"], 1),
                _seconds(v["cycle_s_median"], v["time_per_cluster_s"]["motion_median"]),
                "-" if v["berries_per_min_overall"] is None else f"{v['berries_per_min_overall']:.1f}",
            )
        stdout.print(t)
        for c in s["paired"]:
            stdout.print(f"{c['sentence']} (McNemar p = {c['mcnemar_p']:.3g} on {c['clusters_paired']} clusters)")


def _rate(x, ci, digits: int = 0) -> str:
    if x is None:
        return "-"
    text = f"{100 * x:.{digits}f}%"
    return text + (f" ({100 * ci[0]:.{digits}f}-{100 * ci[1]:.{digits}f})" if ci else "")
