"""The virtual capture studio: render a character walking past the side and front cameras.

Builds the set-up of section 2.2 of the method paper in a Blender scene (geometry and
defaults in :mod:`blend_assets.factory.studio_config`), renders the frames in which the walker
crosses the capture section from both cameras with the Workbench engine, and writes::

    side.mp4, front.mp4   synchronized H.264 videos (same scene frames, same length)
    camera.json           gait_core.camera.CameraSetup (schema gait-camera/1)
    truth.json            ground truth taken from the 3-D scene (height, speed, direction,
                          frame range, per-frame root position, heel strikes)

Layout: the walking line is the world Y axis and the walker walks toward -Y (the standard
character's own facing, so it needs no rotation); the side camera is on the walker's left
(+X), so the walker moves right to left in the side image.

Command line::

    python -m blend_assets.factory.studio render --out DIR [--body tall_large=1 ...]
        [--motion average=1 ...] [--width 640 --height 480 --fps 30
        --side-distance-m 3.5 --focal-px 560] [--frames N] [--background]

Rendering is deterministic (reruns are byte-identical): Workbench with a fixed anti-aliasing
pattern, flat even light, no dithering, shadows, cavity or outline, no date stamps in the
metadata, and a constant-rate-factor H.264 encode.  Each frame is rendered through a window
around the walker and pasted on the empty studio (:func:`windowed_frames`: the whole frame
but for rounding at a few edge pixels, in about 40 % of the time).  Decoded by OpenCV the
backdrop reads about RGB (99, 243, 124) rather than the exact sRGB (89, 225, 124) of the
linear chroma colour (0.1, 0.75, 0.2): OpenCV converts YUV with other coefficients than the
encoder.

``truth.json`` (schema ``gait-studio-truth/1``; frame numbers are 0-based video frames unless
named ``scene_frame``; the keys shared with ``gait_core.synthetic``'s truth mean the same)::

    height_m               rest-pose height of the evaluated mesh (shape keys applied)
    max_top_z_m            highest vertex over the rendered frames (head bob included)
    speed_m_per_s          section length / time the root takes to cross the section
    period_frames, period_s, cadence_steps_per_min, stride_length_m, step_length_m
                           from same-foot heel strikes around the section (None if unknown)
    direction              walker's motion in the side image: "left" or "right"
    near_side              the walker's side facing the side camera: "left" or "right"
    front_direction        "toward" (the front camera sees the walker approach)
    walk_axis              "-Y"
    fps, n_frames, first_scene_frame, last_scene_frame
    section_entry_frame, section_exit_frame      sub-frame times the root crosses the section ends
    left_heel_strike_frames, right_heel_strike_frames
    per_frame              [{frame, scene_frame, root_m [x, y, z], top_z_m,
                             root_side_px [x, y], root_front_px [x, y], front_depth_m}]
    green_materials        walker materials that look chroma green (should be [])
    config                 the StudioConfig used
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from gait_core.errors import GaitInputError, OutputFileError

from .. import skeleton
from .studio_config import StudioConfig

__all__ = ["build_studio", "remove_studio", "render_walk", "render_background", "walker_track",
           "project_point_px", "TRUTH_SCHEMA", "main"]

TRUTH_SCHEMA = "gait-studio-truth/1"
STUDIO_COLLECTION = "GaitStudio"
SIDE_CAMERA = "StudioCamera.side"
FRONT_CAMERA = "StudioCamera.front"

# Extra room around the walk, for the box-interior backdrop (metres).
_BOX_BEHIND_CAMERAS_M = 1.0
_BOX_BEHIND_START_M = 1.5
_BACKDROP_BEHIND_LINE_M = 2.5
_CEILING_M = 4.0


# --------------------------------------------------------------------------------------
# The studio
# --------------------------------------------------------------------------------------

def build_studio(scene, config: StudioConfig = StudioConfig()) -> dict:
    """Add the cameras, the chroma-green box interior and the render settings to ``scene``.

    Replaces a studio built earlier in the same scene (see :func:`remove_studio`).  Sets the
    scene's render engine (Workbench), resolution, frame rate, time remapping, colour
    management and world (a chroma-green one of its own) and makes the side camera active.

    Parameters
    ----------
    scene : bpy.types.Scene
    config : StudioConfig

    Returns
    -------
    studio : dict
        ``{"collection", "side_camera", "front_camera", "backdrop"}`` (Blender data).
    """
    remove_studio(scene)
    collection = bpy.data.collections.new(STUDIO_COLLECTION)
    collection["gait_studio"] = True   # found by this tag: the name may get a .001 suffix
    scene.collection.children.link(collection)

    material = _chroma_material(config)
    backdrop = _box_interior(config, material)
    collection.objects.link(backdrop)

    side = _camera(SIDE_CAMERA, config.side_camera_location_m, config.side_view_direction,
                   config.lens_mm(config.side_focal_px), config)
    front = _camera(FRONT_CAMERA, config.front_camera_location_m, config.front_view_direction,
                    config.lens_mm(config.front_focal_px), config)
    collection.objects.link(side)
    collection.objects.link(front)
    scene.camera = side

    _configure_render(scene, config)
    return {"collection": collection, "side_camera": side, "front_camera": front,
            "backdrop": backdrop}


def remove_studio(scene) -> None:
    """Delete the studio that :func:`build_studio` added to ``scene``, with its cameras,
    box, material and world (render settings stay as they are)."""
    world = scene.world
    if world is not None and world.get("gait_studio"):
        scene.world = None
        if world.users == 0:
            bpy.data.worlds.remove(world)
    for collection in [c for c in scene.collection.children if c.get("gait_studio")]:
        for obj in list(collection.objects):
            data = obj.data
            materials = list(data.materials) if isinstance(data, bpy.types.Mesh) else []
            bpy.data.objects.remove(obj)
            if data is not None and data.users == 0:
                if isinstance(data, bpy.types.Mesh):
                    bpy.data.meshes.remove(data)
                elif isinstance(data, bpy.types.Camera):
                    bpy.data.cameras.remove(data)
            for material in materials:
                if material is not None and material.users == 0:
                    bpy.data.materials.remove(material)
        bpy.data.collections.remove(collection)


def _chroma_material(config):
    material = bpy.data.materials.new("StudioChroma")
    material.diffuse_color = (*config.chroma_rgb_linear, 1.0)
    material.roughness = 1.0
    material.metallic = 0.0
    return material


def _box_interior(config, material):
    """One mesh: floor, four walls and ceiling, normals facing inward, all chroma green.

    The box holds both cameras, so every ray of either camera that misses the walker hits
    green (the world colour is green as well, as a fallback).
    """
    sign = 1.0 if config.side_on_walker_left else -1.0
    x_camera_side = sign * (config.side_distance_m + _BOX_BEHIND_CAMERAS_M)
    x_backdrop = -sign * _BACKDROP_BEHIND_LINE_M
    x0, x1 = sorted((x_camera_side, x_backdrop))
    y0 = config.front_camera_location_m[1] - _BOX_BEHIND_CAMERAS_M
    y1 = config.walk_start_y_m + _BOX_BEHIND_START_M
    z0, z1 = 0.0, max(_CEILING_M, config.side_camera_height_m + 2.0,
                      config.front_camera_height_m + 2.0)
    verts = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
             (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    # Counter-clockwise seen from inside, so that normals point into the box.
    faces = [(0, 1, 2, 3),  # floor (normal +Z)
             (4, 7, 6, 5),  # ceiling (normal -Z)
             (0, 4, 5, 1),  # y0 wall (normal +Y)
             (3, 2, 6, 7),  # y1 wall (normal -Y)
             (0, 3, 7, 4),  # x0 wall (normal +X)
             (1, 5, 6, 2)]  # x1 wall (normal -X)
    mesh = bpy.data.meshes.new("StudioBox")
    mesh.from_pydata(verts, [], faces)
    mesh.materials.append(material)
    mesh.update()
    obj = bpy.data.objects.new("StudioBox", mesh)
    return obj


def _camera(name, location, direction, lens_mm, config):
    data = bpy.data.cameras.new(name)
    data.type = "PERSP"
    data.lens_unit = "MILLIMETERS"
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = config.sensor_width_mm
    data.lens = lens_mm
    data.shift_x = data.shift_y = 0.0
    data.clip_start = 0.05
    data.clip_end = 200.0
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    # Blender cameras look along local -Z with local +Y up.
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = Vector(direction).to_track_quat("-Z", "Y")
    return obj


def _configure_render(scene, config):
    render = scene.render
    render.engine = "BLENDER_WORKBENCH"
    render.resolution_x = config.width_px
    render.resolution_y = config.height_px
    render.resolution_percentage = 100
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    render.filter_size = 1.5           # pixels; Blender's default, fixed for repeatability
    render.fps, render.fps_base = _fps_pair(config.fps)
    # Play actions keyed at animation_fps in real time at the studio's frame rate
    # (Blender maps `frame_map_old` animation frames onto `frame_map_new` scene frames).
    render.frame_map_old = max(1, int(round(config.animation_fps)))
    render.frame_map_new = max(1, int(round(config.fps)))
    render.film_transparent = False
    render.dither_intensity = 0.0      # dithering adds noise to the flat backdrop
    render.use_stamp = False
    # No date, time or file name in the files' metadata either: reruns are byte-identical.
    for name in [p.identifier for p in render.bl_rna.properties]:
        if name.startswith("use_stamp_"):
            setattr(render, name, False)
    render.use_compositing = False
    render.use_sequencer = False
    render.use_motion_blur = False
    render.use_border = False
    render.use_persistent_data = False

    display = scene.display
    display.render_aa = config.render_aa
    shading = display.shading
    shading.light = config.shading_light
    shading.color_type = "MATERIAL"    # the meshes' viewport (material) colours
    shading.show_shadows = False
    shading.show_cavity = False
    shading.show_specular_highlight = False
    shading.show_object_outline = False
    shading.show_xray = False
    shading.use_dof = False
    shading.show_backface_culling = False

    # A world of its own: the background behind any gap in the box is chroma green too.
    world = bpy.data.worlds.new("StudioWorld")
    world["gait_studio"] = True
    world.color = config.chroma_rgb_linear
    scene.world = world

    # 'Standard' keeps material colours as given (AgX would desaturate the green).
    scene.display_settings.display_device = "sRGB"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.view_settings.use_curve_mapping = False


def _fps_pair(fps: float) -> tuple[int, float]:
    """Blender's (fps, fps_base) for a possibly fractional frame rate (29.97 -> 30, 1.001)."""
    whole = max(1, int(math.ceil(fps - 1e-9)))
    return whole, whole / float(fps)


def _configure_video(scene, config, path):
    settings = scene.render.image_settings
    settings.media_type = "VIDEO"      # Blender 5.0: before file_format
    settings.file_format = "FFMPEG"
    settings.color_mode = "RGB"
    ffmpeg = scene.render.ffmpeg
    ffmpeg.format = "MPEG4"
    ffmpeg.codec = "H264"
    ffmpeg.constant_rate_factor = config.video_quality
    ffmpeg.ffmpeg_preset = "GOOD"
    ffmpeg.gopsize = max(1, int(round(config.fps)))
    ffmpeg.use_max_b_frames = False
    ffmpeg.audio_codec = "NONE"
    ffmpeg.use_autosplit = False
    scene.render.use_file_extension = False
    scene.render.filepath = str(path)


# --------------------------------------------------------------------------------------
# Projection and ground truth
# --------------------------------------------------------------------------------------

def project_point_px(scene, camera, point_m) -> tuple[float, float, float]:
    """Image position of a world point, in pixels (x right, y down, edge coordinates).

    Parameters
    ----------
    scene : bpy.types.Scene
    camera : bpy.types.Object
    point_m : (3,) float
        World point in metres.

    Returns
    -------
    x_px, y_px, depth_m : float
        Pixel position (pixel i covers [i, i+1)) and the depth along the optical axis.
    """
    # The evaluated camera: a scene that is not the window's has stale original matrices.
    camera_eval = camera.evaluated_get(_depsgraph(scene))
    ndc = world_to_camera_view(scene, camera_eval, Vector(point_m))
    width = scene.render.resolution_x
    height = scene.render.resolution_y
    return float(ndc.x * width), float((1.0 - ndc.y) * height), float(ndc.z)


def _depsgraph(scene):
    layer = scene.view_layers[0]
    layer.update()
    return layer.depsgraph


def _walker_objects(rig):
    return [rig, *rig.children_recursive]


def _walker_meshes(rig):
    return [obj for obj in _walker_objects(rig) if obj.type == "MESH"]


def _root_world_m(rig_eval) -> Vector:
    if rig_eval.type == "ARMATURE" and "root" in rig_eval.pose.bones:
        return rig_eval.matrix_world @ rig_eval.pose.bones["root"].head
    return rig_eval.matrix_world.translation.copy()


def _evaluated_vertices(obj, depsgraph, transform=None) -> np.ndarray:
    """``(N, 3)`` float: the vertices of the evaluated (deformed) mesh of ``obj`` in world
    space, or carried on by ``transform`` (4 × 4, e.g. world to camera)."""
    obj_eval = obj.evaluated_get(depsgraph)
    mesh = obj_eval.to_mesh()
    try:
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
        matrix = np.array(obj_eval.matrix_world, dtype=np.float64)
    finally:
        obj_eval.to_mesh_clear()
    if transform is not None:
        matrix = transform @ matrix
    return co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]


def _mesh_z_range_m(meshes, depsgraph) -> tuple[float, float]:
    """Lowest and highest world z of the evaluated (deformed) meshes."""
    low, high = math.inf, -math.inf
    for obj in meshes:
        z = _evaluated_vertices(obj, depsgraph)[:, 2]
        if len(z):
            low, high = min(low, float(z.min())), max(high, float(z.max()))
    return low, high


def _heel_rest_points(rig):
    """Rest position (armature space) of each heel's floor contact point, or None.

    ``skeleton.HEEL_L`` is given for the Basis body; for a blended body it is carried along
    with the foot bone (same offset from the ankle, scaled with the foot's length).  A rig with
    a ``gait_heel_points_json`` property (``{"left": [bone, [x, y, z]], "right": ...}``, e.g.
    ``factory.independent_body``'s) names its own.
    """
    if rig.type != "ARMATURE":
        return None
    if rig.get("gait_heel_points_json"):   # another rig names its heels: {side: [bone, [x, y, z]]}
        named = json.loads(rig["gait_heel_points_json"])
        return {side: (bone, Vector(point)) for side, (bone, point) in named.items()}
    points = {}
    for side, bone_name in (("left", "foot.L"), ("right", "foot.R")):
        bone = rig.data.bones.get(bone_name)
        if bone is None:
            return None
        basis_head = Vector(skeleton.BONES[bone_name][1])
        basis_tail = Vector(skeleton.BONES[bone_name][2])
        heel = Vector(skeleton.HEEL_L)
        if side == "right":
            heel.x = -heel.x
        scale = bone.length / (basis_tail - basis_head).length
        points[side] = (bone_name, bone.head_local + (heel - basis_head) * scale)
    return points


def walker_track(scene, rig, first_frame: int, last_frame: int, *,
                 with_mesh: bool = True) -> dict:
    """Root, heel and head-top positions of the walker over a frame range.

    Parameters
    ----------
    scene : bpy.types.Scene
    rig : bpy.types.Object
        The walker (an armature with a ``root`` bone, or any moving object).
    first_frame, last_frame : int
        Inclusive range of scene frames.
    with_mesh : bool
        Also evaluate the deformed meshes for the top of the head (slower).

    Returns
    -------
    track : dict
        ``frames`` (N,) int; ``root_m`` (N, 3) float; ``heel_left_m`` / ``heel_right_m``
        (N, 3) float, or None without ``foot.L`` / ``foot.R`` bones; ``top_z_m`` (N,) float
        (highest vertex of the walker's meshes) or None without ``with_mesh``.
    """
    frames = np.arange(first_frame, last_frame + 1)
    root = np.zeros((len(frames), 3))
    heel_points = _heel_rest_points(rig)
    heels = {"left": np.zeros((len(frames), 3)), "right": np.zeros((len(frames), 3))}
    top = np.zeros(len(frames))
    meshes = _walker_meshes(rig)
    for i, frame in enumerate(frames):
        scene.frame_set(int(frame))
        depsgraph = _depsgraph(scene)
        rig_eval = rig.evaluated_get(depsgraph)
        root[i] = _root_world_m(rig_eval)
        for side, (bone_name, rest_point) in (heel_points or {}).items():
            pose_bone = rig_eval.pose.bones[bone_name]
            # Pose-space deformation of the foot: posed matrix times inverse rest matrix.
            deform = pose_bone.matrix @ pose_bone.bone.matrix_local.inverted()
            heels[side][i] = rig_eval.matrix_world @ (deform @ rest_point)
        if with_mesh:
            top[i] = _mesh_z_range_m(meshes, depsgraph)[1] if meshes else root[i, 2]
    return {"frames": frames, "root_m": root, "top_z_m": top if with_mesh else None,
            "heel_left_m": heels["left"] if heel_points else None,
            "heel_right_m": heels["right"] if heel_points else None}


def _crossing_frame(frames, progress_m, target_m):
    """Sub-frame time at which ``progress_m`` first reaches ``target_m`` (None if never)."""
    above = np.nonzero(progress_m >= target_m)[0]
    if len(above) == 0:
        return None
    i = above[0]
    if i == 0:
        return float(frames[0])
    p0, p1 = progress_m[i - 1], progress_m[i]
    fraction = (target_m - p0) / (p1 - p0) if p1 != p0 else 0.0
    return float(frames[i - 1] + fraction)


def _heel_strikes(frames, heel_m, speed_m_per_frame):
    """Scene frames of heel strike: the heel comes down onto the floor and stops.

    The heel is on the floor while it is within 2 cm of its lowest height and moves forward
    (toward -Y) at less than a quarter of the walking speed; a strike is the first frame of
    each such stretch (gaps of up to 2 frames bridged), except a stretch already under way
    at the first frame.

    Parameters
    ----------
    frames : (N,) int
    heel_m : (N, 3) float or None
    speed_m_per_frame : float

    Returns
    -------
    list of int
    """
    if heel_m is None or len(frames) < 3 or speed_m_per_frame <= 0:
        return []
    forward = -np.gradient(heel_m[:, 1])
    on_floor = (heel_m[:, 2] <= heel_m[:, 2].min() + 0.02) & (forward < 0.25 * speed_m_per_frame)
    strikes, last_on = [], None
    for i in np.flatnonzero(on_floor):
        starts_stretch = i > 0 if last_on is None else i - last_on > 3
        if starts_stretch:
            strikes.append(int(frames[i]))
        last_on = i
    return strikes


def _rest_height_m(scene, rig):
    """Height of the walker standing in its rest pose (evaluated meshes, shape keys on)."""
    meshes = _walker_meshes(rig)
    if not meshes:
        return None
    armature = rig.data if rig.type == "ARMATURE" else None
    previous = armature.pose_position if armature else None
    try:
        if armature:
            armature.pose_position = "REST"
        low, high = _mesh_z_range_m(meshes, _depsgraph(scene))
    finally:
        if armature:
            armature.pose_position = previous
            _depsgraph(scene)
    return high - low


def _greenish_materials(rig) -> list[str]:
    """Names of the walker's materials whose viewport colour could be keyed out as green."""
    names = []
    for obj in _walker_meshes(rig):
        for slot in obj.material_slots:
            material = slot.material
            if material is None:
                continue
            r, g, b = material.diffuse_color[:3]
            if g > 0.05 and g > 1.15 * max(r, b):
                names.append(material.name)
    return sorted(set(names))


# --------------------------------------------------------------------------------------
# Characters
# --------------------------------------------------------------------------------------

def _character_from_description(scene, description):
    """Build the standard character from a description.

    ``description``: ``{"body": {shape: rate}, "motion": {model: rate}}`` or
    ``{"body": ..., "action": "gait.<model>"}``; missing body = the Basis body, missing
    motion = the average walk.  Returns the rig and the objects and collections created
    (deleted again after rendering).
    """
    # The character and motion modules are colleagues' bpy code: imported when needed.
    from .. import character as character_module
    from .. import motion as motion_module

    description = dict(description or {})
    unknown = sorted(set(description) - {"body", "motion", "action"})
    if unknown:
        raise GaitInputError(f"unknown character key {unknown[0]!r}.", source="character",
                             hint="Known keys: body, motion, action.")
    if description.get("motion") and description.get("action"):
        raise GaitInputError("give either motion rates or an action name, not both.",
                             source="character")
    before_objects, before_collections = set(bpy.data.objects), set(bpy.data.collections)
    rig, body = character_module.build_character()
    created = [obj for obj in bpy.data.objects if obj not in before_objects]
    created += [c for c in bpy.data.collections if c not in before_collections]
    try:
        # Body first: the walk's root motion is solved for the rig's (blended) rest bones.
        if description.get("body"):
            character_module.apply_body_rates(rig, body, dict(description["body"]))
        if description.get("action"):
            name = str(description["action"])
            action = bpy.data.actions.get(name)
            if action is None and name.startswith(motion_module.ACTION_PREFIX):
                action = motion_module.create_walk_actions(rig).get(
                    name[len(motion_module.ACTION_PREFIX):])
            if action is None:
                raise GaitInputError(f"no walk action named {name!r}.", source="action",
                                     hint="Standard actions are gait.<model>, e.g. gait.average.")
        else:
            rates = dict(description.get("motion") or {"average": 1.0})
            action = motion_module.mix_walk_actions(rig, rates, name="gait.studio_mix")
        motion_module.assign_action(rig, action)
    except Exception:
        _remove_created(created)
        raise
    return rig, created


def _remove_created(created):
    for item in created:
        if isinstance(item, bpy.types.Object) and item.name in bpy.data.objects:
            bpy.data.objects.remove(item)
    for item in created:
        if isinstance(item, bpy.types.Collection) and item.name in bpy.data.collections:
            bpy.data.collections.remove(item)


def _link_walker(scene, rig):
    linked = []
    for obj in _walker_objects(rig):
        if scene.objects.get(obj.name) is None:
            scene.collection.objects.link(obj)
            linked.append(obj)
    return linked


# --------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------

def _prepare_out_dir(out_dir, names, force):
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {name: out_dir / filename for name, filename in names.items()}
    if not force:
        existing = [str(p) for p in paths.values() if p.exists()]
        if existing:
            raise OutputFileError("exists already.", source=existing[0],
                                  hint="Choose another --out folder or pass force=True.")
    return paths


def _render_video(scene, camera, path, first, last, config, on_frame=None, walker=None):
    """Render scene frames ``first..last`` from ``camera`` into one H.264 MP4 file.

    With ``walker`` (the rig) each frame goes through a window around it
    (:func:`windowed_frames`) where its meshes bound what it draws; otherwise Blender renders
    the whole frames into the video itself.
    """
    scene.camera = camera
    path = Path(path)
    if path.exists():
        path.unlink()
    meshes = _windowed_meshes(camera, walker) if walker is not None else None
    if meshes:
        _render_windowed(scene, camera, path, first, last, config, meshes, _walker_objects(walker), on_frame)
    else:
        _render_whole(scene, path, first, last, config, on_frame)
    if not path.is_file():
        raise RuntimeError(f"Blender did not write {path}.")
    return path


def _render_whole(scene, path, first, last, config, on_frame):
    scene.frame_start = int(first)
    scene.frame_end = int(last)
    scene.frame_step = 1
    _configure_video(scene, config, path)

    def _post(_scene, _depsgraph=None):
        if on_frame is not None:
            on_frame()

    bpy.app.handlers.render_post.append(_post)
    try:
        bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.app.handlers.render_post.remove(_post)


# Windowed rendering.  Workbench's cost is per pixel of the frame (each of the 8 anti-
# aliasing samples is a pass over the whole frame, whatever the render border), and the
# walker covers a fifth of it or less.  So each frame is rendered through a window around
# the walker (the camera's sensor cut down to the window, the optical axis kept: the same
# pixels, in 40 % of the time on one core) and pasted on the empty studio, rendered once.  With the
# studio's settings nothing the walker draws reaches beyond its outline (no shadows,
# cavity or outline), so the frames are the whole renders but for rounding: in under half
# a percent of the pixels, at the walker's edges, a vertex projected through the window
# lands a rounding error away, nearly always one level in 255, now and then one of the 8
# samples the other way (tests/test_studio.py).  The sequencer encodes the frames into the
# video that rendering them would have written, byte for byte.
WINDOW_MARGIN_PX = 8    # around the walker's outermost vertices: the 1.5 px pixel filter and more
_WINDOW_MODIFIERS_OK = {"ARMATURE", "SUBSURF", "MIRROR", "CORRECTIVE_SMOOTH", "SMOOTH", "LATTICE",
                        "SHRINKWRAP", "SOLIDIFY", "DISPLACE", "WEIGHTED_NORMAL", "TRIANGULATE"}


def _windowed_meshes(camera, rig) -> list | None:
    """The walker's meshes, if its frames can be windowed (only meshes render, and their
    evaluated vertices bound what they draw); else None."""
    data = camera.data
    if data.type != "PERSP" or data.sensor_fit != "HORIZONTAL":
        return None
    try:
        import cv2  # noqa: F401  (the frames are pasted with OpenCV; without it, whole frames)
    except ImportError:
        return None
    objects = _walker_objects(rig)
    if any(obj.type not in ("MESH", "ARMATURE", "EMPTY") for obj in objects):
        return None
    meshes = [obj for obj in objects if obj.type == "MESH"]
    if any(m.type not in _WINDOW_MODIFIERS_OK for obj in meshes for m in obj.modifiers):
        return None    # e.g. hair particles or instancing geometry nodes draw beyond the vertices
    return meshes or None


def _window_px(depsgraph, meshes, world_to_camera, *, focal_px, axis_px, size_px, clip_start_m):
    """``(x0, y0, x1, y1)``, the pixels (top-left origin, ends exclusive) around the walker's
    evaluated meshes grown by :data:`WINDOW_MARGIN_PX` and clipped to the image; the whole
    image if a vertex is not in front of the camera; None if the walker is out of view."""
    width, height = size_px
    low, high = np.array([math.inf, math.inf]), np.array([-math.inf, -math.inf])
    for obj in meshes:
        local = _evaluated_vertices(obj, depsgraph, world_to_camera)
        if len(local) == 0:
            continue
        depth = -local[:, 2]    # Blender cameras look along their local -Z
        if depth.min() <= clip_start_m:
            return 0, 0, width, height
        x = axis_px[0] + focal_px * local[:, 0] / depth
        y = axis_px[1] - focal_px * local[:, 1] / depth
        low = np.minimum(low, [x.min(), y.min()])
        high = np.maximum(high, [x.max(), y.max()])
    if not np.all(np.isfinite(low)):
        return None
    x0 = max(0, int(math.floor(low[0])) - WINDOW_MARGIN_PX)
    y0 = max(0, int(math.floor(low[1])) - WINDOW_MARGIN_PX)
    x1 = min(width, int(math.ceil(high[0])) + WINDOW_MARGIN_PX)
    y1 = min(height, int(math.ceil(high[1])) + WINDOW_MARGIN_PX)
    if x1 <= x0 or y1 <= y0:
        return None
    (x0, x1), (y0, y1) = _at_least(x0, x1, width), _at_least(y0, y1, height)
    return x0, y0, x1, y1


_MIN_RENDER_PX = 4    # Blender's smallest resolution


def _at_least(start: int, stop: int, size: int, minimum: int = _MIN_RENDER_PX) -> tuple[int, int]:
    """``[start, stop)`` grown to ``minimum`` pixels inside ``[0, size)`` (a walker all but out
    of view leaves a sliver that Blender would render wider than asked)."""
    if stop - start >= minimum:
        return start, stop
    stop = min(size, start + minimum)
    return max(0, stop - minimum), stop


def _render_still(scene, path) -> None:
    scene.render.filepath = str(path)
    # A scene that is not the window's renders its own current frame only this way.
    with bpy.context.temp_override(scene=scene):
        bpy.ops.render.render(write_still=True)


def _render_windowed(scene, camera, path, first, last, config, meshes, walker_objects, on_frame):
    import cv2

    folder = Path(tempfile.mkdtemp(prefix=".frames-", dir=path.parent))
    try:
        files = []
        for k, image in windowed_frames(scene, camera, first, last, meshes=meshes,
                                        walker_objects=walker_objects, scratch=folder):
            files.append(folder / f"{k:06d}.png")
            cv2.imwrite(str(files[-1]), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            if on_frame is not None:
                on_frame()
        _encode_frames(scene, files, path, config)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def windowed_frames(scene, camera, first, last, *, meshes, walker_objects, scratch):
    """The frames ``first..last`` from ``camera``, each rendered through a window around the
    walker's ``meshes`` and pasted on the studio rendered once without ``walker_objects``.

    Yields ``(k, image)``: the k-th frame, ``(H, W, 3) uint8`` BGR (the array is the
    caller's).  ``scratch`` is a folder for Blender's PNG files.  The camera, the render
    settings and the objects' visibility are restored afterwards.
    """
    import cv2

    scratch = Path(scratch)
    render, data = scene.render, camera.data
    width, height = render.resolution_x, render.resolution_y
    saved_camera = (data.sensor_width, data.shift_x, data.shift_y)
    saved_render = (render.resolution_x, render.resolution_y, render.filepath, render.use_file_extension)
    settings = render.image_settings
    saved_image = {name: getattr(settings, name) for name in ("media_type", "file_format", "color_mode",
                                                              "color_depth", "compression")
                   if hasattr(settings, name)}
    hidden = {obj: obj.hide_render for obj in walker_objects}
    scene.camera = camera
    try:
        if hasattr(settings, "media_type"):
            settings.media_type = "IMAGE"    # Blender 5.0: before file_format
        settings.file_format, settings.color_mode, settings.color_depth = "PNG", "RGB", "8"
        settings.compression = 0
        render.use_file_extension = False
        sensor_mm, shift_x, shift_y = saved_camera
        focal_px = data.lens / sensor_mm * width
        # The optical axis in the image (pixels from the top-left corner); shifts are in
        # units of the sensor's width.
        axis_px = (0.5 * width - shift_x * width, 0.5 * height + shift_y * width)
        # The evaluated camera: a scene that is not the window's has stale original matrices.
        scene.frame_set(int(first))
        camera_eval = camera.evaluated_get(_depsgraph(scene))
        world_to_camera = np.array(camera_eval.matrix_world.inverted(), dtype=np.float64)

        for obj in walker_objects:
            obj.hide_render = True
        _render_still(scene, scratch / "empty.png")
        for obj, value in hidden.items():
            obj.hide_render = value
        empty = cv2.imread(str(scratch / "empty.png"), cv2.IMREAD_COLOR)

        for k, frame in enumerate(range(int(first), int(last) + 1)):
            scene.frame_set(frame)
            window = _window_px(_depsgraph(scene), meshes, world_to_camera, focal_px=focal_px,
                                axis_px=axis_px, size_px=(width, height), clip_start_m=data.clip_start)
            image = empty.copy()
            if window is not None:
                x0, y0, x1, y1 = window
                w, h = x1 - x0, y1 - y0
                # The sensor cut down to the window, the optical axis where it was: the
                # window's pixels are the frame's.
                data.sensor_width = sensor_mm * w / width
                data.shift_x = (0.5 * w - (axis_px[0] - x0)) / w
                data.shift_y = ((axis_px[1] - y0) - 0.5 * h) / w
                render.resolution_x, render.resolution_y = w, h
                _render_still(scene, scratch / "window.png")
                data.sensor_width, data.shift_x, data.shift_y = saved_camera
                render.resolution_x, render.resolution_y = width, height
                part = cv2.imread(str(scratch / "window.png"), cv2.IMREAD_COLOR)
                if part is None or part.shape[:2] != (h, w):   # not the window asked for: the whole frame
                    _render_still(scene, scratch / "window.png")
                    image = cv2.imread(str(scratch / "window.png"), cv2.IMREAD_COLOR)
                else:
                    image[y0:y1, x0:x1] = part
            yield k, image
    finally:
        data.sensor_width, data.shift_x, data.shift_y = saved_camera
        render.resolution_x, render.resolution_y, render.filepath, render.use_file_extension = saved_render
        for name, value in saved_image.items():
            setattr(settings, name, value)
        for obj, value in hidden.items():
            obj.hide_render = value


def _encode_frames(scene, files, path, config) -> None:
    """Encode PNG frames into the H.264 video that rendering ``scene`` would have written
    (same size, frame rate, colour management and encoder settings), by the sequencer."""
    encode = bpy.data.scenes.new(scene.name + ".encode")
    try:
        render, source = encode.render, scene.render
        render.resolution_x, render.resolution_y = source.resolution_x, source.resolution_y
        render.resolution_percentage = 100
        render.pixel_aspect_x = render.pixel_aspect_y = 1.0
        render.fps, render.fps_base = source.fps, source.fps_base
        render.dither_intensity = 0.0
        for name in [p.identifier for p in render.bl_rna.properties]:
            if name.startswith("use_stamp"):
                setattr(render, name, False)
        render.use_sequencer, render.use_compositing = True, False
        encode.display_settings.display_device = scene.display_settings.display_device
        for name in ("view_transform", "look", "exposure", "gamma", "use_curve_mapping"):
            setattr(encode.view_settings, name, getattr(scene.view_settings, name))
        editor = encode.sequence_editor_create()
        strips = editor.strips if hasattr(editor, "strips") else editor.sequences   # 4.5: sequences
        strip = strips.new_image(name="frames", filepath=str(files[0]), channel=1, frame_start=1)
        for file in files[1:]:
            strip.elements.append(file.name)
        encode.frame_start, encode.frame_end = 1, len(files)
        _configure_video(encode, config, path)
        bpy.ops.render.render(animation=True, scene=encode.name)
    finally:
        bpy.data.scenes.remove(encode)


def render_walk(out_dir, *, character=None, config: StudioConfig = StudioConfig(), frames=None,
                progress=None, force: bool = True, views=("side", "front"), windowed: bool = True) -> dict:
    """Render a character walking through the studio: side.mp4, front.mp4, camera.json, truth.json.

    Parameters
    ----------
    out_dir : str or Path
        Folder to write into (created if missing).
    character : bpy.types.Object or dict or None
        A walking rig (armature whose ``root`` bone advances toward -Y, or any object moving
        toward -Y); or a description ``{"body": {shape: rate}, "motion": {model: rate}}`` /
        ``{"body": ..., "action": "gait.average"}`` of the standard character; None for the
        standard character with the average walk.  A rig is placed so that its root is at
        the start of the run-up at ``config.walk_start_frame`` and restored afterwards.
    config : StudioConfig
    frames : None, int or (int, int)
        None: every frame from the walker entering the side view (root ``view_margin_m``
        before the section) to leaving it, plus ``config.margin_frames``.  An int N: N
        frames centred on the middle of the section.  A pair: that inclusive range of
        scene frames.
    progress : callable, optional
        ``progress(frames_done, frames_total)`` after each rendered frame (every pass).
    force : bool
        Overwrite existing outputs.
    views : sequence of {"side", "front"}
        The cameras to render, each in a pass of its own.  ``("side",)`` skips the front
        view (about half the time) where only the side view's features are wanted; a
        front.mp4 already in ``out_dir`` is then left as it is.
    windowed : bool
        Render each frame through a window around the walker and paste it on the empty
        studio: the whole frames but for rounding at a few edge pixels, in about 40 % of the
        time (whole frames where the walker is more than meshes).  False renders whole
        frames.

    Returns
    -------
    result : dict
        ``paths`` ({"side", "front", "camera", "truth"} -> Path, the views rendered only),
        ``truth`` (the dict in truth.json) and ``timing`` (seconds: track, each view's pass,
        per_frame).
    """
    views = (views,) if isinstance(views, str) else tuple(views)
    if not views or any(view not in ("side", "front") for view in views) or len(set(views)) != len(views):
        raise GaitInputError(f"views must name 'side' and/or 'front', each once; got {views!r}.",
                             source="views", hint="Pass views=('side',) or views=('side', 'front').")
    names = {view: f"{view}.mp4" for view in views}
    paths = _prepare_out_dir(out_dir, {**names, "camera": "camera.json", "truth": "truth.json"}, force)
    scene = bpy.data.scenes.new("GaitStudio.render")
    created, saved_delta = [], None
    rig = None
    try:
        studio = build_studio(scene, config)
        if character is None or isinstance(character, dict):
            rig, created = _character_from_description(scene, character)
            _link_walker(scene, rig)
        elif isinstance(character, bpy.types.Object):
            rig = character
            _link_walker(scene, rig)
        else:
            raise GaitInputError(f"character is a {type(character).__name__}; give a rig "
                                 "object, a description dict or None.", source="character")
        saved_delta = rig.delta_location.copy()
        truth, timing = _render_with_walker(scene, studio, rig, paths, config, frames, progress, views,
                                            windowed)
    finally:
        if rig is not None and saved_delta is not None and rig not in created:
            rig.delta_location = saved_delta
        _cleanup(scene, created)
    return {"paths": paths, "truth": truth, "timing": timing}


def _place_walker(scene, rig, config):
    """Move the rig so its root stands at the run-up start at ``walk_start_frame``.

    Through ``delta_location``, which adds to any animation of the object's own location.
    """
    scene.frame_set(config.walk_start_frame)
    root = _root_world_m(rig.evaluated_get(_depsgraph(scene)))
    offset = Vector((-root.x, config.walk_start_y_m - root.y, 0.0))
    rig.delta_location = rig.delta_location + offset
    _depsgraph(scene)


def _scan_walk(scene, rig, config):
    """Follow the walker from the start of the run-up until it has left the side view.

    Returns the track (without meshes) and the sub-frame times at which the root reaches
    the view-entry point, the section entry, middle and exit, and the view-exit point.
    """
    start = config.walk_start_frame
    limit = start + int(math.ceil(config.max_walk_s * config.fps))
    leave_m = config.acceleration_m + config.section_length_m + config.view_margin_m
    chunk = max(16, int(round(config.fps)))
    last = start - 1
    parts = []
    while last < limit:
        part = walker_track(scene, rig, last + 1, min(last + chunk, limit), with_mesh=False)
        parts.append(part)
        last = int(part["frames"][-1])
        if config.walk_start_y_m - part["root_m"][-1, 1] > leave_m:
            break
    track = {key: (None if parts[0][key] is None else np.concatenate([p[key] for p in parts]))
             for key in parts[0]}
    progress_m = config.walk_start_y_m - track["root_m"][:, 1]
    if progress_m[-1] <= leave_m:
        raise GaitInputError(
            f"the walker covered {progress_m.max():.2f} m in {config.max_walk_s:g} s and never "
            "left the capture section.", source="character",
            hint="The rig's root must advance toward -Y (root motion in the walk action).")
    marks = {"view_entry": max(config.acceleration_m - config.view_margin_m, 0.0),
             "entry": config.acceleration_m,
             "middle": config.acceleration_m + config.section_length_m / 2,
             "exit": config.acceleration_m + config.section_length_m,
             "view_exit": leave_m}
    times = {name: _crossing_frame(track["frames"], progress_m, target)
             for name, target in marks.items()}
    return track, times


def _choose_frames(frames, times, config):
    """First and last scene frames to render (see ``render_walk``)."""
    if frames is None:
        first = int(math.floor(times["view_entry"])) - config.margin_frames
        last = int(math.ceil(times["view_exit"])) + config.margin_frames
    elif isinstance(frames, (int, np.integer)) and not isinstance(frames, bool):
        if frames < 1:
            raise GaitInputError(f"frames = {frames!r}; it must be at least 1.", source="frames")
        # N frames centred on the moment the root crosses the middle of the section.
        first = int(round(times["middle"])) - int(frames) // 2
        last = first + int(frames) - 1
    else:
        try:
            first, last = (int(v) for v in frames)
        except (TypeError, ValueError):
            raise GaitInputError(f"frames = {frames!r}; give None, a count, or (first, last).",
                                 source="frames") from None
        if last < first:
            raise GaitInputError(f"frames = {frames!r}; last is before first.", source="frames")
    shift = max(0, config.walk_start_frame - first)
    return first + shift, last + shift


def _render_with_walker(scene, studio, rig, paths, config, frames, progress, views, windowed):
    timing = {}
    started = time.perf_counter()
    _place_walker(scene, rig, config)
    scan, times = _scan_walk(scene, rig, config)
    first, last = _choose_frames(frames, times, config)
    track = walker_track(scene, rig, first, last)
    height_m = _rest_height_m(scene, rig)
    greenish = _greenish_materials(rig)
    if greenish:
        warnings.warn(f"walker materials {greenish} are green-ish and may be keyed out.",
                      stacklevel=3)
    truth = _truth_dict(scene, studio, config, scan, times, track, first, last, height_m,
                        greenish)
    timing["track_s"] = time.perf_counter() - started

    count = last - first + 1
    done = [0]

    def on_frame():
        done[0] += 1
        if progress is not None:
            progress(done[0], len(views) * count)

    for view in views:
        started = time.perf_counter()
        _render_video(scene, studio[f"{view}_camera"], paths[view], first, last, config, on_frame,
                      walker=rig if windowed else None)
        timing[f"{view}_s"] = time.perf_counter() - started
    timing["per_frame_s"] = sum(timing[f"{view}_s"] for view in views) / (len(views) * count)

    paths["camera"].write_text(json.dumps(config.camera_setup().to_dict(), indent=2) + "\n",
                               encoding="utf-8")
    paths["truth"].write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    return truth, timing


def _round(value, digits=6):
    return None if value is None else round(float(value), digits)


def _truth_dict(scene, studio, config, scan, times, track, first, last, height_m, greenish):
    """Ground truth of a rendered walk.  Frame numbers are video indices (0 = ``first``)."""
    speed_m_per_s = config.section_length_m * config.fps / (times["exit"] - times["entry"])
    strikes = {side: _heel_strikes(scan["frames"], scan[f"heel_{side}_m"],
                                   speed_m_per_s / config.fps)
               for side in ("left", "right")}
    # Gait period from same-foot heel strikes in and around the section (steady walking).
    near = (times["entry"] - config.fps / 2, times["exit"] + config.fps / 2)
    periods = np.concatenate([np.diff([f for f in strikes[side] if near[0] <= f <= near[1]])
                              for side in ("left", "right")])
    period_frames = float(np.median(periods)) if len(periods) else None
    period_s = None if period_frames is None else period_frames / config.fps

    side_cam, front_cam = studio["side_camera"], studio["front_camera"]
    root = track["root_m"]
    per_frame = []
    for i, frame in enumerate(track["frames"]):
        side_px = project_point_px(scene, side_cam, root[i])
        front_px = project_point_px(scene, front_cam, root[i])
        per_frame.append({
            "frame": int(frame - first), "scene_frame": int(frame),
            "root_m": [_round(v) for v in root[i]],
            "top_z_m": _round(track["top_z_m"][i]),
            "root_side_px": [_round(side_px[0], 3), _round(side_px[1], 3)],
            "root_front_px": [_round(front_px[0], 3), _round(front_px[1], 3)],
            "front_depth_m": _round(front_px[2]),
        })

    def video(frame_numbers):
        return [int(f - first) for f in frame_numbers if first <= f <= last]

    return {
        "schema": TRUTH_SCHEMA,
        "height_m": _round(height_m),
        "max_top_z_m": _round(track["top_z_m"].max()),
        "speed_m_per_s": _round(speed_m_per_s),
        "period_frames": _round(period_frames, 3),
        "period_s": _round(period_s),
        "cadence_steps_per_min": None if period_s is None else _round(120.0 / period_s, 3),
        "stride_length_m": None if period_s is None else _round(speed_m_per_s * period_s),
        "step_length_m": None if period_s is None else _round(speed_m_per_s * period_s / 2),
        "direction": config.side_walk_direction,
        "near_side": "left" if config.side_on_walker_left else "right",
        "front_direction": "toward",
        "walk_axis": "-Y",
        "fps": float(config.fps),
        "n_frames": int(last - first + 1),
        "first_scene_frame": int(first),
        "last_scene_frame": int(last),
        "section_entry_frame": _round(times["entry"] - first, 3),
        "section_exit_frame": _round(times["exit"] - first, 3),
        "left_heel_strike_frames": video(strikes["left"]),
        "right_heel_strike_frames": video(strikes["right"]),
        "green_materials": greenish,
        "per_frame": per_frame,
        "config": config.to_dict(),
        "blender": bpy.app.version_string,
    }


def _cleanup(scene, created):
    remove_studio(scene)
    _remove_created(created)
    bpy.data.scenes.remove(scene)


def render_background(out_dir, config: StudioConfig = StudioConfig(), *,
                      force: bool = True) -> dict:
    """Render the empty studio from each camera: side_background.mp4, front_background.mp4.

    Parameters
    ----------
    out_dir : str or Path
    config : StudioConfig
        ``config.background_frames`` frames each.

    Returns
    -------
    paths : dict
        ``{"side": Path, "front": Path}``.
    """
    paths = _prepare_out_dir(out_dir, {"side": "side_background.mp4",
                                       "front": "front_background.mp4"}, force)
    scene = bpy.data.scenes.new("GaitStudio.background")
    try:
        studio = build_studio(scene, config)
        first = config.walk_start_frame
        last = first + config.background_frames - 1
        for view in ("side", "front"):
            _render_video(scene, studio[f"{view}_camera"], paths[view], first, last, config)
    finally:
        _cleanup(scene, [])
    return paths


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------

def _rates(pairs, option):
    rates = {}
    for pair in pairs or []:
        name, _, value = pair.partition("=")
        try:
            rates[name.strip()] = float(value)
        except ValueError:
            raise GaitInputError(f"{pair!r} is not NAME=RATE.", source=option,
                                 hint=f"e.g. {option} average=1") from None
    return rates


def _parser():
    parser = argparse.ArgumentParser(prog="python -m blend_assets.factory.studio",
                                     description="Virtual capture studio of Gait Character.")
    commands = parser.add_subparsers(dest="command", required=True)
    render = commands.add_parser("render", help="render a walk: side.mp4, front.mp4, "
                                 "camera.json, truth.json")
    render.add_argument("--out", required=True, type=Path, help="output folder")
    render.add_argument("--body", nargs="*", metavar="SHAPE=RATE",
                        help="body-shape blend rates, e.g. tall_large=0.5 short_small=0.5")
    render.add_argument("--motion", nargs="*", metavar="MODEL=RATE",
                        help="walk-motion blend rates, e.g. average=1")
    render.add_argument("--action", help="use one walk action as is, e.g. gait.average")
    defaults = StudioConfig()
    render.add_argument("--width", type=int, default=defaults.width_px)
    render.add_argument("--height", type=int, default=defaults.height_px)
    render.add_argument("--fps", type=float, default=defaults.fps)
    render.add_argument("--side-distance-m", type=float, default=defaults.side_distance_m)
    render.add_argument("--focal-px", type=float, default=defaults.side_focal_px,
                        help="focal length of both cameras, pixels")
    render.add_argument("--frames", type=int, default=None,
                        help="render only N frames around the middle of the section")
    render.add_argument("--background", action="store_true",
                        help="also render the empty-studio clips")
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        config = StudioConfig(width_px=args.width, height_px=args.height, fps=args.fps,
                              side_distance_m=args.side_distance_m, side_focal_px=args.focal_px,
                              front_focal_px=args.focal_px)
        description = {"body": _rates(args.body, "--body")}
        if args.action:
            description["action"] = args.action
        else:
            description["motion"] = _rates(args.motion, "--motion") or {"average": 1.0}

        def progress(done, total):
            if done == total or done % 20 == 0:
                print(f"rendered {done}/{total} frames", file=sys.stderr, flush=True)

        result = render_walk(args.out, character=description, config=config,
                             frames=args.frames, progress=progress)
        if args.background:
            result["paths"].update({f"{k}_background": v
                                    for k, v in render_background(args.out, config).items()})
    except GaitInputError as error:
        print(f"error: {error.message}", file=sys.stderr)
        return error.exit_code
    except ImportError as error:
        print(f"error: the standard character cannot be built here ({error}).", file=sys.stderr)
        return 1
    timing = result["timing"]
    for name, path in result["paths"].items():
        print(f"{name}: {path}")
    print(f"{result['truth']['n_frames']} frames per view, "
          f"{timing['per_frame_s']:.3f} s per frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
