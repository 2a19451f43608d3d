"""Reading features files into the scene, and the rows the Results panel shows."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from . import core

__all__ = ["load_features_file", "store_features", "summary_rows", "sheet_next_to", "blend_summary", "character_summary"]

# (attribute, label, format) of the Results panel; unit in the format.
_ROWS = (
    ("height_m", "Height", "{:.3f} m"),
    ("width_m", "Width", "{:.3f} m"),
    ("thickness_m", "Thickness", "{:.3f} m"),
    ("gait_period_s", "Gait period", "{:.3f} s"),
    ("cadence_steps_per_min", "Cadence", "{:.1f} steps/min"),
    ("speed_m_per_s", "Speed", "{:.2f} m/s"),
    ("step_length_m", "Step length", "{:.3f} m"),
    ("arm_swing_front_left", "Arm swing front L", "{:.0f} px²"),
    ("arm_swing_front_right", "Arm swing front R", "{:.0f} px²"),
    ("arm_swing_back_left", "Arm swing back L", "{:.0f} px²"),
    ("arm_swing_back_right", "Arm swing back R", "{:.0f} px²"),
    ("leg_phase_asymmetry_frames", "Leg phase L−R", "{:+.2f} frames"),
    ("stoop_back_slope_deg", "Stoop slope", "{:.1f}°"),
    ("stoop_back_curvature", "Stoop curvature", "{:.3f} rad"),
)


def store_features(settings, features, *, features_path: str = "", sheet_path: str = "") -> None:
    """Put validated ``GaitFeatures`` into the scene settings, with the files they came from
    (the features file and its measurement sheet; "" for none)."""
    settings.features_json = features.to_json()
    settings.features_path = features_path
    settings.sheet_path = sheet_path


def sheet_next_to(features_path: Path) -> Path | None:
    """``<stem>.sheet.png`` written next to ``<stem>.features.json`` by a measurement, if any."""
    name = features_path.name
    stem = name[: -len(".features.json")] if name.endswith(".features.json") else features_path.stem
    sheet = features_path.with_name(f"{stem}.sheet.png")
    return sheet if sheet.is_file() else None


def load_features_file(settings, path: Path):
    """Load and validate a ``gait-features/1`` file into the scene; returns the features."""
    features = core.gait_core().GaitFeatures.load(path)
    sheet = sheet_next_to(path)
    store_features(settings, features, features_path=str(path), sheet_path=str(sheet or ""))
    return features


@lru_cache(maxsize=8)
def _rows_cached(features_json: str) -> tuple[tuple[str, str], ...]:
    data = json.loads(features_json)
    rows = []
    for key, label, fmt in _ROWS:
        value = data.get(key)
        rows.append((label, "—" if value is None else fmt.format(value)))
    return tuple(rows)


def summary_rows(features_json: str) -> tuple[tuple[str, str], ...]:
    """``(label, value)`` pairs for the panel; ``—`` for features that were not measured."""
    if not features_json:
        return ()
    try:
        return _rows_cached(features_json)
    except (ValueError, TypeError, AttributeError):
        return (("Features", "unreadable"),)


@lru_cache(maxsize=8)
def warnings_of(features_json: str) -> tuple[str, ...]:
    try:
        return tuple(json.loads(features_json).get("warnings", ())) if features_json else ()
    except (ValueError, AttributeError):
        return ()


@lru_cache(maxsize=8)
def blend_summary(blend_json: str) -> dict:
    """What the Blend Rates panel shows of a solve: per kind ``residual``, ``outside_range``,
    ``warnings``, the ``asymmetry`` controls and the camera ``calibration``'s gains, if one was
    used ({} when nothing was solved or it is unreadable)."""
    try:
        result = json.loads(blend_json) if blend_json else {}
    except ValueError:
        return {}
    out = {}
    for kind in ("body", "motion"):
        part = result.get(kind) or {}
        if part:
            out[kind] = {"residual": part.get("residual"), "outside_range": list(part.get("outside_range", [])),
                         "warnings": list(part.get("warnings", []))}
    if result.get("asymmetry"):
        out["asymmetry"] = dict(result["asymmetry"])
    if isinstance(result.get("calibration"), dict):
        out["calibration"] = dict(result["calibration"].get("gains") or {})
    return out


def character_summary(tag: dict) -> dict:
    """Rows (label, value) the Character panel shows about a character's walk, from its tag
    (``character.tag_of(rig)``: the name and the walk's figures)."""
    info = dict(tag.get("walk") or {}) if tag else {}
    if not info:
        return {}
    rows = [("Character", str(tag.get("name", "—"))),
            ("Walk", f"{info.get('cycles', 0)} cycles × {info.get('period_s', 0):.3f} s "
                     f"({info.get('period_frames', 0):.1f} frames at {info.get('fps', 0):g} fps)"),
            ("Stride", f"{info.get('stride_m', 0):.3f} m (step {info.get('step_length_m', 0):.3f} m)")]
    speed = f"{info.get('speed_m_per_s', 0):.2f} m/s"
    if info.get("measured_speed_m_per_s"):
        speed += f" (measured {info['measured_speed_m_per_s']:.2f}, {100 * (info.get('speed_ratio', 1) - 1):+.1f} %)"
    rows.append(("Speed", speed))
    if info.get("speed_scale", 1.0) != 1.0:
        rows.append(("Leg swing", f"× {info['speed_scale']:.2f} to match the stride"))
    return {"rows": tuple(rows), "notes": tuple(info.get("notes", ()))}
