"""gait_core: measure a person's gait personality from side and front walk videos.

No Blender here: numpy, scipy, OpenCV and cvxpy only, so it runs in pipelines and tests.
The light parts (errors, camera, features file) import at once; the stages that need OpenCV,
SciPy or cvxpy load on first use, so ``import gait_core`` stays cheap (the Blender add-on
registers without paying for them).

>>> import gait_core
>>> camera = gait_core.CameraSetup(side=gait_core.ViewCamera(distance_m=3.5, focal_px=560.0))
>>> camera.side.metres_per_px
0.00625

Main entry points: :func:`measure` (videos → :class:`GaitFeatures`), :func:`measure_walk`
(the same with the intermediate results), :func:`combine_walks` (several walks of one
person → one :class:`GaitFeatures`), :func:`measure_many` (many :class:`Walk` s, one worker
process per core), :func:`save_sheet`, :func:`solve_blend_rates`,
:class:`CameraCalibration` (a camera set-up's arm swing referred to the standard models' studio).
"""
from importlib import import_module

from .camera import CameraSetup, ViewCamera, focal_px_from_mm
from .errors import (CameraParameterError, FeaturesFileError, GaitInputError, InputFileError,
                     MeasurementCancelled, NoPersonError, OutputFileError, VideoDecodeError,
                     ViewMismatchError, WalkTooShortError)
from .features import FEATURES_SCHEMA, GaitFeatures

__version__ = "0.1.0"

# name -> submodule, loaded on first attribute access (PEP 562).
_LAZY = {
    "measure": "pipeline", "measure_walk": "pipeline", "Measurement": "pipeline",
    "render_sheet": "sheet", "save_sheet": "sheet",
    "SilhouetteVolume": "volume", "build_silhouette_volume": "gsv", "open_frames": "sources",
    "estimate_gait_period": "period", "key_phase_frames": "keyframes",
    "second_moment_about_vertical": "keyframes", "analyse_side": "analysis", "analyse_front": "analysis",
    "solve_blend_rates": "blend", "body_blend_rates": "blend", "motion_blend_rates": "blend",
    "asymmetry_controls": "blend", "BlendResult": "blend", "solve_person": "blend", "BlendRates": "blend",
    "AsymmetryControls": "blend", "load_standard_models": "blend", "combine_walks": "combine",
    "CameraCalibration": "calibration", "measure_many": "batch", "Walk": "batch",
}

__all__ = ["CameraSetup", "ViewCamera", "focal_px_from_mm", "GaitFeatures", "FEATURES_SCHEMA",
           "GaitInputError", "InputFileError", "VideoDecodeError", "NoPersonError", "WalkTooShortError",
           "CameraParameterError", "ViewMismatchError", "FeaturesFileError", "OutputFileError",
           "MeasurementCancelled", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gait_core' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
