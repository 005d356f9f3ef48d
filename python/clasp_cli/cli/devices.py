"""`clasp devices scan|check`: what is on the Dynamixel bus, and whether every device of the
robot file answers and reports its state."""

from __future__ import annotations

import math

import click
from rich.table import Table

from ..backends.base import Backend
from ..robot import load_robot
from .options import (
    backend_option,
    dynamixel_port_option,
    json_option,
    netft_option,
    open_backend,
    options,
    robot_option,
    stepper_port_option,
)
from .output import emit_json, stdout

device_options = options(
    backend_option(["emulated", "hw"], default="emulated"), dynamixel_port_option, json_option, robot_option
)


def _backend(backend: str, robot_file, **ports) -> tuple:
    robot = load_robot(robot_file)
    return robot, open_backend(backend, robot, None, **ports)


@click.group("devices")
def devices_group():
    """The robot's devices: the Dynamixel bus, the stepper controller, the Net F/T."""


@devices_group.command("scan")
@device_options
def scan_command(backend, port, as_json, robot_file):
    """Every Dynamixel answering on the port: id, model, firmware.

    Example: clasp devices scan --backend hw --port /dev/ttyUSB0
    """
    from ..devices.hw.dynamixel import DynamixelBus
    from ..devices.hw.dynamixel_tables import MODEL_BY_NUMBER

    robot, devices = _backend(backend, robot_file, port=port)
    with devices.dynamixel_port() as p:
        bus = DynamixelBus(p, robot.model.bus.baud, [])
        bus.open()
        try:
            found = bus.scan()
        finally:
            bus.port.closePort()
    devices = [
        {"id": i, "model": MODEL_BY_NUMBER[n].name if n in MODEL_BY_NUMBER else f"model number {n}", "firmware": fw}
        for i, (n, fw) in sorted(found.items())
    ]
    if as_json:
        emit_json({"port": p, "devices": devices})
        return
    t = Table(title=f"Dynamixel on {p} at {robot.model.bus.baud} baud")
    for col in ("id", "model", "firmware"):
        t.add_column(col)
    for d in devices:
        t.add_row(str(d["id"]), d["model"], str(d["firmware"]))
    stdout.print(t)


def _check_netft(devices: Backend) -> dict:
    """The force sensor answers: a few RDT records, their status and the lost count."""
    from ..devices.hw.netft import NetFT, read_calibration
    from ..errors import DeviceError

    entry = {"name": "force_sensor", "kind": "netft", "model": "ATI Nano17 / Net F/T", "id": None}
    try:
        with devices.netft() as where:
            if where is None:
                return {**entry, "ok": True, "detail": "not checked (give --netft HOST)"}
            host, port, calibration = where
            entry["id"] = f"{host}:{port}"
            with NetFT(host, read_calibration(calibration), port=port) as sensor:
                samples = [sensor.read() for _ in range(50)]
                f = samples[-1].force_n
                return {
                    **entry,
                    "ok": True,
                    "detail": f"streaming; F = ({f[0]:+.3f}, {f[1]:+.3f}, {f[2]:+.3f}) N, {sensor.lost} of 50 lost",
                }
    except (DeviceError, OSError) as exc:  # OSError: a host name that does not resolve, a network down
        return {
            **entry,
            "ok": False,
            "detail": f"{type(exc).__name__}: {exc}" if isinstance(exc, OSError) else str(exc),
        }


def _check_steppers(devices: Backend) -> dict:
    """The stepper controller answers its status request (on emulated: the firmware in simavr)."""
    from ..devices.hw.stepper_link import StepperLink
    from ..errors import DeviceError

    entry = {"name": "steppers", "kind": "stepper", "model": "Arduino Mega 2560 + 2 x DM556Y", "id": None}
    try:
        with devices.stepper_port() as port:
            if port is None:
                return {**entry, "ok": True, "detail": "not checked (give --steppers PORT)"}
            entry["id"] = port
            link = StepperLink(port)
            try:
                estopped, axes = link.status()
            finally:
                link.ser.close()
        detail = ", ".join(
            f"axis {a}: {x.steps} steps, encoder {x.encoder}{', limit' if x.limit else ''}"
            f"{', STALLED' if x.stalled else ''}"
            for a, x in enumerate(axes)
        )
        return {
            **entry,
            "ok": not estopped and not any(x.stalled for x in axes),
            "detail": ("EMERGENCY STOP latched; " if estopped else "") + detail,
        }
    except DeviceError as exc:
        return {**entry, "ok": False, "detail": str(exc)}


@devices_group.command("check")
@device_options
@netft_option
@stepper_port_option
@click.pass_context
def check_command(ctx, backend, port, as_json, robot_file, netft, steppers):
    """Each device of the robot file answers with the right model and reports its state.

    Exits 1 when a device does not answer or reports a fault.
    Example: clasp devices check --backend emulated
    """
    from ..devices.hw.dynamixel import DynamixelBus
    from ..devices.hw.dynamixel_gripper import servo_specs
    from ..devices.hw.dynamixel_tables import hardware_errors
    from ..errors import DeviceError

    robot, backend_ = _backend(backend, robot_file, port=port, netft=netft, steppers=steppers)
    specs = servo_specs(robot.model, [s.name for s in robot.model.bus.servos])
    devices = []
    with backend_.dynamixel_port() as p:
        bus = DynamixelBus(p, robot.model.bus.baud, specs)
        try:
            bus.connect()
            connected = None
        except DeviceError as exc:
            connected = str(exc)
        for s in specs:
            entry = {"name": s.name, "kind": "dynamixel", "model": s.model.name, "id": s.id}
            if connected is not None:  # the bus did not come up: no servo on it can be vouched for
                entry.update(ok=False, detail=connected)
            else:
                try:
                    pos = bus.read(s.name, "present_position")
                    volts = bus.read(s.name, "present_input_voltage") / 10
                    temp = bus.read(s.name, "present_temperature")
                    errors = hardware_errors(bus.read(s.name, "hardware_error_status"))
                    angle = math.degrees((pos - s.zero_tick) * 2 * math.pi / 4096)
                    entry.update(
                        ok=not errors,
                        detail=(
                            f"horn {angle:+.1f} deg, {volts:.1f} V, {temp} C"
                            + (f", hardware error: {', '.join(errors)}" if errors else "")
                        ),
                    )
                except DeviceError as exc:
                    entry.update(ok=False, detail=str(exc))
            devices.append(entry)
        if connected is None:
            bus.port.closePort()
    devices.append(_check_netft(backend_))
    devices.append(_check_steppers(backend_))
    ok = all(d["ok"] for d in devices)
    if as_json:
        emit_json(
            {
                "ok": ok,
                "port": p,
                "latency": bus.latency_note,
                "devices": devices,
                "not_checked": "the cameras (checked by grabbing a frame through their drivers)",
            }
        )
    else:
        _device_table(p, bus.latency_note, ok, devices)
    if not ok:
        ctx.exit(1)


def _device_table(p: str, latency_note: str, ok: bool, devices: list[dict]) -> None:
    t = Table(title=f"devices on {p} ({latency_note}): {'all answer' if ok else 'PROBLEMS'}")
    for col in ("name", "kind", "model", "id", "ok", "detail"):
        t.add_column(col)
    for d in devices:
        t.add_row(d["name"], d["kind"], d["model"], str(d["id"]), "yes" if d["ok"] else "NO", d["detail"])
    stdout.print(t)
