"""Build a motion library from a studio's own motion capture (build time, bpy).

::

    python -m blend_assets.factory.motion_library build WALK.bvh|WALK.fbx ... --out LIB.json

Each walk is imported with Blender's own importer (BVH: ``import_anim.bvh``, FBX:
``import_scene.fbx``), sampled as the importer poses it, retargeted onto the standard
character by the one engine of :mod:`blend_assets.retarget` (``retarget_motion``: bone
orientations calibrated on the walk, legs by IK onto the scaled mocap ankles, feet pinned),
cut to one gait cycle between two right heel strikes in the steady middle of the walk, and
phase-aligned with the built-in walks: the heel-strike detector (Zeni et al.'s, on the ankle
ahead of the pelvis) is run on the built-in average walk too, and its offset there from the
built-in phase 0 is taken off, so phase 0 means the same in both.  The cycle is then played
by the standard character in the virtual studio and measured with ``gait_core`` as the asset
build measures a standard model (``--walks`` walks, each started a fraction of a stride later;
their mean), and the set is saved as one ``gait-motion-library/1`` file
(:mod:`blend_assets.motion_library`).
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from gait_core.errors import GaitInputError, InputFileError

from .. import skeleton as _skeleton

N_SAMPLES = 64          # phase samples per library cycle (2 per frame of a ~1 s cycle at 30 fps)
STEADY_FRACTION = 0.15  # cycles are not cut from the first or last this fraction of a walk
_SEAM_BONES = [i for i, name in enumerate(_skeleton.BONE_NAMES)
               if name == "hips" or name.split(".")[0] in ("thigh", "shin", "foot", "toe")]
SWING_PHASES = (0.64, 0.96)  # a foot's swing in its own cycle (0 = its heel strike), clear of the floor
STANCE_HEIGHT_M = 0.01       # a sole point this close to the floor in the cut cycle carries the body


# ----- import -------------------------------------------------------------------------------
@contextlib.contextmanager
def _output_aside():
    """File descriptors 1 and 2 into a temporary file for the duration (Blender's C-level
    prints too): the importers' progress lines and their tracebacks on a bad file."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(fd) for fd in (1, 2)]
    with tempfile.TemporaryFile() as aside:
        for fd in (1, 2):
            os.dup2(aside.fileno(), fd)
        try:
            yield
        finally:
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
            for fd, copy in zip((1, 2), saved):
                os.dup2(copy, fd)
                os.close(copy)


def import_walk(path):
    """Import a BVH or FBX walk with Blender's importer: ``(armature object, action, fps)``."""
    import bpy

    path = Path(path)
    if not path.is_file():
        raise InputFileError("does not exist." if not path.exists() else "is not a file.", source=str(path),
                             hint="Give a BVH or FBX walk.")
    before = set(bpy.data.objects)
    suffix = path.suffix.lower()
    if suffix not in (".bvh", ".fbx"):
        raise InputFileError(f"is a {suffix or 'suffix-less'} file; a walk is a .bvh or .fbx file.",
                             source=str(path), hint="Export the take as BVH or FBX.")
    try:
        # The importer's own traceback would be printed: the one line below says it instead.
        with _output_aside():
            if suffix == ".bvh":
                result = bpy.ops.import_anim.bvh(filepath=str(path), update_scene_fps=True,
                                                 update_scene_duration=True)
            else:
                result = bpy.ops.import_scene.fbx(filepath=str(path))
    except RuntimeError as error:
        lines = [line.strip() for line in str(error).splitlines() if re.match(r"\s*\w*(Error|Exception)\b.*:", line)]
        message = lines[-1] if lines else type(error).__name__
        raise InputFileError(f"cannot be imported by Blender's {suffix[1:].upper()} importer ({message}).",
                             source=str(path), hint="Check that the file is a complete motion-capture take.") from None
    arms = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if "FINISHED" not in result or not arms:
        raise InputFileError("holds no armature.", source=str(path), hint="Export the skeleton with its motion.")
    arm = max(arms, key=lambda o: len(o.data.bones))
    action = arm.animation_data.action if arm.animation_data else None
    if action is None:
        raise InputFileError("holds a skeleton but no motion.", source=str(path), hint="Export the take's animation.")
    scene = bpy.context.scene
    return arm, action, scene.render.fps / scene.render.fps_base


def sampled_bvh(arm, action, fps: float, *, source: str):
    """The imported armature's joints, frame by frame, as a flat ``Bvh`` for the retargeter.

    Each bone becomes a root joint whose position and rotation channels are the bone's world
    head and orientation as Blender poses it (in the file's Y-up axes), so that
    ``retarget.joint_world`` gives back exactly what the importer made: one retarget engine
    for files read by ``blend_assets.bvh`` and for anything Blender imports.  The constant
    difference between a bone's frame and the file's joint frame is taken out by the
    retargeter's per-joint calibration.
    """
    import bpy
    from scipy.spatial.transform import Rotation

    from .. import bvh as bvh_module
    from .. import retarget

    scene = bpy.context.scene
    lo, hi = action.frame_range
    frames = np.arange(int(round(lo)), int(round(hi)) + 1)
    names = [b.name for b in arm.data.bones]
    n, j = len(frames), len(names)
    pos = np.zeros((n, j, 3))
    rot = np.zeros((n, j, 3, 3))
    for k, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = np.array(arm.matrix_world)
        for i, name in enumerate(names):
            m = world @ np.array(arm.pose.bones[name].matrix)
            pos[k, i] = m[:3, 3]
            u, _s, vt = np.linalg.svd(m[:3, :3])   # orientation without the object's scale
            rot[k, i] = u @ vt
    to_b = retarget._TO_BLENDER
    pos_file = pos @ to_b                       # Blender -> file axes (row vectors)
    rot_file = to_b.T @ rot @ to_b
    euler = Rotation.from_matrix(rot_file.reshape(-1, 3, 3)).as_euler("ZXY", degrees=True).reshape(n, j, 3)
    motion = np.concatenate([pos_file, euler], axis=2).reshape(n, j * 6)
    channels = (("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),) * j
    return bvh_module.Bvh(joints=tuple(names), parents=np.full(j, -1), offsets=np.zeros((j, 3)), channels=channels,
                          channel_start=np.arange(j) * 6, frame_time_s=1.0 / float(fps), motion=motion, source=source)


# ----- one cycle, phase-aligned -------------------------------------------------------------
def _strikes(heads, tails, fps):
    from .. import bvh as bvh_module
    from .. import gait_kinematics as gk

    marks = gk.landmarks(heads, tails)
    return bvh_module.right_heel_strikes(marks, fps=fps, forward=np.array([0.0, -1.0, 0.0]))


def builtin_strike_phase() -> float:
    """Where the heel-strike detector finds the right heel strike in the built-in average
    walk, as a fraction of its cycle after its phase 0 (negative: before)."""
    from .. import gait_kinematics as gk

    cycle = gk.walk_cycle("average")
    frames = np.arange(0, 4 * gk.CYCLE_FRAMES + 1, 0.25)
    heads, tails, _w, _c = cycle.world(frames, period_frames=gk.CYCLE_FRAMES)
    strikes = _strikes(heads, tails, 4 * gk.FPS) / 4 / gk.CYCLE_FRAMES    # cycles
    offsets = (strikes - np.round(strikes) + 0.5) % 1.0 - 0.5
    return float(np.median(offsets))


def _quat_power(q, t):
    """``q^t`` for unit quaternions ``(..., 4)`` and exponents broadcasting over them."""
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    angle = 2.0 * np.arccos(np.clip(q[..., 0], -1.0, 1.0))
    axis = q[..., 1:] / np.maximum(np.linalg.norm(q[..., 1:], axis=-1, keepdims=True), 1e-12)
    half = 0.5 * angle * t
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)


def cut_cycle(walk, *, name: str, source: str, strike_phase: float | None = None, samples: int = N_SAMPLES):
    """One gait cycle of a :class:`~blend_assets.retarget.RetargetedWalk`, phase-aligned.

    The whole cycle between two heel strikes of one foot in the steady part of the walk
    (outside its first and last :data:`STEADY_FRACTION` where it can) whose end pose is
    nearest its start (pelvis and legs), the mismatch at its seam spread over it so that it
    loops (a leg's over its own swing only), started at the right heel strike less
    ``strike_phase`` of a cycle (:func:`builtin_strike_phase`): phase 0 as in the built-in
    walks; then re-planted on its own foot contacts (``gait_kinematics.solve_root_motion``).
    A short clip (Xia's) may hold a whole cycle of the left foot only; the right heel strike
    inside it (or half a cycle on) then sets the phase.  Foot skate over the cut cycle
    (``foot_skate_m``): Bandai normal 0.9 cm, elderly 0.8, exhausted 3.4, active 8 (a heel
    that lands still moving forward); Xia neutral 5, old 3.6.

    Raises
    ------
    gait_core.errors.InputFileError
        No whole gait cycle, or a cycle of no walk (naming ``source``).
    """
    from .. import gait_kinematics as gk
    from .. import skeleton
    from ..motion_library import LibraryMotion

    heads, tails, _w, _c = walk.world()
    right = _strikes(heads, tails, walk.fps)
    swap = {"L": "R", "R": "L"}
    mirrored = {k: v for k, v in gk.landmarks(heads, tails).items()}
    mirrored = {(k[:-1] + swap[k[-1]] if k[-2:] in (".L", ".R") else k): v for k, v in mirrored.items()}
    from .. import bvh as bvh_module

    left = bvh_module.right_heel_strikes(mirrored, fps=walk.fps, forward=np.array([0.0, -1.0, 0.0]))
    n = walk.n_frames
    hint = "Give a straight walk of at least one whole gait cycle (three steps or more)."
    cycles = [(a, b, "R") for a, b in zip(right[:-1], right[1:])] + [(a, b, "L") for a, b in zip(left[:-1], left[1:])]
    cycles = [c for c in cycles if 0.25 * walk.fps <= c[1] - c[0] <= 3.0 * walk.fps]
    if not cycles:
        raise InputFileError(f"is not a walk: its motion has no whole gait cycle (heel strikes found: "
                             f"{len(right)} right, {len(left)} left).", source=source, hint=hint)
    steady = [c for c in cycles if c[0] >= STEADY_FRACTION * n and c[1] <= (1 - STEADY_FRACTION) * n]
    def seam_deg(c):
        # How far the pose at the cycle's end is from its start (pelvis and legs): the cycle
        # that closes best needs the least correction.
        q0, q1 = (walk.rotations[min(int(round(x)), n - 1)] for x in c[:2])
        return float(np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q0 * q1, axis=-1)), 0, 1)))[_SEAM_BONES].sum())

    a, b, foot = min(steady or cycles, key=lambda c: (c[2] != "R", seam_deg(c)))
    period_frames = b - a
    t = a + np.arange(samples + 1) / samples * period_frames
    frames = np.arange(n)
    i0 = np.clip(np.floor(t).astype(int), 0, n - 2)
    w = (t - i0)[:, None, None]
    qa, qb = walk.rotations[i0], walk.rotations[i0 + 1]
    qb = qb * np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    rot = (1 - w) * qa + w * qb
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    root_y = np.interp(t, frames, walk.root_m[:, 1])
    hips = np.stack([np.interp(t, frames, walk.hips_m[:, k]) for k in range(3)], axis=1)
    stride = float(root_y[0] - root_y[-1])
    period_s = period_frames / walk.fps
    if not (0.4 <= period_s <= 3.0 and stride >= 0.1):
        raise InputFileError(f"is not a walk: its gait cycle lasts {period_s:.2f} s and advances {stride:.2f} m "
                             "(a walk: 0.4–3 s, at least 0.1 m).", source=source, hint=hint)
    # Close the seam: the end's rotation error taken off in proportion to phase, a leg's over
    # its own swing only (a correction during stance would slide the planted foot: up to 14 deg
    # at the foot in a Bandai walk), and the hips offset linearly.
    error = gk.quat_multiply(rot[-1], rot[0] * np.array([1.0, -1.0, -1.0, -1.0]))    # (B, 4): end = error * start
    phase = np.arange(samples + 1) / samples
    weight = np.repeat(phase[:, None], rot.shape[1], axis=1)
    for side in ("L", "R"):
        lo, hi = SWING_PHASES if side == foot else (SWING_PHASES[0] - 0.5, SWING_PHASES[1] - 0.5)
        ramp = np.clip((phase - lo) / (hi - lo), 0.0, 1.0)
        ramp = ramp * ramp * (3.0 - 2.0 * ramp)
        for bone in ("thigh", "shin", "foot", "toe"):
            weight[:, skeleton.BONE_NAMES.index(f"{bone}.{side}")] = ramp
    rot = gk.quat_multiply(_quat_power(error[None], -weight), rot)
    hips = hips - phase[:, None] * (hips[-1] - hips[0])
    loop = LibraryMotion(name, float(period_s), stride, rot[:-1], root_y[:-1] - root_y[0], hips[:-1])
    # Phase 0: the right heel strike (inside the cycle; for a left one, the right strike in it
    # or half a cycle on), less the detector's offset in the built-in walks.
    shift = builtin_strike_phase() if strike_phase is None else strike_phase
    inside = [r for r in right if a <= r < b]
    strike = a if foot == "R" else (inside[0] if inside else a + 0.5 * period_frames)
    offset = ((strike - a) / period_frames - shift) % 1.0
    new = offset + np.arange(samples) / samples
    rotations, root_m, hips_m = loop.sample(new * samples, period_frames=samples)
    # Re-plant the cycle (``gait_kinematics.solve_root_motion``) on its own foot contacts: the
    # soles within STANCE_HEIGHT_M of the floor as the cut left them carry the body, so the
    # seam's corrections move the body, not the planted feet.
    heads, _t, world = gk.forward_kinematics(rotations, root_m=root_m, hips_m=hips_m)
    soles = gk.contact_points(heads, world)[..., 2]
    lowest = soles.min(axis=1, keepdims=True)
    stance = (soles - soles.min() < STANCE_HEIGHT_M) | (soles - lowest < 1e-9)   # always some foot down
    root_m, hips_m, stride = gk.solve_root_motion(rotations, stance)
    info = {"source": Path(source).name, "cycle_frames": [round(float(a), 3), round(float(b), 3)], "cycle_foot": foot,
            "right_strike_frame": round(float(strike), 3), "strike_phase": round(float(shift), 4),
            "fps": float(walk.fps), "skate_m": round(float(walk.skate_m), 4),
            **{k: v for k, v in walk.info.items() if k in ("skeleton", "scaled_bvh_speed_m_per_s")}}
    return LibraryMotion(name, float(period_s), stride, rotations, root_m[:, 1] - root_m[0, 1], hips_m, {}, info)


def retarget_file(path, *, name: str | None = None, skeleton_name: str | None = None):
    """Import one walk and cut its cycle: a :class:`~blend_assets.motion_library.LibraryMotion`
    (no features yet).  The imported objects are removed again."""
    import bpy

    from .. import gait_kinematics as gk
    from .. import retarget

    path = Path(path)
    before = set(bpy.data.objects)
    before_actions = set(bpy.data.actions)
    scene = bpy.context.scene
    saved = (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end, scene.frame_current)
    try:
        arm, action, fps = import_walk(path)
        data = sampled_bvh(arm, action, fps, source=str(path))
        try:
            walk = retarget.retarget_motion(data, rest=gk.STANDARD_REST, skeleton_name=skeleton_name)
        except (GaitInputError, ValueError, IndexError, KeyError) as error:
            if isinstance(error, GaitInputError) and getattr(error, "source", None) == str(path):
                raise
            raise InputFileError(f"cannot be retargeted as a walk ({error}).", source=str(path),
                                 hint="Give a BVH or FBX walk on the Bandai-Namco or CMU skeleton.") from None
        return cut_cycle(walk, name=name or motion_name(path), source=str(path))
    finally:
        for obj in [o for o in bpy.data.objects if o not in before]:
            data_block = obj.data
            bpy.data.objects.remove(obj, do_unlink=True)
            if data_block is not None and data_block.users == 0 and isinstance(data_block, bpy.types.Armature):
                bpy.data.armatures.remove(data_block)
        for act in [a for a in bpy.data.actions if a not in before_actions]:
            bpy.data.actions.remove(act)
        # The importer set the scene's frame rate and range to the file's: given back.
        scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end = saved[:4]
        scene.frame_set(saved[4])


def motion_name(path) -> str:
    """A library motion's name from its file: ``dataset-2_walk_elderly_001.bvh`` -> ``walk_elderly_001``."""
    stem = Path(path).stem
    stem = re.sub(r"^dataset-\d+_", "", stem)
    return re.sub(r"[^A-Za-z0-9_]+", "_", stem).strip("_") or "motion"


# ----- the studio ---------------------------------------------------------------------------
def measure_motion(motion, out_dir, *, walks: int = 3, views=("side",), studio_overrides=None,
                   body_rates=None, period_s: float | None = None) -> dict:
    """Render the standard character playing ``motion`` in the studio and measure it.

    As ``build.render_model`` / ``build.measure_model`` do a standard model: the studio with
    ``build.STUDIO_OVERRIDES``, ``walks`` walks each started ``1 / walks`` of a stride later;
    the features are their mean (``gait_core.combine_walks``).  ``motion`` is a
    :class:`LibraryMotion` or a rates mapping (built-in and registered library models), mixed
    at ``period_s`` (default the rate-weighted period of its models).

    Returns
    -------
    dict
        ``{"features": mean features dict, "walks": [features dicts], "render_s", "measure_s"}``.
    """
    import bpy

    from gait_core import GaitFeatures, combine_walks

    from .. import character as character_module
    from .. import motion as motion_module
    from .. import motion_library as library_module
    from . import build
    from .studio import render_walk
    from .studio_config import StudioConfig

    out_dir = Path(out_dir)
    before_objects, before_collections = set(bpy.data.objects), set(bpy.data.collections)
    before_actions = set(bpy.data.actions)
    rig, body = character_module.build_character(name="GaitLibrary")
    results, render_s, measure_s = [], 0.0, 0.0
    try:
        if body_rates:
            character_module.apply_body_rates(rig, body, dict(body_rates))
        if isinstance(motion, library_module.LibraryMotion):
            library = library_module.MotionLibrary("build", "build", {motion.name: motion}, {})
            action = library_module.create_library_actions(rig, library)[motion.name]
        else:
            # A whole number of frames per cycle: the action loops (Cycles modifiers) through the studio.
            from .. import gait_kinematics as gk

            frames = max(1, round((period_s or _period_of(motion)) * gk.FPS))
            action = motion_module.mix_walk_actions(rig, dict(motion), name="gait.library_measure", cycles=1,
                                                    period_s=frames / gk.FPS)
        motion_module.assign_action(rig, action)
        base = StudioConfig(**{**build.STUDIO_OVERRIDES, **dict(studio_overrides or {})})
        for k in range(walks):
            folder = out_dir / f"walk{k + 1}"
            config = replace(base, acceleration_m=base.acceleration_m + k / walks * float(action["gait_stride_m"]))
            started = time.perf_counter()
            render_walk(folder, character=rig, config=config, force=True, views=tuple(views))
            render_s += time.perf_counter() - started
            started = time.perf_counter()
            results.append(_measure(folder, views))
            measure_s += time.perf_counter() - started
    finally:
        for obj in [o for o in bpy.data.objects if o not in before_objects]:
            bpy.data.objects.remove(obj, do_unlink=True)
        for coll in [c for c in bpy.data.collections if c not in before_collections]:
            bpy.data.collections.remove(coll)
        for act in [a for a in bpy.data.actions if a not in before_actions]:
            bpy.data.actions.remove(act)
    features = combine_walks([GaitFeatures.from_dict(f, source=f"walk {i + 1}") for i, f in enumerate(results)]) \
        if len(results) > 1 else GaitFeatures.from_dict(results[0], source="walk 1")
    return {"features": features.to_dict(), "walks": results, "render_s": render_s, "measure_s": measure_s}


def _period_of(rates):
    from .. import motion_library as library_module

    pool = library_module.registered_motions()
    total = sum(float(v) for v in rates.values()) or 1.0
    from .. import gait_kinematics as gk

    period = sum(float(v) / total * (pool[k].period_s if k in pool else gk.CYCLE_FRAMES / gk.FPS)
                 for k, v in rates.items())
    return min(3.0, max(0.5, period))


def _measure(folder, views) -> dict:
    from gait_core import CameraSetup, measure_walk

    folder = Path(folder)
    measurement = measure_walk(side=folder / "side.mp4" if "side" in views else None,
                               front=folder / "front.mp4" if "front" in views else None,
                               camera=CameraSetup.load(folder / "camera.json"))
    measurement.features.save(folder / "features.json", force=True)
    return measurement.features.to_dict()


# ----- the library --------------------------------------------------------------------------
def build_library(paths, out, *, name: str | None = None, walks: int = 3, work_dir=None, force: bool = False,
                  views=("side",), names=None, progress=print) -> dict:
    """Import, retarget, cut, align, measure and save a set of walks as one library file.

    Parameters
    ----------
    paths : sequence of path
        BVH or FBX walks (one motion each, named after its file: :func:`motion_name`).
    out : path
        The ``gait-motion-library/1`` file to write (refused if it exists, unless ``force``).
    walks : int
        Studio walks per motion (the asset build's 3; 1 for a quick library).
    work_dir : path, optional
        Where the studio renders go (default ``build_tmp/motion_library/<out stem>``).
    views : sequence of {'side', 'front'}
        The studio's cameras (the motion features come from the side view).
    names : sequence of str, optional
        The motions' names, one per path (default :func:`motion_name` of each file).

    Returns
    -------
    dict
        ``{"path", "models": {name: features}, "seconds"}``.

    Raises
    ------
    gait_core.errors.GaitInputError
        A file that cannot be imported or is not a walk (named), an output that exists.
    """
    from gait_core.errors import OutputFileError

    from .. import motion_library as library_module
    from . import build

    started = time.perf_counter()
    out = Path(out)
    if out.exists() and not force:
        raise OutputFileError("exists already.", source=str(out), hint="Pass --force to replace it.")
    work = Path(work_dir) if work_dir is not None else build.ROOT / "build_tmp" / "motion_library" / out.stem
    names = [motion_name(p) for p in paths] if names is None else [str(n) for n in names]
    if len(set(names)) != len(names):
        raise GaitInputError(f"two walks would both be named {next(n for n in names if names.count(n) > 1)!r}.",
                             source=str(paths[names.index(next(n for n in names if names.count(n) > 1))]),
                             hint="Rename one of the files.")
    strike_phase = builtin_strike_phase()
    motions = {}
    for path, motion_name_ in zip(paths, names):
        progress(f"{motion_name_}: import and retarget {Path(path).name}")
        motion = retarget_file(path, name=motion_name_)
        motion = replace(motion, info={**motion.info, "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest()})
        progress(f"{motion_name_}: measure in the studio ({walks} walk{'s' if walks > 1 else ''})")
        measured = measure_motion(motion, work / motion_name_, walks=walks, views=views)
        motions[motion_name_] = replace(motion, features=measured["features"])
    library_module.save_library(out, motions, name=name or out.stem, force=force,
                                build={"walks": int(walks), "views": list(views), "strike_phase": strike_phase,
                                       "studio_overrides": dict(build.STUDIO_OVERRIDES),
                                       "seconds": round(time.perf_counter() - started, 1)})
    return {"path": out, "models": {k: m.features for k, m in motions.items()},
            "seconds": time.perf_counter() - started}


def _parser():
    parser = argparse.ArgumentParser(prog="python -m blend_assets.factory.motion_library",
                                     description="Build a motion library from BVH/FBX walks.")
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="import, retarget, measure and save walks as a motion library")
    b.add_argument("walks", nargs="+", help="BVH or FBX walk files")
    b.add_argument("--out", required=True, help="the library file to write (.json)")
    b.add_argument("--name", help="the library's name (default: the file's stem)")
    b.add_argument("--walks-per-motion", type=int, default=3, help="studio walks per motion (default 3)")
    b.add_argument("--work-dir", help="where the studio renders go")
    b.add_argument("--force", action="store_true", help="replace an existing library file")
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        result = build_library(args.walks, args.out, name=args.name, walks=args.walks_per_motion,
                               work_dir=args.work_dir, force=args.force)
    except GaitInputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {result['path']} ({len(result['models'])} motions, {result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
