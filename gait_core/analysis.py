"""Stages 4–8 of the measurement for one view: period, key frames, static and dynamic features.

:func:`analyse_side` and :func:`analyse_front` take a :class:`~gait_core.volume.SilhouetteVolume`
and return dataclasses holding every feature (units in the names; None where it could not be
measured, with the reason in ``warnings``) and the diagnostics a measurement sheet shows.
Both use the longest run of consecutive usable (full-body) frames of the volume; frame
numbers in the results index that run unless their name says ``source`` (then they are frame
numbers of the video, via ``volume.frame_index``).  No NaN or inf ever appears in a feature.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .camera import ViewCamera
from .dynamic_features import (ArmSwing, NearLeg, Stoop, TrunkLean, arm_passing_frames, arm_swing,
                               canonical_frames, foot_moments, front_direction, front_leg_moment, front_reach_times,
                               leg_phase_asymmetry, near_leg, stoop, trunk_lean, view_tangents, view_weights,
                               walking_velocity)
from .errors import NoPersonError
from .keyframes import (ARM_BAND, LEG_BAND, KeyPhaseFrames, head_bob, key_phase_frames,
                        second_moment_about_vertical)
from .plausibility import BACK_VS_TRUNK_DEG
from .period import GaitPeriod, estimate_gait_period, period_from_steps
from .static_features import (estimate_height, estimate_thickness, estimate_width, front_sole_rows,
                              walking_line_floor)
from .volume import SilhouetteVolume

__all__ = ["SideAnalysis", "FrontAnalysis", "analyse_side", "analyse_front"]


@dataclass
class SideAnalysis:
    """Everything measured in the side view.

    Features (None when not measurable):
    ``height_m``, ``thickness_m``, ``gait_period_frames``, ``gait_period_s``,
    ``cadence_steps_per_min``, ``speed_m_per_s``, ``step_length_m``, ``stride_length_m``,
    ``walking_direction_side`` ("left"/"right"), ``leg_phase_asymmetry_frames`` (left minus
    right swing), ``arm_swing_front_left`` / ``_front_right`` / ``_back_left`` / ``_back_right``
    (GSV pixels), ``stoop_back_slope_deg``, ``stoop_back_curvature`` (radians), ``trunk_lean_deg``
    (hip to head from vertical, forward +).

    Diagnostics: ``period`` (autocorrelation curve), ``period_source`` ("steps": the period
    refined from the front-leg reaches, :func:`~gait_core.period.period_from_steps`, else
    "autocorrelation"), ``leg_moment`` / ``arm_moment`` (T,),
    ``leg_keys`` / ``arm_keys`` (indices into the run), ``*_source`` frame numbers,
    ``leg_front_moment`` (T,) and ``leg_reach_time`` (the sub-frame DSP times the leg swings
    are timed on: the leg in front reaching farthest forward, indices into the run),
    ``near_leg`` (per-interval front leg), ``foot_moment_front`` / ``_back``, ``arm_swing``
    (per half cycle, with the swept masks), ``stoop`` (back and front lines of the SSP frame),
    ``trunk`` (the trunk lean's landmarks per frame),
    ``canonical_frames`` (the run's GSV mirrored so the walker walks left), ``height_px``
    (walking height in image pixels: head top to the walking line's floor), ``walking_height_m``
    (the same in metres, before the walking-to-standing posture ratio), ``height_floor`` (what
    the floor row came from: "camera height", "feet" or "silhouette bottom"),
    ``thickness_px``, ``speed_px_per_frame``.
    """

    source_name: str
    fps: float
    frames_used: int
    run_start: int
    frame_index: np.ndarray
    # features
    height_m: float | None = None
    thickness_m: float | None = None
    gait_period_frames: float | None = None
    gait_period_s: float | None = None
    cadence_steps_per_min: float | None = None
    speed_m_per_s: float | None = None
    step_length_m: float | None = None
    stride_length_m: float | None = None
    walking_direction_side: str | None = None
    leg_phase_asymmetry_frames: float | None = None
    arm_swing_front_left: float | None = None
    arm_swing_front_right: float | None = None
    arm_swing_back_left: float | None = None
    arm_swing_back_right: float | None = None
    stoop_back_slope_deg: float | None = None
    stoop_back_curvature: float | None = None
    trunk_lean_deg: float | None = None
    # diagnostics
    height_px: float | None = None
    walking_height_m: float | None = None
    height_floor: str | None = None
    thickness_px: float | None = None
    speed_px_per_frame: float | None = None
    period: GaitPeriod | None = None
    period_source: str | None = None
    leg_moment: np.ndarray | None = None
    arm_moment: np.ndarray | None = None
    leg_keys: KeyPhaseFrames | None = None
    arm_keys: KeyPhaseFrames | None = None
    leg_front_moment: np.ndarray | None = None
    leg_reach_time: np.ndarray | None = None
    near_leg: NearLeg | None = None
    foot_moment_front: np.ndarray | None = None
    foot_moment_back: np.ndarray | None = None
    arm_swing: ArmSwing | None = None
    stoop: Stoop | None = None
    trunk: TrunkLean | None = None
    canonical_frames: np.ndarray | None = None
    warnings: list = field(default_factory=list)

    # Source (video) frame numbers of the key frames.
    @property
    def leg_ssp_source(self) -> list[int]:
        """Video frame numbers of the legs' single-support (SSP) frames."""
        return _source(self.frame_index, self.leg_keys.ssp if self.leg_keys else [])

    @property
    def leg_dsp_source(self) -> list[int]:
        """Video frame numbers of the legs' double-support (DSP) frames."""
        return _source(self.frame_index, self.leg_keys.dsp if self.leg_keys else [])

    @property
    def arm_ssp_source(self) -> list[int]:
        """Video frame numbers of the arms' closed (SSP) frames."""
        return _source(self.frame_index, self.arm_keys.ssp if self.arm_keys else [])

    @property
    def arm_dsp_source(self) -> list[int]:
        """Video frame numbers of the arms' spread (DSP) frames."""
        return _source(self.frame_index, self.arm_keys.dsp if self.arm_keys else [])

    def feature_values(self) -> dict:
        """The side view's entries of :class:`~gait_core.features.GaitFeatures` (plain types).

        Returns
        -------
        dict
            Feature name (unit in the name) to value; None where not measured.
        """
        names = ("height_m", "thickness_m", "gait_period_s", "gait_period_frames", "cadence_steps_per_min",
                 "speed_m_per_s", "step_length_m", "stride_length_m", "arm_swing_front_left",
                 "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right",
                 "leg_phase_asymmetry_frames", "stoop_back_slope_deg", "stoop_back_curvature",
                 "trunk_lean_deg", "walking_direction_side")
        values = {name: getattr(self, name) for name in names}
        values.update(key_frames={"ssp": self.leg_ssp_source, "dsp": self.leg_dsp_source},
                      fps_side=self.fps, frames_used_side=self.frames_used)
        return values


@dataclass
class FrontAnalysis:
    """Everything measured in the front view.

    Features: ``width_m`` (arms included; ``width_to_height`` ratio times the side height),
    ``walking_direction_front`` ("toward"/"away").  Diagnostics: ``period`` (None when the
    caller gave ``period_frames``), ``period_frames`` used, ``head_bob`` (rise of the head
    above its approach trend, body heights; maxima are the SSPs), ``keys`` (indices into the run),
    ``ssp_source``, ``width_per_frame_m``.
    """

    source_name: str
    fps: float
    frames_used: int
    run_start: int
    frame_index: np.ndarray
    width_m: float | None = None
    width_to_height: float | None = None
    walking_direction_front: str | None = None
    period_frames: float | None = None
    period: GaitPeriod | None = None
    head_bob: np.ndarray | None = None
    keys: KeyPhaseFrames | None = None
    width_per_frame_m: np.ndarray | None = None
    warnings: list = field(default_factory=list)

    @property
    def ssp_source(self) -> list[int]:
        """Video frame numbers of the front view's single-support (SSP) frames."""
        return _source(self.frame_index, self.keys.ssp if self.keys else [])

    def feature_values(self) -> dict:
        """The front view's entries of :class:`~gait_core.features.GaitFeatures`.

        Returns
        -------
        dict
            ``width_m`` (None if not measured), ``walking_direction_front``, ``fps_front``,
            ``frames_used_front``.
        """
        return {"width_m": self.width_m, "walking_direction_front": self.walking_direction_front,
                "fps_front": self.fps, "frames_used_front": self.frames_used}


def _source(frame_index: np.ndarray, indices) -> list[int]:
    return [int(frame_index[int(i)]) for i in indices]


def _finite(value, name: str, warnings: list, *, positive: bool = False):
    """``float(value)`` if finite (and positive if asked), else None with a warning."""
    if value is None:
        return None
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0):
        warnings.append(f"{name} could not be measured (result {value!r}).")
        return None
    return value


def _usable_run(volume: SilhouetteVolume, view: str) -> tuple[slice, SilhouetteVolume]:
    run = volume.longest_usable_run()
    if run.stop - run.start == 0:
        if not volume.has_person.any():
            raise NoPersonError(f"no walker found in the {view} view.", source=volume.source_name,
                                hint="Check the background (chroma key) and that the person is in the picture.")
        raise NoPersonError(f"the walker is never fully inside the {view} picture (always cut by the border).",
                            source=volume.source_name,
                            hint="Move the camera back or use a wider lens so the whole body fits.")
    return run, volume.subset(run)


def analyse_side(volume: SilhouetteVolume, camera: ViewCamera) -> SideAnalysis:
    """Measure the side view: period, key frames, height, thickness, speed, asymmetry, arms, stoop.

    Parameters
    ----------
    volume : SilhouetteVolume
        Side view GSV.
    camera : ViewCamera
        Side camera (``distance_m`` to the walking line, ``focal_px``; ``fps`` overrides the
        volume's frame rate when given).

    Returns
    -------
    SideAnalysis

    Raises
    ------
    NoPersonError
        No usable full-body frame.
    WalkTooShortError
        Fewer usable consecutive frames than 1.5 gait cycles.
    """
    run, sub = _usable_run(volume, "side")
    fps = float(camera.fps or volume.fps)
    result = SideAnalysis(source_name=volume.source_name, fps=fps, frames_used=len(sub),
                          run_start=run.start, frame_index=sub.frame_index.copy())
    warnings = result.warnings
    dropped = int(volume.usable.sum()) - len(sub)
    if dropped >= max(5, 0.25 * len(sub)):  # a few flickering frames at the picture's edge are normal
        warnings.append(f"side view: used the longest run of {len(sub)} consecutive full-body frames "
                        f"(of {int(volume.usable.sum())} usable in all).")

    period = estimate_gait_period(sub.frames, fps=fps, source=volume.source_name)
    result.period = period
    if period.peak_value < 0.3:
        warnings.append(f"side view: weak periodicity (autocorrelation peak {period.peak_value:.2f}); "
                        "the period and key frames may be unreliable.")

    # Speed and direction first: the direction decides the mirroring for front/back quantities.
    velocity = walking_velocity(sub, camera=camera, fps=fps)
    result.speed_px_per_frame = _finite(velocity.px_per_frame, "speed_px_per_frame", warnings)
    result.speed_m_per_s = _finite(velocity.speed_m_per_s, "speed_m_per_s", warnings, positive=True)
    result.walking_direction_side = velocity.direction
    if velocity.direction is None:
        warnings.append("side view: the walker hardly moves across the picture; speed, step length, "
                        "walking direction, leg asymmetry, arm swing sides and stoop are not measured.")

    direction = velocity.direction or "left"
    frames = canonical_frames(sub.frames, direction=direction)
    result.canonical_frames = frames
    coverage = sub.coverage
    if coverage is not None and direction == "right":
        coverage = coverage[:, :, ::-1]   # mirrored like the frames
    result.leg_moment = second_moment_about_vertical(frames, band_top=LEG_BAND[0], band_bottom=LEG_BAND[1])
    result.arm_moment = second_moment_about_vertical(frames, band_top=ARM_BAND[0], band_bottom=ARM_BAND[1])
    result.leg_keys = key_phase_frames(result.leg_moment, period_frames=period.frames)
    result.arm_keys = key_phase_frames(result.arm_moment, period_frames=period.frames)
    # Leg swings are timed on the front leg's reach, not on the DSPs' moment maxima: those
    # alternate with the near/far leg in a pinhole view (see front_reach_times).
    result.leg_front_moment = front_leg_moment(frames)
    reach = front_reach_times(result.leg_front_moment, dsp_time=result.leg_keys.dsp_time,
                              ssp_time=result.leg_keys.ssp_time, period_frames=period.frames)
    result.leg_reach_time = reach[np.isfinite(reach)]
    # The period again, from the reaches (one a step), when the walk was too short for the
    # autocorrelation's whole-cycle refinement: there a limp biases its peak (gait_core.period).
    refined = None if period.whole_cycles else period_from_steps(reach, period_frames=period.frames)
    period_frames = period.frames if refined is None else refined
    result.period_source = "autocorrelation" if refined is None else "steps"
    result.gait_period_frames = _finite(period_frames, "gait_period_frames", warnings, positive=True)
    result.gait_period_s = _finite(period_frames / fps, "gait_period_s", warnings, positive=True)
    if result.gait_period_s:
        result.cadence_steps_per_min = 120.0 / result.gait_period_s
        if velocity.direction is not None and result.speed_m_per_s is not None:
            result.step_length_m = result.speed_m_per_s * result.gait_period_s / 2
            result.stride_length_m = result.speed_m_per_s * result.gait_period_s
    if len(result.leg_keys.ssp) == 0:
        warnings.append("side view: no single-support frame found; height and leg asymmetry not measured.")

    # The back line first: its lean enters the walking-to-standing height ratio.
    # Two readings of the back line: the stoop feature from the frames where the arms pass the
    # trunk, innermost edge over three frames (ranks the trunk's lean best); the posture ratio's
    # input from the arm SSP frames alone, the estimator STOOP_HEIGHT_LOSS_PER_DEG2 was fitted to.
    posture_back = stoop(frames, ssp_frames=result.arm_keys.ssp)
    passing = arm_passing_frames(result.arm_keys.dsp, period_frames=period.frames, n_frames=len(frames))
    back = (stoop(frames, ssp_frames=passing, line_window_frames=1, coverage=coverage) if len(passing)
            else posture_back)
    if back.slope_deg is None:
        back = posture_back
    result.stoop = back
    known_direction = velocity.direction is not None
    # The trunk's lean over every frame of the run (the arms' swing across the hip rows averages out).
    result.trunk = trunk_lean(frames) if known_direction else None
    if known_direction:
        result.trunk_lean_deg = _finite(result.trunk.lean_deg, "trunk_lean_deg", warnings)
    floor_px, floor_source, floor_warning = walking_line_floor(
        sub, camera=camera, ssp_frames=result.leg_keys.ssp, canonical=frames if known_direction else None,
        dsp_frames=result.leg_keys.dsp, period_frames=period.frames)
    if floor_warning:
        warnings.append(floor_warning)
    # The posture ratio was fitted to back lines that lean with the trunk; where the two part
    # (a bag or rucksack at the back, a strongly hunched back) the trunk's lean stands in.
    posture_lean = posture_back.slope_deg if known_direction else None
    if (posture_lean is not None and result.trunk_lean_deg is not None and back.slope_deg is not None
            and abs(back.slope_deg - result.trunk_lean_deg) > BACK_VS_TRUNK_DEG):
        posture_lean = result.trunk_lean_deg
    height = estimate_height(sub, ssp_frames=result.leg_keys.ssp, camera=camera, floor_px=floor_px,
                             floor_source=floor_source, stoop_slope_deg=posture_lean)
    result.height_floor = height.floor
    result.walking_height_m = _finite(height.walking_m, "walking_height_m", warnings, positive=True)
    result.height_m = _finite(height.value, "height_m", warnings, positive=True)
    result.height_px = _finite(height.pixels, "height_px", warnings, positive=True)
    # One gait period nearest the camera's axis, each band row's thinnest trunk (arms only add).
    thickness = estimate_thickness(sub, camera=camera, period_frames=period_frames)
    result.thickness_m = _finite(thickness.value, "thickness_m", warnings, positive=True)
    result.thickness_px = _finite(thickness.pixels, "thickness_px", warnings, positive=True)
    if thickness.value is None:
        warnings.append("side view: no usable frame shows the trunk's band; thickness not measured.")

    result.foot_moment_front, result.foot_moment_back = foot_moments(frames)
    soles = front_sole_rows(sub, canonical=frames, dsp_frames=result.leg_keys.dsp, period_frames=period.frames)
    legs = near_leg(frames, leg_ssp=result.leg_keys.ssp, direction=direction, dsp_frames=result.leg_keys.dsp,
                    front_sole_px=soles)
    result.near_leg = legs
    if legs.even_leg_is_near is None or not known_direction or len(result.leg_keys.ssp) < 2:
        if known_direction:
            warnings.append("side view: the near leg could not be told apart; leg asymmetry and arm sides "
                            "are not measured.")
        legs_for_sides = None
    else:
        legs_for_sides = legs
        if legs.cue == "foot moments" and legs.confidence < 0.02:
            warnings.append(f"side view: the near leg is barely distinguishable (confidence "
                            f"{legs.confidence:.3f}); left/right assignment may be wrong.")
        asym = leg_phase_asymmetry(result.leg_keys, legs, dsp_time=reach)
        result.leg_phase_asymmetry_frames = _finite(asym.frames, "leg_phase_asymmetry_frames", warnings)
        if asym.frames is None:
            warnings.append("side view: fewer than one swing of each leg between double-support frames; "
                            "leg asymmetry not measured.")

    # Half cycles near the image's sides weigh less: there the arms' parallax is largest.
    weights = view_weights(sub.centroid_x_px, image_width_px=sub.image_width_px, focal_px=camera.focal_px)
    # Walking left in the picture shows the walker's left side: the left arm is the near one.
    near_arm = velocity.direction
    tangents = None if near_arm is None else view_tangents(
        sub.centroid_x_px, image_width_px=sub.image_width_px, focal_px=camera.focal_px, direction=near_arm)
    swing = arm_swing(frames, arm_keys=result.arm_keys, legs=legs_for_sides, period_frames=period.frames,
                      coverage=coverage, view_weight=weights, view_tangent=tangents, near_arm=near_arm)
    result.arm_swing = swing
    for name in ("front_left", "front_right", "back_left", "back_right"):
        setattr(result, f"arm_swing_{name}", _finite(getattr(swing, name), f"arm_swing_{name}", warnings))
    if legs_for_sides is not None and not swing.half_cycles:
        warnings.append("side view: no arm half cycle (SSP to DSP) inside the walk; arm swing not measured.")

    if known_direction:
        result.stoop_back_slope_deg = _finite(back.slope_deg, "stoop_back_slope_deg", warnings)
        result.stoop_back_curvature = _finite(back.curvature_rad, "stoop_back_curvature", warnings)
    return result


def analyse_front(volume: SilhouetteVolume, *, height_m: float | None, period_frames: float | None = None,
                  fps: float | None = None) -> FrontAnalysis:
    """Measure the front view: walking direction (toward/away) and body width.

    The front camera's distance changes as the walker approaches, so no metric scale is
    used: in each front SSP frame the width of the abdomen band relative to the silhouette
    height is measured, and the (trimmed mean) ratio is multiplied by the side view's metric height.

    Front SSPs are the frames where the head is highest relative to the approach trend
    (:func:`~gait_core.keyframes.head_bob`: legs straight under the body, arms hanging),
    not minima of the second moment about the vertical axis as in the side view: seen from
    the front the limbs swing toward the camera, and that moment is dominated by the height
    normalization (a shorter silhouette at double support is scaled up) and by the arms'
    foreshortening, which put its minimum near double support instead.

    Bias to know: the feet point toward (or away from) the front camera, and the toes
    nearer the camera reach lower in the image, so the front silhouette reads about 2–4 %
    taller than the body at 3–7 m; the width comes out low by as much.

    Parameters
    ----------
    volume : SilhouetteVolume
        Front view GSV.
    height_m : float or None
        Body height from the side view, metres; None: the width is not measured.  The front
        silhouette is a walking one, so the side view's ``walking_height_m`` (head top above
        the floor while walking) is the height its width-to-height ratio belongs to; the
        standing ``height_m`` reads the width 0.6 % wider for an upright walker, 3-4 % for a
        strong stoop.
    period_frames : float, optional
        Gait period in front-view frames (e.g. from the side view when both run at the same
        frame rate); estimated from the front view itself when not given.
    fps : float, optional
        Frame rate override (e.g. ``camera.fps``).

    Returns
    -------
    FrontAnalysis

    Raises
    ------
    NoPersonError, WalkTooShortError
    """
    run, sub = _usable_run(volume, "front")
    fps = float(fps or volume.fps)
    result = FrontAnalysis(source_name=volume.source_name, fps=fps, frames_used=len(sub),
                           run_start=run.start, frame_index=sub.frame_index.copy())
    warnings = result.warnings
    result.walking_direction_front = front_direction(sub)
    if result.walking_direction_front is None:
        warnings.append("front view: the silhouette neither grows nor shrinks; walking direction unknown.")
    if period_frames is None:
        result.period = estimate_gait_period(sub.frames, fps=fps, source=volume.source_name)
        period_frames = result.period.frames
    result.period_frames = _finite(period_frames, "period_frames", warnings, positive=True)
    if result.period_frames is None:
        return result
    result.head_bob = head_bob(sub.top_px, sub.height_px)
    result.keys = key_phase_frames(-result.head_bob, period_frames=result.period_frames)
    if height_m is None:
        warnings.append("front view: no body height from the side view; width not measured.")
        return result
    width = estimate_width(sub, ssp_frames=result.keys.ssp, height_m=height_m)
    result.width_m = _finite(width.value, "width_m", warnings, positive=True)
    result.width_to_height = _finite(width.ratio, "width_to_height", warnings, positive=True)
    result.width_per_frame_m = width.per_frame
    if width.value is None:
        warnings.append("front view: no single-support frame found; width not measured.")
    return result
