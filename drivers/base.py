"""The small base class every driver derives from (STYLE.md house rule 1).

It owns what all devices share: the name, URL, clock and configuration; a safe
lifecycle (``open``/``close`` idempotent, context manager, a ``ResourceWarning``
for a device left open); the health counters; the "not open" check; and the
wrapping of unexpected OS errors into :class:`~whirlrig.base.errors.DeviceIOError`
naming the device. Each device kind (``pwm.py``, ``tach.py``, ``accel.py``,
``tunnel.py``) adds its logic on top and leaves one narrow hook to the backends
(``_exchange``, ``_read_pulses``, ``_read_frames``, ``_read_dp``).
"""

from __future__ import annotations

import warnings
from typing import Any, Mapping

from ..base.clock import Clock
from ..base.errors import DeviceError, DeviceInitError, DeviceIOError, RigError
from .api import DeviceHealth
from .url import DeviceURL, parse_url

__all__ = ["DriverBase", "cfg_get"]

_STANDARD = ("frames_ok", "frames_bad", "timeouts", "retries", "reconnects", "lost_samples", "error_frames")


def cfg_get(cfg: Mapping | None, key: str, default: Any) -> Any:
    """``cfg[key]`` if present and not None, else ``default`` (cfg may be None)."""
    if cfg is None:
        return default
    try:
        v = cfg[key]
    except KeyError:
        return default
    return default if v is None else v


class DriverBase:
    """Lifecycle, counters and error wrapping shared by every driver.

    Parameters
    ----------
    name : device name as in the rig file (``pwm``, ``tach``, ``accel``, ``tunnel``); used in every error
    url : the device URL (text or :class:`DeviceURL`)
    cfg : the device's section of the rig file (``rig.devices.<name>``), may be None for defaults
    clock : the one clock of the run (``whirlrig.base.clock``)
    twin : the simulated rig (``sim://`` backends only)
    """

    kind: str = "device"
    #: URL query parameters this backend accepts (checked at construction)
    URL_PARAMS: frozenset = frozenset()

    def __init__(self, name: str, url: str | DeviceURL, cfg: Mapping | None, clock: Clock, twin: Any = None):
        self.name = str(name)
        self.url = parse_url(url, self.name) if not isinstance(url, DeviceURL) else url
        self.url.check_params(self.URL_PARAMS)
        self.cfg = cfg
        self.clock = clock
        self.twin = twin
        self._is_open = False
        self._counts: dict[str, int] = {k: 0 for k in _STANDARD}
        self._extra: dict[str, int] = {}
        self._last_error = ""
        self._last_rx_ns = -1
        self._state = "closed"

    # -- lifecycle -------------------------------------------------------------------------------
    @property
    def backend(self) -> str:
        return self.url.scheme

    @property
    def is_open(self) -> bool:
        return self._is_open

    def open(self) -> None:
        """Connect and initialise the device. Safe to call when already open."""
        if self._is_open:
            return
        try:
            self._open_internal()
        except RigError:
            self._safe_close_internal()
            raise
        except (OSError, ValueError) as err:
            self._safe_close_internal()
            raise DeviceInitError(self.name, f"cannot open {self.url.text}: {err}") from err
        self._is_open = True
        if self._state == "closed":
            self._state = "ok"

    def close(self) -> None:
        """Release the device. Safe to call twice; never raises for a device already gone."""
        if not self._is_open:
            return
        try:
            self._close_internal()
        except (RigError, OSError) as err:
            self._last_error = f"close: {err}"
        finally:
            self._is_open = False
            self._state = "closed"

    def _safe_close_internal(self) -> None:
        try:
            self._close_internal()
        except (RigError, OSError, ValueError):
            pass

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        if getattr(self, "_is_open", False):
            warnings.warn(f"device '{self.name}' ({self.url.text}) was not closed", ResourceWarning, stacklevel=2)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name} {self.url.text} {'open' if self._is_open else 'closed'}>"

    # -- hooks for the device kinds ---------------------------------------------------------------
    def _open_internal(self) -> None:
        """Connect (backend). Default: nothing to do."""

    def _close_internal(self) -> None:
        """Disconnect (backend). Default: nothing to do."""

    # -- shared helpers --------------------------------------------------------------------------
    def _require_open(self) -> None:
        if not self._is_open:
            raise DeviceIOError(self.name, "device is not open (call open() first, or it was closed)")

    def _need_twin(self):
        if self.twin is None:
            raise DeviceInitError(self.name, f"{self.url.text}: a sim:// device needs the simulated rig; "
                                             "open the rig with drivers.rigset.open_rig_devices(rig, backend='sim')")
        return self.twin

    def _count(self, key: str, n: int = 1) -> None:
        if key in self._counts:
            self._counts[key] += n
        else:
            self._extra[key] = self._extra.get(key, 0) + n

    def _fail(self, message: str) -> None:
        self._last_error = message

    def health(self) -> DeviceHealth:
        """A snapshot of the device's counters (shown by ``whirl devices``, read by interlocks)."""
        return DeviceHealth(name=self.name, connected=self._is_open, last_error=self._last_error,
                            last_rx_ns=self._last_rx_ns, state=self._state, counters=dict(self._extra),
                            **self._counts)

    def poll(self) -> list:
        """Read everything that arrived since the last call, as samples (non-blocking)."""
        self._require_open()
        try:
            return self._poll()
        except DeviceError as err:
            self._fail(str(err))
            raise

    def _poll(self) -> list:
        return []
