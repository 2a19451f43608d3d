"""Walk cycles of the standard character, in pure numpy (no bpy).

What is here, in pipeline order:

1. **Normative joint-angle curves** (:data:`NORMATIVE_TABLES_DEG`) at % of the gait cycle,
   each turned into a short Fourier series (:func:`fit_fourier`, fitted at import time) so
   every curve is periodic with a continuous derivative.
2. **The 7 motion standard models as data** (:class:`GaitModel`, :data:`MODELS`): scales and
   offsets applied to the normative curves (arm swing, stoop, stride each large/small, plus
   the average).
3. **Joint angles -> bone rotations** (:func:`joint_angles_deg`, :func:`pose_rotations`):
   anatomical angles become per-bone rotations about *armature* axes (X = the character's
   left, the sagittal flexion axis; Y = backward; Z = up), composed down the hierarchy of
   ``blend_assets/skeleton.py``.  ``motion.py`` converts them to pose-bone quaternions via
   each bone's rest matrix.
4. **Forward kinematics** on skeleton.py's rest positions, or any :class:`RestPose` (e.g. a
   blended body read from the rig) (:func:`forward_kinematics`), and the sole contact points
   (heel, ball, toe tip) of each foot (:func:`contact_points`).
5. **Root motion from foot contact** (:func:`solve_root_motion`): the pelvis height puts the
   lowest sole point of the stance foot on the floor, and the horizontal root motion keeps
   the sole points that touch the floor from sliding.  Walking speed and step length are an
   outcome of the geometry, not an input.  Mean curves of many people do not close the
   kinematic loop of one skeleton exactly, so four small, smooth corrections make them
   consistent with rigid feet on a floor (each documented where it is made): the foot is
   laid flat in mid-stance (``_flatten_midstance_foot``, ~1-1.5 deg per joint), the stance
   leg is rotated about the ankle to halve the body's speed surges (``_regularize_speed``,
   up to ~3 deg), the trailing foot is held on the floor in pre-swing (``_preswing_ik``, up
   to ~8-10 deg at knee and ankle around 55 %), and a swinging foot is dorsiflexed where it
   would pass within 1.2 cm of the floor (``_swing_clearance``).  ``check_motion.py`` prints
   how far the animated angles end up from the tables.
6. **Foot skate** (:func:`foot_skate_m`) and the summary figures (:func:`cycle_metrics`).
7. **Blending** the phase-aligned models (:func:`mix_cycle`): per-bone quaternions are blended
   as a sign-aligned, normalized weighted sum (:func:`blend_quaternions`), then the root motion
   is solved again for the blend, so a mix never skates either.

Conventions
-----------
- Phase ``0 <= phase < 1`` over one gait cycle (stride); phase 0 = **right heel strike**.
  The left side runs half a cycle later (``asymmetry['leg_phase']`` re-times this).
- Angles in degrees at the API, radians inside.  Anatomical signs: flexion, dorsiflexion,
  adduction, forward trunk lean, anterior pelvic tilt, "right side up" pelvic obliquity and
  "right side forward" pelvic rotation are positive.
- Quaternions are ``(w, x, y, z)`` like Blender's.
- Metres, Blender world axes, Z up, walking toward -Y, left = +X (skeleton.py).

Looping root motion
-------------------
A :class:`WalkCycle` holds exactly one cycle.  Bone rotations and the ``hips`` offset are
periodic.  The ``root`` location is not: it advances by one stride per cycle along -Y.
:meth:`WalkCycle.sample` evaluates any number of cycles by adding ``stride`` per repetition,
and ``motion.py`` keys exactly one cycle (frames 0..32, frame 32 = frame 0 plus one stride)
with a Cycles F-modifier in "Repeat with Offset" mode on the root location, so a looping
action keeps walking forward without a pop.

Sources of the normative numbers
--------------------------------
All values are **approximations read by eye from published mean curves** (about +-2-3 deg);
they are not transcriptions of table entries.  The curves' key values are those the gait
literature agrees on and which the tests check:

- Hip, knee, ankle sagittal angles at natural cadence: D. A. Winter, *Biomechanics and Motor
  Control of Human Movement*, 4th ed., Wiley 2009 (ch. 1 and appendix A, joint-angle plots
  of a normal stride) and D. A. Winter, *The Biomechanics and Motor Control of Human Gait:
  Normal, Elderly and Pathological*, 2nd ed., University of Waterloo Press 1991 (ensemble
  averages, natural cadence); J. Perry & J. M. Burnfield, *Gait Analysis: Normal and
  Pathological Function*, 2nd ed., SLACK 2010, chapters "Ankle-Foot Complex", "Knee",
  "Hip" (sagittal-motion figures): hip ~+30 deg at heel strike and ~-10 deg at ~50 %;
  knee ~5 deg at heel strike, ~15-20 deg in loading response, ~5 deg in mid/terminal
  stance, ~60 deg peak at ~70-73 %; ankle ~0 deg at heel strike, ~-5..-7 deg in loading,
  ~+10 deg at ~45 %, ~-15..-20 deg at toe-off (~62 %).
- Pelvic tilt / obliquity / rotation and hip ab/adduction: M. P. Kadaba, H. K. Ramakrishnan,
  M. E. Wootten, "Measurement of lower extremity kinematics during level walking",
  J. Orthop. Res. 8(3):383-392, 1990 (mean curves; ranges ~3, ~8 and ~10 deg) and Perry &
  Burnfield ch. "Pelvis and Trunk".
- Shoulder flexion/extension and elbow flexion: M. P. Murray, S. B. Sepic, E. J. Barnard,
  "Patterns of sagittal rotation of the upper limbs in walking", Phys. Ther. 47(4):272-284,
  1967 (shoulder swing roughly +10 / -15 deg opposite to the hip, elbow ~20-40 deg).
- Metatarsophalangeal (toe) extension in push-off: Perry & Burnfield ch. "Ankle-Foot
  Complex" (toes extend as the heel rises, ~20-30 deg by toe-off); reduced here to what keeps
  the character's rigid toe segment on the floor.

The hip curve is clinical (thigh relative to a pelvis that those labs report ~10 deg
anteriorly tilted).  The character's pelvis is neutral at rest, so the thigh's angle from
vertical is ``hip - HIP_PELVIS_TILT_DEG`` (Perry & Burnfield's thigh angle: ~20 deg forward at
initial contact, ~20 deg backward in terminal stance).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from gait_core import defaults

from . import skeleton

__all__ = [
    "MODEL_NAMES",
    "MODELS",
    "GaitModel",
    "NORMATIVE_TABLES_DEG",
    "NORMATIVE_FOURIER",
    "N_HARMONICS",
    "CYCLE_FRAMES",
    "FPS",
    "HIP_PELVIS_TILT_DEG",
    "ASYMMETRY_KEYS",
    "CONTACT_POINT_NAMES",
    "CONTACT_BONES",
    "WalkCycle",
    "RestPose",
    "STANDARD_REST",
    "rest_pose_from_joints",
    "fit_fourier",
    "eval_fourier",
    "eval_fourier_derivative",
    "normative_curve_deg",
    "joint_angles_deg",
    "pose_rotations",
    "forward_kinematics",
    "contact_points",
    "landmarks",
    "solve_root_motion",
    "walk_cycle",
    "mix_cycle",
    "leg_phase_warp",
    "blended_rotations",
    "blend_quaternions",
    "foot_skate_m",
    "cycle_metrics",
    "quat_from_axis_angle",
    "quat_multiply",
    "quat_to_matrix",
]

MODEL_NAMES: tuple[str, ...] = defaults.MOTION_MODELS
CYCLE_FRAMES = 32  # frames per gait cycle of the standard actions
FPS = 30.0
HIP_PELVIS_TILT_DEG = 10.0  # clinical hip angle minus the character's thigh-from-vertical
N_HARMONICS = 8  # Fourier harmonics per curve: enough for the ankle's push-off (see tests)

# ---------------------------------------------------------------------------------------
# 1. Normative curves: (percent of cycle, degrees), right side, 0 % = right heel strike.
#    Approximations read from the published mean curves listed in the module docstring.
#    The 100 % point is implied (= the 0 % value): the Fourier fit is periodic.
# ---------------------------------------------------------------------------------------
NORMATIVE_TABLES_DEG: dict[str, tuple[tuple[float, float], ...]] = {
    # Winter 1991/2009, Perry & Burnfield 2010 (hip): flexion +.
    "hip_flexion": (
        (0, 30.0), (5, 29.5), (10, 28.0), (15, 25.0), (20, 21.0), (25, 16.5), (30, 11.5),
        (35, 6.0), (40, 1.0), (45, -3.5), (50, -7.5), (53, -9.3), (56, -10.0), (59, -8.0),
        (62, -4.0), (65, 2.5), (70, 12.5), (75, 21.5), (80, 29.0), (84, 32.8), (87, 34.0), (91, 33.5),
        (96, 31.5),
    ),
    # Winter, Perry & Burnfield (knee): flexion +.
    "knee_flexion": (
        (0, 5.0), (5, 11.0), (10, 16.0), (15, 18.5), (20, 17.0), (25, 13.0), (30, 9.0),
        (35, 6.5), (40, 5.0), (45, 6.0), (50, 10.0), (55, 19.0), (60, 32.0), (62, 38.0),
        (65, 46.0), (70, 56.5), (73, 60.0), (76, 59.0), (80, 53.0), (85, 38.0), (88, 26.0),
        (91, 14.5), (94, 7.0), (97, 4.0), (99, 4.3),
    ),
    # Winter, Perry & Burnfield (ankle-foot): dorsiflexion +.
    "ankle_dorsiflexion": (
        (0, 0.0), (3, -3.5), (7, -6.0), (10, -4.5), (15, -1.0), (20, 2.0), (25, 4.0),
        (30, 5.5), (35, 7.0), (40, 8.5), (45, 10.0), (48, 9.5), (52, 6.0), (55, 1.0),
        (58, -6.0), (62, -15.5), (65, -17.5), (68, -15.0), (72, -9.0), (76, -2.5),
        (80, 2.5), (85, 4.5), (90, 4.0), (95, 2.0),
    ),
    # Perry & Burnfield (the long toe extensors lift the toes in swing); the push-off part
    # (toes flat on the floor while the heel rises) is derived from the leg's pitch instead.
    "toe_extension_swing": (
        (0, 0.0), (50, 0.0), (62, 0.0), (68, 7.0), (74, 18.0), (78, 24.0), (83, 24.0),
        (88, 16.0), (93, 5.0), (97, 0.0),
    ),
    # Murray et al. 1967: shoulder flexion + (relative to the trunk), opposite to the hip,
    # +-12.5 deg.  Centred 4 deg further forward than read, toward the Bandai and Xia walks
    # (check_motion.py: both swing about a mean ~6 deg forward of the trunk line).
    "shoulder_flexion": (
        (0, -10.0), (5, -11.0), (10, -10.0), (20, -5.0), (30, 2.0), (40, 9.0), (50, 13.5),
        (55, 14.0), (60, 13.0), (70, 7.0), (80, 0.0), (90, -6.5),
    ),
    # Murray et al. 1967: elbow flexion +, most flexed when the arm is forward.
    "elbow_flexion": (
        (0, 20.0), (10, 20.5), (20, 23.0), (30, 27.0), (40, 32.0), (50, 36.0), (55, 37.0),
        (60, 36.0), (70, 32.0), (80, 27.0), (90, 22.5),
    ),
}

# Small curves given directly as harmonics (degrees; amplitude, phase of the peak),
# after Kadaba et al. 1990 and Perry & Burnfield ch. "Pelvis and Trunk".
#   pelvic tilt (anterior +): ~+-1 deg, twice per cycle, most anterior late in each stance.
#   pelvic obliquity (right side up +): ~+-4 deg, right side highest in right loading.
#   pelvic rotation (right side forward +): ~+-4 deg, right side forward at right heel strike.
#   thorax rotation (right shoulder forward +): ~+-3 deg, opposite to the pelvis.
#   trunk lean (forward +, dynamic part): ~+-1 deg twice per cycle, after each heel strike.
#   femur frontal tilt (distal end medial +, i.e. hip adduction minus pelvic obliquity):
#     a stance bump of ~1.3 deg that shifts the pelvis ~2 cm over the stance foot.
_HARMONIC_CURVES_DEG = {
    "pelvis_tilt": ((2, 1.0, 0.45),),
    "pelvis_obliquity": ((1, 4.0, 0.17),),
    "pelvis_rotation": ((1, 4.0, 0.0),),
    "thorax_rotation": ((1, 3.0, 0.5),),
    "trunk_lean_dynamic": ((2, 1.0, 0.12),),
}
# Femur frontal tilt (hip adduction beyond what compensates the pelvic obliquity): zero in
# both double supports (so the feet do not slide sideways against each other), a bump
# in single support, slight abduction in swing for clearance.
_FEMUR_TILT_TABLE_DEG = (
    (0, 0.0), (8, 0.0), (15, 0.55), (25, 1.2), (30, 1.3), (35, 1.2), (45, 0.55), (52, 0.0),
    (62, 0.0), (70, -0.6), (80, -0.8), (90, -0.4), (96, 0.0),
)


def fit_fourier(percent, values, *, n_harmonics: int = N_HARMONICS, smoothing: float = 1e-4):
    """Least-squares Fourier series through samples of a periodic curve.

    Parameters
    ----------
    percent : (K,) float
        Positions in % of the cycle (0..100, 100 == 0).
    values : (K,) float
        Curve values there.
    n_harmonics : int
        Number of harmonics H.
    smoothing : float
        Ridge penalty growing with the 4th power of the harmonic number (keeps the
        series from ringing between sparse samples).

    Returns
    -------
    coeffs : (2H + 1,) float
        ``[a0, a1, b1, ..., aH, bH]`` for ``a0 + sum(a_h cos(2 pi h p) + b_h sin(2 pi h p))``.
    """
    phase = np.asarray(percent, float) / 100.0
    values = np.asarray(values, float)
    design = _fourier_design(phase, n_harmonics)
    harmonic = np.repeat(np.arange(1, n_harmonics + 1), 2)
    penalty = np.concatenate([[0.0], smoothing * harmonic.astype(float) ** 4])
    lhs = design.T @ design + np.diag(penalty) * len(phase)
    return np.linalg.solve(lhs, design.T @ values)


def _fourier_design(phase, n_harmonics):
    phase = np.asarray(phase, float).reshape(-1)
    columns = [np.ones_like(phase)]
    for h in range(1, n_harmonics + 1):
        columns += [np.cos(2 * np.pi * h * phase), np.sin(2 * np.pi * h * phase)]
    return np.stack(columns, axis=1)


def eval_fourier(coeffs, phase):
    """Evaluate a Fourier series from :func:`fit_fourier` at ``phase`` (cycles, any shape)."""
    coeffs = np.asarray(coeffs, float)
    phase = np.asarray(phase, float)
    n_harmonics = (len(coeffs) - 1) // 2
    return (_fourier_design(phase, n_harmonics) @ coeffs).reshape(phase.shape)


def eval_fourier_derivative(coeffs, phase):
    """d/dphase of the series (units per cycle), same shapes as :func:`eval_fourier`."""
    coeffs = np.asarray(coeffs, float)
    phase = np.asarray(phase, float).reshape(-1)
    out = np.zeros_like(phase)
    for h in range(1, (len(coeffs) - 1) // 2 + 1):
        a, b = coeffs[2 * h - 1], coeffs[2 * h]
        w = 2 * np.pi * h
        out += w * (-a * np.sin(w * phase) + b * np.cos(w * phase))
    return out.reshape(np.shape(phase))


def _harmonic_coeffs(terms):
    n = max(h for h, _a, _p in terms)
    coeffs = np.zeros(2 * n + 1)
    for h, amplitude, peak_phase in terms:
        # amplitude * cos(2 pi h (p - peak)) = A cos(h..) cos(h peak) + A sin(..) sin(..)
        coeffs[2 * h - 1] += amplitude * math.cos(2 * math.pi * h * peak_phase)
        coeffs[2 * h] += amplitude * math.sin(2 * math.pi * h * peak_phase)
    return coeffs


def _fit_all():
    fitted = {}
    for name, table in NORMATIVE_TABLES_DEG.items():
        pct, deg = np.array(table, float).T
        fitted[name] = fit_fourier(pct, deg)
    pct, deg = np.array(_FEMUR_TILT_TABLE_DEG, float).T
    fitted["femur_tilt"] = fit_fourier(pct, deg, n_harmonics=4)
    for name, terms in _HARMONIC_CURVES_DEG.items():
        fitted[name] = _harmonic_coeffs(terms)
    return fitted


NORMATIVE_FOURIER: dict[str, np.ndarray] = _fit_all()
"""Fourier coefficients (degrees) of every normative curve, fitted at import time."""


def normative_curve_deg(name: str, phase):
    """The fitted normative curve ``name`` (a key of :data:`NORMATIVE_FOURIER`) at ``phase``."""
    return eval_fourier(NORMATIVE_FOURIER[name], phase)


# ---------------------------------------------------------------------------------------
# 2. The motion standard models as data.
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitModel:
    """How one motion standard model departs from the normative curves.

    Attributes
    ----------
    hip_scale, knee_scale, ankle_scale : float
        Sagittal leg amplitudes (the stride models): the hip curve is scaled about its cycle
        mean, the knee curve about its mid-stance minimum (the extended knee stays
        extended), the ankle curve about 0.  The average model's hip scale of 1.1 brings the
        step on this skeleton to the normative ~0.67 m at 112.5 steps/min.
    arm_scale : float
        Shoulder flexion/extension swing amplitude.
    elbow_scale : float
        Elbow flexion swing amplitude (about its mean).
    spine_lean_deg, chest_lean_deg, neck_lean_deg : float
        Forward flexion of the spine, chest (upper back) and neck bones relative to their
        parents; chest and neck flexion round the upper back.  The resulting trunk lean
        (pelvis -> neck base, from vertical; ``cycle_metrics``) is ~2.6 deg for the
        average, ~17.7 for stoop_large, ~-1.4 for stoop_small.
    gaze_keep : float
        Fraction of the head-carrying bones' pitch the head undoes to keep the gaze level.
    arm_hang : float
        Fraction of the chest's extra forward pitch (relative to the average model) the
        shoulders undo so the arms keep hanging under gravity when stooping.
    """

    hip_scale: float = 1.0
    knee_scale: float = 1.0
    ankle_scale: float = 1.0
    arm_scale: float = 1.0
    elbow_scale: float = 1.0
    spine_lean_deg: float = 2.0
    chest_lean_deg: float = 2.5
    neck_lean_deg: float = 2.0
    gaze_keep: float = 0.8
    arm_hang: float = 0.75


_AVERAGE = GaitModel(hip_scale=1.1)
MODELS: dict[str, GaitModel] = {
    "average": _AVERAGE,
    "arm_swing_large": replace(_AVERAGE, arm_scale=1.6, elbow_scale=1.6),
    "arm_swing_small": replace(_AVERAGE, arm_scale=0.4, elbow_scale=0.4),
    # Trunk lean ~18 deg with a rounded upper back (chest and neck flexed further).
    "stoop_large": replace(_AVERAGE, spine_lean_deg=14.0, chest_lean_deg=16.0, neck_lean_deg=12.0),
    # Upright to slightly extended: trunk lean ~0 deg.
    "stoop_small": replace(_AVERAGE, spine_lean_deg=-1.5, chest_lean_deg=-0.5, neck_lean_deg=0.0),
    # Step length about +-20 % (see cycle_metrics / tests).
    "stride_large": replace(_AVERAGE, hip_scale=1.38, knee_scale=1.12, ankle_scale=1.2),
    "stride_small": replace(_AVERAGE, hip_scale=0.85, knee_scale=1.0, ankle_scale=0.85),
}

ASYMMETRY_KEYS = ("leg_phase", "arm_front_L", "arm_front_R", "arm_back_L", "arm_back_R")
"""Keys of the ``asymmetry`` mapping (all optional):

- ``leg_phase``: fraction of the cycle by which the left heel strike comes *later* than
  half a cycle after the right one.  The left foot then takes ``0.5 + leg_phase`` of the
  cycle to come from behind to the front (DSP frame to DSP frame, the method's leg-phase
  asymmetry, eqs. (9)-(12)), the right foot ``0.5 - leg_phase``.  Realized as a smooth
  re-timing of the whole symmetric cycle (:func:`leg_phase_warp`), so poses, step lengths
  and foot contacts stay those of the symmetric walk.  Default 0; |leg_phase| <= 0.1.
- ``arm_front_L``/``arm_front_R``/``arm_back_L``/``arm_back_R``: scales of each arm's forward
  (flexion) and backward (extension) swing about its mean, after the method's front/back
  swept areas (eqs. (13)-(15)).  Default 1; 0..3.
"""


# ---------------------------------------------------------------------------------------
# 3. Joint angles and bone rotations.
# ---------------------------------------------------------------------------------------
def _check_asymmetry(asymmetry):
    from gait_core.errors import GaitInputError  # local: keep import light for bpy users

    values = {"leg_phase": 0.0, "arm_front_L": 1.0, "arm_front_R": 1.0, "arm_back_L": 1.0,
              "arm_back_R": 1.0}
    if asymmetry is None:
        return values
    for key, value in dict(asymmetry).items():
        if key not in values:
            raise GaitInputError(
                f"unknown key {key!r}", source="asymmetry",
                hint=f"use some of {', '.join(ASYMMETRY_KEYS)}")
        value = float(value)
        if not math.isfinite(value):
            raise GaitInputError(f"{key} is not a finite number", source="asymmetry")
        if key == "leg_phase" and abs(value) > 0.1:
            raise GaitInputError(
                f"leg_phase {value:g} is outside -0.1..0.1 (a tenth of the cycle)",
                source="asymmetry", hint="pass the left-right phase difference as a fraction of the cycle")
        if key != "leg_phase" and not 0.0 <= value <= 3.0:
            raise GaitInputError(f"{key} {value:g} is outside 0..3", source="asymmetry",
                                 hint="arm swing scales are relative to the model (1 = unchanged)")
        values[key] = value
    return values


def _scaled_about_mean(name, phase, scale):
    coeffs = NORMATIVE_FOURIER[name].copy()
    coeffs[1:] *= scale
    return eval_fourier(coeffs, phase)


def _scaled_about_floor(name, phase, scale, floor_deg):
    return floor_deg + scale * (normative_curve_deg(name, phase) - floor_deg)


def joint_angles_deg(model: GaitModel, phase, *, asymmetry: Mapping[str, float] | None = None,
                     leg_scale: float = 1.0) -> dict[str, np.ndarray]:
    """Anatomical joint angles of one model over the cycle.

    Parameters
    ----------
    model : GaitModel
    phase : (N,) float
        Phase in cycles (0 = right heel strike); any real values (periodic).
    asymmetry : mapping, optional
        See :data:`ASYMMETRY_KEYS`; only the arm keys act here (``leg_phase`` is a re-timing
        of the whole cycle, applied by :meth:`WalkCycle.sample`).
    leg_scale : float
        Extra factor on the sagittal hip and ankle amplitudes (used to reach a requested
        speed at a fixed period, see :func:`mix_cycle`).

    Returns
    -------
    dict of str -> (N,) float, degrees
        ``pelvis_tilt``, ``pelvis_obliquity``, ``pelvis_rotation``, ``thorax_rotation``,
        ``spine_lean``, ``chest_lean``, ``neck_lean``, ``head_pitch``, and per side
        (suffix ``.L``/``.R``) ``hip_flexion``, ``hip_adduction``, ``knee_flexion``,
        ``ankle_dorsiflexion``, ``toe_extension``, ``shoulder_flexion``, ``elbow_flexion``.
        Pelvis and thorax angles use the right-side sign conventions.
    """
    asym = _check_asymmetry(asymmetry)
    phase = np.asarray(phase, float)
    side_phase = {"R": phase, "L": phase - 0.5}
    out: dict[str, np.ndarray] = {}
    for name in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation", "thorax_rotation"):
        out[name] = normative_curve_deg(name, phase)
    lean_dyn = normative_curve_deg("trunk_lean_dynamic", phase)
    # The spine undoes the pelvic tilt so the trunk's lean is the model's, plus its wobble.
    out["spine_lean"] = model.spine_lean_deg + lean_dyn - out["pelvis_tilt"]
    out["chest_lean"] = np.full_like(phase, model.chest_lean_deg)
    out["neck_lean"] = np.full_like(phase, model.neck_lean_deg)
    carried = model.spine_lean_deg + model.chest_lean_deg + model.neck_lean_deg + lean_dyn
    out["head_pitch"] = -model.gaze_keep * carried
    chest_extra = (model.spine_lean_deg + model.chest_lean_deg
                   - _AVERAGE.spine_lean_deg - _AVERAGE.chest_lean_deg)

    knee_floor = float(np.min(normative_curve_deg("knee_flexion", np.linspace(0.2, 0.5, 61))))
    for side in ("R", "L"):
        p = side_phase[side]
        hip = _scaled_about_mean("hip_flexion", p, model.hip_scale * leg_scale)
        out[f"hip_flexion.{side}"] = hip
        obliquity_side = out["pelvis_obliquity"] if side == "R" else -out["pelvis_obliquity"]
        out[f"hip_adduction.{side}"] = obliquity_side + normative_curve_deg("femur_tilt", p)
        # The knee is left alone by leg_scale: its swing flexion gives the toe clearance.
        out[f"knee_flexion.{side}"] = _scaled_about_floor(
            "knee_flexion", p, model.knee_scale, knee_floor)
        out[f"ankle_dorsiflexion.{side}"] = model.ankle_scale * leg_scale ** 0.5 * \
            normative_curve_deg("ankle_dorsiflexion", p)
        _flatten_midstance_foot(out, side, p, out["pelvis_tilt"])
        hip = out[f"hip_flexion.{side}"]
        out[f"toe_extension.{side}"] = _flat_toe_extension_deg(
            p, out["pelvis_tilt"], hip, out[f"knee_flexion.{side}"],
            out[f"ankle_dorsiflexion.{side}"])

        swing = normative_curve_deg("shoulder_flexion", p)
        mean = NORMATIVE_FOURIER["shoulder_flexion"][0]
        deviation = swing - mean
        front, back = asym[f"arm_front_{side}"], asym[f"arm_back_{side}"]
        # Smoothly different scales for the forward and the backward half of the swing.
        blend = 0.5 * (1.0 + np.tanh(deviation / 2.0))
        side_scale = back + (front - back) * blend
        out[f"shoulder_flexion.{side}"] = (mean + model.arm_scale * side_scale * deviation
                                           + model.arm_hang * chest_extra)
        out[f"elbow_flexion.{side}"] = _scaled_about_mean(
            "elbow_flexion", p, model.elbow_scale * 0.5 * (front + back))
    return out


FOOT_FLAT_WINDOW = ((0.02, 0.06), (0.33, 0.43))  # mid-stance phases where the foot lies flat


def _foot_pitch_deg(pelvis_tilt, hip, knee, ankle):
    """Toes-down pitch of the foot from the floor: the sum of the sagittal rotations."""
    return pelvis_tilt - (hip - HIP_PELVIS_TILT_DEG) + knee - ankle


def _flatten_midstance_foot(angles, side, phase, pelvis_tilt):
    """Nudge hip, knee and ankle so the rigid foot lies flat in mid-stance (in place).

    The published mean curves of hip, knee and ankle are averages of different people and
    do not close the loop exactly for the character's segments: their sum leaves the foot
    pitched by a few degrees in mid-stance, which would rock the body about heel or ball
    and make its speed surge.  In :data:`FOOT_FLAT_WINDOW` a third of that pitch is taken
    off each of the three angles (changes of ~1-1.5 deg).
    """
    hip, knee, ankle = (angles[f"{k}.{side}"] for k in
                        ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"))
    pitch = _foot_pitch_deg(pelvis_tilt, hip, knee, ankle)
    # Only a toes-down pitch is taken off: toes-up is the heel rocker after heel strike.
    toes_down = 0.5 * np.logaddexp(0.0, pitch / 0.5)
    share = _smooth_window(phase, *FOOT_FLAT_WINDOW) * toes_down / 3.0
    angles[f"hip_flexion.{side}"] = hip + share
    angles[f"knee_flexion.{side}"] = knee - share
    angles[f"ankle_dorsiflexion.{side}"] = ankle + share


def _smooth_window(phase, rise, fall):
    """1 between ``rise[1]`` and ``fall[0]``, 0 outside ``rise[0]..fall[1]``, cosine ramps."""
    p = np.asarray(phase, float) % 1.0
    up = np.clip((p - rise[0]) / (rise[1] - rise[0]), 0.0, 1.0)
    down = np.clip((fall[1] - p) / (fall[1] - fall[0]), 0.0, 1.0)
    return 0.25 * (1 - np.cos(np.pi * up)) * (1 - np.cos(np.pi * down))


def _flat_toe_extension_deg(phase, pelvis_tilt, hip, knee, ankle, *, softness_deg=0.7):
    """Toe (MTP) extension that keeps the rigid toe segment flat on the floor in push-off.

    In terminal stance and pre-swing the heel rises and the foot pitches toes-down about the
    ball while the toes stay on the floor (Perry & Burnfield: MTP extension follows the heel
    rise); for the character's single toe bone that means extending the toe by the foot's
    toes-down pitch.  The pitch is the sum of the sagittal rotations down the leg; a soft
    ``max(pitch, 0)`` and a stance window (toes relax over early swing) keep it smooth.
    """
    pitch = _foot_pitch_deg(pelvis_tilt, hip, knee, ankle)
    soft = softness_deg * np.logaddexp(0.0, pitch / softness_deg)
    return (soft * _smooth_window(phase, (0.20, 0.30), (0.62, 0.74))
            + normative_curve_deg("toe_extension_swing", phase))


# ----- quaternions (w, x, y, z) ---------------------------------------------------------
def quat_from_axis_angle(axis, angle_rad):
    """Quaternions ``(..., 4)`` for rotations by ``angle_rad`` (shape ``(...)``) about a unit axis."""
    angle_rad = np.asarray(angle_rad, float)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    half = 0.5 * angle_rad
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)


def quat_multiply(a, b):
    """Hamilton product ``a * b`` of quaternion arrays ``(..., 4)`` (apply b, then a)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_to_matrix(q):
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)``."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


_X, _Y, _Z = np.eye(3)


def _rot(axis, deg):
    return quat_from_axis_angle(axis, np.radians(deg))


def pose_rotations(angles: Mapping[str, np.ndarray]) -> np.ndarray:
    """Per-bone rotations (about armature axes, relative to the parent) from joint angles.

    The rotation ``Q_b`` of bone ``b`` is applied in its parent's posed frame expressed on
    the armature's rest axes: the bone's posed orientation is ``W_b = W_parent @ Q_b`` (as
    rotations from the rest pose).  With skeleton.py's roll convention (local X ~ world +X)
    a sagittal angle is a rotation about armature X.  Signs: a positive rotation about +X
    tips an upward bone forward (toward -Y) and a downward bone backward.

    Parameters
    ----------
    angles : dict
        From :func:`joint_angles_deg`, each ``(N,)`` degrees.

    Returns
    -------
    (N, B, 4) float
        Unit quaternions ``(w, x, y, z)`` in the order of ``skeleton.BONE_NAMES``.
    """
    n = len(np.asarray(angles["pelvis_tilt"]))
    quats = np.zeros((n, len(skeleton.BONE_NAMES), 4))
    quats[..., 0] = 1.0
    index = {name: i for i, name in enumerate(skeleton.BONE_NAMES)}

    def put(bone, q):
        quats[:, index[bone]] = q

    # Pelvis: rotation (Z) of a tilted (X), oblique (Y) pelvis.
    put("hips", quat_multiply(_rot(_Z, angles["pelvis_rotation"]),
                              quat_multiply(_rot(_Y, angles["pelvis_obliquity"]),
                                            _rot(_X, angles["pelvis_tilt"]))))
    put("spine", quat_multiply(_rot(_Z, angles["thorax_rotation"] - angles["pelvis_rotation"]),
                               _rot(_X, angles["spine_lean"])))
    put("chest", _rot(_X, angles["chest_lean"]))
    put("neck", _rot(_X, angles["neck_lean"]))
    put("head", _rot(_X, angles["head_pitch"]))
    for side in ("R", "L"):
        # Mirroring in x keeps rotations about X and flips those about Y and Z.
        lateral = -1.0 if side == "R" else 1.0
        # The femur counter-rotates against the pelvis's yaw (hip internal/external
        # rotation) so the foot keeps its line of progression instead of twisting on the
        # floor in stance.
        put(f"thigh.{side}", quat_multiply(
            _rot(_Z, -angles["pelvis_rotation"]),
            quat_multiply(_rot(_X, -(angles[f"hip_flexion.{side}"] - HIP_PELVIS_TILT_DEG)),
                          _rot(_Y, lateral * angles[f"hip_adduction.{side}"]))))
        put(f"shin.{side}", _rot(_X, angles[f"knee_flexion.{side}"]))
        put(f"foot.{side}", _rot(_X, -angles[f"ankle_dorsiflexion.{side}"]))
        put(f"toe.{side}", _rot(_X, -angles[f"toe_extension.{side}"]))
        put(f"upper_arm.{side}", _rot(_X, -angles[f"shoulder_flexion.{side}"]))
        put(f"forearm.{side}", _rot(_X, -angles[f"elbow_flexion.{side}"]))
    return quats


# ---------------------------------------------------------------------------------------
# 4. Forward kinematics and contact points.
# ---------------------------------------------------------------------------------------
_PARENT_INDEX = np.array([
    -1 if skeleton.PARENTS[n] is None else skeleton.BONE_NAMES.index(skeleton.PARENTS[n])
    for n in skeleton.BONE_NAMES])
_BONE_INDEX = {name: i for i, name in enumerate(skeleton.BONE_NAMES)}
CONTACT_POINT_NAMES: tuple[str, ...] = ("heel.L", "ball.L", "tip.L", "heel.R", "ball.R", "tip.R")
CONTACT_BONES = ("foot.L", "toe.L", "toe.L", "foot.R", "toe.R", "toe.R")


@dataclass(frozen=True, eq=False)
class RestPose:
    """Rest geometry of a skeleton with skeleton.py's bones (any body proportions).

    Attributes
    ----------
    heads, tails : (B, 3) float
        Rest bone heads and tails, armature space, metres, in ``skeleton.BONE_NAMES`` order.
    contacts : (6, 3) float
        Rest positions of the sole points :data:`CONTACT_POINT_NAMES`: the heel (on the
        foot bone), and the ball and toe tip (on the toe bone, on the floor under its head
        and tail: the toe bone runs along the toes' centre line above the sole).
    """

    heads: np.ndarray
    tails: np.ndarray
    contacts: np.ndarray

    @property
    def height_m(self) -> float:
        return float(self.tails[_BONE_INDEX["head"], 2])


def rest_pose_from_joints(joints, *, heel_l=None) -> RestPose:
    """A :class:`RestPose` from ``{bone: (head_xyz, tail_xyz)}`` (metres, feet on z = 0).

    ``heel_l``: the left heel point; by default skeleton.py's heel scaled with the foot
    (its offset from the ankle grows with the foot bone's length).
    """
    heads = np.array([joints[n][0] for n in skeleton.BONE_NAMES], float)
    tails = np.array([joints[n][1] for n in skeleton.BONE_NAMES], float)
    if heel_l is None:
        std_head, std_tail = (np.array(v, float) for v in skeleton.BONES["foot.L"][1:])
        i = _BONE_INDEX["foot.L"]
        scale = np.linalg.norm(tails[i] - heads[i]) / np.linalg.norm(std_tail - std_head)
        heel_l = heads[i] + scale * (np.array(skeleton.HEEL_L, float) - std_head)
        heel_l[2] = 0.0
    heel_l = np.asarray(heel_l, float)
    heel_r = heel_l * np.array([-1.0, 1.0, 1.0])
    contacts = []
    for name, heel in (("L", heel_l), ("R", heel_r)):
        t = _BONE_INDEX[f"toe.{name}"]
        contacts += [heel, [heads[t, 0], heads[t, 1], 0.0], [tails[t, 0], tails[t, 1], 0.0]]
    return RestPose(heads, tails, np.array(contacts, float))


STANDARD_REST = rest_pose_from_joints(
    {name: (head, tail) for name, (_p, head, tail) in skeleton.BONES.items()},
    heel_l=skeleton.HEEL_L)
"""The rest pose of ``blend_assets/skeleton.py`` (1.70 m)."""


def forward_kinematics(rotations, *, root_m=None, hips_m=None, rest: RestPose = STANDARD_REST):
    """Posed bone heads, tails and orientations.

    Parameters
    ----------
    rotations : (N, B, 4) float
        From :func:`pose_rotations` (or a blend of them).
    root_m, hips_m : (N, 3) float, optional
        Armature-space translations of the ``root`` and ``hips`` bones (location channels).
    rest : RestPose
        The skeleton's proportions (default: skeleton.py's).

    Returns
    -------
    heads, tails : (N, B, 3) float, metres
    world_rot : (N, B, 3, 3) float
        Each bone's rotation from its rest orientation to its posed one (armature space).
    """
    rotations = np.asarray(rotations, float)
    n, n_bones = rotations.shape[:2]
    local = quat_to_matrix(rotations)
    world = np.empty((n, n_bones, 3, 3))
    heads = np.empty((n, n_bones, 3))
    offsets = {0: root_m, _BONE_INDEX["hips"]: hips_m}
    for b in range(n_bones):
        p = _PARENT_INDEX[b]
        if p < 0:
            world[:, b] = local[:, b]
            heads[:, b] = rest.heads[b]
        else:
            world[:, b] = world[:, p] @ local[:, b]
            heads[:, b] = heads[:, p] + world[:, p] @ (rest.heads[b] - rest.heads[p])
        extra = offsets.get(b)
        if extra is not None:
            # A bone's location channel moves it in its parent's posed frame.
            parent_rot = world[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (n, 3, 3))
            heads[:, b] += np.einsum("nij,nj->ni", parent_rot, np.asarray(extra, float))
    tails = heads + np.einsum("nbij,bj->nbi", world, rest.tails - rest.heads)
    return heads, tails, world


def contact_points(heads, world_rot, *, rest: RestPose = STANDARD_REST):
    """World positions of the sole points ``heel``, ``ball``, ``tip`` of each foot.

    Parameters
    ----------
    heads : (N, B, 3), world_rot : (N, B, 3, 3)
        From :func:`forward_kinematics`.

    Returns
    -------
    (N, 6, 3) float
        In the order of :data:`CONTACT_POINT_NAMES` (``heel.L, ball.L, tip.L, heel.R, ...``).
    """
    out = []
    for bone, point in zip(CONTACT_BONES, rest.contacts):
        b = _BONE_INDEX[bone]
        out.append(heads[:, b] + np.einsum("nij,j->ni", world_rot[:, b], point - rest.heads[b]))
    return np.stack(out, axis=1)


def landmarks(heads, tails) -> dict[str, np.ndarray]:
    """Named joint positions for comparisons with motion capture (see ``bvh.py``).

    Returns a dict of ``(N, 3)`` arrays: ``pelvis`` (hips head), ``neck`` (neck head = top of
    the chest), ``head``, and per side ``hip``, ``knee``, ``ankle``, ``toe`` (ball), ``shoulder``,
    ``elbow``, ``wrist``.
    """
    i = _BONE_INDEX
    out = {"pelvis": heads[:, i["hips"]], "neck": heads[:, i["neck"]], "head": heads[:, i["head"]]}
    for side in ("L", "R"):
        out[f"hip.{side}"] = heads[:, i[f"thigh.{side}"]]
        out[f"knee.{side}"] = heads[:, i[f"shin.{side}"]]
        out[f"ankle.{side}"] = heads[:, i[f"foot.{side}"]]
        out[f"toe.{side}"] = heads[:, i[f"toe.{side}"]]
        out[f"shoulder.{side}"] = heads[:, i[f"upper_arm.{side}"]]
        out[f"elbow.{side}"] = heads[:, i[f"forearm.{side}"]]
        out[f"wrist.{side}"] = heads[:, i[f"hand.{side}"]]
    return out


# ---------------------------------------------------------------------------------------
# 5. Root motion from foot contact.
# ---------------------------------------------------------------------------------------
STANCE_WINDOW = (-0.02, 0.65)  # phase window (per side) in which a foot may carry weight
CONTACT_BAND_M = 0.003  # sole points this close to the floor share the pinning


def _side_phase(phase, side):
    """Phase in ``side``'s own cycle (0 = its heel strike); the left runs half a cycle late."""
    return np.asarray(phase, float) - (0.0 if side == "R" else 0.5)


def _stance_mask(phase, *, starts=None, ends=None):
    """(N, 6) bool: sole points whose foot is in its stance window at ``phase``.

    ``starts``/``ends``: optional ``{side: phase}`` where that foot's window starts / ends
    instead of ``STANCE_WINDOW`` (in its own phase); ending a foot's window at the other
    foot's heel strike (~0.5) lets the leading foot alone drive the body through double
    support.
    """
    mask = np.zeros((len(np.asarray(phase)), len(CONTACT_POINT_NAMES)), bool)
    for j, name in enumerate(CONTACT_POINT_NAMES):
        side = name[-1]
        lo = STANCE_WINDOW[0] if starts is None else starts[side]
        end = STANCE_WINDOW[1] if ends is None else ends[side]
        p = (_side_phase(phase, side) - lo) % 1.0 + lo
        mask[:, j] = (p >= lo) & (p < end)
    return mask


def _geometric_heel_strikes(rotations, phase, rest):
    """Where each heel actually lands, as an offset (cycles) from its nominal strike.

    With each foot driving the body until the other's nominal strike, the landing is the
    first sample near the nominal strike where the arriving heel is the lowest sole point.
    The curves put it within about 1 % of the nominal one.
    """
    n = len(phase)
    mask = _stance_mask(phase, ends={"R": 0.5, "L": 0.5})
    heads, _tails, world = forward_kinematics(rotations, rest=rest)
    z = contact_points(heads, world, rest=rest)[..., 2]
    lowest = np.where(mask, z, np.inf).min(axis=1)
    out = {}
    for side in ("R", "L"):
        j = CONTACT_POINT_NAMES.index(f"heel.{side}")
        rel = (_side_phase(phase, side) + 0.5) % 1.0 - 0.5  # -0.5..0.5 around the strike
        near = np.nonzero((rel >= -0.04) & (rel <= 0.03))[0]
        near = near[np.argsort(rel[near])]
        landed = near[z[near, j] - lowest[near] <= PLANT_TOUCH_M]
        out[side] = float(rel[landed[0]]) if len(landed) else 0.0
    return out


PRESWING_LIFT_M = 0.05  # how far the IK target rises over pre-swing (toe-off lifts the foot)
_LEG_BONES = ("thigh", "shin", "foot", "toe")


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _x_angle(q):
    # Angle of a rotation about +X from its quaternion (pure X rotations only).
    return 2.0 * np.arctan2(q[..., 1], q[..., 0])


def _wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _preswing_ik(rotations, phase, rest):
    """Knee/ankle/toe corrections that keep the trailing foot planted in double support.

    The normative curves and the character's segment lengths do not agree exactly about
    where the trailing foot is between the other foot's heel strike and toe-off (pre-swing,
    ~50-62 % of its cycle): left alone, its toes would lift and slide by a few cm.  Here
    the body is first moved by the leading foot alone from where its heel actually lands
    (:func:`_geometric_heel_strikes`); then, for each side, the trailing ball (MTP joint)
    is held where it was at that landing (settling to toes-flat on the floor within ~3 % of
    the cycle, then rising smoothly by :data:`PRESWING_LIFT_M` from ~3 % after it: the
    toe-off) by solving the two-link shank + foot chain in the knee's hinge plane, with the
    toes kept flat; the correction fades out between 6 and 12 % after the landing.  On this
    skeleton the mean curves would lift the trailing toes right at the other heel strike;
    holding them costs up to ~8 deg of knee flexion and ~10 deg of ankle plantar flexion
    around 55 % (the push-off is shorter than the published ~12 % double support).

    Returns
    -------
    (N, 2, 4) float
        Added rotation (radians, about X) of thigh (always 0 here), shin, foot, toe for R, L.
    """
    n = len(phase)
    deltas = np.zeros((n, 2, 4))
    strikes = _geometric_heel_strikes(rotations, phase, rest)
    # Each foot carries weight from its landing until the other heel lands.
    ends = {"R": 0.5 + strikes["L"], "L": 0.5 + strikes["R"]}
    root1, hips1, stride1 = solve_root_motion(
        rotations, _stance_mask(phase, starts=strikes, ends=ends), rest=rest)
    offset = root1 + hips1  # body frame -> world (within one cycle)
    heads, _tails, world = forward_kinematics(rotations, rest=rest)
    shin0 = rest.heads[_BONE_INDEX["foot.L"]] - rest.heads[_BONE_INDEX["shin.L"]]
    foot0 = rest.heads[_BONE_INDEX["toe.L"]] - rest.heads[_BONE_INDEX["foot.L"]]
    s_y, s_z = shin0[1], shin0[2]
    f_y, f_z = foot0[1], foot0[2]
    dot_c, dot_s = s_y * f_y + s_z * f_z, s_z * f_y - s_y * f_z
    radius, phi = math.hypot(dot_c, dot_s), math.atan2(dot_s, dot_c)
    for si, side in enumerate(("R", "L")):
        i_thigh, i_shin, i_foot, i_toe = (_BONE_INDEX[f"{b}.{side}"]
                                          for b in ("thigh", "shin", "foot", "toe"))
        start = ends[side]
        since = (_side_phase(phase, side) - start) % 1.0
        k0 = int(np.argmin(since))
        # Eased in over 2 % and out over 6-12 % so the joint curves keep a continuous slope.
        weight = np.where(since < 0.3, _smoothstep(since / 0.02)
                          * (1.0 - _smoothstep((since - 0.06) / 0.06)), 0.0)
        lift = PRESWING_LIFT_M * _smoothstep((since - 0.03) / 0.06)
        active = weight > 0
        # World offsets along the double support, unwrapped across the cycle's end.
        offset_run = offset[active] - np.outer(np.nonzero(active)[0] < k0, [0.0, stride1, 0.0])
        # Held where it was at the other heel strike, settling within ~3 % of the cycle to
        # toes flat on the floor (the MTP joint at its rest height), then rising.
        settle = _smoothstep(since[active] / 0.03)
        start_world = heads[k0, i_toe] + offset[k0]
        target = start_world - offset_run
        floor_z = start_world[2] + settle * (rest.heads[i_toe, 2] - start_world[2])
        target[:, 2] = floor_z + lift[active] - offset_run[:, 2]
        thigh_rot = world[active, i_thigh]
        local = np.einsum("nji,nj->ni", thigh_rot, target - heads[active, i_shin])
        t_y, t_z = local[:, 1], local[:, 2]
        knee_now = _x_angle(rotations[active, i_shin])
        ankle_now = _x_angle(rotations[active, i_foot])
        toe_now = _x_angle(rotations[active, i_toe])
        cos_arg = (t_y ** 2 + t_z ** 2 - shin0[1:] @ shin0[1:] - foot0[1:] @ foot0[1:]) / (2 * radius)
        spread = np.arccos(np.clip(cos_arg, -1.0, 1.0))
        candidates = np.stack([phi + spread, phi - spread])
        pick = np.argmin(np.abs(_wrap(candidates - ankle_now)), axis=0)
        ankle = candidates[pick, np.arange(len(pick))]
        v_y = s_y + f_y * np.cos(ankle) - f_z * np.sin(ankle)
        v_z = s_z + f_y * np.sin(ankle) + f_z * np.cos(ankle)
        knee = np.arctan2(t_z, t_y) - np.arctan2(v_z, v_y)
        d_knee, d_ankle = _wrap(knee - knee_now), _wrap(ankle - ankle_now)
        # Toes flat: undo the foot's pitch from the floor.
        foot_rot = thigh_rot @ quat_to_matrix(quat_from_axis_angle(_X, knee + ankle))
        forward = foot_rot @ np.array([0.0, -1.0, 0.0])
        toe = -np.arctan2(-forward[:, 2], -forward[:, 1])
        d_toe = settle * _wrap(toe - toe_now)
        w = weight[active]
        deltas[active, si, 1:] = np.stack([w * d_knee, w * d_ankle, w * d_toe], axis=1)
    return deltas


SWING_CLEARANCE_M = 0.012  # lowest sole point of a swinging foot, at least (mid swing)
_SWING_WINDOW = ((0.60, 0.64), (0.90, 0.94))  # own phase where the clearance is enforced


def _swing_clearance(rotations, phase, root_m, hips_m, rest, *, iterations: int = 3):
    """Extra ankle dorsiflexion in swing where a foot would pass lower than the clearance.

    Normal feet clear the floor by ~1-2 cm in mid swing; blends with short strides (less
    hip flexion) can dip lower on this skeleton.  Where ball or toe tip of a swinging foot
    comes below :data:`SWING_CLEARANCE_M`, the foot is dorsiflexed by the shortfall over the
    point's lever arm from the ankle (smoothed over ~3 % of the cycle).  Stance is untouched,
    so the root motion stands.

    Returns
    -------
    (N, 2, 4) float
        Added X rotations (radians; only the foot's, negative = dorsiflexion).
    """
    n = len(phase)
    deltas = np.zeros((n, 2, 4))
    offsets = np.minimum(np.arange(n), n - np.arange(n)) / n  # periodic distance from 0
    kernel = np.exp(-0.5 * (offsets / 0.012) ** 2)
    kernel_f = np.fft.rfft(kernel / kernel.sum())
    for _ in range(iterations):
        current = _apply_leg_deltas(rotations, deltas)
        heads, _t, world = forward_kinematics(current, root_m=root_m, hips_m=hips_m, rest=rest)
        points = contact_points(heads, world, rest=rest)
        changed = False
        for si, side in enumerate(("R", "L")):
            window = _smooth_window(_side_phase(phase, side), *_SWING_WINDOW)
            ankle = heads[:, _BONE_INDEX[f"foot.{side}"]]
            need = np.zeros(n)
            for name in ("ball", "tip"):
                j = CONTACT_POINT_NAMES.index(f"{name}.{side}")
                lever = np.maximum(np.hypot(*(points[:, j, :2] - ankle[:, :2]).T), 0.05)
                need = np.maximum(need, (SWING_CLEARANCE_M - points[:, j, 2]) / lever)
            need = np.clip(need, 0.0, None) * window
            if need.max() <= 1e-4:
                continue
            smooth = np.fft.irfft(np.fft.rfft(need) * kernel_f, n)
            # The blur spreads the correction; scale it back up to cover the peak shortfall.
            smooth *= need.max() / max(smooth.max(), 1e-9)
            deltas[:, si, 2] -= smooth * 1.05
            changed = True
        if not changed:
            break
    return deltas


def _apply_leg_deltas(rotations, deltas):
    """Add X rotations ``deltas (N, 2, 4)`` (radians) to thigh, shin, foot, toe of R, L.

    The thigh's is applied outside its yaw-free part (in the pelvis frame, like hip flexion),
    the others inside (they are pure X rotations, so the order does not matter).
    """
    rotations = np.array(rotations, float)
    for si, side in enumerate(("R", "L")):
        for bi, bone in enumerate(_LEG_BONES):
            b = _BONE_INDEX[f"{bone}.{side}"]
            dq = quat_from_axis_angle(_X, deltas[:, si, bi])
            if bone == "thigh":
                # Q = Rz(yaw) Rx(flex) Ry(add): the extra X rotation goes after the yaw.
                m = quat_to_matrix(rotations[:, b])
                yaw = quat_from_axis_angle(_Z, np.arctan2(m[:, 1, 0], m[:, 0, 0]))
                rotations[:, b] = quat_multiply(yaw, quat_multiply(
                    dq, quat_multiply(_quat_conj(yaw), rotations[:, b])))
            else:
                rotations[:, b] = quat_multiply(rotations[:, b], dq)
    return rotations


def _quat_conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


SPEED_ITERATIONS = 3
SPEED_EVENING = 0.5  # fraction of the speed surge taken out


def _regularize_speed(rotations, phase, rest):
    """Hip/ankle corrections that even out the body's forward speed over each step.

    From one heel strike to the other, the leading (then single-stance) leg alone moves the
    body.  The mean curves leave the body slow in early stance and fast in terminal stance
    (the speed would vary about 0.5-1.8 m/s for a 1.25 m/s walk); the Bandai and Xia walks
    vary by about +-25-30 %.  Between the two heel strikes the stance leg is rotated about
    its ankle -- hip extension ``+d`` with ankle dorsiflexion ``+d``, which keeps the foot's
    orientation and so its contact -- so that the body's path moves :data:`SPEED_EVENING`
    of the way toward a cubic (Hermite) path with the same positions and speeds at the heel
    strikes.  The correction is zero at both heel strikes, which leaves step length, the
    heel-strike pose and the swing untouched; it reaches ~3 deg in mid-stance.

    Returns
    -------
    (N, 2, 4) float
        Added X rotations of thigh, shin (0), foot, toe (0) for R, L (radians).
    """
    n = len(phase)
    deltas = np.zeros((n, 2, 4))
    mask = _stance_mask(phase, ends={"R": 0.5, "L": 0.5})
    drive = {}
    for si, side in enumerate(("R", "L")):
        own_strike = 0.0 if side == "R" else 0.5
        other = 0.5 if side == "R" else 0.0
        length = (other - own_strike) % 1.0
        since = (phase - own_strike) % 1.0
        drive[side] = (since, length, int(round(own_strike * n)) % n)
    base_y = None
    for _ in range(SPEED_ITERATIONS):
        current = _apply_leg_deltas(rotations, deltas)
        root, _hips, stride = solve_root_motion(current, mask, rest=rest)
        y = np.append(root[:, 1], root[0, 1] - stride)  # (N + 1,), periodic closure
        if base_y is None:
            base_y = y.copy()
        heads, _t, _w = forward_kinematics(current, rest=rest)
        for si, side in enumerate(("R", "L")):
            since, length, k0 = drive[side]
            k1 = (k0 + int(round(length * n))) % n
            inside = since < length
            u = since[inside] / length
            # Path positions at both heel strikes, and the one-sided speeds inside the step.
            y_step = y[k0:k0 + int(round(length * n)) + 1] if k1 > k0 else \
                np.concatenate([y[k0:n], y[:k1 + 1] - stride])
            y0, y1 = y_step[0], y_step[-1]
            v0, v1 = (y_step[1] - y_step[0]) * n * length, (y_step[-1] - y_step[-2]) * n * length
            h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
            h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
            target = h00 * y0 + h10 * v0 + h01 * y1 + h11 * v1
            idx = np.nonzero(inside)[0]
            shift = np.where(idx < k0, stride, 0.0)
            target = (1 - SPEED_EVENING) * (base_y[idx] - shift) + SPEED_EVENING * target
            lag = (y[idx] - shift) - target  # > 0: the body is behind (walking toward -Y)
            leg = heads[idx, _BONE_INDEX[f"thigh.{side}"], 2] - heads[idx, _BONE_INDEX[f"foot.{side}"], 2]
            # Tapered to zero (value and slope) at both heel strikes: C1 joint curves.
            taper = _smoothstep(u / 0.1) * _smoothstep((1.0 - u) / 0.1)
            d = taper * lag / np.maximum(leg, 0.3)
            deltas[idx, si, 0] += d   # thigh rotates back (hip extension) ...
            deltas[idx, si, 2] -= d   # ... and the shank forward over the foot (dorsiflexion)
    return deltas


PLANT_TOUCH_M = 2e-4  # a sole point is planted once it reaches the floor (numerically)


def _planted(height, *, touch_m, release_m, cyclic=True):
    """(T, P) bool: a point is planted from when it comes within ``touch_m`` of the floor
    until it rises above ``release_m`` (hysteresis, so a foot skimming toward its heel
    strike does not count before it lands).  ``cyclic``: the samples are one period."""
    height = np.asarray(height, float)
    t_count = len(height)
    state = height[-1] <= touch_m if cyclic else np.zeros(height.shape[1], bool)
    out = np.zeros(height.shape, bool)
    for _ in range(2 if cyclic else 1):  # the second lap starts from the wrapped state
        for t in range(t_count):
            state = np.where(state, height[t] <= release_m, height[t] <= touch_m)
            out[t] = state
    return out


def solve_root_motion(rotations, stance, *, contact_band_m: float = CONTACT_BAND_M,
                      rest: RestPose = STANDARD_REST):
    """Root and pelvis translations that keep the planted sole points still.

    The pelvis height puts the lowest sole point of the feet in stance on the floor
    (``z = 0``).  A sole point is planted from when it reaches the floor until it rises
    above ``contact_band_m``.  Between consecutive samples, the body moves horizontally by
    minus the weighted mean displacement of the planted points, so a single planted point
    does not move at all and several planted points share any disagreement.

    Parameters
    ----------
    rotations : (N, B, 4) float
        One cycle, uniformly sampled at phases ``k / N``.
    stance : (N, 6) bool
        Which sole points (:data:`CONTACT_POINT_NAMES`) belong to a foot in stance.
    contact_band_m : float
        Height below which a stance sole point counts as planted.
    rest : RestPose
        The skeleton's proportions.

    Returns
    -------
    root_m : (N, 3) float
        ``root`` translation: ``(0, y, 0)``, ``y[0] = 0``, decreasing (walking toward -Y).
    hips_m : (N, 3) float
        ``hips`` translation: lateral sway (x, zero mean) and vertical offset (z).
    stride_m : float
        Forward advance per cycle (positive, along -Y).
    """
    rotations = np.asarray(rotations, float)
    n = len(rotations)
    heads, _tails, world = forward_kinematics(rotations, rest=rest)
    points = contact_points(heads, world, rest=rest)
    z = points[..., 2]
    lowest = np.where(stance, z, np.inf).min(axis=1)
    if not np.all(np.isfinite(lowest)):
        raise ValueError("solve_root_motion: some samples have no foot in stance")
    height = z - lowest[:, None]
    planted = _planted(np.where(stance, height, np.inf), touch_m=PLANT_TOUCH_M,
                       release_m=contact_band_m)
    weight = np.where(planted, np.clip(1.0 - height / contact_band_m, 0.0, 1.0) ** 2, 0.0)
    weight_mid = 0.5 * (weight + np.roll(weight, -1, axis=0))
    step = np.roll(points, -1, axis=0)[..., :2] - points[..., :2]
    total = weight_mid.sum(axis=1)
    total = np.where(total > 0, total, 1.0)
    body_step = -(weight_mid[..., None] * step).sum(axis=1) / total[:, None]  # (N, 2)
    path = np.concatenate([np.zeros((1, 2)), np.cumsum(body_step, axis=0)])  # (N + 1, 2)
    advance = path[-1]
    # Remove any net lateral drift (an asymmetric gait would otherwise walk in a curve).
    path[:, 0] -= np.linspace(0.0, advance[0], n + 1)
    root_m = np.zeros((n, 3))
    root_m[:, 1] = path[:n, 1]
    hips_m = np.zeros((n, 3))
    hips_m[:, 0] = path[:n, 0] - path[:n, 0].mean()
    hips_m[:, 2] = -lowest
    return root_m, hips_m, float(-advance[1])


# ---------------------------------------------------------------------------------------
# 6. Walk cycles, blending, sampling.
# ---------------------------------------------------------------------------------------
def blend_quaternions(quats, weights):
    """Weighted blend of unit quaternions: sign-aligned, normalized weighted sum.

    Each quaternion is flipped into the hemisphere of the heaviest one before summing
    (``q`` and ``-q`` are the same rotation), then the sum is normalized.  Exact for two
    equal rotations, and within a fraction of a degree of the slerp chain for the spreads
    of a walk's models (tens of degrees).

    Parameters
    ----------
    quats : (M, ..., 4) float
    weights : (M,) float, >= 0, not all zero

    Returns
    -------
    (..., 4) float
    """
    quats = np.asarray(quats, float)
    weights = np.asarray(weights, float)
    reference = quats[int(np.argmax(weights))]
    sign = np.where(np.sum(quats * reference, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    total = np.tensordot(weights, quats * sign, axes=(0, 0))
    return total / np.linalg.norm(total, axis=-1, keepdims=True)


def _normalized_rates(rates):
    from gait_core.errors import GaitInputError

    if isinstance(rates, str):
        rates = {rates: 1.0}
    rates = dict(rates)
    for name, value in rates.items():
        if name not in MODELS:
            raise GaitInputError(f"unknown motion model {name!r}", source="rates",
                                 hint=f"use some of {', '.join(MODEL_NAMES)}")
        if not math.isfinite(float(value)) or float(value) < 0:
            raise GaitInputError(f"the rate of {name!r} is {value!r}; rates must be >= 0",
                                 source="rates", hint="blend rates are in 0..1 and sum to 1")
    total = sum(float(v) for v in rates.values())
    if total <= 0:
        raise GaitInputError("all blend rates are zero", source="rates",
                             hint="give at least one model a positive rate, e.g. {'average': 1.0}")
    return {name: float(v) / total for name, v in rates.items() if float(v) > 0}


def blended_rotations(rates, phase, *, asymmetry=None, leg_scale: float = 1.0):
    """Per-bone rotations ``(N, B, 4)`` of a blend of models at ``phase`` ``(N,)``.

    ``rates``: model name -> blend rate (normalized to sum 1), or one model name.
    """
    rates = _normalized_rates(rates)
    names = list(rates)
    stack = np.stack([pose_rotations(joint_angles_deg(MODELS[m], phase, asymmetry=asymmetry,
                                                      leg_scale=leg_scale)) for m in names])
    if len(names) == 1:
        return stack[0]
    return blend_quaternions(stack, np.array([rates[m] for m in names]))


def leg_phase_warp(phase, leg_phase: float):
    """Re-timing that puts the left heel strike at ``0.5 + leg_phase``.

    ``psi = phase - k sin^2(pi phase)`` with ``k = leg_phase / cos^2(pi leg_phase)``: smooth,
    periodic, monotone for ``|leg_phase| <= 0.1``, fixes phase 0 (the right heel strike) and
    maps ``0.5 + leg_phase`` to 0.5.  Returns the symmetric cycle's phase ``psi``.
    """
    phase = np.asarray(phase, float)
    if leg_phase == 0:
        return phase
    k = leg_phase / math.cos(math.pi * leg_phase) ** 2
    return phase - k * np.sin(np.pi * phase) ** 2


@dataclass(frozen=True, eq=False)
class WalkCycle:
    """One gait cycle of a model or a blend, with its root motion.

    Attributes
    ----------
    rates : dict of str -> float
        Blend rates (sum 1) of the models it is made of.
    asymmetry : dict or None
    leg_scale : float
    phase : (N,) float
        The uniform phase grid ``k / N`` the root motion was solved on.
    rotations : (N, B, 4) float
        Per-bone rotations on that grid (see :func:`pose_rotations`), pre-swing
        corrections included.
    leg_deltas_rad : (N, 2, 4) float
        The stance corrections (X rotations of thigh, shin, foot, toe of R, L; see
        ``_regularize_speed`` and ``_preswing_ik``), radians.
    root_m, hips_m : (N, 3) float
        ``root`` and ``hips`` translations on the grid (see :func:`solve_root_motion`).
    stride_m : float
        Advance per cycle along -Y.
    rest : RestPose
        The skeleton proportions the root motion was solved for.
    """

    rates: dict
    asymmetry: dict | None
    leg_scale: float
    phase: np.ndarray
    rotations: np.ndarray
    leg_deltas_rad: np.ndarray
    root_m: np.ndarray
    hips_m: np.ndarray
    stride_m: float
    rest: RestPose = STANDARD_REST

    def sample(self, frames, *, period_frames: float):
        """Pose channels at ``frames`` (any real numbers, any number of cycles).

        Parameters
        ----------
        frames : (F,) float
            Frame numbers; frame 0 = right heel strike of the first cycle.
        period_frames : float
            Frames per cycle.

        Returns
        -------
        rotations : (F, B, 4), root_m : (F, 3), hips_m : (F, 3)
            Rotations are evaluated exactly; the translations are interpolated from the
            solved grid, with ``stride_m`` added per completed cycle.
        """
        phase = np.asarray(frames, float) / float(period_frames)
        cycles = np.floor(phase)
        frac = leg_phase_warp(phase - cycles, self.leg_phase)
        rotations = blended_rotations(self.rates, frac, asymmetry=self.asymmetry,
                                      leg_scale=self.leg_scale)
        grid = np.append(self.phase, 1.0)
        deltas = np.concatenate([self.leg_deltas_rad, self.leg_deltas_rad[:1]])
        deltas = np.stack([np.interp(frac, grid, deltas[:, s, b]) for s in range(2)
                           for b in range(4)], axis=1).reshape(len(frac), 2, 4)
        rotations = _apply_leg_deltas(rotations, deltas)
        root_y = np.append(self.root_m[:, 1], self.root_m[0, 1] - self.stride_m)
        root_m = np.zeros((len(phase), 3))
        root_m[:, 1] = np.interp(frac, grid, root_y) - cycles * self.stride_m
        hips_m = np.stack([np.interp(frac, grid, np.append(self.hips_m[:, k], self.hips_m[0, k]))
                           for k in range(3)], axis=1)
        return rotations, root_m, hips_m

    def angles_deg(self, phase) -> dict[str, np.ndarray]:
        """The joint angles actually animated at ``phase`` ``(N,)`` (cycles), in degrees.

        The rate-weighted mean of the models' :func:`joint_angles_deg` (the quaternion blend
        of single-axis rotations equals this for the sagittal angles) plus the stance and
        swing corrections (hip, knee, ankle, toe), with the leg-phase re-timing applied.
        """
        phase = np.asarray(phase, float) % 1.0
        sym = leg_phase_warp(phase, self.leg_phase)
        total: dict[str, np.ndarray] = {}
        for model, rate in self.rates.items():
            for key, value in joint_angles_deg(MODELS[model], sym, asymmetry=self.asymmetry,
                                               leg_scale=self.leg_scale).items():
                total[key] = total.get(key, 0.0) + rate * value
        grid = np.append(self.phase, 1.0)
        deltas = np.concatenate([self.leg_deltas_rad, self.leg_deltas_rad[:1]])
        for si, side in enumerate(("R", "L")):
            for bi, (key, sign) in enumerate((("hip_flexion", -1.0), ("knee_flexion", 1.0),
                                              ("ankle_dorsiflexion", -1.0),
                                              ("toe_extension", -1.0))):
                extra = np.degrees(np.interp(sym, grid, deltas[:, si, bi]))
                total[f"{key}.{side}"] = total[f"{key}.{side}"] + sign * extra
        return total

    @property
    def leg_phase(self) -> float:
        return 0.0 if self.asymmetry is None else float(self.asymmetry.get("leg_phase", 0.0))

    def world(self, frames, *, period_frames: float):
        """Posed ``heads, tails, world_rot, contacts`` at ``frames`` (see :func:`forward_kinematics`)."""
        rotations, root_m, hips_m = self.sample(frames, period_frames=period_frames)
        heads, tails, world = forward_kinematics(rotations, root_m=root_m, hips_m=hips_m,
                                                 rest=self.rest)
        return heads, tails, world, contact_points(heads, world, rest=self.rest)


def mix_cycle(rates, *, asymmetry: Mapping[str, float] | None = None, leg_scale: float = 1.0,
              speed_scale: float = 1.0, n_samples: int = 32 * 16,
              rest: RestPose | None = None) -> WalkCycle:
    """The walk cycle of a blend of the standard models, with its own root motion.

    Parameters
    ----------
    rates : mapping of str -> float, or str
        Blend rates of models in :data:`MODEL_NAMES` (normalized to sum 1), or one name.
    asymmetry : mapping, optional
        See :data:`ASYMMETRY_KEYS`.
    leg_scale : float
        Factor on the sagittal leg amplitudes (1 = as blended).
    speed_scale : float
        Wanted stride (hence speed at a given period) relative to the blend's own; reached
        by adjusting ``leg_scale`` (secant iteration), never by sliding the feet.  0.6..1.5.
    n_samples : int
        Phase samples per cycle for the root solver (a multiple of 32 keeps the standard
        actions' frames on the grid).
    rest : RestPose, optional
        The skeleton to solve the root motion for (e.g. a blended body read from the rig);
        default skeleton.py's.

    Returns
    -------
    WalkCycle
    """
    from gait_core.errors import GaitInputError

    rates = _normalized_rates(rates)
    asym = _check_asymmetry(asymmetry)
    rest = STANDARD_REST if rest is None else rest
    if not (math.isfinite(speed_scale) and 0.6 <= speed_scale <= 1.5):
        raise GaitInputError(f"speed_scale {speed_scale!r} is outside 0.6..1.5",
                             source="speed_scale",
                             hint="the stride can only be stretched so far by the leg swing")
    phase = np.arange(n_samples) / n_samples
    stance = _stance_mask(phase)

    def build(scale):
        base = blended_rotations(rates, phase, asymmetry=asym, leg_scale=scale)
        deltas = _regularize_speed(base, phase, rest)
        rot = _apply_leg_deltas(base, deltas)
        deltas = deltas + _preswing_ik(rot, phase, rest)
        rot = _apply_leg_deltas(base, deltas)
        root_m, hips_m, stride = solve_root_motion(rot, stance, rest=rest)
        deltas = deltas + _swing_clearance(rot, phase, root_m, hips_m, rest)
        rot = _apply_leg_deltas(base, deltas)
        return WalkCycle(rates, asym if asymmetry is not None else None, float(scale), phase,
                         rot, deltas, root_m, hips_m, stride, rest)

    cycle = build(leg_scale)
    if speed_scale != 1.0:
        target = speed_scale * cycle.stride_m
        a, fa = leg_scale, cycle.stride_m - target
        b = leg_scale * speed_scale
        cycle = build(b)
        fb = cycle.stride_m - target
        for _ in range(8):
            if abs(fb) < 5e-4 or fb == fa:
                break
            a, fa, b = b, fb, b - fb * (b - a) / (fb - fa)
            cycle = build(b)
            fb = cycle.stride_m - target
    return cycle


def walk_cycle(model: str, *, n_samples: int = 32 * 16, rest: RestPose | None = None) -> WalkCycle:
    """The walk cycle of one standard model (a name in :data:`MODEL_NAMES`)."""
    return mix_cycle({model: 1.0}, n_samples=n_samples, rest=rest)


# ---------------------------------------------------------------------------------------
# 7. Measurements.
# ---------------------------------------------------------------------------------------
def foot_skate_m(points, *, contact_height_m: float = 0.01, touch_height_m: float = 0.001,
                 per_point: bool = False):
    """How far sole points slide while they are planted on the floor.

    A point is planted from the sample where it comes within ``touch_height_m`` of the
    floor until it rises above ``contact_height_m`` (hysteresis: a swinging foot that only
    skims the floor, or glides in toward its heel strike, is not planted; once down, a foot
    stays planted through small rocking).  Each planted run's slide is the largest
    horizontal distance between two of its samples.  Sample at least two cycles so no
    contact is cut at the ends.

    Parameters
    ----------
    points : (T, P, 3) float
        World positions (metres, Z up) of P points over T samples.
    contact_height_m : float
        Height above which a planted point counts as lifted.
    touch_height_m : float
        Height at or below which a point counts as landed.
    per_point : bool
        Return the per-point maxima ``(P,)`` instead of the overall maximum.

    Returns
    -------
    float or (P,) float
        Metres; 0 for points that never touch.
    """
    points = np.asarray(points, float)
    out = np.zeros(points.shape[1])
    planted_all = _planted(points[..., 2], touch_m=touch_height_m,
                           release_m=contact_height_m, cyclic=False)
    for j in range(points.shape[1]):
        touching = planted_all[:, j]
        t = 0
        while t < len(touching):
            if not touching[t]:
                t += 1
                continue
            end = t
            while end < len(touching) and touching[end]:
                end += 1
            run = points[t:end, j, :2]
            if len(run) > 1:
                diff = run[:, None, :] - run[None, :, :]
                out[j] = max(out[j], float(np.sqrt((diff ** 2).sum(-1)).max()))
            t = end
    return out if per_point else float(out.max())


def _sagittal_angle_deg(vec, *, down: bool):
    # Angle from vertical in the Y-Z plane, positive toward -Y (forward).
    forward = -vec[..., 1]
    vertical = -vec[..., 2] if down else vec[..., 2]
    return np.degrees(np.arctan2(forward, vertical))


def cycle_metrics(cycle: WalkCycle, *, period_s: float = CYCLE_FRAMES / FPS,
                  samples_per_cycle: int = 128) -> dict[str, float]:
    """Summary figures of a walk cycle.

    Returns
    -------
    dict with ``stride_m``, ``step_m`` (stride / 2), ``speed_mps`` (stride / period),
    ``skate_m`` (:func:`foot_skate_m` over two cycles), ``trunk_lean_deg`` (mean angle of
    pelvis -> neck base from vertical, forward +), ``arm_swing_deg`` (peak-to-peak sagittal
    angle of the right upper arm from vertical), ``bob_m`` (peak-to-peak pelvis height),
    ``sway_m`` (peak-to-peak lateral pelvis motion), ``swing_clearance_m`` (lowest sole point
    of a swinging foot in mid swing, 68-92 % of its cycle), ``knee_swing_peak_deg``.
    """
    frames = np.arange(2 * samples_per_cycle) * 1.0
    heads, tails, world, contacts = cycle.world(frames, period_frames=samples_per_cycle)
    marks = landmarks(heads, tails)
    trunk = marks["neck"] - marks["pelvis"]
    arm = marks["elbow.R"] - marks["shoulder.R"]
    phase = (frames / samples_per_cycle) % 1.0
    sym_phase = leg_phase_warp(phase, cycle.leg_phase)
    clear = []
    for side, offset in (("R", 0.0), ("L", 0.5)):
        p = (sym_phase - offset) % 1.0
        in_swing = (p > 0.68) & (p < 0.92)
        cols = [j for j, n in enumerate(CONTACT_POINT_NAMES) if n.endswith(side)]
        clear.append(contacts[in_swing][:, cols, 2].min())
    thigh = marks["knee.R"] - marks["hip.R"]
    shank = marks["ankle.R"] - marks["knee.R"]
    knee = np.degrees(np.arccos(np.clip(
        (thigh * shank).sum(-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shank, axis=-1),
        -1, 1)))
    return {
        "stride_m": cycle.stride_m,
        "step_m": cycle.stride_m / 2,
        "speed_mps": cycle.stride_m / period_s,
        "skate_m": foot_skate_m(contacts),
        "trunk_lean_deg": float(_sagittal_angle_deg(trunk, down=False).mean()),
        "arm_swing_deg": float(np.ptp(_sagittal_angle_deg(arm, down=True))),
        "bob_m": float(np.ptp(marks["pelvis"][:, 2])),
        "sway_m": float(np.ptp(marks["pelvis"][:, 0])),
        "swing_clearance_m": float(min(clear)),
        "knee_swing_peak_deg": float(knee.max()),
    }
