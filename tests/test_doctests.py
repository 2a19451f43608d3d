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


def _public_functions(module):
    """``(qualified name, function)`` of the public functions and methods defined in ``module``."""
    import inspect

    for name, value in vars(module).items():
        if name.startswith("_") or getattr(value, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(value):
            yield name, value
        elif inspect.isclass(value):
            for attr, member in vars(value).items():
                function = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                if not attr.startswith("_") and inspect.isfunction(function):
                    yield f"{name}.{attr}", function


@pytest.mark.parametrize("name", MODULES)
def test_public_functions_say_what_they_take_and_give(name):
    """numpydoc: every public function with arguments has Parameters, every one that returns
    something Returns (or Yields); a one-line "See :meth:`...`" stands for an override's."""
    import inspect

    module = importlib.import_module(name)
    missing = []
    for qualified, function in _public_functions(module):
        doc = inspect.getdoc(function) or ""
        if not doc:
            missing.append(f"{qualified}: no docstring")
            continue
        if "See :" in doc.splitlines()[0] or "see :" in doc.splitlines()[0]:
            continue
        arguments = [p for p in inspect.signature(function).parameters if p not in ("self", "cls")]
        if arguments and "Parameters\n" not in doc:
            missing.append(f"{qualified}: no Parameters")
        source = inspect.getsource(function)
        returns = inspect.signature(function).return_annotation not in (None, "None", inspect.Signature.empty)
        if returns and not ("Returns\n" in doc or "Yields\n" in doc) \
                and "return " in source:
            missing.append(f"{qualified}: no Returns")
    assert not missing, "\n".join(missing)
