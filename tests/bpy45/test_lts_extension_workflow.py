"""On Blender 4.5 LTS, as a new user: install the zip, measure, solve, build, edit, render, export,
save, reopen and play.

Each step runs in a fresh Python in which only ``bpy`` and ``numpy`` are importable (Blender's
own), with a fresh user folder (``BLENDER_USER_RESOURCES``): the add-on, gait_core and the
wheels can only come from the installed extension.  The first process installs the zip and
drives the panel's operators on the bundled sample (``samples/studio_walk``), then Apply Gait
on a Rigify human metarig (the user's own character); the second
starts Blender again, enables the installed extension, opens the saved file and plays it.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from _lts import ROOT, bpy_only_site

SAMPLE = ROOT / "samples" / "studio_walk"
MODULE = "bl_ext.user_default.gait_character"

_PRELUDE = textwrap.dedent("""\
    import glob, importlib, json, os, sys, time
    sys.path.append(os.environ["GAIT_TEST_BPY_ONLY"])
    # Before bpy adds its own script folders (which live in the repository's .venv-bpy45).
    repo_on_path = [p for p in sys.path if p and os.path.realpath(p).startswith(os.environ["GAIT_TEST_REPO"])]
    import bpy
    report = {"blender": list(bpy.app.version), "repo_on_path": repo_on_path}
    seconds = report["seconds"] = {}

    def timed(name, call):
        start = time.perf_counter()
        result = call()
        seconds[name] = round(time.perf_counter() - start, 2)
        return sorted(result) if isinstance(result, set) else result

    def root_y(rig, frame):
        bpy.context.scene.frame_set(frame)
        return (rig.matrix_world @ rig.pose.bones["root"].head).y
    """)

WORKFLOW = _PRELUDE + textwrap.dedent("""\
    zip_path, sample, out = sys.argv[1], sys.argv[2], sys.argv[3]
    report["install"] = timed("install", lambda: bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True))
    report["enabled"] = [a.module for a in bpy.context.preferences.addons if "gait" in a.module]
    ext = importlib.import_module("bl_ext.user_default.gait_character")
    report["extension_file"] = ext.__file__
    api = importlib.import_module("bl_ext.user_default.gait_character._vendor.blend_assets._action_api")
    report["action_api_file"] = api.__file__

    scene = bpy.context.scene
    settings = scene.gait_character
    settings.side_video = os.path.join(sample, "side.mp4")
    settings.front_video = os.path.join(sample, "front.mp4")
    settings.camera_file = os.path.join(sample, "camera.json")
    settings.output_dir = out
    settings.cycles = 2
    settings.preview_width_px, settings.preview_height_px = 96, 72
    report["measure"] = timed("measure", bpy.ops.gait_character.measure)
    report["features"] = json.loads(settings.features_json)
    report["solve"] = timed("solve", bpy.ops.gait_character.solve_blend_rates)
    report["build"] = timed("build", bpy.ops.gait_character.build_character)

    rig = settings.character_rig
    body = next(c for c in rig.children if c.type == "MESH")
    action = rig.animation_data.action
    slot = rig.animation_data.action_slot
    curves = api.fcurves(action, slot)
    rotation = next(fc for fc in curves if fc.data_path == 'pose.bones["thigh.L"].rotation_quaternion')
    first, last = (int(round(f)) for f in action.frame_range)
    report["built"] = {
        "rig": rig.name, "action": action.name, "slot": slot.identifier if slot else None,
        "frame_range": [first, last], "fcurves": len(curves),
        "thigh_group": rotation.group.name if rotation.group else None,
        "shape_keys": {k.name: k.value for k in body.data.shape_keys.key_blocks[1:]},
        "rates": json.loads(action["gait_rates_json"]), "stride_m": action["gait_stride_m"],
        "cycles": action["gait_cycles"], "travel_m": root_y(rig, first) - root_y(rig, last)}

    # An animator keeps the walk in an NLA strip; a slider edit re-mixes the character's walk.
    holder = bpy.data.objects.new("AnimatorsHolder", None)
    scene.collection.objects.link(holder)
    strip = holder.animation_data_create().nla_tracks.new().strips.new("kept walk", 1, action)
    old_name, old_range = action.name, list(action.frame_range)
    settings.motion_average = 0.5 if settings.motion_average < 0.45 else 0.3
    remixed = rig.animation_data.action
    report["slider"] = {"action": remixed.name, "rates": json.loads(remixed["gait_rates_json"]),
                        "slot": rig.animation_data.action_slot.identifier if rig.animation_data.action_slot else None,
                        "strip_action": strip.action.name if strip.action else None,
                        "strip_range": list(strip.action.frame_range) if strip.action else None,
                        "old_name": old_name, "old_range": old_range,
                        "travel_m": root_y(rig, first) - root_y(rig, last)}

    # The user's own character: Rigify's human metarig gets the person's walk (Apply Gait).
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    own = bpy.context.object
    report["apply_gait"] = timed("apply_gait", bpy.ops.gait_character.apply_gait)
    own_action, own_slot = own.animation_data.action, own.animation_data.action_slot
    start, end = (int(round(f)) for f in own_action.frame_range)
    spine = []
    for frame in (start, end):
        scene.frame_set(frame)
        spine.append(list(own.matrix_world @ own.pose.bones["spine"].head))
    report["retarget"] = {"action": own_action.name, "slot": own_slot.identifier if own_slot else None,
                          "rig": own.name, "fcurves": len(api.fcurves(own_action, own_slot)),
                          "skate_m": own_action.get("gait_skate_m"), "spine": spine,
                          "character_keeps_its_walk": rig.animation_data.action == remixed}
    settings.character_rig = rig  # Preview and Export act on the character

    report["preview"] = timed("preview", bpy.ops.gait_character.preview_render)
    report["glb"] = timed("glb", lambda: bpy.ops.gait_character.export(format="GLB"))
    report["fbx"] = timed("fbx", lambda: bpy.ops.gait_character.export(format="FBX"))
    report["outputs"] = sorted(os.listdir(out))
    saved = os.path.join(out, "walk on 4.5.blend")
    report["save"] = timed("save", lambda: bpy.ops.wm.save_as_mainfile(filepath=saved))
    report["saved"] = {"file": saved, "rig": rig.name, "action": remixed.name, "frame_range": [first, last],
                       "shape_keys": {k.name: k.value for k in body.data.shape_keys.key_blocks[1:]},
                       "travel_m": report["slider"]["travel_m"]}
    print("REPORT " + json.dumps(report))
    """)

REOPEN = _PRELUDE + textwrap.dedent("""\
    saved = json.loads(sys.argv[1])
    bpy.ops.extensions.repo_refresh_all()
    report["enable"] = timed("enable", lambda: bpy.ops.preferences.addon_enable(module="bl_ext.user_default.gait_character"))
    report["open"] = timed("open", lambda: bpy.ops.wm.open_mainfile(filepath=saved["file"]))
    scene = bpy.context.scene
    rig = bpy.data.objects[saved["rig"]]
    body = next(c for c in rig.children if c.type == "MESH")
    first, last = saved["frame_range"]
    # Play: every frame of the walk, as the timeline does.
    start = time.perf_counter()
    ys = [root_y(rig, frame) for frame in range(first, last + 1)]
    seconds["play"] = round(time.perf_counter() - start, 2)
    knees = []
    for frame in (first, first + (last - first) // 4):
        scene.frame_set(frame)
        knees.append(list(rig.pose.bones["shin.L"].head - rig.pose.bones["root"].head))
    report["reopened"] = {
        "action": rig.animation_data.action.name if rig.animation_data.action else None,
        "slot": rig.animation_data.action_slot.identifier if rig.animation_data.action_slot else None,
        "character_rig": scene.gait_character.character_rig.name if scene.gait_character.character_rig else None,
        "shape_keys": {k.name: k.value for k in body.data.shape_keys.key_blocks[1:]},
        "root_y": ys, "knees": knees, "kept": "AnimatorsHolder" in bpy.data.objects and
        bpy.data.objects["AnimatorsHolder"].animation_data.nla_tracks[0].strips[0].action is not None}
    print("REPORT " + json.dumps(report))
    """)


def _run(script: str, args, *, env, cwd) -> dict:
    path = Path(cwd) / "script.py"
    path.write_text(script, encoding="utf-8")
    # -S: no site-packages of this interpreter; -E: ignore PYTHONPATH & co.
    done = subprocess.run([sys.executable, "-S", "-E", str(path), *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith("REPORT ")]
    assert lines, done.stdout[-3000:] + done.stderr[-3000:]
    return json.loads(lines[-1][7:])


def _glb_json(path: Path) -> dict:
    data = path.read_bytes()
    assert data[:4] == b"glTF", path
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length])


@pytest.fixture(scope="module")
def session(lts_zip, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lts user")
    out = tmp / "outputs"
    out.mkdir()
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp),
           "BLENDER_USER_RESOURCES": str(tmp / "blender user"),
           "GAIT_TEST_BPY_ONLY": str(bpy_only_site(tmp / "site")), "GAIT_TEST_REPO": str(ROOT.resolve())}
    first = _run(WORKFLOW, [lts_zip, SAMPLE, out], env=env, cwd=tmp)
    print("4.5 workflow seconds:", json.dumps(first["seconds"]))
    return {"tmp": tmp, "out": out, "env": env, "report": first}


def test_the_zip_installs_and_enables_on_45(session):
    report, tmp = session["report"], session["tmp"]
    installed = tmp / "blender user" / "extensions" / "user_default" / "gait_character"
    assert report["blender"][:2] == [4, 5]
    assert report["repo_on_path"] == []
    assert report["install"] == ["FINISHED"]
    # package_install_files says FINISHED even for a zip it could not install: check the files.
    assert (installed / "blender_manifest.toml").is_file() and (installed / "_vendor" / "gait_core").is_dir()
    assert report["enabled"] == [MODULE]
    assert Path(report["extension_file"]).parent == installed
    assert Path(report["action_api_file"]).is_relative_to(installed / "_vendor" / "blend_assets")


def test_measure_solve_and_build_on_45(session):
    report = session["report"]
    truth = json.loads((SAMPLE / "truth.json").read_text(encoding="utf-8"))
    assert report["measure"] == ["FINISHED"] and report["solve"] == ["FINISHED"]
    assert report["features"]["height_m"] == pytest.approx(truth["height_m"], abs=0.04)
    assert report["build"] == ["FINISHED"], "Build Character failed on Blender 4.5 (issue 29)"
    built = report["built"]
    # Every bone's quaternion and the root/hips locations, grouped by bone, in the rig's slot.
    assert built["slot"] == f"OB{built['rig']}"
    assert built["fcurves"] > 80 and built["thigh_group"] == "thigh.L"
    assert built["cycles"] == 2 and built["frame_range"][0] == 0
    assert sum(built["rates"].values()) == pytest.approx(1.0, abs=1e-6)
    assert sum(built["shape_keys"].values()) == pytest.approx(1.0, abs=1e-3)
    # It walks: two strides forward over the two cycles.
    assert built["travel_m"] == pytest.approx(2 * built["stride_m"], rel=0.02) and built["travel_m"] > 2.0


def test_a_slider_edit_remixes_and_keeps_the_animators_copy_on_45(session):
    slider = session["report"]["slider"]
    assert slider["rates"] != session["report"]["built"]["rates"]
    assert slider["slot"] is not None and slider["travel_m"] > 2.0
    # The NLA strip still plays the walk it was given (it is not deleted by the re-mix).
    assert slider["strip_action"] is not None and slider["strip_action"] != slider["action"]
    assert slider["strip_range"] == slider["old_range"]


def test_apply_gait_puts_the_walk_on_the_users_own_rig_on_45(session):
    report = session["report"]
    assert report["apply_gait"] == ["FINISHED"]
    own = report["retarget"]
    assert own["slot"] == f"OB{own['rig']}" and own["fcurves"] > 20
    assert own["skate_m"] is not None and own["skate_m"] <= 0.02
    (x0, y0, _z0), (x1, y1, _z1) = own["spine"]
    assert ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5 > 1.5   # it walks, more than a stride
    assert own["character_keeps_its_walk"] is True


def test_preview_and_exports_on_45(session):
    report, out = session["report"], session["out"]
    assert report["preview"] == ["FINISHED"] and report["glb"] == ["FINISHED"] and report["fbx"] == ["FINISHED"]
    videos = sorted(out.glob("*.mp4"))
    assert videos, report["outputs"]
    first, last = report["built"]["frame_range"]
    # Count the frames with this environment's OpenCV (the same pin as the installed wheel).
    cv2 = pytest.importorskip("cv2")
    capture = cv2.VideoCapture(str(videos[0]))
    count = 0
    while capture.read()[0]:
        count += 1
    assert count == last - first + 1
    gltf = _glb_json(next(out.glob("*.glb")))
    assert len(gltf["animations"]) == 1
    nodes = {gltf["nodes"][c["target"]["node"]]["name"] for c in gltf["animations"][0]["channels"]}
    assert {"root", "thigh.L", "shin.R", "upper_arm.L"} <= nodes
    assert any("targets" in p for m in gltf["meshes"] for p in m["primitives"])  # shape keys
    fbx = next(out.glob("*.fbx")).read_bytes()
    assert fbx[:18] == b"Kaydara FBX Binary" and fbx.count(b"AnimationCurve") > 100


def test_the_saved_file_reopens_and_plays_on_45(session):
    saved = session["report"]["saved"]
    assert session["report"]["save"] == ["FINISHED"] and Path(saved["file"]).is_file()
    again = _run(REOPEN, [json.dumps(saved)], env=session["env"], cwd=session["tmp"])
    print("4.5 reopen seconds:", json.dumps(again["seconds"]))
    assert again["enable"] == ["FINISHED"] and again["open"] == ["FINISHED"]
    reopened = again["reopened"]
    assert reopened["action"] == saved["action"] and reopened["slot"] == f"OB{saved['rig']}"
    assert reopened["character_rig"] == saved["rig"]
    assert reopened["shape_keys"] == pytest.approx(saved["shape_keys"], abs=1e-6)
    ys = reopened["root_y"]
    assert ys[0] - ys[-1] == pytest.approx(saved["travel_m"], abs=1e-4)
    assert all(b <= a + 1e-6 for a, b in zip(ys, ys[1:]))  # walking forward (-Y) every frame
    assert sum((a - b) ** 2 for a, b in zip(*reopened["knees"])) ** 0.5 > 0.05
    assert reopened["kept"] is True
