"""Helpers shared by the commands: rig arguments, parameter ranges, airspeed grids, the process pool."""

from __future__ import annotations

import argparse
import math
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable

import numpy as np

from ...base.config import MAX_SPEEDS as MAX_POINTS
from ...base.config import ROTOR_SPEED_RANGE
from ...base.schema import Field, validate
from ...base.errors import ConfigError, Verbatim

__all__ = ["add_rig_arguments", "parse_param_range", "airspeed_grid", "parallel_map", "add_speed_arguments",
           "require_hardware_urls", "option_number", "rotor_speed_option"]


def parse_param_range(spec: str, option: str, count: bool = False) -> tuple[str, np.ndarray]:
    """Parse ``KEY=LO:HI:STEP`` (or ``KEY=LO:HI:N`` with ``count=True``) into a key and values."""
    what = "KEY=LO:HI:N (N points)" if count else "KEY=LO:HI:STEP"
    key, sep, rng = spec.partition("=")
    parts = rng.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise ConfigError(option, spec, f"{what}, e.g. pylon.length_m=0.05:0.14:" + ("10" if count else "0.005"), spec)
    try:
        lo, hi, third = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(option, key, f"numbers in {what}", rng) from None
    if not all(math.isfinite(x) for x in (lo, hi, third)):
        raise ConfigError(option, key, f"finite numbers in {what}", rng)
    if not hi > lo:
        raise ConfigError(option, key, "HI greater than LO", rng)
    n = third if count else (hi - lo) / third + 1 if third > 0 else 0
    if count and (third < 2 or third != int(third)):
        raise ConfigError(option, key, "a whole number N >= 2 of points", parts[2])
    if not count and not third > 0:
        raise ConfigError(option, key, "a positive STEP", parts[2])
    if n > MAX_POINTS:
        raise ConfigError(option, key, f"at most {MAX_POINTS} values", rng, hint=f"{n:.3g} values")
    if count:
        values = np.linspace(lo, hi, int(third))
    else:
        values = lo + third * np.arange(int(np.floor((hi - lo) / third + 1e-9)) + 1)
    return key.strip(), values


def option_number(value, option: str, unit: str, **limits) -> float | None:
    """A numeric command-line option checked like a rig key: finite, in ``limits`` (``minimum``,
    ``maximum``, ``why``), with ``unit`` (a key suffix of :data:`~whirlrig.base.schema.UNITS`) for
    the "did you mean" hint. None stays None."""
    return None if value is None else validate(Field("float", unit=unit, **limits), value, option, "")


def rotor_speed_option(rig, rpm) -> float:
    """``--rpm`` checked like ``operating.rotor_speed_rpm``, or the rig's rotor speed."""
    checked = option_number(rpm, "--rpm", "rpm", **ROTOR_SPEED_RANGE)
    return float(rig.operating.rotor_speed_rpm) if checked is None else checked


def add_speed_arguments(p) -> None:
    p.add_argument("--v-min", type=float, metavar="M_S", help="lowest airspeed in m/s (default: rig operating range)")
    p.add_argument("--v-max", type=float, metavar="M_S", help="highest airspeed in m/s (default: rig operating range)")
    p.add_argument("--v-step", type=float, metavar="M_S", help="airspeed step in m/s (default: rig, 0.1)")
    p.add_argument("--rpm", type=float, metavar="RPM", help="rotor speed in rpm (default: the rig's rotor_speed_rpm)")


def airspeed_grid(rig, args) -> np.ndarray:
    op = rig.operating
    lo = op.free_stream_min_m_s if args.v_min is None else args.v_min
    hi = op.free_stream_max_m_s if args.v_max is None else args.v_max
    step = op.free_stream_step_m_s if args.v_step is None else args.v_step
    for name, x in (("--v-min", lo), ("--v-max", hi), ("--v-step", step)):
        if not math.isfinite(x):
            raise ConfigError(name, name[2:].replace("-", "_"), "a finite airspeed in m/s", x)
    if step <= 0:
        raise ConfigError("--v-step", "v_step", "a positive step in m/s", step)
    if hi < lo:
        raise ConfigError("--v-max", "v_max", f"an airspeed >= v-min ({lo})", hi)
    if lo < 0:
        raise ConfigError("--v-min", "v_min", "an airspeed >= 0", lo)
    if (hi - lo) / step + 1 > MAX_POINTS:
        raise ConfigError("--v-step", "v_step", f"a step giving at most {MAX_POINTS} airspeeds", step)
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + step * np.arange(n)


def parallel_map(fn: Callable, items: Iterable, jobs: int | None = None) -> list:
    """Map ``fn`` over ``items`` on all cores (processes); ``jobs=1`` runs in this process."""
    items = list(items)
    jobs = jobs or os.cpu_count() or 1
    if jobs <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with ProcessPoolExecutor(max_workers=min(jobs, len(items))) as ex:
        return list(ex.map(fn, items, chunksize=max(1, len(items) // (4 * jobs))))


def add_rig_arguments(p: argparse.ArgumentParser, positional: bool = True) -> None:
    """The rig file and ``--set`` overrides, shared by every command that takes a rig."""
    if positional:
        p.add_argument("config", metavar="CONFIG",
                       help="rig description YAML (a path, or a packaged name: flexible_pylon, "
                            "rigid_pylon_springs, gaudemaris_test_case)")
    else:
        p.add_argument("--rig", dest="config", metavar="RIG.yaml", required=True,
                       help="rig description YAML (a path or a packaged name)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one rig value with a dotted key, e.g. --set pylon.length_m=0.12 "
                        "(repeatable; units as in the key name)")


def require_hardware_urls(rig, backend: str) -> None:
    """With ``--backend hardware``, refuse a rig whose devices are simulated (``sim://`` URLs, a
    ``sim://`` pitot, or no device entry, which defaults to ``sim://``), naming them: the operator
    asked for the real rig and must never get the digital twin quietly."""
    if backend != "hardware":
        return
    dev = rig.get("devices") or {}
    simulated = []
    for kind in ("pwm", "tach", "accel", "tunnel"):
        sec = dev.get(kind)
        url = "sim:// (no entry)" if sec is None else str(sec.get("url", ""))
        if url.lower().startswith("sim://"):
            simulated.append(f"{kind} {url}")
        pitot = "" if sec is None else str(sec.get("pitot_url") or "")
        if pitot.lower().startswith("sim://"):
            simulated.append(f"{kind}.pitot_url {pitot}")
    if simulated:
        raise ConfigError(rig.get("_source", "<rig>"), "devices",
                          "hardware device URLs for --backend hardware (serial://..., can://socketcan/..., manual://); "
                          "--backend sim or wire runs the digital twin", Verbatim("simulated: " + ", ".join(simulated)))

