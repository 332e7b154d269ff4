"""Rigid-blade whirl-flutter model: pitch and yaw of the pylon carrying a rigid propeller.

This is the thesis's model with no blade shape functions (Sections 3.1.7-3.1.10 and
Appendix A with the blade rows and columns removed). The two generalised
coordinates are the pylon pitch theta and yaw psi, y = (theta, psi) [rad].

Frames (eq. 3.24-3.30, 3.84-3.86): the flow is along +x1; the propeller centre sits
upstream of the pivot at x1 = -L, so u_c^z = L theta and u_c^y = -L psi. The
blade azimuth is alpha_n = (n-1) 2 pi / N + Omega t with the blade axis
y_bn = sin(alpha) y2 + cos(alpha) z2: the propeller turns counter-clockwise seen
from the front, its spin vector is -Omega x2 and its angular momentum
H = -J1 Omega x2.

Equation of motion (eq. 3.87 with the rigid blades):

    M y'' + (C + G + Ca) y' + (K + Ka) y = 0

with
    M  = diag(J2 + m L^2 + J2p + m_motor L^2)           eq. 3.39, 3.47, 3.88
    G  = Omega (J1 + J1p) [[0, -1], [1, 0]]             eq. 3.37, 3.59 (decided: skew)
    C  = diag(C_theta, C_psi), K = diag(K_theta, K_psi)  eq. 3.35-3.36
    Ca, Ka = quasi-steady strip aerodynamics (Appendix A, centre blocks), eq. 3.94-3.96.

Decisions where the print is inconsistent (pinned by tests in tests/predictions/test_rigid.py):

* G^d of eq. 3.59 is printed symmetric. A gyroscopic matrix is skew: from
  dH/dt = omega_pylon x H the pitch equation gets -J1 Omega psi' and the yaw
  equation +J1 Omega theta'. The sign agrees with the printed upper entry of
  3.59 and with the pylon term G_s of eq. 3.37.
* The aerodynamic derivatives are written here directly from strip theory, not
  transcribed from A.9-A.12: the section force per length in blade axes is
  f = 1/2 rho c u0 [Cl u_P + Cd u_T, 0, Cl u_T - Cd u_P] (A.8 with Cl = a_l alpha_e),
  linearised in the blade-relative-to-air velocity perturbation
  delta u = nu + omega x (r e_y), nu = P_n^T (u_c' - Lambda_{v_inf} theta_c),
  omega = P_n^T theta_c'. This reproduces Z_nu (A.11) and Z_omega (A.12) term by
  term; the flexible-blade model's rigid limit is checked against this module.
* Steady loads: the generalised forces are the moments about the pivot of the
  aerodynamic loads expressed in the fixed frame R1. Rotating the steady force
  and the steady moment (shaft torque) of R2 into R1 gives the T3 terms of A.13,
  delta F = theta_c x F_stat and delta M = theta_c x M_stat, i.e. -Lambda_F theta_c
  and -Lambda_M theta_c for BOTH rows (the print has +Lambda for the moment row;
  the motor's drive torque cannot cancel it: it acts between rotor and stator,
  both inside the pylon system). The moment arm of the steady force about the
  pivot turning with the pylon gives K_a^stat (eq. 3.96) with f_cx^stat the x1
  component of the steady force (-T: thrust points upstream). Together with the
  force rotation it cancels exactly: a follower thrust whose line passes through
  the pivot exerts no moment. All of this is checked against finite differences of
  the exact nonlinear hub loads in tests/predictions/test_rigid.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .blade_structure import centre_matrices
from .sections import SteadyInflow
from .structure import Structure, torsion_spring_structure

__all__ = ["RigidBladeModel", "section_derivatives", "hub_aero_matrices", "blade_rotation"]


def blade_rotation(alpha: np.ndarray) -> np.ndarray:
    """P_n = R_{R_bn -> R2} (eq. 3.30) for azimuths ``alpha`` [rad]; shape (..., 3, 3)."""
    alpha = np.asarray(alpha, dtype=float)
    c, s = np.cos(alpha), np.sin(alpha)
    z, o = np.zeros_like(alpha), np.ones_like(alpha)
    return np.stack([
        np.stack([z, z, -o], -1),
        np.stack([-c, s, z], -1),
        np.stack([s, c, z], -1),
    ], -2)


def _skew(x: np.ndarray) -> np.ndarray:
    """Lambda_x of eq. 3.23: Lambda_x y = x cross y."""
    x1, x2, x3 = x
    return np.array([[0.0, -x3, x2], [x3, 0.0, -x1], [-x2, x1, 0.0]])


LAMBDA_EY = _skew(np.array([0.0, 1.0, 0.0]))  # eq. 3.49


def section_derivatives(inflow: SteadyInflow) -> tuple[np.ndarray, np.ndarray]:
    """Section force derivative Z_nu and steady force per length at each station.

    Returns
    -------
    Z : (n, 3, 3) d f / d(delta u) [N.s/m^2] in blade axes (eq. A.11), where
        delta u is the blade-relative-to-air velocity perturbation.
    f : (n, 3) steady section force per length in blade axes [N/m] (eq. A.8).
    """
    q = 0.5 * inflow.density_kg_m3 * inflow.chord_m
    uP, uT = inflow.u_p_m_s, inflow.u_t_m_s
    u0 = np.hypot(uP, uT)
    al, a, cd = inflow.lift_slope_1_rad, inflow.alpha_eff_rad, inflow.cd
    # lift Cl = a_l alpha_e, alpha_e = gamma - atan(u_P/u_T) - alpha_0:
    #   d alpha / d u_P = -u_T / u0^2,  d alpha / d u_T = u_P / u0^2
    l1 = a * uP / u0 - uT / u0        # A.4
    l2 = a * uT / u0 + uP / u0
    l3 = a * u0
    d1 = uT**2 / u0 + u0
    d2 = uP**2 / u0 + u0
    d3 = uT * uP / u0
    n = uP.shape[0]
    Z = np.zeros((n, 3, 3))
    # delta u_P = delta u_z, delta u_T = -delta u_x
    Z[:, 0, 0] = q * (-al * uP * l2 - cd * d1)
    Z[:, 0, 2] = q * (al * (uP * l1 + l3) + cd * d3)
    Z[:, 2, 0] = q * (-al * (uT * l2 + l3) + cd * d3)
    Z[:, 2, 2] = q * (al * uT * l1 - cd * d2)
    f = np.zeros((n, 3))
    f[:, 0] = q * (al * uP * l3 + cd * u0 * uT)
    f[:, 2] = q * (al * uT * l3 - cd * u0 * uP)
    return Z, f


def hub_aero_matrices(inflow: SteadyInflow, weights_m: np.ndarray, n_blades: int,
                      v_m_s: float, Z: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Aerodynamic force on the propeller centre, linearised (Appendix A, centre blocks).

    Returns the 6x6 matrices ``Cf``, ``Kf`` with (F, M) = Cf (u_c', theta_c') + Kf (u_c, theta_c)
    (perturbation of the force and of the moment about the centre, in the fixed frame R1,
    coordinates of eq. 3.6), and the total steady force (3,) in R2.

    The section pitching moments m_0 (about each blade's e_y) have no resultant for
    N >= 3 equally spaced blades (sum of the blade axes is zero), so they are omitted here.
    ``Z`` replaces the quasi-steady section derivatives (the unsteady-lift option, :mod:`.unsteady`).
    """
    Zqs, f = section_derivatives(inflow)
    Z = Zqs if Z is None else Z
    r = inflow.r_m
    w = np.asarray(weights_m, dtype=float)
    rZ = r[:, None, None] * Z
    A_nu = np.einsum("i,ijk->jk", w, Z)                                   # int Z_nu
    A_om = -np.einsum("i,ijk,kl->jl", w, rZ, LAMBDA_EY)                   # int Z_omega = -r Z Lambda_ey
    B_nu = np.einsum("jk,i,ikl->jl", LAMBDA_EY, w, rZ)                    # int r Lambda_ey Z_nu
    B_om = -np.einsum("jk,i,ikl,lm->jm", LAMBDA_EY, w, r[:, None, None] * rZ, LAMBDA_EY)
    l_c = w @ f                                                          # A.14, per blade
    alphas = 2.0 * np.pi * np.arange(n_blades) / n_blades
    P = blade_rotation(alphas)                                           # (N, 3, 3)
    Pt = np.transpose(P, (0, 2, 1))

    def rot(X):
        return np.einsum("nij,jk,nkl->il", P, X, Pt)

    Cf = np.block([[rot(A_nu), rot(A_om)], [rot(B_nu), rot(B_om)]])
    F_stat = np.einsum("nij,j->i", P, l_c)
    lam_v = _skew(np.array([v_m_s, 0.0, 0.0]))
    Kf = np.zeros((6, 6))
    Kf[:3, 3:] = -rot(A_nu) @ lam_v - _skew(F_stat)     # tilt of the free stream (T0) + rotated steady force (T3)
    l_d = w @ (r[:, None] * np.cross(np.array([0.0, 1.0, 0.0]), f))       # A.14 (m_0 about e_y: no resultant)
    M_stat = np.einsum("nij,j->i", P, l_d)
    Kf[3:, 3:] = -rot(B_nu) @ lam_v - _skew(M_stat)     # tilt of the free stream + rotated steady moment
    return Cf, Kf, F_stat


@dataclass(frozen=True)
class RigidBladeModel:
    """A rigid propeller on a supporting structure. Matrices built once; aerodynamics per operating point.

    Parameters
    ----------
    length_m : pylon length L (pivot to propeller centre in the torsion-spring model, eq. 3.84-3.86)
    pylon_inertia_kg_m2 : J2^p about the pivot
    pylon_polar_inertia_kg_m2 : J1^p (gyroscopic term of eq. 3.37)
    motor_mass_kg : tip mass except the propeller (eq. 3.39)
    propeller_mass_kg, J1_kg_m2, J2_kg_m2 : propeller mass and inertias at its centre (eq. 3.47, 3.50-3.51)
    stiffness_Nm_rad, damping_N_m_s_rad : (K_theta, K_psi), (C_theta, C_psi)
    n_blades : N
    stations_m, weights_m : quadrature nodes and weights over the blade [m]
    inflow_fn : callable (v_m_s, omega_rad_s) -> SteadyInflow at ``stations_m``
    thrust_stiffness : include K_a^stat (eq. 3.96) and the steady-force rotation
    support : the supporting structure (:mod:`.structure`); None: the thesis's torsion spring built
        from the pylon parameters above (which a given support replaces)
    aero_fn : callable (inflow, weights, n_blades, v, omega) -> (Cf, Kf, F) of the centre loads;
        None: the quasi-steady :func:`hub_aero_matrices`
    """

    length_m: float
    pylon_inertia_kg_m2: float
    pylon_polar_inertia_kg_m2: float
    motor_mass_kg: float
    propeller_mass_kg: float
    J1_kg_m2: float
    J2_kg_m2: float
    stiffness_Nm_rad: tuple[float, float]
    damping_N_m_s_rad: tuple[float, float]
    n_blades: int
    stations_m: np.ndarray
    weights_m: np.ndarray
    inflow_fn: Callable[[float, float], SteadyInflow] | None
    thrust_stiffness: bool = True
    support: Structure | None = None
    aero_fn: Callable | None = None

    name = "rigid-blade"

    @property
    def structure(self) -> Structure:
        """The supporting structure: ``support``, or the thesis's torsion spring from the pylon fields."""
        if self.support is not None:
            return self.support
        L = self.length_m
        return torsion_spring_structure(L, self.pylon_inertia_kg_m2 + self.motor_mass_kg * L**2,
                                        self.pylon_polar_inertia_kg_m2, self.stiffness_Nm_rad, self.damping_N_m_s_rad)

    @property
    def dof_names(self) -> tuple:
        return self.structure.dof_names

    @property
    def theta_index(self) -> int:
        return self.structure.theta_index

    @property
    def psi_index(self) -> int:
        return self.structure.psi_index

    @property
    def pylon_indices(self) -> tuple:
        return tuple(range(self.structure.n))

    @property
    def n_dof(self) -> int:
        return self.structure.n

    def _centre(self):
        return centre_matrices(self.propeller_mass_kg, self.J1_kg_m2, self.J2_kg_m2)

    def mass(self) -> np.ndarray:
        """M_s + P^T M^d P; for the torsion spring J2 + m L^2 + J2p + m_motor L^2 (eq. 3.39, 3.47, 3.88)."""
        P = self.structure.P
        return self.structure.M + P.T @ self._centre()[0] @ P

    def pitch_inertia_kg_m2(self) -> float:
        """I = J2 + m L^2 + J2p + m_motor L^2, the inertia of the closed form I w^2 -+ J1 Omega w - K = 0."""
        return float(self.mass()[self.theta_index, self.theta_index])

    def gyroscopic(self, omega_rad_s: float) -> np.ndarray:
        P = self.structure.P
        return omega_rad_s * (self.structure.G_per_omega + P.T @ self._centre()[1] @ P)

    def structural(self, omega_rad_s: float):
        """M, C (damping + gyroscopic), K of the structure alone."""
        return self.mass(), self.structure.C + self.gyroscopic(omega_rad_s), self.structure.K.copy()

    def aero(self, v_m_s: float, omega_rad_s: float, inflow: SteadyInflow | None = None):
        """Aerodynamic matrices Ca, Ka of eq. 3.94-3.95 (moved to the left-hand side) and the steady force."""
        if inflow is None:
            if self.inflow_fn is None:
                raise ValueError("no inflow: give an inflow or build the model with inflow_fn")
            inflow = self.inflow_fn(v_m_s, omega_rad_s)
        fn = self.aero_fn or (lambda i, w, n, v, om: hub_aero_matrices(i, w, n, v))
        Cf, Kf, F = fn(inflow, self.weights_m, self.n_blades, v_m_s, omega_rad_s)
        P = self.structure.P
        Ca = -P.T @ Cf @ P
        Ka = -P.T @ Kf @ P
        if self.thrust_stiffness:
            Ka = Ka - F[0] * self.structure.axial    # -K_a^stat, eq. 3.95-3.96 (f_cx = F_x1 = -T); structure.py
        else:
            # without K_a^stat, also drop the steady-force rotation it balances (no steady-load terms)
            Ka = Ka - P.T @ np.block([[np.zeros((3, 3)), _skew(F)], [np.zeros((3, 6))]]) @ P
        return Ca, Ka, F
