"""A chain of Dynamixel servos speaking Protocol 2.0 behind a pseudo-terminal, so that the
real driver (dynamixel-sdk over pyserial) is exercised byte for byte with no hardware.

Packets: FF FF FD 00 | id | length (LE, from the instruction to the CRC) | instruction |
parameters (byte-stuffed: FF FF FD -> FF FF FD FD) | CRC-16 (polynomial 0x8005, initial 0,
not reflected, over everything before it). Implemented: ping (also broadcast), read, write,
sync read/write, bulk read/write, reboot; status errors (instruction, CRC, data range, data
length, access) and the alert bit of a servo with a hardware error. Motion comes from a plant:
a first-order profile by default, or the simulator's physics (the gripper bench).

What a real chain does when things go wrong is emulated too, for the fault matrix: the bus
watchdog (address 98: a servo that hears no instruction packet for its period stops, and its
goals turn read-only until the host clears it), the shutdown on a hardware error (torque off
until the Reboot instruction, which resets the RAM area and keeps the EEPROM), the receiver
dropping a partial packet after a silent gap, and faults on the line itself (`LineFaults`).
"""

from __future__ import annotations

import gc
import math
import os
import select
import struct
import threading
import time
import tty
from typing import Callable

from ...devices.hw.dynamixel_tables import (
    ACCEL_UNIT_REV_MIN2,
    BUS_WATCHDOG_TRIPPED,
    BUS_WATCHDOG_UNIT_S,
    CURRENT_UNIT_A,
    GOALS,
    HW_OVERLOAD,
    ITEMS,
    MODE_CURRENT_POSITION,
    MODE_EXTENDED,
    MODE_POSITION,
    MODE_VELOCITY,
    TABLE_SIZE,
    TICKS_PER_REV,
    VELOCITY_UNIT_RPM,
    Model,
)

HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
INST_PING, INST_READ, INST_WRITE, INST_REBOOT = 0x01, 0x02, 0x03, 0x08
INST_SYNC_READ, INST_SYNC_WRITE, INST_BULK_READ, INST_BULK_WRITE, INST_STATUS = 0x82, 0x83, 0x92, 0x93, 0x55
ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_ACCESS = 2, 3, 4, 5, 7
ALERT = 0x80
PLANT_PERIOD_S = 0.002
PLANT_SLICE_S = 0.004
# A receiver that has heard part of a packet and then nothing for this long drops what it
# heard and looks for a new header: a packet at 1 Mbps takes well under a millisecond, so a
# gap this long is a packet that will never be finished (a host that died mid-write, noise).
PARSER_RESET_S = 0.010


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    body = stuff(bytes([instruction]) + params)
    head = HEADER + bytes([dxl_id]) + struct.pack("<H", len(body) + 2) + body
    return head + struct.pack("<H", crc16(head))


class EmulatedServo:
    """One servo's control table and state."""

    def __init__(self, dxl_id: int, model: Model, firmware: int = 52):
        self.model = model
        self.memory = bytearray(TABLE_SIZE)
        self.hardware_error = 0
        self.overload_above_a: float | None = None  # a fault armed: overload once the load reaches this
        self.overload_on_goal: Callable[[int, int], bool] | None = None  # a fault armed: overload at such a goal move
        self.speed = 0.0  # ticks/s: the profile's present speed (the register holds it rounded)
        self.fraction = 0.0  # ticks moved but not yet a whole tick on the encoder
        self._set("model_number", model.number)
        self._set("firmware_version", firmware)
        self._set("id", dxl_id)
        self._set("baud_rate", 3)  # 1 Mbps
        self._set("operating_mode", MODE_POSITION)
        self._set("current_limit", 1750 if model.has_current else 0)
        self._set("velocity_limit", 445)
        self._set("max_position_limit", TICKS_PER_REV - 1)
        self._set("status_return_level", 2)
        self._set("present_position", TICKS_PER_REV // 2)
        self._set("goal_position", TICKS_PER_REV // 2)
        self._set("present_input_voltage", 120 if not model.has_current else 50)
        self._set("present_temperature", 31)

    @property
    def id(self) -> int:
        return self.get("id")

    def _set(self, name: str, value: int) -> None:
        it = ITEMS[name]
        self.memory[it.address : it.address + it.size] = int(value).to_bytes(it.size, "little", signed=it.signed)

    def get(self, name: str) -> int:
        it = ITEMS[name]
        return int.from_bytes(self.memory[it.address : it.address + it.size], "little", signed=it.signed)

    def set_present(self, name: str, value: int) -> None:
        self._set(name, value)

    def error_byte(self, error: int = 0) -> int:
        self._set("hardware_error_status", self.hardware_error)
        return error | (ALERT if self.hardware_error else 0)

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length == 0 or address + length > TABLE_SIZE:
            return ERR_ACCESS, b""
        self._set("hardware_error_status", self.hardware_error)
        return 0, bytes(self.memory[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Write a span of the table, item by item; the first offending item refuses it all."""
        if not data or address + len(data) > TABLE_SIZE:
            return ERR_ACCESS
        touched = [
            (n, it) for n, it in ITEMS.items() if it.address < address + len(data) and address < it.address + it.size
        ]
        for name, it in touched:
            if not it.writable or not self.model.has(name):
                return ERR_ACCESS
            if it.eeprom and self.get("torque_enable"):
                return ERR_ACCESS  # EEPROM is locked while the torque is on
            if it.address < address or it.address + it.size > address + len(data):
                return ERR_DATA_LENGTH  # items are written whole
            value = int.from_bytes(
                data[it.address - address : it.address - address + it.size], "little", signed=it.signed
            )
            if name == "operating_mode" and value not in self.model.modes:
                return ERR_DATA_RANGE
            if name == "torque_enable" and value not in (0, 1):
                return ERR_DATA_RANGE
            if name == "goal_current" and abs(value) > self.get("current_limit"):
                return ERR_DATA_RANGE
            if name in GOALS and self.get("bus_watchdog") == BUS_WATCHDOG_TRIPPED:
                return ERR_DATA_RANGE  # goals are read-only after the bus watchdog tripped
            if name == "torque_enable" and value and self.hardware_error:
                return ERR_ACCESS  # shut down until rebooted
        goal_before = self.get("goal_position")
        self.memory[address : address + len(data)] = data
        if self.overload_on_goal is not None and self.get("torque_enable"):
            if self.overload_on_goal(goal_before, self.get("goal_position")):
                self.overload_on_goal = None
                self.shut_down(HW_OVERLOAD)
        return 0

    def reboot(self) -> None:
        """The Reboot instruction: the hardware error cleared and the RAM area (torque, goals,
        the bus watchdog) back to its power-on values; the EEPROM (modes, limits) is kept."""
        self.hardware_error = 0
        self.overload_above_a = self.overload_on_goal = None
        for name, it in ITEMS.items():
            if it.writable and not it.eeprom:
                self._set(name, 0)
        self._set("status_return_level", 2)
        self._set("goal_position", self.get("present_position"))
        if self.model.has_current:
            self._set("goal_current", self.get("current_limit"))

    def shut_down(self, bit: int) -> None:
        """A hardware error (the Shutdown item's default covers them all): torque off at once."""
        self.hardware_error |= 1 << bit
        self._set("torque_enable", 0)

    def watch(self, silent_s: float) -> None:
        """The bus watchdog: with the torque on and a period set, silence longer than it stops
        the servo where it is and marks the watchdog tripped."""
        period = self.get("bus_watchdog")
        if period > 0 and self.get("torque_enable") and silent_s > period * BUS_WATCHDOG_UNIT_S:
            self._set("goal_velocity", 0)
            self._set("goal_position", self.get("present_position"))
            self._set("bus_watchdog", BUS_WATCHDOG_TRIPPED)

    def check_load(self, current_unit_a: float) -> None:
        """An armed overload fires once the servo carries that load (mid-grip, not at rest)."""
        if self.overload_above_a is not None and self.get("torque_enable"):
            if abs(self.get("present_current")) * current_unit_a >= self.overload_above_a:
                self.overload_above_a = None
                self.shut_down(HW_OVERLOAD)


def profile_plant(servos: list[EmulatedServo], dt: float) -> None:
    """Default motion: in a position mode each servo heads for its goal on a trapezoid of its
    profile velocity (or its velocity limit) and profile acceleration, re-planned as the goal
    changes (the e-manual's velocity-based profile: the speed from which the goal can still be
    reached without overshoot; profile acceleration 0 is a step in speed); in velocity mode it
    turns at its goal velocity."""
    for s in servos:
        if not s.get("torque_enable"):
            s.set_present("present_velocity", 0)
            s.speed = s.fraction = 0.0
            continue
        mode = s.get("operating_mode")
        pos = s.get("present_position")
        if mode == MODE_VELOCITY:
            vel = s.get("goal_velocity")
            step = vel * VELOCITY_UNIT_RPM / 60 * TICKS_PER_REV * dt
        elif mode in (MODE_POSITION, MODE_EXTENDED, MODE_CURRENT_POSITION):
            limit = (s.get("profile_velocity") or s.get("velocity_limit")) * VELOCITY_UNIT_RPM / 60 * TICKS_PER_REV
            accel = s.get("profile_acceleration") * ACCEL_UNIT_REV_MIN2 / 3600 * TICKS_PER_REV  # ticks/s^2
            err = s.get("goal_position") - pos
            reachable = min(limit, math.sqrt(2 * accel * abs(err))) if accel > 0 else limit
            wanted = math.copysign(reachable, err) if err else 0.0
            if accel > 0:
                s.speed += max(-accel * dt, min(accel * dt, wanted - s.speed))
            else:
                s.speed = wanted
            step = s.speed * dt
            if abs(step + s.fraction) >= abs(err):
                step, s.speed, s.fraction = err, 0.0, 0.0
            vel = int(round(step / dt / TICKS_PER_REV * 60 / VELOCITY_UNIT_RPM)) if dt > 0 else 0
        else:
            step, vel = 0.0, 0
        # whole ticks on the encoder, the fraction carried: slow steps add up instead of rounding away
        s.fraction += step
        ticks = int(round(s.fraction))
        s.fraction -= ticks
        s.set_present("present_position", pos + ticks)
        s.set_present("present_velocity", vel)
        s.set_present("moving", int(abs(step) > 0.5))


class LineFaults:
    """Faults on the line, each for the next `n` status packets: `crc` (a damaged checksum),
    `drop` (the packet never arrives), `truncate` (it stops half-way: a connector's bad
    contact); and `cut`, the next read of the host's bytes cut short, so that the servos hear
    half an instruction packet. Set from any thread; the chain applies them as it goes."""

    KINDS = ("crc", "drop", "truncate", "cut")

    def __init__(self):
        self._pending: list[str] = []
        self._burst_until = 0.0  # every status packet damaged until then (monotonic time)
        self._cuts = 0
        self._lock = threading.Lock()
        self.applied: dict[str, int] = {k: 0 for k in self.KINDS}

    def heard(self, data: bytes) -> bytes:
        with self._lock:
            if not self._cuts or len(data) < 8:
                return data
            self._cuts -= 1
        self.applied["cut"] += 1
        return data[: len(data) // 2]

    def add(self, kind: str, n: int = 1) -> None:
        if kind not in self.KINDS:
            raise ValueError(f"unknown line fault {kind!r}")
        with self._lock:
            if kind == "cut":
                self._cuts += n
            else:
                self._pending += [kind] * n

    def burst(self, seconds: float) -> None:
        """Every status packet's CRC damaged for this long (a motor's interference on the line)."""
        self._burst_until = time.monotonic() + seconds

    def apply(self, reply: bytes) -> bytes:
        with self._lock:
            if time.monotonic() < self._burst_until:
                kind = "crc"
            elif not self._pending:
                return reply
            else:
                kind = self._pending.pop(0)
        self.applied[kind] += 1
        if kind == "crc":
            return reply[:-1] + bytes([reply[-1] ^ 0x5A])
        if kind == "drop":
            return b""
        return reply[: len(reply) // 2]


class _FrozenHeap:
    """The servos answer from the interpreter the driver runs in, and a full pass of the
    cyclic garbage collector holds the GIL throughout: over the test session's heap (torch
    and MuJoCo loaded) one took 75 ms, longer than the SDK's packet timeout of about 34 ms,
    and a servo looked silent. A real servo answers within its return delay (250 us), so
    while any chain is open the objects that were alive when the first one opened are frozen
    out of the collector (gc.freeze), and given back to it when the last one closes."""

    def __init__(self):
        self._lock = threading.Lock()
        self._open = 0

    def enter(self) -> None:
        with self._lock:
            if self._open == 0:
                gc.freeze()
            self._open += 1

    def leave(self) -> None:
        with self._lock:
            self._open -= 1
            if self._open == 0:
                gc.unfreeze()


_frozen_heap = _FrozenHeap()


class DynamixelChain:
    """The servos behind one pseudo-terminal; `port` is the device path a driver opens."""

    def __init__(
        self, servos: list[EmulatedServo], plant: Callable[[list[EmulatedServo], float], None] = profile_plant
    ):
        self.servos = {s.id: s for s in servos}
        self.plant = plant
        self.silent = False  # the line cut (cable pulled): the servos hear nothing and answer nothing
        self.line = LineFaults()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: a serial line
        self.port = os.ttyname(self._slave)
        self._buffer = b""
        self._last = time.monotonic()
        self._heard = time.monotonic()  # the last byte from the host
        self._instruction = time.monotonic()  # the last whole instruction packet (the bus watchdog's clock)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        _frozen_heap.enter()
        # The physics runs on its own in small steps, so that an answer never waits for a long one.
        self._threads = [
            threading.Thread(target=self._serve, daemon=True),
            threading.Thread(target=self._run_plant, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        _frozen_heap.leave()
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _run_plant(self) -> None:
        """The plant follows wall time (the emulated devices live in real time), in slices of
        at most PLANT_SLICE_S with the lock let go between them: a reply waits for one slice
        at most, not for 20 ms of gripper physics (on a slow machine that outlasted the SDK's
        packet timeout of about 34 ms)."""
        while not self._stop.is_set():
            now = time.monotonic()
            lag, self._last = min(now - self._last, 0.02), now
            while lag > 0 and not self._stop.is_set():
                dt = min(lag, PLANT_SLICE_S)
                with self._lock:
                    self.plant(list(self.servos.values()), dt)
                lag -= dt
            with self._lock:
                silent_s = time.monotonic() - self._instruction
                for s in self.servos.values():
                    s.watch(silent_s)
                    s.check_load(CURRENT_UNIT_A)
            time.sleep(PLANT_PERIOD_S)

    # -- the serial side -------------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return
            if self.silent:
                continue
            data = self.line.heard(data)
            with self._lock:
                now = time.monotonic()
                if self._buffer and now - self._heard > PARSER_RESET_S:
                    self._buffer = b""  # the rest of that packet is never coming
                self._heard = now
                self._buffer += data
                for reply in self._drain():
                    reply = self.line.apply(reply)
                    if reply:
                        os.write(self._master, reply)

    def _drain(self):
        """Complete packets out of the buffer; garbage before a header is dropped."""
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                self._buffer = self._buffer[-3:]
                return
            self._buffer = self._buffer[start:]
            if len(self._buffer) < 7:
                return
            length = struct.unpack_from("<H", self._buffer, 5)[0]
            total = 7 + length
            if length < 3 or length > 1024:
                self._buffer = self._buffer[1:]
                continue
            if len(self._buffer) < total:
                return
            raw, self._buffer = self._buffer[:total], self._buffer[total:]
            yield from self._handle(raw)

    def _handle(self, raw: bytes):
        self._instruction = time.monotonic()
        dxl_id = raw[4]
        crc_ok = crc16(raw[:-2]) == struct.unpack_from("<H", raw, len(raw) - 2)[0]
        body = unstuff(raw[7:-2])
        instruction, params = body[0], body[1:]
        if not crc_ok:
            if dxl_id in self.servos:
                yield packet(dxl_id, INST_STATUS, bytes([self.servos[dxl_id].error_byte(ERR_CRC)]))
            return
        if instruction == INST_PING:
            targets = sorted(self.servos) if dxl_id == BROADCAST else ([dxl_id] if dxl_id in self.servos else [])
            for i in targets:
                s = self.servos[i]
                yield packet(
                    i,
                    INST_STATUS,
                    bytes([s.error_byte()]) + struct.pack("<HB", s.model.number, s.get("firmware_version")),
                )
        elif instruction in (INST_SYNC_READ, INST_BULK_READ, INST_SYNC_WRITE, INST_BULK_WRITE):
            yield from self._group(instruction, params)
        elif dxl_id in self.servos:
            s = self.servos[dxl_id]
            yield self._single(s, instruction, params)
        elif dxl_id == BROADCAST and instruction == INST_WRITE and len(params) > 2:
            address = struct.unpack_from("<H", params)[0]
            for s in self.servos.values():
                s.write(address, params[2:])

    def _single(self, s: EmulatedServo, instruction: int, params: bytes) -> bytes:
        if instruction == INST_READ:
            if len(params) != 4:
                return packet(s.id, INST_STATUS, bytes([s.error_byte(ERR_DATA_LENGTH)]))
            address, length = struct.unpack("<HH", params)
            err, data = s.read(address, length)
            return packet(s.id, INST_STATUS, bytes([s.error_byte(err)]) + data)
        if instruction == INST_WRITE:
            if len(params) < 3:
                return packet(s.id, INST_STATUS, bytes([s.error_byte(ERR_DATA_LENGTH)]))
            err = s.write(struct.unpack_from("<H", params)[0], params[2:])
            return packet(s.id, INST_STATUS, bytes([s.error_byte(err)]))
        if instruction == INST_REBOOT:
            s.reboot()
            return packet(s.id, INST_STATUS, bytes([s.error_byte()]))
        return packet(s.id, INST_STATUS, bytes([s.error_byte(ERR_INSTRUCTION)]))

    def _group(self, instruction: int, params: bytes):
        if instruction in (INST_SYNC_READ, INST_SYNC_WRITE):
            if len(params) < 4:
                return
            address, length = struct.unpack_from("<HH", params)
            rest = params[4:]
            if instruction == INST_SYNC_READ:
                for i in rest:
                    if i in self.servos:
                        err, data = self.servos[i].read(address, length)
                        yield packet(i, INST_STATUS, bytes([self.servos[i].error_byte(err)]) + data)
            else:
                step = 1 + length
                for k in range(0, len(rest) - step + 1, step):
                    if rest[k] in self.servos:
                        self.servos[rest[k]].write(address, rest[k + 1 : k + step])
        elif instruction == INST_BULK_READ:
            for k in range(0, len(params) - 4, 5):
                i, address, length = params[k], *struct.unpack_from("<HH", params, k + 1)
                if i in self.servos:
                    err, data = self.servos[i].read(address, length)
                    yield packet(i, INST_STATUS, bytes([self.servos[i].error_byte(err)]) + data)
        else:  # bulk write
            k = 0
            while k + 5 <= len(params):
                i, address, length = params[k], *struct.unpack_from("<HH", params, k + 1)
                if i in self.servos:
                    self.servos[i].write(address, params[k + 5 : k + 5 + length])
                k += 5 + length
