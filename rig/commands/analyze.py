"""``whirl analyze``: post-process a tunnel-run recording (MCAP), finished or crashed.

Thin: it checks the paths and options, calls :func:`whirlrig.rig.offline.analyze` (the
pipeline: windows, re-identification, prediction at the measured point, extrapolated V_crit)
and prints a table or one JSON object; ``--report DIR`` writes the figures and report from the
same result (:func:`whirlrig.rig.report.write_analysis_report`).
"""

from __future__ import annotations

import json
import math

from ...base.errors import ConfigError
from ..offline import RecordingAnalysis, clean_json
from ..offline import analyze as analyze_recording

__all__ = ["configure", "run", "print_table"]


def configure(p):
    p.description = ("Post-process a tunnel-run recording (MCAP; also one that was never closed): per "
                     "acquisition window the modes re-identified from the raw pitch and yaw accelerations "
                     "(and the run's own result) against the prediction at the measured speed and rpm, "
                     "the extrapolated flutter speed with its interval, figures and a report.")
    p.add_argument("recording", metavar="RECORDING.mcap", help="recording written by 'whirl run --record'")
    p.add_argument("--rig", dest="config", metavar="RIG.yaml",
                   help="rig description for the prediction (default: the one stored in the recording)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one rig value (repeatable), e.g. --set pylon.length_m=0.12")
    p.add_argument("--report", metavar="DIR", help="write the figures (PNG) and report.md to DIR")
    p.add_argument("--html", action="store_true", help="with --report: also write report.html")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--method", choices=("auto", "era", "logdec", "ssi", "rdt"),
                   help="identification method (default: the plan's, else auto)")
    p.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="identification band in Hz (default: the plan's band)")
    p.add_argument("--rigid-blades", action="store_true",
                   help="predict with the rigid-blade model (fast) instead of the rig's model")
    p.add_argument("--model-source", choices=("auto", "updated", "prior"), default="auto",
                   help="which of the recording's rigs predicts: 'updated' the one the campaign's ground test "
                        "updated (rig.updated.yaml), 'prior' the rig the run started from (rig.yaml); default "
                        "'auto': the updated one when the recording holds one")
    p.add_argument("--no-prediction", action="store_true", help="identification and extrapolation only")
    p.add_argument("--v-step", type=float, default=0.25, metavar="M_S",
                   help="speed step of the predicted curves in m/s (default 0.25)")


def _fmt(x, spec=".3f", none="-"):
    return none if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def print_table(res: RecordingAnalysis) -> None:
    rep = res.data.reader.report
    state = "complete" if rep.complete else f"UNFINISHED (recovered {rep.messages} messages)"
    print(f"recording {res.path}: {state}; {len(res.steps)} windows")
    if res.rig is not None:
        print(f"rig {res.rig.name} from {res.rig_source}; {res.model_name} model"
              + {"updated": " (updated from the ground test)", "prior": " (prior: not updated from measurements)"}
              .get(res.prediction_source, ""))
    print(f"{'step':>4} {'V m/s':>6} {'rpm':>6} | {'mode':>8} {'f Hz':>7} {'+-':>6} {'zeta %':>7} {'+-':>6} |"
          f" {'pred f':>7} {'pred z%':>7} | {'run f':>7} {'run z%':>7}")
    for s in res.steps:
        r = s.record
        head = f"{r.step_index + 1:>4} {r.v_m_s:6.2f} {r.rpm:6.0f}"
        warned = () if s.identification is None else s.identification.warnings
        if s.error or not s.modes:
            print(f"{head} | {s.error or 'no mode identified'}")
        else:
            _print_modes(head, s)
        for w in warned:                 # a limit cycle, a sustained oscillation, a method misused
            print(f"{'':>18} | warning: {w}")
    ex = res.extrapolation
    print()
    if ex is not None and ex.v_crit_m_s is not None:
        lo, hi = ex.interval_m_s
        print(f"extrapolated V_crit = {ex.v_crit_m_s:.2f} m/s, {100 * ex.confidence:.0f} % interval "
              f"[{_fmt(lo, '.2f')}, {_fmt(hi, '.2f', 'inf')}] ({ex.message})")
    elif ex is not None:
        lo = ex.interval_m_s[0] if ex.interval_m_s else None
        above = (f"; above {lo:.2f} m/s, the {100 * ex.confidence:.0f} % interval's lower end"
                 if lo is not None and math.isfinite(lo) else "")
        print(f"extrapolated V_crit: none ({ex.message}){above}")
    if res.prediction is not None:
        vc = res.prediction.v_crit_m_s
        print(f"predicted V_crit = {_fmt(vc, '.2f', 'none in range')} m/s at {res.prediction_rpm:.0f} rpm "
              f"({res.model_name})")
    prior, upd = res.data.prediction, res.data.updated_prediction
    if upd is not None:
        iv = upd.v_crit_interval_m_s
        print(f"the run's predictions: prior V_crit = {_fmt(None if prior is None else prior.v_crit_m_s, '.2f')} m/s, "
              f"updated from the ground test {_fmt(upd.v_crit_m_s, '.2f')} m/s"
              + ("" if not iv else f" [{_fmt(iv[0], '.2f')}, {_fmt(iv[1], '.2f')}]"))
    run_vc, run_iv = res.run_v_crit
    if run_vc is not None:
        print(f"the run's own extrapolation: V_crit = {run_vc:.2f} m/s")
    for n in res.notes:
        print(f"note: {n}")


def _print_modes(head: str, s) -> None:
    """One row per identified mode of a step: measured, predicted, the run's own."""
    run_modes = {m.get("name"): m for m in (s.run or {}).get("modes", [])}
    for m in s.modes:
        chosen = s.selected.get(m.whirl) is m
        p = s.predicted_mode(m.whirl) if chosen else None
        rm = run_modes.get(m.whirl) if chosen else None
        print(f"{head} | {m.whirl if chosen else 'other':>8} {m.frequency_hz:7.3f} {_fmt(m.frequency_std_hz, '6.4f'):>6} "
              f"{100 * m.damping_ratio:7.3f} {_fmt(None if m.damping_ratio_std is None else 100 * m.damping_ratio_std, '6.3f'):>6} |"
              f" {_fmt(None if p is None else p.frequency_hz, '7.3f'):>7} "
              f"{_fmt(None if p is None else 100 * p.damping_ratio, '7.3f'):>7} |"
              f" {_fmt(None if rm is None else rm.get('frequency_hz'), '7.3f'):>7} "
              f"{_fmt(None if rm is None or rm.get('damping_ratio') is None else 100 * rm['damping_ratio'], '7.3f'):>7}")
        head = " " * len(head)


def run(args) -> int:
    from ._common import option_number
    from ._paths import input_file, output_dir

    input_file(args.recording, "recording")
    if args.report:
        output_dir(args.report, "--report")
    rig = None
    if args.config and not args.no_prediction:
        from ...base.config import load_rig

        rig = load_rig(args.config, args.overrides)
    if args.band is not None and not (0 < args.band[0] < args.band[1] < math.inf):
        raise ConfigError("--band", "band", "0 < LO < HI in Hz", args.band)
    option_number(args.v_step, "--v-step", "m_s", minimum=0.01, maximum=10.0,
                  why="the speed step of the predicted curves")
    res = analyze_recording(args.recording, rig=rig, overrides=args.overrides, method=args.method,
                            band_hz=tuple(args.band) if args.band else None,
                            flexible=False if args.rigid_blades else None, v_step_m_s=args.v_step,
                            with_prediction=not args.no_prediction, model_source=args.model_source)
    files = []
    if args.report:
        from ..report import write_analysis_report

        files = write_analysis_report(res, args.report, html=args.html)
    if args.json:
        out = res.to_json()
        out["report"] = None if not args.report else {"dir": str(args.report), "files": [str(f) for f in files]}
        print(json.dumps(clean_json(out), indent=1, allow_nan=False))
        return 0
    print_table(res)
    if files:
        print("report: " + ", ".join(str(f) for f in files))
    return 0
