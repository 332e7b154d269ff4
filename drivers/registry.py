"""Device kinds and backends chosen by URL, from one lazy registry (STYLE.md house rule 2).

Kinds
    :data:`DEVICE_KINDS` names the rig's device kinds and the capability Protocol of
    ``drivers/api.py`` each one's backends satisfy; the procedure drives one device of each
    (:data:`KINDS`, in the order they are opened). Everything that lists a rig's devices (the
    rig set, the runner, the CLI) takes them from here.

Schemes
    :data:`BACKENDS` maps a URL scheme to a module and, per kind, a class name, as text:
    importing ``whirlrig.drivers`` never imports pyserial or python-can; the module of a
    scheme is imported the first time a URL asks for it. Third parties add a backend through
    the entry-point group ``whirlrig.drivers`` with the name ``<scheme>.<kind>`` and the value
    ``module:Class`` (no change to any module of whirl-rig)::

        [project.entry-points."whirlrig.drivers"]
        "ni.accel" = "whirl_ni:NiAccelerometers"

    The rig file's schema (layer 1) checks only the form ``scheme://...`` of a URL; the scheme
    itself is checked against this registry where the devices are built
    (:func:`check_url`, called by :func:`whirlrig.drivers.rigset.check_device_urls`).

Backends on the digital twin
    ``backend='sim'`` and ``'wire'`` put every device on the twin (``sim://``, or the wire
    emulators), except the devices whose backend class says ``RUNS_ON_TWIN = True``: a
    plug-in with a simulated-device mode (it reads the twin it is given, as DAQ vendors'
    simulated devices do) keeps its URL, so a rehearsal runs through its code.

>>> from whirlrig.base.clock import SimClock
>>> open_device("pwm", "ftp://x", None, SimClock(), name="pwm")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
DeviceInitError: device 'pwm': URL 'ftp://x': unknown scheme 'ftp'; known schemes for pwm: serial, sim
"""

from __future__ import annotations

import difflib
import importlib
from importlib.metadata import entry_points
from typing import Any, Mapping

from ..base.clock import Clock
from ..base.errors import ConfigError, DeviceInitError
from .url import parse_url, url_scheme

__all__ = ["DEVICE_KINDS", "KINDS", "BACKENDS", "known_schemes", "backend_class", "runs_on_twin", "check_url",
           "open_device"]

#: kind -> the capability Protocol of drivers/api.py that its backends satisfy (opening order)
DEVICE_KINDS: Mapping[str, str] = {"pwm": "SpeedController", "tach": "Tachometer", "accel": "Accelerometers",
                                   "tunnel": "Tunnel"}
KINDS = tuple(DEVICE_KINDS)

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
#: what a URL of each kind looks like, for the error messages
_EXAMPLES = "e.g. sim://, serial:///dev/ttyACM0?baud=115200, can://socketcan/can0"


def _entry_points() -> dict[tuple[str, str], Any]:
    out = {}
    for ep in entry_points(group=_EP_GROUP):
        scheme, _, kind = ep.name.partition(".")
        if kind:
            out[(scheme.lower(), kind)] = ep
    return out


def _schemes(kind: str) -> list[str]:
    """Built-in schemes of ``kind`` in the table's order, then the plug-ins' (sorted)."""
    builtin = [s for s, (_, classes) in BACKENDS.items() if kind in classes]
    return builtin + sorted({s for (s, k) in _entry_points() if k == kind} - set(builtin))


def known_schemes(kind: str) -> list[str]:
    """The URL schemes that have a backend for ``kind`` (built-in and entry points), sorted."""
    return sorted(_schemes(kind))


def backend_class(kind: str, scheme: str, device: str = "?"):
    """The backend class for (kind, scheme), importing its module now."""
    if kind not in DEVICE_KINDS:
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


def runs_on_twin(kind: str, url: str) -> bool:
    """True if the backend of ``url`` runs on the digital twin: ``sim://``, or a plug-in whose class
    says ``RUNS_ON_TWIN = True`` (module docstring). The built-in hardware backends never do (and
    are not imported to find out)."""
    scheme = url_scheme(url)
    if scheme == "sim":
        return True
    if scheme in BACKENDS:
        return False
    return bool(getattr(backend_class(kind, scheme, kind), "RUNS_ON_TWIN", False))


def check_url(kind: str, url: object, file: str, key: str) -> None:
    """Raise a :class:`ConfigError` naming ``file`` and ``key`` unless ``url``'s scheme has a registered
    backend for ``kind`` (built-in or an entry point), with the registered schemes and "did you mean"."""
    schemes = _schemes(kind)
    scheme = url_scheme(url) if isinstance(url, str) else ""
    if scheme in schemes:
        return
    close = difflib.get_close_matches(scheme, schemes, n=1, cutoff=0.5) if scheme else []
    raise ConfigError(file, key, f"a device URL whose scheme is one of {', '.join(schemes)} for {kind} ({_EXAMPLES})",
                      url, hint=f"did you mean '{close[0]}://'?" if close else "")


def open_device(kind: str, url: str, cfg: Mapping | None, clock: Clock, twin: Any = None, name: str | None = None,
                **options):
    """Create and open the device of ``kind`` at ``url``.

    Parameters
    ----------
    kind : one of :data:`KINDS`
    url : backend URL (``sim://``, ``serial:///dev/ttyACM0?baud=115200``, ``can://socketcan/can0``, ``manual://``,
        or a plug-in's scheme)
    cfg : the device's section of the rig file (calibration, limits), or None for defaults
    clock : the run's clock
    twin : the digital twin (``sim://`` and backends that run on it)
    name : device name for errors (default: ``kind``)
    options : backend-specific keyword arguments (``prompt=`` for ``manual://``)

    Returns
    -------
    The open device; it satisfies the capability Protocol of ``kind`` (:data:`DEVICE_KINDS`).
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
