"""The method's two solves: body rates on the static features, motion rates on the dynamic ones.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..defaults import BODY_MODELS, MOTION_MODELS
from ._body_effects import body_effects
from ._solver import BlendResult, solve_blend_rates
from ._surface import _MotionSurface, _one_end_each
from ._tables import (BODY_FEATURES, LEAN_MODEL, MOTION_FEATURES, _complete, _motion_rows, _motion_table,
                      _standard_table, body_feature_values, motion_feature_values)


def body_blend_rates(models_json: Mapping, features, *, scales: Mapping[str, float] | None = None,
                     source: str = "standard_models.json") -> BlendResult:
    """Shape-key values of the 4 body models matching a person's static features.

    Parameters
    ----------
    models_json : dict
        The standard-models table (:func:`load_standard_models`); its ``"body"`` object is used.
    features : GaitFeatures or mapping
        The person's measurement; ``height_m``, ``width_m``, ``thickness_m`` are matched.
    scales : mapping of str to float, optional
        See :func:`solve_blend_rates`.
    source : str, optional
        Name of the table in error messages.

    Returns
    -------
    BlendResult
        Rates keyed by ``BODY_MODELS``.
    """
    table = _standard_table(models_json, "body", BODY_MODELS, source)
    models = {name: _complete(body_feature_values(table[name], source=source), kind="body", name=name,
                              source=source) for name in BODY_MODELS}
    measured = body_feature_values(features, source="measured features")
    return solve_blend_rates(models, measured, feature_names=BODY_FEATURES, scales=scales, source=source)


def motion_blend_rates(models_json: Mapping, features, *, body_rates: Mapping[str, float] | None = None,
                       scales: Mapping[str, float] | None = None,
                       source: str = "standard_models.json") -> BlendResult:
    """Action weights of the 7 motion models matching a person's dynamic features.

    A blend's features are not the blend of its models' features (Eq. 16): the arm swing is
    an area beyond the trunk lines, which grows faster than the swing angle and which the
    models' lean moves, so an equal mix of two models reads less arm swing than the mean of
    the two.  The asset build measures the equal mix of every
    pair of models a blend can use (the table's ``"motion_mix"`` rows), and the solve uses
    the quadratic that passes through them (``_MotionSurface``, fitted by Gauss–Newton
    steps of Eq. 17, then Eq. 17–18 at the rates reached, ``_one_end_each``); without mix
    rows it is Eq. 16–18 as they stand.

    Parameters
    ----------
    models_json : dict
        The standard-models table (:func:`load_standard_models`); its ``"motion"`` object is used, and
        its ``"motion_mix"`` rows when present.  A motion entry without ``height_m`` is taken
        as measured at the rest height (1.70 m).
    features : GaitFeatures or mapping
        The person's measurement; see :func:`motion_feature_values` for what is matched.
    body_rates : mapping of str to float, optional
        The person's body blend rates (``body_blend_rates(...).rates``).  Given, each
        model's and mix's arm swing is scaled to what the person's body would read of it
        (:func:`body_effects`, between the average and the leaning walk by its share of
        :data:`LEAN_MODEL`), so that the motion built on the person's body reads what the
        person read.  ``BlendResult.measured`` and ``reconstructed`` then hold the values
        referred to the motion models' body by the blend's overall effect
        (``body_effects["arm_swing"]``, see :func:`refer_to_motion_body`).
    scales : mapping of str to float, optional
        See :func:`solve_blend_rates`.
    source : str, optional
        Name of the table in error messages.

    Returns
    -------
    BlendResult
        Rates keyed by ``MOTION_MODELS`` (or the table's ``"motion_models"``: a merged motion
        library, :func:`merge_motion_library`), features ``MOTION_FEATURES``;
        ``solver["gauss_newton_steps"]``: the steps the chosen candidate took on the surface.
    """
    names, table = _motion_table(models_json, source)
    rows = _motion_rows(models_json, table, source=source, names=names)
    effects = {} if body_rates is None else body_effects(models_json, body_rates, source=source)
    # Each row's arm swing as the person's body would read it: the body's effect interpolated
    # between the average walk's and the leaning walk's by the row's share of the leaning
    # model (a leaning trunk hides less of the arms on a large body).
    ratio_average = effects.get("arm_swing", 1.0)
    ratio_lean = effects.get("arm_swing_lean", ratio_average)

    def seen(values, rates):
        lean_share = rates.get(LEAN_MODEL, 0.0)
        ratio = (1.0 - lean_share) * ratio_average + lean_share * ratio_lean
        return dict(values, arm_swing=values["arm_swing"] * ratio)

    surface = _MotionSurface([(seen(values, rates), rates) for values, rates in rows], names=names)
    measured = motion_feature_values(features, source="measured features")
    result = _one_end_each(surface, measured, scales=scales, source=source)
    if effects:
        # The effect of the blend as a whole, by which the measurement is referred to the
        # motion models' body for the asymmetry transfer.
        alpha = np.array([result.rates[name] for name in names])
        arm = MOTION_FEATURES.index("arm_swing")
        plain = _MotionSurface(rows, names=names).features(alpha)[arm]
        overall = float(surface.features(alpha)[arm] / plain) if plain > 0 else ratio_average
        result.body_effects = {"arm_swing": overall}
        if "arm_swing_lean" in effects:
            result.body_effects.update(arm_swing_average=ratio_average, arm_swing_lean=ratio_lean)
        for attribute in ("measured", "reconstructed", "residual_per_feature"):
            values = getattr(result, attribute)
            if "arm_swing" in values:
                values["arm_swing"] /= overall
    return result
