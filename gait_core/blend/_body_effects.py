"""How the person's body changes the arm swing a walk reads, and the measurement referred back.

The motion models are measured on one body; the trunk hides part of each arm's swept area, more
on a larger body and less when it leans.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..defaults import BODY_MODELS
from ..errors import FeaturesFileError
from ._checks import _finite_number
from ._tables import MODEL_REST_HEIGHT_M, motion_feature_values


# --------------------------------------------------------------------------- body effects
def body_effects(models_json: Mapping, body_rates: Mapping[str, float], *,
                 source: str = "standard_models.json") -> dict[str, float]:
    """How much more of a walk's arm swing a body shows than the motion models' body does.

    The motion models are all measured on one body (the Basis: the four shape keys at 0.25
    each), but the trunk hides part of each arm's swept area, more on a larger body, so the
    same walk reads differently on another.  The four body models are the corners of a square,
    height (tall / short) by build (large / small); the body rates place a body on it by their
    tall share ``u = β_tall_large + β_tall_small`` and large share
    ``v = β_tall_large + β_short_large``, and the arm swing ``f`` is interpolated bilinearly
    between the corners (body model ``k`` walking the average motion: the table's
    ``"measured"`` ``"body"`` rows) and divided by the value at the centre (the Basis)::

        r = f(u, v) / mean_k f_k

    Only the shares count: rates that differ with equal shares build (nearly) the same body.
    The same is done with the body models walking the leaning motion (:data:`LEAN_MODEL`, the
    ``"body_lean"`` rows), whose effect is weaker (a leaning trunk hides less of the arms);
    :func:`motion_blend_rates` interpolates between the two by each model's share of the
    leaning model.  The stoop features are not referred.  The measurements behind this:
    ``docs/method_notes.md`` (*gait_core.blend*, body effects).

    Parameters
    ----------
    models_json : dict
        The standard-models table.
    body_rates : mapping of str to float
        Body blend rates (``body_blend_rates(...).rates``), each in [0, 1], keyed by
        ``BODY_MODELS``; missing models count 0.
    source : str, optional
        Name of the table in error messages.

    Returns
    -------
    dict of str to float
        ``{"arm_swing": r}`` (dimensionless), and ``"arm_swing_lean"`` when the table has
        the leaning rows.  Empty when the table has no measured body rows (a hand-written or
        older table): then nothing is referred.

    Examples
    --------
    >>> table = {"measured": {"body": {name: {"arm_swing": area} for name, area in (
    ...     ("tall_large", 260.0), ("tall_small", 320.0), ("short_large", 280.0), ("short_small", 340.0))}}}
    >>> round(body_effects(table, {"tall_large": 0.6, "short_large": 0.4})["arm_swing"], 3)
    0.893
    >>> body_effects(table, {name: 0.25 for name in BODY_MODELS})["arm_swing"]
    1.0
    """
    measured = models_json.get("measured") if isinstance(models_json, Mapping) else None
    rows = measured.get("body") if isinstance(measured, Mapping) else None
    if not isinstance(rows, Mapping) or not all(isinstance(rows.get(name), Mapping) for name in BODY_MODELS):
        return {}
    if not isinstance(body_rates, Mapping):
        raise FeaturesFileError(f"body rates must be a mapping of model to rate, got {body_rates!r}.",
                                source="body rates")
    rates = {name: _finite_number(body_rates.get(name, 0.0), what=f"body rate {name!r}", source="body rates",
                                  allow_missing=False) for name in BODY_MODELS}
    total = sum(rates.values())
    if not (total > 0 and all(rate >= -1e-9 for rate in rates.values())):
        raise FeaturesFileError(f"body rates must be >= 0 with a positive sum, got {dict(body_rates)!r}.",
                                source="body rates")
    tall = (rates["tall_large"] + rates["tall_small"]) / total
    large = (rates["tall_large"] + rates["short_large"]) / total
    corner_weights = {"tall_large": tall * large, "tall_small": tall * (1 - large),
                      "short_large": (1 - tall) * large, "short_small": (1 - tall) * (1 - large)}
    # Only the arm swing is referred: the step length is already relative to body height, and
    # the stoop features are left as measured (see above).

    def interpolated(corner_rows):
        """The corners' arm swing at the body, over their centre; None if one is missing."""
        corners = {name: motion_feature_values(corner_rows[name], default_height_m=MODEL_REST_HEIGHT_M,
                                               source=source)["arm_swing"] for name in BODY_MODELS}
        if any(value is None or not value > 0 for value in corners.values()):
            return None
        centre = sum(corners.values()) / len(corners)
        return sum(corner_weights[name] * corners[name] for name in BODY_MODELS) / centre

    average = interpolated(rows)
    if average is None:
        return {}
    effects = {"arm_swing": average}
    lean_rows = measured.get("body_lean")
    if isinstance(lean_rows, Mapping) and all(isinstance(lean_rows.get(name), Mapping) for name in BODY_MODELS):
        lean = interpolated(lean_rows)
        if lean is not None:
            effects["arm_swing_lean"] = lean
    return effects


def refer_to_motion_body(features, effects: Mapping[str, float]) -> dict[str, Any]:
    """A person's features as the motion models' body would read the same walk.

    Divides every arm-swing area by the ``arm_swing`` ratio of :func:`body_effects`; every
    other feature is copied.  Solve the motion rates (and the asymmetry controls, whose
    reference is the blend's arm swing) on the result: the character built on the person's
    body then reads what the person read.

    Parameters
    ----------
    features : GaitFeatures or mapping
        The person's measurement.
    effects : mapping of str to float
        :func:`body_effects` of the person's body rates.

    Returns
    -------
    dict
        The features as a plain mapping (keys of :class:`~gait_core.features.GaitFeatures`).

    Examples
    --------
    >>> referred = refer_to_motion_body({"arm_swing_front_left": 180.0, "stoop_back_slope_deg": 5.0},
    ...                                 {"arm_swing": 0.9})
    >>> referred["arm_swing_front_left"], referred["stoop_back_slope_deg"]
    (200.0, 5.0)
    """
    out = dict(features) if isinstance(features, Mapping) else dict(features.to_dict())
    ratio = effects.get("arm_swing")
    if ratio is not None:
        ratio = _finite_number(ratio, what="arm_swing ratio", source="body effects", allow_missing=False)
        if not ratio > 0:
            raise FeaturesFileError(f"the arm_swing ratio must be > 0, got {ratio!r}.", source="body effects")
        for key in ("arm_swing", "arm_swing_front", "arm_swing_back") + tuple(
                f"arm_swing_{way}_{side}" for way in ("front", "back") for side in ("left", "right")):
            value = out.get(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                out[key] = value / ratio
    return out
