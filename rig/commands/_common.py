"""Helpers shared by the commands: rig arguments, airspeed grids, running a study (executor, progress)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ...base.config import ROTOR_SPEED_RANGE
from ...base.schema import Field, validate

__all__ = ["add_rig_arguments", "airspeed_grid", "add_speed_arguments", "add_executor_arguments", "model_options",
           "run_study", "study_exit_code", "option_number", "rotor_speed_option"]


def option_number(value, option: str, unit: str, **limits) -> float | None:
    """A numeric command-line option checked like a rig key: finite, in ``limits`` (``minimum``,
    ``maximum``, ``why``), with ``unit`` (a key suffix of :data:`~whirlrig.base.schema.UNITS`) for
    the "did you mean" hint. None stays None."""
    return None if value is None else validate(Field("float", unit=unit, **limits), value, option, "")


def rotor_speed_option(rig, rpm) -> float:
    """``--rpm`` checked like ``operating.rotor_speed_rpm``, or the rig's rotor speed."""
    checked = option_number(rpm, "--rpm", "rpm", **ROTOR_SPEED_RANGE)
    return float(rig.operating.rotor_speed_rpm) if checked is None else checked


def add_speed_arguments(p, v_max_help: str = "rig operating range") -> None:
    p.add_argument("--v-min", type=float, metavar="M_S", help="lowest airspeed in m/s (default: rig operating range)")
    p.add_argument("--v-max", type=float, metavar="M_S", help=f"highest airspeed in m/s (default: {v_max_help})")
    p.add_argument("--v-step", type=float, metavar="M_S", help="airspeed step in m/s (default: rig, 0.1)")
    p.add_argument("--rpm", type=float, metavar="RPM", help="rotor speed in rpm (default: the rig's rotor_speed_rpm)")


def model_options(args, **kw):
    """The study's :class:`~whirlrig.rig.studies.spec.ModelOptions` from the speed and model flags."""
    from ..studies.spec import ModelOptions

    return ModelOptions(rigid_blades=bool(getattr(args, "rigid_blades", False)),
                        aero=False if getattr(args, "no_aero", False) else None,
                        v_min_m_s=getattr(args, "v_min", None), v_max_m_s=getattr(args, "v_max", None),
                        v_step_m_s=getattr(args, "v_step", None), **kw)


def airspeed_grid(rig, args) -> np.ndarray:
    """The airspeed grid [m/s] of ``--v-min/--v-max/--v-step`` (defaults: the rig's operating range)."""
    return model_options(args).grid(rig)


def add_executor_arguments(p) -> None:
    """``--jobs`` and ``--cluster``: where a study's points run."""
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes of the local pool (default: all cores; 1: in this process)")
    p.add_argument("--cluster", metavar="tcp://HOST:PORT",
                   help="run the points on a Dask distributed cluster (its scheduler's address; the workers "
                        "need whirl-rig installed) instead of the local pool")


def run_study(study, args, command: str, items: list | None = None):
    """Run ``study``'s points on the executor of ``--jobs``/``--cluster`` with a progress bar."""
    from ..progress import progress_bar
    from ..studies import make_executor, run_points
    from ..studies.run import study_items

    items = study_items(study) if items is None else items
    executor = make_executor(getattr(args, "jobs", None), getattr(args, "cluster", None), points=len(items))
    with progress_bar(len(items), f"whirl {command}", "column" if command == "map" else "point") as advance:
        return run_points(study, executor, advance, items=items)


def study_exit_code(run, command: str, label=lambda i: f"#{i}") -> int:
    """One line on standard error for what is missing, and the exit code: 130 interrupted, 2 points lost
    to dying workers (after retries), 0 otherwise (a point's own failure is a warning, not an exit)."""
    n = len(run.results)
    for i, err in sorted(run.errors.items()):
        print(f"whirl {command}: warning: point {label(i)} failed: {err}", file=sys.stderr)
    if run.interrupted:
        print(f"whirl {command}: interrupted: {run.done} of {n} points done (kept above)", file=sys.stderr)
        return 130
    if run.lost:
        lost = ", ".join(label(i) for i in sorted(run.lost))
        reason = next(iter(run.lost.values()))
        print(f"whirl {command}: error: {len(run.lost)} of {n} points lost, their worker died ({reason}): {lost}; "
              f"the other {n - len(run.lost)} are above", file=sys.stderr)
        return 2
    return 0


def _config_completer(prefix, **_):
    """Shell completion of CONFIG: the packaged rig names, then YAML files (argcomplete)."""
    from importlib import resources
    from pathlib import Path

    names = [x.name[:-5] for x in (resources.files("whirlrig.rig") / "configs").iterdir() if x.name.endswith(".yaml")]
    folder = Path(prefix).parent if prefix else Path(".")
    files = [str(p) + ("/" if p.is_dir() else "") for p in folder.glob("*")
             if p.is_dir() or p.suffix in (".yaml", ".yml")] if folder.is_dir() else []
    return [c for c in sorted(names) + sorted(files) if c.startswith(prefix)]


def add_rig_arguments(p: argparse.ArgumentParser, positional: bool = True) -> None:
    """The rig file and ``--set`` overrides, shared by every command that takes a rig."""
    if positional:
        arg = p.add_argument("config", metavar="CONFIG",
                             help="rig description YAML (a path, or a packaged name: flexible_pylon, "
                                  "rigid_pylon_springs, gaudemaris_test_case)")
    else:
        arg = p.add_argument("--rig", dest="config", metavar="RIG.yaml", required=True,
                             help="rig description YAML (a path or a packaged name)")
    arg.completer = _config_completer
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one rig value with a dotted key, e.g. --set pylon.length_m=0.12 "
                        "(repeatable; units as in the key name)")
