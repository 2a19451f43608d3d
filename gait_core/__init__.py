"""gait_core: measure a person's gait personality from side and front walk videos, and solve
the blend rates of the standard models that walk like them.

No Blender here: numpy, scipy, OpenCV and cvxpy only, so it runs in pipelines and tests.
The light parts (errors, camera, features file) import at once; the stages that need OpenCV,
SciPy or cvxpy load on first use, so ``import gait_core`` stays cheap (the Blender add-on
registers without paying for them).

The stages, in pipeline order (Okumura, Makihara & Yagi's on-line gait measurement):

====================  ======================================================================
``sources``           frames from a video, a folder of images or an array (:func:`open_frames`)
``silhouette``        the walker's mask per frame: chroma key or background subtraction
``gsv`` / ``volume``  the Gait Silhouette Volume, 128 × 88 px per frame (:func:`build_silhouette_volume`)
``period``            the gait period, from the GSV's autocorrelation (:func:`estimate_gait_period`)
``keyframes``         single- and double-support frames, SSP / DSP (:func:`key_phase_frames`)
``static_features``   height, width, thickness (Eq. 5–8)
``dynamic_features``  speed, step, arm swing, leg-phase asymmetry, stoop (Eq. 9–15)
``analysis``          the above for one view (:func:`analyse_side`, :func:`analyse_front`)
``pipeline``          videos → :class:`GaitFeatures` (:func:`measure`, :func:`measure_walk`)
``features``          the features and their JSON file (:class:`GaitFeatures`)
``combine``           several walks of one person → one :class:`GaitFeatures` (:func:`combine_walks`)
``calibration``       a camera set-up's arm swing referred to the studio (:class:`CameraCalibration`)
``blend``             features → blend rates and asymmetry (:func:`solve_person` → :class:`BlendRates`)
``sheet``             the measurement sheet PNG (:func:`render_sheet`, :func:`save_sheet`)
====================  ======================================================================

Around them: ``camera`` (pinhole cameras, ``camera.json``), ``defaults`` (the model names and
the studio camera, defined once), ``errors`` (one clear error per bad input), ``batch`` /
``threads`` (many walks, one process per core), ``cli`` (``python -m gait_core``).  The
method's details and the measurements behind its choices: ``docs/method_notes.md``.

>>> import gait_core
>>> camera = gait_core.CameraSetup.studio()
>>> camera.side.distance_m, camera.side.focal_px, camera.side.metres_per_px
(3.5, 560.0, 0.00625)

In two calls (the bundled sample)::

    camera = gait_core.CameraSetup.load("camera.json")
    features = gait_core.measure(side="side.mp4", front="front.mp4", camera=camera)
    rates = gait_core.solve_person(features)         # the bundled standard models
    rates.body.rates, rates.motion.rates, rates.asymmetry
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
