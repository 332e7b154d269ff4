"""``whirl run PLAN.yaml --rig RIG.yaml``: run a test plan on the rig or its digital twin.

Thin: it parses the options, checks the output paths, builds a
:class:`~whirlrig.rig.session.Session` (the console, the operator input and the live view
are its sinks) and prints how the run ended.

``--set KEY=VALUE`` overrides a rig key (``pylon.length_m=0.12``); a key
starting with ``plan.`` overrides a plan key (``plan.limits.min_damping_ratio=0.003``).
``--backend sim --fast`` runs the campaign in simulated time (a rehearsal);
``--backend sim`` without ``--fast`` paces the twin at wall-clock speed.

Exit codes: 0 done, 2 configuration error, 3 an interlock tripped (SAFE),
4 operator abort (SAFE), 5 UNSAFE_UNCONFIRMED (the rig was not confirmed at rest),
128 + n a stop signal n (SAFE: 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP, 131 SIGQUIT).
SAFE always means the rotor and the tunnel were confirmed at rest.
"""

from __future__ import annotations

import json
import re
import sys
from datetime import datetime
from pathlib import Path

from ._common import add_rig_arguments
from ._paths import output_file
from ..session import split_overrides
from ...base.config import load_rig
from ...base.errors import ConfigError
from ...drivers.rigset import BACKENDS

__all__ = ["configure", "run", "split_overrides", "default_recording_path"]


def configure(p):
    p.description = ("Run a test plan on the rig or on its digital twin: preflight, spin-up, then for each "
                     "tunnel speed settle, excite, acquire and assess (identified damping against the "
                     "prediction, extrapolated V_crit), with the safety interlocks armed throughout; "
                     "everything is recorded to one MCAP file. Operator commands on stdin: pause, resume, "
                     "skip, abort, ack; Ctrl-C sends the rig SAFE.")
    p.add_argument("plan", metavar="PLAN.yaml", help="test plan (a path, or a packaged name: demonstrator)")
    add_rig_arguments(p, positional=False)
    for action in p._actions:
        if action.dest == "overrides":
            action.help = ("override a rig value (--set pylon.length_m=0.12) or, with the prefix 'plan.', a plan "
                           "value (--set plan.limits.min_damping_ratio=0.003); repeatable, units as in the key name")
    p.add_argument("--backend", choices=BACKENDS, default="sim",
                   help="sim: the digital twin in process (default); wire: the twin behind the real protocols; "
                        "hardware: the device URLs of the rig file")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="recording file (default recordings/<plan>-<timestamp>.mcap)")
    p.add_argument("--mkdir", action="store_true",
                   help="create the folder of --record / --rrd if it does not exist (else that is an error)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--viewer", dest="viewer", action="store_true", default=None,
                   help="stream to a rerun viewer (default on hardware)")
    g.add_argument("--no-viewer", dest="viewer", action="store_false", help="no live viewer (default with sim)")
    p.add_argument("--rrd", metavar="FILE.rrd", help="save the live-view stream to FILE.rrd instead (headless)")
    p.add_argument("--viewer-bind", metavar="ADDR", default="127.0.0.1",
                   help="address the spawned viewer's gRPC server listens on (default 127.0.0.1: this computer "
                        "only; 0.0.0.0 opens the live stream to the whole network)")
    p.add_argument("--viewer-port", metavar="PORT", type=int, default=9876,
                   help="port of the viewer's gRPC server (default 9876; a viewer already listening there is used)")
    p.add_argument("--fast", action="store_true",
                   help="with --backend sim: run in simulated time, as fast as the computer goes (rehearsal)")
    p.add_argument("--seed", type=int, default=None, help="seed of the digital twin (default: the rig file's sim.seed)")
    p.add_argument("--status-every", type=float, default=None, metavar="S",
                   help="status period in run time (default on a terminal, updated in place: 1 s, 10 s with "
                        "--fast; elsewhere, plain lines: 10 s, 100 s with --fast; 0: none)")
    p.add_argument("--operator", choices=("auto", "stdin", "none"), default=None,
                   help="operator input: stdin (default in real time), auto (--fast default: prompts are "
                        "answered by themselves after 3 s) or none")
    p.add_argument("--script", action="append", default=[], metavar="T:WORD",
                   help="operator word at run time T s, e.g. 120:pause 150:resume (repeatable; rehearsals)")
    p.add_argument("--max-duration", type=float, default=None, metavar="S",
                   help="trip to SAFE after this much run time (a safety net for unattended rehearsals)")
    p.add_argument("--json", action="store_true", help="print the run's summary as one JSON object at the end")
    p.add_argument("-v", "--verbose", action="store_true", help="also print every command and info event")


def default_recording_path(plan_name: str, folder: str | Path = "recordings") -> Path:
    """``recordings/<plan>-<YYYYmmdd-HHMMSS>.mcap`` (the date only names the file; no timing uses it).

    The plan's name is sanitised to letters, digits, ``.``, ``_`` and ``-`` (the plan schema already
    refuses path separators), so the file always lands inside ``folder``.
    """
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", plan_name).lstrip(".")[:100] or "plan"
    return Path(folder) / f"{safe}-{stamp}.mcap"


def _parse_script(items) -> list[tuple[float, str]]:
    out = []
    for it in items:
        t, sep, word = it.partition(":")
        try:
            out.append((float(t), word.strip()))
        except ValueError:
            raise ConfigError("--script", it, "T:WORD with T in seconds, e.g. 120:pause", it) from None
        if not sep or not word.strip():
            raise ConfigError("--script", it, "T:WORD with T in seconds, e.g. 120:pause", it)
    return out


def _print_steps(result, out) -> None:
    if not result.assessments:
        return
    print(f"\n{'step':>4} {'V m/s':>6}  {'backward f Hz':>13} {'zeta %':>7} {'(pred)':>7}  "
          f"{'forward f Hz':>12} {'zeta %':>7} {'(pred)':>7}  {'V_crit extrap':>13}", file=out)
    for a in result.assessments:
        row = f"{a.step_index + 1:4d} {a.v_m_s:6.2f}"
        for name in ("backward", "forward"):
            m = a.mode(name)
            if m is None:
                row += f"  {'--':>13} {'--':>7} {'':>7}"
            else:
                pz = "" if m.predicted_damping_ratio is None else f"{100 * m.predicted_damping_ratio:.2f}"
                row += f"  {m.frequency_hz:13.3f} {100 * m.damping_ratio:7.2f} {pz:>7}"
        ext = ('' if a.v_crit_above_m_s is None else f"> {a.v_crit_above_m_s:.2f}") if a.v_crit_extrapolated_m_s is None \
            else format(a.v_crit_extrapolated_m_s, '.2f')
        row += f"  {ext:>13}"
        if a.error:
            row += f"  ({a.error})"
        print(row, file=out)


def _open_live(args, plan, viewer: bool):
    if not (args.rrd or viewer):
        return None
    from ..live import LiveView

    v_range = (min(plan.speeds_m_s) - 1, plan.max_speed_m_s + 1)
    if args.rrd:
        return LiveView.to_rrd(args.rrd, v_range_m_s=v_range)
    try:
        return LiveView.spawn(v_range_m_s=v_range, bind=args.viewer_bind, port=args.viewer_port)
    except (RuntimeError, OSError) as err:       # no display, no viewer binary: run without it
        print(f"whirl run: warning: no live viewer ({err}); use --rrd FILE to save the stream", file=sys.stderr)
        return None


def _operator(args, clock, script, real_time: bool):
    from ...procedures.operator import NullOperator, ScriptedOperator, StdinOperator

    op_kind = args.operator or ("stdin" if (real_time and sys.stdin is not None and sys.stdin.isatty()) else "auto")
    if op_kind == "stdin":
        return StdinOperator()
    if op_kind == "auto":
        return ScriptedOperator(clock, script, auto_ack_s=3.0)
    return ScriptedOperator(clock, script) if script else NullOperator()


def run(args) -> int:
    from ...drivers.rigset import check_device_urls, refuse_simulated_devices
    from ...procedures.display import StatusDisplay, default_every_s
    from ...procedures.plan import load_plan
    from ..session import build_session

    rig_over, plan_over = split_overrides(args.overrides)
    rig = load_rig(args.config, rig_over)
    check_device_urls(rig)
    plan = load_plan(args.plan, plan_over, rig=rig)
    if args.fast and args.backend == "hardware":
        raise ConfigError("--fast", "backend", "--backend sim or wire (hardware runs in real time)", args.backend)
    refuse_simulated_devices(rig, args.backend)
    # output paths before any work: an explicit folder must exist (or --mkdir); the default
    # recordings/ is ours, and the recorder creates it
    if args.rrd:
        output_file(args.rrd, "--rrd", mkdir=args.mkdir, what="live-view stream")
    record = output_file(args.record or default_recording_path(plan.name), "--record", mkdir=args.mkdir,
                         what="recording",
                         later=not args.record)
    script = _parse_script(args.script)
    real_time = args.backend == "hardware" or not args.fast
    viewer = args.viewer if args.viewer is not None else (args.backend == "hardware")
    out = sys.stdout
    every = args.status_every if args.status_every is not None else default_every_s(out, real_time)
    display = StatusDisplay(out, every_s=every, verbose=args.verbose)
    session = build_session(rig, plan, args.backend, record=record, real_time=not args.fast, seed=args.seed,
                            display=display, operator=lambda clock: _operator(args, clock, script, real_time),
                            live=lambda: _open_live(args, plan, viewer), max_duration_s=args.max_duration,
                            signals=getattr(args, "_signals", None), run_info={"command": " ".join(sys.argv)},
                            plan_file=args.plan)
    result = session.run(on_start=lambda s: display.message(f"whirl run: {s.describe()}"))
    try:
        _report(args, result, record, out)
    except OSError:                               # the terminal is gone (SIGHUP): the recording has it all
        pass
    # a viewer that is up but took no stream can hold the interpreter's exit (rig/live_link.py): the
    # program (not an in-process caller) then ends without the interpreter's teardown
    args._exit_now = bool(getattr(session.live, "holds_exit", False))
    return int(result.exit_code)


def _stop_line(result) -> str:
    """trip -> first reduced command -> zero command -> rotor at rest, with their times."""
    st = result.stop

    def ms(x):
        return "--" if x is None else (f"{1000 * x:.0f} ms" if x < 1 else f"{x:.1f} s")

    zero = "zero command (STOP" + (", acknowledged)" if st.get("zero_acked") else ", NOT acknowledged)")
    rest = "rotor at rest" if result.at_rest else "rest NOT confirmed"
    return (f"stop: trip -> first reduced command {ms(st.get('first_reduced_s'))} -> {zero} "
            f"{ms(st.get('zero_s'))} -> {rest} {ms(st.get('rest_s'))}")


def _report(args, result, record, out) -> None:
    _print_steps(result, out)
    s = result.summary()
    print(f"\nwhirl run: {result.outcome.upper()} after {result.duration_s:.1f} s of run time "
          f"({result.wall_s:.1f} s wall, x{result.sim_speedup:.1f}); {len(result.assessments)} steps assessed; "
          f"{s['samples']} samples recorded, {s['lost']} lost; recording {record}", file=out)
    if args.rrd:
        print(f"live-view stream saved to {args.rrd} (open with: rerun {args.rrd})", file=out)
    for note in result.messages:
        print(f"whirl run: note: {note}", file=sys.stderr)
    if result.stop.get("zero_s") is not None:
        print(f"whirl run: {_stop_line(result)}", file=sys.stderr)
    if result.final_state == "UNSAFE_UNCONFIRMED":
        bar = "!" * 78
        print(f"{bar}\nwhirl run: UNSAFE_UNCONFIRMED: the rig is NOT confirmed at rest.\n"
              f"  why not: {result.rest_reason}\n  stopped because: {result.reason}\n"
              "  Keep clear of the propeller. Cut the motor supply and stop the tunnel by hand, and check the\n"
              f"  rotor before going near it. The recording has the whole run: {record}\n{bar}", file=sys.stderr)
    elif result.exit_code != 0:
        print(f"whirl run: rig SAFE: {result.reason}; at rest: {result.rest_reason}. The recording is closed and "
              "complete.", file=sys.stderr)
    if args.json:
        print(json.dumps(s | {"steps": [a.to_json() for a in result.assessments]}, default=str))
