"""A studio's motion library in the add-on: load it, solve over it, build with its motions.

The library file (``gait-motion-library/1``, ``python -m blend_assets.factory.motion_library
build``) is kept on the scene as its path (``scene["gait_motion_library"]``) and whether to
solve over it alone (``scene["gait_motion_library_alone"]``); loading registers its motions
with the walk mixer (``blend_assets.motion_library``) so a character can walk them.
"""
from __future__ import annotations

import json
from pathlib import Path

from . import core

__all__ = ["PATH_KEY", "ALONE_KEY", "load_library", "library_path", "table_for", "motion_rates_of",
           "models_summary"]

PATH_KEY = "gait_motion_library"
ALONE_KEY = "gait_motion_library_alone"


def load_library(scene, path, *, alone: bool = False) -> list[str]:
    """Check and register the library at ``path``, keep it on ``scene``; its motion names."""
    module = core.blend_assets_module("motion_library")
    library = module.load_motion_library(Path(path))
    names = module.register_motion_library(library)
    scene[PATH_KEY] = str(path)
    scene[ALONE_KEY] = bool(alone)
    return names


def library_path(scene) -> str:
    """The scene's motion library file ('' when none)."""
    return str(scene.get(PATH_KEY, "") or "") if scene is not None else ""


def table_for(scene, table: dict) -> dict:
    """``table`` merged with the scene's motion library (as loaded: alone or beside the seven)."""
    path = library_path(scene)
    if not path:
        return table
    import bpy

    path = bpy.path.abspath(path)
    # Registered again on each use: a reopened file's library walks without a new Load.
    core.blend_assets_module("motion_library").register_motion_library(path)
    return core.gait_core_module("blend").merge_motion_library(table, path, alone=bool(scene.get(ALONE_KEY, False)))


def motion_rates_of(blend_json: str) -> dict:
    """The library motions' rates of a solve (``{}``: none, or solved over the seven only); a
    solve over the library alone also sets the built-in models it did not blend to 0."""
    try:
        result = json.loads(blend_json) if blend_json else {}
    except ValueError:
        return {}
    library = result.get("motion_library") or {}
    if not library:
        return {}
    rates = (result.get("motion") or {}).get("rates") or {}
    out = {name: 0.0 for name in core.gait_core_module("defaults").MOTION_MODELS if name not in rates}
    out.update({name: float(rates.get(name, 0.0)) for name in library.get("models", [])})
    return out


def models_summary(blend_json: str) -> str:
    """'Motion models: <library> (alone): a, b, c' of a solve, or '' (the built-in seven)."""
    try:
        result = json.loads(blend_json) if blend_json else {}
    except ValueError:
        return ""
    library = result.get("motion_library")
    if not library:
        return ""
    used = [n for n, r in ((result.get("motion") or {}).get("rates") or {}).items() if r > 0.005]
    where = "alone" if library.get("alone") else "beside the built-in seven"
    return f"Motion library {library.get('name')} ({where}); used: {', '.join(used) or '—'}"
