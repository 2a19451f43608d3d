"""The standard character: mesh, armature, shape keys, body-rate blending and posing (real bpy)."""
from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blend_assets import character, character_data, skeleton  # noqa: E402
from gait_core.errors import GaitInputError, OutputFileError  # noqa: E402

pytestmark = pytest.mark.blender


def _fresh_character():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return character.build_character()


def _evaluated_co(obj) -> np.ndarray:
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    me = evaluated.to_mesh()
    co = np.zeros(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    evaluated.to_mesh_clear()
    return co.reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3]


def _set_only_key(body, name):
    for key in body.data.shape_keys.key_blocks:
        key.value = 0.0
    if name != "Basis":
        body.data.shape_keys.key_blocks[name].value = 1.0


def test_rig_has_the_skeleton_bones_parents_rest_positions_and_roll():
    rig, body = _fresh_character()
    assert rig.name == "GaitCharacter.rig" and rig.type == "ARMATURE"
    bones = rig.data.bones
    assert sorted(b.name for b in bones) == sorted(skeleton.BONE_NAMES)
    for name, (parent, head, tail) in skeleton.BONES.items():
        bone = bones[name]
        assert (bone.parent.name if bone.parent else None) == parent
        assert np.allclose(bone.head_local, head, atol=1e-5), name
        assert np.allclose(bone.tail_local, tail, atol=1e-5), name
        # local X = world +X made perpendicular to the bone
        y = np.subtract(tail, head) / np.linalg.norm(np.subtract(tail, head))
        want_x = np.array([1.0, 0.0, 0.0]) - y[0] * y
        want_x /= np.linalg.norm(want_x)
        assert np.allclose(np.array(bone.matrix_local)[:3, 0], want_x, atol=1e-4), name
    assert not bones["root"].use_deform
    assert body.name == "GaitCharacter.body" and body.parent == rig


def test_mesh_is_a_smooth_quad_surface_with_keys_materials_uvs_modifiers_and_weights():
    rig, body = _fresh_character()
    me = body.data
    assert [k.name for k in me.shape_keys.key_blocks] == ["Basis", *character_data.MODEL_NAMES]
    assert me.shape_keys.use_relative
    # closed all-quad surface: every edge between exactly two faces
    assert all(p.loop_total == 4 for p in me.polygons)
    edge_use = {}
    for poly in me.polygons:
        for key in poly.edge_keys:
            edge_use[key] = edge_use.get(key, 0) + 1
    assert set(edge_use.values()) == {2}
    assert len(me.vertices) - len(me.edges) + len(me.polygons) == 2   # one closed piece, genus 0
    assert all(p.use_smooth for p in me.polygons)
    # materials: readable clothing / skin split, left shoe marked, no chroma green
    colours = {m.name.split(".", 1)[1]: tuple(m.diffuse_color) for m in me.materials}
    assert {"skin", "shirt", "trousers", "shoe", "shoe_left"} <= set(colours)
    assert len(set(colours.values())) == len(colours)
    assert all(not (g > r + 0.1 and g > b + 0.1) for r, g, b, _a in colours.values())
    used = np.zeros(len(me.polygons), dtype=int)
    me.polygons.foreach_get("material_index", used)
    assert len(set(used)) == len(me.materials)
    # UVs in the unit square
    assert len(me.uv_layers) == 1
    uv = np.zeros(len(me.loops) * 2)
    me.uv_layers[0].data.foreach_get("uv", uv)
    assert uv.min() >= 0.0 and uv.max() <= 1.0 and np.ptp(uv) > 0.9
    # modifiers: armature (deform the cage) then subdivision
    kinds = [m.type for m in body.modifiers]
    assert kinds == ["ARMATURE", "SUBSURF"]
    assert body.modifiers[0].object == rig
    assert (body.modifiers[1].levels, body.modifiers[1].render_levels) == (1, 1)
    assert len(me.vertices) < 1500      # moderate cage (~4k vertices subdivided)
    # weights: every vertex 1..4 deform bones, normalized
    names = {g.index: g.name for g in body.vertex_groups}
    assert set(names.values()) == set(skeleton.BONE_NAMES) - {"root"}
    for v in me.vertices:
        weights = [g.weight for g in v.groups if g.weight > 0.0]
        assert 1 <= len(weights) <= 4, v.index
        assert abs(sum(weights) - 1.0) < 1e-4, v.index


def test_rest_body_is_170_m_tall_on_the_floor_facing_minus_y_with_arms_clear_of_the_trunk():
    rig, body = _fresh_character()
    m = character.measure_mesh(body)
    assert abs(m["height_m"] - 1.70) < 0.002
    assert abs(m["bottom_z_m"]) < 0.001
    assert 3000 < m["vertex_count"] < 8000
    # the abdomen band's silhouette has gaps: arms hang apart from the trunk
    assert m["width_extent_m"] - m["width_m"] > 0.04
    assert 0.30 < m["width_m"] < 0.50 and 0.15 < m["thickness_m"] < 0.25
    co = _evaluated_co(body)
    # the toes point to -Y: the front of the feet is far ahead of the heels
    low = co[co[:, 2] < 0.03]
    assert low[:, 1].min() < -0.19 and low[:, 1].max() < 0.08
    # the nose is in front (-Y) of the face
    head = co[(co[:, 2] > 1.58) & (co[:, 2] < 1.62)]
    assert -head[:, 1].min() > head[:, 1].max() + 0.02


def test_each_shape_key_changes_height_width_and_thickness_as_designed():
    rig, body = _fresh_character()
    measured = {}
    for name in ("Basis", *character_data.MODEL_NAMES):
        _set_only_key(body, name)
        measured[name] = character.measure_mesh(body)
        assert abs(measured[name]["bottom_z_m"]) < 0.001, name
    basis = measured["Basis"]
    for name in character_data.MODEL_NAMES:
        m = measured[name]
        assert abs(m["height_m"] - (1.90 if name.startswith("tall") else 1.50)) < 0.01, name
        for feature in ("width_m", "thickness_m"):
            if name.endswith("large"):
                assert m[feature] > 1.08 * basis[feature], (name, feature)
            else:
                assert m[feature] < 0.92 * basis[feature], (name, feature)
    # a 50/50 blend lies between its two models
    body.data.shape_keys.key_blocks["tall_large"].value = 0.5
    body.data.shape_keys.key_blocks["short_small"].value = 0.5
    half = character.measure_mesh(body)
    for feature in ("height_m", "width_m", "thickness_m"):
        lo, hi = sorted((measured["tall_large"][feature], measured["short_small"][feature]))
        assert lo + 0.01 < half[feature] < hi - 0.01, feature
    # by design the Basis is the average of the four models
    for key in body.data.shape_keys.key_blocks[1:]:
        key.value = 0.25
    quarter = character.measure_mesh(body)
    for feature in ("height_m", "width_m", "thickness_m"):
        assert abs(quarter[feature] - basis[feature]) < 0.005, feature


@pytest.mark.parametrize("model", character_data.MODEL_NAMES)
def test_apply_body_rates_moves_the_skeleton_to_the_blended_body(model):
    rig, body = _fresh_character()
    bpy.context.view_layer.objects.active = body
    applied = character.apply_body_rates(rig, body, {model: 1.0})
    assert applied[model] == 1.0 and sum(applied.values()) == 1.0
    assert bpy.context.view_layer.objects.active == body and rig.mode == "OBJECT"
    assert body.data.shape_keys.key_blocks[model].value == 1.0
    joints = character_data.model_joints(character_data.BODY_MODELS[model])
    for name, (head, tail) in joints.items():
        assert np.allclose(rig.data.bones[name].head_local, head, atol=1e-5), name
        assert np.allclose(rig.data.bones[name].tail_local, tail, atol=1e-5), name
    co = _evaluated_co(body)
    assert abs(co[:, 2].min()) < 0.001
    for name in ("toe.L", "toe.R", "hand.L", "hand.R", "head"):
        tail = np.array(rig.data.bones[name].tail_local)
        assert np.linalg.norm(co - tail, axis=1).min() < 0.02, name   # bone ends at the surface
    for name in ("foot.L", "forearm.R"):   # ankle / elbow inside the limb, near its surface
        head = np.array(rig.data.bones[name].head_local)
        assert np.linalg.norm(co - head, axis=1).min() < 0.07, name


def test_apply_body_rates_blends_linearly_and_rejects_bad_rates():
    rig, body = _fresh_character()
    rates = {"tall_large": 0.5, "short_small": 0.5}
    character.apply_body_rates(rig, body, rates)
    a = character_data.model_joints(character_data.BODY_MODELS["tall_large"])
    b = character_data.model_joints(character_data.BODY_MODELS["short_small"])
    blended = character.joint_positions_for_rates(rates)
    for name in skeleton.BONE_NAMES:
        for end in (0, 1):
            assert np.allclose(blended[name][end], 0.5 * (np.add(a[name][end], b[name][end])))
        assert np.allclose(rig.data.bones[name].tail_local, blended[name][1], atol=1e-5)
    for bad in ({"tall_large": 0.7}, {"giant": 1.0}, {"tall_large": float("nan")}, {"tall_large": 1.5, "short_small": -0.5}):
        with pytest.raises(GaitInputError):
            character.apply_body_rates(rig, body, bad)


def test_rotating_the_thigh_about_local_x_swings_the_foot_in_the_sagittal_plane():
    rig, body = _fresh_character()
    rest = _evaluated_co(body)
    toe_l = np.array(rig.data.bones["toe.L"].tail_local)
    toe_r = np.array(rig.data.bones["toe.R"].tail_local)
    left_foot = np.linalg.norm(rest - toe_l, axis=1) < 0.06
    right_foot = np.linalg.norm(rest - toe_r, axis=1) < 0.06
    thigh = rig.pose.bones["thigh.L"]
    thigh.rotation_mode = "XYZ"
    moves = {}
    for degrees in (-30.0, 30.0):
        thigh.rotation_euler = (math.radians(degrees), 0.0, 0.0)
        posed = _evaluated_co(body)
        moves[degrees] = (posed[left_foot] - rest[left_foot]).mean(axis=0)
        assert np.abs(posed[right_foot] - rest[right_foot]).max() < 1e-6
    # hip flexion (negative X rotation) brings the left foot forward (-Y), not sideways
    forward = moves[-30.0]
    assert forward[1] < -0.35 and abs(forward[0]) < 0.02 and forward[2] > 0.05
    assert moves[30.0][1] > 0.35 and abs(moves[30.0][0]) < 0.02


def test_build_is_deterministic():
    _rig, body = _fresh_character()
    first = {k.name: np.array([p.co[:] for p in k.data]) for k in body.data.shape_keys.key_blocks}
    _rig, body = _fresh_character()
    for key in body.data.shape_keys.key_blocks:
        assert np.array_equal(first[key.name], np.array([p.co[:] for p in key.data])), key.name


def test_numpy_subdivision_matches_blenders_evaluated_surface():
    rig, body = _fresh_character()
    co = np.array([v.co[:] for v in body.data.vertices])
    faces = np.array([p.vertices[:] for p in body.data.polygons])
    ours = character.subdivided_limit_points(co, faces)
    theirs = _evaluated_co(body)
    assert ours.shape == theirs.shape
    for axis in range(3):
        assert np.abs(np.sort(ours[:, axis]) - np.sort(theirs[:, axis])).max() < 1e-4


def test_measure_mesh_reads_silhouette_widths_of_a_known_shape():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    me = bpy.data.meshes.new("boxes")
    verts, faces = [], []
    # two 0.1 x 0.2 x 1.7 boxes 0.3 m apart: the silhouette is 0.2 m wide, its extent 0.5 m
    for x0 in (-0.25, 0.15):
        base = len(verts)
        verts += [(x, y, z) for x in (x0, x0 + 0.1) for y in (-0.1, 0.1) for z in (0.0, 1.7)]
        faces += [tuple(base + i for i in f) for f in
                  ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))]
    me.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new("boxes", me)
    bpy.context.scene.collection.objects.link(obj)
    m = character.measure_mesh(obj)
    assert abs(m["height_m"] - 1.7) < 1e-6
    assert abs(m["width_m"] - 0.2) < 1e-6 and abs(m["width_extent_m"] - 0.5) < 1e-6
    assert abs(m["thickness_m"] - 0.2) < 1e-6
    assert np.allclose(m["band_z_m"], (1.7 * 0.45, 1.7 * 0.67))


def test_save_character_blend_writes_a_file_that_opens_with_the_character(out_dir):
    path = character.save_character_blend(out_dir / "gait character.blend")
    assert path.is_file()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    rig = bpy.data.objects["GaitCharacter.rig"]
    body = bpy.data.objects["GaitCharacter.body"]
    assert body.parent == rig and len(body.data.shape_keys.key_blocks) == 5
    assert abs(character.measure_mesh(body)["height_m"] - 1.70) < 0.002
    with pytest.raises(OutputFileError):
        character.save_character_blend(out_dir / "character.txt")
