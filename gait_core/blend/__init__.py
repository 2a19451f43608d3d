"""Blend rates of the standard models for a measured person (section 3.1.1 of the method, Eq. 16–18).

The character is a blend of standard models: 4 body shapes (shape keys) matched on the static
features and 7 walk motions (actions) matched on the dynamic features, solved separately by a
convex QP (Eq. 17) and an LP tie-break that prefers the models nearest the measurement (Eq. 18);
then the left/right asymmetry the symmetric models cannot show is added on top.

Most callers need one call, :func:`solve_person` (features → :class:`BlendRates`).  The parts,
in the order the solve uses them:

=================================  =============================================================
``_tables``                        the standard-models table: names, checks, blended features
``_solver``                        Eq. 16–18 for any model table (:func:`solve_blend_rates`)
``_body_effects``                  the person's body's effect on the arm swing a walk reads
``_surface``                       the motion models' features as a quadratic in the rates
``_rates``                         :func:`body_blend_rates`, :func:`motion_blend_rates`
``_asymmetry``                     arm-swing scales and leg phase (:func:`asymmetry_controls`)
``_library``                       a studio's motion library as motion models (:func:`merge_motion_library`)
``_person``                        :func:`solve_person`: all of the above for one person
=================================  =============================================================

The method's equations, numerical choices and the measurements behind them:
``docs/method_notes.md`` (section *gait_core.blend*).

>>> models = {"a": {"x": 0.0}, "b": {"x": 1.0}, "c": {"x": 2.0}}
>>> {name: round(rate, 6) for name, rate in solve_blend_rates(models, {"x": 0.5}).rates.items()}
{'a': 0.5, 'b': 0.5, 'c': 0.0}
"""
from __future__ import annotations

from ..defaults import BODY_MODELS, MOTION_MODELS
from ._asymmetry import (ARM_SCALE_RANGE, LEG_PHASE_OFFSET_RANGE_CYCLES, AsymmetryControls,
                         arm_asymmetry_noise, arm_scale_for_area, arm_swing_response, arm_swing_responses,
                         asymmetry_controls, blend_arm_asymmetry, left_walk_share)
from ._body_effects import body_effects, refer_to_motion_body
from ._library import MOTION_LIBRARY_SCHEMA, merge_motion_library, read_motion_library
from ._person import BLEND_RATES_SCHEMA, BlendRates, solve_person
from ._rates import body_blend_rates, motion_blend_rates
from ._solver import (LP_BAND, LP_RESIDUAL_SLACK, QP_SOLVERS, TYPICAL_SCALES, BlendResult, _compiled_qp,
                      _LARGE_RESIDUAL, solve_blend_rates)
from ._surface import SURFACE_MAX_STEPS, SURFACE_RATE_TOL, _MotionSurface, _simplex_least_squares
from ._tables import (BODY_FEATURES, LEAN_MODEL, MODEL_REST_HEIGHT_M, MOTION_FEATURES, OPPOSITE_MOTION_MODELS,
                      STANDARD_MODELS_SCHEMA, _motion_rows, body_feature_values, bundled_standard_models_path,
                      load_standard_models, motion_feature_values, motion_model_names)

__all__ = [
    "solve_person", "BlendRates", "BLEND_RATES_SCHEMA",
    "BlendResult", "AsymmetryControls",
    "solve_blend_rates", "body_blend_rates", "motion_blend_rates",
    "motion_feature_values", "body_feature_values", "asymmetry_controls",
    "arm_swing_response", "arm_swing_responses", "arm_scale_for_area", "arm_asymmetry_noise",
    "blend_arm_asymmetry", "left_walk_share",
    "body_effects", "refer_to_motion_body",
    "load_standard_models", "bundled_standard_models_path", "STANDARD_MODELS_SCHEMA",
    "merge_motion_library", "read_motion_library", "MOTION_LIBRARY_SCHEMA", "motion_model_names",
    "BODY_MODELS", "MOTION_MODELS", "BODY_FEATURES", "MOTION_FEATURES", "TYPICAL_SCALES", "LEAN_MODEL",
    "OPPOSITE_MOTION_MODELS", "MODEL_REST_HEIGHT_M", "ARM_SCALE_RANGE", "LEG_PHASE_OFFSET_RANGE_CYCLES",
    "QP_SOLVERS", "LP_BAND", "LP_RESIDUAL_SLACK", "SURFACE_MAX_STEPS", "SURFACE_RATE_TOL",
]
