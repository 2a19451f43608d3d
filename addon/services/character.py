"""The character in the scene: finding it, building it, and applying blend rates to it.

Body rates are shape-key values (team convention: keys ``tall_large``, ``tall_small``,
``short_large``, ``short_small`` on the body mesh), so they are applied here directly to every
mesh in the scene that has all four keys.  Motion rates (weights of the actions
``gait.<model>``) and the character itself come from ``blend_assets.character`` /
``blend_assets.motion`` (integration points: :func:`build` and :func:`_apply_motion_rates`).
"""
from __future__ import annotations

import contextlib
import json

from . import core

__all__ = ["rates_from_settings", "rates_suspended", "on_rates_changed", "apply_rates", "body_meshes",
           "find_character", "build", "CHARACTER_TAG"]

# Custom property the character builder puts on the objects it creates ("body" / "armature").
CHARACTER_TAG = "gait_character"

_suspended = 0


@contextlib.contextmanager
def rates_suspended():
    """Skip the per-slider update while many rates are set at once (apply once afterwards)."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def rates_from_settings(settings) -> tuple[dict[str, float], dict[str, float]]:
    """``(body_rates, motion_rates)`` as plain dicts, model order kept."""
    from ..properties import BODY_MODELS, MOTION_MODELS, body_rate_property, motion_rate_property

    body = {m: float(getattr(settings, body_rate_property(m))) for m in BODY_MODELS}
    motion = {m: float(getattr(settings, motion_rate_property(m))) for m in MOTION_MODELS}
    return body, motion


def set_rates(settings, *, body: dict | None = None, motion: dict | None = None) -> None:
    """Write rates into the settings without triggering one update per slider."""
    from ..properties import body_rate_property, motion_rate_property

    with rates_suspended():
        for model, value in (body or {}).items():
            setattr(settings, body_rate_property(model), min(max(float(value), 0.0), 1.0))
        for model, value in (motion or {}).items():
            setattr(settings, motion_rate_property(model), min(max(float(value), 0.0), 1.0))


def on_rates_changed(scene) -> None:
    """Update callback of the rate sliders: apply, and never raise into Blender's UI."""
    if _suspended or scene is None:
        return
    try:
        apply_rates(scene)
    except Exception as error:  # a slider drag must never fail; say why on the console
        print(f"Gait Character: could not apply the blend rates: {core.error_message(error)}")


def body_meshes(scene) -> list:
    """Mesh objects of ``scene`` that carry all four body-model shape keys."""
    from ..properties import BODY_MODELS

    found = []
    for obj in scene.objects:
        keys = getattr(getattr(obj.data, "shape_keys", None), "key_blocks", None) if obj.type == 'MESH' else None
        if keys is not None and all(name in keys for name in BODY_MODELS):
            found.append(obj)
    return found


def find_character(scene) -> list:
    """The character's objects in ``scene``: tagged by the builder, else the body meshes
    and the armatures they are parented to."""
    tagged = [obj for obj in scene.objects if obj.get(CHARACTER_TAG)]
    if tagged:
        return tagged
    meshes = body_meshes(scene)
    rigs = {obj.parent for obj in meshes if obj.parent is not None and obj.parent.type == 'ARMATURE'}
    return [*rigs, *meshes]


def apply_rates(scene, *, full: bool = False) -> int:
    """Apply the scene's rates to the character; returns how many objects changed.

    Parameters
    ----------
    scene : bpy.types.Scene
    full : bool, optional
        Also let ``blend_assets.character.apply_body_rates`` move the rest bones to the
        blended body's joints (edit-mode work: done by the operators, not on every slider
        drag, where only the shape-key values change).
    """
    settings = scene.gait_character
    body, motion = rates_from_settings(settings)
    changed = 0
    meshes = body_meshes(scene)
    for obj in meshes:
        blocks = obj.data.shape_keys.key_blocks
        for model, value in body.items():
            if abs(blocks[model].value - value) > 1e-9:
                blocks[model].value = value
        changed += 1
    if full and meshes:
        _apply_body_rates_fully(scene, body)
    changed += _apply_motion_rates(scene, motion, settings)
    return changed


def _apply_body_rates_fully(scene, body: dict[str, float]) -> None:
    try:
        apply = core.backend_function("blend_assets.character", ("apply_body_rates",),
                                      feature="Applying body rates", owner="the character builder")
    except core.BackendMissingError:
        return
    objects = find_character(scene)
    rig = next((obj for obj in objects if obj.type == 'ARMATURE'), None)
    mesh = next((obj for obj in objects if obj.type == 'MESH'), None)
    core.call_with_supported(apply, scene=scene, rates=body, body_rates=body, rig=rig, armature=rig,
                             mesh=mesh, body=mesh, objects=objects)


def _apply_motion_rates(scene, motion: dict[str, float], settings) -> int:
    """Motion rates onto the walk (``blend_assets.motion``); 0 until that module exists."""
    try:
        apply = core.backend_function("blend_assets.motion", ("apply_motion_rates",),
                                      feature="Applying motion rates", owner="the walk actions")
    except core.BackendMissingError:
        return 0
    result = core.call_with_supported(apply, scene=scene, rates=motion, motion_rates=motion,
                                      objects=find_character(scene), asymmetry=settings.asymmetry)
    return int(result) if isinstance(result, int) else 0


def _features(settings):
    if not settings.features_json:
        return None
    gait_core = core.gait_core()
    return gait_core.GaitFeatures.from_dict(json.loads(settings.features_json), source="scene features")


def build(context, settings) -> list:
    """Build (append) the character for the current rates; returns its new objects.

    Existing objects are never renamed or replaced: the builder must create new ones (Blender
    suffixes ``.001`` on a name clash), and this is checked afterwards.
    """
    import bpy

    builder = core.backend_function("blend_assets.character", ("build_character", "build"),
                                    feature="Building the character", owner="the character builder")
    body, motion = rates_from_settings(settings)
    blend = json.loads(settings.blend_json) if settings.blend_json else {}
    before = {obj.as_pointer(): obj.name for obj in bpy.data.objects}
    result = core.call_with_supported(
        builder, context=context, scene=context.scene, features=_features(settings), body_rates=body,
        motion_rates=motion, cycles=int(settings.cycles), asymmetry=blend.get("asymmetry") if settings.asymmetry
        else None, use_asymmetry=bool(settings.asymmetry), blend_path=_asset_blend_path())
    renamed = [f"{old!r} -> {obj.name!r}" for obj in bpy.data.objects
               if (old := before.get(obj.as_pointer())) is not None and old != obj.name]
    if renamed:
        raise RuntimeError(f"the character builder renamed existing objects: {', '.join(renamed)}")
    created = [obj for obj in bpy.data.objects if obj.as_pointer() not in before]
    if isinstance(result, (list, tuple)) and result:
        created = [obj for obj in result if isinstance(obj, bpy.types.Object)] or created
    apply_rates(context.scene, full=True)
    return created


def _asset_blend_path():
    """The standard character's .blend inside blend_assets, if this build has one."""
    try:
        folder = core.blend_assets_file("")
    except core.BackendMissingError:
        return None
    blends = sorted(folder.glob("*.blend"))
    return blends[0] if blends else None
