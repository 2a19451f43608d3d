"""analyse_side / analyse_front: every feature and diagnostic, never NaN, clear errors, and
the real CASIA-B walks of one person giving one consistent gait."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from gait_core.analysis import FrontAnalysis, SideAnalysis, analyse_front, analyse_side
from gait_core.camera import ViewCamera
from gait_core.errors import NoPersonError, WalkTooShortError
from gait_core.features import GaitFeatures
from tools.synthetic import SyntheticWalker, volume_from_masks

SMALL = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)


def _all_finite(obj) -> bool:
    """No NaN / inf in any float or array field of a result dataclass (one level deep)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            return False
    return True


@pytest.fixture(scope="module")
def walk():
    walker = SyntheticWalker(direction="right", asymmetry_frames=3.0, lean_deg=6.0, arm_forward_left_deg=30.0)
    alpha, _ = walker.render("side", colour=False)
    # Frame numbers of a longer video whose walk starts at frame 200.
    side = volume_from_masks(alpha, fps=walker.fps, frame_index=np.arange(len(alpha)) + 200, source_name="side.mp4")
    return walker, side, analyse_side(side, walker.side_camera)


def test_side_features_match_the_drawn_walk(walk):
    walker, _, result = walk
    truth = walker.truth()
    assert isinstance(result, SideAnalysis) and _all_finite(result)
    assert result.gait_period_frames == pytest.approx(truth["period_frames"], abs=0.5)
    assert result.gait_period_s == pytest.approx(result.gait_period_frames / walker.fps)
    assert result.cadence_steps_per_min == pytest.approx(120.0 / result.gait_period_s)
    assert result.speed_m_per_s == pytest.approx(truth["speed_m_per_s"], rel=0.02)
    assert result.step_length_m == pytest.approx(result.speed_m_per_s * result.gait_period_s / 2)
    assert result.stride_length_m == pytest.approx(2 * result.step_length_m)
    assert result.step_length_m == pytest.approx(truth["step_length_m"], rel=0.03)
    assert result.height_m == pytest.approx(walker.height_m, rel=0.015)   # leaning 6 deg lowers the head
    # Leaning forward, the hanging arms come in front of the belly and count in the band.
    assert result.thickness_m == pytest.approx(walker.thickness_m, rel=0.12)
    assert result.walking_direction_side == "right"
    assert result.leg_phase_asymmetry_frames == pytest.approx(3.0, abs=1.5)
    assert result.arm_swing_front_left > result.arm_swing_front_right
    assert result.stoop_back_slope_deg == pytest.approx(6.0, abs=2.0)
    assert result.stoop_back_curvature is not None
    assert result.warnings == []


def test_side_diagnostics_for_the_measurement_sheet(walk):
    _, side, result = walk
    run = side.longest_usable_run()
    count = run.stop - run.start
    assert result.frames_used == count and result.run_start == run.start
    assert len(result.leg_moment) == len(result.arm_moment) == count
    assert result.canonical_frames.shape == (count, 128, 88)
    # Walking right: the canonical GSV is the mirror image.
    assert np.array_equal(result.canonical_frames[0], side.frames[run.start][:, ::-1])
    assert len(result.period.autocorrelation) == len(result.period.lags)
    # Key frames as indices into the run and as frame numbers of the video.
    assert result.leg_ssp_source == [int(side.frame_index[run.start + n]) for n in result.leg_keys.ssp]
    assert all(200 <= n < 200 + len(side) for n in result.leg_dsp_source + result.arm_ssp_source)
    assert len(result.near_leg.front_side) == len(result.leg_keys.ssp) + 1
    half = result.arm_swing.representative()
    assert half.front_mask.shape == (128, 88) and half.front_mask.sum() > 0 and half.back_mask.sum() > 0
    assert len(result.stoop.rows) == len(result.stoop.back_line) == len(result.stoop.front_line) > 20
    assert len(result.foot_moment_front) == count
    # The swings' timing: one front-leg reach per DSP, just before it.
    assert len(result.leg_front_moment) == count
    assert len(result.leg_reach_time) == len(result.leg_keys.dsp_time)
    assert np.all(np.abs(result.leg_reach_time - result.leg_keys.dsp_time) < result.gait_period_frames / 8 + 1)
    assert result.period_source in ("steps", "autocorrelation")
    # Height: head top above the walking line's floor (camera height known), then the posture.
    assert result.height_floor == "camera height"
    assert result.walking_height_m < result.height_m


def test_feature_values_build_a_valid_features_file(walk):
    _, _, result = walk
    values = result.feature_values()
    features = GaitFeatures(**values)
    assert features.warnings == []
    again = GaitFeatures.from_dict(json.loads(features.to_json()))
    assert again.height_m == pytest.approx(result.height_m)
    assert again.key_frames["ssp"] == result.leg_ssp_source
    assert again.frames_used_side == result.frames_used


@pytest.mark.parametrize("front_direction", ["toward", "away"])
def test_front_analysis(front_direction):
    walker = SyntheticWalker(front_direction=front_direction)
    volume = walker.volume("front")
    result = analyse_front(volume, height_m=walker.height_m)
    assert isinstance(result, FrontAnalysis) and _all_finite(result)
    assert result.walking_direction_front == front_direction
    assert result.width_m == pytest.approx(walker.width_m, rel=0.05)
    assert result.width_to_height == pytest.approx(result.width_m / walker.height_m)
    assert result.period.frames == pytest.approx(walker.period_frames, abs=0.5)
    assert len(result.ssp_source) >= 4 and result.warnings == []
    # Given the side view's period, the front view does not estimate its own.
    given = analyse_front(volume, height_m=walker.height_m, period_frames=walker.period_frames)
    assert given.period is None and given.width_m == pytest.approx(result.width_m, rel=0.02)
    # Without a height from the side view the width is unknown, with a reason.
    unknown = analyse_front(volume, height_m=None)
    assert unknown.width_m is None and any("height" in w for w in unknown.warnings)


def test_standing_still_measures_what_it_can():
    walker = SyntheticWalker(speed_m_per_s=0.0, n_frames=70, start_x_m=0.0, side_camera=SMALL, front_camera=SMALL_FRONT)
    result = analyse_side(walker.volume("side"), SMALL)
    assert _all_finite(result)
    assert result.gait_period_frames == pytest.approx(walker.period_frames, abs=0.5)
    assert result.height_m == pytest.approx(walker.height_m, rel=0.015)
    for name in ("speed_m_per_s", "step_length_m", "walking_direction_side", "leg_phase_asymmetry_frames",
                 "arm_swing_front_left", "stoop_back_slope_deg"):
        assert getattr(result, name) is None, name
    assert any("hardly moves" in w for w in result.warnings)
    GaitFeatures(**result.feature_values())          # still a valid features file


def test_nobody_in_the_video():
    empty = volume_from_masks(np.zeros((40, 60, 80), np.float32), fps=25.0, source_name="empty.mp4")
    with pytest.raises(NoPersonError, match="empty.mp4: no walker found"):
        analyse_side(empty, SMALL)


def test_walker_always_cut_by_the_border():
    alpha = np.zeros((40, 60, 80), np.float32)
    alpha[:, 0:50, 30:40] = 1.0        # touches the top edge in every frame
    with pytest.raises(NoPersonError, match="never fully inside"):
        analyse_front(volume_from_masks(alpha, fps=25.0), height_m=1.7)


def test_too_short_a_walk():
    walker = SyntheticWalker(n_frames=30, start_x_m=0.3, side_camera=SMALL, front_camera=SMALL_FRONT)
    with pytest.raises(WalkTooShortError, match=r"only 30 usable full-body frames.*Hint: Record a longer walk"):
        analyse_side(walker.volume("side"), SMALL)


# ---------------------------------------------------------------------- real footage
@pytest.fixture(scope="module")
def casia_results(casia_dir):
    gsv = pytest.importorskip("gait_core.gsv", reason="the silhouette stage (gait_core.gsv) is not there yet")
    background = casia_dir / "001-bkgrd-090.avi"
    # CASIA-B gives no camera; any plausible one scales metric values only.
    camera = ViewCamera(distance_m=4.0, focal_px=300.0)
    results = []
    for number in range(1, 7):
        volume = gsv.build_silhouette_volume(casia_dir / f"001-nm-{number:02d}-090.avi",
                                             segmentation="background", background=background)
        results.append(analyse_side(volume, camera))
    return results


def test_real_walks_of_one_person_share_one_period(casia_results):
    periods = np.array([r.gait_period_frames for r in casia_results])
    # 25 fps, ~2.3 cycles of full-body frames per walk.
    assert np.all(np.abs(periods - np.median(periods)) <= 1.0), periods
    cadence = np.array([r.cadence_steps_per_min for r in casia_results])
    assert np.all((cadence > 80) & (cadence < 140)), cadence
    for result in casia_results:
        assert _all_finite(result)
        assert result.walking_direction_side == "left"
        assert result.period.peak_value > 0.4
        # Key frames alternate and come every half cycle.
        assert np.allclose(np.diff(result.leg_keys.dsp_time), result.gait_period_frames / 2, atol=2.0)


def test_real_walks_agree_on_size_and_pace(casia_results):
    height_px = np.array([r.height_px for r in casia_results])
    speed = np.array([r.speed_px_per_frame for r in casia_results])
    slope = np.array([r.stoop_back_slope_deg for r in casia_results])
    assert height_px.std() / height_px.mean() < 0.01, height_px
    assert speed.std() / abs(speed.mean()) < 0.06, speed
    assert slope.std() < 1.5, slope
    asymmetry = np.array([r.leg_phase_asymmetry_frames for r in casia_results])
    assert np.all(np.abs(asymmetry) < 2.0), asymmetry
