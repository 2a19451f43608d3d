"""The examples in gait_core's docstrings run as written (numpydoc ``Examples`` sections)."""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import gait_core

# Subpackages too (gait_core.blend's private modules hold most of its examples).
MODULES = sorted(m.name for m in pkgutil.walk_packages(gait_core.__path__, prefix="gait_core.")
                 if m.name != "gait_core.__main__")


@pytest.mark.parametrize("name", ["gait_core", *MODULES])
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (output above)"
