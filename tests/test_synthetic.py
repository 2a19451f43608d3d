"""The synthetic walker: deterministic, geometrically what its parameters say, written as
real video files with a camera.json the rest of the project reads."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from gait_core.camera import CameraSetup, ViewCamera
from tools.synthetic import CHROMA_GREEN_BGR, SyntheticWalker, volume_from_masks

SMALL = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)


def test_same_parameters_give_the_same_pixels():
    walker = SyntheticWalker(n_frames=3, side_camera=SMALL, front_camera=SMALL_FRONT)
    alpha_a, bgr_a = walker.render("side")
    alpha_b, bgr_b = SyntheticWalker(n_frames=3, side_camera=SMALL, front_camera=SMALL_FRONT).render("side")
    assert np.array_equal(alpha_a, alpha_b) and np.array_equal(bgr_a, bgr_b)
    assert alpha_a.shape == (3, 240, 320) and bgr_a.dtype == np.uint8
    assert 0.0 <= alpha_a.min() and alpha_a.max() == 1.0
    # Anti-aliased: edge pixels are partly covered.
    assert ((alpha_a > 0.05) & (alpha_a < 0.95)).sum() > 100


def test_colour_frames_show_a_person_on_chroma_green():
    walker = SyntheticWalker(n_frames=1, start_x_m=0.0)
    alpha, bgr = walker.render("side")
    background = bgr[0][alpha[0] == 0]
    assert np.all(background == CHROMA_GREEN_BGR)
    person = bgr[0][alpha[0] == 1].astype(int)
    # No fully covered pixel is key-coloured: green does not dominate anywhere on the body.
    assert np.all(person[:, 1] - np.maximum(person[:, 0], person[:, 2]) < 60)


def test_side_silhouette_height_follows_the_pinhole_model():
    walker = SyntheticWalker(n_frames=60, start_x_m=1.2)
    volume = walker.volume("side")
    truth = walker.truth()
    expected_px = walker.side_camera.focal_px * walker.height_m / walker.side_camera.distance_m
    ssp = np.round(truth["ssp_frames"]).astype(int)
    at_ssp = volume.height_px[ssp]
    # At single support the stance foot is alternately the near and the far one, which
    # reaches lower or higher in the image (+-1 % at 3.5 m); the two average out.
    alternating = 0.5 * (at_ssp[0::2].mean() + at_ssp[1::2].mean())
    assert alternating == pytest.approx(expected_px, rel=0.006)
    assert np.all(np.abs(at_ssp / expected_px - 1) < 0.015)
    # The head rises at single support and dips at double support.
    dsp = np.round(truth["dsp_frames"]).astype(int)
    assert volume.top_px[dsp].mean() > volume.top_px[ssp].mean() + 1.0


def test_height_px_option_scales_the_side_camera():
    walker = SyntheticWalker(height_px=100.0, n_frames=1)
    assert walker.side_camera.focal_px * walker.height_m / walker.side_camera.distance_m == pytest.approx(100.0)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_walker_moves_in_the_direction_asked_at_the_speed_asked(direction):
    walker = SyntheticWalker(direction=direction, n_frames=40, side_camera=SMALL, front_camera=SMALL_FRONT,
                             start_x_m=1.0 if direction == "left" else -1.0)
    volume = walker.volume("side")
    slope = np.polyfit(np.arange(40), volume.centroid_x_px, 1)[0]
    expected = walker.speed_m_per_s / walker.fps * SMALL.focal_px / SMALL.distance_m
    assert np.sign(slope) == (-1 if direction == "left" else 1)
    assert abs(slope) == pytest.approx(expected, rel=0.03)


@pytest.mark.parametrize("front_direction, grows", [("toward", True), ("away", False)])
def test_front_view_size_follows_the_distance(front_direction, grows):
    walker = SyntheticWalker(front_direction=front_direction, side_camera=SMALL, front_camera=SMALL_FRONT)
    alpha, _ = walker.render("front", frames=[0, walker.frame_count - 1], colour=False)
    volume = volume_from_masks(alpha, fps=walker.fps)
    first, last = volume.height_px
    assert (last > first * 1.8) if grows else (first > last * 1.8)
    # Pinhole: silhouette height ~ f * H / distance (toes toward the camera add a few %).
    distance = walker.front_distance_m(0)
    assert first == pytest.approx(SMALL_FRONT.focal_px * walker.height_m / distance, rel=0.06)


@pytest.mark.parametrize("asymmetry", [-4.0, 0.0, 4.0])
def test_drawn_leg_phase_asymmetry(asymmetry):
    walker = SyntheticWalker(asymmetry_frames=asymmetry, n_frames=100)
    truth = walker.truth()
    right_hs, left_hs = np.array(truth["right_heel_strike_frames"]), np.array(truth["left_heel_strike_frames"])
    # Left swing: right heel strike -> next left heel strike; right swing: left -> next right.
    left_swing = np.mean([left_hs[left_hs > r][0] - r for r in right_hs if (left_hs > r).any()])
    right_swing = np.mean([right_hs[right_hs > l][0] - l for l in left_hs if (right_hs > l).any()])
    assert left_swing - right_swing == pytest.approx(asymmetry, abs=1e-6)
    assert left_swing + right_swing == pytest.approx(walker.period_frames, abs=1e-6)


def test_truth_is_consistent_and_json():
    walker = SyntheticWalker(period_s=1.2, speed_m_per_s=1.0, fps=25.0, n_frames=75)
    truth = json.loads(json.dumps(walker.truth()))
    assert truth["period_frames"] == pytest.approx(30.0)
    assert truth["step_length_m"] == pytest.approx(0.6)
    assert truth["stride_length_m"] == pytest.approx(1.2)
    assert truth["cadence_steps_per_min"] == pytest.approx(100.0)
    # Key phases alternate and are a quarter cycle apart.
    ssp, dsp = np.array(truth["ssp_frames"]), np.array(truth["dsp_frames"])
    assert np.allclose(np.diff(ssp), 15.0, atol=0.3) and np.allclose(np.diff(dsp), 15.0, atol=0.3)
    gap = np.abs(ssp[:, None] - dsp[None, :]).min(axis=1)
    assert np.allclose(gap, 7.5, atol=1.5)


def test_write_videos_gives_playable_files_and_camera_json(out_dir):
    walker = SyntheticWalker(n_frames=8, fps=25.0, side_camera=SMALL, front_camera=SMALL_FRONT, start_x_m=0.0)
    truth = walker.write_videos(out_dir)
    for view in ("side", "front"):
        capture = cv2.VideoCapture(str(out_dir / f"{view}.mp4"))
        assert capture.isOpened()
        assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0)
        frames = []
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(frame)
        capture.release()
        assert len(frames) == 8 and frames[0].shape == (240, 320, 3)
        # Still a green screen with a person on it after compression.
        corner = frames[0][:10, :10].reshape(-1, 3).astype(int).mean(axis=0)
        assert np.abs(corner - CHROMA_GREEN_BGR).max() < 12
    setup = CameraSetup.load(out_dir / "camera.json")
    assert setup.side.distance_m == 3.5 and setup.side.fps == 25.0 and setup.front.width_px == 320
    assert json.loads((out_dir / "truth.json").read_text(encoding="utf-8")) == json.loads(json.dumps(truth))


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="direction"):
        SyntheticWalker(direction="up")
    with pytest.raises(ValueError, match="front_direction"):
        SyntheticWalker(front_direction="sideways")
    with pytest.raises(ValueError, match="asymmetry"):
        SyntheticWalker(asymmetry_frames=20, period_s=1.0, fps=30)
