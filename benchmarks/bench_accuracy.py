"""Accuracy against ground truth: walks rendered in the virtual studio, truth from the 3-D scene.

Every case is the standard character (a body blend, optionally scaled as a whole beyond
the shape keys' 1.50–1.90 m) walking a mix of the standard motions (random blend rates,
left/right asymmetry) or a real motion-capture walk retargeted onto it
(``blend_assets.retarget``), rendered at the studio's real resolution (640×480, H.264) with
varied camera distance, focal length, frame rate and walking direction.  The truth comes
from the scene, never from the images:

- height, width, thickness: ``blend_assets.character.measure_mesh`` of the evaluated mesh
  (height = vertical extent; width / thickness = mean front / side silhouette width over the
  abdomen band 0.33–0.55 of the height below the top, arms included, gaps between arm and
  trunk not, exactly as the method's GSV rows count pixels): of the body in its rest pose,
  and of the posed mesh averaged over exactly the video frames the measurement used (front
  SSPs for width, side arm SSPs for thickness, leg SSPs for height), so a frame choice that
  catches an arm in front of the trunk shows up as the difference between the two;
- speed (root crossing the 4 m section), period, cadence and step length (same-foot heel
  strikes of the posed heel points): the studio's ``truth.json``;
- trunk lean (pelvis -> base of the neck, from vertical, forward +), arm swing of each arm
  (98th - 2nd percentile of the shoulder -> wrist angle in the sagittal plane, relative to
  the trunk) and the left/right leg-phase difference: from the posed bones (heel strikes)
  for the mocap walks; for the mixes the one set by construction, ``2 * leg_phase * period``.

Beside our character, an independent body (``ib_*`` cases, :data:`INDEPENDENT_CASES`): the
MakeHuman human of ``blend_assets.factory.independent_body``, dressed in a loose shirt and
trousers, walking the same motion-capture walks and some of our standard motions (carried
over by ``retarget.transfer_walk``), filmed by other cameras under the STUDIO light; its truth
(dressed mesh, its own heel points and bones) is written with its render.  Every target is
judged on both bodies, side by side.

Rendering happens in fresh ``python -c`` processes (``GAIT_BENCH_JOBS`` at a time, default
one more than the cores) and is cached under ``build_tmp/bench/studio/<case>-<key>/``; the key hashes the case
parameters, the generator sources (character, motion, studio; retargeting for mocap cases)
and the BVH file, so only changed cases render again.  The scene truth is a second cache layer
in the same folder (``scene_truth_v<N>.json``, no rendering): bone angles in every frame, the
posed mesh in the frames a measurement used (added when a new measurement uses others).  The
measurement itself is never cached.  Only the frames in which the whole body can be inside the side view are
rendered (the default case renders the studio's whole crossing, for the speed section).

Run through ``python3 build.py bench``; standalone: ``python -m benchmarks.bench_accuracy
[--quick]``.  Other sections reuse :func:`ensure_renders` and :data:`DEFAULT_CASE`.
"""
from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
WORK = ROOT / "build_tmp" / "bench" / "studio"
SHEETS = ROOT / "build_tmp" / "bench" / "sheets"
# Bump when the render worker below changes what it renders or records.
RENDER_VERSION = 2
# What every render runs (blend_assets/), and what a motion-capture case's retargeting adds:
# a change to the BVH reader then re-renders the 5 mocap cases, not all 23.
GENERATOR_SOURCES = ("skeleton.py", "character_data.py", "character.py", "gait_kinematics.py",
                     "motion.py", "factory/studio_config.py", "factory/studio.py")
MOCAP_SOURCES = ("retarget.py", "bvh.py")
BODY_MODELS = ("tall_large", "tall_small", "short_large", "short_small")
MOTION_MODELS = ("average", "arm_swing_large", "arm_swing_small", "stoop_large", "stoop_small",
                 "stride_large", "stride_small")
LOOP_LENGTH_M = 10.0      # short mocap clips are looped to this (the studio run is 7.5 m + body)

TARGETS = {"height_cm": 1.0, "speed_pct": 2.0, "step_length_pct": 3.0, "period_frames": 0.5,
           "width_pct": 5.0, "thickness_pct": 5.0, "asymmetry_sign": 0.95, "rank": 0.9, "trunk_lean_deg": 3.0}
ASYMMETRY_THRESHOLD = 0.20


# =============================================================================================
# Cases
# =============================================================================================

@dataclass(frozen=True)
class StudioCase:
    """One rendered walk.

    Attributes
    ----------
    name : str
    body : dict
        Shape-key blend rates (empty: the Basis body, 1.70 m).
    scale : float
        Uniform object scale of the whole character (heights beyond the shape keys).
    motion : dict
        Motion blend rates (ignored with ``bvh``).
    asymmetry : dict
        ``gait_kinematics.ASYMMETRY_KEYS`` values.
    period_s : float or None
        Gait period of the mix (None: the standard 32/30 s).
    speed_scale : float
        Stride relative to the mix's own (``mix_walk_actions``).
    bvh : str or None
        A BVH walk relative to ``../shared/data``, retargeted instead of a mix.
    studio : dict
        ``StudioConfig`` overrides (distance, focal length, fps, direction, camera height).
    full_crossing : bool
        Render the studio's whole crossing (frames=None) instead of just what the side
        camera sees.
    group : str
        ``'model'`` (standard motions) or ``'mocap'``.
    start_offset_strides : float
        A longer run-up by this many of the walk's strides: the same walk, reaching every
        point of the section that much later in its cycle (another walk of the same person,
        for the closed loop).  0 leaves the case's render key as it was.
    side_only : bool
        Render the side view only (no front.mp4): a walk wanted for the side view's
        features, in about 40 % less time.  False leaves the case's render key as it was.
    independent : bool
        The independent test body (``blend_assets.factory.independent_body``: the MakeHuman
        human, dressed, the walk carried over from our skeleton) instead of our character;
        ``body`` is then unused and ``scale`` scales that body.
    """

    name: str
    body: dict = field(default_factory=dict)
    scale: float = 1.0
    motion: dict = field(default_factory=lambda: {"average": 1.0})
    asymmetry: dict = field(default_factory=dict)
    period_s: float | None = None
    speed_scale: float = 1.0
    bvh: str | None = None
    studio: dict = field(default_factory=dict)
    full_crossing: bool = False
    group: str = "model"
    start_offset_strides: float = 0.0
    side_only: bool = False
    independent: bool = False

    def to_dict(self) -> dict:
        data = json.loads(json.dumps(asdict(self), sort_keys=True))
        for name in ("start_offset_strides", "side_only", "independent"):   # renders cached before these fields
            if not data[name]:
                del data[name]
        return data

    @property
    def fps(self) -> float:
        return float(self.studio.get("fps", 30.0))

    def describe(self) -> str:
        """One short line: body, motion, camera."""
        parts = []
        body = ", ".join(f"{k} {v:.2f}" for k, v in self.body.items() if v > 0.005) or "Basis"
        if self.independent:
            body = "MakeHuman, dressed"
        parts.append(body + (f" ×{self.scale:.3f}" if self.scale != 1.0 else ""))
        if self.bvh:
            parts.append(Path(self.bvh).stem)
        else:
            parts.append(" + ".join(f"{k} {v:.2f}" for k, v in self.motion.items() if v > 0.005))
        if self.asymmetry:
            parts.append(", ".join(f"{k} {v:g}" for k, v in self.asymmetry.items()))
        s = self.studio
        parts.append(f"{s.get('side_distance_m', 3.5):g} m, {s.get('side_focal_px', 560):g} px, "
                     f"{self.fps:g} fps" + (", walks left→right" if s.get("side_on_walker_left") is False else "")
                     + (f", {s['shading_light']} light" if s.get("shading_light", "FLAT") != "FLAT" else ""))
        if self.start_offset_strides:
            parts.append(f"started {self.start_offset_strides:.2f} stride later")
        if self.side_only:
            parts.append("side view only")
        return "; ".join(parts)


def _rates(rng, names, k):
    chosen = rng.choice(len(names), size=k, replace=False)
    weights = rng.dirichlet(np.ones(k))
    return {names[i]: round(float(w), 3) for i, w in zip(chosen, weights)}


def _normalized(rates):
    total = sum(rates.values())
    return {k: v / total for k, v in rates.items()}


def _cases() -> tuple[StudioCase, ...]:
    rng = np.random.default_rng(20241213)
    mix = [_normalized(_rates(rng, MOTION_MODELS, 3)) for _ in range(8)]
    bodies = [_normalized(_rates(rng, BODY_MODELS, 2)) for _ in range(6)]
    cam = lambda d, f, fps=30.0, **kw: {"side_distance_m": d, "side_focal_px": f, "front_focal_px": f,  # noqa: E731
                                        "fps": fps, **kw}
    return (
        StudioCase("default", full_crossing=True),
        StudioCase("tall_large", body={"tall_large": 1.0}, studio=cam(3.5, 560)),
        StudioCase("short_small", body={"short_small": 1.0}, motion={"stride_small": 0.6, "average": 0.4},
                   studio=cam(3.0, 560)),
        StudioCase("child_1.30", body={"short_small": 0.5, "short_large": 0.5}, scale=1.30 / 1.50,
                   motion=mix[0], studio=cam(2.4, 500)),
        StudioCase("tall_2.00", body={"tall_large": 0.5, "tall_small": 0.5}, scale=2.00 / 1.90,
                   motion=mix[1], studio=cam(4.0, 560)),
        StudioCase("mix_a", body=bodies[0], motion=mix[2], period_s=1.0, studio=cam(3.2, 620, 25.0)),
        StudioCase("mix_b", body=bodies[1], motion=mix[3], period_s=1.2, speed_scale=0.9,
                   studio=cam(3.8, 700)),
        StudioCase("mix_c", body=bodies[2], motion=mix[4], speed_scale=1.1, studio=cam(2.8, 520, 60.0)),
        StudioCase("mix_d", body=bodies[3], motion=mix[5], period_s=1.15, studio=cam(4.0, 800, 25.0,
                                                                                     side_camera_height_m=0.95)),
        StudioCase("stoop_strong", body=bodies[4], motion={"stoop_large": 0.8, "average": 0.2},
                   studio=cam(3.5, 560)),
        StudioCase("upright", body=bodies[5], motion={"stoop_small": 0.7, "arm_swing_small": 0.3},
                   studio=cam(3.5, 600)),
        StudioCase("arms_left_big", motion=mix[6],
                   asymmetry={"arm_front_L": 1.5, "arm_back_L": 1.5, "arm_front_R": 0.7, "arm_back_R": 0.7},
                   studio=cam(3.5, 560)),
        StudioCase("arms_right_big", motion={"arm_swing_large": 0.5, "average": 0.5},
                   asymmetry={"arm_front_L": 0.6, "arm_back_L": 0.6, "arm_front_R": 1.4, "arm_back_R": 1.4},
                   studio=cam(3.5, 560)),
        StudioCase("reverse_arms_left_big", body={"tall_small": 0.6, "short_large": 0.4}, motion=mix[7],
                   asymmetry={"arm_front_L": 1.4, "arm_back_L": 1.4, "arm_front_R": 0.7, "arm_back_R": 0.7},
                   studio=cam(3.5, 560, side_on_walker_left=False)),
        StudioCase("reverse_arms_right_big", motion={"average": 1.0},
                   asymmetry={"arm_front_L": 0.7, "arm_back_L": 0.7, "arm_front_R": 1.5, "arm_back_R": 1.5},
                   studio=cam(3.0, 560, side_on_walker_left=False)),
        StudioCase("leg_phase_plus", motion={"average": 0.7, "stride_large": 0.3}, asymmetry={"leg_phase": 0.06},
                   studio=cam(3.5, 560)),
        StudioCase("reverse_leg_phase_minus", motion={"average": 1.0}, asymmetry={"leg_phase": -0.06},
                   studio=cam(3.5, 560, side_on_walker_left=False)),
        StudioCase("focal_1000", body={"short_large": 0.5, "tall_small": 0.5}, motion={"stride_small": 1.0},
                   studio=cam(4.0, 1000, side_camera_height_m=0.9)),
        StudioCase("bandai_normal", bvh="bandai_walk/dataset-2_walk_normal_001.bvh", group="mocap",
                   studio=cam(3.5, 560)),
        StudioCase("bandai_elderly", body={"short_large": 0.6, "short_small": 0.4},
                   bvh="bandai_walk/dataset-2_walk_elderly_001.bvh", group="mocap", studio=cam(3.2, 560, 25.0)),
        StudioCase("bandai_active", body={"tall_large": 0.7, "tall_small": 0.3},
                   bvh="bandai_walk/dataset-2_walk_active_001.bvh", group="mocap", studio=cam(3.8, 560)),
        StudioCase("xia_neutral", body={"tall_small": 0.5, "short_small": 0.5},
                   bvh="xia_walk/neutral_01_000.bvh", group="mocap", studio=cam(3.5, 560)),
        StudioCase("xia_old", bvh="xia_walk/old_13_000.bvh", group="mocap",
                   studio=cam(3.5, 560, side_on_walker_left=False)),
    )


CASES = _cases()
DEFAULT_CASE = CASES[0]


def _independent_cases() -> tuple[StudioCase, ...]:
    """The independent body (MakeHuman, dressed) under other cameras and the STUDIO light:
    the five motion-capture walks and four of our standard motions carried over onto it."""
    from blend_assets.factory.independent_body import CAMERA

    cam = lambda **kw: {**CAMERA, **kw}  # noqa: E731
    far = cam(side_distance_m=4.2, side_focal_px=700.0, front_focal_px=700.0, fps=30.0, side_camera_height_m=1.05)
    return (
        StudioCase("ib_bandai_normal", bvh="bandai_walk/dataset-2_walk_normal_001.bvh", studio=cam()),
        StudioCase("ib_bandai_elderly", scale=0.95, bvh="bandai_walk/dataset-2_walk_elderly_001.bvh", studio=cam()),
        StudioCase("ib_bandai_active", scale=1.08, bvh="bandai_walk/dataset-2_walk_active_001.bvh", studio=far),
        StudioCase("ib_xia_neutral", bvh="xia_walk/neutral_01_000.bvh", studio=cam()),
        StudioCase("ib_xia_old", bvh="xia_walk/old_13_000.bvh", studio=cam(side_on_walker_left=False)),
        StudioCase("ib_average", motion={"average": 1.0}, studio=cam()),
        StudioCase("ib_stoop", scale=0.97, motion={"stoop_large": 0.8, "average": 0.2}, studio=far),
        StudioCase("ib_arms_left_big", scale=1.04, motion={"arm_swing_large": 0.5, "average": 0.5},
                   asymmetry={"arm_front_L": 1.4, "arm_back_L": 1.4, "arm_front_R": 0.7, "arm_back_R": 0.7},
                   studio=cam()),
        StudioCase("ib_stride_small", scale=1.1, motion={"stride_small": 0.7, "stoop_small": 0.3}, period_s=1.2,
                   studio=cam(side_on_walker_left=False)),
    )


INDEPENDENT_CASES = tuple(dataclasses.replace(c, independent=True, group="mocap" if c.bvh else "model")
                          for c in _independent_cases())
ALL_CASES = CASES + INDEPENDENT_CASES
QUICK_CASES = tuple(c for c in ALL_CASES if c.name in ("default", "arms_left_big", "bandai_normal",
                                                       "ib_bandai_normal", "ib_average", "ib_xia_old"))
# What an independent-body render runs beyond the studio (blend_assets/), and its shared data.
INDEPENDENT_SOURCES = ("factory/independent_body.py", "makehuman_rig.py", "bone_map.py",
                       "bone_maps/makehuman_game_engine.json", "retarget.py", "bvh.py", "_action_api.py")
INDEPENDENT_DATA = ("makehuman_rigs/base.obj.gz", "makehuman_rigs/rig.game_engine.json.gz",
                    "makehuman_rigs/weights.game_engine.json.gz")


# =============================================================================================
# Rendering (cached)
# =============================================================================================

def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def source_digest(path: Path) -> bytes:
    """Digest of what a file does: Python code without docstrings, comments and layout
    (its AST), other files byte for byte; ``b"-"`` for a missing file.

    So editing documentation does not throw away half an hour of renders.
    """
    if not path.exists():
        return b"-"
    if path.suffix != ".py":
        return hashlib.sha256(path.read_bytes()).digest()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree).encode()).digest()


def case_key(case: StudioCase) -> str:
    """Hash of everything the render depends on (12 hex digits)."""
    digest = hashlib.sha256()
    digest.update(json.dumps({"case": case.to_dict(), "version": RENDER_VERSION}, sort_keys=True).encode())
    for name in GENERATOR_SOURCES + (MOCAP_SOURCES if case.bvh else ()) + (INDEPENDENT_SOURCES if case.independent
                                                                          else ()):
        digest.update(name.encode() + source_digest(ROOT / "blend_assets" / name))
    if case.bvh:
        digest.update(_file_digest(SHARED_DATA / case.bvh).encode())
    if case.independent:   # its render also writes the scene truth, over these bands
        digest.update(json.dumps(measurement_bands(), sort_keys=True).encode())
        for name in INDEPENDENT_DATA:
            path = SHARED_DATA / name
            digest.update(_file_digest(path).encode() if path.is_file() else b"-")
    return digest.hexdigest()[:12]


def case_dir(case: StudioCase, *, work: Path | None = None) -> Path:
    return (WORK if work is None else work) / f"{case.name}-{case_key(case)}"


def is_rendered(folder: Path) -> bool:
    if not all((folder / name).is_file() for name in ("side.mp4", "camera.json", "truth.json", "extra.json",
                                                      "case.json")):
        return False
    try:
        side_only = bool(json.loads((folder / "case.json").read_text()).get("side_only"))
    except ValueError:   # a case.json cut short: render again
        return False
    return side_only or (folder / "front.mp4").is_file()


_WORKER = ("import sys; sys.path.insert(0, sys.argv[1]); "
           "from benchmarks.bench_accuracy import _worker; sys.exit(_worker(sys.argv[2]))")


def _run_worker(worker_code: str, params: dict, folder: Path, *, log_name: str = "render.log") -> None:
    """Run a bpy worker in its own process; raise with the log's tail if it fails.

    A worker killed by a signal is run once more: Blender 5.0's video writer has aborted
    with a heap error ("free(): corrupted unsorted chunks") once in some forty renders here,
    and the same render then went through, bit for bit the same as a later one.
    """
    folder.mkdir(parents=True, exist_ok=True)
    params_path = folder / "params.json"
    params_path.write_text(json.dumps(params, indent=1))
    for attempt in range(2):
        with open(folder / log_name, "w", encoding="utf-8") as log:
            code = subprocess.call([sys.executable, "-c", worker_code, str(ROOT), str(params_path)],
                                   stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        if code >= 0:
            break
        (folder / f"crashed-{attempt + 1}.log").write_bytes((folder / log_name).read_bytes())
    if code != 0:
        tail = (folder / log_name).read_text(encoding="utf-8", errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"render worker failed (exit {code}) in {folder}: " + " | ".join(tail))


def jobs() -> int:
    """Renders at a time: ``GAIT_BENCH_JOBS``, default one more than the cores this process may
    use.  A Workbench render does not keep its cores busy all the time: on 2 cores, 6 renders
    took 234 s two at a time and 217 s three at a time."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, int(os.environ.get("GAIT_BENCH_JOBS", str(cores + 1))))


def prune(work: Path, keep) -> list[str]:
    """Delete cached ``<name>-<key>`` folders under ``work`` of the kept names whose key is stale.

    ``keep``: the current folders.  Folders of other names are left alone.
    """
    import re
    import shutil

    keep = {Path(k) for k in keep}
    names = {k.name.rsplit("-", 1)[0] for k in keep}
    removed = []
    for folder in work.iterdir() if work.is_dir() else ():
        name, _, key = folder.name.rpartition("-")
        if folder.is_dir() and name in names and re.fullmatch(r"[0-9a-f]{12}", key) and folder not in keep:
            shutil.rmtree(folder)
            removed.append(folder.name)
    return removed


def render_cost(case: StudioCase) -> float:
    """A case's render time, relative: frames a second, views, and the whole crossing or not."""
    return case.fps * (1 if case.side_only else 2) * (1.3 if case.full_crossing else 1.0)


def ensure_renders(cases, *, log=print, work: Path | None = None) -> dict[str, Path]:
    """Render the cases that are not in the cache yet; ``{case name: folder}``.

    A case whose render fails is left out (the error is logged and kept in ``failed.txt``).
    ``work``: the cache folder (default :data:`WORK`); older renders of these cases' names
    in it (stale keys) are deleted.
    """
    work = WORK if work is None else work
    folders = {case.name: case_dir(case, work=work) for case in cases}
    # The longest renders first, so that none is left running alone at the end.
    missing = sorted((case for case in cases if not is_rendered(folders[case.name])), key=render_cost, reverse=True)
    if missing:
        log(f"  rendering {len(missing)} studio case(s), {jobs()} at a time: "
            + ", ".join(c.name for c in missing))

    def render(case):
        folder = folders[case.name]
        started = time.perf_counter()
        try:
            _run_worker(_WORKER, {"case": case.to_dict(), "out_dir": str(folder)}, folder)
        except RuntimeError as error:
            (folder / "failed.txt").write_text(str(error))
            log(f"  {case.name}: {error}")
            return
        log(f"  {case.name}: rendered in {time.perf_counter() - started:.0f} s")

    with ThreadPoolExecutor(max_workers=jobs()) as pool:
        list(pool.map(render, missing))
    prune(work, folders.values())   # renders of an older generator are never used again
    return {name: folder for name, folder in folders.items() if is_rendered(folder)}


def frames_in_view(config, speed_m_per_s: float) -> int | None:
    """Frames in which the walker's whole body can be inside the side view, plus a margin.

    The root must be within the half width of the view less half a body length (about
    0.35 m mid-stride); other frames are cut by the picture's border and are not used by
    the measurement anyway.  None when that is more than the studio's own crossing.
    """
    half_width_m = config.width_px / 2 / config.side_focal_px * config.side_distance_m
    span_m = 2 * half_width_m - 0.2
    if span_m >= config.section_length_m + 2 * config.view_margin_m:
        return None
    return int(math.ceil(span_m / max(speed_m_per_s, 0.2) * config.fps)) + 4


def empty_studio_scene(studio_overrides: dict):
    """An empty scene keyed at the studio's own frame rate (no time remapping); returns
    ``(scene, StudioConfig)``."""
    import bpy

    from blend_assets.factory.studio_config import StudioConfig

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    overrides = dict(studio_overrides)
    fps = float(overrides.get("fps", 30.0))
    config = StudioConfig(**{**overrides, "fps": fps, "animation_fps": fps})
    whole = max(1, int(math.ceil(fps - 1e-9)))
    scene.render.fps, scene.render.fps_base = whole, whole / fps
    return scene, config


def _build_case_character(case: dict):
    """The case's character and walk in the current (empty) scene: ``rig, body, config, info``."""
    import bpy

    from blend_assets import character, motion

    scene, config = empty_studio_scene(case["studio"])
    fps = config.fps
    rig, body = character.build_character()
    if case["body"]:
        character.apply_body_rates(rig, body, case["body"])
    info = {}
    if case["bvh"]:
        from blend_assets import retarget   # (only mocap cases' render keys include it)

        action, _walk = retarget.retarget_bvh(rig, SHARED_DATA / case["bvh"], fps=fps,
                                              min_length_m=LOOP_LENGTH_M / case["scale"])
        info["retarget"] = json.loads(action["gait_retarget_json"])
    else:
        action = motion.mix_walk_actions(rig, case["motion"], name="gait.bench", cycles=14,
                                         period_s=case["period_s"], fps=fps, speed_scale=case["speed_scale"],
                                         asymmetry=case["asymmetry"] or None)
        motion.assign_action(rig, action)
    info.update(action_speed_m_per_s=float(action["gait_speed_mps"]) * case["scale"],
                action_skate_m=float(action.get("gait_skate_m", 0.0)) * case["scale"])
    if "gait_stride_m" in action:
        info["action_stride_m"] = float(action["gait_stride_m"]) * case["scale"]
    elif (info.get("retarget") or {}).get("period_s"):
        info["action_stride_m"] = info["action_speed_m_per_s"] * float(info["retarget"]["period_s"])
    if case["scale"] != 1.0:
        rig.scale = (case["scale"],) * 3
        bpy.context.view_layer.update()
    return rig, body, config, info


def started_later(config, strides: float, *, stride_m: float):
    """``config`` with a run-up ``strides`` strides longer: the same walk reaches every point of the
    section that much later in its cycle (another walk of the same person)."""
    return dataclasses.replace(config, acceleration_m=config.acceleration_m + strides * stride_m)


def _independent_walk(case: dict) -> dict:
    """``independent_body.prepare`` / ``render_case`` arguments of an independent-body case."""
    return {"bvh": SHARED_DATA / case["bvh"] if case["bvh"] else None,
            "motion": None if case["bvh"] else case["motion"], "studio": case["studio"], "scale": case["scale"],
            "period_s": case["period_s"], "speed_scale": case["speed_scale"], "asymmetry": case["asymmetry"] or None}


def _independent_worker(case: dict, out: Path) -> int:
    """Render an independent-body case and write its scene truth (every video frame)."""
    import bpy

    from blend_assets.factory import independent_body

    started = time.perf_counter()
    views = ("side",) if case.get("side_only") else ("side", "front")
    done = independent_body.render_case(out, frames=None if case["full_crossing"] else "in_view", views=views,
                                        **_independent_walk(case))
    truth = done["render"]["truth"]
    scene = independent_body.scene_truth(done["built"], truth, bands=measurement_bands(), version=TRUTH_VERSION)
    (out / truth_file()).write_text(json.dumps(scene) + "\n")
    walk = done["drive"]
    info = {"action_speed_m_per_s": walk["speed_m_per_s"], "leg_scale": walk["transfer"].leg_scale,
            "transfer_skate_m": walk["transfer"].skate_m, "retarget": walk["retarget"],
            "render_timing": done["render"]["timing"], "worker_s": time.perf_counter() - started,
            "blender": bpy.app.version_string}
    (out / "extra.json").write_text(json.dumps(info, indent=1, default=float) + "\n")
    (out / "case.json").write_text(json.dumps(case, indent=1) + "\n")
    return 0


def _worker(params_path) -> int:
    """Render one case (runs in its own process, with bpy)."""
    params = json.loads(Path(params_path).read_text())
    case = params["case"]
    out = Path(params["out_dir"])
    if case.get("independent"):
        return _independent_worker(case, out)
    import bpy

    from blend_assets.factory import studio

    started = time.perf_counter()
    rig, _body, config, info = _build_case_character(case)
    frames = None if case["full_crossing"] else frames_in_view(config, info["action_speed_m_per_s"])
    offset_strides = float(case.get("start_offset_strides", 0.0))
    if offset_strides:
        if "action_stride_m" not in info:
            raise RuntimeError(f"case {case['name']}: the walk's stride is unknown, cannot offset its start")
        config = started_later(config, offset_strides, stride_m=info["action_stride_m"])
    views = ("side",) if case.get("side_only") else ("side", "front")
    result = studio.render_walk(out, character=rig, config=config, frames=frames, views=views)
    info.update(frames_requested=frames, render_timing=result["timing"],
                worker_s=time.perf_counter() - started, blender=bpy.app.version_string)
    (out / "extra.json").write_text(json.dumps(info, indent=1) + "\n")
    (out / "case.json").write_text(json.dumps(case, indent=1) + "\n")
    return 0


# ----- the scene's truth (a second cache layer: no rendering) -------------------------------
TRUTH_VERSION = 3


def measurement_bands() -> dict[str, tuple[float, float]]:
    """The rows (fractions of the height below the top) gait_core measures width and thickness in.

    The truth at the measurement's frames is taken over the same rows, so the comparison
    isolates the pixels from the choice of rows (which the rest-body truth judges).
    """
    from gait_core import static_features as sf

    abdomen = tuple(getattr(sf, "ABDOMEN_BAND", (0.33, 0.55)))
    return {"width": abdomen, "thickness": tuple(getattr(sf, "THICKNESS_BAND", abdomen))}


def truth_file() -> str:
    bands = json.dumps(measurement_bands(), sort_keys=True)
    return f"scene_truth_v{TRUTH_VERSION}-{hashlib.sha256(bands.encode()).hexdigest()[:8]}.json"


_TRUTH_WORKER = ("import sys; sys.path.insert(0, sys.argv[1]); "
                 "from benchmarks.bench_accuracy import _truth_worker; sys.exit(_truth_worker(sys.argv[2]))")


def _sagittal_deg(vec, *, down: bool):
    """Angle of ``vec (..., 3)`` from the vertical in the walking plane (toward -Y = forward +)."""
    return np.degrees(np.arctan2(-vec[..., 1], -vec[..., 2] if down else vec[..., 2]))


def _section_frames(truth: dict, n_frames: int) -> np.ndarray:
    """Video frames of the 4 m section (all frames when the section is not known)."""
    lo = max(0, int(math.floor(truth["section_entry_frame"] or 0)))
    hi = min(n_frames - 1, int(math.ceil(truth["section_exit_frame"] or n_frames - 1)))
    return np.arange(lo, hi + 1) if hi - lo >= 10 else np.arange(n_frames)


def _arm_mean_frames(truth: dict, arm_deg: dict) -> list[int]:
    """The 4 section frames where both arms pass their median angle: the frames the method's
    arm SSPs stand for (the posed-mesh width and thickness truth of ``width_posed_m``)."""
    arms = [np.asarray(arm_deg[side]) for side in ("left", "right")]
    section = _section_frames(truth, len(arms[0]))
    off_mean = sum(np.abs(a[section] - np.median(a[section])) for a in arms)
    return [int(f) for f in section[np.argsort(off_mean)[:4]]]


def frames_used(measurement) -> list[int]:
    """The video frames whose posed mesh the truth of a measurement needs: its side arm SSPs
    (thickness), leg SSPs (height) and front SSPs (width)."""
    side, front = measurement.side, measurement.front
    frames = set()
    if side is not None:
        frames.update(side.arm_ssp_source, side.leg_ssp_source)
    if front is not None:
        frames.update(front.ssp_source)
    return sorted(int(f) for f in frames)


def _truth_worker(params_path) -> int:
    """The scene's truth (own process): per video frame the bone angles; the posed mesh
    (height, abdomen-band widths) at the frames asked for; the mesh in its rest pose.

    The posed mesh costs ~70 ms a frame (its sections), the bones a fraction of a
    millisecond, so the mesh is measured only where a comparison reads it; a truth file
    that exists already gains the frames it lacks."""
    params = json.loads(Path(params_path).read_text())
    folder = Path(params["out_dir"])
    import bpy

    from blend_assets import character

    truth = json.loads((folder / "truth.json").read_text())
    path = folder / params["truth_file"]
    bands = params["bands"]
    if params["case"].get("independent"):   # (its render wrote it; here only if the bands changed)
        from blend_assets.factory import independent_body

        built, _walk, _config = independent_body.prepare(**_independent_walk(params["case"]))
        path.write_text(json.dumps(independent_body.scene_truth(built, truth, bands=bands,
                                                                version=TRUTH_VERSION)) + "\n")
        return 0
    rig, body, _config, _info = _build_case_character(params["case"])
    scene = bpy.context.scene
    first, n = int(truth["first_scene_frame"]), int(truth["n_frames"])
    out = _read_truth(path)
    if out is None:
        names = ("hips", "neck", "upper_arm.L", "hand.L", "upper_arm.R", "hand.R")
        heads = np.zeros((n, len(names), 3))
        for i in range(n):
            scene.frame_set(first + i)
            world = rig.matrix_world
            for j, name in enumerate(names):
                heads[i, j] = tuple(world @ rig.pose.bones[name].head)
        trunk = _sagittal_deg(heads[:, 1] - heads[:, 0], down=False)
        arms = {side: _sagittal_deg(heads[:, 3 + 2 * k] - heads[:, 2 + 2 * k], down=True) - trunk
                for k, side in enumerate(("left", "right"))}
        out = {"version": TRUTH_VERSION, "bands": bands, "first_scene_frame": first, "n_frames": n,
               "per_frame": {"trunk_lean_deg": trunk.tolist(), "arm_deg": {s: a.tolist() for s, a in arms.items()}},
               "mesh_at_frame": {}}
    wanted = set(params["frames"]) | set(_arm_mean_frames(truth, out["per_frame"]["arm_deg"]))
    mesh = out["mesh_at_frame"]
    for i in sorted(f for f in wanted if 0 <= f < n and str(f) not in mesh):
        scene.frame_set(first + i)
        wide = character.measure_mesh(body, band=tuple(bands["width"]))
        side = wide if bands["thickness"] == bands["width"] else \
            character.measure_mesh(body, band=tuple(bands["thickness"]))
        mesh[str(i)] = {"height_m": wide["height_m"], "width_m": wide["width_m"], "thickness_m": side["thickness_m"]}
    if "mesh_rest" not in out:
        rig.data.pose_position = "REST"
        bpy.context.view_layer.update()
        rest = character.measure_mesh(body)
        out["mesh_rest"] = {k: rest[k] for k in ("height_m", "width_m", "thickness_m", "width_extent_m",
                                                  "thickness_extent_m")}
    partial = path.with_suffix(".partial")   # a worker killed while writing leaves no half file
    partial.write_text(json.dumps(out) + "\n")
    partial.replace(path)
    for stale in folder.glob("scene_truth_v*.json"):   # other versions or bands: never read again
        if stale != path:
            stale.unlink()
    return 0


def _read_truth(path: Path) -> dict | None:
    """A scene-truth file's contents; None if it is missing or unreadable (computed again)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _truth_lacks(folder: Path, frames) -> bool:
    """The case's truth file is missing, or lacks the posed mesh at some of ``frames``."""
    scene = _read_truth(folder / truth_file())
    if scene is None:
        return True
    return any(str(f) not in scene["mesh_at_frame"] for f in frames if 0 <= f < scene["n_frames"])


def ensure_truth(cases, folders, *, frames=None, log=print) -> None:
    """Compute the scene truth of rendered cases that lack it, or lack the posed mesh at
    ``frames[case name]`` (video frames; see :func:`frames_used`)."""
    name, bands = truth_file(), measurement_bands()
    frames = frames or {}
    missing = [c for c in cases if c.name in folders and _truth_lacks(folders[c.name], frames.get(c.name, ()))]
    if missing:
        log(f"  scene truth for {len(missing)} case(s)")

    def work(case):
        folder = folders[case.name]
        try:
            _run_worker(_TRUTH_WORKER, {"case": case.to_dict(), "out_dir": str(folder), "bands": bands,
                                        "truth_file": name, "frames": list(frames.get(case.name, ()))},
                        folder, log_name="truth.log")
        except RuntimeError as error:
            log(f"  {case.name}: {error}")

    with ThreadPoolExecutor(max_workers=jobs()) as pool:
        list(pool.map(work, missing))


# =============================================================================================
# Measuring and comparing
# =============================================================================================

def _mesh_mean(scene: dict, key: str, frames) -> float | None:
    """Mean posed-mesh ``key`` over video ``frames`` (those outside the video are skipped)."""
    frames = [int(f) for f in frames if 0 <= int(f) < scene["n_frames"]]
    mesh = scene["mesh_at_frame"]
    lacking = [f for f in frames if str(f) not in mesh]
    if lacking:
        raise RuntimeError(f"the scene truth has no posed mesh at frame(s) {lacking}: "
                           "ensure_truth(..., frames=...) computes it")
    return float(np.mean([mesh[str(f)][key] for f in frames])) if frames else None


def load_truth(folder: Path, measurement=None) -> dict:
    """The case's truth: the studio's ``truth.json`` and the scene's truth (:func:`ensure_truth`).

    With ``measurement``, the posed-mesh values are also taken at exactly the frames the
    measurement used (side arm SSPs for thickness, front SSPs for width, leg SSPs for height);
    the truth must have been computed for them (``ensure_truth(..., frames=...)``).
    """
    truth = json.loads((folder / "truth.json").read_text())
    scene = json.loads((folder / truth_file()).read_text())
    per = scene["per_frame"]
    section = _section_frames(truth, scene["n_frames"])
    trunk = np.asarray(per["trunk_lean_deg"])
    arms = {side: np.asarray(per["arm_deg"][side]) for side in ("left", "right")}
    arm_mean_frames = _arm_mean_frames(truth, per["arm_deg"])
    left, right = truth["left_heel_strike_frames"], truth["right_heel_strike_frames"]
    leg_phase = None
    if truth.get("period_frames") and left and right:
        # Left swing (right strike -> next left strike) minus right swing (left -> next right).
        l_swing = [f - max(r for r in right if r < f) for f in left if any(r < f for r in right)]
        r_swing = [f - max(x for x in left if x < f) for f in right if any(x < f for x in left)]
        if l_swing and r_swing:
            leg_phase = float(np.mean(l_swing) - np.mean(r_swing))
    out = {
        "height_m": scene["mesh_rest"]["height_m"], "width_m": scene["mesh_rest"]["width_m"],
        "thickness_m": scene["mesh_rest"]["thickness_m"],
        "width_posed_m": _mesh_mean(scene, "width_m", arm_mean_frames),
        "thickness_posed_m": _mesh_mean(scene, "thickness_m", arm_mean_frames),
        "speed_m_per_s": truth["speed_m_per_s"], "step_length_m": truth["step_length_m"],
        "gait_period_frames": truth["period_frames"], "gait_period_s": truth["period_s"],
        "cadence_steps_per_min": truth["cadence_steps_per_min"],
        "trunk_lean_deg": float(trunk[section].mean()),
        **{f"arm_swing_{side}_deg": float(np.percentile(a[section], 98) - np.percentile(a[section], 2))
           for side, a in arms.items()},
        "leg_phase_asymmetry_frames": leg_phase, "direction": truth["direction"],
        "fps": truth["fps"], "n_frames": scene["n_frames"], "max_top_z_m": truth["max_top_z_m"],
    }
    if measurement is not None:
        side, front = measurement.side, measurement.front
        out["thickness_at_frames_m"] = _mesh_mean(scene, "thickness_m", side.arm_ssp_source) if side else None
        out["height_at_frames_m"] = _mesh_mean(scene, "height_m", side.leg_ssp_source) if side else None
        out["width_at_frames_m"] = _mesh_mean(scene, "width_m", front.ssp_source) if front else None
        out["frames_used"] = {"leg_ssp": side.leg_ssp_source if side else [],
                              "arm_ssp": side.arm_ssp_source if side else [],
                              "front_ssp": front.ssp_source if front else []}
    return out


def measure_folder(folder: Path, *, sheet: Path | None = None):
    """``gait_core.measure_walk`` on a studio folder (its front view too, when it was rendered);
    returns the Measurement (or raises)."""
    from gait_core import CameraSetup
    from gait_core.pipeline import measure_walk

    front = folder / "front.mp4"
    result = measure_walk(side=folder / "side.mp4", front=front if front.is_file() else None,
                          camera=CameraSetup.load(folder / "camera.json"))
    if sheet is not None:
        from gait_core.sheet import save_sheet

        sheet.parent.mkdir(parents=True, exist_ok=True)
        save_sheet(result, sheet, force=True)
    return result


def _swing(f, side):
    a, b = getattr(f, f"arm_swing_front_{side}"), getattr(f, f"arm_swing_back_{side}")
    return None if a is None or b is None else a + b


def measured_values(features) -> dict:
    f = features
    return {"height_m": f.height_m, "width_m": f.width_m, "thickness_m": f.thickness_m,
            "speed_m_per_s": f.speed_m_per_s, "step_length_m": f.step_length_m,
            "gait_period_frames": f.gait_period_frames, "gait_period_s": f.gait_period_s,
            "cadence_steps_per_min": f.cadence_steps_per_min, "stoop_back_slope_deg": f.stoop_back_slope_deg,
            "stoop_back_curvature": f.stoop_back_curvature,
            "arm_swing_left": _swing(f, "left"), "arm_swing_right": _swing(f, "right"),
            "arm_swing_front_left": f.arm_swing_front_left, "arm_swing_back_left": f.arm_swing_back_left,
            "arm_swing_front_right": f.arm_swing_front_right, "arm_swing_back_right": f.arm_swing_back_right,
            "leg_phase_asymmetry_frames": f.leg_phase_asymmetry_frames,
            "trunk_lean_deg": getattr(f, "trunk_lean_deg", None),   # (a feature gait_core is gaining)
            "direction": f.walking_direction_side, "warnings": list(f.warnings)}


def _rel(measured, truth):
    return None if measured is None or truth is None else 100.0 * (measured / truth - 1.0)


def errors_of(measured: dict, truth: dict) -> dict:
    """Signed errors per feature (cm, %, frames)."""
    def diff(key, scale=1.0):
        m, t = measured.get(key), truth.get(key)
        return None if m is None or t is None else scale * (m - t)

    return {"height_cm": diff("height_m", 100.0), "speed_pct": _rel(measured["speed_m_per_s"], truth["speed_m_per_s"]),
            "step_length_pct": _rel(measured["step_length_m"], truth["step_length_m"]),
            "period_frames": diff("gait_period_frames"),
            "cadence_pct": _rel(measured["cadence_steps_per_min"], truth["cadence_steps_per_min"]),
            "width_pct": _rel(measured["width_m"], truth["width_m"]),
            "thickness_pct": _rel(measured["thickness_m"], truth["thickness_m"]),
            "width_posed_pct": _rel(measured["width_m"], truth["width_posed_m"]),
            "thickness_posed_pct": _rel(measured["thickness_m"], truth["thickness_posed_m"]),
            "width_frames_pct": _rel(measured["width_m"], truth.get("width_at_frames_m")),
            "thickness_frames_pct": _rel(measured["thickness_m"], truth.get("thickness_at_frames_m")),
            "height_frames_cm": None if measured["height_m"] is None or truth.get("height_at_frames_m") is None
            else 100.0 * (measured["height_m"] - truth["height_at_frames_m"]),
            "direction_ok": bool(measured["direction"] == truth["direction"])}


def evaluate(cases, folders, *, log=print) -> list[dict]:
    """Measure every rendered case, then compare with the scene truth at the frames measured
    (computed here where it is missing)."""
    rows, results = [], {}
    for case in cases:
        folder = folders.get(case.name)
        row = {"case": case.name, "group": case.group, "independent": case.independent, "describe": case.describe(),
               "params": case.to_dict()}
        rows.append(row)
        if folder is None:
            failed = case_dir(case) / "failed.txt"
            row["error"] = failed.read_text() if failed.exists() else "not rendered"
            continue
        started = time.perf_counter()
        try:
            results[case.name] = measure_folder(folder, sheet=SHEETS / "accuracy" / f"{case.name}.png")
        except Exception as error:  # a failing measurement is a result, not a crash
            row["error"] = f"{type(error).__name__}: {error}"
            log(f"  {case.name}: measurement failed: {row['error']}")
            continue
        row["measure_s"] = time.perf_counter() - started
    measured = [c for c in cases if c.name in folders]
    ensure_truth(measured, folders, frames={name: frames_used(r) for name, r in results.items()}, log=log)
    for case, row in zip(cases, rows):
        folder = folders.get(case.name)
        if folder is None:
            continue
        if not (folder / truth_file()).is_file():
            row["error"] = "scene truth missing (see truth.log)"
            continue
        result = results.get(case.name)
        truth = row["truth"] = load_truth(folder, result)
        if result is None:
            continue
        if not case.bvh and truth["gait_period_frames"]:
            # A mix's leg phase is known exactly (gait_kinematics.ASYMMETRY_KEYS: the left foot
            # takes 0.5 + leg_phase of the cycle from DSP to DSP, the right 0.5 - leg_phase);
            # heel strikes found on whole frames would quantize it to a frame or two.
            truth["leg_phase_from_strikes_frames"] = truth["leg_phase_asymmetry_frames"]
            truth["leg_phase_asymmetry_frames"] = 2.0 * case.asymmetry.get("leg_phase", 0.0) * \
                truth["gait_period_frames"]
        row["measured"] = measured_values(result.features)
        row["errors"] = errors_of(row["measured"], truth)
    return rows


def _spearman(x, y):
    from scipy.stats import spearmanr

    pairs = [(a, b) for a, b in zip(x, y) if a is not None and b is not None]
    if len(pairs) < 3:
        return None, len(pairs)
    value = spearmanr([p[0] for p in pairs], [p[1] for p in pairs]).statistic
    return (None if not np.isfinite(value) else float(value)), len(pairs)


def _concordance(measured, truth, *, min_gap: float) -> dict:
    """Share of case pairs ordered alike by measurement and truth, among pairs whose truth
    differs by at least ``min_gap`` (ties and near-ties in the truth say nothing about order)."""
    pairs = [(m, t) for m, t in zip(measured, truth) if m is not None and t is not None]
    judged = right = 0
    for i in range(len(pairs)):
        for j in range(i + 1, len(pairs)):
            dt = pairs[j][1] - pairs[i][1]
            if abs(dt) >= min_gap:
                judged += 1
                right += (pairs[j][0] - pairs[i][0]) * dt > 0
    return {"pairs": judged, "share": right / judged if judged else None, "min_gap": min_gap}


def summarize(rows: list[dict], *, groups=None, independent: bool = False) -> dict:
    """MAE, worst case, rank correlations and asymmetry sign accuracy over measured rows (our
    character's, or with ``independent`` the independent body's)."""
    rows = [r for r in rows if bool(r.get("independent")) == independent]
    ok = [r for r in rows if "errors" in r and (groups is None or r["group"] in groups)]
    out = {"cases": len(ok), "failed": [r["case"] for r in rows if "error" in r
                                        and (groups is None or r["group"] in groups)]}
    for key in ("height_cm", "height_frames_cm", "speed_pct", "step_length_pct", "period_frames", "cadence_pct",
                "width_pct", "thickness_pct", "width_posed_pct", "thickness_posed_pct", "width_frames_pct",
                "thickness_frames_pct"):
        values = [(abs(r["errors"][key]), r["case"], r["errors"][key]) for r in ok if r["errors"][key] is not None]
        missing = [r["case"] for r in ok if r["errors"][key] is None]
        if values:
            worst = max(values)
            out[key] = {"mae": float(np.mean([v[0] for v in values])), "worst": worst[2], "worst_case": worst[1],
                        "bias": float(np.mean([v[2] for v in values])), "n": len(values), "missing": missing}
        else:
            out[key] = {"mae": None, "n": 0, "missing": missing}
    out["direction_ok"] = sum(1 for r in ok if r["errors"]["direction_ok"])
    # Ordinal features.
    arm_m = [r["measured"][f"arm_swing_{s}"] for r in ok for s in ("left", "right")]
    arm_t = [r["truth"][f"arm_swing_{s}_deg"] for r in ok for s in ("left", "right")]
    out["arm_swing_rank"] = dict(zip(("rho", "n"), _spearman(arm_m, arm_t)))
    out["stoop_rank"] = dict(zip(("rho", "n"), _spearman([r["measured"]["stoop_back_slope_deg"] for r in ok],
                                                         [r["truth"]["trunk_lean_deg"] for r in ok])))
    out["arm_swing_pairs"] = _concordance(arm_m, arm_t, min_gap=5.0)
    out["stoop_pairs"] = _concordance([r["measured"]["stoop_back_slope_deg"] for r in ok],
                                      [r["truth"]["trunk_lean_deg"] for r in ok], min_gap=2.0)
    out["stoop_curvature_rank"] = dict(zip(("rho", "n"), _spearman(
        [r["measured"]["stoop_back_curvature"] for r in ok], [r["truth"]["trunk_lean_deg"] for r in ok])))
    # The measured trunk lean (GaitFeatures.trunk_lean_deg, where gait_core has it) against the bones'.
    lean = [(r["measured"].get("trunk_lean_deg"), r["truth"]["trunk_lean_deg"], r["case"]) for r in ok
            if r["measured"].get("trunk_lean_deg") is not None]
    out["trunk_lean_rank"] = dict(zip(("rho", "n"), _spearman([m for m, _, _ in lean], [t for _, t, _ in lean])))
    if lean:
        errs = [(abs(m - t), c, m - t) for m, t, c in lean]
        worst = max(errs)
        out["trunk_lean_deg"] = {"mae": float(np.mean([e[0] for e in errs])), "bias": float(np.mean([e[2] for e in errs])),
                                 "worst": worst[2], "worst_case": worst[1], "n": len(errs),
                                 "missing": [r["case"] for r in ok if r["measured"].get("trunk_lean_deg") is None]}
    # Asymmetry: arm swing (left - right) / mean, and leg phase (frames / half period).
    arm_cases, leg_cases = [], []
    for r in ok:
        t, m = r["truth"], r["measured"]
        tl, tr = t["arm_swing_left_deg"], t["arm_swing_right_deg"]
        truth_asym = (tl - tr) / ((tl + tr) / 2)
        if abs(truth_asym) >= ASYMMETRY_THRESHOLD:
            ml, mr = m["arm_swing_left"], m["arm_swing_right"]
            measured_asym = None if ml is None or mr is None or ml + mr == 0 else (ml - mr) / ((ml + mr) / 2)
            arm_cases.append({"case": r["case"], "truth": truth_asym, "measured": measured_asym,
                              "sign_ok": bool(measured_asym is not None and np.sign(measured_asym) == np.sign(truth_asym))})
        lp, period = t["leg_phase_asymmetry_frames"], t["gait_period_frames"]
        if lp is not None and period and abs(lp) / (period / 2) >= ASYMMETRY_THRESHOLD:
            mlp = m["leg_phase_asymmetry_frames"]
            leg_cases.append({"case": r["case"], "truth": lp, "measured": mlp,
                              "sign_ok": bool(mlp is not None and np.sign(mlp) == np.sign(lp))})
    for name, items in (("arm_asymmetry", arm_cases), ("leg_asymmetry", leg_cases)):
        out[name] = {"cases": items, "n": len(items),
                     "sign_accuracy": (sum(i["sign_ok"] for i in items) / len(items)) if items else None}
    return out


def available(cases) -> tuple[list, list]:
    """``(cases that can run, names of cases whose shared data (BVH file, MakeHuman body) is missing)``."""
    missing = [c.name for c in cases if (c.bvh and not (SHARED_DATA / c.bvh).is_file())
               or (c.independent and not all((SHARED_DATA / n).is_file() for n in INDEPENDENT_DATA))]
    return [c for c in cases if c.name not in missing], missing


def run(*, quick: bool = False, log=print) -> dict:
    cases, skipped = available(QUICK_CASES if quick else ALL_CASES)
    if skipped:
        log(f"  skipped (shared data missing in {SHARED_DATA}): {', '.join(skipped)}")
    started = time.perf_counter()
    folders = ensure_renders(cases, log=log)
    render_s = time.perf_counter() - started
    rows = evaluate(cases, folders, log=log)
    return {"rows": rows, "summary": summarize(rows), "summary_models": summarize(rows, groups=("model",)),
            "summary_mocap": summarize(rows, groups=("mocap",)),
            "summary_independent": summarize(rows, independent=True),
            "summary_independent_mocap": summarize(rows, groups=("mocap",), independent=True),
            "targets": TARGETS, "render_s": render_s, "quick": quick, "skipped": skipped}


# =============================================================================================
# Report
# =============================================================================================

def _f(value, digits=2, unit=""):
    return "—" if value is None else f"{value:.{digits}f}{unit}"


def _verdict(value, target, *, higher_is_better=False):
    if value is None:
        return "FAIL (not measured)"
    # Spearman's rho of 5 cases is a multiple of 0.05; compare at a precision that does not
    # fail 0.9 for 0.8999999999999999.
    value = round(float(value), 9)
    ok = value >= target if higher_is_better else value <= target
    return "PASS" if ok else "FAIL"


def feature_table(summary: dict) -> list[str]:
    w, t = f"≤ {TARGETS['width_pct']:g} %", f"≤ {TARGETS['thickness_pct']:g} %"
    rows = [("height (body, rest pose)", "height_cm", " cm", f"MAE ≤ {TARGETS['height_cm']:g} cm", TARGETS["height_cm"]),
            ("height vs posed mesh at the measurement's leg SSP frames", "height_frames_cm", " cm", "(diagnostic)", None),
            ("speed", "speed_pct", " %", f"≤ {TARGETS['speed_pct']:g} %", TARGETS["speed_pct"]),
            ("step length", "step_length_pct", " %", f"≤ {TARGETS['step_length_pct']:g} %", TARGETS["step_length_pct"]),
            ("period", "period_frames", " frames", f"≤ {TARGETS['period_frames']:g} frame", TARGETS["period_frames"]),
            ("cadence", "cadence_pct", " %", "(follows period)", None),
            ("width vs posed mesh at the measurement's front SSP frames", "width_frames_pct", " %", w,
             TARGETS["width_pct"]),
            ("width vs the body at rest", "width_pct", " %", w, TARGETS["width_pct"]),
            ("width vs posed mesh, arms at their mean position", "width_posed_pct", " %", "(diagnostic)", None),
            # The measurement counts the trunk only (longest run per row, thinnest tenth of a
            # period); this truth is every pixel at the arm SSPs, arms included.
            ("thickness vs posed mesh at the arm SSP frames, arms included", "thickness_frames_pct", " %",
             "(diagnostic)", None),
            ("thickness vs the body at rest", "thickness_pct", " %", t, TARGETS["thickness_pct"]),
            ("thickness vs posed mesh, arms at their mean position", "thickness_posed_pct", " %", "(diagnostic)",
             None)]
    lines = ["| feature | cases | MAE | mean signed | worst (case) | target | result |",
             "|---|---:|---:|---:|---|---|---|"]
    for label, key, unit, target_text, target in rows:
        s = summary[key]
        if s.get("mae") is None:
            lines.append(f"| {label} | 0 | — | — | — | {target_text} | {'FAIL (not measured)' if target else ''} |")
            continue
        missing = f" (+{len(s['missing'])} not measured)" if s["missing"] else ""
        verdict = "" if target is None else _verdict(s["mae"], target)
        if target is not None and s["missing"]:
            verdict = "FAIL" if verdict == "PASS" else verdict
            verdict += " (some not measured)"
        lines.append(f"| {label} | {s['n']}{missing} | {s['mae']:.2f}{unit} | {s['bias']:+.2f}{unit} | "
                     f"{s['worst']:+.2f}{unit} ({s['worst_case']}) | {target_text} | **{verdict}** |"
                     if verdict else
                     f"| {label} | {s['n']}{missing} | {s['mae']:.2f}{unit} | {s['bias']:+.2f}{unit} | "
                     f"{s['worst']:+.2f}{unit} ({s['worst_case']}) | {target_text} | |")
    arm, stoop, curv = summary["arm_swing_rank"], summary["stoop_rank"], summary["stoop_curvature_rank"]
    lines.append(f"| arm swing (front + back area vs swing angle, both arms) | {arm['n']} | Spearman ρ "
                 f"{_f(arm['rho'])} | | | ρ ≥ {TARGETS['rank']:g} | "
                 f"**{_verdict(arm['rho'], TARGETS['rank'], higher_is_better=True)}** |")
    lines.append(f"| stoop (back slope vs trunk lean) | {stoop['n']} | Spearman ρ {_f(stoop['rho'])} | | | "
                 f"ρ ≥ {TARGETS['rank']:g} | **{_verdict(stoop['rho'], TARGETS['rank'], higher_is_better=True)}** |")
    lines.append(f"| stoop (back curvature vs trunk lean) | {curv['n']} | Spearman ρ {_f(curv['rho'])} | | | "
                 "(diagnostic) | |")
    lean = summary.get("trunk_lean_deg")
    if lean:   # gait_core measures the trunk lean itself
        rank = summary["trunk_lean_rank"]
        lines.append(f"| trunk lean (measured vs posed bones) | {lean['n']} | {lean['mae']:.2f}° | {lean['bias']:+.2f}° | "
                     f"{lean['worst']:+.2f}° ({lean['worst_case']}) | MAE ≤ {TARGETS['trunk_lean_deg']:g}° | "
                     f"**{_verdict(lean['mae'], TARGETS['trunk_lean_deg'])}** |")
        lines.append(f"| trunk lean rank (measured vs posed bones) | {rank['n']} | Spearman ρ {_f(rank['rho'])} | | | "
                     f"ρ ≥ {TARGETS['rank']:g} | **{_verdict(rank['rho'], TARGETS['rank'], higher_is_better=True)}** |")
    for key, label, unit in (("arm_swing_pairs", "arm swing", "°"), ("stoop_pairs", "stoop", "°")):
        c = summary[key]
        share = "—" if c["share"] is None else f"{100 * c['share']:.0f} % of {c['pairs']} pairs"
        lines.append(f"| {label}: pairs in the right order, truth ≥ {c['min_gap']:g}{unit} apart | | {share} | | | "
                     "(diagnostic) | |")
    for key, label in (("arm_asymmetry", "arm-swing asymmetry sign"), ("leg_asymmetry", "leg-phase asymmetry sign")):
        a = summary[key]
        acc = a["sign_accuracy"]
        # A group without an asymmetric case has nothing to judge (not a failed measurement).
        verdict = "no case" if a["n"] == 0 else _verdict(acc, TARGETS["asymmetry_sign"], higher_is_better=True)
        lines.append(f"| {label} (cases ≥ {100 * ASYMMETRY_THRESHOLD:.0f} %) | {a['n']} | "
                     f"{'—' if acc is None else f'{100 * acc:.0f} % right'} | | | ≥ 95 % | **{verdict}** |")
    return lines


def _table_cells(summary: dict) -> dict[str, list[str]]:
    """:func:`feature_table`'s rows by feature: ``[feature, cases, figure, mean signed, worst,
    target, result]``."""
    rows = {}
    for line in feature_table(summary)[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 7:
            rows[cells[0]] = cells
    return rows


def verdicts(results: dict) -> list[dict]:
    """The issue's targets over all cases, as the *All cases* tables judge them (our character;
    the independent body's prefixed so): ``{"target", "figure", "ok"}`` each (for the report's
    *Targets at a glance*)."""
    found = []
    bodies = [("", results["summary"])]
    if (results.get("summary_independent") or {}).get("cases"):
        bodies.append(("independent body: ", results["summary_independent"]))
    for prefix, summary in bodies:
        for cells in _table_cells(summary).values():
            verdict = cells[6].strip("*")
            if verdict.startswith(("PASS", "FAIL")):   # not the diagnostics, nor "no case"
                found.append({"target": f"{prefix}{cells[0]}: {cells[5]}", "figure": cells[2],
                              "ok": verdict.startswith("PASS")})
    return found


def side_by_side(ours: dict, theirs: dict) -> list[str]:
    """Every feature of :func:`feature_table` judged on both bodies, in one table."""
    a, b = _table_cells(ours), _table_cells(theirs)
    lines = ["| feature | target | our character: cases | figure | result | independent body: cases | figure | "
             "result |", "|---|---|---:|---:|---|---:|---:|---|"]
    for label in list(a) + [k for k in b if k not in a]:
        x, y = a.get(label), b.get(label)
        target = (x or y)[5]
        lines.append(f"| {label} | {target} | " + " | ".join(
            " | ".join((c[1], c[2], c[6])) if c else "— | — | " for c in (x, y)) + " |")
    return lines


def markdown(results: dict) -> str:
    rows = results["rows"]
    lines = ["## Accuracy against ground truth (virtual studio, truth from the 3-D scene)", "",
             f"{len(rows)} cases rendered at 640×480 (H.264): heights 1.30–2.00 m (body blends, and a uniform "
             "object scale beyond the shape keys' 1.50–1.90 m), random motion blends, arm and leg asymmetry, both "
             "walking directions, side camera 2.4–4 m, focal length 500–1000 px, 25/30/60 fps, and real walks "
             "(Bandai-Namco, Xia/CMU) retargeted onto the character (`blend_assets/retarget.py`). Truth from the "
             "scene, not the images: `measure_mesh` of the evaluated mesh (height = vertical extent of the rest "
             "pose; width/thickness = mean front/side silhouette width over the abdomen band 0.33–0.55 below the "
             "top, arms included, gaps between arm and trunk not, as the method counts GSV rows) — of the body at "
             "rest, and of the posed mesh in exactly the video frames the measurement used (its front SSPs for "
             "width, side arm SSPs for thickness); the studio's truth.json (speed over the 4 m section, period "
             "from same-foot heel strikes); posed bones (trunk lean, arm swing = 98th − 2nd percentile of the "
             "shoulder→wrist angle relative to the trunk; leg-phase difference from heel strikes for mocap, "
             "`2 × leg_phase × period` as constructed for the mixes). "
             f"Renders cached in `build_tmp/bench/studio/` (this run: {results['render_s']:.0f} s rendering); "
             "measurement sheets in `build_tmp/bench/sheets/accuracy/`.", ""]
    independent = results.get("summary_independent") or {"cases": 0}
    if independent["cases"]:
        lines += ["### Our character and an independent body, side by side", "",
                  "The independent body (`blend_assets/factory/independent_body.py`, `ib_*` cases) shares nothing "
                  "with our character but the studio's code: the MakeHuman base mesh skinned to MPFB's game-engine "
                  "rig (CC0), scaled 0.95–1.10 (1.58–1.83 m), in a loose raspberry shirt with short sleeves, navy "
                  "trousers and dark shoes (copies of its own torso and leg skin pushed out 1.5–6 cm along the "
                  "normals, looser toward the hems), walking the five motion-capture walks and four of our standard "
                  "motions carried over from our skeleton by `retarget.transfer_walk`, filmed by other cameras "
                  "(side 3.0 m / 520 px / 25 fps at 0.95 m height, or 4.2 m / 700 px / 30 fps at 1.05 m; front "
                  "camera 1.2 m high) under Workbench's STUDIO light instead of FLAT. Its truth is its own: rest height and "
                  "abdomen-band widths of the dressed mesh (skin, shirt and trousers together), heel strikes of its "
                  "own heel vertices, trunk lean (pelvis → neck) and arm swing from its own posed bones.", ""]
        lines += side_by_side(results["summary"], independent)
        lines += [""]
    lines += ["### All cases" + (" (our character)" if independent["cases"] else ""), ""]
    lines += feature_table(results["summary"])
    for key, title in (("summary_models", "Standard-motion cases only"), ("summary_mocap", "Motion-capture cases only"),
                       ("summary_independent", "Independent body: all cases"),
                       ("summary_independent_mocap", "Independent body: motion-capture cases only")):
        if (results.get(key) or {"cases": 0})["cases"]:
            lines += ["", f"### {title}", ""] + feature_table(results[key])
    if results.get("skipped"):
        lines += ["", f"Skipped (the motion-capture files in ../shared/data are missing): "
                  f"{', '.join(results['skipped'])}."]
    failed = [r for r in rows if "error" in r]
    if failed:
        lines += ["", "Cases without a measurement (counted as not measured above):", ""]
        lines += [f"- `{r['case']}` ({r['describe']}): {r['error'].splitlines()[0][:300]}" for r in failed]
    lines += ["", "### Per case", "",
              "| case | setting | height m (err cm) | width m: rest / at frames (err % vs rest / frames) | "
              "thickness m: rest / at frames (err %) | speed m/s (err %) | "
              "step m (err %) | period frames (err) | trunk lean ° / stoop ° | arm swing L/R: truth ° / measured |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if "errors" not in r:
            lines.append(f"| {r['case']} | {r['describe']} | failed | | | | | | | |")
            continue
        t, m, e = r["truth"], r["measured"], r["errors"]
        lines.append(
            f"| {r['case']} | {r['describe']} | {_f(t['height_m'], 3)} ({_f(e['height_cm'], 1)}) | "
            f"{_f(t['width_m'], 3)} / {_f(t.get('width_at_frames_m'), 3)} ({_f(e['width_pct'], 1)} / "
            f"{_f(e['width_frames_pct'], 1)}) | {_f(t['thickness_m'], 3)} / {_f(t.get('thickness_at_frames_m'), 3)} "
            f"({_f(e['thickness_pct'], 1)} / {_f(e['thickness_frames_pct'], 1)}) | "
            f"{_f(t['speed_m_per_s'], 3)} ({_f(e['speed_pct'], 1)}) | {_f(t['step_length_m'], 3)} "
            f"({_f(e['step_length_pct'], 1)}) | {_f(t['gait_period_frames'], 2)} ({_f(e['period_frames'], 2)}) | "
            f"{_f(t['trunk_lean_deg'], 1)} / {_f(m['stoop_back_slope_deg'], 1)} | "
            f"{_f(t['arm_swing_left_deg'], 0)}/{_f(t['arm_swing_right_deg'], 0)} / "
            f"{_f(m['arm_swing_left'], 0)}/{_f(m['arm_swing_right'], 0)} |")
    for key, label in (("arm_asymmetry", "Arm-swing asymmetry (left − right) / mean"),
                       ("leg_asymmetry", "Leg-phase asymmetry (left − right swing, frames)")):
        items = results["summary"][key]["cases"] + (independent[key]["cases"] if independent["cases"] else [])
        if items:
            lines += ["", f"{label}:", "", "| case | truth | measured | sign |", "|---|---:|---:|---|"]
            lines += [f"| {i['case']} | {i['truth']:+.2f} | {_f(i['measured'], 2)} | {'right' if i['sign_ok'] else 'WRONG'} |"
                      for i in items]
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    out = run(quick="--quick" in sys.argv)
    print(markdown(out))
