"""Blender side: add-on register time, character build time, preview render time.

Each repeat runs in a fresh Python process with the bpy module (Blender 5.0), so the import
and register times are those of a Blender that has not loaded the add-on yet, and the first
build is the cold one (the bundled ``gait_character.blend`` appended for the first time).
The build gets the measured features of the studio's default walk
(:data:`benchmarks.bench_accuracy.DEFAULT_CASE`) and their solved rates, as in the panel:
``addon.pipeline.solve`` then ``addon.pipeline.build`` (append, body blend, walk mixed and
time-scaled, 4 cycles).  Previews: one 640×480 still and a 30-frame 640×480 video of the walk
(Workbench, the add-on's follow camera).  And the virtual studio's render speed (the
instrument of the accuracy and closed-loop benchmarks and of the asset build): the default
walk's middle frames from both cameras, whole frames against frames rendered through a
window around the walker (``blend_assets.studio.windowed_frames``), side by side in one
process on one core.

Target: build ≤ 2 s.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from . import bench_accuracy as acc

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "blender"
BUILD_TARGET_S = 2.0

_CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
out = {}
started = time.perf_counter()
import bpy
out["import_bpy_s"] = time.perf_counter() - started
bpy.ops.wm.read_homefile(use_empty=True)
started = time.perf_counter()
import addon
out["import_addon_s"] = time.perf_counter() - started
started = time.perf_counter()
addon.register()
out["register_s"] = time.perf_counter() - started
from addon import pipeline
from addon.services import render
features, folder, video = sys.argv[2], sys.argv[3], sys.argv[4] == "video"
started = time.perf_counter()
rates = pipeline.solve(features)
out["solve_s"] = time.perf_counter() - started
builds = []
for k in range(2):
    started = time.perf_counter()
    built = pipeline.build(features, rates, name=f"Bench{k}")
    builds.append(time.perf_counter() - started)
out["build_cold_s"], out["build_warm_s"] = builds
scene = bpy.context.scene
render.add_follow_camera(scene, built.rig)
render.add_preview_stage(scene)
scene.frame_set(int(built.walk["frame_start"]))
started = time.perf_counter()
pipeline.render_preview(folder + "/still.png", width_px=640, height_px=480, overwrite=True)
out["still_s"] = time.perf_counter() - started
if video:
    first = int(built.walk["frame_start"])
    started = time.perf_counter()
    pipeline.render_preview(folder + "/preview.mp4", width_px=640, height_px=480, overwrite=True,
                            frames=(first, first + 29))
    out["video_30_s"] = time.perf_counter() - started
started = time.perf_counter()
addon.unregister()
out["unregister_s"] = time.perf_counter() - started
print("RESULT " + json.dumps(out))
"""


_STUDIO_CHILD = r"""
import json, os, sys, time
if hasattr(os, "sched_setaffinity"):   # per core, as the benchmarks and the asset build run renders
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
sys.path.insert(0, sys.argv[1])
import bpy
from blend_assets.factory import studio
from blend_assets.factory.studio_config import StudioConfig
folder, frames = sys.argv[2], int(sys.argv[3])
walk = {"character": {"motion": {"average": 1.0}}, "config": StudioConfig()}
studio.render_walk(f"{folder}/warm-up", frames=1, windowed=False, **walk)   # compiles the shaders
seconds = {}
for mode in ("whole", "windowed"):
    started = time.perf_counter()
    studio.render_walk(f"{folder}/{mode}", frames=frames, windowed=mode == "windowed", **walk)
    seconds[mode] = time.perf_counter() - started
print("RESULT " + json.dumps({"frames": frames, "views": 2, "seconds": seconds}))
"""
STUDIO_FRAMES = 48


def _child(features: Path, *, video: bool) -> dict:
    return _run_child([_CHILD, str(ROOT), str(features), str(WORK), "video" if video else "still"])


def _run_child(arguments: list[str]) -> dict:
    WORK.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([sys.executable, "-c", *arguments], capture_output=True, text=True, cwd=ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"Blender benchmark process failed (exit {done.returncode}): " + " | ".join(tail))
    return json.loads(lines[-1][len("RESULT "):])


def run(*, quick: bool = False, log=print) -> dict:
    folders = acc.ensure_renders([acc.DEFAULT_CASE], log=log)
    folder = folders.get(acc.DEFAULT_CASE.name)
    if folder is None:
        return {"error": "the default studio walk could not be rendered"}
    features = WORK / "features.json"
    WORK.mkdir(parents=True, exist_ok=True)
    acc.measure_folder(folder).features.save(features, force=True)
    repeats = 1 if quick else 3
    runs = [_child(features, video=(k == 0)) for k in range(repeats)]
    keys = sorted({k for r in runs for k in r})
    studio_speed = _run_child([_STUDIO_CHILD, str(ROOT), str(WORK / "studio"),
                               str(STUDIO_FRAMES // 4 if quick else STUDIO_FRAMES)])
    return {"runs": runs, "median": {k: float(np.median([r[k] for r in runs if k in r])) for k in keys},
            "build_target_s": BUILD_TARGET_S, "studio_render": studio_speed}


def verdicts(results: dict) -> list[dict]:
    """The build-time target (for the report's *Targets at a glance*)."""
    if "error" in results:
        return [{"target": "character build", "figure": f"not run: {results['error']}", "ok": None}]
    build_s = results["median"]["build_cold_s"]
    return [{"target": f"character build (first, in a fresh Blender) ≤ {results['build_target_s']:g} s",
             "figure": f"{build_s:.2f} s", "ok": build_s <= results["build_target_s"]}]


def markdown(results: dict) -> str:
    lines = ["## Blender side: register, build, preview (fresh bpy process each)", ""]
    if "error" in results:
        return "\n".join(lines + [f"Not run: {results['error']}.", ""])
    m, n = results["median"], len(results["runs"])
    build_ok = verdicts(results)[0]["ok"]
    rows = [("import bpy (Blender 5.0 module)", m["import_bpy_s"], ""),
            ("import the add-on package", m["import_addon_s"], ""),
            ("add-on register()", m["register_s"], ""),
            ("solve blend rates (first call, compiles the QP)", m["solve_s"], ""),
            ("build character, first (appends the bundled .blend)", m["build_cold_s"],
             f"≤ {results['build_target_s']:g} s — **{'PASS' if build_ok else 'FAIL'}**"),
            ("build character, second", m["build_warm_s"], ""),
            ("preview still 640×480 (Workbench)", m["still_s"], "")]
    if "video_30_s" in m:
        rows.append(("preview video 640×480, 30 frames", m["video_30_s"], f"{m['video_30_s'] / 30:.3f} s/frame"))
    rows.append(("add-on unregister()", m["unregister_s"], ""))
    lines += [f"Median of {n} run(s) (the video once).", "", "| step | seconds | target / note |", "|---|---:|---|"]
    lines += [f"| {label} | {value:.3f} | {note} |" for label, value, note in rows]
    lines.append("")
    studio_speed = results.get("studio_render")
    if studio_speed:
        count = studio_speed["frames"] * studio_speed["views"]
        seconds = studio_speed["seconds"]
        lines += ["### Virtual studio render (the benchmarks' and the asset build's instrument)", "",
                  f"The default walk's middle {studio_speed['frames']} frames from each camera (640×480, Workbench, "
                  "8 AA samples), each way once in one process on one core (after a warm-up render), as the "
                  "benchmarks and the asset build run renders side by side.", "",
                  "| frames rendered | seconds | per frame |", "|---|---:|---:|",
                  f"| whole | {seconds['whole']:.2f} | {seconds['whole'] / count:.3f} s |",
                  f"| through a window around the walker, pasted on the empty studio | {seconds['windowed']:.2f} | "
                  f"{seconds['windowed'] / count:.3f} s |",
                  f"| speed-up | {seconds['whole'] / seconds['windowed']:.2f} × | |", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    print(markdown(run(quick="--quick" in sys.argv)))
