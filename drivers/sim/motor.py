"""Brushed DC motor driving the propeller (thesis Sections 5.3, 5.4.3; Table D.2 as the load).

Steps (one per physical relation):

1. PWM: mean motor voltage U = duty x U_supply (15 kHz switching, Table 5.4, is far
   above the electrical and mechanical time constants, so the mean is enough).
2. Armature: the inductance's time constant (~1 ms) is short against the
   mechanical one (~0.2 s) and is neglected: i = (U - k_e omega) / R. The
   controller is single-quadrant (a free-wheeling diode, no regenerative
   braking), so i >= 0.
3. Propeller torque (Table D.2 at 2000 rpm, APC data): the torque coefficient is
   a function of the advance ratio J = V / (n D), so at speed n the torque at
   airspeed V is Q_2000(V 2000 / n) (n / 2000)^2. Beyond the table (J above zero
   thrust) the last segment is extrapolated down to windmilling, limited to
   1.3 x the table's last speed.
4. Shaft: (J_rotor + J1) omega' = k_t i - Q - b omega - Q_friction, with k_t = k_e
   (SI units), integrated semi-implicitly (linearised backward Euler), stable for
   the 2 ms physics step.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TABLE_D2_2000RPM", "MotorConstants", "propeller_torque_Nm", "DcMotor", "steady_duty_percent"]

#: Table D.2 (APC data, 2000 rpm): airspeed [m/s], torque [N.m]
TABLE_D2_2000RPM = np.array([
    [0.00, 0.193], [0.92, 0.200], [1.84, 0.207], [2.76, 0.214], [3.68, 0.219], [4.60, 0.221],
    [5.53, 0.219], [6.45, 0.214], [6.91, 0.209], [7.37, 0.203], [7.83, 0.197], [8.29, 0.189],
    [8.75, 0.180], [9.21, 0.170], [9.67, 0.160], [10.13, 0.148], [10.59, 0.135], [11.05, 0.121],
    [11.51, 0.107], [11.97, 0.092], [12.43, 0.075], [12.89, 0.058], [13.35, 0.040],
])
_V, _Q = TABLE_D2_2000RPM[:, 0].tolist(), TABLE_D2_2000RPM[:, 1].tolist()
_SLOPE_END = (_Q[-1] - _Q[-2]) / (_V[-1] - _V[-2])
_V_EXTRA = 1.3 * _V[-1]
_RAD_S_TO_RPM = 30.0 / math.pi


@dataclass(frozen=True)
class MotorConstants:
    """Motor and drive-train constants (rig ``devices.pwm.motor``).

    back_emf_V_s_rad : k_e = k_t [V.s/rad]; 0.0382 gives 6000 rpm at 24 V no-load (Table 5.2)
    resistance_ohm : armature resistance R [ohm]
    rotor_inertia_kg_m2 : motor rotor, adapter and magnet support about the shaft [kg.m2]
    propeller_inertia_kg_m2 : J1 of the propeller (880.01e-6 kg.m2, eq. 3.50)
    friction_Nm : Coulomb friction [N.m]
    viscous_Nm_s_rad : viscous friction b [N.m.s/rad]
    """

    back_emf_V_s_rad: float = 0.0382
    resistance_ohm: float = 0.6
    rotor_inertia_kg_m2: float = 5.0e-5
    propeller_inertia_kg_m2: float = 880.01e-6
    friction_Nm: float = 0.005
    viscous_Nm_s_rad: float = 1.0e-5

    @property
    def inertia_kg_m2(self) -> float:
        return self.rotor_inertia_kg_m2 + self.propeller_inertia_kg_m2


def propeller_torque_Nm(omega_rad_s: float, v_m_s: float, scale: float = 1.0) -> float:
    """Shaft torque of the APC 15.75x13-3 at omega [rad/s] and airspeed v [m/s] (step 3)."""
    n_rpm = omega_rad_s * _RAD_S_TO_RPM
    if n_rpm <= 1.0:
        return 0.0
    v_eq = (v_m_s if v_m_s > 0.0 else 0.0) * 2000.0 / n_rpm
    if v_eq <= _V[-1]:
        i = bisect.bisect_right(_V, v_eq) - 1          # linear interpolation in the table
        if i < 0:
            q = _Q[0]
        else:
            q = _Q[i] + (_Q[i + 1] - _Q[i]) * (v_eq - _V[i]) / (_V[i + 1] - _V[i]) if i + 1 < len(_V) else _Q[-1]
    else:
        q = _Q[-1] + _SLOPE_END * (min(v_eq, _V_EXTRA) - _V[-1])
    return scale * q * (n_rpm / 2000.0) ** 2


def steady_duty_percent(rpm: float, v_m_s: float, supply_V: float, c: MotorConstants, torque_scale: float = 1.0) -> float:
    """Duty that holds ``rpm`` at airspeed ``v`` in steady state (feed-forward map) [%]."""
    omega = rpm * 2.0 * math.pi / 60.0
    load = propeller_torque_Nm(omega, v_m_s, torque_scale) + c.friction_Nm * (omega > 0) + c.viscous_Nm_s_rad * omega
    u = c.back_emf_V_s_rad * omega + c.resistance_ohm * load / c.back_emf_V_s_rad
    return float(np.clip(100.0 * u / supply_V, 0.0, 100.0))


class DcMotor:
    """Rotor speed and angle (state), armature current (output)."""

    def __init__(self, constants: MotorConstants, torque_scale: float = 1.0):
        self.c = constants
        self.torque_scale = float(torque_scale)
        self.omega = 0.0          # rad/s
        self.angle = 0.0          # rad, unbounded
        self.current_A = 0.0

    def step(self, dt: float, voltage_V: float, v_air_m_s: float) -> None:
        c = self.c
        ke, R, J = c.back_emf_V_s_rad, c.resistance_ohm, c.inertia_kg_m2
        w = self.omega
        # armature (step 2), single quadrant
        i = (voltage_V - ke * w) / R
        conducting = i > 0.0
        i = max(i, 0.0)
        # load (step 3) and its slope for the implicit update
        q = propeller_torque_Nm(w, v_air_m_s, self.torque_scale)
        dq = 2.0 * q / w if w > 1.0 else 0.0
        fric = c.friction_Nm if w > 0.0 else 0.0
        torque = ke * i - q - c.viscous_Nm_s_rad * w - fric
        # d(torque)/d(omega): -ke^2/R while conducting, -dQ/dw, -b
        dtorque = -(ke * ke / R if conducting else 0.0) - dq - c.viscous_Nm_s_rad
        w_new = w + dt * torque / (J - dt * dtorque)
        if w_new < 0.0:
            w_new = 0.0            # friction holds the rotor; no reverse drive
        self.angle += 0.5 * (w + w_new) * dt
        self.omega = w_new
        self.current_A = i

    def run_block(self, n: int, dt: float, voltage_V: float, v_air_m_s) -> tuple[list, list]:
        """n steps at a constant voltage with the airspeed per step; returns the rotor angle
        and speed at the n + 1 step boundaries."""
        angles = [self.angle]
        omegas = [self.omega]
        for k in range(n):
            self.step(dt, voltage_V, float(v_air_m_s[k]))
            angles.append(self.angle)
            omegas.append(self.omega)
        return angles, omegas
