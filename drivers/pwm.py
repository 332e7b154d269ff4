"""PWM motor speed controller: slew-rate limit, heartbeat, safe stop, checked read-back (thesis Section 5.4.3).

The controller applies the full supply voltage for a fraction of each 15 kHz
period (Table 5.4); the motor sees the mean voltage ``duty * V_supply``. The
driver talks to it with the request/reply protocol of ``docs/protocols.md``
(commands ``ID``, ``CFG``, ``DUTY``, ``EN``, ``HB``, ``STAT``, ``STOP``).
A backend only implements :meth:`PwmDriver._exchange` (one request, its reply
fields) and, if it has a link, ``_connect``/``_disconnect``.

Safety contract (written for the firmware in docs/protocols.md):

* **Slew-rate limit upwards only (driver side).** ``set_duty`` sets a target; a
  higher duty is approached at ``slew_limit_percent_s``, one step per
  :meth:`poll`; a lower duty is sent at once. The controller is single-quadrant
  (a free-wheeling diode, no regenerative braking): lowering the duty only lets
  the motor coast, so there is nothing to limit on the way down, and a stop must
  never be slowed by the driver. Nothing ramps while the output is disabled, and
  enabling starts from 0 %, so the motor never jumps to a high duty.
* **Heartbeat.** Any valid frame resets the controller's watchdog. The driver
  sends ``HB`` from :meth:`poll` when nothing else was sent for
  ``heartbeat_period_s``. There is deliberately **no background thread**: if the
  host program hangs, the heartbeats stop and the controller drops the PWM to 0
  after ``heartbeat_timeout_s`` (latched until the host re-enables).
* **stop()** sends ``STOP`` at once (no slew limit), with the retries; a
  pending STOP goes before any other request.
* **Checked, not trusted.** The duty echoed in a ``DUTY`` ACK must be the duty
  sent (or 0 when the controller switched its output off); ``STAT`` must report
  finite, physically possible telemetry, and its applied duty must follow the
  duty commanded within ``follow_tolerance_percent`` for no longer than
  ``follow_time_s``. Otherwise :class:`ControllerFault` (a ``ProtocolError``)
  is raised and the driver stays faulty: the procedure's ``device_fault``
  interlock trips the rig.
* **Asynchronous retries** (:attr:`PwmDriver.asynchronous`, set by the runner):
  the requests of one safety tick (``budget_period_s`` of the run clock) wait at
  most ``request_budget_s`` of wall time together (below the tick), so a
  controller that does not answer never stalls the loop beyond one tick. An unanswered request is
  repeated with the *same sequence number* at the next call (the device executes
  it at most once), and :class:`DeviceTimeout` is raised after ``retries + 1``
  consecutive unanswered attempts. Without it (``whirl devices``, the contract
  tests) every call retries in place, as before.

Every command the controller acknowledged is a ``pwm.command`` sample
(``duty_percent``, ``enabled``, ``target_percent``), returned by the next
:meth:`poll`: the recording shows what the controller was told, when.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from ..base.clock import Clock, MonotonicClock
from ..base.errors import DeviceError, DeviceInitError, DeviceIOError, DeviceTimeout, ProtocolError
from ..base.samples import Sample
from .api import PwmStatus
from .base import DriverBase, cfg_get
from .framing import format_number

__all__ = ["PwmDriver", "STATUS_FLAGS", "parse_status", "ControllerFault", "SUPPLY_RANGE_V", "CURRENT_RANGE_A"]

#: bits of the STAT reply's flags field (hex)
STATUS_FLAGS = {0x01: "watchdog", 0x02: "overcurrent", 0x04: "undervoltage", 0x08: "overtemperature"}

#: Plausible STAT telemetry. The controller is rated for 12-48 V systems and 30 A (Table 5.4);
#: a reading outside 0-60 V or -1-60 A (twice the rating; -1 A for a current sensor's offset)
#: is a broken measurement, not a state of the rig.
SUPPLY_RANGE_V = (0.0, 60.0)
CURRENT_RANGE_A = (-1.0, 60.0)


class ControllerFault(ProtocolError):
    """The controller's replies contradict what it was told (echo, read-back, telemetry)."""


def _finite_in(x: float, lo: float, hi: float) -> bool:
    return math.isfinite(x) and lo <= x <= hi


def parse_status(device: str, fields: tuple, t_ns: int) -> tuple[PwmStatus, int, int]:
    """Parse and check the fields of ``ACK,STAT,<duty>,<en>,<V>,<A>,<flags hex>,<t_ms>``.

    Returns the status, the flags and the device time in ms. NaN, infinite or impossible
    values raise :class:`ControllerFault` (telemetry that cannot be believed is a fault).
    """
    if len(fields) != 6:
        raise ProtocolError(device, f"STAT reply has {len(fields)} fields, expected 6: {fields}")
    try:
        duty, en, volt, amp = float(fields[0]), int(fields[1]), float(fields[2]), float(fields[3])
        flags, t_ms = int(fields[4], 16), int(fields[5])
    except ValueError as err:
        raise ProtocolError(device, f"STAT reply not understood: {fields}") from err
    if not _finite_in(duty, 0.0, 100.0) or en not in (0, 1) or t_ms < 0 or not 0 <= flags <= 0xFF:
        raise ControllerFault(device, f"STAT reply out of range: {fields}")
    if not _finite_in(volt, *SUPPLY_RANGE_V) or not _finite_in(amp, *CURRENT_RANGE_A):
        raise ControllerFault(device, f"STAT telemetry not believable (supply {fields[2]} V, current {fields[3]} A; "
                                      f"expected {SUPPLY_RANGE_V[0]:g}-{SUPPLY_RANGE_V[1]:g} V, "
                                      f"{CURRENT_RANGE_A[0]:g}-{CURRENT_RANGE_A[1]:g} A)")
    st = PwmStatus(t_ns=t_ns, duty_percent=duty, enabled=bool(en), supply_V=volt, current_A=amp,
                   heartbeat_ok=not (flags & 0x01))
    return st, flags, t_ms


@dataclass
class _Pending:
    """A request sent but not answered yet (asynchronous mode): repeated with the same seq."""

    fields: tuple
    seq: int | None


class PwmDriver(DriverBase):
    """The PWM speed controller (:class:`~whirlrig.drivers.api.SpeedController`).

    Configuration (``rig.devices.pwm``): ``slew_limit_percent_s``, ``max_duty_percent``,
    ``heartbeat_period_s``, ``heartbeat_timeout_s``, ``status_period_s``, ``supply_V``,
    ``retries``, ``follow_tolerance_percent``, ``follow_time_s``.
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
        self.retries = int(cfg_get(cfg, "retries", 3))
        self.follow_tolerance_percent = float(cfg_get(cfg, "follow_tolerance_percent", 1.0))
        self.follow_time_s = float(cfg_get(cfg, "follow_time_s", 0.3))
        if self.heartbeat_period_s >= self.heartbeat_timeout_s:
            raise DeviceInitError(self.name, f"heartbeat_period_s {self.heartbeat_period_s} must be below "
                                             f"heartbeat_timeout_s {self.heartbeat_timeout_s}")
        # desired state (what the host wants) and confirmed state (what the controller acknowledged)
        self._target = 0.0
        self._want_enabled = False
        self._need_zero = False             # DUTY 0 before EN 1
        self._stop_wanted = False
        self._commanded = 0.0
        self._enabled = False
        self._ramp_ns = 0
        self._last_tx_ns = -(1 << 62)
        self._last_status_ns = -(1 << 62)
        self._status: PwmStatus | None = None
        self._dev_offset_ns: int | None = None
        self._seq = 0
        self._cmd_seq = 0
        self._out: list[Sample] = []
        self._mismatch_since_ns: int | None = None
        self.fault = ""                     # why the controller is faulty ("" while it is not); latched
        self.identity: tuple = ()
        # asynchronous retries (set by the runner)
        self.asynchronous = False
        self.request_budget_s = 0.015          # wall time requests may wait per budget period
        self.budget_period_s = 0.02            # the safety tick (set by the runner)
        self._wait_left_s = self.request_budget_s
        self._budget_t0 = -(1 << 62)
        self._pending: _Pending | None = None
        self._failures = 0
        self._wall = MonotonicClock()       # the wait budget is wall time: a serial line answers in real time

    # -- backend hooks ---------------------------------------------------------------------------
    def _connect(self) -> None:
        """Open the link (serial backends)."""

    def _disconnect(self) -> None:
        """Close the link."""

    def _exchange(self, fields: tuple, *, seq: int | None = None, attempts: int | None = None,
                  timeout_s: float | None = None) -> tuple:
        """Send one request, return the fields of its ACK (after ``ACK,<CMD>``).

        ``seq`` repeats an earlier attempt's sequence number, ``attempts`` and ``timeout_s``
        (per attempt) limit the waiting; by default the backend retries as configured.
        Raises :class:`~whirlrig.drivers.framing.Nak`, :class:`DeviceTimeout` or
        :class:`DeviceIOError`.
        """
        raise NotImplementedError

    def _next_seq(self) -> int | None:
        """A new sequence number for a request (None: the backend numbers it)."""
        return None

    # -- requests ----------------------------------------------------------------------------------
    def _request(self, *fields) -> tuple | None:
        """One request; its reply fields, or None if it is unanswered in asynchronous mode.

        Asynchronous mode: a pending STOP goes first (the new request waits for the next call);
        another pending request is repeated (same fields) or given up for the new one.
        """
        fields = tuple(str(f) for f in fields)
        if not self.asynchronous:
            reply = self._exchange(fields)
            self._last_tx_ns = self.clock.now_ns()
            return reply
        p = self._pending
        if p is None or (p.fields != fields and p.fields[0] != "STOP"):
            if p is not None:
                self._count("abandoned_requests")
            p = self._pending = _Pending(fields, self._next_seq())
        now = self.clock.now_ns()
        if now - self._budget_t0 >= int(self.budget_period_s * 1e9):
            self._budget_t0, self._wait_left_s = now, self.request_budget_s     # a new tick: a new budget
        if self._wait_left_s <= 0.0:
            return None                       # no wait budget left in this tick: next call
        wait = min(self._wait_left_s, self.request_budget_s)
        t0 = self._wall.now_s()
        try:
            reply = self._exchange(p.fields, seq=p.seq, attempts=1, timeout_s=wait)
        except DeviceTimeout as err:
            self._failures += 1
            self._count("retries")
            if self._failures > self.retries:
                self._pending = None
                self._failures = 0
                raise DeviceTimeout(self.name, f"{','.join(p.fields)}: unanswered after {self.retries + 1} "
                                               f"attempts in successive ticks ({err})") from err
            return None
        finally:
            self._wait_left_s -= max(self._wall.now_s() - t0, 0.0)
            self._last_tx_ns = self.clock.now_ns()
        self._pending = None
        self._failures = 0
        if p.fields != fields:                # we repeated the pending STOP instead
            self._stop_acked()
            return None
        return reply

    # -- lifecycle ---------------------------------------------------------------------------------
    def _open_internal(self) -> None:
        self._connect()
        self.identity = self._exchange(("ID",))
        if not self.identity or self.identity[0] != "WHIRL-PWM":
            raise DeviceInitError(self.name, f"{self.url.text} did not identify as a WHIRL-PWM controller: "
                                             f"{self.identity}")
        self._exchange(("CFG", "HBTO", str(int(round(self.heartbeat_timeout_s * 1000)))))
        self._exchange(("STOP",))
        self._last_tx_ns = self.clock.now_ns()
        self._target = self._commanded = 0.0
        self._enabled = self._want_enabled = False

    def _close_internal(self) -> None:
        try:
            self.asynchronous = False
            self._exchange(("STOP",))
        except (DeviceIOError, DeviceTimeout, ProtocolError) as err:
            self._fail(f"STOP at close failed: {err}")
        finally:
            self._disconnect()

    # -- commands ----------------------------------------------------------------------------------
    def set_duty(self, duty_percent: float) -> None:
        """Set the duty target 0-``max_duty_percent`` [%]; a higher duty ramps, a lower one is sent at once."""
        self._require_open()
        d = float(duty_percent)
        if not (0.0 <= d <= 100.0) or d != d:
            raise ValueError(f"device '{self.name}': duty must be within 0-100 %, got {duty_percent}")
        if d > self.max_duty_percent:
            raise ValueError(f"device '{self.name}': duty {d} % above devices.{self.name}.max_duty_percent "
                             f"({self.max_duty_percent} %)")
        if self._commanded >= self._target:
            self._ramp_ns = self.clock.now_ns()
        self._target = d
        self._service()

    def enable(self, on: bool) -> None:
        """Switch the PWM output on or off. Switching on starts the ramp from 0 %."""
        self._require_open()
        self._check_fault()
        self._want_enabled = bool(on)
        if on:
            self._stop_wanted = False
            self._need_zero = True
        else:
            self._target = 0.0
        self._service()

    def heartbeat(self) -> None:
        """Reset the controller's watchdog (any request does; this one does nothing else)."""
        self._require_open()
        self._request("HB")

    def stop(self) -> bool:
        """Immediate duty 0 and output off, bypassing the slew limit (safety path).

        Returns True once the controller acknowledged it; False while it is unanswered in
        asynchronous mode (call again: the same STOP is repeated). Raises after the retries.
        """
        self._require_open()
        self._stop_wanted = True
        self._want_enabled = False
        self._need_zero = False
        self._target = 0.0
        self._service()
        return not self._stop_wanted

    def _stop_acked(self) -> None:
        self._stop_wanted = False
        self._commanded = 0.0
        self._enabled = False
        self._mismatch_since_ns = None
        self._command_sample()

    def status(self) -> PwmStatus:
        """Read back what the controller applies (duty, enabled, supply V, current A, watchdog), checked.

        Always a fresh reading: in asynchronous mode an unanswered STAT raises
        :class:`DeviceTimeout` (its retry is pending), never an old status. Raises
        :class:`ControllerFault` when the controller does not do what it was told.
        """
        self._require_open()
        st = self._read_status()
        if st is None:
            raise DeviceTimeout(self.name, "STAT unanswered (retried at the next call)")
        return st

    def _read_status(self) -> PwmStatus | None:
        """STAT, parsed and checked; None if unanswered (asynchronous mode)."""
        now = self.clock.now_ns()
        fields = self._request("STAT")
        if fields is None:
            return None
        try:
            st, flags, t_ms = parse_status(self.name, fields, now)
        except ControllerFault as err:
            self.fault = str(err)
            raise
        if self._dev_offset_ns is None:
            self._dev_offset_ns = now - t_ms * 1_000_000
        t_dev = t_ms * 1_000_000 + self._dev_offset_ns
        protection = [n for b, n in STATUS_FLAGS.items() if flags & b and b != 0x01]
        tripped_off = self._enabled and not st.enabled and (flags & 0x0F)
        if tripped_off:
            # the watchdog or a protection switched the output off: the controller is off, follow it
            self._enabled = self._want_enabled = False
            self._target = self._commanded = 0.0
            self._command_sample()
        st = PwmStatus(t_ns=t_dev, duty_percent=st.duty_percent, enabled=st.enabled, supply_V=st.supply_V,
                       current_A=st.current_A, heartbeat_ok=st.heartbeat_ok, target_percent=self._target,
                       commanded_percent=self._commanded)
        self._state = "watchdog" if flags & 0x01 else ("fault" if flags & 0x0E else "ok")
        names = [n for b, n in STATUS_FLAGS.items() if flags & b]
        if names and names != ["watchdog"]:
            self._fail("controller flags: " + ", ".join(names))
        self._status = st
        self._last_rx_ns = t_dev
        if tripped_off and protection:
            raise DeviceError(self.name, "the controller switched its output off: " + ", ".join(protection))
        self._check_follow(st, now)
        return st

    def _check_follow(self, st: PwmStatus, now: int) -> None:
        """The applied duty must follow the commanded one within the tolerance and the time."""
        expected = self._commanded if self._enabled else 0.0
        wrong = abs(st.duty_percent - expected) > self.follow_tolerance_percent or (st.enabled and not self._enabled
                                                                                     and not self._want_enabled)
        if not wrong:
            self._mismatch_since_ns = None
            return
        if self._mismatch_since_ns is None:
            self._mismatch_since_ns = now
        held = (now - self._mismatch_since_ns) / 1e9
        if held >= self.follow_time_s:
            self.fault = (f"controller applies {st.duty_percent:.2f} % (output {'on' if st.enabled else 'off'}) "
                          f"while the host commanded {expected:.2f} % (output {'on' if self._enabled else 'off'}), "
                          f"for {held:.2f} s (tolerance {self.follow_tolerance_percent:g} %, "
                          f"{self.follow_time_s:g} s): the controller is faulty")
            self._state = "faulty"
            raise ControllerFault(self.name, self.fault)

    def _check_fault(self) -> None:
        if self.fault:
            raise ControllerFault(self.name, f"{self.fault} (faulty since; only STOP is sent)")

    @property
    def commanded_percent(self) -> float:
        """Duty last acknowledged by the controller (after the slew limit) [%]."""
        return self._commanded

    @property
    def target_percent(self) -> float:
        return self._target

    @property
    def enabled(self) -> bool:
        return self._enabled

    @property
    def last_status(self) -> PwmStatus | None:
        """The newest status read back (by :meth:`poll` or :meth:`status`), or None."""
        return self._status

    # -- periodic service --------------------------------------------------------------------------
    def _command_sample(self) -> None:
        self._cmd_seq += 1
        self._out.append(Sample("pwm.command", self.clock.now_ns(),
                                (self._commanded, float(self._enabled), self._target), self._cmd_seq))

    def _send_duty(self, duty: float) -> bool:
        text = format_number(duty, 2)
        reply = self._request("DUTY", text)
        if reply is None:
            return False
        echo = reply[0] if reply else ""
        if echo != text:
            try:
                shown = float(echo)
            except ValueError:
                shown = float("nan")
            if shown == 0.0 and self._enabled:
                # the controller switched its output off (watchdog or protection): follow it
                self._enabled = False
                self._commanded = 0.0
                self._command_sample()
                return True
            self.fault = f"controller echoed duty {echo!r} for DUTY,{text}"
            self._state = "faulty"
            raise ControllerFault(self.name, self.fault)
        self._commanded = duty
        self._command_sample()
        return True

    def _service(self) -> None:
        """Bring the controller to the desired state, one acknowledged request after another;
        stops at the first unanswered request (asynchronous mode: retried at the next call)."""
        now = self.clock.now_ns()
        if self._stop_wanted:
            if self._request("STOP") is not None:
                self._stop_acked()
            return
        self._check_fault()
        if self._want_enabled and not self._enabled:
            if self._need_zero:
                if not self._send_duty(0.0):
                    return
                self._need_zero = False
            if self._request("EN", "1") is None:
                return
            self._enabled = True
            self._ramp_ns = now
            self._command_sample()
        elif not self._want_enabled and self._enabled:
            if self._request("EN", "0") is None:
                return
            self._enabled = False
            self._commanded = 0.0
            self._command_sample()
            return
        if self._enabled and self._commanded != self._target:
            if self._target < self._commanded:
                new = self._target                  # down: at once (single quadrant, the motor coasts)
            else:
                step = self.slew_percent_s * max(now - self._ramp_ns, 0) / 1e9
                if step <= 0:
                    return
                new = min(self._target, self._commanded + step)
            if self._send_duty(new):
                self._ramp_ns = now
            return
        if not self._enabled:
            self._ramp_ns = now
        if now - self._last_tx_ns >= int(self.heartbeat_period_s * 1e9):
            self._request("HB")

    def _poll(self) -> list:
        try:
            self._service()
            now = self.clock.now_ns()
            if self._pending is None and now - self._last_status_ns >= int(self.status_period_s * 1e9):
                self._last_status_ns = now
                st = self._read_status()
                if st is None:
                    out, self._out = self._out, []
                    return out
                self._seq += 1
                self._out.append(Sample("pwm.status", st.t_ns,
                                        (st.duty_percent, float(st.enabled),
                                         st.supply_V if st.supply_V is not None else float("nan"),
                                         st.current_A if st.current_A is not None else float("nan"),
                                         self._commanded), self._seq))
        except DeviceIOError:
            self._state = "error"
            raise
        out, self._out = self._out, []
        return out

    #: value names of the ``pwm.status`` samples
    STATUS_NAMES = ("duty_percent", "enabled", "supply_V", "current_A", "commanded_percent")
    #: value names of the ``pwm.command`` samples (one per command the controller acknowledged)
    COMMAND_NAMES = ("duty_percent", "enabled", "target_percent")
