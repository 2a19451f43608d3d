"""Blend rates of the standard models (Eq. 16–18): cases checkable by hand, real cvxpy + HiGHS."""
from __future__ import annotations

import itertools
import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gait_core.blend as blend
from gait_core.blend import (BODY_FEATURES, BODY_MODELS, MOTION_FEATURES, MOTION_MODELS, arm_asymmetry_noise,
                             arm_scale_for_area, arm_swing_response, arm_swing_responses, asymmetry_controls,
                             body_blend_rates,
                             motion_blend_rates, motion_feature_values, solve_blend_rates)
from gait_core.errors import FeaturesFileError, GaitInputError
from gait_core.features import GaitFeatures

# Plausible standard bodies (metres): affinely independent, so every point of their
# tetrahedron has exactly one blend.
BODY = {
    "tall_large": {"height_m": 1.85, "width_m": 0.44, "thickness_m": 0.30},
    "tall_small": {"height_m": 1.83, "width_m": 0.34, "thickness_m": 0.22},
    "short_large": {"height_m": 1.57, "width_m": 0.40, "thickness_m": 0.28},
    "short_small": {"height_m": 1.55, "width_m": 0.31, "thickness_m": 0.20},
}


def _motion(step_m=0.68, front=(120.0, 120.0), back=(80.0, 80.0), slope_deg=5.0, curvature=0.05):
    """A motion model entry as the asset builder measures it: raw GaitFeatures keys, 1.70 m body."""
    return {"height_m": 1.70, "step_length_m": step_m,
            "arm_swing_front_left": front[0], "arm_swing_front_right": front[1],
            "arm_swing_back_left": back[0], "arm_swing_back_right": back[1],
            "stoop_back_slope_deg": slope_deg, "stoop_back_curvature": curvature}


MOTION = {
    "average": _motion(),
    "arm_swing_large": _motion(front=(200.0, 200.0), back=(140.0, 140.0)),
    "arm_swing_small": _motion(front=(50.0, 50.0), back=(30.0, 30.0)),
    "stoop_large": _motion(slope_deg=15.0, curvature=0.15),
    "stoop_small": _motion(slope_deg=-1.0, curvature=0.0),
    "stride_large": _motion(step_m=0.85),
    "stride_small": _motion(step_m=0.52),
}
TABLE = {"schema": "gait-standard-models/1", "body": BODY, "motion": MOTION}


def assert_valid(result, names):
    """What every user of the rates relies on."""
    assert list(result.rates) == list(names)
    rates = np.array(list(result.rates.values()))
    assert np.all(np.isfinite(rates))
    assert np.all(rates >= 0.0) and np.all(rates <= 1.0)
    assert math.fsum(rates) == pytest.approx(1.0, abs=1e-12)
    assert math.isfinite(result.residual) and result.residual >= 0.0
    text = json.dumps(result.to_dict(), allow_nan=False)  # strict JSON: no NaN / inf anywhere
    assert json.loads(text)["rates"] == result.rates


def person(**values) -> GaitFeatures:
    return GaitFeatures(**values)


# --------------------------------------------------------------------------- hand-checkable cases
@pytest.mark.parametrize("name", BODY_MODELS)
def test_body_equal_to_a_model_gives_that_model(name):
    result = body_blend_rates(TABLE, person(**BODY[name]))
    assert_valid(result, BODY_MODELS)
    for other, rate in result.rates.items():
        assert rate == pytest.approx(1.0 if other == name else 0.0, abs=1e-6)
    assert result.residual < 1e-6 and result.outside_range == [] and result.warnings == []


@pytest.mark.parametrize("name", MOTION_MODELS)
def test_motion_equal_to_a_model_gives_that_model(name):
    # 7 models, 5 features: the QP optimum is not unique; the LP (w_i = 0 for this model) picks it.
    result = motion_blend_rates(TABLE, person(**MOTION[name]))
    assert_valid(result, MOTION_MODELS)
    for other, rate in result.rates.items():
        assert rate == pytest.approx(1.0 if other == name else 0.0, abs=1e-6)
    assert result.solver["rates_from"] == "lp"


def test_midpoint_of_two_bodies_gives_half_and_half():
    middle = {f: 0.5 * (BODY["tall_large"][f] + BODY["short_small"][f]) for f in BODY_FEATURES}
    result = body_blend_rates(TABLE, person(**middle))
    assert_valid(result, BODY_MODELS)
    assert result.rates == pytest.approx({"tall_large": 0.5, "tall_small": 0.0, "short_large": 0.0,
                                          "short_small": 0.5}, abs=1e-6)
    assert result.reconstructed == pytest.approx(middle, abs=1e-9)


def test_one_dimensional_midpoint():
    result = solve_blend_rates({"a": {"x": 0.0}, "b": {"x": 1.0}, "c": {"x": 3.0}}, {"x": 0.5})
    assert result.rates == pytest.approx({"a": 0.5, "b": 0.5, "c": 0.0}, abs=1e-6)


def test_lp_prefers_nearby_models_among_equal_residual_solutions():
    models = {"m0": {"x": 0.0}, "m1": {"x": 1.0}, "m2": {"x": 2.0}, "m3": {"x": 3.0}}
    qp_only = solve_blend_rates(models, {"x": 1.5}, tie_break=False)
    result = solve_blend_rates(models, {"x": 1.5})
    # Both reach 1.5 exactly; the QP's (interior-point) answer also uses the far models,
    # which is what makes the tie-break of Eq. 18 necessary.
    assert qp_only.residual < 1e-6 and qp_only.rates["m0"] + qp_only.rates["m3"] > 0.1
    assert result.residual < 1e-6
    assert result.rates == pytest.approx({"m0": 0.0, "m1": 0.5, "m2": 0.5, "m3": 0.0}, abs=1e-6)


def test_motion_between_average_and_long_stride_uses_only_those_two():
    step = 0.5 * (MOTION["average"]["step_length_m"] + MOTION["stride_large"]["step_length_m"])
    result = motion_blend_rates(TABLE, person(**{**MOTION["average"], "step_length_m": step}))
    assert_valid(result, MOTION_MODELS)
    expected = {name: 0.0 for name in MOTION_MODELS} | {"average": 0.5, "stride_large": 0.5}
    assert result.rates == pytest.approx(expected, abs=1e-6)


def test_point_outside_the_models_is_projected_and_reported():
    result = body_blend_rates(TABLE, person(height_m=2.05, width_m=0.44, thickness_m=0.30))
    assert_valid(result, BODY_MODELS)
    assert result.outside_range == ["height_m"]
    assert result.residual > 0.1
    assert result.reconstructed["height_m"] == pytest.approx(1.85, abs=1e-6)  # clipped to the tallest
    assert result.rates["tall_large"] == pytest.approx(1.0, abs=1e-6)
    assert result.residual_per_feature["height_m"] == pytest.approx(1.85 - 2.05, abs=1e-6)
    assert any("height_m" in w and "above" in w and "cannot" in w for w in result.warnings)


def test_combination_outside_the_hull_but_inside_each_range_is_warned():
    # Tall, narrow but thick: each value is within the models' range, the combination is not.
    result = body_blend_rates(TABLE, person(height_m=1.85, width_m=0.31, thickness_m=0.30))
    assert_valid(result, BODY_MODELS)
    assert result.outside_range == []
    assert result.residual > blend._LARGE_RESIDUAL
    assert any("outside what the standard models can blend" in w for w in result.warnings)
    # The projection is the best blend: no single model fits better.
    for name in BODY_MODELS:
        single = np.linalg.norm([(BODY[name][f] - result.measured[f]) / result.scales[f] for f in BODY_FEATURES])
        assert result.residual <= single + 1e-9


def test_rates_do_not_depend_on_units():
    measured = {"height_m": 1.70, "width_m": 0.36, "thickness_m": 0.24}
    metres = body_blend_rates(TABLE, person(**measured))
    in_cm = {name: {**entry, "height_m": entry["height_m"] * 100} for name, entry in BODY.items()}
    centimetres = solve_blend_rates(in_cm, {**measured, "height_m": 170.0}, feature_names=BODY_FEATURES)
    assert centimetres.rates == pytest.approx(metres.rates, abs=1e-6)
    assert centimetres.residual == pytest.approx(metres.residual, abs=1e-9)
    assert centimetres.reconstructed["height_m"] == pytest.approx(100 * metres.reconstructed["height_m"])


def test_rates_do_not_depend_on_units_when_models_agree_on_a_feature():
    # The models share a value of "y", so the scale comes from its magnitude, which scales too.
    models = {"a": {"x": 0.0, "y": 2.0}, "b": {"x": 1.0, "y": 2.0}, "c": {"x": 3.0, "y": 2.0}}
    base = solve_blend_rates(models, {"x": 1.4, "y": 2.5})
    scaled = solve_blend_rates({k: {"x": e["x"], "y": 100 * e["y"]} for k, e in models.items()},
                               {"x": 1.4, "y": 250.0})
    assert scaled.rates == pytest.approx(base.rates, abs=1e-6)
    assert base.rates == pytest.approx({"a": 0.0, "b": 0.8, "c": 0.2}, abs=1e-6)


@pytest.mark.parametrize("missing", [None, float("nan")])
def test_missing_feature_drops_out(missing):
    measured = {"height_m": 1.62, "width_m": missing, "thickness_m": 0.25}
    result = solve_blend_rates(BODY, measured)
    assert_valid(result, BODY_MODELS)
    assert result.features_used == ["height_m", "thickness_m"]
    assert result.features_dropped == ["width_m"]
    assert "width_m" not in result.reconstructed
    assert any("width_m was not measured" in w for w in result.warnings)
    without = solve_blend_rates(BODY, measured, feature_names=["height_m", "thickness_m"])
    assert result.rates == pytest.approx(without.rates, abs=1e-9)


def test_person_with_missing_stoop_still_gets_a_motion_blend():
    # Arm swing 20 % of the way from the average (120, 80) to the small swing (50, 30) model.
    result = motion_blend_rates(TABLE, person(height_m=1.70, step_length_m=0.60, arm_swing_front_left=100.0,
                                              arm_swing_front_right=112.0, arm_swing_back_left=68.0,
                                              arm_swing_back_right=72.0))
    assert_valid(result, MOTION_MODELS)
    assert result.features_dropped == ["stoop_back_slope_deg", "stoop_back_curvature"]
    assert result.residual < 1e-6
    assert result.reconstructed["arm_swing"] == pytest.approx(106.0 + 70.0, abs=1e-6)
    assert result.reconstructed["step_length_per_height"] == pytest.approx(0.60 / 1.70, abs=1e-6)


def test_step_length_transfers_across_body_heights():
    # A 10 % shorter person taking 10 % shorter steps walks like the average model.
    short = {**MOTION["average"], "height_m": 1.53, "step_length_m": 0.9 * 0.68}
    result = motion_blend_rates(TABLE, person(**short))
    assert result.rates["average"] == pytest.approx(1.0, abs=1e-6)
    # ... and a person without a height measurement has no usable step length.
    no_height = motion_feature_values({**short, "height_m": None})
    assert no_height["step_length_per_height"] is None


def test_motion_table_may_hold_the_blended_features_directly():
    direct = {name: motion_feature_values(entry) for name, entry in MOTION.items()}
    walker = person(height_m=1.80, step_length_m=0.75, arm_swing_front_left=150.0, arm_swing_front_right=130.0,
                    arm_swing_back_left=90.0, arm_swing_back_right=100.0, stoop_back_slope_deg=8.0,
                    stoop_back_curvature=0.07)
    raw = motion_blend_rates(TABLE, walker)
    derived = motion_blend_rates({"motion": direct}, walker)
    assert derived.rates == pytest.approx(raw.rates, abs=1e-9)
    assert direct["average"]["step_length_per_height"] == pytest.approx(0.68 / 1.70)


def test_pair_form_with_columns_as_models():
    V = np.array([[0.0, 1.0, 2.0, 3.0]])  # (n_features, n_models) as in Eq. 16
    result = solve_blend_rates((["m0", "m1", "m2", "m3"], V), {"x": 2.25}, feature_names=["x"])
    assert result.rates == pytest.approx({"m0": 0.0, "m1": 0.0, "m2": 0.75, "m3": 0.25}, abs=1e-6)


def test_single_model_gets_everything():
    result = solve_blend_rates({"only": {"x": 1.0, "y": 2.0}}, {"x": 5.0, "y": 2.0})
    assert result.rates == {"only": 1.0}
    assert result.outside_range == ["x"]


# --------------------------------------------------------------------------- solver plumbing
def test_compiled_problem_is_reused_and_solves_are_fast():
    measured = [{"height_m": h, "width_m": w, "thickness_m": t}
                for h, w, t in zip(np.linspace(1.55, 1.85, 20), np.linspace(0.31, 0.44, 20),
                                   np.linspace(0.20, 0.30, 20))]
    solve_blend_rates(BODY, measured[0])  # warm-up: compiles the (4 models, 3 features) problem
    compiled = blend._compiled_qp(4, 3)
    times = [solve_blend_rates(BODY, m).solver["solve_time_s"] for m in measured]
    assert blend._compiled_qp(4, 3) is compiled
    # ~3 ms here; a generous bound so a busy machine does not fail it, far below a recompile per person.
    assert float(np.median(times)) < 0.1


def test_osqp_fallback_gives_the_same_rates(monkeypatch):
    measured = {"height_m": 1.70, "width_m": 0.36, "thickness_m": 0.24}
    reference = solve_blend_rates(BODY, measured)
    monkeypatch.setattr(blend, "QP_SOLVERS", ("OSQP",))
    result = solve_blend_rates(BODY, measured)
    assert result.solver["qp"] == "OSQP"
    assert result.rates == pytest.approx(reference.rates, abs=1e-5)


def test_all_qp_solvers_failing_falls_back_to_nearest_model(monkeypatch):
    monkeypatch.setattr(blend, "QP_SOLVERS", ("NOT_INSTALLED",))
    result = solve_blend_rates(BODY, {"height_m": 1.84, "width_m": 0.43, "thickness_m": 0.29})
    assert_valid(result, BODY_MODELS)
    assert result.rates["tall_large"] == 1.0
    assert any("solver failed" in w for w in result.warnings)


def test_failed_lp_falls_back_to_qp_rates(monkeypatch):
    # A negative band makes Eq. 18 infeasible: the QP rates must come back, with a warning.
    monkeypatch.setattr(blend, "LP_BAND", -1.0)
    models = {"m0": {"x": 0.0}, "m1": {"x": 1.0}, "m2": {"x": 2.0}, "m3": {"x": 3.0}}
    result = solve_blend_rates(models, {"x": 1.5})
    assert_valid(result, list(models))
    assert result.solver["rates_from"] == "qp" and result.residual < 1e-6
    assert any("tie-break" in w for w in result.warnings)


def test_parallel_solves_match_serial_ones():
    measured = [{"height_m": 1.55 + 0.015 * k, "width_m": 0.44 - 0.006 * k, "thickness_m": 0.25}
                for k in range(16)]
    serial = [solve_blend_rates(BODY, m).rates for m in measured]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = [r.rates for r in pool.map(lambda m: solve_blend_rates(BODY, m), measured)]
    for a, b in zip(serial, parallel):
        assert a == pytest.approx(b, abs=1e-7)


# --------------------------------------------------------------------------- bad input
def test_nothing_measured_is_an_error():
    with pytest.raises(FeaturesFileError, match="none of the features"):
        body_blend_rates(TABLE, person())


@pytest.mark.parametrize("table, match", [
    ({"body": {k: v for k, v in BODY.items() if k != "short_small"}}, "'short_small' is missing"),
    ({"body": {**BODY, "giant": BODY["tall_large"]}}, "unknown body model 'giant'"),
    ({"body": {**BODY, "tall_small": {"height_m": 1.83, "width_m": 0.34}}}, "no value for 'thickness_m'"),
    ({"body": {**BODY, "tall_small": {**BODY["tall_small"], "width_m": float("inf")}}}, "must be finite"),
    ({"body": {**BODY, "tall_small": {**BODY["tall_small"], "width_m": float("nan")}}}, "no value for 'width_m'"),
    ({"body": {**BODY, "tall_small": {**BODY["tall_small"], "width_m": "wide"}}}, "must be a number"),
    ({"motion": MOTION}, "has no 'body' object"),
    ([], "expected a JSON object"),
])
def test_bad_model_table_is_an_error(table, match):
    with pytest.raises(FeaturesFileError, match=match) as info:
        body_blend_rates(table, person(height_m=1.7, width_m=0.35, thickness_m=0.25))
    assert str(info.value).startswith("standard_models.json: ")


def test_motion_table_with_a_missing_feature_is_an_error():
    broken = {**MOTION, "stoop_small": {k: v for k, v in MOTION["stoop_small"].items()
                                        if k != "stoop_back_curvature"}}
    with pytest.raises(FeaturesFileError, match="'stoop_small' has no value for 'stoop_back_curvature'"):
        motion_blend_rates({"motion": broken}, person(**MOTION["average"]))


@pytest.mark.parametrize("value, match", [(float("inf"), "must be finite"), ("tall", "must be a number"),
                                          (True, "must be a number")])
def test_bad_measurement_is_an_error(value, match):
    with pytest.raises(GaitInputError, match=match):
        solve_blend_rates(BODY, {"height_m": value, "width_m": 0.35, "thickness_m": 0.25})


def test_pair_form_with_wrong_shape_is_an_error():
    with pytest.raises(FeaturesFileError, match=r"expected \(n_features, n_models\) = \(1, 3\)"):
        solve_blend_rates((["a", "b", "c"], np.zeros((3, 1))), {"x": 1.0}, feature_names=["x"])


def test_bad_scale_is_an_error():
    with pytest.raises(FeaturesFileError, match="must be positive"):
        solve_blend_rates(BODY, {"height_m": 1.7}, scales={"height_m": 0.0})


# --------------------------------------------------------------------------- asymmetry
def standard_models_table() -> dict:
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "blend_assets" / "standard_models.json"
    return json.loads(path.read_text(encoding="utf-8"))


def test_symmetric_walker_gets_identity_controls():
    controls = asymmetry_controls(person(arm_swing_front_left=120.0, arm_swing_front_right=120.0,
                                         arm_swing_back_left=80.0, arm_swing_back_right=80.0,
                                         leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0))
    assert (controls.arm_swing_scale_left, controls.arm_swing_scale_right,
            controls.leg_phase_offset_cycles) == (1.0, 1.0, 0.0)
    assert controls.notes == ()


def test_asymmetric_walker_gets_per_side_scales_and_phase_offset():
    walker = person(arm_swing_front_left=150.0, arm_swing_back_left=90.0,    # left arm sweeps 240 px
                    arm_swing_front_right=90.0, arm_swing_back_right=50.0,   # right arm sweeps 140 px
                    leg_phase_asymmetry_frames=2.0, gait_period_frames=32.0)
    controls = asymmetry_controls(walker)
    assert controls.arm_swing_scale_left == pytest.approx(240 / 190)
    assert controls.arm_swing_scale_right == pytest.approx(140 / 190)
    # Half cycles of 17 and 15 frames: the left heel strikes 1 frame (1/32 cycle) late.
    assert controls.leg_phase_offset_cycles == pytest.approx(1 / 32)
    relative = asymmetry_controls(walker, reference_arm_swing=200.0)
    assert relative.arm_swing_scale_left == pytest.approx(1.2)
    assert relative.arm_swing_scale_right == pytest.approx(0.7)
    json.dumps(controls.to_dict(), allow_nan=False)


def test_asymmetry_is_clamped_and_can_be_switched_off():
    limp = person(arm_swing_front_left=200.0, arm_swing_back_left=100.0, arm_swing_front_right=5.0,
                  arm_swing_back_right=0.0, leg_phase_asymmetry_frames=20.0, gait_period_frames=32.0)
    controls = asymmetry_controls(limp)
    assert controls.arm_swing_scale_right == 0.5 and controls.leg_phase_offset_cycles == 0.1
    assert len(controls.notes) == 2
    off = asymmetry_controls(limp, enabled=False)
    assert (off.arm_swing_scale_left, off.arm_swing_scale_right, off.leg_phase_offset_cycles,
            off.enabled) == (1.0, 1.0, 0.0, False)


def test_arm_scales_follow_the_measured_area_response_of_the_bundled_models():
    # The bundled table: area of one arm at the arm models' angle scales 0.4 / 1.0 / 1.6.
    table = standard_models_table()
    response = arm_swing_response(table)
    assert [scale for scale, _ in response] == [0.4, 1.0, 1.6]
    assert all(b[1] > a[1] for a, b in zip(response, response[1:]))
    # Each model's own area maps back onto its own scale.
    for scale, area in response:
        assert arm_scale_for_area(area, response) == pytest.approx(scale)
    # A person whose left arm sweeps what arm_swing_large sweeps and whose right arm sweeps
    # the average model's, on an average blend: the left arm gets 1.6, the right 1.0 -- not
    # the area ratio, which would over-shoot.
    (_, small), (_, average), (_, large) = response
    walker = person(arm_swing_front_left=0.7 * large, arm_swing_back_left=0.3 * large,
                    arm_swing_front_right=0.7 * average, arm_swing_back_right=0.3 * average,
                    leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0)
    controls = asymmetry_controls(walker, reference_arm_swing=average, arm_swing_response=response,
                                  arm_scale_range=(0.2, 3.0))
    assert controls.arm_swing_scale_left == pytest.approx(1.6)
    assert controls.arm_swing_scale_right == pytest.approx(1.0)
    by_area = asymmetry_controls(walker, reference_arm_swing=average, arm_scale_range=(0.2, 3.0))
    assert by_area.arm_swing_scale_left == pytest.approx(large / average) and large / average > 1.6


def test_each_arm_follows_its_own_response_the_near_arm_the_steeper():
    table = standard_models_table()
    near, far = arm_swing_response(table, arm="left"), arm_swing_response(table, arm="right")
    # The models walk to the left of the side image: their left arm is the near one, and
    # its area grows faster with the angle than the far arm's.
    assert near[-1][1] - near[0][1] > far[-1][1] - far[0][1]
    to_the_left, to_the_right = (arm_swing_responses(table, direction=d) for d in ("left", "right"))
    assert to_the_left == {"left": near, "right": far}
    assert to_the_right == {"left": far, "right": near}
    # A person walking to the left whose near arm sweeps what the near arm of arm_swing_large
    # sweeps and whose far arm sweeps the average model's far arm, on an average blend: 1.6 and 1.0.
    (_, near_large), (_, far_average) = near[-1], far[1]
    average_left, average_right = near[1][1], far[1][1]
    mean = 0.5 * (average_left + average_right)
    walker = person(arm_swing_front_left=0.7 * near_large, arm_swing_back_left=0.3 * near_large,
                    arm_swing_front_right=0.7 * far_average, arm_swing_back_right=0.3 * far_average,
                    leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0)
    controls = asymmetry_controls(walker, reference_arm_swing=mean, arm_swing_response=to_the_left,
                                  blend_arm_asymmetry=(average_left - average_right) / mean,
                                  arm_scale_range=(0.2, 3.0))
    assert controls.arm_swing_scale_left == pytest.approx(1.6)
    assert controls.arm_swing_scale_right == pytest.approx(1.0)
    # One response for both arms reads the near arm's area as a larger angle than it is.
    shared = asymmetry_controls(walker, reference_arm_swing=mean, arm_swing_response=arm_swing_response(table),
                                blend_arm_asymmetry=(average_left - average_right) / mean,
                                arm_scale_range=(0.2, 3.0))
    assert shared.arm_swing_scale_left > 1.6 + 0.02
    with pytest.raises(FeaturesFileError, match="no right arm"):
        asymmetry_controls(walker, arm_swing_response={"left": near})


def test_the_response_between_the_arm_models_is_the_rising_quadratic_through_them():
    response = [(0.4, 110.0), (1.0, 290.0), (1.6, 600.0)]
    a, b, c = np.polyfit([0.4, 1.0, 1.6], [110.0, 290.0, 600.0], 2)
    for scale in (0.3, 0.55, 1.3, 1.9):
        assert arm_scale_for_area(a * scale ** 2 + b * scale + c, response) == pytest.approx(scale)
    # Below the straight line between two points (the area grows ever faster): a larger scale.
    assert arm_scale_for_area(200.0, response) > 0.4 + 0.6 * (200.0 - 110.0) / (290.0 - 110.0)
    # A quadratic that would fall somewhere in use is not taken: straight lines instead.
    assert arm_scale_for_area(300.0, [(0.4, 150.0), (1.0, 200.0), (1.6, 450.0)]) == pytest.approx(1.24)


def test_arm_asymmetry_within_the_measurement_noise_is_shrunk_and_a_clear_one_kept():
    # The bundled motions are symmetric: what they read as left/right difference is noise.
    noise = arm_asymmetry_noise(standard_models_table())
    assert 0.01 < noise < 0.5
    # Arms a third of the noise apart: (left − right) / mean = noise / 3.
    left_px, right_px = 245.0 * (1 + noise / 6), 245.0 * (1 - noise / 6)
    slight = person(arm_swing_front_left=left_px - 90.0, arm_swing_back_left=90.0,
                    arm_swing_front_right=right_px - 90.0, arm_swing_back_right=90.0,
                    leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0)
    raw = asymmetry_controls(slight)
    shrunk = asymmetry_controls(slight, arm_asymmetry_noise=noise)
    assert raw.arm_swing_scale_left / raw.arm_swing_scale_right == pytest.approx(left_px / right_px)
    assert 1.0 <= shrunk.arm_swing_scale_left / shrunk.arm_swing_scale_right < 1.0 + 0.25 * (left_px / right_px - 1)
    assert any("within the measurement's own spread" in note for note in shrunk.notes)
    clear = person(arm_swing_front_left=300.0, arm_swing_back_left=150.0,     # 450 px
                   arm_swing_front_right=100.0, arm_swing_back_right=50.0,    # 150 px
                   leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0)
    kept = asymmetry_controls(clear, arm_asymmetry_noise=noise, arm_scale_range=(0.2, 3.0))
    assert kept.arm_swing_scale_left / kept.arm_swing_scale_right > 0.9 * 3.0
    with pytest.raises(FeaturesFileError, match="arm_asymmetry_noise"):
        asymmetry_controls(clear, arm_asymmetry_noise=-0.1)


def test_arm_swing_response_needs_increasing_points():
    with pytest.raises(FeaturesFileError, match="arm_swing_response"):
        arm_scale_for_area(100.0, [(1.0, 200.0), (1.6, 150.0)])
    assert arm_swing_response({"motion": {}}) is None


def test_unmeasured_asymmetry_gives_identity_with_notes():
    controls = asymmetry_controls(person(arm_swing_front_left=120.0, gait_period_frames=32.0))
    assert (controls.arm_swing_scale_left, controls.arm_swing_scale_right,
            controls.leg_phase_offset_cycles) == (1.0, 1.0, 0.0)
    assert len(controls.notes) == 2


# --------------------------------------------------------------------------- property
@st.composite
def tables(draw):
    n_models = draw(st.integers(1, 7))
    n_features = draw(st.integers(1, 4))
    value = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
    matrix = np.array(draw(st.lists(st.lists(value, min_size=n_models, max_size=n_models),
                                    min_size=n_features, max_size=n_features)))
    if n_models > 1 and draw(st.booleans()):
        matrix[:, -1] = matrix[:, 0]  # duplicate models happen (e.g. a copy-pasted table row)
    measured = draw(st.lists(st.one_of(st.none(), st.floats(-10.0, 10.0, allow_nan=False)),
                             min_size=n_features, max_size=n_features).filter(
                                 lambda v: any(x is not None for x in v)))
    return matrix, measured


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tables())
def test_random_tables_give_valid_best_rates(case):
    matrix, measured_list = case
    names = [f"model{i}" for i in range(matrix.shape[1])]
    features = [f"f{j}" for j in range(matrix.shape[0])]
    result = solve_blend_rates((names, matrix), dict(zip(features, measured_list)), feature_names=features)
    assert_valid(result, names)
    rows = [features.index(f) for f in result.features_used]
    scales = np.array([result.scales[f] for f in result.features_used])
    centre = matrix[rows].mean(axis=1)
    z_matrix = (matrix[rows] - centre[:, None]) / scales[:, None]
    z_values = (np.array([result.measured[f] for f in result.features_used]) - centre) / scales
    alpha = np.array(list(result.rates.values()))
    assert result.residual == pytest.approx(np.linalg.norm(z_matrix @ alpha - z_values), abs=1e-9)
    for i in range(len(names)):  # no single model fits better than the blend
        single = np.linalg.norm(z_matrix[:, i] - z_values)
        # relative slack: a measurement 1e6 model spreads away is solved to ~1e-12 relative
        assert result.residual <= single + 1e-6 * max(1.0, single)


def _cheapest_exact_blend(z_matrix, z_values, weights):
    """Brute force of Eq. 18 for a reachable measurement: the LP optimum is a basic solution,
    i.e. an exact blend of at most m + 1 affinely independent models; try every such subset."""
    n_features, n_models = z_matrix.shape
    best = math.inf
    for size in range(1, min(n_models, n_features + 1) + 1):
        for subset in itertools.combinations(range(n_models), size):
            system = np.vstack([z_matrix[:, subset], np.ones((1, size))])
            rhs = np.concatenate([z_values, [1.0]])
            alpha, *_ = np.linalg.lstsq(system, rhs, rcond=None)
            if np.max(np.abs(system @ alpha - rhs)) < 1e-9 and np.all(alpha >= -1e-12):
                best = min(best, float(weights[list(subset)] @ alpha))
    return best


@pytest.mark.parametrize("seed", range(5))
def test_motion_rates_are_the_cheapest_exact_blend(seed):
    direct = {name: motion_feature_values(entry) for name, entry in MOTION.items()}
    matrix = np.array([[direct[name][f] for name in MOTION_MODELS] for f in MOTION_FEATURES])  # (5, 7)
    mix = np.random.default_rng(seed).dirichlet(np.ones(len(MOTION_MODELS)))  # uses all 7 models
    measured = dict(zip(MOTION_FEATURES, matrix @ mix))
    result = solve_blend_rates(direct, measured, feature_names=MOTION_FEATURES)
    assert_valid(result, MOTION_MODELS)
    assert result.residual < 1e-6
    scales = np.array([result.scales[f] for f in MOTION_FEATURES])
    centre = matrix.mean(axis=1)
    z_matrix = (matrix - centre[:, None]) / scales[:, None]
    z_values = (matrix @ mix - centre) / scales
    weights = np.linalg.norm(z_matrix - z_values[:, None], axis=0)
    cost = weights @ np.array(list(result.rates.values()))
    assert cost == pytest.approx(_cheapest_exact_blend(z_matrix, z_values, weights), abs=1e-6)
    assert cost < weights @ mix - 1e-3  # and cheaper than the 7-model mix that produced it


def test_duplicate_model_names_are_an_error():
    with pytest.raises(FeaturesFileError, match="'a' appears twice"):
        solve_blend_rates((["a", "a"], np.zeros((1, 2))), {"x": 1.0}, feature_names=["x"])


def test_the_blends_own_arm_asymmetry_is_not_built_in_twice():
    from gait_core.blend import blend_arm_asymmetry

    table = standard_models_table()
    row = table["motion"]["stoop_large"]
    left = row["arm_swing_front_left"] + row["arm_swing_back_left"]
    right = row["arm_swing_front_right"] + row["arm_swing_back_right"]
    own = blend_arm_asymmetry(table, {"stoop_large": 1.0}, direction="left")
    assert own == pytest.approx((left - right) / (0.5 * (left + right)))
    # A walk to the right sees the other arm near the camera.
    assert blend_arm_asymmetry(table, {"stoop_large": 1.0}, direction="right") == pytest.approx(-own)
    half = blend_arm_asymmetry(table, {"stoop_large": 0.5, "average": 0.5}, direction="left")
    assert min(own, blend_arm_asymmetry(table, {"average": 1.0}, direction="left")) <= half <= max(
        own, blend_arm_asymmetry(table, {"average": 1.0}, direction="left"))
    # A person who reads just what the blend reads by itself gets equal arm scales ...
    mean = 300.0
    same = person(arm_swing_front_left=mean * (1 + own / 2) - 100.0, arm_swing_back_left=100.0,
                  arm_swing_front_right=mean * (1 - own / 2) - 100.0, arm_swing_back_right=100.0,
                  leg_phase_asymmetry_frames=0.0, gait_period_frames=32.0)
    controls = asymmetry_controls(same, blend_arm_asymmetry=own)
    assert controls.arm_swing_scale_left == pytest.approx(controls.arm_swing_scale_right)
    # ... where, ignoring it, the scales would add the same difference again.
    doubled = asymmetry_controls(same)
    assert (doubled.arm_swing_scale_left - doubled.arm_swing_scale_right) * own > 0
    with pytest.raises(FeaturesFileError, match="blend_arm_asymmetry"):
        asymmetry_controls(same, blend_arm_asymmetry=float("nan"))


# --------------------------------------------------------------------------- body effects
# The body models walking the average motion, as the asset build measures them: the large
# builds hide a tenth of the arm area, height changes nothing.
BODY_WALKS = {"tall_large": (0.9, 5.0), "tall_small": (1.1, 5.0), "short_large": (0.9, 5.0), "short_small": (1.1, 5.0)}
TABLE_WITH_BODY_WALKS = {**TABLE, "measured": {"body": {
    name: _motion(front=(120.0 * ratio, 120.0 * ratio), back=(80.0 * ratio, 80.0 * ratio), slope_deg=slope)
    for name, (ratio, slope) in BODY_WALKS.items()}}}


def test_body_effect_depends_on_the_height_and_build_shares_only():
    effects = blend.body_effects
    table = TABLE_WITH_BODY_WALKS
    assert effects(table, {name: 0.25 for name in BODY_MODELS}) == {"arm_swing": pytest.approx(1.0)}
    # Other rates with the same tall and large shares build the same body: same effect.
    assert effects(table, {"tall_small": 0.5, "short_large": 0.5})["arm_swing"] == pytest.approx(1.0)
    assert effects(table, {"tall_large": 0.5, "short_small": 0.5})["arm_swing"] == pytest.approx(1.0)
    # A corner is that body model against the corners' mean; halfway, half of it.
    assert effects(table, {"tall_large": 1.0})["arm_swing"] == pytest.approx(0.9)
    assert effects(table, {"short_large": 1.0})["arm_swing"] == pytest.approx(0.9)
    assert effects(table, {"tall_large": 0.5, "tall_small": 0.5})["arm_swing"] == pytest.approx(1.0)
    assert effects(table, {"short_large": 0.75, "short_small": 0.25})["arm_swing"] == pytest.approx(0.95)
    # A table without the body models' walks (hand-written, older) refers nothing.
    assert effects(TABLE, {"tall_large": 1.0}) == {}


@pytest.mark.parametrize("rates, match", [
    ({"tall_large": -0.5, "short_small": 1.5}, ">= 0"),
    ({"tall_large": float("nan")}, "body rate 'tall_large'"),
    ({name: 0.0 for name in BODY_MODELS}, "positive sum"),
    ([0.25, 0.25, 0.25, 0.25], "mapping"),
])
def test_bad_body_rates_are_refused_by_name(rates, match):
    with pytest.raises(FeaturesFileError, match=match):
        blend.body_effects(TABLE_WITH_BODY_WALKS, rates)


def test_a_large_body_walking_the_average_motion_gets_the_average_motion():
    # What the measurement reads of the average walk on the tall_large body: a tenth less arm.
    on_large_body = person(**_motion(front=(108.0, 108.0), back=(72.0, 72.0)))
    plain = motion_blend_rates(TABLE_WITH_BODY_WALKS, on_large_body)
    referred = motion_blend_rates(TABLE_WITH_BODY_WALKS, on_large_body, body_rates={"tall_large": 1.0})
    assert_valid(referred, MOTION_MODELS)
    # Unreferred, the missing arm area is taken for a smaller swing ...
    assert plain.rates["arm_swing_small"] > 0.1
    # ... referred to the motion models' body, it is the average walk, reproduced exactly.
    assert referred.rates["average"] == pytest.approx(1.0, abs=1e-6)
    assert referred.body_effects == {"arm_swing": pytest.approx(0.9)}
    assert referred.measured["arm_swing"] == pytest.approx(200.0)
    assert referred.reconstructed["arm_swing"] * referred.body_effects["arm_swing"] == pytest.approx(180.0)
    assert json.loads(json.dumps(referred.to_dict(), allow_nan=False))["body_effects"]["arm_swing"] == \
        pytest.approx(0.9)
    # Without the body models' walks, body rates change nothing.
    same = motion_blend_rates(TABLE, on_large_body, body_rates={"tall_large": 1.0})
    assert same.rates == pytest.approx(motion_blend_rates(TABLE, on_large_body).rates, abs=1e-9)
    assert same.body_effects == {}


# --------------------------------------------------------------------------- opposite models
def test_a_motion_blend_uses_one_end_of_each_opposite_pair():
    from gait_core.blend import OPPOSITE_MOTION_MODELS

    # Half large, half small arm swing reads 210 in the linear table, like the average walk
    # with a little more swing: the solve takes the latter (in the built character the two
    # arm swings' angles blend, and their areas do not add up linearly).
    walker = person(**_motion(front=(125.0, 125.0), back=(85.0, 85.0)))
    result = motion_blend_rates(TABLE, walker)
    assert_valid(result, MOTION_MODELS)
    assert result.rates["arm_swing_small"] == 0.0
    assert result.rates["arm_swing_large"] == pytest.approx(10.0 / 140.0, abs=1e-6)
    assert result.rates["average"] == pytest.approx(1 - 10.0 / 140.0, abs=1e-6)
    assert result.residual < 1e-6
    # Whatever the walk, no blend mixes both ends of a pair.
    rng = np.random.default_rng(3)
    for _ in range(40):
        walker = person(**_motion(step_m=rng.uniform(0.5, 0.9), front=(rng.uniform(40, 210),) * 2,
                                  back=(rng.uniform(25, 145),) * 2, slope_deg=rng.uniform(-2, 16),
                                  curvature=rng.uniform(0, 0.16)))
        rates = motion_blend_rates(TABLE_WITH_MIX, walker).rates
        for pair in OPPOSITE_MOTION_MODELS:
            assert min(rates[m] for m in pair) == 0.0, (pair, rates)


# --------------------------------------------------------------------------- measured mixes
# An equal mix of arm_swing_large (area 340) and stoop_large (200) that reads 250, not 270:
# the lean hides part of the large swing.
MIX = {"rates": {"arm_swing_large": 0.5, "stoop_large": 0.5},
       **_motion(front=(160.0, 160.0), back=(90.0, 90.0), slope_deg=10.0, curvature=0.10)}
TABLE_WITH_MIX = {**TABLE, "motion_mix": {"arm_swing_large+stoop_large": MIX}}


def test_a_walk_like_a_measured_mix_gets_the_mixs_rates():
    walker = person(**{k: v for k, v in MIX.items() if k != "rates"})
    result = motion_blend_rates(TABLE_WITH_MIX, walker)
    assert_valid(result, MOTION_MODELS)
    assert result.rates["arm_swing_large"] == pytest.approx(0.5, abs=1e-5)
    assert result.rates["stoop_large"] == pytest.approx(0.5, abs=1e-5)
    assert result.reconstructed["arm_swing"] == pytest.approx(250.0, abs=1e-3)
    assert result.residual < 1e-5
    # Without the measured mix, the same walk is taken for less arm swing than the mix has.
    linear = motion_blend_rates(TABLE, walker)
    assert linear.rates["arm_swing_large"] < 0.45
    assert linear.solver["gauss_newton_steps"] == 0


def test_the_surface_passes_through_the_models_and_the_mixes_and_its_tangent_touches_it():
    rows = blend._motion_rows(TABLE_WITH_MIX, TABLE_WITH_MIX["motion"], source="t")
    surface = blend._MotionSurface(rows)
    eye = np.eye(len(MOTION_MODELS))
    for (values, rates), alpha in zip(rows, eye):
        assert surface.features(alpha) == pytest.approx([values[f] for f in MOTION_FEATURES])
    half = 0.5 * (eye[MOTION_MODELS.index("arm_swing_large")] + eye[MOTION_MODELS.index("stoop_large")])
    arm = MOTION_FEATURES.index("arm_swing")
    assert surface.features(half)[arm] == pytest.approx(250.0)
    # The tangent reproduces F at its point and its slope along any move inside the simplex.
    rng = np.random.default_rng(4)
    for _ in range(5):
        alpha, other = rng.dirichlet(np.ones(len(MOTION_MODELS)), size=2)
        tangent = surface.tangent(alpha)
        assert tangent @ alpha == pytest.approx(surface.features(alpha))
        h = 1e-6
        slope = (surface.features(alpha + h * (other - alpha)) - surface.features(alpha)) / h
        assert tangent @ (other - alpha) == pytest.approx(slope, rel=1e-4, abs=1e-4)


def test_a_walk_on_the_curved_surface_is_recovered_where_the_linear_model_misses_it():
    # Measured mixes of every pair of the models a blend of average, arm_swing_large,
    # stoop_large and stride_large uses, each reading below linear; walks made on that surface
    # at random rates are solved back to their rates.
    mixes = {}
    for a, b in itertools.combinations(("average", "arm_swing_large", "stoop_large", "stride_large"), 2):
        values = {f: 0.5 * (MOTION[a][f] + MOTION[b][f]) for f in MOTION[a]}
        for key in ("arm_swing_front_left", "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right"):
            values[key] *= 0.9
        values["stoop_back_slope_deg"] += 1.0
        mixes[f"{a}+{b}"] = {"rates": {a: 0.5, b: 0.5}, **values}
    table = {**TABLE, "motion_mix": mixes}
    surface = blend._MotionSurface(blend._motion_rows(table, MOTION, source="t"))
    rng = np.random.default_rng(7)
    used = [MOTION_MODELS.index(m) for m in ("average", "arm_swing_large", "stoop_large", "stride_large")]
    linear_errors = []
    for _ in range(6):
        alpha = np.zeros(len(MOTION_MODELS))
        alpha[used] = rng.dirichlet(np.ones(4))
        walk = dict(zip(MOTION_FEATURES, surface.features(alpha)))
        result = motion_blend_rates(table, walk)
        assert_valid(result, MOTION_MODELS)
        assert [result.rates[m] for m in MOTION_MODELS] == pytest.approx(alpha, abs=1e-4)
        assert result.reconstructed["arm_swing"] == pytest.approx(walk["arm_swing"], rel=1e-5)
        linear = motion_blend_rates(TABLE, walk)
        linear_errors.append(max(abs(linear.rates[m] - a) for m, a in zip(MOTION_MODELS, alpha)))
    assert max(linear_errors) > 0.05


def test_the_simplex_least_squares_matches_the_compiled_qp():
    rng = np.random.default_rng(11)
    for _ in range(30):
        matrix, target = rng.normal(size=(4, 4)), rng.normal(size=4) * 2
        exact = blend._simplex_least_squares(matrix, target)
        cvx = solve_blend_rates((list("abcd"), matrix), dict(zip("wxyz", target)), feature_names=list("wxyz"),
                                scales={f: 1.0 for f in "wxyz"}, tie_break=False)
        qp = np.array([cvx.rates[k] for k in "abcd"])
        assert exact.sum() == pytest.approx(1.0) and np.all(exact >= 0)
        assert np.linalg.norm(matrix @ exact - target) <= np.linalg.norm(matrix @ qp - target) + 1e-6


@pytest.mark.parametrize("mix, match", [
    ({**MIX, "rates": None}, "needs 'rates' of two"),
    ({**MIX, "rates": {"arm_swing_large": 0.5, "moonwalk": 0.5}}, "needs 'rates' of two"),
    ({**MIX, "rates": {"arm_swing_large": 0.4, "stoop_large": 0.3, "average": 0.3}}, "needs 'rates' of two"),
    ({**MIX, "rates": {"arm_swing_large": -0.5, "stoop_large": 1.5}}, "both must be > 0"),
    ({**MIX, "rates": {"arm_swing_large": 0.0, "stoop_large": 1.0}}, "both must be > 0"),
    ({**MIX, "stoop_back_slope_deg": None}, "motion mix .* no value for 'stoop_back_slope_deg'"),
])
def test_a_bad_measured_mix_is_refused_by_name(mix, match):
    with pytest.raises(FeaturesFileError, match=match) as caught:
        motion_blend_rates({**TABLE, "motion_mix": {"arm_swing_large+stoop_large": mix}}, person(**_motion()))
    assert "standard_models.json" in str(caught.value)


def test_the_asymmetry_noise_is_one_walks_when_the_table_keeps_the_walks():
    # Rows that are means of two walks reading +10 % and -10 %: symmetric on average.
    walks = {name: [_motion(front=(126.0, 114.0)), _motion(front=(114.0, 126.0))] for name in MOTION}
    assert arm_asymmetry_noise(TABLE) == 0.0
    assert arm_asymmetry_noise({**TABLE, "measured_walks": {"motion": walks}}) == pytest.approx(0.06)


# The body models walking the leaning model: the large builds hide only 3 % of its arms.
TABLE_WITH_LEAN_WALKS = {**TABLE_WITH_BODY_WALKS, "measured": {
    **TABLE_WITH_BODY_WALKS["measured"],
    "body_lean": {name: _motion(front=(120.0 * r, 120.0 * r), back=(80.0 * r, 80.0 * r), slope_deg=15.0)
                  for name, r in (("tall_large", 0.97), ("tall_small", 1.03), ("short_large", 0.97),
                                  ("short_small", 1.03))}}}


def test_a_large_body_hides_less_of_a_leaning_walks_arms():
    effects = blend.body_effects(TABLE_WITH_LEAN_WALKS, {"tall_large": 1.0})
    assert effects == {"arm_swing": pytest.approx(0.9), "arm_swing_lean": pytest.approx(0.97)}
    # The stoop_large walk on the tall_large body: 3 % less arm, not 10 % ...
    leaning = person(**_motion(front=(116.4, 116.4), back=(77.6, 77.6), slope_deg=15.0, curvature=0.15))
    result = motion_blend_rates(TABLE_WITH_LEAN_WALKS, leaning, body_rates={"tall_large": 1.0})
    assert_valid(result, MOTION_MODELS)
    assert result.rates["stoop_large"] == pytest.approx(1.0, abs=1e-6)
    assert result.body_effects["arm_swing"] == pytest.approx(0.97)
    assert result.measured["arm_swing"] == pytest.approx(200.0)
    # ... which the average walk's effect alone took for a larger swing.
    average_only = motion_blend_rates(TABLE_WITH_BODY_WALKS, leaning, body_rates={"tall_large": 1.0})
    assert average_only.rates["arm_swing_large"] > 0.02
    # The average walk on that body keeps the average walk's effect.
    upright = person(**_motion(front=(108.0, 108.0), back=(72.0, 72.0)))
    result = motion_blend_rates(TABLE_WITH_LEAN_WALKS, upright, body_rates={"tall_large": 1.0})
    assert result.rates["average"] == pytest.approx(1.0, abs=1e-6)
    assert result.body_effects["arm_swing"] == pytest.approx(0.9)


def test_referring_divides_the_arm_areas_and_copies_the_rest():
    walker = person(height_m=1.8, arm_swing_front_left=90.0, arm_swing_back_left=45.0, arm_swing_front_right=81.0,
                    arm_swing_back_right=36.0, stoop_back_slope_deg=6.0, leg_phase_asymmetry_frames=1.5)
    referred = blend.refer_to_motion_body(walker, {"arm_swing": 0.9})
    assert referred["arm_swing_front_left"] == pytest.approx(100.0)
    assert referred["arm_swing_back_right"] == pytest.approx(40.0)
    assert (referred["height_m"], referred["stoop_back_slope_deg"], referred["leg_phase_asymmetry_frames"]) == \
        (1.8, 6.0, 1.5)
    # Asymmetry is a ratio of the two arms: referring keeps it.
    before, after = asymmetry_controls(walker), asymmetry_controls(referred)
    assert after.arm_swing_scale_left == pytest.approx(before.arm_swing_scale_left)
    assert after.arm_swing_scale_right == pytest.approx(before.arm_swing_scale_right)
    assert blend.refer_to_motion_body(walker, {}) == walker.to_dict()
    with pytest.raises(FeaturesFileError, match="arm_swing ratio"):
        blend.refer_to_motion_body(walker, {"arm_swing": 0.0})
