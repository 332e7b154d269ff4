"""Closed-loop rotor-speed control above the drivers: PI on the tachometer reading.

The loop only sees the capability Protocols (``SpeedController``, ``Tachometer``),
so it runs the same on the twin, on the wire emulators and on hardware. Call
:meth:`RotorSpeedControl.update` once per tick, after polling the devices.

Control law (one labelled step each):

1. error e = rpm_target - rpm [rpm];
2. feed-forward u_ff = map(rpm_target) [%] (optional: :class:`DutyMap`, e.g. from the
   motor constants, :func:`duty_map_from_motor`);
3. u = u_ff + k_p e + I, clipped to [duty_min, duty_max];
4. anti-windup by back-calculation against the duty the driver really commanded
   (its slew-rate limit and the clip are both saturations):
   I' = k_i e + (u_applied - u_unclipped) / T_t, with T_t = ``tracking_time_s``.

States: ``idle`` -> ``starting`` (open loop at u_ff, or ``startup_duty_percent``, until
the tachometer reads ``ok``) -> ``running`` (closed loop). ``tach_lost``: the
tachometer went ``lost`` while running, or never came up within
``startup_timeout_s``; a ``starting`` state (the revolution window refilling after
a gap) longer than ``refill_grace_s`` counts as a loss. The loop does **not** hold the last duty (a blind motor
may race or stall): it ramps the duty down at ``loss_ramp_percent_s`` to 0,
disables the output and stays in ``tach_lost`` until :meth:`start` is called
again; ``status().state`` reports it so the procedure's interlock trips.

Each :meth:`RotorSpeedControl.update` also makes one ``speed_loop`` sample
(:attr:`RotorSpeedControl.NAMES`), handed out by :meth:`RotorSpeedControl.samples`:
the loop's own record of its target, reading, error and integral, next to the
controller's ``pwm.command`` samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..base.clock import Clock
from ..base.samples import Sample

__all__ = ["RotorSpeedControl", "SpeedControlStatus", "DutyMap", "duty_map_from_motor"]


@dataclass(frozen=True)
class SpeedControlStatus:
    t_ns: int
    state: str                  # idle | starting | running | tach_lost
    target_rpm: float
    rpm: float | None
    duty_percent: float         # duty commanded by the driver (after its slew limit)
    error_rpm: float | None
    integral_percent: float


class DutyMap:
    """Steady duty [%] against rpm, interpolated (a feed-forward map)."""

    def __init__(self, rpm: Sequence[float], duty_percent: Sequence[float]):
        r = np.asarray(rpm, float)
        d = np.asarray(duty_percent, float)
        if r.ndim != 1 or r.shape != d.shape or r.size < 2 or np.any(np.diff(r) <= 0):
            raise ValueError("DutyMap needs increasing rpm points and as many duty values (at least 2)")
        self.rpm, self.duty = r, d

    def __call__(self, rpm: float) -> float:
        return float(np.interp(rpm, self.rpm, self.duty))


def duty_map_from_motor(constants, supply_V: float, v_m_s: float = 0.0, rpm_max: float = 4000.0,
                        torque_scale: float = 1.0) -> DutyMap:
    """Feed-forward map from the motor constants and Table D.2 at airspeed ``v_m_s``."""
    from .sim.motor import steady_duty_percent

    r = np.linspace(0.0, rpm_max, 41)
    return DutyMap(r, [steady_duty_percent(x, v_m_s, supply_V, constants, torque_scale) for x in r])


class RotorSpeedControl:
    """PI rotor-speed loop with anti-windup (module docstring).

    Parameters
    ----------
    pwm, tach : the devices (capability Protocols)
    clock : the run's clock
    kp_percent_per_rpm, ki_percent_per_rpm_s : PI gains
    duty_min_percent, duty_max_percent : duty limits (default max: the driver's max duty)
    feedforward : callable rpm -> duty [%], or None
    tracking_time_s : anti-windup tracking time T_t
    startup_duty_percent : open-loop duty until the tachometer reads (without feed-forward)
    startup_timeout_s : tachometer must read ``ok`` within this time after start
    loss_ramp_percent_s : duty ramp-down rate after a tachometer loss
    refill_grace_s : while running, a tachometer ``starting`` (window refilling after a gap)
        holds the duty this long before it counts as a loss
    """

    def __init__(self, pwm, tach, clock: Clock, *, kp_percent_per_rpm: float = 0.04, ki_percent_per_rpm_s: float = 0.15,
                 duty_min_percent: float = 0.0, duty_max_percent: float | None = None,
                 feedforward: Callable[[float], float] | None = None, tracking_time_s: float = 0.5,
                 startup_duty_percent: float = 15.0, startup_timeout_s: float = 8.0, loss_ramp_percent_s: float = 20.0,
                 refill_grace_s: float = 0.3):
        self.pwm, self.tach, self.clock = pwm, tach, clock
        self.kp = float(kp_percent_per_rpm)
        self.ki = float(ki_percent_per_rpm_s)
        self.duty_min = float(duty_min_percent)
        self.duty_max = float(duty_max_percent if duty_max_percent is not None
                              else getattr(pwm, "max_duty_percent", 100.0))
        if not 0.0 <= self.duty_min < self.duty_max <= 100.0:
            raise ValueError(f"need 0 <= duty_min < duty_max <= 100, got {self.duty_min}, {self.duty_max}")
        self.ff = feedforward
        self.tt = float(tracking_time_s)
        self.startup_duty = float(startup_duty_percent)
        self.startup_timeout_s = float(startup_timeout_s)
        self.loss_ramp = float(loss_ramp_percent_s)
        self.refill_grace_s = float(refill_grace_s)
        self._t_ok = 0
        self.state = "idle"
        self.target = 0.0
        self.integral = 0.0
        self._t_last: int | None = None
        self._t_start = 0
        self._status = SpeedControlStatus(clock.now_ns(), "idle", 0.0, None, 0.0, None, 0.0)
        self._samples: list[Sample] = []
        self._seq = 0

    #: value names of the ``speed_loop`` samples
    NAMES = ("target_rpm", "rpm", "error_rpm", "integral_percent", "duty_percent")

    def samples(self) -> list[Sample]:
        """The ``speed_loop`` samples made since the last call (one per :meth:`update`)."""
        out, self._samples = self._samples, []
        return out

    def _commanded(self) -> float:
        c = getattr(self.pwm, "commanded_percent", None)
        return float(c) if c is not None else float(self.pwm.status().duty_percent)

    def start(self, target_rpm: float) -> None:
        """Enable the output and spin up to ``target_rpm``."""
        if not target_rpm > 0:
            raise ValueError(f"target rpm must be positive, got {target_rpm}")
        self.target = float(target_rpm)
        self.integral = 0.0
        self.pwm.enable(True)
        self.state = "starting"
        self._t_start = self.clock.now_ns()
        self._t_last = self._t_start

    def set_target(self, target_rpm: float) -> None:
        if not target_rpm > 0:
            raise ValueError(f"target rpm must be positive, got {target_rpm}")
        self.target = float(target_rpm)

    def stop(self) -> None:
        """Immediate stop through the driver's safe path."""
        self.pwm.stop()
        self.state = "idle"
        self.integral = 0.0

    def status(self) -> SpeedControlStatus:
        return self._status

    def update(self) -> SpeedControlStatus:
        now = self.clock.now_ns()
        dt = 0.0 if self._t_last is None else max(now - self._t_last, 0) / 1e9
        self._t_last = now
        rd = self.tach.reading()
        rpm = rd.rpm if rd.state == "ok" else None
        u_ff = self.ff(self.target) if self.ff is not None else None
        err = None if rpm is None else self.target - rpm
        if self.state == "starting":
            if rpm is not None:
                # bumpless transfer: the integral takes over the duty applied now
                self.state = "running"
                self._t_ok = now
                applied = self._commanded()
                self.integral = applied - (u_ff or 0.0) - self.kp * err
            elif (now - self._t_start) / 1e9 > self.startup_timeout_s:
                self.state = "tach_lost"
            else:
                self.pwm.set_duty(min(u_ff if u_ff is not None else self.startup_duty, self.duty_max))
        if self.state == "running":
            if rpm is None:
                # "starting" = pulses arrive but the revolution window refills (a gap, a resync):
                # hold the duty for a short grace; "lost" (or a long refill) trips at once
                if rd.state != "starting" or (now - self._t_ok) / 1e9 > self.refill_grace_s:
                    self.state = "tach_lost"
            else:
                self._t_ok = now
                u = (u_ff or 0.0) + self.kp * err + self.integral
                u_sat = min(max(u, self.duty_min), self.duty_max)
                self.pwm.set_duty(u_sat)
                applied = self._commanded()
                self.integral += dt * (self.ki * err + (applied - u) / self.tt)
        if self.state == "tach_lost":
            duty = self._commanded()
            if duty > 0.0:
                self.pwm.set_duty(max(duty - self.loss_ramp * max(dt, 0.0), 0.0))
            elif getattr(self.pwm, "enabled", True):
                self.pwm.enable(False)
        self._status = SpeedControlStatus(now, self.state, self.target, rpm, self._commanded(), err, self.integral)
        self._seq += 1
        nan = float("nan")
        self._samples.append(Sample("speed_loop", now, (self.target, nan if rpm is None else float(rpm),
                                                        nan if err is None else float(err), self.integral,
                                                        self._status.duty_percent), self._seq))
        return self._status
