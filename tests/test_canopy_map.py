"""The canopy map of a known scene: a wall at a known depth seen by a camera at a known pose."""

from __future__ import annotations

import numpy as np
import pytest

from clasp_cli.devices.ports import CameraFrame, Intrinsics
from clasp_cli.perception.canopy_map import BERRY, FREE, OCCUPIED, UNKNOWN, CanopyMap, MapBox


def _wall_frame(depth_m: float, box=None) -> CameraFrame:
    """A 160 x 120 camera at the base's origin looking along +x (optical z), a flat wall
    `depth_m` ahead filling its view; `box` (pixels) reads as missing depth, as holes do."""
    w, h = 160, 120
    depth = np.full((h, w), depth_m, np.float32)
    if box is not None:
        x0, y0, x1, y1 = box
        depth[y0 : y1 + 1, x0 : x1 + 1] = np.nan
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # optical z = base x
    return CameraFrame(0.0, np.zeros((h, w, 3), np.uint8), depth, Intrinsics(w, h, 100.0, 100.0, 79.5, 59.5), T)


@pytest.fixture
def wall_map():
    m = CanopyMap(MapBox(np.array([0.2, -0.4, -0.4]), 0.8))
    m.integrate(_wall_frame(0.6))
    return m


def test_a_wall_is_occupied_where_it_stands_free_before_it_and_unknown_behind_it(wall_map):
    on_axis = lambda x: np.array([[x, 0.0, 0.0]])  # noqa: E731
    assert wall_map.state_at(on_axis(0.35))[0] == FREE
    assert wall_map.state_at(on_axis(0.5))[0] == FREE
    assert wall_map.state_at(on_axis(0.605))[0] == OCCUPIED  # the voxel holding the surface
    assert wall_map.state_at(on_axis(0.9))[0] == UNKNOWN  # hidden behind it
    # beside the view (the camera sees +-39 deg across): no ray went there
    assert wall_map.state_at(np.array([[0.3, 0.35, 0.0]]))[0] == UNKNOWN
    s = wall_map.states()
    occupied_x = wall_map.centres(np.argwhere(s == OCCUPIED))[:, 0]
    assert np.all(np.abs(occupied_x - 0.6) <= 2.5 * wall_map.voxel_m)  # only about the wall


def test_a_berry_box_is_left_out_of_the_map_and_gives_a_point():
    m = CanopyMap(MapBox(np.array([0.2, -0.4, -0.4]), 0.8))
    frame = _wall_frame(0.6)
    m.integrate(frame, berry_boxes=[(70, 50, 89, 69)])  # 20 x 20 px about the image centre
    assert len(m.berry_points) == 1
    assert m.berry_points[0] == pytest.approx([0.6, 0.0, 0.0], abs=0.005)
    # the rays of the berry's pixels were left out: the wall behind it is not marked there
    assert m.state_at(np.array([[0.61, 0.0, 0.0]]))[0] != OCCUPIED
    assert m.state_at(np.array([[0.61, 0.25, 0.0]]))[0] == OCCUPIED


def test_what_a_later_view_cannot_see_keeps_what_an_earlier_saw(wall_map):
    wall_map.integrate(_wall_frame(0.4))  # something nearer, hiding the wall from the second view
    assert wall_map.looks == 2
    assert wall_map.state_at(np.array([[0.405, 0.0, 0.0]]))[0] in (FREE, OCCUPIED)  # seen by both
    assert wall_map.state_at(np.array([[0.605, 0.0, 0.0]]))[0] == OCCUPIED  # the first view's wall
    assert wall_map.state_at(np.array([[2.0, 0.0, 0.0], [-5.0, 0.0, 0.0]])).tolist() == [UNKNOWN, UNKNOWN]  # outside


def test_a_detected_berry_is_an_obstacle_to_plan_round_though_not_canopy():
    m = CanopyMap(MapBox(np.array([0.2, -0.4, -0.4]), 0.8))
    m.integrate(_wall_frame(0.6), berry_boxes=[(70, 50, 89, 69)])
    at_berry = np.array([[0.6, 0.0, 0.0]])
    assert m.state_at(at_berry)[0] != OCCUPIED
    assert m.obstacles_at(at_berry)[0] == BERRY
    assert m.obstacles_at(np.array([[0.605, 0.2, 0.0]]))[0] == OCCUPIED  # the wall beside it
    assert m.obstacles_at(np.array([[0.4, 0.1, 0.0]]))[0] == FREE  # the air before the wall


def test_the_berry_a_point_would_brush_is_named_and_a_spared_one_is_not():
    m = CanopyMap(MapBox(np.array([0.2, -0.4, -0.4]), 0.8))
    m.berry_points = [np.array([0.6, 0.0, 0.0]), np.array([0.6, 0.2, 0.0])]
    points = np.array([[0.61, 0.0, 0.0], [0.6, 0.21, 0.01], [0.6, 0.1, 0.0]])  # near each, and between
    assert m.berry_met(points).tolist() == [0, 1, -1]
    spare_first = lambda b: np.abs(b[:, 1]) < 0.05  # noqa: E731
    assert m.berry_met(points, spare_first).tolist() == [-1, 1, -1]
    assert m.obstacles_at(points, spare_first)[0] != BERRY and m.obstacles_at(points, spare_first)[1] == BERRY
    assert CanopyMap(m.box).berry_met(points).tolist() == [-1, -1, -1]  # no berries seen
