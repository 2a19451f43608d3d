"""One person's gait features from several walks: :func:`combine_walks`.

A single walk past the side camera holds two or three gait cycles, and some features (the arm
swing above all: its parallax depends on where in the picture each half cycle falls) read
differently from one walk to the next.  Several walks of one person, combined, make a steadier
measurement; the blend solve and the add-on take the combined file like any other.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .errors import FeaturesFileError
from .features import _OPTIONAL_FLOATS, GaitFeatures

__all__ = ["combine_walks"]

# Derived from others (analysis.py): recomputed from the means so that they stay consistent.
_DERIVED = ("cadence_steps_per_min", "step_length_m", "stride_length_m")
# Describe the recording rather than the walker: must agree across the walks.
_RECORDING = ("fps_side", "fps_front")
_MEANS = tuple(name for name in _OPTIONAL_FLOATS if name not in _DERIVED + _RECORDING)
_FPS_TOLERANCE = 1e-3   # relative


def _common(values, what: str, names: Sequence[str], warnings: list):
    """The value all walks that have one share; None (with a warning) when they differ."""
    present = [(name, v) for name, v in zip(names, values) if v is not None]
    distinct = {v for _, v in present}
    if len(distinct) > 1:
        listed = ", ".join(f"{name}: {v}" for name, v in present)
        warnings.append(f"{what} differs between the walks ({listed}); left unset.")
        return None
    return present[0][1] if present else None


def combine_walks(walks: Sequence[GaitFeatures], *, names: Sequence[str] | None = None) -> GaitFeatures:
    """The features of one person from several walks: each feature's mean over the walks.

    Parameters
    ----------
    walks : sequence of GaitFeatures
        Two or more measurements of the same person, filmed at the same frame rates (the
        period and the leg-phase asymmetry are in frames).  One walk is returned as it is.
    names : sequence of str, optional
        A name per walk for the warnings (e.g. the features files); default ``walk 1``, ...

    Returns
    -------
    GaitFeatures
        Every measured quantity is the mean over the walks that measured it (a quantity
        measured in some walks only gets a warning saying so).  Cadence, step and stride
        length are recomputed from the mean period and speed, as a single measurement
        derives them.  ``key_frames`` is empty (the frames of no one video);
        ``frames_used_*`` are the walks' totals; the walking directions are kept when all
        walks agree.  ``details["walks"]`` holds each walk's values (and walking directions) and
        ``details["walk_spread"]`` the coefficient of variation of each positive quantity
        over the walks.

    Raises
    ------
    FeaturesFileError
        No walks, a walk that is not a GaitFeatures, or frame rates that differ.

    Examples
    --------
    >>> a = GaitFeatures(height_m=1.70, gait_period_s=1.0, speed_m_per_s=1.2, fps_side=30.0)
    >>> b = GaitFeatures(height_m=1.72, gait_period_s=1.1, speed_m_per_s=1.3, fps_side=30.0)
    >>> both = combine_walks([a, b])
    >>> round(both.height_m, 3), round(both.gait_period_s, 3), round(both.step_length_m, 4)
    (1.71, 1.05, 0.6562)
    """
    walks = list(walks)
    if not walks:
        raise FeaturesFileError("no walks to combine.", source="combine_walks",
                                hint="Pass the features of two or more walks of one person.")
    names = [f"walk {i + 1}" for i in range(len(walks))] if names is None else [str(n) for n in names]
    if len(names) != len(walks):
        raise FeaturesFileError(f"{len(names)} names for {len(walks)} walks.", source="combine_walks")
    for name, walk in zip(names, walks):
        if not isinstance(walk, GaitFeatures):
            raise FeaturesFileError(f"is a {type(walk).__name__}, not GaitFeatures.", source=name,
                                    hint="Load features files with GaitFeatures.load(path).")
    if len(walks) == 1:
        return walks[0]
    warnings: list[str] = []
    values = {}
    for fps_name in _RECORDING:
        rates = [(n, getattr(w, fps_name)) for n, w in zip(names, walks) if getattr(w, fps_name) is not None]
        if rates and any(abs(r - rates[0][1]) > _FPS_TOLERANCE * rates[0][1] for _, r in rates):
            listed = ", ".join(f"{n} {r:g} fps" for n, r in rates)
            raise FeaturesFileError(f"the walks were filmed at different frame rates ({fps_name}: {listed}).",
                                    source=rates[0][0],
                                    hint="Combine walks of one camera set-up only: periods and the leg-phase "
                                         "asymmetry are counted in frames.")
        values[fps_name] = float(np.mean([r for _, r in rates])) if rates else None
    # Directions per walk too: walks both ways see each arm near the camera in some of them
    # (gait_core.blend.left_walk_share).
    per_walk = [{**{name: getattr(w, name) for name in _OPTIONAL_FLOATS},
                 "walking_direction_side": w.walking_direction_side,
                 "walking_direction_front": w.walking_direction_front} for w in walks]
    spread = {}
    for name in _MEANS:
        present = [v for v in (getattr(w, name) for w in walks) if v is not None]
        values[name] = float(np.mean(present)) if present else None
        if present and len(present) < len(walks):
            missing = [n for n, w in zip(names, walks) if getattr(w, name) is None]
            warnings.append(f"{name} is the mean of {len(present)} of {len(walks)} walks "
                            f"(not measured in {', '.join(missing)}).")
        if len(present) > 1 and values[name] and all(v > 0 for v in present):
            spread[name] = float(np.std(present, ddof=1) / values[name])
    period_s, speed = values["gait_period_s"], values["speed_m_per_s"]
    values["cadence_steps_per_min"] = 120.0 / period_s if period_s else None
    values["step_length_m"] = speed * period_s / 2 if period_s and speed else None
    values["stride_length_m"] = speed * period_s if period_s and speed else None
    cameras = [w.camera for w in walks]
    if any(c != cameras[0] for c in cameras[1:]):
        warnings.append(f"the walks were filmed with different camera set-ups; camera is {names[0]}'s.")
    for name, walk in zip(names, walks):
        warnings.extend(f"{name}: {w}" for w in walk.warnings)
    combined = GaitFeatures(
        **values,
        walking_direction_side=_common([w.walking_direction_side for w in walks], "the side walking direction",
                                       names, warnings),
        walking_direction_front=_common([w.walking_direction_front for w in walks], "the front walking direction",
                                        names, warnings),
        key_frames={"ssp": [], "dsp": []},
        frames_used_side=sum(w.frames_used_side for w in walks),
        frames_used_front=sum(w.frames_used_front for w in walks),
        camera=dict(cameras[0]),
        warnings=warnings,
        details={"walks": [{"name": n, **v} for n, v in zip(names, per_walk)], "walk_spread": spread})
    return combined
