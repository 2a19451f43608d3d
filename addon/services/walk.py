"""The character's walk: one action mixed from the 7 standard motions (``blend_assets.motion``).

Speed, period and step length — the decision
--------------------------------------------
A walk has three linked numbers: speed = stride / period (stride = two steps).  The
character's **period** is the measured gait period (the action is time-scaled to it; without
a measurement the standard models' 32 frames at 30 fps).  Its **stride** is not imposed:
it follows from its own legs (the rest bones after the body blend) and the blended joint
angles — ``blend_assets.motion.mix_walk_actions`` solves the root motion from the foot
contacts, so the stance foot never slides.  Imposing the measured speed on the root while the
step geometry differs would make the feet skate by the difference every step, so the **root
speed is derived** (``stride / period``) and reported next to the measured one.

To make the derived speed agree with the measurement anyway, *Match measured stride* (on by
default) asks the mixer for the measured stride: ``speed_scale = measured stride / own
stride`` enlarges or reduces the blended leg swing (hip/knee/ankle amplitudes) until the foot
contacts give that stride — still without sliding.  The blend rates already match the step
length relative to body height, so the correction is usually a few per cent; it is limited
to 0.6..1.5 (a warning says when the limit was hit).  The measured stride is
``stride_length_m``, else ``speed × period``, else ``2 × step_length_m``.

Asymmetry
---------
gait_core's ``AsymmetryControls`` (one swing scale per arm, a left-leg phase offset in
cycles) map onto the mixer's keys: ``arm_front_X = arm_back_X = arm_swing_scale_<side>``,
``leg_phase = leg_phase_offset_cycles`` (both: how much later than half a cycle the left heel
strikes).
"""
from __future__ import annotations

import math

from . import core

__all__ = ["STANDARD_PERIOD_S", "period_from_features", "measured_walk", "motion_asymmetry", "mix_walk",
           "fps_pair", "scene_fps", "SPEED_SCALE_RANGE"]

STANDARD_PERIOD_S = 32.0 / 30.0
SPEED_SCALE_RANGE = (0.6, 1.5)
PERIOD_RANGE_S = (0.5, 3.0)           # what the mixer accepts


def fps_pair(fps: float) -> tuple[int, float]:
    """Blender's ``(render.fps, render.fps_base)`` for a possibly fractional rate (29.97 -> 30, 1.001)."""
    whole = max(1, int(math.ceil(fps - 1e-9)))
    return whole, whole / float(fps)


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def _finite(value) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def period_from_features(features) -> tuple[float, str]:
    """``(period_s, where it came from)``: the measured gait period, else 120 / cadence,
    else the standard models' 32/30 s.  Values outside 0.5..3 s are not used (noted)."""
    if features is not None:
        for value, source in ((_finite(features.gait_period_s), "measured gait period"),
                              (120.0 / c if (c := _finite(features.cadence_steps_per_min)) else None,
                               "measured cadence")):
            if value is not None and PERIOD_RANGE_S[0] <= value <= PERIOD_RANGE_S[1]:
                return value, source
    return STANDARD_PERIOD_S, "standard models (no usable measured period)"


def measured_walk(features) -> dict:
    """The measured walk figures the build compares against (missing ones left out)."""
    if features is None:
        return {}
    out = {}
    for key, value in (("speed_m_per_s", features.speed_m_per_s), ("step_length_m", features.step_length_m),
                       ("stride_length_m", features.stride_length_m), ("period_s", features.gait_period_s),
                       ("height_m", features.height_m)):
        value = _finite(value)
        if value is not None:
            out[key] = value
    return out


def _wanted_stride_m(measured: dict, period_s: float) -> float | None:
    if measured.get("stride_length_m"):
        return measured["stride_length_m"]
    if measured.get("speed_m_per_s"):
        return measured["speed_m_per_s"] * period_s
    if measured.get("step_length_m"):
        return 2.0 * measured["step_length_m"]
    return None


def motion_asymmetry(controls: dict | None) -> dict | None:
    """gait_core ``AsymmetryControls.to_dict()`` -> the mixer's asymmetry mapping (None = symmetric)."""
    if not controls or not controls.get("enabled", True):
        return None
    left = float(controls.get("arm_swing_scale_left", 1.0))
    right = float(controls.get("arm_swing_scale_right", 1.0))
    phase = float(controls.get("leg_phase_offset_cycles", 0.0))
    return {"leg_phase": phase, "arm_front_L": left, "arm_back_L": left, "arm_front_R": right, "arm_back_R": right}


def _motion():
    return core.blend_assets_module("motion")


def mix_walk(scene, rig, rates: dict[str, float], *, name: str, cycles: int, period_s: float,
             asymmetry: dict | None = None, measured: dict | None = None, match_stride: bool = True,
             replace=None) -> dict:
    """Mix, time-scale and assign the character's walk action; returns its figures.

    Parameters
    ----------
    scene : bpy.types.Scene
        Its frame rate is the one the action is keyed at.
    rig : bpy.types.Object
        The character's armature, rest bones already at the blended body.
    rates : dict
        Motion blend rates (>= 0, normalized here).
    name : str
        Action name; made unique unless ``replace`` is that action (a re-mix).
    cycles : int
    period_s : float
        Gait cycle duration, seconds.
    asymmetry : dict, optional
        gait_core ``AsymmetryControls.to_dict()`` (None: symmetric).
    measured : dict, optional
        :func:`measured_walk` of the features.
    match_stride : bool
        Scale the leg swing so that the stride matches the measured one (module docstring).
    replace : bpy.types.Action, optional
        The character's current walk, replaced by the new one.

    Returns
    -------
    dict
        ``action``, ``fps``, ``period_s``, ``period_frames``, ``cycles``, ``frame_start``,
        ``frame_end``, ``stride_m``, ``step_length_m``, ``speed_m_per_s`` (the character's,
        from its foot contacts), ``measured_speed_m_per_s`` / ``measured_stride_m`` (when
        measured), ``speed_ratio`` (character / measured), ``speed_scale`` (the leg-swing
        stretch applied), ``skate_m`` (the mixer's own foot-skate figure), ``notes``.
    """
    import bpy

    from . import assets

    motion = _motion()
    gk = core.blend_assets_module("gait_kinematics")
    measured = measured or {}
    fps = scene_fps(scene)
    asym = motion_asymmetry(asymmetry)
    notes = []
    speed_scale = 1.0
    wanted = _wanted_stride_m(measured, period_s)
    library = core.blend_assets_module("motion_library").registered_motions()
    if match_stride and wanted and any(m in library and v > 0 for m, v in rates.items()):
        notes.append("a motion-library walk keeps its own stride (no stride matching for library motions yet).")
    elif match_stride and wanted:
        own = gk.mix_cycle(rates, asymmetry=asym, rest=motion.rest_pose_of(rig)).stride_m
        raw = wanted / own if own > 0 else 1.0
        low, high = SPEED_SCALE_RANGE
        speed_scale = min(high, max(low, raw))
        if speed_scale != raw:
            notes.append(f"the stride could only be stretched by {speed_scale:.2f} (wanted {raw:.2f}); "
                         "speed differs from the measurement.")
    # A re-mix reuses the name (the mixer replaces the action of that name); a new walk never
    # replaces anyone's action.
    reuse = replace is not None and replace.name == name
    target_name = name if reuse else assets.unique_name(name, kind="actions")
    action = motion.mix_walk_actions(rig, rates, name=target_name, cycles=int(cycles), period_s=float(period_s),
                                     fps=float(fps), speed_scale=float(speed_scale), asymmetry=asym)
    # The character's own walk lives as long as the character uses it (no fake user).
    action.use_fake_user = False
    motion.assign_action(rig, action)
    if replace is not None and not reuse:
        try:
            if replace.users == 0:
                bpy.data.actions.remove(replace)
        except ReferenceError:
            pass
    period_frames = float(action["gait_period_frames"])
    stride_m = float(action["gait_stride_m"])
    info = {
        "action": action.name, "fps": fps, "period_s": float(period_s), "period_frames": period_frames,
        "cycles": int(cycles), "frame_start": float(action.frame_start), "frame_end": float(action.frame_end),
        "stride_m": stride_m, "step_length_m": stride_m / 2.0, "speed_m_per_s": stride_m / float(period_s),
        "speed_scale": speed_scale, "skate_m": float(action.get("gait_skate_m", 0.0)),
        "asymmetric": asym is not None, "notes": notes,
    }
    if measured.get("speed_m_per_s"):
        info["measured_speed_m_per_s"] = measured["speed_m_per_s"]
        info["speed_ratio"] = info["speed_m_per_s"] / measured["speed_m_per_s"]
    if wanted:
        info["measured_stride_m"] = wanted
    return info
