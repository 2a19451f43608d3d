"""Key phase frames: single support (SSP, limbs closed) and double support (DSP, limbs spread).

The method (Eq. 1–4) takes, in a band of rows of the GSV, the second moment of the silhouette
about the vertical axis through the image centre,

    S(n) = sum_{y = h_t}^{h_b} sum_x (x - x_c)^2 f(x, y, n),

which is smallest when arms or legs are closed (SSP) and largest when they are spread (DSP).
SSP and DSP each occur once per half gait cycle, alternately; :func:`key_phase_frames`
finds one of each in every half cycle of the walk.

Bands (fractions of the GSV height h_g from the top): ``LEG_BAND`` for the legs (below the
crotch), ``ARM_BAND`` for the arms (the method's a_top = 0.156 h_g ... a_bottom = 0.5 h_g).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["KeyPhaseFrames", "second_moment_about_vertical", "key_phase_frames", "head_bob",
           "refine_extremum", "smooth3", "LEG_BAND", "ARM_BAND"]

LEG_BAND = (0.55, 1.0)
ARM_BAND = (0.156, 0.5)


@dataclass(frozen=True)
class KeyPhaseFrames:
    """Key phase frames of one band, as indices into the analysed frames.

    Attributes
    ----------
    ssp : (N,) int
        Single-support-phase frames (moment minima), increasing.
    dsp : (M,) int
        Double-support-phase frames (moment maxima), increasing; SSP and DSP alternate.
    ssp_time, dsp_time : (N,), (M,) float
        The same key phases to a fraction of a frame (vertex of a parabola fitted to the
        moment over an eighth of a cycle on each side); ``ssp`` / ``dsp`` are these rounded.
    """

    ssp: np.ndarray
    dsp: np.ndarray
    ssp_time: np.ndarray | None = None
    dsp_time: np.ndarray | None = None

    def __post_init__(self):
        if self.ssp_time is None:
            object.__setattr__(self, "ssp_time", np.asarray(self.ssp, dtype=float))
        if self.dsp_time is None:
            object.__setattr__(self, "dsp_time", np.asarray(self.dsp, dtype=float))

    def ordered(self) -> list[tuple[str, int]]:
        """All key frames in time order.

        Returns
        -------
        list of (str, int)
            ``("ssp" | "dsp", frame)`` pairs, frames as indices into the analysed run.
        """
        events = [("ssp", int(n)) for n in self.ssp] + [("dsp", int(n)) for n in self.dsp]
        return sorted(events, key=lambda event: event[1])


def band_rows(height_px: int, band_top: float, band_bottom: float) -> slice:
    """Rows whose centres lie in ``[band_top, band_bottom)`` of the height.

    Parameters
    ----------
    height_px : int
        Image (GSV) height, pixels.
    band_top, band_bottom : float
        The band as fractions of the height from the top, ``0 <= top < bottom <= 1``.

    Returns
    -------
    slice
        At least one row.
    """
    if not 0.0 <= band_top < band_bottom <= 1.0:
        raise ValueError(f"band must satisfy 0 <= top < bottom <= 1, got {band_top}, {band_bottom}")
    start = int(np.ceil(band_top * height_px - 0.5))
    stop = int(np.ceil(band_bottom * height_px - 0.5))
    return slice(max(start, 0), min(max(stop, start + 1), height_px))


def second_moment_about_vertical(frames, *, band_top: float, band_bottom: float) -> np.ndarray:
    """Second moment of each silhouette about the vertical axis through the image centre (Eq. 2).

    Parameters
    ----------
    frames : (T, H, W) bool
        GSV frames.
    band_top, band_bottom : float
        The band of rows to use, as fractions of the height H from the top (0 = top row).

    Returns
    -------
    (T,) float
        ``sum over band rows and all columns of (x - x_c)^2 f``, GSV pixels^3; ``x`` is the
        pixel centre ``i + 0.5`` and ``x_c = W / 2``.
    """
    frames = np.asarray(frames, dtype=bool)
    _, height, width = frames.shape
    rows = band_rows(height, band_top, band_bottom)
    weight = (np.arange(width) + 0.5 - width / 2.0) ** 2
    column_counts = frames[:, rows, :].sum(axis=1)           # (T, W)
    return (column_counts * weight).sum(axis=1).astype(float)


def key_phase_frames(moment, *, period_frames: float, smooth: bool = True) -> KeyPhaseFrames:
    """SSP and DSP frames from a second-moment curve, half cycle by half cycle (Eq. 3–4).

    The method takes, alternately, the maximum of the moment within the half cycle after the
    last SSP (a DSP) and the minimum within the half cycle after the last DSP (an SSP).  On
    real silhouettes that chain drifts where the curve is flat (the far arm hidden behind the
    body leaves every other arm half cycle almost without a peak): an extremum found at the
    edge of a flat window shifts every later window.  So the half cycles are aligned once for
    the whole walk instead: a sinusoid at the step frequency ``2 / period_frames`` (plus a
    linear trend) is fitted to the curve by least squares; its maxima and minima are the
    expected DSPs and SSPs, a quarter cycle apart.  Each key frame is then the maximum (DSP)
    or minimum (SSP) of the curve within an eighth of a cycle of its expected time, so each
    still lies in its own half cycle, as in Eq. 3–4.

    Parameters
    ----------
    moment : (T,) float
        Second moment per frame (:func:`second_moment_about_vertical`), or any curve that is
        smallest at single and largest at double support.
    period_frames : float
        Gait period in frames.
    smooth : bool, optional
        Smooth the curve with a 3-frame binomial kernel before searching (silhouette noise
        makes spurious one-frame extrema).

    Returns
    -------
    KeyPhaseFrames
        Alternating SSP / DSP frames covering the whole curve, each refined to the vertex of
        a least-squares parabola through the raw curve within an eighth of a cycle (the
        minimum of the arm moment is flat, so its single lowest frame is noisy).  A key
        frame whose search window is cut by the start or end of the walk is kept only if it
        is an extremum of the curve inside the walk, away from the cut.
    """
    moment = np.asarray(moment, dtype=float)
    count = len(moment)
    empty = KeyPhaseFrames(np.zeros(0, int), np.zeros(0, int))
    if count < 4 or not np.isfinite(period_frames) or period_frames <= 4 or not np.all(np.isfinite(moment)):
        return empty
    curve = smooth3(moment) if smooth else moment.copy()
    eighth = max(1, int(round(period_frames / 8.0)))

    # Phase of the step-frequency component: curve ~ a + b t + c cos(w t) + d sin(w t).
    t = np.arange(count, dtype=float)
    omega = 4.0 * np.pi / period_frames
    design = np.stack([np.ones(count), t / count, np.cos(omega * t), np.sin(omega * t)], axis=1)
    coefficients, *_ = np.linalg.lstsq(design, curve, rcond=None)
    if np.hypot(coefficients[2], coefficients[3]) == 0:
        return empty
    first_max = (np.arctan2(coefficients[3], coefficients[2]) / omega) % (period_frames / 2)
    half = period_frames / 2.0
    expected = []
    k = -1
    while True:
        dsp_at = first_max + (k * half)
        for kind, at in (("dsp", dsp_at), ("ssp", dsp_at + half / 2)):
            if -eighth <= at <= count - 1 + eighth:
                expected.append((at, kind))
        if dsp_at > count + half:
            break
        k += 1
    expected.sort()

    events = []
    for at, kind in expected:
        low = int(np.floor(at - eighth))
        high = int(np.ceil(at + eighth))
        lo, hi = max(low, 0), min(high, count - 1)
        if hi - lo < 1:
            continue
        window = curve[lo:hi + 1]
        n = lo + int(np.argmax(window) if kind == "dsp" else np.argmin(window))
        if (low < 0 or high > count - 1) and not _interior_extremum(curve, n, eighth, kind):
            continue  # window cut by the walk's start or end: no reliable key frame there
        events.append((kind, n))
    # Overlapping search windows (short periods, non-sinusoidal curves) can pick one frame
    # twice or two key frames of a kind in a row: keep them strictly alternating.
    cleaned = []
    for kind, n in sorted(events, key=lambda event: event[1]):
        if cleaned and n == cleaned[-1][1]:
            continue
        if cleaned and kind == cleaned[-1][0]:  # two of a kind: keep the more extreme one
            previous = cleaned[-1][1]
            if (curve[n] > curve[previous]) if kind == "dsp" else (curve[n] < curve[previous]):
                cleaned[-1] = (kind, n)
            continue
        cleaned.append((kind, n))
    times = {"ssp": [], "dsp": []}
    before = -np.inf
    for i, (kind, n) in enumerate(cleaned):
        refined = refine_extremum(moment, n, eighth, kind)
        after = cleaned[i + 1][1] if i + 1 < len(cleaned) else np.inf
        if not before < round(refined) < after:  # the refined vertex stays between its neighbours
            refined = float(n)
        before = round(refined)
        times[kind].append(refined)
    ssp_time = np.array(times["ssp"], dtype=float)
    dsp_time = np.array(times["dsp"], dtype=float)
    return KeyPhaseFrames(ssp=np.round(ssp_time).astype(int), dsp=np.round(dsp_time).astype(int),
                          ssp_time=ssp_time, dsp_time=dsp_time)


def _interior_extremum(curve: np.ndarray, n: int, half_width: int, kind: str) -> bool:
    """``curve[n]`` is the extremum of ``curve[n - half_width : n + half_width + 1]``, all inside."""
    low, high = n - half_width, n + half_width
    if low < 0 or high >= len(curve):
        return False
    window = curve[low:high + 1]
    return curve[n] == (window.min() if kind == "ssp" else window.max())


def smooth3(curve) -> np.ndarray:
    """``curve`` smoothed with the binomial kernel (1, 2, 1) / 4, ends repeated.

    Parameters
    ----------
    curve : array_like, shape (T,)

    Returns
    -------
    numpy.ndarray, shape (T,), float
    """
    curve = np.asarray(curve, dtype=float)
    if len(curve) == 0:
        return curve.copy()
    padded = np.concatenate([curve[:1], curve, curve[-1:]])
    return 0.25 * padded[:-2] + 0.5 * padded[1:-1] + 0.25 * padded[2:]


def refine_extremum(curve, n: int, half_width: int, kind: str) -> float:
    """Sub-frame position of the extremum at frame ``n``: vertex of a least-squares parabola.

    Parameters
    ----------
    curve : (T,) float
    n : int
        Frame of the extremum (e.g. the argmax within a window).
    half_width : int
        The parabola is fitted to ``curve[n - half_width : n + half_width + 1]`` (clipped
        to the curve).
    kind : {"dsp", "ssp"}
        A maximum ("dsp") or a minimum ("ssp").

    Returns
    -------
    float
        The vertex, frames; ``n`` itself when the fit does not open the right way or its
        vertex leaves the window.
    """
    curve = np.asarray(curve, dtype=float)
    low, high = max(0, n - half_width), min(len(curve) - 1, n + half_width)
    if high - low < 2:
        return float(n)
    x = np.arange(low, high + 1, dtype=float) - n
    y = curve[low:high + 1]
    scale = np.abs(y).max() or 1.0
    a, b, _ = np.polyfit(x, y / scale, 2)
    if (kind == "ssp" and a <= 0) or (kind == "dsp" and a >= 0):
        return float(n)
    vertex = -b / (2 * a)
    if not (x[0] <= vertex <= x[-1]):
        return float(n)
    return float(n + vertex)



def head_bob(top_px, height_px, *, degree: int = 2) -> np.ndarray:
    """Rise and fall of the top of the head relative to the walker's approach (front view).

    The head is highest at single support (legs straight under the body, arms hanging) and
    lowest at double support.  In a front view the silhouette also grows or shrinks as the
    walker approaches or leaves, so the raw image row of the head moves steadily; and the
    silhouette's *height* is no use here, because the forward foot reaches toward the camera
    and so lower in the image at double support.  The top row is therefore regressed on
    ``[1, s(t)]``, where ``s(t)`` is a smooth fit (``exp`` of a degree-``degree`` polynomial of
    ``log(height_px)``) proportional to the image scale ``f / l(t)``; the residual divided by
    ``s(t)`` is the bob, as a fraction of the body height.

    Parameters
    ----------
    top_px : (T,) float
        Top of the silhouette per frame, image rows (y down).
    height_px : (T,) float
        Silhouette height per frame, pixels (finite, positive).
    degree : int, optional

    Returns
    -------
    (T,) float
        Head height above its trend, in body heights (about +-0.01 for a walk); maxima are
        SSPs: pass ``-result`` to :func:`key_phase_frames`.
    """
    top = np.asarray(top_px, dtype=float)
    height = np.asarray(height_px, dtype=float)
    count = len(top)
    if count < degree + 3:
        return np.zeros(count)
    t = np.linspace(-1.0, 1.0, count)
    scale = np.exp(np.polyval(np.polyfit(t, np.log(height), degree), t))
    design = np.stack([np.ones(count), scale], axis=1)
    coefficients, *_ = np.linalg.lstsq(design, top, rcond=None)
    residual = top - design @ coefficients
    return -residual / scale
