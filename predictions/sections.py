"""Data passed between the propeller aerodynamics and the whirl-flutter models.

These two dataclasses are the contract between ``predictions.geometry`` /
``predictions.bemt`` (which produce them) and ``predictions.rigid`` /
``predictions.flexible`` (which consume them). SI units throughout; angles in
radians; ``r_m`` is measured from the propeller centre (not from the blade root).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BladeSections", "SteadyInflow"]


@dataclass(frozen=True)
class BladeSections:
    """Structural and geometric properties of one blade at radial stations.

    The structure is an untwisted beam of rectangular section c x t
    (Section 3.1.1, eq. 3.53-3.54); the products below are what the
    structural matrices need, so that a blade given by its section
    properties (de Gaudemaris test case, Table 3.1) and one given by its
    geometry and material (APC 15.75x13-3) are handled alike.

    Attributes
    ----------
    r_m : (n,) radial position from the propeller centre [m], r_root <= r <= r_tip
    chord_m : (n,) chord c(r) [m]
    thickness_m : (n,) maximum thickness t(r) [m] (0 where given by properties only)
    twist_rad : (n,) geometric blade angle gamma(r) of the airfoil's angle reference
        line against the propeller plane [rad] (eq. 3.124); for a twist that
        depends on the operating point (Table 3.1: atan(V / (Omega r))) it is
        NaN here and computed by the aerodynamics.
    mass_per_length_kg_m : (n,) rho_b S(r) [kg/m]
    polar_inertia_per_length_kg_m : (n,) rho_b I_y(r) [kg.m] (I_y = I_x + I_z, eq. 3.54)
    EA_N : (n,) E_b S(r) traction stiffness [N]
    EIx_N_m2 : (n,) E_b I_x(r) out-of-plane bending stiffness [N.m^2] (I_x = c t^3 / 12)
    EIz_N_m2 : (n,) E_b I_z(r) in-plane bending stiffness [N.m^2] (I_z = c^3 t / 12)
    GIy_N_m2 : (n,) G_b I_y(r) torsional stiffness [N.m^2]
    r_root_m, r_tip_m : blade root (clamp) radius r0 and tip radius R [m]
    """

    r_m: np.ndarray
    chord_m: np.ndarray
    thickness_m: np.ndarray
    twist_rad: np.ndarray
    mass_per_length_kg_m: np.ndarray
    polar_inertia_per_length_kg_m: np.ndarray
    EA_N: np.ndarray
    EIx_N_m2: np.ndarray
    EIz_N_m2: np.ndarray
    GIy_N_m2: np.ndarray
    r_root_m: float
    r_tip_m: float


@dataclass(frozen=True)
class SteadyInflow:
    """Steady blade-section aerodynamics at radial stations (BEMT output).

    All arrays have the shape of ``r_m``.

    Attributes
    ----------
    r_m : radial stations [m]
    u_p_m_s : steady out-of-plane velocity u_P^0 = V + V_a [m/s] (eq. 3.77)
    u_t_m_s : steady in-plane velocity u_T^0 = Omega r - V_t [m/s] (eq. 3.77)
    phi_rad : steady inflow angle phi_0 = atan(u_P^0 / u_T^0) [rad] (eq. 3.123)
    alpha_eff_rad : effective angle of attack from zero lift,
        gamma - phi_0 - alpha_0 [rad] (eq. 3.124, A.4)
    lift_slope_1_rad : a_l = a_0 C_3D C_compr [1/rad] (eq. A.5)
    cl, cd, cm : section lift, drag and quarter-chord moment coefficients [-]
    chord_m : chord at the stations [m]
    reynolds, mach : section Reynolds and Mach numbers [-]
    axial_induced_m_s, tangential_induced_m_s : V_a and V_t [m/s]
    converged : bool mask, False where the BEMT found no root (reported, never silent)
    free_stream_m_s, rotor_speed_rad_s, density_kg_m3 : the operating point
    """

    r_m: np.ndarray
    u_p_m_s: np.ndarray
    u_t_m_s: np.ndarray
    phi_rad: np.ndarray
    alpha_eff_rad: np.ndarray
    lift_slope_1_rad: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    chord_m: np.ndarray
    reynolds: np.ndarray
    mach: np.ndarray
    axial_induced_m_s: np.ndarray
    tangential_induced_m_s: np.ndarray
    converged: np.ndarray
    free_stream_m_s: float
    rotor_speed_rad_s: float
    density_kg_m3: float

    @property
    def u0_m_s(self) -> np.ndarray:
        """Steady relative speed u_0 = sqrt(u_P^2 + u_T^2) [m/s] (A.4)."""
        return np.hypot(self.u_p_m_s, self.u_t_m_s)
