"""The map of where the arm can scan and harvest (planning.reach), against plan_scans itself."""

import numpy as np
import pytest

from clasp_cli.planning.reach import HarvestReach
from clasp_cli.planning.scan import plan_scans


@pytest.fixture(scope="module")
def reach(robot):
    return HarvestReach(robot)


def test_the_map_holds_every_region_plan_scans_takes_and_not_many_more(robot, reach):
    rng = np.random.default_rng(3)
    q0 = np.clip(np.zeros(6), *robot.limits)
    # points in front of the arm, across the azimuth range and beyond it
    bearing = rng.uniform(np.radians(-120), np.radians(100), 150)
    R, Z = rng.uniform(0.6, 1.6, 150), rng.uniform(0.0, 1.2, 150)
    pts = np.column_stack([R * np.cos(bearing), R * np.sin(bearing), Z])
    taken = np.array([bool(plan_scans(robot, [p], q0)[0]) for p in pts])
    inside = reach.contains(pts)
    assert taken.sum() >= 10
    assert inside[taken].all()  # never a region lost
    assert inside.sum() <= 2 * taken.sum()  # and no mere box round the arm: a grown edge
    lower, upper = robot.limits
    beyond = (bearing < lower[0] - 0.1) | (bearing > upper[0] + 0.1)
    assert beyond.sum() > 5 and not inside[beyond].any()
