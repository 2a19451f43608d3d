"""The character in the scene: building it from a ``CharacterSpec``, finding it, and applying
blend rates to it.

Build (:func:`build`, from a ``blend_assets.spec.CharacterSpec``; no panel needed)
--------------------------------------------------------------------------------
1. Append the standard character from ``blend_assets/gait_character.blend``
   (:func:`assets.append_character`) into a new collection named after the person
   (unique: ``Alice``, ``Alice.001`` ...), never touching existing data, and place it at
   ``spec.location_m`` (the panel passes the 3D cursor; scripts default to the origin).
2. Body: shape-key values = body blend rates, rest bones moved to the blended body's joints
   (``blend_assets.character.apply_body_rates``).
3. Motion: one action ``<name>.walk`` mixed from the 7 standard motions by the motion rates,
   time-scaled to the measured gait period, looped for ``cycles`` cycles, with root motion
   (:mod:`.walk`; the speed/step-length decision is documented there).
4. Tag: ``obj["gait_character"]`` on the rig and the body (role, name, rates, period, speeds,
   the features file and sheet it came from).  The scene's frame range is left alone unless
   ``spec.fit_frame_range``.

All of it runs in :func:`assets.data_transaction`: if any step fails, every data-block it
created is removed and the scene's frame range, selection and active object are restored.

Sliders (:func:`on_rates_changed`)
----------------------------------
The sliders act on the current character (:func:`current_rig`: the active object's, else the
panel's, else the newest).  Body sliders set its shape-key values at once (cheap).  The rest
bones (edit-mode work) and the walk re-mix (0.3-1 s: the root motion is solved again for the
new body and rates) follow *debounced*: in the UI a timer applies them :data:`DEBOUNCE_S`
after the last slider change; without a UI (background, bpy module) at once, so scripts see a
consistent character after each assignment.  A new solve is applied to the current character
too (:func:`store_solution`), so the sliders and the character never disagree.
"""
from __future__ import annotations

import contextlib
import json
import math
import time

from . import core

__all__ = ["rates_from_settings", "rates_suspended", "on_rates_changed", "apply_rates", "body_meshes",
           "find_character", "character_objects", "current_rig", "build", "CHARACTER_TAG", "set_rates",
           "effective_body_rates", "tag_of", "character_name", "BuildResult", "DEBOUNCE_S",
           "on_asymmetry_changed", "cancel_pending", "store_solution", "fit_frame_range", "body_rate_property", "motion_rate_property"]

# Custom property the builder puts on the objects it creates (a dict; "role" = "armature"/"body").
CHARACTER_TAG = "gait_character"
TAG_VERSION = 1
DEBOUNCE_S = 0.25

_suspended = 0
_pending: set[tuple[str, str]] = set()    # (scene, rig) names with a debounced full apply queued


@contextlib.contextmanager
def rates_suspended():
    """Skip the per-slider update while many rates are set at once (apply once afterwards)."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def body_rate_property(model: str) -> str:
    """The settings' slider of a body model's rate (``body_tall_large``)."""
    return f"body_{model}"


def motion_rate_property(model: str) -> str:
    """The settings' slider of a motion model's rate (``motion_average``)."""
    return f"motion_{model}"


def rates_from_settings(settings) -> tuple[dict[str, float], dict[str, float]]:
    """``(body_rates, motion_rates)`` as plain dicts, model order kept."""
    defaults = core.gait_core_module("defaults")
    BODY_MODELS, MOTION_MODELS = defaults.BODY_MODELS, defaults.MOTION_MODELS   # noqa: N806

    body = {m: float(getattr(settings, body_rate_property(m))) for m in BODY_MODELS}
    motion = {m: float(getattr(settings, motion_rate_property(m))) for m in MOTION_MODELS}
    from . import library   # a solve over a motion library: its walks' rates (no sliders)
    motion.update(library.motion_rates_of(settings.blend_json))
    return body, motion


def set_rates(settings, *, body: dict | None = None, motion: dict | None = None) -> None:
    """Write rates into the settings without triggering one update per slider."""
    with rates_suspended():
        for model, value in (body or {}).items():
            setattr(settings, body_rate_property(model), min(max(float(value), 0.0), 1.0))
        for model, value in (motion or {}).items():
            if hasattr(settings, motion_rate_property(model)):   # a library motion has no slider
                setattr(settings, motion_rate_property(model), min(max(float(value), 0.0), 1.0))


def effective_body_rates(values: dict[str, float]) -> dict[str, float]:
    """Blend rates (sum 1) of the body that shape-key ``values`` actually show.

    Relative shape keys give ``basis + Σ v_i (key_i − basis)``; the Basis body is the equal
    blend of the four models (``blend_assets.character_data``), so the mesh is the blend with
    rates ``v_i + (1 − Σ v) / 4`` — equal to ``values`` when they sum to 1.  Used to move the
    bones to the body the sliders show even while their sum is off (the panel warns).  Rates
    pushed below 0 by a large sum are clipped and renormalized.
    """
    count = len(values)
    spare = (1.0 - sum(values.values())) / count
    rates = {m: max(0.0, v + spare) for m, v in values.items()}
    total = sum(rates.values())
    if total <= 0:
        return {m: 1.0 / count for m in values}
    return {m: v / total for m, v in rates.items()}


# ------------------------------------------------------------------------------ finding
def tag_of(obj) -> dict:
    """The builder's tag of ``obj`` as a plain dict ({} when untagged)."""
    tag = obj.get(CHARACTER_TAG) if obj is not None else None
    if tag is None:
        return {}
    try:
        return tag.to_dict()
    except AttributeError:
        return {"role": str(tag)}


def _alive(obj) -> bool:
    try:
        return obj is not None and obj.name is not None
    except ReferenceError:
        return False


def character_objects(rig) -> list:
    """The rig and the body meshes parented to it."""
    return [rig, *[child for child in rig.children if child.type == 'MESH']]


def current_rig(scene, context=None):
    """The character the sliders, Preview Render and Export act on.

    The active object's character if it is one, else ``settings.character_rig`` (the one the
    panel shows); without the add-on registered (a headless run has no panel settings) the
    newest character built in the scene; else None.
    """
    view_layer = getattr(context, "view_layer", None) if context is not None else None
    active = view_layer.objects.active if view_layer is not None else None
    if active is not None and tag_of(active):
        rig = active if active.type == 'ARMATURE' else active.parent
        if rig is not None and tag_of(rig) and scene.objects.get(rig.name) is not None:
            return rig
    settings = getattr(scene, "gait_character", None)
    if settings is not None:
        rig = settings.character_rig
        return rig if _alive(rig) and scene.objects.get(rig.name) is not None else None
    rigs = [obj for obj in scene.objects if obj.type == 'ARMATURE' and tag_of(obj).get("role") == "armature"]
    return max(rigs, key=lambda obj: float(tag_of(obj).get("built", 0.0)), default=None)


def body_meshes(scene, rig=None) -> list:
    """Mesh objects with all four body-model shape keys: the rig's, or (no rig) the scene's untagged ones."""
    BODY_MODELS = core.gait_core_module("defaults").BODY_MODELS   # noqa: N806

    candidates = character_objects(rig)[1:] if rig is not None else \
        [obj for obj in scene.objects if not tag_of(obj)]
    found = []
    for obj in candidates:
        keys = getattr(getattr(obj.data, "shape_keys", None), "key_blocks", None) if obj.type == 'MESH' else None
        if keys is not None and all(name in keys for name in BODY_MODELS):
            found.append(obj)
    return found


def find_character(scene, context=None) -> list:
    """The objects of the current character (:func:`current_rig`); without one, every tagged
    object in the scene, else the body meshes and the armatures they are parented to."""
    rig = current_rig(scene, context)
    if rig is not None:
        return character_objects(rig)
    tagged = [obj for obj in scene.objects if tag_of(obj)]
    if tagged:
        return tagged
    meshes = body_meshes(scene)
    rigs = {obj.parent for obj in meshes if obj.parent is not None and obj.parent.type == 'ARMATURE'}
    return [*rigs, *meshes]


# ------------------------------------------------------------------------------ sliders
def on_rates_changed(scene, context=None) -> None:
    """Update callback of the rate sliders: apply, and never raise into Blender's UI."""
    if _suspended or scene is None:
        return
    try:
        rig = current_rig(scene, context)
        apply_rates(scene, full=False, rig=rig)
        _schedule_full_apply(scene, rig)
    except Exception as error:  # a slider drag must never fail; say why on the console
        print(f"Gait Character: could not apply the blend rates: {core.error_message(error)}")


def on_asymmetry_changed(scene, context=None) -> None:
    """Update callback of the Asymmetry switch: re-mix the current character's walk."""
    if _suspended or scene is None:
        return
    try:
        _schedule_full_apply(scene, current_rig(scene, context))
    except Exception as error:
        print(f"Gait Character: could not re-mix the walk: {core.error_message(error)}")


def _deferred() -> bool:
    """Whether the expensive part waits for a timer: only when Blender runs an event loop (UI)."""
    import bpy

    return not bpy.app.background


def _schedule_full_apply(scene, rig) -> None:
    import bpy

    if rig is None:
        return
    if not _deferred():
        apply_rates(scene, full=True, rig=rig)
        return
    _pending.add((scene.name, rig.name))
    # Restart the wait on every change: the re-mix runs once the user stops dragging.
    if bpy.app.timers.is_registered(_run_pending):
        bpy.app.timers.unregister(_run_pending)
    bpy.app.timers.register(_run_pending, first_interval=DEBOUNCE_S)


def _run_pending():
    import bpy

    queued = sorted(_pending)
    _pending.clear()
    for scene_name, rig_name in queued:
        scene = bpy.data.scenes.get(scene_name)
        rig = bpy.data.objects.get(rig_name)
        if scene is None or rig is None or not hasattr(scene, "gait_character"):
            continue  # gone meanwhile (deleted, file reloaded)
        try:
            apply_rates(scene, full=True, rig=rig)
        except Exception as error:
            print(f"Gait Character: could not apply the blend rates: {core.error_message(error)}")
    return None  # one-shot timer


def cancel_pending() -> None:
    """Drop a queued debounced apply (add-on unregister, file load)."""
    import bpy

    _pending.clear()
    if bpy.app.timers.is_registered(_run_pending):
        bpy.app.timers.unregister(_run_pending)


_CURRENT = object()


def apply_rates(scene, *, full: bool = False, context=None, rig=_CURRENT) -> int:
    """Apply the scene's rates to a character; returns how many objects changed.

    Parameters
    ----------
    scene : bpy.types.Scene
    full : bool, optional
        Also move the rest bones to the blended body (edit mode) and re-mix the walk from the
        motion rates (what the operators and the debounced slider update do); otherwise only
        the shape-key values change.
    context : bpy.types.Context, optional
        For finding the current character (:func:`current_rig`).
    rig : bpy.types.Object or None, optional
        The character to change; default :func:`current_rig`.  None: only meshes with the
        four shape keys that no character owns.
    """
    settings = scene.gait_character
    body, motion = rates_from_settings(settings)
    if rig is _CURRENT:
        rig = current_rig(scene, context)
    meshes = body_meshes(scene, rig)
    changed = 0
    for obj in meshes:
        blocks = obj.data.shape_keys.key_blocks
        for model, value in body.items():
            if abs(blocks[model].value - value) > 1e-9:
                blocks[model].value = value
        changed += 1
    if not full or rig is None:
        return changed
    tag = tag_of(rig)
    effective = effective_body_rates(body)
    body_changed = bool(meshes) and tag.get("body_rates") != effective
    if body_changed:
        _apply_body_rates(rig, meshes[0], body, effective)
    asymmetry = _asymmetry(settings)
    # New rest bones change the stride the feet give, so the walk is re-mixed with them too.
    if sum(motion.values()) > 0 and (body_changed or tag.get("motion_rates") != _normalized(motion)
                                     or (tag.get("asymmetry") or {}) != (asymmetry or {})):
        _remix(scene, rig, motion, asymmetry=asymmetry)
        changed += 1
    return changed


def _normalized(rates: dict[str, float]) -> dict[str, float]:
    total = sum(rates.values())
    return {m: v / total for m, v in rates.items()} if total > 0 else dict(rates)


def _apply_body_rates(rig, mesh, shown: dict[str, float], effective: dict[str, float]) -> None:
    core.blend_assets_module("character").apply_body_rates(rig, mesh, effective)
    # apply_body_rates sets the shape keys to the (normalized) rates; keep what the sliders show.
    blocks = mesh.data.shape_keys.key_blocks
    for model, value in shown.items():
        blocks[model].value = value
    _update_tag(rig, mesh, body_rates=effective)


def _asymmetry(settings) -> dict | None:
    """The solved asymmetry controls (gait_core form) when the switch is on, else None."""
    if not settings.asymmetry or not settings.blend_json:
        return None
    controls = json.loads(settings.blend_json).get("asymmetry")
    return controls if controls and controls.get("enabled", True) else None


def _remix(scene, rig, motion: dict[str, float], *, asymmetry) -> None:
    from . import walk

    import bpy

    tag = tag_of(rig)
    # The character's own walk (never whatever else the user may have put on the rig).
    name = tag.get("walk", {}).get("action") or f"{tag.get('name', rig.name)}.walk"
    action = bpy.data.actions.get(name)
    info = walk.mix_walk(scene, rig, motion, name=name, cycles=int(tag.get("cycles", 4)),
                         period_s=float(tag.get("period_s", walk.STANDARD_PERIOD_S)),
                         asymmetry=asymmetry, measured=tag.get("measured", {}),
                         match_stride=bool(tag.get("match_stride", True)), replace=action)
    _update_tag(rig, *character_objects(rig)[1:], motion_rates=_normalized(motion), asymmetry=asymmetry or {},
                walk=info)


def _update_tag(*objects, **values) -> None:
    for obj in objects:
        tag = tag_of(obj)
        tag.update(values)
        obj[CHARACTER_TAG] = json.loads(json.dumps(tag))   # plain types only


def store_solution(scene, result: dict, *, context=None) -> None:
    """Show a solve's rates on the sliders, keep the full result, and apply it to the
    current character: the sliders keep driving the character the panel shows (undo
    takes the change back)."""
    settings = scene.gait_character
    set_rates(settings, body=result["body"]["rates"], motion=result["motion"]["rates"])
    settings.blend_json = json.dumps(result, allow_nan=False)
    apply_rates(scene, full=True, context=context)


# ------------------------------------------------------------------------------ build
def character_name(settings) -> str:
    """The name of the next character: the Name field, else the features file's (or output's) stem."""
    from . import paths

    text = (settings.character_name or "").strip()
    if text:
        return text
    if settings.output_name.strip():
        return paths.safe_stem(settings.output_name, default="Character")
    if settings.features_path or settings.side_video or settings.front_video:
        return paths.safe_stem(bpy_path_stem_from(settings), default="Character")
    return "Character"


_GENERIC_STEMS = ("features", "side", "front", "walk")


def bpy_path_stem_from(settings) -> str:
    """The first specific stem of the features file and the videos; when all are generic
    (``features.json``, ``side.mp4``, ``front.mp4`` as ``make`` and the studio write them),
    the name of the side video's (or features file's) folder."""
    from pathlib import Path

    import bpy

    candidates = [Path(bpy.path.abspath(c)) for c in (settings.features_path, settings.side_video,
                                                       settings.front_video) if c]
    for path in candidates:
        name = path.name
        stem = name[: -len(".features.json")] if name.endswith(".features.json") else Path(name).stem
        if stem.lower() not in _GENERIC_STEMS:
            return stem
    videos = [Path(bpy.path.abspath(c)) for c in (settings.side_video, settings.front_video) if c]
    for path in [*videos, *candidates]:
        if path.parent.name:
            return path.parent.name
    return "Character"


class BuildResult(list):
    """The new objects (a list: rig first, then the body), with ``collection``, ``rig``,
    ``body``, ``action``, ``walk`` (the walk's figures, :func:`walk.mix_walk`), ``spec``
    (the request it was built from) and ``seconds``."""

    collection = rig = body = action = spec = None
    walk: dict = {}
    seconds: float = 0.0


_serial = [0]


def _next_serial() -> float:
    # Orders characters by when they were built (the newest is the one the steps act on
    # when no panel says which); unique within a session even for builds in the same tick.
    _serial[0] += 1
    return time.time() + _serial[0] * 1e-6


def build(context, spec, *, asset_path=None) -> BuildResult:
    """Build a new character for ``spec`` in ``context.scene``; returns its objects.

    Needs no registered add-on (no ``scene.gait_character``): everything comes from ``spec``.

    Parameters
    ----------
    context : bpy.types.Context
        Its scene gets the new collection; must be in object mode.
    spec : blend_assets.spec.CharacterSpec
        Rates, features, asymmetry, cycles, stride option, name and placement.
    asset_path : path, optional
        The character .blend (default: the one in ``blend_assets``).

    Raises
    ------
    assets.AssetError
        The bundled character is missing, corrupt or from another version.
    gait_core.errors.GaitInputError
        A spec that cannot be built.
    """
    from . import assets, walk

    started = time.perf_counter()
    scene = context.scene
    body, motion = dict(spec.body_rates), dict(spec.motion_rates)
    features = spec.features
    period_s, period_source = walk.period_from_features(features)
    measured = walk.measured_walk(features)
    asymmetry = spec.walk_asymmetry
    character = core.blend_assets_module("character")
    with assets.data_transaction(context):
        appended = assets.append_character(scene, name=spec.name, path=asset_path)
        rig, mesh = appended.rig, appended.body
        # The body is parented to the rig: placing the rig places the character, and the
        # root motion walks it on from there.
        rig.location = spec.location_m
        effective = effective_body_rates(body)
        character.apply_body_rates(rig, mesh, effective)
        for model, value in body.items():
            mesh.data.shape_keys.key_blocks[model].value = value
        info = walk.mix_walk(scene, rig, motion, name=f"{appended.collection.name}.walk",
                             cycles=spec.cycles, period_s=period_s, asymmetry=asymmetry,
                             measured=measured, match_stride=spec.match_stride)
        info["period_source"] = period_source
        tag = {"version": TAG_VERSION, "name": appended.collection.name, "collection": appended.collection.name,
               "features": spec.features_path, "sheet": spec.sheet_path, "body_rates": effective,
               "motion_rates": _normalized(motion), "asymmetry": asymmetry or {}, "cycles": spec.cycles,
               "period_s": period_s, "match_stride": spec.match_stride, "measured": measured, "walk": info,
               "location_m": list(spec.location_m), "built": _next_serial()}
        rig[CHARACTER_TAG] = json.loads(json.dumps({**tag, "role": "armature"}))
        mesh[CHARACTER_TAG] = json.loads(json.dumps({**tag, "role": "body"}))
        if spec.fit_frame_range:
            fit_frame_range(scene, info)
        _select_only(context, rig)
    result = BuildResult([rig, mesh])
    result.collection, result.rig, result.body = appended.collection, rig, mesh
    result.action, result.walk, result.spec = rig.animation_data.action, info, spec
    result.seconds = time.perf_counter() - started
    return result


def fit_frame_range(scene, info: dict) -> None:
    """The scene's frame range set to the walk's frames (only when asked: ``spec.fit_frame_range``)."""
    scene.frame_start = int(info["frame_start"])
    scene.frame_end = int(math.floor(info["frame_end"]))


def _select_only(context, obj) -> None:
    view_layer = context.view_layer
    for other in view_layer.objects:
        if other.select_get(view_layer=view_layer):
            other.select_set(False, view_layer=view_layer)
    obj.select_set(True, view_layer=view_layer)
    view_layer.objects.active = obj
