"""Retarget walks between rigs: motion-capture walks (BVH) onto the standard character, and
the standard character's walk onto anyone's humanoid armature (:func:`transfer_walk`).

The second direction is the add-on's *Apply Gait* (``addon/services/retarget.py``): the
person's walk, as the built character plays it, is sampled by Blender and put on the user's
rig through a bone map (``blend_assets.bone_map``); see the section "Onto another rig" below.

Real human walks from ``../shared/data`` (Bandai-Namco, 22 joints; Xia et al., CMU 31 joints)
played by the character give benchmark cases whose ground truth (speed, step length, trunk
lean, arm swing) comes from the 3-D scene while the motion is a real person's.

How a walk is transferred (:func:`retarget_motion`, numpy only)
--------------------------------------------------------------
1. **Read** the BVH (:func:`blend_assets.bvh.read_bvh`) and compute every joint's world
   position and orientation, converted to Blender axes (file Y up -> Z, file Z -> -Y).
2. **Align**: one rotation about the vertical takes the pelvis's net displacement to -Y
   (the character walks toward -Y).
3. **Rotations relative to rest.**  Each of our bones is driven by one BVH joint whose
   segment (joint -> child joint) it corresponds to (:data:`BANDAI_MAP`, :data:`XIA_MAP`).
   BVH joints carry arbitrary local frames (Bandai's spine joints point along their local
   X; Xia's rest pose is a T-pose), so the file's rest pose is not used.  Instead every
   joint gets one constant calibration rotation ``C_j``, the rotation mean over the walk of
   ``G_j(t)^T S_b(t)``, where ``G_j`` is the joint's world orientation and ``S_b`` is where
   our bone *would* be: its rest orientation carried along by the body's heading, then
   swung (shortest arc) onto the BVH segment's direction.  The bone's orientation is then
   ``G_j(t) C_j``: its axis lies exactly along the BVH segment (a segment is rigid in its
   joint's frame, so ``C_j`` maps it onto the bone axis for every frame) and the twist
   about it follows the mocap.  Exceptions, because there a direction alone says too little:

   - feet and toes are calibrated on the frames where the foot is flat on the floor
     (mid-stance): there our foot is at its rest orientation.  Copying the ankle -> toe
     direction instead would stand our foot (whose ankle sits higher over the ball than in
     most mocap skeletons) on its toes;
   - bones without a child joint in the file (head, hands) keep on average their rest
     relation to their parent; the pelvis is on average upright.
4. **Root motion scaled by leg length, feet on the mocap's footprints.**  Every position of
   the mocap is multiplied by ``s = (our thigh + shin) / (BVH thigh + shank)`` (so the pelvis
   path, the speed and the step length scale with the legs) and set on our floor: the ankle
   over a flat foot stands at our rest ankle height, the pelvis keeps our hip-joint drop
   below it.  The slow sideways drift of a real walk (nobody keeps a perfectly straight
   line) is removed from the whole body, keeping the per-step sway, so the walker stays on
   the studio's walking line.  Copied angles alone would make the feet slide and float (our
   thigh-to-shank ratio, hip width and foot differ from the actor's), so the legs are posed
   by two-bone IK instead: from our hip joints to the scaled mocap ankles, the knee in the
   plane of the mocap's knee (the pelvis comes down where a leg cannot reach).  Then two
   corrections for our foot, which is not the actor's:

   - a travelling foot (mocap ankle and ball both moving faster than a fifth of the walking
     speed; fully from half of it) is kept ``SWING_CLEARANCE_M`` off the floor (our heel
     sits lower under a dorsiflexed foot, and the mocap has no heel point to tell when it
     lands);
   - a foot on the floor is pinned: the weighted mean slide of its sole points (heel,
     ball, toe tip; weights fall off with height) is taken off its ankle, and given back
     linearly over the following swing, so whichever point carries the foot stays where it
     landed and the next step lands where the mocap put it;

   and finally a toe tip that would dip below its ball, or below ``TOE_CLEARANCE_M`` in the
   air (our 7 cm toe segment; mocap toes end at the ball), is turned up, and the lowest sole
   point is put on the floor in every frame.
   :attr:`RetargetedWalk.skate_m` reports what slide is left (``gait_kinematics.foot_skate_m``;
   about 1 cm for the Bandai walks and Xia's neutral walk, 5 cm for Xia's old walk).
5. **Looping** (:func:`loop_world`, for clips shorter than the studio's 7.5 m run; done on the
   mocap before step 3, so the looped walk is posed and pinned like any other): whole gait
   cycles between two heel strikes of one foot are cut out, closed (the small pose and
   height mismatch at the seam is spread linearly over the block) and repeated, each
   repetition one block's advance further along.
6. **Resampling** to the frame rate wanted (quaternions normalized-lerped, translations
   linear; the toes and the floor contact are settled again afterwards).

Writing it (:func:`write_action`, :func:`retarget_bvh`; these need bpy): quaternion keys on
every pose bone and location keys on ``root`` (forward motion along -Y) and ``hips`` (height
and sway), one key per frame, linear interpolation, in a layered action (Blender 5.0
slots / channelbags), like ``blend_assets.motion``'s walk actions.

Conventions: metres, Blender axes, Z up, walking toward -Y, left = +X
(``blend_assets/skeleton.py``); quaternions ``(w, x, y, z)``; frame 0 = first frame of the
(looped, resampled) walk.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from . import bvh as bvh_module
from . import gait_kinematics as gk
from . import skeleton

__all__ = [
    "BANDAI_MAP", "XIA_MAP", "SKELETONS", "skeleton_of", "RetargetedWalk", "joint_world",
    "retarget_motion", "loop_world", "resample_walk", "walk_metrics", "rest_matrices",
    "write_action", "retarget_bvh", "bvh_leg_length", "rest_leg_length_m",
    "Transfer", "transfer_walk", "rig_height_m", "rest_is_standing", "standing_reference_frame",
    "flat_foot_frames",
]

_BONE = {name: i for i, name in enumerate(skeleton.BONE_NAMES)}
_PARENT = [(-1 if skeleton.PARENTS[n] is None else _BONE[skeleton.PARENTS[n]]) for n in skeleton.BONE_NAMES]
# File axes (Y up) -> Blender axes (Z up): x -> x, y -> z, z -> -y (as blend_assets.bvh).
_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


# our bone -> (BVH joint whose frame drives it, BVH child joint that ends the segment or None)
BANDAI_MAP: dict[str, tuple[str, str | None]] = {
    "hips": ("Hips", None), "spine": ("Spine", "Chest"), "chest": ("Chest", "Neck"),
    "neck": ("Neck", "Head"), "head": ("Head", None),
    **{f"{bone}.{s}": (f"{joint}_{s}", None if child is None else f"{child}_{s}")
       for s in ("L", "R") for bone, joint, child in (
           ("shoulder", "Shoulder", "UpperArm"), ("upper_arm", "UpperArm", "LowerArm"),
           ("forearm", "LowerArm", "Hand"), ("hand", "Hand", None),
           ("thigh", "UpperLeg", "LowerLeg"), ("shin", "LowerLeg", "Foot"),
           ("foot", "Foot", "Toes"), ("toe", "Toes", None))},
}
XIA_MAP: dict[str, tuple[str, str | None]] = {
    "hips": ("Hips", None), "spine": ("LowerBack", "Spine"), "chest": ("Spine", "Spine1"),
    "neck": ("Neck", "Neck1"), "head": ("Neck1", "Head"),
    **{f"{bone}.{s}": (f"{side}{joint}", None if child is None else f"{side}{child}")
       for s, side in (("L", "Left"), ("R", "Right")) for bone, joint, child in (
           ("shoulder", "Shoulder", "Arm"), ("upper_arm", "Arm", "ForeArm"),
           ("forearm", "ForeArm", "Hand"), ("hand", "Hand", None),
           ("thigh", "UpLeg", "Leg"), ("shin", "Leg", "Foot"),
           ("foot", "Foot", "ToeBase"), ("toe", "ToeBase", None))},
}
# name -> (bone map, landmark map of blend_assets.bvh, pelvis joint)
SKELETONS = {
    "bandai": (BANDAI_MAP, bvh_module.BANDAI_LANDMARKS, "Hips"),
    "xia": (XIA_MAP, bvh_module.XIA_LANDMARKS, "Hips"),
}
_FOOT_BONES = ("foot.L", "foot.R", "toe.L", "toe.R")


def skeleton_of(data: bvh_module.Bvh) -> str:
    """``'bandai'`` or ``'xia'``: which of the known skeletons a BVH uses (by joint names).

    Raises
    ------
    gait_core.errors.InputFileError
        A skeleton that is neither.
    """
    for name, (mapping, _marks, _pelvis) in SKELETONS.items():
        if all(j in data.joints for pair in mapping.values() for j in pair if j is not None):
            return name
    from gait_core.errors import InputFileError

    raise InputFileError("has a skeleton this retargeter does not know (neither the Bandai-Namco "
                         "nor the CMU/Xia joint names).", source=data.source,
                         hint="pass skeleton='bandai' or 'xia' with a matching file, or add a map "
                              "to blend_assets.retarget.SKELETONS")


# ---------------------------------------------------------------------------------------
# Small rotation helpers (matrices (..., 3, 3) and quaternions (..., 4) = (w, x, y, z)).
# ---------------------------------------------------------------------------------------


def _unit(v, axis=-1):
    v = np.asarray(v, float)
    return v / np.maximum(np.linalg.norm(v, axis=axis, keepdims=True), 1e-12)


def _project_rotation(m: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (polar decomposition) of ``(..., 3, 3)``."""
    u, _s, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return u @ vt


def _shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` turning unit vectors ``a`` onto ``b`` (shortest arc)."""
    a, b = np.broadcast_arrays(_unit(a), _unit(b))
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    vx = np.zeros(a.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    factor = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3) + vx + vx @ vx * factor[..., None, None]


def _yaw(angle_rad) -> np.ndarray:
    angle_rad = np.asarray(angle_rad, float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    out = np.zeros(angle_rad.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = 1.0
    return out


def _matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` of rotation matrices ``(..., 3, 3)`` (w >= 0)."""
    m = np.asarray(m, float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    trace = np.trace(m, axis1=1, axis2=2)
    for i, r in enumerate(m):
        if trace[i] > 0:
            s = 2.0 * math.sqrt(1.0 + trace[i])
            q[i] = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            q[i] = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
        elif r[1, 1] > r[2, 2]:
            s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            q[i] = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
        else:
            s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            q[i] = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).reshape(shape + (4,))


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternions ``(F, ..., 4)`` along axis 0 so neighbours share a hemisphere."""
    q = q.copy()
    for f in range(1, len(q)):
        flip = np.sum(q[f] * q[f - 1], axis=-1) < 0
        q[f][flip] *= -1.0
    return q


# ---------------------------------------------------------------------------------------
# BVH world frames.
# ---------------------------------------------------------------------------------------
def joint_world(data: bvh_module.Bvh) -> tuple[np.ndarray, np.ndarray]:
    """World positions and orientations of every BVH joint, in Blender axes.

    :func:`blend_assets.bvh.joint_transforms` turned into Blender's axes.

    Parameters
    ----------
    data : Bvh

    Returns
    -------
    positions : (F, J, 3) float
        File units (not metres), Z up.
    rotations : (F, J, 3, 3) float
        Each joint frame's orientation in the Z-up world (columns = its local axes).
    """
    pos, rot = bvh_module.joint_transforms(data)
    return pos @ _TO_BLENDER.T, _TO_BLENDER @ rot @ _TO_BLENDER.T


def bvh_leg_length(data: bvh_module.Bvh, mapping: dict) -> float:
    """Mean thigh + shank length of the BVH skeleton (file units), from its first frame."""
    pos, _ = joint_world(replace(data, motion=data.motion[:1]))
    idx = {name: i for i, name in enumerate(data.joints)}
    total = 0.0
    for s in ("L", "R"):
        hip, knee, ankle = (idx[mapping[f"{b}.{s}"][0]] for b in ("thigh", "shin", "foot"))
        total += np.linalg.norm(pos[0, knee] - pos[0, hip]) + np.linalg.norm(pos[0, ankle] - pos[0, knee])
    return total / 2.0


def rest_leg_length_m(rest: gk.RestPose) -> float:
    """Mean thigh + shin length of a character rest pose, metres."""
    lengths = [np.linalg.norm(rest.tails[_BONE[f"{b}.{s}"]] - rest.heads[_BONE[f"{b}.{s}"]])
               for s in ("L", "R") for b in ("thigh", "shin")]
    return float(sum(lengths) / 2.0)


def rest_matrices(rest: gk.RestPose) -> np.ndarray:
    """(B, 3, 3) rest orientations of the bones (columns X, Y = along the bone, Z).

    skeleton.py's roll rule: X is world +X made perpendicular to the bone.
    """
    y = _unit(rest.tails - rest.heads)
    x = _unit(np.array([1.0, 0.0, 0.0]) - (y[:, :1]) * y)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


# ---------------------------------------------------------------------------------------
# The retargeted walk.
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RetargetedWalk:
    """A walk for the character's skeleton, sampled on a uniform frame grid.

    Attributes
    ----------
    rotations : (F, B, 4) float
        Per-bone rotations relative to the parent, about armature axes, as
        ``gait_kinematics.pose_rotations`` makes them (``skeleton.BONE_NAMES`` order).
    root_m, hips_m : (F, 3) float
        ``root`` translation ``(0, y, 0)`` (forward along -Y) and ``hips`` translation
        ``(x, 0, z)`` (sway and height offset), armature space, metres.
    fps : float
    rest : gait_kinematics.RestPose
        The skeleton it was made for.
    leg_scale : float
        Our leg length over the BVH's (metres per file unit of the root path).
    source : str
        The BVH file.
    info : dict
        ``bvh_speed_units_per_s``, ``loop``, ``skeleton``, ... (JSON-able).
    """

    rotations: np.ndarray
    root_m: np.ndarray
    hips_m: np.ndarray
    fps: float
    rest: gk.RestPose
    leg_scale: float
    source: str = ""
    info: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.rotations))

    def world(self):
        """Posed ``heads, tails, world_rot`` (``gait_kinematics.forward_kinematics``) and the
        sole points ``(F, 6, 3)`` (``gait_kinematics.CONTACT_POINT_NAMES``)."""
        heads, tails, world = gk.forward_kinematics(self.rotations, root_m=self.root_m,
                                                    hips_m=self.hips_m, rest=self.rest)
        return heads, tails, world, gk.contact_points(heads, world, rest=self.rest)

    @property
    def skate_m(self) -> float:
        """Largest slide of a planted sole point (``gait_kinematics.foot_skate_m``), metres."""
        return float(gk.foot_skate_m(self.world()[3]))


def _segment_direction(pos, idx, joint, child):
    return _unit(pos[:, idx[child]] - pos[:, idx[joint]])


def _heading(pos, idx, mapping):
    """(F, 3, 3) yaw of the body (+X -> the horizontal right-hip -> left-hip direction)."""
    lateral = pos[:, idx[mapping["thigh.L"][0]]] - pos[:, idx[mapping["thigh.R"][0]]]
    return _yaw(np.arctan2(lateral[:, 1], lateral[:, 0]))


def _foot_flat_frames(pos, idx, joint, *, fps, speed):
    """Frames where a foot is planted (mid-stance): its ankle slow and low."""
    ankle = pos[:, idx[joint]]
    velocity = np.gradient(ankle[:, :2], axis=0) * fps
    slow = np.linalg.norm(velocity, axis=1) < 0.15 * speed
    low = ankle[:, 2] <= np.percentile(ankle[:, 2], 40)
    frames = np.flatnonzero(slow & low)
    return frames if len(frames) >= 3 else np.flatnonzero(low)


def _two_bone_ik(hip, ankle, pole, upper_m, lower_m):
    """Knee positions ``(F, 3)`` of a leg reaching from ``hip`` to ``ankle`` (both ``(F, 3)``).

    The knee lies in the plane of hip, ankle and ``pole`` (the mocap knee), on the pole's
    side; law of cosines for the bend.  ``ankle`` must be within reach (see the caller).
    """
    reach = ankle - hip
    distance = np.linalg.norm(reach, axis=1)
    u = reach / distance[:, None]
    side = pole - hip
    v = side - np.sum(side * u, axis=1, keepdims=True) * u
    v = _unit(v)
    cos_a = np.clip((upper_m ** 2 + distance ** 2 - lower_m ** 2) / (2 * upper_m * distance), -1.0, 1.0)
    return hip + upper_m * (cos_a[:, None] * u + np.sqrt(1.0 - cos_a ** 2)[:, None] * v)


def _turn_onto(orient, direction):
    """``orient (F, 3, 3)`` turned (shortest arc) so that its Y axis lies along ``direction``."""
    return _shortest_arc(orient[..., :, 1], direction) @ orient


def retarget_motion(data: bvh_module.Bvh, *, rest: gk.RestPose = gk.STANDARD_REST,
                    skeleton_name: str | None = None, min_length_m: float | None = None) -> RetargetedWalk:
    """Transfer a BVH walk onto a character skeleton (see the module docstring).

    Parameters
    ----------
    data : Bvh
        A walk read by :func:`blend_assets.bvh.read_bvh`.
    rest : gait_kinematics.RestPose
        The character's rest bones (e.g. ``motion.rest_pose_of(rig)`` for a blended body).
    skeleton_name : {'bandai', 'xia'}, optional
        Default: recognized from the joint names (:func:`skeleton_of`).
    min_length_m : float, optional
        If the clip's pelvis covers less than this (after scaling), whole gait cycles are
        repeated until it does (:func:`loop_world`).

    Returns
    -------
    RetargetedWalk
        At the BVH's own frame rate.
    """
    name = skeleton_name or skeleton_of(data)
    mapping, _landmarks, pelvis_joint = SKELETONS[name]
    idx = {j: i for i, j in enumerate(data.joints)}
    pos, rot = joint_world(data)
    leg_scale = rest_leg_length_m(rest) / bvh_leg_length(data, mapping)
    block = None
    travel = pos[-1, idx[pelvis_joint]] - pos[0, idx[pelvis_joint]]
    travel[2] = 0.0
    if min_length_m is not None and np.linalg.norm(travel) * leg_scale < min_length_m:
        strikes = _same_foot_strikes(pos, idx, SKELETONS[name][1], data.fps, _unit(travel))
        if len(strikes) < 2:
            from gait_core.errors import GaitInputError

            raise GaitInputError("the walk holds less than one whole gait cycle; it cannot be looped.",
                                 source=data.source, hint="use a longer clip, or no min_length_m")
        pos, rot, block = loop_world(pos, rot, strikes, min_length=min_length_m / leg_scale,
                                     pelvis=idx[pelvis_joint])
    # Align: the pelvis's net displacement along -Y.
    travel = pos[-1, idx[pelvis_joint]] - pos[0, idx[pelvis_joint]]
    align = _yaw(-math.pi / 2 - math.atan2(travel[1], travel[0]))
    pos = pos @ align.T
    rot = align @ rot
    n = len(pos)
    bvh_speed = float(-(pos[-1, idx[pelvis_joint], 1] - pos[0, idx[pelvis_joint], 1]) / ((n - 1) * data.frame_time_s))

    # 1. Bone orientations: each BVH joint's frame times a constant calibration.
    rest_rot = rest_matrices(rest)
    heading = _heading(pos, idx, mapping)
    orient = np.zeros((n, len(skeleton.BONE_NAMES), 3, 3))
    orient[:] = rest_rot  # root keeps its rest orientation
    flat = {s: _foot_flat_frames(pos, idx, mapping[f"foot.{s}"][0], fps=data.fps, speed=bvh_speed)
            for s in ("L", "R")}
    for b, bone in enumerate(skeleton.BONE_NAMES):
        if bone == "root":
            continue
        joint, child = mapping[bone]
        frames = np.arange(n)
        if bone in _FOOT_BONES:
            # Foot flat on the floor = our foot at rest (heading-aligned).
            frames = flat[bone[-1]]
            target = heading[frames] @ rest_rot[b]
        elif child is not None and np.linalg.norm(pos[:, idx[child]] - pos[:, idx[joint]], axis=1).min() > 1e-6:
            rest_dir = heading @ rest_rot[b][:, 1]
            target = _shortest_arc(rest_dir, _segment_direction(pos, idx, joint, child)) @ heading @ rest_rot[b]
        elif _PARENT[b] >= 0 and skeleton.BONE_NAMES[_PARENT[b]] != "root":
            p = _PARENT[b]
            target = orient[:, p] @ rest_rot[p].T @ rest_rot[b]
        else:  # the pelvis: upright on average
            target = heading @ rest_rot[b]
        calibration = _project_rotation(np.mean(np.swapaxes(rot[frames, idx[joint]], -1, -2) @ target, axis=0))
        orient[:, b] = rot[:, idx[joint]] @ calibration

    # 2. Where the pelvis and the ankles go: the mocap's, scaled by leg length, on our floor.
    scaled = pos * leg_scale
    scaled[..., :2] -= scaled[0, idx[pelvis_joint], :2]
    ankles = {s: idx[mapping[f"foot.{s}"][0]] for s in ("L", "R")}
    floor = float(np.percentile(scaled[:, [ankles["L"], ankles["R"]], 2], 1))
    scaled[..., 2] -= floor
    # The ankle over a flat foot stands at our rest ankle height (and the body with it).
    raise_m = {}
    for s, j in ankles.items():
        raise_m[s] = rest.heads[_BONE[f"foot.{s}"], 2] - float(np.median(scaled[flat[s], j, 2]))
        scaled[:, j, 2] += raise_m[s]
    # Pelvis height: ours standing, relative to the mocap's hip joints.
    hips_rest = rest.heads[_BONE["hips"]]
    hip_drop = np.mean([hips_rest[2] - rest.heads[_BONE[f"thigh.{s}"], 2] for s in ("L", "R")])
    mocap_drop = np.mean([scaled[:, idx[pelvis_joint], 2] - scaled[:, idx[mapping[f"thigh.{s}"][0]], 2]
                          for s in ("L", "R")])
    pelvis = scaled[:, idx[pelvis_joint]].copy()
    pelvis[:, 2] += hip_drop - mocap_drop + 0.5 * (raise_m["L"] + raise_m["R"])
    # Straight walking line: the slow sideways drift comes off the whole body.
    strikes = bvh_module.right_heel_strikes(
        {k: scaled[:, idx[j]] for k, j in SKELETONS[name][1].items()}, fps=data.fps,
        forward=np.array([0.0, -1.0, 0.0]))
    period = float(np.median(np.diff(strikes))) if len(strikes) >= 2 else 1.1 * data.fps
    drift = _smooth(pelvis[:, 0], period)
    pelvis[:, 0] -= drift
    scaled[..., 0] -= drift[:, None]

    # 3. Legs: two-bone IK from our hip joints to the scaled ankles, knees toward the mocap's;
    #    then pin the feet (our heel/ball pivots differ from the actor's) and solve again.
    ankle_targets = {s: scaled[:, j].copy() for s, j in ankles.items()}
    poles = {s: scaled[:, idx[mapping[f"shin.{s}"][0]]] for s in ("L", "R")}
    walking_speed = bvh_speed * leg_scale
    orient, pelvis, lower = _solve_legs(orient, pelvis, ankle_targets, poles, rest, rest_rot)
    provisional = _to_walk(orient, pelvis, rest, rest_rot, data.fps)
    for s in ("L", "R"):
        moving = np.minimum(*(np.linalg.norm(np.gradient(scaled[:, idx[mapping[f"{b}.{s}"][0]], :2], axis=0),
                                             axis=1) * data.fps for b in ("foot", "toe")))
        ankle_targets[s][:, 2] += _swing_lift(provisional, s, moving / max(walking_speed, 1e-6))
    orient, pelvis, lower2 = _solve_legs(orient, pelvis, ankle_targets, poles, rest, rest_rot)
    provisional = _to_walk(orient, pelvis, rest, rest_rot, data.fps)
    for s in ("L", "R"):
        ankle_targets[s][:, :2] += _pin_correction(provisional, s, walking_speed_m_per_s=walking_speed)
    orient, pelvis, lower3 = _solve_legs(orient, pelvis, ankle_targets, poles, rest, rest_rot)
    lower = lower + lower2 + lower3
    walk = _to_walk(orient, pelvis, rest, rest_rot, data.fps)
    walk = replace(walk, leg_scale=float(leg_scale), source=data.source,
                   info={"skeleton": name, "bvh_frames": n, "bvh_fps": float(data.fps),
                         "bvh_speed_units_per_s": bvh_speed,
                         "scaled_bvh_speed_m_per_s": bvh_speed * leg_scale,
                         "pelvis_lowered_max_m": float(lower.max()),
                         "foot_flat_frames": {s: int(len(v)) for s, v in flat.items()},
                         "loop": None if block is None else {"first_frame": block[0], "end_frame": block[1],
                                                             "repeats": block[2]}})
    return _finish(walk)


def _to_walk(orient, pelvis, rest, rest_rot, fps) -> RetargetedWalk:
    """World bone orientations ``(F, B, 3, 3)`` and a hips-head path -> a RetargetedWalk."""
    # Armature-axis deltas from rest, then relative to the parent (pose_rotations' form).
    delta = orient @ np.swapaxes(rest_rot, -1, -2)[None]
    local = np.empty_like(delta)
    for b, p in enumerate(_PARENT):
        local[:, b] = delta[:, b] if p < 0 else np.swapaxes(delta[:, p], -1, -2) @ delta[:, b]
    rotations = _continuous(_matrix_to_quat(local))
    root_m, hips_m = _split_pelvis(pelvis, rest)
    return RetargetedWalk(rotations, root_m, hips_m, float(fps), rest, 1.0)


def _solve_legs(orient, pelvis, ankle_targets, poles, rest, rest_rot):
    """Thigh and shin orientations reaching the ankle targets; the pelvis lowered where needed.

    Returns the new ``orient``, ``pelvis`` and the per-frame lowering ``(F,)`` (metres).
    """
    orient, pelvis = orient.copy(), pelvis.copy()
    hips_rest = rest.heads[_BONE["hips"]]
    delta_hips = orient[:, _BONE["hips"]] @ rest_rot[_BONE["hips"]].T
    hips_joint = {s: pelvis + np.einsum("nij,j->ni", delta_hips, rest.heads[_BONE[f"thigh.{s}"]] - hips_rest)
                  for s in ("L", "R")}
    lengths = {s: (np.linalg.norm(rest.tails[_BONE[f"thigh.{s}"]] - rest.heads[_BONE[f"thigh.{s}"]]),
                   np.linalg.norm(rest.tails[_BONE[f"shin.{s}"]] - rest.heads[_BONE[f"shin.{s}"]]))
               for s in ("L", "R")}
    # Where a leg cannot reach its ankle, the pelvis comes down until it can.
    lower = np.zeros(len(pelvis))
    for s in ("L", "R"):
        reach = 0.999 * sum(lengths[s])
        gap = ankle_targets[s] - hips_joint[s]
        horizontal = np.linalg.norm(gap[:, :2], axis=1)
        vertical_max = np.sqrt(np.maximum(reach ** 2 - horizontal ** 2, 0.0))
        lower = np.maximum(lower, -gap[:, 2] - vertical_max)
    pelvis[:, 2] -= lower
    for s in ("L", "R"):
        hip = hips_joint[s] - lower[:, None] * np.array([0.0, 0.0, 1.0])
        ankle = ankle_targets[s]
        knee = _two_bone_ik(hip, ankle, poles[s], *lengths[s])
        for bone, a, b in ((f"thigh.{s}", hip, knee), (f"shin.{s}", knee, ankle)):
            orient[:, _BONE[bone]] = _turn_onto(orient[:, _BONE[bone]], _unit(b - a))
    return orient, pelvis, lower


def _swing_lift(walk: RetargetedWalk, side: str, relative_speed: np.ndarray) -> np.ndarray:
    """How much to raise one ankle ``(F,)`` so the foot clears the floor while it travels.

    The mocap has no heel point, and our heel sits lower under a dorsiflexed foot than the
    actor's, so a landing foot would touch down while still sweeping forward.  While the
    mocap foot moves (``relative_speed`` = the slower of its ankle and ball joints, over
    the walking speed) faster than ``0.2``, its lowest sole point is kept at least
    ``SWING_CLEARANCE_M`` (fully from ``0.5``) above the floor.
    """
    points = walk.world()[3]
    cols = [3 * "LR".index(side) + k for k in range(3)]
    low = points[:, cols, 2].min(axis=1) - points[..., 2].min(axis=1)
    factor = np.clip((relative_speed - 0.2) / 0.3, 0.0, 1.0)
    return np.maximum(0.0, factor * SWING_CLEARANCE_M - low)


def _pin_correction(walk: RetargetedWalk, side: str, *, walking_speed_m_per_s: float) -> np.ndarray:
    """Horizontal ankle offsets ``(F, 2)`` that keep one foot's planted sole points still.

    While the foot is on the floor (its lowest sole point within ``PIN_BAND_M`` of the floor,
    floor = the lowest sole point of both feet), the weighted mean slide of its sole points
    (weights fall off with height) is accumulated and subtracted, so whichever point carries
    the foot -- heel, whole sole, ball -- stays where it landed.  Over the following swing
    the offset returns linearly to zero, so the next step lands where the mocap put it.
    """
    points = walk.world()[3]
    z = points[..., 2] - points[..., 2].min(axis=1, keepdims=True)
    cols = [3 * "LR".index(side) + k for k in range(3)]
    foot, height = points[:, cols, :2], z[:, cols]
    # On the floor: low, and not travelling like a swinging foot (a shuffling foot skims
    # the floor in swing, but at twice the walking speed or more).
    weight = np.clip(1.0 - height / PIN_BAND_M, 0.0, 1.0) ** 2
    step = np.gradient(foot, axis=0)
    slide = (weight[..., None] * step).sum(axis=1) / np.maximum(weight.sum(axis=1), 1e-9)[:, None]
    speed = np.linalg.norm(slide, axis=1) * walk.fps
    on_floor = (height.min(axis=1) <= PIN_BAND_M) & (speed <= PIN_SPEED_FRACTION * walking_speed_m_per_s)
    n = len(points)
    offset = np.zeros((n, 2))
    t = 0
    last_end, last_value = 0, np.zeros(2)
    while t < n:
        if not on_floor[t]:
            t += 1
            continue
        end = t
        while end < n and on_floor[end]:
            end += 1
        # Swing before this stance: back from the previous stance's offset to zero.
        if last_end < t:
            ramp = np.linspace(1.0, 0.0, t - last_end + 1)[1:, None]
            offset[last_end:t] = ramp * last_value
        cumulative = np.zeros(2)
        for k in range(t + 1, end):
            w = 0.5 * (weight[k] + weight[k - 1])
            if w.sum() > 1e-9:
                cumulative = cumulative - (w[:, None] * (foot[k] - foot[k - 1])).sum(axis=0) / w.sum()
            offset[k] = cumulative
        last_end, last_value = end, cumulative.copy()
        t = end
    if last_end < n:
        offset[last_end:] = last_value * np.linspace(1.0, 0.0, n - last_end + 1)[1:, None]
    return offset


def _split_pelvis(hips_target, rest):
    """``root_m`` (forward) and ``hips_m`` (sideways, height) for a wanted hips-head path."""
    offset = np.asarray(hips_target, float) - rest.heads[_BONE["hips"]]
    root_m = np.zeros_like(offset)
    root_m[:, 1] = offset[:, 1]
    hips_m = offset.copy()
    hips_m[:, 1] = 0.0
    return root_m, hips_m


def _smooth(values, window):
    """Centred moving average of ``(F, ...)`` over ``window`` samples (edges: shrinking window)."""
    window = max(1, int(round(window)))
    kernel = np.ones(window) / window
    out = np.empty_like(values)
    flat = values.reshape(len(values), -1)
    pad = window // 2
    for k in range(flat.shape[1]):
        padded = np.pad(flat[:, k], (pad, window - 1 - pad), mode="edge")
        out.reshape(len(values), -1)[:, k] = np.convolve(padded, kernel, mode="valid")
    return out


TOE_CLEARANCE_M = 0.02    # a swinging toe tip stays this high (or as high as its ball)
PIN_BAND_M = 0.01         # a sole point this close to the floor holds the foot in place ...
SWING_CLEARANCE_M = 0.02  # a travelling foot's lowest sole point stays this high
PIN_SPEED_FRACTION = 0.6  # ... unless the foot moves faster than this times the walking speed
def _lift_toes(rotations, root_m, hips_m, rest):
    """Extend the toes where a toe tip would dip below its ball (or below 1 cm in the air).

    Mocap toe joints end at the ball (their End Site has no length), so a walk that is
    faithful at the ball can still put our 7 cm toe segment's tip into the floor when the
    foot points down around toe-off.  The toe is turned up about its flexion axis, just
    enough; elsewhere it is left as retargeted.
    """
    heads, _tails, world = gk.forward_kinematics(rotations, root_m=root_m, hips_m=hips_m, rest=rest)
    rotations = rotations.copy()
    changed = False
    for side in ("L", "R"):
        t = _BONE[f"toe.{side}"]
        f = _BONE[f"foot.{side}"]
        ball = gk.contact_points(heads, world, rest=rest)[:, 3 * ("LR".index(side)) + 1]
        tip_rest = rest.contacts[3 * "LR".index(side) + 2] - rest.contacts[3 * "LR".index(side) + 1]
        arm = np.einsum("nij,j->ni", world[:, t], tip_rest)          # ball -> tip, posed
        axis = _unit(np.einsum("nij,j->ni", world[:, t], [1.0, 0.0, 0.0]))
        wanted = np.minimum(ball[:, 2], TOE_CLEARANCE_M) - ball[:, 2]  # tip minus ball height, at least
        low = arm[:, 2] < wanted - 1e-6
        for n in np.flatnonzero(low):
            # arm_z(theta) = A + B cos(theta) + C sin(theta) about ``axis`` (Rodrigues).
            a, v = axis[n], arm[n]
            par = a * (a @ v)
            perp = v - par
            cross = np.cross(a, v)
            A, B, C = par[2], perp[2], cross[2]
            r = math.hypot(B, C)
            if r < 1e-9:
                continue
            phase = math.atan2(C, B)
            target = (wanted[n] - A) / r
            if target > 1.0:
                target = 1.0
            # The smallest rotation reaching the wanted height.
            candidates = [phase + math.acos(target), phase - math.acos(target)]
            theta = min(candidates, key=lambda x: abs(math.remainder(x, 2 * math.pi)))
            theta = math.remainder(theta, 2 * math.pi)
            turn = gk.quat_from_axis_angle(a, theta)
            # World delta of the toe turned by ``turn``; back to the parent-relative form.
            q_world = gk.quat_multiply(turn, _matrix_to_quat(world[n, t]))
            q_foot = _matrix_to_quat(world[n, f])
            rotations[n, t] = gk.quat_multiply(q_foot * np.array([1.0, -1.0, -1.0, -1.0]), q_world)
            changed = True
    return _continuous(rotations) if changed else rotations


def _sole_points(rotations, root_m, hips_m, rest):
    heads, _t, world = gk.forward_kinematics(rotations, root_m=root_m, hips_m=hips_m, rest=rest)
    return gk.contact_points(heads, world, rest=rest)


def _finish(walk: RetargetedWalk) -> RetargetedWalk:
    """Toe clearance, then the lowest sole point onto the floor in every frame."""
    rest = walk.rest
    root_m, hips_m = walk.root_m, walk.hips_m.copy()
    hips_m[:, 2] -= _sole_points(walk.rotations, root_m, hips_m, rest)[..., 2].min(axis=1)
    rotations = _lift_toes(walk.rotations, root_m, hips_m, rest)
    hips_m[:, 2] -= _sole_points(rotations, root_m, hips_m, rest)[..., 2].min(axis=1)
    return replace(walk, rotations=rotations, hips_m=hips_m)


def _same_foot_strikes(pos, idx, landmarks, fps, forward):
    """Heel strikes ``(K,)`` (sub-frame) of whichever foot has the longest run of them."""
    marks = {k: pos[:, idx[j]] for k, j in landmarks.items()}
    swapped = {(k[:-1] + {"L": "R", "R": "L"}[k[-1]] if k[-2:] in (".L", ".R") else k): v
               for k, v in marks.items()}
    best = np.zeros(0)
    for candidate in (marks, swapped):
        strikes = bvh_module.right_heel_strikes(candidate, fps=fps, forward=forward)
        if len(strikes) >= 2 and (len(best) < 2 or strikes[-1] - strikes[0] > best[-1] - best[0]):
            best = strikes
    return best


def _rotation_power(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``r ** t``: rotations ``(J, 3, 3)`` scaled in angle by ``t`` ``(L,)`` -> ``(L, J, 3, 3)``."""
    q = _matrix_to_quat(r)
    angle = 2.0 * np.arccos(np.clip(q[:, 0], -1.0, 1.0))
    axis = _unit(q[:, 1:] + (np.linalg.norm(q[:, 1:], axis=1, keepdims=True) < 1e-12) * np.array([1.0, 0, 0]))
    half = 0.5 * angle[None, :] * np.asarray(t, float)[:, None]
    part = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis[None]], axis=-1)
    return gk.quat_to_matrix(part)


def loop_world(pos, rot, strikes, *, min_length, pelvis: int):
    """Repeat the mocap between two heel strikes of one foot until it covers ``min_length``.

    For a clip shorter than the studio's run.  The block ``[a, b)`` between the first and
    the last strike of the foot (whole cycles) is repeated, each time one block's pelvis
    advance further on; so that the repetitions join, the pose at ``b`` is blended into
    the pose at ``a`` linearly over the block: every joint's world rotation by a fraction of
    ``G(a) G(b)^-1``, every joint's offset from the pelvis and the pelvis height by a
    fraction of their mismatch.

    Parameters
    ----------
    pos : (F, J, 3) float
    rot : (F, J, 3, 3) float
        From :func:`joint_world` (file units).
    strikes : (K,) float
        Frames of heel strikes of one foot, K >= 2.
    min_length : float
        Distance to cover, file units.
    pelvis : int
        Index of the pelvis joint.

    Returns
    -------
    pos, rot : as given, longer; block : (a, b, repeats)
    """
    a, b = int(round(strikes[0])), int(round(strikes[-1]))
    length = b - a
    t = np.arange(length) / length
    close = rot[a] @ np.swapaxes(rot[b], -1, -2)                      # (J, 3, 3)
    block_rot = _rotation_power(close, t) @ rot[a:b]
    rel = pos - pos[:, pelvis:pelvis + 1]
    block_rel = rel[a:b] + t[:, None, None] * (rel[a] - rel[b])[None]
    advance = pos[b, pelvis] - pos[a, pelvis]
    block_pelvis = pos[a:b, pelvis] - pos[a, pelvis]
    block_pelvis[:, 2] += t * (pos[a, pelvis, 2] - pos[b, pelvis, 2]) + pos[a, pelvis, 2]
    step = np.array([advance[0], advance[1], 0.0])
    repeats = max(1, int(math.ceil(min_length / max(np.linalg.norm(step), 1e-9))) + 1)
    pelvis_path = np.concatenate([block_pelvis + r * step for r in range(repeats)])
    out_pos = np.concatenate([block_rel] * repeats) + pelvis_path[:, None, :]
    out_rot = np.concatenate([block_rot] * repeats)
    return out_pos, out_rot, (a, b, repeats)


def resample_walk(walk: RetargetedWalk, fps: float) -> RetargetedWalk:
    """The walk at another frame rate (same duration; quaternions nlerp, translations linear)."""
    if abs(fps - walk.fps) < 1e-9:
        return walk
    duration = (walk.n_frames - 1) / walk.fps
    times = np.arange(int(math.floor(duration * fps + 1e-9)) + 1) / fps
    src = times * walk.fps
    i0 = np.clip(np.floor(src).astype(int), 0, walk.n_frames - 1)
    i1 = np.clip(i0 + 1, 0, walk.n_frames - 1)
    t = (src - i0)[:, None, None]
    q0, q1 = walk.rotations[i0], walk.rotations[i1]
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    rotations = _unit(q0 + (q1 - q0) * t)

    def lerp(values):
        return values[i0] + (values[i1] - values[i0]) * (src - i0)[:, None]

    resampled = replace(walk, rotations=_continuous(rotations), root_m=lerp(walk.root_m),
                        hips_m=lerp(walk.hips_m), fps=float(fps),
                        info=dict(walk.info, resampled_from_fps=walk.fps))
    # Interpolated poses can dip a toe or float a foot by a few millimetres: settle them again.
    return _finish(resampled)


def walk_metrics(walk: RetargetedWalk, *, steady_fraction: float = 0.2) -> dict:
    """Figures of a retargeted walk, from the character's own posed skeleton.

    Parameters
    ----------
    walk : RetargetedWalk
    steady_fraction : float
        Leave out this fraction of the frames at each end (gait initiation, termination)
        for speed and period.

    Returns
    -------
    dict
        ``skate_m`` (largest slide of a planted sole point), ``speed_m_per_s`` (pelvis,
        along -Y, steady part), ``period_s`` (median right heel strike interval),
        ``distance_m`` (whole walk), ``trunk_lean_deg`` (mean pelvis -> neck angle from
        vertical, forward +), ``leg_scale``, ``scaled_bvh_speed_m_per_s``.
    """
    heads, tails, _world, contacts = walk.world()
    marks = gk.landmarks(heads, tails)
    forward = np.array([0.0, -1.0, 0.0])
    n = walk.n_frames
    lo, hi = int(steady_fraction * n), max(int((1 - steady_fraction) * n) - 1, int(steady_fraction * n) + 1)
    progress = marks["pelvis"] @ forward
    speed = (progress[hi] - progress[lo]) / ((hi - lo) / walk.fps)
    strikes = bvh_module.right_heel_strikes(marks, fps=walk.fps, forward=forward)
    steady = strikes[(strikes >= lo) & (strikes <= hi)]
    period_s = float(np.median(np.diff(steady))) / walk.fps if len(steady) >= 2 else None
    lean = bvh_module.sagittal_angles_deg(marks, forward=forward)["trunk_lean"]
    return {"skate_m": float(gk.foot_skate_m(contacts)), "speed_m_per_s": float(speed),
            "period_s": period_s, "distance_m": float(progress[-1] - progress[0]),
            "trunk_lean_deg": float(np.mean(lean[lo:hi + 1])), "leg_scale": walk.leg_scale,
            "scaled_bvh_speed_m_per_s": float(walk.info.get("scaled_bvh_speed_m_per_s", float("nan")))}


# ---------------------------------------------------------------------------------------
# Blender.
# ---------------------------------------------------------------------------------------
def _rest_quaternions(rig_obj) -> np.ndarray:
    out = np.empty((len(skeleton.BONE_NAMES), 4))
    for i, name in enumerate(skeleton.BONE_NAMES):
        q = rig_obj.data.bones[name].matrix_local.to_quaternion()
        out[i] = (q.w, q.x, q.y, q.z)
    return out


def write_action(rig_obj, walk: RetargetedWalk, *, name: str = "gait.retarget"):
    """Key a retargeted walk into a new action (replacing one of the same name).

    Parameters
    ----------
    rig_obj : bpy.types.Object
        The character's armature (bones of ``blend_assets/skeleton.py``); its pose bones
        are switched to quaternion rotation.
    walk : RetargetedWalk
        Made for this rig's rest bones (``motion.rest_pose_of(rig_obj)``).
    name : str

    Returns
    -------
    bpy.types.Action
        Keys on frames ``0 .. walk.n_frames - 1`` (linear); custom properties
        ``gait_source``, ``gait_fps``, ``gait_leg_scale``, ``gait_skate_m``,
        ``gait_speed_mps``, ``gait_retarget_json``.
    """
    import bpy

    from . import _action_api, motion

    for pb in rig_obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    action, _slot, channels = _action_api.replace_action(name, rig_obj)
    rest_q = _rest_quaternions(rig_obj)
    conj = rest_q * np.array([1.0, -1.0, -1.0, -1.0])
    basis = _continuous(gk.quat_multiply(conj[None], gk.quat_multiply(walk.rotations, rest_q[None])))
    frames = np.arange(walk.n_frames, dtype=float)

    def key(data_path, index, group, values):
        fc = _action_api.new_fcurve(channels, data_path, index=index, group=group)
        fc.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2], co[1::2] = frames, values
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [bpy.types.Keyframe.bl_rna.properties[
            "interpolation"].enum_items["LINEAR"].value] * len(frames))
        fc.update()

    for i, bone in enumerate(skeleton.BONE_NAMES):
        for k in range(4):
            key(f'pose.bones["{bone}"].rotation_quaternion', k, bone, basis[:, i, k])
    for bone, loc_m in (("root", walk.root_m), ("hips", walk.hips_m)):
        rest = np.array(rig_obj.data.bones[bone].matrix_local.to_3x3())
        local = loc_m @ rest  # each row: rest^T @ offset (the parent is never rotated)
        for k in range(3):
            key(f'pose.bones["{bone}"].location', k, bone, local[:, k])
    action.use_frame_range = True
    action.frame_start, action.frame_end = 0.0, float(walk.n_frames - 1)
    metrics = walk_metrics(walk)
    action["gait_source"] = os.path.basename(walk.source)
    action["gait_fps"] = float(walk.fps)
    action["gait_leg_scale"] = float(walk.leg_scale)
    action["gait_skate_m"] = float(metrics["skate_m"])
    action["gait_speed_mps"] = float(metrics["speed_m_per_s"])
    action["gait_retarget_json"] = json.dumps({**walk.info, **{k: v for k, v in metrics.items()
                                                               if v is None or math.isfinite(v)}})
    motion.assign_action(rig_obj, action)
    return action


def retarget_bvh(rig_obj, path, *, fps: float | None = None, name: str | None = None,
                 min_length_m: float | None = None,
                 skeleton_name: str | None = None):
    """Read a BVH walk, retarget it onto ``rig_obj``, key it and assign it.

    Parameters
    ----------
    rig_obj : bpy.types.Object
        The character's armature, rest bones at its (blended) body.
    path : str or os.PathLike
        A BVH file of a known skeleton (:data:`SKELETONS`).
    fps : float, optional
        Frame rate to key at (default the file's).
    name : str, optional
        Action name (default ``gait.bvh.<file stem>``).
    min_length_m : float, optional
        Repeat whole gait cycles (:func:`loop_world`) when the walk is shorter than this.
    skeleton_name : {'bandai', 'xia'}, optional

    Returns
    -------
    action : bpy.types.Action
    walk : RetargetedWalk
        As keyed (looped, resampled).
    """
    from . import motion

    data = bvh_module.read_bvh(path)
    walk = retarget_motion(data, rest=motion.rest_pose_of(rig_obj), skeleton_name=skeleton_name,
                           min_length_m=min_length_m)
    if fps is not None:
        walk = resample_walk(walk, float(fps))
    stem = os.path.splitext(os.path.basename(os.fspath(path)))[0]
    action = write_action(rig_obj, walk, name=name or f"gait.bvh.{stem}")
    return action, walk


# ---------------------------------------------------------------------------------------
# Onto another rig: the standard character's walk -> any humanoid armature (bpy).
# ---------------------------------------------------------------------------------------
# How (:func:`transfer_walk`): the source armature (ours, playing the person's walk) is
# sampled by Blender, frame by frame, as world-space bone orientations.  Each mapped target
# bone gets the source bone's world rotation *from its rest* (``D = S(t) S_rest^T``) applied
# to the target bone's rest orientation, after that rest has been turned (shortest arc) to
# point where the source bone points at rest: so a T-pose or A-pose target, any bone roll and
# any axis convention start from the same pose as ours.  Both rigs' facing (from their hip
# joints) and object transforms (scaled, rotated, parented armatures) are taken out in world
# space; the walk goes the way the target faces.  The pelvis path is the source's scaled by
# ``k`` = target leg / source leg (so step length / leg length and the period are the
# person's).  The legs are then posed by two-bone IK onto the source's ankle paths mapped the
# same way, and each planted foot is pinned: its sole points' slide is taken off the ankle
# and given back over the following swing (the target's foot is not ours).  The result is
# keyed as pose-bone bases in each bone's own rotation mode; a control rig (Rigify's
# generated rig) is keyed on its controls instead, each posed where its ORG bone should be
# with Blender evaluating the constraints and IK.  A rig whose rest is no standing body (a
# mocap import) starts from a standing frame of its own take (``reference='pose'``).
TRANSFER_SOURCE_CONTACT_M = 0.01  # a source sole point this close to its floor is planted
TRANSFER_ITERATIONS = 4   # reach, IK, floor and pinning passes (the slide left is < 1 mm after 3)
_ROOT_LIKE = ("root", "hips")   # kept upright as at rest (no direction to align)


@dataclass
class Transfer:
    """What :func:`transfer_walk` did.

    ``action`` the new action on the target; ``bone_map`` the map used; ``leg_scale`` target /
    source leg length; ``leg_length_m`` the target's (world metres); ``skate_m`` the largest
    slide of a planted target sole point (``gait_kinematics.foot_skate_m`` semantics);
    ``frames`` keyed; ``seconds`` to apply; ``unmapped_target`` the rig's bones left to follow
    their parents; ``notes`` for the user.
    """

    action: object
    bone_map: object
    leg_scale: float
    leg_length_m: float
    source_leg_length_m: float
    skate_m: float
    frames: np.ndarray
    seconds: float = 0.0
    unmapped_target: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    sole_points_m: np.ndarray | None = None
    pelvis_m: np.ndarray | None = None
    heads_m: dict = field(default_factory=dict)   # {our bone: (F, 3) world head of its target bone}


def _np(matrix) -> np.ndarray:
    return np.array([list(row) for row in matrix], float)


def _split_world(obj) -> tuple[np.ndarray, np.ndarray, float]:
    """``(M (4, 4), R (3, 3), s)``: an object's world matrix, its rotation and uniform scale."""
    m = _np(obj.matrix_world)
    lin = m[:3, :3]
    scale = float(np.cbrt(abs(np.linalg.det(lin))))
    return m, _project_rotation(lin / max(scale, 1e-12)), scale


def _facing(left_hip, right_hip) -> np.ndarray:
    """Horizontal unit forward direction of a body whose hips are at ``left_hip``/``right_hip``."""
    lateral = np.asarray(left_hip, float) - np.asarray(right_hip, float)
    lateral[2] = 0.0
    lateral = _unit(lateral)
    return np.cross(lateral, [0.0, 0.0, 1.0])  # left x up = forward (left +X -> forward -Y)


def _yaw_between(a, b) -> np.ndarray:
    return _yaw(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]))


class _Rig:
    """A target armature as arrays: bones in parent-first order, rest matrices, world matrix.

    ``reference``: ``'rest'`` (its rest pose is the pose the walk starts from) or ``'pose'``
    (its current pose is: a mocap import, whose rest is its file's offsets, stands in its
    take); the bones the walk leaves alone then keep that pose's relation to their parents.
    """

    def __init__(self, obj, reference: str = "rest"):
        self.obj = obj
        bones = list(obj.data.bones)
        depth = {}
        for b in bones:
            d, p = 0, b.parent
            while p is not None:
                d, p = d + 1, p.parent
            depth[b.name] = d
        bones.sort(key=lambda b: depth[b.name])
        self.names = [b.name for b in bones]
        self.index = {n: i for i, n in enumerate(self.names)}
        self.parent = np.array([self.index[b.parent.name] if b.parent else -1 for b in bones])
        self.rest = np.stack([_np(b.matrix_local) for b in bones])          # (B, 4, 4) armature
        self.tails = np.array([tuple(b.tail_local) for b in bones], float)
        self.lengths = np.array([b.length for b in bones], float)   # armature units
        self.world, self.rot, self.scale = _split_world(obj)
        self.ref_basis = np.broadcast_to(np.eye(4), self.rest.shape).copy()
        if reference == "pose":
            posed = np.stack([_np(obj.pose.bones[n].matrix) for n in self.names])
            self.ref_basis = np.stack([_np(obj.pose.bones[n].matrix_basis) for n in self.names])
            lengths = np.array([b.length for b in bones])
            ref, tails = posed, np.einsum("bij,bj->bi", posed[:, :3, :3], np.stack(
                [np.zeros_like(lengths), lengths, np.zeros_like(lengths)], axis=1)) + posed[:, :3, 3]
        elif reference == "rest":
            ref, tails = self.rest, self.tails
        else:
            raise ValueError(f"reference must be 'rest' or 'pose', not {reference!r}")
        self.ref = np.asarray(ref)    # (B, 4, 4) armature-space matrices of the reference pose
        self.rest_rot_w = self.rot @ np.stack([_project_rotation(r[:3, :3]) for r in ref])
        self.heads_w = self.to_world(ref[:, :3, 3])
        self.tails_w = self.to_world(tails)

    def to_world(self, p):
        return p @ self.world[:3, :3].T + self.world[:3, 3]

    def to_armature(self, p):
        inv = np.linalg.inv(self.world)
        return p @ inv[:3, :3].T + inv[:3, 3]

    def ancestors(self, i):
        out = []
        p = self.parent[i]
        while p >= 0:
            out.append(int(p))
            p = self.parent[p]
        return out

    def _order(self, anatomical: dict) -> list[int]:
        """Bones parents first, where a bone also waits for its anatomical parent."""
        deps = {i: {int(self.parent[i])} - {-1} for i in range(len(self.names))}
        for i, a in anatomical.items():
            deps[i].add(a)
        order, done = [], set()
        pending = list(range(len(self.names)))
        while pending:
            rest = [i for i in pending if not deps[i] <= done]
            ready = [i for i in pending if deps[i] <= done]
            if not ready:  # a cycle (should not happen): fall back to the rig's own order
                ready, rest = rest, []
            order += ready
            done.update(ready)
            pending = rest
        return order

    def fk(self, rot_w: dict, pos_w: dict, anatomical: dict | None = None) -> np.ndarray:
        """Posed armature-space matrices ``(F, B, 4, 4)``.

        ``rot_w``: ``{bone index: (F, 3, 3)}`` world orientations of driven bones (the others
        keep their rest relation to their parent); ``pos_w``: ``{bone index: (F, 3)}`` world
        head positions of bones that move freely (pelvis, root); ``anatomical``: ``{bone:
        bone}`` for driven bones whose head is carried by another driven bone that is not
        their parent in this rig (a control rig's ORG bones hang from its controls).
        """
        anatomical = anatomical or {}
        n = len(next(iter(rot_w.values())))
        pose = np.empty((n, len(self.names), 4, 4))
        inv_rest = np.linalg.inv(self.rest)
        rot_to_arm = self.rot.T
        for i in self._order(anatomical):
            p = anatomical.get(i, self.parent[i])
            own = self.rest[i] @ self.ref_basis[i]
            carried = np.broadcast_to(own, (n, 4, 4)) if p < 0 else pose[:, p] @ (inv_rest[p] @ own)[None]
            m = carried.copy()
            if i in rot_w:
                m[:, :3, :3] = rot_to_arm @ rot_w[i]
            if i in pos_w:
                m[:, :3, 3] = self.to_armature(pos_w[i])
            pose[:, i] = m
        return pose

    def basis(self, pose: np.ndarray, i: int) -> np.ndarray:
        """Pose-bone basis matrices ``(F, 4, 4)`` of bone ``i`` giving ``pose``."""
        p = self.parent[i]
        inv_rest = np.linalg.inv(self.rest[i])
        if p < 0:
            return inv_rest[None] @ pose[:, i]
        return (inv_rest @ self.rest[p])[None] @ np.linalg.inv(pose[:, p]) @ pose[:, i]


def _deformed_mesh_heights(obj) -> list:
    """World heights ``(V,)`` of the rest vertices of each mesh that ``obj`` deforms (an
    Armature modifier naming it); meshes without vertices are left out."""
    import bpy

    heights = []
    for other in bpy.data.objects:
        if other.type != "MESH" or not any(m.type == "ARMATURE" and m.object == obj for m in other.modifiers):
            continue
        co = np.empty(3 * len(other.data.vertices))
        other.data.vertices.foreach_get("co", co)
        if len(co):
            w = _np(other.matrix_world)
            heights.append((co.reshape(-1, 3) @ w[:3, :3].T + w[:3, 3])[:, 2])
    return heights


def _floor_z(obj, rig: _Rig) -> float:
    """World height of the target's floor: the lowest vertex of the meshes it deforms, else
    its lowest bone point."""
    lows = [float(z.min()) for z in _deformed_mesh_heights(obj)]
    if lows:
        return min(lows)
    return float(min(rig.heads_w[:, 2].min(), rig.tails_w[:, 2].min()))


def rest_is_standing(obj, bone_map) -> bool:
    """Whether an armature's rest pose stands (thighs and shins pointing down, head over the
    pelvis); a mocap import's rest, its file's joint offsets, often does not."""
    world, rot, _s = _split_world(obj)
    bones = obj.data.bones
    for s in ("L", "R"):
        for part in ("thigh", "shin"):
            b = bones[bone_map.bones[f"{part}.{s}"]]
            direction = _unit(rot @ (np.array(b.tail_local) - np.array(b.head_local)))
            if direction[2] > -0.7:
                return False
    top = bone_map.bones.get("head") or bone_map.bones.get("neck")
    if top is not None:
        return bool((rot @ np.array(bones[top].head_local))[2] > (rot @ np.array(bones[bone_map.bones["hips"]].head_local))[2])
    return True


def _take_foot_heights(obj, bone_map):
    """``(frames, heights (N, 4))``: ankle and ball heights (L, then R) over the armature's take."""
    import bpy

    ad = obj.animation_data
    if ad is None or ad.action is None:
        from gait_core.errors import GaitInputError

        raise GaitInputError("has a rest pose that is no standing body and no take to find one in",
                             source=f"armature '{obj.name}'",
                             hint="pose it standing (feet on the floor) and apply the gait from that pose")
    scene = bpy.context.scene
    before = (scene.frame_current, scene.frame_subframe)
    lo, hi = (int(round(v)) for v in ad.action.frame_range)
    frames = list(range(lo, hi + 1, max(1, (hi - lo) // 300)))
    heights = []
    try:
        for frame in frames:
            scene.frame_set(frame)
            w = obj.matrix_world
            heights.append([(w @ obj.pose.bones[bone_map.bones[f"{part}.{s}"]].head).z
                            for s in ("L", "R") for part in ("foot", "toe")])
    finally:
        scene.frame_set(before[0], subframe=before[1])
    return frames, np.array(heights)


def standing_reference_frame(obj, bone_map) -> int:
    """The frame of the armature's own take where both its feet are lowest at once (double
    support): a standing pose to retarget from when its rest pose is not one."""
    frames, heights = _take_foot_heights(obj, bone_map)
    # Each ankle and ball as near its own lowest as at once possible: both feet down and as
    # flat as a walk has them (one on the heel, one on the toes).
    return int(frames[int(np.argmin((heights - heights.min(axis=0)).max(axis=1)))])


def flat_foot_frames(obj, bone_map) -> dict:
    """``{'L': frame, 'R': frame}``: where each foot of the armature's take is flat on the
    floor (its ankle and ball both nearest their lowest): where its sole is measured."""
    frames, heights = _take_foot_heights(obj, bone_map)
    low = heights - heights.min(axis=0)
    return {s: int(frames[int(np.argmin(low[:, 2 * i:2 * i + 2].max(axis=1)))]) for i, s in enumerate("LR")}


def rig_height_m(obj, reference: str = "rest") -> tuple[float, float]:
    """``(height, floor z)`` of an armature in world metres: its deformed meshes' extent (at
    rest), or its bones' when it has no mesh (in its current pose with ``reference='pose'``)."""
    rig = _Rig(obj, reference)
    heights = _deformed_mesh_heights(obj)
    tops, lows = [float(z.max()) for z in heights], [float(z.min()) for z in heights]
    if not tops:
        zs = np.concatenate([rig.heads_w[:, 2], rig.tails_w[:, 2]])
        tops, lows = [float(zs.max())], [float(zs.min())]
    return max(tops) - min(lows), min(lows)


def _sample_source(src_obj, action, frames):
    """World orientations ``(F, B, 3, 3)`` and heads ``(F, B, 3)`` of our bones, as Blender
    evaluates ``action`` on ``src_obj``; and the rest ones ``(B, 3, 3)``, ``(B, 3)``."""
    import bpy

    from . import _action_api

    scene = bpy.context.scene
    before = _action_api.assigned(src_obj)
    frame_before = (scene.frame_current, scene.frame_subframe)
    names = skeleton.BONE_NAMES
    rots = np.empty((len(frames), len(names), 3, 3))
    heads = np.empty((len(frames), len(names), 3))
    world, _r, _s = _split_world(src_obj)
    try:
        _action_api.assign(src_obj, action)
        for f, frame in enumerate(frames):
            whole = math.floor(frame)
            scene.frame_set(int(whole), subframe=float(frame - whole))
            world = _np(src_obj.matrix_world)
            for b, name in enumerate(names):
                m = world @ _np(src_obj.pose.bones[name].matrix)
                rots[f, b] = m[:3, :3]
                heads[f, b] = m[:3, 3]
    finally:
        _action_api.restore(src_obj, before)
        scene.frame_set(frame_before[0], subframe=frame_before[1])
    rots = _project_rotation(rots)
    rest = np.stack([world @ _np(src_obj.data.bones[n].matrix_local) for n in names])
    return rots, heads, _project_rotation(rest[:, :3, :3]), rest[:, :3, 3]


def _sole_rest_points(rig: _Rig, bones: dict, floor_z: float, forward, feet=None) -> dict:
    """Per side ``[(bone index, point (4,) in the bone's frame)] * 3``: heel, ball, tip on the floor.

    Heel and ball belong to the foot (the ball is its front end: the toes bend about it), the
    tip to the toe; a toe that is only a stub (a mocap import's end joint, pointing anywhere)
    or missing has no tip of its own: the foot rolls over its ball.  ``feet``: ``{side:
    {bone index: armature matrix}}`` of the foot and toe where that foot stands flat (a mocap
    take's frame), else the reference pose's.
    """
    out = {}
    inv_world = np.linalg.inv(rig.world)
    for s in ("L", "R"):
        foot = rig.index[bones[f"foot.{s}"]]
        toe = rig.index.get(bones.get(f"toe.{s}", ""), None)
        mats = (feet or {}).get(s) or {i: rig.ref[i] for i in (foot, toe) if i is not None}
        head = {i: rig.to_world(m[:3, 3]) for i, m in mats.items()}
        ankle = head[foot]
        ball = head[toe] if toe is not None else rig.to_world((mats[foot] @ [0.0, rig.lengths[foot], 0.0, 1.0])[:3])
        length = np.linalg.norm((ball - ankle)[:2])
        stub = toe is None or rig.lengths[toe] * rig.scale < 0.25 * length
        along = np.asarray(forward) * length
        tip = ball if stub else rig.to_world((mats[toe] @ [0.0, rig.lengths[toe], 0.0, 1.0])[:3])
        heel = ankle - 0.3 * along
        side = []
        for bone, point in ((foot, heel), (foot, ball), (foot if stub else toe, tip)):
            world = np.array([point[0], point[1], floor_z, 1.0])
            side.append((bone, np.linalg.inv(mats[bone]) @ (inv_world @ world)))
        out[s] = side
    return out


def _posed_points(rig: _Rig, pose, points) -> np.ndarray:
    """World positions ``(F, P, 3)`` of points given in their bones' frames."""
    return np.stack([rig.to_world((pose[:, bone] @ local)[:, :3]) for bone, local in points], axis=1)


def _stance_runs(mask):
    runs, t = [], 0
    while t < len(mask):
        if mask[t]:
            e = t
            while e < len(mask) and mask[e]:
                e += 1
            runs.append((t, e))
            t = e
        else:
            t += 1
    return runs


def _pin_corrections(points, weight):
    """Horizontal ankle corrections ``(F, 3)`` undoing a foot's slide while it is planted.

    ``points (F, 3, 3)`` the target foot's sole points; ``weight (F, 3)`` how firmly the
    source's corresponding points are down (1 on the floor, 0 off it).  Within a planted run
    the weighted mean slide of the sole points is taken off; after the run the correction
    goes back to 0 linearly over the swing, so the next step lands where the walk puts it.
    """
    n = len(points)
    planted = weight.sum(axis=1) > 0
    corr = np.zeros((n, 3))
    runs = _stance_runs(planted)
    for k, (s, e) in enumerate(runs):
        slide = np.zeros(3)
        for t in range(s + 1, e):
            w = np.minimum(weight[t], weight[t - 1])   # points down on both frames
            if w.sum() > 0:
                step = (points[t] - points[t - 1])[:, :2]
                slide[:2] += (w[:, None] * step).sum(axis=0) / w.sum()
            corr[t] = -slide
        nxt = runs[k + 1][0] if k + 1 < len(runs) else n
        gap = nxt - e
        for j, t in enumerate(range(e, nxt)):
            corr[t] = corr[e - 1] * (1.0 - (j + 1) / (gap + 1))
    return corr


def _ik(rig, rot_w, pose, legs, ankle_goal, forward):
    """Turn each leg's thigh and shin (world orientations in ``rot_w``) so the ankle reaches
    ``ankle_goal[side] (F, 3)``; the knee stays in the plane of its current bend."""
    for s, (thigh, shin, foot) in legs.items():
        hip = rig.to_world(pose[:, thigh, :3, 3])
        knee = rig.to_world(pose[:, shin, :3, 3])
        ankle = rig.to_world(pose[:, foot, :3, 3])
        upper = float(np.linalg.norm(knee - hip, axis=1).mean())   # rigid: the same every frame
        lower = float(np.linalg.norm(ankle - knee, axis=1).mean())
        goal = ankle_goal[s]
        reach = goal - hip
        dist = np.linalg.norm(reach, axis=1)
        limit = np.clip(dist, np.abs(upper - lower) + 1e-4, 0.9995 * (upper + lower))
        goal = hip + reach / np.maximum(dist, 1e-9)[:, None] * limit[:, None]
        # Knees bend forward: a straight leg's pole is in front of its knee.
        new_knee = _two_bone_ik(hip, goal, knee + 0.05 * upper * np.asarray(forward), upper, lower)
        turn_thigh = _shortest_arc(knee - hip, new_knee - hip)
        turn_shin = _shortest_arc(ankle - knee, goal - new_knee)
        rot_w[thigh] = turn_thigh @ rot_w[thigh]
        rot_w[shin] = turn_shin @ rot_w[shin]


def _leg_length(heads, bones_idx):
    total = 0.0
    for s in ("L", "R"):
        hip, knee, ankle = (heads[bones_idx[f"{b}.{s}"]] for b in ("thigh", "shin", "foot"))
        total += np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    return total / 2.0


def transfer_walk(source_obj, source_action, target_obj, bone_map, *, frames=None,
                  name: str = "gait.walk", pin_feet: bool = True, make_active: bool = True,
                  reference: str = "rest", foot_frames: dict | None = None) -> Transfer:
    """Retarget the walk ``source_action`` plays on our ``source_obj`` onto ``target_obj``.

    Parameters
    ----------
    source_obj : bpy.types.Object
        An armature with the standard character's bones (``blend_assets/skeleton.py``).
    source_action : bpy.types.Action
        The walk it plays (e.g. the built character's mixed walk).
    target_obj : bpy.types.Object
        Any humanoid armature; nothing of it is changed but its active action.
    bone_map : blend_assets.bone_map.BoneMap
        Our bone -> its bone (validated here).
    frames : sequence of float, optional
        Frames to key (default the action's frame range, every frame).
    name : str
        Name of the new action (Blender numbers it when taken: a second apply makes a second
        action).
    pin_feet : bool
        Two-bone IK onto the source's ankle paths and planted-foot pinning (else rotations and
        root motion only).
    make_active : bool
        Assign the new action (with its slot) to the target.
    reference : {'rest', 'pose'}
        The target's pose that corresponds to our rest: its rest pose, or its pose as it
        stands now (for a mocap import, whose rest is its file's joint offsets: see
        :func:`standing_reference_frame`).
    foot_frames : dict, optional
        ``{'L': frame, 'R': frame}`` of the target's take where each foot stands flat
        (:func:`flat_foot_frames`): its sole is measured there rather than in the reference
        pose (which, in a walk, has a heel or the toes up).

    Returns
    -------
    Transfer

    Raises
    ------
    blend_assets.bone_map.BoneMapError
        The map does not fit (names the bones).
    """
    import time

    import bpy

    from . import _action_api
    from . import bone_map as bone_map_module

    started = time.perf_counter()
    bone_map_module.validate(bone_map, target_obj.data.bones.keys(), rig_name=f"armature '{target_obj.name}'")
    missing = [n for n in skeleton.BONE_NAMES if n not in source_obj.data.bones]
    if missing:
        from gait_core.errors import GaitInputError

        raise GaitInputError(f"has no bone(s) {', '.join(missing[:5])}", source=source_obj.name,
                             hint="the source must be the standard character's rig")
    if frames is None:
        lo, hi = source_action.frame_range
        frames = np.arange(int(math.floor(lo)), int(math.ceil(hi)) + 1, dtype=float)
    frames = np.asarray(frames, float)
    bpy.context.view_layer.update()
    _check_target(target_obj, bone_map)

    rig = _Rig(target_obj, reference)   # before sampling: the target's pose now is the reference
    feet = _flat_feet(target_obj, rig, bone_map, foot_frames) if foot_frames else None
    src_rot, src_heads, src_rest_rot, src_rest_heads = _sample_source(source_obj, source_action, frames)
    bones = dict(bone_map.bones)
    mapped = {ours: rig.index[t] for ours, t in bones.items()}
    ours = {n: i for i, n in enumerate(skeleton.BONE_NAMES)}

    # Facing and proportions.
    f_src = _facing(src_rest_heads[ours["thigh.L"]], src_rest_heads[ours["thigh.R"]])
    f_tgt = _facing(rig.heads_w[mapped["thigh.L"]], rig.heads_w[mapped["thigh.R"]])
    turn = _yaw_between(f_src, f_tgt)
    src_leg = _leg_length(src_rest_heads, ours)
    tgt_leg = _leg_length(rig.heads_w, mapped)
    k = tgt_leg / src_leg
    src_floor = _source_floor(source_obj)
    tgt_floor = _floor_z(target_obj, rig) if feet is None else feet.pop("floor_z")
    pelvis_s0 = src_rest_heads[ours["hips"]]
    pelvis_t0 = rig.heads_w[mapped["hips"]]
    c_s = np.array([pelvis_s0[0], pelvis_s0[1], src_floor])
    c_t = np.array([pelvis_t0[0], pelvis_t0[1], tgt_floor])

    def place(x):  # source world point -> target world point (similarity)
        return c_t + k * (x - c_s) @ turn.T

    # Rotations: world delta from rest, in the target's heading, on the aligned target rest.
    rot_w = {}
    for our_name, ti in mapped.items():
        oi = ours[our_name]
        delta = src_rot[:, oi] @ src_rest_rot[oi].T
        delta = turn[None] @ delta @ turn.T[None]
        rest_t = rig.rest_rot_w[ti]
        if our_name not in _ROOT_LIKE:
            src_dir = turn @ src_rest_rot[oi][:, 1]
            rest_t = _shortest_arc(rest_t[:, 1], src_dir) @ rest_t
        rot_w[ti] = _project_rotation(delta @ rest_t[None])
    pelvis = pelvis_t0 + k * (src_heads[:, ours["hips"]] - pelvis_s0) @ turn.T
    pos_w = {mapped["hips"]: pelvis}
    root_i = mapped.get("root")
    if root_i is not None and root_i in rig.ancestors(mapped["hips"]):
        shift = pelvis - pelvis_t0
        shift[:, 2] = 0.0
        pos_w[root_i] = rig.heads_w[root_i] + shift
    # Our chain, where the rig's hierarchy does not carry it (control rigs).
    anatomical = {}
    for our_name, ti in mapped.items():
        up = skeleton.PARENTS.get(our_name)
        while up is not None and up not in mapped:
            up = skeleton.PARENTS.get(up)
        if up is not None and our_name not in _ROOT_LIKE and mapped[up] not in rig.ancestors(ti):
            anatomical[ti] = mapped[up]
    pose = rig.fk(rot_w, pos_w, anatomical)

    soles = _sole_rest_points(rig, bones, tgt_floor, f_tgt, feet)
    legs = {s: (mapped[f"thigh.{s}"], mapped[f"shin.{s}"], mapped[f"foot.{s}"]) for s in ("L", "R")}
    notes = []
    if pin_feet:
        src_contacts = _source_soles(source_obj, src_rot, src_heads, src_rest_rot, src_rest_heads)
        goal, contact, weight = {}, {}, {}
        for s in ("L", "R"):
            ankle_s = src_heads[:, ours[f"foot.{s}"]]
            # Feet as far apart as the target's hip joints (not its rest stance: an A-pose
            # stands with its feet apart), ankles as high as its own.
            offset = rig.heads_w[mapped[f"thigh.{s}"]] - place(src_rest_heads[ours[f"thigh.{s}"]])
            offset[2] = rig.heads_w[mapped[f"foot.{s}"]][2] - place(src_rest_heads[ours[f"foot.{s}"]])[2]
            goal[s] = place(ankle_s) + offset
            side_pts = src_contacts[:, 3 * "LR".index(s):3 * "LR".index(s) + 3]
            # The source's own planted points (its walk pins them onto its floor).
            weight[s] = np.clip(1.0 - (side_pts[..., 2] - src_floor) / TRANSFER_SOURCE_CONTACT_M, 0.0, 1.0)
            contact[s] = weight[s].sum(axis=1) > 0
        for _ in range(TRANSFER_ITERATIONS):
            # The pelvis comes down where a leg cannot reach its ankle goal.
            drop = np.zeros(len(frames))
            for s, (thigh, shin, foot) in legs.items():
                hip = rig.to_world(pose[:, thigh, :3, 3])
                knee = rig.to_world(pose[:, shin, :3, 3])
                ankle = rig.to_world(pose[:, foot, :3, 3])
                r = 0.999 * (np.linalg.norm(knee - hip, axis=1) + np.linalg.norm(ankle - knee, axis=1))
                horiz = np.linalg.norm((goal[s] - hip)[:, :2], axis=1)
                need = (hip[:, 2] - goal[s][:, 2]) - np.sqrt(np.maximum(r ** 2 - horiz ** 2, 0.0))
                drop = np.maximum(drop, need)
            if drop.max() > 1e-6:
                pos_w[mapped["hips"]] = pos_w[mapped["hips"]] - drop[:, None] * np.array([0.0, 0.0, 1.0])
                pose = rig.fk(rot_w, pos_w, anatomical)
            _ik(rig, rot_w, pose, legs, goal, f_tgt)
            pose = rig.fk(rot_w, pos_w, anatomical)
            for s in ("L", "R"):
                pts = _posed_points(rig, pose, soles[s])
                low = pts[..., 2].min(axis=1) - tgt_floor
                # A planted foot stands on the floor; no foot goes through it.
                lift = np.where(contact[s], -low, np.maximum(-low, 0.0))
                goal[s] = goal[s] + lift[:, None] * np.array([0.0, 0.0, 1.0])
                pin = _pin_corrections(pts, weight[s])
                goal[s] = goal[s] + pin
            _ik(rig, rot_w, pose, legs, goal, f_tgt)
            pose = rig.fk(rot_w, pos_w, anatomical)
    points = np.concatenate([_posed_points(rig, pose, soles[s]) for s in ("L", "R")], axis=1)
    skate = float(gk.foot_skate_m(points - np.array([0.0, 0.0, tgt_floor]), contact_height_m=0.03,
                                  touch_height_m=0.005))

    # Keys: the driven bones, the unmapped bones between them and the rig's top (identity), and
    # the location of the pelvis (and root).
    driven = set(rot_w)
    for i in list(driven):
        driven.update(rig.ancestors(i))
    action, slot, bag = _action_api.new_action(name, slot_name=target_obj.name)
    linear = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value

    def key(data_path, index, group, values):
        fc = _action_api.new_fcurve(bag, data_path, index=index, group=group)
        fc.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2], co[1::2] = frames, values
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [linear] * len(frames))
        fc.update()

    if bone_map.controls:
        _key_controls(target_obj, rig, pose, bone_map, frames, key)
    else:
        for i in sorted(driven):
            # Location too wherever the rig lets a bone move (a mocap import keys it on every
            # bone): the pose is then the walk's whatever the rig played before.
            free = i in pos_w or not target_obj.data.bones[rig.names[i]].use_connect
            _key_basis(key, target_obj.pose.bones[rig.names[i]], rig.basis(pose, i), location=free)
    action.use_frame_range = True
    action.frame_start, action.frame_end = float(frames[0]), float(frames[-1])
    action["gait_bone_map"] = bone_map.name
    action["gait_source_action"] = source_action.name
    action["gait_leg_scale"] = float(k)
    action["gait_skate_m"] = skate
    if make_active:
        ad = target_obj.animation_data or target_obj.animation_data_create()
        previous = ad.action
        if previous is not None and previous != action and not previous.use_fake_user \
                and _action_api.other_users(previous, target_obj) == 0:
            previous.use_fake_user = True  # it would otherwise be lost on save
            notes.append(f"kept the rig's previous action '{previous.name}' (fake user)")
        _action_api.assign(target_obj, action, slot)
    unmapped = [n for i, n in enumerate(rig.names) if i not in driven]
    return Transfer(action=action, bone_map=bone_map, leg_scale=float(k), leg_length_m=float(tgt_leg),
                    source_leg_length_m=float(src_leg), skate_m=skate, frames=frames,
                    seconds=time.perf_counter() - started, unmapped_target=unmapped, notes=notes,
                    sole_points_m=points, pelvis_m=pos_w[mapped["hips"]],
                    heads_m={o: rig.to_world(pose[:, ti, :3, 3]) for o, ti in mapped.items()})


def _key_basis(key, pb, basis, *, location: bool) -> None:
    """Key basis matrices ``(F, 4, 4)`` on pose bone ``pb`` in its own rotation mode (the
    rig's modes are left as they are)."""
    from mathutils import Quaternion

    name = pb.name
    path = f'pose.bones["{name}"]'
    q = _continuous(_matrix_to_quat(_project_rotation(basis[:, :3, :3])))
    mode = pb.rotation_mode
    if mode == "QUATERNION":
        for c in range(4):
            key(path + ".rotation_quaternion", c, name, q[:, c])
    elif mode == "AXIS_ANGLE":
        aa = []
        for qq in q:
            axis, angle = Quaternion(qq).to_axis_angle()
            aa.append((angle, *axis))
        aa = np.array(aa)
        for c in range(4):
            key(path + ".rotation_axis_angle", c, name, aa[:, c])
    else:
        eul, prev = [], None
        for qq in q:
            e = Quaternion(qq).to_euler(mode) if prev is None else Quaternion(qq).to_euler(mode, prev)
            eul.append(tuple(e))
            prev = e
        eul = np.array(eul)
        for c in range(3):
            key(path + ".rotation_euler", c, name, eul[:, c])
    if location:
        for c in range(3):
            key(path + ".location", c, name, basis[:, c, 3])


def _key_controls(target_obj, rig: _Rig, pose, bone_map, frames, key) -> None:
    """Key a control rig (Rigify's generated rig): each control is posed, frame by frame, where
    the bone it follows should be (``pose``), parents first, with Blender evaluating the rig's
    constraints and IK between levels; the controls' resulting bases and the switches are keyed.

    The rig's own animation (active action, NLA) is switched off while it is posed and put back.
    """
    import bpy
    from mathutils import Matrix

    from . import _action_api

    view_layer = bpy.context.view_layer
    pbs = target_obj.pose.bones
    controls = [(c, rig.index[b]) for c, b in bone_map.controls.items()]
    depth = {c: len(rig.ancestors(rig.index[c])) for c, _b in controls}
    levels = sorted({depth[c] for c, _b in controls})
    ad = target_obj.animation_data
    before = _action_api.assigned(target_obj)
    use_nla = ad.use_nla if ad is not None else None
    saved = {c: pbs[c].matrix_basis.copy() for c, _b in controls}
    saved_props = {(b, p): pbs[b].get(p) for b, props in bone_map.switches.items() for p in props}
    out = {c: np.empty((len(frames), 4, 4)) for c, _b in controls}
    try:
        if ad is not None:
            ad.action = None
            ad.use_nla = False
        for b, props in bone_map.switches.items():
            for p, value in props.items():
                pbs[b][p] = float(value)
        for c, _b in controls:
            pbs[c].matrix_basis = Matrix.Identity(4)
        for f in range(len(frames)):
            for level in levels:
                for c, b in controls:
                    if depth[c] == level:
                        want = pose[f, b] @ np.linalg.inv(rig.rest[b]) @ rig.rest[rig.index[c]]
                        pbs[c].matrix = Matrix(want.tolist())
                view_layer.update()
            for c, _b in controls:
                out[c][f] = _np(pbs[c].matrix_basis)
    finally:
        for c, m in saved.items():
            pbs[c].matrix_basis = m
        for (b, p), value in saved_props.items():
            if value is None:
                del pbs[b][p]
            else:
                pbs[b][p] = value
        if ad is not None:
            _action_api.restore(target_obj, before)
            ad.use_nla = use_nla
        view_layer.update()
    for c, _b in controls:
        _key_basis(key, pbs[c], out[c], location=True)
    for b, props in bone_map.switches.items():
        for p, value in props.items():
            key(f'pose.bones["{b}"]["{p}"]', 0, b, np.full(len(frames), float(value)))


def _flat_feet(obj, rig: _Rig, bone_map, foot_frames) -> dict:
    """``{side: {bone index: armature matrix}}`` of each foot and toe at its flat frame, and
    ``floor_z``: the lowest of those feet's joints (world)."""
    import bpy

    scene = bpy.context.scene
    before = (scene.frame_current, scene.frame_subframe)
    out, lows = {}, []
    try:
        for side, frame in foot_frames.items():
            scene.frame_set(int(frame))
            names = [bone_map.bones[f"foot.{side}"]] + ([bone_map.bones[f"toe.{side}"]]
                                                        if f"toe.{side}" in bone_map.bones else [])
            out[side] = {rig.index[n]: _np(obj.pose.bones[n].matrix) for n in names}
            for i, m in out[side].items():
                lows.append(rig.to_world(m[:3, 3])[2])
    finally:
        scene.frame_set(before[0], subframe=before[1])
    out["floor_z"] = float(min(lows))
    return out


def _check_target(obj, bone_map) -> None:
    """One clear error for a target this transfer cannot animate faithfully."""
    from gait_core.errors import GaitInputError

    lin = np.array([list(r) for r in obj.matrix_world.to_3x3()])
    scales = np.linalg.norm(lin, axis=0)
    if scales.max() > 1.0001 * scales.min():
        raise GaitInputError(f"has a non-uniform scale ({', '.join(f'{v:.3g}' for v in scales)}) in the scene",
                             source=f"armature '{obj.name}'",
                             hint="apply the scale (Object > Apply > Scale) or scale it evenly, then apply the gait")
    pelvis = obj.data.bones[bone_map.bones["hips"]]
    if pelvis.use_connect:
        raise GaitInputError(f"its pelvis bone '{pelvis.name}' is connected to '{pelvis.parent.name}', so it "
                             "cannot carry the walk's root motion", source=f"armature '{obj.name}'",
                             hint="map 'hips' to an unconnected bone (the rig's hips or root)")
    short = [f"{ours} -> {name}" for ours, name in bone_map.bones.items() if obj.data.bones[name].length < 1e-6]
    if short:
        raise GaitInputError(f"has zero-length bone(s): {', '.join(short)}", source=f"armature '{obj.name}'",
                             hint="give those bones a length in Edit Mode")


def _source_floor(source_obj) -> float:
    """World height of our rig's floor (its rest sole points)."""
    from . import motion

    rest = motion.rest_pose_of(source_obj)
    world, _r, _s = _split_world(source_obj)
    return float((np.asarray(rest.contacts) @ world[:3, :3].T + world[:3, 3])[:, 2].min())


def _source_soles(source_obj, rot, heads, rest_rot, rest_heads) -> np.ndarray:
    """World sole points ``(F, 6, 3)`` of our posed rig (gait_kinematics.CONTACT_POINT_NAMES)."""
    from . import motion

    rest = motion.rest_pose_of(source_obj)
    world, _r, _s = _split_world(source_obj)
    out = []
    for bone, point in zip(gk.CONTACT_BONES, np.asarray(rest.contacts)):
        b = skeleton.BONE_NAMES.index(bone)
        p_w = world[:3, :3] @ point + world[:3, 3]
        local = rest_rot[b].T @ (p_w - rest_heads[b])   # world units, in the bone's rest frame
        out.append(heads[:, b] + np.einsum("fij,j->fi", rot[:, b], local))
    return np.stack(out, axis=1)
