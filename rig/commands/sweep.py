"""``whirl sweep``: flutter speed against one rig parameter (thesis Figure 4.12), on all cores."""

from __future__ import annotations

import json

import numpy as np

from ._common import add_rig_arguments
from ._paths import output_dir
from ...base.config import load_rig, load_yaml, config_path, rig_from_dict
from ._common import add_speed_arguments, airspeed_grid, parallel_map, parse_param_range, rotor_speed_option


def configure(p):
    p.description = ("Compute V_crit (and which whirl mode goes unstable) for each value of one rig "
                     "parameter, e.g. the pylon length as in the thesis's Figure 4.12. The values run on "
                     "all cores.")
    add_rig_arguments(p)
    p.add_argument("--param", required=True, metavar="KEY=LO:HI:STEP",
                   help="the rig value to vary with its range, e.g. pylon.length_m=0.05:0.14:0.005")
    add_speed_arguments(p)
    p.add_argument("--rigid-blades", action="store_true", help="use the rigid-blade model")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="DIR", help="write a PNG of V_crit against the parameter to DIR")


def _one(task):
    raw, source, overrides, grid, rpm, rigid = task
    from ...predictions.model import build_model, rpm_to_rad_s
    from ...predictions.predict import predict

    rig = rig_from_dict(raw, source, overrides)
    model = build_model(rig, flexible=False if rigid else None)
    pred = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
    b = pred.mode("backward")
    return {"v_crit_m_s": pred.v_crit_m_s, "critical_mode": pred.critical_mode,
            "backward_max_real_part_1_s": float(np.max(b.real_part_1_s)), "model": pred.model}


def run(args) -> int:
    if args.plot:
        output_dir(args.plot, "--plot")
    key, values = parse_param_range(args.param, "--param")
    path = config_path(args.config)
    raw = load_yaml(path)
    rig = load_rig(path, args.overrides + [f"{key}={float(values[0])!r}"])   # validates the key once, clearly
    for v in values[1:]:                  # every value in range, before the work (not in a worker)
        rig_from_dict(raw, str(path), list(args.overrides) + [f"{key}={float(v)!r}"])
    grid = airspeed_grid(rig, args)
    rpm = rotor_speed_option(rig, args.rpm)
    tasks = [(raw, str(path), list(args.overrides) + [f"{key}={float(v)!r}"], grid, rpm, args.rigid_blades)
             for v in values]
    results = parallel_map(_one, tasks, args.jobs)
    out = {"param": key, "values": [float(v) for v in values],
           "v_crit_m_s": [r["v_crit_m_s"] for r in results],
           "critical_mode": [r["critical_mode"] for r in results],
           "backward_max_real_part_1_s": [r["backward_max_real_part_1_s"] for r in results],
           "model": results[0]["model"], "rotor_speed_rpm": rpm,
           "v_range_m_s": [float(grid[0]), float(grid[-1])]}
    if args.plot:
        from ..plotting import plot_sweep

        out_files = plot_sweep(out, args.plot, title=rig.name)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"V_crit against {key} ({out['model']} model, {rpm:g} rpm, {grid[0]:g}-{grid[-1]:g} m/s)")
    print(f"{key:>24} | {'V_crit m/s':>10} | mode")
    for v, vc, cm, sr in zip(values, out["v_crit_m_s"], out["critical_mode"], out["backward_max_real_part_1_s"]):
        label = ("%.2f" % vc) if vc is not None else ("stable" if sr < 0 else "unstable")
        print(f"{v:24.5g} | {label:>10} | {cm or '-'}")
    if args.plot:
        print("figures: " + ", ".join(str(x) for x in out_files))
    return 0
