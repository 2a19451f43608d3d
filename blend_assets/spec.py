"""The request for one character, as typed values: what the character build takes.

A :class:`CharacterSpec` holds everything a build needs (the person's features, the body and
motion blend rates, the asymmetry controls, the walk's cycles and stride option, the name and
where to place it) and nothing of Blender, so scripts, the CLIs and the panel all make the same
request.  The add-on's panel converts its settings to one (``addon.properties.spec_from_settings``);
``addon.pipeline.build`` takes one directly.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from gait_core.defaults import BODY_MODELS, MOTION_MODELS
from gait_core.errors import GaitInputError
from gait_core.features import GaitFeatures

__all__ = ["CharacterSpec", "CYCLES_RANGE", "EQUAL_BODY_RATES", "AVERAGE_MOTION_RATES"]

CYCLES_RANGE = (1, 200)
EQUAL_BODY_RATES = MappingProxyType({m: 1.0 / len(BODY_MODELS) for m in BODY_MODELS})
AVERAGE_MOTION_RATES = MappingProxyType({m: 1.0 if m == "average" else 0.0 for m in MOTION_MODELS})


def _rates(value, models: tuple[str, ...], *, kind: str) -> Mapping[str, float]:
    """All of ``models`` in order, each a finite rate in [0, 1] (missing ones 0)."""
    if not isinstance(value, Mapping):
        raise GaitInputError(f"{kind} rates must be a mapping of model name to rate, got {type(value).__name__}.",
                             source="CharacterSpec", hint=f"Give e.g. {{{models[0]!r}: 1.0}}.")
    unknown = [name for name in value if name not in models]
    if unknown:
        raise GaitInputError(f"unknown {kind} model {unknown[0]!r}.", source="CharacterSpec",
                             hint=f"The {kind} models are {', '.join(models)}.")
    out = {}
    for model in models:
        try:
            rate = float(value.get(model, 0.0))
        except (TypeError, ValueError):
            rate = math.nan
        if not math.isfinite(rate) or rate < -1e-9 or rate > 1.0 + 1e-9:
            raise GaitInputError(f"{kind} rate of {model!r} is {value.get(model)!r}, not in 0..1.",
                                 source="CharacterSpec", hint="Blend rates are between 0 and 1.")
        out[model] = min(max(rate, 0.0), 1.0)
    return MappingProxyType(out)


@dataclass(frozen=True)
class CharacterSpec:
    """One character to build.

    Parameters
    ----------
    name : str
        Collection name (``Alice``; ``Alice.001`` when taken) and the stem of its outputs.
    body_rates, motion_rates : mapping of str to float
        Blend rates (0..1) of the standard body models (shape keys) and walk motions, by model
        name (``gait_core.defaults.BODY_MODELS`` / ``MOTION_MODELS``); missing models are 0.
        The motion rates are normalized by the mixer and must not all be 0.
    features : GaitFeatures or mapping, optional
        The person's measurement (gait period, speed, step length for the walk; its height
        for the report).  None: the standard models' period and stride.
    asymmetry : mapping, optional
        Asymmetry controls (``AsymmetryControls.to_dict()``: per-arm swing scales, left-leg
        phase offset in cycles).  None: a symmetric walk.
    use_asymmetry : bool
        Build the walk with ``asymmetry`` (the panel's *Asymmetry* switch).
    cycles : int
        Gait cycles (two steps each) of the walk, 1..200.
    match_stride : bool
        Stretch the leg swing (0.6..1.5) so that the stride matches the measured one.
    location_m : (float, float, float)
        Where the character starts, world metres (the panel uses the 3D cursor); it walks
        toward -Y from there.
    features_path, sheet_path : str
        The features file and measurement sheet this character came from, kept on the
        character so that the saved file links to them ("" when none).
    fit_frame_range : bool
        Set the scene's frame range to the walk's frames (otherwise the scene is left as it is).
    """

    name: str = "Character"
    body_rates: Mapping[str, float] = field(default_factory=lambda: EQUAL_BODY_RATES)
    motion_rates: Mapping[str, float] = field(default_factory=lambda: AVERAGE_MOTION_RATES)
    features: GaitFeatures | None = None
    asymmetry: Mapping[str, Any] | None = None
    use_asymmetry: bool = True
    cycles: int = 4
    match_stride: bool = True
    location_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    features_path: str = ""
    sheet_path: str = ""
    fit_frame_range: bool = False

    def __post_init__(self):
        put = object.__setattr__
        name = str(self.name or "").strip()
        put(self, "name", name or "Character")
        put(self, "body_rates", _rates(self.body_rates, BODY_MODELS, kind="body"))
        from .motion_library import registered_motions   # a loaded studio library's walks too
        put(self, "motion_rates", _rates(self.motion_rates, (*MOTION_MODELS, *registered_motions()), kind="motion"))
        if sum(self.motion_rates.values()) <= 0:
            raise GaitInputError("all motion blend rates are 0.", source="CharacterSpec",
                                 hint="Solve the blend rates, or give the average motion a rate of 1.")
        if self.features is not None and not isinstance(self.features, GaitFeatures):
            put(self, "features", GaitFeatures.from_dict(dict(self.features), source="CharacterSpec features"))
        if self.asymmetry is not None:
            put(self, "asymmetry", MappingProxyType(dict(self.asymmetry)))
        cycles = self.cycles
        if isinstance(cycles, bool) or not isinstance(cycles, int) or not CYCLES_RANGE[0] <= cycles <= CYCLES_RANGE[1]:
            raise GaitInputError(f"cycles is {cycles!r}, not a whole number in {CYCLES_RANGE[0]}..{CYCLES_RANGE[1]}.",
                                 source="CharacterSpec", hint="Give the number of gait cycles to animate, e.g. 4.")
        try:
            location = tuple(float(v) for v in self.location_m)
        except (TypeError, ValueError):
            location = ()
        if len(location) != 3 or not all(math.isfinite(v) for v in location):
            raise GaitInputError(f"location_m is {self.location_m!r}, not three finite numbers (metres).",
                                 source="CharacterSpec", hint="Give (x, y, z), e.g. (0, 0, 0).")
        put(self, "location_m", location)
        put(self, "features_path", str(self.features_path or ""))
        put(self, "sheet_path", str(self.sheet_path or ""))
        for flag in ("use_asymmetry", "match_stride", "fit_frame_range"):
            put(self, flag, bool(getattr(self, flag)))

    # ---------------------------------------------------------------- derived
    @property
    def walk_asymmetry(self) -> dict | None:
        """The asymmetry controls the walk is built with (None: symmetric)."""
        if not self.use_asymmetry or not self.asymmetry or not self.asymmetry.get("enabled", True):
            return None
        return dict(self.asymmetry)

    def replace(self, **changes) -> "CharacterSpec":
        """A copy with ``changes`` (checked like a new spec)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_solution(cls, solution, **options) -> "CharacterSpec":
        """A spec from a solve's result: ``addon.pipeline.solve``'s dict (``{"body": {"rates"},
        "motion": {"rates"}, "asymmetry"}``), plain ``{"body": {...}, "motion": {...}}`` rates,
        or an object with ``to_dict()`` giving either; ``options`` set the other fields."""
        data = solution.to_dict() if hasattr(solution, "to_dict") else dict(solution)

        def rates_of(part):
            part = data.get(part) or {}
            return part["rates"] if isinstance(part.get("rates"), Mapping) else part

        return cls(body_rates=rates_of("body"), motion_rates=rates_of("motion"),
                   asymmetry=data.get("asymmetry") or None, **options)

    def to_dict(self) -> dict:
        """Plain JSON-able values (the features as their ``to_dict()``)."""
        return {"name": self.name, "body_rates": dict(self.body_rates), "motion_rates": dict(self.motion_rates),
                "features": self.features.to_dict() if self.features is not None else None,
                "asymmetry": dict(self.asymmetry) if self.asymmetry is not None else None,
                "use_asymmetry": self.use_asymmetry, "cycles": self.cycles, "match_stride": self.match_stride,
                "location_m": list(self.location_m), "features_path": self.features_path,
                "sheet_path": self.sheet_path, "fit_frame_range": self.fit_frame_range}

    @classmethod
    def from_dict(cls, data: Mapping) -> "CharacterSpec":
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in dict(data).items() if k in known})
