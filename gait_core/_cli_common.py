"""What both command lines share (``python -m gait_core`` and ``python -m addon.cli``).

One parser class whose usage errors are one line, the camera options and the
:class:`~gait_core.camera.CameraSetup` they describe, the ``--key`` colour, the per-stage
progress line, and the measurement sheet as PNG bytes.  Stdlib only at import; the rest of gait_core loads on use.

Use::

    parser = OneLineParser(prog="python -m mytool")
    add_camera_options(parser, studio_default=True)
    args = parser.parse_args()
    camera = camera_from_args(args, studio_default=True)

The arguments object needs ``side`` and ``front`` (video paths or None) besides the options
:func:`add_camera_options` adds.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

__all__ = ["OneLineParser", "quiet_video_decoders", "add_camera_options", "camera_from_args", "parse_key",
           "stage_progress", "sheet_png", "CAMERA_OPTIONS"]

# The attributes add_camera_options sets (besides ``fps``): any one of them excludes --camera.
CAMERA_OPTIONS = ("side_distance_m", "front_distance_m", "focal_px", "focal_mm", "sensor_width_mm")


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr, exit code 2 (like every other bad input)."""

    def error(self, message):
        """Print ``message`` as one line and exit with code 2.

        Parameters
        ----------
        message : str
            argparse's description of the usage error.
        """
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def quiet_video_decoders() -> None:
    """Keep OpenCV's and FFmpeg's native log lines off stderr (unless the user set their level).

    Must run before OpenCV opens its first video: both read these variables then.
    """
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")   # AV_LOG_QUIET


def add_camera_options(parser: argparse.ArgumentParser, *, studio_default: bool = False,
                       fps: bool = True) -> argparse._ArgumentGroup:
    """Add ``--camera``, ``--side-distance-m``, ``--front-distance-m``, ``--focal-px``,
    ``--focal-mm``, ``--sensor-width-mm`` (and ``--fps``) as one option group.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    studio_default : bool, optional
        The help says that numbers not given are the virtual studio's (use the same value with
        :func:`camera_from_args`).  False: the side distance and the focal length are required.
    fps : bool, optional
        Add ``--fps`` (frames per second; required for frame folders, overrides a video's own).

    Returns
    -------
    argparse._ArgumentGroup
        The group, to add more options to.
    """
    from . import defaults

    if studio_default:
        title = (f"camera (default: the virtual studio, side {defaults.STUDIO_SIDE_DISTANCE_M:g} m, front "
                 f"{defaults.STUDIO_FRONT_DISTANCE_M:g} m, {defaults.STUDIO_FOCAL_PX:g} px; or --camera camera.json)")
    else:
        title = "camera (or --camera camera.json from the virtual studio)"
    group = parser.add_argument_group(title)
    group.add_argument("--camera", type=Path, help="camera.json (schema gait-camera/1)")
    group.add_argument("--side-distance-m", type=float, help="side camera to the walking line, metres")
    group.add_argument("--front-distance-m", type=float,
                       help="front camera to the middle of the capture section, metres (informational; "
                            f"default {defaults.STUDIO_FRONT_DISTANCE_M:g})")
    group.add_argument("--focal-px", type=float, help="focal length in pixels (both cameras)")
    group.add_argument("--focal-mm", type=float, help="focal length in millimetres (with --sensor-width-mm)")
    group.add_argument("--sensor-width-mm", type=float, help="sensor width in millimetres")
    if fps:
        group.add_argument("--fps", type=float, help="frame rate; required for frame folders, overrides videos'")
    return group


def camera_from_args(args: argparse.Namespace, *, studio_default: bool = False, side_width_px: int | None = None):
    """The :class:`~gait_core.camera.CameraSetup` the camera options describe.

    Parameters
    ----------
    args : argparse.Namespace
        With the options of :func:`add_camera_options` and ``side`` / ``front`` (the videos;
        a view without a video gets no camera).  Missing attributes count as not given.
    studio_default : bool, optional
        Numbers not given are the virtual studio's (:meth:`CameraSetup.studio`).  False: the
        side distance and a focal length are required.
    side_width_px : int, optional
        The side video's width in pixels, for ``--focal-mm``; None: read from the side video's
        first frame when needed.

    Returns
    -------
    CameraSetup

    Raises
    ------
    CameraParameterError
        ``--camera`` together with numbers, a missing or contradictory focal length, a missing
        side distance (without ``studio_default``), or a number out of range.
    InputFileError
        A camera file, or the side video needed for ``--focal-mm``, that cannot be read.
    """
    from . import defaults
    from .camera import CameraSetup, ViewCamera, focal_px_from_mm
    from .errors import CameraParameterError

    def given(name):
        return getattr(args, name, None)

    side, front = given("side") is not None, given("front") is not None
    if given("camera") is not None:
        if any(given(name) is not None for name in CAMERA_OPTIONS):
            raise CameraParameterError("give either --camera or the individual camera options, not both.",
                                       source="command line")
        return CameraSetup.load(args.camera)
    side_distance_m = given("side_distance_m")
    if side_distance_m is None:
        if side and not studio_default:
            raise CameraParameterError("--side-distance-m is required with --side (distance from the side "
                                       "camera to the walking line, metres).", source="command line",
                                       hint="Or pass --camera camera.json.")
        side_distance_m = defaults.STUDIO_SIDE_DISTANCE_M
    focal_px, focal_mm, sensor_mm = given("focal_px"), given("focal_mm"), given("sensor_width_mm")
    if focal_px is not None and (focal_mm is not None or sensor_mm is not None):
        raise CameraParameterError("give --focal-px or --focal-mm with --sensor-width-mm, not both.",
                                   source="command line")
    if focal_px is None:
        if focal_mm is None and sensor_mm is None and studio_default:
            focal_px = defaults.STUDIO_FOCAL_PX
        elif focal_mm is None or sensor_mm is None:
            raise CameraParameterError("the focal length is missing." if focal_mm is None and sensor_mm is None
                                       else "--focal-mm needs --sensor-width-mm, and the other way round.",
                                       source="command line",
                                       hint="Pass --focal-px F, or --focal-mm M with --sensor-width-mm S.")
        else:
            if side_width_px is None:
                if not side:
                    raise CameraParameterError("cannot convert --focal-mm without the side video's width.",
                                               source="command line", hint="Pass --focal-px instead.")
                side_width_px = _probe_width(args.side)
            focal_px = focal_px_from_mm(focal_mm, sensor_mm, side_width_px)
    front_distance_m = given("front_distance_m")
    fps = given("fps")
    return CameraSetup(
        side=ViewCamera(distance_m=side_distance_m, focal_px=focal_px, fps=fps) if side else None,
        front=ViewCamera(distance_m=defaults.STUDIO_FRONT_DISTANCE_M if front_distance_m is None else front_distance_m,
                         focal_px=focal_px, fps=fps) if front else None)


def parse_key(text: str):
    """The ``--key`` option's colour.

    Parameters
    ----------
    text : str
        ``auto``, ``green``, ``blue``, ``none`` or ``B,G,R`` (0–255 each).

    Returns
    -------
    str or (int, int, int)

    Raises
    ------
    GaitInputError
        Anything else.
    """
    text = text.strip().lower()
    if text in ("auto", "green", "blue", "none"):
        return text
    try:
        parts = tuple(int(p) for p in text.split(","))
    except ValueError:
        parts = ()
    if len(parts) != 3 or not all(0 <= p <= 255 for p in parts):
        from .errors import GaitInputError

        raise GaitInputError(f"--key {text!r} is not a colour.", source="command line",
                             hint="Use green, blue, none, auto or B,G,R with values 0–255.")
    return parts


def _probe_width(path) -> int:
    """Image width of a video in pixels (for --focal-mm); opens the first frame only."""
    from .errors import InputFileError
    from .sources import open_frames

    if not Path(path).exists():
        raise InputFileError("side video not found.", source=str(path), hint="Check the path.")
    with open_frames(path, fps=1.0) as frames:
        return frames.info.width_px


def stage_progress(*, quiet: bool = False, stream=None):
    """A ``progress(fraction, stage)`` callback for :func:`gait_core.measure_walk`, and its end.

    On a terminal one line is rewritten in place (stage and percent); in a log, one line per
    stage; with ``quiet`` nothing.

    Parameters
    ----------
    quiet : bool, optional
        Print nothing.
    stream : file, optional
        Where to print (default ``sys.stderr``).

    Returns
    -------
    (callable, callable)
        ``progress(fraction, stage)`` (fraction in [0, 1]) and ``done()``, which ends the line.
    """
    stream = sys.stderr if stream is None else stream
    interactive = not quiet and stream.isatty()
    last = {"stage": None}

    def progress(fraction: float, stage: str) -> None:
        if interactive:
            print(f"\r  {stage:<28s} {100 * fraction:5.1f} %", end="", file=stream, flush=True)
        elif not quiet and stage != last["stage"]:  # logs get one line per stage
            print(f"  {stage} ...", file=stream, flush=True)
        last["stage"] = stage

    def done() -> None:
        if interactive and last["stage"] is not None:
            print(file=stream)

    return progress, done


def sheet_png(measurement) -> bytes:
    """The measurement sheet as PNG bytes, in memory (:func:`gait_core.sheet.sheet_png`).

    Parameters
    ----------
    measurement : Measurement
        :func:`gait_core.measure_walk`'s result.

    Returns
    -------
    bytes
    """
    from .sheet import sheet_png as render

    return render(measurement)
