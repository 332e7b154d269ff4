"""``whirl predict``: whirl modes and flutter speed over an airspeed range."""

from __future__ import annotations

import json

import numpy as np

from ...base.config import load_rig
from ._common import add_rig_arguments, add_speed_arguments, airspeed_grid, rotor_speed_option
from ._paths import output_dir


def configure(p):
    p.description = ("Predict the backward and forward whirl modes of the rig (frequency, damping, "
                     "phase, amplitude ratio, aerodynamic work) over an airspeed range and the flutter "
                     "speed V_crit where a mode's damping crosses zero (found by root-finding, not the "
                     "nearest grid point).")
    add_rig_arguments(p)
    add_speed_arguments(p)
    p.add_argument("--rigid-blades", action="store_true",
                   help="use the rigid-blade model (2 DOF: pylon pitch and yaw) instead of the flexible blades")
    p.add_argument("--no-aero", action="store_true",
                   help="drop the aerodynamic forces (structure and gyroscopic coupling only)")
    p.add_argument("--json", action="store_true", help="print one JSON object (see README) instead of a table")
    p.add_argument("--plot", metavar="DIR", help="write PNG figures (frequency and damping vs V, root locus) to DIR")


def prediction_for(rig, args):
    """(model, prediction) for the command-line options."""
    from ...predictions.model import build_model, rpm_to_rad_s
    from ...predictions.predict import predict

    flexible = False if args.rigid_blades else None
    model = build_model(rig, flexible=flexible, aero=False if args.no_aero else None)
    rpm = rotor_speed_option(rig, args.rpm)
    grid = airspeed_grid(rig, args)
    return model, predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)


def run(args) -> int:
    if args.plot:
        output_dir(args.plot, "--plot")
    rig = load_rig(args.config, args.overrides)
    model, pred = prediction_for(rig, args)
    if args.plot:
        from pathlib import Path

        from ..plotting import plot_blade_deformation, plot_prediction

        files = plot_prediction(pred, args.plot, title=rig.name)
        if hasattr(model.core, "blade"):  # flexible blades: Figure 4.23 at the highest airspeed
            from ...predictions.deformation import whirl_mode_deformation
            from ...predictions.model import rpm_to_rad_s

            v = float(pred.v_m_s[-1])
            d = whirl_mode_deformation(model, v, rpm_to_rad_s(pred.rotor_speed_rpm), "backward")
            files.append(plot_blade_deformation(d, Path(args.plot) / "blade_deformation_backward.png",
                                                title=f"{rig.name}: backward whirl mode at {v:g} m/s"))
    if args.json:
        print(json.dumps(pred.to_json(), indent=1))
        return 0
    print(f"rig {rig.name}: {pred.model} model, {pred.rotor_speed_rpm:g} rpm, "
          f"{pred.v_m_s[0]:g}-{pred.v_m_s[-1]:g} m/s ({len(pred.v_m_s)} speeds, {pred.refinements} refinement points)")
    b, f = pred.mode("backward"), pred.mode("forward")
    print(f"{'V m/s':>7} | {'backward f Hz':>13} {'zeta %':>7} {'sigma 1/s':>9} | {'forward f Hz':>12} {'zeta %':>7} {'sigma 1/s':>9}")
    step = max(1, len(pred.v_m_s) // 13)
    for i in list(range(0, len(pred.v_m_s), step)) + ([len(pred.v_m_s) - 1] if (len(pred.v_m_s) - 1) % step else []):
        print(f"{pred.v_m_s[i]:7.2f} | {b.frequency_hz[i]:13.3f} {100 * b.damping_ratio[i]:7.2f} {b.real_part_1_s[i]:9.4f} |"
              f" {f.frequency_hz[i]:12.3f} {100 * f.damping_ratio[i]:7.2f} {f.real_part_1_s[i]:9.4f}")
    print()
    for m in pred.modes:
        state = (f"crosses zero damping at V_crit = {m.v_crit_m_s:.2f} m/s" if m.v_crit_m_s is not None
                 else ("unstable over the whole range" if np.all(m.real_part_1_s >= 0)
                       else ("stable over the whole range" if np.all(m.real_part_1_s < 0)
                             else "unstable at the lowest speed, stable above")))
        print(f"{m.name:>8} whirl: {state}; phase {np.nanmean(m.phase_deg):+.0f} deg, R = {np.nanmean(m.amplitude_ratio):.2f}")
    if pred.v_crit_m_s is not None:
        print(f"\nflutter speed V_crit = {pred.v_crit_m_s:.2f} m/s ({pred.critical_mode} whirl)")
    else:
        print("\nno flutter crossing in this airspeed range")
    if args.plot:
        print("figures: " + ", ".join(str(x) for x in files))
    return 0
