"""From walk videos to a walking character with the add-on, in the bpy module.

What a user checks: Measure → Solve → Build on the sample through the panel's operators gives
a character whose shape keys and walk are the solved rates and whose speed is the measured one;
building twice gives two characters and leaves everything else alone; the feet stay planted;
the saved file still walks after reopening; a build that fails (missing, corrupt or out-of-date
asset, or a bug half-way) leaves the file exactly as it was with one ERROR line; the preview
video and the glTF/FBX exports contain the walk; and ``python -m addon.cli make`` writes
every result, refuses to overwrite, and exits 2 with one line on bad input.

The standard character comes from ``blend_assets/gait_character.blend``; when this checkout
has not built it yet, the real generator (``blend_assets.factory.build.build_character_blend``) writes
a temporary one.  Solving needs ``blend_assets/standard_models.json`` (made by
``python3 build.py assets`` from studio renders); the tests that solve are skipped without it.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402  (after the bpy skip)
from addon import pipeline  # noqa: E402
from addon.services import assets, character, panel, walk  # noqa: E402
from blend_assets import character_data, skeleton  # noqa: E402
from gait_core import GaitFeatures  # noqa: E402
from tools import demo  # noqa: E402

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = demo.SAMPLE
BUNDLED_BLEND = ROOT / "blend_assets" / assets.ASSET_BLEND
BUNDLED_TABLE = ROOT / "blend_assets" / assets.STANDARD_MODELS_FILE
BODY = {"tall_large": 0.5, "tall_small": 0.1, "short_large": 0.1, "short_small": 0.3}
MOTION = {"average": 0.4, "arm_swing_large": 0.2, "arm_swing_small": 0.0, "stoop_large": 0.1,
          "stoop_small": 0.0, "stride_large": 0.3, "stride_small": 0.0}
SKATE_LIMIT_M = 0.02


# --------------------------------------------------------------------------- fixtures
def _generate_blend(path: Path) -> None:
    """The character .blend from the real generator, in a process of its own (it resets Blender)."""
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from blend_assets.factory.build import build_character_blend; "
            "build_character_blend(sys.argv[2])")
    done = subprocess.run([sys.executable, "-c", code, str(ROOT), str(path)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and path.is_file(), done.stderr[-2000:]


@pytest.fixture(scope="module")
def asset_dir(tmp_path_factory):
    """Where the add-on finds the character .blend: the bundled one, else a freshly generated one."""
    saved = os.environ.get(assets.ASSETS_DIR_ENV)
    folder = Path(saved) if saved and (Path(saved) / assets.ASSET_BLEND).is_file() else None
    if folder is None and not BUNDLED_BLEND.is_file():
        folder = tmp_path_factory.mktemp("assets")
        _generate_blend(folder / assets.ASSET_BLEND)
        os.environ[assets.ASSETS_DIR_ENV] = str(folder)
    yield folder or BUNDLED_BLEND.parent
    if saved is None:
        os.environ.pop(assets.ASSETS_DIR_ENV, None)
    else:
        os.environ[assets.ASSETS_DIR_ENV] = saved


@pytest.fixture
def table(asset_dir):
    path = assets.standard_models_path()
    if not path.is_file():
        pytest.skip(f"{BUNDLED_TABLE} is not built yet (python3 build.py assets renders and measures the models)")
    return assets.load_standard_models(path)


@pytest.fixture(autouse=True)
def _fresh_session():
    """Every test leaves Blender as a fresh bpy module starts (the factory startup file)."""
    yield
    bpy.ops.wm.read_homefile(use_factory_startup=True)


@pytest.fixture
def scene(asset_dir):
    """An empty file with the add-on registered."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    yield scene
    addon.unregister()


@pytest.fixture(scope="module")
def sample_features(tmp_path_factory) -> Path:
    """The bundled sample measured once (gait_core), as a features file."""
    folder = tmp_path_factory.mktemp("sample")
    pipeline.measure(SAMPLE / "side.mp4", SAMPLE / "front.mp4", camera=SAMPLE / "camera.json",
                     features_path=folder / "person.features.json")
    return folder / "person.features.json"


def _set_rates(scene, body=BODY, motion=MOTION):
    character.set_rates(scene.gait_character, body=body, motion=motion)


def _one_line(error: BaseException) -> str:
    text = str(error).strip()
    assert "\n" not in text and "Traceback" not in text, text
    return text


def _root_y(scene, rig, frame) -> float:
    scene.frame_set(int(frame))
    return (rig.matrix_world @ rig.pose.bones["root"].head).y


def _sole_points(scene, rig, frames) -> np.ndarray:
    """World positions (F, 6, 3) of the sole points of both feet — heel (carried by the foot
    bone), ball and toe tip (on the floor under the toe bone's head and tail, carried by the
    toe bone) — from the armature as Blender evaluates it, frame by frame."""
    from mathutils import Vector

    carried = []
    for side, sign in (("L", 1.0), ("R", -1.0)):
        foot, toe = rig.data.bones[f"foot.{side}"], rig.data.bones[f"toe.{side}"]
        # skeleton.py's heel, its offset from the ankle scaled with this body's foot length.
        std_ankle, std_ball = (np.array(p) for p in skeleton.BONES[f"foot.{side}"][1:])
        scale = foot.length / np.linalg.norm(std_ball - std_ankle)
        heel = np.array(foot.head_local) + scale * (np.array(skeleton.HEEL_L) * (sign, 1, 1) - std_ankle)
        heel[2] = 0.0
        ball, tip = np.array(toe.head_local), np.array(toe.tail_local)
        ball[2] = tip[2] = 0.0
        carried += [(foot.name, foot.matrix_local.inverted() @ Vector(heel)),
                    (toe.name, toe.matrix_local.inverted() @ Vector(ball)),
                    (toe.name, toe.matrix_local.inverted() @ Vector(tip))]
    out = []
    for frame in frames:
        scene.frame_set(int(frame))
        world = rig.matrix_world
        out.append([tuple(world @ rig.pose.bones[bone].matrix @ local) for bone, local in carried])
    return np.array(out)


def foot_skate_m(points: np.ndarray, *, contact_band_m: float = 0.01) -> np.ndarray:
    """Largest horizontal slide (P,) of each point while it is within ``contact_band_m`` of its
    lowest height (its stance), over contiguous runs of frames."""
    slide = np.zeros(points.shape[1])
    for j in range(points.shape[1]):
        down = points[:, j, 2] <= points[:, j, 2].min() + contact_band_m
        start = 0
        while start < len(down):
            if not down[start]:
                start += 1
                continue
            end = start
            while end < len(down) and down[end]:
                end += 1
            run = points[start:end, j, :2]
            slide[j] = max(slide[j], float(np.linalg.norm(run[:, None] - run[None], axis=-1).max()))
            start = end
    return slide


def _scene_state() -> dict:
    """Everything a failed build must leave as it was: every data-block (by kind and name),
    object transforms, parents and actions, the scene's frame range and the selection."""
    state = {}
    for attr in dir(bpy.data):
        collection = getattr(bpy.data, attr, None)
        if isinstance(collection, bpy.types.bpy_prop_collection) and attr not in (
                "window_managers", "screens", "workspaces"):
            state[attr] = sorted(item.name for item in collection if isinstance(item, bpy.types.ID))
    for obj in bpy.data.objects:
        action = obj.animation_data.action.name if obj.animation_data and obj.animation_data.action else None
        state[f"object {obj.name}"] = (tuple(round(v, 9) for v in obj.location), obj.data.name if obj.data else None,
                                       obj.parent.name if obj.parent else None, action, obj.select_get())
    scene = bpy.context.scene
    state["scene"] = (scene.frame_start, scene.frame_end, scene.frame_current,
                      bpy.context.view_layer.objects.active.name if bpy.context.view_layer.objects.active else None,
                      sorted(c.name for c in scene.collection.children))
    return state


def _glb_json(path: Path) -> dict:
    data = path.read_bytes()
    magic, _version, length = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and length == len(data)
    chunk_length, chunk_type = struct.unpack("<II", data[12:20])
    assert chunk_type == 0x4E4F534A  # "JSON"
    return json.loads(data[20:20 + chunk_length])


class _Recorder:
    """Stands in for a panel's layout: records the labels, checks the properties exist."""

    def __init__(self, labels):
        self.labels = labels

    def label(self, text="", **_kwargs):
        self.labels.append(text)

    def prop(self, data, name, **_kwargs):
        assert name in data.bl_rna.properties, name

    def operator(self, *_args, **_kwargs):
        return type("Props", (), {})()

    def __getattr__(self, _name):   # row(), column(), box() and layout flags
        return lambda *args, **kwargs: self


def _panel_labels(name: str) -> list[str]:
    from types import SimpleNamespace

    from addon import panels

    labels = []
    getattr(panels, name).draw(SimpleNamespace(layout=_Recorder(labels)), bpy.context)
    return labels


# --------------------------------------------------------------------------- measure → solve → build
def test_measure_solve_build_on_the_sample_through_the_operators(scene, table, out_dir):
    settings = scene.gait_character
    settings.side_video = str(SAMPLE / "side.mp4")
    settings.front_video = str(SAMPLE / "front.mp4")
    settings.camera_file = str(SAMPLE / "camera.json")
    settings.output_dir = str(out_dir)
    assert bpy.ops.gait_character.measure() == {'FINISHED'}
    features = GaitFeatures.from_dict(json.loads(settings.features_json))
    assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
    solved = json.loads(settings.blend_json)
    body, motion = character.rates_from_settings(settings)
    assert body == pytest.approx(solved["body"]["rates"], abs=1e-6)
    assert motion == pytest.approx(solved["motion"]["rates"], abs=1e-6)
    assert sum(body.values()) == pytest.approx(1.0, abs=1e-6) and sum(motion.values()) == pytest.approx(1.0, abs=1e-6)

    frame_range = (scene.frame_start, scene.frame_end)
    scene.cursor.location = (2.0, -1.0, 0.0)
    started = time.perf_counter()
    assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    build_s = time.perf_counter() - started
    print(f"build through the operator: {build_s:.2f} s")
    rig = settings.character_rig
    assert rig is not None and rig.name == f"{SAMPLE.name}.rig"
    body_obj = next(c for c in rig.children if c.type == 'MESH')
    keys = body_obj.data.shape_keys.key_blocks
    assert {m: keys[m].value for m in body} == pytest.approx(body, abs=1e-6)
    action = rig.animation_data.action
    assert json.loads(action["gait_rates_json"]) == pytest.approx(
        {m: v for m, v in motion.items() if v > 0}, abs=1e-6)
    # Time-scaled to the measured period, root at the measured speed (stride matched, no sliding).
    info = character.tag_of(rig)["walk"]
    assert info["period_frames"] == pytest.approx(features.gait_period_s * 30.0, rel=1e-6)
    assert info["speed_m_per_s"] == pytest.approx(features.speed_m_per_s, rel=0.02)
    travelled = _root_y(scene, rig, 0) - _root_y(scene, rig, round(info["period_frames"] * info["cycles"]))
    assert travelled == pytest.approx(info["stride_m"] * info["cycles"], rel=0.02)
    # Placed at the 3D cursor; the scene's settings (its frame range: 1..250) are left alone.
    assert tuple(rig.location) == pytest.approx((2.0, -1.0, 0.0))
    assert (scene.frame_start, scene.frame_end) == frame_range
    # The character links to the measurement it was built from.
    assert character.tag_of(rig)["features"] == settings.features_path != ""
    assert character.tag_of(rig)["sheet"] == settings.sheet_path != ""
    # The panel shows the fit and the walk figures.
    from addon.services.results import blend_summary, character_summary

    shown = blend_summary(settings.blend_json)
    assert shown["body"]["residual"] == pytest.approx(solved["body"]["residual"])
    rows = dict(character_summary(character.tag_of(rig))["rows"])
    assert "measured" in rows["Speed"]
    labels = _panel_labels("GAIT_CHARACTER_PT_character") + _panel_labels("GAIT_CHARACTER_PT_blend_rates")
    assert any(label.startswith("Fit residual") for label in labels)
    assert rows["Speed"] in labels


def test_building_twice_makes_two_characters_and_touches_nothing_else(scene):
    settings = scene.gait_character
    # A user's own things that carry the names the builder would like to use.
    user_mesh = bpy.data.meshes.new("Alice.body")
    user_obj = bpy.data.objects.new("Alice.rig", user_mesh)
    scene.collection.objects.link(user_obj)
    user_obj.location = (1.0, 2.0, 3.0)
    user_action = bpy.data.actions.new("Alice.walk")
    user_action.use_fake_user = True
    bpy.data.collections.new("Alice")            # unlinked, but the name is taken
    before = {"obj": (user_obj.name, tuple(user_obj.location), user_obj.data.name),
              "action": user_action.name}
    _set_rates(scene)
    settings.character_name = "Alice"
    settings.cycles = 1
    first = panel.build_from_settings(bpy.context, settings)
    second = panel.build_from_settings(bpy.context, settings)
    assert first.collection.name == "Alice.001" and second.collection.name == "Alice.002"
    assert {o.name for o in first} == {"Alice.001.rig", "Alice.001.body"}
    assert {o.name for o in second} == {"Alice.002.rig", "Alice.002.body"}
    assert first.action.name != second.action.name and "Alice.walk" not in (first.action.name, second.action.name)
    assert (user_obj.name, tuple(user_obj.location), user_obj.data.name) == before["obj"]
    assert bpy.data.actions["Alice.walk"] == user_action and user_action.users == 1  # fake user only
    # Both characters walk; the second build did not touch the first one.
    assert first.rig.animation_data.action == first.action
    assert character.tag_of(first.rig)["name"] == "Alice.001"
    # The 7 standard actions came along once, not once per character.
    standard = [a.name for a in bpy.data.actions if a.name.startswith("gait.")]
    assert sorted(standard) == sorted(assets.MOTION_ACTIONS)
    assert settings.character_rig == second.rig


def test_shape_keys_bones_and_walk_follow_the_rates_and_the_sliders(scene):
    settings = scene.gait_character
    _set_rates(scene)
    settings.cycles = 1
    built = panel.build_from_settings(bpy.context, settings)
    keys = built.body.data.shape_keys.key_blocks
    assert {m: keys[m].value for m in BODY} == pytest.approx(BODY, abs=1e-6)
    joints = character_data.joint_positions_for_rates(BODY)
    for bone in ("thigh.L", "shin.R", "head"):
        assert np.allclose(built.rig.data.bones[bone].head_local, joints[bone][0], atol=1e-5), bone
    assert json.loads(built.action["gait_rates_json"]) == pytest.approx(
        {m: v for m, v in MOTION.items() if v > 0}, abs=1e-6)
    # No measurement: the standard models' period, keyed at the scene's 30 fps.
    assert built.walk["period_frames"] == pytest.approx(32.0, abs=1e-6)
    stride_before = built.walk["stride_m"]

    # Slider edits: shape keys at once, the bones and the walk follow (no UI: applied at once).
    settings.body_tall_large, settings.body_short_small = 0.2, 0.6
    assert keys["tall_large"].value == pytest.approx(0.2) and keys["short_small"].value == pytest.approx(0.6)
    shown = {**BODY, "tall_large": 0.2, "short_small": 0.6}
    effective = character.effective_body_rates(shown)
    assert sum(effective.values()) == pytest.approx(1.0)
    assert np.allclose(built.rig.data.bones["head"].tail_local,
                       character_data.joint_positions_for_rates(effective)["head"][1], atol=1e-5)
    settings.motion_stride_large = 0.0
    settings.motion_stride_small = 0.3
    action = built.rig.animation_data.action
    assert json.loads(action["gait_rates_json"]).get("stride_small") == pytest.approx(0.3)
    assert action.name == built.walk["action"]  # re-mixed in place, same name
    info = character.tag_of(built.rig)["walk"]
    assert info["stride_m"] < stride_before      # shorter body and shorter strides
    assert len([a for a in bpy.data.actions if a.name.startswith(built.collection.name)]) == 1


def test_slider_drags_are_debounced_in_the_ui(scene, monkeypatch):
    """In the UI the walk is re-mixed once, a moment after the last slider change (a timer);
    the shape keys follow every change at once."""
    settings = scene.gait_character
    _set_rates(scene)
    settings.cycles = 1
    built = panel.build_from_settings(bpy.context, settings)
    monkeypatch.setattr(character, "_deferred", lambda: True)
    calls = []
    real_remix = character._remix
    monkeypatch.setattr(character, "_remix", lambda *a, **k: (calls.append(1), real_remix(*a, **k)))
    for value in (0.35, 0.3, 0.25, 0.2):       # a drag: four updates in a row
        settings.motion_average = value
        settings.body_short_small = value
    keys = built.body.data.shape_keys.key_blocks
    assert keys["short_small"].value == pytest.approx(0.2) and calls == []
    assert bpy.app.timers.is_registered(character._run_pending)
    bpy.app.timers.unregister(character._run_pending)
    character._run_pending()                   # what the timer does DEBOUNCE_S after the drag
    assert calls == [1]
    assert json.loads(built.rig.animation_data.action["gait_rates_json"])["average"] == pytest.approx(
        0.2 / (sum(MOTION.values()) - 0.4 + 0.2))


def test_the_asymmetry_switch_remixes_the_walk(scene):
    settings = scene.gait_character
    _set_rates(scene)
    settings.blend_json = json.dumps({"asymmetry": {"arm_swing_scale_left": 1.5, "arm_swing_scale_right": 0.8,
                                                    "leg_phase_offset_cycles": -0.02, "enabled": True}})
    settings.cycles = 1
    built = panel.build_from_settings(bpy.context, settings)
    applied = json.loads(built.action["gait_asymmetry_json"])
    assert applied == pytest.approx({"leg_phase": -0.02, "arm_front_L": 1.5, "arm_back_L": 1.5,
                                     "arm_front_R": 0.8, "arm_back_R": 0.8})
    settings.asymmetry = False
    action = built.rig.animation_data.action
    assert json.loads(action["gait_asymmetry_json"]) == {}
    assert character.tag_of(built.rig)["walk"]["asymmetric"] is False
    settings.asymmetry = True
    assert json.loads(built.rig.animation_data.action["gait_asymmetry_json"]) == pytest.approx(applied)


@pytest.mark.parametrize("body, asymmetry", [
    ({"tall_large": 1.0}, None),
    ({"short_small": 1.0}, {"arm_swing_scale_left": 1.4, "arm_swing_scale_right": 0.7,
                            "leg_phase_offset_cycles": 0.03, "enabled": True}),
])
def test_feet_stay_planted_on_the_evaluated_armature(scene, body, asymmetry):
    settings = scene.gait_character
    _set_rates(scene, body={m: body.get(m, 0.0) for m in BODY}, motion={"average": 0.5, "stride_large": 0.5})
    if asymmetry:
        settings.blend_json = json.dumps({"asymmetry": asymmetry})
    settings.cycles = 2
    built = panel.build_from_settings(bpy.context, settings)
    frames = range(int(built.walk["frame_start"]), int(built.walk["frame_end"]) + 1)
    points = _sole_points(scene, built.rig, frames)
    slide = foot_skate_m(points)
    print(f"skate (cm) heel/ball/tip L, R: {np.round(100 * slide, 2)}; 5 mm band: "
          f"{np.round(100 * foot_skate_m(points, contact_band_m=0.005), 2)}; 2 mm band: "
          f"{np.round(100 * foot_skate_m(points, contact_band_m=0.002), 2)}")
    assert slide.max() <= SKATE_LIMIT_M
    # The feet do reach the floor (the walk is on the ground, not floating or sinking).
    assert points[..., 2].min(axis=0) == pytest.approx(np.zeros(6), abs=0.005)
    if asymmetry:
        # The arms swing differently: the left hand travels further than the right one.
        hands = {}
        for side in ("L", "R"):
            ys = []
            for frame in frames:
                scene.frame_set(frame)
                ys.append((built.rig.pose.bones[f"hand.{side}"].head - built.rig.pose.bones["root"].head).y)
            hands[side] = np.ptp(ys)
        assert hands["L"] > 1.3 * hands["R"]


def test_saved_and_reloaded_file_still_walks(scene, tmp_path):
    _set_rates(scene)
    scene.gait_character.cycles = 2
    built = panel.build_from_settings(bpy.context, scene.gait_character)
    names = (built.rig.name, built.body.name, built.action.name)
    end = int(built.walk["frame_end"])
    expected = _root_y(scene, built.rig, 0) - _root_y(scene, built.rig, end)
    saved = pipeline.save_blend(tmp_path / "walk é.blend")
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    scene = bpy.context.scene
    rig, body = bpy.data.objects[names[0]], bpy.data.objects[names[1]]
    assert rig.animation_data.action.name == names[2]
    assert {m: body.data.shape_keys.key_blocks[m].value for m in BODY} == pytest.approx(BODY, abs=1e-6)
    assert scene.gait_character.character_rig == rig
    travelled = _root_y(scene, rig, 0) - _root_y(scene, rig, end)
    assert travelled == pytest.approx(expected, abs=1e-4) and travelled > 2.0
    # The legs move, not only the root.
    knee = []
    for frame in (0, end // 4):
        scene.frame_set(frame)
        knee.append(tuple(rig.pose.bones["shin.L"].head - rig.pose.bones["root"].head))
    assert np.linalg.norm(np.subtract(*knee)) > 0.05


def test_build_declares_undo(scene):
    """Blender's own undo restores a build in the UI (memfile undo of the UNDO operator).
    The bpy module has no window, hence no undo stack: then only the declaration is checked
    (the failure rollback below is the add-on's own and is tested for real)."""
    assert 'UNDO' in bpy.types.GAIT_CHARACTER_OT_build_character.bl_options
    assert 'UNDO' in bpy.types.GAIT_CHARACTER_OT_solve_blend_rates.bl_options
    if not bpy.ops.ed.undo.poll():
        pytest.skip("no undo stack in the bpy module (background, no window)")
    _set_rates(scene)
    before = _scene_state()
    bpy.ops.ed.undo_push(message="before build")
    assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    bpy.ops.ed.undo()
    assert _scene_state() == before


# --------------------------------------------------------------------------- failures
def _user_content(scene):
    mesh = bpy.data.meshes.new("keep me")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("keep me", mesh)
    scene.collection.objects.link(obj)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    scene.frame_start, scene.frame_end, scene.frame_current = 5, 20, 7


def _out_of_date_copy(source: Path, target: Path) -> Path:
    """The character .blend with another character version (as an old build would have)."""
    bpy.ops.wm.open_mainfile(filepath=str(source))
    bpy.data.objects["GaitCharacter.rig"]["gait_character_version"] = 999
    bpy.ops.wm.save_as_mainfile(filepath=str(target), copy=True)
    return target


@pytest.mark.parametrize("fault", ["missing", "corrupt", "truncated", "other version", "bug half-way"])
def test_a_failed_build_leaves_the_file_as_it_was(scene, asset_dir, tmp_path, monkeypatch, capsys, fault):
    asset = assets.asset_blend_path()
    bad = tmp_path / "gait_character.blend"
    if fault == "corrupt":
        bad.write_bytes(b"this is not a blend file")
    elif fault == "truncated":
        bad.write_bytes(asset.read_bytes()[:4096])
    elif fault == "other version":
        _out_of_date_copy(asset, bad)
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        scene = bpy.context.scene
        scene.render.fps = 30
    if fault != "bug half-way":
        monkeypatch.setenv(assets.ASSETS_DIR_ENV, str(tmp_path))
        if fault == "missing":
            monkeypatch.setattr(assets, "_asset_file", lambda name: tmp_path / name)
    else:
        def broken_mix(*_args, **_kwargs):
            raise ZeroDivisionError("injected")

        monkeypatch.setattr(walk, "mix_walk", broken_mix)
    _set_rates(scene)
    _user_content(scene)
    before = _scene_state()
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.build_character()
    message = _one_line(info.value)
    print(f"{fault}: {message}")
    assert _scene_state() == before
    assert scene.gait_character.character_rig is None
    if fault == "bug half-way":
        assert "ZeroDivisionError" in message and "console" in message
        assert "Traceback" in capsys.readouterr().out
    else:
        assert str(bad) in message and "build.py assets" in message
        assert {"missing": "missing", "corrupt": "not a .blend", "truncated": "cannot be read",
                "other version": "version 999"}[fault] in message


def test_an_out_of_date_standard_models_table_is_refused(tmp_path, monkeypatch):
    stale = tmp_path / assets.STANDARD_MODELS_FILE
    stale.write_text(json.dumps({"schema": "gait-standard-models/0", "body": {}, "motion": {}}), encoding="utf-8")
    with pytest.raises(assets.AssetError) as info:
        assets.load_standard_models(stale)
    assert str(stale) in str(info.value) and "gait-standard-models/1" in str(info.value)


# --------------------------------------------------------------------------- preview and export
def test_preview_video_and_exports_contain_the_walk(scene, out_dir):
    cv2 = pytest.importorskip("cv2")
    settings = scene.gait_character
    settings.output_dir = str(out_dir)
    settings.preview_width_px, settings.preview_height_px = 96, 72
    settings.character_name = "Walker"
    _set_rates(scene)
    settings.cycles = 1
    built = panel.build_from_settings(bpy.context, settings)
    frames = int(built.walk["frame_end"]) - int(built.walk["frame_start"]) + 1

    started = time.perf_counter()
    assert bpy.ops.gait_character.preview_render() == {'FINISHED'}
    print(f"preview: {frames} frames at 96x72 in {time.perf_counter() - started:.2f} s")
    video = out_dir / "Walker.preview.mp4"
    capture = cv2.VideoCapture(str(video))
    images = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        images.append(image)
    assert len(images) == frames
    # The walker is in every frame (the temporary camera follows it) and it moves.
    background = np.median(np.stack(images), axis=0)
    assert all((np.abs(img.astype(int) - images[0][0, 0].astype(int)).max(axis=2) > 40).sum() > 50 for img in images)
    assert np.abs(images[0].astype(int) - images[frames // 2].astype(int)).max() > 40
    assert background.shape == (72, 96, 3)
    assert scene.camera is None and "GaitPreviewCamera" not in bpy.data.objects

    assert bpy.ops.gait_character.export(format='GLB') == {'FINISHED'}
    assert bpy.ops.gait_character.export(format='FBX') == {'FINISHED'}
    gltf = _glb_json(out_dir / "Walker.glb")
    assert len(gltf["animations"]) == 1               # the walk only, not the 7 standard actions
    animation = gltf["animations"][0]
    nodes = {gltf["nodes"][c["target"]["node"]]["name"] for c in animation["channels"]}
    assert {"root", "thigh.L", "shin.R", "upper_arm.L"} <= nodes
    times = gltf["accessors"][animation["samplers"][0]["input"]]
    assert times["max"][0] == pytest.approx((frames - 1) / 30.0, abs=1.5 / 30.0)
    assert "targets" in gltf["meshes"][0]["primitives"][0]  # the body's shape keys as morph targets
    fbx = (out_dir / "Walker.fbx").read_bytes()
    # Binary FBX with the mesh and the baked walk: curves for (nearly) every bone channel.
    assert fbx[:18] == b"Kaydara FBX Binary" and b"Walker.body" in fbx
    assert fbx.count(b"AnimationCurveNode") > 40 and fbx.count(b"AnimationCurve") > 100


# --------------------------------------------------------------------------- the one-shot command
def _make(*args, cwd=ROOT, script=False, env=None):
    command = [sys.executable, "addon/cli.py", "--", "make", *map(str, args)] if script else \
        [sys.executable, "-m", "addon.cli", "make", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, cwd=cwd, timeout=600,
                          env={**os.environ, **(env or {})})


def test_make_writes_every_result_and_never_overwrites(table, asset_dir, tmp_path):
    out = tmp_path / "make out é"
    started = time.perf_counter()
    # As a Blender binary runs it: the script file, its arguments after "--".
    done = _make("--side", SAMPLE / "side.mp4", "--front", SAMPLE / "front.mp4", "--camera", SAMPLE / "camera.json",
                 "--out", out, "--name", "Sample", "--walk-cycles", "1", "--preview-size", "96", "72", "--quiet",
                 script=True, env={assets.ASSETS_DIR_ENV: str(asset_dir)})
    print(f"make: {time.perf_counter() - started:.1f} s")
    assert done.returncode == 0, done.stderr[-3000:]
    assert sorted(p.name for p in out.iterdir()) == sorted([*pipeline.MAKE_OUTPUTS.values(), pipeline.MAKE_LOG])
    # Blender's per-frame lines went to the log, not to the terminal.
    assert "Video append frame" not in done.stderr + done.stdout
    assert "Video append frame" in (out / pipeline.MAKE_LOG).read_text(encoding="utf-8", errors="replace")
    features = GaitFeatures.load(out / "features.json")
    rates = json.loads((out / "blend_rates.json").read_text(encoding="utf-8"))
    assert sum(rates["body"]["rates"].values()) == pytest.approx(1.0, abs=1e-6)
    assert (out / "sheet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "preview.mp4").stat().st_size > 1000
    # The saved character: the solved rates, walking.
    bpy.ops.wm.open_mainfile(filepath=str(out / "character.blend"))
    rig = bpy.data.objects["Sample.rig"]
    keys = bpy.data.objects["Sample.body"].data.shape_keys.key_blocks
    assert {m: keys[m].value for m in rates["body"]["rates"]} == pytest.approx(rates["body"]["rates"], abs=1e-6)
    scene = bpy.context.scene
    assert scene.camera is not None and bpy.context.scene.render.fps == round(features.fps_side)
    assert _root_y(scene, rig, 0) - _root_y(scene, rig, scene.frame_end) > 0.5
    # The saved character links to its features and its sheet (their final names, not the staging folder's).
    assert character.tag_of(rig)["features"] == str(out / "features.json")
    assert character.tag_of(rig)["sheet"] == str(out / "sheet.png")
    # make ran without the add-on registered; opened with it, the panel shows that character.
    addon.register()
    try:
        bpy.ops.wm.open_mainfile(filepath=str(out / "character.blend"))
        settings = bpy.context.scene.gait_character
        assert settings.character_rig == bpy.data.objects["Sample.rig"]
        assert (settings.features_path, settings.sheet_path) == (str(out / "features.json"), str(out / "sheet.png"))
        assert GaitFeatures.from_dict(json.loads(settings.features_json)) == features
        assert character.rates_from_settings(settings)[1] == pytest.approx(
            {m: rates["motion"]["rates"].get(m, 0.0) for m in character.rates_from_settings(settings)[1]}, abs=1e-6)
    finally:
        addon.unregister()

    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = _make("--side", SAMPLE / "side.mp4", "--camera", SAMPLE / "camera.json", "--out", out,
                  env={assets.ASSETS_DIR_ENV: str(asset_dir)})
    assert again.returncode == 2
    line = again.stderr.strip().splitlines()
    assert len(line) == 1 and "exists already" in line[0] and "--force" in line[0]
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps


def test_make_rejects_bad_input_with_one_line(tmp_path):
    cases = [
        (["--side", tmp_path / "no such video.mp4", "--out", tmp_path / "o"], "no such video.mp4"),
        (["--side", SAMPLE / "side.mp4", "--out", tmp_path / "o", "--cycles", "0"], "--cycles"),
        (["--side", SAMPLE / "side.mp4", "--camera", SAMPLE / "camera.json", "--focal-px", "500",
          "--out", tmp_path / "o"], "not both"),
        (["--side", SAMPLE / "side.mp4", "--out", tmp_path / "o", "--bogus"], "--bogus"),
        (["--out", tmp_path / "o"], "--side"),
        (["--side", SAMPLE / "side.mp4", "--out", tmp_path / "o", "--walk-cycles", "0"], "--cycles"),
    ]
    for index, (args, expected) in enumerate(cases):
        # The last two run the script the way ``blender --python addon/cli.py -- make`` does
        # (``--walk-cycles``: Blender's Cycles add-on claims ``--cycles`` after ``--``).
        done = _make(*args, script=index >= len(cases) - 2)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2, (args, done.stderr)
        assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], lines
    assert not (tmp_path / "o").exists()


def test_pipeline_steps_run_on_their_own(scene, sample_features, table, tmp_path):
    rates = pipeline.solve(sample_features, path=tmp_path / "rates.json")
    assert json.loads((tmp_path / "rates.json").read_text(encoding="utf-8"))["body"]["rates"] == rates["body"]["rates"]
    built = pipeline.build(sample_features, rates, name="Piped", cycles=1)
    assert built.collection.name == "Piped" and built.walk["cycles"] == 1
    assert tuple(built.rig.location) == (0.0, 0.0, 0.0)         # a script's default placement: the origin
    still = pipeline.render_preview(tmp_path / "still.png", width_px=64, height_px=48)
    assert still.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
