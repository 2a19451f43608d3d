"""Camera calibration of the set-up-dependent features: refer a measurement to the studio
the standard models were measured in.

The arm swing is a swept area in the height-normalized GSV, and it depends on the side
camera's set-up: off the optical axis the arms beside the trunk shift against its outline
(more so for a close camera with a wide view), and a lower frame rate misses more of the
hand's path between frames.  The same walk read 3–8 % apart in the camera study's set-ups
(``docs/camera_study.md``).  The standard models were measured in one studio, so a person
filmed in another set-up is solved against models that would read differently there.

A :class:`CameraCalibration` holds, per feature, the ratio ``gain = (the reference walk
measured in this set-up) / (the same walk measured in the standard models' studio)``;
:meth:`CameraCalibration.refer` divides a measurement made in this set-up by it.  Metric
features (height, speed, step length) are already referred to metres by the pinhole model
and the period does not depend on the camera, so only the arm-swing areas are calibrated.

The reference walk is rendered by ``python3 build.py calibrate --camera camera.json``
(``blend_assets.calibrate``): the standard average walk, in a virtual copy of the side
camera, at the start phases the standard models were measured at.

>>> from gait_core import GaitFeatures
>>> calibration = CameraCalibration(gains={"arm_swing_front_left": 0.95, "arm_swing_back_left": 0.9,
...                                        "arm_swing_front_right": 0.95, "arm_swing_back_right": 0.9})
>>> referred = calibration.refer(GaitFeatures(arm_swing_front_left=190.0, arm_swing_back_left=90.0))
>>> round(referred.arm_swing_front_left, 1), round(referred.arm_swing_back_left, 1)
(200.0, 100.0)
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .errors import FeaturesFileError
from .features import GaitFeatures, write_json_atomic

__all__ = ["CameraCalibration", "CALIBRATION_SCHEMA", "CALIBRATED_FEATURES"]

CALIBRATION_SCHEMA = "gait-camera-calibration/1"
# The features a camera set-up changes beyond what the pinhole model refers to metres.
CALIBRATED_FEATURES = ("arm_swing_front_left", "arm_swing_back_left", "arm_swing_front_right",
                       "arm_swing_back_right")
# A gain outside this range is not a camera effect (the study's set-ups: 0.9–1.1) but a
# wrong reference or a failed measurement.
_GAIN_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class CameraCalibration:
    """Per-feature gains of one camera set-up against the standard models' studio.

    Parameters
    ----------
    gains : dict of str to float
        ``measured here / measured in the standard models' studio`` for the same walk, for
        each of :data:`CALIBRATED_FEATURES` (a missing one stays uncalibrated).
    camera : dict, optional
        The side camera the gains belong to (``camera.json``'s ``"side"``): :meth:`refer`
        warns when a measurement's side camera differs from it.
    walks : list of dict, optional
        The reference walks measured in this set-up (their features), for the record.
    table_sha256 : str, optional
        ``inputs_sha256`` of the standard models' table the gains were taken against: a solve
        with another table warns that the calibration should be made again.
    """

    gains: dict
    camera: dict = field(default_factory=dict)
    walks: list = field(default_factory=list)
    table_sha256: str | None = None

    def __post_init__(self):
        if self.table_sha256 is not None and not isinstance(self.table_sha256, str):
            raise ValueError(f"camera calibration: table_sha256 must be a hex digest, got {self.table_sha256!r}.")
        for name, gain in self.gains.items():
            if name not in CALIBRATED_FEATURES:
                raise ValueError(f"camera calibration: {name!r} is not a calibrated feature "
                                 f"(one of {', '.join(CALIBRATED_FEATURES)}).")
            if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not math.isfinite(gain) \
                    or not _GAIN_RANGE[0] <= gain <= _GAIN_RANGE[1]:
                raise ValueError(f"camera calibration: the gain of {name} is {gain!r}; a camera set-up "
                                 f"changes a feature by a factor between {_GAIN_RANGE[0]} and {_GAIN_RANGE[1]}.")

    @classmethod
    def from_walks(cls, here: GaitFeatures, reference: dict, *, camera: dict | None = None,
                   walks: list | None = None, table_sha256: str | None = None) -> "CameraCalibration":
        """Gains from the reference walk measured here and in the standard models' studio.

        Parameters
        ----------
        here : GaitFeatures
            The reference walk measured in this camera set-up.
        reference : dict
            The same walk's features in the studio, e.g. the table's ``motion.average`` row
            (arm-swing areas in GSV pixels).
        camera : dict, optional
            This set-up's side camera (``ViewCamera.to_dict()``), recorded with the gains.
        walks : list, optional
            The reference walks' features, recorded with the gains.
        table_sha256 : str, optional
            The standard-models table's ``inputs_sha256`` the reference came from.

        Returns
        -------
        CameraCalibration
            ``gains[name] = here / reference`` per feature of ``CALIBRATED_FEATURES``.

        Raises
        ------
        ValueError
            A calibrated feature not measured on either walk, or a gain outside 0.5–2.
        """
        gains = {}
        for name in CALIBRATED_FEATURES:
            value, ref = getattr(here, name), reference.get(name)
            if value is None or ref is None or not ref > 0:
                raise ValueError(f"camera calibration: {name} was not measured on the reference walk "
                                 f"({'here' if value is None else 'in the standard models'}).")
            gains[name] = float(value) / float(ref)
        return cls(gains=gains, camera=dict(camera or {}), walks=list(walks or []), table_sha256=table_sha256)

    def stale_for(self, table: dict) -> str | None:
        """A warning if the gains were taken against another build of the standard models' table.

        Parameters
        ----------
        table : dict
            The standard-models table to be solved against.

        Returns
        -------
        str or None
            The warning; None when the builds match, or either is not stamped.
        """
        current = table.get("inputs_sha256") if isinstance(table, dict) else None
        if self.table_sha256 and current and current != self.table_sha256:
            return ("the camera calibration was made against another build of the standard models "
                    f"({self.table_sha256[:12]}, these are {current[:12]}); make it again with "
                    "python3 build.py calibrate.")
        return None

    def refer(self, features: GaitFeatures) -> GaitFeatures:
        """``features`` measured in this set-up, as the standard models' studio would read them.

        Parameters
        ----------
        features : GaitFeatures
            Measured in this set-up, not referred before.

        Returns
        -------
        GaitFeatures
            Each calibrated feature divided by its gain, a note in ``warnings`` and the
            calibration in ``details["camera_calibration"]``.

        Raises
        ------
        ValueError
            The features were referred by a calibration already.
        """
        data = features.to_dict()
        if "camera_calibration" in (data.get("details") or {}):
            raise ValueError("these features were referred by a camera calibration already; "
                             "refer the measurement as it came from the camera.")
        for name, gain in self.gains.items():
            if data.get(name) is not None:
                data[name] = data[name] / gain
        data["warnings"] = list(data.get("warnings") or []) + [
            "arm swing referred to the standard models' studio by the camera calibration ("
            + ", ".join(f"{name.removeprefix('arm_swing_')} ×{1 / gain:.3f}" for name, gain in self.gains.items())
            + ")."]
        other = self._differs_from((data.get("camera") or {}).get("side"))
        if other:
            data["warnings"].append(f"the camera calibration was made for another side camera ({other}); "
                                    "calibrate this one: python3 build.py calibrate --camera camera.json.")
        details = dict(data.get("details") or {})
        details["camera_calibration"] = {"gains": dict(self.gains), "camera": dict(self.camera)}
        data["details"] = details
        return GaitFeatures.from_dict(data)

    def _differs_from(self, side) -> str:
        """What differs between the measurement's side camera and the calibration's ('' if
        nothing, or if either is not recorded)."""
        if not isinstance(side, dict) or not self.camera:
            return ""
        differences = []
        for key, unit in (("distance_m", " m"), ("focal_px", " px"), ("fps", " fps"), ("width_px", " px wide")):
            mine, theirs = self.camera.get(key), side.get(key)
            if mine is not None and theirs is not None and not math.isclose(float(mine), float(theirs), rel_tol=1e-3):
                differences.append(f"{key} {theirs:g}{unit}, calibrated at {mine:g}")
        return "; ".join(differences)

    def to_dict(self) -> dict:
        """Plain-JSON dictionary (schema ``gait-camera-calibration/1``).

        Returns
        -------
        dict
        """
        return {"schema": CALIBRATION_SCHEMA, "gains": dict(self.gains), "camera": dict(self.camera),
                "walks": list(self.walks), "table_sha256": self.table_sha256}

    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the calibration as JSON (atomically; refuses to overwrite unless ``force``).

        Parameters
        ----------
        path : str or os.PathLike
        force : bool, optional
            Replace an existing file.

        Returns
        -------
        pathlib.Path
        """
        return write_json_atomic(Path(path), json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n",
                                 force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "CameraCalibration":
        """Read a calibration file.

        Parameters
        ----------
        path : str or os.PathLike
            As ``python3 build.py calibrate`` or :meth:`save` wrote it.

        Returns
        -------
        CameraCalibration

        Raises
        ------
        FeaturesFileError
            Missing or unreadable file, another schema, or gains that are not a camera's.
        """
        path = Path(path)
        hint = "Make one with: python3 build.py calibrate --camera camera.json --out calibration.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FeaturesFileError("does not exist.", source=str(path), hint=hint) from None
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise FeaturesFileError(f"cannot be read as JSON ({type(error).__name__}: {error}).",
                                    source=str(path), hint=hint) from None
        if not isinstance(data, dict) or data.get("schema") != CALIBRATION_SCHEMA:
            schema = data.get("schema") if isinstance(data, dict) else None
            raise FeaturesFileError(f"is not a camera calibration (schema {schema!r}, expected "
                                    f"{CALIBRATION_SCHEMA!r}).", source=str(path), hint=hint)
        try:
            return cls(gains=dict(data.get("gains") or {}), camera=dict(data.get("camera") or {}),
                       walks=list(data.get("walks") or []), table_sha256=data.get("table_sha256"))
        except (TypeError, ValueError) as error:
            raise FeaturesFileError(str(error).removeprefix("camera calibration: "), source=str(path),
                                    hint=hint) from None
