"""gait_core: measure a person's gait personality from side and front walk videos.

No Blender here: numpy, scipy, OpenCV and cvxpy only, so it runs in pipelines and tests.
"""
from .camera import CameraSetup, ViewCamera, focal_px_from_mm
from .errors import (CameraParameterError, FeaturesFileError, GaitInputError, InputFileError,
                     MeasurementCancelled, NoPersonError, OutputFileError, VideoDecodeError,
                     ViewMismatchError, WalkTooShortError)
from .features import FEATURES_SCHEMA, GaitFeatures

__version__ = "0.1.0"
