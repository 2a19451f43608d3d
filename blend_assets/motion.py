"""Walk actions of the standard character in Blender: the 7 motion standard models and blends.

The motion itself comes from :mod:`blend_assets.gait_kinematics` (pure numpy); this module
writes it as Blender actions and reads it back.

Actions
-------
- Named ``gait.<model>`` (``gait.average``, ...), one slot (``OB<rig name>``, id type
  OBJECT), quaternion rotation keys on the pose bones and location keys on ``root``
  (forward, along -Y) and ``hips`` (vertical bob and lateral sway).
- One gait cycle: keys on every frame 0..32 (30 fps; 32 frames = 1.067 s), frame 0 = right
  heel strike, frame 32 = frame 0 (the root one stride further).  Every F-curve has a
  Cycles modifier: rotations and the hips repeat; the root location uses "Repeat with
  Offset", so playing past frame 32 keeps walking forward by one stride per cycle, with no
  pop.  ``action.use_cyclic`` is set and the manual frame range is 0..32.  Keys are Bezier
  (auto-clamped handles): exact at whole frames; between frames the feet may drift by a few
  mm more than on the keys (sub-frame skate ~1 cm vs ~0.6 cm).
- Custom properties on the action: ``gait_model``/``gait_rates_json``,
  ``gait_period_frames``, ``gait_fps``, ``gait_cycles``, ``gait_stride_m``, ``gait_step_m``,
  ``gait_speed_mps``, ``gait_skate_m``.
- Anatomical angles become pose quaternions through each bone's rest matrix
  (``bone.matrix_local``), so any roll works; the root motion is solved for the rig's own
  rest bones (so a taller or shorter blended body does not skate either).

Layered actions (slots, layers, keyframe strips, channelbags) are written and assigned through
:mod:`blend_assets._action_api`, the one layer that knows how Blender 4.5 LTS and 5.0 differ.
Re-writing an action of the same name never deletes one that another rig or an NLA strip uses
(it is kept as ``<name>.previous``).
"""
from __future__ import annotations

import json
import math

import numpy as np

import bpy

from . import _action_api
from . import gait_kinematics as gk
from . import skeleton

__all__ = [
    "ACTION_PREFIX",
    "action_name",
    "rest_pose_of",
    "build_bare_armature",
    "create_walk_actions",
    "mix_walk_actions",
    "assign_action",
    "sample_action",
]

ACTION_PREFIX = "gait."


def action_name(model: str) -> str:
    """``'average'`` -> ``'gait.average'``."""
    return ACTION_PREFIX + model


def _error(problem, source, hint=None):
    from gait_core.errors import GaitInputError

    return GaitInputError(problem, source=source, hint=hint)


def _check_rig(rig_obj):
    if rig_obj is None or getattr(rig_obj, "type", None) != "ARMATURE":
        raise _error("is not an armature object", source=getattr(rig_obj, "name", repr(rig_obj)),
                     hint="pass the character's rig (blend_assets.character.build_character)")
    missing = [n for n in skeleton.BONE_NAMES if n not in rig_obj.data.bones]
    if missing:
        raise _error(f"has no bone(s) {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}",
                     source=rig_obj.name, hint="the rig must have the bones of blend_assets/skeleton.py")


def rest_pose_of(rig_obj) -> gk.RestPose:
    """The rig's rest bones (armature space) as a :class:`gait_kinematics.RestPose`."""
    _check_rig(rig_obj)
    bones = rig_obj.data.bones
    joints = {n: (tuple(bones[n].head_local), tuple(bones[n].tail_local)) for n in skeleton.BONE_NAMES}
    return gk.rest_pose_from_joints(joints)


def build_bare_armature(name: str = "GaitRig", *, collection=None):
    """An armature with skeleton.py's bones and rolls (local X ~ world +X), no mesh.

    A stand-in for tests and tools when the full character is not wanted.  Returns the
    armature object, linked to ``collection`` (default: the scene's master collection).
    """
    from mathutils import Vector

    collection = bpy.context.scene.collection if collection is None else collection
    arm = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm)
    collection.objects.link(rig)
    view_layer = bpy.context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        x_axis = np.array([1.0, 0.0, 0.0])
        for bone_name in skeleton.BONE_NAMES:
            parent, head, tail = skeleton.BONES[bone_name]
            eb = arm.edit_bones.new(bone_name)
            eb.head, eb.tail = head, tail
            y = np.subtract(tail, head) / np.linalg.norm(np.subtract(tail, head))
            x = x_axis - x_axis @ y * y
            x /= np.linalg.norm(x)
            eb.align_roll(Vector(np.cross(x, y)))  # roll: local Z = X x Y, so local X ~ +X
            if parent:
                eb.parent = arm.edit_bones[parent]
                eb.use_connect = False
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    return rig


# ----- writing actions ------------------------------------------------------------------
def _new_action(name: str, rig_obj):
    """A new action ``name`` for ``rig_obj``: ``(action, channelbag)``.

    An existing action of that name is replaced only when nothing but ``rig_obj`` (as its
    active action) and its fake user uses it; if another rig, an NLA strip or anything else
    does, it is kept, renamed ``<name>.previous``, so nobody's animation is lost.
    """
    action, _slot, channels = _action_api.replace_action(name, rig_obj)
    action.use_fake_user = True
    return action, channels


def _keys(channels, data_path, index, group, frames, values, cycle_mode):
    fc = _action_api.new_fcurve(channels, data_path, index=index, group=group)
    fc.keyframe_points.add(len(frames))
    co = np.empty(2 * len(frames))
    co[0::2] = frames
    co[1::2] = values
    fc.keyframe_points.foreach_set("co", co)
    if cycle_mode is not None:
        mod = fc.modifiers.new("CYCLES")
        mod.mode_before = mod.mode_after = cycle_mode
    fc.update()
    return fc


def _rest_rotations(rig_obj):
    """(B, 4) quaternions (w, x, y, z) of each bone's rest orientation in armature space."""
    out = np.empty((len(skeleton.BONE_NAMES), 4))
    for i, name in enumerate(skeleton.BONE_NAMES):
        q = rig_obj.data.bones[name].matrix_local.to_quaternion()
        out[i] = (q.w, q.x, q.y, q.z)
    return out


def _write_cycle_action(rig_obj, name, cycle, frames, *, period_frames, cyclic, props):
    """Key ``cycle`` sampled at ``frames`` into a new action ``name``."""
    rotations, root_m, hips_m = cycle.sample(frames, period_frames=period_frames)
    rest_q = _rest_rotations(rig_obj)
    # Armature-axis delta Q -> pose basis: R_rest^-1 Q R_rest.
    conj = rest_q * np.array([1.0, -1.0, -1.0, -1.0])
    basis = gk.quat_multiply(conj[None], gk.quat_multiply(rotations, rest_q[None]))
    # One hemisphere per channel (no flips between keys; first and last key equal).
    basis *= np.where(basis[..., :1] < 0, -1.0, 1.0)
    for b in range(1, len(basis)):
        flip = np.sum(basis[b] * basis[b - 1], axis=-1) < 0
        basis[b, flip] *= -1.0

    action, channels = _new_action(name, rig_obj)
    rot_mode = "REPEAT" if cyclic else None
    for i, bone in enumerate(skeleton.BONE_NAMES):
        path = f'pose.bones["{bone}"].rotation_quaternion'
        for k in range(4):
            _keys(channels, path, k, bone, frames, basis[:, i, k], rot_mode)
    for bone, loc_m, mode in (("root", root_m, "REPEAT_OFFSET"), ("hips", hips_m, "REPEAT")):
        rest = np.array(rig_obj.data.bones[bone].matrix_local.to_3x3())
        # The parent (none / root) is never rotated, so the armature-space offset maps to
        # the bone's location channel through its rest orientation.
        local = loc_m @ rest  # (F, 3): rest^T @ loc for each frame
        path = f'pose.bones["{bone}"].location'
        for k in range(3):
            _keys(channels, path, k, bone, frames, local[:, k], mode if cyclic else None)
    action.use_frame_range = True
    action.frame_start, action.frame_end = float(frames[0]), float(frames[-1])
    action.use_cyclic = bool(cyclic)
    for key, value in props.items():
        action[key] = value
    return action


def _cycle_props(cycle, *, period_frames, fps, cycles):
    metrics = gk.cycle_metrics(cycle, period_s=period_frames / fps)
    return {
        "gait_rates_json": json.dumps(cycle.rates),
        "gait_asymmetry_json": json.dumps(cycle.asymmetry or {}),
        "gait_period_frames": float(period_frames),
        "gait_fps": float(fps),
        "gait_cycles": int(cycles),
        "gait_stride_m": float(cycle.stride_m),
        "gait_step_m": float(metrics["step_m"]),
        "gait_speed_mps": float(metrics["speed_mps"]),
        "gait_skate_m": float(metrics["skate_m"]),
    }


def _prepare_rig(rig_obj):
    for pb in rig_obj.pose.bones:
        pb.rotation_mode = "QUATERNION"


def create_walk_actions(rig_obj) -> dict:
    """Write the 7 standard walk actions for ``rig_obj``.

    Existing actions of the same names are replaced (kept as ``<name>.previous`` when anything
    besides this rig uses them).  The rig's pose bones are switched to
    quaternion rotation; no action is assigned (see :func:`assign_action`).

    Parameters
    ----------
    rig_obj : bpy.types.Object
        An armature with the bones of ``blend_assets/skeleton.py`` (any roll, any body
        proportions: the root motion is solved for its rest bones).

    Returns
    -------
    dict of str -> bpy.types.Action
        ``{model: action}`` for every name in ``gait_kinematics.MODEL_NAMES``.
    """
    _check_rig(rig_obj)
    _prepare_rig(rig_obj)
    rest = rest_pose_of(rig_obj)
    frames = np.arange(gk.CYCLE_FRAMES + 1, dtype=float)
    out = {}
    for model in gk.MODEL_NAMES:
        cycle = gk.walk_cycle(model, rest=rest)
        props = _cycle_props(cycle, period_frames=gk.CYCLE_FRAMES, fps=gk.FPS, cycles=1)
        props["gait_model"] = model
        out[model] = _write_cycle_action(rig_obj, action_name(model), cycle, frames,
                                         period_frames=gk.CYCLE_FRAMES, cyclic=True, props=props)
    return out


def mix_walk_actions(rig_obj, rates, *, name: str = "gait.mix", cycles: int = 4,
                     period_s: float | None = None, fps: float = gk.FPS, speed_scale: float = 1.0,
                     asymmetry=None):
    """A blend of the standard walk models, time-scaled and baked for ``cycles`` cycles.

    The models are blended phase-aligned (per-bone quaternions: sign-aligned, normalized
    weighted sum), then the root motion is solved for the blend on this rig, so the blend
    does not skate either.

    Parameters
    ----------
    rig_obj : bpy.types.Object
        The character's armature.
    rates : mapping of str -> float
        Blend rates of the motion models (names in ``gait_kinematics.MODEL_NAMES``), >= 0,
        normalized to sum 1.
    name : str
        Action name.  An existing action of that name is replaced; if anything besides this
        rig's active action uses it (another rig, an NLA strip), it is kept, renamed
        ``<name>.previous``.
    cycles : int
        Gait cycles to key (1..1000), starting at frame 0 with a right heel strike.
    period_s : float, optional
        Gait cycle duration, 0.5..3 s; default the standard models' 32/30 s.
    fps : float
        Frames per second the action is keyed for (1..240).
    speed_scale : float
        Stride (hence speed) relative to the blend's own, 0.6..1.5: the leg swing is
        enlarged or reduced until the foot contacts give that stride (no sliding).
    asymmetry : mapping, optional
        Left/right asymmetry (``gait_kinematics.ASYMMETRY_KEYS``: ``leg_phase``,
        ``arm_front_L``, ``arm_front_R``, ``arm_back_L``, ``arm_back_R``).

    Returns
    -------
    bpy.types.Action
        Keys on every frame ``0 .. round(cycles * period_s * fps)``.  When the period is a
        whole number of frames, the F-curves also get Cycles modifiers (root with offset),
        so the action loops beyond its range; otherwise they hold their end values.

    Raises
    ------
    gait_core.errors.GaitInputError
        Bad rates, counts, period, fps, speed scale or asymmetry.
    """
    _check_rig(rig_obj)
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or not 1 <= cycles <= 1000:
        raise _error(f"cycles is {cycles!r}; it must be a whole number from 1 to 1000",
                     source="cycles", hint="pass how many gait cycles to key, e.g. 4")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 240):
        raise _error(f"fps is {fps!r}; it must be 1..240", source="fps", hint="use the scene's frame rate, e.g. 30")
    if period_s is None:
        period_s = gk.CYCLE_FRAMES / gk.FPS
    if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and 0.5 <= period_s <= 3.0):
        raise _error(f"period_s is {period_s!r}; a gait cycle lasts 0.5..3 s", source="period_s",
                     hint="pass the measured gait period in seconds (two steps), e.g. 1.1")
    if not isinstance(name, str) or not name.strip():
        raise _error("the action name is empty", source="name", hint="e.g. name='gait.mix'")
    _prepare_rig(rig_obj)
    from . import motion_library   # a studio's own motions, when a library is loaded
    if not isinstance(rates, str) and any(m in motion_library.registered_motions() and float(v) > 0
                                          for m, v in dict(rates).items()):
        return motion_library.mix_library_walk(rig_obj, rates, name=name, cycles=cycles, period_s=period_s, fps=fps)
    cycle = gk.mix_cycle(rates, asymmetry=asymmetry, speed_scale=float(speed_scale),
                         rest=rest_pose_of(rig_obj))
    period_frames = float(period_s) * float(fps)
    last = int(round(cycles * period_frames))
    frames = np.arange(last + 1, dtype=float)
    cyclic = abs(period_frames - round(period_frames)) < 1e-9
    props = _cycle_props(cycle, period_frames=period_frames, fps=fps, cycles=cycles)
    if len(cycle.rates) == 1:
        props["gait_model"] = next(iter(cycle.rates))
    return _write_cycle_action(rig_obj, name, cycle, frames, period_frames=period_frames,
                               cyclic=cyclic, props=props)


# ----- assigning and reading back ---------------------------------------------------------
def assign_action(rig_obj, action) -> None:
    """Make ``action`` (and its first slot) animate ``rig_obj``."""
    _check_rig(rig_obj)
    if action is None:
        raise _error("no action given", source=rig_obj.name, hint="pass one of create_walk_actions()'s actions")
    _prepare_rig(rig_obj)
    _action_api.assign(rig_obj, action)


def sample_action(rig_obj, action, frames, *, contacts: bool = True) -> dict:
    """World positions of the bones, evaluated by Blender, at ``frames``.

    The action is assigned for the duration of the call (the previous action, slot and the
    scene's current frame are restored).

    Parameters
    ----------
    rig_obj : bpy.types.Object
    action : bpy.types.Action
    frames : sequence of float
        Frames to evaluate (sub-frames allowed).
    contacts : bool
        Also return the sole points ``heel.L``, ``ball.L``, ``tip.L``, ``heel.R``, ...
        (gait_kinematics.CONTACT_POINT_NAMES) carried by the posed foot and toe bones.

    Returns
    -------
    dict of str -> (F, 3) float
        ``{bone_name: head positions}`` (world, metres), ``{bone_name + ':tail': tails}``,
        and the sole points if asked.
    """
    from mathutils import Vector

    _check_rig(rig_obj)
    scene = bpy.context.scene
    previous = _action_api.assigned(rig_obj)
    frame_before = (scene.frame_current, scene.frame_subframe)
    rest = rest_pose_of(rig_obj)
    bones = rig_obj.data.bones
    contact_rest = [(bone, Vector(point)) for bone, point in zip(gk.CONTACT_BONES, rest.contacts)]
    out = {name: [] for name in skeleton.BONE_NAMES}
    out.update({name + ":tail": [] for name in skeleton.BONE_NAMES})
    if contacts:
        out.update({name: [] for name in gk.CONTACT_POINT_NAMES})
    try:
        assign_action(rig_obj, action)
        for frame in frames:
            whole = math.floor(frame)
            scene.frame_set(int(whole), subframe=float(frame - whole))
            world = rig_obj.matrix_world
            for name in skeleton.BONE_NAMES:
                pb = rig_obj.pose.bones[name]
                out[name].append(tuple(world @ pb.head))
                out[name + ":tail"].append(tuple(world @ pb.tail))
            if contacts:
                for point_name, (bone, point) in zip(gk.CONTACT_POINT_NAMES, contact_rest):
                    pb = rig_obj.pose.bones[bone]
                    posed = world @ pb.matrix @ bones[bone].matrix_local.inverted() @ point
                    out[point_name].append(tuple(posed))
    finally:
        _action_api.restore(rig_obj, previous)
        scene.frame_set(frame_before[0], subframe=frame_before[1])
    return {k: np.array(v, float) for k, v in out.items()}
