"""Checking the numbers that enter the blend solves: one clear error per bad value.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import FeaturesFileError


# --------------------------------------------------------------------------- validation
def _finite_number(value: Any, *, what: str, source: str, allow_missing: bool) -> float | None:
    """``value`` as a float; None for None/NaN when ``allow_missing``; raise otherwise."""
    if value is None:
        if allow_missing:
            return None
        raise FeaturesFileError(f"{what} is missing (null).", source=source,
                                hint="Every standard model needs every feature; rebuild the table.")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise FeaturesFileError(f"{what} must be a number, got {value!r}.", source=source)
    value = float(value)
    if math.isnan(value) and allow_missing:
        return None
    if not math.isfinite(value):
        raise FeaturesFileError(f"{what} must be finite, got {value!r}.", source=source,
                                hint="Measure again; a missing value is null, not infinite.")
    return value


# --------------------------------------------------------------------------- standard tables
def _get(source_obj, key):
    if isinstance(source_obj, Mapping):
        return source_obj.get(key)
    return getattr(source_obj, key, None)


def _number_or_none(value, *, what: str, source: str):
    return _finite_number(value, what=what, source=source, allow_missing=True)
