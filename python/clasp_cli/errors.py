"""The one exception family of the toolkit. The CLI turns any ClaspError into one line."""


class ClaspError(Exception):
    """Base of every error the toolkit reports to a user."""


class ConfigError(ClaspError):
    """A configuration file (robot, site, ...) is missing, malformed or inconsistent."""


class InputError(ClaspError):
    """An argument cannot be used: NaN, a non-rigid transform, a wrong shape."""


class DeviceError(ClaspError):
    """A device did not answer, answered garbage or reported a fault; it is already made safe."""
