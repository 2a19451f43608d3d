"""The command lines' shared camera options: the studio's numbers when asked for, one clear error otherwise."""
from __future__ import annotations

import io
from pathlib import Path

import pytest

from gait_core import defaults
from gait_core._cli_common import OneLineParser, add_camera_options, camera_from_args, stage_progress
from gait_core.camera import CameraSetup
from gait_core.errors import CameraParameterError, InputFileError

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "studio_walk"


def _args(*argv, studio_default=False):
    parser = OneLineParser(prog="test")
    parser.add_argument("--side", type=Path)
    parser.add_argument("--front", type=Path)
    add_camera_options(parser, studio_default=studio_default)
    return parser.parse_args([str(a) for a in argv])


def test_no_numbers_with_studio_default_is_the_studio_camera():
    camera = camera_from_args(_args("--side", "s.mp4", "--front", "f.mp4"), studio_default=True)
    studio = CameraSetup.studio()
    for view, expected_m in (("side", defaults.STUDIO_SIDE_DISTANCE_M), ("front", defaults.STUDIO_FRONT_DISTANCE_M)):
        assert getattr(camera, view).distance_m == getattr(studio, view).distance_m == expected_m
        assert getattr(camera, view).focal_px == getattr(studio, view).focal_px == defaults.STUDIO_FOCAL_PX
    # A view without a video has no camera; --fps reaches both views.
    only_side = camera_from_args(_args("--side", "s.mp4", "--fps", "25"), studio_default=True)
    assert only_side.front is None and only_side.side.fps == 25.0


def test_the_sample_camera_file_is_the_studio():
    loaded = camera_from_args(_args("--side", "s.mp4", "--camera", SAMPLE / "camera.json"))
    assert loaded.side == CameraSetup.studio(fps=defaults.STUDIO_FPS).side
    assert loaded.front == CameraSetup.studio(fps=defaults.STUDIO_FPS).front


def test_focal_mm_reads_the_side_video_width():
    # 35 mm on a 40 mm sensor across the sample's 640 px: 560 px.
    camera = camera_from_args(_args("--side", SAMPLE / "side.mp4", "--side-distance-m", "3.5",
                                    "--focal-mm", "35", "--sensor-width-mm", "40"))
    assert camera.side.focal_px == pytest.approx(560.0)


@pytest.mark.parametrize("argv, studio_default, message", [
    (("--side", "s.mp4", "--focal-px", "560"), False, "--side-distance-m is required"),
    (("--side", "s.mp4", "--side-distance-m", "3.5"), False, "focal length is missing"),
    (("--side", "s.mp4", "--camera", "c.json", "--front-distance-m", "5"), True, "not both"),
    (("--side", "s.mp4", "--focal-px", "560", "--focal-mm", "35"), True, "not both"),
    (("--side", "s.mp4", "--focal-mm", "35"), True, "--sensor-width-mm"),
    (("--side", "missing.mp4", "--focal-mm", "35", "--sensor-width-mm", "40"), True, "side video not found"),
    (("--side", "s.mp4", "--side-distance-m", "-3"), True, "distance_m"),
])
def test_bad_camera_options_are_one_clear_error(argv, studio_default, message):
    expected = InputFileError if "not found" in message else CameraParameterError
    with pytest.raises(expected, match=message):
        camera_from_args(_args(*argv), studio_default=studio_default)


def test_progress_prints_a_line_per_stage_in_a_log_and_nothing_when_quiet():
    log = io.StringIO()
    progress, done = stage_progress(stream=log)
    for fraction, stage in ((0.0, "side view"), (0.5, "side view"), (1.0, "front view")):
        progress(fraction, stage)
    done()
    assert log.getvalue().splitlines() == ["  side view ...", "  front view ..."]
    quiet = io.StringIO()
    progress, done = stage_progress(quiet=True, stream=quiet)
    progress(0.5, "side view")
    done()
    assert quiet.getvalue() == ""
