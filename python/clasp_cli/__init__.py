"""CLASP toolkit: software of a cluster-level selective blueberry-picking robot."""

import os
from importlib.metadata import PackageNotFoundError, version

# The simulator renders headless; MuJoCo reads this when it is first imported, so it is set
# before anything of ours can import it (a user's own MUJOCO_GL wins; osmesa also works).
os.environ.setdefault("MUJOCO_GL", "egl")

try:
    __version__ = version("clasp")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
