"""gait_core.solve_person: one call from a person's features to the blend rates the character is built with.

Real bundled table, real solvers, the bundled sample's features (``samples/studio_walk`` measured
with ``python -m gait_core measure``, kept in tests/data/solve_person).
"""
from __future__ import annotations

import hashlib
import json
import math
import shutil
from pathlib import Path

import pytest

import gait_core
from gait_core import BlendRates, GaitFeatures, GaitInputError, solve_person
from gait_core.blend import BODY_MODELS, MOTION_MODELS, bundled_standard_models_path, load_standard_models
from gait_core.calibration import CALIBRATED_FEATURES, CameraCalibration

DATA = Path(__file__).parent / "data" / "solve_person"
FEATURES = DATA / "studio_walk_features.json"
GOLDEN = json.loads((DATA / "golden_blend_rates.json").read_text(encoding="utf-8"))
CALIBRATION = CameraCalibration(gains={k: 0.9 for k in CALIBRATED_FEATURES},
                                camera={"distance_m": 3.2, "focal_px": 620.0})


@pytest.fixture(scope="module")
def table() -> dict:
    return load_standard_models()


@pytest.fixture(scope="module")
def person() -> GaitFeatures:
    return GaitFeatures.load(FEATURES)


def _without_times(value):
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k != "solve_time_s"}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def _assert_same(actual, expected, path=""):
    """Same keys and strings exactly; rates to 1e-6, other numbers to 1e-5 relative.

    The solvers stop at tolerances, and which compiled problem (and warm start) the process
    used before moves the last digits: after tests/test_blend.py a rate moved by 5e-7 (fresh
    process: 1e-14).
    """
    if isinstance(expected, dict):
        assert isinstance(actual, dict) and set(actual) == set(expected), path
        for key in expected:
            if key == "residual_per_feature":
                # reconstructed − measured, both compared: a difference of two ~300 px areas
                # carries their last digits at 1e-5 px.
                assert set(actual[key]) == set(expected[key]), path
                continue
            _assert_same(actual[key], expected[key], f"{path}.{key}")
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), path
        for i, (a, e) in enumerate(zip(actual, expected)):
            _assert_same(a, e, f"{path}[{i}]")
    elif isinstance(expected, float) and not isinstance(expected, bool):
        assert actual == pytest.approx(expected, rel=1e-5, abs=1e-6), path
    else:
        assert actual == expected, path


def test_the_sample_gets_rates_that_sum_to_one_and_asymmetry_controls(person, table):
    rates = solve_person(person, table)
    assert isinstance(rates, BlendRates)
    for result, models in ((rates.body, BODY_MODELS), (rates.motion, MOTION_MODELS)):
        assert list(result.rates) == list(models)
        assert all(0.0 <= r <= 1.0 for r in result.rates.values())
        assert math.fsum(result.rates.values()) == pytest.approx(1.0, abs=1e-12)
    # The sample's left arm swings about twice as far as its right: the character's does too.
    assert rates.asymmetry.arm_swing_scale_left > 1.0 > rates.asymmetry.arm_swing_scale_right
    assert rates.calibration is None
    assert rates.warnings == [*rates.body.warnings, *rates.motion.warnings]
    assert rates.out_of_range == [*rates.body.outside_range, *rates.motion.outside_range]


# Of a table the solve reads neither its measurements' details and warnings nor the features
# that are no blend feature (trunk lean).
_NOT_READ_BY_THE_SOLVE = {"details", "warnings", "trunk_lean_deg"}


def _solve_inputs(value):
    """What the solve reads of ``value``, numbers to 6 significant digits (a rebuild whose
    renders and measurement agree to the float noise of the encoder keeps it)."""
    if isinstance(value, float):
        return float(f"{value:.6g}")
    if isinstance(value, dict):
        return {k: _solve_inputs(v) for k, v in value.items() if k not in _NOT_READ_BY_THE_SOLVE}
    if isinstance(value, list):
        return [_solve_inputs(v) for v in value]
    return value


def _table_values_digest(table: dict) -> str:
    """Digest of what the solve reads of a table (a rebuild that only restamps it keeps it)."""
    keys = ("body", "motion", "motion_mix", "measured", "measured_walks", "motion_arm_scale")
    return hashlib.sha256(json.dumps({k: _solve_inputs(table.get(k)) for k in keys},
                                     sort_keys=True).encode()).hexdigest()


def test_same_result_as_the_add_on_assembled_before_the_solve_moved_into_gait_core(person, table):
    if _table_values_digest(table) != GOLDEN["table_values_sha256"]:
        pytest.skip("the bundled standard models' values changed since the golden was taken; the other "
                    "tests still check the solve against its parts")
    _assert_same(_without_times(solve_person(person, table).to_dict()), GOLDEN["plain"])
    _assert_same(_without_times(solve_person(person, table, calibration=CALIBRATION).to_dict()),
                 GOLDEN["calibrated"])


def test_the_solve_is_its_parts_in_the_method_order(person, table):
    """What solve_person does, spelled out with the public steps (body, motion on the body,
    the measurement referred to the motion models' body, asymmetry per arm)."""
    from gait_core import blend

    body = blend.body_blend_rates(table, person)
    motion = blend.motion_blend_rates(table, person, body_rates=body.rates)
    direction = blend.left_walk_share(person)
    controls = blend.asymmetry_controls(
        blend.refer_to_motion_body(person, motion.body_effects),
        reference_arm_swing=motion.reconstructed["arm_swing"],
        arm_swing_response=blend.arm_swing_responses(table, direction=direction),
        arm_asymmetry_noise=blend.arm_asymmetry_noise(table) or 0.0,
        blend_arm_asymmetry=blend.blend_arm_asymmetry(table, motion.rates, direction=direction))
    rates = solve_person(person, table)
    assert rates.body.rates == pytest.approx(body.rates, abs=1e-7)
    assert rates.motion.rates == pytest.approx(motion.rates, abs=1e-7)
    _assert_same(rates.asymmetry.to_dict(), controls.to_dict())


def test_to_dict_is_the_blend_rates_file_and_from_dict_reads_it_back(person, table, tmp_path):
    rates = solve_person(person, table, calibration=CALIBRATION)
    data = rates.to_dict()
    assert list(data) == ["schema", "body", "motion", "asymmetry", "calibration"]
    assert data["schema"] == "gait-blend-rates/1"
    assert data["calibration"] == {"gains": dict(CALIBRATION.gains), "camera": dict(CALIBRATION.camera)}
    text = json.dumps(data, allow_nan=False)                 # plain JSON, finite numbers only
    assert BlendRates.from_dict(json.loads(text)) == rates
    assert list(solve_person(person, table).to_dict()) == ["schema", "body", "motion", "asymmetry"]

    path = rates.save(tmp_path / "blend_rates.json")
    assert BlendRates.load(path) == rates
    with pytest.raises(gait_core.OutputFileError, match="exists"):
        rates.save(path)                                       # never replaced silently
    assert [p.name for p in tmp_path.iterdir()] == ["blend_rates.json"]   # no temporary left behind
    rates.save(path, force=True)
    for name, text, message in (("missing.json", None, "does not exist"),
                                ("broken.json", "{", "cannot be read as JSON"),
                                ("features.json", FEATURES.read_text(), "schema 'gait-features/1'"),
                                ("no_motion.json", json.dumps({"schema": "gait-blend-rates/1", "body": data["body"]}),
                                 "no 'motion' rates")):
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(GaitInputError, match=message) as caught:
            BlendRates.load(tmp_path / name)
        assert name in str(caught.value)


def test_features_file_path_and_bundled_table_by_default(person, table):
    assert bundled_standard_models_path().is_file()
    by_default = solve_person(FEATURES)
    assert by_default.body.rates == pytest.approx(solve_person(person, table).body.rates, abs=1e-7)
    assert solve_person(person, bundled_standard_models_path()).motion.rates == pytest.approx(
        by_default.motion.rates, abs=1e-7)


def test_a_calibration_file_refers_the_arm_swing_and_a_stale_one_warns(person, table, tmp_path):
    path = CALIBRATION.save(tmp_path / "calibration.json")
    from_file = solve_person(person, table, calibration=path)
    _assert_same(_without_times(from_file.to_dict()),
                 _without_times(solve_person(person, table, calibration=CALIBRATION).to_dict()))
    # Gains 0.9: the studio would read 1/0.9 of the arm swing measured here.
    assert from_file.motion.measured["arm_swing"] > solve_person(person, table).motion.measured["arm_swing"]
    assert not any("another build" in w for w in from_file.warnings)
    stale = CameraCalibration(gains=dict(CALIBRATION.gains), camera={}, table_sha256="0" * 64)
    assert "another build of the standard models" in solve_person(person, table, calibration=stale).motion.warnings[0]


@pytest.mark.parametrize("text, message", [
    (None, "is missing"),
    ("{not json", "cannot be read"),
    (json.dumps({"schema": "gait-features/1"}), "has schema 'gait-features/1'"),
])
def test_a_bad_table_file_is_one_error_naming_the_file(person, tmp_path, text, message):
    path = tmp_path / "standard_models.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(GaitInputError, match=message) as caught:
        solve_person(person, path)
    assert str(path) in str(caught.value) and "build.py assets" in str(caught.value)


def test_a_table_missing_a_model_names_the_file_and_the_model(person, table, tmp_path):
    damaged = json.loads(json.dumps({k: table[k] for k in ("schema", "body", "motion")}))
    del damaged["motion"]["stoop_small"]
    path = tmp_path / "damaged.json"
    path.write_text(json.dumps(damaged))
    with pytest.raises(GaitInputError, match="motion model 'stoop_small' is missing") as caught:
        solve_person(person, path)
    assert str(path) in str(caught.value)
    # The same table given as a dict: the error names the table it stands for.
    with pytest.raises(GaitInputError, match="standard_models.json: motion model 'stoop_small'"):
        solve_person(person, damaged)


def test_a_table_of_another_character_version_is_refused(tmp_path):
    path = tmp_path / "standard_models.json"
    shutil.copyfile(bundled_standard_models_path(), path)
    table = json.loads(path.read_text())
    table["character_version"] = 999
    path.write_text(json.dumps(table))
    with pytest.raises(GaitInputError, match="character version 999"):
        load_standard_models(path, character_version=1)
    assert load_standard_models(path)["character_version"] == 999       # not checked unless asked
