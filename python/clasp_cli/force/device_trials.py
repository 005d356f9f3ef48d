"""SPEC 6's trial through the drivers: the gripper on the Dynamixel bus, Fz from the Net F/T,
whether emulated (with the gripper bench behind both) or real (a person places each sphere on
the sensor)."""

from __future__ import annotations

import numpy as np

from .sweep import CLOSE_S, ROLL_S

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
