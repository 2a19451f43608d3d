"""Preview render of the scene with Workbench, written atomically to the output folder.

The scene's render settings are changed only for the duration of the render and restored
afterwards.  Without a scene camera a temporary camera is placed like the virtual studio's
side camera (3.5 m to the character's left, 1.0 m high, 560 px focal length at 640 px) and
removed again, so the scene is left as it was.
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

from . import character, core, paths

__all__ = ["preview_path", "preview_render", "STUDIO_SIDE_DISTANCE_M", "STUDIO_CAMERA_HEIGHT_M"]

STUDIO_SIDE_DISTANCE_M = 3.5
STUDIO_CAMERA_HEIGHT_M = 1.0
STUDIO_FOCAL_PX = 560.0
STUDIO_WIDTH_PX = 640
_SENSOR_WIDTH_MM = 36.0


def preview_path(scene) -> Path:
    settings = scene.gait_character
    stem = paths.safe_stem(settings.output_name or bpy_path_stem(scene))
    return paths.output_dir(settings) / f"{stem}.preview.png"


def bpy_path_stem(scene) -> str:
    """Default output stem: the side (front) video's, the features file's, the .blend's, the scene's."""
    import bpy

    settings = scene.gait_character
    for candidate in (settings.side_video, settings.front_video, settings.features_path, bpy.data.filepath):
        if candidate:
            name = Path(bpy.path.abspath(candidate)).name
            return name[: -len(".features.json")] if name.endswith(".features.json") else Path(name).stem
    return scene.name


@contextlib.contextmanager
def _saved_render_settings(scene):
    render = scene.render
    image = render.image_settings
    saved = {
        "engine": render.engine, "resolution_x": render.resolution_x, "resolution_y": render.resolution_y,
        "resolution_percentage": render.resolution_percentage, "filepath": render.filepath,
        "use_file_extension": render.use_file_extension,
    }
    saved_image = {"file_format": image.file_format, "color_mode": image.color_mode}
    saved_media = getattr(image, "media_type", None)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(render, name, value)
        if saved_media is not None:
            image.media_type = saved_media
        for name, value in saved_image.items():
            with contextlib.suppress(TypeError, ValueError):
                setattr(image, name, value)


@contextlib.contextmanager
def _preview_camera(scene):
    """The scene camera, or a temporary studio-like side camera removed afterwards."""
    import bpy
    from mathutils import Vector

    if scene.camera is not None:
        yield scene.camera
        return
    target = Vector((0.0, 0.0, STUDIO_CAMERA_HEIGHT_M))
    objects = character.find_character(scene)
    if objects:
        corners = [obj.matrix_world @ Vector(corner) for obj in objects for corner in obj.bound_box]
        target.x = sum(c.x for c in corners) / len(corners)
        target.y = sum(c.y for c in corners) / len(corners)
    data = bpy.data.cameras.new("GaitPreviewCamera")
    data.sensor_fit = 'HORIZONTAL'
    data.sensor_width = _SENSOR_WIDTH_MM
    data.lens = STUDIO_FOCAL_PX * _SENSOR_WIDTH_MM / STUDIO_WIDTH_PX
    camera = bpy.data.objects.new("GaitPreviewCamera", data)
    # On the character's left (+X), looking along -X, optical axis horizontal.
    camera.location = (target.x + STUDIO_SIDE_DISTANCE_M, target.y, STUDIO_CAMERA_HEIGHT_M)
    camera.rotation_euler = (math.radians(90.0), 0.0, math.radians(90.0))
    scene.collection.objects.link(camera)
    scene.camera = camera
    try:
        yield camera
    finally:
        scene.camera = None
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(data)


def preview_render(scene, *, width_px: int, height_px: int, path: Path | None = None,
                   overwrite: bool = False) -> Path:
    """Render the current frame with Workbench to a PNG; returns its path.

    Parameters
    ----------
    scene : bpy.types.Scene
    width_px, height_px : int
        Image size in pixels.
    path : Path, optional
        Output file; default ``<output>/<name>.preview.png``.
    overwrite : bool, optional
        Replace an existing file (otherwise ``OutputFileError``).
    """
    import bpy

    target = paths.check_writable(Path(path) if path else preview_path(scene), overwrite=overwrite)
    errors = core.gait_core().errors
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise errors.OutputFileError(f"cannot create the folder ({error.strerror}).", source=str(target.parent),
                                     hint="Choose an output folder you can write to.") from None
    temporary = target.with_name(f".{target.stem}.partial.png")
    with _saved_render_settings(scene), _preview_camera(scene):
        render = scene.render
        render.engine = 'BLENDER_WORKBENCH'
        render.resolution_x, render.resolution_y = int(width_px), int(height_px)
        render.resolution_percentage = 100
        if hasattr(render.image_settings, "media_type"):  # Blender 5.0
            render.image_settings.media_type = 'IMAGE'
        render.image_settings.file_format = 'PNG'
        render.image_settings.color_mode = 'RGBA'
        render.use_file_extension = False
        render.filepath = str(temporary)
        try:
            bpy.ops.render.render(write_still=True, scene=scene.name)
            if not temporary.is_file():
                raise errors.OutputFileError("the render wrote no file.", source=str(target),
                                             hint="Check that the output folder is writable.")
            os.replace(temporary, target)
        finally:
            with contextlib.suppress(OSError):
                temporary.unlink()
    return target
