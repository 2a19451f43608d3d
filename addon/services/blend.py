"""Solving the blend rates of the standard models for the measured person (gait_core.blend).

Integration point: ``gait_core.blend.body_blend_rates`` / ``motion_blend_rates`` /
``asymmetry_controls`` and the table ``blend_assets/standard_models.json``.
"""
from __future__ import annotations

import json

from . import character, core

__all__ = ["STANDARD_MODELS_FILE", "standard_models", "features_from_settings", "solve", "store"]

STANDARD_MODELS_FILE = "standard_models.json"


def standard_models() -> dict:
    """The standard models' feature table shipped with blend_assets."""
    errors = core.gait_core().errors
    path = core.blend_assets_file(STANDARD_MODELS_FILE)
    if not path.is_file():
        raise core.BackendMissingError(
            f"Solving blend rates is not available yet: {path} is not part of this build "
            "(python3 build.py assets writes it).")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise errors.FeaturesFileError(f"is not valid JSON ({error}).", source=str(path)) from None


def features_from_settings(settings):
    """The scene's measured features as ``GaitFeatures``; a clear error if there are none."""
    gait_core = core.gait_core()
    if not settings.features_json:
        raise gait_core.errors.GaitInputError(
            "no measurement yet.", source="Results",
            hint="Measure the walk, or load a features file, first.")
    return gait_core.GaitFeatures.from_dict(json.loads(settings.features_json),
                                            source=settings.features_path or "scene features")


def solve(settings) -> dict:
    """Body and motion blend rates (and asymmetry controls) for the scene's features.

    Returns
    -------
    dict
        ``{"body": BlendResult.to_dict(), "motion": ..., "asymmetry": AsymmetryControls.to_dict()}``.
    """
    features = features_from_settings(settings)
    body_rates = core.backend_function("gait_core.blend", ("body_blend_rates",),
                                       feature="Solving blend rates", owner="the blend solver")
    motion_rates = core.backend_function("gait_core.blend", ("motion_blend_rates",),
                                         feature="Solving blend rates", owner="the blend solver")
    table = standard_models()
    body = body_rates(table, features)
    motion = motion_rates(table, features)
    result = {"body": body.to_dict(), "motion": motion.to_dict()}
    try:
        asymmetry = core.backend_function("gait_core.blend", ("asymmetry_controls",),
                                          feature="Asymmetry", owner="the blend solver")
    except core.BackendMissingError:
        asymmetry = None
    if asymmetry is not None:
        rec = motion.reconstructed
        reference = rec["arm_swing_front"] + rec["arm_swing_back"] \
            if "arm_swing_front" in rec and "arm_swing_back" in rec else None
        result["asymmetry"] = asymmetry(features, reference_arm_swing=reference,
                                        enabled=bool(settings.asymmetry)).to_dict()
    return result


def store(scene, result: dict) -> None:
    """Write solved rates into the sliders (one apply at the end) and keep the full result."""
    settings = scene.gait_character
    character.set_rates(settings, body=result["body"]["rates"], motion=result["motion"]["rates"])
    settings.blend_json = json.dumps(result, allow_nan=False)
    character.apply_rates(scene, full=True)


def warnings_of(result: dict) -> list[str]:
    return [*result.get("body", {}).get("warnings", []), *result.get("motion", {}).get("warnings", [])]
