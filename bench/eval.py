"""Sessions per hour through `clasp eval harvest` (a local Ray, 2 workers) against a plain
serial loop of the same sessions (`clasp harvest`, one after another), in one run; then the
same sessions on a two-node Ray cluster started on this machine (`ray start --head` and a
second node with `ray start --address`, one CPU each), to show the cluster path works and
what a node adds.

    .venv/bin/python bench/eval.py [--seeds 1:6] [--clusters 5]

The seeds default to development seeds (README: 1-999). The cluster part stops every Ray on
this machine when it ends (`ray stop`): run the bench alone.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLASP = [sys.executable, "-c", "from clasp_cli.cli.main import main; main()"]
RAY = str(Path(sys.executable).with_name("ray"))
PORT = 6391


def seeds_of(text: str) -> list[int]:
    lo, hi = (int(x) for x in text.split(":"))
    return list(range(lo, hi + 1))


def serial(seeds: list[int], clusters: int, out: Path) -> float:
    t0 = time.perf_counter()
    for s in seeds:
        cmd = [*CLASP, "harvest", "--seed", str(s), "--clusters", str(clusters), "--stops", "25"]
        subprocess.run([*cmd, "--out", str(out / str(s)), "--json"], check=True, capture_output=True)
    return time.perf_counter() - t0


def evaluation(seeds: str, clusters: int, out: Path, extra: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    cmd = [*CLASP, "eval", "harvest", "--seeds", seeds, "--clusters", str(clusters), "--stops", "25"]
    done = subprocess.run([*cmd, "--out", str(out), "--json", *extra], check=True, capture_output=True, text=True)
    return time.perf_counter() - t0, json.loads(done.stdout)


def two_node_cluster(seeds: str, clusters: int, out: Path) -> tuple[float, dict]:
    """A head node and a second node on this machine, one CPU each, and the sessions on them."""
    common = ["--num-cpus", "1", "--disable-usage-stats"]
    subprocess.run([RAY, "start", "--head", "--port", str(PORT), "--include-dashboard=false", *common], check=True)
    try:
        subprocess.run([RAY, "start", "--address", f"127.0.0.1:{PORT}", *common], check=True)
        return evaluation(seeds, clusters, out, ["--address", f"127.0.0.1:{PORT}"])
    finally:
        subprocess.run([RAY, "stop", "--force"], check=False, capture_output=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1:6", help="FIRST:LAST")
    ap.add_argument("--clusters", type=int, default=5)
    args = ap.parse_args()
    seeds = seeds_of(args.seeds)
    per_hour = len(seeds) * 3600
    with tempfile.TemporaryDirectory() as tmp:
        t_serial = serial(seeds, args.clusters, Path(tmp) / "serial")
        print(f"serial loop of clasp harvest: {len(seeds)} sessions in {t_serial:.0f} s, {per_hour / t_serial:.0f}/h")
        t_local, local = evaluation(args.seeds, args.clusters, Path(tmp) / "local", ["--workers", "2"])
        print(
            f"clasp eval, local Ray, 2 workers: {local['sessions_run']} sessions in {t_local:.0f} s, "
            f"{per_hour / t_local:.0f}/h: x{t_serial / t_local:.2f} the serial loop"
        )
        t_cluster, cluster = two_node_cluster(args.seeds, args.clusters, Path(tmp) / "cluster")
        print(
            f"clasp eval, two-node Ray cluster (1 CPU each): {cluster['sessions_run']} sessions in {t_cluster:.0f} s, "
            f"{per_hour / t_cluster:.0f}/h: x{t_serial / t_cluster:.2f} the serial loop"
        )
        figures = ("clusters_presented", "clusters_grasped", "mature_harvested_frac", "immature_detached_frac")
        same = all(local[k] == cluster[k] for k in figures)
        print(f"the local and the cluster evaluation give the same figures: {same}")


if __name__ == "__main__":
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    main()
