"""Device URLs: ``scheme://host/path?key=value`` (pyserial's ``serial_for_url`` style).

Examples
--------
``sim://``                                  in-process simulated device (needs the digital twin)
``serial:///dev/ttyACM0?baud=115200``       a serial port (pyserial URL or device path)
``can://socketcan/can0?bitrate=500000``     python-can interface ``socketcan``, channel ``can0``
``can://virtual/rig``                       python-can's virtual bus, channel ``rig``
``manual://``                               operator in the loop (tunnel only)

>>> u = parse_url("serial:///dev/ttyACM0?baud=115200", "pwm")
>>> u.scheme, u.path, u.get_int("baud", 9600)
('serial', '/dev/ttyACM0', 115200)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping
from urllib.parse import parse_qsl, unquote, urlsplit

from ..base.errors import DeviceInitError

__all__ = ["DeviceURL", "parse_url", "url_scheme"]


@dataclass(frozen=True)
class DeviceURL:
    """A parsed device URL.

    Attributes
    ----------
    text : the URL as written in the rig file
    scheme : ``sim``, ``serial``, ``can``, ``manual`` (lower case)
    host : the part after ``//`` up to the next ``/`` (python-can interface for ``can://``)
    path : the rest up to ``?`` (serial device path; ``/channel`` for ``can://``)
    params : query parameters as text
    device : name of the device the URL belongs to (for error messages)
    """

    text: str
    scheme: str
    host: str = ""
    path: str = ""
    params: Mapping[str, str] = field(default_factory=dict)
    device: str = "?"

    def _get(self, key: str, default, conv, expected: str):
        if key not in self.params:
            return default
        raw = self.params[key]
        try:
            return conv(raw)
        except ValueError as err:
            raise DeviceInitError(self.device, f"URL '{self.text}': parameter {key}={raw!r}, expected {expected}") from err

    def get_str(self, key: str, default: str | None = None) -> str | None:
        return self.params.get(key, default)

    def get_int(self, key: str, default: int | None = None) -> int | None:
        return self._get(key, default, int, "a whole number")

    def get_float(self, key: str, default: float | None = None) -> float | None:
        return self._get(key, default, float, "a number")

    def get_bool(self, key: str, default: bool | None = None) -> bool | None:
        def conv(v: str) -> bool:
            t = v.strip().lower()
            if t in ("1", "true", "yes", "on"):
                return True
            if t in ("0", "false", "no", "off"):
                return False
            raise ValueError(v)

        return self._get(key, default, conv, "true/false or 1/0")

    def check_params(self, allowed: set[str] | frozenset[str]) -> None:
        """Raise naming the device if the URL has a parameter the backend does not know."""
        unknown = sorted(set(self.params) - set(allowed))
        if unknown:
            known = ", ".join(sorted(allowed)) or "none"
            raise DeviceInitError(self.device, f"URL '{self.text}': unknown parameter(s) {', '.join(unknown)}; "
                                               f"this backend knows: {known}")


def url_scheme(text: str) -> str:
    """The scheme of a URL text (lower case), '' if there is none."""
    if not isinstance(text, str) or "://" not in text:
        return ""
    return text.split("://", 1)[0].strip().lower()


def parse_url(text: str, device: str = "?") -> DeviceURL:
    """Parse a device URL; raise :class:`DeviceInitError` naming ``device`` if it is not one."""
    if isinstance(text, DeviceURL):
        return text
    if not isinstance(text, str) or "://" not in text:
        raise DeviceInitError(device, f"'{text}' is not a device URL: expected scheme://..., e.g. sim://, "
                                      "serial:///dev/ttyACM0?baud=115200, can://socketcan/can0, manual://")
    parts = urlsplit(text)
    scheme = parts.scheme.lower()
    if not scheme:
        raise DeviceInitError(device, f"URL '{text}' has no scheme")
    params: dict[str, str] = {}
    for k, v in parse_qsl(parts.query, keep_blank_values=True):
        if k in params:
            raise DeviceInitError(device, f"URL '{text}': parameter '{k}' given twice")
        params[k] = v
    return DeviceURL(text=text, scheme=scheme, host=unquote(parts.netloc), path=unquote(parts.path),
                     params=params, device=device)
