"""One call solves a person: body and motion rates and the asymmetry controls (:func:`solve_person`).

The order is the method's: the body rates first; the motion rates with the person's body (its
effect on the arm swing a walk reads); the measurement referred to the motion models' body;
then the asymmetry controls against the blend's own arm swing, each arm on its own response.
"""
from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FeaturesFileError
from ._asymmetry import (AsymmetryControls, arm_asymmetry_noise, arm_swing_responses, asymmetry_controls,
                         blend_arm_asymmetry, left_walk_share)
from ._body_effects import refer_to_motion_body
from ._rates import body_blend_rates, motion_blend_rates
from ._solver import BlendResult
from ._tables import STANDARD_MODELS_FILE, load_standard_models

BLEND_RATES_SCHEMA = "gait-blend-rates/1"


@dataclass(frozen=True)
class BlendRates:
    """What :func:`solve_person` found for one person.

    Attributes
    ----------
    body : BlendResult
        Shape-key rates of the 4 body models (``BODY_MODELS``), each in [0, 1], summing to 1.
    motion : BlendResult
        Action weights of the 7 motion models (``MOTION_MODELS``), each in [0, 1], summing to 1.
    asymmetry : AsymmetryControls
        Arm-swing scales and left-leg phase offset to apply on top of the blended walk.
    calibration : dict or None
        ``{"gains": {feature: gain}, "camera": {...}}`` of the camera calibration the features
        were referred with; None without one.
    motion_library : dict or None
        ``{"name", "source", "models", "alone"}`` of the motion library the table was merged
        with (:func:`merge_motion_library`); None: the built-in seven only.
    """

    body: BlendResult
    motion: BlendResult
    asymmetry: AsymmetryControls
    calibration: dict | None = None
    motion_library: dict | None = None

    @property
    def motion_models(self) -> list[str]:
        """The motion models the solve blended (the keys of ``motion.rates``), in order."""
        return list(self.motion.rates)

    @property
    def warnings(self) -> list[str]:
        """The body solve's warnings, then the motion solve's (plain-language, for the user)."""
        return [*self.body.warnings, *self.motion.warnings]

    @property
    def out_of_range(self) -> list[str]:
        """Features measured outside the standard models' [min, max] (body ones first)."""
        return [*self.body.outside_range, *self.motion.outside_range]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary, schema ``gait-blend-rates/1`` (all numbers finite).

        Returns
        -------
        dict
            ``{"schema", "body": BlendResult.to_dict(), "motion": ..., "asymmetry":
            AsymmetryControls.to_dict()}``, and ``"calibration"`` when one was used;
            ``"motion_models"`` and ``"motion_library"`` when a motion library was merged.
        """
        data = {"schema": BLEND_RATES_SCHEMA, "body": self.body.to_dict(), "motion": self.motion.to_dict(),
                "asymmetry": self.asymmetry.to_dict()}
        if self.motion_library is not None:
            data["motion_models"] = self.motion_models
            data["motion_library"] = dict(self.motion_library)
        if self.calibration is not None:
            data["calibration"] = {"gains": dict(self.calibration.get("gains", {})),
                                   "camera": dict(self.calibration.get("camera", {}))}
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "blend rates") -> "BlendRates":
        """The inverse of :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            A ``gait-blend-rates/1`` dictionary.
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        BlendRates

        Raises
        ------
        FeaturesFileError
            Another schema, or a part that is missing or malformed.
        """
        if not isinstance(data, Mapping):
            raise FeaturesFileError(f"expected a JSON object, got {type(data).__name__}.", source=source)
        if data.get("schema") != BLEND_RATES_SCHEMA:
            raise FeaturesFileError(f"has schema {data.get('schema')!r}, not {BLEND_RATES_SCHEMA!r}.",
                                    source=source, hint="Give a blend-rates file, or solve the blend rates again.")
        for part in ("body", "motion"):
            if part not in data:
                raise FeaturesFileError(f"has no {part!r} rates.", source=source, hint="Solve the blend rates again.")
        calibration = data.get("calibration")
        if calibration is not None and not isinstance(calibration, Mapping):
            raise FeaturesFileError("'calibration' must be an object.", source=source)
        library = data.get("motion_library")
        if library is not None and not isinstance(library, Mapping):
            raise FeaturesFileError("'motion_library' must be an object.", source=source)
        return cls(body=BlendResult.from_dict(data["body"], source=f"{source} (body)"),
                   motion=BlendResult.from_dict(data["motion"], source=f"{source} (motion)"),
                   asymmetry=AsymmetryControls.from_dict(data.get("asymmetry") or {}, source=f"{source} (asymmetry)"),
                   calibration=None if calibration is None else {"gains": dict(calibration.get("gains") or {}),
                                                                 "camera": dict(calibration.get("camera") or {})},
                   motion_library=None if library is None else dict(library))

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON text, ending in a newline.

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"

    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write :meth:`to_json` atomically (a temporary file, then a rename).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write.
        force : bool, optional
            Replace an existing file; otherwise it is refused (``OutputFileError``).

        Returns
        -------
        pathlib.Path
        """
        from ..features import write_json_atomic

        return write_json_atomic(Path(path), self.to_json(), force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BlendRates":
        """Read a file :meth:`save` wrote; a :class:`~gait_core.errors.FeaturesFileError` naming it if bad.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        BlendRates
        """
        path = Path(path)
        if not path.is_file():
            raise FeaturesFileError("does not exist." if not path.exists() else "is not a file.", source=str(path),
                                    hint="Solve the blend rates first.")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise FeaturesFileError(f"cannot be read as JSON ({type(error).__name__}: {error}).",
                                    source=str(path)) from None
        return cls.from_dict(data, source=str(path))


def _features_of(features):
    from ..features import GaitFeatures

    if isinstance(features, GaitFeatures):
        return features
    if isinstance(features, (str, os.PathLike)):
        return GaitFeatures.load(features)
    if isinstance(features, Mapping):
        return GaitFeatures.from_dict(dict(features), source="features")
    raise TypeError(f"features must be a GaitFeatures, a mapping or a features file's path, "
                    f"got {type(features).__name__}")


def solve_person(features, models=None, *, calibration=None) -> BlendRates:
    """Blend rates of the standard models, and the asymmetry controls, for one person.

    Parameters
    ----------
    features : GaitFeatures, mapping, or path of a features JSON
        The person's measurement (:func:`gait_core.measure`, :func:`gait_core.combine_walks`).
    models : dict, path, or None, optional
        The standard-models table, as :func:`load_standard_models` returns it (or merged with
        a motion library by :func:`merge_motion_library`: the motion rates are then over its
        ``"motion_models"``), or the path of its JSON file.  None: the bundled ``blend_assets/standard_models.json`` beside the
        ``gait_core`` package (:func:`bundled_standard_models_path`).  The add-on passes the
        table it loaded itself (it also checks the table's character version).
    calibration : CameraCalibration, path, or None, optional
        The camera set-up's calibration (``python3 build.py calibrate``): the features are
        referred to the standard models' studio first (``CameraCalibration.refer``), and a
        calibration made against another build of the table adds a warning.  None: the set-up
        is taken to be the studio's.

    Returns
    -------
    BlendRates
        ``to_dict()`` is the ``gait-blend-rates/1`` file the add-on and the CLIs write.

    Raises
    ------
    GaitInputError
        A table, features or calibration file that is missing or bad (the message names it), or
        features with nothing to match.
    """
    features = _features_of(features)
    if models is None or isinstance(models, (str, os.PathLike)):
        path = None if models is None else Path(models)
        table = load_standard_models(path)
        source = str(path) if path is not None else STANDARD_MODELS_FILE
    elif isinstance(models, Mapping):
        table, source = models, STANDARD_MODELS_FILE
    else:
        raise TypeError(f"models must be a standard-models table, a path or None, got {type(models).__name__}")
    used = stale = None
    if calibration is not None:
        if not hasattr(calibration, "refer"):
            from ..calibration import CameraCalibration

            calibration = CameraCalibration.load(calibration)
        features = calibration.refer(features)
        used = {"gains": dict(calibration.gains), "camera": dict(calibration.camera)}
        stale = calibration.stale_for(table)
    body = body_blend_rates(table, features, source=source)
    # The motion models are measured on one body: the person's arm swing is referred to it, so
    # that the motion built on the person's body reads what the person read.
    motion = motion_blend_rates(table, features, body_rates=body.rates, source=source)
    referred = refer_to_motion_body(features, motion.body_effects)
    # Walks both ways (combined features): each arm was the near one in some of them.
    direction = left_walk_share(features)
    # The blend's own swept area of one arm as the reference: the scales then also make up for
    # swing the blend could not reach; each arm on its own response (the near arm's is steeper).
    controls = asymmetry_controls(referred, reference_arm_swing=motion.reconstructed.get("arm_swing"), enabled=True,
                                  arm_swing_response=arm_swing_responses(table, direction=direction),
                                  arm_asymmetry_noise=arm_asymmetry_noise(table) or 0.0,
                                  blend_arm_asymmetry=blend_arm_asymmetry(table, motion.rates, direction=direction))
    if stale:
        motion.warnings.insert(0, stale)
    library = table.get("motion_library")
    return BlendRates(body=body, motion=motion, asymmetry=controls, calibration=used,
                      motion_library=None if library is None else dict(library))
