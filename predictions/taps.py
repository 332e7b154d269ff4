"""The response to a tap: the state a finite contact leaves, and the predicted peak the interlocks see.

A tap is an angular impulse p [N.m.s] about the pivot, delivered as a lateral force at the motor
(``ModelView.tap_vectors``) through a half-sine contact of duration tau. For the linear system
x' = A x + b u(t), the state the contact leaves at its end is, mode by mode (eigenvalues lambda_k),

    x(tau) = sum_k v_k c_k G(lambda_k),   c = V^-1 b p,
    G(lambda) = int_0^tau exp(lambda (tau - s)) u(s) ds = (pi^2 / 2 tau^2)(1 + exp(lambda tau)) / (lambda^2 + (pi/tau)^2)

with u the unit-area half-sine (G(0) = 1: an ideal impulse). G is bounded for the fast, damped modes of a
finite-element model; the whirl modes (2-5 Hz) keep over 99.5 % of a 10 ms contact, the blade flap
(220 Hz) under 5 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["contact_state", "TapResponse", "predicted_tap_peak"]


def contact_state(A: np.ndarray, dx: np.ndarray, duration_s: float) -> np.ndarray:
    """The state a half-sine contact of ``duration_s`` leaves, for an ideal-impulse state jump ``dx``."""
    if duration_s <= 0.0:
        return np.asarray(dx, float)
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, dx)
    tau, w = float(duration_s), math.pi / float(duration_s)
    G = (0.5 * w * w) * (1.0 + np.exp(lam * tau)) / (lam * lam + w * w)
    return np.real(V @ (G * c))


@dataclass(frozen=True)
class TapResponse:
    """Predicted pitch/yaw angular acceleration after a tap, band-passed as the interlock monitor does
    (``base.bus.SignalMonitor``): the largest |value| and the largest 1-s RMS over both axes [rad/s2]."""

    peak_rad_s2: float
    rms_rad_s2: float
    impulse_N_m_s: float
    v_m_s: float
    omega_rad_s: float


def predicted_tap_peak(model, v_m_s: float, omega_rad_s: float, impulse_N_m_s: float, *, axis: str = "both",
                       duration_s: float = 0.01, band_hz=(0.5, 8.0), sample_rate_hz: float = 500.0,
                       seconds: float = 4.0, window_s: float = 1.0) -> TapResponse:
    """Predicted peak response of a tap of ``impulse_N_m_s`` at airspeed ``v_m_s`` and rotor speed ``omega``.

    ``model``: a whirl model (``state_space``, ``tap_vectors``); ``axis``: pitch, yaw or both (both axes get
    the impulse, as the plans' ``axis: both``). The response is exact between samples (zero-order hold of
    the free motion, no input after the contact); it scales linearly with the impulse, so a plan can size
    its tap in force: impulse = limit / (peak per N.m.s).
    """
    from scipy.linalg import expm
    from scipy.signal import butter, sosfilt

    ss = model.state_space(float(v_m_s), float(omega_rad_s))
    n = ss.n_dof
    A = np.asarray(ss.A, float)
    M = np.asarray(ss.system.M, float)
    b = np.asarray(model.tap_vectors(), float)
    p = {"pitch": (1.0, 0.0), "yaw": (0.0, 1.0), "both": (1.0, 1.0)}[axis]
    dx = np.zeros(2 * n)
    dx[:n] = np.linalg.solve(M, b @ (np.array(p) * float(impulse_N_m_s)))
    x = contact_state(A, dx, duration_s)
    dt = 1.0 / float(sample_rate_hz)
    Phi = expm(A * dt)
    O = model.output_matrix()[:2] @ A[:n]                     # theta'', psi'' from the state
    steps = int(round(seconds / dt))
    acc = np.empty((steps, 2))
    for k in range(steps):
        acc[k] = O @ x
        x = Phi @ x
    sos = butter(2, [band_hz[0], min(band_hz[1], 0.45 * sample_rate_hz)], btype="bandpass", fs=sample_rate_hz,
                 output="sos")
    y = sosfilt(sos, acc, axis=0)
    m = max(int(round(window_s / dt)), 1)
    rms = max(float(np.sqrt(np.mean(y[i:i + m] ** 2, axis=0)).max()) for i in range(0, max(steps - m, 1), m // 4 or 1))
    return TapResponse(float(np.abs(y).max()), rms, float(impulse_N_m_s), float(v_m_s), float(omega_rad_s))
