"""The project at an earlier commit, built beside this tree, for benchmarks that run the same
work on both one after the other on the same machine (`--against REV`)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Iterator

ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def peer_environment(rev: str) -> Iterator[dict]:
    """The environment that runs the project at REV: a git worktree of it with its native
    module built into a folder of its own, first on PYTHONPATH; removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        tree, site = Path(tmp) / "tree", Path(tmp) / "site"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True)
        try:
            subprocess.run(
                [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
                + ["--target", str(site), str(tree)],
                check=True,
            )
            yield {**os.environ, "PYTHONPATH": str(site), "CLASP_ROOT": str(tree)}
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
