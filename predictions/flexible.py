"""The flexible-blade whirl-flutter model of de Gaudemaris (thesis Chapter 3, Appendix A).

Assembly of the blade structure (:mod:`.blade_structure`), the blade aerodynamics
(:mod:`.blade_aero`), the propeller centre and the pylon, reduction to the retained
coordinates with P_tot (eq. 3.86-3.96), and the multi-blade transformation
(:mod:`.mbc`, eq. 3.97-3.117) to a time-invariant system.

Coordinates
-----------
y_c = (q_1, t_1, ..., q_N, t_N, u_c, theta_c) (eq. 3.16) -> y = (blades..., theta, psi)
with u_c = (0, -L psi, L theta), theta_c = (0, theta, psi) (eq. 3.84-3.86) ->
xi = (xi^1, ..., xi^{n_b}, theta, psi) (eq. 3.106). The model's generalised
coordinates are xi; ``theta_index`` and ``psi_index`` are the last two.

What is rebuilt when
--------------------
Once per rig (:func:`build_flexible_model`): shape functions, blade sections and all
structural integrals (per unit Omega / Omega^2). Per rotor speed (cached): the
structural matrices scaled and MBC-transformed. Per airspeed: the BEMT inflow, the
blade aerodynamic matrices (one quadrature over the stations) and their MBC transform.

Decisions (see also the module notes of blade_structure, blade_aero and rigid)
-----------------------------------------------------------------------------
* Steady-load terms at the centre follow the rigid-blade model exactly (rigid.py):
  T3 rotates the total steady force and the total steady moment (shaft torque) with the
  tilt, -Lambda_F theta_c and -Lambda_M theta_c, and K_a^stat (3.96) uses f_cx = F_x1 = -T,
  so that a follower thrust through the pivot exerts no moment. With
  ``aero.thrust_stiffness: false`` the steady-force rotation goes with K_a^stat, as there.
* The blade-level steady-load terms of A.7 (rotation of f_stat and m_stat with the section,
  moment arm u x f_stat) are always kept: they are the blade's own follower loads.
* The propeller-centre inertia M^d uses the propeller's m, J1, J2 of eq. 3.47-3.51
  (``geometry.propeller_inertia``), exactly as the rigid model; the blade-centre coupling
  blocks come from the same blade sections.
* The blade-level matrices are assembled at azimuth ``azimuth`` (default 0); the MBC result
  does not depend on it for N >= 3 (tested to 1e-9).
* ``rotation: cw_from_front`` is treated as the rigid model does (same equations; the
  direction labels are swapped by ``base.whirl``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..base.errors import ModelError
from .blade_aero import blade_aero
from .blade_structure import BladeDamping, BladeStructure, blade_structure, centre_matrices, skew
from .mbc import MBC, transform_second_order
from .rigid import blade_rotation
from .sections import SteadyInflow
from .shape_functions import ShapeFunctions
from .structure import Structure, torsion_spring_structure

__all__ = ["FlexibleBladeModel", "PropellerParts", "PROPELLER_SECTIONS", "build_flexible_model", "propeller_parts",
           "flexible_from_parts"]


def _p6(alpha: float) -> np.ndarray:
    P = blade_rotation(alpha)
    out = np.zeros((6, 6))
    out[:3, :3] = P
    out[3:, 3:] = P
    return out


@dataclass
class FlexibleBladeModel:
    """Flexible blades + propeller centre + pylon, after MBC (N >= 3).

    Parameters
    ----------
    blade : per-blade structural matrices (:func:`~.blade_structure.blade_structure`)
    n_blades : N (>= 3)
    length_m : pylon length L (pivot to propeller centre, eq. 3.84-3.86)
    propeller_mass_kg, J1_kg_m2, J2_kg_m2 : propeller centre inertia (eq. 3.47, 3.50-3.51)
    pylon_inertia_kg_m2 : J2^p + m_motor L^2 (eq. 3.39)
    pylon_polar_inertia_kg_m2 : J1^p (eq. 3.37)
    stiffness_Nm_rad, damping_N_m_s_rad : (K_theta, K_psi), (C_theta, C_psi) (eq. 3.35-3.36)
    inflow_fn : (v, omega) -> SteadyInflow at ``blade.r_m`` (the BEMT), or None
    thrust_stiffness : K_a^stat and the steady-force rotation (eq. 3.96, A.13)
    prestress : centrifugal stiffening K_p (eq. 3.70); False for the thesis's "without prestress" maps
    support : the supporting structure (:mod:`.structure`); None: the thesis's torsion spring from the
        pylon fields above. Its coordinates replace (theta, psi) at the end of y.
    aero_fn : blade aerodynamics ``(inflow, blade, v, omega) -> BladeAero``; None: quasi-steady ``blade_aero``
    """

    blade: BladeStructure
    n_blades: int
    length_m: float
    propeller_mass_kg: float
    J1_kg_m2: float
    J2_kg_m2: float
    pylon_inertia_kg_m2: float
    pylon_polar_inertia_kg_m2: float
    stiffness_Nm_rad: tuple
    damping_N_m_s_rad: tuple
    inflow_fn: Callable[[float, float], SteadyInflow] | None = None
    thrust_stiffness: bool = True
    prestress: bool = True
    support: Structure | None = None
    aero_fn: Callable | None = None
    name: str = "flexible-blade"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self.n_blades < 3:
            raise ModelError(f"the flexible-blade model needs N >= 3 blades for the multi-blade transformation "
                             f"(got {self.n_blades}); use --rigid-blades")
        if self.support is None:
            L = self.length_m
            self.support = torsion_spring_structure(L, self.pylon_inertia_kg_m2, self.pylon_polar_inertia_kg_m2,
                                                    self.stiffness_Nm_rad, self.damping_N_m_s_rad)
        st = self.support
        self.mbc = MBC(self.n_blades, self.blade.n_per_blade, st.n)
        nb = self.blade.n_per_blade
        nc = self.n_blades * nb
        self.n_y = nc + st.n
        names = self.mbc.names(self.blade.shapes.names(), list(st.dof_names))
        self.dof_names = tuple(names)
        self.theta_index = nc + st.theta_index
        self.psi_index = nc + st.psi_index
        self.pylon_indices = tuple(range(nc, self.n_y))
        self._Md, self._Gd = centre_matrices(self.propeller_mass_kg, self.J1_kg_m2, self.J2_kg_m2)
        Ptot = np.zeros((nc + 6, nc + st.n))
        Ptot[:nc, :nc] = np.eye(nc)
        Ptot[nc:, nc:] = st.P
        self._Ptot = Ptot

    @property
    def n_dof(self) -> int:
        return self.n_y

    # -- y_c space (eq. 3.43-3.72), before P_tot and MBC ---------------------------------
    def centre_structural_yc(self, omega_rad_s: float, azimuth: float = 0.0):
        """Propeller structural matrices in y_c: M_c, G_c (total velocity terms incl. dM/dt), N_c,
        K_c (elastic + prestress), C_c (blade damping). Eq. 3.43, 3.55, 3.61, 3.66, 3.69, 3.71."""
        bs, N = self.blade, self.n_blades
        nb = bs.n_per_blade
        n = N * nb + 6
        c = slice(N * nb, n)
        om = float(omega_rad_s)
        M = np.zeros((n, n))
        G = np.zeros((n, n))
        Nm = np.zeros((n, n))
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        Kb = bs.K + (om**2 * bs.Kp_per_omega2 if self.prestress else 0.0)
        for k in range(N):
            b = slice(k * nb, (k + 1) * nb)
            P6 = _p6(azimuth + 2.0 * np.pi * k / N)
            M[b, b] = bs.M
            M[b, c] = bs.XM @ P6.T
            M[c, b] = P6 @ bs.XM.T
            G[b, b] = om * bs.G_per_omega
            G[b, c] = om * bs.XG_per_omega @ P6.T
            G[c, b] = om * P6 @ bs.YG_per_omega
            Nm[b, b] = om**2 * bs.N_per_omega2
            Nm[c, b] = om**2 * P6 @ bs.YN_per_omega2
            K[b, b] = Kb
            C[b, b] = bs.C
        M[c, c] = self._Md
        G[c, c] = om * self._Gd
        return M, G, Nm, K, C

    def pylon_matrices(self, omega_rad_s: float):
        """Supporting structure blocks (eq. 3.35-3.39 for the torsion spring) on its coordinates."""
        st = self.support
        return st.M, omega_rad_s * st.G_per_omega, st.C, st.K

    def structural_y(self, omega_rad_s: float, azimuth: float = 0.0):
        """Time-dependent y-space matrices (eq. 3.88-3.93): M(t), C + G(t), K + K_p + N(t)."""
        M, G, Nm, K, C = self.centre_structural_yc(omega_rad_s, azimuth)
        Pt = self._Ptot
        Ms, Gs, Cs, Ks = self.pylon_matrices(omega_rad_s)
        fix = slice(self.n_y - self.support.n, self.n_y)
        My = Pt.T @ M @ Pt
        Cy = Pt.T @ (C + G) @ Pt
        Ky = Pt.T @ (K + Nm) @ Pt
        My[fix, fix] += Ms
        Cy[fix, fix] += Cs + Gs
        Ky[fix, fix] += Ks
        return My, Cy, Ky

    def aero_yc(self, v_m_s: float, omega_rad_s: float, inflow: SteadyInflow, azimuth: float = 0.0):
        """Aerodynamic generalised-force Jacobians in y_c: F = A_d y_c' + A_s y_c (eq. 3.78-3.82 before the
        sign of 3.80), and the total steady force (3,) and moment (3,) at the centre in R2."""
        bs, N = self.blade, self.n_blades
        nb = bs.n_per_blade
        n = N * nb + 6
        c = slice(N * nb, n)
        ba = (self.aero_fn or blade_aero)(inflow, bs, v_m_s, omega_rad_s)
        lam_v = skew([float(v_m_s), 0.0, 0.0])
        Ad = np.zeros((n, n))
        As = np.zeros((n, n))
        F = np.zeros(3)
        Mst = np.zeros(3)
        for k in range(N):
            b = slice(k * nb, (k + 1) * nb)
            alpha = azimuth + 2.0 * np.pi * k / N
            P6 = _p6(alpha)
            P = P6[:3, :3]
            # damping: T2 C_n + T2 K_n T1 (eq. 3.78, A.1)
            Ad[b, b] = ba.C_bb
            Ad[b, c] = ba.K_bl @ P6.T
            Ad[c, b] = P6 @ ba.C_cb
            Ad[c, c] += P6 @ ba.K_cl @ P6.T
            # stiffness: T2 K_n T0 + T3 (A.13): nu gets -P^T Lambda_v theta_c
            T0c = np.zeros((6, 6))
            T0c[:3, 3:] = -P.T @ lam_v
            As[b, b] = ba.K_bb
            As[b, c] = ba.K_bl @ T0c
            As[c, b] = P6 @ ba.K_cb
            As[c, c] += P6 @ ba.K_cl @ T0c
            F += P @ ba.l_c
            Mst += P @ ba.l_d
        # T3: the steady force and moment turn with the propeller plane (rigid.py decision)
        As[c, c][:3, 3:] -= skew(F)
        As[c, c][3:, 3:] -= skew(Mst)
        if not self.thrust_stiffness:
            As[c, c][:3, 3:] += skew(F)
        return Ad, As, F, Mst

    def aero_y(self, v_m_s: float, omega_rad_s: float, inflow: SteadyInflow | None = None, azimuth: float = 0.0):
        """Left-hand-side aerodynamic matrices in y (eq. 3.94-3.96): C_a(t), K_a(t), and the steady force."""
        if inflow is None:
            if self.inflow_fn is None:
                raise ModelError("no inflow: give one or build the model with an inflow function (BEMT)")
            inflow = self.inflow_fn(v_m_s, omega_rad_s)
        Ad, As, F, _ = self.aero_yc(v_m_s, omega_rad_s, inflow, azimuth)
        Pt = self._Ptot
        Ca = -Pt.T @ Ad @ Pt
        Ka = -Pt.T @ As @ Pt
        if self.thrust_stiffness:
            fix = slice(self.n_y - self.support.n, self.n_y)
            Ka[fix, fix] -= F[0] * self.support.axial      # -K_a^stat, f_cx = F_x1 = -T (eq. 3.95-3.96; structure.py)
        return Ca, Ka, F

    # -- after MBC (the model interface of predictions.model) ------------------------------
    def structural(self, omega_rad_s: float, azimuth: float = 0.0):
        """M_MBC, C_MBC, K_MBC of the structure (eq. 3.109-3.111 without aerodynamics)."""
        key = (float(omega_rad_s), float(azimuth))
        hit = self._cache.get(key)
        if hit is None:
            My, Cy, Ky = self.structural_y(omega_rad_s, azimuth)
            T, Td, Tdd = self.mbc.matrices(azimuth, omega_rad_s)
            hit = transform_second_order(T, Td, Tdd, My, Cy, Ky)
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def aero(self, v_m_s: float, omega_rad_s: float, inflow: SteadyInflow | None = None, azimuth: float = 0.0):
        """C_a and K_a after MBC: T^T C_a T and T^T (K_a T + C_a T') (eq. 3.110-3.111), and the steady force."""
        Ca, Ka, F = self.aero_y(v_m_s, omega_rad_s, inflow, azimuth)
        T, Td, _ = self.mbc.matrices(azimuth, omega_rad_s)
        TtCa = T.T @ Ca
        return TtCa @ T, T.T @ Ka @ T + TtCa @ Td, F

    def mbc_matrices(self, omega_rad_s: float, azimuth: float = 0.0):
        """T, T', T'' at an azimuth (for mode reconstruction, Section 3.7)."""
        return self.mbc.matrices(azimuth, omega_rad_s)


def flexible_from_parts(sections, shapes: ShapeFunctions, damping: BladeDamping, **kw) -> FlexibleBladeModel:
    """A flexible model from blade sections and shape functions (tests, studies)."""
    return FlexibleBladeModel(blade=blade_structure(sections, shapes, damping), **kw)


@dataclass(frozen=True)
class PropellerParts:
    """What the whirl models need from the propeller, computed once per propeller description:
    the rotor, its centre inertia, the per-blade structure (None for the rigid-blade model)
    and the BEMT inflow function."""

    rotor: object
    inertia: object
    blade: BladeStructure | None
    inflow_fn: Callable
    prestress: bool


PROPELLER_SECTIONS = ("propeller", "model", "aero", "air")   # rig sections the parts depend on


def propeller_parts(rig, *, basis: str = "jacobi", prestress: bool | None = None, rotor=None,
                    structure: bool = True) -> PropellerParts:
    """Rotor, inertia, blade structure (once per rig, eq. 3.44-3.72) and the inflow function.

    ``rotor``: the rig's rotor if already built; ``structure=False``: no blade structure (the
    rigid-blade model's parts)."""
    from .geometry import blade_sections, gauss_stations, propeller_inertia, rotor_from_rig
    from .bemt import inflow_function

    rotor = rotor_from_rig(rig) if rotor is None else rotor
    n = int(rig.model.quadrature_points)
    r, _ = gauss_stations(rotor.r_root_m, rotor.radius_m, n)
    if not structure:
        return PropellerParts(rotor, propeller_inertia(rotor), None, inflow_function(rig, rotor, r), False)
    if rotor.n_blades < 3:
        raise ModelError(f"the flexible-blade model needs N >= 3 blades (rig has {rotor.n_blades}); use --rigid-blades")
    sections = blade_sections(rotor, r)
    shapes = ShapeFunctions.from_rig(rig, basis=basis)
    bd = rig.propeller.blade_damping
    damping = BladeDamping(float(bd.traction_N_s_m2), float(bd.flexion_N_s_m2), float(bd.torsion_N_s))
    if prestress is None:
        prestress = bool(getattr(rig.model, "prestress", True))
    return PropellerParts(rotor, propeller_inertia(rotor), blade_structure(sections, shapes, damping),
                          inflow_function(rig, rotor, r), bool(prestress))


def build_flexible_model(rig, *, basis: str = "jacobi", prestress: bool | None = None,
                         parts: PropellerParts | None = None) -> FlexibleBladeModel:
    """The flexible-blade model of a rig (the default of ``whirl predict``).

    Everything that does not depend on the operating point is computed here, once.
    ``parts`` (from :func:`propeller_parts`) may be passed to reuse the propeller of another
    rig that differs only outside ``PROPELLER_SECTIONS`` (e.g. a pylon stiffness map).
    """
    from .inputs import aero_options, structure_parts
    from .unsteady import blade_aero_fn

    if parts is None:
        parts = propeller_parts(rig, basis=basis, prestress=prestress)
    sp = structure_parts(rig, parts.inertia.mass_kg, parts.inertia.J2_kg_m2)
    opts = aero_options(rig)
    py = sp.inputs.figures
    L = py.length_m
    return FlexibleBladeModel(
        blade=parts.blade,
        n_blades=parts.rotor.n_blades,
        length_m=L,
        propeller_mass_kg=parts.inertia.mass_kg,
        J1_kg_m2=parts.inertia.J1_kg_m2,
        J2_kg_m2=parts.inertia.J2_kg_m2,
        pylon_inertia_kg_m2=py.transverse_inertia_kg_m2 + float(rig.motor.mass_kg) * L**2,
        pylon_polar_inertia_kg_m2=py.polar_inertia_kg_m2,
        stiffness_Nm_rad=(py.stiffness_pitch_Nm_rad, py.stiffness_yaw_Nm_rad),
        damping_N_m_s_rad=(py.damping_pitch_N_m_s_rad, py.damping_yaw_N_m_s_rad),
        inflow_fn=parts.inflow_fn,
        thrust_stiffness=opts.thrust_stiffness,
        prestress=parts.prestress if prestress is None else bool(prestress),
        support=sp.structure,
        aero_fn=blade_aero_fn(opts.unsteady_lift),
    )
