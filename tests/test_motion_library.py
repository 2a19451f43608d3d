"""A studio's own motion capture as motion models: build a library, solve over it, walk it.

Real bpy, Blender's own BVH importer, the real studio and measurement, on two shared Bandai
walks (one studio walk each, side camera only, to keep it short); skipped without
``../shared/data``.
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import gait_core
from gait_core.blend import load_standard_models, merge_motion_library, read_motion_library
from gait_core.errors import FeaturesFileError, GaitInputError, InputFileError

from blend_assets import gait_kinematics as gk
from blend_assets import motion_library as ml

WALKS = ("dataset-2_walk_normal_001.bvh", "dataset-2_walk_elderly_001.bvh")
NAMES = ("bandai_normal", "bandai_elderly")


def _person(features, **body):
    data = dict(features)
    data.update(schema="gait-features/1", height_m=1.70, width_m=0.42, thickness_m=0.26, **body)
    return data


@pytest.fixture(scope="module", autouse=True)
def _library_motions_unregistered_afterwards():
    """Loading a library registers its motions with the walk mixer for the whole process: the
    tests after these must not inherit them (a spec lists every registered motion, at 0, and
    the built-in mixer refuses names it does not know; see the closing note of session 17)."""
    yield
    ml._REGISTERED.clear()


# ----- the solve over a library (no bpy) ------------------------------------------------------
@pytest.fixture(scope="module")
def table():
    return load_standard_models()


def _fake_library(table):
    """Three library motions measured like three of the built-in ones."""
    return {"schema": ml.MOTION_LIBRARY_SCHEMA, "name": "fake",
            "models": {f"lib_{n}": {"features": dict(table["motion"][n])}
                       for n in ("arm_swing_large", "stoop_small", "average")}}


def test_solve_over_a_library_alone_uses_its_models_only(table):
    merged = merge_motion_library(table, _fake_library(table), alone=True)
    rates = gait_core.solve_person(_person(table["motion"]["arm_swing_large"]), merged)
    assert list(rates.motion.rates) == ["lib_arm_swing_large", "lib_stoop_small", "lib_average"]
    assert sum(rates.motion.rates.values()) == pytest.approx(1.0)
    assert rates.motion.rates["lib_arm_swing_large"] > 0.9
    data = rates.to_dict()
    assert data["motion_models"] == list(rates.motion.rates)
    assert data["motion_library"]["name"] == "fake" and data["motion_library"]["alone"] is True
    again = gait_core.BlendRates.from_dict(json.loads(rates.to_json()))
    assert again.motion_library == rates.motion_library and again.motion_models == rates.motion_models


def test_solve_beside_the_built_in_seven_lists_all_models(table):
    merged = merge_motion_library(table, _fake_library(table))
    rates = gait_core.solve_person(_person(table["motion"]["average"]), merged)
    assert list(rates.motion.rates)[:7] == list(gait_core.defaults.MOTION_MODELS)
    assert len(rates.motion.rates) == 10
    assert sum(rates.motion.rates.values()) == pytest.approx(1.0)
    # The built-in solve is unchanged by the merge machinery.
    plain = gait_core.solve_person(_person(table["motion"]["average"]), table)
    assert list(plain.motion.rates) == list(gait_core.defaults.MOTION_MODELS)
    assert "motion_library" not in plain.to_dict()


def test_a_library_of_the_wrong_schema_is_one_error_naming_the_file(tmp_path, table):
    bad = tmp_path / "not_a_library.json"
    bad.write_text(json.dumps({"schema": "gait-standard-models/1", "models": {}}))
    with pytest.raises(FeaturesFileError, match="not_a_library.json.*gait-motion-library/1"):
        ml.load_motion_library(bad)
    with pytest.raises(FeaturesFileError, match="not_a_library.json"):
        merge_motion_library(table, bad)
    clash = tmp_path / "clash.json"
    clash.write_text(json.dumps({"schema": ml.MOTION_LIBRARY_SCHEMA,
                                 "models": {"average": {"features": dict(table["motion"]["average"])}}}))
    with pytest.raises(FeaturesFileError, match="clash.json.*'average'"):
        read_motion_library(clash)


# ----- building a library with Blender --------------------------------------------------------
@pytest.fixture(scope="module")
def library_file(bandai_dir, tmp_path_factory):
    import bpy

    from blend_assets.factory import motion_library as fml

    bpy.ops.wm.read_factory_settings(use_empty=True)
    out = tmp_path_factory.mktemp("library") / "studio.json"
    fml.build_library([bandai_dir / w for w in WALKS], out, names=NAMES, walks=1,
                      work_dir=out.parent / "renders", progress=lambda *_: None)
    yield out
    shutil.rmtree(out.parent / "renders", ignore_errors=True)


def test_the_library_file_holds_each_walk_cycle_and_its_measured_features(library_file):
    data = json.loads(library_file.read_text())
    assert data["schema"] == "gait-motion-library/1"
    assert list(data["models"]) == list(NAMES)
    library = ml.load_motion_library(library_file)
    for name in NAMES:
        motion = library.motions[name]
        features = motion.features
        assert 0.8 <= features["gait_period_s"] <= 1.4, name        # the capture's own period
        assert features["step_length_m"] > 0.3 and features["arm_swing_front_left"] > 0
        assert motion.info["source"] in WALKS
    normal, elderly = (library.motions[n] for n in NAMES)
    # The elderly walk steps shorter and leans more than the normal one, as captured.
    assert elderly.features["step_length_m"] < 0.85 * normal.features["step_length_m"]
    assert elderly.features["stoop_back_slope_deg"] > normal.features["stoop_back_slope_deg"]


def test_library_cycles_start_at_the_right_heel_strike_like_the_built_in_walks(library_file):
    from blend_assets import bvh as bvh_module

    library = ml.load_motion_library(library_file)

    def strike_phase(cycle):
        frames = np.arange(0, 3 * 64)
        rot, root, hips = cycle.sample(frames, period_frames=64)
        heads, tails, _ = gk.forward_kinematics(rot, root_m=root, hips_m=hips)
        strikes = bvh_module.right_heel_strikes(gk.landmarks(heads, tails), fps=60.0, forward=np.array([0, -1.0, 0]))
        return float(np.median((strikes / 64 + 0.5) % 1.0 - 0.5))

    built_in = strike_phase(gk.walk_cycle("average"))
    for name in NAMES:
        assert strike_phase(library.motions[name]) == pytest.approx(built_in, abs=0.02), name


def test_library_cycles_keep_the_feet_planted_and_on_the_floor(library_file):
    library = ml.load_motion_library(library_file)
    for name in NAMES:
        rot, root, hips = library.motions[name].sample(np.arange(0, 2 * 64), period_frames=64)
        heads, _tails, world = gk.forward_kinematics(rot, root_m=root, hips_m=hips)
        soles = gk.contact_points(heads, world)
        assert gk.foot_skate_m(soles) < 0.02, name                      # the retargeted walk's ~1 cm
        assert np.abs(soles[..., 2].min(axis=1)).max() < 0.002, name     # a foot on the floor, none below


def test_solve_a_person_over_the_library_alone_and_beside_the_built_in_seven(library_file, table):
    library = ml.load_motion_library(library_file)
    person = _person(library.motions["bandai_elderly"].features)
    alone = gait_core.solve_person(person, merge_motion_library(table, library_file, alone=True))
    assert list(alone.motion.rates) == list(NAMES)
    assert sum(alone.motion.rates.values()) == pytest.approx(1.0)
    assert alone.motion.rates["bandai_elderly"] > 0.8
    beside = gait_core.solve_person(person, merge_motion_library(table, library_file))
    assert list(beside.motion.rates) == [*gait_core.defaults.MOTION_MODELS, *NAMES]
    assert sum(beside.motion.rates.values()) == pytest.approx(1.0)
    assert beside.to_dict()["motion_library"]["models"] == list(NAMES)


def _walk_checks(rig, action, *, cycles):
    from blend_assets import motion

    period = float(action["gait_period_frames"])
    frames = np.arange(0, cycles * period + 1)
    samples = motion.sample_action(rig, action, frames)
    root = samples["root"]
    travel = root[-1] - root[0]
    # Walks toward -Y about a stride per cycle, on the line.
    assert -travel[1] == pytest.approx(cycles * float(action["gait_stride_m"]), rel=0.05)
    assert abs(travel[0]) < 0.05
    # The feet alternate: each is the lower one about half of the time, in turns.
    left = np.minimum(samples["heel.L"][:, 2], samples["ball.L"][:, 2])
    right = np.minimum(samples["heel.R"][:, 2], samples["ball.R"][:, 2])
    lower_left = left < right
    assert 0.3 < lower_left.mean() < 0.7
    assert np.count_nonzero(np.diff(lower_left.astype(int))) >= 2 * cycles - 1
    # And touch the floor: the lowest sole point stays near it.
    assert np.abs(np.minimum(left, right)).max() < 0.03


def test_a_character_built_from_a_library_motion_walks(library_file):
    import bpy

    from blend_assets import character, motion

    bpy.ops.wm.read_factory_settings(use_empty=True)
    rig, _body = character.build_character()
    names = ml.register_motion_library(library_file)
    assert names == list(NAMES)
    actions = ml.create_library_actions(rig, library_file)
    assert set(actions) == set(NAMES) and actions["bandai_normal"].name == "gait.bandai_normal"
    _walk_checks(rig, actions["bandai_normal"], cycles=1)
    # The mixer blends a library motion beside a built-in one (as a solve's rates name them).
    mixed = motion.mix_walk_actions(rig, {**{m: 0.0 for m in gait_core.defaults.MOTION_MODELS},
                                          "average": 0.5, "bandai_elderly": 0.5}, name="gait.mix", cycles=3)
    _walk_checks(rig, mixed, cycles=3)


def test_a_bvh_that_is_not_a_walk_is_one_error_naming_the_file(bandai_dir, tmp_path):
    import bpy

    from blend_assets.factory import motion_library as fml

    text = (bandai_dir / WALKS[0]).read_text()
    head, _, motion = text.partition("MOTION")
    lines = motion.strip().splitlines()
    # The actor standing: the first frame held for 4 s.
    standing = tmp_path / "standing.bvh"
    standing.write_text(head + "MOTION\nFrames: 120\n" + lines[1] + "\n" + (lines[2] + "\n") * 120)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with pytest.raises(InputFileError, match="standing.bvh.*not a walk"):
        fml.build_library([standing], tmp_path / "lib.json", walks=1, progress=lambda *_: None)
    assert not (tmp_path / "lib.json").exists()
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n")
    with pytest.raises(GaitInputError, match="broken.bvh"):
        fml.build_library([broken], tmp_path / "lib.json", walks=1, progress=lambda *_: None)


def test_the_add_on_loads_a_library_solves_over_it_and_builds_its_walk(library_file, tmp_path):
    import bpy

    import addon
    from addon.services import library as library_service

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    try:
        scene = bpy.context.scene
        settings = scene.gait_character
        library = ml.load_motion_library(library_file)
        person = tmp_path / "ada.features.json"
        person.write_text(json.dumps(_person(library.motions["bandai_elderly"].features)))
        assert bpy.ops.gait_character.load_features(filepath=str(person)) == {'FINISHED'}
        assert bpy.ops.gait_character.load_motion_library(filepath=str(library_file), alone=True) == {'FINISHED'}
        assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
        result = json.loads(settings.blend_json)
        assert result["motion_models"] == list(NAMES) and result["motion_library"]["alone"] is True
        assert sum(result["motion"]["rates"].values()) == pytest.approx(1.0)
        assert "bandai_elderly" in library_service.models_summary(settings.blend_json)
        # The Blend Rates panel says which library models the solve used.
        from types import SimpleNamespace

        from addon import panels

        labels = []

        class _Recorder:
            def label(self, **kwargs):
                labels.append(kwargs.get("text", ""))

            def __getattr__(self, name):
                return lambda *args, **kwargs: self

        panels.GAIT_CHARACTER_PT_blend_rates.draw(SimpleNamespace(layout=_Recorder()), bpy.context)
        assert any("Motion library studio (alone)" in text and "bandai_elderly" in text for text in labels), labels
        assert bpy.ops.gait_character.build_character() == {'FINISHED'}
        rig = settings.character_rig
        action = rig.animation_data.action
        assert json.loads(action["gait_rates_json"]).get("bandai_elderly", 0) > 0.5
        _walk_checks(rig, action, cycles=2)
        # A file that is not a library: one error naming it; the loaded library is kept.
        bad = tmp_path / "rates.json"
        bad.write_text(settings.blend_json)
        with pytest.raises(RuntimeError, match="rates.json.*gait-motion-library/1"):
            bpy.ops.gait_character.load_motion_library(filepath=str(bad))
        assert library_service.library_path(scene) == str(library_file)
    finally:
        addon.unregister()
        bpy.ops.wm.read_homefile(use_factory_startup=True)


def test_an_fbx_walk_imports_through_blenders_fbx_importer_like_its_bvh(bandai_dir, tmp_path):
    import bpy

    from blend_assets.factory import motion_library as fml

    bpy.ops.wm.read_factory_settings(use_empty=True)
    from_bvh = fml.retarget_file(bandai_dir / WALKS[0])
    # The same take as an FBX file (Blender's exporter: other bone axes, baked keys).
    bpy.ops.import_anim.bvh(filepath=str(bandai_dir / WALKS[0]), update_scene_fps=True, update_scene_duration=True)
    fbx = tmp_path / "normal.fbx"
    bpy.ops.export_scene.fbx(filepath=str(fbx), bake_anim=True, add_leaf_bones=False)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    from_fbx = fml.retarget_file(fbx)
    assert from_fbx.info["source"] == "normal.fbx"
    assert from_fbx.period_s == pytest.approx(from_bvh.period_s, rel=0.01)
    assert from_fbx.stride_m == pytest.approx(from_bvh.stride_m, rel=0.01)
    assert not [o for o in bpy.data.objects]     # the imported take is removed again


def test_the_build_command_reports_a_bad_walk_in_one_line(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    bad = tmp_path / "notes.bvh"
    bad.write_text("this is not motion capture\n")
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-m", "blend_assets.factory.motion_library", "build", str(bad),
                           "--out", str(tmp_path / "lib.json")], cwd=root, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and str(bad) in errors[0] and "Traceback" not in done.stderr
    assert not (tmp_path / "lib.json").exists()
