"""The wind tunnel: speed setpoint and pitot-measured speed (thesis Section 5.1, Table 5.1).

Measured speed (one labelled step per physical relation):

1. air density from the ambient state, ideal gas: rho = p / (R_air T),
   R_air = 287.05 J/(kg K);
2. pitot-static tube: dp = C rho V^2 / 2 with the probe coefficient C (1 for an
   ideal probe), so V = sqrt(2 dp / (C rho)); a negative dp (sensor offset at
   rest) reads as 0.

A backend implements :meth:`TunnelDriver._send_setpoint` and
:meth:`TunnelDriver._read_dp`. ``set_speed`` validates like the tunnel: 0 stops it,
otherwise ``min_speed_m_s <= v <= max_speed_m_s`` (Table 5.1: 2-40 m/s in open loop).
``reading().settled`` is True when the mean measured speed over the last
``settle_hold_s`` is within ``settle_tolerance_m_s`` of the setpoint.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Mapping

from ..base.clock import Clock
from ..base.errors import DeviceTimeout, ProtocolError
from ..base.samples import Sample
from .api import TunnelReading
from .base import DriverBase, cfg_get

__all__ = ["R_AIR_J_KG_K", "DP_RANGE_PA", "air_density", "pitot_speed", "pitot_dp", "TunnelDriver"]

R_AIR_J_KG_K = 287.05
#: A pitot reading outside this range [Pa] is a broken measurement: 5 kPa is a 90 m/s stream,
#: twice the tunnel's 40 m/s maximum (Table 5.1) squared; -50 Pa is far beyond a sensor offset.
DP_RANGE_PA = (-50.0, 5000.0)


def air_density(pressure_Pa: float, temperature_K: float) -> float:
    """Dry-air density [kg/m3] from the ambient pressure [Pa] and temperature [K] (ideal gas)."""
    if not pressure_Pa > 0 or not temperature_K > 0:
        raise ValueError(f"ambient pressure and temperature must be positive, got {pressure_Pa} Pa, {temperature_K} K")
    return pressure_Pa / (R_AIR_J_KG_K * temperature_K)


def pitot_speed(dp_Pa: float, density_kg_m3: float, coefficient: float = 1.0) -> float:
    """Speed [m/s] from the pitot differential pressure [Pa]: V = sqrt(2 dp / (C rho))."""
    if dp_Pa <= 0.0:
        return 0.0
    return math.sqrt(2.0 * dp_Pa / (coefficient * density_kg_m3))


def pitot_dp(v_m_s: float, density_kg_m3: float, coefficient: float = 1.0) -> float:
    """Inverse of :func:`pitot_speed`: dp = C rho V^2 / 2 [Pa]."""
    return 0.5 * coefficient * density_kg_m3 * v_m_s * abs(v_m_s)


class TunnelDriver(DriverBase):
    """The tunnel (:class:`~whirlrig.drivers.api.Tunnel`).

    Configuration (``rig.devices.tunnel``): ``pitot_coefficient``, ``ambient_pressure_Pa``,
    ``ambient_temperature_K``, ``min_speed_m_s``, ``max_speed_m_s``, ``settle_tolerance_m_s``,
    ``settle_hold_s``, ``settle_timeout_s``, ``sample_period_s``, ``timeout_s``.
    """

    kind = "tunnel"
    NAMES = ("speed_m_s", "setpoint_m_s", "dp_Pa", "density_kg_m3")

    def __init__(self, name: str, url, cfg: Mapping | None, clock: Clock, twin: Any = None):
        super().__init__(name, url, cfg, clock, twin)
        self.pitot_coefficient = float(cfg_get(cfg, "pitot_coefficient", 1.0))
        self.density_kg_m3 = air_density(float(cfg_get(cfg, "ambient_pressure_Pa", 101325.0)),
                                         float(cfg_get(cfg, "ambient_temperature_K", 288.15)))
        self.min_speed = float(cfg_get(cfg, "min_speed_m_s", 2.0))
        self.max_speed = float(cfg_get(cfg, "max_speed_m_s", 40.0))
        self.settle_tolerance = float(cfg_get(cfg, "settle_tolerance_m_s", 0.1))
        self.settle_hold_s = float(cfg_get(cfg, "settle_hold_s", 3.0))
        self.settle_timeout_s = float(cfg_get(cfg, "settle_timeout_s", 180.0))
        self.sample_period_s = float(cfg_get(cfg, "sample_period_s", 0.1))
        self.timeout_s = float(cfg_get(cfg, "timeout_s", 0.2))
        self._setpoint = 0.0
        self._window: deque = deque()
        self._reading = TunnelReading(t_ns=-1, speed_m_s=float("nan"), setpoint_m_s=0.0)
        self._seq = 0
        # asynchronous retries (set by the runner; serial backend): one GET attempt per poll
        self.asynchronous = False
        self.request_budget_s = 0.015

    # -- backend hooks ---------------------------------------------------------------------------
    def _send_setpoint(self, v_m_s: float) -> None:
        raise NotImplementedError

    def _read_dp(self) -> list[tuple[int, float]]:
        """New pitot readings since the last call: (device time on the host time base [ns], dp [Pa])."""
        raise NotImplementedError

    # -- commands ----------------------------------------------------------------------------------
    def minimum_speed_m_s(self) -> float:
        return self.min_speed

    def set_speed(self, v_m_s: float) -> None:
        """New setpoint [m/s]: 0 stops the tunnel, else within [min_speed_m_s, max_speed_m_s]."""
        self._require_open()
        v = float(v_m_s)
        if v != v or (v != 0.0 and not (self.min_speed <= v <= self.max_speed)):
            raise ValueError(f"device '{self.name}': speed {v_m_s} m/s outside the tunnel's range "
                             f"(0 to stop, or {self.min_speed}-{self.max_speed} m/s)")
        self._send_setpoint(v)
        self._setpoint = v
        self._window.clear()

    def speed_from_dp(self, dp_Pa: float) -> float:
        return pitot_speed(dp_Pa, self.density_kg_m3, self.pitot_coefficient)

    def _poll(self) -> list:
        out = []
        for t_ns, dp in self._read_dp():
            if not (math.isfinite(dp) and DP_RANGE_PA[0] <= dp <= DP_RANGE_PA[1]):
                self._count("frames_bad")
                raise ProtocolError(self.name, f"pitot reading {dp!r} Pa not believable (expected "
                                               f"{DP_RANGE_PA[0]:g} to {DP_RANGE_PA[1]:g} Pa)")
            v = self.speed_from_dp(dp)
            self._window.append((t_ns, v))
            self._seq += 1
            out.append(Sample("tunnel", t_ns, (v, self._setpoint, dp, self.density_kg_m3), self._seq))
            self._last_rx_ns = t_ns
            self._count("frames_ok")
        if out:
            t_last = out[-1].t_ns
            horizon = t_last - int(self.settle_hold_s * 1e9)
            while self._window and self._window[0][0] < horizon:
                self._window.popleft()
            s = out[-1].values
            self._reading = TunnelReading(t_ns=t_last, speed_m_s=s[0], setpoint_m_s=self._setpoint, dp_Pa=s[2],
                                          density_kg_m3=self.density_kg_m3, settled=self._settled())
        return out

    def _settled(self) -> bool:
        w = self._window
        if len(w) < 2 or (w[-1][0] - w[0][0]) < 0.9 * self.settle_hold_s * 1e9:
            return False
        mean = sum(v for _, v in w) / len(w)
        return abs(mean - self._setpoint) <= self.settle_tolerance

    def reading(self) -> TunnelReading:
        """The latest measured speed (call after :meth:`poll`)."""
        self._require_open()
        return self._reading

    def wait_settled(self, tolerance_m_s: float | None = None, hold_s: float | None = None,
                     timeout_s: float | None = None, step_s: float | None = None) -> TunnelReading:
        """Block on the clock until the speed settled at the setpoint (simulated time moves on a SimClock).

        Raises :class:`DeviceTimeout` after ``timeout_s`` (default ``settle_timeout_s``).
        """
        self._require_open()
        tol0, hold0 = self.settle_tolerance, self.settle_hold_s
        if tolerance_m_s is not None:
            self.settle_tolerance = float(tolerance_m_s)
        if hold_s is not None:
            self.settle_hold_s = float(hold_s)
        try:
            limit = self.settle_timeout_s if timeout_s is None else float(timeout_s)
            step = self.sample_period_s if step_s is None else float(step_s)
            t_end = self.clock.now_ns() + int(limit * 1e9)
            while True:
                self.poll()
                if self._reading.settled:
                    return self._reading
                if self.clock.now_ns() >= t_end:
                    raise DeviceTimeout(self.name, f"speed did not settle at {self._setpoint} m/s within "
                                                   f"+-{self.settle_tolerance} m/s in {limit} s "
                                                   f"(last {self._reading.speed_m_s:.3f} m/s)")
                self.clock.sleep(step)
        finally:
            self.settle_tolerance, self.settle_hold_s = tol0, hold0
