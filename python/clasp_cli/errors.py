"""The one exception family of the toolkit. The CLI turns any ClaspError into one line."""


class ClaspError(Exception):
    """Base of every error the toolkit reports to a user."""


class ConfigError(ClaspError):
    """A configuration file (robot, site, ...) is missing, malformed or inconsistent."""


class InputError(ClaspError):
    """An argument cannot be used: NaN, a non-rigid transform, a wrong shape."""


class DeviceError(ClaspError):
    """A device did not answer, answered garbage or reported a fault; it is already made safe."""


class ServoAlert(DeviceError):
    """A servo shut itself down on a hardware error (overload, overheating...): its torque is
    off until the Reboot instruction; the others were left as they were."""

    def __init__(self, message: str, servo: str, errors: list[str]):
        super().__init__(message)
        self.servo, self.errors = servo, errors


class RecordsError(ClaspError):
    """The session's records cannot be written (the disk is full, the file went away): what
    was committed before stays readable."""
