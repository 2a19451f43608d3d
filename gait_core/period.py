"""Gait period from the silhouette volume: the lag that maximizes its normalized autocorrelation.

A side view's GSV repeats after half a cycle nearly as well as after a whole one, so the
estimate works through the step (half cycle), which every view shows: the first peak of the
autocorrelation (or of its mirrored twin, for front views) in the step range, then the peak
nearest twice that lag, refined to a fraction of a frame and, over two cycles or more, over a
whole number of cycles (the off-axis parallax drift then averages out).  Short walks are
refined from one event per step (:func:`period_from_steps`).

The steps in full: ``docs/method_notes.md`` (*gait_core.period*).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import WalkTooShortError

__all__ = ["GaitPeriod", "estimate_gait_period", "normalized_autocorrelation", "period_from_steps", "MIN_CYCLES"]

MIN_CYCLES = 1.5  # fewer usable frames than this many gait cycles: too short to measure
STEP_PEAK_FRACTION = 0.3  # a step peak reaches this fraction of the highest peak (above the floor)
BLUR_SIGMA_PX = 1.0  # GSV smoothing before correlating: the one-column centring jitter of
                     # binary GSVs would otherwise flip every edge pixel from frame to frame


@dataclass(frozen=True)
class GaitPeriod:
    """A gait period estimate and the curve it came from.

    Attributes
    ----------
    frames : float
        Gait period (one cycle, two steps) in frames, refined below one frame.
    seconds : float
        ``frames / fps``.
    lags : (L,) int
        Lags of the autocorrelation curve, frames (0, 1, ...).
    autocorrelation : (L,) float
        Normalized autocorrelation of the mean-removed GSV at each lag, in [-1, 1].
    peak_value : float
        Autocorrelation at the chosen period (how periodic the walk is; 1 = perfectly).
    step_frames : float
        The half-cycle lag found first (diagnostic).
    whole_cycles : bool
        The peak was refined over a whole number of cycles (step 4 above: the walk holds
        two cycles or more); False: the estimate keeps the short walk's bias.
    """

    frames: float
    seconds: float
    lags: np.ndarray
    autocorrelation: np.ndarray
    peak_value: float
    step_frames: float
    whole_cycles: bool = False


def normalized_autocorrelation(frames, *, max_lag: int, blur_sigma_px: float = 0.0,
                               mirror: bool = False) -> np.ndarray:
    """Normalized autocorrelation of a frame sequence along time.

    Parameters
    ----------
    frames : (T, H, W) bool or float
        The GSV (or any image sequence).
    max_lag : int
        Largest lag, frames (clipped to ``T - 2``).
    blur_sigma_px : float, optional
        Gaussian smoothing of each frame first (pixels); 0: none.
    mirror : bool, optional
        Correlate each frame with the left-right mirror image of the later frame instead.

    Returns
    -------
    (max_lag + 1,) float
        ``C[lag]`` = Pearson correlation, over all pixels and all ``t`` with ``t + lag < T``,
        of the mean-removed frames ``t`` and ``t + lag``; ``C[0] = 1`` (without ``mirror``).
        0 where undefined.
    """
    plain, mirrored = _frame_grams(_prepare(frames, blur_sigma_px))
    return _lag_curve(mirrored if mirror else plain, np.diag(plain).copy(), max_lag)


def _prepare(frames, blur_sigma_px: float, *, dtype=np.float64) -> np.ndarray:
    """(T, H, W) frames of ``dtype``, smoothed, with the temporal mean image removed.

    The period estimate works in single precision: the frames are binary images, and the
    products of :func:`_frame_grams` (half the time of double precision) keep ~7
    significant digits, where the peak's parabolic refinement needs about 4 (the period
    moves by ~1e-7 frame)."""
    data = np.asarray(frames, dtype=np.float32)
    if blur_sigma_px > 0:
        smooth = np.empty_like(data)
        for frame, out in zip(data, smooth):   # into one buffer: no list of frames to stack
            cv2.GaussianBlur(frame, (0, 0), blur_sigma_px, dst=out)
        data = smooth
    data = data.astype(dtype, copy=data is frames)   # (the mean is removed in place)
    # Removing the temporal mean image leaves the moving parts: the static trunk would
    # otherwise push every lag's correlation close to 1.  (The mean is summed in double
    # precision: over hundreds of frames, single precision would drift.)
    data -= data.mean(axis=0, dtype=np.float64, keepdims=True).astype(dtype)
    return data


def _frame_grams(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inner products of all pairs of frames, ``(T, T)``: plain, ``<x_t, x_t'>``, and with the
    later frame mirrored left-right, ``<x_t, mirror(x_t')>``.

    With ``s`` and ``d`` the sums and differences of each pair of mirrored columns,
    ``<x, x'> = (<s, s'> + <d, d'>) / 2`` and ``<x, mirror(x')> = (<s, s'> - <d, d'>) / 2``: two
    symmetric products (BLAS ``syrk``) of half-width frames cost a quarter of the two plain
    products ``X X^T`` and ``X mirror(X)^T``.
    """
    count, _, width = data.shape
    half = width // 2
    # Column j beside its mirror image, column W - 1 - j.
    left, right = data[:, :, :half], data[:, :, width - 1:width - 1 - half:-1]
    sums = (left + right).reshape(count, -1)
    differences = (left - right).reshape(count, -1)
    if width % 2:
        # The middle column is its own mirror image: it adds to both products alike.
        middle = math.sqrt(2.0) * data[:, :, half]
        sums = np.concatenate([sums, middle.reshape(count, -1)], axis=1)
    # The products in the frames' precision; their combinations in double precision.
    even, odd = (sums @ sums.T).astype(np.float64), (differences @ differences.T).astype(np.float64)
    return 0.5 * (even + odd), 0.5 * (even - odd)


def _lag_curve(gram: np.ndarray, energy: np.ndarray, max_lag: int) -> np.ndarray:
    """``C[lag]`` for lags ``0 .. min(max_lag, T - 2)`` from a frame Gram matrix: the sum of
    its ``lag``-th diagonal over the energies of the overlapping frames."""
    count = len(gram)
    max_lag = int(min(max_lag, count - 2))
    out = np.zeros(max(max_lag + 1, 0))
    if max_lag < 0:
        return out
    lags = np.arange(max_lag + 1)
    # Diagonal sums in one pass: in a copy padded with max_lag + 1 zero columns, the
    # strided view (t, lag) -> (t, t + lag) holds diagonal `lag` (zeros past its end).
    padded = np.zeros((count, count + max_lag + 1))
    padded[:, :count] = gram
    diagonals = np.lib.stride_tricks.as_strided(
        padded, shape=(count, max_lag + 1), strides=(padded.strides[0] + padded.strides[1], padded.strides[1]),
        writeable=False)
    cross = diagonals.sum(axis=0)
    cumulative = np.concatenate([[0.0], np.cumsum(energy)])
    norm = np.sqrt(cumulative[count - lags] * (cumulative[-1] - cumulative[lags]))
    positive = norm > 0
    out[positive] = cross[positive] / norm[positive]
    return out


def _whole_cycle_refinement(gram: np.ndarray, period_frames: float, lag: int) -> float | None:
    """Period refined with the correlation over a fixed span of whole cycles (None: too short).

    ``gram`` is :func:`_frame_grams`' plain product of the prepared frames."""
    count = len(gram)
    width = max(2, int(round(0.05 * lag)))
    available = count - (lag + width)
    cycles = int(available // period_frames)
    if cycles < 1:
        return None
    span = int(round(cycles * period_frames))
    start = (available - span) // 2
    energy = np.diag(gram)
    first_energy = energy[start:start + span].sum()
    curve = {}
    for tau in range(lag - width, lag + width + 1):
        # Frames start .. start + span - 1 against the same span tau frames later.
        cross = np.diagonal(gram, offset=tau)[start:start + span].sum()
        norm = np.sqrt(first_energy * energy[start + tau:start + tau + span].sum())
        curve[tau] = cross / norm if norm > 0 else 0.0
    best = max(range(lag - width + 1, lag + width), key=lambda tau: curve[tau])
    values = np.array([curve[best - 1], curve[best], curve[best + 1]])
    refined, _ = _parabolic_peak(values, 1)
    return best - 1 + refined


def _local_peaks(curve: np.ndarray, low: int, high: int) -> np.ndarray:
    """Lags in [low, high] that are local maxima of ``curve`` (plateaus: their first lag)."""
    peaks = []
    for lag in range(max(low, 1), min(high, len(curve) - 2) + 1):
        if curve[lag] > curve[lag - 1] and curve[lag] >= curve[lag + 1]:
            peaks.append(lag)
    return np.array(peaks, dtype=int)


def _parabolic_peak(curve: np.ndarray, lag: int) -> tuple[float, float]:
    """Sub-sample position and height of a peak from a parabola through three samples."""
    if lag <= 0 or lag >= len(curve) - 1:
        return float(lag), float(curve[lag])
    left, centre, right = curve[lag - 1], curve[lag], curve[lag + 1]
    denominator = left - 2 * centre + right
    if denominator >= 0:  # not a proper maximum
        return float(lag), float(centre)
    shift = 0.5 * (left - right) / denominator
    shift = float(np.clip(shift, -0.5, 0.5))
    return lag + shift, float(centre - 0.25 * (left - right) * shift)


def _too_short(count: int, needed: float, fps: float, source: str | None, reason: str):
    return WalkTooShortError(
        f"only {count} usable full-body frames ({count / fps:.2f} s); {reason} at least "
        f"{int(np.ceil(needed))} frames ({needed / fps:.2f} s, {MIN_CYCLES:g} gait cycles) are needed.",
        source=source,
        hint="Record a longer walk: the whole body must stay in the picture for at least two "
             "steps beyond one full cycle (lengthen the capture section or walk more slowly).")


def estimate_gait_period(frames, *, fps: float, min_period_s: float = 0.6, max_period_s: float = 2.0,
                         source: str | None = None) -> GaitPeriod:
    """Estimate the gait period (one cycle, two steps) of a walk.

    Parameters
    ----------
    frames : (T, 128, 88) bool
        GSV frames of consecutive, usable (full-body) frames.
    fps : float
        Frame rate, frames per second.
    min_period_s, max_period_s : float, optional
        Plausible range of the gait cycle, seconds (0.6–2.0 s: 60–200 steps/min).
    source : str, optional
        Name of the video, for error messages.

    Returns
    -------
    GaitPeriod

    Raises
    ------
    WalkTooShortError
        Fewer frames than 1.5 gait cycles (of the shortest plausible cycle before the
        estimate, of the estimated cycle after it), or no periodicity found.
    """
    frames = np.asarray(frames)
    count = len(frames)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    min_lag = min_period_s * fps
    max_lag = max_period_s * fps
    if count < MIN_CYCLES * min_lag:
        raise _too_short(count, MIN_CYCLES * min_lag, fps, source, "even for the quickest gait")
    # Lags up to the longest plausible period that still overlap by half a cycle or more.
    longest = int(np.ceil(min(max_lag + 2, count - 0.5 * min_lag)))
    # One smoothing and one pair of products serve both curves and the refinement.
    gram, mirrored_gram = _frame_grams(_prepare(frames, BLUR_SIGMA_PX, dtype=np.float32))
    energy = np.diag(gram).copy()
    curve = _lag_curve(gram, energy, longest)
    mirrored = _lag_curve(mirrored_gram, energy, longest)
    half_cycle = np.maximum(curve, mirrored)
    lags = np.arange(len(curve))

    step_low, step_high = int(np.floor(min_lag / 2)), int(np.ceil(max_lag / 2))
    step_peaks = _local_peaks(half_cycle, step_low, step_high)
    if len(step_peaks) == 0:
        raise WalkTooShortError(
            "no repeating walking motion found in the silhouettes (no autocorrelation peak "
            f"between {min_period_s / 2:.2f} and {max_period_s / 2:.2f} s).", source=source,
            hint="Check that one person walks straight across the whole picture.")
    best = half_cycle[step_peaks].max()
    floor = min(0.0, float(half_cycle[step_low:step_high + 1].min()))
    threshold = floor + STEP_PEAK_FRACTION * (best - floor)
    step_lag = int(step_peaks[np.argmax(half_cycle[step_peaks] >= threshold)])
    step_frames, _ = _parabolic_peak(half_cycle, step_lag)

    # The cycle is the peak near twice the step.  If that lag is not measurable (walk too
    # short), fall back to twice the refined step.
    window = max(2, int(round(0.15 * step_frames)))
    cycle_peaks = _local_peaks(curve, 2 * step_lag - window, 2 * step_lag + window)
    whole_cycles = False
    if len(cycle_peaks):
        cycle_lag = int(cycle_peaks[np.argmax(curve[cycle_peaks])])
        period_frames, peak_value = _parabolic_peak(curve, cycle_lag)
        refined = _whole_cycle_refinement(gram, period_frames, cycle_lag)
        if refined is not None and abs(refined - period_frames) < 1.5:
            period_frames, whole_cycles = refined, True
    else:
        period_frames, peak_value = 2.0 * step_frames, float(half_cycle[step_lag])
    if not (min_lag * 0.95 <= period_frames <= max_lag * 1.05):
        raise WalkTooShortError(
            f"the walking rhythm found ({period_frames / fps:.2f} s per cycle) is outside the "
            f"plausible {min_period_s:g}–{max_period_s:g} s.", source=source,
            hint="Check the frame rate of the video, and that the person walks at a steady pace.")
    if count < MIN_CYCLES * period_frames:
        raise _too_short(count, MIN_CYCLES * period_frames, fps, source,
                         f"for this gait cycle of {period_frames / fps:.2f} s")
    return GaitPeriod(frames=float(period_frames), seconds=float(period_frames / fps), lags=lags,
                      autocorrelation=curve, peak_value=float(peak_value), step_frames=float(step_frames),
                      whole_cycles=whole_cycles)


def period_from_steps(step_times, *, period_frames: float, min_steps: int = 3,
                      max_change: float = 0.05, max_residual: float = 0.05) -> float | None:
    """Gait period from the times of one event per step (e.g. each DSP's front-leg reach).

    The events are numbered by step, ``k = round((t - t_0) / (period_frames / 2))`` (gaps
    allowed), and ``t_k = t_0 + k * P / 2 + (-1)^k * a`` is fitted by least squares: ``P`` is
    the period, ``a`` half the difference between left and right steps.

    Parameters
    ----------
    step_times : (N,) float
        Event times, frames, increasing; NaN entries are skipped.
    period_frames : float
        A first estimate (e.g. :func:`estimate_gait_period`), to number the steps.
    min_steps : int, optional
        Fewest events to fit (3: then ``P`` is the time between the first and the third).
    max_change : float, optional
        The refined period is rejected (None) when it differs from ``period_frames`` by more
        than this fraction, or when two events fall on one step number.
    max_residual : float, optional
        ... or when the fit's RMS residual exceeds this fraction of ``period_frames``.

    Returns
    -------
    float or None
        Period in frames; None when there are too few events or the fit is implausible.
    """
    times = np.asarray(step_times, dtype=float)
    times = times[np.isfinite(times)]
    if len(times) < min_steps or not (np.isfinite(period_frames) and period_frames > 0):
        return None
    step = np.round((times - times[0]) / (period_frames / 2.0)).astype(int)
    if len(np.unique(step)) != len(step):
        return None
    design = np.stack([np.ones(len(step)), step / 2.0, np.where(step % 2 == 0, 1.0, -1.0)], axis=1)
    coefficients, *_ = np.linalg.lstsq(design, times, rcond=None)
    period = float(coefficients[1])
    residual = float(np.sqrt(np.mean((times - design @ coefficients) ** 2)))
    if (not np.isfinite(period) or abs(period / period_frames - 1.0) > max_change
            or residual > max_residual * period_frames):
        return None
    return period
