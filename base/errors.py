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
    "excerpt",
    "Verbatim",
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
        Dotted key path, e.g. ``pylon.length_m``; or a place in the file written in angle
        brackets or as ``line N...`` / ``column ...`` (``<file>``, ``line 3, column 7``);
        or ``""`` when the file itself is the problem (a path given on the command line).
    expected : str
        What was expected, in words (``"a positive number in metres"``).
    got : object, optional
        What was found. The message shows a short excerpt of it (:func:`excerpt`), never
        a whole file's contents.
    hint : str, optional
        A suggestion appended to the message (``did you mean 135 mm (0.135 m)?``).
    problem : str, optional
        What is wrong, said first, when ``got`` is not a value but a state of the file:
        ``x.csv: no such file, cannot read it (expected a readable CSV table)``.
    """

    def __init__(self, file: str, key: str, expected: str, got: object = None, *, missing: bool = False,
                 unknown: bool = False, hint: str = "", problem: str = ""):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        self.missing = missing
        self.unknown = unknown
        self.hint = hint
        self.problem = problem
        place = "" if key in ("", "<file>") else key if key.startswith(("<", "line ", "column ")) else f"key '{key}'"
        if problem:
            detail = f"{place + ': ' if place else ''}{problem} (expected {expected})"
        elif missing:
            detail = f"missing key '{key}': expected {expected}"
        elif unknown:
            detail = f"unknown key '{key}' {expected}"
        else:
            detail = f"{place + ': ' if place else ''}expected {expected}, got {excerpt(got)}"
        if hint:
            detail += f": {hint}"
        super().__init__(f"{self.file}: {detail}")

    def __reduce__(self):            # picklable: a worker process's error reaches the parent intact
        return (_config_error, (self.file, self.key, self.expected, self.got, self.missing, self.unknown, self.hint,
                                self.problem))


def _config_error(file, key, expected, got, missing, unknown, hint, problem) -> ConfigError:
    return ConfigError(file, key, expected, got, missing=missing, unknown=unknown, hint=hint, problem=problem)


class Verbatim(str):
    """A text shown in an error message as it is, unquoted (``got a directory``)."""

    def __repr__(self) -> str:
        return str(self)


def excerpt(value: object, limit: int = 60) -> str:
    """A short, one-line ``repr`` of ``value`` for an error message.

    Long texts (a whole file read as one YAML string), long lists, deep nesting and huge
    integers are cut, so that an error never echoes a file's contents.
    """
    if isinstance(value, Verbatim):
        text = " ".join(value.split())
        return text if len(text) <= 4 * limit else text[:4 * limit] + "..."
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 80:
        digits = int(value.bit_length() * 0.30103) + 1
        return f"an integer of about {digits} digits"
    r = _REPR.repr(value)
    r = " ".join(r.split())          # one line
    return r if len(r) <= limit + 10 else r[:limit] + "..."


def _short_repr():
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlong = 2, 60, 60, 24
    r.maxlist = r.maxtuple = r.maxset = r.maxdict = 6
    return r


_REPR = _short_repr()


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
