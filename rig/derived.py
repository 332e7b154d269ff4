"""Derived figures of a rig: everything ``whirl rig show`` prints that is not typed in the rig file.

Thesis references: pylon mass and inertias eq. 4.7-4.8, K = E I / L eq. 4.6,
springs K = 2 k d^2 eq. 4.14, static tip deflection/rotation eq. 3.157 with
F = (m_motor + m_prop) g and M0 = m_prop g L_motor (eq. 4.4), inertia ratio
J1 / J2p eq. 4.5, uncoupled pitch/yaw frequency eq. 4.9, propeller J1 and J2
eq. 3.50-3.51.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..predictions.pylon import cantilever_tip_mass_frequency_hz, pylon_figures, static_tip

__all__ = ["DerivedFigures", "derived_figures"]


@dataclass(frozen=True)
class DerivedFigures:
    pylon_kind: str
    pylon_length_m: float
    pylon_mass_kg: float
    pylon_polar_inertia_J1p_kg_m2: float
    pylon_transverse_inertia_J2p_kg_m2: float
    pylon_area_moment_m4: float | None
    pylon_bending_stiffness_EI_over_L_Nm_rad: float | None
    stiffness_pitch_Nm_rad: float
    stiffness_yaw_Nm_rad: float
    stiffness_source: str
    spring_pitch_N_m: float | None
    spring_yaw_N_m: float | None
    spring_distance_m: float | None
    static_tip_deflection_m: float | None
    static_tip_rotation_deg: float | None
    spring_static_rotation_deg: float | None
    propeller_mass_kg: float
    propeller_blade_mass_kg: float
    propeller_hub_mass_kg: float
    propeller_J1_kg_m2: float
    propeller_J2_kg_m2: float
    inertia_ratio_J1_over_J2p: float | None
    pitch_inertia_about_pivot_kg_m2: float
    uncoupled_frequency_hz: float
    cantilever_tip_mass_frequency_hz: float | None
    whirl_backward_hz_no_aero: float
    whirl_forward_hz_no_aero: float
    structural_model: str = "torsion_spring"
    beam_tip_mass_kg: float | None = None
    beam_hub_offset_m: float | None = None
    beam_first_frequency_hz: float | None = None
    beam_static_hub_deflection_m: float | None = None
    beam_static_hub_rotation_deg: float | None = None
    beam_backward_hz_no_aero: float | None = None
    beam_forward_hz_no_aero: float | None = None

    def to_json(self) -> dict:
        return asdict(self)


def derived_figures(rig) -> DerivedFigures:
    """Compute the derived figures of a validated rig description."""
    from ..predictions.geometry import propeller_inertia, rotor_from_rig

    py = pylon_figures(rig.pylon)
    inertia = propeller_inertia(rotor_from_rig(rig))
    g = float(rig.air.gravity_m_s2)
    m_motor = float(rig.motor.mass_kg)
    L = py.length_m
    delta = theta = spring_rot = f_cant = None
    if py.area_moment_m4 is not None:
        EI = py.young_Pa * py.area_moment_m4
        F = (m_motor + inertia.mass_kg) * g                       # eq. 3.157 with the tip load of Section 4.2.1
        M0 = inertia.mass_kg * g * float(rig.motor.length_m)      # eq. 4.4
        delta, th = static_tip(EI, L, F, M0)
        theta = math.degrees(th)
        f_cant = cantilever_tip_mass_frequency_hz(EI, L, m_motor + inertia.mass_kg, py.mass_kg)
    if py.kind == "tube_on_springs":
        # weight moment about the pivot carried by the pitch springs (Fig. 4.26): theta = M / K
        m_w = (m_motor + inertia.mass_kg) * g * L + py.mass_kg * g * L / 2
        spring_rot = math.degrees(m_w / py.stiffness_pitch_Nm_rad)
    I = inertia.J2_kg_m2 + inertia.mass_kg * L**2 + py.transverse_inertia_kg_m2 + m_motor * L**2
    K = py.stiffness_pitch_Nm_rad
    omega = float(rig.operating.rotor_speed_rpm) * 2 * math.pi / 60
    J = inertia.J1_kg_m2 + py.polar_inertia_kg_m2
    root = math.sqrt((J * omega) ** 2 + 4 * I * K)
    wb, wf = (-J * omega + root) / (2 * I), (J * omega + root) / (2 * I)
    return DerivedFigures(
        pylon_kind=py.kind, pylon_length_m=L, pylon_mass_kg=py.mass_kg,
        pylon_polar_inertia_J1p_kg_m2=py.polar_inertia_kg_m2,
        pylon_transverse_inertia_J2p_kg_m2=py.transverse_inertia_kg_m2,
        pylon_area_moment_m4=py.area_moment_m4,
        pylon_bending_stiffness_EI_over_L_Nm_rad=py.bending_stiffness_Nm_rad,
        stiffness_pitch_Nm_rad=py.stiffness_pitch_Nm_rad, stiffness_yaw_Nm_rad=py.stiffness_yaw_Nm_rad,
        stiffness_source=py.stiffness_source,
        spring_pitch_N_m=py.spring_pitch_N_m, spring_yaw_N_m=py.spring_yaw_N_m, spring_distance_m=py.spring_distance_m,
        static_tip_deflection_m=delta, static_tip_rotation_deg=theta, spring_static_rotation_deg=spring_rot,
        propeller_mass_kg=inertia.mass_kg, propeller_blade_mass_kg=inertia.blade_mass_kg,
        propeller_hub_mass_kg=inertia.hub_mass_kg,
        propeller_J1_kg_m2=inertia.J1_kg_m2, propeller_J2_kg_m2=inertia.J2_kg_m2,
        inertia_ratio_J1_over_J2p=(inertia.J1_kg_m2 / py.transverse_inertia_kg_m2
                                   if py.transverse_inertia_kg_m2 > 0 else None),
        pitch_inertia_about_pivot_kg_m2=I,
        uncoupled_frequency_hz=math.sqrt(K / I) / (2 * math.pi),
        cantilever_tip_mass_frequency_hz=f_cant,
        whirl_backward_hz_no_aero=wb / (2 * math.pi), whirl_forward_hz_no_aero=wf / (2 * math.pi),
        **_beam_figures(rig, inertia, omega, g),
    )


def _beam_figures(rig, inertia, omega: float, g: float) -> dict:
    """The beam model's figures (pylon.model: beam): tip mass, hub offset, first frequency (rotor still),
    static hub deflection and rotation under the weights of the tip bodies and the propeller (exact for the
    finite elements), and the whirl frequencies at rotor speed without aerodynamics."""
    from ..predictions.model import build_model

    if rig.pylon.get("model") != "beam":
        return {}
    m = build_model(rig, flexible=False, aero=False)
    st = m.structure
    M0, _, K = m.core.structural(0.0)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M0, K)).real)
    # weight: generalised forces of g on every mass (the pitch plane's translations), q = K^-1 Q
    Q = M0 @ _pitch_translation(m.core, rig)
    q = np.linalg.solve(K, -g * Q)
    hub = st.P @ q
    lam = np.linalg.eigvals(m.state_space(0.0, omega).A)
    f = np.sort(lam.imag[lam.imag > 1e-6]) / (2 * math.pi)
    bodies = m.core.support
    return {"structural_model": "beam",
            "beam_tip_mass_kg": float(rig.motor.mass_kg),
            "beam_hub_offset_m": float(rig.motor.length_m),
            "beam_first_frequency_hz": float(math.sqrt(max(w2[0], 0.0)) / (2 * math.pi)),
            "beam_static_hub_deflection_m": float(abs(hub[2])),
            "beam_static_hub_rotation_deg": float(abs(math.degrees(hub[4]))),
            "beam_backward_hz_no_aero": float(f[0]) if f.size else None,
            "beam_forward_hz_no_aero": float(f[1]) if f.size > 1 else None} if bodies is not None else {}


def _pitch_translation(core, rig) -> np.ndarray:
    """q of a unit rigid translation of everything along z1 (pitch plane): w_i = 1, phi_i = 0 (the weight's
    direction); its product with M gives the generalised weight forces."""
    names = core.structure.dof_names
    return np.array([1.0 if n.startswith("pitch_w") else 0.0 for n in names])
