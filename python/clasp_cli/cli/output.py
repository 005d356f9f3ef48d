"""Shared output conventions: one JSON object on stdout with --json, rich tables otherwise."""

from __future__ import annotations

import json
import math
import sys

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

stdout = Console()
stderr = Console(stderr=True)


def finite_or_null(obj):
    """`obj` with every NaN and infinity as None: JSON has no word for them (a number that
    is not defined, as an IK cost where nothing was solved, is null)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_null(v) for v in obj]
    return obj


def emit_json(obj) -> None:
    """Exactly one JSON object on stdout, nothing else; always valid JSON."""
    sys.stdout.write(json.dumps(finite_or_null(obj), indent=2, sort_keys=False, allow_nan=False) + "\n")


def counted_progress(label: str, unit: str = "", transient: bool = False, disable: bool = False) -> Progress:
    """The bar long work shows on stderr: what, how far (done/total), time spent and left."""
    return Progress(
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}" + (f" {unit}" if unit else "")),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=stderr,
        transient=transient,
        disable=disable,
    )
