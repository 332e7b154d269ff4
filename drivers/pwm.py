"""PWM motor speed controller: slew-rate limit, heartbeat, safe stop (thesis Section 5.4.3).

The controller applies the full supply voltage for a fraction of each 15 kHz
period (Table 5.4); the motor sees the mean voltage ``duty * V_supply``. The
driver talks to it with the request/reply protocol of ``docs/protocols.md``
(commands ``ID``, ``CFG``, ``DUTY``, ``EN``, ``HB``, ``STAT``, ``STOP``).
A backend only implements :meth:`PwmDriver._exchange` (one request, its reply
fields) and, if it has a link, ``_connect``/``_disconnect``.

Safety contract (written for the firmware in docs/protocols.md):

* **Slew-rate limit (driver side).** ``set_duty`` only sets a target; the
  commanded duty ramps towards it at ``slew_limit_percent_s``, one step per
  :meth:`poll`. Nothing ramps while the output is disabled, and enabling starts
  from 0 %, so the motor never jumps to a high duty.
* **Heartbeat.** Any valid frame resets the controller's watchdog. The driver
  sends ``HB`` from :meth:`poll` when nothing else was sent for
  ``heartbeat_period_s``. There is deliberately **no background thread**: if the
  host program hangs, the heartbeats stop and the controller drops the PWM to 0
  after ``heartbeat_timeout_s`` (latched until the host re-enables).
* **stop()** sends ``STOP`` at once (no slew limit), with the normal retries.
  If even that fails, it raises; the watchdog is the backstop.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..base.clock import Clock
from ..base.errors import DeviceError, DeviceInitError, DeviceIOError, ProtocolError
from ..base.samples import Sample
from .api import PwmStatus
from .base import DriverBase, cfg_get
from .framing import format_number

__all__ = ["PwmDriver", "STATUS_FLAGS", "parse_status"]

#: bits of the STAT reply's flags field (hex)
STATUS_FLAGS = {0x01: "watchdog", 0x02: "overcurrent", 0x04: "undervoltage", 0x08: "overtemperature"}


def parse_status(device: str, fields: tuple, t_ns: int) -> tuple[PwmStatus, int, int]:
    """Parse the fields of ``ACK,STAT,<duty>,<en>,<V>,<A>,<flags hex>,<t_ms>``.

    Returns the status, the flags and the device time in ms.
    """
    if len(fields) != 6:
        raise ProtocolError(device, f"STAT reply has {len(fields)} fields, expected 6: {fields}")
    try:
        duty, en, volt, amp = float(fields[0]), int(fields[1]), float(fields[2]), float(fields[3])
        flags, t_ms = int(fields[4], 16), int(fields[5])
    except ValueError as err:
        raise ProtocolError(device, f"STAT reply not understood: {fields}") from err
    if not (0.0 <= duty <= 100.0) or en not in (0, 1):
        raise ProtocolError(device, f"STAT reply out of range: {fields}")
    st = PwmStatus(t_ns=t_ns, duty_percent=duty, enabled=bool(en), supply_V=volt, current_A=amp,
                   heartbeat_ok=not (flags & 0x01))
    return st, flags, t_ms


class PwmDriver(DriverBase):
    """The PWM speed controller (:class:`~whirlrig.drivers.api.SpeedController`).

    Configuration (``rig.devices.pwm``): ``slew_limit_percent_s``, ``max_duty_percent``,
    ``heartbeat_period_s``, ``heartbeat_timeout_s``, ``status_period_s``, ``supply_V``.
    """

    kind = "pwm"

    def __init__(self, name: str, url, cfg: Mapping | None, clock: Clock, twin: Any = None):
        super().__init__(name, url, cfg, clock, twin)
        self.slew_percent_s = float(cfg_get(cfg, "slew_limit_percent_s", 20.0))
        self.max_duty_percent = float(cfg_get(cfg, "max_duty_percent", 100.0))
        self.heartbeat_period_s = float(cfg_get(cfg, "heartbeat_period_s", 0.2))
        self.heartbeat_timeout_s = float(cfg_get(cfg, "heartbeat_timeout_s", 1.0))
        self.status_period_s = float(cfg_get(cfg, "status_period_s", 0.1))
        self.supply_V = float(cfg_get(cfg, "supply_V", 24.0))
        if self.heartbeat_period_s >= self.heartbeat_timeout_s:
            raise DeviceInitError(self.name, f"heartbeat_period_s {self.heartbeat_period_s} must be below "
                                             f"heartbeat_timeout_s {self.heartbeat_timeout_s}")
        self._target = 0.0
        self._commanded = 0.0
        self._enabled = False
        self._ramp_ns = 0
        self._last_tx_ns = -(1 << 62)
        self._last_status_ns = -(1 << 62)
        self._status: PwmStatus | None = None
        self._dev_offset_ns: int | None = None
        self._seq = 0
        self.identity: tuple = ()

    # -- backend hooks ---------------------------------------------------------------------------
    def _connect(self) -> None:
        """Open the link (serial backends)."""

    def _disconnect(self) -> None:
        """Close the link."""

    def _exchange(self, fields: tuple) -> tuple:
        """Send one request, return the fields of its ACK (after ``ACK,<CMD>``).

        Raises :class:`~whirlrig.drivers.framing.Nak`, :class:`DeviceTimeout` or
        :class:`DeviceIOError`.
        """
        raise NotImplementedError

    # -- lifecycle ---------------------------------------------------------------------------------
    def _request(self, *fields) -> tuple:
        reply = self._exchange(tuple(str(f) for f in fields))
        self._last_tx_ns = self.clock.now_ns()
        return reply

    def _open_internal(self) -> None:
        self._connect()
        self.identity = self._request("ID")
        if not self.identity or self.identity[0] != "WHIRL-PWM":
            raise DeviceInitError(self.name, f"{self.url.text} did not identify as a WHIRL-PWM controller: "
                                             f"{self.identity}")
        self._request("CFG", "HBTO", str(int(round(self.heartbeat_timeout_s * 1000))))
        self._request("STOP")
        self._target = self._commanded = 0.0
        self._enabled = False

    def _close_internal(self) -> None:
        try:
            self._request("STOP")
        except DeviceError as err:
            self._fail(f"STOP at close failed: {err}")
        finally:
            self._disconnect()

    # -- commands ----------------------------------------------------------------------------------
    def set_duty(self, duty_percent: float) -> None:
        """Set the duty target 0-``max_duty_percent`` [%]; the commanded duty ramps towards it."""
        self._require_open()
        d = float(duty_percent)
        if not (0.0 <= d <= 100.0) or d != d:
            raise ValueError(f"device '{self.name}': duty must be within 0-100 %, got {duty_percent}")
        if d > self.max_duty_percent:
            raise ValueError(f"device '{self.name}': duty {d} % above devices.{self.name}.max_duty_percent "
                             f"({self.max_duty_percent} %)")
        if self._commanded == self._target:
            self._ramp_ns = self.clock.now_ns()
        self._target = d
        self._service()

    def enable(self, on: bool) -> None:
        """Switch the PWM output on or off. Switching on starts the ramp from 0 %."""
        self._require_open()
        if on:
            self._request("DUTY", "0.00")
            self._request("EN", "1")
            self._commanded = 0.0
            self._ramp_ns = self.clock.now_ns()
            self._enabled = True
        else:
            self._request("EN", "0")
            self._enabled = False
            self._commanded = 0.0
            self._target = 0.0

    def heartbeat(self) -> None:
        """Reset the controller's watchdog (any request does; this one does nothing else)."""
        self._require_open()
        self._request("HB")

    def stop(self) -> None:
        """Immediate duty 0 and output off, bypassing the slew limit (safety path)."""
        self._require_open()
        self._target = self._commanded = 0.0
        self._enabled = False
        self._request("STOP")

    def status(self) -> PwmStatus:
        """Read back what the controller applies (duty, enabled, supply V, current A, watchdog)."""
        self._require_open()
        now = self.clock.now_ns()
        fields = self._request("STAT")
        st, flags, t_ms = parse_status(self.name, fields, now)
        if self._dev_offset_ns is None:
            self._dev_offset_ns = now - t_ms * 1_000_000
        t_dev = t_ms * 1_000_000 + self._dev_offset_ns
        st = PwmStatus(t_ns=t_dev, duty_percent=st.duty_percent, enabled=st.enabled, supply_V=st.supply_V,
                       current_A=st.current_A, heartbeat_ok=st.heartbeat_ok, target_percent=self._target,
                       commanded_percent=self._commanded)
        if flags & 0x01 and self._enabled:
            # the watchdog latched: the controller is off, follow it
            self._enabled = False
            self._target = self._commanded = 0.0
        self._state = "watchdog" if flags & 0x01 else ("fault" if flags & 0x0E else "ok")
        names = [n for b, n in STATUS_FLAGS.items() if flags & b]
        if names and names != ["watchdog"]:
            self._fail("controller flags: " + ", ".join(names))
        self._status = st
        self._last_rx_ns = t_dev
        return st

    @property
    def commanded_percent(self) -> float:
        """Duty last sent (after the slew limit) [%]."""
        return self._commanded

    @property
    def target_percent(self) -> float:
        return self._target

    @property
    def enabled(self) -> bool:
        return self._enabled

    # -- periodic service --------------------------------------------------------------------------
    def _service(self) -> None:
        now = self.clock.now_ns()
        if self._enabled and self._commanded != self._target:
            dt = max(now - self._ramp_ns, 0) / 1e9
            step = self.slew_percent_s * dt
            delta = self._target - self._commanded
            if step > 0:
                new = self._target if abs(delta) <= step else self._commanded + (step if delta > 0 else -step)
                self._request("DUTY", format_number(new, 2))
                self._commanded = new
                self._ramp_ns = now
                return
        else:
            self._ramp_ns = now
        if now - self._last_tx_ns >= int(self.heartbeat_period_s * 1e9):
            self._request("HB")

    def _poll(self) -> list:
        try:
            self._service()
            now = self.clock.now_ns()
            if now - self._last_status_ns < int(self.status_period_s * 1e9):
                return []
            self._last_status_ns = now
            st = self.status()
        except DeviceIOError:
            self._state = "error"
            raise
        self._seq += 1
        return [Sample("pwm.status", st.t_ns,
                       (st.duty_percent, float(st.enabled), st.supply_V if st.supply_V is not None else float("nan"),
                        st.current_A if st.current_A is not None else float("nan"), self._commanded),
                       self._seq)]

    #: value names of the ``pwm.status`` samples
    STATUS_NAMES = ("duty_percent", "enabled", "supply_V", "current_A", "commanded_percent")
