"""The panel's settings (``scene.gait_character``) as a ``CharacterSpec``, and back.

The build takes a ``blend_assets.spec.CharacterSpec``; the panel is one way to make one
(:func:`spec_from_settings`: its sliders, the measured features and the solve's asymmetry
controls, its switches, placed at the 3D cursor) and shows what a script built
(:func:`settings_from_spec`).  ``addon.properties`` re-exports these.
"""
from __future__ import annotations

import json

from . import character, core

__all__ = ["spec_from_settings", "settings_from_spec", "show_built", "build_from_settings", "adopt_saved_character"]


def spec_from_settings(settings, context=None, *, name: str | None = None):
    """The ``CharacterSpec`` the panel describes: its rates, the measured features and the
    solve's asymmetry controls, the character options, placed at the 3D cursor."""
    spec_module = core.blend_assets_module("spec")
    features = None
    if settings.features_json:
        features = core.gait_core().GaitFeatures.from_dict(json.loads(settings.features_json),
                                                           source=settings.features_path or "scene features")
    asymmetry = None
    if settings.blend_json:
        asymmetry = json.loads(settings.blend_json).get("asymmetry") or None
    body, motion = character.rates_from_settings(settings)
    scene = getattr(context, "scene", None) or settings.id_data
    errors = core.gait_core().errors
    try:
        return spec_module.CharacterSpec(
            name=name or character.character_name(settings), body_rates=body, motion_rates=motion,
            features=features, asymmetry=asymmetry, use_asymmetry=settings.asymmetry, cycles=int(settings.cycles),
            match_stride=settings.match_stride, location_m=tuple(scene.cursor.location),
            features_path=settings.features_path, sheet_path=settings.sheet_path,
            fit_frame_range=settings.fit_frame_range)
    except errors.GaitInputError as error:
        # The request's wording names its own fields; the report names the panels to change them in.
        raise type(error)(error.problem, source="Blend Rates / Character", hint=error.hint) from None


def settings_from_spec(settings, spec) -> None:
    """Show ``spec`` in the panel: rates, features, asymmetry, options and file links."""
    character.set_rates(settings, body=dict(spec.body_rates), motion=dict(spec.motion_rates))
    settings.features_json = spec.features.to_json() if spec.features is not None else ""
    settings.features_path = spec.features_path
    settings.sheet_path = spec.sheet_path
    previous = json.loads(settings.blend_json) if settings.blend_json else {}
    if spec.asymmetry is not None:
        previous["asymmetry"] = dict(spec.asymmetry)
        settings.blend_json = json.dumps(previous, allow_nan=False)
    elif previous.pop("asymmetry", None) is not None:
        settings.blend_json = json.dumps(previous, allow_nan=False) if previous else ""
    with character.rates_suspended():
        settings.asymmetry = spec.use_asymmetry
    settings.cycles = spec.cycles
    settings.match_stride = spec.match_stride
    settings.fit_frame_range = spec.fit_frame_range


def show_built(settings, built) -> None:
    """After a build: the panel's sliders and buttons act on the new character."""
    settings.character_rig = built.rig




def build_from_settings(context, settings, *, name: str | None = None, asset_path=None):
    """The panel's *Build Character*: the spec the panel describes (placed at the 3D cursor),
    built, and made the character the panel's sliders drive."""
    spec = spec_from_settings(settings, context, name=name)
    built = character.build(context, spec, asset_path=asset_path)
    show_built(settings, built)
    return built


def adopt_saved_character(scene) -> bool:
    """Show a character saved by a headless run (``make``, a script) in the panel of ``scene``.

    A file opened with no character in the panel but a built one in the scene gets it: the
    sliders at its rates, its walk options, its features file (loaded, when it is readable)
    and sheet.  Returns whether one was adopted; the panel's own character is never replaced.
    """
    settings = getattr(scene, "gait_character", None)
    if settings is None or settings.character_rig is not None:
        return False
    rigs = [obj for obj in scene.objects if obj.type == 'ARMATURE' and character.tag_of(obj).get("role") == "armature"]
    if not rigs:
        return False
    rig = max(rigs, key=lambda obj: float(character.tag_of(obj).get("built", 0.0)))   # the newest
    tag = character.tag_of(rig)
    features = None
    path = tag.get("features") or ""
    if path:
        try:
            features = core.gait_core().GaitFeatures.load(path)
        except core.gait_core().errors.GaitInputError:
            features = None     # moved or unreadable: the link stays, the panel shows no numbers
    spec = core.blend_assets_module("spec").CharacterSpec(
        name=tag.get("name", rig.name), body_rates=tag.get("body_rates") or {}, motion_rates=tag.get("motion_rates"),
        features=features, asymmetry=tag.get("asymmetry") or None, use_asymmetry=bool(tag.get("asymmetry")),
        cycles=int(tag.get("cycles", 4)), match_stride=bool(tag.get("match_stride", True)),
        features_path=path, sheet_path=tag.get("sheet") or "")
    settings_from_spec(settings, spec)
    settings.character_rig = rig
    return True
