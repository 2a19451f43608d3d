"""Motion-capture walks retargeted onto the character walk like the person, without skating.

Real BVH files from ../shared/data (skipped when absent); the Blender checks key the action
with real bpy and read the feet back from Blender's own pose evaluation.
"""
from __future__ import annotations

import numpy as np
import pytest

from blend_assets import bvh, gait_kinematics as gk, retarget
from gait_core.errors import InputFileError

FORWARD = np.array([0.0, -1.0, 0.0])


def _bvh_steady_speed_m_per_s(data, landmarks, leg_scale, *, steady_fraction=0.2):
    """The actor's own pelvis speed over the middle of the clip, scaled by leg length."""
    pelvis = bvh.gait_landmarks(data, landmarks, unit_m=1.0)["pelvis"]
    n = len(pelvis)
    lo, hi = int(steady_fraction * n), int((1 - steady_fraction) * n) - 1
    travel = np.linalg.norm((pelvis[hi] - pelvis[lo])[:2])
    return travel * leg_scale / ((hi - lo) / data.fps)


@pytest.fixture(scope="module")
def normal(bandai_dir):
    data = bvh.read_bvh(bandai_dir / "dataset-2_walk_normal_001.bvh")
    return data, retarget.retarget_motion(data)


def test_normal_walk_goes_forward_at_the_actors_speed_scaled_by_leg_length(normal):
    data, walk = normal
    metrics = retarget.walk_metrics(walk)
    expected = _bvh_steady_speed_m_per_s(data, bvh.BANDAI_LANDMARKS, walk.leg_scale)
    assert walk.root_m[-1, 1] < -9.0                      # ~10 m toward -Y
    assert metrics["speed_m_per_s"] == pytest.approx(expected, rel=0.03)
    assert 0.9 < metrics["speed_m_per_s"] < 1.5           # a normal walk
    # Our legs (0.834 m) over the actor's: the metres per file unit of the root path.
    assert walk.leg_scale * retarget.bvh_leg_length(data, retarget.BANDAI_MAP) == pytest.approx(
        retarget.rest_leg_length_m(gk.STANDARD_REST))


def test_normal_walk_feet_do_not_skate_and_stand_on_the_floor(normal):
    _data, walk = normal
    contacts = walk.world()[3]
    assert gk.foot_skate_m(contacts) <= 0.03
    lowest = contacts[..., 2].min(axis=1)
    assert np.abs(lowest).max() < 1e-6                    # some sole point on the floor, always
    # Both feet take turns: each heel rises well clear of the floor in its swing, and in
    # every frame one foot is down.
    for heel in (0, 3):
        assert contacts[:, heel, 2].max() > 0.10
    assert np.all(np.minimum(contacts[:, :3, 2].min(axis=1), contacts[:, 3:, 2].min(axis=1)) < 1e-6)


def test_elderly_walk_leans_forward_more_than_the_normal_walk(normal, bandai_dir):
    _data, walk = normal
    elderly = retarget.retarget_motion(bvh.read_bvh(bandai_dir / "dataset-2_walk_elderly_001.bvh"))
    lean_normal = retarget.walk_metrics(walk)["trunk_lean_deg"]
    lean_elderly = retarget.walk_metrics(elderly)["trunk_lean_deg"]
    assert lean_elderly > lean_normal + 5.0
    assert retarget.walk_metrics(elderly)["speed_m_per_s"] < retarget.walk_metrics(walk)["speed_m_per_s"]
    assert elderly.skate_m <= 0.03


def test_short_clip_is_looped_into_a_long_straight_walk(xia_dir):
    data = bvh.read_bvh(xia_dir / "neutral_01_000.bvh")       # 2.7 s, ~2.7 m
    walk = retarget.resample_walk(retarget.retarget_motion(data, min_length_m=9.0), 30.0)
    metrics = retarget.walk_metrics(walk)
    assert metrics["distance_m"] >= 9.0
    assert walk.fps == 30.0
    assert walk.skate_m <= 0.03
    assert np.abs(walk.hips_m[:, 0]).max() < 0.1          # stays on the walking line
    assert metrics["period_s"] == pytest.approx(
        (walk.info["loop"]["end_frame"] - walk.info["loop"]["first_frame"]) / data.fps, rel=0.05)


def test_unknown_skeleton_is_refused_with_the_file_named(tmp_path):
    path = tmp_path / "robot.bvh"
    path.write_text("HIERARCHY\nROOT Base\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
                    " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033\n0 0 0\n")
    with pytest.raises(InputFileError, match="robot.bvh"):
        retarget.retarget_motion(bvh.read_bvh(path))


def test_blender_plays_the_retargeted_walk_like_the_numpy_model(bandai_dir):
    bpy = pytest.importorskip("bpy")
    from blend_assets import motion

    bpy.ops.wm.read_homefile(use_empty=True)
    rig = motion.build_bare_armature("RetargetRig")
    action, walk = retarget.retarget_bvh(rig, bandai_dir / "dataset-2_walk_normal_001.bvh", fps=25.0)
    assert rig.animation_data.action == action
    assert action.frame_end == walk.n_frames - 1
    frames = np.arange(0, walk.n_frames, 1.0)
    sampled = motion.sample_action(rig, action, frames)
    contacts = np.stack([sampled[name] for name in gk.CONTACT_POINT_NAMES], axis=1)
    assert np.abs(contacts - walk.world()[3]).max() < 1e-4   # Blender's pose = the model's
    assert gk.foot_skate_m(contacts) <= 0.03
    hips = sampled["hips"]
    seconds = (len(frames) - 1) / 25.0
    assert (hips[0, 1] - hips[-1, 1]) / seconds == pytest.approx(
        retarget.walk_metrics(walk, steady_fraction=0.0)["distance_m"] / seconds, rel=0.01)
    assert action["gait_skate_m"] <= 0.03
