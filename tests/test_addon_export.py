"""The exports, re-imported with Blender's own importers: the walk's frames only, its root
travel and the body's shape keys, in glTF and FBX; the GLB passes the Khronos glTF validator.

The validator is the npm package ``gltf-validator`` installed by the project's own
``tools/gltf_validator/package.json`` (``npm ci --prefix tools/gltf_validator``, run here when
it is missing); the validator test is skipped only when Node.js is not installed.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from addon import pipeline  # noqa: E402
from addon.services import export, panel  # noqa: E402
from gait_core.defaults import BODY_MODELS  # noqa: E402

VALIDATOR = ROOT / "tools" / "gltf_validator"
CYCLES = 2
RATES = {"body": {"tall_large": 0.6, "short_small": 0.4}, "motion": {"average": 0.7, "stoop_large": 0.3}}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A character built into a default-sized scene (frames 1..250), exported as GLB and FBX."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 250
    built = pipeline.build(None, RATES, name="Alice", cycles=CYCLES, location_m=(1.0, 2.0, 0.0))
    folder = tmp_path_factory.mktemp("exports")
    files = {fmt: export.export_character(bpy.context, fmt=fmt, path=folder / f"Alice{export.FORMATS[fmt][0]}")
             for fmt in ("GLB", "FBX")}
    walk = dict(built.walk)
    assert (scene.frame_start, scene.frame_end) == (1, 250), "the export changed the scene's frame range"
    return {"files": files, "walk": walk, "body": dict(RATES["body"])}


def _reimport(path: Path):
    """A fresh empty file with ``path`` imported by Blender's own importer; the armature and body."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    if path.suffix == ".fbx":
        assert bpy.ops.import_scene.fbx(filepath=str(path)) == {'FINISHED'}
    else:
        assert bpy.ops.import_scene.gltf(filepath=str(path)) == {'FINISHED'}
    scene = bpy.context.scene
    rig = next(o for o in scene.objects if o.type == 'ARMATURE')
    body = next(o for o in scene.objects if o.type == 'MESH' and o.data.shape_keys is not None)
    return scene, rig, body


@pytest.mark.parametrize("fmt", ["GLB", "FBX"])
def test_the_reimported_export_walks_exactly_the_walk_with_its_shape_keys(exported, fmt):
    walk = exported["walk"]
    scene, rig, body = _reimport(exported["files"][fmt])
    action = rig.animation_data.action
    first, last = action.frame_range
    # Exactly the walk's frames: no frozen pose from the scene's 250-frame range.
    assert last - first == pytest.approx(walk["frame_end"] - walk["frame_start"], abs=1.0)
    root = rig.pose.bones["root"]
    scene.frame_set(int(first))
    start = rig.matrix_world @ root.head
    scene.frame_set(int(round(last)))
    end = rig.matrix_world @ root.head
    travel_m = (end - start).length
    assert travel_m == pytest.approx(walk["stride_m"] * CYCLES, rel=0.02)
    assert end.y < start.y                  # toward -Y, as built
    # The four body shapes came along, at the character's rates.
    keys = body.data.shape_keys.key_blocks
    assert [k.name for k in keys][1:] == list(BODY_MODELS)
    if fmt == "GLB":   # FBX keeps the shapes but not their values (its importer starts them at 0)
        shown = {m: keys[m].value for m in BODY_MODELS}
        assert shown == pytest.approx({m: exported["body"].get(m, 0.0) for m in BODY_MODELS}, abs=1e-3)


def _validator() -> list[str]:
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js is not installed: the Khronos glTF validator (npm gltf-validator) needs it")
    if not (VALIDATOR / "node_modules" / "gltf-validator").is_dir():
        npm = shutil.which("npm")
        assert npm is not None, "node is installed but npm is not: install npm to fetch gltf-validator"
        done = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--prefix", str(VALIDATOR)],
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"npm ci --prefix {VALIDATOR} failed:\n{done.stderr[-2000:]}"
    return [node, str(VALIDATOR / "validate.js")]


def test_the_glb_passes_the_khronos_gltf_validator(exported):
    command = _validator()
    done = subprocess.run([*command, str(exported["files"]["GLB"])], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    issues = report["issues"]
    errors = [m for m in issues["messages"] if m["severity"] == 0]
    print(f"glTF validator: {issues['numErrors']} errors, {issues['numWarnings']} warnings, "
          f"{issues['numInfos']} infos; {report['info'].get('animationCount')} animation(s)")
    assert issues["numErrors"] == 0, errors
    assert report["info"]["animationCount"] == 1 and report["info"]["hasMorphTargets"]
    assert report["info"]["hasSkins"]


def test_exports_are_named_after_the_person_not_the_side_video(tmp_path):
    """Through the panel: the sample's side.mp4, a character named by the user, solved again
    after the build (which used to let go of the character, and name the outputs side.*)."""
    import addon

    sample = ROOT / "samples" / "studio_walk"
    features = tmp_path / "features.json"
    pipeline.measure(sample / "side.mp4", sample / "front.mp4", camera=sample / "camera.json",
                     features_path=features)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    if not hasattr(bpy.types.Scene, "gait_character"):
        addon.register()
    settings = bpy.context.scene.gait_character
    assert bpy.ops.gait_character.load_features(filepath=str(features)) == {'FINISHED'}
    settings.side_video = str(sample / "side.mp4")
    settings.output_dir = str(tmp_path / "out")
    settings.character_name = "Bob"
    settings.cycles = 1
    built = panel.build_from_settings(bpy.context, settings)
    assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
    bpy.context.view_layer.objects.active = None
    assert bpy.ops.gait_character.export(format='GLB') == {'FINISHED'}
    assert bpy.ops.gait_character.preview_render(mode='STILL') == {'FINISHED'}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["Bob.glb", "Bob.preview.png"]
    assert built.collection.name == "Bob"
