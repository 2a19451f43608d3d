"""Camera calibration: a set-up that reads the arm swing differently from the standard models'
studio gets, once calibrated, the character the studio would have given."""
from __future__ import annotations

import json

import pytest

from gait_core import GaitFeatures
from gait_core.calibration import CALIBRATED_FEATURES, CameraCalibration
from gait_core.errors import FeaturesFileError

ARMS = ("arm_swing_front_left", "arm_swing_back_left", "arm_swing_front_right", "arm_swing_back_right")


def _table():
    from addon.services.blend import standard_models

    return standard_models()


def _person_walking(model: str, *, arm_gain: float = 1.0) -> GaitFeatures:
    """Features of a person who walks exactly like a standard motion model on the Basis body,
    filmed by a camera that reads the arm swing ``arm_gain`` times the studio's."""
    table = _table()
    row = dict(table["motion"][model])
    values = {k: row[k] for k in ("height_m", "step_length_m", "stride_length_m", "speed_m_per_s", "gait_period_s",
                                  "cadence_steps_per_min", "stoop_back_slope_deg", "stoop_back_curvature",
                                  "leg_phase_asymmetry_frames")}
    values.update({k: arm_gain * row[k] for k in ARMS})
    body = table["body"]
    values.update({k: sum(body[m][k] for m in body) / len(body) for k in ("width_m", "thickness_m")})
    return GaitFeatures(fps_side=30.0, walking_direction_side="left", **values)


def test_gains_come_from_the_reference_walk_and_refer_a_measurement_back_to_the_studio():
    reference = {k: 100.0 for k in ARMS}
    here = GaitFeatures(**{k: 95.0 for k in ARMS})
    calibration = CameraCalibration.from_walks(here, reference, camera={"distance_m": 3.2, "focal_px": 620.0})
    assert calibration.gains == pytest.approx({k: 0.95 for k in ARMS})
    person = GaitFeatures(height_m=1.7, arm_swing_front_left=190.0, arm_swing_back_right=76.0)
    referred = calibration.refer(person)
    assert referred.arm_swing_front_left == pytest.approx(200.0) and referred.arm_swing_back_right == pytest.approx(80.0)
    assert referred.height_m == 1.7 and referred.arm_swing_back_left is None      # others untouched
    assert referred.details["camera_calibration"]["camera"]["focal_px"] == 620.0
    assert any("camera calibration" in w for w in referred.warnings)
    with pytest.raises(ValueError, match="already"):
        calibration.refer(referred)                                               # never twice
    # A measurement from another side camera is referred, with a warning that names the difference.
    elsewhere = GaitFeatures(arm_swing_front_left=190.0, camera={"side": {"distance_m": 3.5, "focal_px": 620.0}})
    assert any("another side camera (distance_m 3.5 m, calibrated at 3.2)" in w
               for w in calibration.refer(elsewhere).warnings)
    assert not any("another side camera" in w for w in calibration.refer(
        GaitFeatures(camera={"side": {"distance_m": 3.2, "focal_px": 620.0}})).warnings)


def test_a_calibration_file_round_trips_and_bad_files_are_named_with_a_hint(tmp_path):
    calibration = CameraCalibration(gains={k: 0.9 for k in CALIBRATED_FEATURES}, camera={"fps": 25.0},
                                    walks=[{"arm_swing_front_left": 180.0}])
    path = calibration.save(tmp_path / "calibration.json")
    assert CameraCalibration.load(path) == calibration
    with pytest.raises(Exception, match="exists"):
        calibration.save(path)                                                    # not replaced silently
    for name, text, message in (("missing.json", None, "does not exist"),
                                ("broken.json", "{", "cannot be read as JSON"),
                                ("features.json", json.dumps({"schema": "gait-features/1"}), "is not a camera calibration"),
                                ("wild.json", json.dumps({"schema": "gait-camera-calibration/1",
                                                          "gains": {"arm_swing_front_left": 7.0}}), "between 0.5 and 2"),
                                ("height.json", json.dumps({"schema": "gait-camera-calibration/1",
                                                            "gains": {"height_m": 1.0}}), "not a calibrated feature")):
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(FeaturesFileError, match=message) as caught:
            CameraCalibration.load(tmp_path / name)
        assert name in str(caught.value) and "build.py calibrate" in str(caught.value)


def test_a_calibrated_camera_gets_the_character_the_studio_would_give():
    from addon.services.blend import solve_features

    in_studio = solve_features(_person_walking("average"))["motion"]["rates"]
    assert in_studio["average"] > 0.9
    # A camera that reads every arm 12 % low: uncalibrated, the person gets a smaller arm swing.
    low = _person_walking("average", arm_gain=0.88)
    uncalibrated = solve_features(low)["motion"]["rates"]
    assert uncalibrated["arm_swing_small"] > in_studio["arm_swing_small"] + 0.1
    calibration = CameraCalibration(gains={k: 0.88 for k in ARMS})
    result = solve_features(low, calibration=calibration)
    assert result["motion"]["rates"] == pytest.approx(in_studio, abs=0.02)
    assert result["calibration"]["gains"] == calibration.gains
    # Made against another build of the standard models: solved, with a warning to make it again.
    stale = CameraCalibration(gains=calibration.gains, table_sha256="0" * 64)
    warnings = solve_features(low, calibration=stale)["motion"]["warnings"]
    assert "another build of the standard models" in warnings[0] and "build.py calibrate" in warnings[0]
    current = CameraCalibration(gains=calibration.gains, table_sha256=_table()["inputs_sha256"])
    assert not any("another build" in w for w in solve_features(low, calibration=current)["motion"]["warnings"])


def test_the_calibration_copies_the_side_camera_into_the_virtual_studio():
    from gait_core import CameraSetup, ViewCamera
    from gait_core.errors import CameraParameterError

    from blend_assets.factory.calibrate import studio_overrides
    from blend_assets.factory.studio_config import StudioConfig

    camera = CameraSetup(side=ViewCamera(distance_m=3.2, focal_px=620.0, width_px=640, height_px=480,
                                         camera_height_m=0.9, fps=25.0))
    overrides = studio_overrides(camera)
    config = StudioConfig(**overrides)
    assert (config.side_distance_m, config.side_focal_px, config.side_camera_height_m, config.fps) == (3.2, 620.0, 0.9, 25.0)
    # The studio's own camera needs no calibration; any other side camera does.
    from blend_assets.factory.calibrate import is_studio_camera

    assert is_studio_camera(studio_overrides(CameraSetup(side=ViewCamera(distance_m=3.5, focal_px=560.0, fps=30.0))))
    assert not is_studio_camera(overrides)
    with pytest.raises(CameraParameterError, match="even"):
        studio_overrides(CameraSetup(side=ViewCamera(distance_m=3.0, focal_px=500.0, width_px=641, height_px=480)))
    with pytest.raises(CameraParameterError, match="no side camera"):
        studio_overrides(CameraSetup(front=ViewCamera(distance_m=5.0, focal_px=500.0)))


def test_calibrate_renders_the_average_walk_in_a_copy_of_the_camera_and_measures_it(tmp_path):
    """End to end, as ``python3 build.py calibrate`` runs it (one walk, to keep the suite short)."""
    from gait_core import CameraSetup, ViewCamera, measure_walk
    from gait_core.errors import OutputFileError

    from blend_assets.factory import calibrate

    camera = CameraSetup(side=ViewCamera(distance_m=3.2, focal_px=620.0, width_px=640, height_px=480,
                                         camera_height_m=1.0, fps=25.0))
    camera_path = tmp_path / "camera.json"
    camera_path.write_text(json.dumps(camera.to_dict()))
    out = tmp_path / "calibration.json"
    work = tmp_path / "renders"
    lines = []
    result = calibrate.calibrate(camera_path, out=out, walks=1, work_dir=work, log=lines.append)
    assert CameraCalibration.load(out) == result
    assert result.table_sha256 == _table()["inputs_sha256"]
    [side] = list(work.glob("*/motion/average/side.mp4"))
    # The render is the studio with this camera: its camera.json is the one given.
    rendered = CameraSetup.load(side.parent / "camera.json").side
    assert (rendered.distance_m, rendered.focal_px, rendered.fps) == (3.2, 620.0, 25.0)
    assert not (side.parent / "front.mp4").exists()                       # the side view only
    # Each gain is this walk's reading against the table's average row.
    walk = measure_walk(side=side, camera=CameraSetup.load(side.parent / "camera.json")).features
    row = _table()["motion"]["average"]
    for name in ARMS:
        assert result.gains[name] == pytest.approx(getattr(walk, name) / row[name], rel=1e-9)
        assert 0.6 < result.gains[name] < 1.4
    # A second run renders nothing, and an existing calibration is not replaced silently.
    with pytest.raises(OutputFileError, match="exists"):
        calibrate.calibrate(camera_path, out=out, walks=1, work_dir=work, log=lines.append)
    again = []
    assert calibrate.calibrate(camera_path, walks=1, work_dir=work, log=again.append) == result
    assert not any("rendering" in line for line in again) and any("rendering" in line for line in lines)


def test_calibrate_refuses_a_camera_it_cannot_copy_by_name_before_rendering(tmp_path, capsys):
    from blend_assets.factory import calibrate

    camera = tmp_path / "front only.json"
    camera.write_text(json.dumps({"schema": "gait-camera/1", "front": {"distance_m": 5.0, "focal_px": 560.0}}))
    code = calibrate.main(["--camera", str(camera), "--out", str(tmp_path / "c.json"), "--work-dir", str(tmp_path / "w")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {camera}: has no side camera"), lines
    assert not (tmp_path / "w").exists() and not (tmp_path / "c.json").exists()
