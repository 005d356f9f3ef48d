"""Where the toolkit finds its shipped files (calib/, models/) and writes its runs."""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The folder holding calib/: $CLASP_ROOT, else the nearest parent of the working
    directory that has calib/robot.yaml, else the working directory."""
    env = os.environ.get("CLASP_ROOT")
    if env:
        return Path(env)
    here = Path.cwd().resolve()
    for folder in (here, *here.parents):
        if (folder / "calib" / "robot.yaml").is_file():
            return folder
    return here


def default_robot_file() -> Path:
    return project_root() / "calib" / "robot.yaml"
