# PYTHON_ARGCOMPLETE_OK (shell completion with argcomplete: see the README)
"""The operator CLI ``whirl``: thin. Each subcommand parses its arguments,
loads the rig (and plan), calls one function of a core package and formats
the result as a table, JSON or plots.

Subcommands live in ``whirlrig.rig.commands.<name>`` and are imported only
when used, so ``whirl --help`` stays fast and a broken optional dependency of
one command never breaks another.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# The models' matrices are small (<= a few hundred rows): one BLAS thread is faster than
# several fighting over two cores. Set before numpy is first imported; a user's setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from ..base.errors import RigError
from ..base.signals import SignalLatch

__all__ = ["main", "COMMANDS"]

# name -> (module, one-line help). Each module defines ``configure(parser)`` and ``run(args) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "rig": ("rig_show", "show a rig description with its derived figures (whirl rig show CONFIG)"),
    "propeller": ("propeller", "propeller thrust, torque and power against airspeed (BEMT vs APC data)"),
    "predict": ("predict", "predict the whirl modes and the flutter speed V_crit over an airspeed range"),
    "sweep": ("sweep", "flutter speed V_crit against one rig parameter (e.g. pylon length)"),
    "map": ("map", "stability map over two rig parameters at one airspeed"),
    "uq": ("uq", "Monte-Carlo uncertainty of the flutter speed V_crit, with Sobol' sensitivities"),
    "devices": ("devices", "list the rig's devices and stream a few seconds of readings"),
    "run": ("run", "run a test plan on the rig (or its simulation): the tunnel campaign"),
    "identify": ("identify", "identify frequency and damping of the whirl modes in a recording or CSV"),
    "analyze": ("analyze", "post-process a tunnel-run recording: modes per step, V_crit, report"),
    "calibrate": ("calibrate", "fit pylon stiffness and damping of the rig model to a ground test"),
    "recover": ("recover", "rewrite an unfinished (crashed) MCAP recording as a complete, indexed file"),
}


def _build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="whirl",
        description="whirl-rig: predict, run and analyse a whirl-flutter wind-tunnel test.",
        epilog="Run 'whirl COMMAND --help' for the options of one command.",
    )
    from whirlrig import __version__

    parser.add_argument("--version", action="version", version=f"whirl-rig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text[0].upper() + help_text[1:] + ".")
        if only == name:   # only the chosen command is imported: `whirl --help` imports none
            mod = importlib.import_module(f"{__package__}.commands.{module}")
            mod.configure(sp)
            sp.set_defaults(_run=mod.run)
    return parser


def _command_in(words: list[str]) -> str | None:
    only = next((a for a in words if not a.startswith("-")), None)
    return only if only in COMMANDS else None


def _complete_if_asked() -> None:
    """Shell completion (argcomplete): when the shell asks, answer for the command being typed and exit."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    import argcomplete

    line = os.environ.get("COMP_LINE", "")
    line = line[: int(os.environ.get("COMP_POINT") or len(line))]
    words = line.split()[1:]
    typed = words if line.endswith(" ") else words[:-1]          # the last word may be a command half-typed
    argcomplete.autocomplete(_build_parser(_command_in(typed)))


def main(argv: list[str] | None = None) -> int:
    # stop signals (SIGINT, SIGTERM, SIGHUP, SIGQUIT) are handled from here on, before any device
    # opens: `whirl run` defers them to its runner (the rig goes SAFE), anything else just ends
    latch = SignalLatch()
    args = argparse.Namespace()
    with latch.installed():
        try:
            code = _main(argv, latch, args)
        except KeyboardInterrupt as err:
            signum = getattr(err, "signum", 2)
            print("whirl: interrupted", file=sys.stderr)
            code = 128 + signum
    if argv is None and getattr(args, "_exit_now", False):
        _exit_now(code)
    return code


def _exit_now(code: int) -> None:
    """End the program with ``code`` without the interpreter's teardown, which a native stream left
    waiting on a silent viewer can hold forever (rig/live_link.py). Only once everything is closed:
    the rig is SAFE and the recording complete; what is printed is flushed first."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _main(argv: list[str] | None, latch: SignalLatch, args: argparse.Namespace) -> int:
    _complete_if_asked()
    argv = list(sys.argv[1:] if argv is None else argv)
    # import only the chosen command's module (fast help, isolated failures)
    parser = _build_parser(_command_in(argv))
    parser.parse_args(argv, namespace=args)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    args._signals = latch
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt as err:
        print(f"whirl {args.command}: interrupted", file=sys.stderr)
        return 128 + getattr(err, "signum", 2)
    except BrokenPipeError:
        return 0
    except (RigError, OSError, ValueError) as err:   # one line and a documented code (commands/_exit.py)
        if os.environ.get("WHIRL_TRACEBACK"):
            raise
        from .commands._exit import error_exit

        code, line = error_exit(err)
        print(f"whirl {args.command}: error: {line}", file=sys.stderr)
        return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
