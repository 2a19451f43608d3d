"""Static features: body height, thickness (side view) and width (front view), Eq. 5–8.

All three are measured in SSP frames: the legs are straightest there (height) and the arms
closest to the body (width, thickness).

- Height: ``H = H_p * l / f`` (Eq. 8) with ``H_p`` the silhouette height in the original side
  image (sub-pixel ``bottom_px - top_px`` of the volume).  In a pinhole side view the foot
  nearer the camera reaches lower in the image than the far one, so SSPs with the near foot
  on the floor read taller than SSPs with the far foot on the floor (about ±0.5 % at 3.5 m).
  Stance alternates, so the estimate averages the median of the even-numbered and the median
  of the odd-numbered SSPs, which cancels that to first order.
- Thickness: ``D_ave`` (Eq. 6) = mean over the abdomen band ``w_t = 0.33 h_g`` ...
  ``w_b = 0.55 h_g`` of the number of silhouette pixels in each GSV row of the side view,
  scaled back to the image by ``p = H_s / h_g`` (Eq. 7) and to metres by ``l / f`` (Eq. 8).
- Width: ``W_ave`` (Eq. 5) likewise from the front view.  The front camera's distance to the
  walker changes as the walker approaches, so ``l / f`` is not known per frame; instead the
  ratio ``W_ave / h_g`` (= image width / image height of the silhouette in that frame, both
  at the same distance) is measured in each front SSP frame and multiplied by the side view's
  metric height.  As in the method, the width includes the arms hanging at the sides.

Per-frame thickness and width are aggregated with a trimmed mean (values more than 3 MADs or
10 % from the median dropped): robust to a bad silhouette, and unlike the median it averages
out the GSV's one-pixel quantization (an 18-pixel-thick trunk reads 18 or 19 depending on
where its edges fall on the grid).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import ViewCamera
from .keyframes import band_rows
from .volume import GSV_HEIGHT_PX, SilhouetteVolume

__all__ = ["ABDOMEN_BAND", "StaticMeasure", "band_mean_row_count", "estimate_height",
           "estimate_thickness", "estimate_width", "robust_mean"]

ABDOMEN_BAND = (0.33, 0.55)  # w_t, w_b as fractions of h_g from the top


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
        Width only: silhouette width / silhouette height in the front SSP frames.
    pixels : float or None
        The feature in original-image pixels (height, thickness), when meaningful.
    """

    value: float | None
    per_frame: np.ndarray
    frames: np.ndarray
    ratio: float | None = None
    pixels: float | None = None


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
    """Mean of the values within ``max(3 * 1.4826 * MAD, 10 % of |median|)`` of the median."""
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


def estimate_height(volume: SilhouetteVolume, *, ssp_frames, camera: ViewCamera) -> StaticMeasure:
    """Body height from the side view's SSP frames (Eq. 7–8).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    ssp_frames : (N,) int
        Leg SSP frames, indices into ``volume``, in time order.
    camera : ViewCamera
        Side camera: ``distance_m`` to the walking line and ``focal_px``.

    Returns
    -------
    StaticMeasure
        ``value`` = height in metres, ``pixels`` = silhouette height in image pixels,
        ``per_frame`` = height in metres per SSP frame.
    """
    used = _valid(ssp_frames, volume)
    if len(used) == 0:
        return StaticMeasure(None, np.zeros(0), used)
    height_px = volume.height_px[used].astype(float)
    pixels = _alternating_median(height_px)
    scale = camera.metres_per_px
    return StaticMeasure(pixels * scale, height_px * scale, used, pixels=pixels)


def estimate_thickness(volume: SilhouetteVolume, *, ssp_frames, camera: ViewCamera) -> StaticMeasure:
    """Body thickness (front to back) from the side view's SSP frames (Eq. 6–8).

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    ssp_frames : (N,) int
        Arm SSP frames (arms closest to the body), indices into ``volume``.
    camera : ViewCamera
        Side camera.

    Returns
    -------
    StaticMeasure
        ``value`` = thickness in metres, ``pixels`` = in image pixels, ``per_frame`` in metres.
    """
    used = _valid(ssp_frames, volume)
    if len(used) == 0:
        return StaticMeasure(None, np.zeros(0), used)
    d_ave = band_mean_row_count(volume.frames[used])
    d_px = d_ave * volume.height_px[used] / GSV_HEIGHT_PX      # Eq. 7: p = H_s / h_g
    pixels = robust_mean(d_px)
    scale = camera.metres_per_px
    return StaticMeasure(pixels * scale, d_px * scale, used, pixels=pixels)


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
