"""Pinhole camera parameters of the two views, and the ``camera.json`` file format.

A metric length ``L`` at distance ``l`` from a pinhole camera of focal length ``f`` (in
pixels) spans ``L * f / l`` pixels, so lengths measured in the image convert back by
``L = L_px * l / f`` (Eq. 8 of the method).  The side camera's distance to the walking line
is fixed, so its heights and horizontal displacements convert directly.  The front camera's
distance changes as the walker approaches, so ``gait_core`` only uses ratios measured within
one front frame (body width / body height) and multiplies them by the side view's metric
height; the front camera's distance is recorded but not needed.

``camera.json`` (schema ``"gait-camera/1"``), as written by the virtual studio::

    {"schema": "gait-camera/1",
     "side":  {"distance_m": 3.5, "focal_px": 560.0, "width_px": 640, "height_px": 480,
               "camera_height_m": 1.0, "fps": 30.0},
     "front": {"distance_m": 5.0, "focal_px": 560.0, "width_px": 640, "height_px": 480,
               "camera_height_m": 1.0, "fps": 30.0}}

Either view may be absent (``null``).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from . import defaults
from .errors import CameraParameterError, InputFileError

__all__ = ["ViewCamera", "CameraSetup", "CAMERA_SCHEMA", "focal_px_from_mm"]

CAMERA_SCHEMA = "gait-camera/1"

# Physically plausible ranges; values outside are almost certainly a unit mistake.
_DISTANCE_RANGE_M = (0.3, 100.0)
_FOCAL_RANGE_PX = (20.0, 50000.0)


def focal_px_from_mm(focal_mm: float, sensor_width_mm: float, image_width_px: int) -> float:
    """Focal length in pixels from the lens focal length and the sensor width.

    Parameters
    ----------
    focal_mm : float
        Lens focal length in millimetres.
    sensor_width_mm : float
        Width of the sensor area that the image covers, in millimetres.
    image_width_px : int
        Width of the image in pixels.

    Returns
    -------
    focal_px : float

    Examples
    --------
    >>> round(focal_px_from_mm(35.0, 36.0, 640), 3)
    622.222
    """
    for name, value in (("focal length (mm)", focal_mm), ("sensor width (mm)", sensor_width_mm),
                        ("image width (px)", image_width_px)):
        if not _finite_positive(value):
            raise CameraParameterError(f"{name} must be a positive number, got {value!r}.",
                                       source="camera", hint="Check the camera's data sheet.")
    return float(focal_mm) / float(sensor_width_mm) * float(image_width_px)


def _finite_positive(value) -> bool:
    try:
        return math.isfinite(float(value)) and float(value) > 0
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class ViewCamera:
    """One view's pinhole camera.

    Parameters
    ----------
    distance_m : float
        Distance from the camera to the walking line (side view), or to the middle of the
        capture section (front view), in metres.
    focal_px : float
        Focal length in pixels.
    width_px, height_px : int, optional
        Image size; filled in from the video when unknown.
    camera_height_m : float, optional
        Height of the optical centre above the floor (informational).
    fps : float, optional
        Frame rate; overrides a video's own when given.
    """

    distance_m: float
    focal_px: float
    width_px: int | None = None
    height_px: int | None = None
    camera_height_m: float | None = None
    fps: float | None = None

    def __post_init__(self):
        self._check("distance_m", self.distance_m, _DISTANCE_RANGE_M, "metres",
                    "Give the distance from the camera to the walking line in metres, e.g. 3.5.")
        self._check("focal_px", self.focal_px, _FOCAL_RANGE_PX, "pixels",
                    "Give the focal length in pixels, or --focal-mm with --sensor-width-mm.")
        if self.fps is not None and not (_finite_positive(self.fps) and self.fps <= 1000):
            raise CameraParameterError(f"fps must be between 0 and 1000, got {self.fps!r}.",
                                       source="camera", hint="Omit it to use the video's own frame rate.")

    @staticmethod
    def _check(name, value, value_range, unit, hint):
        if not _finite_positive(value):
            raise CameraParameterError(f"{name} must be a positive number of {unit}, got {value!r}.",
                                       source="camera", hint=hint)
        low, high = value_range
        if not low <= float(value) <= high:
            raise CameraParameterError(
                f"{name} = {value!r} {unit} is outside the plausible range {low:g}–{high:g}.",
                source="camera", hint=hint)

    @property
    def metres_per_px(self) -> float:
        """Metres spanned by one pixel at ``distance_m`` (``l / f``)."""
        return self.distance_m / self.focal_px

    def with_image_size(self, width_px: int, height_px: int) -> "ViewCamera":
        """This camera with the video's image size.

        Parameters
        ----------
        width_px, height_px : int
            Image width and height, pixels.

        Returns
        -------
        ViewCamera
        """
        return replace(self, width_px=int(width_px), height_px=int(height_px))

    def to_dict(self) -> dict:
        """The camera as a plain dictionary (one view of ``camera.json``).

        Returns
        -------
        dict
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "camera") -> "ViewCamera":
        """One view of ``camera.json``, checked.

        Parameters
        ----------
        data : dict
            ``distance_m`` and ``focal_px`` required; the other fields optional.
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        ViewCamera

        Raises
        ------
        CameraParameterError
            An unknown or missing key, or a value out of range.
        """
        if not isinstance(data, dict):
            raise CameraParameterError("a view's camera must be a JSON object.", source=source)
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise CameraParameterError(f"unknown camera key {unknown[0]!r}.", source=source,
                                       hint=f"Known keys: {', '.join(sorted(known))}.")
        missing = [k for k in ("distance_m", "focal_px") if k not in data]
        if missing:
            raise CameraParameterError(f"camera key {missing[0]!r} is missing.", source=source)
        try:
            return cls(**data)
        except CameraParameterError as error:
            raise CameraParameterError(error.problem, source=source, hint=error.hint) from None


@dataclass(frozen=True)
class CameraSetup:
    """The side and front cameras (either may be ``None``)."""

    side: ViewCamera | None = None
    front: ViewCamera | None = None

    @classmethod
    def studio(cls, *, fps: float | None = None, side: bool = True, front: bool = True) -> "CameraSetup":
        """The virtual studio's cameras, in which the standard models were measured.

        The numbers are :mod:`gait_core.defaults`' ``STUDIO_*``: side camera 3.5 m from the
        walking line, front camera 5 m from the middle of the section, both 1 m high, 560 px
        at 640 x 480.

        Parameters
        ----------
        fps : float, optional
            Frame rate (frames per second) of both views; None: each video's own.
        side, front : bool, optional
            Which views to include (the other is None).

        Returns
        -------
        CameraSetup

        Examples
        --------
        >>> CameraSetup.studio().side.metres_per_px
        0.00625
        >>> CameraSetup.studio(front=False).front is None
        True
        """
        def view(distance_m):
            return ViewCamera(distance_m=distance_m, focal_px=defaults.STUDIO_FOCAL_PX,
                              width_px=defaults.STUDIO_WIDTH_PX, height_px=defaults.STUDIO_HEIGHT_PX,
                              camera_height_m=defaults.STUDIO_CAMERA_HEIGHT_M, fps=fps)

        return cls(side=view(defaults.STUDIO_SIDE_DISTANCE_M) if side else None,
                   front=view(defaults.STUDIO_FRONT_DISTANCE_M) if front else None)

    def to_dict(self) -> dict:
        """``camera.json``'s contents (schema ``gait-camera/1``; a missing view is None).

        Returns
        -------
        dict
        """
        return {"schema": CAMERA_SCHEMA,
                "side": self.side.to_dict() if self.side else None,
                "front": self.front.to_dict() if self.front else None}

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "camera.json") -> "CameraSetup":
        """``camera.json``'s contents, checked.

        Parameters
        ----------
        data : dict
            Schema ``gait-camera/1``; ``side`` and ``front`` views, either may be None.
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        CameraSetup
        """
        if not isinstance(data, dict) or data.get("schema") != CAMERA_SCHEMA:
            found = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise CameraParameterError(f"schema is {found!r}, expected {CAMERA_SCHEMA!r}.",
                                       source=source, hint="Write it with the virtual studio or follow gait_core.camera's docstring.")
        views = {}
        for view in ("side", "front"):
            value = data.get(view)
            views[view] = None if value is None else ViewCamera.from_dict(value, source=f"{source} [{view}]")
        return cls(**views)

    @classmethod
    def load(cls, path: str | Path) -> "CameraSetup":
        """Read a ``camera.json`` (as the virtual studio writes it).

        Parameters
        ----------
        path : str or pathlib.Path

        Returns
        -------
        CameraSetup

        Raises
        ------
        InputFileError, CameraParameterError
            A missing file, invalid JSON, another schema or a bad value.
        """
        path = Path(path)
        if not path.is_file():
            raise InputFileError("camera file not found." if not path.exists() else "is not a file.",
                                 source=str(path), hint="Pass the camera.json written by the studio.")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise CameraParameterError(f"not valid JSON ({error}).", source=str(path)) from None
        return cls.from_dict(data, source=str(path))
