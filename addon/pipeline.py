"""Gait Character for pipeline scripts: measure → solve → build → render, each callable on its own.

Runs in the bpy module (``import bpy`` in any Python 3.11 with ``bpy==5.0.1``) and inside
Blender (``blender -b --python script.py``)::

    from addon import pipeline            # installed extension: bl_ext.<repo>.gait_character.pipeline

    measurement = pipeline.measure("side.mp4", "front.mp4", camera="camera.json")
    rates = pipeline.solve(measurement.features)
    built = pipeline.build(measurement.features, rates, name="Alice", cycles=4)   # at the origin
    pipeline.render_preview("alice.mp4", width_px=640, height_px=480)
    pipeline.export("alice.glb")
    pipeline.save_blend("alice.blend")

``build`` makes a ``blend_assets.spec.CharacterSpec`` (:func:`character_spec`) or takes one
(``build(spec=...)``): the typed request the character build takes, as the panel's *Build
Character* does.

or all of it, into one folder, as ``python -m addon.cli make`` does (all or nothing: a make
that fails leaves ``out_dir`` as it was)::

    result = pipeline.make("side.mp4", "front.mp4", camera="camera.json", out_dir="out/alice")

:func:`measure` and :func:`solve` need no Blender data (they can run in any process);
:func:`build`, :func:`render_preview`, :func:`export` and :func:`save_blend` work on
``bpy.context.scene`` through the same services as the panel's buttons, and need no registered
add-on (when it is registered, the panel shows what was built).  Errors from bad input are gait_core's
typed errors (``GaitInputError``: one line naming the file or parameter, and a hint) or
:class:`services.assets.AssetError` (a ``services.core.UserError``) for a missing or
out-of-date ``blend_assets``.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .services import core

__all__ = ["measure", "solve", "character_spec", "build", "apply_gait", "apply_gait_to_file", "render_preview", "export", "save_blend",
           "make", "MakeResult",
           "MAKE_OUTPUTS", "camera_setup", "ensure_registered"]

# What ``make`` writes into its folder (key -> file name); ``make.log`` (Blender's own output
# while rendering and saving) is written next to them.
MAKE_OUTPUTS = {"features": "features.json", "sheet": "sheet.png", "blend_rates": "blend_rates.json",
                "blend": "character.blend", "preview": "preview.mp4"}
MAKE_LOG = "make.log"


def ensure_registered() -> None:
    """Register the add-on if ``scene.gait_character`` is not defined yet.

    Only for scripts that want the panel's settings; no step of this module needs them.
    """
    import importlib

    import bpy

    if not hasattr(bpy.types.Scene, "gait_character"):
        importlib.import_module(__package__).register()


def camera_setup(camera=None, *, side_distance_m: float | None = None, front_distance_m: float | None = None,
                 focal_px: float | None = None, fps: float | None = None, side: bool = True, front: bool = True):
    """A ``gait_core.CameraSetup`` from a camera.json path, an existing setup, or numbers.

    Numbers not given are the virtual studio's (``gait_core.defaults``: side camera 3.5 m from
    the walking line, front camera 5 m from the middle of the section, 560 px).
    """
    camera_module = core.gait_core_module("camera")
    defaults = core.gait_core_module("defaults")
    if isinstance(camera, camera_module.CameraSetup):
        return camera
    if camera is not None:
        if side_distance_m is not None or focal_px is not None:
            raise core.gait_core().errors.CameraParameterError(
                "give either a camera file or the camera numbers, not both.", source="camera")
        return camera_module.CameraSetup.load(Path(camera))
    focal = defaults.STUDIO_FOCAL_PX if focal_px is None else float(focal_px)
    side_m = defaults.STUDIO_SIDE_DISTANCE_M if side_distance_m is None else float(side_distance_m)
    front_m = defaults.STUDIO_FRONT_DISTANCE_M if front_distance_m is None else float(front_distance_m)
    side_view = camera_module.ViewCamera(distance_m=side_m, focal_px=focal, fps=fps) if side else None
    front_view = camera_module.ViewCamera(distance_m=front_m, focal_px=focal, fps=fps) if front else None
    return camera_module.CameraSetup(side=side_view, front=front_view)


# ------------------------------------------------------------------------------ the steps
def measure(side, front=None, *, camera=None, features_path=None, sheet_path=None, force: bool = False,
            progress: Callable[[float, str], None] | None = None, cancel: Callable[[], bool] | None = None,
            **options):
    """Measure a walk (``gait_core.measure_walk``); optionally write the features and the sheet.

    The same step as the panel's *Measure* (``services.measure.measure_to_files``).

    Parameters
    ----------
    side, front : path
        Side-view and front-view walk videos (or frame folders).
    camera : path or CameraSetup, optional
        camera.json or a setup; default the virtual studio's (see :func:`camera_setup`).
    features_path, sheet_path : path, optional
        Write ``features.json`` (gait-features/1) / the measurement sheet PNG there (both or
        neither).
    force : bool
        Replace existing files.
    progress : callable(fraction, stage), optional
    cancel : callable() -> bool, optional
    **options
        ``key``, ``key_tolerance``, ``fps``, ``side_background``, ``front_background`` of
        ``gait_core.measure_walk``.

    Returns
    -------
    gait_core.Measurement
        ``.features`` is the ``GaitFeatures``.
    """
    from .services import measure as measure_service

    errors = core.gait_core().errors
    for path, what in ((side, "side video"), (front, "front video")):
        if path is not None and not Path(path).exists():
            raise errors.InputFileError(f"{what} not found.", source=str(path), hint="Check the path.")
    for target in (features_path, sheet_path):
        if target is not None and Path(target).exists() and not force:
            raise errors.OutputFileError("exists already; not overwritten.", source=str(target),
                                         hint="Choose another folder, or pass force=True (--force).")
    setup = camera_setup(camera, side=side is not None, front=front is not None)
    result, _sheet, _notes = measure_service.measure_to_files(
        side=side, front=front, camera=setup, features_path=features_path, sheet_path=sheet_path, force=force,
        progress=progress, cancel=cancel, **options)
    return result


def solve(features, *, path=None, force: bool = False, calibration=None) -> dict:
    """Blend rates of the standard models for ``features`` (and the asymmetry controls).

    Parameters
    ----------
    features : GaitFeatures, mapping, or path of a features JSON
    path : path, optional
        Write the result as JSON (schema ``gait-blend-rates/1``) there.
    calibration : path or gait_core.calibration.CameraCalibration, optional
        The camera set-up's calibration (``python3 build.py calibrate --camera camera.json``):
        the arm swing is referred to the standard models' studio before solving.  Without
        it, a camera set up unlike the studio's reads the arm swing 3–8 % apart.

    Returns
    -------
    dict
        ``{"body": {"rates", "residual", "outside_range", "warnings", ...}, "motion": {...},
        "asymmetry": {...}}``.
    """
    from .services import blend

    features, _source = _features(features)
    result = blend.solve_features(features, calibration=calibration)
    if path is not None:
        core.gait_core_module("features").write_json_atomic(
            Path(path), json.dumps(result, indent=1, allow_nan=False) + "\n", force=force)
    return result


def _features(features):
    """``(GaitFeatures, the file they came from or "")``."""
    gait_core = core.gait_core()
    if isinstance(features, gait_core.GaitFeatures):
        return features, ""
    if isinstance(features, (str, os.PathLike)):
        path = Path(features)
        return gait_core.GaitFeatures.load(path), str(path.absolute())
    return gait_core.GaitFeatures.from_dict(dict(features), source="features"), ""


def _name_from(path: str) -> str:
    from .services import paths

    name = Path(path).name
    stem = name[: -len(".features.json")] if name.endswith(".features.json") else Path(name).stem
    if stem in ("features", "") and Path(path).parent.name:
        stem = Path(path).parent.name
    return paths.safe_stem(stem, default="Character")


def character_spec(features=None, rates: dict | None = None, *, name: str | None = None, cycles: int = 4,
                   asymmetry: bool = True, match_stride: bool = True, location_m=(0.0, 0.0, 0.0),
                   features_path=None, sheet_path=None, fit_frame_range: bool = False, calibration=None):
    """The ``CharacterSpec`` for a person: their features, and rates solved for them unless given.

    Parameters
    ----------
    features : GaitFeatures, mapping or path, optional
        The measurement.  A path is also recorded as the character's features file.
    rates : dict, optional
        :func:`solve`'s result, or ``{"body": {model: rate}, "motion": {model: rate}}``;
        default: solve ``features`` (with ``calibration``).
    name : str, optional
        Default: the features file's stem (its folder's name for ``features.json``), else
        ``Character``.
    cycles, asymmetry, match_stride, location_m, fit_frame_range
        See ``blend_assets.spec.CharacterSpec`` (``asymmetry`` is its ``use_asymmetry``).
    features_path, sheet_path : path, optional
        The files the character links to (default: the features path given, no sheet).
    """
    spec_module = core.blend_assets_module("spec")
    source = ""
    if features is not None:
        features, source = _features(features)
    if rates is None:
        if features is None:
            rates = {}
        else:
            rates = solve(features, calibration=calibration)
    features_path = str(features_path) if features_path is not None else source
    options = dict(name=name or (_name_from(features_path) if features_path else "Character"), features=features,
                   cycles=int(cycles), use_asymmetry=bool(asymmetry), match_stride=bool(match_stride),
                   location_m=tuple(location_m), features_path=features_path,
                   sheet_path=str(sheet_path) if sheet_path is not None else "", fit_frame_range=fit_frame_range)
    if not rates:
        return spec_module.CharacterSpec(**options)
    return spec_module.CharacterSpec.from_solution(rates, **options)


def build(features=None, rates: dict | None = None, *, spec=None, context=None, asset_path=None, **options):
    """Build a character in the current scene (a new collection; never touches existing data).

    Needs no registered add-on; when it is registered, the panel shows the new character.

    Parameters
    ----------
    features, rates, **options
        As for :func:`character_spec` (``name``, ``cycles``, ``asymmetry``, ``match_stride``,
        ``location_m`` (default the origin), ``features_path``, ``sheet_path``,
        ``fit_frame_range``, ``calibration``).
    spec : blend_assets.spec.CharacterSpec, optional
        The request itself (then ``features``, ``rates`` and ``options`` are not given).

    Returns
    -------
    services.character.BuildResult
        List of the new objects (rig, body) with ``.collection``, ``.rig``, ``.body``,
        ``.action``, ``.walk`` (period, frames, stride, speeds), ``.spec`` and ``.seconds``.
    """
    import bpy

    from .services import character

    if spec is None:
        spec = character_spec(features, rates, **options)
    elif features is not None or rates is not None or options:
        raise TypeError("build() takes either spec= or features/rates/options, not both")
    context = context or bpy.context
    built = character.build(context, spec, asset_path=asset_path)
    settings = getattr(context.scene, "gait_character", None)
    if settings is not None:
        from . import properties

        properties.settings_from_spec(settings, spec)
        if isinstance(rates, dict) and "residual" in (rates.get("body") or {}):
            settings.blend_json = json.dumps(rates, allow_nan=False)   # the full solve, for the panel
        properties.show_built(settings, built)
    return built


def apply_gait(rig, features=None, rates: dict | None = None, *, bone_map=None, scale_to_height: bool = True,
               action_name: str | None = None, context=None, **options):
    """Put the person's walk on the user's own armature ``rig``, as a new action (see
    ``services.retarget``); returns its ``ApplyResult``.

    With ``features`` / ``rates`` / ``options`` (as for :func:`character_spec`) the walk comes
    from a temporary character built for them; without, from the scene's character (or the
    panel's request).  ``bone_map``: a ``blend_assets.bone_map.BoneMap``, a JSON path or a
    preset name (default: detected).  ``scale_to_height``: scale ``rig`` to the person's height.
    """
    import bpy

    from .services import character, retarget

    context = context or bpy.context
    build_walk = height = None
    if features is not None or rates is not None or options:
        spec = character_spec(features, rates, **options)
        height = getattr(spec.features, "height_m", None) if spec.features is not None else None
        options.setdefault("name", spec.name)

        def build_walk():
            return character.build(context, spec)
    return retarget.apply_gait(context, rig, build=build_walk, height_m=height, bone_map=bone_map,
                               scale_to_height=scale_to_height,
                               name=action_name or (f"{options['name']}.gait" if options.get("name") else None))


def apply_gait_to_file(blend, armature: str, features=None, rates: dict | None = None, *, out,
                       overwrite: bool = False, bone_map=None, scale_to_height: bool = True, **options):
    """Open the user's ``blend``, put the person's walk on its armature ``armature`` (as
    :func:`apply_gait`) and save the result to ``out`` (the user's file is never written).

    Returns ``(out path, ApplyResult)``.  ``make --onto rig.blend:Armature`` calls this.
    """
    import bpy

    errors = core.gait_core().errors
    blend = Path(blend)
    if not blend.is_file():
        raise errors.InputFileError("is not a .blend file that exists", source=str(blend),
                                    hint="give the file with your character, e.g. --onto hero.blend:Armature")
    if Path(out).absolute() == blend.absolute():
        raise errors.OutputFileError("would overwrite the character's own file", source=str(out),
                                     hint="write the result to another file")
    from .services import paths

    paths.check_writable(Path(out).absolute(), overwrite=overwrite)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    rig = bpy.data.objects.get(armature)
    if rig is None or rig.type != "ARMATURE":
        found = sorted(o.name for o in bpy.data.objects if o.type == "ARMATURE")
        raise errors.GaitInputError(f"has no armature {armature!r} (armatures: {', '.join(found) or 'none'})",
                                    source=str(blend), hint="name one of its armatures after the colon")
    result = apply_gait(rig, features, rates, bone_map=bone_map, scale_to_height=scale_to_height, **options)
    return save_blend(out, overwrite=overwrite), result


def render_preview(path, *, width_px: int | None = None, height_px: int | None = None, still: bool | None = None,
                   overwrite: bool = False, frames: tuple[int, int] | None = None, scene=None,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """Workbench preview of the current character: an MP4 of its walk, or a PNG (``still``).

    ``still`` defaults to ``path`` ending in ``.png``; the size defaults to the studio's
    640 x 480; ``progress(done, total)`` is called after each video frame.
    """
    import bpy

    from .services import render

    defaults = core.gait_core_module("defaults")
    width_px = defaults.STUDIO_WIDTH_PX if width_px is None else width_px
    height_px = defaults.STUDIO_HEIGHT_PX if height_px is None else height_px
    scene = scene or bpy.context.scene
    path = Path(path)
    if still is None:
        still = path.suffix.lower() == ".png"
    if still:
        return render.preview_render(scene, width_px=width_px, height_px=height_px, path=path, overwrite=overwrite)
    return render.preview_video(scene, width_px=width_px, height_px=height_px, path=path, overwrite=overwrite,
                                frames=frames, progress=progress)


def export(path, *, fmt: str | None = None, overwrite: bool = False, context=None) -> Path:
    """Export the current character (mesh, armature, its walk's frames, the shape keys) to ``path``.

    ``fmt`` ('GLB', 'GLTF', 'FBX') defaults to ``path``'s extension; see ``services.export``.
    """
    import bpy

    from .services import export as export_service

    path = Path(path)
    if fmt is None:
        by_suffix = {suffix: name for name, (suffix, _exporter, _options) in export_service.FORMATS.items()}
        fmt = by_suffix.get(path.suffix.lower())
        if fmt is None:
            raise core.gait_core().errors.OutputFileError(
                f"has no export format's extension ({', '.join(by_suffix)}).", source=str(path),
                hint="Name the file .glb, .gltf or .fbx, or pass fmt=.")
    return export_service.export_character(context or bpy.context, fmt=fmt, path=path, overwrite=overwrite)


def save_blend(path, *, overwrite: bool = False) -> Path:
    """Save the current file as a copy at ``path`` (atomically; never replaces unless ``overwrite``).

    The session keeps its own file path (``save_as_mainfile(copy=True)``).
    """
    import bpy

    from .services import paths

    errors = core.gait_core().errors
    target = paths.check_writable(Path(path).absolute(), overwrite=overwrite)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise errors.OutputFileError(f"cannot create the folder ({error.strerror}).", source=str(target.parent),
                                     hint="Choose a folder you can write to.") from None
    partial = target.with_name(f".{target.stem}.partial.blend")
    try:
        try:
            result = bpy.ops.wm.save_as_mainfile(filepath=str(partial), check_existing=False, copy=True,
                                                 compress=True, relative_remap=False)
        except RuntimeError as error:
            # bpy.ops raises RuntimeError("Error: <Blender's report>"), e.g. a full disk.
            reason = core.error_message(error).removeprefix("Error: ").rstrip(".")
            raise errors.OutputFileError(f"Blender could not save the file ({reason}); nothing was left behind.",
                                         source=str(target),
                                         hint="Free some disk space or choose a folder you can write to.") from None
        if 'FINISHED' not in result or not partial.is_file() or partial.stat().st_size == 0:
            raise errors.OutputFileError("Blender could not save the file.", source=str(target),
                                         hint="See Blender's console for its message.")
        os.replace(partial, target)
    finally:
        for leftover in (partial, partial.with_name(partial.name + "1")):
            if leftover.exists():
                leftover.unlink()
    return target


# ------------------------------------------------------------------------------ make
@dataclass
class MakeResult:
    """What :func:`make` wrote and measured."""

    paths: dict[str, Path]
    features: object                        # GaitFeatures
    rates: dict
    walk: dict                              # the built character's walk figures
    seconds: dict[str, float] = field(default_factory=dict)

    def summary(self) -> str:
        walk = self.walk
        body = ", ".join(f"{m} {v:.2f}" for m, v in self.rates["body"]["rates"].items() if v > 0.005)
        motion = ", ".join(f"{m} {v:.2f}" for m, v in self.rates["motion"]["rates"].items() if v > 0.005)
        speed = walk.get("speed_m_per_s")
        measured = walk.get("measured_speed_m_per_s")
        lines = [f"body rates: {body} (residual {self.rates['body']['residual']:.3f})",
                 f"motion rates: {motion} (residual {self.rates['motion']['residual']:.3f})",
                 f"walk: period {walk['period_s']:.3f} s, stride {walk['stride_m']:.3f} m, speed {speed:.3f} m/s"
                 + (f" (measured {measured:.3f} m/s)" if measured else "")]
        lines += [f"warning: {w}" for kind in ("body", "motion") for w in self.rates[kind].get("warnings", [])]
        lines.append("times: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.seconds.items()))
        return "\n".join(lines)


def _check_outputs(out_dir: Path, *, force: bool) -> dict[str, Path]:
    """The final paths of make's outputs, after refusing existing ones (unless ``force``)."""
    errors = core.gait_core().errors
    if out_dir.exists() and not out_dir.is_dir():
        raise errors.OutputFileError("is not a folder.", source=str(out_dir), hint="Give a folder for --out.")
    existing_parent = next((p for p in (out_dir, *out_dir.parents) if p.exists()), None)
    if existing_parent is not None and not existing_parent.is_dir():
        raise errors.OutputFileError(f"cannot be created: {existing_parent} is a file.", source=str(out_dir),
                                     hint="Give a folder for --out.")
    targets = {key: out_dir / name for key, name in MAKE_OUTPUTS.items()}
    for target in targets.values():
        if target.is_dir():
            raise errors.OutputFileError("is a folder, where make writes a file.", source=str(target),
                                         hint="Move it away, or choose another --out folder.")
    existing = [p for p in targets.values() if p.exists()]
    if existing and not force:
        raise errors.OutputFileError("exists already; not overwritten.", source=str(existing[0]),
                                     hint="Choose another --out folder, or pass --force to replace the results.")
    return targets


class _Staging:
    """make's outputs written into a hidden folder inside ``out_dir``, moved into place at the end.

    ``out_dir/.gait-make-XXXX.partial/`` gets every output; :meth:`commit` moves them to their
    final names only once all were written (renames within one folder: quick, and they need
    no disk space).  If anything fails, before or during the commit, the staging folder is
    removed, the previous results (``force``) are put back, and a folder that make created
    is removed again: ``out_dir`` is left as it was.
    """

    def __init__(self, out_dir: Path):
        errors = core.gait_core().errors
        self.out_dir = out_dir
        missing = [p for p in (out_dir, *out_dir.parents) if not p.exists()]
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            self.folder = Path(tempfile.mkdtemp(prefix=".gait-make-", suffix=".partial", dir=out_dir))
        except OSError as error:
            for folder in missing:          # deepest first
                with contextlib.suppress(OSError):
                    folder.rmdir()
            raise errors.OutputFileError(f"cannot write into the folder ({error.strerror}).", source=str(out_dir),
                                         hint="Choose a folder you can write to.") from None
        self.created = missing

    def path(self, target: Path) -> Path:
        return self.folder / target.name

    def commit(self, targets: dict[str, Path], *, force: bool, checked: dict[str, Path] | None = None) -> None:
        """Move the staged files into place; ``checked`` (default all of ``targets``) must not
        have appeared meanwhile unless ``force``; the others (the log) are replaced."""
        errors = core.gait_core().errors
        checked_paths = set((checked or targets).values())
        previous = self.folder / "previous"
        moved_away: list[Path] = []
        placed: list[Path] = []
        try:
            for target in targets.values():
                if target.exists():
                    if not force and target in checked_paths:
                        raise errors.OutputFileError("appeared while make ran; not overwritten.", source=str(target),
                                                     hint="Pass --force to replace it.")
                    previous.mkdir(exist_ok=True)
                    os.replace(target, previous / target.name)
                    moved_away.append(target)
            for target in targets.values():
                os.replace(self.path(target), target)
                placed.append(target)
        except BaseException as error:
            for target in placed:
                with contextlib.suppress(OSError):
                    target.unlink()
            for target in moved_away:
                with contextlib.suppress(OSError):
                    os.replace(previous / target.name, target)
            if isinstance(error, OSError):
                raise errors.OutputFileError(f"moving the results into place failed ({error.strerror}); "
                                             "nothing was changed.", source=str(self.out_dir)) from None
            raise
        finally:
            shutil.rmtree(self.folder, ignore_errors=True)

    def final_names(self, error):
        """``error`` with the staging folder in its file name replaced by the output folder."""
        source = error.source or ""
        if str(self.folder) not in source:
            return error
        return type(error)(error.problem, source=source.replace(str(self.folder), str(self.out_dir)),
                           hint=error.hint)

    def abort(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
        for folder in self.created:
            with contextlib.suppress(OSError):
                folder.rmdir()              # only if still empty


# Shares of a make's run time each step is shown with on the progress line (measured on the
# bundled sample: the measurement and the preview render take nearly all of it).
_MAKE_STAGES = {"measure": (0.0, 0.45), "solve": (0.45, 0.5), "build": (0.5, 0.6), "preview": (0.6, 0.97),
                "save": (0.97, 1.0)}


def make(side, front=None, *, out_dir, camera=None, name: str | None = None, cycles: int = 4,
         force: bool = False, preview_size: tuple[int, int] | None = None, asymmetry: bool = True,
         match_stride: bool = True, new_file: bool = True, calibration=None, log: Callable[[str], None] | None = None,
         progress: Callable[[float, str], None] | None = None, **measure_options) -> MakeResult:
    """From two walk videos to a walking character: every output in ``out_dir``.

    Writes ``features.json``, ``sheet.png``, ``blend_rates.json``, ``character.blend`` (the
    character with its walk, a side camera following it, Workbench settings; it links to its
    features and sheet) and ``preview.mp4`` (the walk from that camera), and ``make.log``
    (what Blender printed while rendering and saving).  Existing outputs are refused before
    anything runs, unless ``force``.

    All or nothing: the outputs are written into a hidden staging folder inside ``out_dir``
    and moved into place only when every step has succeeded.  A ``make`` that fails (bad
    video, full disk, a render error, Ctrl-C) leaves ``out_dir`` exactly as it was: no
    partial results, earlier results (with ``force``) untouched, a folder it created removed.

    Parameters
    ----------
    side, front : path
    out_dir : path
    camera : path or CameraSetup, optional
        Default: the virtual studio's camera (see :func:`camera_setup`).
    calibration : path or CameraCalibration, optional
        The camera's calibration, for the solve (see :func:`solve`).
    name : str, optional
        Character (collection) name; default the side video's folder name.
    cycles : int
        Gait cycles of the walk.
    preview_size : (int, int), optional
        Width and height of the preview video, pixels (default the studio's 640 x 480).
    new_file : bool
        Start from an empty file (``read_homefile(use_empty=True)``): the saved .blend holds
        only the character, with the scene set up for it (frame rate of the videos, frame
        range of the walk, Workbench).  False builds into the current scene and leaves its
        settings alone.
    log : callable(str), optional
        Messages (the CLI prints them to stderr).
    progress : callable(fraction, stage), optional
        The whole run's progress, 0..1, with the current stage's name.
    """
    log = log or (lambda _line: None)
    defaults = core.gait_core_module("defaults")
    preview_size = tuple(preview_size or (defaults.STUDIO_WIDTH_PX, defaults.STUDIO_HEIGHT_PX))
    out_dir = Path(out_dir).absolute()
    targets = _check_outputs(out_dir, force=force)
    if calibration is not None and not hasattr(calibration, "refer"):
        from .services import blend

        calibration = blend.load_calibration(calibration)   # a bad file fails before any work
    staging = _Staging(out_dir)
    try:
        result = _make_into(staging, targets, side, front, camera=camera, name=name, cycles=cycles,
                            preview_size=preview_size, asymmetry=asymmetry, match_stride=match_stride,
                            new_file=new_file, calibration=calibration, log=log, progress=progress,
                            **measure_options)
        staging.commit({**targets, "log": out_dir / MAKE_LOG}, force=force, checked=targets)
    except core.gait_core().errors.GaitInputError as error:
        staging.abort()
        raise staging.final_names(error) from None
    except BaseException:
        staging.abort()
        raise
    log(f"wrote {', '.join(p.name for p in targets.values())} in {out_dir} (Blender's output: {MAKE_LOG})")
    return result


def _make_into(staging: _Staging, targets: dict[str, Path], side, front, *, camera, name, cycles, preview_size,
               asymmetry, match_stride, new_file, calibration, log, progress, **measure_options) -> MakeResult:
    """The steps of :func:`make`, each writing into ``staging`` (the scene refers to ``targets``)."""
    import bpy

    from .services import console, render

    staged = {key: staging.path(target) for key, target in targets.items()}
    blender_log = staging.folder / MAKE_LOG
    seconds: dict[str, float] = {}

    def stage_progress(step: str):
        low, high = _MAKE_STAGES[step]

        def report(fraction: float, stage: str = step) -> None:
            if progress is not None:
                label = f"measuring: {stage}" if step == "measure" else stage   # the measurement's own stages
                progress(low + (high - low) * min(max(float(fraction), 0.0), 1.0), label)
        return report

    started = time.perf_counter()
    log("measuring the walk")
    measurement = measure(side, front, camera=camera, features_path=staged["features"],
                          sheet_path=staged["sheet"], progress=stage_progress("measure"), **measure_options)
    features = measurement.features
    seconds["measure"] = time.perf_counter() - started

    started = time.perf_counter()
    stage_progress("solve")(0.0, "solving the blend rates")
    rates = solve(features, path=staged["blend_rates"], calibration=calibration)
    seconds["solve"] = time.perf_counter() - started

    started = time.perf_counter()
    stage_progress("build")(0.0, "building the character")
    with console.blender_output_to(blender_log):
        if new_file:
            bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    if new_file:
        fps = features.fps_side or features.fps_front
        if fps:
            # Key the walk at the videos' frame rate, so the preview plays in real time like them.
            from .services.walk import fps_pair

            scene.render.fps, scene.render.fps_base = fps_pair(float(fps))
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x, scene.render.resolution_y = int(preview_size[0]), int(preview_size[1])
    settings = getattr(scene, "gait_character", None)
    if settings is not None:
        settings.output_dir = str(staging.out_dir)
    built = build(features, rates, name=name or _default_name(side, front), cycles=cycles, asymmetry=asymmetry,
                  match_stride=match_stride, features_path=targets["features"], sheet_path=targets["sheet"],
                  fit_frame_range=new_file)
    render.add_follow_camera(scene, built.rig)
    if new_file:
        render.add_preview_stage(scene, length_m=float(built.walk["stride_m"]) * (cycles + 1) + 4.0)
    seconds["build"] = time.perf_counter() - started

    started = time.perf_counter()
    frames = int(built.walk["frame_end"]) - int(built.walk["frame_start"]) + 1
    log(f"rendering the preview ({preview_size[0]}x{preview_size[1]}, {frames} frames)")
    preview_progress = stage_progress("preview")
    with console.blender_output_to(blender_log):
        render_preview(staged["preview"], width_px=preview_size[0], height_px=preview_size[1], still=False,
                       progress=lambda done, total: preview_progress(done / max(total, 1), "rendering the preview"))
    seconds["preview"] = time.perf_counter() - started

    started = time.perf_counter()
    stage_progress("save")(0.0, "saving character.blend")
    scene.frame_set(int(built.walk["frame_start"]))
    with console.blender_output_to(blender_log):
        save_blend(staged["blend"])
    stage_progress("save")(1.0, "done")
    seconds["save"] = time.perf_counter() - started
    return MakeResult(paths=targets, features=features, rates=rates, walk=dict(built.walk), seconds=seconds)


def _default_name(side, front) -> str:
    from .services import paths

    source = Path(side if side is not None else front)
    # Studio renders are side.mp4 / front.mp4 in a folder named after the walker.
    stem = source.parent.name if source.stem in ("side", "front") and source.parent.name else source.stem
    return paths.safe_stem(stem, default="Character")
