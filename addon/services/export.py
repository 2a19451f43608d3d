"""Exporting the character (mesh, armature, walk) to glTF or FBX with Blender's exporters.

Exports the character's objects (see :func:`character.find_character`), or the selected
objects when there is no character, named after the person (``<character>.glb``).  Both
formats carry exactly the walk's frames (the scene's frame range is set to the walk's only
while exporting) and the body's four shape keys (glTF morph targets, FBX blend shapes: the
mesh is exported without applying its modifiers, since applying them drops the shape keys;
the Subdivision Surface modifier is not applied, the skin weights carry the deformation).
Single-file formats are written to a temporary name in the output folder and renamed, so an
interrupted export never leaves a half file under the final name; nothing existing is
replaced unless *Overwrite* is ticked.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

from . import character, core, paths

__all__ = ["FORMATS", "export_path", "export_character"]

# format: (extension, exporter, keyword arguments).  Only the character's own walk is
# exported (the 7 standard actions kept in the file with fake users are not): glTF's
# ACTIVE_ACTIONS, FBX without "all actions"; the body's shape keys go along as morph targets.
FORMATS = {
    'GLB': (".glb", "gltf", {"export_format": 'GLB', "export_animations": True, "export_yup": True,
                             "export_animation_mode": 'ACTIVE_ACTIONS', "export_morph": True}),
    'GLTF': (".gltf", "gltf", {"export_format": 'GLTF_SEPARATE', "export_animations": True, "export_yup": True,
                               "export_animation_mode": 'ACTIVE_ACTIONS', "export_morph": True}),
    'FBX': (".fbx", "fbx", {"bake_anim": True, "bake_anim_use_all_actions": False, "bake_anim_use_nla_strips": False,
                            "bake_anim_force_startend_keying": True, "use_mesh_modifiers": False,
                            "add_leaf_bones": False, "axis_forward": '-Z', "axis_up": 'Y'}),
}


@contextlib.contextmanager
def _walk_frame_range(scene, rig):
    """The scene's frame range set to ``rig``'s walk while the block runs (FBX bakes the
    scene's range), restored afterwards."""
    walk = character.tag_of(rig).get("walk", {}) if rig is not None else {}
    saved = (scene.frame_start, scene.frame_end, scene.frame_current)
    if "frame_start" in walk:
        scene.frame_start = int(walk["frame_start"])
        scene.frame_end = int(walk["frame_end"])
    try:
        yield
    finally:
        scene.frame_start, scene.frame_end = saved[0], saved[1]
        if scene.frame_current != saved[2]:
            scene.frame_set(saved[2])


def export_path(scene, fmt: str, context=None) -> Path:
    """``<output folder>/<person>.<ext>`` (see ``render.output_stem``)."""
    from .render import output_stem

    return paths.output_dir(scene.gait_character) / f"{output_stem(scene, context)}{FORMATS[fmt][0]}"


@contextlib.contextmanager
def _selected_only(context, objects):
    view_layer = context.view_layer
    previous = [obj for obj in view_layer.objects if obj.select_get(view_layer=view_layer)]
    previous_active = view_layer.objects.active
    for obj in previous:
        obj.select_set(False, view_layer=view_layer)
    for obj in objects:
        obj.select_set(True, view_layer=view_layer)
    view_layer.objects.active = objects[0]
    try:
        yield
    finally:
        for obj in objects:
            with contextlib.suppress(ReferenceError, RuntimeError):
                obj.select_set(False, view_layer=view_layer)
        for obj in previous:
            with contextlib.suppress(ReferenceError, RuntimeError):
                obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = previous_active


def export_character(context, *, fmt: str, path: Path | None = None, overwrite: bool = False) -> Path:
    """Export the character (or the selection) to ``path``; returns the written file.

    Parameters
    ----------
    context : bpy.types.Context
    fmt : {'GLB', 'GLTF', 'FBX'}
    path : Path, optional
        Default ``<output>/<name>.<ext>``.
    overwrite : bool, optional
    """
    import bpy

    errors = core.gait_core().errors
    if fmt not in FORMATS:
        raise errors.GaitInputError(f"unknown export format {fmt!r}.", source="Output",
                                    hint=f"Use one of {', '.join(FORMATS)}.")
    extension, exporter, options = FORMATS[fmt]
    target = paths.check_writable(Path(path) if path else export_path(context.scene, fmt, context),
                                  overwrite=overwrite)
    if fmt == 'GLTF':
        paths.check_writable(target.with_suffix(".bin"), overwrite=overwrite)
    objects = character.find_character(context.scene, context) or list(context.selected_objects)
    if not objects:
        raise errors.GaitInputError("nothing to export.", source="Output",
                                    hint="Build the character first, or select the objects to export.")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise errors.OutputFileError(f"cannot create the folder ({error.strerror}).", source=str(target.parent),
                                     hint="Choose an output folder you can write to.") from None
    # .gltf references its .bin by name, so it is written under its final name.
    written = target if fmt == 'GLTF' else target.with_name(f".{target.stem}.partial{extension}")
    operator = getattr(bpy.ops.export_scene, exporter)
    try:
        rig = next((obj for obj in objects if obj.type == 'ARMATURE' and character.tag_of(obj)), None)
        with _selected_only(context, objects), _walk_frame_range(context.scene, rig):
            try:
                result = operator(filepath=str(written), use_selection=True, check_existing=False, **options)
            except RuntimeError as error:   # bpy.ops' form of the exporter's error report (a full disk ...)
                reason = core.error_message(error).removeprefix("Error: ").rstrip(".")
                raise errors.OutputFileError(f"the {exporter} exporter failed ({reason}).",
                                             source=str(target),
                                             hint="Free some disk space or choose another output folder.") from None
        if 'FINISHED' not in result or not written.is_file():
            raise errors.OutputFileError(f"the {exporter} exporter wrote no file.", source=str(target),
                                         hint="See Blender's console for the exporter's message.")
        if written != target:
            os.replace(written, target)
    finally:
        if written != target:
            with contextlib.suppress(OSError):
                written.unlink()
    return target
