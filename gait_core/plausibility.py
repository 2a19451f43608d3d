"""Plausibility: is what was measured a whole person, and are the features human?

A segmentation that lost the upper body (a light shirt against a light wall), a second
person merged into the silhouette, or a wrong camera distance still give numbers; these
checks say so in the features' ``warnings`` instead of returning them silently.  Each
check names what looks wrong and what it affects:

- the silhouette is a whole person: a head on top, narrower than the shoulders below it
  (:func:`head_over_shoulders`);
- its area is steady frame to frame (:func:`area_jumps`): a second person or a passing
  object changes it suddenly, walking does not;
- the metric height is in a human range for the camera given (:data:`HEIGHT_RANGE_M`);
- step length, width and thickness are in proportion to the height
  (:data:`STEP_PER_HEIGHT`, :data:`WIDTH_PER_HEIGHT`, :data:`THICKNESS_PER_HEIGHT`);
- the back line leans with the trunk (:data:`BACK_VS_TRUNK_DEG`): a bag, a rucksack or
  loose clothing at the back bends the back line away from the trunk's axis.

The ranges are wide on purpose (anthropometry, not this project's renders): a warning
means "look at this", not "this person is unusual".  Figures: ``docs/method_notes.md``
(*gait_core.plausibility*).
"""
from __future__ import annotations

import numpy as np

from .keyframes import band_rows
from .volume import GSV_HEIGHT_PX, SilhouetteVolume

__all__ = ["HEIGHT_RANGE_M", "STEP_PER_HEIGHT", "WIDTH_PER_HEIGHT", "THICKNESS_PER_HEIGHT", "HEAD_WIDTH_SIDE",
           "HEAD_WIDTH_FRONT", "AREA_JUMP_FRACTION", "LEGS_PART_MIN", "legs_part_at", "BACK_VS_TRUNK_DEG", "PREFIX",
           "head_over_shoulders",
           "area_jumps", "check_view", "check_features"]

PREFIX = "implausible: "
# Standing height of a walking person (children from about 4 years to the tallest adults).
HEIGHT_RANGE_M = (1.0, 2.3)
# Step length over height: about 0.41 H at a normal pace, 0.3 H for a slow elderly walk,
# 0.5 H brisk (Dean 1965; Oberg et al. 1993).
STEP_PER_HEIGHT = (0.18, 0.65)
# Front-view width (arms included) and side-view thickness over height (Drillis & Contini:
# shoulder breadth 0.26 H, chest depth ~0.13 H), with room for clothes and build.
WIDTH_PER_HEIGHT = (0.12, 0.45)
THICKNESS_PER_HEIGHT = (0.07, 0.26)
# Head width over GSV height (rows 2-8 % from the top): the head's depth (side) or breadth
# (front) is ~0.11 H / ~0.09 H.  Legs alone (a silhouette cut at the waist) put the pelvis
# there: ~0.3 of their height.
HEAD_WIDTH_SIDE = (0.05, 0.19)
HEAD_WIDTH_FRONT = (0.04, 0.17)
HEAD_ROWS = (0.02, 0.08)
SHOULDER_ROWS = (0.17, 0.32)
# The legs part below this fraction of the side silhouette's height from its top, or the
# silhouette is mostly legs (a whole person's part at 0.59-0.72 on the studio's renders and
# CASIA-B, coat and bag included; legs with the forearms beside them at ~0.3).
LEGS_PART_MIN = 0.4
# The head's width at most this fraction of the shoulder band's.  Side: 0.5-1.0 on CASIA-B
# and the studio's renders (a slim body's chest is as deep as its head); front: ~0.4.
HEAD_TO_SHOULDERS_MAX = {"side": 1.25, "front": 0.8}
# A frame whose silhouette area differs from the median of its neighbours (half a second)
# by more than this fraction: walking changes it by up to ~20 % (legs spreading).
AREA_JUMP_FRACTION = 0.4
_AREA_WINDOW_S = 0.5
# Back-line slope minus trunk lean beyond this (degrees): something at the back.  The slope
# exceeds the lean by at most ~4 degrees on the studio's walks and CASIA-B's normal walks
# (and falls short of it by up to 18 on a hunched back); a bag at the hip: +12 to +14.
BACK_VS_TRUNK_DEG = 10.0


def _frames_of(volume: SilhouetteVolume, frame_index=None) -> np.ndarray:
    """Indices of the usable frames of ``volume`` (those with source numbers in ``frame_index``)."""
    usable = volume.usable.copy()
    if frame_index is not None:
        usable &= np.isin(volume.frame_index, np.asarray(frame_index))
    return np.flatnonzero(usable)


def head_over_shoulders(frames, *, view: str = "side") -> str | None:
    """What is wrong with the top of the silhouettes, or None when a head sits on shoulders.

    Parameters
    ----------
    frames : (T, 128, 88) bool
        GSV frames of one view (usable frames only).
    view : {"side", "front"}

    Returns
    -------
    str or None
        A phrase naming the problem (e.g. "the top of the silhouette is 0.31 of its height
        wide and wider than below it: no head (a silhouette cut at the waist?)").
    """
    frames = np.asarray(frames, dtype=bool)
    if len(frames) == 0:
        return None
    rows = frames.shape[1]
    widths = np.count_nonzero(frames, axis=2) / float(rows)          # (T, rows), in heights
    head = float(np.median(widths[:, band_rows(rows, *HEAD_ROWS)].mean(axis=1)))
    shoulders = float(np.median(widths[:, band_rows(rows, *SHOULDER_ROWS)].mean(axis=1)))
    low, high = HEAD_WIDTH_SIDE if view == "side" else HEAD_WIDTH_FRONT
    if view == "side":
        parting = legs_part_at(frames)
        if parting is not None and parting < LEGS_PART_MIN:
            return (f"the legs part {parting:.2f} of the silhouette's height below its top (a whole person's "
                    "at 0.6-0.7): the silhouette is mostly legs, no head over shoulders (the upper body lost "
                    "against the background, or a silhouette cut at the waist?)")
    if shoulders < 0.5 * head and head >= low:
        return (f"below the head there is next to nothing where the shoulders and trunk should be (rows "
                f"{100 * SHOULDER_ROWS[0]:.0f}–{100 * SHOULDER_ROWS[1]:.0f} % of the height are {shoulders:.2f} "
                "of it wide): the trunk is lost (clothes the colour of the background?)")
    if head > high or head > HEAD_TO_SHOULDERS_MAX[view] * shoulders:
        return (f"the top of the silhouette is {head:.2f} of its height wide "
                f"({'wider than' if head > shoulders else 'as wide as'} the band below it, "
                f"{shoulders:.2f}): no head over shoulders (a silhouette cut at the waist, the upper body "
                "lost against the background, or something carried above the head?)")
    if head < low:
        return (f"the top of the silhouette is only {head:.2f} of its height wide: no head (a thin object "
                "above the walker, or noise?)")
    return None


def legs_part_at(frames) -> float | None:
    """Where the legs part, as a fraction of the silhouette's height below its top.

    Per frame, the longest stretch of rows (the feet's last 5 % of the height left out) each
    holding two or more runs of 2 pixels or more: the legs apart (a hand beside a thigh may
    extend it upward); its top row.  The value is the median over the frames that have such
    a stretch at least a tenth of the height long.  A whole person's legs part at 0.6-0.7;
    legs alone near their top.

    Parameters
    ----------
    frames : (T, 128, 88) bool
        Side-view GSV frames.

    Returns
    -------
    float or None
        None when no frame shows the legs apart.
    """
    frames = np.asarray(frames, dtype=bool)
    rows = frames.shape[1]
    lo, hi = 0, int(0.95 * rows)
    band = frames[:, lo:hi, :]
    # Runs of at least 2 pixels: a run's first pixel (background before it) and the next one.
    long_starts = band[:, :, 1:-1] & ~band[:, :, :-2] & band[:, :, 2:]
    long_starts[:, :, 0] |= band[:, :, 0] & band[:, :, 1]
    split = np.count_nonzero(long_starts, axis=2) >= 2        # (T, rows in band)
    # Per frame the longest stretch of split rows: its length at each row is the distance to
    # the last row that was not split.
    index = np.arange(split.shape[1])
    last_gap = np.maximum.accumulate(np.where(split, -1, index), axis=1)
    length = np.where(split, index - last_gap, 0)
    longest = length.max(axis=1)
    top = length.argmax(axis=1) - longest + 1
    tops = ((top + lo) / rows)[longest >= 0.1 * rows]
    return float(np.median(tops)) if len(tops) else None


def area_jumps(volume: SilhouetteVolume, frames) -> list[int]:
    """Video frame numbers whose silhouette area departs from its neighbours' by more than
    :data:`AREA_JUMP_FRACTION`.

    The area is taken in the image (GSV pixels scaled back by the frame's height), so a
    second person merged into the blob, or a piece of the walker lost, shows in it.

    Parameters
    ----------
    volume : SilhouetteVolume
    frames : (N,) int
        Indices into ``volume`` (consecutive usable frames).

    Returns
    -------
    list of int
    """
    frames = np.asarray(frames, dtype=int)
    if len(frames) < 5:
        return []
    scale = (volume.height_px[frames] / GSV_HEIGHT_PX) ** 2
    area = np.count_nonzero(volume.frames[frames].reshape(len(frames), -1), axis=1) * scale
    half = max(2, int(round(_AREA_WINDOW_S * volume.fps / 2)))
    padded = np.pad(area.astype(float), half, mode="edge")
    reference = np.median(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=1)
    odd = (reference > 0) & (np.abs(area - reference) > AREA_JUMP_FRACTION * reference)
    return [int(i) for i in volume.frame_index[frames[odd]]]


def _frame_list(frames: list[int]) -> str:
    return ", ".join(map(str, frames[:4])) + (", ..." if len(frames) > 4 else "")


def check_view(volume: SilhouetteVolume | None, *, view: str, frame_index=None) -> list[str]:
    """Warnings about one view's silhouettes (whole person, steady area).

    Parameters
    ----------
    volume : SilhouetteVolume or None
        The view's volume (None: nothing to check).
    view : {"side", "front"}
    frame_index : (N,) int, optional
        Source frame numbers the analysis used (default all usable frames).

    Returns
    -------
    list of str
        Each starting with :data:`PREFIX` and the view.
    """
    if volume is None:
        return []
    used = _frames_of(volume, frame_index)
    if len(used) == 0:
        return []
    out = []
    problem = head_over_shoulders(volume.frames[used], view=view)
    if problem:
        what = ("height, thickness, stoop and trunk lean" if view == "side" else "width")
        out.append(f"{PREFIX}{view} view: {problem}; {what} are unreliable.")
    # Jumps within runs of consecutive frames only.
    breaks = np.flatnonzero(np.diff(used) != 1) + 1
    odd = [f for run in np.split(used, breaks) for f in area_jumps(volume, run)]
    if odd:
        out.append(f"{PREFIX}{view} view: the silhouette's area jumps by more than "
                   f"{100 * AREA_JUMP_FRACTION:.0f} % at frame{'s' if len(odd) > 1 else ''} {_frame_list(odd)} "
                   "(a second person or an object merging with the walker, or parts of the walker lost).")
    return out


def _ratio_note(name: str, value, height, bounds, what: str) -> str | None:
    if value is None or height is None or height <= 0:
        return None
    ratio = value / height
    if bounds[0] <= ratio <= bounds[1]:
        return None
    return (f"{PREFIX}{name} {value:.2f} m is {ratio:.2f} of the height {height:.2f} m, outside a person's "
            f"{bounds[0]:.2f}–{bounds[1]:.2f}; {what}.")


def check_features(values: dict, *, camera: dict | None = None) -> list[str]:
    """Warnings about the features themselves: a human height, body proportions, the back.

    Parameters
    ----------
    values : dict
        Feature name to value, as :class:`~gait_core.features.GaitFeatures` holds them
        (``height_m``, ``step_length_m``, ``width_m``, ``thickness_m``,
        ``stoop_back_slope_deg``, ``trunk_lean_deg``; missing or None: not checked).
    camera : dict, optional
        ``CameraSetup.to_dict()``, named in the height warning.

    Returns
    -------
    list of str
    """
    out = []
    height = values.get("height_m")
    if height is not None and not HEIGHT_RANGE_M[0] <= height <= HEIGHT_RANGE_M[1]:
        side = (camera or {}).get("side") or {}
        setup = ""
        if side.get("distance_m") and side.get("focal_px"):
            setup = (f" for the side camera given ({side['distance_m']:g} m from the walking line, "
                     f"{side['focal_px']:g} px)")
        out.append(f"{PREFIX}height {height:.2f} m{setup} is outside a walking person's "
                   f"{HEIGHT_RANGE_M[0]:.1f}–{HEIGHT_RANGE_M[1]:.1f} m: check the camera distance and focal length, "
                   "or whether the silhouette is the whole person; every metric feature scales with it.")
    elif height is not None:
        for note in (_ratio_note("step length", values.get("step_length_m"), height, STEP_PER_HEIGHT,
                                 "speed or period is wrong, or the height"),
                     _ratio_note("width", values.get("width_m"), height, WIDTH_PER_HEIGHT,
                                 "the front silhouette is not one whole person"),
                     _ratio_note("thickness", values.get("thickness_m"), height, THICKNESS_PER_HEIGHT,
                                 "the side silhouette is not one whole person (something carried?)")):
            if note:
                out.append(note)
    slope, lean = values.get("stoop_back_slope_deg"), values.get("trunk_lean_deg")
    # One way only: a hunched back reads a back line *less* steep than the trunk (a
    # hunched walk is not implausible); something carried at the back makes it steeper.
    if slope is not None and lean is not None and slope - lean > BACK_VS_TRUNK_DEG:
        out.append(f"{PREFIX}the back line leans {slope:.0f}° but the trunk {lean:.0f}°: something at the back "
                   "(a bag, a rucksack, loose clothing) bends it; stoop and arm swing are unreliable.")
    return out
