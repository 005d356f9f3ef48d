"""Run folders: every command that produces results writes runs/<command>/<name>/, saving its
arguments there first, and says where. Names are numbered like Ultralytics' (run, run2, ...)."""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

from ..errors import InputError
from ..paths import project_root

LOCK_FILE = ".run.lock"
_held: dict = {}  # the run folders this process writes, and their locks: each lasts as long as the process


def _check_name(name: str) -> None:
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        raise InputError(f"--name {name!r}: a run name is a name, not a path (give --out DIR to write elsewhere)")


def _take(folder: Path) -> None:
    """An exclusive lock on the run folder for as long as this process runs: a second run on
    the same folder gets one clear line instead of mixing its results in."""
    key = folder.resolve()
    if key in _held:  # this process's own, from an earlier command in it
        return
    fh = open(folder / LOCK_FILE, "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise InputError(f"{folder} is being written by another run (pid {holder}): give another --out") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _held[key] = fh


def new_run_dir(command: str, out: str | None, name: str | None, arguments: dict) -> Path:
    """`out` is used as given; otherwise runs/<command>/<name or run, numbered>/ is created.
    Either way the folder is locked for this process."""
    if out:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
    else:
        if arguments.get("name") is not None:  # the user's --name; a default made from a path is reduced
            _check_name(arguments["name"])
        base = project_root() / "runs" / command
        stem = Path(name).name if name else "run"
        if stem in ("", ".", ".."):
            stem = "run"
        for k in range(1, 10_000):
            folder = base / (stem if k == 1 else f"{stem}{k}")
            try:
                folder.mkdir(parents=True, exist_ok=False)
                break
            except FileExistsError:
                continue
        else:
            raise InputError(f"no free run folder under {base} for '{stem}'")
    _take(folder)
    (folder / "args.json").write_text(json.dumps(arguments, indent=2, default=str) + "\n")
    return folder


def write_json(path: Path, obj) -> None:
    """Write through a temporary file, so that a reader never sees half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)
