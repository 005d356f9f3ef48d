"""The Dynamixel bus (Protocol 2.0) through dynamixel-sdk: connect and check every servo of
the robot file, sync reads of feedback and sync writes of goals, joint units through each
servo's gearing, and a safe stop (torque off everywhere) when the bus fails.

The servos' bus watchdog (address 98) is armed at configuration, so that a host that dies or
hangs leaves no servo driving: a heartbeat thread keeps it fed while the host is alive but
quiet (inference, planning), and reads each servo's alert and watchdog state as it does. A
servo's hardware error (an overload mid-grip) is a ServoAlert: that servo shut itself down,
the others were left holding, and `recover` reboots it and restores what was configured."""

from __future__ import annotations

import functools
import glob
import math
import os
import select
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import dynamixel_sdk as sdk
import serial

from ...errors import DeviceError, ServoAlert
from .dynamixel_tables import (
    BUS_WATCHDOG_TRIPPED,
    BUS_WATCHDOG_UNIT_S,
    CURRENT_UNIT_A,
    FEEDBACK_ADDRESS,
    FEEDBACK_SIZE,
    ITEMS,
    LOAD_UNIT,
    MODEL_BY_NUMBER,
    RAD_S_PER_UNIT,
    TICKS_PER_REV,
    Model,
    hardware_errors,
)

RAD_PER_TICK = 2 * math.pi / TICKS_PER_REV
ALERT = 0x80
READ_WAIT_S = 0.0005
DRAIN_QUIET_S, DRAIN_LIMIT_S = 0.005, 0.1  # a line quiet for 5 ms (500 bytes at 1 Mbaud) is drained
# The bus watchdog's period: well beyond any pause of a live host (a full garbage-collector
# pass took 75 ms, compiling a stop's world holds the interpreter 0.4 s, twice that on a busy
# machine), short enough that a servo is stopped within a second of the host's death.
BUS_WATCHDOG_S = 1.0
HEARTBEAT_S = 0.1  # every servo's watchdog read this often: it feeds them and finds a trip or an alert
REBOOT_WAIT_S = 0.5  # a rebooted XC servo answers again within this
# What configuration leaves in a servo's RAM, which a Reboot clears: restored after one.
RAM_CONFIGURATION = ("profile_acceleration", "profile_velocity", "bus_watchdog")


@dataclass(frozen=True)
class ServoSpec:
    name: str
    id: int
    model: Model
    mode: int
    scale: float = 1.0  # joint unit (rad or m) per radian of the horn
    zero_tick: int = TICKS_PER_REV // 2


@dataclass(frozen=True)
class Feedback:
    position: float  # joint unit
    velocity: float  # joint unit per s
    current_a: float | None  # signed, positive driving the joint positive; None without current sensing (XC430, 2XC430)
    load: float | None = None  # signed fraction of the servo's maximum torque, where address 126 is Present Load


def set_low_latency(port_name: str) -> str:
    """FTDI adapters buffer for 16 ms by default; 1 ms keeps a 50 Hz loop's reads short. Best
    effort: it needs the sysfs file and the right to write it (and a pty has neither)."""
    dev = os.path.basename(os.path.realpath(port_name))
    for path in glob.glob(f"/sys/bus/usb-serial/devices/{dev}/latency_timer"):
        try:
            Path(path).write_text("1")
            return "latency timer 1 ms"
        except OSError as exc:
            return f"latency timer left as it is ({exc.strerror})"
    return "latency timer: not an FTDI adapter"


class WaitingPort(sdk.PortHandler):
    """dynamixel-sdk's port, with a read that waits for the line: the SDK polls a read in a
    loop until a status packet is whole or its timeout passes, and with its non-blocking read
    that loop keeps a core and the GIL to itself; the host's other threads (the arm's stream,
    the perception) and anything else on the machine then wait for it. Here a read that finds
    nothing waits up to READ_WAIT_S in select() first, which lets both go."""

    def readPort(self, length):
        if not self.ser.in_waiting:
            select.select([self.ser.fileno()], [], [], READ_WAIT_S)
        return self.ser.read(length)

    def drain(self) -> None:
        """Discard what comes on the line until it has been quiet for DRAIN_QUIET_S: after a
        lost or damaged status packet the rest of that read's packets are still on their way,
        and cleared only once they would be read as the next transaction's answers."""
        end = time.monotonic() + DRAIN_LIMIT_S
        while time.monotonic() < end:
            self.ser.reset_input_buffer()
            if not select.select([self.ser.fileno()], [], [], DRAIN_QUIET_S)[0]:
                return


def _transaction(method):
    """One transaction at a time; a fault the heartbeat found is raised at the next one, and a
    port that went away under the SDK (the adapter unplugged) is a DeviceError like the rest."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self.lock:
            if self.fault is not None:
                fault, self.fault = self.fault, None
                raise fault
            try:
                return method(self, *args, **kwargs)
            except (serial.SerialException, OSError) as exc:
                raise DeviceError(f"{self.port_name}: the port failed ({exc})") from None

    return locked


class DynamixelBus:
    def __init__(self, port: str, baud: int, servos: list[ServoSpec]):
        self.port_name, self.baud = port, baud
        self.servos = {s.name: s for s in servos}
        self.port = WaitingPort(port)
        self.ph = sdk.PacketHandler(2.0)
        self.latency_note = ""
        self.lock = threading.RLock()  # one transaction at a time (the arm streams from a thread)
        self.configured: dict[str, dict[str, int]] = {n: {} for n in self.servos}  # name -> item -> value
        self.fault: DeviceError | None = None  # what the heartbeat found, raised at the next call
        self._heartbeat: threading.Thread | None = None
        self._missed = 0  # heartbeats in a row that lost an answer
        self._last_beat = time.monotonic()  # when the servos' watchdogs were last read
        self._closing = threading.Event()

    # -- connection ---------------------------------------------------------------------------
    def open(self) -> None:
        try:
            ok = self.port.openPort()
        except Exception as exc:  # pyserial raises its own types for a missing or busy port
            raise DeviceError(f"cannot open {self.port_name}: {exc}") from None
        if not ok or not self.port.setBaudRate(self.baud):
            raise DeviceError(f"cannot open {self.port_name} at {self.baud} baud")
        self.latency_note = set_low_latency(self.port_name)
        try:
            self.port.ser.set_low_latency_mode(True)
        except (AttributeError, ValueError, OSError):
            pass  # not on this port (a pseudo-terminal has no such mode)

    def scan(self) -> dict[int, tuple[int, int]]:
        """Every servo on the line: id -> (model number, firmware version)."""
        found, result = self.ph.broadcastPing(self.port)
        if result != sdk.COMM_SUCCESS and not found:
            return {}
        return {i: (v[0], v[1]) for i, v in found.items()}

    def connect(self) -> None:
        """Open, then check that every servo of the robot file answers with the right model."""
        self.open()
        problems = []
        for s in self.servos.values():
            for _ in range(2):  # as in feedback: one lost status packet is a retry
                number, result, error = self.ph.ping(self.port, s.id)
                if result == sdk.COMM_SUCCESS:
                    break
            if result != sdk.COMM_SUCCESS:
                problems.append(f"{s.name} (id {s.id}, {s.model.name}): no answer")
            elif number != s.model.number:
                got = MODEL_BY_NUMBER.get(number)
                problems.append(
                    f"{s.name} (id {s.id}): expected {s.model.name}, found "
                    f"{got.name if got else f'model number {number}'}"
                )
        if problems:
            self.port.closePort()
            raise DeviceError(f"{self.port_name}: " + "; ".join(problems))

    def configure(self) -> None:
        """Torque off, operating modes, torque on (EEPROM items only change with the torque
        off), the bus watchdog armed and fed by the heartbeat."""
        self.torque(False)
        for s in self.servos.values():
            self._write(s, "operating_mode", s.mode)
            self.configured[s.name]["bus_watchdog"] = round(BUS_WATCHDOG_S / BUS_WATCHDOG_UNIT_S)
        self.torque(True)
        for s in self.servos.values():
            self._write(s, "bus_watchdog", self.configured[s.name]["bus_watchdog"])
        if self._heartbeat is None:
            self._heartbeat = threading.Thread(target=self._beat, daemon=True, name="dynamixel-heartbeat")
            self._heartbeat.start()

    def close(self) -> None:
        self._closing.set()
        if self._heartbeat is not None:
            self._heartbeat.join(timeout=1.0)
        if self.port.is_open:
            self.fault = None  # closing is the safe stop: whatever the heartbeat found, torque goes off
            try:
                self.torque(False)
            except DeviceError:
                pass
            self.port.closePort()

    # -- the heartbeat -----------------------------------------------------------------------
    def _beat(self) -> None:
        # Beats while the host streams goals too: a sync write has no reply, so a tripped
        # watchdog (goals refused) would otherwise go unseen while a move plays out.
        while not self._closing.wait(HEARTBEAT_S):
            with self.lock:
                if not self.port.is_open:
                    return
                if self.fault is not None:
                    continue
                try:
                    self._check_watchdogs()
                except DeviceError as exc:
                    self.fault = exc
                except (serial.SerialException, OSError) as exc:
                    self.fault = DeviceError(f"{self.port_name}: the port failed ({exc})")

    def _check_watchdogs(self) -> None:
        """One sync read of every servo's bus watchdog: it feeds them, and its status packets
        carry each servo's alert bit."""
        servos = list(self.servos.values())
        it = ITEMS["bus_watchdog"]
        result = self.ph.syncReadTx(self.port, it.address, it.size, [s.id for s in servos], len(servos), False)
        if result != sdk.COMM_SUCCESS:
            raise DeviceError(f"heartbeat: {self.ph.getTxRxResult(result)}")
        for s in servos:
            data, result, error = self.ph.readRx(self.port, s.id, it.size)
            if result != sdk.COMM_SUCCESS:
                self.port.drain()
                self._missed += 1  # as in feedback: one lost answer is asked again, two in a row a fault
                if self._missed >= 2:
                    raise DeviceError(f"{s.name} (id {s.id}) heartbeat: {self.ph.getTxRxResult(result)}")
                return
            self._check(s, result, error, "heartbeat")
            if int.from_bytes(bytes(data[:1]), "little", signed=True) == BUS_WATCHDOG_TRIPPED:
                raise DeviceError(
                    f"{s.name} (id {s.id}): its bus watchdog stopped it (the host was silent over "
                    f"{BUS_WATCHDOG_S * 1000:.0f} ms)"
                )
        self._missed = 0
        self._last_beat = time.monotonic()

    # -- reads and writes ---------------------------------------------------------------------
    def _check(self, s: ServoSpec, result: int, error: int, what: str) -> None:
        if result != sdk.COMM_SUCCESS:
            self.safe_stop()
            raise DeviceError(f"{s.name} (id {s.id}) {what}: {self.ph.getTxRxResult(result)}")
        if error & ALERT:
            self._alert(s)
        if error & 0x7F:
            self.safe_stop()
            raise DeviceError(f"{s.name} (id {s.id}) {what}: {self.ph.getRxPacketError(error & 0x7F)}")

    def _alert(self, s: ServoSpec) -> None:
        """The servo shut itself down (torque off); the others are left holding, for the caller
        to stop or to recover."""
        status, result, _ = self.ph.read1ByteTxRx(self.port, s.id, ITEMS["hardware_error_status"].address)
        errors = hardware_errors(status) if result == sdk.COMM_SUCCESS else []
        detail = ", ".join(errors) if result == sdk.COMM_SUCCESS else "status unreadable"
        raise ServoAlert(
            f"{s.name} (id {s.id}) hardware error: {detail or f'status {status}'}; its torque is off "
            "until it is rebooted",
            s.name,
            errors,
        )

    @_transaction
    def _write(self, s: ServoSpec, item: str, value: int) -> None:
        it = ITEMS[item]
        if item in RAM_CONFIGURATION:
            self.configured[s.name][item] = int(value)
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[it.size]
        result, error = fn(self.port, s.id, it.address, int(value) & ((1 << (8 * it.size)) - 1))
        self._check(s, result, error, f"writing {item}")

    @_transaction
    def read(self, name: str, item: str) -> int:
        s, it = self.servos[name], ITEMS[item]
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[it.size]
        value, result, error = fn(self.port, s.id, it.address)
        self._check(s, result, error, f"reading {item}")
        return int.from_bytes(int(value).to_bytes(it.size, "little"), "little", signed=it.signed)

    def torque(self, on: bool) -> None:
        for s in self.servos.values():
            self._write(s, "torque_enable", int(on))

    def safe_stop(self, names=None) -> None:
        """Torque off on every servo (or those named) that still answers; never raises, not
        even the fault the heartbeat found (that is what it makes safe)."""
        with self.lock:
            for s in self.servos.values() if names is None else [self.servos[n] for n in names]:
                try:
                    self.ph.write1ByteTxRx(self.port, s.id, ITEMS["torque_enable"].address, 0)
                except Exception:  # a port that is gone: nothing more can be done from here
                    pass

    @_transaction
    def feedback(self, names: list[str]) -> dict[str, Feedback]:
        """One sync read of current (or load), velocity and position; the status packets'
        error bytes are checked, so an alert is seen at once."""
        servos = [self.servos[n] for n in names]
        if self._heartbeat is not None and time.monotonic() - self._last_beat > 2 * HEARTBEAT_S:
            # the heartbeat was held up (a host that hung): whether the watchdogs tripped
            # meanwhile is asked before these readings are trusted, not left to its next beat
            self._check_watchdogs()
        for attempt in (1, 2):  # one lost status packet is a retry; two in a row, a fault
            replies = self._sync_read(servos)
            if all(r[1] == sdk.COMM_SUCCESS for r in replies.values()) or attempt == 2:
                break
        out = {}
        for s in servos:
            data, result, error = replies[s.name]
            self._check(s, result, error, "sync read")
            raw = bytes(data)
            current = int.from_bytes(raw[0:2], "little", signed=True)
            velocity = int.from_bytes(raw[2:6], "little", signed=True)
            position = int.from_bytes(raw[6:10], "little", signed=True)
            sign = math.copysign(1.0, s.scale)
            out[s.name] = Feedback(
                (position - s.zero_tick) * RAD_PER_TICK * s.scale,
                velocity * RAD_S_PER_UNIT * s.scale,
                current * CURRENT_UNIT_A * sign if s.model.has_current else None,
                None if s.model.has_current else current * LOAD_UNIT * sign,
            )
        return out

    def _sync_read(self, servos: list[ServoSpec]) -> dict:
        param = [s.id for s in servos]
        result = self.ph.syncReadTx(self.port, FEEDBACK_ADDRESS, FEEDBACK_SIZE, param, len(param), False)
        if result != sdk.COMM_SUCCESS:
            self.safe_stop()
            raise DeviceError(f"sync read: {self.ph.getTxRxResult(result)}")
        replies = {}
        for s in servos:
            replies[s.name] = self.ph.readRx(self.port, s.id, FEEDBACK_SIZE)
            if replies[s.name][1] != sdk.COMM_SUCCESS:
                # the rest of this read is lost with it; drain the line before a retry
                for rest in servos[len(replies) :]:
                    replies[rest.name] = ([], sdk.COMM_RX_TIMEOUT, 0)
                self.port.drain()
                break
        return replies

    @_transaction
    def write_goals(self, item: str, values: dict[str, int]) -> None:
        """One sync write of an item to several servos (raw units)."""
        it = ITEMS[item]
        group = sdk.GroupSyncWrite(self.port, self.ph, it.address, it.size)
        for name, v in values.items():
            s = self.servos[name]
            if not s.model.has(item):
                raise DeviceError(f"{s.name} ({s.model.name}) has no {item}")
            group.addParam(s.id, list(int(v).to_bytes(it.size, "little", signed=it.signed)))
        result = group.txPacket()
        if result != sdk.COMM_SUCCESS:
            self.safe_stop()
            raise DeviceError(f"sync write of {item}: {self.ph.getTxRxResult(result)}")
        if item in RAM_CONFIGURATION:
            for name, v in values.items():
                self.configured[name][item] = int(v)

    # -- recovery -----------------------------------------------------------------------------
    @_transaction
    def recover(self, name: str) -> None:
        """Reboot a servo that shut down on a hardware error and restore its configuration
        (mode, profiles, watchdog; torque on): no power cycle. A servo that does not come back,
        or comes back with the error still set, is a DeviceError."""
        s = self.servos[name]
        result, error = self.ph.reboot(self.port, s.id)
        if result != sdk.COMM_SUCCESS:
            raise DeviceError(f"{s.name} (id {s.id}) reboot: {self.ph.getTxRxResult(result)}")
        deadline = time.monotonic() + REBOOT_WAIT_S
        while True:
            _, result, error = self.ph.ping(self.port, s.id)
            if result == sdk.COMM_SUCCESS or time.monotonic() > deadline:
                break
            time.sleep(0.02)
        if result != sdk.COMM_SUCCESS:
            raise DeviceError(f"{s.name} (id {s.id}) did not answer after its reboot")
        if error & ALERT:
            self._alert(s)
        self._write(s, "operating_mode", s.mode)
        for item, value in self.configured[name].items():
            if item != "bus_watchdog":
                self._write(s, item, value)
        self._write(s, "torque_enable", 1)
        self._write(s, "bus_watchdog", self.configured[name].get("bus_watchdog", 0))

    # -- unit conversion ------------------------------------------------------------------------
    def ticks(self, name: str, position: float) -> int:
        s = self.servos[name]
        return int(round(position / s.scale / RAD_PER_TICK)) + s.zero_tick

    def velocity_units(self, name: str, velocity: float) -> int:
        s = self.servos[name]
        return int(round(velocity / s.scale / RAD_S_PER_UNIT))
