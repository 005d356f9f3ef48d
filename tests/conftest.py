import contextlib
import math
from pathlib import Path

import numpy as np
import pytest

from clasp_cli.robot import load_robot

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


@pytest.fixture(scope="session")
def robot():
    return load_robot(ROOT / "calib" / "robot.yaml")


@pytest.fixture()
def random_q(robot):
    def draw(n, seed=0):
        lo, hi = robot.limits
        return lo + (hi - lo) * np.random.default_rng(seed).random((n, 6))

    return draw


# The detector's first prediction imports triton, whose LLVM segfaults the process when Mesa's
# (MuJoCo's offscreen GL) is already loaded. The commands ready the model before they render
# (perception/yolo.ready_model); the test session, which renders in many tests, does it here.
with contextlib.suppress(ImportError):
    import torch._dynamo  # noqa: F401,E402
