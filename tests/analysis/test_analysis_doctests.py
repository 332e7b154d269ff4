"""The runnable examples in the analysis docstrings stay true."""

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["whirl_direction", "uncertainty", "extrapolate", "identify"])
def test_docstring_examples(name):
    mod = importlib.import_module(f"whirlrig.analysis.{name}")
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
