"""The BVH reader and walk-angle extraction on the real motion-capture walks in ../shared/data."""
from __future__ import annotations

import numpy as np
import pytest

from blend_assets import bvh
from gait_core.errors import InputFileError

BANDAI_JOINTS = {
    "joint_Root", "Hips", "Spine", "Chest", "Neck", "Head",
    *(f"{j}_{s}" for s in ("L", "R") for j in (
        "Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes")),
}


@pytest.fixture(scope="module")
def normal(bandai_dir):
    path = bandai_dir / "dataset-2_walk_normal_001.bvh"
    if not path.exists():
        pytest.skip(f"real data not available: {path}")
    return bvh.read_bvh(path)


@pytest.mark.realdata
def test_bandai_normal_header(normal):
    assert normal.n_frames == 273
    assert normal.fps == pytest.approx(30.0, abs=1e-3)
    assert len(normal.joints) == 22 and set(normal.joints) == BANDAI_JOINTS
    assert normal.joints[0] == "joint_Root" and normal.parents[0] == -1
    assert all(len(c) == 6 for c in normal.channels)
    assert all(c[3:] == ("Zrotation", "Xrotation", "Yrotation") for c in normal.channels)
    assert normal.motion.shape == (273, 22 * 6)


@pytest.mark.realdata
def test_bandai_normal_positions_are_a_person_walking(normal):
    marks = bvh.gait_landmarks(normal, bvh.BANDAI_LANDMARKS)
    positions = bvh.joint_positions(normal)
    assert positions[..., 2].min() == pytest.approx(0.0, abs=0.02)  # feet on the floor
    assert 0.85 <= np.median(marks["pelvis"][:, 2]) <= 1.0  # hip height of an adult
    left = np.cross([0.0, 0.0, 1.0], bvh.walking_direction(marks))
    assert ((marks["hip.L"] - marks["pelvis"]) @ left).mean() > 0.04  # _L is the left side
    curves, info = bvh.walk_cycle_curves(marks, fps=normal.fps, steady_fraction=0.1)
    assert info["n_cycles"] >= 4
    assert 0.9 <= info["speed_mps"] <= 1.4  # README: ~1.1 m/s
    assert 0.95 <= info["period_s"] <= 1.25
    assert 55.0 <= curves["knee"].max() <= 75.0
    assert abs(curves["trunk_lean"].mean()) < 5.0  # README: ~2 deg


@pytest.mark.realdata
def test_trunk_lean_of_old_walks(bandai_dir, xia_dir):
    elderly = bvh.read_bvh(bandai_dir / "dataset-2_walk_elderly_001.bvh")
    lean = bvh.sagittal_angles_deg(bvh.gait_landmarks(elderly, bvh.BANDAI_LANDMARKS))["trunk_lean"]
    assert lean.mean() == pytest.approx(10.0, abs=3.0)  # README: ~10 deg
    old = bvh.read_bvh(xia_dir / "old_13_000.bvh")
    assert old.fps == pytest.approx(120.0, abs=0.01) and len(old.joints) == 31
    lean = bvh.sagittal_angles_deg(bvh.gait_landmarks(old, bvh.XIA_LANDMARKS))["trunk_lean"]
    assert lean.mean() == pytest.approx(38.0, abs=5.0)  # README: ~38 deg


def test_unreadable_files_are_reported(out_dir):
    with pytest.raises(InputFileError, match="cannot be read"):
        bvh.read_bvh(out_dir / "missing.bvh")
    text_file = out_dir / "notes.bvh"
    text_file.write_text("just some text\n")
    with pytest.raises(InputFileError, match="not a BVH file"):
        bvh.read_bvh(text_file)
    truncated = out_dir / "short.bvh"
    truncated.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\n"
                         "MOTION\nFrames: 3\nFrame Time: 0.0333333\n0 0 0\n1 1 1\n")
    with pytest.raises(InputFileError, match="header says 3 frames"):
        bvh.read_bvh(truncated)


def test_a_small_hierarchy_is_posed_correctly(out_dir):
    path = out_dir / "two_bones.bvh"
    path.write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
        "Zrotation Xrotation Yrotation\n JOINT Knee\n {\n  OFFSET 0 -40 0\n  CHANNELS 3 "
        "Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 -40 0\n  }\n }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n"
        "0 90 0 0 0 0 0 0 0\n"
        "0 90 0 0 90 0 0 0 0\n")
    data = bvh.read_bvh(path)
    assert data.joints == ("Hips", "Knee") and data.fps == pytest.approx(2.0)
    positions = bvh.joint_positions(data)
    # Frame 0: the knee 40 cm below the hips (file Y up -> Z up).
    assert np.allclose(positions[0, 1], [0.0, 0.0, 0.5])
    # Frame 1: hips rotated 90 deg about file X: the knee swings to file -Z, which is +Y here.
    assert np.allclose(positions[1, 1], [0.0, 0.4, 0.9], atol=1e-9)
