"""Typed, frozen inputs of the physics, built once from a validated rig (the one adapter).

The physics modules below this one take these types, never the rig mapping. Each
``*_SECTIONS`` tuple names the rig sections an input depends on, so that a study that
changes only other sections can reuse what was built (``PropellerParts`` in
``flexible.py``, :class:`StructureParts` here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .pylon import PylonFigures, pylon_figures
from .structure import Structure, TipBody, Tube, beam_structure, torsion_spring_structure

__all__ = ["RotorSource", "rotor_source", "resolve_data_file", "PylonInputs", "AeroOptions", "StructureParts",
           "STRUCTURE_SECTIONS", "pylon_inputs", "aero_options",
           "build_structure", "structure_parts", "thesis_damping_ratio"]

STRUCTURE_SECTIONS = ("pylon", "motor")       # rig sections the structure depends on (with the propeller inertia)


@dataclass(frozen=True)
class PylonInputs:
    """The pylon as the structural models need it. SI units.

    model : "torsion_spring" (thesis) or "beam"
    figures : the thesis's derived figures (K = E I / L, J1p, J2p, C_theta, ...), eq. 4.6-4.8
    motor_mass_kg : everything at the tip except the propeller (Table 4.1)
    hub_offset_m : propeller centre beyond the tube end (L_motor, eq. 4.4)
    tube : the finite-element tube (beam; None for a lumped or spring-held pylon)
    bodies : tip bodies (beam)
    damping_ratios : (first pair, higher modes) or None entries (from C_theta)
    """

    model: str
    figures: PylonFigures
    motor_mass_kg: float
    hub_offset_m: float
    tube: Tube | None
    bodies: tuple
    damping_ratios: tuple


@dataclass(frozen=True)
class AeroOptions:
    """Aerodynamic options of the whirl models: ``enabled``, ``thrust_stiffness`` (K_a^stat, eq. 3.96),
    ``unsteady_lift`` ("quasi_steady" or "theodorsen", :mod:`.unsteady`)."""

    enabled: bool = True
    thrust_stiffness: bool = True
    unsteady_lift: str = "quasi_steady"


def aero_options(rig) -> AeroOptions:
    a = rig.aero
    return AeroOptions(bool(a.enabled), bool(a.thrust_stiffness), str(a.get("unsteady_lift") or "quasi_steady"))


def pylon_inputs(rig) -> PylonInputs:
    """The rig's ``pylon`` and ``motor`` sections as :class:`PylonInputs`."""
    py = rig.pylon
    fig = pylon_figures(py)
    model = str(py.get("model") or "torsion_spring")
    tube, bodies = None, ()
    if model == "beam":
        m = py.material
        tube = Tube(float(py.length_m), float(py.outer_diameter_m), float(py.inner_diameter_m), float(m.young_Pa),
                    float(m.density_kg_m3), float(py.clamp_compliance_rad_N_m), int(py.elements))
        if py.get("tip_bodies"):
            bodies = tuple(TipBody(str(b.name), float(b.mass_kg), float(b.offset_m), float(b.transverse_inertia_kg_m2),
                                   float(b.polar_inertia_kg_m2), float(b.spin_inertia_kg_m2), bool(b.estimate))
                           for b in py.tip_bodies)
        else:   # the thesis's placement: the whole tip mass as a point at the tube end
            bodies = (TipBody("motor (point mass at the tube end)", float(rig.motor.mass_kg), 0.0),)
    ratios = (py.get("modal_damping_ratio_1"), py.get("modal_damping_ratio_2"))
    return PylonInputs(model, fig, float(rig.motor.mass_kg), float(rig.motor.length_m), tube, bodies,
                       tuple(None if r is None else float(r) for r in ratios))


def thesis_damping_ratio(inp: PylonInputs, propeller_mass_kg: float, J2_kg_m2: float) -> float:
    """zeta = C_theta / (2 sqrt(K I)) of the torsion-spring model, I = J2 + m L^2 + J2p + m_motor L^2
    (1.55 % for the thesis's demonstrator)."""
    f = inp.figures
    L = f.length_m
    inertia = J2_kg_m2 + propeller_mass_kg * L**2 + f.transverse_inertia_kg_m2 + inp.motor_mass_kg * L**2
    return f.damping_pitch_N_m_s_rad / (2.0 * math.sqrt(f.stiffness_pitch_Nm_rad * inertia))


def build_structure(inp: PylonInputs, propeller_mass_kg: float, J2_kg_m2: float) -> Structure:
    """The supporting structure of ``inp`` (the propeller's mass and J2 only set the beam's modal damping)."""
    f = inp.figures
    if inp.model != "beam":
        L = f.length_m
        return torsion_spring_structure(L, f.transverse_inertia_kg_m2 + inp.motor_mass_kg * L**2,
                                        f.polar_inertia_kg_m2, (f.stiffness_pitch_Nm_rad, f.stiffness_yaw_Nm_rad),
                                        (f.damping_pitch_N_m_s_rad, f.damping_yaw_N_m_s_rad))
    z1, z2 = inp.damping_ratios
    if z1 is None:
        z1 = thesis_damping_ratio(inp, propeller_mass_kg, J2_kg_m2)
    if z2 is None:
        z2 = z1
    return beam_structure(inp.tube, inp.bodies, inp.hub_offset_m, propeller_mass_kg, J2_kg_m2, (z1, z2))


@dataclass(frozen=True)
class StructureParts:
    """The structure of a rig, built once: reusable by every rig whose ``STRUCTURE_SECTIONS`` and
    propeller inertia are the same (the key)."""

    key: tuple
    inputs: PylonInputs
    structure: Structure


def structure_parts(rig, propeller_mass_kg: float, J2_kg_m2: float) -> StructureParts:
    inp = pylon_inputs(rig)
    key = (repr(rig.pylon), repr(rig.motor), float(propeller_mass_kg), float(J2_kg_m2))
    return StructureParts(key, inp, build_structure(inp, propeller_mass_kg, J2_kg_m2))


@dataclass(frozen=True)
class RotorSource:
    """The propeller section of a rig, typed, with its data files resolved (``geometry.rotor_from_source``).

    rig_file : the rig file (for messages); geometry_path, polar_path : resolved data files (None: not used);
    linear_airfoil : (lift slope [1/rad], zero-lift angle [rad], Cd, Cm) of a ``linear`` airfoil;
    material : (E [Pa], G [Pa] or None, density [kg/m3], Poisson or None, name) of ``geometry.Material``
    (G from eq. 3.68 when only Poisson's ratio is given); beam : the fields of ``geometry.UniformBeam``
    (a blade given by its section properties).
    """

    rig_file: str
    name: str
    n_blades: int
    radius_m: float
    hub_radius_m: float
    hub_inner_diameter_m: float
    hub_thickness_m: float
    hub_density_kg_m3: float
    c3d: float | None
    blade_kind: str
    polar_path: Path | None = None
    linear_airfoil: tuple | None = None
    geometry_path: Path | None = None
    pitch_m: float | None = None
    material: tuple | None = None
    beam: tuple | None = None
    twist_mode: str = "table"


def rotor_source(rig) -> RotorSource:
    """The adapter of the propeller: the one place that reads the rig's source file and folder."""
    pr = rig.propeller
    src = str(rig.get("_source", "<rig>")).split(" (with")[0]
    rig_dir = rig.get("_dir")
    af, bl = pr.airfoil, pr.blade
    kw = {}
    if af.kind == "polar":
        kw["polar_path"] = resolve_data_file(af.polar_file, rig_dir, src, "propeller.airfoil.polar_file")
    else:
        kw["linear_airfoil"] = (float(af.lift_slope_1_rad), float(af.zero_lift_angle_rad), float(af.drag_coefficient),
                                float(af.moment_coefficient))
    if bl.kind == "geometry":
        m = bl.material
        shear = m.shear_Pa if m.shear_Pa is not None else (
            m.young_Pa / (2.0 * (1.0 + m.poisson)) if m.poisson is not None else None)   # eq. 3.68
        kw["material"] = (float(m.young_Pa), None if shear is None else float(shear), float(m.density_kg_m3),
                          None if m.poisson is None else float(m.poisson), str(m.name))
        kw["geometry_path"] = resolve_data_file(bl.geometry_file, rig_dir, src, "propeller.blade.geometry_file")
        kw["pitch_m"] = float(bl.pitch_m)
    else:
        kw["beam"] = (float(bl.chord_m), float(bl.linear_mass_kg_m), float(bl.section_polar_inertia_kg_m),
                      float(bl.EI_out_of_plane_N_m2), float(bl.EI_in_plane_N_m2), float(bl.ES_N), float(bl.GI_torsion_N_m2))
        kw["twist_mode"] = str(bl.twist)
    c3d = pr.finite_blade_correction_C3D
    return RotorSource(src, str(getattr(pr, "model", "")), int(pr.blades), float(pr.radius_m), float(pr.hub_radius_m),
                       float(pr.hub_inner_diameter_m or 0.0), float(pr.hub_thickness_m or 0.0),
                       float(pr.hub_density_kg_m3 or 0.0), None if c3d is None else float(c3d), str(bl.kind), **kw)


def resolve_data_file(value: str, rig_dir: str | Path | None, rig_file: str, key: str) -> Path:
    """A data file named in a rig: an absolute path, a path relative to the rig file's
    folder, or a file shipped in ``predictions/data/`` (in that order)."""
    from importlib import resources

    from ..base.errors import ConfigError

    p = Path(value)
    if p.is_absolute():
        if p.is_file():
            return p
    else:
        if rig_dir is not None and (Path(rig_dir) / p).is_file():
            return Path(rig_dir) / p
        pkg = resources.files("whirlrig.predictions") / "data" / str(p)
        if pkg.is_file():
            return Path(str(pkg))
    raise ConfigError(rig_file, key, "a data file: a path relative to the rig file, an absolute path or a file "
                      "in predictions/data/", value)
