"""The rig description (YAML): schema, loading, ``--set`` overrides.

SI units inside, the unit in every key name (``length_m``, ``rotor_speed_rpm``).
Derived quantities (pylon mass, inertias, stiffness, static deflection,
propeller J1/J2) are never typed in: :mod:`whirlrig.rig.derived` computes them.

>>> rig = load_rig("rig/configs/flexible_pylon.yaml", ["pylon.length_m=0.12"])
>>> rig.pylon.length_m
0.12
"""

from __future__ import annotations

import copy
import math
import re
from importlib import resources
from pathlib import Path
from typing import Any, Iterable

import yaml

from .errors import ConfigError, Verbatim
from .files import YAML_MAX_BYTES, read_text
from .schema import Field, Frozen, ListOf, Section, Variant, freeze, validate
from .device_schema import DEVICES_SCHEMA, SIM_SCHEMA

__all__ = ["RIG_SCHEMA", "load_rig", "load_yaml", "parse_yaml", "apply_overrides", "rig_from_dict", "config_path", "Rig",
           "overrides_label", "MAX_YAML_DEPTH", "ROTOR_SPEED_RANGE"]

F, S = Field, Section

# ranges shared by several keys (each range says why: base/schema.py, "Limits with physical sense")
_YOUNG = dict(minimum=1e7, maximum=1.2e12, why="soft polymers (10 MPa) to diamond (1200 GPa); PVC 2.8 GPa")
_DENSITY = dict(minimum=10.0, maximum=25000.0, why="rigid foams (10 kg/m3) to osmium (22600 kg/m3)")
_PYLON_LENGTH = dict(minimum=0.01, maximum=2.0,
                     why="pivot to tip: a 1 cm bench model to a 2 m full-scale pylon; thesis 0.05-0.14 m, Fig. 4.12")
_DIAMETER = dict(minimum=0.001, maximum=1.0, why="a 1 mm rod to a 1 m nacelle tube; thesis 10/8 mm")
_PYLON_DAMPING = dict(nonneg=True, maximum=1e5,
                      why="0 to about 10 x critical damping 2 sqrt(K I) of the stiffest pylon (Gaudemaris case, "
                          "8900 N.m.s/rad); thesis 0.01")
_PYLON_STIFFNESS = dict(minimum=0.01, maximum=1e9,
                        why="a soft bench pylon (thesis E I / L = 6 N.m/rad) to a full-scale pylon (1e7-1e8); "
                            "the Gaudemaris maps sweep 1e3-3e5")
_SPRING = dict(minimum=1.0, maximum=1e7,
               why="a soft coil spring (1 N/m) to a full-scale mount; Fig. 4.27 sweeps 100-2000 N/m")
_PYLON_INERTIA = dict(nonneg=True, maximum=1e5, why="a bench model (1e-4 kg.m2) to a full-scale nacelle (1e4 kg.m2)")
_SHAPES = dict(nonneg=True, maximum=12, why="polynomial Rayleigh-Ritz bases are ill-conditioned beyond 12 terms")
_BLADE_EI = dict(minimum=1e-6, maximum=1e9, why="a 1 cm model blade (1e-2 N.m2) to a full-scale rotor blade (1e7)")
_BLADE_DAMPING = dict(nonneg=True, maximum=1e4,
                      why="Table 4.1: 0.2-1.75; 1e4 is tens of times critical on the APC blade's first flap mode")
#: the rotor speed of a rig (also the plan's rotor and rpm limits, procedures/plan.py)
ROTOR_SPEED_RANGE = dict(minimum=300.0, maximum=12000.0,
                         why="tunnel whirl-flutter models run 1000-6000 rpm (thesis 2000, Gaudemaris 1500); APC's "
                             "limit for a 15.75 in propeller is 9500 rpm; tip Mach < 1 is cross-checked")
_SPEED = dict(maximum=300.0, why="subsonic flow (M < 0.9: Prandtl-Glauert diverges at M = 1); the ULiege tunnel "
                                 "reaches 40 m/s, the Gaudemaris case flies at 150 m/s")
_FRACTION = dict(minimum=0.0, maximum=1.0, why="a fraction of the propeller radius")

_material = S({
    "name": F("str", required=False, default="unnamed"),
    "young_Pa": F("float", doc="Young's modulus", **_YOUNG),
    "density_kg_m3": F("float", doc="density", **_DENSITY),
    "poisson": F("float", required=False, nullable=True, minimum=0.0, maximum=0.5,
                 why="an isotropic material's Poisson ratio lies in [0, 0.5] (0.5: incompressible)"),
    "shear_Pa": F("float", required=False, nullable=True, minimum=3e6, maximum=6e11,
                  doc="shear modulus; default E/(2(1+nu)), eq. 3.68", why="E / (2 (1 + nu)) of the Young's moduli allowed"),
})

_shape_functions = S({
    "in_plane_h": F("int", **_SHAPES),
    "traction_w": F("int", **_SHAPES),
    "out_of_plane_v": F("int", **_SHAPES),
    "torsion_t": F("int", **_SHAPES),
}, doc="numbers of Rayleigh-Ritz shape functions (eq. 3.10-3.13)")

_blade = Variant({
    # real blade from a geometry table (chord, thickness vs radius) and the pitch
    "geometry": S({
        "geometry_file": F("str", doc="CSV table in predictions/data/ or a path relative to the rig file"),
        "pitch_m": F("float", minimum=0.01, maximum=20.0, doc="geometric pitch; twist gamma = atan(P / (2 pi r))",
                     why="propeller pitch is 0.1-2 x the diameter; APC 15.75x13: 0.33 m"),
        "material": _material,
        # scales on the reconstructed table, for studies of its uncertainty (predictions/propeller_scales.py)
        "chord_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=2.0,
                         doc="c(r) and the section area times this factor",
                         why="a reconstructed chord: within a factor 2 of the APC data"),
        "twist_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=1.5,
                         doc="tabulated blade angle gamma(r) times this factor",
                         why="a reconstructed twist: within 50 % of the tabulated blade angle"),
    }),
    # uniform beam given by its section properties (de Gaudemaris test case, Table 3.1)
    "uniform_beam": S({
        "chord_m": F("float", minimum=0.002, maximum=2.0, why="a 2 mm model blade chord to a 2 m full-scale blade"),
        "linear_mass_kg_m": F("float", minimum=1e-4, maximum=500.0, doc="rho_b S",
                              why="a 1 cm model blade (0.1 g/m) to a full-scale rotor blade (10-100 kg/m)"),
        "section_polar_inertia_kg_m": F("float", minimum=1e-12, maximum=100.0, doc="rho_b I_y",
                                        why="a 1 cm model blade to a full-scale rotor blade; Table 3.1: 8.4e-4"),
        "EI_out_of_plane_N_m2": F("float", **_BLADE_EI),
        "EI_in_plane_N_m2": F("float", **_BLADE_EI),
        "ES_N": F("float", minimum=1.0, maximum=1e11, why="a 1 cm model blade (1e4 N) to a full-scale blade (1e10 N)"),
        "GI_torsion_N_m2": F("float", **_BLADE_EI),
        "twist": F("enum", choices=("free_stream", "zero"), required=False, default="free_stream",
                   doc="free_stream: gamma = atan(V / (Omega r)), Table 3.1"),
    }),
}, doc="blade description")

_airfoil = Variant({
    "polar": S({
        "polar_file": F("str", doc="CSV of Cl, Cd, Cm vs alpha and Reynolds number in predictions/data/"),
        # the polar's uncertainty, for studies (predictions/propeller_scales.py): Cl -> s Cl(alpha - d)
        "lift_slope_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=1.5,
                              doc="lift slope (and Cl) times this factor, about the zero-lift angle",
                         why="2-D lift slopes of real sections lie within 50 % of thin-airfoil theory"),
        "zero_lift_shift_rad": F("float", required=False, default=0.0, minimum=-0.1, maximum=0.1,
                                 doc="zero-lift angle (the whole polar) shifted by this angle in rad",
                         why="a few degrees (0.1 rad = 5.7 deg) of zero-lift angle error"),
    }),
    "linear": S({
        "lift_slope_1_rad": F("float", minimum=0.5, maximum=8.0,
                              why="thin-airfoil theory gives 2 pi = 6.28 per rad; measured sections 5-7"),
        "zero_lift_angle_rad": F("float", required=False, default=0.0, minimum=-0.3, maximum=0.3,
                                 why="about -17 to +17 deg; cambered airfoils -2 to -5 deg"),
        "drag_coefficient": F("float", required=False, default=0.0, minimum=0.0, maximum=0.5,
                              why="a linear (attached-flow) polar: profile drag 0.005-0.05"),
        "moment_coefficient": F("float", required=False, default=0.0, minimum=-0.5, maximum=0.5,
                                why="cambered airfoils: -0.02 to -0.15 about the quarter chord"),
    }),
}, doc="blade section aerodynamics")

_propeller = S({
    "model": F("str", required=False, default="propeller"),
    "blades": F("int", minimum=2, maximum=12,
                why="a single blade cannot be balanced; propfans have up to 12 (the flexible model needs >= 3, MBC)"),
    "radius_m": F("float", minimum=0.02, maximum=10.0,
                  why="a 4 cm model propeller to a full-scale tiltrotor (V-22: 5.8 m); APC 15.75 in: 0.2 m"),
    "hub_radius_m": F("float", nonneg=True, maximum=2.0, doc="blade root (clamp) radius r0",
                      why="0 (Table 3.1) up to a full-scale hub; below the radius (cross-checked)"),
    "hub_inner_diameter_m": F("float", nonneg=True, maximum=4.0, required=False, default=0.0,
                              why="at most the hub's outer diameter (cross-checked)"),
    "hub_thickness_m": F("float", nonneg=True, maximum=2.0, required=False, default=0.0,
                         why="0 (no hub) to a full-scale hub; APC 15.75x13: 16 mm"),
    "hub_density_kg_m3": F("float", nonneg=True, maximum=25000.0, required=False, default=0.0,
                           doc="density of the hub ring between hub_inner_diameter_m and 2 hub_radius_m",
                           why="0 (no hub) to osmium (22600 kg/m3)"),
    "blade": _blade,
    "airfoil": _airfoil,
    "finite_blade_correction_C3D": F("float", positive=True, maximum=1.0, required=False, nullable=True,
                                     doc="C_3D of eq. A.5; null: from the aspect ratio, eq. A.6",
                                     why="a 3D correction only lowers the 2D lift slope"),
    "blade_damping": S({
        "traction_N_s_m2": F("float", **_BLADE_DAMPING),
        "flexion_N_s_m2": F("float", **_BLADE_DAMPING),
        "torsion_N_s": F("float", **_BLADE_DAMPING),
    }, doc="C_tract, C_flex, C_tor of eq. 3.72"),
})

_tip_body = S({
    "name": F("str"),
    "mass_kg": F("float", minimum=0.0, maximum=20.0, doc="kg", why="a motor, adapter or sensor of a tunnel model: grams to 20 kg"),
    "offset_m": F("float", minimum=-0.5, maximum=1.0, doc="centre of mass beyond the tube end along the axis, m",
                  why="within 0.5 m behind to 1 m ahead of the tube end (the rig's hub sits ~0.09 m ahead)"),
    "transverse_inertia_kg_m2": F("float", minimum=0.0, maximum=1.0, required=False, default=0.0,
                                  doc="about its own centre of mass, kg.m2",
                                  why="0 (point mass) to 1 kg.m2, far above a 20 kg body of 0.2 m"),
    "polar_inertia_kg_m2": F("float", minimum=0.0, maximum=1.0, required=False, default=0.0,
                             doc="about the axis, kg.m2", why="0 (point mass) to 1 kg.m2, far above a 20 kg body of 0.2 m"),
    "spin_inertia_kg_m2": F("float", minimum=0.0, maximum=1.0, required=False, default=0.0,
                            doc="the part of the polar inertia spinning with the rotor (armature), kg.m2",
                            why="0 to the body's polar inertia (cross-checked)"),
    "estimate": F("bool", required=False, default=False, doc="true: not measured"),
}, doc="a rigid body at the tube end")

_pylon = Variant({
    # flexible tube clamped at the pivot: K = E I / L (eq. 4.6), or the tube itself (model: beam)
    "clamped_tube": S({
        "material": _material,
        "outer_diameter_m": F("float", **_DIAMETER),
        "inner_diameter_m": F("float", nonneg=True, maximum=1.0, why="0 (a rod) up to the outer diameter (cross-checked)"),
        "length_m": F("float", **_PYLON_LENGTH),
        "damping_pitch_N_m_s_rad": F("float", **_PYLON_DAMPING),
        "damping_yaw_N_m_s_rad": F("float", **_PYLON_DAMPING),
        "stiffness_pitch_Nm_rad": F("float", required=False, nullable=True, doc="override of E I / L", **_PYLON_STIFFNESS),
        "stiffness_yaw_Nm_rad": F("float", required=False, nullable=True, doc="override of E I / L", **_PYLON_STIFFNESS),
        "model": F("enum", choices=("torsion_spring", "beam"), required=False, default="torsion_spring",
                   doc="torsion_spring: the thesis's rigid pylon on K = E I / L; beam: finite-element tube "
                       "with its tip bodies (predictions/structure.py)"),
        "clamp_compliance_rad_N_m": F("float", minimum=0.0, maximum=10.0, required=False, default=0.0,
                                      doc="beam: rotational compliance of the root clamp, rad/(N.m)",
                                       why="0 (rigid clamp) to 10 rad/(N.m), a root far softer than the 6 N.m/rad tube"),
        "elements": F("int", minimum=1, maximum=200, required=False, default=8, doc="beam: finite elements",
                   why="1 element is exact for a uniform tube under tip loads; 200 is far past convergence (h^4)"),
        "modal_damping_ratio_1": F("float", minimum=0.0, maximum=0.3, required=False, nullable=True,
                                   doc="beam: damping ratio of the first bending pair; null: the ratio of the "
                                       "torsion-spring model's C_theta",
                                   why="0 to 30 % of critical: lightly damped structures are 0.1-5 %"),
        "modal_damping_ratio_2": F("float", minimum=0.0, maximum=0.3, required=False, nullable=True,
                                   doc="beam: damping ratio of the higher modes; null: modal_damping_ratio_1",
                                   why="0 to 30 % of critical: lightly damped structures are 0.1-5 %"),
        "tip_bodies": ListOf(_tip_body, required=False,
                             doc="beam: rigid bodies at the tube end (their masses add up to motor.mass_kg); "
                                 "none or []: motor.mass_kg as a point mass at the tube end"),
    }),
    # rigid tube on a pivot, held by two pairs of linear springs (Section 4.4)
    "tube_on_springs": S({
        "material": _material,
        "outer_diameter_m": F("float", **_DIAMETER),
        "inner_diameter_m": F("float", nonneg=True, maximum=1.0, why="0 (a rod) up to the outer diameter (cross-checked)"),
        "length_m": F("float", **_PYLON_LENGTH),
        "damping_pitch_N_m_s_rad": F("float", **_PYLON_DAMPING),
        "damping_yaw_N_m_s_rad": F("float", **_PYLON_DAMPING),
        "spring_pitch_N_m": F("float", doc="k_z of each of the two pitch springs", **_SPRING),
        "spring_yaw_N_m": F("float", doc="k_x of each of the two yaw springs", **_SPRING),
        "spring_position_fraction": F("float", positive=True, maximum=1.0, required=False, default=0.5,
                                      doc="d / L, distance of the springs from the pivot",
                                      why="the springs sit on the pylon, between the pivot and the tip"),
        "spring_preload_m": F("float", nonneg=True, maximum=0.1, required=False, default=0.010,
                              why="Section 4.4: 10 mm; a bench rig's springs stretch a few cm"),
        "stiffness_pitch_Nm_rad": F("float", required=False, nullable=True, doc="override of 2 k d^2", **_PYLON_STIFFNESS),
        "stiffness_yaw_Nm_rad": F("float", required=False, nullable=True, doc="override of 2 k d^2", **_PYLON_STIFFNESS),
    }),
    # lumped rotational springs and inertia (de Gaudemaris, Figure 3.3)
    "lumped": S({
        "length_m": F("float", **_PYLON_LENGTH),
        "inertia_kg_m2": F("float", doc="J2^p about the pivot", **_PYLON_INERTIA),
        "polar_inertia_kg_m2": F("float", required=False, default=0.0, **_PYLON_INERTIA),
        "stiffness_pitch_Nm_rad": F("float", **_PYLON_STIFFNESS),
        "stiffness_yaw_Nm_rad": F("float", **_PYLON_STIFFNESS),
        "damping_pitch_N_m_s_rad": F("float", **_PYLON_DAMPING),
        "damping_yaw_N_m_s_rad": F("float", **_PYLON_DAMPING),
    }),
}, doc="pylon")

RIG_SCHEMA = S({
    "name": F("str"),
    "description": F("str", required=False, default=""),
    "operating": S({
        "rotor_speed_rpm": F("float", **ROTOR_SPEED_RANGE),
        "rotation": F("enum", choices=("ccw_from_front", "cw_from_front"), required=False, default="ccw_from_front"),
        "free_stream_min_m_s": F("float", nonneg=True, **_SPEED),
        "free_stream_max_m_s": F("float", positive=True, **_SPEED),
        "free_stream_step_m_s": F("float", minimum=0.001, maximum=50.0, required=False, default=0.1,
                                  why="spacing of the predicted curves; at most 2000 speeds (cross-checked)"),
    }),
    "air": S({
        "density_kg_m3": F("float", minimum=0.05, maximum=5.0,
                           why="air at 20 km altitude (0.09) to the R-134a heavy gas of NASA's Transonic Dynamics "
                               "Tunnel (4.2), where whirl-flutter models are tested"),
        "speed_of_sound_m_s": F("float", minimum=150.0, maximum=400.0, required=False, default=340.3,
                                why="R-134a heavy gas (about 165 m/s) to hot air (about 370 m/s)"),
        "kinematic_viscosity_m2_s": F("float", minimum=1e-7, maximum=1e-3, required=False, default=1.46e-5,
                                      why="heavy gas (about 3e-6) to air at 20 km altitude (1.6e-4); sea level 1.46e-5"),
        "gravity_m_s2": F("float", minimum=9.7, maximum=9.9, required=False, default=9.81,
                          why="Earth's surface gravity: 9.78 (equator) to 9.83 (poles)"),
    }),
    "propeller": _propeller,
    "pylon": _pylon,
    "motor": S({
        "mass_kg": F("float", nonneg=True, maximum=5000.0, doc="everything at the pylon tip except the propeller",
                     why="0 (Table 3.1) to a full-scale engine and nacelle; thesis 0.8 kg"),
        "length_m": F("float", nonneg=True, maximum=5.0, doc="L_motor: propeller ahead of the pylon tip (eq. 4.4)",
                      why="0 to a full-scale nacelle; thesis 90 mm"),
    }),
    "model": S({
        "shape_functions": _shape_functions,
        "quadrature_points": F("int", minimum=4, maximum=400, required=False, default=48,
                               why="Gauss points along the blade: below 4 the shape functions are not integrated; "
                                   "above 400 nothing changes but the time"),
        "prestress": F("bool", required=False, default=True,
                       doc="centrifugal stiffening of the blades, eq. 3.70 (false: the thesis's 'without prestress' maps)"),
    }),
    "aero": S({
        "enabled": F("bool", required=False, default=True),
        "induced_velocity": F("enum", choices=("bemt", "none"), required=False, default="bemt"),
        "tip_loss": F("bool", required=False, default=False),
        "hub_loss": F("bool", required=False, default=False),
        "bemt_r_min_fraction": F("float", required=False, default=0.30, **_FRACTION),
        "bemt_r_max_fraction": F("float", required=False, default=0.98, **_FRACTION),
        "compressibility": F("bool", required=False, default=True),
        "thrust_stiffness": F("bool", required=False, default=True, doc="K_a^stat of eq. 3.96"),
        "unsteady_lift": F("enum", choices=("quasi_steady", "theodorsen"), required=False, default="quasi_steady",
                           doc="blade-section lift: quasi-steady (the thesis), or with Theodorsen's lift deficiency "
                               "C(k) at the reduced frequencies (Omega +- omega) c / 2 u of the whirl in the "
                               "rotating frame (predictions/unsteady.py)"),
    }),
    # device backends, calibration and the digital twin are described by drivers/
    "devices": DEVICES_SCHEMA, "sim": SIM_SCHEMA,   # base/device_schema.py
})

Rig = Frozen  # a validated rig description, attribute access: rig.pylon.length_m


def _exists(p: Path) -> bool:
    try:
        return p.exists()
    except (OSError, ValueError):          # a name too long, or with a NUL byte: not a file
        return False


def packaged_file(name: str | Path, package: str, folder: str, what: str) -> Path:
    """Resolve ``name``: an existing path, or ``name`` / ``name.yaml`` in a packaged data folder."""
    p = Path(name)
    if _exists(p):
        return p
    pkg = resources.files(package) / folder
    if "/" not in str(name) and "\\" not in str(name):
        for cand in (pkg / str(name), pkg / f"{name}.yaml"):
            if _exists(Path(str(cand))) and cand.is_file():
                return Path(str(cand))
    names = sorted(x.name[:-5] for x in pkg.iterdir() if x.name.endswith(".yaml"))
    raise ConfigError(excerpt_text(str(name)), "<file>",
                      f"an existing {what} YAML file or a packaged name ({', '.join(names)})", Verbatim("not found"))


def config_path(name: str | Path) -> Path:
    """Resolve a rig file: an existing path, or a name in the packaged ``rig/configs``."""
    return packaged_file(name, "whirlrig.rig", "configs", "rig description")


#: most speeds of a rig's operating range (a 2000-point predicted curve already takes minutes)
MAX_SPEEDS = 2000

#: deepest nesting of lists and mappings a rig or plan file may have (the schema's is 5)
MAX_YAML_DEPTH = 64


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``2.8e9`` and ``1e-5`` as floats, and refuses what would crash later.

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
    (``2.8e+9``); an engineer writes ``2.8e9``. Without this resolver those
    values would arrive as strings.

    It also refuses, with the line and column: nesting deeper than
    :data:`MAX_YAML_DEPTH` (the composer recurses: 20,000 ``[`` would end in a
    ``RecursionError``), a key given twice in one mapping (YAML keeps the last one
    silently), and integers longer than Python converts (4300 digits).
    """

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels",
                                                  self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: set = set()
            for key_node, _ in node.value:
                key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
                if key is not None and key in seen and key_node.tag != "tag:yaml.org,2002:merge":
                    raise yaml.constructor.ConstructorError(None, None, f"key '{key[:60]}' given twice",
                                                            key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        try:
            return super().construct_yaml_int(node)
        except ValueError as err:       # more digits than int() converts
            raise yaml.constructor.ConstructorError(None, None, f"an integer of {len(node.value)} characters "
                                                    "(too long to be a number of this rig)", node.start_mark) from err


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def _check_flow_depth(text: str) -> None:
    """Refuse ``[[[[...`` deeper than :data:`MAX_YAML_DEPTH` before PyYAML's scanner, whose look-ahead
    over open flow levels costs about a second on such input. Counts brackets anywhere (also in
    quoted texts and comments): no real rig or plan nests them 64 deep."""
    if text.count("[") + text.count("{") <= MAX_YAML_DEPTH:
        return
    depth, line = 0, 0
    for m in re.finditer(r"[\[\]{}\n]", text):
        ch = m.group()
        line += ch == "\n"
        depth += 1 if ch in "[{" else -1 if ch in "]}" else 0
        if depth > MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels",
                                              yaml.Mark("<text>", m.start(), line, 0, None, None))


def parse_yaml(text: str) -> Any:
    """Parse YAML text with the project's loader (scientific notation as floats).

    Raises ``yaml.YAMLError`` on bad YAML, deep nesting, a duplicated key or a huge integer.
    """
    _check_flow_depth(text)
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader


def _yaml_error(source: str, err: yaml.YAMLError) -> ConfigError:
    mark = getattr(err, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "<file>"
    return ConfigError(source, where, "valid YAML", Verbatim(getattr(err, "problem", None) or str(err)))



def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """Parse a YAML file: a regular UTF-8 file of at most :data:`~whirlrig.base.files.YAML_MAX_BYTES`."""
    text = read_text(path, what, YAML_MAX_BYTES)
    try:
        return parse_yaml(text)
    except yaml.YAMLError as err:
        raise _yaml_error(str(path), err) from err


def overrides_label(source: str, overrides: Iterable[str], prefix: str = "") -> str:
    """``file (with --set a=1 b=2)`` for messages, each override cut to a short excerpt."""
    shown = [o if len(o) <= 80 else o[:77] + "..." for o in (prefix + o for o in overrides)]
    return f"{source} (with --set {' '.join(shown)})"


def _parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise ConfigError("--set", excerpt_text(text), "KEY=VALUE with a dotted key, e.g. pylon.length_m=0.12", text)
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError("--set", excerpt_text(key or text), "a dotted key such as pylon.length_m", text)
    try:
        value = parse_yaml(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        if isinstance(err, (yaml.composer.ComposerError, yaml.constructor.ConstructorError)):
            raise ConfigError("--set", excerpt_text(key), "a value (a number, a text, a short list)",
                              Verbatim(getattr(err, "problem", None) or str(err))) from err
        value = raw
    return key.split("."), value


def excerpt_text(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    """Apply ``KEY=VALUE`` overrides (dotted keys) to a raw mapping; return a new mapping.

    The key must lead through existing sections; the final key may be new only
    where the schema allows it (checked afterwards by validation, which names
    the key if it is a typo).
    """
    out = copy.deepcopy(data)
    for text in overrides:
        parts, value = _parse_override(text)
        node = out
        for i, part in enumerate(parts[:-1]):
            if not isinstance(node, dict):
                raise ConfigError("--set", ".".join(parts[: i + 1]), "a section (mapping)", node)
            node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError("--set", ".".join(parts[:-1]), "a section (mapping)", node)
        node[parts[-1]] = value
    return out


def rig_from_dict(data: Any, source: str = "<dict>", overrides: Iterable[str] = ()) -> Rig:
    """Validate a raw mapping (already parsed YAML) and return the frozen rig."""
    overrides = list(overrides)
    if overrides:
        if not isinstance(data, dict):
            raise ConfigError(source, "<top level>", "a mapping of keys", data)
        data = apply_overrides(data, overrides)
        source = overrides_label(source, overrides)
    checked = validate(RIG_SCHEMA, data, source)
    _cross_checks(checked, source)
    checked["_source"] = source
    checked["_dir"] = str(Path(source.split(" (with")[0]).resolve().parent) if source != "<dict>" else "."
    return freeze(checked)


def load_rig(path: str | Path, overrides: Iterable[str] = ()) -> Rig:
    """Load, override and validate a rig file. Raises ConfigError naming file and key."""
    p = config_path(path)
    return rig_from_dict(load_yaml(p, "rig file"), str(p), overrides)


def _cross_checks(d: dict, file: str) -> None:
    op = d["operating"]
    if op["free_stream_max_m_s"] < op["free_stream_min_m_s"]:
        raise ConfigError(file, "operating.free_stream_max_m_s",
                          f"a speed >= free_stream_min_m_s ({op['free_stream_min_m_s']})", op["free_stream_max_m_s"])
    prop = d["propeller"]
    if prop["hub_radius_m"] >= prop["radius_m"]:
        raise ConfigError(file, "propeller.hub_radius_m", f"a radius below propeller.radius_m ({prop['radius_m']})",
                          prop["hub_radius_m"])
    if prop["hub_inner_diameter_m"] > 2 * prop["hub_radius_m"]:
        raise ConfigError(file, "propeller.hub_inner_diameter_m",
                          f"at most twice propeller.hub_radius_m ({2 * prop['hub_radius_m']})", prop["hub_inner_diameter_m"])
    py = d["pylon"]
    if "inner_diameter_m" in py and py["inner_diameter_m"] >= py["outer_diameter_m"]:
        raise ConfigError(file, "pylon.inner_diameter_m", f"a diameter below pylon.outer_diameter_m ({py['outer_diameter_m']})",
                          py["inner_diameter_m"])
    if py.get("model") == "beam":
        _beam_checks(py, d["motor"], file)
    a = d["aero"]
    if a["bemt_r_max_fraction"] <= a["bemt_r_min_fraction"]:
        raise ConfigError(file, "aero.bemt_r_max_fraction", f"a fraction above aero.bemt_r_min_fraction ({a['bemt_r_min_fraction']})",
                          a["bemt_r_max_fraction"])
    n = (op["free_stream_max_m_s"] - op["free_stream_min_m_s"]) / op["free_stream_step_m_s"] + 1
    if n > MAX_SPEEDS:
        raise ConfigError(file, "operating.free_stream_step_m_s",
                          f"a step giving at most {MAX_SPEEDS} speeds over {op['free_stream_min_m_s']:g}-"
                          f"{op['free_stream_max_m_s']:g} m/s", op["free_stream_step_m_s"], hint=f"{n:.0f} speeds")
    # subsonic blade tips: the blade-element aerodynamics (Prandtl-Glauert) diverge at M = 1
    tip = math.hypot(op["rotor_speed_rpm"] * math.pi / 30.0 * prop["radius_m"], op["free_stream_max_m_s"])
    if tip >= d["air"]["speed_of_sound_m_s"]:
        raise ConfigError(file, "operating.rotor_speed_rpm",
                          f"a subsonic blade tip (helical tip speed below air.speed_of_sound_m_s = "
                          f"{d['air']['speed_of_sound_m_s']:g} m/s at free_stream_max_m_s)", op["rotor_speed_rpm"],
                          hint=f"the tip moves at {tip:.0f} m/s")


def _beam_checks(py: dict, motor: dict, file: str) -> None:
    """The finite-element tube: elements no shorter than the tube is thick (Euler-Bernoulli),
    tip bodies adding up to ``motor.mass_kg`` (one figure for the tip mass), spin within polar inertia."""
    h = py["length_m"] / py["elements"]
    if h < py["outer_diameter_m"]:
        most = max(int(py["length_m"] // py["outer_diameter_m"]), 1)
        raise ConfigError(file, "pylon.elements", f"at most {most} elements: an element of a {py['length_m']} m tube "
                          f"must be at least its outer diameter {py['outer_diameter_m']} m long (beam theory)",
                          py["elements"])
    for key in ("stiffness_pitch_Nm_rad", "stiffness_yaw_Nm_rad"):
        if py.get(key) is not None:
            raise ConfigError(file, f"pylon.{key}", "no stiffness override with model: beam (its stiffness is the "
                              "tube's E I and pylon.clamp_compliance_rad_N_m)", py[key])
    bodies = py.get("tip_bodies") or []
    for i, b in enumerate(bodies):
        if b["spin_inertia_kg_m2"] > b["polar_inertia_kg_m2"]:
            raise ConfigError(file, f"pylon.tip_bodies[{i}].spin_inertia_kg_m2",
                              f"at most the body's polar_inertia_kg_m2 ({b['polar_inertia_kg_m2']})",
                              b["spin_inertia_kg_m2"])
    if bodies:
        total = sum(b["mass_kg"] for b in bodies)
        if abs(total - motor["mass_kg"]) > 0.01 * max(motor["mass_kg"], 1e-9):
            raise ConfigError(file, "pylon.tip_bodies", f"tip-body masses adding up to motor.mass_kg "
                              f"({motor['mass_kg']} kg, everything at the tip except the propeller) within 1 %",
                              f"{total:.6g} kg")
