"""The whole measurement as users run it: the Python API, the CLI, the JSON file and the sheet."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import gait_core
from gait_core import CameraSetup, FeaturesFileError, GaitFeatures
from gait_core.pipeline import measure_walk
from gait_core.sheet import SHEET_HEIGHT_PX, SHEET_WIDTH_PX, render_sheet
from tools.synthetic import SyntheticWalker

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "studio_walk"  # a studio render of the real character, with 3-D truth

REQUIRED_KEYS = {
    "schema", "height_m", "width_m", "thickness_m", "gait_period_s", "gait_period_frames",
    "cadence_steps_per_min", "speed_m_per_s", "step_length_m", "stride_length_m",
    "arm_swing_front_left", "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right",
    "leg_phase_asymmetry_frames", "stoop_back_slope_deg", "stoop_back_curvature",
    "walking_direction_side", "key_frames", "fps_side", "fps_front", "frames_used_side",
    "frames_used_front", "camera", "warnings",
}


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "gait_core", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def sample_measurement():
    camera = CameraSetup.load(SAMPLE / "camera.json")
    return measure_walk(side=SAMPLE / "side.mp4", front=SAMPLE / "front.mp4", camera=camera)


@pytest.fixture(scope="module")
def truth():
    return json.loads((SAMPLE / "truth.json").read_text())


def test_api_measures_the_bundled_sample_close_to_its_truth(sample_measurement, truth):
    f = sample_measurement.features
    assert isinstance(f, GaitFeatures)
    assert abs(f.height_m - truth["height_m"]) < 0.01
    assert abs(f.speed_m_per_s - truth["speed_m_per_s"]) / truth["speed_m_per_s"] < 0.02
    assert abs(f.step_length_m - truth["step_length_m"]) / truth["step_length_m"] < 0.03
    assert abs(f.gait_period_frames - truth["period_frames"]) < 0.5
    assert abs(f.cadence_steps_per_min - truth["cadence_steps_per_min"]) < 2.0
    assert f.walking_direction_side == truth["direction"]
    assert f.walking_direction_front == truth["front_direction"]
    assert 0.3 < f.width_m < 0.6 and 0.15 < f.thickness_m < 0.35
    assert f.key_frames["ssp"] and f.key_frames["dsp"]
    assert f.fps_side == f.fps_front == 30.0


def test_the_public_measure_call_returns_features(tmp_path):
    walker = SyntheticWalker(height_m=1.62, speed_m_per_s=1.1, direction="right", n_frames=80)
    walker.write_videos(tmp_path, views=("side",))
    features = gait_core.measure(side=tmp_path / "side.mp4", camera=walker.camera_setup())
    assert abs(features.height_m - 1.62) < 0.015
    assert features.walking_direction_side == "right"
    assert features.width_m is None
    assert any("front" in w and "width" in w for w in features.warnings)


def test_json_round_trip_is_strict_and_complete(sample_measurement, tmp_path):
    path = sample_measurement.features.save(tmp_path / "features.json")
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert REQUIRED_KEYS <= set(data)
    assert data["schema"] == "gait-features/1"
    again = GaitFeatures.load(path)
    assert again.to_dict() == data


@pytest.mark.parametrize("edit, key", [
    (lambda d: d.update(height_m="tall"), "height_m"),
    (lambda d: d.update(speed_m_per_s=-1.0), "speed_m_per_s"),
    (lambda d: d.update(walking_direction_side="up"), "walking_direction_side"),
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d.update(schema="gait-features/0"), "schema"),
    (lambda d: d.update(key_frames={"ssp": [1.5]}), "key_frames"),
])
def test_hand_edited_features_file_names_the_offending_key(sample_measurement, tmp_path, edit, key):
    data = sample_measurement.features.to_dict()
    edit(data)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FeaturesFileError) as error:
        GaitFeatures.load(path)
    assert key in str(error.value) and str(path) in str(error.value)


def test_malformed_features_file_says_where(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"schema": "gait-features/1", "height_m": 1.7,')
    with pytest.raises(FeaturesFileError, match=r"not valid JSON \(line 1"):
        GaitFeatures.load(path)


def test_sheet_shows_the_key_frames_and_values(sample_measurement, tmp_path):
    sheet = render_sheet(sample_measurement)
    assert sheet.shape == (SHEET_HEIGHT_PX, SHEET_WIDTH_PX, 3) and sheet.dtype == np.uint8
    # SSP frames are framed in blue, DSP in red, the swept arm areas are drawn in colour.
    for colour in ((200, 110, 20), (40, 40, 210), (60, 60, 230)):
        assert np.all(sheet == colour, axis=2).sum() > 50, colour
    # Deterministic: the same measurement draws the same pixels.
    assert np.array_equal(sheet, render_sheet(sample_measurement))


def test_cli_writes_features_and_sheet(out_dir):
    out, sheet = out_dir / "features é.json", out_dir / "sheet.png"
    result = run_cli("measure", "--side", SAMPLE / "side.mp4", "--front", SAMPLE / "front.mp4",
                     "--camera", SAMPLE / "camera.json", "--out", out, "--sheet", sheet)
    assert result.returncode == 0, result.stderr
    assert "height 1.78 m" in result.stdout
    data = json.loads(out.read_text())
    assert data["schema"] == "gait-features/1" and abs(data["height_m"] - 1.78) < 0.01
    image = cv2.imread(str(sheet))
    assert image is not None and image.shape == (SHEET_HEIGHT_PX, SHEET_WIDTH_PX, 3)


def test_cli_individual_camera_options_match_camera_json(out_dir):
    out = out_dir / "f.json"
    result = run_cli("measure", "--side", SAMPLE / "side.mp4", "--side-distance-m", 3.5,
                     "--focal-mm", 35, "--sensor-width-mm", 40, "--out", out, "--quiet")
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    # 35 mm on a 40 mm-wide sensor at 640 px = 560 px, the sample's focal length.
    assert data["camera"]["side"]["focal_px"] == pytest.approx(560.0)
    assert abs(data["height_m"] - 1.78) < 0.01
    assert data["width_m"] is None


def test_cli_refuses_to_overwrite_without_force(out_dir):
    out = out_dir / "features.json"
    out.write_text("keep me")
    args = ["measure", "--side", SAMPLE / "side.mp4", "--camera", SAMPLE / "camera.json", "--out", out]
    result = run_cli(*args)
    assert result.returncode == 2
    assert str(out) in result.stderr and "--force" in result.stderr
    assert out.read_text() == "keep me"
    assert run_cli(*args, "--force", "--quiet").returncode == 0
    assert json.loads(out.read_text())["schema"] == "gait-features/1"


@pytest.mark.parametrize("args, expected", [
    (["--side", "missing walk.mp4", "--camera", SAMPLE / "camera.json"], "missing walk.mp4"),
    (["--side", SAMPLE / "side.mp4", "--side-distance-m", "-3", "--focal-px", "560"], "distance_m"),
    (["--side", SAMPLE / "side.mp4", "--side-distance-m", "3.5", "--focal-px", "0"], "focal_px"),
    (["--side", SAMPLE / "side.mp4", "--side-distance-m", "3.5"], "focal length is missing"),
    (["--side", SAMPLE / "side.mp4", "--focal-px", "560"], "--side-distance-m is required"),
    (["--side", SAMPLE, "--camera", SAMPLE / "camera.json"], "folder with no images"),
    (["--side", SAMPLE / "side.mp4", "--camera", SAMPLE / "camera.json", "--key", "purple"], "--key"),
])
def test_cli_bad_input_is_one_line_and_exit_2(out_dir, args, expected):
    result = run_cli("measure", *args, "--out", out_dir / "f.json")
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    assert expected in result.stderr
    assert not (out_dir / "f.json").exists()


def test_cli_refuses_views_of_different_frame_rates(tmp_path):
    side = SyntheticWalker(fps=30.0, n_frames=70)
    side.write_videos(tmp_path / "a", views=("side",))
    front = SyntheticWalker(fps=25.0, n_frames=60)
    front.write_videos(tmp_path / "b", views=("front",))
    result = run_cli("measure", "--side", tmp_path / "a" / "side.mp4", "--front", tmp_path / "b" / "front.mp4",
                     "--camera", tmp_path / "a" / "camera.json", "--out", tmp_path / "f.json")
    assert result.returncode == 2
    assert "30 fps" in result.stderr and "25 fps" in result.stderr and "Traceback" not in result.stderr


def test_cli_too_short_walk_says_how_many_frames(tmp_path):
    walker = SyntheticWalker(n_frames=30)  # under one cycle
    walker.write_videos(tmp_path, views=("side",))
    result = run_cli("measure", "--side", tmp_path / "side.mp4", "--camera", tmp_path / "camera.json",
                     "--out", tmp_path / "f.json")
    assert result.returncode == 2
    assert "side.mp4" in result.stderr and "frames" in result.stderr
