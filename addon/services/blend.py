"""Solving the blend rates of the standard models for the measured person.

:func:`gait_core.solve_person` with the table ``blend_assets/standard_models.json`` (checked by
:func:`assets.load_standard_models`).
The asymmetry controls are always computed; the panel's *Asymmetry* switch decides whether
the walk uses them (so switching it needs no new solve).
"""
from __future__ import annotations

import json

from . import assets, core

__all__ = ["STANDARD_MODELS_FILE", "standard_models", "features_from_settings", "solve", "solve_features",
           "load_calibration", "warnings_of"]

STANDARD_MODELS_FILE = assets.STANDARD_MODELS_FILE


def standard_models() -> dict:
    """The standard models' feature table shipped with blend_assets (schema-checked)."""
    return assets.load_standard_models()


def features_from_settings(settings):
    """The scene's measured features as ``GaitFeatures``; a clear error if there are none."""
    gait_core = core.gait_core()
    if not settings.features_json:
        raise gait_core.errors.GaitInputError(
            "no measurement yet.", source="Results",
            hint="Measure the walk, or load a features file, first.")
    return gait_core.GaitFeatures.from_dict(json.loads(settings.features_json),
                                            source=settings.features_path or "scene features")


def load_calibration(path):
    """The camera calibration file at ``path`` (``gait_core.calibration``); a clear error if bad."""
    return core.gait_core().CameraCalibration.load(path)


def solve_features(features, *, table: dict | None = None, calibration=None) -> dict:
    """:func:`gait_core.solve_person` with the add-on's standard-models table, as a dict.

    Parameters
    ----------
    features : gait_core.GaitFeatures
    table : dict, optional
        The standard-models table (default :func:`standard_models`: the bundled one, or the one
        in ``GAIT_CHARACTER_ASSETS``, checked against this build's character version).
    calibration : gait_core.calibration.CameraCalibration or path, optional
        The camera set-up's calibration; None: the set-up is taken to be the studio's.

    Returns
    -------
    dict
        ``BlendRates.to_dict()``: schema ``gait-blend-rates/1``, ``"body"``, ``"motion"``,
        ``"asymmetry"`` and, when one was used, ``"calibration"``.
    """
    table = standard_models() if table is None else table
    return core.gait_core().solve_person(features, table, calibration=calibration).to_dict()


def solve(settings) -> dict:
    """:func:`solve_features` for the scene's measured features (with the scene's camera
    calibration file, if one is set)."""
    from . import library

    features = features_from_settings(settings)
    table = library.table_for(settings.id_data, standard_models())   # with the scene's motion library
    path = getattr(settings, "calibration_file", "")
    if not path:
        return solve_features(features, table=table)
    import bpy

    return solve_features(features, table=table, calibration=bpy.path.abspath(path))


def warnings_of(result: dict) -> list[str]:
    """The body solve's warnings, then the motion solve's (``BlendRates.warnings`` of a result dict)."""
    return [*result.get("body", {}).get("warnings", []), *result.get("motion", {}).get("warnings", [])]
