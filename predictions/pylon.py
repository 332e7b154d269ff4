"""Pylon and tip-mass figures derived from the rig description (thesis Sections 3.1.7, 3.8, 4.3, 4.4).

Pure functions and one dataclass. Every figure that ``whirl rig show`` prints
about the pylon comes from here; none is typed into a rig file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PylonFigures", "tube_section", "pylon_figures", "static_tip", "cantilever_tip_mass_frequency_hz"]


@dataclass(frozen=True)
class PylonFigures:
    """Derived pylon figures, SI units.

    Attributes
    ----------
    kind : pylon kind of the rig file
    length_m : L_pylon (pivot to pylon tip, where the motor sits)
    mass_kg : pylon mass
    polar_inertia_kg_m2 : J1^p about its own axis (eq. 4.7)
    transverse_inertia_kg_m2 : J2^p about the pivot (eq. 4.8)
    area_moment_m4 : I of the tube section, pi (D^4 - d^4) / 64 (None for a lumped pylon)
    bending_stiffness_Nm_rad : E I / L of the tube (eq. 4.6), whether or not it is the spring
    stiffness_pitch_Nm_rad, stiffness_yaw_Nm_rad : K_theta, K_psi used by the model (eq. 3.36)
    stiffness_source : "E I / L", "2 k d^2", "rig file" (override or lumped)
    damping_pitch_N_m_s_rad, damping_yaw_N_m_s_rad : C_theta, C_psi (eq. 3.35)
    spring_pitch_N_m, spring_yaw_N_m, spring_distance_m : springs (tube_on_springs only)
    """

    kind: str
    length_m: float
    mass_kg: float
    polar_inertia_kg_m2: float
    transverse_inertia_kg_m2: float
    area_moment_m4: float | None
    bending_stiffness_Nm_rad: float | None
    stiffness_pitch_Nm_rad: float
    stiffness_yaw_Nm_rad: float
    stiffness_source: str
    damping_pitch_N_m_s_rad: float
    damping_yaw_N_m_s_rad: float
    young_Pa: float | None = None
    spring_pitch_N_m: float | None = None
    spring_yaw_N_m: float | None = None
    spring_distance_m: float | None = None


def tube_section(outer_diameter_m: float, inner_diameter_m: float) -> tuple[float, float]:
    """Area [m^2] and second moment of area [m^4] of a circular tube."""
    D, d = outer_diameter_m, inner_diameter_m
    return math.pi * (D**2 - d**2) / 4.0, math.pi * (D**4 - d**4) / 64.0


def pylon_figures(pylon) -> PylonFigures:
    """Derived figures of the rig's ``pylon`` section (a validated mapping)."""
    kind = pylon["kind"]
    L = float(pylon["length_m"])
    if kind == "lumped":
        return PylonFigures(
            kind=kind, length_m=L, mass_kg=0.0,
            polar_inertia_kg_m2=float(pylon["polar_inertia_kg_m2"]),
            transverse_inertia_kg_m2=float(pylon["inertia_kg_m2"]),
            area_moment_m4=None, bending_stiffness_Nm_rad=None,
            stiffness_pitch_Nm_rad=float(pylon["stiffness_pitch_Nm_rad"]),
            stiffness_yaw_Nm_rad=float(pylon["stiffness_yaw_Nm_rad"]),
            stiffness_source="rig file",
            damping_pitch_N_m_s_rad=float(pylon["damping_pitch_N_m_s_rad"]),
            damping_yaw_N_m_s_rad=float(pylon["damping_yaw_N_m_s_rad"]),
        )
    D, d = float(pylon["outer_diameter_m"]), float(pylon["inner_diameter_m"])
    E, rho = float(pylon["material"]["young_Pa"]), float(pylon["material"]["density_kg_m3"])
    area, inertia = tube_section(D, d)
    mass = rho * area * L
    Ro2, Ri2 = (D / 2) ** 2, (d / 2) ** 2
    J1p = 0.5 * mass * (Ro2 + Ri2)                                   # eq. 4.7
    J2p = mass * (3.0 * (Ro2 + Ri2) + L**2) / 12.0 + mass * (L / 2) ** 2   # eq. 4.8 (about the pivot)
    EI_L = E * inertia / L                                           # eq. 4.6
    kp = ky = dist = None
    if kind == "clamped_tube":
        Kp = Ky = EI_L
        source = "E I / L"
    elif kind == "tube_on_springs":
        # K = 2 k d^2 (eq. 4.12-4.14): two springs per plane at distance d from the pivot.
        # The thesis's "18.23 N.m/rad for k = 500 N/m" is 2 k L^2; we follow its stated geometry d = L/2.
        dist = float(pylon["spring_position_fraction"]) * L
        kp, ky = float(pylon["spring_pitch_N_m"]), float(pylon["spring_yaw_N_m"])
        Kp, Ky = 2.0 * kp * dist**2, 2.0 * ky * dist**2
        source = "2 k d^2"
    else:  # pragma: no cover - schema prevents it
        raise ValueError(f"unknown pylon kind {kind!r}")
    if pylon.get("stiffness_pitch_Nm_rad") is not None:
        Kp, source = float(pylon["stiffness_pitch_Nm_rad"]), "rig file"
    if pylon.get("stiffness_yaw_Nm_rad") is not None:
        Ky, source = float(pylon["stiffness_yaw_Nm_rad"]), "rig file"
    return PylonFigures(
        kind=kind, length_m=L, mass_kg=mass, polar_inertia_kg_m2=J1p, transverse_inertia_kg_m2=J2p,
        area_moment_m4=inertia, bending_stiffness_Nm_rad=EI_L,
        stiffness_pitch_Nm_rad=Kp, stiffness_yaw_Nm_rad=Ky, stiffness_source=source,
        damping_pitch_N_m_s_rad=float(pylon["damping_pitch_N_m_s_rad"]),
        damping_yaw_N_m_s_rad=float(pylon["damping_yaw_N_m_s_rad"]),
        young_Pa=E, spring_pitch_N_m=kp, spring_yaw_N_m=ky, spring_distance_m=dist,
    )


def static_tip(EI_N_m2: float, length_m: float, tip_force_N: float, tip_moment_Nm: float) -> tuple[float, float]:
    """Static tip deflection [m] and rotation [rad] of a cantilever (eq. 3.157 / C.13).

    delta = F L^3 / (3 E I) + M0 L^2 / (2 E I),  theta = F L^2 / (2 E I) + M0 L / (E I).
    """
    L = length_m
    delta = tip_force_N * L**3 / (3 * EI_N_m2) + tip_moment_Nm * L**2 / (2 * EI_N_m2)
    theta = tip_force_N * L**2 / (2 * EI_N_m2) + tip_moment_Nm * L / EI_N_m2
    return delta, theta


def cantilever_tip_mass_frequency_hz(EI_N_m2: float, length_m: float, tip_mass_kg: float, beam_mass_kg: float) -> float:
    """First bending frequency of a cantilever with a tip mass (eq. 4.9, Reyes et al.)."""
    return math.sqrt(3 * EI_N_m2 / (length_m**3 * (tip_mass_kg + 0.2409 * beam_mass_kg))) / (2 * math.pi)
