"""The simulated rig's backward whirl mode: its measured damping falls with the tunnel speed as
the twin's model predicts (taps, accelerometers over the drivers, a matrix-pencil fit)."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import decimate

TAP = 0.004

from whirlrig.drivers.speed_control import RotorSpeedControl, duty_map_from_motor


def matrix_pencil(y: np.ndarray, dt: float, order: int) -> np.ndarray:
    """Continuous poles [1/s] of a sum of damped exponentials in y (Hua & Sarkar matrix pencil)."""
    n = len(y)
    L = n // 2
    Y = np.array([y[i:i + L + 1] for i in range(n - L)])
    U, s, Vh = np.linalg.svd(Y, full_matrices=False)
    V = Vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    return np.log(z.astype(complex)) / dt


def backward_mode(A: np.ndarray) -> complex:
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    return ev[np.argmin(ev.imag)]           # backward whirl: the lower frequency (Fig. 4.20)


def identify(devs, v: float, record_s: float = 14.0) -> tuple[float, float, float, float]:
    devs.tunnel.set_speed(v)
    pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock,
                           feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
    pi.start(2000.0)
    for _ in range(int(25.0 / 0.02)):       # tunnel and rotor settle
        devs.clock.sleep(0.02)
        devs.poll()
        pi.update()
    devs.twin.tap(pitch_N_m_s=TAP, yaw_N_m_s=-TAP)   # ~20 mrad, 10x the turbulence response
    acc = []
    for _ in range(int(record_s / 0.02)):
        devs.clock.sleep(0.02)
        acc += [b.values[:, 0] for b in devs.poll() if getattr(b, "channel", "") == "accel"]
        pi.update()
    y = decimate(np.concatenate(acc), 10, ftype="fir", zero_phase=True)     # 500 -> 50 Hz
    y = y[5:-5]
    dt = 0.02
    poles = matrix_pencil(y, dt, 8)
    truth = backward_mode(devs.twin.whirl.matrices(devs.twin.tunnel_speed_m_s, devs.twin.rpm)[0])
    f_true = truth.imag / (2 * math.pi)
    cand = [p for p in poles if p.imag > 0 and abs(p.imag / (2 * math.pi) - f_true) < 0.25]
    best = min(cand, key=lambda p: abs(p - truth))
    zeta = -best.real / abs(best)
    zeta_true = -truth.real / abs(truth)
    pi.stop()
    return best.imag / (2 * math.pi), zeta, f_true, zeta_true


def test_backward_whirl_damping_falls_with_tunnel_speed(sim_rig):
    devs = sim_rig(seed=31)
    rows = [identify(devs, v) for v in (6.0, 9.0, 11.0)]
    for v, (f, z, ft, zt) in zip((6.0, 9.0, 11.0), rows):
        print(f"\nV={v} m/s backward mode: measured {f:.3f} Hz, zeta {100 * z:.2f} %; model {ft:.3f} Hz, "
              f"zeta {100 * zt:.2f} %")
        assert abs(f - ft) < 0.02
        assert abs(z - zt) < 0.0025 + 0.1 * abs(zt)
    measured = [r[1] for r in rows]
    predicted = [r[3] for r in rows]
    assert predicted[0] > predicted[1] > predicted[2]
    assert measured[0] > measured[1] > measured[2]
