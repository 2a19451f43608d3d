"""Data loss (issue 24): a slider edit re-mixes the character's walk and must not delete the old
walk when another rig plays it or an NLA strip holds it (they silently became None).

Through the add-on as a user works: Build Character, an animator reuses the walk, then a blend
rate slider moves.  Real bpy, the bundled character .blend.
"""
from __future__ import annotations

import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402
from blend_assets import motion  # noqa: E402

pytestmark = pytest.mark.blender


@pytest.fixture
def scene():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    yield scene
    addon.unregister()
    bpy.ops.wm.read_homefile(use_factory_startup=True)


def _pose(rig, frame):
    bpy.context.scene.frame_set(frame)
    return {b.name: tuple(round(v, 6) for v in b.matrix.translation) for b in rig.pose.bones}


def test_a_slider_edit_keeps_the_walk_another_rig_and_an_nla_strip_use(scene):
    settings = scene.gait_character
    settings.cycles = 1
    settings.character_name = "Alice"
    assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    rig = settings.character_rig
    old = rig.animation_data.action
    old_name, old_range = old.name, tuple(old.frame_range)
    other = motion.build_bare_armature("AnimatorsRig")
    motion.assign_action(other, old)
    holder = bpy.data.objects.new("NlaHolder", None)
    scene.collection.objects.link(holder)
    strip = holder.animation_data_create().nla_tracks.new().strips.new("Alice's walk", 1, old)
    other_pose = _pose(other, 9)

    settings.motion_average, settings.motion_stoop_large = 0.4, 0.6   # the sliders re-mix the walk

    new = rig.animation_data.action
    assert new is not None and new != old and new.name == old_name
    assert other.animation_data.action == old and strip.action == old   # still there, unchanged
    assert old.name == f"{old_name}.previous" and tuple(old.frame_range) == old_range
    assert _pose(other, 9) == other_pose
    assert '"stoop_large"' in new["gait_rates_json"] and '"stoop_large"' not in old["gait_rates_json"]


def test_a_slider_edit_replaces_a_walk_only_the_character_uses(scene):
    settings = scene.gait_character
    settings.cycles = 1
    assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    rig = settings.character_rig
    name = rig.animation_data.action.name
    count = len(bpy.data.actions)
    settings.motion_average, settings.motion_stride_large = 0.5, 0.5
    assert rig.animation_data.action.name == name and len(bpy.data.actions) == count
    assert bpy.data.actions.get(f"{name}.previous") is None
