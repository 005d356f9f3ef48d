"""The backends: the only place that knows the simulator, the emulated devices and the robot.

Each backend is a class (base.Backend) that opens what a service needs — a stop's devices,
the gripper with what lies between its fingers, the force rig, camera frames, the device
ports a check talks to — chosen once by name where `--backend` is parsed. Services receive
the ports. A fourth backend is one module and one line in REGISTRY. Classes are imported on
lookup, so that naming a backend loads only its own libraries (MuJoCo for sim, the device
SDKs for hw).
"""

from __future__ import annotations

from importlib import import_module

from ..devices.ports import GripperLoad
from ..errors import InputError
from .base import Backend, BackendOptions, CalibrationScene

# name -> (module, class)
REGISTRY: dict[str, tuple[str, str]] = {
    "sim": ("sim", "SimBackend"),
    "emulated": ("emulated", "EmulatedBackend"),
    "hw": ("hw", "HardwareBackend"),
}
NAMES = tuple(REGISTRY)


def backend_class(name: str) -> type[Backend]:
    if name not in REGISTRY:
        raise InputError(f"unknown backend '{name}' ({', '.join(NAMES)})")
    module, cls = REGISTRY[name]
    return getattr(import_module(f"{__name__}.{module}"), cls)


def open_backend(name: str, robot, site, options: BackendOptions | None = None) -> Backend:
    return backend_class(name)(robot, site, options)


__all__ = [
    "NAMES",
    "REGISTRY",
    "Backend",
    "BackendOptions",
    "CalibrationScene",
    "GripperLoad",
    "backend_class",
    "open_backend",
]
