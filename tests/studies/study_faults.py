"""Faulty worker functions for the executor tests: importable by name in the workers (pytest pythonpath).

A chunk's items are dicts; ``die`` in an item makes the worker process exit hard (as a crash or an
out-of-memory kill would): ``"always"`` every time, ``"once:PATH"`` only while the marker file PATH
does not exist yet (it is created just before dying).
"""

import os
from pathlib import Path

from whirlrig.rig.studies.points import evaluate_chunk


def _maybe_die(item) -> None:
    how = item.get("die") if isinstance(item, dict) else None
    if how == "always":
        os._exit(3)
    if isinstance(how, str) and how.startswith("once:"):
        marker = Path(how[5:])
        if not marker.exists():
            marker.write_text("died once")
            os._exit(3)


def echo(chunk) -> list:
    """The items' ``x`` back, dying where an item says so."""
    out = []
    for item in chunk.items:
        _maybe_die(item)
        out.append({"x": item["x"], "pid": os.getpid()})
    return out


def die_at_length(chunk) -> list:
    """The real evaluation, except that a point with pylon.length_m = 0.1 kills its worker every time."""
    for item in chunk.items:
        if isinstance(item, dict) and abs(item.get("pylon.length_m", 0.0) - 0.1) < 1e-12:
            os._exit(3)
    return evaluate_chunk(chunk)


def interrupt_at_length(chunk) -> list:
    """The real evaluation, except that Ctrl-C arrives at the point with pylon.length_m = 0.1 (serial runs)."""
    for item in chunk.items:
        if isinstance(item, dict) and abs(item.get("pylon.length_m", 0.0) - 0.1) < 1e-12:
            raise KeyboardInterrupt
    return evaluate_chunk(chunk)
