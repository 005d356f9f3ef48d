import contextlib
import math
from pathlib import Path

import numpy as np
import pytest

from clasp_cli.robot import load_robot
from clasp_cli.site import load_site

ROOT = Path(__file__).resolve().parents[1]

# SPEC 1.1, typed in again here so that the tests do not read what they test:
# (theta as a function of q, d as a function of q, a, alpha), mm and degrees.
SPEC_DH = [
    (lambda q: q, lambda q: 232.78, 0.0, -90.0),
    (lambda q: q, lambda q: 0.0, -36.69, 90.0),
    (lambda q: 90.0, lambda q: 764.25 + q, 0.0, 90.0),
    (lambda q: q - 90.0, lambda q: 0.0, -24.0, 90.0),
    (lambda q: -q - 90.0, lambda q: 0.0, 0.0, 90.0),
    (lambda q: q + 180.0, lambda q: 148.0, 0.0, 0.0),
]
SPEC_LIMITS_DEG_MM = [(-90, 65), (-15, 90), (0, 396), (-30, 30), (-60, 20), (-45, 45)]


def spec_frames(q_deg_mm):
    """Every frame of SPEC 1.1's chain, numpy only, for q in degrees / mm. Returns mm."""
    T = np.eye(4)
    out = [T]
    for (theta, d, a, alpha), v in zip(SPEC_DH, q_deg_mm):
        th, al = math.radians(theta(v)), math.radians(alpha)
        Rz = np.array(
            [[math.cos(th), -math.sin(th), 0, 0], [math.sin(th), math.cos(th), 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        )
        Tz = np.eye(4)
        Tz[2, 3] = d(v)
        Tx = np.eye(4)
        Tx[0, 3] = a
        Rx = np.array(
            [[1, 0, 0, 0], [0, math.cos(al), -math.sin(al), 0], [0, math.sin(al), math.cos(al), 0], [0, 0, 0, 1]]
        )
        T = T @ Rz @ Tz @ Tx @ Rx
        out.append(T)
    return out


def si_to_deg_mm(q):
    return [math.degrees(v) if i != 2 else v * 1000.0 for i, v in enumerate(q)]


def assert_figure(path, min_px=(200, 150)):
    """A figure a command wrote is a real picture: a PNG of at least `min_px` (width, height)
    that is not one flat colour."""
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG" and im.size[0] >= min_px[0] and im.size[1] >= min_px[1], (path, im.size)
        pixels = np.asarray(im.convert("L"), float)
    assert pixels.std() > 1.0, f"{path} is blank"


@pytest.fixture(scope="session")
def robot():
    return load_robot(ROOT / "calib" / "robot.yaml")


@pytest.fixture()
def random_q(robot):
    def draw(n, seed=0):
        lo, hi = robot.limits
        return lo + (hi - lo) * np.random.default_rng(seed).random((n, 6))

    return draw


@pytest.fixture(scope="module")
def tifton():
    return load_site("tifton")


# The simulator is imported where it is used, after torch below (see there).
@pytest.fixture(scope="module")
def world(robot, tifton):
    from clasp_cli.sim.world import SimWorld

    return SimWorld(robot, tifton, seed=5)


@pytest.fixture(scope="module")
def global_frame(world):
    from clasp_cli.sim.adapters import SimCamera

    cam = SimCamera(world, "global")
    try:
        return cam.grab()
    finally:
        cam.close()


# The detector's first prediction imports triton, whose LLVM segfaults the process when Mesa's
# (MuJoCo's offscreen GL) is already loaded. The commands ready the model before they render
# (perception/yolo.ready_model); the test session, which renders in many tests, does it here.
with contextlib.suppress(ImportError):
    import torch._dynamo  # noqa: F401,E402
