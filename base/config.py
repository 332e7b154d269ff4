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
import re
from importlib import resources
from pathlib import Path
from typing import Any, Iterable

import yaml

from .errors import ConfigError
from .schema import Field, Frozen, Section, Variant, freeze, validate
from .device_schema import DEVICES_SCHEMA, SIM_SCHEMA

__all__ = ["RIG_SCHEMA", "load_rig", "load_yaml", "parse_yaml", "apply_overrides", "rig_from_dict", "config_path", "Rig"]

F, S = Field, Section

_material = S({
    "name": F("str", required=False, default="unnamed"),
    "young_Pa": F("float", positive=True, doc="Young's modulus in Pa"),
    "density_kg_m3": F("float", positive=True, doc="density in kg/m3"),
    "poisson": F("float", required=False, nullable=True, minimum=0.0, maximum=0.5),
    "shear_Pa": F("float", required=False, nullable=True, positive=True, doc="shear modulus in Pa; default E/(2(1+nu)), eq. 3.68"),
})

_shape_functions = S({
    "in_plane_h": F("int", nonneg=True, maximum=12),
    "traction_w": F("int", nonneg=True, maximum=12),
    "out_of_plane_v": F("int", nonneg=True, maximum=12),
    "torsion_t": F("int", nonneg=True, maximum=12),
}, doc="numbers of Rayleigh-Ritz shape functions (eq. 3.10-3.13)")

_blade = Variant({
    # real blade from a geometry table (chord, thickness vs radius) and the pitch
    "geometry": S({
        "geometry_file": F("str", doc="CSV table in predictions/data/ or a path relative to the rig file"),
        "pitch_m": F("float", positive=True, doc="geometric pitch; twist gamma = atan(P / (2 pi r))"),
        "material": _material,
        # scales on the reconstructed table, for studies of its uncertainty (predictions/propeller_scales.py)
        "chord_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=2.0,
                         doc="c(r) and the section area times this factor"),
        "twist_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=1.5,
                         doc="tabulated blade angle gamma(r) times this factor"),
    }),
    # uniform beam given by its section properties (de Gaudemaris test case, Table 3.1)
    "uniform_beam": S({
        "chord_m": F("float", positive=True),
        "linear_mass_kg_m": F("float", positive=True, doc="rho_b S"),
        "section_polar_inertia_kg_m": F("float", positive=True, doc="rho_b I_y"),
        "EI_out_of_plane_N_m2": F("float", positive=True),
        "EI_in_plane_N_m2": F("float", positive=True),
        "ES_N": F("float", positive=True),
        "GI_torsion_N_m2": F("float", positive=True),
        "twist": F("enum", choices=("free_stream", "zero"), required=False, default="free_stream",
                   doc="free_stream: gamma = atan(V / (Omega r)), Table 3.1"),
    }),
}, doc="blade description")

_airfoil = Variant({
    "polar": S({
        "polar_file": F("str", doc="CSV of Cl, Cd, Cm vs alpha and Reynolds number in predictions/data/"),
        # the polar's uncertainty, for studies (predictions/propeller_scales.py): Cl -> s Cl(alpha - d)
        "lift_slope_scale": F("float", required=False, default=1.0, minimum=0.5, maximum=1.5,
                              doc="lift slope (and Cl) times this factor, about the zero-lift angle"),
        "zero_lift_shift_rad": F("float", required=False, default=0.0, minimum=-0.1, maximum=0.1,
                                 doc="zero-lift angle (the whole polar) shifted by this angle in rad"),
    }),
    "linear": S({
        "lift_slope_1_rad": F("float", positive=True),
        "zero_lift_angle_rad": F("float", required=False, default=0.0),
        "drag_coefficient": F("float", nonneg=True, required=False, default=0.0),
        "moment_coefficient": F("float", required=False, default=0.0),
    }),
}, doc="blade section aerodynamics")

_propeller = S({
    "model": F("str", required=False, default="propeller"),
    "blades": F("int", minimum=1, maximum=12),
    "radius_m": F("float", positive=True),
    "hub_radius_m": F("float", nonneg=True, doc="blade root (clamp) radius r0"),
    "hub_inner_diameter_m": F("float", nonneg=True, required=False, default=0.0),
    "hub_thickness_m": F("float", nonneg=True, required=False, default=0.0),
    "hub_density_kg_m3": F("float", nonneg=True, required=False, default=0.0,
                           doc="density of the hub ring between hub_inner_diameter_m and 2 hub_radius_m"),
    "blade": _blade,
    "airfoil": _airfoil,
    "finite_blade_correction_C3D": F("float", positive=True, maximum=1.0, required=False, nullable=True,
                                     doc="C_3D of eq. A.5; null: from the aspect ratio, eq. A.6"),
    "blade_damping": S({
        "traction_N_s_m2": F("float", nonneg=True),
        "flexion_N_s_m2": F("float", nonneg=True),
        "torsion_N_s": F("float", nonneg=True),
    }, doc="C_tract, C_flex, C_tor of eq. 3.72"),
})

_pylon = Variant({
    # flexible tube clamped at the pivot: K = E I / L (eq. 4.6)
    "clamped_tube": S({
        "material": _material,
        "outer_diameter_m": F("float", positive=True),
        "inner_diameter_m": F("float", nonneg=True),
        "length_m": F("float", positive=True),
        "damping_pitch_N_m_s_rad": F("float", nonneg=True),
        "damping_yaw_N_m_s_rad": F("float", nonneg=True),
        "stiffness_pitch_Nm_rad": F("float", positive=True, required=False, nullable=True,
                                    doc="override of E I / L"),
        "stiffness_yaw_Nm_rad": F("float", positive=True, required=False, nullable=True,
                                  doc="override of E I / L"),
    }),
    # rigid tube on a pivot, held by two pairs of linear springs (Section 4.4)
    "tube_on_springs": S({
        "material": _material,
        "outer_diameter_m": F("float", positive=True),
        "inner_diameter_m": F("float", nonneg=True),
        "length_m": F("float", positive=True),
        "damping_pitch_N_m_s_rad": F("float", nonneg=True),
        "damping_yaw_N_m_s_rad": F("float", nonneg=True),
        "spring_pitch_N_m": F("float", positive=True, doc="k_z of each of the two pitch springs"),
        "spring_yaw_N_m": F("float", positive=True, doc="k_x of each of the two yaw springs"),
        "spring_position_fraction": F("float", positive=True, maximum=1.0, required=False, default=0.5,
                                      doc="d / L, distance of the springs from the pivot"),
        "spring_preload_m": F("float", nonneg=True, required=False, default=0.010),
        "stiffness_pitch_Nm_rad": F("float", positive=True, required=False, nullable=True,
                                    doc="override of 2 k d^2"),
        "stiffness_yaw_Nm_rad": F("float", positive=True, required=False, nullable=True,
                                  doc="override of 2 k d^2"),
    }),
    # lumped rotational springs and inertia (de Gaudemaris, Figure 3.3)
    "lumped": S({
        "length_m": F("float", positive=True),
        "inertia_kg_m2": F("float", nonneg=True, doc="J2^p about the pivot"),
        "polar_inertia_kg_m2": F("float", nonneg=True, required=False, default=0.0),
        "stiffness_pitch_Nm_rad": F("float", positive=True),
        "stiffness_yaw_Nm_rad": F("float", positive=True),
        "damping_pitch_N_m_s_rad": F("float", nonneg=True),
        "damping_yaw_N_m_s_rad": F("float", nonneg=True),
    }),
}, doc="pylon")

RIG_SCHEMA = S({
    "name": F("str"),
    "description": F("str", required=False, default=""),
    "operating": S({
        "rotor_speed_rpm": F("float", nonneg=True),
        "rotation": F("enum", choices=("ccw_from_front", "cw_from_front"), required=False, default="ccw_from_front"),
        "free_stream_min_m_s": F("float", nonneg=True),
        "free_stream_max_m_s": F("float", positive=True),
        "free_stream_step_m_s": F("float", positive=True, required=False, default=0.1),
    }),
    "air": S({
        "density_kg_m3": F("float", positive=True),
        "speed_of_sound_m_s": F("float", positive=True, required=False, default=340.3),
        "kinematic_viscosity_m2_s": F("float", positive=True, required=False, default=1.46e-5),
        "gravity_m_s2": F("float", positive=True, required=False, default=9.81),
    }),
    "propeller": _propeller,
    "pylon": _pylon,
    "motor": S({
        "mass_kg": F("float", nonneg=True, doc="everything at the pylon tip except the propeller"),
        "length_m": F("float", nonneg=True, doc="L_motor: propeller ahead of the pylon tip (eq. 4.4)"),
    }),
    "model": S({
        "shape_functions": _shape_functions,
        "quadrature_points": F("int", minimum=4, maximum=400, required=False, default=48),
        "prestress": F("bool", required=False, default=True,
                       doc="centrifugal stiffening of the blades, eq. 3.70 (false: the thesis's 'without prestress' maps)"),
    }),
    "aero": S({
        "enabled": F("bool", required=False, default=True),
        "induced_velocity": F("enum", choices=("bemt", "none"), required=False, default="bemt"),
        "tip_loss": F("bool", required=False, default=False),
        "hub_loss": F("bool", required=False, default=False),
        "bemt_r_min_fraction": F("float", minimum=0.0, maximum=1.0, required=False, default=0.30),
        "bemt_r_max_fraction": F("float", minimum=0.0, maximum=1.0, required=False, default=0.98),
        "compressibility": F("bool", required=False, default=True),
        "thrust_stiffness": F("bool", required=False, default=True, doc="K_a^stat of eq. 3.96"),
    }),
    # device backends, calibration and the digital twin are described by drivers/
    "devices": DEVICES_SCHEMA, "sim": SIM_SCHEMA,   # base/device_schema.py
})

Rig = Frozen  # a validated rig description, attribute access: rig.pylon.length_m


def packaged_file(name: str | Path, package: str, folder: str, what: str) -> Path:
    """Resolve ``name``: an existing path, or ``name`` / ``name.yaml`` in a packaged data folder."""
    p = Path(name)
    if p.exists():
        return p
    pkg = resources.files(package) / folder
    for cand in (pkg / str(name), pkg / f"{name}.yaml"):
        if cand.is_file():
            return Path(str(cand))
    names = sorted(x.name[:-5] for x in pkg.iterdir() if x.name.endswith(".yaml"))
    raise ConfigError(str(name), "<file>", f"an existing {what} YAML file or a packaged name ({', '.join(names)})",
                      "not found")


def config_path(name: str | Path) -> Path:
    """Resolve a rig file: an existing path, or a name in the packaged ``rig/configs``."""
    return packaged_file(name, "whirlrig.rig", "configs", "rig description")


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``2.8e9`` and ``1e-5`` as floats.

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
    (``2.8e+9``); an engineer writes ``2.8e9``. Without this resolver those
    values would arrive as strings.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def parse_yaml(text: str) -> Any:
    """Parse YAML text with the project's loader (scientific notation as floats)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader


def load_yaml(path: str | Path) -> Any:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), "<file>", "a readable file", err.strerror) from err
    try:
        return parse_yaml(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "<file>"
        raise ConfigError(str(path), where, "valid YAML", getattr(err, "problem", str(err))) from err


def _parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise ConfigError("--set", text, "KEY=VALUE with a dotted key, e.g. pylon.length_m=0.12", text)
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError("--set", key or text, "a dotted key such as pylon.length_m", text)
    try:
        value = parse_yaml(raw) if raw.strip() else None
    except yaml.YAMLError:
        value = raw
    return key.split("."), value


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
        source = f"{source} (with --set {' '.join(overrides)})"
    checked = validate(RIG_SCHEMA, data, source)
    _cross_checks(checked, source)
    checked["_source"] = source
    checked["_dir"] = str(Path(source.split(" (with")[0]).resolve().parent) if source != "<dict>" else "."
    return freeze(checked)


def load_rig(path: str | Path, overrides: Iterable[str] = ()) -> Rig:
    """Load, override and validate a rig file. Raises ConfigError naming file and key."""
    p = config_path(path)
    return rig_from_dict(load_yaml(p), str(p), overrides)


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
    a = d["aero"]
    if a["bemt_r_max_fraction"] <= a["bemt_r_min_fraction"]:
        raise ConfigError(file, "aero.bemt_r_max_fraction", f"a fraction above aero.bemt_r_min_fraction ({a['bemt_r_min_fraction']})",
                          a["bemt_r_max_fraction"])
