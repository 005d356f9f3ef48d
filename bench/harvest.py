"""Wall time of a 25-cluster harvest session on the simulator (issue 10's target: <= 5 min on
this machine), against the peer pace: the same session in real time (simulated seconds), in
the same run.

    .venv/bin/python bench/harvest.py [--seed 1] [--clusters 25]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--clusters", type=int, default=25)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                "from clasp_cli.cli.main import main; main()",
                "harvest",
                "--seed",
                str(args.seed),
                "--clusters",
                str(args.clusters),
                "--stops",
                "40",
                "--out",
                str(Path(tmp) / "h"),
                "--json",
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
    s = json.loads(out.stdout)
    print(
        f"{s['clusters_presented']} clusters presented in {wall:.0f} s wall ({wall / 60:.1f} min; target <= 5 min), "
        f"{s['sim_seconds']:.0f} s simulated: x{s['sim_seconds'] / wall:.1f} real time"
    )


if __name__ == "__main__":
    main()
