"""Static features: body height, thickness (side view) and width (front view), Eq. 5–8.

Height and width are measured in SSP frames (legs straightest, arms closest to the body);
thickness uses every phase of one gait period.  Through a pinhole the method's height would
include the near foot's offset from the walking line, so the walking line's floor row is used
(from the camera height, else the feet), and the walking height is turned into the standing
height by a posture ratio.  Thickness is each abdomen row's thinnest trunk run over a cycle,
corrected for obliquity off the camera's axis; width is the front view's width / height ratio
times the side view's metric height.  Per-frame values are combined by a trimmed mean.

Each step, and the measurements behind its constants: ``docs/method_notes.md``
(*gait_core.static_features*).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import ViewCamera
from .keyframes import band_rows
from .volume import GSV_HEIGHT_PX, SilhouetteVolume

__all__ = ["ABDOMEN_BAND", "THICKNESS_BAND", "TRUNK_WIDTH_TO_THICKNESS", "THICKNESS_LOW_FRACTION",
           "WALKING_HEIGHT_RATIO", "trunk_run_length", "thickness_window",
           "STOOP_HEIGHT_LOSS_PER_DEG2", "FLOOR_AGREEMENT_M", "StaticMeasure", "band_mean_row_count",
           "estimate_height", "estimate_thickness", "estimate_width", "robust_mean", "floor_from_camera",
           "floor_from_feet", "front_sole_rows", "walking_line_floor", "standing_height_ratio"]

ABDOMEN_BAND = (0.33, 0.55)  # w_t, w_b as fractions of h_g from the top
THICKNESS_BAND = (0.33, 0.45)  # side view: the band's rows free of forearms and thighs
TRUNK_WIDTH_TO_THICKNESS = 1.6  # lateral width / front-to-back thickness of the trunk
# Share of a gait period's frames, per band row, whose trunk widths are averaged (the lowest):
# the phases where the arms lie within the trunk's side outline.  Studio renders: 0.10 gave
# MAE 1.0 % against the rest pose; 0.15 +1.4 % mean, 0.20 +2.2 % (arms creep in); the minimum
# alone is one-pixel quantization (-1.2 % mean, worst -4.5 %).
THICKNESS_LOW_FRACTION = 0.10

# Posture: head top above the walking line's floor at the side view's SSPs (mid-stance) over
# the standing height, r = WALKING_HEIGHT_RATIO - STOOP_HEIGHT_LOSS_PER_DEG2 * slope^2 (slope:
# the measured back-line lean, degrees).  Least squares over 13 studio renders of the virtual
# studio's character (1.5-1.9 m bodies, the standard motions and blends with stoop_large 0-1,
# 2.4-12 m, 25-30 fps), end to end, so it includes the silhouette top's own ~+0.25 %
# (camera below the head, anti-aliased edge): r = 0.994 for the upright walks (slope 3-4
# deg), 0.966 / 0.955 for stoop_large 0.8 / 1.0 (slope 12-13 deg); residuals within 0.26 %.
WALKING_HEIGHT_RATIO = 0.9975
STOOP_HEIGHT_LOSS_PER_DEG2 = 2.2e-4
_MIN_STANDING_RATIO = 0.90       # never more than 10 % for posture (a back line gone wrong)
# The camera height's floor row must agree with the feet's within this (the feet's is within
# ~1 cm on the studio's renders); without the feet's, the silhouette bottom at the SSPs must
# lie between these fractions of the silhouette height below it (the near foot is lower).
FLOOR_AGREEMENT_M = 0.02
_FLOOR_CHECK = (-0.02, 0.06)
# Early stance: the stance foot is flat on the floor ~0.08 cycle after its heel strike and
# the other foot has left the front half; the window after each DSP searched for its sole.
_EARLY_STANCE_CYCLES = 0.15


@dataclass(frozen=True)
class StaticMeasure:
    """One static feature and the per-frame values behind it.

    Attributes
    ----------
    value : float or None
        The feature (metres, or a ratio for ``ratio``); None when no frame could be used.
    per_frame : (N,) float
        The value measured in each frame used (same unit), NaN-free.
    frames : (N,) int
        Indices (into the analysed volume) of the frames used.
    ratio : float or None
        Width only: silhouette width / silhouette height in the front SSP frames.  Height:
        the posture ratio ``r`` used (walking height / standing height).
    pixels : float or None
        The feature in original-image pixels (height: the walking height ``H_p``;
        thickness), when meaningful.
    walking_m : float or None
        Height only: the head top's height above the walking line's floor while walking
        (before the posture ratio).
    floor : str or None
        Height only: what the floor row came from ("camera height", "feet", "silhouette
        bottom", see :func:`walking_line_floor`).
    """

    value: float | None
    per_frame: np.ndarray
    frames: np.ndarray
    ratio: float | None = None
    pixels: float | None = None
    walking_m: float | None = None
    floor: str | None = None


def band_mean_row_count(frames, *, band_top: float = ABDOMEN_BAND[0],
                        band_bottom: float = ABDOMEN_BAND[1]) -> np.ndarray:
    """Mean number of silhouette pixels per row over a band of rows (Eq. 5 / 6).

    Parameters
    ----------
    frames : (T, 128, 88) bool
        GSV frames.
    band_top, band_bottom : float, optional
        The band, as fractions of the GSV height from the top (default the abdomen band).

    Returns
    -------
    (T,) float
        ``W_ave`` (front view) or ``D_ave`` (side view), GSV pixels.
    """
    frames = np.asarray(frames, dtype=bool)
    rows = band_rows(frames.shape[1], band_top, band_bottom)
    return frames[:, rows, :].sum(axis=2).mean(axis=1).astype(float)


def _valid(frames_idx, volume: SilhouetteVolume) -> np.ndarray:
    frames_idx = np.asarray(frames_idx, dtype=int)
    frames_idx = frames_idx[(frames_idx >= 0) & (frames_idx < len(volume))]
    keep = volume.usable[frames_idx] & np.isfinite(volume.height_px[frames_idx]) \
        & (volume.height_px[frames_idx] > 0)
    return frames_idx[keep]


def robust_mean(values) -> float:
    """Mean of the values within ``max(3 * 1.4826 * MAD, 10 % of |median|)`` of the median.

    Parameters
    ----------
    values : array_like, shape (N,)
        At least one value, any unit.

    Returns
    -------
    float
        In the values' unit.
    """
    values = np.asarray(values, dtype=float)
    median = float(np.median(values))
    spread = max(3.0 * 1.4826 * float(np.median(np.abs(values - median))), 0.10 * abs(median))
    kept = values[np.abs(values - median) <= spread]
    return float(kept.mean()) if len(kept) else median


def _alternating_median(values: np.ndarray) -> float:
    """Mean of the medians of the even- and odd-numbered values (one of them if only one)."""
    even, odd = values[0::2], values[1::2]
    if len(odd) == 0:
        return float(np.median(even))
    return 0.5 * (float(np.median(even)) + float(np.median(odd)))


def floor_from_camera(camera: ViewCamera, *, image_height_px: int | None = None) -> float | None:
    """Image row of the floor under the walking line, from the side camera's height.

    ``y_floor = H_img / 2 + f * h_c / l`` for a level optical axis through the image centre.

    Parameters
    ----------
    camera : ViewCamera
        Side camera (``camera_height_m``, ``focal_px``, ``distance_m``; ``height_px`` unless
        ``image_height_px`` is given).
    image_height_px : int, optional

    Returns
    -------
    float or None
        Image row (edge coordinates, y down); None when the camera height or the image
        height is unknown.
    """
    image_height = image_height_px or camera.height_px
    if camera.camera_height_m is None or not image_height:
        return None
    return image_height / 2.0 + camera.focal_px * float(camera.camera_height_m) / camera.distance_m


def front_sole_rows(volume: SilhouetteVolume, *, canonical, dsp_frames, period_frames: float) -> np.ndarray:
    """Image row of the sole of the leg in front just after each DSP (its early stance).

    After each DSP the leg in front is the new stance leg: within the first
    ``0.15 * period_frames`` its foot lies flat on the floor and is the only foot in the
    front half of the (canonical) silhouette, so the lowest silhouette row there is its sole.
    In a pinhole side view the near foot's sole lies lower in the image than the far one's
    (by ``f * camera_height * (1/Z_near - 1/Z_far)``, about 9 px at 3.5 m and 560 px).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view (the frames ``canonical`` was made from: ``top_px``, ``height_px``).
    canonical : (T, H, W) bool
        The same GSV frames mirrored so that the walker walks left.
    dsp_frames : (N,) int
        Leg DSP frames, in time order.
    period_frames : float

    Returns
    -------
    (N,) float
        Image rows (edge coordinates, y down); NaN where no frame was usable.
    """
    canonical = np.asarray(canonical, dtype=bool)
    count, rows, width = canonical.shape
    dsp_frames = np.asarray(dsp_frames, dtype=int)
    if not np.isfinite(period_frames) or period_frames <= 0:
        return np.full(len(dsp_frames), np.nan)
    front = canonical[:, :, : width // 2].any(axis=2)                 # (T, rows)
    lowest = np.where(front.any(axis=1), rows - 1 - np.argmax(front[:, ::-1], axis=1), -1)
    # Bottom edge of that GSV row in the image.
    sole = volume.top_px + (lowest + 1) * volume.height_px / rows
    span = max(1, int(round(_EARLY_STANCE_CYCLES * period_frames)))
    soles = []
    for n in dsp_frames:
        window = np.arange(n, min(n + span + 1, count))
        window = window[(window >= 0) & volume.usable[window] & (lowest[window] >= 0)]
        soles.append(float(np.max(sole[window])) if len(window) else np.nan)
    return np.array(soles, dtype=float)


def floor_from_feet(volume: SilhouetteVolume, *, canonical, dsp_frames, period_frames: float) -> float | None:
    """Image row of the floor under the walking line, midway between the two stance feet.

    Stance alternates between the near foot (lower in the image) and the far one; the
    walking line's floor is midway between the mean sole rows (:func:`front_sole_rows`) of
    the even- and of the odd-numbered DSPs.

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view (the frames ``canonical`` was made from: ``top_px``, ``height_px``).
    canonical : (T, H, W) bool
        The same GSV frames mirrored so that the walker walks left.
    dsp_frames : (N,) int
        Leg DSP frames, in time order.
    period_frames : float

    Returns
    -------
    float or None
        Image row (edge coordinates); None with fewer than two usable DSPs.
    """
    soles = front_sole_rows(volume, canonical=canonical, dsp_frames=dsp_frames, period_frames=period_frames)
    even, odd = soles[0::2], soles[1::2]
    even, odd = even[np.isfinite(even)], odd[np.isfinite(odd)]
    if len(even) == 0 or len(odd) == 0:
        return None
    return 0.5 * (float(even.mean()) + float(odd.mean()))


def walking_line_floor(volume: SilhouetteVolume, *, camera: ViewCamera, ssp_frames, canonical=None,
                       dsp_frames=(), period_frames: float | None = None) -> tuple[float | None, str, str | None]:
    """The floor row under the walking line for :func:`estimate_height`, and where it came from.

    The camera height's floor row (:func:`floor_from_camera`) when known and consistent with
    the feet, else the feet's (:func:`floor_from_feet`), else None (the silhouette bottom).
    Consistent: within :data:`FLOOR_AGREEMENT_M` of the feet's floor row when that is known
    (the camera height's error goes one to one into the height), else the silhouette bottom
    at the SSPs between 2 % above and 6 % below it (of the silhouette's height).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    camera : ViewCamera
        Side camera.
    ssp_frames : (N,) int
        Leg SSP frames (to check the camera's floor row against the silhouette bottom).
    canonical : (T, H, W) bool, optional
        ``volume.frames`` mirrored so the walker walks left (None: no floor from the feet).
    dsp_frames : (M,) int, optional
        Leg DSP frames.
    period_frames : float, optional

    Returns
    -------
    floor_px : float or None
    source : {"camera height", "feet", "silhouette bottom"}
    warning : str or None
        Why the camera height was not used, when it was given but disagrees with the feet.
    """
    feet = None
    if canonical is not None and period_frames:
        feet = floor_from_feet(volume, canonical=canonical, dsp_frames=dsp_frames, period_frames=period_frames)
    floor = floor_from_camera(camera, image_height_px=volume.image_height_px)
    warning = None
    if floor is not None:
        if feet is not None:
            apart_m = (floor - feet) * camera.metres_per_px
            if abs(apart_m) <= FLOOR_AGREEMENT_M:
                return floor, "camera height", None
            disagreement = f"{100 * apart_m:+.1f} cm from the feet's floor"
        else:
            used = _valid(ssp_frames, volume)
            if len(used) == 0:
                return floor, "camera height", None
            below = (float(np.median(volume.bottom_px[used])) - floor) / float(np.median(volume.height_px[used]))
            if _FLOOR_CHECK[0] <= below <= _FLOOR_CHECK[1]:
                return floor, "camera height", None
            disagreement = f"{-100 * below:+.1f} % of the body height from the feet"
        warning = (f"side view: the floor row from the camera height ({floor:.0f} px) is {disagreement}; "
                   "the camera is probably not level or its height is wrong, so the floor was taken from "
                   "the feet" + (" (the silhouette bottom)." if feet is None else "."))
    if feet is not None:
        return feet, "feet", warning
    return None, "silhouette bottom", warning


def standing_height_ratio(stoop_slope_deg: float | None = None) -> float:
    """Walking height at mid-stance over standing height, from the back line's lean.

    ``WALKING_HEIGHT_RATIO - STOOP_HEIGHT_LOSS_PER_DEG2 * slope^2``, at least 0.90; the
    lean's sign does not matter (leaning back lowers the head too).

    Parameters
    ----------
    stoop_slope_deg : float, optional
        The back line's lean from vertical, degrees; None or NaN: taken as 0.

    Returns
    -------
    float
        Dimensionless, in [0.90, WALKING_HEIGHT_RATIO].
    """
    slope = 0.0 if stoop_slope_deg is None or not np.isfinite(stoop_slope_deg) else float(stoop_slope_deg)
    return max(_MIN_STANDING_RATIO, WALKING_HEIGHT_RATIO - STOOP_HEIGHT_LOSS_PER_DEG2 * slope ** 2)


def estimate_height(volume: SilhouetteVolume, *, ssp_frames, camera: ViewCamera, floor_px: float | None = None,
                    floor_source: str = "floor row", stoop_slope_deg: float | None = None,
                    posture: bool = True) -> StaticMeasure:
    """Body height from the side view's SSP frames (Eq. 7–8; the model in the module docstring).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    ssp_frames : (N,) int
        Leg SSP frames, indices into ``volume``, in time order.
    camera : ViewCamera
        Side camera: ``distance_m`` to the walking line and ``focal_px``.
    floor_px : float, optional
        Image row of the floor under the walking line (:func:`floor_from_camera`,
        :func:`floor_from_feet`, :func:`walking_line_floor`); None: the silhouette bottom
        (the method as published).
    floor_source : str, optional
        What ``floor_px`` came from (recorded in the result's ``floor``).
    stoop_slope_deg : float, optional
        Back-line lean (:func:`gait_core.dynamic_features.stoop`), for the posture ratio.
    posture : bool, optional
        Convert the walking height to the standing height (:func:`standing_height_ratio`);
        False: report the walking height.

    Returns
    -------
    StaticMeasure
        ``value`` = standing height in metres, ``walking_m`` = the head top's height above
        the floor while walking, ``ratio`` = the posture ratio, ``pixels`` = walking height
        in image pixels, ``per_frame`` = standing height in metres per SSP frame, ``floor``.
    """
    used = _valid(ssp_frames, volume)
    if len(used) == 0:
        return StaticMeasure(None, np.zeros(0), used)
    if floor_px is not None and np.isfinite(floor_px):
        height_px, floor = (float(floor_px) - volume.top_px[used]).astype(float), floor_source
    else:
        height_px, floor = volume.height_px[used].astype(float), "silhouette bottom"
    pixels = _alternating_median(height_px)
    scale = camera.metres_per_px
    ratio = standing_height_ratio(stoop_slope_deg) if posture else 1.0
    return StaticMeasure(pixels * scale / ratio, height_px * scale / ratio, used, ratio=ratio, pixels=pixels,
                         walking_m=pixels * scale, floor=floor)


def trunk_run_length(frames) -> np.ndarray:
    """Length of the longest run of silhouette pixels in each row: the trunk's width there.

    An arm beside the trunk with background between is a separate, shorter run (an arm is
    less than half as thick as the trunk), so it is not counted; an arm overlapping the
    trunk's outline merges with it and is (the low statistic of :func:`estimate_thickness`
    drops those phases).

    Parameters
    ----------
    frames : (..., W) bool
        Rows of silhouettes, e.g. ``(T, R, 88)`` GSV band rows.

    Returns
    -------
    (...) int
        Pixels in each row's longest run; 0 for an empty row.
    """
    frames = np.asarray(frames, dtype=bool)
    if frames.shape[-1] == 0:
        return np.zeros(frames.shape[:-1], dtype=int)
    column = np.arange(frames.shape[-1])
    # Distance to the last background pixel at or before each pixel = the run length so far.
    last_gap = np.maximum.accumulate(np.where(frames, -1, column), axis=-1)
    return np.where(frames, column - last_gap, 0).max(axis=-1)


def thickness_window(volume: SilhouetteVolume, *, period_frames: float | None, frames=None) -> np.ndarray:
    """The usable frames of one gait period nearest the side camera's axis.

    The walker crosses the picture, so the frames whose silhouette centroid is nearest the
    image centre (the principal point) form one stretch of the walk; taking
    ``round(period_frames)`` of them samples every phase of the cycle once where the view is
    least oblique.

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    period_frames : float or None
        Gait period in frames; None, non-finite or not positive: all the candidate frames.
    frames : (N,) int, optional
        Candidate frames (indices into ``volume``); default all.

    Returns
    -------
    (M,) int
        Frame indices in time order (all usable candidates when there are fewer than a period).
    """
    candidates = _valid(np.arange(len(volume)) if frames is None else frames, volume)
    if period_frames is None or not np.isfinite(period_frames) or period_frames <= 0:
        return candidates
    count = max(3, int(round(float(period_frames))))
    if len(candidates) <= count:
        return candidates
    distance = np.abs(volume.centroid_x_px[candidates] - volume.image_width_px / 2.0)
    return np.sort(candidates[np.argsort(distance, kind="stable")[:count]])


def _low_mean(values: np.ndarray, fraction: float) -> np.ndarray:
    """Per column of ``values (N, R)`` (NaN = missing): the mean of its lowest ``fraction``."""
    ordered = np.sort(values, axis=0)                          # NaNs last
    present = np.isfinite(values).sum(axis=0)
    take = np.maximum(1, np.round(fraction * present)).astype(int)
    keep = np.arange(len(values))[:, None] < take[None, :]
    total = np.where(keep & np.isfinite(ordered), ordered, 0.0).sum(axis=0)
    return np.where(present > 0, total / take, np.nan)


def estimate_thickness(volume: SilhouetteVolume, *, camera: ViewCamera, period_frames: float | None = None,
                       frames=None, band: tuple[float, float] = THICKNESS_BAND,
                       width_to_thickness: float | None = TRUNK_WIDTH_TO_THICKNESS,
                       low_fraction: float = THICKNESS_LOW_FRACTION) -> StaticMeasure:
    """Body thickness (front to back), the trunk's, from the side view (Eq. 6–8; module docstring).

    Per band row: the trunk's run of pixels (:func:`trunk_run_length`) in each frame of the
    gait period nearest the camera's axis (:func:`thickness_window`), scaled to the image
    (Eq. 7) with the obliquity removed; the mean of the row's lowest ``low_fraction`` of
    those; the thickness is the mean over the rows, times ``l / f`` (Eq. 8).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    camera : ViewCamera
        Side camera.
    period_frames : float, optional
        Gait period in frames; None: all the (usable) frames are used.
    frames : (N,) int, optional
        Candidate frames, indices into ``volume``; default all.
    band : (float, float), optional
        Rows, fractions of ``h_g`` from the top (``ABDOMEN_BAND``: the method's).
    width_to_thickness : float or None, optional
        ``c`` of the obliquity correction; None: no correction (the method as published).
    low_fraction : float, optional
        Share of the frames averaged per row, the lowest (in (0, 1]; 1: the plain mean).

    Returns
    -------
    StaticMeasure
        ``value`` = thickness in metres, ``pixels`` = in image pixels (obliquity removed),
        ``frames`` = the frames used, ``per_frame`` = each frame's mean trunk width over the
        band in metres (obliquity removed; the value is at the low end of these).
    """
    if not 0.0 < low_fraction <= 1.0:
        raise ValueError(f"low_fraction must be in (0, 1], got {low_fraction}")
    used = thickness_window(volume, period_frames=period_frames, frames=frames)
    if len(used) == 0:
        return StaticMeasure(None, np.zeros(0), used)
    rows = band_rows(volume.frames.shape[1], band[0], band[1])
    widths = trunk_run_length(volume.frames[used, rows, :]).astype(float)       # (N, R) GSV px
    widths *= (volume.height_px[used] / GSV_HEIGHT_PX)[:, None]               # Eq. 7: p = H_s / h_g
    if width_to_thickness:
        # x_0 / l = (column - image centre) / f for a point on the walking line.
        offset = (volume.centroid_x_px[used] - volume.image_width_px / 2.0) / camera.focal_px
        widths /= np.sqrt(1.0 + (float(width_to_thickness) * offset) ** 2)[:, None]
    widths[widths <= 0] = np.nan                                              # a row the silhouette missed
    per_row = _low_mean(widths, float(low_fraction))
    if not np.isfinite(per_row).any():
        return StaticMeasure(None, np.zeros(0), used[:0])
    pixels = float(np.nanmean(per_row))
    per_frame = np.where(np.isfinite(widths), widths, 0.0).sum(axis=1) / np.maximum(np.isfinite(widths).sum(axis=1), 1)
    scale = camera.metres_per_px
    return StaticMeasure(pixels * scale, per_frame * scale, used, pixels=pixels)


def estimate_width(volume: SilhouetteVolume, *, ssp_frames, height_m: float) -> StaticMeasure:
    """Body width (arms included) from the front view's SSP frames and the side view's height.

    Parameters
    ----------
    volume : SilhouetteVolume
        Front view.
    ssp_frames : (N,) int
        Front-view SSP frames, indices into ``volume``.
    height_m : float
        Body height measured in the side view, metres.

    Returns
    -------
    StaticMeasure
        ``value`` = width in metres = ``ratio * height_m``; ``ratio`` = trimmed mean over
        the SSP frames of ``W_ave / h_g``; ``per_frame`` = that ratio per frame times ``height_m``.
    """
    used = _valid(ssp_frames, volume)
    if len(used) == 0 or height_m is None or not np.isfinite(height_m) or height_m <= 0:
        return StaticMeasure(None, np.zeros(0), used)
    ratios = band_mean_row_count(volume.frames[used]) / GSV_HEIGHT_PX
    ratio = robust_mean(ratios)
    return StaticMeasure(ratio * height_m, ratios * height_m, used, ratio=ratio)
