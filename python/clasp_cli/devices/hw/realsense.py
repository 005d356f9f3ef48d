"""The Intel RealSense D435 through pyrealsense2, live or from a recording: colour and depth
aligned to colour, as the Camera port's frames.

The camera's pose is not the camera's to know: `pose()` gives T_base_cam at grab time (for
the eye-in-hand D435, the arm's forward kinematics times the hand-eye transform).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ...errors import DeviceError
from ..ports import CameraFrame, Intrinsics

WAIT_MS = 1000


def no_frame(detail: str) -> DeviceError:
    """librealsense's wait ended without a frame set (its words in `detail`: "Frame didn't
    arrive within 1000"): the camera stopped streaming, or its USB link did."""
    return DeviceError(f"RealSense: no frame within {WAIT_MS} ms ({detail})")


def _rs():
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise DeviceError(
            f"pyrealsense2 cannot be loaded ({exc}); `pip install pyrealsense2` and, on Debian, "
            "`apt-get install libusb-1.0-0`"
        ) from None
    return rs


class RealSenseCamera:
    name = "eye_in_hand"

    def __init__(
        self,
        pose: Callable[[], np.ndarray],
        recording: str | Path | None = None,
        serial: str | None = None,
        width: int = 1280,
        height: int = 720,
        fps: int = 15,
    ):
        rs = self.rs = _rs()
        self.pose = pose
        self.pipeline = rs.pipeline()
        config = rs.config()
        if recording is not None:
            if not Path(recording).is_file():
                raise DeviceError(f"{recording}: no such RealSense recording")
            config.enable_device_from_file(str(recording), repeat_playback=False)
        else:
            if serial:
                config.enable_device(serial)
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
            config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise DeviceError(f"RealSense: {exc}" + ("" if recording else " (is a D435 connected?)")) from None
        device = profile.get_device()
        if recording is not None:
            device.as_playback().set_real_time(False)  # every recorded frame, as fast as they are asked for
        self.depth_scale = device.first_depth_sensor().get_depth_scale()
        self.align = rs.align(rs.stream.color)
        color = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self._intrinsics = Intrinsics(color.width, color.height, color.fx, color.fy, color.ppx, color.ppy)

    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def grab(self) -> CameraFrame:
        try:
            frames = self.align.process(self.pipeline.wait_for_frames(WAIT_MS))
        except RuntimeError as exc:
            raise no_frame(str(exc)) from None
        depth, color = frames.get_depth_frame(), frames.get_color_frame()
        if not depth or not color:
            raise DeviceError("RealSense: a frame set without both depth and colour")
        z = np.asanyarray(depth.get_data()).astype(np.float32) * self.depth_scale
        z[z <= 0] = np.nan  # 0 is "no depth" on the wire
        return CameraFrame(
            color.get_timestamp() / 1000.0,
            np.asanyarray(color.get_data()).copy(),
            z,
            self._intrinsics,
            np.asarray(self.pose(), float),
        )

    def close(self) -> None:
        try:
            self.pipeline.stop()
        except RuntimeError:
            pass


def record(path: str | Path, frames: list[CameraFrame], fps: int = 15) -> None:
    """Write frames (from the simulator, say) as a RealSense recording through a
    software_device, so that the driver's playback path can be tested without a camera. The
    file is complete only once the recorder is released."""
    rs = _rs()
    if not frames:
        raise DeviceError("nothing to record")
    intr = frames[0].intrinsics
    ri = rs.intrinsics()
    ri.width, ri.height, ri.fx, ri.fy, ri.ppx, ri.ppy = intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy
    ri.model, ri.coeffs = rs.distortion.none, [0.0] * 5
    device = rs.software_device()
    sensors, profiles = [], []
    for uid, (name, kind, fmt, bpp) in enumerate(
        (("Depth", rs.stream.depth, rs.format.z16, 2), ("Color", rs.stream.color, rs.format.rgb8, 3))
    ):
        sensor = device.add_sensor(name)
        if kind == rs.stream.depth:
            sensor.add_read_only_option(rs.option.depth_units, 0.001)
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height = kind, 0, uid, intr.width, intr.height
        vs.fps, vs.bpp, vs.fmt, vs.intrinsics = fps, bpp, fmt, ri
        profiles.append(sensor.add_video_stream(vs).as_video_stream_profile())
        sensors.append(sensor)
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    profiles[0].register_extrinsics_to(profiles[1], identity)  # depth rendered in the colour camera's frame
    recorder = rs.recorder(str(path), device)
    queues = [rs.frame_queue(len(frames) + 1) for _ in sensors]
    for sensor, profile, q in zip(sensors, profiles, queues):
        sensor.open(profile)
        sensor.start(q)
    keep = []  # pixel buffers must outlive the frames
    for k, f in enumerate(frames):
        depth_mm = np.rint(np.nan_to_num(f.depth_m * 1000.0, nan=0.0)).clip(0, 65535).astype(np.uint16)
        for sensor, profile, pixels, bpp in (
            (sensors[0], profiles[0], depth_mm, 2),
            (sensors[1], profiles[1], np.ascontiguousarray(f.rgb), 3),
        ):
            keep.append(pixels)
            vf = rs.software_video_frame()
            vf.pixels, vf.bpp, vf.stride = pixels, bpp, intr.width * bpp
            vf.timestamp, vf.domain = 1000.0 * (k + 1) / fps, rs.timestamp_domain.hardware_clock
            vf.frame_number, vf.profile = k + 1, profile
            sensor.on_video_frame(vf)
    for sensor in sensors:
        sensor.stop()
        sensor.close()
    recorder.pause()
    del recorder
