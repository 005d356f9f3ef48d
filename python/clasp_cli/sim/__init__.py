"""The MuJoCo simulator: sites, field generation, scene, cameras, and the sim adapters of the
device ports."""

import os

# Headless rendering; must be chosen before mujoco is first imported (osmesa also works).
os.environ.setdefault("MUJOCO_GL", "egl")
