"""``whirl rig show CONFIG [--json]``: the resolved rig and its derived figures."""

from __future__ import annotations

import json

from ._common import add_rig_arguments
from ...base.config import load_rig

UNITS = [  # (field, label, scale, unit, format)
    ("pylon_kind", "pylon kind", None, "", "{}"),
    ("pylon_length_m", "pylon length L", 1e3, "mm", "{:.1f}"),
    ("pylon_mass_kg", "pylon mass", 1e3, "g", "{:.2f}"),
    ("pylon_polar_inertia_J1p_kg_m2", "pylon polar inertia J1p", 1e6, "kg.mm2", "{:.4f}"),
    ("pylon_transverse_inertia_J2p_kg_m2", "pylon transverse inertia J2p (pivot)", 1e6, "kg.mm2", "{:.2f}"),
    ("pylon_area_moment_m4", "tube second moment of area I", 1e12, "mm4", "{:.2f}"),
    ("pylon_bending_stiffness_EI_over_L_Nm_rad", "tube stiffness E I / L", 1, "N.m/rad", "{:.2f}"),
    ("spring_pitch_N_m", "pitch spring k_z (each of 2)", 1, "N/m", "{:.1f}"),
    ("spring_yaw_N_m", "yaw spring k_x (each of 2)", 1, "N/m", "{:.1f}"),
    ("spring_distance_m", "spring distance from pivot d", 1e3, "mm", "{:.1f}"),
    ("stiffness_pitch_Nm_rad", "pitch stiffness K_theta", 1, "N.m/rad", "{:.3f}"),
    ("stiffness_yaw_Nm_rad", "yaw stiffness K_psi", 1, "N.m/rad", "{:.3f}"),
    ("stiffness_source", "stiffness from", None, "", "{}"),
    ("static_tip_deflection_m", "static tip deflection", 1e3, "mm", "{:.3f}"),
    ("static_tip_rotation_deg", "static tip rotation", 1, "deg", "{:.3f}"),
    ("spring_static_rotation_deg", "static rotation on the springs (no preload)", 1, "deg", "{:.3f}"),
    ("propeller_mass_kg", "propeller mass", 1e3, "g", "{:.2f}"),
    ("propeller_blade_mass_kg", "  of which blades", 1e3, "g", "{:.2f}"),
    ("propeller_hub_mass_kg", "  of which hub", 1e3, "g", "{:.2f}"),
    ("propeller_J1_kg_m2", "propeller polar inertia J1", 1e6, "kg.mm2", "{:.2f}"),
    ("propeller_J2_kg_m2", "propeller transverse inertia J2", 1e6, "kg.mm2", "{:.2f}"),
    ("inertia_ratio_J1_over_J2p", "inertia ratio J1 / J2p", 1, "", "{:.2f}"),
    ("pitch_inertia_about_pivot_kg_m2", "pitch inertia about the pivot I", 1e6, "kg.mm2", "{:.1f}"),
    ("uncoupled_frequency_hz", "pitch/yaw frequency sqrt(K/I), no spin", 1, "Hz", "{:.3f}"),
    ("cantilever_tip_mass_frequency_hz", "cantilever + tip mass frequency (eq. 4.9)", 1, "Hz", "{:.3f}"),
    ("whirl_backward_hz_no_aero", "backward whirl at rotor speed, no aero", 1, "Hz", "{:.3f}"),
    ("whirl_forward_hz_no_aero", "forward whirl at rotor speed, no aero", 1, "Hz", "{:.3f}"),
    ("structural_model", "structural model (pylon.model)", None, "", "{}"),
    ("beam_tip_mass_kg", "beam: tip bodies' mass", 1e3, "g", "{:.1f}"),
    ("beam_hub_offset_m", "beam: propeller hub beyond the tube end", 1e3, "mm", "{:.1f}"),
    ("beam_first_frequency_hz", "beam: first bending frequency, no spin", 1, "Hz", "{:.3f}"),
    ("beam_static_hub_deflection_m", "beam: static hub deflection (weights)", 1e3, "mm", "{:.3f}"),
    ("beam_static_hub_rotation_deg", "beam: static hub rotation (weights)", 1, "deg", "{:.3f}"),
    ("beam_backward_hz_no_aero", "beam: backward whirl at rotor speed, no aero", 1, "Hz", "{:.3f}"),
    ("beam_forward_hz_no_aero", "beam: forward whirl at rotor speed, no aero", 1, "Hz", "{:.3f}"),
]


def configure(p):
    sub = p.add_subparsers(dest="rig_command", metavar="ACTION", required=True)
    show = sub.add_parser("show", help="print the resolved rig description and its derived figures",
                          description="Print the rig after overrides, with the figures computed from it "
                                      "(pylon mass and inertias, stiffness, static tip deflection, propeller "
                                      "J1/J2, inertia ratio, whirl frequencies without aerodynamics).")
    add_rig_arguments(show)
    show.add_argument("--json", action="store_true", help="print one JSON object {rig, derived} instead of a table")


def run(args) -> int:
    from ..derived import derived_figures

    rig = load_rig(args.config, args.overrides)
    fig = derived_figures(rig)
    if args.json:
        rig_dict = {k: v for k, v in rig.to_dict().items() if not k.startswith("_")}
        print(json.dumps({"rig": rig_dict, "source": rig["_source"], "derived": fig.to_json()}, indent=2))
        return 0
    print(f"rig: {rig.name}  ({rig['_source']})")
    if rig.description:
        print(f"     {rig.description}")
    op = rig.operating
    print(f"rotor speed {op.rotor_speed_rpm:g} rpm ({op.rotation}), airspeed {op.free_stream_min_m_s:g}-"
          f"{op.free_stream_max_m_s:g} m/s; propeller {rig.propeller.model}, {rig.propeller.blades} blades, "
          f"R = {rig.propeller.radius_m * 1e3:g} mm")
    print()
    d = fig.to_json()
    for key, label, scale, unit, fmt in UNITS:
        val = d[key]
        if val is None:
            continue
        shown = fmt.format(val * scale if scale is not None else val)
        print(f"  {label:<46} {shown:>12} {unit}")
    return 0
