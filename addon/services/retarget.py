"""Apply Gait: the person's walk, as the standard character plays it, retargeted onto the
user's own armature (``blend_assets.retarget.transfer_walk``), with a bone map found by
``blend_assets.bone_map`` and user maps kept in the extension's user folder.

The source is the scene's character when there is one; otherwise a temporary character is
built for the scene's (or the given) request and removed again afterwards, so nothing but
the target's new action (and, when asked, its scale) is left behind.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from . import core

__all__ = ["ApplyResult", "user_maps_folder", "resolve_bone_map", "apply_gait", "save_user_map"]

_DATA_KINDS = ("objects", "armatures", "meshes", "actions", "materials", "collections", "images", "textures")


def _retarget():
    return core.blend_assets_module("retarget")


def _bone_map():
    return core.blend_assets_module("bone_map")


@dataclass
class ApplyResult:
    """What Apply Gait did: ``action`` (new, active on ``target``), ``bone_map`` (its name),
    ``detection`` (the summary, when detected), ``scale`` applied to the target (1 when not),
    ``height_m`` (target height after), ``skate_m``, ``leg_scale``, ``unmapped_target``,
    ``seconds``, ``notes``."""

    target: object
    action: object
    bone_map: str
    detection: str
    scale: float
    height_m: float
    skate_m: float
    leg_scale: float
    unmapped_target: list = field(default_factory=list)
    seconds: float = 0.0
    notes: list = field(default_factory=list)

    def summary(self) -> str:
        scaled = f"scaled x{self.scale:.3f} to {self.height_m:.2f} m" if abs(self.scale - 1.0) > 1e-9 \
            else f"height {self.height_m:.2f} m kept"
        return (f"Walk applied to {self.target.name!r} as action {self.action.name!r} ({self.detection}); "
                f"{scaled}; foot skate {100 * self.skate_m:.1f} cm; {self.unmapped_text()}")

    def unmapped_text(self, shown: int = 4) -> str:
        """How many of the rig's bones the walk leaves to follow their parents, naming a few."""
        names = self.unmapped_target
        if not names:
            return "every bone of the rig is driven"
        more = f", ... ({len(names) - shown} more)" if len(names) > shown else ""
        return f"{len(names)} bones follow their parents ({', '.join(names[:shown])}{more})"


def user_maps_folder(*, create: bool = False) -> Path | None:
    """The add-on's user folder for bone maps (``extension_path_user``), or None outside an
    installed extension."""
    if not core.is_extension():
        return None
    import bpy

    try:
        return Path(bpy.utils.extension_path_user(core.ADDON_PACKAGE, path="bone_maps", create=create))
    except (ValueError, OSError):
        return None


def save_user_map(bone_map, name: str, *, folder=None, overwrite: bool = False) -> Path:
    """Save ``bone_map`` as ``<name>.json`` in ``folder`` (default the user folder), named ``name``
    (so detection offers it by that name from then on)."""
    import dataclasses

    errors = core.gait_core().errors
    folder = Path(folder) if folder is not None else user_maps_folder(create=True)
    if folder is None:
        raise errors.GaitInputError("there is no user folder outside an installed extension", source="bone map",
                                    hint="pass a folder to save the map in")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip("._") or "bone_map"
    renamed = dataclasses.replace(bone_map, name=safe, label=name)
    return _bone_map().save_map(renamed, folder / f"{safe}.json", overwrite=overwrite)


def resolve_bone_map(target, bone_map=None, *, folders=()):
    """``(BoneMap, summary)`` for ``target``: ``bone_map`` as given (a BoneMap, a JSON path or
    a preset name), else the preset (or user map) that fits best."""
    bm = _bone_map()
    names = target.data.bones.keys()
    extra = [f for f in (*folders, user_maps_folder()) if f is not None]
    if bone_map is None:
        found = bm.detect(names, extra_folders=extra)
        return found.bone_map, found.summary()
    if isinstance(bone_map, bm.BoneMap):
        return bone_map, f"bone map '{bone_map.name}'"
    text = str(bone_map)
    if text.endswith(".json") or Path(text).is_file():
        loaded = bm.load_map(text)
        return loaded, f"bone map '{loaded.name}' from {Path(text).name}"
    found = bm.preset_map(text, names, extra_folders=extra)
    return found, f"bone map '{found.name}'"


def _alive(obj) -> bool:
    try:
        return obj is not None and obj.name is not None
    except ReferenceError:
        return False


def _snapshot():
    import bpy

    return {kind: set(getattr(bpy.data, kind)) for kind in _DATA_KINDS}


def _remove_new(before, keep=()) -> None:
    """Remove the data blocks made since ``before`` (the temporary character), but ``keep``."""
    import bpy

    keep = set(keep)
    for kind in _DATA_KINDS:
        store = getattr(bpy.data, kind)
        for block in [b for b in store if b not in before[kind] and b not in keep]:
            try:
                store.remove(block)
            except (ReferenceError, RuntimeError):
                pass


def _source_action(rig):
    ad = rig.animation_data
    return ad.action if ad is not None else None


def apply_gait(context, target, *, source=None, build=None, height_m: float | None = None, bone_map=None,
               scale_to_height: bool = True, name: str | None = None) -> ApplyResult:
    """Retarget the person's walk onto ``target`` (see the module docstring).

    Parameters
    ----------
    context : bpy.types.Context
    target : bpy.types.Object
        The user's armature.
    source : bpy.types.Object, optional
        The standard character's rig playing the walk (default: the scene's character, or a
        temporary one from ``build``).
    build : callable, optional
        ``build() -> BuildResult``: makes the temporary character when there is no source
        (default: the panel's request, ``properties.spec_from_settings``).
    height_m : float, optional
        The person's height (default: the measured one in the scene, else the character's).
    bone_map : BoneMap, path or preset name, optional
        Default: detected.
    scale_to_height : bool
        Scale the target object to the person's height.
    name : str, optional
        The new action's name (default ``<person>.gait``).
    """
    import bpy

    errors = core.gait_core().errors
    started = time.perf_counter()
    if target is None or getattr(target, "type", None) != "ARMATURE":
        raise errors.GaitInputError("is not an armature", source=getattr(target, "name", "the selection"),
                                    hint="select the armature of the character that should walk")
    if context.mode != "OBJECT":
        raise errors.GaitInputError(f"works in Object Mode, not {context.mode}", source="Apply Gait",
                                    hint="switch to Object Mode (Tab)")
    retarget = _retarget()
    settings = getattr(context.scene, "gait_character", None)
    resolved_map, detection = resolve_bone_map(target, bone_map)
    _bone_map().validate(resolved_map, target.data.bones.keys(), rig_name=f"armature '{target.name}'")
    if source is None and build is None and settings is not None and _alive(settings.character_rig) \
            and settings.character_rig != target and _source_action(settings.character_rig) is not None:
        source = settings.character_rig
    temporary = None
    previous_rig = settings.character_rig if settings is not None else None
    view_layer = context.view_layer
    selected = [o for o in view_layer.objects if o.select_get()]
    active = view_layer.objects.active
    notes = []
    transfer = None
    try:
        if source is None:
            before = _snapshot()
            if build is None:
                from .. import properties
                from . import character

                if settings is None:
                    raise errors.GaitInputError("there is no character to take the walk from", source="Apply Gait",
                                                hint="build a character first, or use addon.pipeline.apply_gait")
                spec = properties.spec_from_settings(settings, context)
                built = character.build(context, spec)
            else:
                built = build()
            temporary = before
            source = built.rig
            notes.append("the walk was taken from a temporary character (removed again)")
        action = _source_action(source)
        if action is None:
            raise errors.GaitInputError("plays no walk", source=source.name,
                                        hint="build the character again (Build Character)")
        person = name or f"{(source.users_collection[0].name if source.users_collection else source.name)}.gait"
        if height_m is None and settings is not None and settings.features_json:
            import json

            value = json.loads(settings.features_json).get("height_m")
            height_m = float(value) if value else None
        if height_m is None:
            height_m, _floor = retarget.rig_height_m(source)
            notes.append(f"no measured height: the character's {height_m:.2f} m is used")
        reference, scene, foot_frames = "rest", context.scene, None
        frame_before = scene.frame_current
        if not retarget.rest_is_standing(target, resolved_map):
            foot_frames = retarget.flat_foot_frames(target, resolved_map)
            # A mocap import's rest is its file's joint offsets: the walk starts from the frame
            # of its take where it stands on both feet.
            reference = "pose"
            scene.frame_set(retarget.standing_reference_frame(target, resolved_map))
            notes.append(f"its rest pose is no standing body: frame {scene.frame_current} of its take is "
                         "the pose the walk starts from")
        scale = 1.0
        if scale_to_height:
            own, _floor = retarget.rig_height_m(target, reference)
            if own <= 1e-6:
                raise errors.GaitInputError("has no height (all its bones at one point)", source=target.name,
                                            hint="check the armature's rest pose")
            scale = float(height_m) / own
            target.scale = tuple(c * scale for c in target.scale)
            view_layer.update()
        transfer = retarget.transfer_walk(source, action, target, resolved_map, name=person, reference=reference,
                                          foot_frames=foot_frames)
        notes.extend(transfer.notes)
        if reference == "pose":
            scene.frame_set(frame_before)
    finally:
        if temporary is not None:
            _remove_new(temporary, keep=[transfer.action] if transfer is not None else [])
            if settings is not None:
                settings.character_rig = previous_rig if _alive(previous_rig) else None
        view_layer.update()
        for obj in view_layer.objects:
            if obj is not None:
                obj.select_set(obj in selected)
        view_layer.objects.active = active if _alive(active) else target
    final_height = height_m if scale_to_height else retarget.rig_height_m(target)[0]
    return ApplyResult(target=target, action=transfer.action, bone_map=resolved_map.name, detection=detection,
                       scale=scale, height_m=final_height, skate_m=transfer.skate_m, leg_scale=transfer.leg_scale,
                       unmapped_target=transfer.unmapped_target, seconds=time.perf_counter() - started, notes=notes)
