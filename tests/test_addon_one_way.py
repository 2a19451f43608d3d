"""One way through the add-on (issue 24): a typed request, no JSON bus, no lost links.

What a user checks: the character is built from a ``CharacterSpec`` by scripts without the
add-on registered; a new solve keeps driving the character the panel shows; the character
links to the features file and sheet it came from; Preview Render says when it renders a
still instead of the walk; panel reports name the panel's fields, not command-line flags;
``make`` on a terminal shows one progress line, Blender's chatter goes to its log.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402
from addon import pipeline, properties  # noqa: E402
from addon.services import character  # noqa: E402
from blend_assets.spec import CharacterSpec  # noqa: E402
from gait_core import GaitFeatures, GaitInputError  # noqa: E402

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "studio_walk"


@pytest.fixture(autouse=True)
def _fresh_session():
    yield
    bpy.ops.wm.read_homefile(use_factory_startup=True)


@pytest.fixture
def scene():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    yield bpy.context.scene
    addon.unregister()


@pytest.fixture(scope="module")
def measured(tmp_path_factory) -> dict:
    """The bundled sample measured once: its features file and sheet."""
    folder = tmp_path_factory.mktemp("sample é")
    features, sheet = folder / "ada.features.json", folder / "ada.sheet.png"
    pipeline.measure(SAMPLE / "side.mp4", SAMPLE / "front.mp4", camera=SAMPLE / "camera.json",
                     features_path=features, sheet_path=sheet)
    return {"features": features, "sheet": sheet}


# --------------------------------------------------------------------------- the request
def test_a_character_spec_is_checked_and_round_trips():
    spec = CharacterSpec(name="Ada", body_rates={"tall_large": 1.0}, motion_rates={"average": 0.5, "stoop_large": 0.5},
                         features=GaitFeatures(height_m=1.8).to_dict(), cycles=3, location_m=(1, 2, 0))
    assert isinstance(spec.features, GaitFeatures) and spec.features.height_m == 1.8
    assert dict(spec.body_rates) == {"tall_large": 1.0, "tall_small": 0.0, "short_large": 0.0, "short_small": 0.0}
    assert spec.location_m == (1.0, 2.0, 0.0)
    assert CharacterSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    with pytest.raises(AttributeError):
        spec.cycles = 5                                     # frozen
    for bad, expected in (({"cycles": 0}, "cycles is 0"), ({"motion_rates": {"average": 0.0}}, "all motion"),
                          ({"body_rates": {"tall": 1.0}}, "unknown body model 'tall'"),
                          ({"location_m": (0, 0)}, "location_m"), ({"body_rates": {"tall_large": 2}}, "not in 0..1")):
        with pytest.raises(GaitInputError, match=expected):
            CharacterSpec(**bad)


def test_the_panel_converts_to_and_from_a_spec(scene):
    settings = scene.gait_character
    scene.cursor.location = (0.5, -2.0, 0.0)
    spec = CharacterSpec(name="Eve", body_rates={"short_small": 1.0}, motion_rates={"stride_large": 1.0},
                         asymmetry={"arm_swing_scale_left": 1.2, "arm_swing_scale_right": 0.9}, cycles=2,
                         use_asymmetry=False, features_path="/x/eve.features.json", sheet_path="/x/eve.sheet.png")
    properties.settings_from_spec(settings, spec)
    back = properties.spec_from_settings(settings, bpy.context, name="Eve")
    assert back.replace(location_m=(0.0, 0.0, 0.0)) == spec
    assert back.location_m == (0.5, -2.0, 0.0)               # the UI places at the 3D cursor
    # A request the panel cannot build is one report naming the panels, not the dataclass.
    character.set_rates(settings, motion={m: 0.0 for m in character.rates_from_settings(settings)[1]})
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.build_character()
    assert "Blend Rates / Character: all motion blend rates are 0." in str(info.value)
    assert "CharacterSpec" not in str(info.value)


def test_scripts_build_render_and_save_without_registering_the_add_on(tmp_path, measured):
    script = f"""
import sys; sys.path.insert(0, {str(ROOT)!r})
import bpy
from addon import pipeline
built = pipeline.build({str(measured['features'])!r}, name="Ada", cycles=1, location_m=(3.0, 0.0, 0.0))
still = pipeline.render_preview({str(tmp_path / 'ada.png')!r}, width_px=48, height_px=32)
pipeline.export({str(tmp_path / 'ada.glb')!r})
saved = pipeline.save_blend({str(tmp_path / 'ada.blend')!r})
print("RESULT", hasattr(bpy.types.Scene, "gait_character"), tuple(built.rig.location), built.walk["cycles"])
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    line = next(l for l in done.stdout.splitlines() if l.startswith("RESULT"))
    assert line == "RESULT False (3.0, 0.0, 0.0) 1"
    assert all((tmp_path / name).is_file() for name in ("ada.png", "ada.glb", "ada.blend"))


def test_the_step_by_step_command_line_runs_through_the_pipeline_without_registering(tmp_path, measured):
    script = f"""
import sys; sys.path.insert(0, {str(ROOT)!r})
import bpy
from addon import cli
code = cli.main(["--features", {str(measured['features'])!r}, "--output-dir", {str(tmp_path / 'out')!r}, "--solve",
                 "--build", "--cycles", "1", "--export", "FBX", "--save-blend", {str(tmp_path / 'ada.blend')!r}])
print("RESULT", code, hasattr(bpy.types.Scene, "gait_character"))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert next(l for l in done.stdout.splitlines() if l.startswith("RESULT")) == "RESULT 0 False"
    # Named after the person (the features file's stem); Blender's exporter chatter in blender.log.
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["ada.fbx", "blender.log"]
    assert "FBX export starting" in (tmp_path / "out" / "blender.log").read_text(encoding="utf-8")


# --------------------------------------------------------------------------- defects
def test_a_new_solve_keeps_driving_the_built_character(scene, measured):
    settings = scene.gait_character
    assert bpy.ops.gait_character.load_features(filepath=str(measured["features"])) == {'FINISHED'}
    settings.cycles = 1
    assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    rig = settings.character_rig
    body = next(c for c in rig.children if c.type == 'MESH')
    assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
    assert settings.character_rig == rig                     # was cleared: the sliders let go of it
    solved = json.loads(settings.blend_json)
    keys = body.data.shape_keys.key_blocks
    # The character shows the solve, as the sliders do.
    assert {m: keys[m].value for m in solved["body"]["rates"]} == pytest.approx(solved["body"]["rates"], abs=1e-6)
    # And a slider still drives it.
    bpy.context.view_layer.objects.active = None
    settings.body_tall_large = 0.9
    assert keys["tall_large"].value == pytest.approx(0.9)


def test_pipeline_build_keeps_the_features_file_and_sheet_it_was_given(scene, measured):
    settings = scene.gait_character
    built = pipeline.build(measured["features"], name="Ada", cycles=1, sheet_path=measured["sheet"])
    tag = character.tag_of(built.rig)
    assert tag["features"] == str(measured["features"].absolute()) == settings.features_path
    assert tag["sheet"] == str(measured["sheet"]) == settings.sheet_path
    # Loading a features file keeps its sheet too (load_features finds <stem>.sheet.png).
    assert bpy.ops.gait_character.load_features(filepath=str(measured["features"])) == {'FINISHED'}
    assert settings.sheet_path == str(measured["sheet"])


def test_preview_render_says_when_it_renders_a_still_instead_of_the_walk(scene, tmp_path, capfd):
    settings = scene.gait_character
    settings.output_dir = str(tmp_path)
    bpy.ops.mesh.primitive_cube_add()
    assert bpy.ops.gait_character.preview_render() == {'FINISHED'}
    written = [p.name for p in tmp_path.iterdir()]
    assert len(written) == 1 and written[0].endswith(".preview.png")
    out = capfd.readouterr()
    assert "No character walk to render" in out.out + out.err and "wrote a still" in out.out + out.err


def test_panel_reports_name_the_panel_field_not_the_command_line_flag(scene, tmp_path):
    import cv2
    import numpy as np

    frames = tmp_path / "walk frames"
    frames.mkdir()
    for index in range(5):
        cv2.imwrite(str(frames / f"{index:04d}.png"), np.zeros((48, 64, 3), np.uint8))
    settings = scene.gait_character
    settings.side_video = str(frames)
    settings.output_dir = str(tmp_path / "out")
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.measure()
    message = str(info.value)
    assert "Inputs > Camera > FPS" in message and "--fps" not in message, message
    # The command line keeps its flags.
    done = subprocess.run([sys.executable, "-m", "addon.cli", "--side", str(frames), "--output-dir",
                           str(tmp_path / "cli")], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2 and "--fps" in done.stderr.strip().splitlines()[-1], done.stderr


def test_make_on_a_terminal_shows_one_progress_line_and_logs_blender(tmp_path):
    """stderr a pseudo-terminal, as in a shell: tqdm's one line, no per-frame lines of Blender's."""
    import pty

    import fcntl
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))   # 100 columns, like a shell
    out = tmp_path / "make"
    command = [sys.executable, "-m", "addon.cli", "make", "--side", str(SAMPLE / "side.mp4"), "--front",
               str(SAMPLE / "front.mp4"), "--camera", str(SAMPLE / "camera.json"), "--out", str(out),
               "--cycles", "1", "--preview-size", "64", "48"]
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=follower, cwd=ROOT,
                               env=dict(os.environ))
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 65536)
        except OSError:            # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    stdout = process.communicate(timeout=600)[0].decode()
    os.close(leader)
    terminal = b"".join(chunks).decode(errors="replace")
    assert process.returncode == 0, terminal[-3000:]
    assert "Video append frame" not in terminal + stdout
    assert "Video append frame" in (out / pipeline.MAKE_LOG).read_text(encoding="utf-8", errors="replace")
    lines = [line for line in terminal.replace("\r", "\n").splitlines() if line.strip()]
    bars = [line for line in lines if "%|" in line]
    assert bars and "100%" in bars[-1], terminal[-2000:]
    # Besides the bar's updates: a few messages, not a line per frame.
    assert len([line for line in terminal.splitlines() if "%|" not in line]) < 10, terminal
    assert "body rates:" in stdout
