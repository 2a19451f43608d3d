"""The standard character's skeleton, as data: bone names, hierarchy and rest positions.

Shared by the mesh/armature generator (``blend_assets.character``) and the motion generator
(``blend_assets.motion``), and by ``gait_core``-side tools that need joint positions without
Blender.  Pure Python, no bpy.

Conventions (document any change here):

- Metres, Blender world axes, Z up, feet on z = 0, rest height 1.70 m.
- The character faces -Y (Blender's front view looks along +Y at it) and walks toward -Y;
  its left side is +X.  Bones ending in ``.L`` are on +X.
- Rest pose: standing, arms hanging at the sides slightly away from the body.
- Every bone's roll is chosen so that its local X axis points as close as possible to world +X
  (the character's left); so a rotation about local X is flexion / extension in the sagittal
  plane for spine, legs and arms.
- ``root`` sits on the floor under the pelvis and carries the forward (root) motion; ``hips``
  carries the pelvis bob and rotation.

Mapping to other rigs (for retargeting):

==============  ==================  ======================
ours            Rigify DEF          Mixamo
==============  ==================  ======================
root            root (not DEF)      (none)
hips            DEF-spine           mixamorig:Hips
spine           DEF-spine.001/.002  mixamorig:Spine
chest           DEF-spine.003       mixamorig:Spine1/Spine2
neck            DEF-spine.004/.005  mixamorig:Neck
head            DEF-spine.006       mixamorig:Head
shoulder.L      DEF-shoulder.L      mixamorig:LeftShoulder
upper_arm.L     DEF-upper_arm.L     mixamorig:LeftArm
forearm.L       DEF-forearm.L       mixamorig:LeftForeArm
hand.L          DEF-hand.L          mixamorig:LeftHand
thigh.L         DEF-thigh.L         mixamorig:LeftUpLeg
shin.L          DEF-shin.L          mixamorig:LeftLeg
foot.L          DEF-foot.L          mixamorig:LeftFoot
toe.L           DEF-toe.L           mixamorig:LeftToeBase
==============  ==================  ======================

(.R likewise, with Right for Mixamo.)
"""
from __future__ import annotations

from gait_core.defaults import MODEL_REST_HEIGHT_M

__all__ = ["REST_HEIGHT_M", "BONES", "BONE_NAMES", "PARENTS", "mirror_name"]

REST_HEIGHT_M = MODEL_REST_HEIGHT_M

# name: (parent, head_xyz, tail_xyz).  Left side only for paired bones; the right side is
# mirrored in x.  Proportions after Drillis & Contini's segment-length fractions of height
# (shoulder 0.818 H, elbow 0.630 H, wrist 0.485 H, hip 0.530 H, knee 0.285 H, ankle 0.039 H,
# foot length 0.152 H), rounded to centimetres for H = 1.70 m.
_CENTRE = {
    "root": (None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.25)),
    "hips": ("root", (0.0, 0.0, 0.95), (0.0, 0.0, 1.05)),
    "spine": ("hips", (0.0, 0.0, 1.05), (0.0, 0.01, 1.20)),
    "chest": ("spine", (0.0, 0.01, 1.20), (0.0, 0.0, 1.39)),
    "neck": ("chest", (0.0, 0.0, 1.39), (0.0, -0.01, 1.51)),
    "head": ("neck", (0.0, -0.01, 1.51), (0.0, -0.01, 1.70)),
}
_LEFT = {
    "shoulder.L": ("chest", (0.02, 0.0, 1.36), (0.17, 0.01, 1.39)),
    "upper_arm.L": ("shoulder.L", (0.17, 0.01, 1.39), (0.20, 0.02, 1.07)),
    "forearm.L": ("upper_arm.L", (0.20, 0.02, 1.07), (0.215, 0.0, 0.825)),
    "hand.L": ("forearm.L", (0.215, 0.0, 0.825), (0.22, -0.01, 0.66)),
    "thigh.L": ("hips", (0.09, 0.0, 0.90), (0.09, 0.0, 0.485)),
    "shin.L": ("thigh.L", (0.09, 0.0, 0.485), (0.09, 0.01, 0.066)),
    "foot.L": ("shin.L", (0.09, 0.01, 0.066), (0.09, -0.12, 0.02)),
    "toe.L": ("foot.L", (0.09, -0.12, 0.02), (0.09, -0.19, 0.02)),
}
# Heel point (for foot contact), relative to the world, left foot: behind the ankle.
HEEL_L = (0.09, 0.05, 0.0)


def mirror_name(name: str) -> str:
    """``'thigh.L'`` -> ``'thigh.R'`` and back; other names unchanged."""
    if name.endswith(".L"):
        return name[:-2] + ".R"
    if name.endswith(".R"):
        return name[:-2] + ".L"
    return name


def _mirror(point):
    x, y, z = point
    return (-x, y, z)


def _build():
    bones = dict(_CENTRE)
    for name, (parent, head, tail) in _LEFT.items():
        bones[name] = (parent, head, tail)
    for name, (parent, head, tail) in _LEFT.items():
        bones[mirror_name(name)] = (mirror_name(parent), _mirror(head), _mirror(tail))
    return bones


BONES: dict[str, tuple[str | None, tuple[float, float, float], tuple[float, float, float]]] = _build()
BONE_NAMES: tuple[str, ...] = tuple(BONES)  # parents always come before children
PARENTS: dict[str, str | None] = {name: parent for name, (parent, _h, _t) in BONES.items()}
