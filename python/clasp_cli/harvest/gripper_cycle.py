"""One gripper cycle: the SPEC 5.4 controller ticking at its rate over the Gripper port,
until it ends or a time limit passes. Shared by the harvest loop and `clasp gripper test`."""

from __future__ import annotations

from typing import Callable

from ..control.gripper import GripperCommand, GripperController, GripperSample, State
from ..devices.ports import GripperState


def run_cycle(gripper, clock, ctl: GripperController, vision_count: Callable[[], int], limit_s: float,
              on_tick: Callable[[GripperState, GripperCommand], None] = lambda s, c: None) -> None:
    dt = 1.0 / ctl.p.rate_hz
    t0 = clock.now()
    want_vision = False
    while ctl.state not in (State.DONE, State.FAULT) and clock.now() - t0 < limit_s:
        s = gripper.state()
        count = vision_count() if want_vision else None
        cmd = ctl.tick(GripperSample(s.t, s.finger_current, s.finger_position, servo_error=bool(s.faults),
                                     vision_mature_count=count))
        want_vision = cmd.want_vision
        gripper.set_fingers(cmd.finger_position_m, cmd.finger_current_a)
        gripper.set_bands(cmd.band_velocity_m_s)
        on_tick(s, cmd)
        clock.sleep_until(s.t + dt)
    if ctl.state not in (State.DONE, State.FAULT):
        ctl.termination = "time limit"
