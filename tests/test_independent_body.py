"""The independent test body (``blend_assets/factory/independent_body.py``), with real bpy.

Built from the shared CC0 MakeHuman data, driven by a real Bandai-Namco walk, rendered in the
studio (small images, side view only, to stay quick) and measured by gait_core as a visitor
would be: what is checked is what someone using it as a benchmark body would look at — it is
skinned, dressed, walks at the mocap's speed, and measures to its own truth.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blend_assets import bvh, retarget  # noqa: E402
from blend_assets.factory import independent_body as ib  # noqa: E402
from blend_assets.makehuman_rig import DATA_DIR  # noqa: E402

SMALL = {"width_px": 320, "height_px": 240, "side_focal_px": 0.5 * ib.CAMERA["side_focal_px"],
         "front_focal_px": 0.5 * ib.CAMERA["front_focal_px"]}   # the same view, half the pixels


@pytest.fixture(scope="module")
def makehuman_dir():
    if not DATA_DIR.is_dir():
        pytest.skip(f"real data not available: {DATA_DIR} is missing (see ../shared/data/README.md)")
    return DATA_DIR


@pytest.fixture(scope="module")
def normal_walk(bandai_dir):
    return bandai_dir / "dataset-2_walk_normal_001.bvh"


@pytest.fixture(scope="module")
def rendered(makehuman_dir, normal_walk, tmp_path_factory):
    """The body walking Bandai's normal walk, side view rendered small (the in-view frames)."""
    out = tmp_path_factory.mktemp("independent")
    done = ib.render_case(out, bvh=normal_walk, studio=SMALL, views=("side",))
    return out, done


def _evaluated(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    me = evaluated.to_mesh()
    try:
        co = np.zeros(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
    finally:
        evaluated.to_mesh_clear()
    return co.reshape(-1, 3)


def test_builds_from_the_shared_data(makehuman_dir):
    bpy.ops.wm.read_homefile(use_empty=True)
    built = ib.build_body()
    rig, body = built["rig"], built["body"]
    assert rig.type == "ARMATURE" and "root" in rig.data.bones and "pelvis" in rig.data.bones
    assert len(body.data.vertices) > 10000          # the MakeHuman skin, not our character's cage
    for name in ("shirt", "trousers"):
        garment = built[name]
        assert garment.parent is rig and len(garment.data.vertices) > 1000
        assert garment.data.materials[0].name == f"Independent.{name}"
    z = np.array([v.co.z for v in body.data.vertices])
    assert 1.60 < z.max() - z.min() < 1.72           # the base mesh's own height, feet on the floor
    heels = json.loads(rig[ib.HEEL_PROPERTY])
    assert {h[0] for h in heels.values()} == {"foot_l", "foot_r"}


def test_is_skinned_moving_the_rig_moves_the_mesh(makehuman_dir):
    from mathutils import Euler

    bpy.ops.wm.read_homefile(use_empty=True)
    built = ib.build_body()
    rig = built["rig"]
    before = {k: _evaluated(built[k]) for k in ("body", "shirt")}
    rig.pose.bones["upperarm_l"].rotation_mode = "XYZ"
    rig.pose.bones["upperarm_l"].rotation_euler = Euler((0.0, 0.0, 0.8))
    bpy.context.view_layer.update()
    after = {k: _evaluated(built[k]) for k in ("body", "shirt")}
    for key in ("body", "shirt"):          # the arm and its sleeve follow the bone...
        moved = np.linalg.norm(after[key] - before[key], axis=1)
        assert moved.max() > 0.15
        # ...and the rest of the body stays where it was.
        assert np.median(moved) < 0.01


def test_walks_at_the_mocaps_speed(makehuman_dir, normal_walk):
    built, walk, config = ib.prepare(bvh=normal_walk, studio=SMALL)
    rig = built["rig"]
    scene = bpy.context.scene
    lo, hi = (int(f) for f in walk["action"].frame_range)
    a, b = lo + (hi - lo) // 4, hi - (hi - lo) // 4
    roots = []
    for frame in (a, b):
        scene.frame_set(frame)
        roots.append(np.array(rig.matrix_world @ rig.pose.bones["root"].head))
    speed = -(roots[1][1] - roots[0][1]) / ((b - a) / config.fps)
    # The mocap's own steady speed (its pelvis over the middle half of the file), in this body's
    # leg lengths: BVH -> our skeleton -> this body.
    data = bvh.read_bvh(normal_walk)
    pelvis = retarget.joint_world(data)[0][:, data.joints.index("Hips")]
    n = len(pelvis)
    travel = np.linalg.norm((pelvis[3 * n // 4] - pelvis[n // 4])[:2])
    mocap = travel / ((3 * n // 4 - n // 4) * data.frame_time_s) * walk["retarget"]["leg_scale"] \
        * walk["transfer"].leg_scale
    assert 0.9 < mocap < 1.5
    assert speed == pytest.approx(mocap, rel=0.03)
    assert abs(roots[1][0]) < 0.15                      # on the walking line


def test_is_dressed_the_shirt_colour_is_in_the_side_view(rendered):
    import cv2

    out, _done = rendered
    capture = cv2.VideoCapture(str(out / "side.mp4"))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    assert len(frames) > 20
    b, g, r = (frames[len(frames) // 2][..., k].astype(float) for k in range(3))
    # Raspberry: red well above green, blue between (skin has green near red; the backdrop green).
    shirt = (r > 60) & (g < 0.45 * r) & (b > 0.3 * r) & (b < r)
    trousers = (b > 1.3 * r) & (b > g) & (b > 40)
    assert shirt.sum() > 150 and trousers.sum() > 150
    # The shirt is above the trousers in the picture.
    assert np.nonzero(shirt)[0].mean() < np.nonzero(trousers)[0].mean()


def test_truth_has_what_the_benchmark_compares(rendered):
    out, done = rendered
    truth = json.loads((out / "truth.json").read_text())
    assert truth["schema"] == "gait-studio-truth/1"
    assert truth["height_m"] == pytest.approx(1.666, abs=0.01)    # the dressed rest mesh's extent
    assert 25 <= truth["period_frames"] <= 32                     # ~1.1 s at 25 fps (heel strikes found)
    assert truth["step_length_m"] == pytest.approx(truth["speed_m_per_s"] * truth["period_s"] / 2, rel=1e-4)
    extra = truth["independent_body"]
    assert 0.0 < extra["trunk_lean_deg"] < 8.0                    # Bandai's normal walk is upright
    assert 30 < extra["arm_swing_left_deg"] < 90 and 30 < extra["arm_swing_right_deg"] < 90
    assert truth["green_materials"] == []


def test_the_studio_render_measures_to_its_truth(rendered):
    import gait_core

    out, _done = rendered
    truth = json.loads((out / "truth.json").read_text())
    measured = gait_core.measure_walk(side=out / "side.mp4",
                                      camera=gait_core.CameraSetup.load(out / "camera.json")).features
    assert measured.height_m == pytest.approx(truth["height_m"], abs=0.03)
    assert measured.speed_m_per_s == pytest.approx(truth["speed_m_per_s"], rel=0.03)
