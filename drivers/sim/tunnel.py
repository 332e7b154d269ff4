"""Wind-tunnel physics of the twin: first-order speed response, turbulence, pitot readout.

1. Mean speed: tau V' = V_target - V (a fan and a closed circuit answer like a first-order
   lag; tau is a rig-file setting, ``sim.tunnel.time_constant_s``). The tunnel only runs
   between its minimum and maximum speeds (Table 5.1: 2-40 m/s open loop); 0 stops it.
2. Turbulence: three Ornstein-Uhlenbeck components (u' along the flow, v' lateral,
   w' vertical) with standard deviation I V (I = 0.15 %, Table 5.1) and time scale
   T (``turbulence_time_scale_s``), discretised exactly:
   g_{k+1} = a g_k + sqrt(1 - a^2) sigma n_k, a = exp(-dt / T).
3. Gust moments on the pylon: a lateral or vertical gust tilts the inflow by v'/V,
   which loads the propeller like a pitch or yaw angle of the same size; the twin
   uses M = c_g q pi R^2 R (w'/V, v'/V), q = rho V^2 / 2, with an order-one coefficient
   c_g (``gust_moment_coefficient``). This is an excitation model, not a prediction.
4. Pitot: dp = C rho (V + u')^2 / 2 plus white sensor noise (``dp_noise_Pa``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TunnelPhysics"]


class TunnelPhysics:
    def __init__(self, rng: np.random.Generator, *, time_constant_s: float = 4.0, turbulence_intensity: float = 0.0015,
                 turbulence_time_scale_s: float = 0.05, min_speed_m_s: float = 2.0, max_speed_m_s: float = 40.0,
                 density_kg_m3: float = 1.225, pitot_coefficient: float = 1.0, dp_noise_Pa: float = 0.05,
                 gust_moment_coefficient: float = 0.5, rotor_radius_m: float = 0.2):
        self.rng = rng
        self.tau = float(time_constant_s)
        self.intensity = float(turbulence_intensity)
        self.T = float(turbulence_time_scale_s)
        self.min_speed = float(min_speed_m_s)
        self.max_speed = float(max_speed_m_s)
        self.rho = float(density_kg_m3)
        self.C = float(pitot_coefficient)
        self.dp_noise = float(dp_noise_Pa)
        self.c_g = float(gust_moment_coefficient)
        self.R = float(rotor_radius_m)
        self.setpoint = 0.0
        self.v_mean = 0.0
        self.gust = [0.0, 0.0, 0.0]      # u', v', w' normalised (unit variance)
        self._buf: list = []
        self._k = 0
        self._dt = None

    def _coefficients(self, dt: float) -> None:
        self._dt = dt
        self._lag = 1.0 - math.exp(-dt / self.tau)
        self._a = math.exp(-dt / self.T)
        self._b = math.sqrt(1.0 - self._a * self._a)

    def step(self, dt: float) -> None:
        if dt != self._dt:
            self._coefficients(dt)
        target = (self.setpoint if self.setpoint < self.max_speed else self.max_speed) if self.setpoint > 0 else 0.0
        self.v_mean += (target - self.v_mean) * self._lag
        k = self._k
        if k + 3 > len(self._buf):
            self._buf = self.rng.standard_normal(3 * 4096).tolist()
            k = 0
        a, b, g, n = self._a, self._b, self.gust, self._buf
        g[0] = a * g[0] + b * n[k]
        g[1] = a * g[1] + b * n[k + 1]
        g[2] = a * g[2] + b * n[k + 2]
        self._k = k + 3

    @property
    def speed(self) -> float:
        """Instantaneous speed at the pitot, V + u' [m/s]."""
        return self.v_mean * (1.0 + self.intensity * self.gust[0])

    def gust_moments(self) -> tuple[float, float]:
        """Generalised moments on pitch and yaw from the vertical and lateral gusts [N.m] (step 3)."""
        v = self.v_mean
        m = self.c_g * 0.5 * self.rho * v * v * math.pi * self.R**3 * self.intensity
        return m * self.gust[2], m * self.gust[1]

    def measured_dp(self) -> float:
        v = self.speed
        return 0.5 * self.C * self.rho * v * abs(v) + self.dp_noise * float(self.rng.standard_normal())
