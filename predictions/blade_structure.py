"""Structural matrices of one flexible blade and of its coupling with the propeller centre
(thesis Section 3.1.8, eq. 3.41-3.72), by vectorised Gauss-Legendre quadrature.

Everything here is computed **once per rig**: the Omega-dependent parts are returned
per unit Omega (gyroscopic) or per unit Omega^2 (spin softening, prestress) and scaled
by the caller.

Coordinates and frames
----------------------
Per blade: the bending/traction coordinates q (eq. 3.14, u = Phi q in the rotating
blade frame R_bn, rows x: h, y: w, z: v) then the torsion coordinates t
(theta_t = Phi_t t). Propeller centre: u_c (3) and theta_c (3) of eq. 3.6. The blade
spins about +z_bn at +Omega (the spin vector -Omega x2 of the R2 frame, eq. 3.28).
Blade-to-centre blocks are returned in *blade axes*: with P_n = R_{R_bn -> R2}
(eq. 3.30) and P6 = diag(P_n, P_n) the assembled blocks are X P6^T (blade rows,
centre columns) and P6 Y (centre rows, blade columns).

Derivation (ours, from the kinetic energy; it is what the printed blocks should be)
-----------------------------------------------------------------------------------
Position of a point of the elastic axis of blade n in R1:
X = X_C + u_c + R(theta_c) P_n(t) (r e_y + u), R = exp(Lambda_theta_c), so that in
blade axes its velocity is

    v = P^T R^T u_c' + Omega_tot x (r e_y + u) + u',   Omega_tot = Omega e_z + P^T omega_b,
    omega_b = theta_c' - 1/2 theta_c x theta_c'  (body angular velocity of R2, to 2nd order).

The section's rotary inertia J = diag(0, rho_b I_y, 0) (eq. 3.52) sees the angular
velocity about its deformed axis  theta_t' + Omega v' + e_y . P^T theta_c'  (the slope
v' tilts the section axis towards the spin axis). With T = 1/2 int (rho S |v|^2 + rho I_y
omega_y^2) dr, Lagrange's equations linearised about the undeformed spinning rotor give

    M(t) y'' + G(t) y' + N(t) y,

where G = G_L + dM/dt (the Lagrangian gyroscopic part G_L is skew, dM/dt symmetric)
and N collects spin softening. This is the "virtual power of acceleration" form of
eq. 3.42; term by term it reproduces the printed blocks 3.44-3.46, 3.56-3.58, 3.62-3.63
(with the Omega and Omega^2 factors the print leaves implicit in 3.61-3.63 and 3.70),
except:

* G^d (3.59) is printed symmetric. From dH/dt = omega x H with H = -J1 Omega x2 the
  (theta, psi) block is Omega [[0, -J1], [+J1, 0]] (lead decision 2; the sign of the
  printed upper entry and of G_s in 3.37). Returned by :func:`centre_matrices`.
* The torsional-inertia term of N_n^c (3.63), int P_n Lambda_ez J Lambda_ey d_r Phi dr,
  is identically zero as printed (J Lambda_ey d_r Phi has no y component). The
  derivation gives -Omega^2 int rho I_y P_n e_x (v') dr in the theta_c rows: the time
  derivative of the gyroscopic coupling  rho I_y Omega P_n e_y v'  of 3.58 (a Lambda_ez
  was lost in print). Used here.

Both are pinned by tests that linearise the exact kinetic energy numerically
(tests/predictions/test_flexible_structure.py): M, the symmetric part of G (= dM/dt),
the skew part and N at several azimuths.

Internal forces (3.64-3.72): elastic stiffness, prestress (centrifugal stiffening with
the tension N(r) = Omega^2 int_r^R rho S x dx, the torsional term N I_y/S as in 3.70)
and the viscous blade damping of 3.72.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import ModelError
from .sections import BladeSections
from .shape_functions import ShapeFunctions, gauss_legendre, tail_integral_matrix

__all__ = ["BladeDamping", "BladeStructure", "blade_structure", "centre_matrices", "skew", "E_X", "E_Y", "E_Z",
           "LAMBDA_EX", "LAMBDA_EY", "LAMBDA_EZ"]


def skew(x) -> np.ndarray:
    """Lambda_x of eq. 3.23: Lambda_x y = x cross y."""
    x1, x2, x3 = np.asarray(x, dtype=float)
    return np.array([[0.0, -x3, x2], [x3, 0.0, -x1], [-x2, x1, 0.0]])


E_X, E_Y, E_Z = np.eye(3)
LAMBDA_EX, LAMBDA_EY, LAMBDA_EZ = skew(E_X), skew(E_Y), skew(E_Z)


@dataclass(frozen=True)
class BladeDamping:
    """Viscous blade damping of eq. 3.72: C_tract, C_flex [N.s/m^2], C_tor [N.s]."""

    traction_N_s_m2: float = 0.0
    flexion_N_s_m2: float = 0.0
    torsion_N_s: float = 0.0


@dataclass(frozen=True)
class BladeStructure:
    """Per-blade structural matrices (blade axes), computed once per rig.

    Blade-blade blocks (n_b x n_b, n_b = n_q + n_t):
      M [kg], C [N.s/m], K [N/m]: mass (3.44), damping (3.72), elastic stiffness (3.67);
      G_per_omega [kg]: gyroscopic/Coriolis block / Omega (3.56);
      N_per_omega2 [kg]: spin softening / Omega^2 (3.62);
      Kp_per_omega2 [kg]: prestress (centrifugal stiffening) / Omega^2 (3.70).
    Blade-centre couplings, centre = (u_c, theta_c) in blade axes:
      XM (n_b, 6): mass (3.45); XG_per_omega (n_b, 6): velocity terms of the blade rows (3.57);
      YG_per_omega (6, n_b): velocity terms of the centre rows (3.58);
      YN_per_omega2 (6, n_b): spin-softening terms of the centre rows (3.63, corrected).
    Blade figures: mass_kg, first_moment_kg_m = int rho S r, second_moment_kg_m2 = int rho S r^2,
      polar_kg_m = int rho I_y.
    Stations (for the aerodynamics): r_m, w_m, Phi (n,3,n_q), dPhi (n,3,n_q), Phi_t (n,n_t).
    """

    shapes: ShapeFunctions
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G_per_omega: np.ndarray
    N_per_omega2: np.ndarray
    Kp_per_omega2: np.ndarray
    XM: np.ndarray
    XG_per_omega: np.ndarray
    YG_per_omega: np.ndarray
    YN_per_omega2: np.ndarray
    mass_kg: float
    first_moment_kg_m: float
    second_moment_kg_m2: float
    polar_kg_m: float
    r_m: np.ndarray
    w_m: np.ndarray
    Phi: np.ndarray
    dPhi: np.ndarray
    Phi_t: np.ndarray

    @property
    def n_per_blade(self) -> int:
        return self.shapes.n_per_blade

    @property
    def n_q(self) -> int:
        return self.shapes.n_q


def _check_stations(sections: BladeSections) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(sections.r_m, dtype=float)
    n = r.size
    rg, wg = gauss_legendre(sections.r_root_m, sections.r_tip_m, n)
    if not np.allclose(r, rg, rtol=0, atol=1e-12 * max(1.0, sections.r_tip_m)):
        raise ModelError("blade sections must be given at the Gauss-Legendre stations of "
                         f"[{sections.r_root_m}, {sections.r_tip_m}] (use shape_functions.gauss_legendre)")
    return rg, wg


def blade_structure(sections: BladeSections, shapes: ShapeFunctions,
                    damping: BladeDamping = BladeDamping()) -> BladeStructure:
    """Structural matrices of one blade (eq. 3.44-3.72), once per rig.

    Parameters
    ----------
    sections : blade properties at the Gauss-Legendre stations of [r0, R]
        (``shape_functions.gauss_legendre(r0, R, n)``; n = ``rig.model.quadrature_points``)
    shapes : shape-function counts and basis
    damping : blade damping coefficients (eq. 3.72)
    """
    r, w = _check_stations(sections)
    if abs(shapes.r0 - sections.r_root_m) > 1e-12 or abs(shapes.R - sections.r_tip_m) > 1e-12:
        raise ModelError(f"shape functions on [{shapes.r0}, {shapes.R}] but blade sections on "
                         f"[{sections.r_root_m}, {sections.r_tip_m}]")
    m = np.asarray(sections.mass_per_length_kg_m, float)
    j = np.asarray(sections.polar_inertia_per_length_kg_m, float)
    EA, EIx, EIz, GI = (np.asarray(a, float) for a in (sections.EA_N, sections.EIx_N_m2, sections.EIz_N_m2,
                                                       sections.GIy_N_m2))
    if np.any(m <= 0) or not np.all(np.isfinite(m)):
        raise ModelError("blade mass per length must be positive and finite at every station")
    fv = shapes.at(r)
    Phi, dPhi, Phi_t = shapes.displacement_matrices(r)
    sl = shapes.slices()
    nq, nt = shapes.n_q, shapes.n_t
    nb = nq + nt
    qs, ts = slice(0, nq), slice(nq, nb)
    # slope rotation vector of the section, rho = (v', theta_t, -h') (eq. 3.20-3.22): S q + e_y Phi_t t
    S = np.einsum("ab,nbq->naq", LAMBDA_EY, dPhi)                  # (n, 3, n_q): (v', 0, -h')
    Sx = S[:, 0, :]                                                # v' per coordinate (n, n_q)

    def integ(weight, A, B):
        """sum_i w_i weight_i A_i^T B_i for A (n, k, a), B (n, k, b)."""
        return np.einsum("n,nka,nkb->ab", w * weight, A, B)

    # -- centrifugal tension per Omega^2: n(r) = int_r^R rho S x dx (eq. 3.70) ----------
    half = 0.5 * (sections.r_tip_m - sections.r_root_m)
    tension = half * (tail_integral_matrix(r.size) @ (m * r))

    M = np.zeros((nb, nb))
    M[qs, qs] = integ(m, Phi, Phi)                                                # 3.44
    M[ts, ts] = np.einsum("n,na,nb->ab", w * j, Phi_t, Phi_t)

    G = np.zeros((nb, nb))
    G[qs, qs] = 2.0 * np.einsum("n,nka,kl,nlb->ab", w * m, Phi, LAMBDA_EZ, Phi)  # 3.56, Coriolis
    G[qs, ts] = -np.einsum("n,na,nb->ab", w * j, Sx, Phi_t)                      # -rho I_y Omega v' theta_t'
    G[ts, qs] = np.einsum("n,na,nb->ab", w * j, Phi_t, Sx)

    N = np.zeros((nb, nb))
    N[qs, qs] = (np.einsum("n,nka,kl,nlb->ab", w * m, Phi, LAMBDA_EZ @ LAMBDA_EZ, Phi)   # 3.62
                 - np.einsum("n,na,nb->ab", w * j, Sx, Sx))

    K = np.zeros((nb, nb))
    K[sl["w"], sl["w"]] = np.einsum("n,na,nb->ab", w * EA, fv["w"].d1, fv["w"].d1)      # 3.67
    K[sl["h"], sl["h"]] = np.einsum("n,na,nb->ab", w * EIz, fv["h"].d2, fv["h"].d2)
    K[sl["v"], sl["v"]] = np.einsum("n,na,nb->ab", w * EIx, fv["v"].d2, fv["v"].d2)
    K[ts, ts] = np.einsum("n,na,nb->ab", w * GI, fv["t"].d1, fv["t"].d1)

    Kp = np.zeros((nb, nb))
    Kp[sl["h"], sl["h"]] = np.einsum("n,na,nb->ab", w * tension, fv["h"].d1, fv["h"].d1)  # 3.70
    Kp[sl["v"], sl["v"]] = np.einsum("n,na,nb->ab", w * tension, fv["v"].d1, fv["v"].d1)
    Kp[ts, ts] = np.einsum("n,na,nb->ab", w * tension * j / m, fv["t"].d1, fv["t"].d1)

    C = np.zeros((nb, nb))
    C[sl["w"], sl["w"]] = damping.traction_N_s_m2 * np.einsum("n,na,nb->ab", w, fv["w"].phi, fv["w"].phi)  # 3.72
    C[sl["h"], sl["h"]] = damping.flexion_N_s_m2 * np.einsum("n,na,nb->ab", w, fv["h"].phi, fv["h"].phi)
    C[sl["v"], sl["v"]] = damping.flexion_N_s_m2 * np.einsum("n,na,nb->ab", w, fv["v"].phi, fv["v"].phi)
    C[ts, ts] = damping.torsion_N_s * np.einsum("n,na,nb->ab", w, fv["t"].phi, fv["t"].phi)

    # -- blade rows, centre columns (u_c, theta_c) in blade axes ------------------------
    I3 = np.eye(3)
    XM = np.zeros((nb, 6))
    XM[qs, 0:3] = np.einsum("n,nka,kl->al", w * m, Phi, I3)                        # 3.45
    XM[qs, 3:6] = -np.einsum("n,nka,kl->al", w * m * r, Phi, LAMBDA_EY)
    XM[ts, 3:6] = np.einsum("n,na,l->al", w * j, Phi_t, E_Y)

    XG = np.zeros((nb, 6))
    XG[qs, 3:6] = (2.0 * np.einsum("n,nka,kl->al", w * m * r, Phi, LAMBDA_EX)     # 3.57
                   - np.einsum("n,na,l->al", w * j, Sx, E_Y))
    XG[ts, 3:6] = -np.einsum("n,na,l->al", w * j, Phi_t, E_X)

    # -- centre rows, blade columns ----------------------------------------------------
    YG = np.zeros((6, nb))
    YG[0:3, qs] = 2.0 * np.einsum("n,kl,nlb->kb", w * m, LAMBDA_EZ, Phi)           # 3.58
    YG[3:6, qs] = (2.0 * np.einsum("n,kl,nlb->kb", w * m * r, np.outer(E_Z, E_Y), Phi)
                   + np.einsum("n,k,nb->kb", w * j, E_Y, Sx))
    YG[3:6, ts] = -np.einsum("n,k,nb->kb", w * j, E_X, Phi_t)

    YN = np.zeros((6, nb))
    YN[0:3, qs] = np.einsum("n,kl,nlb->kb", w * m, LAMBDA_EZ @ LAMBDA_EZ, Phi)     # 3.63
    YN[3:6, qs] = (np.einsum("n,kl,nlb->kb", w * m * r, np.outer(E_X, E_Z), Phi)
                   - np.einsum("n,k,nb->kb", w * j, E_X, Sx))                     # corrected J term

    return BladeStructure(
        shapes=shapes, M=M, C=C, K=K, G_per_omega=G, N_per_omega2=N, Kp_per_omega2=Kp,
        XM=XM, XG_per_omega=XG, YG_per_omega=YG, YN_per_omega2=YN,
        mass_kg=float(w @ m), first_moment_kg_m=float(w @ (m * r)), second_moment_kg_m2=float(w @ (m * r**2)),
        polar_kg_m=float(w @ j), r_m=r, w_m=w, Phi=Phi, dPhi=dPhi, Phi_t=Phi_t)


def centre_matrices(mass_kg: float, J1_kg_m2: float, J2_kg_m2: float) -> tuple[np.ndarray, np.ndarray]:
    """Propeller centre blocks: M^d (eq. 3.47) and G^d / Omega (eq. 3.59, decided skew).

    Coordinates (u_c, theta_c) = (u_x, u_y, u_z, phi, theta, psi) of eq. 3.6.
    """
    Md = np.diag([mass_kg, mass_kg, mass_kg, J1_kg_m2, J2_kg_m2, J2_kg_m2])
    Gd = np.zeros((6, 6))
    Gd[4, 5] = -J1_kg_m2     # pitch row: -J1 Omega psi'  (from dH/dt, H = -J1 Omega x2)
    Gd[5, 4] = +J1_kg_m2     # yaw row:   +J1 Omega theta' (printed -J1: a gyroscopic matrix is skew)
    return Md, Gd
