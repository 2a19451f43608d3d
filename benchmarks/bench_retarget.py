"""Apply Gait on other people's rigs: foot skate, speed per leg length, unmapped bones and time
to apply, per target rig (MakeHuman + MPFB's Mixamo, game-engine and default rigs, Rigify's metarig in
A- and T-pose and its generated rig, an FBX-like centimetre Mixamo armature turned and parented,
our own rig, and the Bandai and CMU (Xia) BVH skeletons as Blender's importer makes them).

Run on its own with ``.venv/bin/python -m benchmarks.bench_retarget`` (prints the tables;
``--quick``: two rigs, no closed loop); the work runs in fresh bpy processes.  The closed loop
renders the MakeHuman human walking the bundled sample's walk in the virtual studio and
measures it like a visitor.  Skate is each sole point's horizontal slide while it is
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
KINDS = ("mixamo", "game_engine", "default", "rigify_A", "rigify_T", "mixamo_fbx", "ours", "bandai_bvh", "cmu_bvh",
         "rigify_generated")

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
    reference = "pose" if kind.endswith("_bvh") else "rest"
    ref = t._reference(target)
    found = bm.detect(target.data.bones.keys())
    floor_z, foot_frames, feet = retarget.rig_height_m(target)[1], None, None
    if reference == "pose":
        foot_frames = retarget.flat_foot_frames(target, found.bone_map)
        here = bpy.context.scene.frame_current
        feet, floor_z = t._flat_feet(target, found.bone_map.bones, foot_frames)
        bpy.context.scene.frame_set(here)
    started = time.perf_counter()
    found = bm.detect(target.data.bones.keys())
    result = retarget.transfer_walk(source, walk, target, found.bone_map, name="Bench.gait", reference=reference,
                                    foot_frames=foot_frames)
    seconds = time.perf_counter() - started
    frames = np.arange(int(walk.frame_start), int(walk.frame_end) + 1)
    bones = found.bone_map.bones
    duration = (frames[-1] - frames[0]) / t.FPS
    motion.assign_action(source, walk)
    sp = t._pelvis_path(source, "hips", frames)
    src = np.linalg.norm((sp[-1] - sp[0])[:2]) / duration / t._leg_length(source, {n: n for n in skeleton.BONE_NAMES})
    tp = t._pelvis_path(target, bones["hips"], frames)
    tgt = np.linalg.norm((tp[-1] - tp[0])[:2]) / duration / t._leg_length(target, bones, ref)
    points = t._sole_points(target, bones, frames, floor_z, ref, feet)
    skate = gk.foot_skate_m(points - np.array([0.0, 0.0, floor_z]), contact_height_m=0.03, touch_height_m=0.005)
    out[kind] = {"preset": found.bone_map.name, "mapped": found.matched, "wanted": found.wanted,
                 "unmapped_ours": found.unmapped_ours, "bones": len(target.data.bones),
                 "follow_parents": len(result.unmapped_target), "seconds": seconds,
                 "skate_m": float(skate), "speed_ratio": float(tgt / src), "leg_scale": result.leg_scale}
print("RESULT " + json.dumps(out))
"""


_LOOP_CHILD = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
import bpy
import addon
from addon import pipeline
from blend_assets import retarget
from blend_assets.makehuman_rig import build_makehuman
from blend_assets.factory import studio
import gait_core
root, work = Path(sys.argv[1]), Path(sys.argv[2])
sample = root / "samples" / "studio_walk"
work.mkdir(parents=True, exist_ok=True)
features = work / "Alice.features.json"
pipeline.measure(sample / "side.mp4", sample / "front.mp4", camera=sample / "camera.json", features_path=features,
                 force=True)
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
addon.register()
bpy.context.scene.render.fps = 30
built = pipeline.build(features, name="Alice", cycles=8)
legs = ("thigh.L", "shin.L", "foot.L", "thigh.R", "shin.R", "foot.R")
ours = retarget._Rig(built.rig)
char_leg = retarget._leg_length(ours.heads_w, {n: ours.index[n] for n in legs})
target, body = build_makehuman("game_engine")
target.data.bones["Root"].name = "root"          # the studio follows a bone called root
applied = pipeline.apply_gait(target)
for obj in list(built):
    bpy.data.objects.remove(obj)
rendered = studio.render_walk(work / "target", character=target)
measured = gait_core.measure_walk(side=rendered["paths"]["side"], front=rendered["paths"]["front"],
                                  camera=gait_core.CameraSetup.load(rendered["paths"]["camera"])).features
mine = retarget._Rig(target)
tgt_leg = retarget._leg_length(mine.heads_w, {n: mine.index[retarget_map] for n, retarget_map in (
    ("thigh.L", "thigh_l"), ("shin.L", "calf_l"), ("foot.L", "foot_l"),
    ("thigh.R", "thigh_r"), ("shin.R", "calf_r"), ("foot.R", "foot_r"))})
keys = ("height_m", "gait_period_s", "speed_m_per_s", "step_length_m", "arm_swing_front_left",
        "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right")
person = gait_core.GaitFeatures.load(features)
print("RESULT " + json.dumps({"person": {k: getattr(person, k) for k in keys},
                              "target": {k: getattr(measured, k) for k in keys},
                              "character_leg_m": char_leg, "target_leg_m": tgt_leg,
                              "summary": applied.summary()}, default=float))
"""


def closed_loop(work=None) -> dict:
    """The MakeHuman game-engine human, given the sample person's walk by Apply Gait, rendered in
    the virtual studio and measured like a visitor (about 2 minutes)."""
    work = Path(work or ROOT / "build_tmp" / "bench_retarget")
    done = subprocess.run([sys.executable, "-c", _LOOP_CHILD, str(ROOT), str(work)], capture_output=True,
                          text=True, cwd=ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"closed-loop process failed (exit {done.returncode}): " + " | ".join(tail))
    r = json.loads(lines[-1][len("RESULT "):])
    p, t = r["person"], r["target"]
    r["ratios"] = {
        "period": t["gait_period_s"] / p["gait_period_s"],
        "speed_per_leg": (t["speed_m_per_s"] / r["target_leg_m"]) / (p["speed_m_per_s"] / r["character_leg_m"]),
        "step_per_leg": (t["step_length_m"] / r["target_leg_m"]) / (p["step_length_m"] / r["character_leg_m"]),
        "height": t["height_m"] / p["height_m"],
        **{k: t[k] / p[k] for k in p if k.startswith("arm_swing")},
    }
    return r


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
    out = {"rigs": json.loads(lines[-1][len("RESULT "):]), "skate_target_m": SKATE_TARGET_M,
           "ratio_tolerance": RATIO_TOLERANCE}
    if not quick:
        out["closed_loop"] = closed_loop()
    return out


def verdicts(results: dict) -> list[dict]:
    if "error" in results:
        return [{"target": "Apply Gait foot skate", "figure": f"not run: {results['error']}", "ok": None}]
    rigs = results["rigs"]
    worst_rig = max(rigs, key=lambda k: rigs[k]["skate_m"])
    worst = rigs[worst_rig]["skate_m"]
    off = max(abs(r["speed_ratio"] - 1.0) for r in rigs.values())
    return [{"target": f"Apply Gait foot skate ≤ {100 * results['skate_target_m']:g} cm per contact",
             "figure": f"{100 * worst:.2f} cm (worst rig: {worst_rig})", "ok": worst <= results["skate_target_m"]},
            {"target": f"Apply Gait speed / leg length within {100 * results['ratio_tolerance']:g} %",
             "figure": f"{100 * off:.2f} % (worst rig)", "ok": off <= results["ratio_tolerance"]},
            *([{"target": f"Apply Gait closed loop (MakeHuman body in the studio): period, speed/leg, step/leg "
                          f"within {100 * results['ratio_tolerance']:g} %",
                "figure": ", ".join(f"{100 * (results['closed_loop']['ratios'][k] - 1):+.1f} %"
                                    for k in ("period", "speed_per_leg", "step_per_leg")),
                "ok": all(abs(results["closed_loop"]["ratios"][k] - 1) <= results["ratio_tolerance"]
                          for k in ("period", "speed_per_leg", "step_per_leg"))}]
              if "closed_loop" in results else [])]


def markdown(results: dict) -> str:
    lines = ["## Apply Gait: the walk on other rigs", ""]
    if "error" in results:
        return "\n".join(lines + [f"Not run: {results['error']}.", ""])
    lines += ["| target rig | bone map | our bones mapped | rig bones following parents | foot skate | "
              "speed/leg vs person | time to apply |", "|---|---|---:|---:|---:|---:|---:|"]
    for kind, r in results["rigs"].items():
        lines.append(f"| {kind} | {r['preset']} | {r['mapped']}/{r['wanted']} | {r['follow_parents']}/{r['bones']} | "
                     f"{100 * r['skate_m']:.2f} cm | {r['speed_ratio']:.4f} | {r['seconds']:.2f} s |")
    lines += ["", "The BVH skeletons walk from a standing frame of their own take (their rest is the file's "
              "joint offsets), their soles measured where each foot of the take is flat.", ""]
    loop = results.get("closed_loop")
    if loop:
        ratios = loop["ratios"]
        lines += ["### Closed loop on someone else's body", "",
                  "The bundled sample's walk put on the MakeHuman human with MPFB's game-engine rig (Apply Gait: "
                  f"{loop['summary']}), rendered in the virtual studio and measured like a visitor; "
                  "ratios target / person (speed and step over each body's leg length: the walk's invariants).", "",
                  "| figure | ratio |", "|---|---:|"]
        lines += [f"| {k.replace('_', ' ')} | {v:.3f} |" for k, v in ratios.items()]
        lines += ["", "The bones swing the arms through the person's angles exactly (upper arm and forearm "
                  "directions equal ours to 0.001°); the arm swing, an area in the silhouette, then depends on "
                  "the body: MakeHuman's arms hang differently against its trunk, so the same swing reads "
                  "another area. No bound is claimed for it on foreign bodies.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(run(quick="--quick" in sys.argv)))
