"""Preview renders with Workbench, written atomically to the output folder.

- :func:`preview_render`: the current frame as a PNG.
- :func:`preview_video`: the character's walk (the scene's frame range, or the character's
  walk frames) as an H.264 MP4.

The scene's render settings are changed only for the duration of the render and restored
afterwards.  Without a scene camera a temporary camera is placed like the virtual studio's
side camera (3.5 m to the character's left, 1.0 m high, 560 px focal length at 640 px) and
removed again; for a video it follows the character's ``root`` bone along the walking line
(a Copy Location constraint on Y), so the walker stays in frame for any number of cycles.
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

from . import character, core, paths

__all__ = ["preview_path", "output_stem", "walk_frames", "preview_render", "preview_video", "video_path", "add_follow_camera", "add_preview_stage",
           "STUDIO_SIDE_DISTANCE_M", "STUDIO_CAMERA_HEIGHT_M", "bpy_path_stem",
           "png_is_complete", "mp4_is_complete"]

_defaults = core.gait_core_module("defaults")
STUDIO_SIDE_DISTANCE_M = _defaults.STUDIO_SIDE_DISTANCE_M
STUDIO_CAMERA_HEIGHT_M = _defaults.STUDIO_CAMERA_HEIGHT_M
STUDIO_FOCAL_PX = _defaults.STUDIO_FOCAL_PX
STUDIO_WIDTH_PX = _defaults.STUDIO_WIDTH_PX
_SENSOR_WIDTH_MM = 36.0
PREVIEW_CAMERA = "GaitPreviewCamera"


def output_stem(scene, context=None) -> str:
    """File-name stem of previews and exports: the person's, i.e. the current character's
    name, else the Output panel's Name, else the person the inputs name (see
    :func:`bpy_path_stem`)."""
    settings = getattr(scene, "gait_character", None)
    rig = character.current_rig(scene, context)
    name = character.tag_of(rig).get("name") if rig is not None else None
    return paths.safe_stem(name or getattr(settings, "output_name", "") or bpy_path_stem(scene))


_stem = output_stem


def preview_path(scene) -> Path:
    return paths.output_dir(scene.gait_character) / f"{_stem(scene)}.preview.png"


def video_path(scene) -> Path:
    return paths.output_dir(scene.gait_character) / f"{_stem(scene)}.preview.mp4"


def bpy_path_stem(scene) -> str:
    """Default output stem without a character: the person the inputs name (the features
    file's or a video's specific stem, else their folder's name: ``alice/side.mp4`` gives
    ``alice``), else the .blend's, else the scene's name."""
    import bpy

    settings = getattr(scene, "gait_character", None)
    if settings is not None and (settings.features_path or settings.side_video or settings.front_video):
        return character.bpy_path_stem_from(settings)
    if bpy.data.filepath:
        return Path(bpy.data.filepath).stem
    return scene.name


@contextlib.contextmanager
def _saved_render_settings(scene):
    render = scene.render
    image = render.image_settings
    ffmpeg = render.ffmpeg
    saved = {name: getattr(render, name) for name in (
        "engine", "resolution_x", "resolution_y", "resolution_percentage", "filepath", "use_file_extension")}
    saved_scene = {"frame_start": scene.frame_start, "frame_end": scene.frame_end, "frame_step": scene.frame_step}
    saved_ffmpeg = {name: getattr(ffmpeg, name) for name in (
        "format", "codec", "constant_rate_factor", "ffmpeg_preset", "gopsize", "audio_codec")}
    saved_image = {"file_format": image.file_format, "color_mode": image.color_mode}
    saved_media = getattr(image, "media_type", None)
    saved_aa = scene.display.render_aa
    frame = scene.frame_current
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(render, name, value)
        for name, value in saved_scene.items():
            setattr(scene, name, value)
        if saved_media is not None:
            image.media_type = saved_media
        for name, value in saved_image.items():
            with contextlib.suppress(TypeError, ValueError):
                setattr(image, name, value)
        for name, value in saved_ffmpeg.items():
            with contextlib.suppress(TypeError, ValueError):
                setattr(ffmpeg, name, value)
        scene.display.render_aa = saved_aa
        if scene.frame_current != frame:
            scene.frame_set(frame)


def _new_side_camera(scene, *, target_xy, follow_rig=None):
    """A camera like the studio's side camera, on the character's left (+X), looking along -X."""
    import bpy

    data = bpy.data.cameras.new(PREVIEW_CAMERA)
    data.sensor_fit = 'HORIZONTAL'
    data.sensor_width = _SENSOR_WIDTH_MM
    data.lens = STUDIO_FOCAL_PX * _SENSOR_WIDTH_MM / STUDIO_WIDTH_PX
    camera = bpy.data.objects.new(PREVIEW_CAMERA, data)
    camera.location = (target_xy[0] + STUDIO_SIDE_DISTANCE_M, target_xy[1], STUDIO_CAMERA_HEIGHT_M)
    # Optical axis horizontal: local -Z onto world -X, local +Y up.
    camera.rotation_euler = (math.radians(90.0), 0.0, math.radians(90.0))
    if follow_rig is not None and follow_rig.pose is not None and "root" in follow_rig.pose.bones:
        follow = camera.constraints.new('COPY_LOCATION')
        follow.name = "Follow the walker"
        follow.target = follow_rig
        follow.subtarget = "root"
        follow.use_x = follow.use_z = False
        follow.use_y = True
    scene.collection.objects.link(camera)
    return camera


def add_follow_camera(scene, rig):
    """A permanent side camera that follows ``rig`` along the walking line; made the scene camera.

    Returns the camera object (named ``GaitPreviewCamera``, ``.001`` ... on a clash).
    """
    camera = _new_side_camera(scene, target_xy=(rig.matrix_world.translation.x, rig.matrix_world.translation.y),
                              follow_rig=rig)
    scene.camera = camera
    return camera


def add_preview_stage(scene, *, length_m: float = 60.0) -> list:
    """A light grey floor under the walk and a grey world, for previews.

    The floor (``GaitFloor``) covers the walk (``length_m`` toward -Y from the origin) with
    10 m to spare on every side seen by the side camera (which stands at x = +3.5 m); it shows
    the feet's contact.  Returns the objects added.
    """
    import bpy

    mesh = bpy.data.meshes.new("GaitFloor")
    near_x, far_x, behind_y, ahead_y = STUDIO_SIDE_DISTANCE_M + 0.5, -20.0, 10.0, -(length_m + 10.0)
    mesh.from_pydata([(far_x, behind_y, 0.0), (near_x, behind_y, 0.0), (near_x, ahead_y, 0.0),
                      (far_x, ahead_y, 0.0)], [], [(0, 1, 2, 3)])
    mesh.update()
    material = bpy.data.materials.new("GaitFloor")
    material.diffuse_color = (0.55, 0.55, 0.52, 1.0)
    mesh.materials.append(material)
    floor = bpy.data.objects.new("GaitFloor", mesh)
    scene.collection.objects.link(floor)
    world = bpy.data.worlds.new("GaitPreview")
    world.color = (0.18, 0.19, 0.21)
    scene.world = world
    shading = scene.display.shading
    shading.light = 'STUDIO'
    shading.color_type = 'MATERIAL'
    return [floor]


@contextlib.contextmanager
def _preview_camera(scene, *, follow: bool = False):
    """The scene camera, or a temporary studio-like side camera removed afterwards."""
    import bpy
    from mathutils import Vector

    if scene.camera is not None:
        yield scene.camera
        return
    target = Vector((0.0, 0.0))
    objects = character.find_character(scene)
    rig = next((obj for obj in objects if obj.type == 'ARMATURE'), None)
    if objects:
        corners = [obj.matrix_world @ Vector(corner) for obj in objects for corner in obj.bound_box]
        target.x = sum(c.x for c in corners) / len(corners)
        target.y = sum(c.y for c in corners) / len(corners)
    camera = _new_side_camera(scene, target_xy=target, follow_rig=rig if follow else None)
    data = camera.data
    scene.camera = camera
    try:
        yield camera
    finally:
        scene.camera = None
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(data)


def _prepare_target(target: Path, suffix: str) -> Path:
    errors = core.gait_core().errors
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise errors.OutputFileError(f"cannot create the folder ({error.strerror}).", source=str(target.parent),
                                     hint="Choose an output folder you can write to.") from None
    return target.with_name(f".{target.stem}.partial{suffix}")


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_is_complete(path: Path) -> bool:
    """The file is a PNG that ends with its IEND chunk (a full disk leaves it short or empty)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(8)
            handle.seek(max(0, size - 12))
            tail = handle.read(12)
    except OSError:
        return False
    return head == _PNG_SIGNATURE and tail[4:8] == b"IEND"


def mp4_is_complete(path: Path) -> bool:
    """The file is an MP4 whose top-level boxes fill it exactly and include the ``moov`` index.

    FFmpeg writes ``moov`` when it closes the file; a render cut short (full disk, crash)
    leaves a file without it (or with a box running past the end), which no player opens.
    """
    try:
        size = path.stat().st_size
        boxes = set()
        with open(path, "rb") as handle:
            position = 0
            while position < size:
                handle.seek(position)
                header = handle.read(16)
                if len(header) < 8:
                    return False
                length = int.from_bytes(header[:4], "big")
                kind = header[4:8]
                if length == 1:          # 64-bit size follows
                    if len(header) < 16:
                        return False
                    length = int.from_bytes(header[8:16], "big")
                elif length == 0:        # to the end of the file
                    length = size - position
                if length < 8 or position + length > size:
                    return False
                boxes.add(kind)
                position += length
    except OSError:
        return False
    return b"ftyp" in boxes and b"moov" in boxes


def _disk_note(folder: Path) -> str:
    """' (the disk is full)' when the folder's file system has (almost) no space left."""
    import shutil

    try:
        return " (the disk is full)" if shutil.disk_usage(folder).free < 1_000_000 else ""
    except OSError:
        return ""


def _render_failed(error: RuntimeError, target: Path):
    """bpy.ops' RuntimeError("Error: <report>") of a failed render, as the add-on's OutputFileError."""
    errors = core.gait_core().errors
    reason = core.error_message(error).removeprefix("Error: ").rstrip(".")
    return errors.OutputFileError(f"the render failed{_disk_note(target.parent)}: {reason}; nothing was left "
                                  "behind.", source=str(target),
                                  hint="Free some disk space or choose another output folder.")


def _workbench(scene, width_px: int, height_px: int) -> None:
    render = scene.render
    render.engine = 'BLENDER_WORKBENCH'
    render.resolution_x, render.resolution_y = int(width_px), int(height_px)
    render.resolution_percentage = 100
    render.use_file_extension = False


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
    temporary = _prepare_target(target, ".png")
    with _saved_render_settings(scene), _preview_camera(scene):
        render = scene.render
        _workbench(scene, width_px, height_px)
        if hasattr(render.image_settings, "media_type"):  # Blender 5.0
            render.image_settings.media_type = 'IMAGE'
        render.image_settings.file_format = 'PNG'
        render.image_settings.color_mode = 'RGBA'
        render.filepath = str(temporary)
        _render_into(temporary, target, errors, lambda: bpy.ops.render.render(write_still=True, scene=scene.name),
                     is_complete=png_is_complete, empty="no file", incomplete="an incomplete PNG")
    return target


def walk_frames(scene, context=None) -> tuple[int, int] | None:
    """First and last frame of the current character's walk (from its tag), if there is one."""
    rig = character.current_rig(scene, context)
    info = character.tag_of(rig).get("walk", {}) if rig is not None else {}
    if "frame_start" not in info:
        return None
    return int(info["frame_start"]), int(math.floor(info["frame_end"]))


def preview_video(scene, *, width_px: int, height_px: int, path: Path | None = None, overwrite: bool = False,
                  frames: tuple[int, int] | None = None, quality: str = 'MEDIUM',
                  anti_aliasing: str = 'FXAA', progress=None) -> Path:
    """Render the walk with Workbench into an H.264 MP4; returns its path.

    Parameters
    ----------
    scene : bpy.types.Scene
    width_px, height_px : int
        Frame size in pixels (even numbers suit H.264; odd ones are rounded down by 1).
    path : Path, optional
        Output file; default ``<output>/<name>.preview.mp4``.
    overwrite : bool, optional
    frames : (int, int), optional
        Inclusive frame range; default the current character's walk, else the scene's range.
    quality : str
        ``ffmpeg.constant_rate_factor`` ('HIGH', 'MEDIUM', 'LOW', ...).
    anti_aliasing : str
        ``scene.display.render_aa`` for the video: 'FXAA' (default) renders about 3 times
        faster than Workbench's default 8 samples and looks the same at preview sizes.
    progress : callable(done, total), optional
        Called after each frame is written.
    """
    import bpy

    target = paths.check_writable(Path(path) if path else video_path(scene), overwrite=overwrite)
    errors = core.gait_core().errors
    first, last = frames or walk_frames(scene) or (scene.frame_start, scene.frame_end)
    if last < first:
        raise errors.GaitInputError(f"frame range {first}..{last} is empty.", source="Preview Render",
                                    hint="Set the scene's end frame after its start frame.")
    temporary = _prepare_target(target, ".mp4")
    with _saved_render_settings(scene), _preview_camera(scene, follow=True):
        render = scene.render
        # H.264 (yuv420p) needs even sizes.
        _workbench(scene, int(width_px) // 2 * 2, int(height_px) // 2 * 2)
        image = render.image_settings
        if hasattr(image, "media_type"):  # Blender 5.0: before file_format (4.5 has none)
            image.media_type = 'VIDEO'
        image.file_format = 'FFMPEG'
        image.color_mode = 'RGB'
        ffmpeg = render.ffmpeg
        ffmpeg.format = 'MPEG4'
        ffmpeg.codec = 'H264'
        ffmpeg.constant_rate_factor = quality
        ffmpeg.ffmpeg_preset = 'GOOD'
        ffmpeg.gopsize = max(1, int(round(render.fps / render.fps_base)))
        ffmpeg.audio_codec = 'NONE'
        scene.display.render_aa = anti_aliasing
        scene.frame_start, scene.frame_end, scene.frame_step = int(first), int(last), 1
        render.filepath = str(temporary)
        with _frames_written(progress, total=int(last) - int(first) + 1):
            _render_into(temporary, target, errors, lambda: bpy.ops.render.render(animation=True, scene=scene.name),
                         is_complete=mp4_is_complete, empty="no video", incomplete="an incomplete video",
                         zero_is_empty=True)
    return target


@contextlib.contextmanager
def _frames_written(progress, *, total: int):
    """Call ``progress(done, total)`` from Blender's per-frame ``render_write`` handler."""
    import bpy

    if progress is None:
        yield
        return
    done = [0]

    def written(*_args):
        done[0] += 1
        with contextlib.suppress(Exception):   # a progress display must never stop a render
            progress(min(done[0], total), total)

    handlers = bpy.app.handlers.render_write
    handlers.append(written)
    try:
        yield
    finally:
        if written in handlers:
            handlers.remove(written)


def _render_into(temporary, target, errors, render, *, is_complete, empty, incomplete, zero_is_empty=False):
    """Run ``render`` (which writes ``temporary``), check the file, and move it to ``target``.

    Nothing is left at either path when the render fails or writes a broken file.
    """
    try:
        try:
            render()
        except RuntimeError as error:
            raise _render_failed(error, target) from None
        if not temporary.is_file() or (zero_is_empty and temporary.stat().st_size == 0):
            raise errors.OutputFileError(f"the render wrote {empty}.", source=str(target),
                                         hint="Check that the output folder is writable.")
        if not is_complete(temporary):
            raise errors.OutputFileError(f"the render wrote {incomplete}{_disk_note(target.parent)}; "
                                         "nothing was left behind.", source=str(target),
                                         hint="Free some disk space or choose another output folder.")
        os.replace(temporary, target)
    finally:
        with contextlib.suppress(OSError):
            temporary.unlink()
