"""A studio's own motion capture as motion models: load a motion library, key its walks.

A motion library (schema ``gait-motion-library/1``, built by
``python -m blend_assets.factory.motion_library build``) holds, per motion, one gait cycle of
the standard character's skeleton, phase-aligned with the built-in walk actions (phase 0 =
right heel strike, as ``blend_assets.gait_kinematics``), and the features the virtual studio
measured of it.  Here the cycles become walk actions on the standard rig (through
:mod:`blend_assets._action_api`, like :mod:`blend_assets.motion`'s) and blends of library
motions, alone or with the built-in seven, so a solve over the library
(``gait_core.blend.merge_motion_library``) can be built.

Cycle data, per motion (``models[name]["cycle"]``): ``samples`` N, ``period_s``,
``stride_m`` (advance per cycle along -Y), ``rotations`` ``{bone: N × [w, x, y, z]}`` (each
bone relative to its parent about armature axes, ``gait_kinematics.pose_rotations``' form),
``root_y_m`` (N, relative to phase 0) and ``hips_m`` (N × [x, y, z]) at phases ``k / N``.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import gait_kinematics as gk
from . import skeleton

__all__ = ["MOTION_LIBRARY_SCHEMA", "LibraryMotion", "MotionLibrary", "load_motion_library", "motion_from_dict",
           "register_motion_library", "registered_motions", "create_library_actions", "mix_library_walk",
           "library_cycle"]

MOTION_LIBRARY_SCHEMA = "gait-motion-library/1"
_HINT = "Build it with: python -m blend_assets.factory.motion_library build WALK.bvh ... --out LIB.json"


def _error(problem, source, hint=_HINT):
    from gait_core.errors import FeaturesFileError

    return FeaturesFileError(problem, source=str(source), hint=hint)


@dataclass(frozen=True, eq=False)
class LibraryMotion:
    """One library motion: a phase-aligned gait cycle of the standard skeleton.

    Attributes
    ----------
    name : str
    period_s : float
        The cycle's duration as captured, seconds.
    stride_m : float
        Root advance per cycle along -Y, metres (on ``gait_kinematics.STANDARD_REST``).
    rotations : (N, B, 4) float
        Bone rotations at phases ``k / N`` (``skeleton.BONE_NAMES`` order).
    root_y_m : (N,) float
        Root Y at those phases, 0 at phase 0 (decreasing: walking toward -Y).
    hips_m : (N, 3) float
        Hips translation (sway, height offset).
    features : dict
        What the virtual studio measured of it (``gait-features/1`` keys).
    info : dict
        Where it came from (file, strikes, skate).
    """

    name: str
    period_s: float
    stride_m: float
    rotations: np.ndarray
    root_y_m: np.ndarray
    hips_m: np.ndarray
    features: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return int(len(self.rotations))

    def rotations_at(self, phase) -> np.ndarray:
        """Rotations ``(F, B, 4)`` at ``phase`` ``(F,)`` (cycles, any real numbers): normalized lerp."""
        n = self.samples
        x = (np.asarray(phase, float) % 1.0) * n
        i0 = np.floor(x).astype(int) % n
        i1 = (i0 + 1) % n
        t = (x - np.floor(x))[:, None, None]
        a, b = self.rotations[i0], self.rotations[i1]
        b = b * np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
        q = (1.0 - t) * a + t * b
        return q / np.linalg.norm(q, axis=-1, keepdims=True)

    def sample(self, frames, *, period_frames: float):
        """Pose channels at ``frames`` (frame 0 = right heel strike), like ``WalkCycle.sample``.

        Returns
        -------
        rotations : (F, B, 4), root_m : (F, 3), hips_m : (F, 3)
            The root one stride further each completed cycle.
        """
        phase = np.asarray(frames, float) / float(period_frames)
        cycles = np.floor(phase)
        frac = phase - cycles
        grid = np.arange(self.samples + 1) / self.samples
        root_m = np.zeros((len(phase), 3))
        root_m[:, 1] = np.interp(frac, grid, np.append(self.root_y_m, -self.stride_m)) - cycles * self.stride_m
        hips_m = np.stack([np.interp(frac, grid, np.append(self.hips_m[:, k], self.hips_m[0, k]))
                           for k in range(3)], axis=1)
        return self.rotations_at(frac), root_m, hips_m

    def to_dict(self) -> dict:
        """The ``models[name]`` entry of a library file (numbers rounded to 1e-6)."""
        def r(a):
            return np.round(np.asarray(a, float), 6).tolist()

        return {"features": dict(self.features), "info": dict(self.info),
                "cycle": {"samples": self.samples, "period_s": round(float(self.period_s), 6),
                          "stride_m": round(float(self.stride_m), 6),
                          "rotations": {bone: r(self.rotations[:, i]) for i, bone in enumerate(skeleton.BONE_NAMES)},
                          "root_y_m": r(self.root_y_m), "hips_m": r(self.hips_m)}}


def motion_from_dict(name: str, entry, *, source: str = "motion library") -> LibraryMotion:
    """A :class:`LibraryMotion` from its file entry; one clear error naming ``source`` if bad."""
    cycle = entry.get("cycle") if isinstance(entry, dict) else None
    if not isinstance(cycle, dict):
        raise _error(f"motion {name!r} has no 'cycle' of keyed curves.", source)
    try:
        n = int(cycle["samples"])
        rotations = cycle["rotations"]
        missing = [b for b in skeleton.BONE_NAMES if b not in rotations]
        if missing:
            raise _error(f"motion {name!r} has no rotation curve for bone(s) {', '.join(missing[:4])}.", source)
        rot = np.array([rotations[b] for b in skeleton.BONE_NAMES], float).transpose(1, 0, 2)
        root = np.array(cycle["root_y_m"], float)
        hips = np.array(cycle["hips_m"], float)
        period, stride = float(cycle["period_s"]), float(cycle["stride_m"])
    except (KeyError, TypeError, ValueError) as error:
        if hasattr(error, "source"):
            raise
        raise _error(f"motion {name!r} has a malformed cycle ({type(error).__name__}: {error}).", source) from None
    if (n < 8 or rot.shape != (n, len(skeleton.BONE_NAMES), 4) or root.shape != (n,) or hips.shape != (n, 3)
            or not all(np.all(np.isfinite(a)) for a in (rot, root, hips))):
        raise _error(f"motion {name!r} needs {n} finite samples of every curve (rotations N × 4, root_y_m N, "
                     f"hips_m N × 3).", source)
    if not (0.4 <= period <= 3.0 and 0.1 <= stride <= 3.0):
        raise _error(f"motion {name!r} has period {period} s and stride {stride} m; a walk's are 0.4–3 s and "
                     f"0.1–3 m.", source)
    rot = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
    return LibraryMotion(name, period, stride, rot, root, hips, dict(entry.get("features") or {}),
                         dict(entry.get("info") or {}))


@dataclass(frozen=True, eq=False)
class MotionLibrary:
    """A loaded motion library: ``motions`` by name, the file's ``data`` as read."""

    name: str
    source: str
    motions: dict
    data: dict

    @property
    def names(self) -> list[str]:
        return list(self.motions)


def load_motion_library(path) -> MotionLibrary:
    """Read and check a ``gait-motion-library/1`` file (curves and features).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    MotionLibrary

    Raises
    ------
    gait_core.errors.FeaturesFileError
        Missing, not JSON, another schema, or a motion whose curves or features are bad; one
        message naming the file.
    """
    from gait_core.blend import read_motion_library

    data, source = read_motion_library(Path(path))
    motions = {name: motion_from_dict(name, entry, source=source) for name, entry in data["models"].items()}
    return MotionLibrary(str(data.get("name") or Path(source).stem), source, motions, data)


# Library motions the mixer knows (``motion.mix_walk_actions`` blends them beside the built-ins).
_REGISTERED: dict[str, LibraryMotion] = {}


def register_motion_library(library) -> list[str]:
    """Make a library's motions blendable by name (``motion.mix_walk_actions``); returns the names."""
    if not isinstance(library, MotionLibrary):
        library = load_motion_library(library)
    _REGISTERED.update(library.motions)
    return library.names


def registered_motions() -> dict:
    """The library motions registered so far, by name."""
    return dict(_REGISTERED)


def _motions_of(rates, library):
    pool = dict(_REGISTERED)
    if library is not None:
        pool.update(library.motions if isinstance(library, MotionLibrary) else library)
    return pool


def library_cycle(rates, *, library=None, rest: gk.RestPose | None = None, n_samples: int = 128):
    """The walk cycle of a blend of library motions and built-in models.

    One library motion plays its own cycle (root motion as captured, scaled by the rig's
    leg length over the standard one's); a blend mixes the bone rotations phase-aligned
    (``gait_kinematics.blend_quaternions``; built-in models as ``gait_kinematics.mix_cycle``
    makes them) and solves the root motion for the blend (``solve_root_motion``), so the
    blend does not skate.

    Parameters
    ----------
    rates : mapping of str -> float
        Rates of library motions (registered or in ``library``) and built-in models, >= 0.
    library : MotionLibrary or dict, optional
    rest : gait_kinematics.RestPose, optional
    n_samples : int
        Phase samples of a blend's cycle.

    Returns
    -------
    LibraryMotion
    """
    from gait_core.errors import GaitInputError

    pool = _motions_of(rates, library)
    rates = {str(k): float(v) for k, v in dict(rates).items() if float(v) > 0}
    unknown = [k for k in rates if k not in pool and k not in gk.MODELS]
    if unknown or not rates:
        raise GaitInputError(f"unknown motion model {unknown[0]!r}" if unknown else "all blend rates are zero",
                             source="rates", hint="load the motion library first (gait_character.load_motion_library, "
                                                  "blend_assets.motion_library.register_motion_library)")
    total = sum(rates.values())
    rates = {k: v / total for k, v in rates.items()}
    rest = gk.STANDARD_REST if rest is None else rest
    leg = _leg_length(rest) / _leg_length(gk.STANDARD_REST)
    if len(rates) == 1 and next(iter(rates)) in pool:
        m = pool[next(iter(rates))]
        return LibraryMotion(m.name, m.period_s, m.stride_m * leg, m.rotations, m.root_y_m * leg, m.hips_m * leg,
                             m.features, {**m.info, "rates": rates})
    phase = np.arange(n_samples) / n_samples
    parts, weights = [], []
    built_in = {k: v for k, v in rates.items() if k not in pool}
    if built_in:
        cycle = gk.mix_cycle(built_in, rest=rest)
        parts.append(cycle.sample(phase * n_samples, period_frames=n_samples)[0])
        weights.append(sum(built_in.values()))
    for k, v in rates.items():
        if k in pool:
            parts.append(pool[k].rotations_at(phase))
            weights.append(v)
    rotations = gk.blend_quaternions(np.stack(parts), np.array(weights))
    root_m, hips_m, stride = gk.solve_root_motion(rotations, gk._stance_mask(phase), rest=rest)
    period = sum(v * (pool[k].period_s if k in pool else gk.CYCLE_FRAMES / gk.FPS) for k, v in rates.items())
    return LibraryMotion("+".join(rates), period, stride, rotations, root_m[:, 1] - root_m[0, 1], hips_m,
                         {}, {"rates": rates})


def _leg_length(rest) -> float:
    i = {n: k for k, n in enumerate(skeleton.BONE_NAMES)}
    return float(np.mean([np.linalg.norm(rest.tails[i[f"{b}.{s}"]] - rest.heads[i[f"{b}.{s}"]])
                          for s in ("L", "R") for b in ("thigh", "shin")]))


def _write(rig_obj, name, cycle: LibraryMotion, *, cycles, period_s, fps, props):
    from . import motion

    period_frames = float(period_s) * float(fps)
    frames = np.arange(int(round(cycles * period_frames)) + 1, dtype=float)
    cyclic = abs(period_frames - round(period_frames)) < 1e-9
    props = {"gait_rates_json": json.dumps(cycle.info.get("rates") or {cycle.name: 1.0}),
             "gait_period_frames": period_frames, "gait_fps": float(fps), "gait_cycles": int(cycles),
             "gait_stride_m": float(cycle.stride_m), "gait_speed_mps": float(cycle.stride_m / period_s), **props}
    return motion._write_cycle_action(rig_obj, name, cycle, frames, period_frames=period_frames, cyclic=cyclic,
                                      props=props)


def create_library_actions(rig_obj, library) -> dict:
    """One cyclic walk action ``gait.<name>`` per library motion on the standard rig.

    Keyed like the built-in actions (``motion.create_walk_actions``): every frame of one
    cycle at the motion's own period rounded to whole frames at 30 fps, Cycles modifiers
    (the root with offset), the slot assigned on use.  No action is assigned.

    Returns
    -------
    dict of str -> bpy.types.Action
    """
    from . import motion

    if not isinstance(library, MotionLibrary):
        library = load_motion_library(library)
    motion._check_rig(rig_obj)
    motion._prepare_rig(rig_obj)
    rest = motion.rest_pose_of(rig_obj)
    out = {}
    for name in library.names:
        cycle = library_cycle({name: 1.0}, library=library, rest=rest)
        period_s = max(1, round(cycle.period_s * gk.FPS)) / gk.FPS
        out[name] = _write(rig_obj, motion.action_name(name), cycle, cycles=1, period_s=period_s, fps=gk.FPS,
                           props={"gait_model": name, "gait_motion_library": library.name})
    return out


def mix_library_walk(rig_obj, rates, *, library=None, name: str = "gait.mix", cycles: int = 4,
                     period_s: float | None = None, fps: float = gk.FPS):
    """A blend with library motions, time-scaled and baked for ``cycles`` cycles.

    ``motion.mix_walk_actions`` comes here when its rates name a library motion; the stride
    is the blend's own (no stride matching and no asymmetry for library blends yet).

    Returns
    -------
    bpy.types.Action
    """
    from . import motion

    motion._check_rig(rig_obj)
    motion._prepare_rig(rig_obj)
    cycle = library_cycle(rates, library=library, rest=motion.rest_pose_of(rig_obj))
    period_s = cycle.period_s if period_s is None else float(period_s)
    if not (math.isfinite(period_s) and 0.4 <= period_s <= 3.0):
        from gait_core.errors import GaitInputError

        raise GaitInputError(f"period_s is {period_s!r}; a gait cycle lasts 0.4..3 s", source="period_s")
    props = {"gait_model": cycle.name} if len(cycle.info.get("rates", {})) <= 1 else {}
    return _write(rig_obj, name, cycle, cycles=int(cycles), period_s=period_s, fps=fps, props=props)


def save_library(path, motions: dict, *, name: str, build: dict | None = None, force: bool = False) -> Path:
    """Write a library file (atomic; an existing file only with ``force``)."""
    from gait_core.features import write_json_atomic

    data = {"schema": MOTION_LIBRARY_SCHEMA, "name": name,
            "phase": "phase 0 = right heel strike (gait_kinematics' walk actions)",
            "skeleton": list(skeleton.BONE_NAMES), "build": dict(build or {}),
            "models": {k: m.to_dict() for k, m in motions.items()}}
    return write_json_atomic(Path(os.fspath(path)), json.dumps(data, indent=None, allow_nan=False) + "\n", force=force)
