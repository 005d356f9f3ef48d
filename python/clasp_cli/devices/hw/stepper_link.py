"""The host side of the stepper firmware's line protocol (firmware/arduino/PROTOCOL.md) over a
serial port: sequence numbers and checksums, replies matched to requests, unsolicited events
kept, and the azimuth and elevation in joint units."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ...errors import DeviceError

REPLY_TIMEOUT_S = 0.3


def frame(body: str) -> bytes:
    c = 0
    for b in body.encode():
        c ^= b
    return f"{body}*{c:02X}\n".encode()


def unframe(line: str) -> str:
    """The body of a received line, or DeviceError for a garbled one."""
    line = line.strip()
    body, star, tail = line.rpartition("*")
    if not star or len(tail) != 2:
        raise DeviceError(f"stepper controller: unframed line {line!r}")
    c = 0
    for b in body.encode():
        c ^= b
    if f"{c:02X}" != tail.upper():
        raise DeviceError(f"stepper controller: checksum mismatch in {line!r}")
    return body


@dataclass(frozen=True)
class AxisStatus:
    steps: int
    steps_per_s: int
    encoder: int
    configured: bool
    moving: bool
    homing: bool
    stalled: bool
    limit: bool


class StepperLink:
    def __init__(self, port: str, baud: int = 115200, timeout_s: float = REPLY_TIMEOUT_S):
        import serial

        try:
            self.ser = serial.Serial(port, baud, timeout=0.02)
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"cannot open the stepper controller at {port}: {exc}") from None
        self.timeout_s = timeout_s
        self.seq = 0
        self.events: list[str] = []
        self.garbled = 0
        self._buffer = b""

    def close(self) -> None:
        try:
            self.request("STP")
        except DeviceError:
            pass
        try:
            self.ser.close()
        except OSError:
            pass

    def _lines(self, deadline: float):
        # The port is read at least once, and once more after the deadline: a host that was
        # held up past it (a garbage-collector pass) finds the reply that came meanwhile.
        while True:
            past = time.monotonic() >= deadline
            # one byte (or the short timeout), then whatever else is there: a read of a fixed
            # size would wait out the timeout on every short reply
            chunk = self.ser.read(1)
            if chunk and self.ser.in_waiting:
                chunk += self.ser.read(self.ser.in_waiting)
            self._buffer += chunk
            while b"\n" in self._buffer:
                line, self._buffer = self._buffer.split(b"\n", 1)
                yield line.decode(errors="replace")
            if past:
                return

    def request(self, command: str, *args: int) -> list[str]:
        """Send one command; its reply's fields after OK (ERR raises). Events met meanwhile
        are kept in `events`. A port that went away (the cable pulled, the board reset) is a
        DeviceError like any other fault of the controller."""
        import serial

        try:
            return self._request(command, *args)
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"the stepper controller's port {self.ser.port} failed during {command}: {exc}") from None

    def _request(self, command: str, *args: int) -> list[str]:
        self.seq = (self.seq + 1) % 65536
        self.ser.write(frame(" ".join([str(self.seq), command, *map(str, args)])))
        for line in self._lines(time.monotonic() + self.timeout_s):
            if not line.strip():
                continue  # a bare line end (a pty may turn \n into \r\n)
            try:
                body = unframe(line)
            except DeviceError:
                self.garbled += 1  # noise on the line (a half line at connect): not an answer
                continue
            if body.startswith("EVT "):
                self.events.append(body[4:])
                continue
            fields = body.split()
            if fields[0] != str(self.seq):
                continue  # the answer to an earlier request that timed out
            if fields[1] == "ERR":
                raise DeviceError(f"stepper controller refused {command}: {' '.join(fields[2:])}")
            return fields[2:]
        noise = f" ({self.garbled} garbled lines so far)" if self.garbled else ""
        try:  # a lost line: make sure nothing goes on moving on a request the host gave up on
            self.ser.write(frame(f"{(self.seq + 1) % 65536} STP"))
            self.seq = (self.seq + 1) % 65536
        except OSError:
            pass
        raise DeviceError(f"stepper controller did not answer {command} within {self.timeout_s * 1000:.0f} ms{noise}")

    def status(self) -> tuple[bool, list[AxisStatus]]:
        f = [int(v) for v in self.request("STA")]
        axes = []
        for a in range(2):
            pos, vel, enc, flags = f[1 + 4 * a : 5 + 4 * a]
            axes.append(
                AxisStatus(
                    pos, vel, enc, bool(flags & 1), bool(flags & 2), bool(flags & 4), bool(flags & 8), bool(flags & 16)
                )
            )
        return bool(f[0]), axes


# The firmware's CFG bounds (steppers_core.h): beyond them its 32-bit motion arithmetic could
# overflow. Speed: the motion tick's rate, one step a tick at most.
CFG_MAX_SPEED = 2000
CFG_MAX_ACCEL = 1_000_000
CFG_MAX_STEPS_PER_REV = 10_000_000
CFG_MAX_POSITION = 100_000_000


@dataclass(frozen=True)
class StepperAxis:
    name: str
    axis: int
    steps_per_rev: int  # steps per revolution of the joint (the encoder sits on the joint)
    lower: float  # rad
    upper: float
    max_speed: float  # rad/s
    max_accel: float  # rad/s^2

    @property
    def steps_per_rad(self) -> float:
        return self.steps_per_rev / (2 * math.pi)


def stepper_axes(robot_model) -> list[StepperAxis]:
    """The robot file's stepper joints with their limits and the actuators' speed limits."""
    joints = {j.name: (i, j) for i, j in enumerate(robot_model.joints)}
    out = []
    for s in robot_model.steppers.joints:
        i, j = joints[s.name]
        a = robot_model.actuators[i]
        out.append(StepperAxis(s.name, s.axis, s.steps_per_rev, j.lower, j.upper, a.max_speed, a.max_accel))
    return out


FAULT_EVENTS = ("WATCHDOG", "STALL", "LIMIT")


class StepperJoints:
    """The azimuth and elevation through the firmware, in joint units (rad). A fault the
    firmware reported (watchdog, stall, an unexpected limit switch) is raised once, at the
    next call, after the firmware has already stopped the axes."""

    def __init__(self, link: StepperLink, axes: list[StepperAxis]):
        self.link, self.axes = link, {a.name: a for a in axes}
        self._seen = 0

    def _faults(self) -> None:
        new, self._seen = self.link.events[self._seen :], len(self.link.events)
        faults = [e for e in new if e.split()[0] in FAULT_EVENTS]
        if faults:
            raise DeviceError(f"stepper controller stopped the axes: {', '.join(faults)}")

    def configure(self) -> None:
        """Each axis's gearing, profile and soft limits, in steps; what the firmware's arithmetic
        could not hold (its CFG bounds) is refused here, before anything is sent."""
        for a in self.axes.values():
            k = a.steps_per_rad
            values = {
                "steps per revolution": (a.steps_per_rev, CFG_MAX_STEPS_PER_REV),
                "speed": (max(1, int(a.max_speed * k)), CFG_MAX_SPEED),
                "acceleration": (max(1, int(a.max_accel * k)), CFG_MAX_ACCEL),
                "lower limit": (int(math.ceil(a.lower * k)), CFG_MAX_POSITION),
                "upper limit": (int(math.floor(a.upper * k)), CFG_MAX_POSITION),
            }
            for what, (v, most) in values.items():
                if abs(v) > most:
                    raise DeviceError(
                        f"{a.name}: {what} of {v:,} steps is beyond the stepper firmware's {most:,} "
                        "(the robot file's actuator or gearing)"
                    )
            self.link.request("CFG", a.axis, *(v for v, _ in values.values()))

    def command(self, targets: dict[str, float]) -> dict[str, float]:
        sent = {}
        for name, value in targets.items():
            a = self.axes[name]
            v = min(max(value, a.lower), a.upper)
            try:
                self.link.request("MOV", a.axis, int(round(v * a.steps_per_rad)))
            except DeviceError:
                self._faults()  # a refusal after a stall says the stall, not just "STALLED"
                raise
            sent[name] = v
        self._faults()
        return sent

    def state(self) -> tuple[dict[str, float], dict[str, float], bool]:
        """Positions, velocities, and whether the firmware still moves an axis (its own flag:
        short of the target or not yet at rest, which a speed read at one instant can miss)."""
        _, st = self.link.status()
        self._faults()
        return (
            {n: st[a.axis].steps / a.steps_per_rad for n, a in self.axes.items()},
            {n: st[a.axis].steps_per_s / a.steps_per_rad for n, a in self.axes.items()},
            any(st[a.axis].moving for a in self.axes.values()),
        )

    def stop(self) -> None:
        self.link.request("STP")
