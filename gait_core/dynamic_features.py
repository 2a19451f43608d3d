"""Dynamic features: speed and direction, leg-phase asymmetry (Eq. 9–12), arm swing (Eq. 13–15)
and stoop (section 2.5.3).

Front/back quantities are computed on a *canonical* GSV in which the walker always walks to
the left of the image (the orientation of the method's figures): a walk to the right is
mirrored first (:func:`canonical_frames`).  So in every canonical frame the front of the body
is at small ``x`` and the back at large ``x``.

Side assignment (which physical side is near the camera): when a person walks to the left of
the side image their left side faces the camera, when walking to the right their right side.
The near foot reaches lower in a pinhole image: Eq. 9–12 detect it from the feet's moments, and
:func:`near_leg` prefers the stance soles' image rows when they are known and differ; the arm
swinging forward is the one opposite to the leg in front (section 2.5.2).

Leg-phase asymmetry (section 2.5.1) is the difference of the two legs' DSP-to-DSP swing
durations, the leg in front at each DSP from Eq. 9–12.  Each swing is timed on the leg that
ends it (:func:`front_reach_times`), not at the maxima of the whole legs' moment, because in a
pinhole side view the latter alternate with the near/far leg (``docs/method_notes.md``).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .camera import ViewCamera
from .keyframes import ARM_BAND, KeyPhaseFrames, band_rows, refine_extremum, smooth3
from .volume import SilhouetteVolume

__all__ = [
    "FOOT_LINE", "ARM_BAND", "CURVATURE_K", "REACH_BAND", "ARM_LINE_WINDOW_PERIODS",
    "Velocity", "walking_velocity", "front_direction",
    "canonical_frames", "foot_moments", "NearLeg", "near_leg", "front_leg_moment", "front_reach_times",
    "Asymmetry", "leg_phase_asymmetry",
    "ArmSwing", "HalfCycleSwing", "arm_swing", "arm_passing_frames", "view_weights", "view_tangents",
    "front_back_lines",
    "Stoop", "stoop", "k_curvature",
    "TrunkLean", "trunk_lean", "TRUNK_HIP_ROWS", "TRUNK_HEAD_ROWS",
]

FOOT_LINE = 0.914          # y_L as a fraction of h_g (ARM_BAND: a_top, a_bottom, from keyframes)
CURVATURE_K = 8            # k of the back line's k-curvature, GSV rows
# Knee down (the knee is 0.285 H above the floor, Drillis & Contini): the shanks and feet,
# below the hands of the swinging arms (the wrist hangs at 0.485 H).
REACH_BAND = (0.7, 1.0)
EDGE_WINDOW_PX = 4         # columns straddling an edge whose coverage places it (even)
# The arm sweep's trunk lines: innermost edges over this fraction of a period on each side of
# the frame where the arms pass the trunk.  With one frame each side the lines' lower rows,
# where the hands pass the hips, moved by up to 2 px between two renders of the same walk
# (the sampled phase differs), and an arm's area by 10 %.
ARM_LINE_WINDOW_PERIODS = 0.1
# Parallax of the arms against the trunk's outline off the optical axis, GSV px of area per
# reaching row per unit tan(phi) toward the walk's exit side, by (near/far arm, direction):
# the near arm shows farther ahead, the far arm farther behind.  Half the slopes fitted on the
# closed-loop benchmark's 9 characters rendered at 3 start phases (within-walk fit: 10.1,
# -2.9, -10.4, +7.3): the full correction cut the walk-to-walk spread more but lowered the
# rank correlation with the bones' swing (0.91 -> 0.86); half of it keeps it.
ARM_PARALLAX_PX = {("near", "front"): 5.0, ("far", "front"): -1.5, ("near", "back"): -5.2, ("far", "back"): 3.6}


# ---------------------------------------------------------------------- speed and direction
@dataclass(frozen=True)
class Velocity:
    """Horizontal walking velocity in the side view.

    Attributes
    ----------
    speed_m_per_s : float or None
        Walking speed (magnitude); None if the walker hardly moves.
    px_per_frame : float
        Signed slope of the silhouette centroid, image pixels per frame (+ = to the right).
    direction : {"left", "right"} or None
        Direction of travel in the side image.
    frames : (N,) int
        Indices of the frames used.
    """

    speed_m_per_s: float | None
    px_per_frame: float
    direction: str | None
    frames: np.ndarray


def walking_velocity(volume: SilhouetteVolume, *, camera: ViewCamera, fps: float | None = None,
                     min_speed_m_per_s: float = 0.05) -> Velocity:
    """Walking speed and direction from the centroid's horizontal motion (side view).

    A Theil–Sen line (median of pairwise slopes: robust to a few bad silhouettes) is fitted
    to the centroid x (pixels) against the frame number over the usable frames; the slope
    converts to metres per second by ``l / f`` and the frame rate.

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view.
    camera : ViewCamera
        Side camera (``distance_m``, ``focal_px``).
    fps : float, optional
        Frame rate; default ``volume.fps``.
    min_speed_m_per_s : float, optional
        Below this the walker is considered standing: speed and direction are None.

    Returns
    -------
    Velocity
    """
    frames = np.flatnonzero(volume.usable & np.isfinite(volume.centroid_x_px))
    if len(frames) < 2:
        return Velocity(None, 0.0, None, frames)
    x = volume.centroid_x_px[frames]
    t = volume.frame_index[frames].astype(float)
    slope = float(stats.theilslopes(x, t)[0])
    speed = abs(slope) * camera.metres_per_px * float(fps or volume.fps)
    if not np.isfinite(speed) or speed < min_speed_m_per_s:
        return Velocity(None, slope if np.isfinite(slope) else 0.0, None, frames)
    return Velocity(speed, slope, "left" if slope < 0 else "right", frames)


def front_direction(volume: SilhouetteVolume, *, min_change_per_s: float = 0.02) -> str | None:
    """Whether the walker approaches ("toward") or leaves ("away") the front camera.

    The silhouette grows when approaching: the Theil–Sen slope of log(height in pixels)
    against time.

    Parameters
    ----------
    volume : SilhouetteVolume
        The front view's volume.
    min_change_per_s : float, optional
        Relative change of the height per second below which the direction is undecided.

    Returns
    -------
    {"toward", "away"} or None
    """
    frames = np.flatnonzero(volume.usable & np.isfinite(volume.height_px) & (volume.height_px > 0))
    if len(frames) < 2:
        return None
    slope = float(stats.theilslopes(np.log(volume.height_px[frames]),
                                    volume.frame_index[frames].astype(float))[0]) * volume.fps
    if not np.isfinite(slope) or abs(slope) < min_change_per_s:
        return None
    return "toward" if slope > 0 else "away"


def canonical_frames(frames, *, direction: str) -> np.ndarray:
    """GSV frames mirrored, if needed, so that the walker walks to the left of the image.

    Parameters
    ----------
    frames : (T, H, W) bool
    direction : {"left", "right"}
        Direction of travel in the side image.

    Returns
    -------
    (T, H, W) bool
    """
    frames = np.asarray(frames, dtype=bool)
    if direction == "left":
        return frames
    if direction == "right":
        return frames[:, :, ::-1]
    raise ValueError(f"direction must be 'left' or 'right', got {direction!r}")


# ---------------------------------------------------------------------- near leg, asymmetry
def foot_moments(frames, *, foot_line: float = FOOT_LINE) -> tuple[np.ndarray, np.ndarray]:
    """Second moments of the feet about the horizontal foot line, front and back halves (Eq. 9–10).

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left: the front is ``x < W / 2``).
    foot_line : float, optional
        ``y_L`` as a fraction of the height.

    Returns
    -------
    s_front, s_back : (T,) float
        ``sum over rows y >= y_L and x < x_c (front) or x >= x_c (back) of (y - y_L)^2 f``,
        with ``y`` the row centre and ``y_L = foot_line * H``.
    """
    frames = np.asarray(frames, dtype=bool)
    _, height, width = frames.shape
    y_line = foot_line * height
    rows = np.arange(height) + 0.5
    weight = np.where(rows >= y_line, (rows - y_line) ** 2, 0.0)
    per_row_front = frames[:, :, : width // 2].sum(axis=2)
    per_row_back = frames[:, :, width // 2:].sum(axis=2)
    return (per_row_front * weight).sum(axis=1).astype(float), (per_row_back * weight).sum(axis=1).astype(float)


@dataclass(frozen=True)
class NearLeg:
    """Which leg is in front in each interval between leg SSPs, and which one is near.

    Attributes
    ----------
    boundaries : (N + 2,) int
        Interval limits ``[0, ssp_0, ..., ssp_{N-1}, T]``: interval ``j`` is
        ``[boundaries[j], boundaries[j + 1])``.
    l_even, l_odd : float
        Eq. 11 / 12: total foot moment of the leg that is in front in the even-numbered
        intervals, and of the leg in front in the odd-numbered ones.
    even_leg_is_near : bool or None
        The leg in front in even intervals is the near leg (None: undecided, equal totals).
    near_side : {"left", "right"}
        The walker's side facing the camera (from the walking direction).
    front_side : list of {"left", "right", None}
        Physical side of the leg in front, per interval.
    confidence : float
        ``|l_even - l_odd| / (l_even + l_odd)``.
    cue : {"soles", "foot moments"}
        What decided the near leg: the stance soles' image rows, or Eq. 9–12.
    sole_gap_px : float or None
        Mean sole row of the DSPs in even intervals minus that of the odd ones (image px,
        positive: the even intervals' front leg stands lower, i.e. nearer); None if unknown.
    """

    boundaries: np.ndarray
    l_even: float
    l_odd: float
    even_leg_is_near: bool | None
    near_side: str
    front_side: list
    confidence: float
    cue: str = "foot moments"
    sole_gap_px: float | None = None

    def front_leg_at(self, frame: float) -> str | None:
        """Side of the leg in front at a frame.

        Parameters
        ----------
        frame : float
            Frame index into the analysed run (fractions allowed).

        Returns
        -------
        {"left", "right"} or None
            None if undecided.
        """
        j = int(np.searchsorted(self.boundaries, frame, side="right")) - 1
        j = int(np.clip(j, 0, len(self.front_side) - 1))
        return self.front_side[j]


def near_leg(frames, *, leg_ssp, direction: str, foot_line: float = FOOT_LINE, dsp_frames=None,
             front_sole_px=None, min_sole_gap_px: float = 1.0) -> NearLeg:
    """Decide the near leg from the feet's lowness in alternating intervals (Eq. 9–12).

    Eq. 9–12 weigh the silhouette below the foot line in the front and back halves.  A foot
    lifted at toe-off also changes those moments, and a walk whose one foot drags (xia_old
    in the studio benchmark: 0 of 5 DSPs right, confidence 0.11) can outweigh the few GSV rows
    perspective gives.  So when the stance soles are known (``front_sole_px``, from
    :func:`gait_core.static_features.front_sole_rows`) they decide: the near foot stands
    lower in the image, by about ``f * camera_height * (1/Z_near - 1/Z_far)`` (9 px at
    3.5 m, 560 px).  Eq. 9–12 decide when the two groups of soles differ by less than
    ``min_sole_gap_px`` (a camera at floor height) or are missing.

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left).
    leg_ssp : (N,) int
        Leg SSP frames, increasing.
    direction : {"left", "right"}
        Direction of travel in the original side image (gives the near side).
    foot_line : float, optional
    dsp_frames : (M,) int, optional
        Leg DSP frames, with ``front_sole_px``.
    front_sole_px : (M,) float, optional
        Image row (y down) of the sole of the leg in front just after each DSP.
    min_sole_gap_px : float, optional

    Returns
    -------
    NearLeg
    """
    frames = np.asarray(frames, dtype=bool)
    count = len(frames)
    s_front, s_back = foot_moments(frames, foot_line=foot_line)
    ssp = np.asarray(leg_ssp, dtype=int)
    ssp = ssp[(ssp > 0) & (ssp < count)]
    boundaries = np.concatenate([[0], ssp, [count]]).astype(int)
    l_even = l_odd = 0.0
    for j in range(len(boundaries) - 1):
        span = slice(boundaries[j], boundaries[j + 1])
        if j % 2 == 0:
            l_even += s_front[span].sum()
            l_odd += s_back[span].sum()
        else:
            l_even += s_back[span].sum()
            l_odd += s_front[span].sum()
    near_side = "left" if direction == "left" else "right"
    far_side = "right" if near_side == "left" else "left"
    even_near = None if l_even == l_odd else bool(l_even > l_odd)
    cue, gap = "foot moments", None
    if dsp_frames is not None and front_sole_px is not None:
        dsp = np.asarray(dsp_frames, dtype=float)
        soles = np.asarray(front_sole_px, dtype=float)
        if dsp.shape != soles.shape:
            raise ValueError(f"dsp_frames and front_sole_px must have the same length, got {dsp.shape} "
                             f"and {soles.shape}")
        parity = (np.searchsorted(boundaries, dsp, side="right") - 1) % 2
        known = np.isfinite(soles)
        even_rows, odd_rows = soles[known & (parity == 0)], soles[known & (parity == 1)]
        if len(even_rows) and len(odd_rows):
            gap = float(even_rows.mean() - odd_rows.mean())
            if abs(gap) >= min_sole_gap_px:
                even_near, cue = bool(gap > 0), "soles"
    if even_near is None:
        sides = [None] * (len(boundaries) - 1)
    else:
        even_side = near_side if even_near else far_side
        odd_side = far_side if even_near else near_side
        sides = [even_side if j % 2 == 0 else odd_side for j in range(len(boundaries) - 1)]
    total = l_even + l_odd
    return NearLeg(boundaries=boundaries, l_even=float(l_even), l_odd=float(l_odd),
                   even_leg_is_near=even_near, near_side=near_side, front_side=sides,
                   confidence=float(abs(l_even - l_odd) / total) if total > 0 else 0.0,
                   cue=cue, sole_gap_px=gap)


def front_leg_moment(frames, *, band_top: float = REACH_BAND[0],
                     band_bottom: float = REACH_BAND[1]) -> np.ndarray:
    """Second moment about the vertical centre line of the front half only (Eq. 2, ``x < x_c``).

    At double support the front half of a canonical frame holds the leg in front and
    nothing of the leg behind, so this curve peaks when the leg in front reaches farthest
    forward, whatever the other leg does.

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left: the front is ``x < W / 2``).
    band_top, band_bottom : float, optional
        Rows to use, fractions of H from the top (default :data:`REACH_BAND`, knee down).

    Returns
    -------
    (T,) float
        ``sum over band rows and x < x_c of (x - x_c)^2 f``, GSV pixels^3 (``x`` pixel centres,
        ``x_c = W / 2``).
    """
    frames = np.asarray(frames, dtype=bool)
    _, height, width = frames.shape
    rows = band_rows(height, band_top, band_bottom)
    half = width // 2
    weight = (np.arange(half) + 0.5 - width / 2.0) ** 2
    return (frames[:, rows, :half].sum(axis=1) * weight).sum(axis=1).astype(float)


def front_reach_times(front_moment, *, dsp_time, period_frames: float, ssp_time=None) -> np.ndarray:
    """When the leg in front reaches farthest forward, at each leg DSP (sub-frame).

    Why not the DSPs themselves: the legs' moment (Eq. 2) is largest while the leg in front
    has just landed and the leg behind is still pushing off, a plateau of about a tenth of
    a cycle from the front leg's heel strike to the back leg's toe-off, and the frame where
    it peaks depends on how much each leg weighs in it.  Through a pinhole the near leg is
    larger than the far one (and the GSV's height normalization steps when the near foot
    lands or lifts, the near foot being the lowest point), so the peak comes early when the
    near leg is in front (it lands) and late when it is behind (it pushes off): on the
    studio's renders (3.5 m, 560 px) the DSP-to-DSP intervals of a symmetric walker
    alternate by about 2 frames, a leg-phase "asymmetry" of -2 frames; orthographic renders
    of the same walk show none.  The front half's moment (:func:`front_leg_moment`) sees the
    leg in front only, so its peak (the end of that leg's swing, about 0.75 frame before the
    heel strike at 30 fps for either leg on the studio's renders) does not depend on which
    leg is near.

    Parameters
    ----------
    front_moment : (T,) float
        :func:`front_leg_moment` of the walk.
    dsp_time : (M,) float
        Leg DSP times (``KeyPhaseFrames.dsp_time``).
    period_frames : float
        Gait period, frames.
    ssp_time : (N,) float, optional
        Leg SSP times (``KeyPhaseFrames.ssp_time``).  Each reach is searched between the SSPs
        before and after its DSP (the legs crossing: the front half's moment is least there),
        within a quarter cycle of the DSP where there is none; without SSPs, within an
        eighth of a cycle of the DSP.  The reach comes before the moment's maximum, by up to
        a sixth of a cycle for a slow walk with a long double support.

    Returns
    -------
    (M,) float
        Reach time per DSP, refined to the vertex of a parabola through the curve within a
        sixteenth of a cycle of its highest frame; NaN where the curve has no maximum inside
        the search window (cut by the walk's start or end, or no peak).
    """
    curve = np.asarray(front_moment, dtype=float)
    dsp_time = np.asarray(dsp_time, dtype=float)
    ssp = np.sort(np.asarray([] if ssp_time is None else ssp_time, dtype=float))
    ssp = ssp[np.isfinite(ssp)]
    out = np.full(len(dsp_time), np.nan)
    count = len(curve)
    if count < 4 or not np.isfinite(period_frames) or period_frames <= 4 or not np.all(np.isfinite(curve)):
        return out
    smoothed = smooth3(curve)       # argmax on the smoothed curve: one-frame silhouette noise
    eighth, quarter = period_frames / 8.0, period_frames / 4.0
    fit = max(1, int(round(period_frames / 16.0)))
    for i, at in enumerate(dsp_time):
        if not np.isfinite(at):
            continue
        if ssp_time is None:
            start, stop = at - eighth, at + eighth
        else:
            before, after = ssp[(ssp < at) & (ssp > at - 2 * quarter)], ssp[(ssp > at) & (ssp < at + 2 * quarter)]
            start = before[-1] if len(before) else at - quarter
            stop = after[0] if len(after) else at + quarter
        low, high = int(np.floor(start)), int(np.ceil(stop))
        lo, hi = max(low, 0), min(high, count - 1)
        if hi - lo < 2:
            continue
        n = lo + int(np.argmax(smoothed[lo:hi + 1]))
        if n in (lo, hi):
            continue                 # rising into the window's edge: the peak is outside it
        out[i] = refine_extremum(curve, n, fit, "dsp")
    return out


@dataclass(frozen=True)
class Asymmetry:
    """Leg-phase asymmetry: left minus right DSP-to-DSP swing duration.

    Attributes
    ----------
    frames : float or None
        ``mean(left swings) - mean(right swings)``, frames.
    left_swings, right_swings : (N,) float
        Individual swing durations, frames (from sub-frame DSP times).
    times : (M,) float
        The DSP times the swings were timed on (NaN where a DSP could not be timed).
    """

    frames: float | None
    left_swings: np.ndarray
    right_swings: np.ndarray
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))


def leg_phase_asymmetry(leg_keys: KeyPhaseFrames, legs: NearLeg, *, dsp_time=None) -> Asymmetry:
    """Left minus right leg swing duration (section 2.5.1).

    The swing of a leg is the time from the DSP where it is behind to the DSP where it is in
    front; the leg in front at a DSP is the one labelled for the interval holding it.

    Parameters
    ----------
    leg_keys : KeyPhaseFrames
        Leg key frames (sub-frame ``dsp_time`` used unless ``dsp_time`` is given).
    legs : NearLeg
        Interval labels from :func:`near_leg`.
    dsp_time : (M,) float, optional
        Times to use for the DSPs instead, e.g. :func:`front_reach_times` (unbiased by the
        near/far perspective); NaN entries are skipped with the two swings they bound.

    Returns
    -------
    Asymmetry
    """
    dsp = np.asarray(leg_keys.dsp_time if dsp_time is None else dsp_time, dtype=float)
    swings = {"left": [], "right": []}
    for k in range(1, len(dsp)):
        if not (np.isfinite(dsp[k]) and np.isfinite(dsp[k - 1])):
            continue
        now, before = legs.front_leg_at(dsp[k]), legs.front_leg_at(dsp[k - 1])
        if now is None or now == before:  # undecided, or key frames out of step
            continue
        swings[now].append(dsp[k] - dsp[k - 1])
    left, right = np.array(swings["left"]), np.array(swings["right"])
    if len(left) == 0 or len(right) == 0:
        return Asymmetry(None, left, right, dsp)
    return Asymmetry(float(left.mean() - right.mean()), left, right, dsp)


# ---------------------------------------------------------------------- arm swing
def front_back_lines(frame, *, band_top: float = ARM_BAND[0], band_bottom: float = ARM_BAND[1]):
    """Front and back lines of a canonical silhouette over a band of rows.

    Parameters
    ----------
    frame : (H, W) bool
        Canonical GSV frame (walking left).
    band_top, band_bottom : float, optional
        Rows to use, fractions of H from the top (default a_top ... a_bottom).

    Returns
    -------
    rows : (R,) int
        The band's rows that hold silhouette pixels.
    front, back : (R,) float
        ``l_f(y)``: left edge of the leftmost silhouette pixel (edge coordinates);
        ``l_b(y)``: right edge of the rightmost one.
    """
    frame = np.asarray(frame, dtype=bool)
    band = band_rows(frame.shape[0], band_top, band_bottom)
    rows, front, back = [], [], []
    for y in range(band.start, band.stop):
        cols = np.flatnonzero(frame[y])
        if len(cols):
            rows.append(y)
            front.append(float(cols[0]))
            back.append(float(cols[-1] + 1))
    return np.array(rows, dtype=int), np.array(front), np.array(back)


@dataclass(frozen=True)
class HalfCycleSwing:
    """Arm areas swept in one half cycle (SSP to the next DSP), GSV pixels.

    ``ssp`` is the reference frame whose trunk lines the sweep is measured from (midway
    between two arm DSPs, see :func:`arm_swing`), ``dsp`` the arm DSP ending the half cycle.
    The masks are for display: the pixels beyond the lines, on whole-pixel registration; the
    areas are the sub-pixel values.
    """

    ssp: int
    dsp: int
    front_area: float
    back_area: float
    forward_arm: str | None      # "left" / "right": the arm swinging forward
    front_mask: np.ndarray       # (H, W) bool, swept pixels beyond the front line
    back_mask: np.ndarray        # (H, W) bool, swept pixels beyond the back line
    weight: float = 1.0          # its weight in the arms' values (see arm_swing's view_weight)


@dataclass(frozen=True)
class ArmSwing:
    """Arm swing per arm and direction (Eq. 13–15), GSV pixels, over the half cycles.

    Attributes
    ----------
    front_left, front_right, back_left, back_right : float or None
        Area swept beyond the front (back) line by the left (right) arm: the weighted mean
        over the half cycles in which that arm swings that way (see :func:`arm_swing`).
    half_cycles : list of HalfCycleSwing
    """

    front_left: float | None
    front_right: float | None
    back_left: float | None
    back_right: float | None
    half_cycles: list = field(default_factory=list)

    def representative(self) -> HalfCycleSwing | None:
        """The half cycle whose total swept area is the median one (for the sheet).

        Returns
        -------
        HalfCycleSwing or None
            None without half cycles.
        """
        if not self.half_cycles:
            return None
        totals = np.array([h.front_area + h.back_area for h in self.half_cycles])
        return self.half_cycles[int(np.argsort(totals)[(len(totals) - 1) // 2])]


def _head_columns(frames: np.ndarray, head_bottom: float) -> np.ndarray:
    """Mean column (pixel centres) of each frame's silhouette above ``head_bottom`` (fraction of H).

    Returns ``(T,)`` float; frames with nothing there get the median of the others.
    """
    rows = band_rows(frames.shape[1], 0.0, head_bottom)
    per_column = frames[:, rows].sum(axis=1, dtype=np.int64)          # (T, W)
    counts = per_column.sum(axis=1)
    centres = np.arange(frames.shape[2]) + 0.5
    known = counts > 0
    head = np.zeros(len(frames))
    head[known] = (per_column[known] @ centres) / counts[known]
    if known.any():
        head[~known] = np.median(head[known])
    return head


def _band_edges(frames: np.ndarray, band: slice, coverage: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Front (leftmost) and back (rightmost) silhouette edges per frame and band row.

    Returns two ``(T, R)`` float arrays in edge coordinates, NaN where a row is empty.  With
    ``coverage`` ((T, H, W) uint8, the GSV pixels' coverage, see
    :class:`~gait_core.volume.SilhouetteVolume`) each edge is placed to a fraction of a pixel:
    over the ``EDGE_WINDOW_PX`` columns straddling it, a step edge at ``e`` leaves exactly
    ``b - e`` covered on ``[a, b)`` (whatever the resampling blur), so ``e = b - Σ coverage``.
    A whole-pixel edge moves by up to a pixel between two walks that differ only in where
    the pixel grid falls, and the arm swing sums such edges over some forty rows.
    """
    sub = frames[:, band]
    filled = sub.any(axis=2)
    width = sub.shape[2]
    first = np.argmax(sub, axis=2)
    last = width - 1 - np.argmax(sub[:, :, ::-1], axis=2)
    if coverage is None:
        front = np.where(filled, first, np.nan)
        back = np.where(filled, last + 1, np.nan)
        return front.astype(float), back.astype(float)
    values = coverage[:, band].astype(np.float32) / 255.0
    half = EDGE_WINDOW_PX // 2

    def window_sum(start):
        total = np.zeros(first.shape, np.float32)
        for offset in range(EDGE_WINDOW_PX):
            column = start + offset
            inside = (column >= 0) & (column < width)
            picked = np.take_along_axis(values, np.clip(column, 0, width - 1)[..., None], axis=2)[..., 0]
            total += np.where(inside, picked, 0.0)
        return total

    # Left edge: the silhouette covers [e, b) of the window [first - half, first + half).
    front = (first + half) - window_sum(first - half)
    # Right edge: it covers [a, e) of the window [last + 1 - half, last + 1 + half).
    back = (last + 1 - half) + window_sum(last + 1 - half)
    # A thin structure next to the edge would pull it too far: stay within a pixel.
    front = np.clip(front, first - 1.0, first + 1.0)
    back = np.clip(back, last, last + 2.0)
    return (np.where(filled, front, np.nan).astype(float), np.where(filled, back, np.nan).astype(float))


def view_weights(centroid_x_px, *, image_width_px: int, focal_px: float) -> np.ndarray:
    """Weight of each side-view frame for the arm swing: 1 on the optical axis, 0 at the image's side.

    ``sqrt(cos(π/2 · sin φ / sin φ_edge))``, where ``φ`` is the angle between the optical axis and the
    ray to the silhouette's centroid and ``φ_edge`` that of the image's left and right side
    (principal point at the image centre).  Off the axis the arms, which hang beside the
    trunk, shift along the walk relative to its outline, the near arm one way and the far arm
    the other: on the 23 studio renders a half cycle's swept area changed by up to 2× between
    the entry and the exit side of the picture, and a symmetric walker read its arms 12 %
    apart (RMS over 14 renders; 7 % with the cosine as weight).  :func:`arm_swing`'s parallax
    correction (``view_tangent``) takes out part of the shift; with it, these gentler
    weights (the cosine's square root) gave the least walk-to-walk spread that kept the rank
    correlation with the arms' true swing (closed-loop characters at three start phases:
    6.0 % RMS, where the cosine alone gave 8.5 %; ρ 0.91 both).

    Parameters
    ----------
    centroid_x_px : (T,) float
        The silhouette's centroid column in each frame, image pixels.
    image_width_px : int
    focal_px : float

    Returns
    -------
    (T,) float
        In [0, 1].

    Examples
    --------
    >>> view_weights([320.0, 480.0, 640.0], image_width_px=640, focal_px=320.0).round(3)
    array([1.   , 0.739, 0.   ])
    """
    half_width_px = image_width_px / 2.0
    offset_px = np.abs(np.asarray(centroid_x_px, dtype=float) - half_width_px)
    sine = offset_px / np.hypot(offset_px, float(focal_px))
    edge_sine = half_width_px / math.hypot(half_width_px, float(focal_px))
    return np.sqrt(np.cos(0.5 * np.pi * np.clip(sine / edge_sine, 0.0, 1.0)))


def view_tangents(centroid_x_px, *, image_width_px: int, focal_px: float, direction: str) -> np.ndarray:
    """tan φ of each side-view frame, positive where the walker is past the optical axis.

    ``φ`` is the angle between the optical axis and the ray to the silhouette's centroid
    (principal point at the image centre); the sign is + on the side of the picture the
    walker is heading to (the left side for ``direction="left"``).

    Parameters
    ----------
    centroid_x_px : (T,) float
        Image pixels.
    image_width_px : int
    focal_px : float
    direction : {"left", "right"}
        Walking direction in the side image.

    Returns
    -------
    (T,) float

    Examples
    --------
    >>> view_tangents([160.0, 320.0, 480.0], image_width_px=640, focal_px=320.0, direction="left")
    array([ 0.5,  0. , -0.5])
    """
    if direction not in ("left", "right"):
        raise ValueError(f"direction must be 'left' or 'right', got {direction!r}")
    ahead_px = image_width_px / 2.0 - np.asarray(centroid_x_px, dtype=float)
    return (ahead_px if direction == "left" else -ahead_px) / float(focal_px)


def arm_passing_frames(dsp, *, period_frames: float, n_frames: int) -> np.ndarray:
    """Frames where the arms pass the trunk: midway between consecutive arm DSPs.

    Parameters
    ----------
    dsp : (N,) int
        Arm DSP frames.
    period_frames : float
    n_frames : int

    Returns
    -------
    (M,) int
    """
    pairs = _reference_frames(np.asarray(dsp, dtype=int), period_frames=period_frames, n_frames=n_frames)
    return np.array([start for start, _, _ in pairs], dtype=int)


def _reference_frames(dsp: np.ndarray, *, period_frames: float, n_frames: int) -> list[tuple[int, int, float]]:
    """(reference frame, DSP, unrounded reference frame) per arm DSP: the arms pass the trunk
    midway between two DSPs.

    The arm SSP (the arm moment's minimum) is a flat, noisy minimum and often lands a few
    frames off; the DSPs are sharp peaks, so the half cycle starts at the midpoint of two
    consecutive DSPs (a quarter period before the first DSP).
    """
    pairs = []
    for i, end in enumerate(dsp):
        if i > 0 and end - dsp[i - 1] < 0.75 * period_frames:
            exact = 0.5 * (dsp[i - 1] + end)
        else:
            exact = end - 0.25 * period_frames
        start = int(round(exact))
        if start >= 1 and end < n_frames:
            pairs.append((start, int(end), float(exact)))
    return pairs


def _run_edge_weight(exact_start: float, end: int, *, n_frames: int, ramp_frames: float) -> float:
    """0 → 1 over ``ramp_frames`` from where a half cycle would leave the run at either end.

    A half cycle is kept once its reference frame rounds to 1 or more and its DSP lies in the
    run: a walk sampled a fraction of a frame later may drop or gain one at each end, and
    with this taper that changes the arms' values little.
    """
    margin = min(exact_start - 0.5, (n_frames - 1) - end)
    return float(np.clip(margin / max(ramp_frames, 1e-9), 0.0, 1.0))


def _per_frame(values, name: str, n_frames: int, *, non_negative: bool = False):
    """``values`` as a (n_frames,) float array of finite numbers (>= 0 if asked), or None."""
    if values is None:
        return None
    values = np.asarray(values, dtype=float)
    if values.shape != (n_frames,) or not np.all(np.isfinite(values)) or (non_negative and np.any(values < 0)):
        raise ValueError(f"{name} must hold one finite value{' >= 0' if non_negative else ''} per frame "
                         f"({n_frames}), got shape {values.shape}")
    return values


def arm_swing(frames, *, arm_keys: KeyPhaseFrames, legs: NearLeg | None, period_frames: float,
              band_top: float = ARM_BAND[0], band_bottom: float = ARM_BAND[1],
              align_on_head: bool = True, line_window_frames: int | None = None,
              sweep_past_dsp_frames: int = 2, coverage=None, view_weight=None, view_tangent=None,
              near_arm: str | None = None) -> ArmSwing:
    """Forward and backward arm swing of each arm (section 2.5.2).

    For every arm DSP, the silhouettes from the frame where the arms pass the trunk up to the
    DSP are OR-ed (Eq. 13–14); their pixels in front of that frame's front line (behind its
    back line) within ``a_top ... a_bottom`` are the forward (backward) sweep (Eq. 15).  The
    arm swinging forward is the one opposite to the leg in front at that DSP (from
    :func:`near_leg`); the other arm swings backward.  Each arm's value is the weighted mean
    over its half cycles: those near the image's sides weigh less (``view_weight``), and so do
    those within a quarter period of where they would leave the run, which a walk sampled a
    fraction of a frame later may gain or lose (with a median of all-or-nothing half cycles
    such a walk read up to 22 % apart).

    Off the optical axis the arms, which swing beside the trunk, shift against its outline:
    the near arm ahead, the far arm behind, by ``tan φ`` times their distance from the
    walking line.  Given ``view_tangent`` and ``near_arm``, each half cycle's areas are
    corrected by ``ARM_PARALLAX_PX`` per reaching row per unit ``tan φ`` at its DSP.  Without
    it the same character, its walk started a third of a stride apart, read its arms up to
    27 % apart (8.5 % RMS over 9 characters); with it and the view weights, 6.0 %.

    Three changes to the published recipe, each measured on 23 studio renders with known
    arm angles (Spearman ρ of swept area against the bones' swing angle, both arms, 0.87
    before, 0.92 after):

    - the half cycle starts midway between two arm DSPs rather than at the detected arm SSP,
      whose flat minimum lands up to 3 frames off and then hides part of the swing behind
      lines that already include the arm;
    - the trunk lines are the innermost edges over that frame and its neighbours
      (``line_window_frames``), so an arm slightly off the trunk does not move the line;
    - each frame is registered to the reference frame on the head (the rows above
      ``a_top``, which the arms never reach), to sub-pixel precision: the centroid-centred
      GSV lets the trunk drift by a pixel or two within the half cycle, which counted as
      sweep.  With sub-pixel registration the union of Eq. 13 becomes, per row, the
      farthest reach beyond the line over the half cycle.  ``align_on_head=False`` skips
      the registration (the union of whole-pixel frames, as published).

    The sweep also runs ``sweep_past_dsp_frames`` past the DSP: the moment's maximum can
    come a frame or two before the arms' extreme.

    With the GSV's ``coverage``, every edge is placed to a fraction of a pixel (see
    ``_band_edges``).  Whole-pixel edges made the same walk, rendered twice with the pixel grid
    falling differently, read up to 8 % apart per half cycle in the closed-loop benchmark.

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left).
    arm_keys : KeyPhaseFrames
        Arm key frames (the DSPs are used).
    legs : NearLeg or None
        Leg labels; None: areas are measured but not assigned to sides.
    period_frames : float
        Gait period, frames.
    band_top, band_bottom : float, optional
    align_on_head : bool, optional
    line_window_frames : int, optional
        Frames on each side of the reference frame whose innermost edges make the lines;
        default ``ARM_LINE_WINDOW_PERIODS`` of the period (3 frames at 30 fps), at least 1.
    sweep_past_dsp_frames : int, optional
    coverage : (T, H, W) uint8, optional
        The frames' coverage (canonical, like ``frames``); None: whole-pixel edges.
    view_weight : (T,) float, optional
        Weight of each frame (:func:`view_weights`); a half cycle weighs what its DSP frame
        does.  None: all half cycles weigh the same.
    view_tangent : (T,) float, optional
        ``tan φ`` of each frame (:func:`view_tangents`).  None: no parallax correction.
    near_arm : {"left", "right"}, optional
        The arm nearer the camera (the left one for a walk to the left of the picture).
        Needed for the parallax correction.

    Returns
    -------
    ArmSwing
    """
    frames = np.asarray(frames, dtype=bool)
    view_weight = _per_frame(view_weight, "view_weight", len(frames), non_negative=True)
    view_tangent = _per_frame(view_tangent, "view_tangent", len(frames))
    if near_arm not in (None, "left", "right"):
        raise ValueError(f"near_arm must be 'left', 'right' or None, got {near_arm!r}")
    n_frames, height, width = frames.shape
    band = band_rows(height, band_top, band_bottom)
    if coverage is not None:
        coverage = np.asarray(coverage)
        if coverage.shape != frames.shape:
            raise ValueError(f"coverage must have the frames' shape {frames.shape}, got {coverage.shape}")
    front_edge, back_edge = _band_edges(frames, band, coverage)
    head = _head_columns(frames, band_top) if align_on_head else np.zeros(n_frames)
    # Edges relative to the head: the arms move, the head stays over the trunk.
    front_rel = front_edge - head[:, None]
    back_rel = back_edge - head[:, None]
    cols = np.arange(width) + 0.5
    if line_window_frames is None:
        line_window_frames = max(1, int(round(ARM_LINE_WINDOW_PERIODS * period_frames)))
    halves = []
    dsp = np.asarray(arm_keys.dsp, dtype=int)
    for start, end, exact_start in _reference_frames(dsp, period_frames=period_frames, n_frames=n_frames):
        window = slice(max(0, start - line_window_frames), min(n_frames, start + line_window_frames + 1))
        stop = min(n_frames, end + sweep_past_dsp_frames + 1)
        with warnings.catch_warnings():   # rows empty in every frame: NaN, dropped below
            warnings.simplefilter("ignore", RuntimeWarning)
            front_line = np.nanmax(front_rel[window], axis=0)
            back_line = np.nanmin(back_rel[window], axis=0)
            reach_front = np.nanmax(np.clip(front_line[None] - front_rel[start:stop], 0.0, None), axis=0)
            reach_back = np.nanmax(np.clip(back_rel[start:stop] - back_line[None], 0.0, None), axis=0)
        front_area = float(np.nansum(reach_front))
        back_area = float(np.nansum(reach_back))
        # Display masks: the whole-pixel picture of the same sweep, in the reference frame.
        front_mask = np.zeros((height, width), bool)
        back_mask = np.zeros((height, width), bool)
        rows = np.arange(band.start, band.stop)
        lf = front_line + head[start]
        lb = back_line + head[start]
        reach_f = np.nan_to_num(reach_front)
        reach_b = np.nan_to_num(reach_back)
        for i, y in enumerate(rows):
            if np.isfinite(lf[i]) and reach_f[i] > 0:
                front_mask[y] = (cols < lf[i]) & (cols > lf[i] - reach_f[i])
            if np.isfinite(lb[i]) and reach_b[i] > 0:
                back_mask[y] = (cols > lb[i]) & (cols < lb[i] + reach_b[i])
        forward = None
        if legs is not None:
            front_leg = legs.front_leg_at(end)
            if front_leg is not None:
                forward = "right" if front_leg == "left" else "left"
        if view_tangent is not None and near_arm is not None and forward is not None:
            tangent = float(view_tangent[end])
            forward_is = "near" if forward == near_arm else "far"
            backward_is = "far" if forward_is == "near" else "near"
            front_area = max(0.0, front_area - ARM_PARALLAX_PX[(forward_is, "front")]
                             * int(front_mask.any(axis=1).sum()) * tangent)
            back_area = max(0.0, back_area - ARM_PARALLAX_PX[(backward_is, "back")]
                            * int(back_mask.any(axis=1).sum()) * tangent)
        weight = _run_edge_weight(exact_start, end, n_frames=n_frames, ramp_frames=0.25 * period_frames)
        if view_weight is not None:
            weight *= float(view_weight[end])
        halves.append(HalfCycleSwing(start, end, front_area, back_area, forward, front_mask, back_mask, weight))

    def mean_of(pairs):
        if not pairs:
            return None
        weights, areas = np.array(pairs).T
        if weights.sum() < 1e-3:   # every half cycle at the image's side: count them alike
            weights = np.ones_like(weights)
        return float(weights @ areas / weights.sum())

    front = {"left": [], "right": []}
    back = {"left": [], "right": []}
    for half in halves:
        if half.forward_arm is None:
            continue
        backward = "right" if half.forward_arm == "left" else "left"
        front[half.forward_arm].append((half.weight, half.front_area))
        back[backward].append((half.weight, half.back_area))
    return ArmSwing(mean_of(front["left"]), mean_of(front["right"]), mean_of(back["left"]),
                    mean_of(back["right"]), halves)


# ---------------------------------------------------------------------- stoop
def k_curvature(x, y, *, k: int = CURVATURE_K) -> np.ndarray:
    """Signed k-curvature of a digital curve, radians.

    At each point ``p_j`` with ``p_{j-k}`` and ``p_{j+k}`` on the curve, the turning angle
    from ``u = p_j - p_{j-k}`` to ``v = p_{j+k} - p_j``: ``atan2(u × v, u · v)``, with
    ``u × v = u_x v_y - u_y v_x``.  For a back line traced top to bottom (y down) in a
    canonical frame (back on the right), a positive angle means the line bulges backward:
    a convex, hunched back.

    Parameters
    ----------
    x, y : (N,) float
        Curve points in order (e.g. back line x per row, row y).
    k : int, optional
        Point offset (the method uses k = 8 rows of the 128-row GSV).

    Returns
    -------
    (N - 2k,) float
        Turning angle at points ``k .. N-k-1``; empty if ``N <= 2k``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(x) <= 2 * k:
        return np.zeros(0)
    ux, uy = x[k:-k] - x[:-2 * k], y[k:-k] - y[:-2 * k]
    vx, vy = x[2 * k:] - x[k:-k], y[2 * k:] - y[k:-k]
    return np.arctan2(ux * vy - uy * vx, ux * vx + uy * vy)


@dataclass(frozen=True)
class Stoop:
    """Back-line slope and curvature (section 2.5.3), median over SSP frames.

    Attributes
    ----------
    slope_deg : float or None
        Angle of the straight line fitted to the back line from vertical, degrees; positive
        when its top leans in the direction of travel.
    curvature_rad : float or None
        Mean k-curvature (k = 8) of the back line, radians; positive = convex (hunched).
    per_frame_slope_deg, per_frame_curvature_rad : (N,) float
    frames : (N,) int
        SSP frames used.
    rows, back_line : (R,) arrays
        Back line of the first SSP frame used (canonical GSV: row, x), for the sheet.
    front_line : (R,) float
        Front line of that frame.
    """

    slope_deg: float | None
    curvature_rad: float | None
    per_frame_slope_deg: np.ndarray
    per_frame_curvature_rad: np.ndarray
    frames: np.ndarray
    rows: np.ndarray
    back_line: np.ndarray
    front_line: np.ndarray


def stoop(frames, *, ssp_frames, k: int = CURVATURE_K, band_top: float = ARM_BAND[0],
          band_bottom: float = ARM_BAND[1], line_window_frames: int = 0, coverage=None) -> Stoop:
    """Stoop from the back line of the side view's SSP frames (section 2.5.3).

    The back line ``l_b(y)`` (rightmost silhouette edge of each row in a canonical frame)
    over ``a_top ... a_bottom`` gets a least-squares line ``x = c + s * y``; its angle from
    vertical is ``atan(s)`` (positive: the top is further forward, i.e. to the left).  The
    curvature is the mean of :func:`k_curvature` along the back line.

    With ``line_window_frames`` > 0 the back line of each SSP frame is the innermost back
    edge, row by row, over that frame and its neighbours, each registered on the head to
    sub-pixel precision (as for :func:`arm_swing`): an arm a little behind the trunk then
    does not bend the line.  On 23 studio renders this raised the rank correlation of the
    slope with the trunk's lean from 0.86 to 0.93, using the frames midway between arm DSPs
    (:func:`arm_passing_frames`) with one neighbour each side.

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left).
    ssp_frames : (N,) int
        Frames with the arms closest to the body (arm SSPs, or :func:`arm_passing_frames`).
    k : int, optional
    band_top, band_bottom : float, optional
    line_window_frames : int, optional
        Neighbours on each side whose innermost back edge makes the line (0: the frame alone).
    coverage : (T, H, W) uint8, optional
        The frames' coverage (canonical): with ``line_window_frames`` > 0 the back line is
        then placed to a fraction of a pixel (see :func:`arm_swing`), which matters most to
        the curvature (whole-pixel edges make a staircase).

    Returns
    -------
    Stoop
    """
    frames = np.asarray(frames, dtype=bool)
    n_frames = len(frames)
    band = band_rows(frames.shape[1], band_top, band_bottom)
    if line_window_frames > 0:
        front_edge, back_edge = _band_edges(frames, band, None if coverage is None else np.asarray(coverage))
        head = _head_columns(frames, band_top)
    slopes, curvatures, used = [], [], []
    first = None
    for n in np.asarray(ssp_frames, dtype=int):
        if not 0 <= n < n_frames:
            continue
        if line_window_frames > 0:
            window = slice(max(0, n - line_window_frames), min(n_frames, n + line_window_frames + 1))
            with warnings.catch_warnings():   # rows empty in every frame of the window
                warnings.simplefilter("ignore", RuntimeWarning)
                back_line = np.nanmin(back_edge[window] - head[window, None], axis=0) + head[n]
                front_line = np.nanmax(front_edge[window] - head[window, None], axis=0) + head[n]
            keep = np.isfinite(back_line) & np.isfinite(front_line)
            rows = np.arange(band.start, band.stop)[keep]
            back, front = back_line[keep], front_line[keep]
        else:
            rows, front, back = front_back_lines(frames[n], band_top=band_top, band_bottom=band_bottom)
        if len(rows) < max(5, 2 * k + 1):
            continue
        s, _ = np.polyfit(rows + 0.5, back, 1)
        slopes.append(float(np.degrees(np.arctan(s))))
        curvatures.append(float(k_curvature(back, rows + 0.5, k=k).mean()))
        used.append(int(n))
        if first is None:
            first = (rows, back, front)
    if not used:
        empty = np.zeros(0)
        return Stoop(None, None, empty, empty, np.zeros(0, int), np.zeros(0, int), empty, empty)
    rows, back, front = first
    return Stoop(float(np.median(slopes)), float(np.median(curvatures)), np.array(slopes),
                 np.array(curvatures), np.array(used), rows, back, front)


# ---------------------------------------------------------------------- trunk lean
# Landmarks of the trunk's axis in a canonical side GSV (fractions of its height from the top):
# the hip joint, 0.47 H below the head top standing (Drillis & Contini: hip 0.530 H), a
# little higher in the walking silhouette (the head top is lower); and the crown of the head,
# rows 0-6 %.  Chosen on four studio walks (bandai_normal, bandai_elderly, stoop_strong,
# xia_old: errors +0.2, +0.9, +0.9, -2.6 degrees); the other walks are the hold-out
# (BENCHMARKS.md).
TRUNK_HIP_ROWS = (0.43, 0.47)
TRUNK_HEAD_ROWS = (0.0, 0.06)


@dataclass(frozen=True)
class TrunkLean:
    """The trunk's forward lean from the side silhouettes (:func:`trunk_lean`).

    Attributes
    ----------
    lean_deg : float or None
        Median over the frames used, degrees from vertical, positive forward.
    per_frame_deg : (N,) float
    frames : (N,) int
        Frames used (indices into the frames given).
    hip_x, head_x : (N,) float
        The two landmarks' columns per frame (canonical GSV pixels, edge coordinates).
    hip_row, head_row : float
        Their rows (GSV pixels).
    """

    lean_deg: float | None
    per_frame_deg: np.ndarray
    frames: np.ndarray
    hip_x: np.ndarray
    head_x: np.ndarray
    hip_row: float
    head_row: float


def _run_centres(frames: np.ndarray) -> np.ndarray:
    """Centre column (edge coordinates) of each row's longest run; NaN for an empty row."""
    columns = np.arange(frames.shape[-1])
    last_gap = np.maximum.accumulate(np.where(frames, -1, columns), axis=-1)
    length = np.where(frames, columns - last_gap, 0)
    end = length.argmax(axis=-1) + 1
    longest = length.max(axis=-1)
    return np.where(longest > 0, end - longest / 2.0, np.nan)


def trunk_lean(frames, *, frames_used=None, hip_rows: tuple[float, float] = TRUNK_HIP_ROWS,
               head_rows: tuple[float, float] = TRUNK_HEAD_ROWS) -> TrunkLean:
    """Forward lean of the trunk: the line from the hip to the head, from vertical.

    In each canonical side frame (walking left) the hip is the middle of the trunk's run of
    pixels (the longest run: an arm or hand beside it with background between is not
    counted) over the hip rows, the head the middle of the head rows' runs; the lean is the
    angle of the line between them from vertical.  Two points rather than a line fitted
    along the back: a hunched back bends the back line (the method's slope reads a 21°
    lean as 6°), while the hip and the head carry the lean of the spine as a whole.  The
    GSV keeps the image's aspect ratio, so angles are the image's.

    Parameters
    ----------
    frames : (T, H, W) bool
        Canonical GSV frames (walking left).
    frames_used : (N,) int, optional
        Frames to measure (default all); the median over whole gait cycles averages the
        arms' swing across the hip rows.
    hip_rows, head_rows : (float, float), optional
        The landmarks' bands, fractions of the height from the top.

    Returns
    -------
    TrunkLean
    """
    frames = np.asarray(frames, dtype=bool)
    used = np.arange(len(frames)) if frames_used is None else np.asarray(frames_used, dtype=int)
    used = used[(used >= 0) & (used < len(frames))]
    rows = frames.shape[1]
    hip, head = band_rows(rows, *hip_rows), band_rows(rows, *head_rows)
    with warnings.catch_warnings():   # a band empty in a frame: NaN, dropped below
        warnings.simplefilter("ignore", RuntimeWarning)
        hip_x = np.nanmean(_run_centres(frames[used, hip, :]), axis=1) if len(used) else np.zeros(0)
        head_x = np.nanmean(_run_centres(frames[used, head, :]), axis=1) if len(used) else np.zeros(0)
    hip_row = 0.5 * (hip.start + hip.stop)
    head_row = 0.5 * (head.start + head.stop)
    keep = np.isfinite(hip_x) & np.isfinite(head_x)
    per_frame = np.degrees(np.arctan2(hip_x[keep] - head_x[keep], hip_row - head_row))
    lean = float(np.median(per_frame)) if keep.any() else None
    return TrunkLean(lean, per_frame, used[keep], hip_x[keep], head_x[keep], hip_row, head_row)
