"""Device ports (typing.Protocol) that control code uses on every backend; hw/ and sim/
implement them."""

from .ports import (
    Arm,
    Camera,
    CameraFrame,
    Clock,
    ForceSample,
    ForceSensor,
    Gripper,
    GripperState,
    Intrinsics,
    JointState,
)

__all__ = [
    "Arm",
    "Camera",
    "CameraFrame",
    "Clock",
    "ForceSample",
    "ForceSensor",
    "Gripper",
    "GripperState",
    "Intrinsics",
    "JointState",
]
