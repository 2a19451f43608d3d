"""A user on Blender 4.5 LTS gets the same character as on 5.0.

``character_dump.py`` builds the bundled sample's character through the panel's operators in
this environment (bpy 4.5) and in the main one (bpy 5.0); the two must have the same features
and rates, the same walk length, and bone poses and an evaluated body within a tenth of a
millimetre of each other.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from _lts import ROOT, bpy50_python

DUMP = ROOT / "tests" / "bpy45" / "character_dump.py"
POSE_TOLERANCE_M = 1e-4      # bone positions (and rotation matrix entries, unitless)
MESH_TOLERANCE_M = 1e-4


def _dump(python, out):
    out.mkdir()
    done = subprocess.run([str(python), str(DUMP), str(out)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (path,) = out.glob("character-*.json")
    return json.loads(path.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def characters(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("same character")
    return _dump(sys.executable, tmp / "lts"), _dump(bpy50_python(), tmp / "current")


def test_the_dumps_come_from_45_and_50(characters):
    lts, current = characters
    assert lts["blender"][:2] == [4, 5] and current["blender"][:2] == [5, 0]


def test_same_features_rates_and_walk_length(characters):
    lts, current = characters
    assert lts["features"] == current["features"]
    assert lts["body_rates"] == pytest.approx(current["body_rates"], abs=1e-6)
    assert lts["motion_rates"] == pytest.approx(current["motion_rates"], abs=1e-6)
    assert lts["frame_range"] == current["frame_range"]
    assert lts["period_frames"] == pytest.approx(current["period_frames"], rel=1e-9)
    assert lts["stride_m"] == pytest.approx(current["stride_m"], abs=1e-6)


def test_same_bone_poses_and_body(characters):
    lts, current = characters
    assert lts["poses"].keys() == current["poses"].keys()
    worst = 0.0
    for frame, bones in current["poses"].items():
        assert bones.keys() == lts["poses"][frame].keys()
        for bone, matrix in bones.items():
            worst = max(worst, float(np.abs(np.subtract(matrix, lts["poses"][frame][bone])).max()))
    mesh = max(float(np.abs(np.subtract(current["vertices"][f], lts["vertices"][f])).max())
               for f in current["vertices"])
    print(f"4.5 vs 5.0: bone matrices differ by at most {worst:.2e}, body vertices by {mesh:.2e} m")
    assert worst <= POSE_TOLERANCE_M
    assert mesh <= MESH_TOLERANCE_M
