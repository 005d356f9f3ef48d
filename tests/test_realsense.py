"""The RealSense driver's playback path on a recording made from simulator frames."""

import numpy as np
import pytest

from clasp_cli.devices.hw.realsense import RealSenseCamera, record
from clasp_cli.errors import DeviceError
from clasp_cli.planning.scan import plan_scans
from clasp_cli.robot import load_robot
from clasp_cli.sim.adapters import SimCamera
from clasp_cli.sim.world import SimWorld
from clasp_cli.site import load_site


@pytest.fixture(scope="module")
def sim_frames():
    robot = load_robot()
    world = SimWorld(robot, load_site("lab"), seed=1)
    scans, _, _ = plan_scans(robot, [c.centroid for c in world.field.clusters], np.zeros(6))
    world.set_configuration(scans[0].q)  # looking at a cluster on the bench
    cam = SimCamera(world, "eye_in_hand", seed=0, scale=0.25)
    frames = [cam.grab() for _ in range(8)]  # spares: a busy machine may see several dropped
    cam.close()
    return frames


def test_playback_of_a_recording_of_simulator_frames(tmp_path, sim_frames):
    path = tmp_path / "d435.db3"
    record(path, sim_frames)
    pose = np.eye(4)
    cam = RealSenseCamera(lambda: pose, recording=path)
    try:
        intr = cam.intrinsics()
        src = sim_frames[0].intrinsics
        assert (intr.width, intr.height) == (src.width, src.height) and intr.fx == pytest.approx(src.fx, rel=1e-6)
        got = []
        while True:
            try:
                got.append(cam.grab())
            except DeviceError:
                break  # the end of the recording
    finally:
        cam.close()
    # librealsense may drop frames of a playback (the first, or more on a busy machine): each
    # frame played is matched to the one recorded by its timestamp ((k + 1) / 15 s)
    assert len(got) >= 2
    for last in got:
        ref = sim_frames[int(round(last.t * 15)) - 1]
        assert np.array_equal(last.rgb, ref.rgb)
        ok = np.isfinite(ref.depth_m) & np.isfinite(last.depth_m)
        assert ok.mean() > 0.5
        err = np.abs(last.depth_m[ok] - ref.depth_m[ok])
        # millimetre units on the wire; aligning depth to colour may move a pixel at a depth edge
        assert np.median(err) <= 0.0005 and np.mean(err <= 0.0006) > 0.99
        assert np.mean(np.isnan(last.depth_m) == np.isnan(ref.depth_m)) > 0.97  # holes: the same, edges aside
    assert np.array_equal(last.T_base_cam, pose)


def test_a_missing_recording_is_one_clear_error(tmp_path):
    with pytest.raises(DeviceError, match="no such RealSense recording"):
        RealSenseCamera(lambda: np.eye(4), recording=tmp_path / "none.db3")


def test_the_zed_without_its_sdk_says_what_to_install():
    import importlib.util

    from clasp_cli.devices.hw.zed import ZedCamera

    if importlib.util.find_spec("pyzed") is not None:
        pytest.skip("a pyzed is installed here")
    with pytest.raises(DeviceError, match="ZED SDK"):
        ZedCamera(np.eye(4))
