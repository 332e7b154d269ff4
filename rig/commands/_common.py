"""Helpers shared by the commands: rig arguments, parameter ranges, airspeed grids, the process pool."""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable

import numpy as np

from ...base.errors import ConfigError

__all__ = ["add_rig_arguments", "parse_param_range", "airspeed_grid", "parallel_map", "add_speed_arguments"]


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
    if not hi > lo:
        raise ConfigError(option, key, "HI greater than LO", rng)
    if count:
        if third < 2 or third != int(third):
            raise ConfigError(option, key, "a whole number N >= 2 of points", parts[2])
        values = np.linspace(lo, hi, int(third))
    else:
        if not third > 0:
            raise ConfigError(option, key, "a positive STEP", parts[2])
        n = int(np.floor((hi - lo) / third + 1e-9)) + 1
        values = lo + third * np.arange(n)
    return key.strip(), values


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
    if step <= 0:
        raise ConfigError("--v-step", "v_step", "a positive step in m/s", step)
    if hi < lo:
        raise ConfigError("--v-max", "v_max", f"an airspeed >= v-min ({lo})", hi)
    if lo < 0:
        raise ConfigError("--v-min", "v_min", "an airspeed >= 0", lo)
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
