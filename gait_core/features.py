"""The measured gait personality, :class:`GaitFeatures`, and its JSON file (``"gait-features/1"``).

Every quantity carries its unit in its name.  A feature that could not be measured is
``None`` in Python and ``null`` in JSON, never NaN; the reason is in ``warnings``.

Arm swing is the area (in GSV pixels, 88×128 frames, as in the method) that the arm sweeps
beyond the body's front or back line between an SSP and the next DSP, averaged over the
half cycles in which that arm swings (Eq. 13–15).  ``leg_phase_asymmetry_frames`` is the
left leg's DSP-to-DSP swing duration minus the right leg's (Eq. 9–12), in side-video frames.
"""
from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import tempfile
import threading
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from .errors import FeaturesFileError, OutputFileError

__all__ = ["GaitFeatures", "FEATURES_SCHEMA", "write_json_atomic", "write_bytes_atomic", "write_files_atomic"]

FEATURES_SCHEMA = "gait-features/1"

_OPTIONAL_FLOATS = (
    "height_m", "width_m", "thickness_m",
    "gait_period_s", "gait_period_frames", "cadence_steps_per_min",
    "speed_m_per_s", "step_length_m", "stride_length_m",
    "arm_swing_front_left", "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right",
    "leg_phase_asymmetry_frames", "stoop_back_slope_deg", "stoop_back_curvature", "trunk_lean_deg",
    "fps_side", "fps_front",
)
# Quantities that are positive whenever they were measured (the rest may be negative:
# asymmetry and stoop are signed, arm swing may be 0).
_POSITIVE = frozenset(_OPTIONAL_FLOATS) - {"leg_phase_asymmetry_frames", "stoop_back_slope_deg",
                                           "stoop_back_curvature", "trunk_lean_deg", "arm_swing_front_left",
                                           "arm_swing_front_right", "arm_swing_back_left",
                                           "arm_swing_back_right"}
# A features file is a few kB; anything far larger is the wrong file (a video, say).
_MAX_FILE_BYTES = 16_000_000


@dataclass
class GaitFeatures:
    """A person's gait personality as measured from the side and front views.

    Attributes
    ----------
    height_m, width_m, thickness_m : float or None
        Static features: body height, body width (front view, abdomen band) and body
        thickness (side view, abdomen band), in metres.
    gait_period_s, gait_period_frames : float or None
        One gait cycle (two steps), in seconds and in side-video frames.
    cadence_steps_per_min : float or None
        ``120 / gait_period_s``.
    speed_m_per_s, step_length_m, stride_length_m : float or None
        Walking speed, ``speed * period / 2`` and ``speed * period``.
    arm_swing_front_left, arm_swing_front_right, arm_swing_back_left, arm_swing_back_right : float or None
        Swept arm area beyond the front / back body line, GSV pixels.
    leg_phase_asymmetry_frames : float or None
        Left minus right leg swing duration, frames.
    stoop_back_slope_deg : float or None
        Forward lean of the line fitted to the back line, degrees from vertical
        (positive = leaning forward, in the direction of travel).
    stoop_back_curvature : float or None
        Mean k-curvature (k = 8) of the back line, radians (positive = convex, hunched back).
    trunk_lean_deg : float or None
        Forward lean of the trunk's axis (hip to the base of the neck) from vertical, degrees
        (positive = forward), from the side view's silhouettes.  Optional in the file: one
        written before it existed loads with None.
    walking_direction_side : {"left", "right"} or None
        Direction of travel in the side image.
    walking_direction_front : {"toward", "away"} or None
        Whether the walker approaches or leaves the front camera.
    key_frames : dict
        ``{"ssp": [...], "dsp": [...]}``: side-video frame indices of the key phase frames.
    fps_side, fps_front : float or None
    frames_used_side, frames_used_front : int
        Number of full-body frames that the measurement used.
    camera : dict
        The camera set-up used (``CameraSetup.to_dict()``).
    warnings : list of str
        Why a feature is missing or less trustworthy; those starting ``"implausible: "``
        (:mod:`gait_core.plausibility`) say the silhouettes or the features do not look like
        one whole person, naming what looks wrong.
    details : dict
        Diagnostics in pixels (height in pixels, period autocorrelation peak, ...), for the
        measurement sheet and for debugging; not part of the stable schema.
    """

    height_m: float | None = None
    width_m: float | None = None
    thickness_m: float | None = None
    gait_period_s: float | None = None
    gait_period_frames: float | None = None
    cadence_steps_per_min: float | None = None
    speed_m_per_s: float | None = None
    step_length_m: float | None = None
    stride_length_m: float | None = None
    arm_swing_front_left: float | None = None
    arm_swing_front_right: float | None = None
    arm_swing_back_left: float | None = None
    arm_swing_back_right: float | None = None
    leg_phase_asymmetry_frames: float | None = None
    stoop_back_slope_deg: float | None = None
    stoop_back_curvature: float | None = None
    trunk_lean_deg: float | None = None
    walking_direction_side: str | None = None
    walking_direction_front: str | None = None
    key_frames: dict = field(default_factory=lambda: {"ssp": [], "dsp": []})
    fps_side: float | None = None
    fps_front: float | None = None
    frames_used_side: int = 0
    frames_used_front: int = 0
    camera: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        # NaN / inf never leave gait_core: they become None with a warning.
        for name in _OPTIONAL_FLOATS:
            value = getattr(self, name)
            if value is None:
                continue
            value = float(value)
            if not math.isfinite(value):
                self.warnings.append(f"{name} could not be measured (non-finite result).")
                value = None
            setattr(self, name, value)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary, schema first.

        Returns
        -------
        dict
            ``{"schema": "gait-features/1", <field>: value, ...}``; None for what was not measured.
        """
        data = {"schema": FEATURES_SCHEMA}
        data.update(_jsonable(asdict(self)))
        return data

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON text, ending in a newline.

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the JSON file atomically (temporary file, then rename).

        Parameters
        ----------
        path : str or os.PathLike
            The features file to write.
        force : bool, optional
            Replace an existing file; otherwise it is refused (:class:`~gait_core.errors.OutputFileError`).

        Returns
        -------
        pathlib.Path
        """
        return write_json_atomic(path, self.to_json(), force=force)

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "features") -> "GaitFeatures":
        """Validate a features dictionary, naming the offending key on error.

        Parameters
        ----------
        data : dict
            As :meth:`to_dict` writes it (schema ``gait-features/1``).
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        GaitFeatures

        Raises
        ------
        FeaturesFileError
            Another schema, an unknown key, or a value of the wrong type or out of range.
        """
        if not isinstance(data, dict):
            raise FeaturesFileError(f"expected a JSON object, got {type(data).__name__}.", source=source)
        schema = data.get("schema")
        if schema != FEATURES_SCHEMA:
            raise FeaturesFileError(
                f"schema is {schema!r}, expected {FEATURES_SCHEMA!r}.", source=source,
                hint="Measure again with this version of gait_core (python -m gait_core measure ...).")
        known = {f.name for f in fields(cls)}
        # Keys of a Python dict need not be strings (nor sortable together).
        unknown = sorted((k for k in data if k not in known and k != "schema"), key=repr)
        if unknown:
            raise FeaturesFileError(f"unknown key {unknown[0]!r}.", source=source,
                                    hint="Remove it, or check its spelling against the schema.")
        kwargs = {}
        for name in known & set(data):
            value = data[name]
            if name in _OPTIONAL_FLOATS:
                if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                          or not math.isfinite(value)):
                    raise FeaturesFileError(f"key {name!r} must be a number or null, got {value!r}.",
                                            source=source)
                if value is not None and name in _POSITIVE and value <= 0:
                    raise FeaturesFileError(f"key {name!r} must be positive, got {value!r}.", source=source)
                if value is not None and name.startswith("arm_swing_") and value < 0:
                    raise FeaturesFileError(f"key {name!r} is a swept area and cannot be negative, got {value!r}.",
                                            source=source)
            elif name in ("frames_used_side", "frames_used_front"):
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise FeaturesFileError(f"key {name!r} must be a non-negative integer, got {value!r}.",
                                            source=source)
            elif name == "walking_direction_side" and value not in (None, "left", "right"):
                raise FeaturesFileError(f"key {name!r} must be 'left', 'right' or null, got {value!r}.",
                                        source=source)
            elif name == "walking_direction_front" and value not in (None, "toward", "away"):
                raise FeaturesFileError(f"key {name!r} must be 'toward', 'away' or null, got {value!r}.",
                                        source=source)
            elif name == "key_frames":
                if not (isinstance(value, dict) and set(value) == {"ssp", "dsp"}
                        and all(isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool)
                                                            and i >= 0 for i in v) for v in value.values())):
                    raise FeaturesFileError("key 'key_frames' must be {'ssp': [int, ...], 'dsp': [int, ...]} "
                                            "of frame numbers (0 or more).", source=source)
            elif name == "warnings" and not (isinstance(value, list) and all(isinstance(w, str) for w in value)):
                raise FeaturesFileError("key 'warnings' must be a list of strings.", source=source)
            elif name in ("camera", "details") and not isinstance(value, dict):
                raise FeaturesFileError(f"key {name!r} must be an object.", source=source)
            kwargs[name] = value
        return cls(**kwargs)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GaitFeatures":
        """Read a features file; one :class:`~gait_core.errors.FeaturesFileError` naming it if bad.

        Parameters
        ----------
        path : str or os.PathLike
            A ``gait-features/1`` JSON file (``python -m gait_core measure ... --out``).

        Returns
        -------
        GaitFeatures
        """
        path = Path(path)
        if not path.is_file():
            raise FeaturesFileError("features file not found." if not path.exists() else "is not a file.",
                                    source=str(path), hint="Write one with: python -m gait_core measure ... --out features.json")
        try:
            size = path.stat().st_size
            if size > _MAX_FILE_BYTES:
                raise FeaturesFileError(f"is {size / 1e6:.0f} MB; a features file is a few kB.", source=str(path),
                                        hint="Is this the right file? Pick the .features.json a measurement wrote.")
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise FeaturesFileError(f"cannot be read ({error.strerror or error}).", source=str(path),
                                    hint="Check the file's permissions.") from None
        except UnicodeDecodeError:
            raise FeaturesFileError("is not UTF-8 text.", source=str(path)) from None
        except json.JSONDecodeError as error:
            raise FeaturesFileError(f"is not valid JSON (line {error.lineno}, column {error.colno}: {error.msg}).",
                                    source=str(path)) from None
        return cls.from_dict(data, source=str(path))


def _jsonable(value):
    """Recursively convert numpy scalars/arrays and non-finite floats for strict JSON."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | os.PathLike, text: str, *, force: bool = False) -> Path:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename.

    Nothing half-written is ever left at ``path``: either the old file (or nothing) or the
    complete new one.  Refuses to replace an existing file unless ``force``.

    Parameters
    ----------
    path : str or os.PathLike
    text : str
        The file's contents, written as UTF-8.
    force : bool, optional
        Replace an existing file.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputFileError
        See :func:`write_files_atomic`.
    """
    return write_bytes_atomic(path, text.encode("utf-8"), force=force)


def write_bytes_atomic(path: str | os.PathLike, payload: bytes, *, force: bool = False) -> Path:
    """Binary twin of :func:`write_json_atomic` (used for PNG sheets and other outputs).

    Parameters
    ----------
    path : str or os.PathLike
    payload : bytes
        The file's contents.
    force : bool, optional
        Replace an existing file.

    Returns
    -------
    pathlib.Path
    """
    return write_files_atomic({path: payload}, force=force)[0]


def write_files_atomic(payloads: Mapping[str | os.PathLike, bytes], *, force: bool = False) -> list[Path]:
    """Write several files all or nothing: every one complete, or none of them touched.

    Every payload is first written to a temporary file next to its target and flushed to
    disk; only when all of them are complete are they renamed into place (renames need no
    space, so a full disk, a read-only folder or Ctrl-C can only strike before any target
    changed).  Whatever fails, no temporary file is left behind.

    Parameters
    ----------
    payloads : mapping of path to bytes
        Target file and its complete contents.
    force : bool, optional
        Replace existing targets; otherwise an existing target is refused before anything
        is written.

    Returns
    -------
    list of Path
        The targets, in the order given.

    Raises
    ------
    OutputFileError
        A target that is a folder or exists already (without ``force``), a folder that cannot
        be created or written, or a write that failed (e.g. the disk is full).
    """
    items = [(Path(path), bytes(payload)) for path, payload in payloads.items()]
    for path, _ in items:
        if path.is_dir():
            raise OutputFileError("is a directory.", source=str(path), hint="Give a file name.")
        if path.exists() and not force:
            raise OutputFileError("exists already; not overwritten.", source=str(path),
                                  hint="Choose another name, or pass --force to replace it.")
    staged: list[tuple[str, Path]] = []
    try:
        for path, payload in items:
            staged.append((_write_temporary(path, payload), path))
        for temporary, path in staged:
            try:
                os.replace(temporary, path)
            except OSError as error:
                raise _write_failed(path, error) from None
    except BaseException:
        # Also on KeyboardInterrupt: the temporary files go, the targets stay as they were.
        for temporary, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
        raise
    return [path for path, _ in items]


def _write_failed(path: Path, error: OSError) -> OutputFileError:
    if error.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
        hint = "Choose a folder you can write to."
    else:
        hint = "Free some disk space or choose another folder."
    return OutputFileError(f"writing failed ({error.strerror or error}); nothing was left behind.",
                           source=str(path), hint=hint)


def _file_mode() -> int:
    """The permissions an ordinary ``open()`` would give a new file (0666 less the umask)."""
    # os.umask can only be read by setting it; done under a lock so that two writer threads
    # never see the temporary 0 of each other.
    with _UMASK_LOCK:
        umask = os.umask(0)
        os.umask(umask)
    return 0o666 & ~umask


_UMASK_LOCK = threading.Lock()


def _write_temporary(path: Path, payload: bytes) -> str:
    """``payload`` in a new temporary file next to ``path``, flushed to disk; returns its name."""
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as error:
        raise OutputFileError(f"cannot write here ({error.strerror or error}).", source=str(path),
                              hint="Choose a folder you can write to.") from None
    try:
        # mkstemp creates the file readable by its owner only.
        os.chmod(temporary, _file_mode())
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(error, OSError):
            raise _write_failed(path, error) from None
        raise
    return temporary
