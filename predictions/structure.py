"""Supporting structures of the propeller: the thesis's torsion spring and a finite-element clamped tube.

A structure is a linear system on its own coordinates q (n_s) with

    M_s q'' + (C_s + Omega G_s) q' + K_s q = P^T (F_c, M_c)        (u_c, theta_c) = P q

where (u_c, theta_c) are the propeller-centre translations and rotations of eq. 3.6 and
(F_c, M_c) the force and moment acting there. The whirl models (``rigid.py``,
``flexible.py``) add the propeller (mass, gyroscopic and aerodynamic terms) through P,
so the centre's translation and rotation are independent degrees of freedom wherever
the structure makes them so (thesis Section 3.1.3 derives every propeller term with
respect to u_c and theta_c; only its change of coordinates eq. 3.84-3.86 ties them to
u_c = L theta).

``torsion_spring`` (thesis Sections 3.1.6, 4.3): q = (theta, psi), a rigid pylon of
length L on two root springs, the propeller centre at its tip:
    P = eq. 3.86, M_s = (J2p + m_motor L^2) I (eq. 3.39), G_s = J1p [[0, -1], [1, 0]]
    (eq. 3.37, decided skew), K_s = diag(K_theta, K_psi), C_s = diag(C_theta, C_psi).

``beam`` (the hardware as built, issue 11): the clamped PVC tube as Euler-Bernoulli
finite elements (cubic Hermite, per plane the nodal deflection w and slope phi), a
rotational clamp compliance at the root, rigid tip bodies at the tube end and the
propeller hub ahead of it. Decisions:

* Planes. Pitch plane: w = u_z, phi = theta = dw/ds; yaw plane: w = -u_y,
  phi = psi = dw/ds (a rotation psi about z1 moves a point at distance s ahead of the
  pivot by u_y = -s psi, eq. 3.86). Both planes then have the same element matrices.
* Tube inertia: consistent translational mass plus the sections' rotary inertia
  rho I int w'^2 (Rayleigh beam). With a rigid tube this gives exactly J2p of eq. 4.8
  (m L^2 / 3 + m (R_e^2 + R_i^2) / 4), so the rigid limit is the thesis's pylon.
  Shear deformation (Timoshenko) is left out: a tip force's shear deflection F L / (k G A)
  is under 1 % of its bending deflection here, which lowers the first frequency by under
  0.5 % (tests/predictions/test_beam.py), far below the tip-inertia uncertainty.
* Tip bodies are rigid, attached at the tube end (s = L): a body of mass m, centre of
  mass e beyond the tube end and transverse inertia J_t about its centre adds
  m [[1, e], [e, e^2]] + J_t [[0, 0], [0, 1]] to (w_L, phi_L) per plane.
* Gyroscopic terms: a body's spinning part (the motor armature, the propeller adapter,
  the magnet support) adds Omega J_spin [[0, -1], [1, 0]] on (theta_L, psi_L), the same
  sign as the propeller's J1 (direct drive, same spin). The tube does not spin: unlike
  the torsion spring (eq. 3.37), the beam has no J1p Omega term.
* Damping: modal damping ratios of the non-rotating structure carrying the rigid
  propeller (mass m_p, J2 at the hub), C_s = M Phi diag(2 zeta_k omega_k) Phi^T M with
  M = M_s + P^T M_d P. The thesis's C_theta = 0.01 N.m.s/rad is a 1.55 % ratio.
* Axial load. The steady propeller force F (x1 component F_x = -T) loads the tube in
  tension. Its work on the second-order axial displacement of the hub,
  u_x = (1/2) q^T A q with A = int w'^2 ds + d phi_L^2 per plane, is the geometric
  stiffness -F_x A. For the torsion spring A = L I: this is the thesis's K_a^stat (eq. 3.96).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["Structure", "TipBody", "Tube", "torsion_spring_structure", "beam_structure", "SKEW",
           "element_matrices", "modal_damping", "hub_static_compliance"]

SKEW = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class TipBody:
    """A rigid body at the tube end. SI units.

    offset_m : centre of mass beyond the tube end along the axis
    transverse_inertia_kg_m2 : about its own centre of mass, about a transverse axis
    polar_inertia_kg_m2 : about the axis (the roll of the centre is not a degree of freedom: unused)
    spin_inertia_kg_m2 : the part of the polar inertia that spins with the rotor
    """

    name: str
    mass_kg: float
    offset_m: float
    transverse_inertia_kg_m2: float = 0.0
    polar_inertia_kg_m2: float = 0.0
    spin_inertia_kg_m2: float = 0.0
    estimate: bool = False


@dataclass(frozen=True)
class Tube:
    """A round tube clamped at s = 0 with a rotational root compliance [rad/(N.m)]."""

    length_m: float
    outer_diameter_m: float
    inner_diameter_m: float
    young_Pa: float
    density_kg_m3: float
    clamp_compliance_rad_N_m: float = 0.0
    elements: int = 8

    @property
    def area_m2(self) -> float:
        return math.pi * (self.outer_diameter_m**2 - self.inner_diameter_m**2) / 4.0

    @property
    def area_moment_m4(self) -> float:
        return math.pi * (self.outer_diameter_m**4 - self.inner_diameter_m**4) / 64.0

    @property
    def EI_N_m2(self) -> float:
        return self.young_Pa * self.area_moment_m4


@dataclass(frozen=True)
class Structure:
    """A supporting structure (module docstring). Matrices on q (n_s,); P (6, n_s); outputs (4, n_s)
    give (theta, psi, u_z0, u_y0): the tip body's rotations and its translations extrapolated to the
    pivot, so that a point of the tip body at distance r ahead of the pivot moves by
    u_z = u_z0 + r theta, u_y = u_y0 - r psi (what the accelerometers on the motor support see)."""

    kind: str
    dof_names: tuple
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G_per_omega: np.ndarray
    P: np.ndarray
    axial: np.ndarray
    outputs: np.ndarray
    theta_index: int
    psi_index: int
    length_m: float = 0.0
    tap_offset_m: float = 0.0      # where a tap hits, beyond the tube end: the heaviest tip body's centre of mass

    @property
    def n(self) -> int:
        return int(self.M.shape[0])


def torsion_spring_structure(length_m: float, inertia_kg_m2: float, polar_inertia_kg_m2: float,
                             stiffness_Nm_rad: tuple, damping_N_m_s_rad: tuple) -> Structure:
    """The thesis's rigid pylon on root springs (eq. 3.35-3.39, 3.86); ``inertia_kg_m2`` = J2p + m_motor L^2."""
    L = float(length_m)
    P = np.array([[0, 0], [0, -L], [L, 0], [0, 0], [1, 0], [0, 1]], dtype=float)      # eq. 3.86
    out = np.zeros((4, 2))
    out[0, 0] = out[1, 1] = 1.0
    return Structure("torsion_spring", ("theta", "psi"), np.eye(2) * float(inertia_kg_m2),
                     np.diag(np.asarray(damping_N_m_s_rad, float)), np.diag(np.asarray(stiffness_Nm_rad, float)),
                     float(polar_inertia_kg_m2) * SKEW, P, L * np.eye(2), out, 0, 1, L, 0.0)


def element_matrices(h: float, EI: float, rhoA: float, rhoI: float):
    """Cubic Hermite beam element on (w1, phi1, w2, phi2): stiffness, mass (translational + rotary)
    and the form int w'^2 ds (the geometric stiffness per unit axial tension)."""
    k = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                              [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    mt = rhoA * h / 420.0 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                      [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    g = 1.0 / (30.0 * h) * np.array([[36, 3 * h, -36, 3 * h], [3 * h, 4 * h * h, -3 * h, -h * h],
                                     [-36, -3 * h, 36, -3 * h], [3 * h, -h * h, -3 * h, 4 * h * h]])
    return k, mt + rhoI * g, g


def _plane(tube: Tube, rotary_inertia: bool):
    """Assembled K, M, A of one plane on the nodal (w_i, phi_i), i = 0..n (root included)."""
    n = int(tube.elements)
    h = tube.length_m / n
    rhoA = tube.density_kg_m3 * tube.area_m2
    rhoI = tube.density_kg_m3 * tube.area_moment_m4 if rotary_inertia else 0.0
    k, m, g = element_matrices(h, tube.EI_N_m2, rhoA, rhoI)
    N = 2 * (n + 1)
    K, M, A = np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
    for e in range(n):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += k
        M[s, s] += m
        A[s, s] += g
    return K, M, A, np.linspace(0.0, tube.length_m, n + 1)


def _plane_basis(tube: Tube, rigid_tube: bool, nodes: np.ndarray) -> tuple[np.ndarray, bool]:
    """Nodal (w_i, phi_i) = T q_plane: w_0 = 0 always; phi_0 free only with a clamp compliance.
    ``rigid_tube``: w_i = s_i phi_0, phi_i = phi_0 (the E -> infinity limit as a constraint)."""
    N = 2 * nodes.size
    compliant = tube.clamp_compliance_rad_N_m > 0.0
    if rigid_tube:
        if not compliant:
            raise ValueError("a rigid tube needs a clamp compliance (a root spring) to move")
        T = np.zeros((N, 1))
        T[0::2, 0] = nodes
        T[1::2, 0] = 1.0
        return T, compliant
    keep = [i for i in range(N) if i != 0 and (i != 1 or compliant)]
    return np.eye(N)[:, keep], compliant


def beam_structure(tube: Tube, bodies: tuple, hub_offset_m: float, propeller_mass_kg: float,
                   propeller_J2_kg_m2: float, damping_ratios: tuple, *, rigid_tube: bool = False,
                   rotary_inertia: bool = True) -> Structure:
    """The clamped tube with rigid tip bodies (module docstring).

    Parameters
    ----------
    tube : the tube and its clamp
    bodies : TipBody at the tube end
    hub_offset_m : propeller centre beyond the tube end along the axis [m]
    propeller_mass_kg, propeller_J2_kg_m2 : for the modal damping only (the model adds the propeller)
    damping_ratios : modal damping ratio of each mode pair, lowest first (the last one repeats)
    rigid_tube, rotary_inertia : verification switches (the rigid limit; the exact Euler-Bernoulli beam)
    """
    Kp, Mp, Ap, nodes = _plane(tube, rotary_inertia)
    T, compliant = _plane_basis(tube, rigid_tube, nodes)
    if compliant:
        Kp[1, 1] += 1.0 / tube.clamp_compliance_rad_N_m              # root rotational spring
    iw, ip = Kp.shape[0] - 2, Kp.shape[0] - 1                       # tube-end deflection and slope
    spin = 0.0
    for b in bodies:
        e = float(b.offset_m)
        Mp[np.ix_([iw, ip], [iw, ip])] += b.mass_kg * np.array([[1.0, e], [e, e * e]])
        Mp[ip, ip] += b.transverse_inertia_kg_m2
        spin += b.spin_inertia_kg_m2
    d = float(hub_offset_m)
    Ap[ip, ip] += d                                                  # rigid link tube end -> hub
    Kq, Mq, Aq = (T.T @ X @ T for X in (Kp, Mp, Ap))
    n1 = T.shape[1]
    z = np.zeros((n1, n1))
    M = np.block([[Mq, z], [z, Mq]])
    K = np.block([[Kq, z], [z, Kq]])
    A = np.block([[Aq, z], [z, Aq]])
    tip_w, tip_p = T[iw], T[ip]                                      # rows: q_plane -> w_L, phi_L
    P = np.zeros((6, 2 * n1))
    P[2, :n1] = tip_w + d * tip_p                                    # u_z = w_L + d theta_L
    P[4, :n1] = tip_p                                                # theta_c
    P[1, n1:] = -(tip_w + d * tip_p)                                 # u_y = -(w_L + d psi_L)
    P[5, n1:] = tip_p                                                # psi_c
    L = tube.length_m
    out = np.zeros((4, 2 * n1))
    out[0, :n1] = tip_p
    out[1, n1:] = tip_p
    out[2, :n1] = tip_w - L * tip_p                                  # u_z(r) = w_L + (r - L) theta
    out[3, n1:] = -(tip_w - L * tip_p)                               # u_y(r) = -(w_L + (r - L) psi)
    ti = int(np.argmax(np.abs(tip_p)))
    G = np.zeros_like(M)
    G += spin * (np.outer(P[4], P[5]) * -1.0 + np.outer(P[5], P[4]))   # Omega J_spin [[0,-1],[1,0]] on (theta, psi)
    Md = np.diag([propeller_mass_kg] * 3 + [0.0, propeller_J2_kg_m2, propeller_J2_kg_m2])
    C = modal_damping(M + P.T @ Md @ P, K, damping_ratios)
    names = tuple(f"{pl}_{k}" for pl in ("pitch", "yaw") for k in _plane_names(T, compliant, rigid_tube, nodes.size))
    tap = max(bodies, key=lambda b: b.mass_kg).offset_m if bodies else 0.0
    return Structure("beam", names, M, C, K, G, P, A, out, ti, n1 + ti, L, float(tap))


def _plane_names(T, compliant, rigid_tube, n_nodes):
    if rigid_tube:
        return ["phi0"]
    names = [f"{q}{i}" for i in range(n_nodes) for q in ("w", "phi")]
    return [n for n in names if n != "w0" and (n != "phi0" or compliant)]


def modal_damping(M: np.ndarray, K: np.ndarray, ratios: tuple) -> np.ndarray:
    """C = M Phi diag(2 zeta omega) Phi^T M with Phi^T M Phi = I; modes sorted by frequency and
    taken in pairs (pitch and yaw of a round tube are degenerate): pair k gets ``ratios[k]``,
    the last ratio repeats."""
    w2, Phi = sla.eigh(K, M)
    w = np.sqrt(np.clip(w2, 0.0, None))
    z = np.array([ratios[min(k // 2, len(ratios) - 1)] for k in range(w.size)], float)
    MP = M @ Phi
    return MP @ np.diag(2.0 * z * w) @ MP.T


def hub_static_compliance(structure: Structure) -> np.ndarray:
    """Static compliance of the pitch plane at the propeller centre: (u_z, theta) per (F_z, M_y) [SI]."""
    Kinv = np.linalg.inv(structure.K)
    R = structure.P[[2, 4]]
    return R @ Kinv @ R.T
