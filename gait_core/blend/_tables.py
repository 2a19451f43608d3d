"""The standard-models table: model and feature names, checks, and the features that are blended.

The table (``blend_assets/standard_models.json``, schema ``gait-standard-models/1``) holds the
measured features of the 4 body models and the 7 motion models, and optionally the measured
mixes and walks the asset build adds; its layout is in ``docs/method_notes.md``.
"""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..defaults import BODY_MODELS, MODEL_REST_HEIGHT_M, MOTION_MODELS
from ..errors import FeaturesFileError
from ._checks import _finite_number, _get, _number_or_none


BODY_FEATURES = ("height_m", "width_m", "thickness_m")
MOTION_FEATURES = ("step_length_per_height", "arm_swing", "stoop_back_slope_deg", "stoop_back_curvature")


# The leaning motion model, which the asset build also measures on the body models
# (body_effects).
LEAN_MODEL = "stoop_large"
# Motion models at the two ends of one generator parameter (arm swing, trunk lean, stride):
# a motion blend uses one end of each (motion_blend_rates).
OPPOSITE_MOTION_MODELS = (("arm_swing_large", "arm_swing_small"), ("stoop_large", "stoop_small"),
                          ("stride_large", "stride_small"))


def _sum_or_none(front, back):
    return None if front is None or back is None else front + back


def _side_mean(left, right):
    present = [x for x in (left, right) if x is not None]
    return sum(present) / len(present) if present else None


def body_feature_values(source_obj, *, source: str = "features") -> dict[str, float | None]:
    """The static features of ``BODY_FEATURES`` from a GaitFeatures or a mapping.

    Parameters
    ----------
    source_obj : GaitFeatures or mapping
        Holds ``height_m``, ``width_m``, ``thickness_m`` (metres) or some of them.
    source : str, optional
        Name in error messages.

    Returns
    -------
    dict of str to float or None
        Metres; None = not measured.
    """
    return {f: _number_or_none(_get(source_obj, f), what=f"feature {f!r}", source=source)
            for f in BODY_FEATURES}


def motion_feature_values(source_obj, *, default_height_m: float | None = None,
                          source: str = "features") -> dict[str, float | None]:
    """The blended motion features of ``MOTION_FEATURES`` from measured keys.

    Parameters
    ----------
    source_obj : GaitFeatures or mapping
        Keys of :class:`~gait_core.features.GaitFeatures`; a key of ``MOTION_FEATURES`` that is
        present (as in a standard-models table) is taken as is.
    default_height_m : float, optional
        Body height when ``height_m`` is absent (the motion models' rest height, 1.70 m).
    source : str, optional
        Name in error messages.

    Returns
    -------
    dict of str to float or None
        ``step_length_per_height`` (``step_length_m / height_m``, dimensionless),
        ``arm_swing`` (each arm's forward plus backward area, mean of the left and right arm or
        the one arm measured; GSV pixels), ``stoop_back_slope_deg``, ``stoop_back_curvature``
        (rad).
    """
    def num(key):
        return _number_or_none(_get(source_obj, key), what=f"feature {key!r}", source=source)

    out: dict[str, float | None] = {}
    direct = num("step_length_per_height")
    if direct is None:
        step, height = num("step_length_m"), num("height_m")
        if height is None:
            height = default_height_m
        direct = step / height if step is not None and height is not None and height > 0 else None
    out["step_length_per_height"] = direct
    swing = num("arm_swing")
    if swing is None:
        swing = _side_mean(*(_sum_or_none(num(f"arm_swing_front_{side}"), num(f"arm_swing_back_{side}"))
                             for side in ("left", "right")))
    if swing is None:   # a table written with the two-arm means of each direction
        swing = _sum_or_none(num("arm_swing_front"), num("arm_swing_back"))
    out["arm_swing"] = swing
    out["stoop_back_slope_deg"] = num("stoop_back_slope_deg")
    out["stoop_back_curvature"] = num("stoop_back_curvature")
    return out


def _standard_table(models_json, kind: str, expected: Sequence[str], source: str) -> Mapping:
    if not isinstance(models_json, Mapping):
        raise FeaturesFileError(f"expected a JSON object, got {type(models_json).__name__}.", source=source)
    table = models_json.get(kind)
    if not isinstance(table, Mapping):
        raise FeaturesFileError(f"has no {kind!r} object of standard models.", source=source,
                                hint="Rebuild it with: python3 build.py assets")
    missing = [name for name in expected if name not in table]
    unknown = [name for name in table if name not in expected]
    if missing:
        raise FeaturesFileError(f"{kind} model {missing[0]!r} is missing.", source=source,
                                hint=f"The {kind} models are {', '.join(expected)}; rebuild with: python3 build.py assets")
    if unknown:
        raise FeaturesFileError(f"unknown {kind} model {unknown[0]!r}.", source=source,
                                hint=f"The {kind} models are {', '.join(expected)}.")
    for name in expected:
        if not isinstance(table[name], Mapping):
            raise FeaturesFileError(f"{kind} model {name!r} must be an object of features.", source=source)
    return table


def _complete(values: dict, *, kind: str, name: str, source: str) -> dict[str, float]:
    for feature, value in values.items():
        if value is None:
            raise FeaturesFileError(f"{kind} model {name!r} has no value for {feature!r}.", source=source,
                                    hint="Every standard model needs every feature; rebuild with: python3 build.py assets")
    return values


def motion_model_names(models_json: Mapping) -> tuple[str, ...]:
    """The motion models a solve over this table blends.

    Parameters
    ----------
    models_json : mapping
        The standard-models table, possibly merged with a motion library.

    Returns
    -------
    tuple of str
        ``MOTION_MODELS``, or the names a merged motion library put in its ``"motion_models"``
        (:func:`merge_motion_library`), in order.
    """
    names = models_json.get("motion_models") if isinstance(models_json, Mapping) else None
    return tuple(names) if names else tuple(MOTION_MODELS)


def _motion_table(models_json, source: str) -> tuple[tuple[str, ...], Mapping]:
    """``(names, table["motion"])`` of the models the solve blends, each checked present."""
    names = motion_model_names(models_json)
    if names == tuple(MOTION_MODELS):
        return names, _standard_table(models_json, "motion", MOTION_MODELS, source)
    table = models_json.get("motion")
    missing = [name for name in names if not isinstance((table or {}).get(name), Mapping)]
    if not isinstance(table, Mapping) or missing:
        raise FeaturesFileError(f"motion model {(missing or names)[0]!r} has no features.", source=source,
                                hint="Merge the motion library again (gait_core.blend.merge_motion_library).")
    return names, table


def _motion_rows(models_json: Mapping, table: Mapping, *, source: str,
                 names: Sequence[str] = MOTION_MODELS) -> list[tuple[dict, dict]]:
    """``[(features, rates of the motion models)]``: the models ``names``, then the measured mixes.

    The table's ``"motion_mix"`` rows, if any; each must be a mix of two motion models.  Mixes
    of a model that is not among ``names`` (a library solved alone) are left out.
    """
    def values_of(row, name, kind):
        return _complete(motion_feature_values(row, default_height_m=MODEL_REST_HEIGHT_M, source=source),
                         kind=kind, name=name, source=source)

    rows = [(values_of(table[name], name, "motion"), {name: 1.0}) for name in names]
    mixes = models_json.get("motion_mix")
    if mixes is None:
        return rows
    if not isinstance(mixes, Mapping):
        raise FeaturesFileError("its 'motion_mix' must be an object of measured mixes.", source=source,
                                hint="Rebuild it with: python3 build.py assets")
    for name, row in mixes.items():
        rates = row.get("rates") if isinstance(row, Mapping) else None
        if not isinstance(rates, Mapping) or len(rates) != 2 or any(model not in MOTION_MODELS for model in rates):
            raise FeaturesFileError(f"motion mix {name!r} needs 'rates' of two motion models "
                                    f"({', '.join(MOTION_MODELS)}).", source=source,
                                    hint="Rebuild it with: python3 build.py assets")
        rates = {model: _finite_number(rate, what=f"rate of {model!r} in mix {name!r}", source=source,
                                       allow_missing=False) for model, rate in rates.items()}
        if not all(rate > 0 for rate in rates.values()):
            raise FeaturesFileError(f"motion mix {name!r} has rates {rates!r}; both must be > 0.",
                                    source=source, hint="Rebuild it with: python3 build.py assets")
        if any(model not in names for model in rates):
            continue
        total = sum(rates.values())
        rows.append((values_of(row, name, "motion mix"), {model: rate / total for model, rate in rates.items()}))
    return rows


STANDARD_MODELS_SCHEMA = "gait-standard-models/1"
STANDARD_MODELS_FILE = "standard_models.json"
_REBUILD_HINT = "Rebuild the standard models with: python3 build.py assets (or reinstall the extension)."


def bundled_standard_models_path() -> Path:
    """Where the bundled standard-models table lies.

    ``blend_assets/standard_models.json`` beside the ``gait_core`` package: the repository's
    layout and the extension's (``_vendor/gait_core`` and ``_vendor/blend_assets``) alike.
    Nothing of ``blend_assets`` is imported.

    Returns
    -------
    pathlib.Path
        The path; the file may be missing (a checkout without built assets).
    """
    return Path(__file__).resolve().parents[2] / "blend_assets" / STANDARD_MODELS_FILE


def load_standard_models(path=None, *, character_version: int | None = None) -> dict:
    """The standard-models table, checked so that a solve can use it.

    Parameters
    ----------
    path : str or os.PathLike, optional
        The table's JSON file (schema ``gait-standard-models/1``, as ``python3 build.py assets``
        writes it).  Default: :func:`bundled_standard_models_path`.
    character_version : int, optional
        The character version the caller builds; a table stamped with another one (measured on
        another character) is refused.  None: not checked.

    Returns
    -------
    dict
        The table: ``"body"`` (each of ``BODY_MODELS`` mapped to its static features: height_m,
        width_m, thickness_m in metres), ``"motion"`` (each of ``MOTION_MODELS`` mapped to its
        measured dynamic features, keys of :class:`~gait_core.features.GaitFeatures`), and what
        the asset build adds (``"motion_mix"``, ``"measured"``, ``"measured_walks"``,
        ``"motion_arm_scale"``, ``"inputs_sha256"``, ``"character_version"``).

    Raises
    ------
    FeaturesFileError
        The file is missing or unreadable, not JSON, of another schema or character version, or
        lacks a body or motion model; the message names the file.
    """
    path = Path(path) if path is not None else bundled_standard_models_path()
    source = str(path)
    if not path.is_file():
        raise FeaturesFileError("is missing (the standard models' measured features)." if not path.exists()
                                else "is not a file.", source=source, hint=_REBUILD_HINT)
    try:
        table = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise FeaturesFileError(f"cannot be read ({type(error).__name__}: {error}).", source=source,
                                hint=_REBUILD_HINT) from None
    schema = table.get("schema") if isinstance(table, dict) else None
    if schema != STANDARD_MODELS_SCHEMA:
        raise FeaturesFileError(f"has schema {schema!r}, not {STANDARD_MODELS_SCHEMA!r}.", source=source,
                                hint=_REBUILD_HINT)
    version = table.get("character_version")
    if version is not None and (isinstance(version, bool) or not isinstance(version, int)):
        raise FeaturesFileError(f"has character_version {version!r}, which is not a version number.",
                                source=source, hint=_REBUILD_HINT)
    if character_version is not None and version is not None and version != int(character_version):
        raise FeaturesFileError(f"was measured on character version {version}, this build makes version "
                                f"{int(character_version)}.", source=source, hint=_REBUILD_HINT)
    _standard_table(table, "body", BODY_MODELS, source)
    _standard_table(table, "motion", MOTION_MODELS, source)
    return table
