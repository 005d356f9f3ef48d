"""Shared output conventions: one JSON object on stdout with --json, rich tables otherwise."""

from __future__ import annotations

import json
import sys

from rich.console import Console

stdout = Console()
stderr = Console(stderr=True)


def emit_json(obj) -> None:
    """Exactly one JSON object on stdout, nothing else."""
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=False) + "\n")
