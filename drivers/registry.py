"""Backends chosen by URL, from a lazy registry (STYLE.md house rule 2).

The table maps a URL scheme to a module and, per device kind, a class name, as
text: importing ``whirlrig.drivers`` never imports pyserial or python-can; the
module of a scheme is imported the first time a URL asks for it. Third parties
add a backend through the entry-point group ``whirlrig.drivers`` with the name
``<scheme>.<kind>`` and the value ``module:Class`` (no change to the code that
uses the device).

>>> from whirlrig.base.clock import SimClock
>>> open_device("pwm", "ftp://x", None, SimClock(), name="pwm")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
DeviceInitError: device 'pwm': URL 'ftp://x': unknown scheme 'ftp'; known schemes for pwm: serial, sim
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any, Mapping

from ..base.clock import Clock
from ..base.errors import DeviceInitError
from .url import parse_url

__all__ = ["KINDS", "BACKENDS", "known_schemes", "backend_class", "open_device"]

KINDS = ("pwm", "tach", "accel", "tunnel")

#: scheme -> (module, {kind: class name})
BACKENDS: Mapping[str, tuple[str, Mapping[str, str]]] = {
    "sim": ("whirlrig.drivers.backends.sim",
            {"pwm": "SimPwm", "tach": "SimTach", "accel": "SimAccelerometers", "tunnel": "SimTunnel"}),
    "serial": ("whirlrig.drivers.backends.serial",
               {"pwm": "SerialPwm", "tach": "SerialTach", "tunnel": "SerialTunnel"}),
    "can": ("whirlrig.drivers.backends.can", {"accel": "CanAccelerometers"}),
    "manual": ("whirlrig.drivers.backends.manual", {"tunnel": "ManualTunnel"}),
}

_EP_GROUP = "whirlrig.drivers"


def _entry_points() -> dict[tuple[str, str], Any]:
    out = {}
    for ep in entry_points(group=_EP_GROUP):
        scheme, _, kind = ep.name.partition(".")
        if kind:
            out[(scheme.lower(), kind)] = ep
    return out


def known_schemes(kind: str) -> list[str]:
    """The URL schemes that have a backend for ``kind`` (built-in and entry points)."""
    schemes = {s for s, (_, classes) in BACKENDS.items() if kind in classes}
    schemes |= {s for (s, k) in _entry_points() if k == kind}
    return sorted(schemes)


def backend_class(kind: str, scheme: str, device: str = "?"):
    """The backend class for (kind, scheme), importing its module now."""
    if kind not in KINDS:
        raise ValueError(f"device kind must be one of {', '.join(KINDS)}, got {kind!r}")
    scheme = scheme.lower()
    entry = BACKENDS.get(scheme)
    if entry is not None and kind in entry[1]:
        module, cls = entry[0], entry[1][kind]
        try:
            mod = importlib.import_module(module)
        except ImportError as err:
            raise DeviceInitError(device, f"the {scheme}:// backend cannot be loaded ({err})") from err
        return getattr(mod, cls)
    ep = _entry_points().get((scheme, kind))
    if ep is not None:
        try:
            return ep.load()
        except (ImportError, AttributeError) as err:
            raise DeviceInitError(device, f"the {scheme}:// backend from entry point {ep.value} cannot be loaded ({err})") from err
    raise DeviceInitError(device, f"unknown scheme '{scheme}' for a {kind} device; known schemes for {kind}: "
                                  f"{', '.join(known_schemes(kind))}")


def open_device(kind: str, url: str, cfg: Mapping | None, clock: Clock, twin: Any = None, name: str | None = None,
                **options):
    """Create and open the device of ``kind`` at ``url``.

    Parameters
    ----------
    kind : ``pwm``, ``tach``, ``accel`` or ``tunnel``
    url : backend URL (``sim://``, ``serial:///dev/ttyACM0?baud=115200``, ``can://socketcan/can0``, ``manual://``)
    cfg : the device's section of the rig file (calibration, limits), or None for defaults
    clock : the run's clock
    twin : the digital twin (``sim://`` only)
    name : device name for errors (default: ``kind``)
    options : backend-specific keyword arguments (``prompt=`` for ``manual://``)

    Returns
    -------
    The open device; it satisfies the capability Protocol of ``kind`` in ``drivers/api.py``.
    """
    name = name or kind
    u = parse_url(url, name)
    try:
        cls = backend_class(kind, u.scheme, name)
    except DeviceInitError as err:
        raise DeviceInitError(name, f"URL '{url}': {str(err).split(': ', 1)[1]}") from None
    dev = cls(name, u, cfg, clock, twin, **options)
    dev.open()
    return dev
