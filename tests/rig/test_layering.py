"""The layering contract that keeps the library below the CLI lists every library module of ``rig/``.

import-linter checks the contracts (``lint-imports`` in ``.ci/run``); this test checks that the
contract "the library below the CLI never imports a command" names every module and package of
``rig/`` except the front end itself (``cli``, ``commands``), so a new library module cannot slip
out of it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FRONT_END = {"whirlrig.rig.cli", "whirlrig.rig.commands"}


def test_the_cli_contract_covers_every_library_module_of_rig():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["name"] == "The library below the CLI never imports a command")
    assert set(contract["forbidden_modules"]) == FRONT_END
    rig = ROOT / "rig"
    library = {f"whirlrig.rig.{p.stem}" for p in rig.glob("*.py") if p.stem != "__init__"}
    library |= {f"whirlrig.rig.{p.name}" for p in rig.iterdir() if (p / "__init__.py").is_file()}
    missing = sorted(library - FRONT_END - set(contract["source_modules"]))
    assert not missing, f"add them to the contract's source_modules in pyproject.toml: {missing}"
    lower = {"whirlrig.base", "whirlrig.predictions", "whirlrig.analysis", "whirlrig.drivers", "whirlrig.procedures"}
    assert lower <= set(contract["source_modules"])
