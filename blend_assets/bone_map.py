"""Bone maps: which bone of someone else's rig plays each bone of the standard character.

A bone map is data (``blend_assets/bone_maps/*.json``, format ``gait-bone-map/1``): our bone
names (``blend_assets/skeleton.py``) -> the target rig's bone name, or a list of alternatives
(the first one the rig has is used), with name prefixes to try (Mixamo's ``mixamorig:`` /
``mixamorig1:`` / none).  :func:`detect` scores every preset by how many of our bones it finds
on a rig (ties broken by the preset's ``signature`` bones) and resolves the best one into a
plain :class:`BoneMap`; :func:`validate` checks a map against a rig before anything is keyed,
so a bad map is one clear error naming the bones.  User maps are the same JSON, saved with
:func:`save_map` (the add-on keeps them in its extension user folder).  Pure Python, no bpy.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from gait_core.errors import GaitInputError

from . import skeleton

__all__ = ["FORMAT", "PRESET_DIR", "REQUIRED_BONES", "BoneMap", "Detection", "presets", "load_map",
           "save_map", "detect", "preset_map", "validate", "BoneMapError"]

FORMAT = "gait-bone-map/1"
PRESET_DIR = Path(__file__).with_name("bone_maps")
# Without these the walk cannot be put on the rig: the pelvis carries the root motion, the
# legs the steps.
REQUIRED_BONES = ("hips", "thigh.L", "shin.L", "foot.L", "thigh.R", "shin.R", "foot.R")


def _error_class():
    return GaitInputError


class BoneMapError(GaitInputError):
    """A bone map that does not fit the rig (the message names the bones and what to do)."""


@dataclass
class BoneMap:
    """A resolved map: ``bones`` is ``{our bone: target bone}`` (only bones that are mapped).

    ``name`` is the preset's (or the user map's) name, ``label`` for the UI, ``prefix`` the
    name prefix the preset was resolved with, ``source`` the JSON file it came from.
    """

    name: str
    bones: dict[str, str]
    label: str = ""
    prefix: str = ""
    source: str = ""
    # A control rig (Rigify's generated rig): the bones in ``bones`` are driven by constraints,
    # so the walk is keyed on these controls instead ({control: the mapped bone it follows}),
    # with ``switches`` ({bone: {custom property: value}}, e.g. IK/FK) keyed too.
    controls: dict[str, str] = field(default_factory=dict)
    switches: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict:
        doc = {"format": FORMAT, "name": self.name, "label": self.label or self.name, "prefixes": [""],
               "bones": dict(self.bones)}
        if self.controls:
            doc["controls"] = dict(self.controls)
        if self.switches:
            doc["switches"] = {k: dict(v) for k, v in self.switches.items()}
        return doc


@dataclass
class Detection:
    """What :func:`detect` found: the map, its score and what stayed unmapped.

    ``matched`` of ``wanted`` of our bones were found; ``unmapped_ours`` are our bones the rig
    has no bone for; ``unmapped_target`` the rig's bones no map entry drives (they follow
    their parents); ``scores`` every preset's ``(matched, signature hits)``.
    """

    bone_map: BoneMap
    matched: int
    wanted: int
    unmapped_ours: list[str] = field(default_factory=list)
    unmapped_target: list[str] = field(default_factory=list)
    scores: dict[str, tuple[int, int]] = field(default_factory=dict)

    def summary(self) -> str:
        m = self.bone_map
        prefix = f" (prefix '{m.prefix}')" if m.prefix else ""
        text = f"bone map '{m.name}'{prefix}: {self.matched} of {self.wanted} bones"
        if self.unmapped_ours:
            text += f"; no bone for {', '.join(self.unmapped_ours)}"
        return text


def _read_json(path: Path) -> dict:
    err = _error_class()
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise err("does not exist", source=str(path), hint="choose a bone map .json file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise err(f"is not a readable JSON bone map ({exc})", source=str(path),
                  hint="save a map from the panel, or copy one of blend_assets/bone_maps/*.json") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("bones"), dict):
        raise err(f"is not a bone map (want a JSON object with \"format\": \"{FORMAT}\" and \"bones\")",
                  source=str(path), hint="copy one of blend_assets/bone_maps/*.json and edit its bones")
    unknown = [k for k in doc["bones"] if k not in skeleton.BONES]
    if unknown:
        raise err(f"maps unknown bone(s) {', '.join(unknown)}; the keys are the standard character's bones "
                  f"({', '.join(skeleton.BONE_NAMES)})", source=str(path), hint="rename the keys")
    for key, value in doc["bones"].items():
        ok = isinstance(value, str) or (isinstance(value, list) and all(isinstance(v, str) for v in value))
        if not ok:
            raise err(f"maps '{key}' to {value!r}; a bone name or a list of names is wanted",
                      source=str(path), hint="e.g. \"thigh.L\": \"LeftUpLeg\"")
    return doc


def presets(folder=None) -> dict[str, dict]:
    """The bone-map presets (``{name: JSON document}``) in ``folder`` (default the bundled ones)."""
    folder = Path(folder) if folder is not None else PRESET_DIR
    out = {}
    for path in sorted(folder.glob("*.json")):
        doc = _read_json(path)
        doc["_source"] = str(path)
        out[str(doc.get("name") or path.stem)] = doc
    return out


def _resolve(doc: dict, names: set[str], prefix: str) -> dict[str, str]:
    lower = {n.lower(): n for n in names}
    out = {}
    for ours, value in doc["bones"].items():
        for candidate in ([value] if isinstance(value, str) else value):
            full = prefix + candidate
            hit = full if full in names else lower.get(full.lower())
            if hit is not None:
                out[ours] = hit
                break
    return out


def _with_rig_parts(bone_map: BoneMap, doc: dict, prefix: str) -> BoneMap:
    bone_map.controls = {prefix + c: prefix + b for c, b in (doc.get("controls") or {}).items()}
    bone_map.switches = {prefix + b: {str(k): float(v) for k, v in props.items()}
                         for b, props in (doc.get("switches") or {}).items()}
    return bone_map


def load_map(path) -> BoneMap:
    """A user's (or a preset's) bone map file as a :class:`BoneMap` (alternatives not resolved:
    the first name of each entry, with the first prefix)."""
    doc = _read_json(Path(path))
    prefix = (doc.get("prefixes") or [""])[0]
    bones = {k: prefix + (v if isinstance(v, str) else v[0]) for k, v in doc["bones"].items()}
    return _with_rig_parts(BoneMap(name=str(doc.get("name") or Path(path).stem), bones=bones,
                                   label=str(doc.get("label", "")), source=str(path)), doc, prefix)


def save_map(bone_map: BoneMap, path, *, overwrite: bool = False) -> Path:
    """Write ``bone_map`` as JSON to ``path`` (atomic; an existing file only with ``overwrite``)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise _error_class()("exists already", source=str(path), hint="choose another name, or allow overwriting")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(bone_map.to_dict(), indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def detect(bone_names, *, extra_folders=()) -> Detection:
    """The preset (bundled, or from ``extra_folders``) that fits a rig with ``bone_names`` best.

    Parameters
    ----------
    bone_names : iterable of str
        The target armature's bone names.
    extra_folders : iterable of path
        Folders of user maps, tried too (a user map wins a tie with a preset).

    Raises
    ------
    BoneMapError
        No map finds the pelvis and both legs; names the bones that were looked for.
    """
    names = set(bone_names)
    candidates = []
    for rank, folder in enumerate([*extra_folders, None]):
        if folder is not None and not Path(folder).is_dir():
            continue
        for name, doc in presets(folder).items():
            for prefix in doc.get("prefixes") or [""]:
                bones = _resolve(doc, names, prefix)
                signature = sum(1 for s in doc.get("signature", ()) if prefix + s in names)
                exact = sum(1 for v in bones.values() if v in names)
                candidates.append(((len(bones), folder is not None, signature, exact, -rank), name, prefix, bones, doc))
    candidates.sort(key=lambda c: c[0], reverse=True)
    scores: dict[str, tuple[int, int]] = {}
    for score, name, _prefix, _bones, _doc in candidates:
        scores.setdefault(name, (score[0], score[2]))
    best = candidates[0] if candidates else None
    if best is None or not all(b in best[3] for b in REQUIRED_BONES):
        found = best[3] if best else {}
        missing = [b for b in REQUIRED_BONES if b not in found]
        raise BoneMapError(f"no bone-map preset fits this rig: the best one ({best[1] if best else 'none'}) "
                           f"finds no bone for {', '.join(missing)}", source="bone map",
                           hint="make a bone map for the rig (the panel's Bone Map box, or a JSON file "
                                "like blend_assets/bone_maps/mixamo.json) and pick it")
    _score, name, prefix, bones, doc = best
    bone_map = _with_rig_parts(BoneMap(name=name, bones=bones, label=str(doc.get("label", name)), prefix=prefix,
                                       source=doc.get("_source", "")), doc, prefix)
    used = set(bones.values()) | set(bone_map.controls)
    return Detection(bone_map=bone_map, matched=len(bones), wanted=len(doc["bones"]),
                     unmapped_ours=[b for b in doc["bones"] if b not in bones],
                     unmapped_target=sorted(n for n in names if n not in used), scores=scores)


def preset_map(name: str, bone_names, *, extra_folders=()) -> BoneMap:
    """The preset (or user map) called ``name``, resolved for a rig with ``bone_names`` (with
    the prefix that finds most bones)."""
    names = set(bone_names)
    docs = {}
    for folder in [*extra_folders, None]:
        if folder is None or Path(folder).is_dir():
            for key, doc in presets(folder).items():
                docs.setdefault(key, doc)
    if name not in docs:
        raise BoneMapError(f"is not a known bone map (presets: {', '.join(sorted(docs))})", source=name,
                           hint="pick one of those, or give a bone map .json file")
    doc = docs[name]
    prefix, bones = max(((p, _resolve(doc, names, p)) for p in doc.get("prefixes") or [""]),
                        key=lambda pb: len(pb[1]))
    return _with_rig_parts(BoneMap(name=name, bones=bones, label=str(doc.get("label", name)), prefix=prefix,
                                   source=doc.get("_source", "")), doc, prefix)


def validate(bone_map: BoneMap, bone_names, *, rig_name: str = "the rig") -> None:
    """Check ``bone_map`` against a rig's ``bone_names``; one :class:`BoneMapError` naming the bones.

    Checks: every target bone exists; the pelvis and both legs (:data:`REQUIRED_BONES`) are
    mapped; no target bone is driven by two of our bones.
    """
    names = set(bone_names)
    source = f"bone map '{bone_map.name}' on {rig_name}"
    absent = [f"{ours} -> {target}" for ours, target in bone_map.bones.items() if target not in names]
    if absent:
        raise BoneMapError(f"names bone(s) the rig does not have: {', '.join(absent)}", source=source,
                           hint="fix the names in the map (or clear those entries)")
    bad_controls = [f"{c} (follows {b})" for c, b in bone_map.controls.items()
                    if c not in names or b not in bone_map.bones.values()]
    bad_controls += [f"{b} (switch)" for b in bone_map.switches if b not in names]
    if bad_controls:
        raise BoneMapError(f"names control(s) the rig does not have or that follow no mapped bone: "
                           f"{', '.join(bad_controls)}", source=source,
                           hint="generate the rig again, or fix the map's 'controls' and 'switches'")
    unknown = [k for k in bone_map.bones if k not in skeleton.BONES]
    if unknown:
        raise BoneMapError(f"maps unknown bone(s) {', '.join(unknown)}", source=source,
                           hint=f"the keys are the standard character's bones: {', '.join(skeleton.BONE_NAMES)}")
    missing = [b for b in REQUIRED_BONES if not bone_map.bones.get(b)]
    if missing:
        raise BoneMapError(f"maps no bone for {', '.join(missing)} (the pelvis and both legs are needed)",
                           source=source, hint="map those bones to the rig's pelvis, thighs, shins and feet")
    by_target: dict[str, list[str]] = {}
    for ours, target in bone_map.bones.items():
        by_target.setdefault(target, []).append(ours)
    doubled = {t: o for t, o in by_target.items() if len(o) > 1}
    if doubled:
        text = "; ".join(f"{' and '.join(o)} both -> {t}" for t, o in doubled.items())
        raise BoneMapError(f"maps two bones onto one: {text}", source=source,
                           hint="each of the rig's bones can play one of ours; clear or change one of each pair")
