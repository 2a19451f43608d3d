"""Property-based fuzzing of the measurement stages and the blend solver (hypothesis).

For random silhouettes -- blobs, noise, holes, empty frames, cut walks, walkers with torn
limbs -- and random features files and standard-model tables, each stage either returns a
result without NaN or infinity anywhere a user could see it, or raises one of the typed
input errors (``GaitInputError`` subclasses).  Anything else (an IndexError, a ValueError
from numpy, a NaN in a feature) is a bug the test reports with the smallest example.

Runs are deterministic (``derandomize``) and short (about 30 s in all); set
``GAIT_FUZZ_EXAMPLES=500`` to search longer, with fresh random examples.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, Phase, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from gait_core import GaitFeatures, GaitInputError, ViewCamera  # noqa: E402
from gait_core.analysis import analyse_front, analyse_side  # noqa: E402
from gait_core.blend import (BODY_MODELS, MOTION_MODELS, asymmetry_controls, body_blend_rates,  # noqa: E402
                             motion_blend_rates, solve_blend_rates)
from gait_core.gsv import build_silhouette_volume  # noqa: E402
from gait_core.keyframes import key_phase_frames, second_moment_about_vertical  # noqa: E402
from gait_core.period import estimate_gait_period  # noqa: E402
from tools.synthetic import SyntheticWalker  # noqa: E402
from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX  # noqa: E402

_EXTRA = int(os.environ.get("GAIT_FUZZ_EXAMPLES", "0"))


def fuzz(examples: int, *, shrink: bool = True):
    """Deterministic and modest by default; ``GAIT_FUZZ_EXAMPLES`` asks for a longer random search."""
    phases = [Phase.explicit, Phase.reuse, Phase.generate] + ([Phase.target, Phase.shrink] if shrink else [])
    return settings(max_examples=_EXTRA or examples, deadline=None, database=None, derandomize=not _EXTRA,
                    phases=phases, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                          HealthCheck.function_scoped_fixture])


FPS = 30.0
SMALL = ViewCamera(distance_m=3.5, focal_px=140.0, width_px=160, height_px=120, camera_height_m=1.0, fps=FPS)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=140.0, width_px=160, height_px=120, camera_height_m=1.0, fps=FPS)


def assert_finite(value, where="result"):
    """No NaN or infinity anywhere in ``value`` (numbers, arrays, containers, dataclass fields)."""
    if value is None or isinstance(value, (str, bool)):
        return
    if isinstance(value, (int, float, np.number)):
        assert math.isfinite(float(value)), f"{where} = {value!r}"
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert np.all(np.isfinite(value)), f"{where} has non-finite entries"
    elif isinstance(value, dict):
        for key, item in value.items():
            assert_finite(item, f"{where}[{key!r}]")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            assert_finite(item, f"{where}[{i}]")


FLOAT_FEATURES = ("height_m", "thickness_m", "gait_period_frames", "gait_period_s", "cadence_steps_per_min",
                  "speed_m_per_s", "step_length_m", "stride_length_m", "leg_phase_asymmetry_frames",
                  "arm_swing_front_left", "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right",
                  "stoop_back_slope_deg", "stoop_back_curvature", "height_px", "thickness_px", "speed_px_per_frame")


# --------------------------------------------------------------------------- random silhouettes
def random_masks(seed: int, count: int, height: int, width: int, *, blobs: int, noise: float, holes: int,
                 empty: float) -> np.ndarray:
    """(T, H, W) uint8 0/255: moving ellipses and rectangles, salt noise, holes, empty frames."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    masks = np.zeros((count, height, width), bool)
    shapes = [(rng.uniform(0, width), rng.uniform(0, height), rng.uniform(1, width / 2), rng.uniform(1, height / 1.5),
               rng.uniform(-3, 3), rng.integers(2)) for _ in range(blobs)]
    for t in range(count):
        for cx, cy, rx, ry, vx, box in shapes:
            x = cx + vx * t
            if box:
                masks[t] |= (np.abs(xx - x) < rx) & (np.abs(yy - cy) < ry)
            else:
                masks[t] |= ((xx - x) / rx) ** 2 + ((yy - cy) / ry) ** 2 < 1
        if noise:
            masks[t] ^= rng.random((height, width)) < noise
        for _ in range(holes):
            y0, x0 = rng.integers(0, height), rng.integers(0, width)
            masks[t, y0:y0 + rng.integers(1, 12), x0:x0 + rng.integers(1, 12)] = False
        if rng.random() < empty:
            masks[t] = False
    return masks.astype(np.uint8) * 255


mask_parameters = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1), "count": st.integers(1, 70), "height": st.integers(8, 72),
    "width": st.integers(8, 96), "blobs": st.integers(0, 4), "noise": st.sampled_from([0.0, 0.0, 0.01, 0.2]),
    "holes": st.integers(0, 6), "empty": st.sampled_from([0.0, 0.1, 0.5, 1.0])})


@pytest.fixture(scope="module")
def walk_masks():
    """Real silhouettes of the synthetic walker, side and front (130 frames, 160×120, bool)."""
    base = SyntheticWalker(side_camera=SMALL, front_camera=SMALL_FRONT, n_frames=130, speed_m_per_s=0.95)
    return {view: base.render(view, colour=False)[0] > 0.5 for view in ("side", "front")}


def damaged_walk(masks: np.ndarray, seed: int, *, start: int, length: int, noise: float, holes: int,
                 empty: float, tear: float) -> np.ndarray:
    """The walker's masks cut to ``masks[start:start + length]`` with noise, holes (tearing limbs
    off), empty frames and torn frames (the lower part of the body missing)."""
    rng = np.random.default_rng(seed)
    out = masks[start:start + length].copy()
    count, height, width = out.shape
    for t in range(count):
        if noise:
            out[t] ^= rng.random((height, width)) < noise
        for _ in range(holes):
            y0, x0 = rng.integers(0, height), rng.integers(0, width)
            out[t, y0:y0 + rng.integers(1, 20), x0:x0 + rng.integers(1, 8)] = False
        if rng.random() < tear:
            out[t, rng.integers(height // 3, height):] = False
        if rng.random() < empty:
            out[t] = False
    return out.astype(np.uint8) * 255


walk_damage = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1), "start": st.integers(0, 40),
    "length": st.one_of(st.integers(1, 130), st.integers(70, 130)),
    "noise": st.sampled_from([0.0, 0.0, 0.0, 0.001, 0.02]), "holes": st.integers(0, 4),
    "empty": st.sampled_from([0.0, 0.0, 0.05, 0.3]), "tear": st.sampled_from([0.0, 0.0, 0.05, 0.3])})


# --------------------------------------------------------------------------- stages
@fuzz(40)
@given(mask_parameters)
def test_silhouette_volume_of_random_masks(params):
    masks = random_masks(**params)
    try:
        volume = build_silhouette_volume(masks, segmentation="mask", fps=FPS)
    except GaitInputError as error:
        assert error.message and "\n" not in error.message
        return
    count = params["count"]
    assert len(volume) == count and volume.frames.shape == (count, GSV_HEIGHT_PX, GSV_WIDTH_PX)
    assert volume.frames.dtype == bool and volume.has_person.any() and volume.usable.any()
    person = volume.has_person
    for name in ("top_px", "bottom_px", "left_px", "right_px", "centroid_x_px"):
        values = getattr(volume, name)
        # NaN exactly where there is nobody (documented), finite and inside the image elsewhere.
        assert np.all(np.isfinite(values[person])) and np.all(np.isnan(values[~person])), name
    assert np.all(volume.bottom_px[person] > volume.top_px[person])
    assert np.all((volume.top_px[person] >= 0) & (volume.bottom_px[person] <= params["height"]))
    assert not volume.frames[~person].any()


@fuzz(40)
@given(mask_parameters, st.floats(5.0, 120.0))
def test_gait_period_of_random_gsv(params, fps):
    params = {**params, "height": GSV_HEIGHT_PX, "width": GSV_WIDTH_PX, "count": params["count"] + 20}
    frames = random_masks(**params) > 0
    try:
        period = estimate_gait_period(frames, fps=fps, source="<fuzz>")
    except GaitInputError as error:
        assert "<fuzz>" in error.message
        return
    assert 0.6 * 0.95 <= period.seconds <= 2.0 * 1.05
    assert period.frames * 1.5 <= len(frames)
    assert_finite([period.frames, period.seconds, period.peak_value, period.step_frames, period.autocorrelation])


@fuzz(60)
@given(mask_parameters, st.floats(0.0, 0.99), st.floats(0.01, 1.0), st.floats(-5.0, 200.0),
       st.sampled_from(["moment", "zeros", "constant", "nan", "inf", "huge"]))
def test_second_moment_and_key_phase_frames(params, top, span, period_frames, curve):
    params = {**params, "height": GSV_HEIGHT_PX, "width": GSV_WIDTH_PX}
    frames = random_masks(**params) > 0
    bottom = min(1.0, top + span)
    moment = second_moment_about_vertical(frames, band_top=top, band_bottom=bottom)
    assert moment.shape == (len(frames),) and np.all(np.isfinite(moment)) and np.all(moment >= 0)
    if curve == "zeros":
        moment = np.zeros_like(moment)
    elif curve == "constant":
        moment = np.full_like(moment, 7.0)
    elif curve == "nan":
        moment[len(moment) // 2] = np.nan
    elif curve == "inf":
        moment[0] = np.inf
    elif curve == "huge":
        moment = moment * 1e300
    keys = key_phase_frames(moment, period_frames=period_frames)
    for name in ("ssp", "dsp"):
        index = np.asarray(getattr(keys, name))
        assert index.dtype.kind == "i" and np.all((index >= 0) & (index < len(frames))), name
        assert_finite(getattr(keys, f"{name}_time"), f"{name}_time")


@fuzz(60, shrink=False)
@given(mask_parameters, st.floats(5.0, 60.0))
def test_key_phase_frames_alternate_and_increase(params, period_frames):
    """KeyPhaseFrames promises SSP and DSP frames that increase and alternate, for any curve."""
    frames = random_masks(**{**params, "height": GSV_HEIGHT_PX, "width": GSV_WIDTH_PX}) > 0
    keys = key_phase_frames(second_moment_about_vertical(frames, band_top=0.5, band_bottom=1.0),
                            period_frames=period_frames)
    events = keys.ordered()
    assert all(a[0] != b[0] and a[1] < b[1] for a, b in zip(events, events[1:])), \
        f"ssp {keys.ssp.tolist()}, dsp {keys.dsp.tolist()} for period {period_frames:.2f}"


@fuzz(40)
@given(walk_damage)
def test_side_analysis_of_damaged_walks(walk_masks, damage):
    masks = damaged_walk(walk_masks["side"], **damage)
    try:
        volume = build_silhouette_volume(masks, segmentation="mask", fps=FPS)
        result = analyse_side(volume, SMALL)
    except GaitInputError as error:
        event(type(error).__name__)
        assert error.message and "\n" not in error.message
        return
    event("measured")
    for name in FLOAT_FEATURES:
        value = getattr(result, name)
        assert value is None or math.isfinite(value), f"{name} = {value!r}"
    assert result.walking_direction_side in (None, "left", "right")
    features = GaitFeatures(**result.feature_values())
    again = GaitFeatures.from_dict(json.loads(features.to_json()))   # strict JSON: no NaN
    assert again.to_dict() == features.to_dict()


@fuzz(20)
@given(walk_damage, st.one_of(st.none(), st.floats(0.5, 2.5)), st.one_of(st.none(), st.floats(-10.0, 80.0)))
def test_front_analysis_of_damaged_walks(walk_masks, damage, height_m, period_frames):
    masks = damaged_walk(walk_masks["front"], **damage)
    try:
        volume = build_silhouette_volume(masks, segmentation="mask", fps=FPS)
        result = analyse_front(volume, height_m=height_m, period_frames=period_frames)
    except GaitInputError as error:
        event(type(error).__name__)
        assert error.message and "\n" not in error.message
        return
    event("measured")
    assert result.walking_direction_front in (None, "toward", "away")
    for name in ("width_m", "width_to_height", "period_frames"):
        value = getattr(result, name)
        assert value is None or (math.isfinite(value) and value > 0), f"{name} = {value!r}"
    assert_finite(result.feature_values(), "front features")


# --------------------------------------------------------------------------- files and solver
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
              st.text(max_size=8)),
    lambda children: st.one_of(st.lists(children, max_size=3), st.dictionaries(st.text(max_size=6), children,
                                                                              max_size=3)),
    max_leaves=6)

VALID_FEATURES = GaitFeatures(height_m=1.7, width_m=0.45, thickness_m=0.24, gait_period_s=1.1,
                              gait_period_frames=33.0, cadence_steps_per_min=109.0, speed_m_per_s=1.2,
                              step_length_m=0.66, stride_length_m=1.32, arm_swing_front_left=250.0,
                              leg_phase_asymmetry_frames=-0.5, stoop_back_slope_deg=2.0,
                              walking_direction_side="left", key_frames={"ssp": [10, 27], "dsp": [2, 18]},
                              fps_side=30.0, frames_used_side=80).to_dict()


@fuzz(150)
@given(st.lists(st.tuples(st.sampled_from([*VALID_FEATURES, "colour", "schema"]), json_values,
                          st.sampled_from(["set", "delete"])), max_size=4))
def test_features_from_hand_edited_dicts(edits):
    data = json.loads(json.dumps(VALID_FEATURES))
    for key, value, action in edits:
        if action == "delete":
            data.pop(key, None)
        else:
            data[key] = value
    try:
        features = GaitFeatures.from_dict(data, source="edited.json")
    except GaitInputError as error:
        assert error.message.startswith("edited.json: ") and "\n" not in error.message
        return
    text = features.to_json()                 # allow_nan=False: raises on any NaN/inf
    assert GaitFeatures.from_dict(json.loads(text)).to_dict() == json.loads(text)


finite = st.floats(-1e6, 1e6, allow_nan=False)
measured_value = st.one_of(st.none(), finite, st.just(float("nan")), st.just(float("inf")), st.just(1e300),
                           st.just("tall"), st.booleans())


@fuzz(60)
@given(st.integers(1, 6), st.integers(1, 4), st.data())
def test_blend_solver_of_random_tables(n_models, n_features, data):
    features = [f"f{j}" for j in range(n_features)]
    models = {f"m{i}": {f: data.draw(finite) for f in features} for i in range(n_models)}
    measured = {f: data.draw(measured_value) for f in features}
    try:
        result = solve_blend_rates(models, measured)
    except GaitInputError as error:
        assert error.message and "\n" not in error.message
        return
    rates = np.array(list(result.rates.values()))
    assert np.all(np.isfinite(rates)) and np.all(rates >= 0) and rates.sum() == pytest.approx(1.0, abs=1e-6)
    assert_finite(result.to_dict(), "blend result")
    json.dumps(result.to_dict(), allow_nan=False)


feature_value = st.one_of(st.none(), st.floats(0.01, 5.0), st.floats(-1e4, 1e4), st.just(0.0))


STANDARD_MODELS = Path(__file__).resolve().parents[1] / "blend_assets" / "standard_models.json"


@pytest.fixture(scope="module")
def standard_table():
    """The standard-model table the add-on ships."""
    path = STANDARD_MODELS
    if not path.is_file():
        pytest.skip(f"{path} is not built yet (python3 build.py assets)")
    return json.loads(path.read_text(encoding="utf-8"))


@fuzz(30)
@given(st.fixed_dictionaries({name: feature_value for name in (
    "height_m", "width_m", "thickness_m", "step_length_m", "gait_period_frames", "arm_swing_front_left",
    "arm_swing_front_right", "arm_swing_back_left", "arm_swing_back_right", "stoop_back_slope_deg",
    "stoop_back_curvature", "leg_phase_asymmetry_frames")}))
def test_blend_rates_of_random_people_on_the_standard_models(standard_table, values):
    body_rates = None
    for solve, models in ((body_blend_rates, BODY_MODELS), (motion_blend_rates, MOTION_MODELS)):
        try:
            result = (solve(standard_table, values) if body_rates is None
                      else solve(standard_table, values, body_rates=body_rates))
        except GaitInputError as error:
            assert error.message and "\n" not in error.message
            continue
        assert set(result.rates) == set(models)
        assert sum(result.rates.values()) == pytest.approx(1.0, abs=1e-6)
        assert_finite(result.to_dict(), solve.__name__)
        if solve is body_blend_rates:   # the motion solve refers the arm swing to the motion models' body
            body_rates = result.rates
    try:
        controls = asymmetry_controls(values)
    except GaitInputError:
        return
    assert_finite(controls.to_dict(), "asymmetry controls")
