"""Wind-tunnel physics of the twin: first-order speed response, turbulence, pitot readout.

1. Mean speed: tau V' = V_target - V (a fan and a closed circuit answer like a first-order
   lag; tau is a rig-file setting, ``sim.tunnel.time_constant_s``). The tunnel only runs
   between its minimum and maximum speeds (Table 5.1: 2-40 m/s open loop); 0 stops it.
2. Turbulence: three Ornstein-Uhlenbeck components (u' along the flow, v' lateral,
   w' vertical) with standard deviation I V (I = 0.15 %, Table 5.1) and time scale
   T (``turbulence_time_scale_s``), discretised exactly:
   g_{k+1} = a g_k + sqrt(1 - a^2) sigma n_k, a = exp(-dt / T).
3. Gust angles: a vertical or lateral gust tilts the inflow by w'/V or v'/V, which
   loads the propeller like a pitch or yaw angle of the same size; the twin turns
   these angles into moments with the model's aerodynamic stiffness
   (``whirl.WhirlDynamics.gust_matrix``).
4. Pitot: dp = C rho (V + u')^2 / 2 plus white sensor noise (``dp_noise_Pa``).

Fault injection: ``held_m_s`` (set through :class:`whirlrig.drivers.sim.faults.SimFaults`)
holds the mean speed's target there whatever the setpoint (a tunnel that does not come down).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

__all__ = ["TunnelPhysics"]


class TunnelPhysics:
    def __init__(self, rng: np.random.Generator, *, time_constant_s: float = 4.0, turbulence_intensity: float = 0.0015,
                 turbulence_time_scale_s: float = 0.05, min_speed_m_s: float = 2.0, max_speed_m_s: float = 40.0,
                 density_kg_m3: float = 1.225, pitot_coefficient: float = 1.0, dp_noise_Pa: float = 0.05):
        self.rng = rng
        self.tau = float(time_constant_s)
        self.intensity = float(turbulence_intensity)
        self.T = float(turbulence_time_scale_s)
        self.min_speed = float(min_speed_m_s)
        self.max_speed = float(max_speed_m_s)
        self.rho = float(density_kg_m3)
        self.C = float(pitot_coefficient)
        self.dp_noise = float(dp_noise_Pa)
        self.setpoint = 0.0
        self.held_m_s: float | None = None     # fault injection: the tunnel ignores its setpoint
        self.v_mean = 0.0
        self.gust = np.zeros(3)          # u', v', w' normalised (unit variance)
        self._buf = np.zeros((0, 3))
        self._k = 0

    def _noise(self, n: int) -> np.ndarray:
        """The next n rows of unit normal noise; the stream does not depend on the block sizes."""
        out = np.empty((n, 3))
        got = 0
        while got < n:
            if self._k >= self._buf.shape[0]:
                self._buf = self.rng.standard_normal((4096, 3))
                self._k = 0
            m = min(n - got, self._buf.shape[0] - self._k)
            out[got:got + m] = self._buf[self._k:self._k + m]
            self._k += m
            got += m
        return out

    def run_block(self, n: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance n steps of dt (steps 1-3); returns the mean speed (n,), the speed at the
        pitot V + u' (n,) [m/s] and the gust angles (w'/V, v'/V) (n, 2) [rad]."""
        target = min(self.setpoint, self.max_speed) if self.setpoint > 0 else 0.0
        if self.held_m_s is not None:
            target = float(self.held_m_s)
        keep = math.exp(-dt / self.tau) ** np.arange(1, n + 1)
        v = target + (self.v_mean - target) * keep
        self.v_mean = float(v[-1])
        a = math.exp(-dt / self.T)
        b = math.sqrt(1.0 - a * a)
        g, _ = lfilter([b], [1.0, -a], self._noise(n), axis=0, zi=(a * self.gust)[None, :])
        self.gust = g[-1].copy()
        speed = v * (1.0 + self.intensity * g[:, 0])
        return v, speed, self.intensity * g[:, [2, 1]]

    @property
    def speed(self) -> float:
        """Instantaneous speed at the pitot, V + u' [m/s]."""
        return self.v_mean * (1.0 + self.intensity * float(self.gust[0]))

    def measured_dp(self) -> float:
        v = self.speed
        return 0.5 * self.C * self.rho * v * abs(v) + self.dp_noise * float(self.rng.standard_normal())
