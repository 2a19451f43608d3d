"""The standard character's body, as data: cross-section profiles of trunk, head, arms and legs,
the 4 body-shape standard models, and the joint positions that go with each of them.

Pure Python (no bpy, no numpy), shared by the generator (``blend_assets.character``) and by
anything that needs the models' skeletons without Blender (the motion generator, the asset
build's ``standard_models.json``).

How the body is described
-------------------------
The mesh is a quad cage made of *rings* (closed loops of vertices, each an elliptical or
squarer "superellipse" cross-section) that are joined into one surface:

- the **trunk column** (hips up to the top of the head): 16-vertex horizontal rings
  (:data:`TRUNK_RINGS`), centred on the body's mid-plane ``x = 0``;
- each **leg**: 12-vertex rings on the thigh and shin bones (:data:`LEG_RINGS`) and on the
  foot (:data:`SHOE_RINGS`), starting from the loop that the left or right half of the hip
  ring forms with three crotch vertices (:data:`CROTCH_POINTS`);
- each **arm**: 12-vertex rings on the arm bones (:data:`ARM_RINGS`), starting from the
  "armhole" loop cut into the trunk between the armpit and shoulder rings (:data:`ARMHOLE`);
- the ends (top of the head, finger tips, toes) are closed by quad grids (:data:`CAPS`);
- single-vertex offsets make the nose and ears (:data:`BUMPS`).

A ring is ``(half_width_m, front_m, back_m, exponent)``: its half extent to the body's side
(world X for every ring here), to its front and to its back, and the superellipse exponent
(2 = ellipse, larger = boxier).  For limb rings "front" is world -Y (the direction the body
faces); on the foot the tube turns forward, so its "front" turns to world +Z (the instep).

All lengths are for the 1.70 m *Basis* body; :func:`model_scales` says how each standard
model rescales them.

The standard models (decisions, documented)
-------------------------------------------
``tall`` = 1.90 m and ``short`` = 1.50 m overall height (``s = H / 1.70``); ``large`` / ``small``
= +20 % / -20 % body size.  For a model of height scale ``s`` and size ``g``:

- every height (z of every ring and joint) is multiplied by ``s``: segment lengths keep the
  Drillis & Contini proportions of ``blend_assets.skeleton``;
- every breadth and depth (x, y) is multiplied by ``k = 1 + BREADTH_PER_HEIGHT * (s - 1)``:
  a tall person is broader too, but only half as much as a uniformly scaled one (so the
  tall models are slimmer and the short ones stockier than scaled copies);
- body size multiplies the cross-section radii by ``1 + gain * (g - 1)``, with ``gain`` per
  body region (:data:`SIZE_GAIN`): trunk (hips, abdomen, chest) 1.0, i.e. +-20 % width and
  thickness; shoulders 0.5; neck 0.5; arms and legs 0.5 (+-10 % girth); head 0.15; feet 0.1;
- so that the arms still hang clear of a wider trunk, body size also moves the arms sideways
  (:data:`ARM_SHIFT_PER_SIZE_M`: the shoulder joint by 0.10 m and the elbow and everything
  below it by 0.17 m per unit of ``g - 1``, i.e. +-2.0 / +-3.4 cm for +-20 %), and spreads the
  legs by :data:`LEG_SHIFT_PER_SIZE_M` (+-0.8 cm), as thicker thighs need.

Every position is therefore bilinear in ``(s, g)``; the Basis (1.70 m, size 1) is the average
of the four models, and the linear blend ``sum_i rate_i * model_i`` with rates summing to 1 is
exactly what Blender's relative shape keys give when their values are the rates.  The joint
positions blend the same way (:func:`joint_positions_for_rates`), so the armature can follow
the blended body.

Rest-pose joints: the Basis model uses ``blend_assets.skeleton.BONES`` unchanged.  The
generator refits each model's mesh vertically (an affine map of z, at most ~4 mm) so that the
*subdivided* surface spans exactly z = 0 .. height; the joints are not refit.

Measured on the evaluated mesh (``character.measure_mesh``; width = front silhouette incl.
arms, abdomen band 0.33-0.55 H below the top):

===========  ======  =======  ===========
model        H (m)   W (m)    D (m)
===========  ======  =======  ===========
Basis        1.700   0.409    0.186
tall_large   1.900   0.503    0.234
tall_small   1.900   0.365    0.160
short_large  1.500   0.446    0.207
short_small  1.500   0.324    0.142
===========  ======  =======  ===========
"""
from __future__ import annotations

import math

from gait_core import defaults
from gait_core.errors import GaitInputError

from . import skeleton

__all__ = [
    "MODEL_NAMES", "BODY_MODELS", "BASIS_MODEL", "BodyModel", "BREADTH_PER_HEIGHT", "SIZE_GAIN",
    "ARM_SHIFT_PER_SIZE_M", "LEG_SHIFT_PER_SIZE_M", "TRUNK_RING_VERTS", "LIMB_RING_VERTS",
    "TRUNK_RINGS", "ARMHOLE", "CROTCH_POINTS", "ARM_RINGS", "LEG_RINGS", "SHOE_RINGS", "CAPS",
    "DELTOID", "BUMPS", "HAIR", "MATERIALS", "MATERIALS_RIGHT", "ARM_RING_START_DEG", "WEIGHT_CHAINS", "WEIGHT_SMOOTHING",
    "SUBDIVISION_LEVELS", "model_scales", "model_joints", "model_heel",
    "joint_positions_for_rates", "validate_rates",
]

# -- the standard models --------------------------------------------------------------------


class BodyModel(tuple):
    """``(height_m, size)``: overall height in metres and body size (1 = Basis)."""

    __slots__ = ()

    def __new__(cls, height_m: float, size: float):
        return super().__new__(cls, (float(height_m), float(size)))

    @property
    def height_m(self) -> float:
        return self[0]

    @property
    def size(self) -> float:
        return self[1]


MODEL_NAMES: tuple[str, ...] = defaults.BODY_MODELS
BASIS_MODEL = BodyModel(skeleton.REST_HEIGHT_M, 1.0)
BODY_MODELS: dict[str, BodyModel] = {
    "tall_large": BodyModel(1.90, 1.20),
    "tall_small": BodyModel(1.90, 0.80),
    "short_large": BodyModel(1.50, 1.20),
    "short_small": BodyModel(1.50, 0.80),
}

# Breadths grow by half the relative height change (k = 1 + 0.5 (s - 1)).
BREADTH_PER_HEIGHT = 0.5
# Cross-section radius gain per unit of (size - 1), by body region.
SIZE_GAIN = {"trunk": 1.0, "shoulder": 0.5, "neck": 0.5, "head": 0.15, "limb": 0.5, "foot": 0.1}
# Sideways shift of the arm joints per unit of (size - 1), metres (outward on each side).
ARM_SHIFT_PER_SIZE_M = {"shoulder": 0.10, "elbow": 0.17}
# Sideways shift of every leg joint per unit of (size - 1), metres.
LEG_SHIFT_PER_SIZE_M = 0.04

# Subdivision Surface levels of the mesh (viewport, render).  The cage has ~1000 vertices.
SUBDIVISION_LEVELS = (1, 1)

# -- the body profile (Basis, 1.70 m, left side for limbs) ------------------------------------

TRUNK_RING_VERTS = 16   # vertex i at angle 22.5° * i from the front (-Y), toward the left (+X)
LIMB_RING_VERTS = 12

# Trunk column, bottom to top: name, z_m, (half_width_m, front_m, back_m, exponent), size-gain
# region, material of the band from the ring below up to this ring.  Front/back are measured
# from the spine's plane y = 0.  Girths after adult male anthropometry for 1.70 m, slimmed at
# the chest so that the hanging arms clear the trunk.
TRUNK_RINGS = (
    ("hip",       0.860, (0.160, 0.087, 0.118, 2.4), "trunk", None),
    ("pelvis",    0.930, (0.157, 0.092, 0.108, 2.4), "trunk", "trousers"),
    ("belt",      0.990, (0.145, 0.097, 0.094, 2.3), "trunk", "trousers"),
    ("waist",     1.060, (0.132, 0.102, 0.088, 2.2), "trunk", "shirt"),
    ("abdomen",   1.130, (0.131, 0.108, 0.090, 2.2), "trunk", "shirt"),
    ("chest_low", 1.200, (0.132, 0.117, 0.097, 2.2), "trunk", "shirt"),
    ("armpit",    1.270, (0.138, 0.120, 0.100, 2.2), "trunk", "shirt"),
    ("chest_top", 1.335, (0.150, 0.110, 0.097, 2.2), "trunk", "shirt"),
    ("shoulder",  1.405, (0.185, 0.076, 0.078, 2.0), "shoulder", "shirt"),
    ("collar",    1.440, (0.094, 0.056, 0.066, 2.0), "neck", "shirt"),
    ("neck",      1.465, (0.056, 0.050, 0.056, 2.0), "neck", "skin"),
    ("throat",    1.482, (0.058, 0.054, 0.055, 2.0), "head", "skin"),
    ("chin",      1.493, (0.062, 0.096, 0.056, 2.0), "head", "skin"),
    ("mouth",     1.530, (0.070, 0.104, 0.072, 2.0), "head", "skin"),
    ("nose",      1.565, (0.075, 0.101, 0.082, 2.0), "head", "skin"),
    ("eyes",      1.600, (0.078, 0.097, 0.088, 2.0), "head", "skin"),
    ("brow",      1.635, (0.079, 0.100, 0.090, 2.0), "head", "skin"),
    ("temple",    1.668, (0.073, 0.090, 0.085, 2.0), "head", "hair"),
    ("crown",     1.692, (0.055, 0.067, 0.065, 2.0), "head", "hair"),
)
# Nose and ears: extra (outward, forward) offset in metres of single trunk-ring vertices,
# ``(ring name, vertex index 0..15)``; vertex 0 is the front, 4 the left side, 12 the right.
BUMPS = {
    ("nose", 0): (0.0, 0.028), ("eyes", 0): (0.0, 0.010),
    ("nose", 4): (0.014, -0.012), ("nose", 12): (0.014, -0.012),
    ("eyes", 4): (0.012, -0.016), ("eyes", 12): (0.012, -0.016),
}
# Hair: every face above the "brow" ring, and the back (faces between ring vertices 5..11 of 16)
# above the "nose" ring: a short haircut that shows which way the head faces.
HAIR = {"from_ring": "brow", "back_from_ring": "nose", "back_vertices": (5, 11)}

# The armhole: the trunk faces between these rings and ring columns are removed; their
# boundary loop (12 vertices) starts the arm.  Columns are left-side ring indices; the right
# armhole is the mirror image (index i -> 16 - i).
ARMHOLE = {"rings": ("armpit", "chest_top", "shoulder"), "columns": (2, 6)}

# Crotch: three mid-plane vertices (y_m, z_m) from front to back that close the hip ring's
# two halves into the two leg loops.
CROTCH_POINTS = ((-0.055, 0.815), (0.000, 0.795), (0.055, 0.812))

# The shoulder's roundness: one ring between the armhole loop and the first arm ring, at the
# midpoint of each pair, pushed out from the upper-arm axis to at least this radius (m).
# Only arm-ring vertices in this index range (front-outside .. back-outside) are pushed.
DELTOID = {"radius_m": 0.052, "blend": 0.5, "vertices": (1, 5)}

# Arm rings on the arm bones: bone, fraction along it, (half_width, front, back, exponent),
# material of the band ending at this ring.  The hand hangs palm inward (thin in x).
ARM_RINGS = (
    ("upper_arm", 0.50, (0.045, 0.047, 0.047, 2.0), "shirt"),
    ("upper_arm", 0.72, (0.043, 0.045, 0.045, 2.0), "shirt"),
    ("upper_arm", 0.80, (0.047, 0.049, 0.049, 2.0), "shirt"),       # sleeve hem
    ("upper_arm", 0.83, (0.038, 0.040, 0.040, 2.0), "shirt"),
    ("forearm", 0.00, (0.036, 0.036, 0.040, 2.0), "skin"),          # elbow
    ("forearm", 0.25, (0.037, 0.038, 0.038, 2.0), "skin"),
    ("forearm", 0.65, (0.030, 0.032, 0.031, 2.0), "skin"),
    ("forearm", 0.88, (0.023, 0.029, 0.028, 2.0), "skin"),
    ("forearm", 0.97, (0.025, 0.031, 0.030, 2.0), "band_left"),     # wristband (left only)
    ("hand", 0.08, (0.021, 0.030, 0.028, 2.0), "band_left"),
    ("hand", 0.35, (0.017, 0.048, 0.042, 2.6), "skin"),             # palm, thumb in front
    ("hand", 0.62, (0.015, 0.045, 0.039, 2.6), "skin"),             # knuckles
    ("hand", 0.86, (0.012, 0.039, 0.033, 2.4), "skin"),             # fingers
)
# Angle (degrees, from the front toward the outside) of the first arm-ring vertex.
ARM_RING_START_DEG = 15.0

# Leg rings on the leg bones (as ARM_RINGS); trousers down to the ankle.
LEG_RINGS = (
    ("thigh", 0.29, (0.080, 0.078, 0.085, 2.0), "trousers"),
    ("thigh", 0.52, (0.071, 0.074, 0.072, 2.0), "trousers"),
    ("thigh", 0.76, (0.061, 0.064, 0.060, 2.0), "trousers"),
    ("thigh", 0.93, (0.055, 0.060, 0.053, 2.0), "trousers"),
    ("shin", 0.08, (0.053, 0.057, 0.054, 2.0), "trousers"),         # knee
    ("shin", 0.30, (0.054, 0.053, 0.064, 2.0), "trousers"),         # calf
    ("shin", 0.55, (0.050, 0.050, 0.056, 2.0), "trousers"),
    ("shin", 0.80, (0.048, 0.049, 0.052, 2.0), "trousers"),
    ("shin", 0.91, (0.049, 0.050, 0.053, 2.0), "trousers"),         # trouser hem
)
# Shoe rings, heel to toe: centre (y_m, z_m) relative to the ankle (foot bone head), the tube
# direction (dy, dz), ring, material.  The tube turns from straight down (collar) to forward.
SHOE_RINGS = (
    ((0.002, 0.016), (0.0, -1.0), (0.042, 0.045, 0.049, 2.2), "trousers"),   # collar
    ((-0.020, -0.012), (-1.0, -1.0), (0.047, 0.050, 0.076, 2.6), "shoe_left"),  # heel
    ((-0.075, -0.026), (-1.0, 0.0), (0.049, 0.042, 0.040, 3.0), "shoe_left"),
    ((-0.140, -0.035), (-1.0, 0.0), (0.052, 0.030, 0.031, 3.0), "shoe_left"),  # ball
    ((-0.188, -0.040), (-1.0, 0.15), (0.046, 0.022, 0.026, 3.0), "shoe_left"),
)

# End caps: quad grid (faces across, faces along) closing a ring; dome height (m) along the
# part's outward direction; index of the ring vertex at the grid's first corner.
CAPS = {
    "head": {"grid": (4, 4), "dome_m": 0.012, "corner": 2, "material": "hair"},
    "hand": {"grid": (3, 3), "dome_m": 0.018, "corner": 1, "material": "skin"},
    "toe": {"grid": (3, 3), "dome_m": 0.022, "corner": 0, "material": "shoe_left"},
}

# Viewport / render colours (linear RGBA).  No green: the studio keys on chroma green.
# "*_left" materials are used on the left side only (the right side uses the base name).
MATERIALS = {
    "skin": (0.80, 0.55, 0.42, 1.0),
    "hair": (0.10, 0.06, 0.04, 1.0),
    "shirt": (0.12, 0.25, 0.65, 1.0),
    "trousers": (0.16, 0.15, 0.19, 1.0),
    "shoe": (0.06, 0.06, 0.06, 1.0),
    "shoe_left": (0.70, 0.08, 0.06, 1.0),
    "band_left": (0.95, 0.65, 0.05, 1.0),
}
MATERIALS_RIGHT = {"shoe_left": "shoe", "band_left": "skin"}

# Skin weights: each vertex follows the bone chain of its body part, with smooth blends
# (half-widths in metres at 1.70 m) across the chain's joints; then WEIGHT_SMOOTHING rounds
# of averaging with the mesh neighbours blend the parts at hips, shoulders and neck.
WEIGHT_CHAINS = {
    "trunk": (("hips", "spine", "chest", "neck", "head"), (0.04, 0.05, 0.03, 0.03)),
    "shoulder": (("shoulder",), ()),
    "arm": (("upper_arm", "forearm", "hand"), (0.035, 0.02)),
    "leg": (("thigh", "shin", "foot", "toe"), (0.04, 0.025, 0.02)),
}
WEIGHT_SMOOTHING = {"rounds": 2, "keep": 0.5, "max_influences": 4}

# -- model math -------------------------------------------------------------------------------


def model_scales(model: BodyModel) -> dict[str, float]:
    """Scale factors of one body model.

    Returns
    -------
    dict
        ``height`` (z factor ``s``), ``breadth`` (x/y factor ``k``) and ``size_<region>``
        (cross-section factor per :data:`SIZE_GAIN` region), all dimensionless.
    """
    s = model.height_m / skeleton.REST_HEIGHT_M
    scales = {"height": s, "breadth": 1.0 + BREADTH_PER_HEIGHT * (s - 1.0)}
    for region, gain in SIZE_GAIN.items():
        scales["size_" + region] = 1.0 + gain * (model.size - 1.0)
    return scales


def _shift_x(name: str, which: str, model: BodyModel) -> float:
    """Outward x shift (m, before scaling) of one end (``"head"``/``"tail"``) of a bone."""
    side = 1.0 if name.endswith(".L") else -1.0 if name.endswith(".R") else 0.0
    base = name[:-2] if side else name
    dg = model.size - 1.0
    if base in ("thigh", "shin", "foot", "toe"):
        return side * LEG_SHIFT_PER_SIZE_M * dg
    if base == "shoulder" and which == "tail" or base == "upper_arm" and which == "head":
        return side * ARM_SHIFT_PER_SIZE_M["shoulder"] * dg
    if base in ("upper_arm", "forearm", "hand"):
        return side * ARM_SHIFT_PER_SIZE_M["elbow"] * dg
    return 0.0


def _scale_point(point, dx: float, scales: dict[str, float]) -> tuple[float, float, float]:
    x, y, z = point
    return ((x + dx) * scales["breadth"], y * scales["breadth"], z * scales["height"])


def model_joints(model: BodyModel) -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Rest-pose bone heads and tails of one body model.

    Parameters
    ----------
    model : BodyModel
        E.g. ``BODY_MODELS["tall_large"]`` or ``BASIS_MODEL``.

    Returns
    -------
    dict
        ``{bone_name: (head_xyz_m, tail_xyz_m)}`` for every bone of
        ``blend_assets.skeleton.BONES``, in world metres (feet on z = 0).
    """
    scales = model_scales(model)
    joints = {}
    for name, (_parent, head, tail) in skeleton.BONES.items():
        joints[name] = (_scale_point(head, _shift_x(name, "head", model), scales),
                        _scale_point(tail, _shift_x(name, "tail", model), scales))
    return joints


def model_heel(model: BodyModel, side: str = "L") -> tuple[float, float, float]:
    """Heel contact point (on the floor, behind the ankle) of one model, metres."""
    x, y, z = skeleton.HEEL_L
    sign = 1.0 if side == "L" else -1.0
    scales = model_scales(model)
    return _scale_point((sign * x, y, z), sign * LEG_SHIFT_PER_SIZE_M * (model.size - 1.0), scales)


def validate_rates(rates, *, source: str = "rates") -> dict[str, float]:
    """Check body-shape blend rates and return them for all four models.

    Parameters
    ----------
    rates : mapping of str to float
        Shape-key values by model name (a subset of :data:`MODEL_NAMES`; missing ones are 0),
        each in [0, 1], summing to 1.

    Returns
    -------
    dict
        ``{model_name: rate}`` for all four names, in :data:`MODEL_NAMES` order.

    Raises
    ------
    gait_core.errors.GaitInputError
        Unknown name, non-finite or out-of-range value, or a sum that is not 1.
    """
    try:
        items = dict(rates).items()
    except (TypeError, ValueError):
        raise GaitInputError(f"blend rates must be a mapping of model name to rate, got {type(rates).__name__}",
                             source=source, hint=f"e.g. {{'tall_large': 0.5, 'short_small': 0.5}}") from None
    clean = {name: 0.0 for name in MODEL_NAMES}
    for name, value in items:
        if name not in clean:
            raise GaitInputError(f"unknown body-shape model {name!r}", source=source,
                                 hint="use " + ", ".join(MODEL_NAMES))
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise GaitInputError(f"rate of {name!r} is not a number: {value!r}", source=source) from None
        if not math.isfinite(value) or value < -1e-6 or value > 1.0 + 1e-6:
            raise GaitInputError(f"rate of {name!r} is {value}, outside [0, 1]", source=source,
                                 hint="blend rates are shape-key values between 0 and 1")
        clean[name] = min(max(value, 0.0), 1.0)
    total = sum(clean.values())
    if abs(total - 1.0) > 1e-3:
        raise GaitInputError(f"blend rates sum to {total:.4f}, not 1", source=source,
                             hint="normalize the rates (Eq. 16-18 give rates summing to 1)")
    return clean


def joint_positions_for_rates(rates) -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Rest-pose joints of the body blended from the standard models.

    The same linear combination as the shape keys: ``sum_i rate_i * joints(model_i)``.

    Parameters
    ----------
    rates : mapping of str to float
        Blend rates by model name, summing to 1 (see :func:`validate_rates`).

    Returns
    -------
    dict
        ``{bone_name: (head_xyz_m, tail_xyz_m)}`` for every bone of the skeleton.
    """
    clean = validate_rates(rates)
    per_model = {name: model_joints(BODY_MODELS[name]) for name, rate in clean.items() if rate > 0.0}
    blended = {}
    for bone in skeleton.BONE_NAMES:
        ends = []
        for end in (0, 1):
            ends.append(tuple(sum(clean[name] * joints[bone][end][axis] for name, joints in per_model.items())
                              for axis in range(3)))
        blended[bone] = (ends[0], ends[1])
    return blended
