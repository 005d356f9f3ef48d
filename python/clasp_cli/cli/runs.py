"""Run folders: every command that produces results writes runs/<command>/<name>/, saving its
arguments there first, and says where. Names are numbered like Ultralytics' (run, run2, ...)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ..paths import project_root


def new_run_dir(command: str, out: str | None, name: str | None, arguments: dict) -> Path:
    """`out` is used as given; otherwise runs/<command>/<name or run, numbered>/ is created."""
    if out:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
    else:
        base = project_root() / "runs" / command
        stem = name or "run"
        for k in range(1, 10_000):
            folder = base / (stem if k == 1 else f"{stem}{k}")
            try:
                folder.mkdir(parents=True, exist_ok=False)
                break
            except FileExistsError:
                continue
        else:
            raise InputError(f"no free run folder under {base} for '{stem}'")
    (folder / "args.json").write_text(json.dumps(arguments, indent=2, default=str) + "\n")
    return folder


def write_json(path: Path, obj) -> None:
    """Write through a temporary file, so that a reader never sees half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)
