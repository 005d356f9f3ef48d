"""Wall time of a 25-cluster harvest session on the simulator, its real-time factor and peak
memory, against a peer: the same session on an earlier commit of this project (`--against
REV`, built into its own folder and run one after the other on the same machine), or with no
REV, against the session's own pace in real time (simulated seconds).

    .venv/bin/python bench/harvest.py [--seed 1] [--clusters 25] [--against 333e828]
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

from peer import peer_environment

# the session's own peak RSS, printed as it exits
SESSION = (
    "import atexit, resource, sys; atexit.register(lambda: print('PEAK', "
    "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)); "
    "from clasp_cli.cli.main import main; main()"
)


def session(seed: int, clusters: int, out: Path, env: dict | None = None) -> dict:
    """One session in its own process: its summary, wall time and peak RSS."""
    args = ["harvest", "--seed", str(seed), "--clusters", str(clusters), "--stops", "40", "--out", str(out), "--json"]
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", SESSION, *args], check=True, capture_output=True, text=True, env=env or os.environ
    )
    wall = time.perf_counter() - t0
    peak_kb = int(done.stderr.rsplit("PEAK", 1)[1].split()[0])
    return {**json.loads(done.stdout), "bench_wall_s": wall, "peak_rss_gb": peak_kb / 2**20}


def line(name: str, s: dict) -> str:
    return (
        f"{name}: {s['clusters_presented']} clusters presented, {s['bench_wall_s']:.0f} s wall, "
        f"{s['sim_seconds']:.0f} s simulated (x{s['sim_seconds'] / s['bench_wall_s']:.1f} real time), "
        f"peak RSS {s['peak_rss_gb']:.2f} GB"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--clusters", type=int, default=25)
    ap.add_argument("--against", metavar="REV", help="an earlier commit to run the same session on, after this one")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        here = session(args.seed, args.clusters, Path(tmp) / "here")
        print(line("this tree", here), flush=True)
        if not args.against:
            return
        with peer_environment(args.against) as env:
            peer = session(args.seed, args.clusters, Path(tmp) / "peer-run", env)
        print(line(args.against, peer))
        print(f"this tree is x{peer['bench_wall_s'] / here['bench_wall_s']:.2f} faster than {args.against} (wall time)")


if __name__ == "__main__":
    main()
