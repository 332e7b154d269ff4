"""One error tree for the whole rig (ARCHITECTURE.md, STYLE.md house rule 4).

Every error a user can see derives from :class:`RigError`. Vendor errors
(pyserial, python-can, OS) are wrapped with ``raise ... from err`` so the
message names the rig's device and what failed, while the cause stays
available for debugging.
"""

from __future__ import annotations

__all__ = [
    "RigError",
    "ConfigError",
    "DeviceError",
    "DeviceInitError",
    "DeviceIOError",
    "DeviceTimeout",
    "ProtocolError",
    "InterlockTripped",
    "ModelError",
]


class RigError(Exception):
    """Base class of every error raised by whirl-rig."""


class ConfigError(RigError, ValueError):
    """A rig file, plan file or command-line override is invalid.

    Parameters
    ----------
    file : str
        The file the value came from (or ``"--set"`` for a command-line override).
    key : str
        Dotted key path, e.g. ``pylon.length_m``.
    expected : str
        What was expected, in words (``"a positive number in metres"``).
    got : object, optional
        What was found.
    """

    def __init__(self, file: str, key: str, expected: str, got: object = None, *, missing: bool = False,
                 unknown: bool = False):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        self.missing = missing
        self.unknown = unknown
        if missing:
            detail = f"missing key '{key}': expected {expected}"
        elif unknown:
            detail = f"unknown key '{key}' {expected}"
        else:
            detail = f"key '{key}': expected {expected}, got {got!r}"
        super().__init__(f"{self.file}: {detail}")


class ModelError(RigError):
    """The prediction model cannot be built or solved for the given inputs."""


class DeviceError(RigError):
    """A device failed. ``device`` names it as in the rig file (e.g. ``pwm``)."""

    def __init__(self, device: str, message: str):
        self.device = device
        super().__init__(f"device '{device}': {message}")


class DeviceInitError(DeviceError):
    """The device could not be opened or did not answer its identification."""


class DeviceIOError(DeviceError):
    """Reading from or writing to an open device failed (disconnect, bus-off, ...)."""


class DeviceTimeout(DeviceError, TimeoutError):
    """The device did not answer within its timeout."""


class ProtocolError(DeviceError):
    """A frame on the wire could not be parsed (bad checksum, garbage, truncated)."""

    def __init__(self, device: str, message: str, data: bytes = b""):
        self.data = bytes(data)
        super().__init__(device, f"{message} (bytes {self.data[:32].hex(' ')})" if data else message)


class InterlockTripped(RigError):
    """A safety interlock tripped; ``reason`` says which and why."""

    def __init__(self, interlock: str, reason: str):
        self.interlock = interlock
        self.reason = reason
        super().__init__(f"interlock '{interlock}' tripped: {reason}")
