"""The evaluation's results table: one row per session and one per cluster it served
(`kind`), with site, seed and variant, in one Parquet file that pandas, polars and DuckDB
open directly (`pd.read_parquet`, `pl.read_parquet`, `SELECT * FROM 'results.parquet'`)."""

from __future__ import annotations

from pathlib import Path

from ..harvest.coverage import COVERAGE_FIELDS
from ..harvest.records import CLUSTER_FIELDS, read_session
from ..harvest.summary import is_presented, reason_class
from .spec import SessionSpec

RESULTS_FILE = "results.parquet"
SESSION_FIELDS = (
    "stops",
    "clusters_presented",
    "clusters_grasped",
    "success_rate",
    "mature_harvested_frac",
    "immature_detached_frac",
    "berries_per_min",
    "berries_per_min_overall",
    *COVERAGE_FIELDS,
    "mature_coverage_frac",
    "arm_contacts",
    "max_arm_contact_n",
    "collateral_mature_lost",
    "collateral_immature_lost",
    "collateral_lost_frac",
    "approach_replans",
    "sim_seconds",
    "wall_seconds",
    "interrupted",
)


def session_rows(spec: SessionSpec, key: str, folder: Path, result: dict) -> list[dict]:
    """The session's row, then its clusters' (none for a failed session)."""
    base = {"site": spec.site, "seed": spec.seed, "variant": spec.variant.name, "session": key}
    summary = result.get("summary") or {}
    rows = [
        {
            **base,
            "kind": "session",
            "status": result["status"],
            "error": result.get("error"),
            **{k: summary.get(k) for k in SESSION_FIELDS},
        }
    ]
    if result["status"] != "ok":
        return rows
    for c in read_session(folder)["clusters"]:
        presented = is_presented(c["truth_cluster"], True)
        rows.append(
            {
                **base,
                "kind": "cluster",
                "status": result["status"],
                **{k: c[k] for k in ("stop", "k", *CLUSTER_FIELDS)},
                "presented": presented,
                "grasped": presented and c["outcome"] == "grasped",
                "reason_class": reason_class(c["reason"]) if c["outcome"] != "grasped" else None,
            }
        )
    return rows


def write_results(path: Path, rows: list[dict]) -> None:
    """The rows as one Parquet table (a column for every field any row has; null elsewhere),
    written through a temporary file so that a reader never sees half of it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.Table.from_pylist([{k: r.get(k) for k in columns} for r in rows])
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def read_results(path: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()
