"""Several walks of one person combined into one measurement (API, CLI, and the solve on it)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import gait_core
from gait_core import FeaturesFileError, GaitFeatures, combine_walks
from tools.synthetic import SyntheticWalker

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "gait_core", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def three_walks(tmp_path_factory):
    """The same synthetic person walking three times, each walk started a third of a cycle later."""
    folder = tmp_path_factory.mktemp("walks")
    paths = []
    for k in range(3):
        walker = SyntheticWalker(height_m=1.66, speed_m_per_s=1.25, arm_forward_left_deg=34.0,
                                 arm_forward_right_deg=22.0, phase0=k / 3)
        walker.write_videos(folder / f"walk{k + 1}")
        features = gait_core.measure(side=folder / f"walk{k + 1}" / "side.mp4",
                                     front=folder / f"walk{k + 1}" / "front.mp4", camera=walker.camera_setup())
        paths.append(features.save(folder / f"walk{k + 1}.json"))
    return paths


def test_the_combined_walk_is_each_features_mean_and_stays_consistent(three_walks):
    walks = [GaitFeatures.load(p) for p in three_walks]
    person = combine_walks(walks, names=[p.name for p in three_walks])
    for name in ("height_m", "width_m", "thickness_m", "speed_m_per_s", "gait_period_s", "arm_swing_front_left",
                 "arm_swing_back_right", "stoop_back_slope_deg"):
        values = [getattr(w, name) for w in walks]
        assert getattr(person, name) == pytest.approx(sum(values) / 3), name
    # Derived quantities follow from the mean period and speed, as in one measurement.
    assert person.cadence_steps_per_min == pytest.approx(120 / person.gait_period_s)
    assert person.step_length_m == pytest.approx(person.speed_m_per_s * person.gait_period_s / 2)
    assert abs(person.height_m - 1.66) < 0.015
    assert person.walking_direction_side == walks[0].walking_direction_side
    assert person.frames_used_side == sum(w.frames_used_side for w in walks)
    assert [w["name"] for w in person.details["walks"]] == ["walk1.json", "walk2.json", "walk3.json"]
    assert 0 <= person.details["walk_spread"]["height_m"] < 0.02
    # The larger left arm stays larger, and the file round-trips.
    assert person.arm_swing_front_left > person.arm_swing_front_right
    assert GaitFeatures.from_dict(json.loads(person.to_json())) == person


def test_the_blend_solve_takes_the_combined_walk(three_walks):
    from addon.services.blend import solve_features

    person = combine_walks([GaitFeatures.load(p) for p in three_walks])
    result = solve_features(person)
    for kind in ("body", "motion"):
        assert sum(result[kind]["rates"].values()) == pytest.approx(1.0, abs=1e-6)
    assert result["asymmetry"]["arm_swing_scale_left"] > result["asymmetry"]["arm_swing_scale_right"]


def test_a_feature_missing_from_one_walk_is_the_mean_of_the_others_with_a_warning():
    a = GaitFeatures(height_m=1.70, arm_swing_front_left=200.0, fps_side=30.0)
    b = GaitFeatures(height_m=1.72, arm_swing_front_left=None, fps_side=30.0, warnings=["arm swing: too few cycles."])
    person = combine_walks([a, b], names=["a.json", "b.json"])
    assert person.height_m == pytest.approx(1.71)
    assert person.arm_swing_front_left == 200.0
    assert any("arm_swing_front_left is the mean of 1 of 2 walks (not measured in b.json)" in w
               for w in person.warnings)
    assert "b.json: arm swing: too few cycles." in person.warnings
    assert person.stoop_back_slope_deg is None


def test_walks_at_different_frame_rates_are_refused_by_name():
    with pytest.raises(FeaturesFileError, match="different frame rates.*b.json 25 fps"):
        combine_walks([GaitFeatures(fps_side=30.0), GaitFeatures(fps_side=25.0)], names=["a.json", "b.json"])


def test_walks_in_opposite_directions_keep_no_direction_and_say_so():
    person = combine_walks([GaitFeatures(walking_direction_side="left"), GaitFeatures(walking_direction_side="right")])
    assert person.walking_direction_side is None
    assert any("side walking direction differs" in w for w in person.warnings)


def test_walks_both_ways_keep_each_walks_direction_and_cancel_the_blends_near_far_difference(tmp_path):
    from gait_core.blend import blend_arm_asymmetry, left_walk_share

    arms = dict(arm_swing_front_left=200.0, arm_swing_back_left=90.0, arm_swing_front_right=180.0,
                arm_swing_back_right=100.0)
    walks = [GaitFeatures(walking_direction_side=d, fps_side=30.0, **arms) for d in ("left", "right", "left")]
    person = GaitFeatures.load(combine_walks(walks).save(tmp_path / "person.json"))
    assert person.walking_direction_side is None
    assert [w["walking_direction_side"] for w in person.details["walks"]] == ["left", "right", "left"]
    assert left_walk_share(person) == pytest.approx(2 / 3)
    table = {"motion": {"a": {"arm_swing_front_left": 150.0, "arm_swing_back_left": 50.0,
                              "arm_swing_front_right": 130.0, "arm_swing_back_right": 50.0}}}
    one_way = blend_arm_asymmetry(table, {"a": 1.0}, direction="left")
    # Each arm was the near one in some walks: only the surplus of walks to the left counts.
    assert blend_arm_asymmetry(table, {"a": 1.0}, direction=left_walk_share(person)) == pytest.approx(one_way / 3)
    assert blend_arm_asymmetry(table, {"a": 1.0}, direction=0.5) == 0.0
    assert blend_arm_asymmetry(table, {"a": 1.0}, direction=None) == 0.0
    with pytest.raises(FeaturesFileError, match="share of walks"):
        blend_arm_asymmetry(table, {"a": 1.0}, direction=1.5)


def test_the_solve_of_walks_both_ways_builds_the_persons_asymmetry_alone(three_walks, tmp_path):
    from addon.services.blend import solve_features, standard_models
    from gait_core.blend import (arm_asymmetry_noise, arm_swing_response, arm_swing_responses,
                                 asymmetry_controls, left_walk_share, refer_to_motion_body)

    walker = SyntheticWalker(height_m=1.66, speed_m_per_s=1.25, arm_forward_left_deg=34.0,
                             arm_forward_right_deg=22.0, direction="right")
    walker.write_videos(tmp_path / "back")
    back = gait_core.measure(side=tmp_path / "back" / "side.mp4", front=tmp_path / "back" / "front.mp4",
                             camera=walker.camera_setup())
    assert back.walking_direction_side == "right"
    person = combine_walks([GaitFeatures.load(three_walks[0]), back])
    result = solve_features(person)
    scales = result["asymmetry"]
    assert scales["arm_swing_scale_left"] > scales["arm_swing_scale_right"]
    # The blend's own near/far difference cancels over a walk each way: nothing is taken off,
    # and each arm, near the camera in one walk and far in the other, has the two-arm response.
    table = standard_models()
    responses = arm_swing_responses(table, direction=left_walk_share(person))
    assert left_walk_share(person) == 0.5
    for arm in ("left", "right"):
        assert [a for _, a in responses[arm]] == pytest.approx([a for _, a in arm_swing_response(table)])
    expected = asymmetry_controls(refer_to_motion_body(person, result["motion"]["body_effects"]),
                                  reference_arm_swing=result["motion"]["reconstructed"]["arm_swing"],
                                  arm_swing_response=responses,
                                  arm_asymmetry_noise=arm_asymmetry_noise(table) or 0.0, blend_arm_asymmetry=0.0)
    assert scales["arm_swing_scale_left"] == pytest.approx(expected.arm_swing_scale_left)
    assert scales["arm_swing_scale_right"] == pytest.approx(expected.arm_swing_scale_right)


def test_nothing_to_combine_is_refused():
    with pytest.raises(FeaturesFileError, match="no walks"):
        combine_walks([])
    with pytest.raises(FeaturesFileError, match="not GaitFeatures"):
        combine_walks([GaitFeatures(), {"height_m": 1.7}])


def test_cli_combines_files_and_refuses_to_overwrite(three_walks, tmp_path):
    out = tmp_path / "person.json"
    done = run_cli("combine", *three_walks, "--out", out)
    assert done.returncode == 0, done.stderr
    assert "combined 3 walks" in done.stdout and f"wrote {out}" in done.stdout
    person = GaitFeatures.load(out)
    assert person.height_m == pytest.approx(combine_walks([GaitFeatures.load(p) for p in three_walks]).height_m)
    before = out.read_bytes()
    again = run_cli("combine", *three_walks, "--out", out)
    assert again.returncode == 2 and "exists already" in again.stderr and "Traceback" not in again.stderr
    assert out.read_bytes() == before
    onto_a_walk = run_cli("combine", *three_walks, "--out", three_walks[0], "--force")
    assert onto_a_walk.returncode == 2 and "is one of the walks" in onto_a_walk.stderr


def test_cli_names_the_bad_walk_file(three_walks, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "gait-features/1", "height_m": -1}')
    done = run_cli("combine", three_walks[0], bad, "--out", tmp_path / "p.json")
    assert done.returncode == 2
    assert str(bad) in done.stderr and "height_m" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "p.json").exists()
    one = run_cli("combine", three_walks[0], "--out", tmp_path / "p.json")
    assert one.returncode == 2 and "two or more walks" in one.stderr
