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
from .errors import CameraParameterError, GaitInputError, ViewMismatchError, WalkTooShortError
from .features import GaitFeatures
from .gsv import build_silhouette_volume
from .plausibility import check_features, check_view
from .threads import single_threaded
from .volume import SilhouetteVolume

__all__ = ["measure", "measure_walk", "Measurement", "steady_walk", "view_shape", "looks_like_front_view",
           "looks_like_side_view"]

# Side and front videos are two cameras of one walk: their frame rates must agree.
_FPS_TOLERANCE = 0.01

# Steady walk (side view).  At the studio's 1.2 m/s and 30 fps the centroid moves about 0.025
# body heights a frame; a jump of a fifth of the height between two frames is the silhouette
# switching to another blob (a second person), not walking.
_JUMP_FRACTION_OF_HEIGHT = 0.2
# Standing: moving at less than this fraction of the walk's own brisk speed (its 90th
# percentile over a half-second window; the centroid's speed varies by about ±20 % within a
# stride, far less than this).
_STANDING_FRACTION_OF_SPEED = 0.3
_SPEED_WINDOW_S = 0.5
# Below this (body heights per second) nobody walks across the side view at all; the
# analysis reports "hardly moves" itself.
_MIN_WALK_HEIGHTS_PER_S = 0.1
# Narrow the side analysis to the steady walk only when that drops at least this long a stretch.
_MIN_UNSTEADY_S = 0.5

# View plausibility.  Across a side view the silhouette keeps its size and travels (the 4 m
# section is more than 2 body heights); toward or away from a front camera it grows or
# shrinks (3-7 m away: by 2.3 times) and stays near the image centre.
_FRONT_LIKE_GROWTH = 1.25
_FRONT_LIKE_MAX_TRAVEL_HEIGHTS = 0.5
_SIDE_LIKE_MAX_GROWTH = 1.1
_SIDE_LIKE_MIN_TRAVEL_HEIGHTS = 1.0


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
        """A few human-readable lines: the main features with units.

        Returns
        -------
        str
            Lines separated by newlines, the warnings last.
        """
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
            f"trunk lean {fmt(f.trunk_lean_deg, '°', digits=1)}, "
            f"stoop {fmt(f.stoop_back_slope_deg, '°', digits=1)} slope, "
            f"{fmt(f.stoop_back_curvature, 'rad', digits=3)} curvature",
        ]
        lines += [f"warning: {w}" for w in f.warnings]
        return "\n".join(lines)


def _usable_track(volume: SilhouetteVolume):
    """``(index, centroid_x_px, height_px)`` of the longest run of usable frames (absolute indices)."""
    run = volume.longest_usable_run()
    index = np.arange(run.start, run.stop)
    return index, volume.centroid_x_px[run], volume.height_px[run]


def view_shape(volume: SilhouetteVolume) -> tuple[float, float] | None:
    """How the silhouette changes over the view's longest usable run.

    Parameters
    ----------
    volume : SilhouetteVolume

    Returns
    -------
    (growth, travel_heights) or None
        ``growth``: median height of the last quarter of the run over that of the first
        (above 1 = approaching the camera); ``travel_heights``: horizontal distance between
        the first and last quarter's median centroids, in median body heights.  None when
        the run is shorter than 8 frames.
    """
    _, x, h = _usable_track(volume)
    if len(x) < 8 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(h)) and np.all(h > 0)):
        return None
    quarter = max(2, len(x) // 4)
    growth = float(np.median(h[-quarter:]) / np.median(h[:quarter]))
    travel = float(abs(np.median(x[-quarter:]) - np.median(x[:quarter])) / np.median(h))
    return growth, travel


def looks_like_front_view(volume: SilhouetteVolume) -> bool:
    """The walker grows or shrinks a lot and stays in place: filmed from the front (or back).

    Parameters
    ----------
    volume : SilhouetteVolume

    Returns
    -------
    bool
        False also when the usable run is too short to tell (:func:`view_shape`).
    """
    shape = view_shape(volume)
    if shape is None:
        return False
    growth, travel = shape
    return (growth > _FRONT_LIKE_GROWTH or growth < 1 / _FRONT_LIKE_GROWTH) and travel < _FRONT_LIKE_MAX_TRAVEL_HEIGHTS


def looks_like_side_view(volume: SilhouetteVolume) -> bool:
    """The walker keeps its size and crosses the picture: filmed from the side.

    Parameters
    ----------
    volume : SilhouetteVolume

    Returns
    -------
    bool
        False also when the usable run is too short to tell (:func:`view_shape`).
    """
    shape = view_shape(volume)
    if shape is None:
        return False
    growth, travel = shape
    return 1 / _SIDE_LIKE_MAX_GROWTH < growth < _SIDE_LIKE_MAX_GROWTH and travel > _SIDE_LIKE_MIN_TRAVEL_HEIGHTS


def silhouette_jumps(volume: SilhouetteVolume) -> list[int]:
    """Video frame numbers where the silhouette jumps sideways between two consecutive usable frames.

    A jump is a move of the centroid by more than a fifth of the body height from one frame
    to the next: the silhouette switched to another blob, almost always a second person.

    Parameters
    ----------
    volume : SilhouetteVolume

    Returns
    -------
    list of int
        Video frame numbers of the frames after each jump.
    """
    usable = np.flatnonzero(volume.usable & np.isfinite(volume.centroid_x_px) & np.isfinite(volume.height_px))
    if len(usable) < 2:
        return []
    height = float(np.median(volume.height_px[usable]))
    consecutive = np.diff(usable) == 1
    moves = np.abs(np.diff(volume.centroid_x_px[usable]))
    jumps = consecutive & (moves > _JUMP_FRACTION_OF_HEIGHT * height)
    return [int(volume.frame_index[usable[i + 1]]) for i in np.flatnonzero(jumps)]


def steady_walk(volume: SilhouetteVolume) -> tuple[slice | None, list[str]]:
    """The longest stretch of the side view in which one walker walks steadily one way.

    Within the longest run of usable frames, frames are cut where the silhouette jumps
    sideways by more than a fifth of its height from one frame to the next (the silhouette
    switched to another person), where the walker stands (moves at under 30 % of the walk's
    brisk speed, over a half-second window), and where the walker goes the other way.

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.

    Returns
    -------
    steady : slice or None
        Frames of ``volume`` (absolute indices) to measure; None when the whole usable run
        is steady, or when nobody walks across at all (then nothing is cut).
    reasons : list of str
        What was cut, in words with video frame numbers (empty when ``steady`` is None).
    """
    index, x, h = _usable_track(volume)
    n = len(index)
    if n < 8 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(h))):
        return None, []
    height = float(np.median(h))
    if not height > 0:
        return None, []
    fps = float(volume.fps)
    jumps = np.abs(np.diff(x)) > _JUMP_FRACTION_OF_HEIGHT * height        # between i and i + 1
    half = max(1, int(round(_SPEED_WINDOW_S * fps / 2)))
    ahead = np.minimum(np.arange(n) + half, n - 1)
    behind = np.maximum(np.arange(n) - half, 0)
    velocity = (x[ahead] - x[behind]) / np.maximum(ahead - behind, 1)      # px per frame
    brisk = float(np.percentile(np.abs(velocity), 90))
    if brisk * fps < _MIN_WALK_HEIGHTS_PER_S * height:
        return None, []
    moving = np.abs(velocity) >= _STANDING_FRACTION_OF_SPEED * brisk
    direction = np.sign(np.median(velocity[moving]))
    steady = moving & (np.sign(velocity) == direction)
    # The longest run of steady frames with no jump inside it.
    best_start, best_length, start = 0, 0, None
    for i in range(n):
        if not steady[i]:
            start = None
            continue
        if start is None or jumps[i - 1]:
            start = i
        if i + 1 - start > best_length:
            best_start, best_length = start, i + 1 - start
    if best_length == 0 or n - best_length < _MIN_UNSTEADY_S * fps:
        return None, []
    frame = volume.frame_index
    reasons = []
    if jumps.any():
        reasons.append(_jump_note([int(frame[index[i + 1]]) for i in np.flatnonzero(jumps)]))
    standing = ~moving
    if standing.any():
        first, last = np.flatnonzero(standing)[[0, -1]]
        reasons.append(f"the walker stands or nearly stops around frames {int(frame[index[first]])}–"
                       f"{int(frame[index[last]])}")
    if (moving & ~steady).any():
        reasons.append("the walker turns back")
    return slice(int(index[best_start]), int(index[best_start + best_length - 1]) + 1), reasons


def _jump_note(frames: list[int]) -> str:
    shown = ", ".join(map(str, frames[:3])) + (", ..." if len(frames) > 3 else "")
    return f"the silhouette jumps sideways at frame{'s' if len(frames) > 1 else ''} {shown} (a second person in the picture?)"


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

    Notes
    -----
    The measurement runs on one core: while it runs, OpenBLAS and OpenCV are limited to one
    thread each (:func:`gait_core.threads.single_threaded`), so that measurements in
    parallel processes, one per core, do not slow each other down.
    """
    with single_threaded():
        return _measure_walk(side, front, camera=camera, side_background=side_background,
                             front_background=front_background, key=key, key_tolerance=key_tolerance,
                             fps=fps, progress=progress, cancel=cancel)


def _measure_walk(side, front, *, camera, side_background, front_background, key, key_tolerance, fps,
                  progress, cancel) -> Measurement:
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

    warnings += _view_warnings(side_volume, front_volume)

    if side_volume is not None:
        started = time.perf_counter()
        # The volume's frame rate is the truth (the video's own, or the caller's explicit fps).
        side_camera = replace(camera.side.with_image_size(side_volume.image_width_px, side_volume.image_height_px),
                              fps=side_volume.fps)
        side_result, notes = _analyse_steady_side(side_volume, side_camera)
        timings["side_analysis"] = time.perf_counter() - started
        warnings += notes + list(side_result.warnings)
    if front_volume is not None:
        started = time.perf_counter()
        # The front silhouettes are of a walking person: scale their width/height ratio by the
        # walking height, not the standing height (which would inflate the width).
        height_m = (getattr(side_result, "walking_height_m", None) or side_result.height_m) if side_result else None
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
    # Nothing implausible leaves silently: a whole person in each view, human proportions.
    # These come first, so that a list shown in part (the panel shows three) shows them.
    implausible = []
    if side_result is not None:
        implausible += check_view(side_volume, view="side", frame_index=side_result.frame_index)
    if front_result is not None:
        implausible += check_view(front_volume, view="front", frame_index=front_result.frame_index)
    implausible += check_features(values, camera=camera.to_dict())
    warnings = implausible + warnings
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


def _view_warnings(side_volume: SilhouetteVolume | None, front_volume: SilhouetteVolume | None) -> list[str]:
    """Warn about views that look swapped; refuse a pair that certainly is."""
    side_is_front = side_volume is not None and looks_like_front_view(side_volume)
    front_is_side = front_volume is not None and looks_like_side_view(front_volume)
    if side_is_front and front_is_side:
        raise ViewMismatchError(
            f"the side video looks like a front view and the front video ({front_volume.source_name}) like a "
            "side view: the walker grows in the first and crosses the picture in the second.",
            source=side_volume.source_name, hint="Swap them: --side is the camera the walker passes, "
                                                 "--front the one the walker walks toward.")
    warnings = []
    if side_is_front:
        growth, _ = view_shape(side_volume)
        warnings.append(f"side view: this looks like a front view (the walker {'grows' if growth > 1 else 'shrinks'} "
                        f"{max(growth, 1 / growth):.1f}× and hardly crosses the picture); are side and front "
                        "swapped, or is the walker walking toward the side camera? The features are unreliable.")
    if front_is_side:
        warnings.append("front view: this looks like a side view (the walker crosses the picture without "
                        "growing or shrinking); are side and front swapped? The width is unreliable.")
    return warnings


def _analyse_steady_side(volume: SilhouetteVolume, camera: ViewCamera) -> tuple[SideAnalysis, list[str]]:
    """``analyse_side`` on the steady walk only (see :func:`steady_walk`), with a note on what was cut."""
    steady, reasons = steady_walk(volume)
    if steady is None:
        jumps = silhouette_jumps(volume)
        notes = [f"side view: {_jump_note(jumps)}; only the largest silhouette in each frame is measured."] \
            if jumps else []
        return analyse_side(volume, camera), notes
    frames = volume.frame_index[steady]
    cut = "; ".join(reasons) if reasons else "the walk is not steady"
    try:
        result = analyse_side(volume.subset(steady), camera)
    except WalkTooShortError:
        return analyse_side(volume, camera), [
            f"side view: {cut}; the steady part alone is too short, so the whole walk was measured and "
            "speed, step length and period may be off."]
    return result, [f"side view: {cut}; measured on the steady walk in frames {int(frames[0])}–{int(frames[-1])} only."]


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
    The repository's bundled walk (a visitor 1.78 m tall, rendered in the virtual studio):

    >>> from pathlib import Path
    >>> import gait_core
    >>> sample = Path(gait_core.__file__).parents[1] / "samples" / "studio_walk"
    >>> features = gait_core.measure(side=sample / "side.mp4", front=sample / "front.mp4",
    ...                              camera=gait_core.CameraSetup.load(sample / "camera.json"))
    >>> abs(features.height_m - 1.78) < 0.02
    True
    """
    return measure_walk(side, front, camera=camera, **options).features
