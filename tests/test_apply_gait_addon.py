"""Apply Gait from the add-on: the operator on the selected armature, and the pipeline call.

Real bpy, the real character build, the bundled sample measured by gait_core, and a
MakeHuman human with MPFB's game-engine rig built from ``../shared/data/makehuman_rigs``.
"""
from __future__ import annotations

from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402
from addon import pipeline  # noqa: E402
from blend_assets import retarget  # noqa: E402
from blend_assets.makehuman_rig import DATA_DIR, build_makehuman  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "studio_walk"


@pytest.fixture(scope="module")
def makehuman_dir():
    if not DATA_DIR.is_dir():
        pytest.skip(f"real data not available: {DATA_DIR} is missing (see ../shared/data/README.md)")
    return DATA_DIR


@pytest.fixture(scope="module")
def sample_features(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sample")
    pipeline.measure(SAMPLE / "side.mp4", SAMPLE / "front.mp4", camera=SAMPLE / "camera.json",
                     features_path=folder / "Alice.features.json")
    return folder / "Alice.features.json"


@pytest.fixture
def scene():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    yield scene
    addon.unregister()
    bpy.ops.wm.read_homefile(use_factory_startup=True)


def _select(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def test_operator_applies_the_scene_characters_walk(scene, makehuman_dir, sample_features):
    from gait_core import GaitFeatures

    built = pipeline.build(sample_features, name="Alice", cycles=3)
    target, body = build_makehuman("game_engine")
    _select(target)
    objects_before = set(bpy.data.objects)
    assert bpy.ops.gait_character.apply_gait() == {"FINISHED"}
    action = target.animation_data.action
    assert action.name == "Alice.gait" and target.animation_data.action_slot is not None
    assert set(bpy.data.objects) == objects_before           # no objects added or removed
    assert built.rig.animation_data.action == built.action    # the character keeps its walk
    height = GaitFeatures.load(sample_features).height_m
    assert retarget.rig_height_m(target)[0] == pytest.approx(height, rel=1e-3)   # scaled to the person
    assert action["gait_skate_m"] <= 0.02
    bpy.ops.object.mode_set(mode="POSE")      # from Pose Mode too, and back to it
    assert bpy.ops.gait_character.apply_gait(scale_to_height=False) == {"FINISHED"}
    assert target.animation_data.action.name == "Alice.gait.001"
    assert bpy.context.mode == "POSE"


def test_operator_reports_a_rig_no_preset_fits(scene):
    arm = bpy.data.armatures.new("Odd")
    rig = bpy.data.objects.new("Odd", arm)
    scene.collection.objects.link(rig)
    _select(rig)
    bpy.ops.object.mode_set(mode="EDIT")
    for name in ("Bone", "Bone.001"):
        eb = arm.edit_bones.new(name)
        eb.head, eb.tail = (0, 0, 0), (0, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    with pytest.raises(RuntimeError, match="finds no bone for hips, thigh.L"):
        bpy.ops.gait_character.apply_gait()
    assert rig.animation_data is None


def test_pipeline_apply_gait_leaves_only_the_new_action(scene, makehuman_dir, sample_features):
    target, body = build_makehuman("mixamo")
    before = {kind: set(getattr(bpy.data, kind)) for kind in ("objects", "meshes", "armatures", "collections")}
    result = pipeline.apply_gait(target, sample_features, cycles=3)
    after = {kind: set(getattr(bpy.data, kind)) for kind in before}
    assert after == before                 # the temporary character is gone again
    assert result.action.name == "Alice.gait" and target.animation_data.action == result.action
    assert result.bone_map == "mixamo" and "mixamorig:" in result.detection
    assert result.skate_m <= 0.02
    assert "scaled x" in result.summary()


def test_undo_restores_the_rig(scene, makehuman_dir, sample_features):
    """Blender's undo takes the new action and the scaling back (when the bpy module has an
    undo stack; else only the operator's declaration is checked, as for Build Character)."""
    assert 'UNDO' in bpy.types.GAIT_CHARACTER_OT_apply_gait.bl_options
    pipeline.build(sample_features, name="Alice", cycles=2)
    target, _body = build_makehuman("mixamo")
    _select(target)
    name, scale = target.name, tuple(target.scale)
    actions = sorted(a.name for a in bpy.data.actions)
    bpy.ops.ed.undo_push(message="before Apply Gait")
    assert bpy.ops.gait_character.apply_gait() == {"FINISHED"}
    assert "Alice.gait" in bpy.data.actions and tuple(bpy.data.objects[name].scale) != scale
    if not bpy.ops.ed.undo.poll():
        pytest.skip("no undo stack in the bpy module here (background, no window)")
    bpy.ops.ed.undo()
    rig = bpy.data.objects[name]
    assert tuple(rig.scale) == pytest.approx(scale)
    assert rig.animation_data is None or rig.animation_data.action is None
    assert sorted(a.name for a in bpy.data.actions) == actions


def test_walk_onto_the_users_file(scene, makehuman_dir, sample_features, tmp_path):
    """``make --onto hero.blend:Hero``'s step: the user's file opened, the walk put on the
    named armature, the result saved beside the outputs; the user's file is not written."""
    import hashlib

    target, _body = build_makehuman("mixamo", name="Hero")
    user_file = tmp_path / "hero.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(user_file))
    digest = hashlib.sha256(user_file.read_bytes()).hexdigest()
    with pytest.raises(Exception, match="has no armature 'Villain' \\(armatures: Hero\\)"):
        pipeline.apply_gait_to_file(user_file, "Villain", sample_features, out=tmp_path / "out.blend")
    out, result = pipeline.apply_gait_to_file(user_file, "Hero", sample_features, out=tmp_path / "out.blend",
                                              cycles=2)
    assert hashlib.sha256(user_file.read_bytes()).hexdigest() == digest
    assert result.action.name == "Alice.gait"
    with pytest.raises(Exception, match="exists"):
        pipeline.apply_gait_to_file(user_file, "Hero", sample_features, out=out)
    bpy.ops.wm.open_mainfile(filepath=str(out))
    hero = bpy.data.objects["Hero"]
    assert hero.animation_data.action.name == "Alice.gait" and hero.animation_data.action_slot is not None
    assert sorted(o.name for o in bpy.data.objects) == ["Hero", "Hero.body"]


def test_save_bone_map_outside_an_extension_says_where(scene, makehuman_dir, tmp_path):
    """Outside an installed extension there is no user folder: one clear report; with a
    folder the detected map is written under the given name, and detection finds it there."""
    from addon.services import retarget as service
    from blend_assets import bone_map as bm

    target, _body = build_makehuman("game_engine")
    _select(target)
    with pytest.raises(RuntimeError, match="no user folder outside an installed extension"):
        bpy.ops.gait_character.save_bone_map(name="hero rig")
    found, _summary = service.resolve_bone_map(target)
    path = service.save_user_map(found, "hero rig", folder=tmp_path)
    assert path.name == "hero_rig.json"
    again = bm.detect(target.data.bones.keys(), extra_folders=[tmp_path])
    assert again.bone_map.name == "hero_rig" and again.bone_map.bones == found.bones


def test_operator_on_a_mocap_import(scene, sample_features):
    """A Bandai BVH imported by Blender (its rest is every joint along X): Apply Gait starts
    from its take's standing frame, says so, and the walk replaces its take as the active
    action (the take is kept)."""
    folder = Path(__file__).resolve().parents[2] / "shared" / "data" / "bandai_walk"
    if not folder.is_dir():
        pytest.skip(f"real data not available: {folder} is missing (see ../shared/data/README.md)")
    pipeline.build(sample_features, name="Alice", cycles=2)
    bpy.ops.import_anim.bvh(filepath=str(sorted(folder.glob("*.bvh"))[0]))
    rig = bpy.context.object
    take = rig.animation_data.action
    _select(rig)
    result = pipeline.apply_gait(rig)
    assert any("no standing body" in note for note in result.notes), result.notes
    assert rig.animation_data.action == result.action and take.name in bpy.data.actions
    assert take.use_fake_user or take.users > 0
    assert result.skate_m <= 0.02
