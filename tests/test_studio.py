"""The virtual capture studio renders what the pinhole model of gait_core expects.

Real bpy, real H.264 files read back with OpenCV, tiny renders (160x120 / 320x240, a few
frames).  The walker is the standard character when ``blend_assets.character`` exists, else
a stand-in: capsules skinned to the skeleton of ``blend_assets/skeleton.py``, walking toward
-Y at a constant speed with sinusoidal leg and arm swing.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
cv2 = pytest.importorskip("cv2")

import bmesh  # noqa: E402  (only with bpy)
from mathutils import Matrix, Vector  # noqa: E402

from blend_assets import skeleton  # noqa: E402
from blend_assets.factory import studio  # noqa: E402
from blend_assets.factory.studio_config import CHROMA_GREEN_LINEAR, StudioConfig  # noqa: E402
from gait_core.camera import CameraSetup  # noqa: E402
from gait_core.errors import CameraParameterError, GaitInputError  # noqa: E402

TINY = StudioConfig(width_px=160, height_px=120, side_focal_px=140.0, front_focal_px=140.0)
STANDIN_SPEED_MPS = 1.2
CYCLE_FRAMES = 32

# Radii of the stand-in's capsules, metres.
_RADIUS_M = {"hips": 0.15, "spine": 0.14, "chest": 0.16, "neck": 0.05, "shoulder": 0.05,
             "upper_arm": 0.045, "forearm": 0.04, "hand": 0.035, "thigh": 0.075, "shin": 0.055,
             "foot": 0.045, "toe": 0.035}
_COLOURS = {"skin": (0.8, 0.5, 0.38, 1.0), "shirt": (0.55, 0.08, 0.1, 1.0),
            "trousers": (0.08, 0.1, 0.45, 1.0)}


def _material_for(bone):
    if bone in ("head", "neck") or bone.startswith("hand"):
        return "skin"
    if bone.startswith(("thigh", "shin", "foot", "toe", "hips")):
        return "trousers"
    return "shirt"


def make_standin_walker(*, speed_mps=STANDIN_SPEED_MPS, fps=30.0, frames=300, name="StandIn"):
    """A skinned capsule figure on the standard skeleton, walking toward -Y.

    Returns the armature object (linked to the context scene).
    """
    scene = bpy.context.scene
    arm_data = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm_data)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    for bone_name in skeleton.BONE_NAMES:
        parent, head, tail = skeleton.BONES[bone_name]
        bone = arm_data.edit_bones.new(bone_name)
        bone.head, bone.tail = head, tail
        bone.align_roll(Vector((0.0, 0.0, 1.0)) if abs(tail[2] - head[2]) < 1e-6
                        else Vector((0.0, -1.0, 0.0)))
        if parent:
            bone.parent = arm_data.edit_bones[parent]
            bone.use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")

    mesh = bpy.data.meshes.new(name + ".body")
    body = bpy.data.objects.new(name + ".body", mesh)
    scene.collection.objects.link(body)
    body.parent = rig
    materials = {}
    for key, colour in _COLOURS.items():
        material = bpy.data.materials.new(f"{name}.{key}")
        material.diffuse_color = colour
        mesh.materials.append(material)
        materials[key] = len(materials)
    bm = bmesh.new()
    groups = {}
    for bone_name in skeleton.BONE_NAMES:
        if bone_name == "root":
            continue
        _parent, head, tail = skeleton.BONES[bone_name]
        head, tail = Vector(head), Vector(tail)
        if bone_name == "head":
            centre = Vector((head.x, head.y, 1.60))
            result = bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=0.10,
                                               matrix=Matrix.Translation(centre))
        else:
            kind = bone_name.split(".")[0]
            axis = tail - head
            rotation = axis.to_track_quat("Z", "Y").to_matrix().to_4x4()
            matrix = Matrix.Translation((head + tail) / 2) @ rotation
            result = bmesh.ops.create_cone(bm, cap_ends=True, segments=10, radius1=_RADIUS_M[kind],
                                           radius2=_RADIUS_M[kind], depth=axis.length,
                                           matrix=matrix)
        verts = result["verts"]
        groups[bone_name] = verts
        for face in {f for v in verts for f in v.link_faces}:
            face.material_index = materials[_material_for(bone_name)]
    bm.verts.index_update()
    index_groups = {bone: [v.index for v in verts] for bone, verts in groups.items()}
    # Lift so the lowest vertex touches the floor (feet on z = 0).
    low = min(v.co.z for v in bm.verts)
    for v in bm.verts:
        v.co.z -= low
    bm.to_mesh(mesh)
    bm.free()
    for bone, indices in index_groups.items():
        group = body.vertex_groups.new(name=bone)
        group.add(indices, 1.0, "REPLACE")
    modifier = body.modifiers.new("Armature", "ARMATURE")
    modifier.object = rig

    key_simple_walk(rig, speed_mps=speed_mps, fps=fps, frames=frames)
    return rig


def key_simple_walk(rig, *, speed_mps=STANDIN_SPEED_MPS, fps=30.0, frames=300):
    """Key a stand-in walk on a rig with the standard bones: the root advances toward -Y at
    a constant speed; thighs and upper arms swing sinusoidally with a 32-frame cycle."""
    root = rig.pose.bones["root"]
    for frame in range(frames + 1):
        phase = 2 * math.pi * frame / CYCLE_FRAMES
        advance_m = speed_mps * frame / fps
        root.matrix = Matrix.Translation((0.0, -advance_m, 0.0)) @ root.bone.matrix_local
        root.keyframe_insert("location", frame=frame)
        for side, sign in (("L", 1.0), ("R", -1.0)):
            for bone_name, amplitude in ((f"thigh.{side}", 0.45), (f"upper_arm.{side}", -0.35)):
                pose_bone = rig.pose.bones[bone_name]
                pose_bone.rotation_mode = "XYZ"
                pose_bone.rotation_euler = (sign * amplitude * math.sin(phase), 0.0, 0.0)
                pose_bone.keyframe_insert("rotation_euler", frame=frame)


def make_moving_board(*, height_m=1.5, width_m=0.4, speed_mps=1.0, fps=30.0, frames=300,
                      name="Board"):
    """Two crossed flat red boards (in the YZ and XZ planes) on the walking line, sliding
    toward -Y: each camera sees one of them face on, at exactly the root's distance."""
    mesh = bpy.data.meshes.new(name)
    half = width_m / 2
    mesh.from_pydata([(0, -half, 0), (0, half, 0), (0, half, height_m), (0, -half, height_m),
                      (-half, 0, 0), (half, 0, 0), (half, 0, height_m), (-half, 0, height_m)],
                     [], [(0, 1, 2, 3), (4, 5, 6, 7)])
    material = bpy.data.materials.new(name)
    material.diffuse_color = (0.6, 0.05, 0.05, 1.0)
    mesh.materials.append(material)
    board = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(board)
    for frame in range(frames + 1):
        board.location = (0.0, -speed_mps * frame / fps, 0.0)
        board.keyframe_insert("location", frame=frame)
    return board


# --------------------------------------------------------------------------------------
# Helpers that look at decoded video frames the way a user would
# --------------------------------------------------------------------------------------

def read_video(path):
    """All frames of a video, ``(T, H, W, 3) uint8`` BGR, and OpenCV's count and fps."""
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened(), f"OpenCV cannot open {path}"
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    fps = capture.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return np.array(frames), count, fps


def chroma_mask(frames_bgr):
    """True where a pixel is backdrop green: green well above red and blue."""
    frames = frames_bgr.astype(np.int32)
    b, g, r = frames[..., 0], frames[..., 1], frames[..., 2]
    return (g > 100) & (g > 1.4 * r) & (g > 1.4 * b)


def _srgb_to_linear(values):
    v = np.asarray(values, dtype=np.float64) / 255.0
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def coverage_extent_px(profile_bgr, background_bgr, object_bgr):
    """Length in pixels covered by an object along a 1-D pixel profile (anti-aliasing aware).

    Each pixel's coverage is its linear-light green value between the backdrop's (0) and the
    object's (1); the sum is the covered length with sub-pixel precision.
    """
    g = _srgb_to_linear(np.asarray(profile_bgr)[:, 1])
    g_bg = _srgb_to_linear(background_bgr[1])
    g_obj = _srgb_to_linear(object_bgr[1])
    return float(np.clip((g_bg - g) / (g_bg - g_obj), 0.0, 1.0).sum())


# --------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------

def test_config_defaults_are_the_papers_set_up():
    config = StudioConfig()
    cameras = config.camera_setup()
    assert cameras.side.distance_m == 3.5 and cameras.side.focal_px == 560.0
    assert (cameras.side.width_px, cameras.side.height_px, cameras.side.fps) == (640, 480, 30.0)
    # 4 m section centred on the side camera's axis, front camera 3 m past its end.
    assert (config.section_entry_y_m, config.section_exit_y_m) == (2.0, -2.0)
    assert config.walk_start_y_m == 5.0
    assert config.front_camera_location_m == (0.0, -5.0, 1.0)
    assert cameras.front.distance_m == 5.0
    assert config.side_camera_location_m == (3.5, 0.0, 1.0)
    assert config.lens_mm(560.0) == pytest.approx(560.0 * 36.0 / 640)
    with pytest.raises(CameraParameterError, match="side_distance_m"):
        StudioConfig(side_distance_m=-3.5)
    with pytest.raises(CameraParameterError, match="width_px"):
        StudioConfig(width_px=641)


def test_projection_agrees_with_the_pinhole_model_of_gait_core():
    config = StudioConfig()
    scene = bpy.data.scenes.new("projection")
    try:
        cameras = studio.build_studio(scene, config)
        side, front = cameras["side_camera"], cameras["front_camera"]
        # Side: a point on the walking line at height z, y metres along the line.
        for y_m, z_m in ((0.0, 1.0), (0.0, 1.7), (1.0, 0.0), (-1.5, 1.2)):
            x_px, y_px, depth_m = studio.project_point_px(scene, side, (0.0, y_m, z_m))
            assert depth_m == pytest.approx(3.5, abs=1e-5)
            # +Y (behind the walker, who walks toward -Y) is image right: it moves left.
            assert x_px == pytest.approx(320 + y_m * 560 / 3.5, abs=1e-3)
            assert y_px == pytest.approx(240 - (z_m - 1.0) * 560 / 3.5, abs=1e-3)
        # Front: the walker at the middle of the section is 5 m away.
        x_px, y_px, depth_m = studio.project_point_px(scene, front, (0.3, 0.0, 1.7))
        assert depth_m == pytest.approx(5.0, abs=1e-5)
        assert y_px == pytest.approx(240 - 0.7 * 560 / 5.0, abs=1e-3)
        # Facing the approaching walker, its left (+X) is on the image's right.
        assert x_px == pytest.approx(320 + 0.3 * 560 / 5.0, abs=1e-3)
    finally:
        studio.remove_studio(scene)
        bpy.data.scenes.remove(scene)


def test_board_of_known_height_renders_at_pinhole_size(out_dir):
    """height_px = height_m * focal_px / distance_m within 1 px, at 640x480, in both views."""
    board = make_moving_board(height_m=1.5, speed_mps=1.0)
    try:
        # One frame, centred on the moment the board crosses the side camera's axis.
        result = studio.render_walk(out_dir, character=board, config=StudioConfig(), frames=1)
    finally:
        bpy.data.objects.remove(board)
    truth = result["truth"]
    assert truth["per_frame"][0]["root_m"][1] == pytest.approx(0.0, abs=1e-6)
    assert truth["height_m"] == pytest.approx(1.5)
    for view, distance_m in (("side", 3.5), ("front", 5.0)):
        frames, _count, _fps = read_video(result["paths"][view])
        frame = frames[0]
        background = frame[2, 2]
        keyed = ~chroma_mask(frame[None])[0]
        rows, cols = np.nonzero(keyed)
        centre_col = int(np.median(cols))
        centre_row = int(np.median(rows))
        height_px = coverage_extent_px(frame[:, centre_col], background,
                                       frame[centre_row, centre_col])
        assert height_px == pytest.approx(1.5 * 560 / distance_m, abs=1.0), view
        # Its bottom edge is where the floor line z = 0 projects.
        assert rows.max() + 1 == pytest.approx(240 + 1.0 * 560 / distance_m, abs=1.5), view


@pytest.fixture(scope="module")
def walker():
    """The standard character when ``blend_assets.character`` exists, else the capsule
    stand-in; either way with the stand-in walk (known speed and cycle)."""
    try:
        from blend_assets import character
    except ImportError:
        rig = make_standin_walker()
    else:
        rig, _body = character.build_character(name="StudioTestCharacter")
        key_simple_walk(rig)
    yield rig
    for obj in [*rig.children_recursive, rig]:
        bpy.data.objects.remove(obj)


def _walker_centroid_x_px(frames_bgr):
    """(T,) float: mean column of the non-green pixels of each frame (NaN if none)."""
    keyed = ~chroma_mask(frames_bgr)
    cols = np.arange(frames_bgr.shape[2])
    counts = keyed.sum(axis=(1, 2))
    sums = (keyed.sum(axis=1) * cols).sum(axis=1)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def test_short_clip_is_synchronized_green_and_deterministic(walker, tmp_path, out_dir):
    calls = []
    scenes_before = set(bpy.data.scenes)
    result = studio.render_walk(out_dir, character=walker, config=TINY, frames=6,
                                progress=lambda done, total: calls.append((done, total)))
    paths, truth = result["paths"], result["truth"]
    # The caller's rig is left where it was, and the studio's scene is gone again.
    assert tuple(walker.delta_location) == (0.0, 0.0, 0.0)
    assert set(bpy.data.scenes) == scenes_before
    assert calls == [(i, 12) for i in range(1, 13)]  # both passes, frame by frame
    cameras = CameraSetup.load(paths["camera"])
    on_disk = json.loads(paths["truth"].read_text(encoding="utf-8"))
    assert on_disk["n_frames"] == truth["n_frames"] == 6
    assert cameras.side.distance_m == 3.5 and cameras.front.distance_m == 5.0
    assert (cameras.side.width_px, cameras.side.height_px) == (160, 120)

    videos = {}
    for view in ("side", "front"):
        frames, count, fps = read_video(paths[view])
        assert count == len(frames) == truth["n_frames"], view
        assert fps == pytest.approx(getattr(cameras, view).fps), view
        assert frames.shape[1:] == (120, 160, 3), view
        keyed = ~chroma_mask(frames)
        # The backdrop: all four corners of every frame are chroma green.
        assert not keyed[:, [0, 0, -1, -1], [0, -1, 0, -1]].any(), view
        # Most of the picture is backdrop, and the walker is there in every frame.
        assert keyed.mean() < 0.2, view
        assert (keyed.sum(axis=(1, 2)) > 40).all(), view
        videos[view] = frames
    assert truth["green_materials"] == []

    again = studio.render_walk(tmp_path / "again", character=walker, config=TINY, frames=6)
    for view in ("side", "front"):
        assert np.array_equal(read_video(again["paths"][view])[0], videos[view]), view
        # Byte for byte, too: no date or render time in the metadata.
        assert again["paths"][view].read_bytes() == paths[view].read_bytes(), view
    assert again["truth"] == truth

    # The side view alone: the same side video and truth, no front pass, no front file.
    calls.clear()
    side_only = studio.render_walk(tmp_path / "side_only", character=walker, config=TINY, frames=6,
                                   views=("side",), progress=lambda done, total: calls.append((done, total)))
    assert calls == [(i, 6) for i in range(1, 7)]
    assert "front" not in side_only["paths"] and not (tmp_path / "side_only" / "front.mp4").exists()
    assert side_only["paths"]["side"].read_bytes() == paths["side"].read_bytes()
    assert side_only["truth"] == truth and "front_s" not in side_only["timing"]


def _whole_stills(scene, camera, frames, folder):
    """The frames rendered whole by Blender, as PNG files and as images."""
    settings = scene.render.image_settings
    settings.media_type, settings.file_format, settings.color_mode = "IMAGE", "PNG", "RGB"
    scene.render.use_file_extension = False
    scene.camera = camera
    files = []
    for k, frame in enumerate(frames):
        scene.frame_set(frame)
        files.append(folder / f"whole_{k:03d}.png")
        studio._render_still(scene, files[-1])
    return files, [cv2.imread(str(f)) for f in files]


def test_windowed_frames_are_the_whole_frames_and_encode_to_the_same_video(walker, tmp_path):
    """Each frame rendered through a window around the walker and pasted on the empty studio is
    the whole render but for a few edge pixels (under half a percent of the frame, nearly all
    one level in 255); and PNG frames encoded by the sequencer make the video that rendering
    them would have, byte for byte."""
    config = StudioConfig(width_px=320, height_px=240, side_focal_px=280.0, front_focal_px=280.0)
    scene = bpy.data.scenes.new("windowed")
    saved_delta = walker.delta_location.copy()
    try:
        cameras = studio.build_studio(scene, config)
        studio._link_walker(scene, walker)
        studio._place_walker(scene, walker, config)
        _, times = studio._scan_walk(scene, walker, config)
        middle = studio._choose_frames(4, times, config)
        leaving = studio._choose_frames(None, times, config)[1] - 3   # the walker leaves the side view
        meshes = studio._windowed_meshes(cameras["side_camera"], walker)
        assert meshes, "the walker is meshes on a rig: its frames can be windowed"
        for view, (first, last) in (("side", middle), ("front", middle), ("side", (leaving, leaving + 3))):
            frames = list(range(first, last + 1))
            camera = cameras[f"{view}_camera"]
            windowed = [image.copy() for _, image in studio.windowed_frames(
                scene, camera, first, last, meshes=meshes, walker_objects=studio._walker_objects(walker),
                scratch=tmp_path)]
            assert (scene.render.resolution_x, scene.render.resolution_y) == (320, 240)
            assert camera.data.sensor_width == pytest.approx(config.sensor_width_mm)
            files, whole = _whole_stills(scene, camera, frames, tmp_path)
            assert len(windowed) == len(whole) == 4
            for k, (mine, theirs) in enumerate(zip(windowed, whole)):
                difference = np.abs(mine.astype(int) - theirs.astype(int)).max(axis=2)
                # A few edge pixels where a vertex, projected through the window, lands a
                # rounding error away and one of the 8 anti-aliasing samples falls the other way.
                assert (difference > 0).mean() < 0.005, (view, k)
                assert (difference > 1).sum() <= 8, (view, k)
                if first == middle[0]:
                    assert (~chroma_mask(theirs[None])).sum() > 20, (view, k)   # the walker is there

            # The same frames, into a video by the render and by the sequencer.
            rendered, encoded = tmp_path / f"{view}_{first}_rendered.mp4", tmp_path / f"{view}_{first}_encoded.mp4"
            scene.camera = camera
            studio._render_whole(scene, rendered, first, last, config, None)
            studio._encode_frames(scene, files, encoded, config)
            assert encoded.read_bytes() == rendered.read_bytes(), view
    finally:
        walker.delta_location = saved_delta
        studio._cleanup(scene, [])


def test_walkers_with_more_than_meshes_render_whole_frames(walker):
    """Windows are bounded by mesh vertices: a walker carrying a text object (or an unknown
    modifier) is rendered whole."""
    scene = bpy.data.scenes.new("whole")
    try:
        camera = studio.build_studio(scene, TINY)["side_camera"]
        assert studio._windowed_meshes(camera, walker)
        label = bpy.data.objects.new("label", bpy.data.curves.new("label", "FONT"))
        label.parent = walker
        try:
            assert studio._windowed_meshes(camera, walker) is None
        finally:
            bpy.data.objects.remove(label)
        body = studio._walker_meshes(walker)[0]
        hair = body.modifiers.new("hair", "PARTICLE_SYSTEM")
        try:
            assert studio._windowed_meshes(camera, walker) is None
        finally:
            body.modifiers.remove(hair)
        assert studio._windowed_meshes(camera, walker)
    finally:
        studio._cleanup(scene, [])


@pytest.mark.parametrize("views", [(), ("side", "side"), ("top",)])
def test_render_refuses_views_it_has_no_camera_for(walker, out_dir, views):
    with pytest.raises(GaitInputError, match="views must name 'side' and/or 'front'"):
        studio.render_walk(out_dir, character=walker, config=TINY, frames=2, views=views)
    assert not any(out_dir.glob("*.mp4"))


@pytest.mark.parametrize("camera_on_walker_left", [True, False])
def test_walker_moves_in_the_side_image_as_truth_says(walker, out_dir, camera_on_walker_left):
    config = StudioConfig(width_px=160, height_px=120, side_focal_px=140.0, front_focal_px=140.0,
                          side_on_walker_left=camera_on_walker_left)
    result = studio.render_walk(out_dir, character=walker, config=config, frames=10)
    truth = result["truth"]
    assert truth["direction"] == ("left" if camera_on_walker_left else "right")
    side, _, _ = read_video(result["paths"]["side"])
    centre_x = _walker_centroid_x_px(side)
    step = np.diff(centre_x)
    sign = -1 if truth["direction"] == "left" else 1
    assert (sign * step > 0).sum() >= 7, centre_x
    # The root's projected track agrees with the picture, about 1.2 m/s * 140 px / 3.5 m / 30.
    root_x = np.array([f["root_side_px"][0] for f in truth["per_frame"]])
    assert np.all(sign * np.diff(root_x) > 0)
    assert np.mean(sign * np.diff(root_x)) == pytest.approx(
        truth["speed_m_per_s"] * 140.0 / 3.5 / 30.0, rel=1e-3)
    # And the front camera sees the walker grow as it approaches.
    front, _, _ = read_video(result["paths"]["front"])
    area = (~chroma_mask(front)).sum(axis=(1, 2))
    assert area[-1] > area[0]


def test_truth_speed_and_height_come_from_the_scene(walker, out_dir):
    result = studio.render_walk(out_dir, character=walker, config=TINY, frames=2)
    truth = result["truth"]
    assert truth["speed_m_per_s"] == pytest.approx(STANDIN_SPEED_MPS, rel=1e-6)
    assert 1.68 < truth["height_m"] < 1.73
    # 4 m at 1.2 m/s is 100 frames at 30 fps, between entering and leaving the section.
    assert truth["section_exit_frame"] - truth["section_entry_frame"] == pytest.approx(100.0)


def test_background_clips_are_empty_green(tmp_path):
    config = StudioConfig(width_px=160, height_px=120, side_focal_px=140.0,
                          front_focal_px=140.0, background_frames=3)
    paths = studio.render_background(tmp_path, config)
    assert set(paths) == {"side", "front"}
    for view, path in paths.items():
        assert path.name == f"{view}_background.mp4"
        frames, count, fps = read_video(path)
        assert count == len(frames) == 3 and fps == pytest.approx(30.0)
        assert chroma_mask(frames).all(), view


def test_other_frame_rates_play_the_walk_in_real_time(walker, out_dir):
    """At 60 fps the walker is as fast as at 30 fps, and its gait cycle twice as many frames."""
    config = StudioConfig(width_px=160, height_px=120, side_focal_px=140.0, front_focal_px=140.0,
                          fps=60.0)
    result = studio.render_walk(out_dir, character=walker, config=config, frames=2)
    truth = result["truth"]
    assert truth["speed_m_per_s"] == pytest.approx(STANDIN_SPEED_MPS, rel=1e-3)
    assert truth["period_frames"] == pytest.approx(2 * CYCLE_FRAMES, abs=1)
    assert read_video(result["paths"]["side"])[2] == pytest.approx(60.0)
    assert CameraSetup.load(result["paths"]["camera"]).side.fps == 60.0


def test_empty_studio_is_evenly_lit_chroma_green(tmp_path):
    """Every backdrop and floor pixel is the one chroma colour: no shading, no shadows."""
    scene = bpy.data.scenes.new("even light")
    try:
        cameras = studio.build_studio(scene, TINY)
        scene.render.image_settings.media_type = "IMAGE"
        scene.render.image_settings.file_format = "PNG"
        expected_rgb = np.round(255 * np.where(
            np.array(CHROMA_GREEN_LINEAR) <= 0.0031308, 12.92 * np.array(CHROMA_GREEN_LINEAR),
            1.055 * np.array(CHROMA_GREEN_LINEAR) ** (1 / 2.4) - 0.055))
        for view in ("side", "front"):
            scene.camera = cameras[f"{view}_camera"]
            scene.render.filepath = str(tmp_path / f"{view}.png")
            bpy.ops.render.render(write_still=True, scene=scene.name)
            image = cv2.imread(str(tmp_path / f"{view}.png"))
            assert image.shape == (120, 160, 3)
            assert np.abs(image[..., ::-1].astype(int) - expected_rgb).max() <= 1, view
    finally:
        studio.remove_studio(scene)
        bpy.data.scenes.remove(scene)


def test_command_renders_the_standard_character(tmp_path):
    """``python -m blend_assets.factory.studio render`` builds the character, renders and says where."""
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("blend_assets.character")
    pytest.importorskip("blend_assets.motion")
    out = tmp_path / "cli out"
    completed = subprocess.run(
        [sys.executable, "-m", "blend_assets.factory.studio", "render", "--out", str(out),
         "--body", "tall_large=1", "--motion", "average=1", "--width", "160", "--height", "120",
         "--focal-px", "140", "--frames", "3"],
        cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True, timeout=180)
    assert completed.returncode == 0, completed.stderr[-2000:]
    for name in ("side.mp4", "front.mp4", "camera.json", "truth.json"):
        assert (out / name).is_file()
        assert str(out / name) in completed.stdout
    truth = json.loads((out / "truth.json").read_text(encoding="utf-8"))
    assert truth["height_m"] == pytest.approx(1.90, abs=0.01)  # the tall_large model
    assert truth["green_materials"] == []
    assert 0.8 < truth["speed_m_per_s"] < 1.8
    frames, count, fps = read_video(out / "side.mp4")
    assert count == len(frames) == 3 and fps == pytest.approx(30.0)
    assert CameraSetup.load(out / "camera.json").side.focal_px == 140.0


def test_command_rejects_a_bad_rate(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    completed = subprocess.run(
        [sys.executable, "-m", "blend_assets.factory.studio", "render", "--out", str(tmp_path),
         "--body", "tall_large=lots"],
        cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True, timeout=60)
    assert completed.returncode == 2
    assert "--body" in completed.stderr and "NAME=RATE" in completed.stderr


def test_heel_strikes_of_the_standard_walk_follow_its_cycle(out_dir):
    """Frame 0 of the standard actions is a right heel strike; the cycle is 32 frames."""
    pytest.importorskip("blend_assets.character")
    pytest.importorskip("blend_assets.motion")
    result = studio.render_walk(out_dir, character={"motion": {"average": 1.0}}, config=TINY,
                                frames=40)
    truth = result["truth"]
    first = truth["first_scene_frame"]
    right = [first + f for f in truth["right_heel_strike_frames"]]
    left = [first + f for f in truth["left_heel_strike_frames"]]
    assert right and left
    assert all(frame % CYCLE_FRAMES == 0 for frame in right), right
    assert all(frame % CYCLE_FRAMES == CYCLE_FRAMES // 2 for frame in left), left
    assert truth["period_frames"] == CYCLE_FRAMES
    assert truth["green_materials"] == []


def test_studio_can_be_rebuilt_and_removed_without_leftovers():
    scene = bpy.data.scenes.new("rebuild")
    counts = lambda: (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.cameras),  # noqa: E731
                      len(bpy.data.materials), len(bpy.data.collections), len(bpy.data.worlds))
    before = counts()
    try:
        studio.build_studio(scene, TINY)
        built = counts()
        studio.build_studio(scene, StudioConfig())  # replaces, does not add a second studio
        assert counts() == built
        assert sum(1 for obj in scene.objects if obj.type == "CAMERA") == 2
        assert scene.camera.data.lens == pytest.approx(560.0 * 36.0 / 640)
        assert scene.camera.data.sensor_fit == "HORIZONTAL"
    finally:
        studio.remove_studio(scene)
        bpy.data.scenes.remove(scene)
    assert counts() == before


@pytest.mark.parametrize("start, stop, expected", [(638, 640, (636, 640)), (0, 1, (0, 4)), (10, 12, (10, 14)),
                                                   (100, 150, (100, 150))])
def test_a_sliver_of_walker_gets_a_window_blender_can_render(start, stop, expected):
    """A walker all but out of view leaves a window of a pixel or two; Blender renders 4 at
    the least, so the window grows to 4 inside the image."""
    assert studio._at_least(start, stop, 640) == expected
