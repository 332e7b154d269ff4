"""``whirl calibrate``: fit the structural model of the rig to a ground test and write the updated rig file.

Thin: it checks the paths and options, calls :func:`whirlrig.rig.calibration.calibrate` (identify
each tunnel-off window, fit the pylon's parameters, re-predict V_crit with its interval, write
and read back the calibrated rig) and prints a table or one JSON object; ``--report DIR`` writes
the figure and report from the same result.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ...base.errors import ConfigError
from ..calibration import PYLON_KEYS, Calibration
from ..calibration import calibrate as calibrate_recording

__all__ = ["configure", "run", "print_calibration"]


def configure(p):
    from ._common import add_rig_arguments

    p.description = ("Fit the pylon stiffness and damping of the rig model to a ground test (tunnel off: "
                     "rotor still, then a rotor-speed sweep at zero wind), write the calibrated rig file "
                     "and re-predict the flutter speed with the nominal and the calibrated pylon.")
    p.add_argument("recording", metavar="RECORDING", help="ground-test recording (MCAP; one window per rotor speed)")
    add_rig_arguments(p, positional=False)
    p.add_argument("-o", "--output", required=True, metavar="CALIBRATED.yaml", help="calibrated rig file to write")
    p.add_argument("--separate", action="store_true",
                   help="fit pitch and yaw separately even when the nominal pylon is round (symmetric)")
    p.add_argument("--stiffness-only", action="store_true", help="hold the damping at its nominal value")
    p.add_argument("--rigid-blades", action="store_true",
                   help="use the rigid-blade model (fast) instead of the rig's model")
    p.add_argument("--method", choices=("auto", "era", "logdec", "ssi", "rdt"),
                   help="identification method (default: the plan's, else auto)")
    p.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="identification band in Hz")
    p.add_argument("--rpm", type=float, metavar="RPM",
                   help="rotor speed of the V_crit re-prediction (default: the rig's rotor_speed_rpm)")
    p.add_argument("--v-max", type=float, metavar="M_S",
                   help="highest speed of the V_crit search in m/s (default 1.5 x the rig's operating maximum)")
    p.add_argument("--report", metavar="DIR", help="write calibration.png and calibration.md to DIR")
    p.add_argument("--html", action="store_true", help="with --report: also write calibration.html")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def print_calibration(cal: Calibration) -> None:
    print(f"ground test {cal.recording}: {len(cal.points)} points; {cal.model_name} model; "
          f"{'symmetric pylon (one K, one C)' if cal.symmetric else 'pitch and yaw fitted separately'}")
    print(f"{'rpm':>6} | {'mode':>8} {'f Hz':>7} {'zeta %':>7} | {'nominal f':>9} {'zeta %':>7} | "
          f"{'fitted f':>8} {'zeta %':>7}")
    from ..report import _nearest

    for p, b, a in zip(cal.points, cal.result_before, cal.result.predicted):
        for m in p.modes:
            nb, na = _nearest(m, b), _nearest(m, a)
            print(f"{p.rpm:6.0f} | {m.whirl:>8} {m.frequency_hz:7.3f} {100 * m.damping_ratio:7.3f} | "
                  f"{nb.frequency_hz:9.3f} {100 * nb.damping_ratio:7.3f} | {na.frequency_hz:8.3f} "
                  f"{100 * na.damping_ratio:7.3f}")
    print()
    for k in cal.fitted:
        print(f"{('pylon.' + k) if k in PYLON_KEYS else k:<30} nominal {cal.nominal[k]:10.5g}  fitted "
              f"{cal.fitted[k]:10.5g} +- {cal.fitted_std[k]:.2g}  (x{cal.fitted[k] / cal.nominal[k]:.4f})")
    vb = "none" if cal.v_crit_before is None else f"{cal.v_crit_before:.2f} m/s"
    va = "none" if cal.v_crit_after is None else f"{cal.v_crit_after:.2f} m/s"
    if cal.v_crit_interval is not None:
        va += f", 90 % interval [{cal.v_crit_interval[0]:.2f}, {cal.v_crit_interval[1]:.2f}] (updated from the ground test)"
    print(f"\nV_crit at {cal.v_crit_rpm:.0f} rpm: nominal {vb} -> calibrated {va}")
    if cal.output:
        print(f"calibrated rig: {cal.output}")
    for n in cal.notes:
        print(f"note: {n}")


def run(args) -> int:
    from ...base.config import load_rig
    from ._common import option_number, rotor_speed_option
    from ._paths import input_file, output_dir, output_file

    input_file(args.recording, "recording")
    output_file(args.output, "-o")
    if args.report:
        output_dir(args.report, "--report")
    rig = load_rig(args.config, args.overrides)
    if args.band is not None and not (0 < args.band[0] < args.band[1] < math.inf):
        raise ConfigError("--band", "band", "0 < LO < HI in Hz", args.band)
    if args.rpm is not None:
        rotor_speed_option(rig, args.rpm)
    option_number(args.v_max, "--v-max", "m_s", positive=True, maximum=300.0, why="a subsonic airspeed")
    if Path(args.output).resolve() == Path(args.recording).resolve():
        raise ConfigError("-o", "output", "a rig file different from the recording", args.output)
    cal = calibrate_recording(args.recording, rig, config=args.config, overrides=args.overrides, output=args.output,
                              flexible=False if args.rigid_blades else None, method=args.method,
                              band_hz=tuple(args.band) if args.band else None,
                              symmetric=False if args.separate else None, fit_damping=not args.stiffness_only,
                              rpm=args.rpm, v_max_m_s=args.v_max)
    files = []
    if args.report:
        from ..report import write_calibration_report

        files = write_calibration_report(cal, args.report, html=args.html)
    if args.json:
        out = cal.to_json()
        out["report"] = [str(f) for f in files] or None
        print(json.dumps(out, indent=1, allow_nan=False))
        return 0
    print_calibration(cal)
    if files:
        print("report: " + ", ".join(str(f) for f in files))
    return 0
