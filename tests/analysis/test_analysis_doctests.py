"""The runnable examples in the analysis docstrings stay true."""

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["base.whirl", "analysis.uncertainty", "analysis.extrapolate", "analysis.identify"])
def test_docstring_examples(name):
    mod = importlib.import_module(f"whirlrig.{name}")
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
