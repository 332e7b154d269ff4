"""Open all the rig's devices from a rig file in one call.

>>> from whirlrig.base.config import load_rig
>>> rig = load_rig("flexible_pylon")
>>> with open_rig_devices(rig, backend="sim", seed=1) as devs:      # doctest: +SKIP
...     devs.pwm.enable(True); devs.pwm.set_duty(30.0)
...     devs.clock.sleep(1.0); samples = devs.poll()

Backends:

* ``sim`` - the digital twin in process (every device ``sim://``, whatever the rig
  file says, except a plug-in backend that runs on the twin itself:
  :func:`~whirlrig.drivers.registry.runs_on_twin`); a
  :class:`~whirlrig.base.clock.SimClock` unless one is given.
* ``wire`` - the same twin behind the real protocols (pty serial pairs and a
  python-can virtual channel, ``drivers/sim/wire.py``); the real ``serial://``
  and ``can://`` drivers are used (plug-ins that run on the twin as with ``sim``). SimClock.
* ``hardware`` - the URLs of the rig file (a ``sim://`` among them still gets a
  twin); a :class:`~whirlrig.base.clock.MonotonicClock` unless one is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from ..base.clock import Clock, MonotonicClock, SimClock
from ..base.errors import ConfigError, RigError, Verbatim
from ..base.device_schema import device_settings
from .registry import KINDS, check_url, open_device, runs_on_twin

__all__ = ["RigDevices", "open_rig_devices", "check_device_urls", "refuse_simulated_devices", "BACKENDS"]

BACKENDS = ("sim", "wire", "hardware")


@dataclass
class RigDevices:
    """The open devices of one rig (close them with :meth:`close` or a ``with`` block).

    ``pwm``, ``tach``, ``accel``, ``tunnel`` satisfy the Protocols of ``drivers/api.py``;
    ``twin`` is the digital twin (None on hardware), ``wire`` the wire emulators
    (``backend='wire'`` only), ``urls`` the URL each device was opened with.
    """

    pwm: Any
    tach: Any
    accel: Any
    tunnel: Any
    clock: Clock
    backend: str
    twin: Any = None
    wire: Any = None
    urls: dict = field(default_factory=dict)

    def devices(self) -> dict:
        return {k: getattr(self, k) for k in KINDS}

    def describe(self) -> dict:
        """``{device: "URL (backend class)"}``: which code produced each device's data (recorded by a run)."""
        return {k: f"{self.urls.get(k, '')} ({type(d).__module__}.{type(d).__name__})" for k, d in self.devices().items()}

    def poll(self) -> list:
        """Poll every device (PWM first: it keeps the heartbeat); all samples in one list."""
        out = []
        for dev in self.devices().values():
            if dev is not None:
                out.extend(dev.poll())
        return out

    def health(self) -> dict:
        return {k: d.health() for k, d in self.devices().items() if d is not None}

    def close(self) -> None:
        """Stop the motor, close every device, then the emulators. Safe to call twice."""
        movers = ("pwm", "tunnel")                  # what moves things first, then the sensors
        for kind in movers + tuple(k for k in KINDS if k not in movers):
            dev = getattr(self, kind)
            if dev is not None:
                dev.close()
        if self.wire is not None:
            self.wire.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def check_device_urls(rig) -> None:
    """Every device URL of the rig file (``devices.<kind>.url``, a tunnel's ``pitot_url``) has a
    registered backend for its kind (built-in or a plug-in's entry point); else one
    :class:`ConfigError` naming the file, the key and the registered schemes, with "did you mean"."""
    src = rig.get("_source", "<rig>")
    dev = rig.get("devices") or {}
    for kind in KINDS:
        sec = dev.get(kind)
        if sec is None:
            continue
        check_url(kind, sec.get("url"), src, f"devices.{kind}.url")
        if sec.get("pitot_url") is not None:
            check_url(kind, sec.get("pitot_url"), src, f"devices.{kind}.pitot_url")


def refuse_simulated_devices(rig, backend: str) -> None:
    """With ``backend='hardware'``, refuse a rig whose devices are simulated (``sim://`` URLs, a
    ``sim://`` pitot, or no device entry, which defaults to ``sim://``), naming them: the operator
    asked for the real rig and must never get the digital twin quietly."""
    if backend != "hardware":
        return
    dev = rig.get("devices") or {}
    simulated = []
    for kind in KINDS:
        sec = dev.get(kind)
        url = "sim:// (no entry)" if sec is None else str(sec.get("url", ""))
        if url.lower().startswith("sim://"):
            simulated.append(f"{kind} {url}")
        pitot = "" if sec is None else str(sec.get("pitot_url") or "")
        if pitot.lower().startswith("sim://"):
            simulated.append(f"{kind}.pitot_url {pitot}")
    if simulated:
        raise ConfigError(rig.get("_source", "<rig>"), "devices",
                          "hardware device URLs for --backend hardware (serial://..., can://socketcan/..., manual://); "
                          "--backend sim or wire runs the digital twin", Verbatim("simulated: " + ", ".join(simulated)))


def _twin_urls(cfgs: dict) -> dict:
    """The URLs of a simulated rig: ``sim://``, except the plug-ins that run on the twin themselves."""
    return {k: str(c.url) if runs_on_twin(k, str(c.url)) else "sim://" for k, c in cfgs.items()}


def open_rig_devices(rig, backend: str = "sim", clock: Clock | None = None, seed: int | None = None,
                     prompt: Callable[[str], str] | None = None, model: Any = None) -> RigDevices:
    """Open the pwm, tach, accel and tunnel devices of ``rig``.

    Parameters
    ----------
    rig : validated rig (``load_rig``) with a ``devices:`` section
    backend : ``sim``, ``wire`` or ``hardware`` (module docstring)
    clock : the run's clock (default: SimClock for sim/wire, MonotonicClock for hardware)
    seed : the twin's seed (default ``sim.seed`` of the rig file)
    prompt : operator prompt for a ``manual://`` tunnel (default :func:`input`)
    model : whirl model for the twin (default from ``sim.model``)
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    src = rig.get("_source", "<rig>")
    check_device_urls(rig)
    dev_sec = rig.get("devices")
    if dev_sec is None:
        raise ConfigError(src, "devices", "a devices: section naming each device's URL "
                                          "(see rig/configs/flexible_pylon.yaml)", missing=True)
    cfgs = {}
    for kind in KINDS:
        if dev_sec.get(kind) is None and backend == "hardware":
            raise ConfigError(src, f"devices.{kind}", f"the {kind} device (url and calibration)", missing=True)
        cfgs[kind] = device_settings(rig, kind)
    if backend == "hardware":
        urls = {k: str(c.url) for k, c in cfgs.items()}
    else:
        urls = _twin_urls(cfgs)
    needs_twin = backend in ("sim", "wire") or any(u.startswith("sim://") for u in urls.values()) or \
        any((c.get("pitot_url") or "").startswith("sim://") for c in cfgs.values())
    if clock is None:
        clock = SimClock() if needs_twin else MonotonicClock()
    if needs_twin and not hasattr(clock, "on_advance"):
        raise ConfigError(src, "devices", "sim:// devices only with a simulated clock: the digital twin runs "
                                          "on simulated time, so do not mix sim:// with real devices",
                          {k: u for k, u in urls.items()})
    twin = wire = None
    if needs_twin:
        from .sim.twin import RigTwin

        twin = RigTwin(rig, clock, seed=seed, model=model)
    if backend == "wire":
        from .sim.wire import WireRig

        wire = WireRig(twin)
        urls = {k: u if u != "sim://" else wire.urls[k] for k, u in urls.items()}
    opened: dict = {}
    try:
        for kind in KINDS:
            opts = {"prompt": prompt} if urls[kind].startswith("manual://") and prompt is not None else {}
            opened[kind] = open_device(kind, urls[kind], cfgs[kind], clock, twin, name=kind, **opts)
    except (RigError, OSError):
        for d in opened.values():
            d.close()
        if wire is not None:
            wire.close()
        raise
    return RigDevices(**opened, clock=clock, backend=backend, twin=twin, wire=wire, urls=urls)
