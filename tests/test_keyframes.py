"""Key phase frames: the second moment of Eq. 2, and SSP / DSP at the drawn key phases."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core.analysis import analyse_front
from gait_core.camera import ViewCamera
from gait_core.keyframes import (ARM_BAND, LEG_BAND, band_rows, head_bob, key_phase_frames,
                                 refine_extremum, second_moment_about_vertical, smooth3)
from tools.synthetic import SyntheticWalker

SMALL = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)


def test_second_moment_is_eq_2():
    frames = np.zeros((2, 128, 88), bool)
    frames[0, 100, 10] = True           # (10.5 - 44)^2 = 1122.25, in the leg band
    frames[0, 100, 50] = True           # (50.5 - 44)^2 = 42.25
    frames[0, 30, 0] = True             # arm band only
    frames[1, 64:, 44] = True           # on the axis: (44.5 - 44)^2 = 0.25 per pixel
    legs = second_moment_about_vertical(frames, band_top=LEG_BAND[0], band_bottom=LEG_BAND[1])
    arms = second_moment_about_vertical(frames, band_top=ARM_BAND[0], band_bottom=ARM_BAND[1])
    assert legs[0] == pytest.approx(1122.25 + 42.25)
    assert arms[0] == pytest.approx(43.5 ** 2)
    assert legs[1] == pytest.approx(0.25 * (128 - band_rows(128, *LEG_BAND).start))


def test_smooth3_and_refine_extremum():
    assert np.allclose(smooth3([0.0, 4.0, 0.0, 0.0]), [1.0, 2.0, 1.0, 0.0])
    assert len(smooth3([])) == 0
    t = np.arange(20, dtype=float)
    peak = -(t - 10.3) ** 2
    assert refine_extremum(peak, 10, 3, "dsp") == pytest.approx(10.3)
    assert refine_extremum(-peak, 10, 3, "ssp") == pytest.approx(10.3)
    # A minimum asked for as a maximum, or a vertex outside the window: the frame itself.
    assert refine_extremum(-peak, 10, 3, "dsp") == 10.0
    assert refine_extremum(-(t - 16.0) ** 2, 10, 2, "dsp") == 10.0


def test_band_rows():
    assert band_rows(128, 0.33, 0.55) == slice(42, 70)
    assert band_rows(128, 0.0, 1.0) == slice(0, 128)
    with pytest.raises(ValueError):
        band_rows(128, 0.6, 0.5)


def test_key_frames_of_a_clean_curve():
    # Moment ~ legs' spread: maxima (DSP) at 5, 20, 35, ..., minima (SSP) halfway.
    t = np.arange(70, dtype=float)
    moment = 10 + np.cos(2 * np.pi * (t - 5) / 15)
    keys = key_phase_frames(moment, period_frames=30.0)
    assert list(keys.dsp) == [5, 20, 35, 50, 65]
    assert list(keys.ssp) == [13, 28, 43, 58]            # 12.5, 27.5, ... to the nearest frame
    assert np.allclose(keys.ssp_time, [12.5, 27.5, 42.5, 57.5], atol=0.05)
    kinds = [kind for kind, _ in keys.ordered()]
    assert kinds == ["dsp", "ssp"] * 4 + ["dsp"]


def test_no_key_frame_where_the_walk_cuts_the_half_cycle():
    # The curve starts on a falling slope and ends one frame after a maximum: neither
    # end gives a key frame (the last maximum cannot be told from a rising slope).
    t = np.arange(3, 52, dtype=float)
    moment = np.cos(2 * np.pi * (t - 5) / 15)
    keys = key_phase_frames(moment, period_frames=30.0)
    assert 0 not in keys.dsp and 0 not in keys.ssp
    assert len(t) - 1 not in keys.dsp and len(t) - 1 not in keys.ssp
    assert list(keys.dsp + 3) == [20, 35]
    assert np.allclose(keys.ssp_time + 3, [12.5, 27.5, 42.5], atol=0.1)


def test_a_flat_half_cycle_does_not_shift_the_others():
    # Every other arm half cycle is nearly flat (the far arm hidden): still one key frame
    # of each kind per half cycle, at the right places.
    t = np.arange(80, dtype=float)
    moment = np.cos(2 * np.pi * (t - 4) / 15) * np.where(((t - 4 + 3.75) // 15) % 2 == 0, 1.0, 0.15)
    rng = np.random.default_rng(0)
    keys = key_phase_frames(moment + 0.01 * rng.standard_normal(len(t)), period_frames=30.0)
    assert np.all(np.abs(keys.dsp - (4 + 15 * np.arange(len(keys.dsp)))) <= 1)
    assert len(keys.dsp) == 5 and len(keys.ssp) == 5      # the DSP on the last frame is dropped


@pytest.mark.parametrize("fps, direction, asymmetry", [(30.0, "left", 0.0), (25.0, "right", 4.0), (60.0, "left", 0.0)])
def test_side_key_frames_at_the_drawn_phases(fps, direction, asymmetry):
    walker = SyntheticWalker(fps=fps, period_s=1.1, direction=direction, asymmetry_frames=asymmetry,
                             phase0=0.2, side_camera=SMALL, front_camera=SMALL_FRONT)
    volume = walker.volume("side")
    run = volume.longest_usable_run()
    frames = volume.frames[run]
    if direction == "right":
        frames = frames[:, :, ::-1]
    truth = walker.truth()
    frame_s = 1.0 / fps
    for band, ssp_truth, dsp_truth in ((LEG_BAND, truth["ssp_frames"], truth["dsp_frames"]),
                                       (ARM_BAND, truth["arm_ssp_frames"], truth["arm_dsp_frames"])):
        moment = second_moment_about_vertical(frames, band_top=band[0], band_bottom=band[1])
        keys = key_phase_frames(moment, period_frames=walker.period_frames)
        assert len(keys.ssp) >= 3 and len(keys.dsp) >= 3
        for found, drawn, tolerance_s in ((keys.dsp_time, dsp_truth, 0.04), (keys.ssp_time, ssp_truth, 0.07)):
            drawn = np.array(drawn) - run.start
            error_s = np.array([np.abs(drawn - n).min() for n in found]) * frame_s
            # DSP (limbs spread) within about a frame; SSP, where the moment is flat, within two.
            assert error_s.max() < tolerance_s, (band, found, drawn)


@pytest.mark.parametrize("front_direction", ["toward", "away"])
def test_front_key_frames_from_the_head_bob(front_direction):
    walker = SyntheticWalker(front_direction=front_direction, side_camera=SMALL, front_camera=SMALL_FRONT)
    volume = walker.volume("front")
    run = volume.longest_usable_run()
    bob = head_bob(volume.top_px[run], volume.height_px[run])
    assert np.all(np.isfinite(bob)) and np.abs(bob).max() < 0.03
    keys = key_phase_frames(-bob, period_frames=walker.period_frames)
    drawn = np.array(walker.truth()["arm_ssp_frames"]) - run.start
    assert len(keys.ssp) >= 4
    assert max(np.abs(drawn - n).min() for n in keys.ssp_time) < 1.0
    # analyse_front uses the same key frames.
    front = analyse_front(volume, height_m=1.7, period_frames=walker.period_frames)
    assert list(front.keys.ssp) == list(keys.ssp)
