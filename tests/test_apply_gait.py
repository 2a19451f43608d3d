"""Apply Gait: the person's walk retargeted onto someone else's rig, with real bpy.

Targets are built here from real data: MakeHuman's CC0 base mesh skinned with MPFB's Mixamo
and game-engine rigs (``../shared/data/makehuman_rigs``), and Rigify's human metarig from
bpy's bundled Rigify, in its A-pose and turned into a T-pose.  Each plays the walk as Blender
evaluates the new action; what is checked is what an animator would look at: the character
travels at the person's speed per leg length, its feet alternate and stay put while planted,
and nothing of theirs changed.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blend_assets import bone_map as bm  # noqa: E402
from blend_assets import gait_kinematics as gk  # noqa: E402
from blend_assets import motion, retarget, skeleton  # noqa: E402
from blend_assets.makehuman_rig import DATA_DIR, build_makehuman  # noqa: E402

CYCLES = 3
PERIOD_S = 1.1
FPS = 30


@pytest.fixture(scope="module")
def makehuman_dir():
    if not DATA_DIR.is_dir():
        pytest.skip(f"real data not available: {DATA_DIR} is missing (see ../shared/data/README.md)")
    return DATA_DIR


@pytest.fixture
def scene():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    yield scene
    bpy.ops.wm.read_homefile(use_factory_startup=True)


def _source():
    """Our rig playing a mixed, time-scaled walk (what the built character plays)."""
    rig = motion.build_bare_armature("Person")
    action = motion.mix_walk_actions(rig, {"average": 0.6, "stride_large": 0.4}, name="Person.walk",
                                     cycles=CYCLES, period_s=PERIOD_S, fps=FPS)
    return rig, action


def _metarig(pose: str):
    import addon_utils
    from mathutils import Matrix, Vector

    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    rig = bpy.context.object
    if pose == "T":
        bpy.ops.object.mode_set(mode="EDIT")
        for side, sign in (("L", 1.0), ("R", -1.0)):
            upper = rig.data.edit_bones[f"upper_arm.{side}"]
            turn = (upper.tail - upper.head).normalized().rotation_difference(Vector((sign, 0.0, 0.0)))
            pivot = upper.head.copy()
            m = Matrix.Translation(pivot) @ turn.to_matrix().to_4x4() @ Matrix.Translation(-pivot)
            for eb in [upper, *upper.children_recursive]:
                eb.transform(m)
        bpy.ops.object.mode_set(mode="OBJECT")
    return rig


def _target(kind: str):
    if kind == "rigify_A":
        return _metarig("A"), "rigify_metarig"
    if kind == "rigify_T":
        return _metarig("T"), "rigify_metarig"
    if kind == "ours":  # a character this add-on built earlier
        twin = motion.build_bare_armature("Twin")
        twin.location = (2.0, 0.0, 0.0)
        return twin, "gait_character"
    if kind == "rigify_generated":
        _metarig("A")
        bpy.ops.pose.rigify_generate()
        return bpy.context.object, "rigify_generated"
    if kind == "mixamo_fbx":
        # As an FBX from Mixamo arrives: a centimetre armature under a 0.01 scale, turned
        # a quarter about Z and parented to an empty that is moved.
        from mathutils import Matrix

        rig, body = build_makehuman("mixamo")
        bpy.context.view_layer.objects.active = rig
        bpy.ops.object.mode_set(mode="EDIT")
        # All ends from the metre values first: a connected child's head is its parent's tail.
        ends = {eb.name: (eb.head * 100.0, eb.tail * 100.0, eb.roll) for eb in rig.data.edit_bones}
        for eb in rig.data.edit_bones:
            eb.head, eb.tail, eb.roll = ends[eb.name]
        bpy.ops.object.mode_set(mode="OBJECT")
        body.data.transform(Matrix.Scale(100.0, 4))
        rig.scale = (0.01, 0.01, 0.01)
        holder = bpy.data.objects.new("Holder", None)
        bpy.context.scene.collection.objects.link(holder)
        holder.location = (1.5, -0.5, 0.0)
        rig.parent = holder
        rig.rotation_euler = (0.0, 0.0, math.radians(90.0))
        bpy.context.view_layer.update()
        return rig, "mixamo"
    if kind.endswith("_bvh"):
        # A mocap skeleton as Blender's BVH importer makes it (Euler bones, its take as the
        # active action).  Its rest is its file's joint offsets (Bandai's: every bone along
        # X), no standing body: the walk starts from its take's double-support frame.
        from pathlib import Path

        folder = Path(__file__).resolve().parents[2] / "shared" / "data" / (
            "bandai_walk" if kind == "bandai_bvh" else "xia_walk")
        if not folder.is_dir():
            pytest.skip(f"real data not available: {folder} is missing (see ../shared/data/README.md)")
        bpy.ops.import_anim.bvh(filepath=str(sorted(folder.glob("*.bvh"))[0]))
        rig = bpy.context.object
        found = bm.detect(rig.data.bones.keys()).bone_map
        bpy.context.scene.frame_set(retarget.standing_reference_frame(rig, found))
        rig.scale *= 1.70 / retarget.rig_height_m(rig, "pose")[0]   # file units -> a person's height
        bpy.context.view_layer.update()
        return rig, kind
    rig, _body = build_makehuman(kind)
    return rig, {"mixamo": "mixamo", "game_engine": "makehuman_game_engine", "default": "makehuman_default"}[kind]


def _reference(rig) -> dict:
    """World matrices of the rig's bones in the pose the walk starts from (its pose now: its
    rest for a rig that plays nothing, a standing frame of its take for a mocap import)."""
    bpy.context.view_layer.update()
    return {pb.name: rig.matrix_world @ pb.matrix for pb in rig.pose.bones}


def _flat_feet(rig, bones: dict, foot_frames) -> tuple[dict, float]:
    """World matrices of each foot and toe where that foot stands flat in the rig's take, and
    the floor there (its lowest joint)."""
    out, lows = {}, []
    for side, frame in foot_frames.items():
        bpy.context.scene.frame_set(frame)
        out[side] = {n: rig.matrix_world @ rig.pose.bones[n].matrix for n in (bones[f"foot.{side}"], bones[f"toe.{side}"])}
        lows += [m.translation.z for m in out[side].values()]
    return out, min(lows)


def _sole_points(rig, bones: dict, frames, floor_z, ref, feet=None) -> np.ndarray:
    """Heel, ball and toe tip of each foot (F, 6, 3), as Blender evaluates the target: under
    the ankle (a third of the foot behind it) and the ball, carried by the foot bone, and
    under the toe tip, carried by the toe (a stub toe has none: the ball again), on the floor
    of the reference pose ``ref``."""
    from mathutils import Vector

    points = []
    for s in ("L", "R"):
        ref = (feet or {}).get(s) or ref
        foot, toe = bones[f"foot.{s}"], bones[f"toe.{s}"]
        length = rig.data.bones[toe].length
        ankle, ball = ref[foot].translation, ref[toe].translation
        tip = ref[toe] @ Vector((0.0, length, 0.0))
        forward = (ball - ankle)
        forward.z = 0.0
        heel = ankle - forward * 0.3
        tip_bone = toe
        if (tip - ball).length < 0.25 * forward.length:   # a mocap import's end-joint stub
            tip, tip_bone = ball, foot
        for bone, p in ((foot, heel), (foot, ball), (tip_bone, tip)):
            points.append((bone, ref[bone].inverted() @ Vector((p.x, p.y, floor_z))))
    out = []
    for frame in frames:
        bpy.context.scene.frame_set(int(frame))
        world = rig.matrix_world
        out.append([tuple(world @ rig.pose.bones[name].matrix @ p) for name, p in points])
    return np.array(out)


def _pelvis_path(rig, bone, frames) -> np.ndarray:
    """World head of ``bone`` (F, 3), as Blender evaluates the rig."""
    out = []
    for frame in frames:
        bpy.context.scene.frame_set(int(frame))
        out.append(tuple(rig.matrix_world @ rig.pose.bones[bone].head))
    return np.array(out)


def _leg_length(rig, bones, ref=None) -> float:
    ref = ref or {b.name: rig.matrix_world @ b.matrix_local for b in rig.data.bones}
    total = 0.0
    for s in ("L", "R"):
        hip, knee, ankle = (ref[bones[f"{b}.{s}"]].translation for b in ("thigh", "shin", "foot"))
        total += (knee - hip).length + (ankle - knee).length
    return total / 2.0


def _contacts(points_side, floor_z):
    """Planted runs of one foot: from its lowest sole point touching the floor (within 5 mm)
    until it is more than 3 cm above it (a swinging foot only skims the floor)."""
    height = points_side[..., 2].min(axis=1) - floor_z
    runs, start = [], None
    for t, h in enumerate(height):
        if start is None and h <= 0.005:
            start = t
        elif start is not None and h > 0.03:
            runs.append((start, t))
            start = None
    if start is not None:
        runs.append((start, len(height)))
    return runs


def _snapshot_user_data(rig):
    ad = rig.animation_data
    return {
        "actions": {a.name: [tuple(k.co) for fc in _all_fcurves(a) for k in fc.keyframe_points] for a in bpy.data.actions
                    if a.name.startswith("User")},
        "nla": [(t.name, [(s.name, s.action.name, s.frame_start) for s in t.strips]) for t in ad.nla_tracks] if ad else [],
        "objects": {o.name: (tuple(o.location), o.parent.name if o.parent else None) for o in bpy.data.objects
                    if o.name.startswith("User")},
        "constraints": {pb.name: [c.type for c in pb.constraints] for pb in rig.pose.bones},
    }


def _all_fcurves(action):
    from blend_assets import _action_api

    return _action_api.fcurves(action)


def _users_things(rig, hand: str):
    """An animator's own things on and around the rig: an action (stashed in a muted NLA
    track, as Blender stashes one), a constraint, another object."""
    from blend_assets import _action_api

    action, slot, bag = _action_api.new_action("User.wave", slot_name=rig.name)
    first = rig.data.bones[0].name
    fc = _action_api.new_fcurve(bag, f'pose.bones["{first}"].location', index=2, group=first)
    fc.keyframe_points.add(2)
    fc.keyframe_points.foreach_set("co", [0.0, 0.0, 10.0, 0.1])
    ad = rig.animation_data_create()
    track = ad.nla_tracks.new()
    track.name = "User.track"
    track.strips.new("User.strip", 1, action)
    track.mute = True
    rig.pose.bones[hand].constraints.new("LIMIT_ROTATION")
    cube = bpy.data.objects.new("User.prop", None)
    bpy.context.scene.collection.objects.link(cube)
    cube.location = (0.3, 0.2, 0.1)


@pytest.mark.parametrize("kind", ["mixamo", "game_engine", "default", "rigify_A", "rigify_T", "mixamo_fbx", "ours",
                                  "bandai_bvh", "cmu_bvh",
                                  pytest.param("rigify_generated", marks=pytest.mark.slow)])
def test_walk_on_someone_elses_rig(scene, makehuman_dir, kind):
    source, walk = _source()
    target, preset = _target(kind)
    found = bm.detect(target.data.bones.keys())
    assert found.bone_map.name == preset, found.summary()
    _users_things(target, found.bone_map.bones["hand.L"])
    before = _snapshot_user_data(target)
    assert retarget.rest_is_standing(target, found.bone_map) == (kind != "bandai_bvh")
    # A mocap import walks from a frame of its take (CMU's rest stands, but with its legs
    # spread and its toes pointing up).
    reference = "pose" if kind.endswith("_bvh") else "rest"
    ref = _reference(target)
    floor_z = retarget.rig_height_m(target)[1]
    foot_frames = feet = None
    if reference == "pose":   # its soles are measured where each foot of its take is flat
        foot_frames = retarget.flat_foot_frames(target, found.bone_map)
        here = scene.frame_current
        feet, floor_z = _flat_feet(target, found.bone_map.bones, foot_frames)
        scene.frame_set(here)

    result = retarget.transfer_walk(source, walk, target, found.bone_map, name="Alice.gait", reference=reference,
                                    foot_frames=foot_frames)
    assert target.animation_data.action == result.action
    assert target.animation_data.action_slot is not None
    assert result.action.name == "Alice.gait"

    frames = np.arange(int(walk.frame_start), int(walk.frame_end) + 1)
    bones = found.bone_map.bones
    duration_s = (frames[-1] - frames[0]) / FPS
    # Speed over leg length: the person's (our rig) and the target's, as Blender plays them.
    motion.assign_action(source, walk)
    src_path = _pelvis_path(source, "hips", frames)
    src_ratio = np.linalg.norm((src_path[-1] - src_path[0])[:2]) / duration_s / _leg_length(source, {
        n: n for n in skeleton.BONE_NAMES})
    path = _pelvis_path(target, bones["hips"], frames)
    ratio = np.linalg.norm((path[-1] - path[0])[:2]) / duration_s / _leg_length(target, bones, ref)
    assert ratio == pytest.approx(src_ratio, rel=0.03), (ratio, src_ratio)
    # It walks the way it faces (-Y for these rigs, turned with the object).
    facing = np.array(ref[bones["thigh.L"]].translation - ref[bones["thigh.R"]].translation)
    facing[2] = 0.0
    forward = np.cross(facing, [0.0, 0.0, 1.0])
    forward /= np.linalg.norm(forward)
    assert np.dot(path[-1] - path[0], forward) > 0.9 * np.linalg.norm(path[-1] - path[0])

    points = _sole_points(target, bones, frames, floor_z, ref, feet)
    runs = {s: _contacts(points[:, 3 * i:3 * i + 3], floor_z) for i, s in enumerate("LR")}
    # Both feet alternate: each foot is planted once a cycle, the plants interleave.
    starts = sorted([(a, s) for s in "LR" for a, _e in runs[s]])
    assert all(len(runs[s]) >= CYCLES for s in "LR"), runs
    assert all(x[1] != y[1] for x, y in zip(starts, starts[1:])), starts
    # ... once per gait period: the person's.
    for side in "LR":
        plants = [a for a, _e in runs[side] if a > 0]
        assert np.median(np.diff(plants)) == pytest.approx(PERIOD_S * FPS, abs=1.0), (side, plants)
    # Foot skate over each contact <= 2 cm (each sole point's slide while it is down).
    skate = gk.foot_skate_m(points - np.array([0.0, 0.0, floor_z]), contact_height_m=0.03,
                            touch_height_m=0.005, per_point=True)
    assert skate.max() <= 0.02, skate
    # The target bones are where the walk puts them, as Blender evaluates the rig (for a
    # control rig: through its controls, constraints and IK; Rigify's chest follows its
    # spine's interpolation, within 2 cm).
    for ours in ("hips", "head", "hand.L", "forearm.R", "foot.L", "toe.R"):
        got = _pelvis_path(target, bones[ours], frames)
        assert np.abs(got - result.heads_m[ours]).max() < 0.005, ours
    if kind == "rigify_generated":
        scene.frame_set(5)
        assert target.pose.bones["thigh_parent.L"]["IK_FK"] == 0.0        # legs in IK
        assert target.pose.bones["upper_arm_parent.R"]["IK_FK"] == 1.0    # arms in FK
    # Nothing of the animator's changed.
    assert _snapshot_user_data(target) == before
    assert source.animation_data.action == walk


def test_second_apply_makes_a_second_action(scene, makehuman_dir):
    source, walk = _source()
    target, _preset = _target("game_engine")
    found = bm.detect(target.data.bones.keys())
    first = retarget.transfer_walk(source, walk, target, found.bone_map, name="Alice.gait")
    keys = [tuple(k.co) for fc in _all_fcurves(first.action) for k in fc.keyframe_points]
    second = retarget.transfer_walk(source, walk, target, found.bone_map, name="Alice.gait")
    assert first.action != second.action and second.action.name == "Alice.gait.001"
    assert [tuple(k.co) for fc in _all_fcurves(first.action) for k in fc.keyframe_points] == keys
    assert first.action.use_fake_user  # the first walk is not lost when the file is saved
    assert target.animation_data.action == second.action


def test_presets_detect_the_rigs(makehuman_dir):
    import gzip

    for rig, preset in (("mixamo", "mixamo"), ("game_engine", "makehuman_game_engine"),
                        ("default", "makehuman_default")):
        doc = json.load(gzip.open(makehuman_dir / f"rig.{rig}.json.gz", "rt"))
        found = bm.detect((doc.get("bones") or doc).keys())
        assert found.bone_map.name == preset
        assert not found.unmapped_ours, found.summary()
    mixamo = json.load(gzip.open(makehuman_dir / "rig.mixamo.json.gz", "rt"))["bones"]
    for prefix in ("mixamorig1:", ""):
        names = [prefix + n.split(":", 1)[1] for n in mixamo]
        found = bm.detect(names)
        assert (found.bone_map.name, found.bone_map.prefix) == ("mixamo", prefix)
        assert found.bone_map.bones["thigh.L"] == prefix + "LeftUpLeg"
        assert f"prefix '{prefix}'" in found.summary() or not prefix


@pytest.mark.parametrize("folder, preset", [("bandai_walk", "bandai_bvh"), ("xia_walk", "cmu_bvh")])
def test_bvh_skeletons_imported_by_blender_are_detected(scene, folder, preset):
    from pathlib import Path

    data = Path(__file__).resolve().parents[2] / "shared" / "data" / folder
    if not data.is_dir():
        pytest.skip(f"real data not available: {data} is missing (see ../shared/data/README.md)")
    path = sorted(data.glob("*.bvh"))[0]
    bpy.ops.import_anim.bvh(filepath=str(path))
    rig = bpy.context.object
    found = bm.detect(rig.data.bones.keys())
    assert found.bone_map.name == preset, found.scores
    assert all(b in found.bone_map.bones for b in bm.REQUIRED_BONES)


def test_bad_maps_name_the_bones(scene, makehuman_dir):
    source, walk = _source()
    target, _preset = _target("game_engine")
    good = bm.detect(target.data.bones.keys()).bone_map
    no_legs = bm.BoneMap("mine", {k: v for k, v in good.bones.items() if not k.startswith(("shin", "foot"))})
    with pytest.raises(bm.BoneMapError) as err:
        retarget.transfer_walk(source, walk, target, no_legs)
    text = str(err.value)
    assert "\n" not in text and "shin.L" in text and "foot.R" in text and "mine" in text
    doubled = bm.BoneMap("mine", {**good.bones, "shin.R": good.bones["shin.L"]})
    with pytest.raises(bm.BoneMapError, match=r"shin\.L and shin\.R both -> calf_l"):
        retarget.transfer_walk(source, walk, target, doubled)
    absent = bm.BoneMap("mine", {**good.bones, "hand.L": "Hand_Left"})
    with pytest.raises(bm.BoneMapError, match="hand.L -> Hand_Left"):
        retarget.transfer_walk(source, walk, target, absent)
    target.scale = (1.0, 1.0, 2.0)
    with pytest.raises(Exception, match=r"non-uniform scale \(1, 1, 2\).*Apply > Scale"):
        retarget.transfer_walk(source, walk, target, good)
    assert [a.name for a in bpy.data.actions if a.name.startswith("gait.walk")] == []  # nothing keyed
    with pytest.raises(bm.BoneMapError, match="thigh.L"):
        bm.detect(["Bone", "Bone.001"])


def test_user_maps_round_trip(tmp_path, makehuman_dir):
    import gzip

    names = list(json.load(gzip.open(makehuman_dir / "rig.game_engine.json.gz", "rt")).keys())
    renamed = [f"my_{n}" for n in names]
    found = bm.detect(names)
    mine = bm.BoneMap("my_rig", {k: f"my_{v}" for k, v in found.bone_map.bones.items()}, label="My rig")
    path = bm.save_map(mine, tmp_path / "my_rig.json")
    with pytest.raises(Exception, match="exists already"):
        bm.save_map(mine, path)
    assert bm.load_map(path).bones == mine.bones
    again = bm.detect(renamed, extra_folders=[tmp_path])
    assert again.bone_map.name == "my_rig" and again.bone_map.bones == mine.bones
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(bm.BoneMapError.__mro__[1], match="broken.json"):
        bm.load_map(tmp_path / "broken.json")
