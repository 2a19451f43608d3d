"""Left/right asymmetry on top of the symmetric blended motion: arm-swing scales and leg phase.

The standard motions are symmetric, so the blend matches only the two arms' mean; these
controls restore each arm's swing (on the arm models' measured area-vs-angle response) and the
left leg's phase offset.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import FeaturesFileError
from ._checks import _finite_number, _get, _number_or_none


ARM_SCALE_RANGE = (0.5, 2.0)
LEG_PHASE_OFFSET_RANGE_CYCLES = (-0.1, 0.1)


@dataclass(frozen=True)
class AsymmetryControls:
    """Left/right asymmetry to apply on top of the (symmetric) blended motion.

    Attributes
    ----------
    arm_swing_scale_left, arm_swing_scale_right : float
        Factor on each arm's swing angle about the shoulder (relative to its mean over the
        cycle).  With an ``arm_swing_response`` (the standard arm models' swept area at
        known angle scales) the factor is the angle scale that sweeps the person's area of
        that arm divided by the one that sweeps the reference area; without it, the area
        ratio itself (which over-shoots: the area grows faster than the angle).
    leg_phase_offset_cycles : float
        How much later than the symmetric half cycle the left heel strikes, as a fraction of
        the gait cycle (right heel strike at 0, left at ``0.5 + offset``).  Positive when the
        left leg takes longer to swing forward.
    enabled : bool
        False for the identity controls (1, 1, 0).
    notes : tuple of str
        Why a control was left at its identity value or clamped.
    """

    arm_swing_scale_left: float = 1.0
    arm_swing_scale_right: float = 1.0
    leg_phase_offset_cycles: float = 0.0
    enabled: bool = True
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary (``notes`` as a list).

        Returns
        -------
        dict
        """
        return {"arm_swing_scale_left": self.arm_swing_scale_left,
                "arm_swing_scale_right": self.arm_swing_scale_right,
                "leg_phase_offset_cycles": self.leg_phase_offset_cycles,
                "enabled": self.enabled, "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "asymmetry controls") -> "AsymmetryControls":
        """The inverse of :meth:`to_dict`; a clear error naming ``source`` for anything else.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` writes it; missing keys take the identity values.
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        AsymmetryControls
        """
        if not isinstance(data, Mapping):
            raise FeaturesFileError(f"expected an object of asymmetry controls, got {type(data).__name__}.",
                                    source=source)
        notes = data.get("notes") or []
        if not isinstance(notes, (list, tuple)) or not all(isinstance(n, str) for n in notes):
            raise FeaturesFileError("'notes' must be a list of strings.", source=source)
        enabled = data.get("enabled", True)
        if not isinstance(enabled, bool):
            raise FeaturesFileError(f"'enabled' must be true or false, got {enabled!r}.", source=source)

        def number(key, default):
            value = data.get(key, default)
            return _finite_number(value, what=key, source=source, allow_missing=False)

        return cls(arm_swing_scale_left=number("arm_swing_scale_left", 1.0),
                   arm_swing_scale_right=number("arm_swing_scale_right", 1.0),
                   leg_phase_offset_cycles=number("leg_phase_offset_cycles", 0.0),
                   enabled=enabled, notes=tuple(notes))


# --------------------------------------------------------------------------- asymmetry
def arm_scale_for_area(area: float, response) -> float:
    """Angle scale whose swept area is ``area``, on a measured area-vs-scale response.

    Parameters
    ----------
    area : float
        Swept area of one arm (front + back), GSV pixels.
    response : sequence of (scale, area) pairs
        At least two points, e.g. the arm_swing_small / average / arm_swing_large models'
        angle scales and their measured areas of one arm.

    Returns
    -------
    float
        On three points, the quadratic through them when it rises over the whole range of
        useful scales (0 to twice the largest): the area grows ever faster with the angle
        (the arm first has to clear the trunk), so a straight line between two points lies
        above the response and gives too small a scale.  Otherwise, and beyond the quadratic's reach,
        piecewise-linear interpolation extended linearly beyond the end points.  The caller
        clamps the result.

    Examples
    --------
    >>> arm_scale_for_area(300.0, [(0.4, 150.0), (1.0, 200.0), (1.6, 450.0)])   # no rising quadratic
    1.24
    >>> round(arm_scale_for_area(450.0, [(0.4, 110.0), (1.0, 290.0), (1.6, 600.0)]), 3)
    1.341
    """
    scales, areas = _response_points(response)
    quadratic = _rising_quadratic(scales, areas)
    if quadratic is not None:
        a, b, c = quadratic
        disc = b * b - 4.0 * a * (c - area)
        if disc >= 0.0:
            # The root on the rising branch, in the form that stays exact as a -> 0.
            return float(round(2.0 * (area - c) / (b + np.sqrt(disc)), 12))
    if area <= areas[0]:
        i = 0
    elif area >= areas[-1]:
        i = len(areas) - 2
    else:
        i = int(np.searchsorted(areas, area)) - 1
    slope = (scales[i + 1] - scales[i]) / (areas[i + 1] - areas[i])
    return float(round(scales[i] + slope * (area - areas[i]), 12))


def _response_points(response) -> tuple[np.ndarray, np.ndarray]:
    """(scales, areas) of a response, sorted; both must grow together."""
    points = sorted((float(s), float(a)) for s, a in response)
    scales = np.array([p[0] for p in points])
    areas = np.array([p[1] for p in points])
    if len(points) < 2 or np.any(np.diff(areas) <= 0) or np.any(np.diff(scales) <= 0):
        raise FeaturesFileError("arm_swing_response must hold at least two (scale, area) points with "
                                f"both increasing together, got {list(response)!r}.",
                                source="arm_swing_response",
                                hint="rebuild the standard models (python3 build.py assets)")
    return scales, areas


def _rising_quadratic(scales: np.ndarray, areas: np.ndarray) -> tuple[float, float, float] | None:
    """(a, b, c) of ``a s² + b s + c`` through exactly three points, if it rises on [0, 2 max s]."""
    if len(scales) != 3:
        return None
    a, b, c = (float(v) for v in np.polyfit(scales, areas, 2))
    if b > 0 and 2.0 * a * (2.0 * scales[-1]) + b > 0:
        return a, b, c
    return None


def _arm_areas(row) -> tuple[float, float] | None:
    """(left, right) swept area of each arm, front + back, of a table row; None if incomplete."""
    values = [row.get(f"arm_swing_{way}_{side}") for side in ("left", "right") for way in ("front", "back")]
    if any(v is None for v in values):
        return None
    return float(values[0] + values[1]), float(values[2] + values[3])


def arm_swing_response(table, *, arm: str | None = None) -> list[tuple[float, float]] | None:
    """(angle scale, swept area of one arm) of the standard motions that differ only in arm swing.

    Parameters
    ----------
    table : dict
        The standard-models table; needs ``motion_arm_scale`` (written by the asset build).
    arm : {"left", "right"}, optional
        The table's left or right arm.  The models walk to the left of the side image, so
        their left arm is the one near the camera, whose area grows faster with the angle.
        Default: the mean of the two.

    Returns
    -------
    list of (float, float) or None
        None when the table has no arm scales (an older table) or fewer than two usable
        models, or the areas do not grow with the scale.
    """
    if arm not in (None, "left", "right"):
        raise ValueError(f"arm must be None, 'left' or 'right', got {arm!r}")
    scales = table.get("motion_arm_scale") if isinstance(table, dict) else None
    if not scales:
        return None
    points = []
    for model in ("arm_swing_small", "average", "arm_swing_large"):
        row = (table.get("motion") or {}).get(model)
        if row is None or model not in scales:
            continue
        areas = _arm_areas(row)
        if areas is not None:
            area = 0.5 * sum(areas) if arm is None else areas[0 if arm == "left" else 1]
            points.append((float(scales[model]), area))
    points.sort()
    if len(points) < 2 or any(b[1] <= a[1] for a, b in zip(points, points[1:])):
        return None
    return points


def arm_swing_responses(table, *, direction) -> dict[str, list[tuple[float, float]]] | None:
    """The arm-swing response of each of a person's arms, by which one was near the camera.

    Parameters
    ----------
    table : dict
        The standard-models table.
    direction : {"left", "right"}, float or None
        As for :func:`blend_arm_asymmetry`: the person's walking direction in the side image
        or the share of their walks that went to the left.  A walk to the left has the left
        arm near the camera, as the table's models; a walk to the right swaps the arms, and
        a share mixes the two responses point by point.  None: both arms get the two-arm
        mean response.

    Returns
    -------
    dict or None
        ``{"left": response, "right": response}`` for :func:`asymmetry_controls`; None when
        the table has no usable response.

    Examples
    --------
    >>> table = {"motion_arm_scale": {"arm_swing_small": 0.4, "average": 1.0},
    ...          "motion": {"arm_swing_small": {"arm_swing_front_left": 80.0, "arm_swing_back_left": 20.0,
    ...                                         "arm_swing_front_right": 100.0, "arm_swing_back_right": 40.0},
    ...                     "average": {"arm_swing_front_left": 220.0, "arm_swing_back_left": 80.0,
    ...                                 "arm_swing_front_right": 200.0, "arm_swing_back_right": 80.0}}}
    >>> arm_swing_responses(table, direction="right")["left"]
    [(0.4, 140.0), (1.0, 280.0)]
    >>> arm_swing_responses(table, direction=0.5)["left"]
    [(0.4, 120.0), (1.0, 290.0)]
    """
    left_share = _left_share(direction, source="arm_swing_responses")
    left, right = arm_swing_response(table, arm="left"), arm_swing_response(table, arm="right")
    if left_share is None or left is None or right is None or [s for s, _ in left] != [s for s, _ in right]:
        mean = arm_swing_response(table)
        return None if mean is None else {"left": mean, "right": mean}

    def mixed(near, far):
        return [(s, left_share * a + (1.0 - left_share) * b) for (s, a), (_, b) in zip(near, far)]

    return {"left": mixed(left, right), "right": mixed(right, left)}


def arm_asymmetry_noise(table) -> float | None:
    """RMS arm asymmetry ``(left − right) / mean`` the measurement reads on symmetric walks.

    One walk's: the table's ``"measured_walks"`` of the motion models when it has them (its
    rows are means over several walks, which spread less than the one walk a person is
    usually measured on), else its motion rows.

    Parameters
    ----------
    table : dict
        The standard-models table: its motion models are symmetric by construction.

    Returns
    -------
    float or None
        None without at least two models with both arms measured.
    """
    rows = list(((table.get("motion") or {}).values() if isinstance(table, dict) else ()))
    walks = ((table.get("measured_walks") or {}).get("motion") if isinstance(table, dict) else None)
    if isinstance(walks, Mapping) and walks:
        rows = [walk for model_walks in walks.values() if isinstance(model_walks, (list, tuple))
                for walk in model_walks if isinstance(walk, Mapping)]
    values = []
    for row in rows:
        areas = _arm_areas(row)
        if areas is not None and sum(areas) > 0:
            values.append((areas[0] - areas[1]) / (0.5 * sum(areas)))
    if len(values) < 2:
        return None
    return float(np.sqrt(np.mean(np.square(values))))


def left_walk_share(features) -> float | None:
    """Share of a person's side-view walks that went to the left of the picture.

    1 for one walk to the left, 0 for one to the right.  Features combined from several walks
    (:func:`~gait_core.combine_walks`) whose directions differ have no
    ``walking_direction_side``; their ``details["walks"]`` then give the share (2 walks left
    and 1 right: 2/3).

    Parameters
    ----------
    features : GaitFeatures or mapping

    Returns
    -------
    float or None
        In [0, 1]; None when no walk's direction is known.

    Examples
    --------
    >>> left_walk_share({"walking_direction_side": "right"})
    0.0
    >>> walks = [{"walking_direction_side": d} for d in ("left", "right", "left", None)]
    >>> round(left_walk_share({"walking_direction_side": None, "details": {"walks": walks}}), 3)
    0.667
    """
    direction = _get(features, "walking_direction_side")
    if direction in ("left", "right"):
        return 1.0 if direction == "left" else 0.0
    details = _get(features, "details")
    walks = details.get("walks") if isinstance(details, Mapping) else None
    known = [w.get("walking_direction_side") for w in walks if isinstance(w, Mapping)] \
        if isinstance(walks, (list, tuple)) else []
    known = [d for d in known if d in ("left", "right")]
    if not known:
        return None
    return known.count("left") / len(known)


def _left_share(direction, *, source: str) -> float | None:
    """Share of walks to the left of the side image: 1 for "left", 0 for "right", a share as
    given (checked to lie in [0, 1]); None when the direction is not known."""
    if direction is None:
        return None
    if direction in ("left", "right"):
        return 1.0 if direction == "left" else 0.0
    share = _finite_number(direction, what="direction", source=source, allow_missing=False)
    if not 0.0 <= share <= 1.0:
        raise FeaturesFileError(f"direction must be 'left', 'right' or a share of walks in [0, 1], "
                                f"got {direction!r}.", source=source)
    return share


def blend_arm_asymmetry(table, motion_rates, *, direction) -> float:
    """Arm asymmetry ``(left − right) / mean`` that the blended motion itself reads.

    The standard motions are symmetric, yet each reads its near and far arm a little
    differently, and consistently so.  Mixed by the blend rates, as the blend solve mixes
    every feature, this is what a character built with equal arm scales would read.  The
    table's models walk to the left of the side
    image (the left arm near the camera); for a walk to the right the sides swap, and over
    walks both ways the difference averages out.

    Parameters
    ----------
    table : dict
        The standard-models table (its ``motion`` rows' per-arm areas).
    motion_rates : mapping of str to float
        Blend rates of the motion models (:attr:`BlendResult.rates`).
    direction : {"left", "right"}, float or None
        The person's walking direction in the side image, or the share of their walks that
        went to the left (:func:`left_walk_share`; 0.5: as many each way).  None (not
        known): 0 is returned, as no arm is known to be the near one.

    Returns
    -------
    float
        0 when no rated model has both arms measured.

    Examples
    --------
    >>> table = {"motion": {"a": {"arm_swing_front_left": 150.0, "arm_swing_back_left": 50.0,
    ...                           "arm_swing_front_right": 130.0, "arm_swing_back_right": 50.0}}}
    >>> round(blend_arm_asymmetry(table, {"a": 1.0}, direction="left"), 4)
    0.1053
    >>> round(blend_arm_asymmetry(table, {"a": 1.0}, direction="right"), 4)
    -0.1053
    >>> blend_arm_asymmetry(table, {"a": 1.0}, direction=0.5)
    0.0
    """
    left_share = _left_share(direction, source="blend_arm_asymmetry")
    if left_share is None:
        return 0.0
    rows = (table.get("motion") or {}) if isinstance(table, dict) else {}
    left = right = 0.0
    for model, rate in dict(motion_rates).items():
        areas = _arm_areas(rows.get(model) or {})
        if areas is None or not rate > 0:
            continue
        left += float(rate) * areas[0]
        right += float(rate) * areas[1]
    if not left + right > 0:
        return 0.0
    asymmetry = (left - right) / (0.5 * (left + right))
    # +0.0: a walk each way gives 0.0, not -0.0.
    return asymmetry * (2.0 * left_share - 1.0) + 0.0


def _per_arm(response) -> dict | None:
    """``{"left": response, "right": response}`` from one response for both arms or a mapping."""
    if response is None:
        return None
    if isinstance(response, Mapping):
        missing = {"left", "right"} - set(response)
        if missing:
            raise FeaturesFileError(f"arm_swing_response has no {' or '.join(sorted(missing))} arm.",
                                    source="arm_swing_response")
        return {"left": response["left"], "right": response["right"]}
    return {"left": response, "right": response}


def asymmetry_controls(features, *, reference_arm_swing: float | None = None, enabled: bool = True,
                       arm_swing_response=None, arm_asymmetry_noise: float = 0.0,
                       blend_arm_asymmetry: float = 0.0,
                       arm_scale_range: tuple[float, float] = ARM_SCALE_RANGE,
                       leg_phase_offset_range_cycles: tuple[float, float] = LEG_PHASE_OFFSET_RANGE_CYCLES,
                       ) -> AsymmetryControls:
    """Per-side arm-swing scales and left-leg phase offset that restore the person's asymmetry.

    The standard motions are symmetric, so the blend only matches the mean of the two arms;
    these controls are applied on top of the blended action.

    Parameters
    ----------
    features : GaitFeatures or mapping
        Uses ``arm_swing_{front,back}_{left,right}`` (GSV pixels), ``leg_phase_asymmetry_frames``
        and ``gait_period_frames`` (side-video frames).
    reference_arm_swing : float, optional
        Swept area of one arm (front + back, GSV pixels) in the blended model, e.g.
        ``result.reconstructed["arm_swing"]``
        of :func:`motion_blend_rates`.  Then the scales also make up for arm swing the blend
        could not reach.  Default: the person's own two-arm mean (pure asymmetry, scales
        averaging 1).
    enabled : bool, optional
        False returns the identity controls (1, 1, 0).
    arm_swing_response : sequence of (scale, area), or mapping of "left"/"right" to one, optional
        Swept area of one arm at known angle scales: one response for both arms
        (:func:`arm_swing_response` of the standard-models table) or one per arm
        (:func:`arm_swing_responses`, by which arm was near the camera).  The area grows much
        faster than the angle (the arm first has to clear the trunk), so dividing areas
        over-shoots.  Each arm's scale is the one that sweeps its target area over the one
        that sweeps its area in the blend, on its own response (the near arm's is the
        steeper).  Default: the area ratio.
    arm_asymmetry_noise : float, optional
        Spread of the measured arm asymmetry ``(left − right) / mean`` of a symmetric walker
        (:func:`arm_asymmetry_noise` of the standard-models table, whose motions are symmetric).
        The measured asymmetry ``a`` is shrunk by ``a² / (a² + noise²)`` (a Wiener gain), so
        a difference the measurement makes up on its own is not built into the character,
        while a clear one (``a`` of several times the noise) is kept.  Default 0: no shrinkage.
    blend_arm_asymmetry : float, optional
        The asymmetry the blended motion reads by itself (:func:`blend_arm_asymmetry`): only
        the person's asymmetry beyond it is shrunk and built in by the arm scales (so a
        near/far difference the blended models reproduce anyway is not built in twice).
    arm_scale_range : (float, float), optional
        Clamp of the arm scales.
    leg_phase_offset_range_cycles : (float, float), optional
        Clamp of the leg phase offset, in cycles.

    Returns
    -------
    AsymmetryControls

    Notes
    -----
    ``leg_phase_asymmetry_frames`` Δ is the left leg's DSP-to-DSP swing time minus the right
    leg's.  The two half cycles add up to the period T, so they are ``T/2 + Δ/2`` and
    ``T/2 − Δ/2``: the left heel strike comes ``Δ/2`` frames after the symmetric half cycle,
    i.e. ``offset = Δ / (2 T)`` cycles.
    """
    if not enabled:
        return AsymmetryControls(enabled=False, notes=("asymmetry transfer is switched off.",))
    low, high = arm_scale_range
    if not (0 < low <= 1 <= high):
        raise FeaturesFileError(f"arm_scale_range must satisfy 0 < low <= 1 <= high, got {arm_scale_range!r}.",
                                source="arm_scale_range")
    phase_low, phase_high = leg_phase_offset_range_cycles
    if not (-0.5 < phase_low <= 0 <= phase_high < 0.5):
        raise FeaturesFileError("leg_phase_offset_range_cycles must lie in (-0.5, 0.5) and contain 0, "
                                f"got {leg_phase_offset_range_cycles!r}.", source="leg_phase_offset_range_cycles")
    notes = []

    def num(key):
        return _number_or_none(_get(features, key), what=f"feature {key!r}", source="measured features")

    sides = {}
    for side in ("left", "right"):
        front, back = num(f"arm_swing_front_{side}"), num(f"arm_swing_back_{side}")
        sides[side] = None if front is None or back is None else front + back
    scale_left = scale_right = 1.0
    noise = _finite_number(arm_asymmetry_noise, what="arm_asymmetry_noise", source="arm_asymmetry_noise",
                           allow_missing=False)
    if noise < 0:
        raise FeaturesFileError(f"arm_asymmetry_noise must be >= 0, got {arm_asymmetry_noise!r}.",
                                source="arm_asymmetry_noise")
    blend_asym = _finite_number(blend_arm_asymmetry, what="blend_arm_asymmetry", source="blend_arm_asymmetry",
                                allow_missing=False)
    if not -2.0 < blend_asym < 2.0:
        raise FeaturesFileError(f"blend_arm_asymmetry must lie in (-2, 2), got {blend_arm_asymmetry!r}.",
                                source="blend_arm_asymmetry")
    if sides["left"] is None or sides["right"] is None:
        notes.append("arm swing of one arm was not measured; both arms keep the blended swing.")
    else:
        mean = 0.5 * (sides["left"] + sides["right"])
        targets = dict(sides)   # the areas the scaled arms of the blend should sweep
        if mean > 0 and noise > 0:
            # The person's asymmetry beyond the blend's own near/far difference is what the
            # arm scales build; that part is shrunk, the blend's own is kept as it is.
            asym = (sides["left"] - sides["right"]) / mean - blend_asym
            gain = asym ** 2 / (asym ** 2 + noise ** 2)
            if gain < 0.5:
                beyond = " beyond the blend's own" if blend_asym != 0 else ""
                notes.append(f"arm asymmetry {asym:+.2f}{beyond} is within the measurement's own spread "
                             f"({noise:.2f}); kept at {gain:.0%}.")
            total = blend_asym + gain * asym
            targets = {"left": mean * (1 + 0.5 * total), "right": mean * (1 - 0.5 * total)}
        reference = reference_arm_swing
        if reference is not None:
            reference = _finite_number(reference, what="reference_arm_swing", source="reference_arm_swing",
                                       allow_missing=False)
        if reference is None:
            reference = mean
        if not reference > 0:
            notes.append("the reference arm swing is zero; both arms keep the blended swing.")
        else:
            # Each arm of the blend: the reference swing with the blend's own near/far difference.
            blended = {"left": reference * (1 + 0.5 * blend_asym), "right": reference * (1 - 0.5 * blend_asym)}
            responses = _per_arm(arm_swing_response)
            raw = {}
            for side in sides:
                base = None if responses is None else arm_scale_for_area(blended[side], responses[side])
                if base is not None and base > 0:
                    raw[side] = arm_scale_for_area(targets[side], responses[side]) / base
                else:
                    if base is not None:
                        notes.append(f"the blend's {side} arm swing lies below the arm models' response; "
                                     "using the area ratio.")
                    raw[side] = targets[side] / blended[side]
            clamped = {side: min(high, max(low, value)) for side, value in raw.items()}
            for side in sides:
                if clamped[side] != raw[side]:
                    notes.append(f"{side} arm swing scale {raw[side]:.3g} clamped to {clamped[side]:.3g}.")
            scale_left, scale_right = clamped["left"], clamped["right"]

    offset = 0.0
    delta, period = num("leg_phase_asymmetry_frames"), num("gait_period_frames")
    if delta is None or period is None or not period > 0:
        notes.append("leg phase asymmetry or gait period was not measured; the legs stay symmetric.")
    else:
        raw_offset = delta / (2.0 * period)
        offset = min(phase_high, max(phase_low, raw_offset))
        if offset != raw_offset:
            notes.append(f"leg phase offset {raw_offset:.3g} cycles clamped to {offset:.3g}.")
    return AsymmetryControls(arm_swing_scale_left=float(scale_left), arm_swing_scale_right=float(scale_right),
                             leg_phase_offset_cycles=float(offset), enabled=True, notes=tuple(notes))
