"""Trunk lean (hip to crown of the side silhouettes) against walkers with a known lean, and its
place in the features file: the synthetic walker leaning 0-30 degrees (within 2 degrees, both
walking directions), a hunched upper back (read between the lower trunk's lean and the
neck's, where the method's back slope reads less), the landmarks on drawn frames, and a
features file written before the field existed still loading."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gait_core import GaitFeatures
from gait_core.analysis import analyse_side
from gait_core.dynamic_features import trunk_lean
from tools.synthetic import SyntheticWalker


@pytest.mark.parametrize("lean_deg, direction", [(0.0, "left"), (10.0, "right"), (20.0, "left"), (30.0, "left")])
def test_trunk_lean_of_a_leaning_walker(lean_deg, direction):
    walker = SyntheticWalker(lean_deg=lean_deg, direction=direction, height_px=200)
    side = analyse_side(walker.volume("side"), walker.side_camera)
    assert side.trunk_lean_deg == pytest.approx(lean_deg, abs=2.0)
    assert side.feature_values()["trunk_lean_deg"] == side.trunk_lean_deg
    # Every frame of the run is used: the arms' swing across the hip rows averages out.
    assert len(side.trunk.frames) == side.frames_used


def test_a_hunched_back_reads_more_lean_than_the_back_line():
    walker = SyntheticWalker(lean_deg=15.0, upper_back_curvature_deg=20.0, height_px=200)
    side = analyse_side(walker.volume("side"), walker.side_camera)
    # The hip-to-neck chord leans ~23 degrees; the neck and head another 10 beyond.
    assert 15.0 + 0.3 * 20.0 < side.trunk_lean_deg < 15.0 + 20.0
    assert side.stoop_back_slope_deg < side.trunk_lean_deg


def test_landmarks_on_drawn_frames():
    frames = np.zeros((2, 128, 88), bool)
    rows = np.arange(128)
    # A body leaning 20 degrees: each row's run 12 px wide, centred on a line through (44, 60).
    centre = 44 + (rows - 60) * np.tan(np.radians(20.0))
    for r in rows:
        c = int(round(centre[r]))
        frames[:, r, c - 6:c + 6] = True
    # An arm held apart in front at the hip rows: a shorter run, not counted.
    frames[:, 55:62, 10:14] = True
    lean = trunk_lean(frames)
    assert lean.lean_deg == pytest.approx(20.0, abs=1.0)
    assert len(lean.per_frame_deg) == 2 and lean.hip_row > lean.head_row
    assert trunk_lean(np.zeros((2, 128, 88), bool)).lean_deg is None


def test_a_features_file_without_trunk_lean_still_loads(tmp_path):
    data = GaitFeatures(height_m=1.7, trunk_lean_deg=4.5).to_dict()
    assert data["trunk_lean_deg"] == 4.5 and data["schema"] == "gait-features/1"
    del data["trunk_lean_deg"]
    path = tmp_path / "old.features.json"
    path.write_text(json.dumps(data))
    old = GaitFeatures.load(path)
    assert old.trunk_lean_deg is None and old.height_m == 1.7
