"""Plausibility warnings end to end: the synthetic walker's colour frames, spoiled the ways a
real room spoils them, go through the whole measurement (chroma key, GSV, analysis) and the
features say what looks wrong, on the command line's summary and in the file: a silhouette
cut at the waist (the upper body lost against the background), a second person crossing, a
bag at the hip.  The unspoiled walk gets no such warning.  The feature checks on their own:
a height outside a human range for the camera, a step out of proportion to the height."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core import CameraSetup, GaitFeatures
from gait_core.pipeline import measure_walk
from gait_core.plausibility import PREFIX, check_features, head_over_shoulders
from gait_core.sheet import render_sheet
from tools.synthetic import CHROMA_GREEN_BGR, SyntheticWalker

WALKER = SyntheticWalker()


@pytest.fixture(scope="module")
def walk():
    """The walker's side view: coverage and colour frames (about 6 s to draw)."""
    return WALKER.render("side")


def _measure(frames):
    return measure_walk(side=frames, camera=CameraSetup(side=WALKER.side_camera), fps=WALKER.fps)


def _implausible(features) -> list[str]:
    return [w for w in features.warnings if w.startswith(PREFIX)]


def test_a_whole_walker_gets_no_plausibility_warning(walk):
    _alpha, bgr = walk
    result = _measure(bgr)
    assert _implausible(result.features) == []
    assert result.features.trunk_lean_deg == pytest.approx(WALKER.lean_deg, abs=3.0)


def test_a_silhouette_cut_at_the_waist_is_named(walk, tmp_path):
    _alpha, bgr = walk
    cam = WALKER.side_camera
    # Above the hips (0.53 H) nothing is segmented: as a light shirt against a light wall.
    hip_row = int(cam.height_px / 2 + cam.focal_px * (cam.camera_height_m - 0.53 * WALKER.height_m) / cam.distance_m)
    cut = bgr.copy()
    cut[:, :hip_row] = CHROMA_GREEN_BGR
    result = _measure(cut)
    warnings = _implausible(result.features)
    assert any("no head over shoulders" in w and "cut at the waist" in w for w in warnings), warnings
    assert any(w.startswith(f"{PREFIX}height 0.9") and "1.0–2.3 m" in w for w in warnings), warnings
    # First in the warnings (the add-on's panel shows the first three), on the command
    # line's summary, and in the features file.
    assert result.features.warnings[:len(warnings)] == warnings
    assert "no head over shoulders" in result.summary()
    # On the sheet: the warning in red under the table (implausible first).
    table = render_sheet(result)[590:, 1060:]
    assert (np.abs(table.astype(int) - (40, 40, 210)).sum(axis=2) < 60).sum() > 200
    path = result.features.save(tmp_path / "cut.features.json")
    assert _implausible(GaitFeatures.load(path)) == warnings


def test_a_second_person_crossing_is_named(walk):
    _alpha, bgr = walk
    other_alpha, other_bgr = SyntheticWalker(direction="right", height_m=1.6).render("side")
    both = bgr.copy()
    mask = other_alpha > 0.5
    both[mask] = other_bgr[mask]
    warnings = _implausible(_measure(both).features)
    assert any("area jumps" in w and "second person" in w for w in warnings), warnings


def test_a_bag_at_the_hip_is_named(walk):
    alpha, bgr = walk
    bag = bgr.copy()
    for n in range(len(bgr)):
        rows, cols = np.nonzero(alpha[n] > 0.5)
        if len(rows) == 0:
            continue
        top, height = rows.min(), rows.max() - rows.min()
        hip = cols[(rows > top + 0.40 * height) & (rows < top + 0.45 * height)]
        centre = np.median(hip)
        # Walking left, the back is to the right: a dark bag hanging there from 0.42 to 0.65 H.
        bag[n, int(top + 0.42 * height):int(top + 0.65 * height),
            int(centre + 0.05 * height):int(centre + 0.21 * height)] = (20, 20, 20)
    result = _measure(bag)
    warnings = _implausible(result.features)
    assert any("something at the back (a bag" in w for w in warnings), warnings
    # The bag does not make the person taller: the posture ratio takes the trunk's lean.
    assert result.features.height_m == pytest.approx(WALKER.height_m, rel=0.03)


def test_feature_checks_name_the_camera_and_the_proportion():
    values = {"height_m": 0.9, "step_length_m": 0.4}
    camera = CameraSetup(side=WALKER.side_camera).to_dict()
    (height,) = check_features(values, camera=camera)
    assert "height 0.90 m" in height and "3.5 m from the walking line, 560 px" in height
    (step,) = check_features({"height_m": 1.7, "step_length_m": 1.4})
    assert step.startswith(f"{PREFIX}step length 1.40 m") and "0.82 of the height" in step
    assert check_features({"height_m": 1.7, "step_length_m": 0.7, "width_m": 0.45, "thickness_m": 0.25,
                           "stoop_back_slope_deg": 5.0, "trunk_lean_deg": 3.0}) == []
    # A hunched back reads a back line flatter than the trunk: not implausible.
    assert check_features({"stoop_back_slope_deg": 10.0, "trunk_lean_deg": 28.0}) == []


def test_head_over_shoulders_on_drawn_frames():
    person = np.zeros((3, 128, 88), bool)
    person[:, 0:16, 38:52] = True          # head 14 px wide
    person[:, 16:20, 41:49] = True         # neck
    person[:, 20:70, 32:58] = True         # trunk 26 px
    person[:, 70:128, 36:54] = True        # legs
    assert head_over_shoulders(person) is None
    # A slim body seen from the side: its chest as deep as its head, a whole person still.
    slim = person.copy()
    slim[:, 20:70] = False
    slim[:, 20:70, 38:52] = True
    assert head_over_shoulders(slim) is None
    # From the front the shoulders must be clearly wider than the head.
    assert "no head over shoulders" in head_over_shoulders(slim, view="front")
    legs = np.zeros((3, 128, 88), bool)
    legs[:, 0:40, 24:64] = True            # a pelvis at the top
    legs[:, 40:128, 28:60] = True
    assert "no head over shoulders" in head_over_shoulders(legs)
