"""Load a script of the repository (a benchmark, a data generator) by its path, as the tests that check it need.

The benchmarks and ``predictions/data/make_geometry.py`` are scripts, not modules of a package: a test that
checks their figures imports them from their file.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]


def load_script(path: str | Path, name: str | None = None) -> ModuleType:
    """The module of the script at ``path`` (relative to the repository root, or absolute), freshly executed."""
    path = Path(path)
    if not path.is_absolute():
        path = REPO / path
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path}: not a Python script that can be loaded")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
