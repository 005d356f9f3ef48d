"""Dynamixel bus timing against the Protocol 2.0 emulator on a pseudo-terminal.

- Round trip of one sync read of feedback (current/load, velocity, position) from 7 servos,
  against the peer way of getting the same data: 7 separate reads of the same block
  (dynamixel-sdk's read-TxRx), in the same run.
- The control rate a gripper loop achieves through the real driver (sync read of the four
  gripper servos, sync writes of goal current, goal position and band velocity) at a 50 Hz target.

A pseudo-terminal has no baud-rate delay: on a real 1 Mbps line add about 10 us per byte.
"""

from __future__ import annotations

import statistics
import time

from clasp_cli.devices.hw.clock import WallClock
from clasp_cli.devices.hw.dynamixel import DynamixelBus
from clasp_cli.devices.hw.dynamixel_gripper import DynamixelGripper, servo_specs
from clasp_cli.devices.hw.dynamixel_tables import FEEDBACK_ADDRESS, FEEDBACK_SIZE, model
from clasp_cli.robot import load_robot
from clasp_cli.sim.emulators.dynamixel_chain import DynamixelChain, EmulatedServo

N = 300


def main() -> None:
    robot = load_robot()
    specs = servo_specs(robot.model, [s.name for s in robot.model.bus.servos])
    with DynamixelChain([EmulatedServo(s.id, model(s.model)) for s in robot.model.bus.servos]) as chain:
        bus = DynamixelBus(chain.port, robot.model.bus.baud, specs)
        bus.connect()
        names = [s.name for s in specs][:7]
        sync, single = [], []
        for _ in range(N):
            t = time.perf_counter()
            bus.feedback(names)
            sync.append(time.perf_counter() - t)
            t = time.perf_counter()
            for s in specs[:7]:
                bus.ph.readTxRx(bus.port, s.id, FEEDBACK_ADDRESS, FEEDBACK_SIZE)
            single.append(time.perf_counter() - t)
        ms = statistics.median(sync) * 1e3, statistics.median(single) * 1e3
        print(
            f"7-servo feedback: sync read {ms[0]:.2f} ms median, 7 single reads {ms[1]:.2f} ms (x{ms[1] / ms[0]:.1f})"
        )

        bus.configure()
        clock = WallClock()
        gripper = DynamixelGripper(bus, clock)
        ticks, t_end = [], clock.now() + 5.0
        while clock.now() < t_end:
            s = gripper.state()
            gripper.set_fingers(s.finger_position, [0.03, 0.03])
            gripper.set_bands([0.0, 0.0])
            ticks.append(s.t)
            clock.sleep_until(s.t + 0.02)
        period = statistics.median(b - a for a, b in zip(ticks, ticks[1:]))
        print(
            f"gripper loop: {len(ticks) / 5.0:.1f} Hz achieved at a 50 Hz target (median period {period * 1e3:.1f} ms)"
        )
        bus.close()


if __name__ == "__main__":
    main()
