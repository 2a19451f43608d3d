"""Gait period: within half a frame of the drawn cycle, never the half or the double cycle,
a clear error for a walk that is too short, and the refinement from one event per step."""
from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from gait_core.camera import ViewCamera
from gait_core.errors import GaitInputError, WalkTooShortError
from gait_core.period import estimate_gait_period, normalized_autocorrelation, period_from_steps
from tools.synthetic import SyntheticWalker

SMALL = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)


def _usable_frames(walker: SyntheticWalker, view: str = "side") -> np.ndarray:
    volume = walker.volume(view)
    return volume.frames[volume.longest_usable_run()]


@pytest.mark.parametrize("fps", [25.0, 30.0, 60.0])
@pytest.mark.parametrize("period_s", [0.8, 1.15, 1.6])
def test_period_within_half_a_frame(period_s, fps):
    # The studio: the whole 4 m capture section at 0.67 m per step, starting mid-cycle.
    walker = SyntheticWalker(period_s=period_s, fps=fps, speed_m_per_s=2 * 0.67 / period_s, phase0=0.7,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    result = estimate_gait_period(_usable_frames(walker), fps=fps)
    assert abs(result.frames - period_s * fps) < 0.5
    assert result.seconds == pytest.approx(result.frames / fps)
    assert len(result.lags) == len(result.autocorrelation) and result.autocorrelation[0] == pytest.approx(1.0)
    assert -1.0 <= result.autocorrelation.min() and result.autocorrelation.max() <= 1.0 + 1e-9
    assert 0.3 < result.peak_value <= 1.0


@pytest.mark.parametrize("fps, period_s, phase0", [(25.0, 1.6, 0.0), (30.0, 0.8, 0.37), (60.0, 1.6, 0.37)])
def test_shortest_measurable_walk_within_25_ms(fps, period_s, phase0):
    # 1.7 cycles: too short to average the perspective drift over whole cycles.
    walker = SyntheticWalker(period_s=period_s, fps=fps, n_frames=int(np.ceil(1.7 * period_s * fps)),
                             start_x_m=1.6, speed_m_per_s=1.0, phase0=phase0,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    result = estimate_gait_period(_usable_frames(walker), fps=fps)
    assert abs(result.seconds - period_s) < 0.025
    assert not result.whole_cycles          # too short to refine over two whole cycles


def test_long_walks_are_refined_over_whole_cycles():
    walker = SyntheticWalker(period_s=1.0, fps=30.0, n_frames=100, start_x_m=1.7, speed_m_per_s=1.2,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    assert estimate_gait_period(_usable_frames(walker), fps=30.0).whole_cycles


def test_period_from_steps_ignores_a_limp_and_gaps():
    # Steps of 14 and 18 frames (a 32-frame cycle), one event missing, one NaN.
    times = np.array([3.0, 17.0, 35.0, 49.0, 67.0, 81.0, 99.0])
    assert period_from_steps(times, period_frames=31.0) == pytest.approx(32.0)
    assert period_from_steps(np.delete(times, 3), period_frames=31.0) == pytest.approx(32.0)
    with_nan = times.copy()
    with_nan[2] = np.nan
    assert period_from_steps(with_nan, period_frames=33.0) == pytest.approx(32.0)
    # Three events: the first to the third is one cycle.
    assert period_from_steps(times[:3], period_frames=31.0) == pytest.approx(32.0)
    # The plain mean step of an odd number of steps would be biased by the limp.
    assert 2 * np.mean(np.diff(times[:4])) != pytest.approx(32.0)


def test_period_from_steps_refuses_what_does_not_fit():
    times = np.array([3.0, 17.0, 35.0, 49.0, 67.0])
    assert period_from_steps(times[:2], period_frames=32.0) is None                    # too few
    assert period_from_steps(times, period_frames=20.0) is None                        # 60 % off
    assert period_from_steps(np.array([3.0, 4.0, 35.0, 49.0]), period_frames=32.0) is None  # two on one step
    noisy = times + np.array([0.0, 4.0, 4.0, -4.0, 0.0])
    assert period_from_steps(noisy, period_frames=32.0) is None                        # residual 10 %
    assert period_from_steps(np.full(5, np.nan), period_frames=32.0) is None


@pytest.mark.parametrize("asymmetry", [-4.0, 4.0])
def test_limping_gait_still_gives_the_whole_cycle(asymmetry):
    # Half cycles of 8 and 12 frames: the half-period peak is weak, yet the cycle is 20 frames.
    walker = SyntheticWalker(period_s=0.8, fps=25.0, n_frames=50, asymmetry_frames=asymmetry, start_x_m=1.4,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    assert abs(estimate_gait_period(_usable_frames(walker), fps=25.0).frames - 20.0) < 0.5


@pytest.mark.parametrize("period_s", [0.9, 1.5])
def test_slow_and_quick_walks_are_not_halved_or_doubled(period_s):
    # 0.9 s: twice the cycle (1.8 s) is inside the search range; 1.5 s: half of it (0.75 s) is.
    walker = SyntheticWalker(period_s=period_s, fps=30.0, n_frames=int(2.6 * period_s * 30), start_x_m=1.9,
                             speed_m_per_s=0.9, side_camera=SMALL, front_camera=SMALL_FRONT)
    result = estimate_gait_period(_usable_frames(walker), fps=30.0)
    assert abs(result.frames - period_s * 30) < 0.5


@pytest.mark.parametrize("front_direction", ["toward", "away"])
def test_front_view_period(front_direction):
    # Seen from the front, half a cycle later the silhouette is a mirror image, not a copy.
    walker = SyntheticWalker(period_s=1.1, fps=30.0, front_direction=front_direction,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    result = estimate_gait_period(_usable_frames(walker, "front"), fps=30.0)
    assert abs(result.frames - 33.0) < 0.5


def test_too_short_a_walk_is_refused_with_a_clear_message():
    walker = SyntheticWalker(period_s=1.2, fps=30.0, n_frames=40, start_x_m=0.5,
                             side_camera=SMALL, front_camera=SMALL_FRONT)  # 1.1 cycles
    frames = _usable_frames(walker)
    with pytest.raises(WalkTooShortError) as caught:
        estimate_gait_period(frames, fps=30.0, source="side.mp4")
    message = str(caught.value)
    assert isinstance(caught.value, GaitInputError)
    assert message.startswith("side.mp4: only 40 usable full-body frames")
    # 1.5 cycles of the ~36-frame cycle found.
    needed = int(re.search(r"at least (\d+) frames", message).group(1))
    assert 53 <= needed <= 56
    assert "Hint:" in message and "longer" in message


def test_fewer_frames_than_the_quickest_cycle_needs():
    with pytest.raises(WalkTooShortError, match=r"only 12 usable .* at least 27 frames"):
        estimate_gait_period(np.zeros((12, 128, 88), bool), fps=30.0)


def test_no_motion_is_not_a_walk():
    standing = np.zeros((90, 128, 88), bool)
    standing[:, 10:120, 30:58] = True
    with pytest.raises(WalkTooShortError, match="no repeating walking motion"):
        estimate_gait_period(standing, fps=30.0)


def test_autocorrelation_of_a_periodic_sequence():
    # A bar swinging about the centre with a 12-frame period: correlation 1 at lag 12, and
    # half a period later the frame is its own mirror image.
    frames = np.zeros((48, 20, 30), bool)
    for t in range(48):
        x = 13 + int(round(8 * np.sin(2 * np.pi * t / 12)))
        frames[t, :, x:x + 4] = True
    curve = normalized_autocorrelation(frames, max_lag=30)
    assert curve[0] == pytest.approx(1.0)
    assert curve[12] == pytest.approx(1.0) and curve[24] == pytest.approx(1.0)
    assert curve[6] < 0
    mirrored = normalized_autocorrelation(frames, max_lag=30, mirror=True)
    assert mirrored[6] == pytest.approx(1.0) and mirrored[18] == pytest.approx(1.0)
    assert mirrored[0] < 0.5


@pytest.mark.parametrize("width", [30, 31])
def test_autocorrelation_is_the_correlation_of_the_smoothed_mean_removed_frames(width):
    # The definition, computed frame pair by frame pair, against the fast product (whose
    # mirrored half of an odd width has a middle column of its own).
    rng = np.random.default_rng(7)
    frames = rng.random((24, 18, width)) > 0.6
    frames[:, :, : width // 3] |= (np.arange(24) % 5 == 0)[:, None, None]   # some structure
    data = np.array([cv2.GaussianBlur(f.astype(np.float32), (0, 0), 1.0) for f in frames]).astype(float)
    data -= data.mean(axis=0)
    count, max_lag = len(frames), 15
    for mirror in (False, True):
        later = data[:, :, ::-1] if mirror else data
        expected = [np.sum(data[:count - lag] * later[lag:])
                    / np.sqrt(np.sum(data[:count - lag] ** 2) * np.sum(data[lag:] ** 2))
                    for lag in range(max_lag + 1)]
        curve = normalized_autocorrelation(frames, max_lag=max_lag, blur_sigma_px=1.0, mirror=mirror)
        assert curve == pytest.approx(expected, abs=1e-12)
    assert len(normalized_autocorrelation(frames, max_lag=100)) == count - 1     # lags up to T - 2
