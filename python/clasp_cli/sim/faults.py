"""The fault matrix: faults the emulated backend injects into a harvest session, each where it
would happen on the robot (on the Dynamixel line, in the stepper board's plant, in a camera,
in the host, on the disk), and what the toolkit must then do. `clasp harvest --backend
emulated --inject NAME[@SECONDS]` runs a session with one of them; tests/test_fault_matrix.py
runs every row, and the README's reliability section is this table.

Stop categories as ISO 10218-1 / IEC 60204-1 name them: 0, power removed at once (torque
off); 1, a controlled stop, then power removed; 2, a controlled stop with power kept (held).
Each row's `stop` says which the servos and the steppers end in; a fault the toolkit recovers
from ends no session, and its row says what the recovery is."""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from ..errors import InputError

DEFAULT_AT_S = 4.0  # seconds into the session: the arm is on its first move by then (it starts at about 1 s)
REST_WAIT_S = 2.0  # how long the final-state check waits for everything to come to rest
HOST_HANG_S = 2.0  # longer than both watchdogs (the servos' 1.0 s, the stepper firmware's 0.5 s)
OVERLOAD_AT_A = 0.045  # a finger's load that trips the armed overload: its contact level (closing empty draws ~30 mA)


@dataclass
class StopRig:
    """What a fault can reach at one emulated stop: the emulators behind the ports, and the
    host's locks on its two controllers (to hang the host)."""

    chain: object  # sim.emulators.dynamixel_chain.DynamixelChain
    board: object  # sim.emulators.stepper_board.StepperBoard
    cameras: dict  # name -> backends.emulated.SyncedCamera
    host_locks: tuple  # held together, they stop every exchange of the host with its controllers
    servo_ids: dict  # the robot file's servo names -> ids
    records: object | None = None  # harvest.records.SessionRecords


@dataclass(frozen=True)
class Fault:
    name: str
    where: str  # where it is injected
    expect: str  # what the toolkit must do
    ends: str  # "recovered" (the session goes on) or "safe stop"
    inject: Callable[[StopRig], None]
    stop: str = ""  # the stop category each controller ends in (a safe stop)


def _overload(rig: StopRig) -> None:
    rig.chain.servos[rig.servo_ids["finger_left"]].overload_above_a = OVERLOAD_AT_A


def _overload_on_release(rig: StopRig) -> None:
    # a finger's goal at its open end (its ticks grow as it closes); imported here, where the
    # emulators already run, since they bring in the simulator that parsing --inject does not need
    from .emulators.gripper_servos import ZERO

    rig.chain.servos[rig.servo_ids["finger_left"]].overload_on_goal = lambda before, after: after <= ZERO < before


def _hang(rig: StopRig) -> None:
    def hold():
        for lock in rig.host_locks:
            lock.acquire()
        time.sleep(HOST_HANG_S)
        for lock in reversed(rig.host_locks):
            lock.release()

    threading.Thread(target=hold, daemon=True, name="host-hang").start()


def _stop_camera(rig: StopRig) -> None:
    rig.cameras["eye_in_hand"].streaming = False


def _fill_disk(rig: StopRig) -> None:
    rig.records.fill()


def _signal(signum: int) -> Callable[[StopRig], None]:
    return lambda rig: os.kill(os.getpid(), signum)


def _line(kind: str, n: int) -> Callable[[StopRig], None]:
    return lambda rig: rig.chain.line.add(kind, n)


def _board(command: str) -> Callable[[StopRig], None]:
    return lambda rig: rig.board.send(command)


def _cut_line(rig: StopRig) -> None:
    rig.chain.silent = True


SAFE = "safe stop"
# The usual end: bands stopped and the arm held, then the servos' torque off as the devices
# close; the steppers stopped by their firmware and left holding (the elevation carries the arm).
CONTROLLED = "servos 1, steppers 2"

FAULTS = {
    f.name: f
    for f in (
        Fault(
            "dxl-crc",
            "Dynamixel line: one status packet's CRC damaged",
            "the driver reads again; the session goes on",
            "recovered",
            _line("crc", 1),
        ),
        Fault(
            "dxl-drop",
            "Dynamixel line: one status packet lost",
            "the driver reads again; the session goes on",
            "recovered",
            _line("drop", 1),
        ),
        Fault(
            "dxl-truncate",
            "Dynamixel line: one status packet cut short",
            "the driver drains the line and reads again; the session goes on",
            "recovered",
            _line("truncate", 1),
        ),
        Fault(
            "dxl-host-cut",
            "Dynamixel line: the servos hear half of one instruction packet",
            "the servos drop it after a silent gap (parser reset); the host's next packet is heard whole",
            "recovered",
            _line("cut", 1),
        ),
        Fault(
            "dxl-burst",
            "Dynamixel line: every status packet's CRC damaged for 1 s (interference)",
            "one line naming the servo; gripper relaxed, arm held",
            SAFE,
            lambda rig: rig.chain.line.burst(1.0),
            CONTROLLED,
        ),
        Fault(
            "dxl-cable",
            "Dynamixel line: cut both ways (the cable pulled)",
            "one line; every servo stops on its own bus watchdog (1 s), the steppers are stopped",
            SAFE,
            _cut_line,
            "servos 2 (their own watchdog: stopped, holding), steppers 2",
        ),
        Fault(
            "dxl-overload",
            f"a finger servo: overload once its load reaches {OVERLOAD_AT_A * 1000:.0f} mA (its contact: mid-grip)",
            "the servo shuts down; bands stopped, servo rebooted and its configuration restored, "
            "the cluster failed, the session goes on",
            "recovered",
            _overload,
        ),
        Fault(
            "dxl-overload-release",
            "a finger servo: overload as the fingers open after a grip (a stem caught in the finger)",
            "the servo shuts down where the grip is let go; recovered as mid-grip: rebooted, "
            "the cluster failed, the session goes on",
            "recovered",
            _overload_on_release,
        ),
        Fault(
            "host-hang",
            f"the host: every exchange with both controllers held up {HOST_HANG_S:.1f} s",
            "the servos' bus watchdog (address 98) stops them, and the stepper firmware's watchdog "
            "the axes if they moved; the host finds the trip and stops with one line",
            SAFE,
            _hang,
            CONTROLLED,
        ),
        Fault(
            "stepper-stall",
            "stepper plant: axis 0's encoder stops turning (a stalled motor)",
            "the firmware stops both axes (STALL); one line",
            SAFE,
            _board("jam 0"),
            CONTROLLED,
        ),
        Fault(
            "encoder-slip",
            "stepper plant: axis 1's encoder reads 200 steps off (a slipped coupling)",
            "the firmware sees encoder and steps disagree and stops both axes (STALL); one line",
            SAFE,
            _board("slip 1 200"),
            CONTROLLED,
        ),
        Fault(
            "limit-switch",
            "stepper plant: a limit switch closes at its axis's next step towards it (either axis)",
            "the firmware stops the axis (LIMIT); one line",
            SAFE,
            _board("press 0\npress 1"),
            CONTROLLED,
        ),
        Fault(
            "stepper-unplugged",
            "the stepper board's USB link gone (its port closes)",
            "one line; gripper relaxed and the Dynamixel joints held",
            SAFE,
            lambda rig: rig.board.pull_cable(),
            "servos 1, steppers: stopped where their step pulses ended",
        ),
        Fault(
            "camera-stops",
            "the eye-in-hand D435 delivers no more frames",
            "the driver's wait ends (\"Frame didn't arrive\"); one line",
            SAFE,
            _stop_camera,
            CONTROLLED,
        ),
        Fault(
            "disk-full",
            "session.db: the disk full (SQLite's SQLITE_FULL on the next page)",
            "one line; what was committed stays readable",
            SAFE,
            _fill_disk,
            CONTROLLED,
        ),
        Fault("sigint", "the process: SIGINT", "the safe stop, exit 130", SAFE, _signal(signal.SIGINT), CONTROLLED),
        Fault("sigterm", "the process: SIGTERM", "the safe stop, exit 143", SAFE, _signal(signal.SIGTERM), CONTROLLED),
    )
}


def parse_inject(value: str | None) -> tuple[str, float] | None:
    """NAME or NAME@SECONDS (seconds into the session)."""
    if not value:
        return None
    name, sep, at = value.partition("@")
    if name not in FAULTS:
        raise InputError(f"--inject: unknown fault {name!r} (known: {', '.join(FAULTS)})")
    try:
        at_s = float(at) if sep else DEFAULT_AT_S
    except ValueError:
        raise InputError(f"--inject {value!r}: the time after @ is seconds into the session") from None
    if not 0.0 <= at_s <= 3600.0:
        raise InputError(f"--inject {value!r}: the time must lie within the first hour")
    return name, at_s


@dataclass
class FaultInjector:
    """One fault, injected at `at_s` seconds after the session's first stop opened, into
    whichever stop is open then (or the next one to open); and the check of the devices'
    final state when a stop closes, from the emulators' side."""

    name: str
    at_s: float
    records: object | None = None
    fired_s: float | None = None
    final_state: dict = field(default_factory=dict)
    line_faults: dict = field(default_factory=dict)  # what the Dynamixel line did to the packets
    error: str | None = None  # the injection itself failed
    _t0: float | None = None
    _rig: StopRig | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _timer: threading.Thread | None = None

    @property
    def fault(self) -> Fault:
        return FAULTS[self.name]

    def stop_opened(self, rig: StopRig) -> None:
        rig.records = self.records
        with self._lock:
            self._rig = rig
            if self._t0 is None:
                self._t0 = time.monotonic()
                self._timer = threading.Thread(target=self._wait, daemon=True, name="fault-injector")
                self._timer.start()

    def _wait(self) -> None:
        while self.fired_s is None:
            time.sleep(0.02)
            with self._lock:
                now = time.monotonic() - self._t0
                if now >= self.at_s and self._rig is not None:
                    self.fired_s = now
                    try:
                        self.fault.inject(self._rig)
                    except Exception as exc:  # noqa: BLE001 - reported with the session, never lost in a thread
                        self.error = f"{type(exc).__name__}: {exc}"

    def stop_closing(self, rig: StopRig) -> None:
        """After the host let go of the devices, before the emulators go: is everything at rest?"""
        with self._lock:
            self._rig = None
        self.final_state = final_state(rig)
        self.line_faults = {k: self.line_faults.get(k, 0) + v for k, v in rig.chain.line.applied.items()}

    def report(self) -> dict:
        f = self.fault
        return {
            "name": f.name,
            "where": f.where,
            "expect": f.expect,
            "ends": f.ends,
            "stop_category": f.stop,
            "at_s": self.at_s,
            "fired_s": None if self.fired_s is None else round(self.fired_s, 3),
            "line_faults_applied": self.line_faults,
            "injection_error": self.error,
        }


def final_state(rig: StopRig) -> dict:
    """The devices as the emulators see them once they should be at rest: the stepper plant's
    shafts still (two readings apart), and every servo torque-off or holding with no goal
    speed. Waits up to REST_WAIT_S for that (a watchdog needs its period)."""
    from ..devices.hw.dynamixel_tables import MODE_VELOCITY

    deadline = time.monotonic() + REST_WAIT_S
    while True:
        steppers = _stepper_rest(rig.board)
        servos = {}
        names = {i: n for n, i in rig.servo_ids.items()}
        for s in rig.chain.servos.values():
            torque = bool(s.get("torque_enable"))
            speed = s.get("goal_velocity") if s.get("operating_mode") == MODE_VELOCITY else s.get("moving")
            servos[names.get(s.id, str(s.id))] = {
                "torque": torque,
                "driving": torque and speed != 0,
                "bus_watchdog": s.get("bus_watchdog"),
                "hardware_error": s.hardware_error,
            }
        at_rest = steppers.get("moving") is False and not any(v["driving"] for v in servos.values())
        if at_rest or time.monotonic() > deadline:
            return {"steppers": steppers, "servos": servos, "at_rest": at_rest}
        time.sleep(0.1)


def _stepper_rest(board) -> dict:
    if board.proc.poll() is not None:
        return {"moving": False, "board": "gone (no more step pulses)"}
    a = board.where()
    time.sleep(0.1)
    b = board.where()
    return {"moving": a != b, "steps": list(b)}
