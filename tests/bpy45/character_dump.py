"""Build the bundled sample's character with the repository's add-on and dump it as JSON.

Run by ``test_same_character_as_50.py`` under bpy 4.5 and under bpy 5.0:
``python tests/bpy45/character_dump.py OUT_DIR``.  Through the panel's operators (Measure,
Solve, Build Character, two gait cycles), then what a user compares: the features, the body
rates (shape keys) and motion rates (the walk), the walk's frames, every bone's world matrix
at whole and sub-frames, and the evaluated body mesh (shape keys and skinning).
"""
from __future__ import annotations

import json
import os
import sys
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import addon  # noqa: E402

SAMPLE = ROOT / "samples" / "studio_walk"
MESH_FRAMES = (0, 11)
VERTEX_STEP = 7  # every 7th vertex of the evaluated body


def _matrix(m) -> list:
    return [list(row) for row in m]


def main(out_dir: Path) -> dict:
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    settings = scene.gait_character
    settings.side_video = str(SAMPLE / "side.mp4")
    settings.front_video = str(SAMPLE / "front.mp4")
    settings.camera_file = str(SAMPLE / "camera.json")
    settings.output_dir = str(out_dir)
    settings.cycles = 2
    for step in ("measure", "solve_blend_rates", "build_character"):
        result = getattr(bpy.ops.gait_character, step)()
        if result != {"FINISHED"}:
            raise SystemExit(f"{step}: {result}")
    rig = settings.character_rig
    body = next(c for c in rig.children if c.type == "MESH")
    action = rig.animation_data.action
    first, last = (int(round(f)) for f in action.frame_range)
    frames = sorted({*range(first, last + 1, 4), last, first + 0.5, first + 17.25})
    poses = {}
    for frame in frames:
        whole = int(frame // 1)
        scene.frame_set(whole, subframe=float(frame - whole))
        poses[str(frame)] = {pb.name: _matrix(rig.matrix_world @ pb.matrix) for pb in rig.pose.bones}
    vertices = {}
    for frame in MESH_FRAMES:
        scene.frame_set(frame)
        evaluated = body.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        co = np.empty(3 * len(mesh.vertices))
        mesh.vertices.foreach_get("co", co)
        world = np.array(body.matrix_world)
        local = co.reshape(-1, 3)[::VERTEX_STEP]
        vertices[str(frame)] = (local @ world[:3, :3].T + world[:3, 3]).tolist()
        evaluated.to_mesh_clear()
    return {
        "blender": list(bpy.app.version),
        "features": json.loads(settings.features_json),
        "body_rates": {k.name: k.value for k in body.data.shape_keys.key_blocks[1:]},
        "motion_rates": json.loads(action["gait_rates_json"]),
        "frame_range": [first, last],
        "period_frames": float(action["gait_period_frames"]),
        "stride_m": float(action["gait_stride_m"]),
        "poses": poses,
        "vertices": vertices,
    }


if __name__ == "__main__":
    out = Path(sys.argv[1])
    try:
        report = main(out)
        (out / f"character-{report['blender'][0]}.{report['blender'][1]}.json").write_text(
            json.dumps(report), encoding="utf-8")
        print(f"DUMPED {out}", flush=True)
    except BaseException:
        traceback.print_exc()
        sys.stderr.flush()
        os._exit(1)  # bpy 4.5 can hang at interpreter exit after an error
