"""``whirl sweep``: flutter speed against one rig parameter (thesis Figure 4.12), on all cores or a cluster."""

from __future__ import annotations

import json

from ._common import (add_executor_arguments, add_rig_arguments, add_speed_arguments, model_options, run_study,
                      study_exit_code)

ROTOR_SPEED_KEY = "operating.rotor_speed_rpm"


def configure(p):
    p.description = ("Compute V_crit (and which whirl mode goes unstable) for each value of one rig "
                     "parameter, e.g. the pylon length as in the thesis's Figure 4.12. Any rig key, the rotor "
                     "speed operating.rotor_speed_rpm included; each point is predicted from its own rig. "
                     "The values run on all cores (or a Dask cluster).")
    add_rig_arguments(p)
    p.add_argument("--param", required=True, metavar="KEY=LO:HI:STEP",
                   help="the rig value to vary with its range, e.g. pylon.length_m=0.05:0.14:0.005")
    add_speed_arguments(p)
    p.add_argument("--rigid-blades", action="store_true", help="use the rigid-blade model")
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="DIR", help="write a PNG of V_crit against the parameter to DIR")


def base_with_rpm(args, swept_keys) -> "RigBase":  # noqa: F821 - imported lazily
    """The base rig with ``--rpm`` as an override of operating.rotor_speed_rpm (one path for the rotor speed)."""
    from ...base.errors import ConfigError
    from ..studies import RigBase

    from ._common import rotor_speed_option

    overrides = list(args.overrides)
    if args.rpm is not None:
        rotor_speed_option(None, args.rpm)                  # checked like operating.rotor_speed_rpm
        if ROTOR_SPEED_KEY in swept_keys:
            raise ConfigError("--rpm", ROTOR_SPEED_KEY, "either --rpm or the rotor speed as a study parameter, not both",
                              args.rpm)
        overrides.append(f"{ROTOR_SPEED_KEY}={float(args.rpm)!r}")
    return RigBase.load(args.config, overrides)


def run(args) -> int:
    from ..studies import Parameter, Sweep, sweep_result
    from ._paths import output_dir

    if args.plot:
        output_dir(args.plot, "--plot")
    param = Parameter.from_spec(args.param, "--param")
    study = Sweep(base_with_rpm(args, param.keys), param, model_options(args))
    study.check()                                  # every key validated once, here, with a clear message
    rig_name = study.base.rig().name
    run_ = run_study(study, args, "sweep")
    out = sweep_result(study, run_)
    files = []
    if args.plot and run_.done:
        from ..plotting import plot_sweep

        files = plot_sweep(out, args.plot, title=rig_name)
    _print(out, args, param.values)
    if files and not args.json:
        print("figures: " + ", ".join(str(x) for x in files))
    return study_exit_code(run_, "sweep", label=lambda i: f"{param.name}={param.values[i]:g}")


def _print(out: dict, args, values) -> None:
    if args.json:
        print(json.dumps(out, indent=1))
        return
    key, rpm, rng = out["param"], out["rotor_speed_rpm"], out["v_range_m_s"]
    speed = f"{rpm:g} rpm" if rpm is not None else "rotor speed per point"
    span = f"{rng[0]:g}-{rng[1]:g} m/s" if rng is not None else "airspeed range per point"
    print(f"V_crit against {key} ({out['model']} model, {speed}, {span})")
    per_rpm = rpm is None and key != ROTOR_SPEED_KEY       # the rotor speed varies, and is not the parameter
    print(f"{key:>24} | {'V_crit m/s':>10} | mode" + (" | rpm" if per_rpm else ""))
    for i, v in enumerate(values):
        vc, cm, sr = out["v_crit_m_s"][i], out["critical_mode"][i], out["backward_max_real_part_1_s"][i]
        if sr is None:
            label = "missing"
        else:
            label = ("%.2f" % vc) if vc is not None else ("stable" if sr < 0 else "unstable")
        extra = f" | {out['rotor_speed_rpm_per_point'][i]:g}" if per_rpm and sr is not None else ""
        print(f"{v:24.5g} | {label:>10} | {cm or '-'}{extra}")
