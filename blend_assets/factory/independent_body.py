"""An independent test body: someone else's human, dressed, walking, filmed in the studio.

Every accuracy figure measured on our own character in our own studio could owe something
to that character (its proportions, its tight single-colour body, its rig).  This body
shares nothing with it but the studio's code: the MakeHuman base mesh skinned to MPFB's
game-engine rig (CC0, :mod:`blend_assets.makehuman_rig`), in a loose shirt and long trousers
made from its own torso and leg regions (copies of the skin pushed out along the normals,
looser toward the hems, weighted like the skin), with shoes, walking a motion-capture walk
or one of our standard motions carried over by :func:`blend_assets.retarget.transfer_walk`,
filmed with other cameras and the Workbench STUDIO light (:data:`CAMERA`).

Build-time and test-only (needs ``../shared/data/makehuman_rigs``; never shipped).
:func:`render_case` writes the studio's files (``side.mp4``, ``front.mp4``, ``camera.json``,
``truth.json``); ``truth.json`` gains an ``independent_body`` entry (trunk lean and arm swing
of the posed bones, the dressed body's rest measurements), and :func:`scene_truth` gives the
benchmark's per-frame truth in the same form as ``benchmarks.bench_accuracy`` keeps it.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["RIG", "CAMERA", "COLOURS_LINEAR", "HEEL_PROPERTY", "TRUTH_BONES", "build_body", "dress", "drive",
           "bone_angles", "scene_truth", "prepare", "render_case"]

RIG = "game_engine"
# The studio follows a bone named "root" and the heels named here (armature-space rest points).
HEEL_PROPERTY = "gait_heel_points_json"
# Other cameras and light than the standard studio's (3.5 m, 560 px, 30 fps, 1.0 m high, FLAT):
# nearer, a wider lens (3.7 m of the walk in view: 1.5 gait cycles of the whole body at 1.3 m/s),
# lower, another frame rate.
CAMERA = {"side_distance_m": 3.0, "side_focal_px": 520.0, "front_focal_px": 600.0, "fps": 25.0,
          "side_camera_height_m": 0.95, "front_camera_height_m": 1.2, "shading_light": "STUDIO"}
# Linear RGB: none of them green (the studio keys green), the shirt far from skin.
COLOURS_LINEAR = {"skin": (0.70, 0.45, 0.33), "shoes": (0.04, 0.03, 0.025),
                  "shirt": (0.55, 0.05, 0.25), "trousers": (0.10, 0.12, 0.30)}
# Our bone -> the game-engine rig's, for the truth (pelvis -> neck; shoulder -> wrist).
TRUTH_BONES = {"hips": "pelvis", "neck": "neck_01", "upper_arm.L": "upperarm_l", "hand.L": "hand_l",
               "upper_arm.R": "upperarm_r", "hand.R": "hand_r"}

_TORSO = {"spine_01", "spine_02", "spine_03", "clavicle_l", "clavicle_r", "upperarm_l", "upperarm_r"}
_LEGS = {"thigh_l", "thigh_r", "calf_l", "calf_r"}
_FEET = {"foot_l", "foot_r", "ball_l", "ball_r"}
SHIRT_OFFSET_M = (0.025, 0.06)      # at the chest, at the hem: hangs loose over the belly
TROUSERS_OFFSET_M = (0.015, 0.035)  # at the waist, at the ankle: wide legs


def _material(name, rgb):
    import bpy

    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.diffuse_color = (*rgb, 1.0)
    material.roughness, material.metallic = 0.8, 0.0
    return material


def _dominant_bones(body) -> list[str | None]:
    """Per vertex the name of the bone weighting it most (None for an unweighted vertex)."""
    names = {g.index: g.name for g in body.vertex_groups}
    out = []
    for v in body.data.vertices:
        best = max(v.groups, key=lambda g: g.weight, default=None)
        out.append(None if best is None else names[best.group])
    return out


def _garment(body, name, keep_vertex, offset_m, material):
    """A copy of ``body``'s faces whose vertices all pass ``keep_vertex(i)``, pushed out along
    the normals by ``offset_m(z) (m)``, with the skin's weights and Armature modifier."""
    import bmesh
    import bpy

    mesh = body.data.copy()
    mesh.name = name
    bm = bmesh.new()
    bm.from_mesh(mesh)
    bm.verts.ensure_lookup_table()
    bm.normal_update()
    keep = np.array([keep_vertex(i) for i in range(len(bm.verts))])
    bmesh.ops.delete(bm, geom=[f for f in bm.faces if not all(keep[v.index] for v in f.verts)], context="FACES")
    bmesh.ops.delete(bm, geom=[v for v in bm.verts if not v.link_faces], context="VERTS")
    for v in bm.verts:
        v.co += v.normal * offset_m(v.co.z)
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.clear()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    for group in body.vertex_groups:   # the copied mesh keeps the weights; the names live on the object
        obj.vertex_groups.new(name=group.name)
    for collection in body.users_collection:
        collection.objects.link(obj)
    obj.parent = body.parent
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = body.parent
    return obj


def dress(rig, body) -> dict:
    """Dress the skinned body: skin and shoe colours on it, a loose shirt (short sleeves) and
    long trousers as objects of their own.  Returns ``{"shirt": obj, "trousers": obj}``."""
    bones = rig.data.bones
    z = np.array([v.co.z for v in body.data.vertices])
    dominant = _dominant_bones(body)
    hip_z = bones["pelvis"].head_local.z
    waist_z = hip_z + 0.12            # the trousers' top
    hem_z = hip_z - 0.02              # the shirt's hem, over the trousers' top
    chest_z = bones["spine_03"].head_local.z
    ankle_z = max(bones["foot_l"].head_local.z, bones["foot_r"].head_local.z) + 0.04

    body.data.materials.clear()
    body.data.materials.append(_material("Independent.skin", COLOURS_LINEAR["skin"]))
    body.data.materials.append(_material("Independent.shoes", COLOURS_LINEAR["shoes"]))
    foot = np.array([(d in _FEET) or (d in _LEGS and zi < ankle_z) for d, zi in zip(dominant, z)])
    for polygon in body.data.polygons:
        polygon.material_index = int(all(foot[i] for i in polygon.vertices))

    def ramp(value, lo, hi, a, b):
        t = min(max((value - lo) / (hi - lo), 0.0), 1.0)
        return a + (b - a) * t

    shirt = _garment(body, "Independent.shirt",
                     lambda i: (dominant[i] in _TORSO or (dominant[i] == "pelvis" and z[i] > hem_z)) and z[i] > hem_z,
                     lambda zz: ramp(zz, chest_z, hem_z, *SHIRT_OFFSET_M),
                     _material("Independent.shirt", COLOURS_LINEAR["shirt"]))
    trousers = _garment(body, "Independent.trousers",
                        lambda i: ((dominant[i] in _LEGS and z[i] > ankle_z)
                                   or (dominant[i] == "pelvis" and z[i] < waist_z)),
                        lambda zz: ramp(zz, waist_z, ankle_z, *TROUSERS_OFFSET_M),
                        _material("Independent.trousers", COLOURS_LINEAR["trousers"]))
    return {"shirt": shirt, "trousers": trousers}


def _heel_points(rig, body) -> dict:
    """Each heel's floor contact (armature space at rest): the rearmost of the lowest vertices
    weighted mostly to the foot."""
    co = np.array([tuple(v.co) for v in body.data.vertices])
    dominant = _dominant_bones(body)
    out = {}
    for side, bone in (("left", "foot_l"), ("right", "foot_r")):
        idx = np.array([i for i, d in enumerate(dominant) if d == bone])
        low = idx[co[idx, 2] <= co[idx, 2].min() + 0.01]
        heel = co[low[np.argmax(co[low, 1])]]   # the body faces -Y: the heel is the largest y
        out[side] = [bone, [float(c) for c in heel]]
    return out


def build_body(*, name: str = "Independent", scale: float = 1.0, folder=None, collection=None) -> dict:
    """The dressed, skinned MakeHuman body in the current scene, standing at the origin.

    Parameters
    ----------
    name : str
        Object name stem.
    scale : float
        Uniform scale of the whole body (the base mesh stands 1.67 m).
    folder : path, optional
        The ``makehuman_rigs`` folder (default ``../shared/data/makehuman_rigs``).
    collection : bpy.types.Collection, optional

    Returns
    -------
    dict
        ``rig`` (armature, its root bone renamed ``root`` for the studio), ``body``, ``shirt``,
        ``trousers`` (mesh objects, children of the rig) and ``meshes`` (all three).
    """
    import bpy

    from ..makehuman_rig import build_makehuman

    rig, body = build_makehuman(RIG, name=name, folder=folder, collection=collection)
    rig.data.bones["Root"].name = "root"
    clothes = dress(rig, body)
    rig[HEEL_PROPERTY] = json.dumps(_heel_points(rig, body))
    if scale != 1.0:
        rig.scale = (scale,) * 3
    bpy.context.view_layer.update()
    return {"rig": rig, "body": body, **clothes, "meshes": [body, clothes["shirt"], clothes["trousers"]]}


def _bone_map(rig):
    from .. import bone_map as bm

    found = bm.detect(rig.data.bones.keys())
    bones = dict(found.bone_map.bones)
    bones["root"] = "root"
    return bm.BoneMap(name=found.bone_map.name, bones=bones, label=found.bone_map.label,
                      prefix=found.bone_map.prefix, source=found.bone_map.source)


def drive(rig, *, bvh=None, motion=None, fps: float = 30.0, min_length_m: float = 10.0, cycles: int = 14,
          period_s=None, speed_scale: float = 1.0, asymmetry=None) -> dict:
    """Give the body a walk: a BVH walk (``bvh``, a path) or a mix of our standard motions
    (``motion``, ``{model: rate}``), played by a bare armature of our skeleton and carried
    over onto the body by :func:`blend_assets.retarget.transfer_walk` (scaled to its legs).

    Returns
    -------
    dict
        ``action`` (on the rig), ``transfer`` (:class:`blend_assets.retarget.Transfer`),
        ``source_speed_m_per_s`` (the walk on our skeleton), ``speed_m_per_s`` (expected on
        the body: that times the leg scale), ``retarget`` (the BVH walk's figures, or None).
    """
    import bpy

    from .. import motion as motion_module
    from .. import retarget

    if (bvh is None) == (motion is None):
        raise ValueError("give either bvh or motion")
    source = motion_module.build_bare_armature("Independent.source")
    info = None
    try:
        if bvh is not None:
            action, walk = retarget.retarget_bvh(source, bvh, fps=fps, min_length_m=min_length_m)
            info = json.loads(action["gait_retarget_json"])
        else:
            action = motion_module.mix_walk_actions(source, motion, name="Independent.mix", cycles=cycles,
                                                    period_s=period_s, fps=fps, speed_scale=speed_scale,
                                                    asymmetry=asymmetry or None)
            motion_module.assign_action(source, action)
        source_speed = float(action["gait_speed_mps"])
        transfer = retarget.transfer_walk(source, action, rig, _bone_map(rig), name="Independent.walk")
    finally:
        bpy.data.objects.remove(source)
    return {"action": transfer.action, "transfer": transfer, "source_speed_m_per_s": source_speed,
            "speed_m_per_s": source_speed * transfer.leg_scale, "retarget": info}


def _sagittal_deg(vec, *, down: bool):
    """Angle of ``vec (..., 3)`` from the vertical in the walking plane (toward -Y = forward +)."""
    return np.degrees(np.arctan2(-vec[..., 1], -vec[..., 2] if down else vec[..., 2]))


def bone_angles(scene, rig, frames) -> dict:
    """Per scene frame the trunk lean (pelvis -> neck from vertical, forward +, degrees) and
    each arm's shoulder -> wrist angle relative to the trunk (degrees), of the posed bones."""
    names = [TRUTH_BONES[n] for n in ("hips", "neck", "upper_arm.L", "hand.L", "upper_arm.R", "hand.R")]
    heads = np.zeros((len(frames), len(names), 3))
    for i, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = rig.matrix_world
        for j, name in enumerate(names):
            heads[i, j] = tuple(world @ rig.pose.bones[name].head)
    trunk = _sagittal_deg(heads[:, 1] - heads[:, 0], down=False)
    arms = {side: _sagittal_deg(heads[:, 3 + 2 * k] - heads[:, 2 + 2 * k], down=True) - trunk
            for k, side in enumerate(("left", "right"))}
    return {"trunk_lean_deg": trunk, "arm_deg": arms}


def _measure_all(meshes, band) -> dict:
    """``character.measure_mesh`` of the walker's evaluated meshes taken together (the dressed
    silhouette: skin, shirt and trousers)."""
    import bpy

    from .. import character

    depsgraph = bpy.context.evaluated_depsgraph_get()
    verts, tris, offset = [], [], 0
    for obj in meshes:
        evaluated = obj.evaluated_get(depsgraph)
        me = evaluated.to_mesh()
        try:
            co = np.zeros(len(me.vertices) * 3)
            me.vertices.foreach_get("co", co)
            m = np.array(evaluated.matrix_world)
            verts.append(co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3])
            me.calc_loop_triangles()
            t = np.zeros(len(me.loop_triangles) * 3, dtype=np.int64)
            me.loop_triangles.foreach_get("vertices", t)
            tris.append(t.reshape(-1, 3) + offset)
            offset += len(me.vertices)
        finally:
            evaluated.to_mesh_clear()
    mesh = bpy.data.meshes.new("Independent.measure")
    mesh.from_pydata(np.concatenate(verts).tolist(), [], np.concatenate(tris).tolist())
    obj = bpy.data.objects.new("Independent.measure", mesh)
    bpy.context.scene.collection.objects.link(obj)
    try:
        return character.measure_mesh(obj, band=tuple(band))
    finally:
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)


def scene_truth(built: dict, truth: dict, *, bands: dict, version: int) -> dict:
    """The benchmark's scene truth of a rendered walk (``benchmarks.bench_accuracy`` form):
    bone angles in every video frame, the dressed mesh posed in every video frame (height,
    abdomen-band width and thickness) and at rest."""
    import bpy

    scene, rig, meshes = bpy.context.scene, built["rig"], built["meshes"]
    first, n = int(truth["first_scene_frame"]), int(truth["n_frames"])
    angles = bone_angles(scene, rig, range(first, first + n))
    mesh_at = {}
    for i in range(n):
        scene.frame_set(first + i)
        wide = _measure_all(meshes, bands["width"])
        side = wide if bands["thickness"] == bands["width"] else _measure_all(meshes, bands["thickness"])
        mesh_at[str(i)] = {"height_m": wide["height_m"], "width_m": wide["width_m"],
                           "thickness_m": side["thickness_m"]}
    rig.data.pose_position = "REST"
    bpy.context.view_layer.update()
    rest = _measure_all(meshes, bands["width"])
    rig.data.pose_position = "POSE"
    bpy.context.view_layer.update()
    return {"version": version, "bands": bands, "first_scene_frame": first, "n_frames": n,
            "per_frame": {"trunk_lean_deg": angles["trunk_lean_deg"].tolist(),
                          "arm_deg": {s: a.tolist() for s, a in angles["arm_deg"].items()}},
            "mesh_at_frame": mesh_at,
            "mesh_rest": {k: rest[k] for k in ("height_m", "width_m", "thickness_m", "width_extent_m",
                                               "thickness_extent_m")}}


def _section(truth) -> np.ndarray:
    n = int(truth["n_frames"])
    lo = max(0, int(math.floor(truth["section_entry_frame"] or 0)))
    hi = min(n - 1, int(math.ceil(truth["section_exit_frame"] or n - 1)))
    return np.arange(lo, hi + 1) if hi - lo >= 10 else np.arange(n)


def prepare(*, bvh=None, motion=None, studio=None, scale: float = 1.0, period_s=None, speed_scale: float = 1.0,
            asymmetry=None, folder=None) -> tuple[dict, dict, object]:
    """A fresh empty scene at the studio's frame rate with the body walking in it.

    Parameters as :func:`render_case`.  Returns ``(built, walk, config)``: :func:`build_body`'s
    dict, :func:`drive`'s dict and the ``StudioConfig``.
    """
    import bpy

    from .studio_config import StudioConfig

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    overrides = {**CAMERA, **(studio or {})}
    fps = float(overrides["fps"])
    # Keyed at the studio's own frame rate: no time remapping.
    config = StudioConfig(**{**overrides, "fps": fps, "animation_fps": fps})
    whole = max(1, int(math.ceil(fps - 1e-9)))
    scene.render.fps, scene.render.fps_base = whole, whole / fps
    built = build_body(scale=scale, folder=folder)
    walk = drive(built["rig"], bvh=bvh, motion=motion, fps=fps, period_s=period_s, speed_scale=speed_scale,
                 asymmetry=asymmetry, min_length_m=10.0 / scale)
    return built, walk, config


def render_case(out_dir, *, bvh=None, motion=None, studio=None, scale: float = 1.0, frames="in_view",
                views=("side", "front"), period_s=None, speed_scale: float = 1.0, asymmetry=None,
                folder=None) -> dict:
    """Build the body in an empty scene, give it the walk, render it in the studio.

    Parameters
    ----------
    out_dir : path
        Gets ``side.mp4``, ``front.mp4``, ``camera.json``, ``truth.json``.
    bvh, motion
        The walk (see :func:`drive`); ``period_s``, ``speed_scale``, ``asymmetry`` as
        ``motion.mix_walk_actions`` takes them.
    studio : dict, optional
        ``StudioConfig`` overrides on top of :data:`CAMERA` (e.g. a smaller image for tests).
    scale : float
        Uniform scale of the body.
    frames : 'in_view', None, int or (int, int)
        'in_view': the frames in which the whole body can be inside the side view; otherwise
        as ``studio.render_walk``'s ``frames``.
    views : sequence of {'side', 'front'}
    folder : path, optional
        The ``makehuman_rigs`` folder.

    Returns
    -------
    dict
        ``built`` (:func:`build_body`), ``drive`` (:func:`drive`), ``render``
        (``studio.render_walk``'s result), ``config``.
    """
    import bpy

    from . import studio as studio_module

    built, walk, config = prepare(bvh=bvh, motion=motion, studio=studio, scale=scale, period_s=period_s,
                                  speed_scale=speed_scale, asymmetry=asymmetry, folder=folder)
    if frames == "in_view":
        frames = _frames_in_view(config, walk["speed_m_per_s"])
    result = studio_module.render_walk(out_dir, character=built["rig"], config=config, frames=frames, views=views)
    truth = result["truth"]
    section = _section(truth)
    angles = bone_angles(bpy.context.scene, built["rig"], truth["first_scene_frame"] + section)
    truth["independent_body"] = {
        "rig": f"MakeHuman base mesh, MPFB {RIG} rig", "scale": scale,
        "walk": str(bvh) if bvh is not None else motion,
        "expected_speed_m_per_s": walk["speed_m_per_s"], "leg_scale": walk["transfer"].leg_scale,
        "skate_m": walk["transfer"].skate_m,
        "trunk_lean_deg": float(np.mean(angles["trunk_lean_deg"])),
        **{f"arm_swing_{s}_deg": float(np.percentile(a, 98) - np.percentile(a, 2))
           for s, a in angles["arm_deg"].items()},
        "colours_linear": COLOURS_LINEAR,
    }
    Path(result["paths"]["truth"]).write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    return {"built": built, "drive": walk, "render": result, "config": config}


def _frames_in_view(config, speed_m_per_s: float):
    """Frames in which the whole body can be inside the side view, plus a margin (None: the
    studio's whole crossing is fewer)."""
    half_width_m = config.width_px / 2 / config.side_focal_px * config.side_distance_m
    span_m = 2 * half_width_m - 0.2
    if span_m >= config.section_length_m + 2 * config.view_margin_m:
        return None
    return int(math.ceil(span_m / max(speed_m_per_s, 0.2) * config.fps)) + 4
