"""One gripper cycle: the SPEC 5.4 controller ticking at its rate over the Gripper port, until
it ends or a time limit passes. The harvest runs it in two phases (the grasp until bilateral
contact, then the harvest), the gripper test in one."""

from __future__ import annotations

from typing import Callable

from ..control.gripper import GripperCommand, GripperController, GripperSample, State
from ..devices.ports import GripperState

Tick = Callable[[GripperState, GripperCommand], None]


class GripCycle:
    def __init__(
        self,
        gripper,
        clock,
        ctl: GripperController,
        vision_count: Callable[[], int],
        limit_s: float,
        on_tick: Tick = lambda s, c: None,
    ):
        self.gripper, self.clock, self.ctl = gripper, clock, ctl
        self.vision_count, self.on_tick = vision_count, on_tick
        self.dt = 1.0 / ctl.p.rate_hz
        self.t0 = clock.now()
        self.limit_s = limit_s
        self.want_vision = False
        self.next_tick: float | None = None  # where a paused cycle sleeps to before its next tick

    @property
    def ended(self) -> bool:
        return self.ctl.state in (State.DONE, State.FAULT)

    def run(self, until: Callable[[], bool] = lambda: False) -> bool:
        """Tick until the controller ends, the time limit passes ("time limit") or, after a
        tick, `until()` holds: then the cycle pauses where it is and True is returned (run it
        again to go on)."""
        if self.next_tick is not None:
            self.clock.sleep_until(self.next_tick)
            self.next_tick = None
        ctl = self.ctl
        while not self.ended and self.clock.now() - self.t0 < self.limit_s:
            s = self.gripper.state()
            count = self.vision_count() if self.want_vision else None
            cmd = ctl.tick(
                GripperSample(
                    s.t, s.finger_current, s.finger_position, servo_error=bool(s.faults), vision_mature_count=count
                )
            )
            self.want_vision = cmd.want_vision
            self.gripper.set_fingers(cmd.finger_position_m, cmd.finger_current_a)
            self.gripper.set_bands(cmd.band_velocity_m_s)
            self.on_tick(s, cmd)
            if until():
                self.next_tick = s.t + self.dt
                return True
            self.clock.sleep_until(s.t + self.dt)
        if not self.ended:
            ctl.termination = "time limit"
        return False


def run_cycle(
    gripper,
    clock,
    ctl: GripperController,
    vision_count: Callable[[], int],
    limit_s: float,
    on_tick: Tick = lambda s, c: None,
) -> None:
    """The whole cycle at once."""
    GripCycle(gripper, clock, ctl, vision_count, limit_s, on_tick).run()
