"""Behaviour of the controllers' firmware, shared by the in-process ``sim://`` backends and the
wire-level emulators (``drivers/sim/wire.py``), so both levels validate requests exactly alike.

A firmware object takes the fields of one request and the device time, and
returns the reply fields (``("ACK", cmd, ...)`` or ``("NAK", code[, detail])``).
It never sees bytes; framing, CRC and sequence numbers are the wire's business.
The contract is written in docs/protocols.md ("Firmware side").

Fault-injection points (set through :class:`whirlrig.drivers.sim.faults.SimFaults`):
``PwmFirmware.stuck_output_percent`` (a shorted output stage), ``duty_scale`` /
``duty_offset_percent`` / ``echo_applied`` (a setpoint bug), ``deaf_until_ns``
(the controller hears nothing: a heartbeat stall), ``nak_state_left`` (a NAK,STATE
storm, STOP included: a firmware bug the watchdog must cover).
"""

from __future__ import annotations

import math

__all__ = ["PwmFirmware", "TunnelFirmware"]


def _num(text: str) -> float | None:
    try:
        x = float(text)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


class PwmFirmware:
    """The PWM controller: duty register, output enable, heartbeat watchdog, current limit.

    Parameters
    ----------
    supply_V : supply voltage (Table 5.4: 12-48 V systems)
    current_limit_A : output switched off above this motor current (Table 5.4: 30 A max)
    undervoltage_V : output refused below this supply
    """

    NAME = "WHIRL-PWM"
    VERSION = "1.0"
    HBTO_RANGE_MS = (50, 10000)

    def __init__(self, supply_V: float = 24.0, current_limit_A: float = 30.0, undervoltage_V: float = 10.0):
        self.supply_nominal_V = float(supply_V)
        self.current_limit_A = float(current_limit_A)
        self.undervoltage_V = float(undervoltage_V)
        self.duty = 0.0                 # duty register [%]
        self.enabled = False
        self.watchdog_ns = 1_000_000_000
        self.watchdog_latched = False
        self.overcurrent = False
        self.last_rx_ns: int | None = None
        self.motor_current_A = 0.0      # set by the motor model
        self.requests = 0
        # fault injection (drivers/sim/faults.py)
        self.stuck_output_percent: float | None = None
        self.duty_scale = 1.0
        self.duty_offset_percent = 0.0
        self.echo_applied = True
        self.deaf_until_ns = -1
        self.nak_state_left = 0

    # -- physics interface -------------------------------------------------------------------------
    @property
    def supply_V(self) -> float:
        """Supply voltage with a small source resistance (0.05 ohm) sag."""
        return self.supply_nominal_V - 0.05 * self.applied_duty / 100.0 * self.motor_current_A

    @property
    def applied_duty(self) -> float:
        """Duty at the output stage [%] (what the controller measures and reports in STAT)."""
        if self.stuck_output_percent is not None:
            return float(self.stuck_output_percent)
        return self.duty if self.enabled else 0.0

    def hears(self, now_ns: int) -> bool:
        """False while a link fault keeps every frame from the controller."""
        return now_ns >= self.deaf_until_ns

    def output_voltage(self) -> float:
        """Mean voltage applied to the motor [V] (duty x supply, Section 5.4.3)."""
        return self.applied_duty / 100.0 * self.supply_nominal_V

    def tick(self, now_ns: int) -> None:
        """Watchdog and protections, called by the twin every physics step."""
        if self.enabled and self.last_rx_ns is not None and now_ns - self.last_rx_ns > self.watchdog_ns:
            self.enabled = False
            self.duty = 0.0
            self.watchdog_latched = True
        if self.enabled and self.motor_current_A > self.current_limit_A:
            self.enabled = False
            self.duty = 0.0
            self.overcurrent = True

    def flags(self) -> int:
        f = 0
        if self.watchdog_latched:
            f |= 0x01
        if self.overcurrent:
            f |= 0x02
        if self.supply_V < self.undervoltage_V:
            f |= 0x04
        return f

    # -- requests ------------------------------------------------------------------------------------
    def handle(self, fields: tuple, now_ns: int) -> tuple | None:
        """The reply to one request, or None if the controller never heard it (injected link fault)."""
        if not self.hears(now_ns):
            return None
        self.requests += 1
        self.last_rx_ns = now_ns              # any valid frame feeds the watchdog
        if not fields:
            return ("NAK", "SYNTAX")
        if self.nak_state_left > 0:
            self.nak_state_left -= 1
            return ("NAK", "STATE", "injected fault")
        cmd, args = fields[0], fields[1:]
        if cmd == "ID":
            return ("ACK", "ID", self.NAME, self.VERSION) if not args else ("NAK", "SYNTAX")
        if cmd == "HB":
            return ("ACK", "HB") if not args else ("NAK", "SYNTAX")
        if cmd == "CFG":
            if len(args) != 2 or args[0] != "HBTO" or not args[1].isdigit():
                return ("NAK", "SYNTAX")
            ms = int(args[1])
            lo, hi = self.HBTO_RANGE_MS
            if not lo <= ms <= hi:
                return ("NAK", "RANGE", f"HBTO {lo}-{hi} ms")
            self.watchdog_ns = ms * 1_000_000
            return ("ACK", "CFG")
        if cmd == "DUTY":
            if len(args) != 1:
                return ("NAK", "SYNTAX")
            d = _num(args[0])
            if d is None:
                return ("NAK", "SYNTAX")
            if not 0.0 <= d <= 100.0:
                return ("NAK", "RANGE", "duty 0-100")
            self.duty = round(min(max(d * self.duty_scale + self.duty_offset_percent, 0.0), 100.0), 2)
            echo = self.applied_duty if self.echo_applied else (round(d, 2) if self.enabled else 0.0)
            return ("ACK", "DUTY", f"{echo:.2f}")
        if cmd == "EN":
            if len(args) != 1 or args[0] not in ("0", "1"):
                return ("NAK", "SYNTAX")
            if args[0] == "1":
                if self.supply_V < self.undervoltage_V:
                    return ("NAK", "STATE", "undervoltage")
                self.watchdog_latched = False
                self.overcurrent = False
                self.enabled = True
            else:
                self.enabled = False
                self.duty = 0.0
            return ("ACK", "EN")
        if cmd == "STOP":
            self.enabled = False
            self.duty = 0.0
            return ("ACK", "STOP")
        if cmd == "STAT":
            if args:
                return ("NAK", "SYNTAX")
            return ("ACK", "STAT", f"{self.applied_duty:.2f}", "1" if self.enabled else "0", f"{self.supply_V:.2f}",
                    f"{self.motor_current_A:.2f}", f"{self.flags():02X}", str((now_ns // 1_000_000) % (1 << 32)))
        return ("NAK", "UNK")


class TunnelFirmware:
    """The tunnel controller adaptor: setpoint (validated), pitot readout.

    ``tunnel`` is the tunnel physics (:class:`~whirlrig.drivers.sim.tunnel.TunnelPhysics`),
    ``dp_source()`` the latest pitot reading [Pa] (the twin's sampled value).
    """

    NAME = "WHIRL-TUNNEL"
    VERSION = "1.0"

    def __init__(self, tunnel, dp_source=None):
        self.tunnel = tunnel
        self.dp_source = dp_source or tunnel.measured_dp

    def handle(self, fields: tuple, now_ns: int) -> tuple:
        if not fields:
            return ("NAK", "SYNTAX")
        cmd, args = fields[0], fields[1:]
        if cmd == "ID":
            return ("ACK", "ID", self.NAME, self.VERSION)
        if cmd == "SET":
            if len(args) != 1:
                return ("NAK", "SYNTAX")
            v = _num(args[0])
            if v is None:
                return ("NAK", "SYNTAX")
            t = self.tunnel
            if v != 0.0 and not (t.min_speed <= v <= t.max_speed):
                return ("NAK", "RANGE", f"0 or {t.min_speed}-{t.max_speed} m/s")
            t.setpoint = v
            return ("ACK", "SET")
        if cmd == "GET":
            if args:
                return ("NAK", "SYNTAX")
            t = self.tunnel
            return ("ACK", "GET", str((now_ns // 1_000_000) % (1 << 32)), f"{self.dp_source():.3f}", f"{t.setpoint:.3f}",
                    "01" if t.setpoint > 0 else "00")
        return ("NAK", "UNK")
