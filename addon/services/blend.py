"""Solving the blend rates of the standard models for the measured person (gait_core.blend).

``gait_core.blend.body_blend_rates`` / ``motion_blend_rates`` / ``asymmetry_controls`` with the
table ``blend_assets/standard_models.json`` (checked by :func:`assets.load_standard_models`).
The asymmetry controls are always computed; the panel's *Asymmetry* switch decides whether
the walk uses them (so switching it needs no new solve).
"""
from __future__ import annotations

import json

from . import assets, character, core

__all__ = ["STANDARD_MODELS_FILE", "standard_models", "features_from_settings", "solve", "solve_features",
           "load_calibration", "store", "warnings_of", "summary_of"]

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
    module = core.import_backend("gait_core.calibration", feature="Camera calibration",
                                 owner="the camera calibration")
    return module.CameraCalibration.load(path)


def solve_features(features, *, table: dict | None = None, calibration=None) -> dict:
    """Body and motion blend rates and asymmetry controls for ``features`` (no bpy needed).

    Parameters
    ----------
    features : gait_core.GaitFeatures
    table : dict, optional
        The standard-models table (default :func:`standard_models`).
    calibration : gait_core.calibration.CameraCalibration or path, optional
        The camera set-up's calibration: the features are referred to the standard models'
        studio with it first (``CameraCalibration.refer``).  None: the set-up is taken to be
        the studio's.

    Returns
    -------
    dict
        ``{"schema": "gait-blend-rates/1", "body": BlendResult.to_dict(), "motion": ...,
        "asymmetry": AsymmetryControls.to_dict()}`` (finite numbers only), and
        ``"calibration"`` (its gains and camera) when one was used.
    """
    table = standard_models() if table is None else table
    used = stale = None
    if calibration is not None:
        if not hasattr(calibration, "refer"):
            calibration = load_calibration(calibration)
        features = calibration.refer(features)
        used = {"gains": dict(calibration.gains), "camera": dict(calibration.camera)}
        stale = calibration.stale_for(table)
    result = _solve(features, table=table)
    if used is not None:
        result["calibration"] = used
    if stale:
        result["motion"].setdefault("warnings", []).insert(0, stale)
    return result


def _solve(features, *, table: dict) -> dict:
    feature = "Solving blend rates"
    body_rates = core.backend_function("gait_core.blend", ("body_blend_rates",), feature=feature,
                                       owner="the blend solver")
    motion_rates = core.backend_function("gait_core.blend", ("motion_blend_rates",), feature=feature,
                                         owner="the blend solver")
    asymmetry = core.backend_function("gait_core.blend", ("asymmetry_controls",), feature=feature,
                                      owner="the blend solver")
    refer = core.backend_function("gait_core.blend", ("refer_to_motion_body",), feature=feature,
                                  owner="the blend solver")
    body = body_rates(table, features)
    # The motion models are measured on one body: the person's arm swing is referred to it,
    # so that the motion built on the person's body reads what the person read.
    motion = motion_rates(table, features, body_rates=body.rates)
    referred = refer(features, motion.body_effects)
    rec = motion.reconstructed
    # The blend's own swept area of one arm: the scales then also make up for swing the
    # blend could not reach (see gait_core.blend.asymmetry_controls).
    reference = rec.get("arm_swing")
    responses_of = core.backend_function("gait_core.blend", ("arm_swing_responses",), feature=feature,
                                         owner="the blend solver")
    noise_of = core.backend_function("gait_core.blend", ("arm_asymmetry_noise",), feature=feature,
                                     owner="the blend solver")
    own_asymmetry = core.backend_function("gait_core.blend", ("blend_arm_asymmetry",), feature=feature,
                                          owner="the blend solver")
    share_of = core.backend_function("gait_core.blend", ("left_walk_share",), feature=feature,
                                     owner="the blend solver")
    # Combined walks both ways: each arm was the near one in some of them.
    direction = share_of(features)
    blended = own_asymmetry(table, motion.rates, direction=direction)
    # Each arm on its own response: the arm near the camera sweeps more area per degree.
    controls = asymmetry(referred, reference_arm_swing=reference, enabled=True,
                         arm_swing_response=responses_of(table, direction=direction),
                         arm_asymmetry_noise=noise_of(table) or 0.0, blend_arm_asymmetry=blended)
    return {"schema": "gait-blend-rates/1", "body": body.to_dict(), "motion": motion.to_dict(),
            "asymmetry": controls.to_dict()}


def solve(settings) -> dict:
    """:func:`solve_features` for the scene's measured features (with the scene's camera
    calibration file, if one is set)."""
    features = features_from_settings(settings)
    path = getattr(settings, "calibration_file", "")
    if not path:
        return solve_features(features)
    import bpy

    return solve_features(features, calibration=bpy.path.abspath(path))


def store(scene, result: dict) -> None:
    """Write solved rates into the sliders and keep the full result.

    The sliders then describe the *next* character: characters built before are left as they
    are (``character_rig`` is cleared), so solving for a new person never changes someone
    else's character.  Select a character and move a slider to edit it.
    """
    settings = scene.gait_character
    character.set_rates(settings, body=result["body"]["rates"], motion=result["motion"]["rates"])
    settings.blend_json = json.dumps(result, allow_nan=False)
    settings.character_rig = None
    character.apply_rates(scene)   # a hand-made body with the four shape keys follows at once


def warnings_of(result: dict) -> list[str]:
    return [*result.get("body", {}).get("warnings", []), *result.get("motion", {}).get("warnings", [])]


def summary_of(blend_json: str) -> dict:
    """What the Blend Rates panel shows (see :func:`results.blend_summary`)."""
    from .results import blend_summary

    return blend_summary(blend_json)
