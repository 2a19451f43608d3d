"""The committed standard-model assets: ``blend_assets/standard_models.json`` and the character .blend.

These read the real generated files (built by ``python3 build.py assets``).  Only the slow
test renders (one model, ~1-2 min), to check that the build is deterministic.
"""
from __future__ import annotations

import json
import math

import pytest

from blend_assets.factory import build
from gait_core.blend import (BODY_FEATURES, BODY_MODELS, MOTION_MODELS, body_blend_rates,
                             motion_blend_rates)
from gait_core.camera import CameraSetup
from gait_core.features import GaitFeatures

REBUILD = "run `python3 build.py assets` and commit blend_assets/standard_models.json and the .blend"


@pytest.fixture(scope="module")
def table() -> dict:
    if not build.JSON_PATH.is_file():
        pytest.fail(f"{build.JSON_PATH} is missing; {REBUILD}")
    return json.loads(build.JSON_PATH.read_text(encoding="utf-8"))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _arm_swing_sum(features: dict) -> float:
    return sum(features[f"arm_swing_{part}_{side}"] for part in ("front", "back") for side in ("left", "right"))


# ---------------------------------------------------------------------------------- the table

def test_table_has_every_model_and_feature(table):
    assert table["schema"] == build.SCHEMA
    assert sorted(table["body"]) == sorted(BODY_MODELS)
    assert sorted(table["motion"]) == sorted(MOTION_MODELS)
    for kind, models, keys in (("body", BODY_MODELS, BODY_FEATURES), ("motion", MOTION_MODELS, build.MOTION_TABLE_KEYS)):
        for model in models:
            entry = table[kind][model]
            assert sorted(entry) == sorted(keys), f"{kind}/{model}"
            bad = {k: v for k, v in entry.items() if not _is_number(v)}
            assert not bad, f"{kind}/{model} has non-numeric features {bad}"
            # the full measurement is kept and validates as a features file
            measured = GaitFeatures.from_dict(table["measured"][kind][model], source=f"{kind}/{model}")
            assert all(getattr(measured, k) == v for k, v in entry.items())
            assert table["truth"][kind][model]["schema"] == "gait-studio-truth/1"
    # The measured mixes and the body models' leaning walks, complete too.
    assert sorted(table["motion_mix"]) == sorted(build.mix_name(pair) for pair in build.MOTION_MIXES)
    for name, entry in table["motion_mix"].items():
        assert sorted(entry) == sorted((*build.MOTION_TABLE_KEYS, "rates")), name
        assert entry["rates"] == {model: 0.5 for model in name.split("+")}
        assert all(_is_number(entry[k]) for k in build.MOTION_TABLE_KEYS), name
    assert sorted(table["measured"]["body_lean"]) == sorted(BODY_MODELS)
    camera = CameraSetup.from_dict(table["camera"])
    assert (camera.side.width_px, camera.side.height_px, camera.side.fps) == (640, 480, 30.0)
    assert set(table["versions"]) == {"blender", "gait_core"}
    assert table["build_seconds"] > 0


def test_every_measured_mix_walking_by_is_solved_back_to_its_two_models(table):
    # The pairs a blend can use: every one measured, and a walk that reads like a mix gets it.
    assert len(build.MOTION_MIXES) == 18
    for name, entry in table["motion_mix"].items():
        walk = {key: value for key, value in entry.items() if key != "rates"}
        result = motion_blend_rates(table, walk)
        rates = {model: rate for model, rate in result.rates.items() if rate > 1e-4}
        assert rates == pytest.approx(entry["rates"], abs=1e-3), name
        assert result.residual < 1e-6, name


def test_each_model_is_the_mean_of_its_walks_started_apart(table):
    for kind in ("body", "motion", "motion_mix", "body_lean"):
        for model, walks in table["measured_walks"][kind].items():
            assert len(walks) == build.WALKS, f"{kind}/{model}"
            for key in ("height_m", "arm_swing_front_left", "stoop_back_slope_deg"):
                mean = sum(w[key] for w in walks) / len(walks)
                assert table["measured"][kind][model][key] == pytest.approx(mean), f"{kind}/{model} {key}"
            # Started a third of a stride apart, the walks are not copies of one another.
            assert len({w["arm_swing_front_left"] for w in walks}) == len(walks), f"{kind}/{model}"


def test_every_model_walks_three_times_and_named_models_keep_their_walks():
    jobs = build.model_jobs()
    bases = len(BODY_MODELS) * 2 + len(MOTION_MODELS) + len(build.MOTION_MIXES)
    assert len(jobs) == build.WALKS * bases
    assert len({job.key for job in jobs}) == len(jobs)
    walks = [job for job in jobs if job.kind == "motion" and job.model == "average"]
    assert [(job.key, job.start_offset_strides) for job in walks] == [
        ("motion/average", 0.0), ("motion/average.walk2", 1 / 3), ("motion/average.walk3", 2 / 3)]
    # Walk 1 describes itself as before the walks existed (its cached render stays valid).
    assert set(walks[0].to_dict()) == {"kind", "model", "body_rates", "action", "fit_to_body"}
    picked = build.model_jobs(["tall_large", "body_lean/tall_large", "average+stoop_large"])
    assert sorted({(job.kind, job.model) for job in picked}) == [
        ("body", "tall_large"), ("body_lean", "tall_large"), ("motion_mix", "average+stoop_large")]
    assert len(picked) == 3 * build.WALKS
    with pytest.raises(build.StandardModelError, match="unknown standard model 'moonwalk'"):
        build.model_jobs(["moonwalk"])


def test_table_is_up_to_date_with_its_generator(table):
    """CI fails when a generator or the measurement changed without rebuilding the assets."""
    frames_margin = table["inputs"]["build"]["frames_margin"]
    current = build.input_fingerprints(frames_margin=frames_margin)
    if current["versions"].get("bpy") == "not installed":
        pytest.skip("bpy is not installed: the Blender version cannot be compared")
    if build.inputs_digest(frames_margin=frames_margin) == table["inputs_sha256"]:
        return
    changed = build.changed_inputs(table["inputs"], current)
    pytest.fail(f"standard_models.json is out of date (changed: {', '.join(changed) or 'unknown'}); {REBUILD}")


def test_a_docstring_or_comment_change_needs_no_rebuild(tmp_path):
    """Rewording prose leaves the table current; changing code does not."""
    source = tmp_path / "module.py"
    source.write_text('"""Old words."""\n\ndef f(x):\n    """Old."""\n    return x + 1  # why\n')
    before = build._source_bytes(source)
    source.write_text('"""New, longer words."""\n\ndef f(x):\n    """New."""\n    # a comment\n    return x + 1\n')
    assert build._source_bytes(source) == before
    source.write_text('"""New, longer words."""\n\ndef f(x):\n    return x + 2\n')
    assert build._source_bytes(source) != before


# ------------------------------------------------------------------------- ordered as designed

def test_body_models_order_as_designed(table):
    body = table["body"]
    for size in ("large", "small"):
        assert body[f"tall_{size}"]["height_m"] > body[f"short_{size}"]["height_m"], size
    for height in ("tall", "short"):
        for feature in ("width_m", "thickness_m"):
            assert body[f"{height}_large"][feature] > body[f"{height}_small"][feature], (height, feature)


def test_motion_models_order_as_designed(table):
    motion = table["motion"]

    def ordered(feature, get):
        large, mid, small = (get(motion[m]) for m in (f"{feature}_large", "average", f"{feature}_small"))
        assert large > mid > small, f"{feature}: large {large:.4g}, average {mid:.4g}, small {small:.4g}"

    ordered("arm_swing", _arm_swing_sum)
    ordered("stoop", lambda f: f["stoop_back_slope_deg"])
    ordered("stride", lambda f: f["step_length_m"])


# -------------------------------------------------------------- the studio measures back right

def test_average_model_measures_back_to_its_truth(table):
    features = table["motion"]["average"]
    truth = table["truth"]["motion"]["average"]
    mesh = table["mesh"]["motion"]["average"]
    assert abs(truth["height_m"] - mesh["height_m"]) < 1e-3        # the truth is the mesh's
    assert abs(features["height_m"] - mesh["height_m"]) < 0.01, (features["height_m"], mesh["height_m"])
    assert abs(features["speed_m_per_s"] / truth["speed_m_per_s"] - 1.0) < 0.02, \
        (features["speed_m_per_s"], truth["speed_m_per_s"])


# ---------------------------------------------------------------------- usable by the solver

def test_solver_recovers_a_model_from_its_own_features(table):
    body = body_blend_rates(table, table["measured"]["body"]["tall_large"])
    assert body.rates["tall_large"] == pytest.approx(1.0, abs=1e-6), body.rates
    motion = motion_blend_rates(table, table["measured"]["motion"]["stoop_large"])
    assert motion.rates["stoop_large"] == pytest.approx(1.0, abs=1e-6), motion.rates


def test_each_body_models_own_average_walk_keeps_its_arm_swing_once_referred(table):
    # The body models walk the average motion; their bodies hide more or less of the arms
    # than the motion models' body.  Referred to that body, the solve finds no arm-swing change.
    for name in BODY_MODELS:
        walk = table["measured"]["body"][name]
        plain = motion_blend_rates(table, walk)
        referred = motion_blend_rates(table, walk, body_rates={name: 1.0})
        arm_models = ("arm_swing_large", "arm_swing_small")
        # (A little of an arm model may come with a measured mix that has it.)
        assert sum(referred.rates[m] for m in arm_models) <= 0.1, (name, referred.rates)
        assert referred.reconstructed["arm_swing"] == pytest.approx(referred.measured["arm_swing"], rel=0.01)
        # The blend swings its arms as the average model does, which unreferred it did not.
        average = _arm_swing_sum(table["motion"]["average"]) / 2
        assert referred.measured["arm_swing"] == pytest.approx(average, rel=0.03), (name, referred.measured)
        assert abs(plain.measured["arm_swing"] - average) > abs(referred.measured["arm_swing"] - average), name


def test_incomplete_table_fails_naming_model_and_feature(table):
    results = []
    for kind, models in (("body", BODY_MODELS), ("motion", MOTION_MODELS)):
        for model in models:
            results.append({"job": {"kind": kind, "model": model}, "dir": f"build_tmp/assets/{kind}/{model}",
                            "features": dict(table["measured"][kind][model]), "truth": {}, "mesh": {},
                            "camera": table["camera"]})
    results[-1]["features"]["stoop_back_curvature"] = None
    with pytest.raises(build.StandardModelError, match=r"motion model 'stride_small': stoop_back_curvature"):
        build.assemble_table(results, inputs={}, versions={}, build_seconds=1.0)


def test_build_skips_when_up_to_date(table, capsys):
    if build.inputs_digest(frames_margin=table["inputs"]["build"]["frames_margin"]) != table["inputs_sha256"]:
        pytest.skip("the table is out of date (see test_table_is_up_to_date_with_its_generator)")
    assert build.main(["--frames-margin", str(table["inputs"]["build"]["frames_margin"])]) == 0
    assert "up to date" in capsys.readouterr().out


# ---------------------------------------------------------------------------------- the .blend

def test_blend_has_character_and_actions():
    bpy = pytest.importorskip("bpy")
    assert build.BLEND_PATH.is_file(), f"{build.BLEND_PATH} is missing; {REBUILD}"
    try:
        bpy.ops.wm.open_mainfile(filepath=str(build.BLEND_PATH), load_ui=False)
        collection = bpy.data.collections.get("GaitCharacter")
        assert collection is not None
        names = {obj.name for obj in collection.objects}
        assert {"GaitCharacter.rig", "GaitCharacter.body"} <= names
        rig, body = bpy.data.objects["GaitCharacter.rig"], bpy.data.objects["GaitCharacter.body"]
        assert rig.type == "ARMATURE" and body.type == "MESH" and body.parent == rig
        keys = [k.name for k in body.data.shape_keys.key_blocks]
        assert keys == ["Basis", *BODY_MODELS]
        for model in MOTION_MODELS:
            action = bpy.data.actions.get(f"gait.{model}")
            assert action is not None, model
            assert action.use_fake_user, model          # survives appending without the rig
            assert action.frame_range[1] > action.frame_range[0], model
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)


# ------------------------------------------------------------------------------ determinism

@pytest.mark.slow
def test_rebuilding_a_model_gives_the_committed_features(table, tmp_path):
    pytest.importorskip("bpy")
    job = build.model_jobs(["motion/average"])[0]
    result = build.build_model(job, blend_path=build.BLEND_PATH, work_dir=tmp_path,
                               frames_margin=table["inputs"]["build"]["frames_margin"])
    assert job.walk == 1
    committed = table["measured_walks"]["motion"]["average"][0]
    for key, value in committed.items():
        if _is_number(value):
            assert result["features"][key] == pytest.approx(value, abs=1e-6), key
