"""A motion library beside (or instead of) the built-in motion models (:func:`merge_motion_library`).

A studio's own motion capture, retargeted onto the standard character and measured in the
virtual studio (``python -m blend_assets.factory.motion_library build``), is saved as one
``gait-motion-library/1`` file: per model its keyed cycle and its measured features.  The
solve needs only the features; merged into the standard-models table they become motion
models like the built-in seven.
"""
from __future__ import annotations

import copy
import json
import os
from collections.abc import Mapping
from pathlib import Path

from ..defaults import MODEL_REST_HEIGHT_M, MOTION_MODELS
from ..errors import FeaturesFileError
from ._tables import MOTION_FEATURES, _complete, motion_feature_values, motion_model_names

MOTION_LIBRARY_SCHEMA = "gait-motion-library/1"
_HINT = "Build it with: python -m blend_assets.factory.motion_library build WALK.bvh ... --out LIB.json"


def read_motion_library(library) -> tuple[dict, str]:
    """A motion library's JSON, checked far enough for a solve: ``(data, source)``.

    Parameters
    ----------
    library : str, os.PathLike or mapping
        A ``gait-motion-library/1`` file or its parsed contents.

    Returns
    -------
    data : dict
        ``{"schema", "name", "models": {name: {"features": {...}, ...}}, ...}``.
    source : str
        The file (or ``"motion library"``), for messages.

    Raises
    ------
    FeaturesFileError
        Missing or unreadable, not JSON, another schema, no models, a model named like a
        built-in one, or a model without the motion features; the message names the file.
    """
    if isinstance(library, (str, os.PathLike)):
        path = Path(library)
        source = str(path)
        if not path.is_file():
            raise FeaturesFileError("does not exist." if not path.exists() else "is not a file.", source=source,
                                    hint=_HINT)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise FeaturesFileError(f"cannot be read as JSON ({type(error).__name__}: {error}).", source=source,
                                    hint=_HINT) from None
    elif isinstance(library, Mapping):
        data, source = dict(library), str(library.get("source") or "motion library")
    else:
        raise TypeError(f"library must be a path or a mapping, got {type(library).__name__}")
    schema = data.get("schema") if isinstance(data, Mapping) else None
    if schema != MOTION_LIBRARY_SCHEMA:
        raise FeaturesFileError(f"has schema {schema!r}, not {MOTION_LIBRARY_SCHEMA!r} (not a motion library).",
                                source=source, hint=_HINT)
    models = data.get("models")
    if not isinstance(models, Mapping) or not models:
        raise FeaturesFileError("has no 'models' object of motions.", source=source, hint=_HINT)
    for name, model in models.items():
        if not isinstance(name, str) or not name or name in MOTION_MODELS:
            raise FeaturesFileError(f"has a motion named {name!r}; library motions need names of their own, "
                                    f"not the built-in {', '.join(MOTION_MODELS)}.", source=source, hint=_HINT)
        features = model.get("features") if isinstance(model, Mapping) else None
        if not isinstance(features, Mapping):
            raise FeaturesFileError(f"motion {name!r} has no measured 'features'.", source=source, hint=_HINT)
        _complete(motion_feature_values(features, default_height_m=MODEL_REST_HEIGHT_M, source=source),
                  kind="library motion", name=name, source=source)
    return data, source


def merge_motion_library(table: Mapping, library, *, alone: bool = False, exclude=()) -> dict:
    """The standard-models table with a motion library's models to blend.

    Parameters
    ----------
    table : mapping
        The standard-models table (:func:`load_standard_models`).
    library : str, os.PathLike or mapping
        A ``gait-motion-library/1`` file or its contents (:func:`read_motion_library`).
    alone : bool, optional
        Blend the library's models only; else beside the built-in seven.  The built-in rows
        stay in ``"motion"`` either way (the arm-swing responses of the asymmetry controls
        are the character's, whichever walks are blended).
    exclude : sequence of str, optional
        Library models left out (a leave-one-out benchmark's held-out walk).

    Returns
    -------
    dict
        A copy of ``table`` whose ``"motion"`` also holds the library's features, with
        ``"motion_models"`` (the names the solve blends, in order) and ``"motion_library"``
        (``{"name", "source", "models", "alone"}``: what :class:`BlendRates` reports).

    Raises
    ------
    FeaturesFileError
        A bad library (see :func:`read_motion_library`), or nothing left to blend.
    """
    data, source = read_motion_library(library)
    names = [name for name in data["models"] if name not in set(exclude)]
    if not names:
        raise FeaturesFileError("has no motion left to blend once the excluded ones are out.", source=source)
    merged = copy.deepcopy(dict(table))
    merged["motion"] = {**dict(merged.get("motion") or {}),
                        **{name: dict(data["models"][name]["features"]) for name in names}}
    built_in = [] if alone else [n for n in motion_model_names(table) if n in MOTION_MODELS]
    merged["motion_models"] = [*built_in, *names]
    merged["motion_library"] = {"name": str(data.get("name") or Path(source).stem), "source": source,
                                "models": names, "alone": bool(alone)}
    return merged


__all__ = ["MOTION_LIBRARY_SCHEMA", "read_motion_library", "merge_motion_library", "MOTION_FEATURES"]
