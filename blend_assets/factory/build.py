"""Build the standard-model assets from code: the character ``.blend`` and ``standard_models.json``.

``python3 build.py assets`` runs ``python -m blend_assets.factory.build``, which

1. builds the standard character (``blend_assets.character``) with the 7 walk actions
   (``blend_assets.motion``) into ``blend_assets/gait_character.blend``: rig and mesh in the
   collection ``GaitCharacter``, actions ``gait.<model>`` with a fake user so that they
   survive being appended;
2. renders each standard model walking through the virtual studio (``blend_assets.factory.studio``,
   default set-up: 640x480, 30 fps, the frames in which the walker crosses the side view):
   each **body** model (its shape key 1, the others 0) walking the ``average`` action, and
   each **motion** model on the average body (all four shape keys 0.25, which is the Basis
   body, see ``blend_assets.character_data``) walking its own action; besides the models,
   the equal **mixes** of :data:`MOTION_MIXES` on the Basis body (kind ``motion_mix``: a
   blend's features are not the blend of its models') and each body model walking
   :data:`LEAN_MODEL` (kind ``body_lean``: how much of a leaning walk's arms a body hides).
   Each of them walks :data:`WALKS` times, each walk started a third of a stride later, and
   the table holds the mean (``gait_core.combine_walks``; one walk reads the arm swing ~6 %
   RMS from the next).  Into ``build_tmp/assets/<kind>/<model>[.walk<k>]/`` (``side.mp4``,
   ``front.mp4``, ``camera.json``, ``truth.json``, ``mesh.json``);
3. measures every render with ``gait_core.measure_walk`` exactly as a person is measured
   (method section 3.1: "for each model the static / dynamic features are extracted as in
   the previous section"), writes ``features.json`` and the measurement sheet ``sheet.png``
   next to the videos, and assembles the table (schema ``gait-standard-models/1``) that
   ``gait_core.blend.body_blend_rates`` / ``motion_blend_rates`` consume directly;
4. skips all of it when the table's ``inputs_sha256`` (the generator and measurement sources,
   the package versions and the build parameters, :func:`inputs_digest`) matches, unless
   ``--force``; when only the measurement changed (``gait_core``), the renders in
   ``build_tmp/assets`` whose :func:`render_digest` is unchanged are measured again without
   rendering them again (seconds instead of minutes);
5. prints the models' main features and the time taken per step.

Every render is deterministic (Workbench with a fixed anti-aliasing pattern, constant-rate
H.264) and so is the measurement: the same inputs give the same table (build twice and
compare ``"measured"``; ``tests/test_standard_models.py`` has a slow test for one model).

Every bpy step runs in a fresh ``python -c`` process (one per model, ``--jobs`` at a time):
renders never share a Blender session, so a model's render cannot depend on which models
were rendered before it, and the measurement runs in a process of its own (no bpy).

Command line::

    python -m blend_assets.factory.build [--force] [--jobs N] [--frames-margin N] [--models NAME ...]
                                 [--out FILE] [--blend FILE] [--work-dir DIR]
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import importlib.metadata
import itertools
import json
import math
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from gait_core.blend import BODY_FEATURES, BODY_MODELS, MOTION_MODELS, OPPOSITE_MOTION_MODELS

__all__ = [
    "SCHEMA", "ModelJob", "model_jobs", "generator_sources", "input_fingerprints", "inputs_digest",
    "package_versions", "build_parameters", "features_table", "table_json",
    "build_character_blend", "render_model", "measure_model", "build_model", "assemble_table",
    "missing_features", "changed_inputs", "render_digest", "StandardModelError", "main", "STUDIO_OVERRIDES",
    "BLEND_PATH", "JSON_PATH", "WORK_DIR", "MOTION_TABLE_KEYS", "AVERAGE_BODY_RATES",
    "WALKS", "MOTION_MIXES", "LEAN_MODEL", "mix_name", "combine_model_walks",
]

SCHEMA = "gait-standard-models/1"
ROOT = Path(__file__).resolve().parents[2]
BLEND_PATH = ROOT / "blend_assets" / "gait_character.blend"
JSON_PATH = ROOT / "blend_assets" / "standard_models.json"
WORK_DIR = ROOT / "build_tmp" / "assets"

CHARACTER_COLLECTION = "GaitCharacter"
RIG_NAME = "GaitCharacter.rig"
BODY_NAME = "GaitCharacter.body"

# Generator sources whose change changes the renders (paths relative to the repository);
# the blend_assets / gait_core modules they import are added (generator_sources).
GENERATOR_SOURCES = (
    "blend_assets/skeleton.py", "blend_assets/character_data.py", "blend_assets/character.py",
    "blend_assets/gait_kinematics.py", "blend_assets/motion.py",
    "blend_assets/factory/studio_config.py", "blend_assets/factory/studio.py",
)
# The measurement: gait_core.pipeline and every gait_core module it imports (found by
# reading the imports, so a new stage module is covered without editing any list); and
# gait_core.combine, which makes each model's row of its walks.
MEASURE_ENTRY = "gait_core/pipeline.py"
COMBINE_ENTRY = "gait_core/combine.py"
# Packages whose version can change a render or a measurement (all pinned in requirements).
VERSIONED_PACKAGES = ("bpy", "numpy", "opencv-python-headless", "scipy")

# The features the motion table keeps: every numeric GaitFeatures key that describes the walk.
MOTION_TABLE_KEYS = (
    "height_m", "step_length_m", "stride_length_m", "speed_m_per_s", "gait_period_s",
    "cadence_steps_per_min", "arm_swing_front_left", "arm_swing_front_right",
    "arm_swing_back_left", "arm_swing_back_right", "leg_phase_asymmetry_frames",
    "stoop_back_slope_deg", "stoop_back_curvature",
)
# The studio's default set-up, except for which frames are rendered: only those in which
# the walker's root is inside the 4 m capture section (the default adds 0.5 m at both ends,
# where the side view never shows the whole body, so gait_core cannot use those frames; the
# renders then cost ~20 % less).  ``--frames-margin`` adds frames at both ends.
STUDIO_OVERRIDES = {"view_margin_m": 0.0}
# Equal shape-key values of the four body models = the Basis body (character_data docs).
AVERAGE_BODY_RATES = {name: 0.25 for name in BODY_MODELS}
AVERAGE_ACTION = "gait.average"

# A complete render of one model (with render.json, which stamps it with its digest).
RENDER_FILES = ("side.mp4", "front.mp4", "camera.json", "truth.json", "mesh.json")

_WORKER_CODE = "import sys; from blend_assets.factory.build import _worker; sys.exit(_worker(sys.argv[1:]))"


class StandardModelError(RuntimeError):
    """A step of the asset build failed (a render, a measurement, or an incomplete table)."""


# =============================================================================================
# What is built
# =============================================================================================

@dataclass(frozen=True)
class ModelJob:
    """One walk of one standard model to render and measure.

    Attributes
    ----------
    kind : {'body', 'motion', 'motion_mix', 'body_lean'}
        ``body``: a body model walking the average motion; ``motion``: a motion model on
        the Basis body; ``motion_mix``: an equal mix of two motion models on the Basis body
        (:data:`MOTION_MIXES`); ``body_lean``: a body model walking the stoop_large motion
        (:data:`LEAN_ACTION`).
    model : str
        Model name, e.g. ``'tall_large'``, ``'stoop_small'`` or
        ``'arm_swing_large+stoop_large'``.
    body_rates : dict of str to float
        Shape-key values of the four body models.
    action : str
        Walk action played, ``'gait.<motion model>'`` (the mix's name for ``motion_mix``).
    fit_to_body : bool
        Solve the action's root motion again for this body's rest bones
        (``motion.mix_walk_actions`` with the action's model at rate 1) instead of playing
        the stored action, whose root motion fits the Basis body: a taller or shorter body
        then walks the same motion without its feet sliding or sinking.
    motion_rates : dict of str to float or None
        Motion blend rates to mix (``motion.mix_walk_actions``) instead of playing ``action``.
    walk : int
        Which of the model's :data:`WALKS` walks: walk ``k`` starts ``(k - 1) / WALKS`` of a
        stride later (a longer run-up), so the 3 walks' half cycles fall at different places
        in the picture, and the table holds their mean (one walk reads the arm swing ~6 %
        RMS from the next).
    walks : int, optional
        Walks of this model other than :data:`WALKS` (walk ``k`` then starts ``(k - 1) /
        walks`` of a stride later): the camera calibration's.
    """

    kind: str
    model: str
    body_rates: dict
    action: str
    fit_to_body: bool = False
    motion_rates: dict | None = None
    walk: int = 1
    walks: int | None = None

    @property
    def key(self) -> str:
        return f"{self.kind}/{self.model}" + (f".walk{self.walk}" if self.walk > 1 else "")

    @property
    def start_offset_strides(self) -> float:
        return (self.walk - 1) / (self.walks or WALKS)

    def to_dict(self) -> dict:
        data = asdict(self)
        # Omitted at their defaults: the digests of walk 1 of the original models stay as they were.
        if data["motion_rates"] is None:
            del data["motion_rates"]
        if data["walk"] == 1:
            del data["walk"]
        if data["walks"] is None:
            del data["walks"]
        return data


# Walks per model, each started 1/WALKS of a stride later than the one before.
WALKS = 3
# Equal mixes of two motion models, measured as models of their own: a blend's features are
# not the blend of its models' (3 walks each: stoop_large mixed with arm_swing_large reads 9.9 %
# less arm swing than the mean of the two, 1.0 deg more back slope; average with
# arm_swing_small 5.4 % less), so the motion solve knows each pair's departure from linear
# mixing (gait_core.blend).  Every pair a blend can use: all pairs of the 7 models except the
# two ends of one opposite pair, which a blend never mixes (OPPOSITE_MOTION_MODELS), 18 mixes.
MOTION_MIXES = tuple(pair for pair in itertools.combinations(MOTION_MODELS, 2)
                     if set(pair) not in [set(opposite) for opposite in OPPOSITE_MOTION_MODELS])
# The body models also walk this motion: a leaning trunk hides less of the arms' swing on a
# large body than an upright one does (tall_large reads 0.97 of the Basis walking stoop_large,
# 0.89 walking the average motion).
LEAN_MODEL = "stoop_large"
LEAN_ACTION = f"gait.{LEAN_MODEL}"


def mix_name(pair) -> str:
    """Table name of an equal mix of two motion models: ``'arm_swing_large+stoop_large'``."""
    return "+".join(pair)


def model_jobs(models=None) -> list[ModelJob]:
    """Every walk of the standard models, or of those named in ``models``.

    The 4 body and 7 motion models, the :data:`MOTION_MIXES` and the body models walking
    :data:`LEAN_MODEL` (kind ``body_lean``), :data:`WALKS` walks each.

    Parameters
    ----------
    models : iterable of str, optional
        Model names (``'tall_large'``) or ``kind/model`` (``'motion/average'``,
        ``'body_lean/tall_large'``); ``average`` alone is the motion model and a body name
        alone the body model.  All walks of each named model.

    Returns
    -------
    list of ModelJob
        Body models first, in ``gait_core.blend`` order; walk 1 of every model before walk 2.
    """
    bases = [ModelJob("body", name, {m: (1.0 if m == name else 0.0) for m in BODY_MODELS}, AVERAGE_ACTION,
                      fit_to_body=True) for name in BODY_MODELS]
    bases += [ModelJob("motion", name, dict(AVERAGE_BODY_RATES), f"gait.{name}") for name in MOTION_MODELS]
    bases += [ModelJob("motion_mix", mix_name(pair), dict(AVERAGE_BODY_RATES), f"gait.mix.{mix_name(pair)}",
                       motion_rates={name: 0.5 for name in pair}) for pair in MOTION_MIXES]
    bases += [ModelJob("body_lean", name, {m: (1.0 if m == name else 0.0) for m in BODY_MODELS}, LEAN_ACTION,
                       fit_to_body=True) for name in BODY_MODELS]
    if models is not None:
        wanted = list(models)
        known = {f"{job.kind}/{job.model}": job for job in reversed(bases)} | {
            job.model: job for job in reversed(bases) if job.kind in ("body", "motion", "motion_mix")}
        unknown = [name for name in wanted if name not in known]
        if unknown:
            raise StandardModelError(f"unknown standard model {unknown[0]!r}; known: "
                                     f"{', '.join(sorted(known))}")
        picked = {id(known[name]) for name in wanted}
        bases = [job for job in bases if id(job) in picked]
    return [replace(job, walk=walk) for walk in range(1, WALKS + 1) for job in bases]


# =============================================================================================
# Inputs hash
# =============================================================================================

def _imported_files(path: Path, root: Path) -> list[Path]:
    """Project source files a module imports: ``from .x import`` and ``gait_core.x`` /
    ``blend_assets.x`` imports, anywhere in the module (lazy imports in functions too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    modules = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level >= 1:
            base = path.parents[node.level - 1]
            if node.module:
                modules.append(base / Path(*node.module.split(".")))
            else:                                   # from . import a, b
                modules += [base / alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.append(root / Path(*node.module.split(".")))
        elif isinstance(node, ast.Import):
            modules += [root / Path(*alias.name.split(".")) for alias in node.names]
    files = []
    for module in modules:
        for candidate in (module.with_name(module.name + ".py"), module / "__init__.py"):
            if candidate.is_file() and candidate.is_relative_to(root):
                files.append(candidate)
                break
    return files


def _source_closure(entries, root: Path) -> list[str]:
    found: set[str] = set()
    todo = [root / rel for rel in entries if (root / rel).is_file()]
    while todo:
        path = todo.pop()
        rel = path.relative_to(root).as_posix()
        if rel not in found:
            found.add(rel)
            todo += _imported_files(path, root)
    return sorted(found)


def generator_sources(root: Path = ROOT, *, measurement: bool = True) -> list[str]:
    """Source files that the standard models are generated (and measured) from.

    Parameters
    ----------
    root : Path
        The repository.
    measurement : bool
        Include the measurement (``gait_core/pipeline.py`` and what it imports).  False: only
        what the renders depend on.

    Returns
    -------
    list of str
        Paths relative to ``root`` (sorted): :data:`GENERATOR_SOURCES` (those that exist),
        ``gait_core/pipeline.py`` and ``gait_core/combine.py``, with every ``blend_assets`` /
        ``gait_core`` module they import, transitively.
    """
    entries = (*GENERATOR_SOURCES, MEASURE_ENTRY, COMBINE_ENTRY) if measurement else GENERATOR_SOURCES
    return _source_closure(entries, Path(root))


def package_versions() -> dict[str, str]:
    """Versions of gait_core and of the packages in :data:`VERSIONED_PACKAGES` (no imports)."""
    import gait_core

    versions = {"gait_core": gait_core.__version__}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def build_parameters(*, frames_margin: int = 0) -> dict:
    """The build's own choices that change the table (hashed with the sources)."""
    return {"schema": SCHEMA, "frames_margin": int(frames_margin), "studio_overrides": dict(STUDIO_OVERRIDES),
            "jobs": [job.to_dict() for job in model_jobs()],
            "motion_table_keys": list(MOTION_TABLE_KEYS)}


def render_digest(job: ModelJob, inputs: dict, *, root: Path = ROOT) -> str:
    """SHA-256 of what one model's render depends on (not the measurement).

    The render-side sources (``generator_sources(measurement=False)``), the bpy and numpy
    versions, the studio parameters of the build and the job.  A render whose digest is
    unchanged is reused when only the measurement changed.
    """
    render_sources = set(generator_sources(root, measurement=False))
    payload = {"sources": {p: h for p, h in inputs["sources"].items() if p in render_sources},
               "versions": {k: inputs["versions"].get(k) for k in ("bpy", "numpy")},
               "build": {k: inputs["build"][k] for k in ("frames_margin", "studio_overrides")},
               "job": job.to_dict()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _source_bytes(path: Path) -> bytes:
    """What of a source file the table depends on: its code, not its prose.

    Python files hash as their syntax tree without docstrings (comments are not in it), so a
    reworded docstring or comment does not call for a rebuild; other files by their bytes,
    line endings normalized (a checkout with CRLF endings hashes the same).
    """
    data = path.read_bytes().replace(b"\r\n", b"\n")
    if path.suffix != ".py":
        return data
    tree = ast.parse(data, filename=str(path))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False).encode()


def input_fingerprints(*, frames_margin: int = 0, root: Path = ROOT) -> dict:
    """What :func:`inputs_digest` hashes, itemized (to say *what* changed when it differs).

    Returns
    -------
    dict
        ``{"sources": {path: sha256 of the file}, "versions": package_versions(),
        "build": build_parameters()}``.
    """
    root = Path(root)
    sources = {rel: hashlib.sha256(_source_bytes(root / rel)).hexdigest() for rel in generator_sources(root)}
    return {"sources": sources, "versions": package_versions(),
            "build": build_parameters(frames_margin=frames_margin)}


def inputs_digest(*, frames_margin: int = 0, root: Path = ROOT) -> str:
    """SHA-256 of everything the standard models are generated from.

    The contents of :func:`generator_sources`, :func:`package_versions` and
    :func:`build_parameters`, i.e. the canonical JSON of :func:`input_fingerprints`.

    Returns
    -------
    str
        64 hex digits.
    """
    fingerprints = input_fingerprints(frames_margin=frames_margin, root=root)
    return hashlib.sha256(json.dumps(fingerprints, sort_keys=True).encode()).hexdigest()


# =============================================================================================
# bpy steps (run inside worker processes)
# =============================================================================================

def build_character_blend(path) -> dict:
    """Save the standard character with the 7 walk actions as a ``.blend`` (needs bpy).

    Resets the Blender session.  The file holds one scene, the collection ``GaitCharacter``
    with ``GaitCharacter.rig`` and ``GaitCharacter.body``, and the actions ``gait.<model>``
    with a fake user (so that they survive in the file and when appended without the rig).

    Parameters
    ----------
    path : str or Path
        Output ``.blend``; Blender's ``.blend1`` backup of a replaced file is removed.

    Returns
    -------
    dict
        ``{"path", "actions", "blender"}``.
    """
    import bpy

    from .. import motion
    from ..character import save_character_blend

    path = Path(path).absolute()
    save_character_blend(path)                  # resets the session, builds, saves
    collection = bpy.data.collections.get(CHARACTER_COLLECTION)
    if collection is None or {RIG_NAME, BODY_NAME} - {obj.name for obj in collection.objects}:
        raise StandardModelError(f"save_character_blend made no collection {CHARACTER_COLLECTION!r} "
                                 f"holding {RIG_NAME} and {BODY_NAME}")
    rig = bpy.data.objects[RIG_NAME]
    motion.create_walk_actions(rig)
    missing = [f"gait.{m}" for m in MOTION_MODELS if bpy.data.actions.get(f"gait.{m}") is None]
    if missing:
        raise StandardModelError(f"create_walk_actions made no action {', '.join(missing)}")
    actions = sorted(a.name for a in bpy.data.actions)
    for name in actions:
        bpy.data.actions[name].use_fake_user = True
    # Leave the rig on the average walk, so that the file plays as it opens.
    motion.assign_action(rig, bpy.data.actions[AVERAGE_ACTION])
    result = bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False, compress=True)
    if "FINISHED" not in result:
        raise StandardModelError(f"Blender could not save {path}")
    backup = path.with_name(path.name + "1")
    if backup.exists():
        backup.unlink()
    return {"path": str(path), "actions": actions, "blender": bpy.app.version_string}


def _rest_mesh_measure(rig, body) -> dict:
    """``character.measure_mesh`` of the body standing in the rest pose."""
    from ..character import measure_mesh

    previous = rig.data.pose_position
    try:
        rig.data.pose_position = "REST"
        measured = measure_mesh(body)
    finally:
        rig.data.pose_position = previous
    measured["band_z_m"] = list(measured["band_z_m"])
    return measured


def render_model(job: ModelJob, *, blend_path, out_dir, frames_margin: int = 0, studio_overrides=None,
                 views=("side", "front")) -> dict:
    """Render one standard model in the virtual studio (needs bpy; opens ``blend_path``).

    Sets the body's shape keys (and rest bones) to ``job.body_rates`` with
    ``character.apply_body_rates``, plays ``job.action`` on the rig (re-solved for the body
    when ``job.fit_to_body``; ``job.motion_rates`` mixed instead when given), and renders with
    ``studio.render_walk`` (default studio with :data:`STUDIO_OVERRIDES`, ``margin_frames =
    frames_margin``, the run-up ``job.start_offset_strides`` strides longer).
    ``studio_overrides`` (``StudioConfig`` fields) and ``views`` change the studio and the
    cameras rendered, for a camera calibration (:mod:`blend_assets.factory.calibrate`).

    Returns
    -------
    dict
        ``{"mesh": measure_mesh of the rest pose, "timing": render_walk's timings (s),
        "blender": version string}``; ``out_dir`` receives the studio's files and
        ``mesh.json``.
    """
    import bpy

    from .. import motion
    from ..character import apply_body_rates
    from .studio import render_walk
    from .studio_config import StudioConfig

    out_dir = Path(out_dir)
    bpy.ops.wm.open_mainfile(filepath=str(Path(blend_path).absolute()), load_ui=False)
    rig, body = bpy.data.objects.get(RIG_NAME), bpy.data.objects.get(BODY_NAME)
    if rig is None or body is None:
        raise StandardModelError(f"{blend_path} has no {RIG_NAME} / {BODY_NAME}; rebuild it")
    apply_body_rates(rig, body, job.body_rates)
    if job.motion_rates:
        action = motion.mix_walk_actions(rig, job.motion_rates, name=job.action, cycles=1)
    else:
        action = bpy.data.actions.get(job.action)
        if action is None:
            raise StandardModelError(f"{blend_path} has no action {job.action!r}; rebuild it")
        if job.fit_to_body:
            model = action.get("gait_model") or job.action.removeprefix(motion.ACTION_PREFIX)
            action = motion.mix_walk_actions(rig, {model: 1.0}, name=job.action, cycles=1)
    motion.assign_action(rig, action)
    mesh = _rest_mesh_measure(rig, body)
    config = StudioConfig(**{**STUDIO_OVERRIDES, **dict(studio_overrides or {})}, margin_frames=int(frames_margin))
    if job.start_offset_strides:
        if "gait_stride_m" not in action:
            raise StandardModelError(f"action {action.name!r} has no gait_stride_m; cannot start walk {job.walk} later")
        # A longer run-up: the same walk reaches every point of the section later in its cycle.
        config = replace(config, acceleration_m=config.acceleration_m
                         + job.start_offset_strides * float(action["gait_stride_m"]))
    result = render_walk(out_dir, character=rig, config=config, force=True, views=tuple(views))
    (out_dir / "mesh.json").write_text(json.dumps(mesh, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return {"mesh": mesh, "timing": result["timing"], "blender": bpy.app.version_string}


# =============================================================================================
# Measurement (no bpy; runs in a worker process of its own)
# =============================================================================================

def measure_model(out_dir) -> dict:
    """Measure a studio render as a person is measured: ``gait_core.measure_walk``.

    Reads ``side.mp4``, ``front.mp4`` and ``camera.json`` in ``out_dir`` (default options:
    automatic chroma key), writes ``features.json`` and the sheet ``sheet.png`` there.

    Returns
    -------
    dict
        ``{"features": GaitFeatures.to_dict(), "timings_s": stage timings, "measure_s"}``.
    """
    from gait_core import CameraSetup, measure_walk, save_sheet

    out_dir = Path(out_dir)
    started = time.perf_counter()
    measurement = measure_walk(side=out_dir / "side.mp4", front=out_dir / "front.mp4",
                               camera=CameraSetup.load(out_dir / "camera.json"))
    measure_s = time.perf_counter() - started
    measurement.features.save(out_dir / "features.json", force=True)
    save_sheet(measurement, out_dir / "sheet.png", force=True)
    return {"features": measurement.features.to_dict(), "timings_s": dict(measurement.timings_s),
            "measure_s": measure_s}


# =============================================================================================
# Worker processes
# =============================================================================================

def _worker(argv) -> int:
    """Entry point of a worker process: ``<command> <params.json> <result.json>``."""
    command, params_path, result_path = argv
    params = json.loads(Path(params_path).read_text(encoding="utf-8"))
    if command == "character":
        result = build_character_blend(params["path"])
    elif command == "render":
        result = render_model(ModelJob(**params["job"]), blend_path=params["blend_path"],
                              out_dir=params["out_dir"], frames_margin=params["frames_margin"],
                              studio_overrides=params.get("studio_overrides"),
                              views=params.get("views", ("side", "front")))
    elif command == "measure":
        result = measure_model(params["out_dir"])
    else:
        raise SystemExit(f"unknown worker command {command!r}")
    Path(result_path).write_text(json.dumps(result, sort_keys=True), encoding="utf-8")
    return 0


def changed_inputs(before: dict, after: dict) -> list[str]:
    """What differs between two :func:`input_fingerprints`, in words."""
    changed = sorted(path for path in set(before["sources"]) | set(after["sources"])
                     if before["sources"].get(path) != after["sources"].get(path))
    if before["versions"] != after["versions"]:
        changed.append("package versions")
    if before["build"] != after["build"]:
        changed.append("build parameters")
    return changed


def _run_worker(command: str, params: dict, folder: Path, *, python: str | None = None) -> dict:
    """Run one worker step in a fresh Python process; its output goes to ``<command>.log``."""
    folder.mkdir(parents=True, exist_ok=True)
    params_path, result_path = folder / f"{command}.params.json", folder / f"{command}.result.json"
    log_path = folder / f"{command}.log"
    params_path.write_text(json.dumps(params, sort_keys=True), encoding="utf-8")
    if result_path.exists():
        result_path.unlink()
    with open(log_path, "w", encoding="utf-8") as log:
        code = subprocess.call([python or sys.executable, "-c", _WORKER_CODE, command, str(params_path),
                                str(result_path)], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    if code != 0 or not result_path.is_file():
        tail = log_path.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-15:]
        raise StandardModelError(f"{command} step failed (exit code {code}); see {log_path}:\n    "
                                 + "\n    ".join(tail))
    return json.loads(result_path.read_text(encoding="utf-8"))


def _repo_relative(path) -> str:
    path = Path(path).absolute()
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def build_model(job: ModelJob, *, blend_path, work_dir, frames_margin: int = 0,
                render_sha256: str | None = None, reuse: bool = True, python: str | None = None) -> dict:
    """Render and measure one standard model, each in a fresh process.

    Parameters
    ----------
    job : ModelJob
    blend_path : path
        The character ``.blend`` with the walk actions.
    work_dir : path
        The render goes to ``work_dir/<job.key>/`` (``motion/average``, ``motion/average.walk2``).
    frames_margin : int
        Extra frames before and after the studio's range.
    render_sha256 : str, optional
        :func:`render_digest` of this render, stamped into ``render.json`` next to it.
    reuse : bool
        When the folder holds a complete render stamped with ``render_sha256``, measure it
        again instead of rendering it again.
    python : str, optional
        Interpreter with bpy (default: this one).

    Returns
    -------
    dict
        ``{"job", "features", "truth", "camera", "mesh", "blender", "dir", "render_s",
        "measure_s", "reused"}``.
    """
    out_dir = Path(work_dir) / job.key
    stamp = out_dir / "render.json"
    started = time.perf_counter()
    rendered = None
    if reuse and render_sha256 is not None and stamp.is_file() \
            and all((out_dir / f).is_file() for f in RENDER_FILES):
        previous = json.loads(stamp.read_text(encoding="utf-8"))
        if previous.get("render_sha256") == render_sha256:
            rendered = previous
    reused = rendered is not None
    if not reused:
        if out_dir.exists():
            shutil.rmtree(out_dir)
        rendered = _run_worker("render", {"job": job.to_dict(), "blend_path": str(Path(blend_path).absolute()),
                                          "out_dir": str(out_dir.absolute()), "frames_margin": int(frames_margin)},
                               out_dir, python=python)
        rendered["render_sha256"] = render_sha256
        stamp.write_text(json.dumps(rendered, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    render_s = time.perf_counter() - started
    started = time.perf_counter()
    # Relative to the repository (the workers' cwd) when inside it: the features' "source"
    # diagnostics then name build_tmp/..., not this machine's absolute path.
    measured = _run_worker("measure", {"out_dir": _repo_relative(out_dir)}, out_dir, python=python)
    measure_s = time.perf_counter() - started
    return {
        "job": job.to_dict(), "dir": str(out_dir),
        "features": measured["features"],
        "truth": json.loads((out_dir / "truth.json").read_text(encoding="utf-8")),
        "camera": json.loads((out_dir / "camera.json").read_text(encoding="utf-8")),
        "mesh": rendered["mesh"], "blender": rendered["blender"],
        "render_s": render_s, "measure_s": measure_s, "reused": reused,
    }


# =============================================================================================
# The table
# =============================================================================================

def _table_keys(kind: str) -> tuple[str, ...]:
    return tuple(BODY_FEATURES) if kind == "body" else MOTION_TABLE_KEYS


def missing_features(kind: str, features: dict) -> list[str]:
    """Table features of ``kind`` that are null or not finite in a measured features dict."""
    bad = []
    for key in _table_keys(kind):
        value = features.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            bad.append(key)
    return bad


def combine_model_walks(results: list[dict]) -> list[dict]:
    """One result per model from the results of its walks: the features are their mean.

    Parameters
    ----------
    results : list of dict
        :func:`build_model` results, any number of walks per model.

    Returns
    -------
    list of dict
        In the order of the models' first walks: walk 1's ``job``, ``dir``, ``truth``,
        ``camera`` and ``mesh``; ``features`` from ``gait_core.combine_walks`` over the walks
        (one walk: its own); ``walks`` the walks' own features, in walk order.
    """
    from gait_core import GaitFeatures, combine_walks

    groups: dict[tuple[str, str], list[dict]] = {}
    for result in results:
        groups.setdefault((result["job"]["kind"], result["job"]["model"]), []).append(result)
    combined = []
    for (kind, model), walks in groups.items():
        walks = sorted(walks, key=lambda r: r["job"].get("walk", 1))
        names = [ModelJob(**r["job"]).key for r in walks]
        features = combine_walks([GaitFeatures.from_dict(r["features"], source=name) for r, name in zip(walks, names)],
                                 names=names)
        first = walks[0]
        combined.append({**first, "features": features.to_dict(), "walks": [r["features"] for r in walks],
                         "render_s": sum(r["render_s"] for r in walks),
                         "measure_s": sum(r["measure_s"] for r in walks)})
    return combined


def assemble_table(results: list[dict], *, inputs: dict, versions: dict, build_seconds: float) -> dict:
    """The standard-models table from the per-model results of :func:`combine_model_walks`.

    Parameters
    ----------
    results : list of dict
        One per model (its walks combined), from :func:`combine_model_walks`.
    inputs : dict
        :func:`input_fingerprints` of the build; stored as ``"inputs"``, and its hash as
        ``"inputs_sha256"``.
    versions : dict
        ``{"blender": ..., "gait_core": ...}``.
    build_seconds : float

    Raises
    ------
    StandardModelError
        A model whose table feature is null (not measured): the solver needs complete tables.
        The message names the model, the features, gait_core's warnings and the sheet.
    """
    problems = []
    for result in results:
        job, features = result["job"], result["features"]
        bad = missing_features(job["kind"], features)
        if bad:
            warnings = "; ".join(features.get("warnings") or []) or "none"
            problems.append(f"{job['kind']} model {job['model']!r}: {', '.join(bad)} not measured (null). "
                            f"gait_core warnings: {warnings}. Sheet: {Path(result['dir']) / 'sheet.png'}")
    if problems:
        raise StandardModelError("the standard-model table would be incomplete:\n  " + "\n  ".join(problems))
    cameras = {json.dumps(r["camera"], sort_keys=True) for r in results}
    if len(cameras) != 1:
        raise StandardModelError("the renders wrote different camera.json files; the studio set-up must "
                                 "be the same for every model")
    kinds = sorted({r["job"]["kind"] for r in results} | {"body", "motion"})
    table = {"schema": SCHEMA, **{kind: {} for kind in kinds},
             "measured": {kind: {} for kind in kinds}, "measured_walks": {kind: {} for kind in kinds},
             "truth": {kind: {} for kind in kinds}, "mesh": {kind: {} for kind in kinds},
             "camera": results[0]["camera"], "versions": versions, "inputs": inputs,
             "inputs_sha256": hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest(),
             "build_seconds": float(build_seconds)}
    for result in results:
        kind, model = result["job"]["kind"], result["job"]["model"]
        features = result["features"]
        table[kind][model] = {key: features[key] for key in _table_keys(kind)}
        if kind == "motion_mix":
            table[kind][model]["rates"] = dict(result["job"]["motion_rates"])
        table["measured"][kind][model] = features
        table["measured_walks"][kind][model] = list(result.get("walks") or [features])
        table["truth"][kind][model] = result["truth"]
        table["mesh"][kind][model] = result["mesh"]
    # The arm models' swing-angle scales (data of the motion generator): with their measured
    # areas they give the area-vs-angle response the asymmetry transfer inverts.
    from blend_assets.gait_kinematics import MODELS as motion_generators

    table["motion_arm_scale"] = {model: float(motion_generators[model].arm_scale)
                                 for model in table["motion"] if model in motion_generators}
    return table


def table_json(table: dict) -> str:
    """The table as JSON text: keys sorted, floats as Python prints them (full precision)."""
    return json.dumps(table, indent=1, sort_keys=True, allow_nan=False) + "\n"


# =============================================================================================
# Report
# =============================================================================================

def _fmt(value, digits=3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def features_table(results: list[dict]) -> str:
    """Plain-text table of the models' main features (and the rest-pose mesh's, for the body)."""
    lines = [f"{'model':<40}{'H m':>7}{'W m':>7}{'D m':>7}{'mesh H/W/D m':>21}",]
    for r in results:
        if r["job"]["kind"] != "body":
            continue
        f, m = r["features"], r["mesh"]
        lines.append(f"{'body/' + r['job']['model']:<40}{_fmt(f['height_m']):>7}{_fmt(f['width_m']):>7}"
                     f"{_fmt(f['thickness_m']):>7}   {m['height_m']:.3f}/{m['width_m']:.3f}/{m['thickness_m']:.3f}")
    lines.append("")
    lines.append(f"{'model':<40}{'H m':>7}{'step m':>8}{'v m/s':>7}{'T s':>7}{'arm F L/R':>12}"
                 f"{'arm B L/R':>12}{'arm sum':>9}{'slope°':>8}{'curv':>8}{'asym f':>8}")
    for r in results:
        if r["job"]["kind"] == "body":
            continue
        f = r["features"]
        swing = [f.get(f"arm_swing_{p}_{s}") for p in ("front", "back") for s in ("left", "right")]
        total = sum(swing) if all(v is not None for v in swing) else None
        lines.append(
            f"{r['job']['kind'] + '/' + r['job']['model']:<40}{_fmt(f['height_m']):>7}{_fmt(f['step_length_m']):>8}"
            f"{_fmt(f['speed_m_per_s']):>7}{_fmt(f['gait_period_s']):>7}"
            f"{_fmt(swing[0], 0) + '/' + _fmt(swing[1], 0):>12}{_fmt(swing[2], 0) + '/' + _fmt(swing[3], 0):>12}"
            f"{_fmt(total, 0):>9}{_fmt(f['stoop_back_slope_deg'], 2):>8}{_fmt(f['stoop_back_curvature'], 3):>8}"
            f"{_fmt(f['leg_phase_asymmetry_frames'], 1):>8}")
    return "\n".join(lines)


# =============================================================================================
# Main
# =============================================================================================

def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m blend_assets.factory.build",
                                     description="Rebuild the character .blend and standard_models.json.")
    parser.add_argument("--force", action="store_true", help="rebuild even when the inputs are unchanged")
    parser.add_argument("--jobs", type=int, default=2, help="models rendered at once (default 2)")
    parser.add_argument("--frames-margin", type=int, default=0,
                        help="extra frames rendered before and after the studio's range (default 0)")
    parser.add_argument("--models", nargs="+", metavar="NAME",
                        help="render and measure only these models (no table is written)")
    parser.add_argument("--out", type=Path, default=JSON_PATH, help="table to write")
    parser.add_argument("--blend", type=Path, default=BLEND_PATH, help="character .blend to write")
    parser.add_argument("--work-dir", type=Path, default=WORK_DIR, help="folder for the renders")
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.jobs < 1:
        print("error: --jobs must be at least 1", file=sys.stderr)
        return 2
    if args.frames_margin < 0:
        print("error: --frames-margin must be zero or positive", file=sys.stderr)
        return 2
    started = time.perf_counter()
    steps: list[tuple[str, float]] = []
    inputs = input_fingerprints(frames_margin=args.frames_margin)
    digest = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()
    if not args.force and args.models is None and args.out.is_file() and args.blend.is_file():
        try:
            existing = json.loads(args.out.read_text(encoding="utf-8")).get("inputs_sha256")
        except (OSError, ValueError, AttributeError):
            existing = None
        if existing == digest:
            print(f"{args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out} is up to date "
                  f"(inputs_sha256 {digest[:12]}); use --force to rebuild")
            return 0
    try:
        work_dir = args.work_dir.absolute()
        work_dir.mkdir(parents=True, exist_ok=True)
        new_blend = work_dir / "gait_character.blend"
        t0 = time.perf_counter()
        character = _run_worker("character", {"path": str(new_blend)}, work_dir / "character")
        steps.append(("character .blend", time.perf_counter() - t0))
        print(f"built {new_blend} ({len(character['actions'])} actions) in {steps[-1][1]:.1f} s", flush=True)

        jobs = model_jobs(args.models)
        t0 = time.perf_counter()

        def one(job):
            result = build_model(job, blend_path=new_blend, work_dir=work_dir, frames_margin=args.frames_margin,
                                 render_sha256=render_digest(job, inputs), reuse=not args.force)
            render = "reused     " if result["reused"] else f"{result['render_s']:6.1f} s   "
            print(f"  {job.key:<24} render {render} measure {result['measure_s']:5.1f} s", flush=True)
            return result

        with ThreadPoolExecutor(max_workers=min(args.jobs, len(jobs))) as pool:
            results = list(pool.map(one, jobs))
        steps.append((f"render + measure, {len(jobs)} walks, --jobs {args.jobs} (wall)", time.perf_counter() - t0))
        steps.append(("  render (sum over models)", sum(r["render_s"] for r in results)))
        steps.append(("  measure (sum over models)", sum(r["measure_s"] for r in results)))
        changed = changed_inputs(inputs, input_fingerprints(frames_margin=args.frames_margin))
        if changed:
            raise StandardModelError(f"{', '.join(changed)} changed while the models were being built, so "
                                     "they were not all built from the same sources; run the build again")
        models = combine_model_walks(results)
        print()
        print(features_table(models))
        print()
        if args.models is not None:
            print(f"--models given: renders and features in {work_dir}; no table written")
        else:
            t0 = time.perf_counter()
            versions = {"blender": character["blender"], "gait_core": package_versions()["gait_core"]}
            table = assemble_table(models, inputs=inputs, versions=versions,
                                   build_seconds=time.perf_counter() - started)
            from gait_core.features import write_bytes_atomic, write_json_atomic

            write_bytes_atomic(args.blend, new_blend.read_bytes(), force=True)
            write_json_atomic(args.out, table_json(table), force=True)
            steps.append(("write table + .blend", time.perf_counter() - t0))
            print(f"wrote {args.out} and {args.blend}")
    except StandardModelError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    steps.append(("total", time.perf_counter() - started))
    width = max(len(name) for name, _ in steps)
    for name, seconds in steps:
        print(f"{name:<{width}}  {seconds:7.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
