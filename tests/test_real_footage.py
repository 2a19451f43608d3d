"""Real CASIA-B footage of three people (../shared/data/casia_b_090): subject 001's bag walk
gives its normal walks' height and period within 3 %, and its coat walk the height (its
period is 4-6 % shorter by its own steps too: it walked faster); the bag is named in the
warnings; subjects 003 and 004, who have no empty-room clip, are segmented from a background
estimated from their own walk as whole people of a human height; the normal walks lean
their trunks alike and carry no plausibility warning."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core import CameraSetup, ViewCamera
from gait_core.pipeline import measure_walk
from gait_core.plausibility import PREFIX

CAMERA = CameraSetup(side=ViewCamera(distance_m=4.0, focal_px=300.0))   # CASIA-B has no calibration


def _measure(casia_dir, name, *, empty_room=True):
    background = casia_dir / "001-bkgrd-090.avi" if empty_room else None
    return measure_walk(side=casia_dir / f"{name}-090.avi", camera=CAMERA, side_background=background, key="none")


def _implausible(result):
    return [w for w in result.features.warnings if w.startswith(PREFIX)]


@pytest.fixture(scope="module")
def normal(casia_dir):
    return [_measure(casia_dir, f"001-nm-{k:02d}") for k in (1, 3, 5)]


def _mean(results, name):
    return float(np.mean([getattr(r.features, name) for r in results]))


def test_normal_walks_are_plausible_and_lean_alike(normal):
    for result in normal:
        assert _implausible(result) == [], result.features.warnings
    leans = [r.features.trunk_lean_deg for r in normal]
    assert all(-2.0 < lean < 8.0 for lean in leans) and np.ptp(leans) < 3.0, leans


def test_a_bag_keeps_height_and_period_and_is_named(casia_dir, normal):
    bag = _measure(casia_dir, "001-bg-01")
    assert bag.features.height_m == pytest.approx(_mean(normal, "height_m"), rel=0.03)
    assert bag.features.gait_period_frames == pytest.approx(_mean(normal, "gait_period_frames"), rel=0.03)
    assert any("something at the back (a bag" in w for w in _implausible(bag)), bag.features.warnings


def test_a_coat_keeps_the_height(casia_dir, normal):
    coat = _measure(casia_dir, "001-cl-01")
    assert coat.features.height_m == pytest.approx(_mean(normal, "height_m"), rel=0.03)
    assert _implausible(coat) == []


@pytest.mark.parametrize("name", ["003-nm-01", "004-nm-01"])
def test_people_without_an_empty_room_clip_are_whole(casia_dir, name):
    result = _measure(casia_dir, name, empty_room=False)
    f = result.features
    assert _implausible(result) == [], f.warnings
    # A whole person of a human height for the assumed camera (001 reads 1.93 m with it).
    assert 1.5 < f.height_m < 2.0
    assert 0.3 < f.step_length_m / f.height_m < 0.5
    assert 20 < f.gait_period_frames < 28
