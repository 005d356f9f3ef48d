"""The ZED 2 (the global, eye-to-hand camera) through the ZED SDK's own `pyzed`.

The SDK is not on PyPI (the PyPI package named `pyzed` is unrelated and must not be used): it
comes with Stereolabs' installer, which needs CUDA. Without it, one clear error says so.
"""

from __future__ import annotations

import numpy as np

from ...errors import DeviceError
from ..ports import CameraFrame, Intrinsics


def _sl():
    try:
        import pyzed.sl as sl
    except ImportError:
        raise DeviceError(
            "the ZED 2 needs the ZED SDK's Python API (pyzed.sl), installed by Stereolabs' ZED SDK "
            "installer (with its get_python_api.py); the PyPI package called pyzed is not it"
        ) from None
    return sl


class ZedCamera:
    name = "global"

    def __init__(self, T_base_cam: np.ndarray, serial: int | None = None, svo: str | None = None):
        sl = self.sl = _sl()
        init = sl.InitParameters()
        init.camera_resolution = sl.RESOLUTION.HD720
        init.depth_mode = sl.DEPTH_MODE.NEURAL
        init.coordinate_units = sl.UNIT.METER
        if svo:
            init.set_from_svo_file(svo)
        elif serial is not None:
            init.set_from_serial_number(serial)
        self.zed = sl.Camera()
        status = self.zed.open(init)
        if status != sl.ERROR_CODE.SUCCESS:
            raise DeviceError(f"ZED 2: {status}")
        cam = self.zed.get_camera_information().camera_configuration.calibration_parameters.left_cam
        res = self.zed.get_camera_information().camera_configuration.resolution
        self._intrinsics = Intrinsics(res.width, res.height, cam.fx, cam.fy, cam.cx, cam.cy)
        self.T_base_cam = np.asarray(T_base_cam, float)  # eye-to-hand: fixed, from hand-eye calibration
        self.image, self.depth = sl.Mat(), sl.Mat()

    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def grab(self) -> CameraFrame:
        sl = self.sl
        if self.zed.grab() != sl.ERROR_CODE.SUCCESS:
            raise DeviceError("ZED 2: no frame")
        self.zed.retrieve_image(self.image, sl.VIEW.LEFT)
        self.zed.retrieve_measure(self.depth, sl.MEASURE.DEPTH)
        rgb = self.image.get_data()[:, :, 2::-1].copy()  # BGRA to RGB
        z = self.depth.get_data().astype(np.float32)
        z[~np.isfinite(z) | (z <= 0)] = np.nan
        t = self.zed.get_timestamp(sl.TIME_REFERENCE.IMAGE).get_milliseconds() / 1000.0
        return CameraFrame(t, rgb, z, self._intrinsics, self.T_base_cam)

    def close(self) -> None:
        self.zed.close()
