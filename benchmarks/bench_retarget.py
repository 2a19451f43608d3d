"""Apply Gait on other people's rigs: foot skate, speed per leg length, unmapped bones and time
to apply, per target rig (MakeHuman + MPFB's Mixamo, game-engine and default rigs, Rigify's metarig in
A- and T-pose and its generated rig, an FBX-like centimetre Mixamo armature turned and parented).

Run on its own with ``.venv/bin/python -m benchmarks.bench_retarget`` (prints the table); the
work runs in a fresh bpy process.  Skate is each sole point's horizontal slide while it is
down (from touching the floor, within 5 mm, until 3 cm above it), as Blender evaluates the new
action; the speed figure is the target's pelvis speed over its leg length against the
person's (our rig's), target 1 within 3 %.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKATE_TARGET_M = 0.02
RATIO_TOLERANCE = 0.03
KINDS = ("mixamo", "game_engine", "default", "rigify_A", "rigify_T", "mixamo_fbx", "rigify_generated")

_CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import bpy
from blend_assets import bone_map as bm, gait_kinematics as gk, motion, retarget, skeleton
sys.path.insert(0, sys.argv[1] + "/tests")
import test_apply_gait as t
out = {}
for kind in sys.argv[2].split(","):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.context.scene.render.fps = t.FPS
    source, walk = t._source()
    target, preset = t._target(kind)
    started = time.perf_counter()
    found = bm.detect(target.data.bones.keys())
    result = retarget.transfer_walk(source, walk, target, found.bone_map, name="Bench.gait")
    seconds = time.perf_counter() - started
    frames = np.arange(int(walk.frame_start), int(walk.frame_end) + 1)
    bones = found.bone_map.bones
    floor_z = retarget.rig_height_m(target)[1]
    duration = (frames[-1] - frames[0]) / t.FPS
    motion.assign_action(source, walk)
    sp = t._pelvis_path(source, "hips", frames)
    src = np.linalg.norm((sp[-1] - sp[0])[:2]) / duration / t._leg_length(source, {n: n for n in skeleton.BONE_NAMES})
    tp = t._pelvis_path(target, bones["hips"], frames)
    tgt = np.linalg.norm((tp[-1] - tp[0])[:2]) / duration / t._leg_length(target, bones)
    points = t._sole_points(target, bones, frames, floor_z)
    skate = gk.foot_skate_m(points - np.array([0.0, 0.0, floor_z]), contact_height_m=0.03, touch_height_m=0.005)
    out[kind] = {"preset": found.bone_map.name, "mapped": found.matched, "wanted": found.wanted,
                 "unmapped_ours": found.unmapped_ours, "bones": len(target.data.bones),
                 "follow_parents": len(result.unmapped_target), "seconds": seconds,
                 "skate_m": float(skate), "speed_ratio": float(tgt / src), "leg_scale": result.leg_scale}
print("RESULT " + json.dumps(out))
"""


def run(*, quick: bool = False, log=print) -> dict:
    data = ROOT.parent / "shared" / "data" / "makehuman_rigs"
    if not data.is_dir():
        return {"error": f"{data} is missing"}
    kinds = KINDS[:2] if quick else KINDS
    done = subprocess.run([sys.executable, "-c", _CHILD, str(ROOT), ",".join(kinds)], capture_output=True,
                          text=True, cwd=ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"retarget benchmark process failed (exit {done.returncode}): " + " | ".join(tail))
    return {"rigs": json.loads(lines[-1][len("RESULT "):]), "skate_target_m": SKATE_TARGET_M,
            "ratio_tolerance": RATIO_TOLERANCE}


def verdicts(results: dict) -> list[dict]:
    if "error" in results:
        return [{"target": "Apply Gait foot skate", "figure": f"not run: {results['error']}", "ok": None}]
    rigs = results["rigs"].values()
    worst = max(r["skate_m"] for r in rigs)
    off = max(abs(r["speed_ratio"] - 1.0) for r in rigs)
    return [{"target": f"Apply Gait foot skate ≤ {100 * results['skate_target_m']:g} cm per contact",
             "figure": f"{100 * worst:.2f} cm (worst rig)", "ok": worst <= results["skate_target_m"]},
            {"target": f"Apply Gait speed / leg length within {100 * results['ratio_tolerance']:g} %",
             "figure": f"{100 * off:.2f} % (worst rig)", "ok": off <= results["ratio_tolerance"]}]


def markdown(results: dict) -> str:
    lines = ["## Apply Gait: the walk on other rigs", ""]
    if "error" in results:
        return "\n".join(lines + [f"Not run: {results['error']}.", ""])
    lines += ["| target rig | bone map | our bones mapped | rig bones following parents | foot skate | "
              "speed/leg vs person | time to apply |", "|---|---|---:|---:|---:|---:|---:|"]
    for kind, r in results["rigs"].items():
        lines.append(f"| {kind} | {r['preset']} | {r['mapped']}/{r['wanted']} | {r['follow_parents']}/{r['bones']} | "
                     f"{100 * r['skate_m']:.2f} cm | {r['speed_ratio']:.4f} | {r['seconds']:.2f} s |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(run(quick="--quick" in sys.argv)))
