"""SPEC 6's trial through the real drivers: the gripper on the Dynamixel bus, Fz from the Net
F/T; on the emulated backend both against their emulators with the gripper bench behind them,
on hw against the devices themselves (a person places each sphere on the sensor)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..devices.hw.netft import NetFT, read_calibration
from ..harvest.gripper_ports import gripper_on
from ..robot.model import RobotModel
from .sweep import CLOSE_S, FT_RATE_HZ, ROLL_S

UNLOADED_S = 0.3


def trial_on_devices(gripper, clock, sensor, stroke_m: float, offset_a: float, band_speed_m_s: float) -> dict:
    """Measure the unloaded currents, close on the sphere at mu + offset, roll the bands and
    record Fz at the sensor's rate; the fingers open and the bands stop at the end, always."""
    try:
        gripper.set_bands(np.zeros(2))
        gripper.set_fingers(np.zeros(2), np.full(2, 0.05))
        samples, end = [], clock.now() + UNLOADED_S
        while clock.now() < end:
            samples.append(gripper.state().finger_current)
            clock.sleep_until(clock.now() + 0.02)
        mu = np.mean(samples, axis=0)
        gripper.set_fingers(np.full(2, stroke_m), mu + offset_a)
        clock.sleep_until(clock.now() + CLOSE_S)
        gripper.set_bands(np.full(2, band_speed_m_s))
        t, fz, end = [], [], clock.now() + ROLL_S
        while clock.now() < end:
            s = sensor.read()
            t.append(clock.now())
            fz.append(float(s.force_n[2]))
        return {"t": np.array(t) - t[0], "fz": np.array(fz)}
    finally:
        gripper.set_bands(np.zeros(2))
        gripper.set_fingers(np.zeros(2), np.full(2, 0.05))


def emulated_trial(robot: RobotModel, d_m: float, offset_a: float, seed: int, gravity_world=(0, 0, -9.81)) -> dict:
    from ..sim.emulators.netft_box import NetFTBox
    from ..sim.gripper_physics import BAND_SPEED_M_S, GripperBench
    import tempfile
    bench = GripperBench(robot, seed, sphere_d_m=d_m, gravity_world=gravity_world)

    def wrench():
        fz = bench.fz_log.fz[-1] if bench.fz_log.fz else 0.0
        return np.array([0.0, 0.0, fz, 0.0, 0.0, 0.0])

    with NetFTBox(wrench, rate_hz=FT_RATE_HZ) as box, tempfile.TemporaryDirectory() as tmp, \
            gripper_on("emulated", robot, bench) as (gripper, clock), \
            NetFT(box.host, read_calibration(str(box.netftapi2_xml(tmp))), port=box.port) as sensor:
        return trial_on_devices(gripper, clock, sensor, robot.gripper.finger_stroke_m, offset_a, BAND_SPEED_M_S)


def hw_trials(robot: RobotModel, port: str, netft_host: str, diameters_mm, offsets_ma, reps: int,
              place: Callable[[float], None]) -> list[dict]:
    """The real sweep: `place(d_mm)` lets the operator put the next sphere on the sensor."""
    from ..sim.gripper_physics import BAND_SPEED_M_S
    trials = []
    with gripper_on("hw", robot, None, port) as (gripper, clock), \
            NetFT(netft_host, read_calibration(f"http://{netft_host}/netftapi2.xml")) as sensor:
        for d in diameters_mm:
            place(d)
            sensor.bias()
            for off in offsets_ma:
                for rep in range(reps):
                    tr = trial_on_devices(gripper, clock, sensor, robot.gripper.finger_stroke_m, off / 1000,
                                          BAND_SPEED_M_S)
                    trials.append({"offset_ma": off, "diameter_mm": d, "repetition": rep, **tr})
    return trials
