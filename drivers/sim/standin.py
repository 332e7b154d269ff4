"""A small 2-DOF whirl model standing in for ``predictions.model.build_model`` when it cannot be
built (not yet available, or a rig it does not handle), and for fast driver tests.

It is **not** the thesis's model: pitch theta and yaw psi of a rigid pylon with the
rotor's gyroscopic coupling and two quasi-steady aerodynamic terms chosen to give
the behaviour the thesis predicts for the flexible pylon (backward mode
destabilised by the airspeed, V_crit = 11.4 m/s at 2000 rpm, Fig. 4.18)::

    M y'' + (C + G + Ca) y' + (K + Ka) y = 0,   y = (theta, psi)
    M  = J I,   J = J2p + m_motor L^2 + m_prop (L + L_motor)^2 + J2_prop
    G  = Omega J1 [[0, -1], [1, 0]]                 (skew, as predictions/rigid.py)
    C  = diag(C_theta, C_psi),  K = diag(K_theta, K_psi)   (rig file / predictions.pylon)
    Ca = d_a (rho / 1.225) V I                       aerodynamic damping
    Ka = k_c (rho / 1.225) V Omega [[0, 1], [-1, 0]] circulatory cross-stiffness

d_a = 0.002 N.m.s/rad per m/s and k_c = 1.794e-4 N.m.s/rad per m/s were tuned so
that the backward mode's damping ratio crosses zero at 11.4 m/s for the
flexible-pylon rig (1.36 % at rest, 0.52 % at 7 m/s, -0.19 % at 13 m/s).
It returns the same ``StateSpace`` as the prediction model (x = [y'; y]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StandInWhirlModel", "standin_from_rig"]

from ...predictions.eigen import SecondOrder, StateSpace, state_matrix  # one type for the twin


@dataclass(frozen=True)
class StandInWhirlModel:
    """2-DOF stand-in (module docstring). SI units."""

    inertia_kg_m2: float = 0.021135
    stiffness_pitch_Nm_rad: float = 6.01
    stiffness_yaw_Nm_rad: float = 6.01
    damping_pitch_N_m_s_rad: float = 0.01
    damping_yaw_N_m_s_rad: float = 0.01
    J1_kg_m2: float = 880.01e-6
    aero_damping_per_m_s: float = 0.002
    aero_cross_per_m_s_rad_s: float = 1.794e-4
    density_kg_m3: float = 1.225
    name: str = "2-DOF stand-in"
    theta_index: int = 0
    psi_index: int = 1
    n_dof: int = 2
    dof_names: tuple = ("theta", "psi")

    def state_space(self, v_m_s: float, omega_rad_s: float, aero: bool = True) -> StateSpace:
        J = self.inertia_kg_m2
        M = np.eye(2) * J
        G = omega_rad_s * self.J1_kg_m2 * np.array([[0.0, -1.0], [1.0, 0.0]])
        C = np.diag([self.damping_pitch_N_m_s_rad, self.damping_yaw_N_m_s_rad]) + G
        K = np.diag([self.stiffness_pitch_Nm_rad, self.stiffness_yaw_Nm_rad])
        rho = self.density_kg_m3 / 1.225
        if aero:
            Ca = self.aero_damping_per_m_s * rho * v_m_s * np.eye(2)
            Ka = self.aero_cross_per_m_s_rad_s * rho * v_m_s * omega_rad_s * np.array([[0.0, 1.0], [-1.0, 0.0]])
        else:
            Ca = np.zeros((2, 2))
            Ka = np.zeros((2, 2))
        sys = SecondOrder(M, C, K, Ca, Ka)
        return StateSpace(state_matrix(sys), 2, 0, 1, float(v_m_s), float(omega_rad_s), sys)


def standin_from_rig(rig) -> StandInWhirlModel:
    """The stand-in with the rig's pylon stiffness, damping and tip masses (thesis prop constants)."""
    from ...predictions.pylon import pylon_figures

    py = pylon_figures(rig.pylon)
    L = py.length_m
    Lm = float(rig.motor.length_m)
    m_prop, J2_prop = 0.120, 446.32e-6          # Table 4.4, eq. 3.51 (APC 15.75x13-3)
    J = py.transverse_inertia_kg_m2 + float(rig.motor.mass_kg) * L**2 + m_prop * (L + Lm) ** 2 + J2_prop
    return StandInWhirlModel(inertia_kg_m2=J, stiffness_pitch_Nm_rad=py.stiffness_pitch_Nm_rad,
                             stiffness_yaw_Nm_rad=py.stiffness_yaw_Nm_rad,
                             damping_pitch_N_m_s_rad=py.damping_pitch_N_m_s_rad,
                             damping_yaw_N_m_s_rad=py.damping_yaw_N_m_s_rad,
                             density_kg_m3=float(rig.air.density_kg_m3))
