"""The whole measurement: side and front videos in, :class:`~gait_core.features.GaitFeatures` out.

:func:`measure` is the one call most users need; :func:`measure_walk` also returns the
intermediate results (silhouette volumes, per-view analyses, stage timings) that the
measurement sheet and the benchmarks use.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .analysis import FrontAnalysis, SideAnalysis, analyse_front, analyse_side
from .camera import CameraSetup, ViewCamera
from .errors import CameraParameterError, GaitInputError, ViewMismatchError
from .features import GaitFeatures
from .gsv import build_silhouette_volume
from .volume import SilhouetteVolume

__all__ = ["measure", "measure_walk", "Measurement"]

# Side and front videos are two cameras of one walk: their frame rates must agree.
_FPS_TOLERANCE = 0.01


@dataclass
class Measurement:
    """A measurement with everything it was computed from.

    Attributes
    ----------
    features : GaitFeatures
    side_volume, front_volume : SilhouetteVolume or None
    side, front : SideAnalysis, FrontAnalysis or None
    timings_s : dict
        Wall time of each stage, seconds (``side_silhouettes``, ``side_analysis``, ...).
    """

    features: GaitFeatures
    side_volume: SilhouetteVolume | None = None
    front_volume: SilhouetteVolume | None = None
    side: SideAnalysis | None = None
    front: FrontAnalysis | None = None
    timings_s: dict = field(default_factory=dict)

    def summary(self) -> str:
        """A few human-readable lines: the main features with units."""
        f = self.features

        def fmt(value, unit, scale=1.0, digits=2):
            return "—" if value is None else f"{value * scale:.{digits}f} {unit}"

        lines = [
            f"height {fmt(f.height_m, 'm')}, width {fmt(f.width_m, 'm')}, thickness {fmt(f.thickness_m, 'm')}",
            f"period {fmt(f.gait_period_s, 's')} ({fmt(f.gait_period_frames, 'frames', digits=1)}), "
            f"cadence {fmt(f.cadence_steps_per_min, 'steps/min', digits=0)}",
            f"speed {fmt(f.speed_m_per_s, 'm/s')}, step {fmt(f.step_length_m, 'm')}, "
            f"stride {fmt(f.stride_length_m, 'm')}, walking {f.walking_direction_side or '—'}",
            f"arm swing front L/R {fmt(f.arm_swing_front_left, 'px', digits=0)} / "
            f"{fmt(f.arm_swing_front_right, 'px', digits=0)}, back L/R "
            f"{fmt(f.arm_swing_back_left, 'px', digits=0)} / {fmt(f.arm_swing_back_right, 'px', digits=0)}",
            f"leg phase asymmetry {fmt(f.leg_phase_asymmetry_frames, 'frames', digits=1)}, "
            f"stoop {fmt(f.stoop_back_slope_deg, '°', digits=1)} slope, "
            f"{fmt(f.stoop_back_curvature, 'rad', digits=3)} curvature",
        ]
        lines += [f"warning: {w}" for w in f.warnings]
        return "\n".join(lines)


def _has_no_own_fps(source) -> bool:
    return isinstance(source, np.ndarray) or (isinstance(source, (str, os.PathLike)) and Path(source).is_dir())


def _segmentation_options(key, key_tolerance, background):
    """Map the user's ``key`` choice to ``build_silhouette_volume`` options."""
    options = {}
    if key_tolerance is not None:
        options["key_tolerance"] = key_tolerance
    if key in (None, "auto"):
        options["segmentation"] = "auto"
    elif key == "none":
        options["segmentation"] = "background"
    else:
        options["segmentation"] = "chroma"
        options["key_color"] = key
    if background is not None:
        # An explicit empty-scene clip means the user wants background subtraction.
        if key in (None, "auto"):
            options["segmentation"] = "background"
        options["background"] = background
    return options


def measure_walk(side=None, front=None, *, camera: CameraSetup | None = None, side_background=None,
                 front_background=None, key="auto", key_tolerance: float | None = None,
                 fps: float | None = None,
                 progress: Callable[[float, str], None] | None = None,
                 cancel: Callable[[], bool] | None = None) -> Measurement:
    """Measure a walk and keep the intermediate results.

    Parameters
    ----------
    side, front : path, (T, H, W[, 3]) uint8 array, or None
        The side-view and front-view recordings (video file, frame folder, silhouette folder
        or array).  At least one; the side view carries most features.
    camera : CameraSetup
        Pinhole parameters of the views given (``camera.side`` is required with ``side``).
    side_background, front_background : path or array, optional
        Empty-scene clip or image of each camera, for background subtraction.
    key : {'auto', 'green', 'blue', 'none'} or (B, G, R)
        Chroma-key colour; 'none' forces background subtraction; 'auto' chooses per video.
    key_tolerance : float, optional
        Chroma-key tolerance (see :class:`gait_core.silhouette.ChromaKey`).
    fps : float, optional
        Frame rate of both views; overrides the videos' own (needed for frame folders).
    progress : callable(fraction, stage), optional
        Called as the work proceeds; ``fraction`` in [0, 1] over the whole measurement.
    cancel : callable() -> bool, optional
        Polled once per frame; returning True raises :class:`MeasurementCancelled`.

    Returns
    -------
    Measurement
    """
    if side is None and front is None:
        raise GaitInputError("nothing to measure: give a side and/or a front video.", source="measure")
    camera = camera or CameraSetup()
    if side is not None and camera.side is None:
        raise CameraParameterError("the side camera's parameters are missing.", source="camera",
                                   hint="Give the distance to the walking line and the focal length.")
    timings: dict[str, float] = {}
    warnings: list[str] = []
    views = [v for v in ("side", "front") if (side if v == "side" else front) is not None]
    weight = {v: 1.0 / len(views) for v in views}
    done = {"fraction": 0.0}

    def stage_progress(view: str, stage: str):
        start = done["fraction"]

        def report(value):
            if progress is None:
                return
            # build_silhouette_volume reports fractions, or frame counts when the length is unknown.
            fraction = value if isinstance(value, float) else 0.0
            progress(min(1.0, start + weight[view] * 0.95 * fraction), stage)
        return report

    def volume_for(view: str, source, background, view_camera: ViewCamera | None) -> SilhouetteVolume:
        started = time.perf_counter()
        view_fps = fps
        if view_fps is None and view_camera is not None and _has_no_own_fps(source):
            # Frame folders and arrays carry no frame rate: take the camera's.  A video's own
            # rate is never overridden by camera.json (only by an explicit fps).
            view_fps = view_camera.fps
        volume = build_silhouette_volume(
            source, fps=view_fps, progress=stage_progress(view, f"{view} silhouettes"), cancel=cancel,
            **_segmentation_options(key, key_tolerance, background))
        timings[f"{view}_silhouettes"] = time.perf_counter() - started
        done["fraction"] += weight[view] * 0.95
        return volume

    side_volume = front_volume = None
    side_result: SideAnalysis | None = None
    front_result: FrontAnalysis | None = None
    if side is not None:
        side_volume = volume_for("side", side, side_background, camera.side)
    if front is not None:
        front_volume = volume_for("front", front, front_background, camera.front)
    if side_volume is not None and front_volume is not None \
            and abs(side_volume.fps - front_volume.fps) > _FPS_TOLERANCE * side_volume.fps:
        raise ViewMismatchError(
            f"the side video runs at {side_volume.fps:g} fps but the front video "
            f"({front_volume.source_name}) at {front_volume.fps:g} fps.", source=side_volume.source_name,
            hint="Record both views with the same frame rate (synchronized cameras), or give --fps.")

    if side_volume is not None:
        started = time.perf_counter()
        # The volume's frame rate is the truth (the video's own, or the caller's explicit fps).
        side_camera = replace(camera.side.with_image_size(side_volume.image_width_px, side_volume.image_height_px),
                              fps=side_volume.fps)
        side_result = analyse_side(side_volume, side_camera)
        timings["side_analysis"] = time.perf_counter() - started
        warnings += list(side_result.warnings)
    if front_volume is not None:
        started = time.perf_counter()
        height_m = side_result.height_m if side_result else None
        period = side_result.gait_period_frames if side_result else None
        front_result = analyse_front(front_volume, height_m=height_m, period_frames=period, fps=fps)
        timings["front_analysis"] = time.perf_counter() - started
        warnings += list(front_result.warnings)

    values: dict = {}
    if side_result is not None:
        values.update(side_result.feature_values())
    else:
        warnings.append("no side view: height, thickness, period, speed, step length, arm swing, "
                        "leg-phase asymmetry and stoop are not measured (they need the side view).")
    if front_result is not None:
        values.update(width_m=front_result.width_m, walking_direction_front=front_result.walking_direction_front,
                      fps_front=front_result.fps, frames_used_front=front_result.frames_used)
        if front_result.width_m is None and side_result is None:
            warnings.append("width needs the metric height from the side view.")
    else:
        warnings.append("no front view: width_m is null (it needs the front view).")
    details = {}
    if side_result is not None:
        details["side"] = {"height_px": side_result.height_px, "thickness_px": side_result.thickness_px,
                           "speed_px_per_frame": side_result.speed_px_per_frame,
                           "period_peak_autocorrelation": side_result.period.peak_value if side_result.period else None,
                           "source": side_result.source_name}
    if front_result is not None:
        details["front"] = {"width_to_height": front_result.width_to_height, "source": front_result.source_name}
    features = GaitFeatures(**values, camera=camera.to_dict(), warnings=warnings, details=details)
    if progress is not None:
        progress(1.0, "done")
    return Measurement(features=features, side_volume=side_volume, front_volume=front_volume,
                       side=side_result, front=front_result, timings_s=timings)


def measure(side=None, front=None, *, camera: CameraSetup | None = None, **options) -> GaitFeatures:
    """Measure a person's gait personality from a side and a front walk video.

    Parameters
    ----------
    side, front : path or array, optional
        The two recordings (see :func:`measure_walk`).
    camera : CameraSetup
        The cameras' pinhole parameters.
    **options
        ``side_background``, ``front_background``, ``key``, ``key_tolerance``, ``fps``,
        ``progress``, ``cancel``: see :func:`measure_walk`.

    Returns
    -------
    GaitFeatures

    Examples
    --------
    >>> import tempfile, gait_core
    >>> from gait_core.synthetic import SyntheticWalker
    >>> folder = tempfile.mkdtemp()
    >>> walker = SyntheticWalker(height_m=1.75)
    >>> truth = walker.write_videos(folder)
    >>> features = gait_core.measure(side=f"{folder}/side.mp4", front=f"{folder}/front.mp4",
    ...                              camera=walker.camera_setup())
    >>> abs(features.height_m - 1.75) < 0.02
    True
    """
    return measure_walk(side, front, camera=camera, **options).features
