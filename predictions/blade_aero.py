"""Quasi-steady aerodynamic matrices of one flexible blade (thesis Section 3.1.9, Appendix A,
eq. A.1-A.14), in the blade's local aerodynamic variables.

Local variables of blade n (eq. 3.78, A.1): its deformation coordinates (q, t) and the
propeller-centre motion seen in blade axes, nu and omega. The generalised forces are
the blade rows (q, t) and the resultant force and moment at the propeller centre, in
blade axes. The caller (``flexible.py``) applies T0..T3 (A.1, A.13) with P_n.

Derivation (lead decision 3; the print is checked against it term by term)
------------------------------------------------------------------------
Section force per length in blade axes f = F(u_bar) of the blade-relative-to-air
velocity u_bar in the *deformed* section axes (eq. 3.74-3.77, A.8):
F = 1/2 rho c u0 [Cl (u_P, 0, u_T) + Cd (u_T, 0, -u_P)], Cl = a_l (gamma - atan(u_P/u_T) - alpha_0),
u_P = u_bar.e_z, u_T = -u_bar.e_x; Z_nu = dF/du (A.11, from ``rigid.section_derivatives``).
The section rotates with the elastic rotation rho = (v', theta_t, -h') = S q + e_y Phi_t t
(eq. 3.20-3.22), so, to first order,

    f = F(u0) + Z_nu du_bar + rho x f_stat,
    du_bar = Phi q' + Omega e_z x (Phi q) - (e_y Phi_t t) x (-Omega r e_x + V e_z) + nu + omega x (r e_y),

where nu = P_n^T (u_c' - Lambda_{v_inf} theta_c) and omega = P_n^T theta_c' (T1, T0). The
three blade terms give the printed Z_qdot = Z_nu Phi (A.3), Z_q = Omega Z_nu Lambda_ez Phi
(A.9; its drag part misses the trailing Phi in print) and
Z_t = -Z_nu (V e_x + Omega r e_z) Phi_t (A.10: the torsion rotates the kinematic velocity
-Omega r e_x + V e_z but not the induced velocities, which eq. 3.75 attaches to the deformed
section frame). rho x f_stat = -Lambda_f rho gives the -Lambda_{f_stat} Lambda_ey d_r Phi and
-Lambda_{f_stat} e_y Phi_t columns of A.7. The section moment m_stat = m_0 e_y (A.8,
m_0 = 1/2 rho u0^2 c^2 Cm, eq. 4.3) turns with the section: delta m = -Lambda_m rho.
Virtual power gives the rows: blade q: Phi^T f + S^T m; torsion: Phi_t^T e_y^T m (zero to
first order: the quarter chord is on the elastic axis and m stays along the section axis);
centre force: int f; centre moment: int (r e_y x f + u x f_stat + m) -- the u x f_stat term is
the -Lambda_{f_stat} Phi of A.7's last row. This is A.2 and A.7 exactly as printed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blade_structure import LAMBDA_EY, LAMBDA_EZ, BladeStructure, E_Y
from .rigid import section_derivatives
from .sections import SteadyInflow

__all__ = ["BladeAero", "blade_aero", "section_moment"]


def _skew_n(x: np.ndarray) -> np.ndarray:
    """Lambda_x for a stack of vectors x (n, 3) -> (n, 3, 3)."""
    out = np.zeros(x.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -x[..., 2], x[..., 1]
    out[..., 1, 0], out[..., 1, 2] = x[..., 2], -x[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -x[..., 1], x[..., 0]
    return out


def section_moment(inflow: SteadyInflow) -> np.ndarray:
    """Steady section pitching moment vector m_stat = m_0 e_y per length [N.m/m] (eq. A.8, 4.3)."""
    m0 = 0.5 * inflow.density_kg_m3 * inflow.u0_m_s**2 * inflow.chord_m**2 * inflow.cm
    out = np.zeros((m0.size, 3))
    out[:, 1] = m0
    return out


@dataclass(frozen=True)
class BladeAero:
    """One blade's aerodynamic matrices in local variables (blade axes).

    Generalised force = C_* (q', t') + K_* (q, t) + K_*l (nu, omega):
      rows 'b' = blade coordinates (n_b), rows 'c' = centre force and moment (6);
      C_bb (n_b, n_b), C_cb (6, n_b): A.2; K_bb, K_cb: A.7 (q, t) columns;
      K_bl (n_b, 6), K_cl (6, 6): A.7 (nu, omega) columns.
    l_c, l_d (3,): steady force and moment of the blade at the centre (A.14) [N], [N.m].
    """

    C_bb: np.ndarray
    C_cb: np.ndarray
    K_bb: np.ndarray
    K_cb: np.ndarray
    K_bl: np.ndarray
    K_cl: np.ndarray
    l_c: np.ndarray
    l_d: np.ndarray


def blade_aero(inflow: SteadyInflow, bs: BladeStructure, v_m_s: float, omega_rad_s: float) -> BladeAero:
    """Appendix A matrices of one blade at one operating point (eq. A.2-A.14).

    ``inflow`` must be given at the blade's quadrature stations ``bs.r_m``.
    """
    r, w = bs.r_m, bs.w_m
    if inflow.r_m.shape != r.shape or not np.allclose(inflow.r_m, r, rtol=0, atol=1e-12):
        raise ValueError("the steady inflow must be computed at the blade quadrature stations")
    Z, f = section_derivatives(inflow)                      # (n,3,3) A.11, (n,3) A.8
    mvec = section_moment(inflow)
    nq, nt = bs.n_q, bs.shapes.n_t
    nb = nq + nt
    n = r.size
    Phi, Phit = bs.Phi, bs.Phi_t
    S = LAMBDA_EY @ bs.dPhi                                 # slope rotation (v', 0, -h')
    # rho = Pm (q, t): section rotation map (n, 3, n_b)
    Pm = np.zeros((n, 3, nb))
    Pm[:, :, :nq] = S
    Pm[:, 1, nq:] = Phit
    # generalised displacement of the force point, u = Pf (q, t)
    Pf = np.zeros((n, 3, nb))
    Pf[:, :, :nq] = Phi
    # velocity perturbation from the blade coordinates (displacement part) and their rates
    Ud = np.zeros((n, 3, nb))
    Ud[:, :, :nq] = omega_rad_s * (LAMBDA_EZ @ Phi)                           # Omega e_z x u
    kin = np.zeros((n, 3))
    kin[:, 0], kin[:, 2] = float(v_m_s), omega_rad_s * r                        # e_y x (-Omega r e_x + V e_z)
    Ud[:, :, nq:] = -kin[:, :, None] * Phit[:, None, :]                        # torsion turns the kinematic velocity
    Uv = Pf                                                                    # u' = Phi q'
    # centre motion in blade axes: du = nu + omega x (r e_y) = [I, -r Lambda_ey] (nu, omega)
    Uc = np.zeros((n, 3, 6))
    Uc[:, :, :3] = np.eye(3)
    Uc[:, :, 3:] = -r[:, None, None] * LAMBDA_EY
    Lf = _skew_n(f)
    Lm = _skew_n(mvec)
    # section force and moment perturbations per unit of each local variable (batched matmuls)
    df_d = Z @ Ud - Lf @ Pm          # from (q, t)
    df_v = Z @ Uv                    # from (q', t')
    df_c = Z @ Uc                    # from (nu, omega)
    dm_d = -(Lm @ Pm)
    # rows: blade coordinates, sum_n w_n Pf_n^T df_n (+ Pm^T dm)
    wPf = (w[:, None, None] * Pf).reshape(3 * n, nb).T
    wPm = (w[:, None, None] * Pm).reshape(3 * n, nb).T
    K_bb = wPf @ df_d.reshape(3 * n, nb) + wPm @ dm_d.reshape(3 * n, nb)
    C_bb = wPf @ df_v.reshape(3 * n, nb)
    K_bl = wPf @ df_c.reshape(3 * n, 6)
    # rows: centre force and moment, [I; r Lambda_ey] f + [0; I] m + [0; -Lambda_f u]
    Rc = np.zeros((n, 6, 3))
    Rc[:, :3, :] = np.eye(3)
    Rc[:, 3:, :] = r[:, None, None] * LAMBDA_EY
    wRc = np.transpose(w[:, None, None] * Rc, (1, 0, 2)).reshape(6, 3 * n)
    K_cb = wRc @ df_d.reshape(3 * n, nb)
    K_cb[3:] += np.tensordot(w, dm_d - Lf @ Pf, axes=1)
    C_cb = wRc @ df_v.reshape(3 * n, nb)
    K_cl = wRc @ df_c.reshape(3 * n, 6)
    l_c = w @ f
    l_d = w @ (r[:, None] * np.cross(E_Y, f) + mvec)
    return BladeAero(C_bb, C_cb, K_bb, K_cb, K_bl, K_cl, l_c, l_d)
