"""The 7 standard walk motions: normative curves, foot contact, orderings, and the Blender actions.

The numpy checks use ``blend_assets.gait_kinematics``; the Blender checks write the actions
with ``blend_assets.motion`` onto the real character rig (``blend_assets.character``), or a
bare armature from ``skeleton.py`` when the character module is not there, and measure the
armature as Blender evaluates it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from blend_assets import gait_kinematics as gk
from gait_core.errors import GaitInputError

SKATE_LIMIT_M = 0.02
PHASE = np.linspace(0.0, 1.0, 401)


@pytest.fixture(scope="module")
def cycles():
    return {m: gk.walk_cycle(m) for m in gk.MODEL_NAMES}


@pytest.fixture(scope="module")
def metrics(cycles):
    return {m: gk.cycle_metrics(c) for m, c in cycles.items()}


def _at(curve, pct):
    return float(np.interp(pct / 100.0, PHASE, curve))


def _in(curve, lo_pct, hi_pct):
    return curve[(PHASE >= lo_pct / 100.0) & (PHASE <= hi_pct / 100.0)]


def _skate_over_cycles(cycle, *, samples_per_cycle=128, n_cycles=3):
    frames = np.arange(n_cycles * samples_per_cycle, dtype=float)
    *_rest, contacts = cycle.world(frames, period_frames=samples_per_cycle)
    return gk.foot_skate_m(contacts)


# ----- curves ------------------------------------------------------------------------------
def test_fourier_curves_are_periodic_and_fit_their_tables():
    for name, coeffs in gk.NORMATIVE_FOURIER.items():
        assert gk.eval_fourier(coeffs, 0.0) == pytest.approx(gk.eval_fourier(coeffs, 1.0), abs=1e-9)
        assert gk.eval_fourier_derivative(coeffs, 0.0) == pytest.approx(
            gk.eval_fourier_derivative(coeffs, 1.0), abs=1e-7)
    for name, table in gk.NORMATIVE_TABLES_DEG.items():
        pct, deg = np.array(table, float).T
        fitted = gk.normative_curve_deg(name, pct / 100.0)
        assert np.max(np.abs(fitted - deg)) < 1.5, name


def test_animated_curves_loop_with_continuous_slope(cycles):
    """Across the loop seam (phase 1 -> 0) every animated angle is as smooth as elsewhere."""
    step = 1.0 / 128
    phase = np.arange(128) * step
    for model, cycle in cycles.items():
        angles = cycle.angles_deg(phase)
        again = cycle.angles_deg(phase + 1.0)
        for key, values in angles.items():
            assert np.allclose(values, again[key], atol=1e-9), (model, key)
            # Second differences: a kink at the seam would stand out against the interior.
            second = values[2:] - 2 * values[1:-1] + values[:-2]
            seam = values[1] - 2 * values[0] + values[-1]
            assert abs(seam) <= 1.5 * np.abs(second).max() + 1e-6, (model, key)


def test_average_hits_the_normative_key_values(cycles):
    a = cycles["average"].angles_deg(PHASE)
    hip, knee, ankle = a["hip_flexion.R"], a["knee_flexion.R"], a["ankle_dorsiflexion.R"]
    # Hip: ~+30 at heel strike, ~-10 at ~50 %.
    assert _at(hip, 0) == pytest.approx(30.0, abs=3.0)
    assert _in(hip, 45, 60).min() == pytest.approx(-10.0, abs=3.0)
    # Knee: ~5 at heel strike, 15-20 in loading, ~5 in mid-stance, ~60 peak at ~70-73 %.
    assert _at(knee, 0) == pytest.approx(5.0, abs=3.0)
    assert 14.0 <= _in(knee, 5, 25).max() <= 21.0
    assert _in(knee, 30, 50).min() <= 8.0
    assert _in(knee, 60, 85).max() == pytest.approx(60.0, abs=4.0)
    assert 68.0 <= 100 * PHASE[np.argmax(knee)] <= 76.0
    # Ankle: ~0 at heel strike, -5..-7 in loading, ~+10 at ~45 %, -15..-20 at toe-off (~62 %).
    assert _at(ankle, 0) == pytest.approx(0.0, abs=3.0)
    assert -8.0 <= _in(ankle, 0, 15).min() <= -4.0
    assert _at(ankle, 45) == pytest.approx(10.0, abs=3.0)
    assert -21.0 <= _in(ankle, 58, 68).min() <= -14.0
    # Shoulder swings +-(8..15) opposite to the hip; elbow 20-40.
    shoulder = a["shoulder_flexion.R"]
    assert 16.0 <= np.ptp(shoulder) <= 30.0
    assert np.corrcoef(shoulder, hip)[0, 1] < -0.7
    assert 20.0 <= a["elbow_flexion.R"].mean() <= 40.0
    # The left side is the right one half a cycle later.
    assert np.interp(0.25, PHASE, a["knee_flexion.L"]) == pytest.approx(
        np.interp(0.75, PHASE, knee), abs=0.5)


# ----- foot contact ------------------------------------------------------------------------
@pytest.mark.parametrize("model", gk.MODEL_NAMES)
def test_planted_feet_do_not_slide(model, cycles):
    assert _skate_over_cycles(cycles[model]) <= SKATE_LIMIT_M
    # on the action's own frames too (32 per cycle)
    assert _skate_over_cycles(cycles[model], samples_per_cycle=gk.CYCLE_FRAMES) <= SKATE_LIMIT_M


def test_random_mixes_do_not_slide():
    rng = np.random.default_rng(20240611)
    for i in range(4):
        rates = dict(zip(gk.MODEL_NAMES, rng.dirichlet(np.full(len(gk.MODEL_NAMES), 0.6))))
        asymmetry = {"leg_phase": float(rng.uniform(-0.05, 0.05)),
                     "arm_front_L": float(rng.uniform(0.5, 1.5))} if i % 2 else None
        cycle = gk.mix_cycle(rates, asymmetry=asymmetry, speed_scale=[1.0, 0.85, 1.0, 1.15][i])
        assert _skate_over_cycles(cycle) <= SKATE_LIMIT_M, (rates, asymmetry)


def test_feet_stay_on_the_floor_and_clear_it_in_swing(cycles):
    for model, cycle in cycles.items():
        *_rest, contacts = cycle.world(np.arange(256.0), period_frames=128)
        assert contacts[..., 2].min() > -0.003, model  # no sinking into the floor
        assert gk.cycle_metrics(cycle)["swing_clearance_m"] >= 0.008, model


def test_foot_skate_measures_a_sliding_foot():
    t = np.arange(40)
    planted = np.zeros((40, 1, 3))
    planted[:, 0, 1] = -0.004 * t  # 4 mm per sample along the floor
    assert gk.foot_skate_m(planted) == pytest.approx(0.156, abs=1e-9)
    lifted = planted.copy()
    lifted[:, 0, 2] = 0.05  # the same motion 5 cm up in the air is not a contact
    assert gk.foot_skate_m(lifted) == 0.0


# ----- the models --------------------------------------------------------------------------
def test_step_length_and_speed(metrics):
    avg = metrics["average"]
    assert 0.65 <= avg["step_m"] <= 0.75
    assert 1.2 <= avg["speed_mps"] <= 1.4
    assert metrics["stride_large"]["step_m"] > avg["step_m"] > metrics["stride_small"]["step_m"]
    assert metrics["stride_large"]["step_m"] / avg["step_m"] == pytest.approx(1.2, abs=0.06)
    assert metrics["stride_small"]["step_m"] / avg["step_m"] == pytest.approx(0.8, abs=0.06)
    for model in ("arm_swing_large", "arm_swing_small", "stoop_large", "stoop_small"):
        assert metrics[model]["step_m"] == pytest.approx(avg["step_m"], rel=0.02)


def test_arm_swing_ordering(metrics):
    avg = metrics["average"]["arm_swing_deg"]
    assert metrics["arm_swing_large"]["arm_swing_deg"] / avg == pytest.approx(1.6, abs=0.12)
    assert metrics["arm_swing_small"]["arm_swing_deg"] / avg == pytest.approx(0.4, abs=0.08)


def test_trunk_lean_ordering(metrics):
    assert 15.0 <= metrics["stoop_large"]["trunk_lean_deg"] <= 20.0
    assert 1.0 <= metrics["average"]["trunk_lean_deg"] <= 6.0
    assert -3.0 <= metrics["stoop_small"]["trunk_lean_deg"] <= 1.0


def test_stoop_rounds_the_upper_back(cycles):
    """Stoop large bends the chest and neck further than the lower spine (a rounded back)."""
    heads, tails, *_ = cycles["stoop_large"].world(np.arange(32.0), period_frames=32)
    i = gk.skeleton.BONE_NAMES.index
    lower = heads[:, i("chest")] - heads[:, i("spine")]
    upper = heads[:, i("head")] - heads[:, i("neck")]
    tilt = lambda v: np.degrees(np.arctan2(-v[:, 1], v[:, 2])).mean()  # noqa: E731
    assert tilt(upper) > tilt(lower) + 10.0


def test_speed_scale_reaches_the_requested_stride():
    base = gk.mix_cycle({"average": 1.0})
    faster = gk.mix_cycle({"average": 1.0}, speed_scale=1.15)
    assert faster.stride_m / base.stride_m == pytest.approx(1.15, abs=0.01)


def test_leg_phase_asymmetry_moves_the_left_heel_strike():
    cycle = gk.mix_cycle({"average": 1.0}, asymmetry={"leg_phase": 0.05})
    n = 200
    *_rest, contacts = cycle.world(np.arange(n, dtype=float), period_frames=n)
    heel_l = contacts[:, gk.CONTACT_POINT_NAMES.index("heel.L"), 2]
    lands = [k for k in range(1, n) if heel_l[k] < 1e-3 <= heel_l[k - 1]]
    assert len(lands) == 1 and lands[0] / n == pytest.approx(0.55, abs=0.015)
    assert _skate_over_cycles(cycle) <= SKATE_LIMIT_M


def test_blend_quaternions():
    q = gk.quat_from_axis_angle([1, 0, 0], np.radians([[10.0], [30.0]]))  # (2, 1, 4)
    half = gk.blend_quaternions(q, [0.5, 0.5])
    assert 2 * math.degrees(math.acos(half[0, 0])) == pytest.approx(20.0, abs=1e-6)
    flipped = q * np.array([[[1.0]], [[-1.0]]])  # the same rotations, opposite signs
    assert np.allclose(gk.blend_quaternions(flipped, [0.5, 0.5]), half)
    assert np.allclose(gk.blend_quaternions(q, [0.0, 1.0]), q[1])


def test_bad_blend_inputs_are_reported():
    with pytest.raises(GaitInputError, match="unknown motion model"):
        gk.mix_cycle({"avrage": 1.0})
    with pytest.raises(GaitInputError, match="must be >= 0"):
        gk.mix_cycle({"average": 1.0, "stoop_large": -0.2})
    with pytest.raises(GaitInputError, match="all blend rates are zero"):
        gk.mix_cycle({"average": 0.0})
    with pytest.raises(GaitInputError, match="unknown key"):
        gk.mix_cycle({"average": 1.0}, asymmetry={"arm_left": 1.2})
    with pytest.raises(GaitInputError, match="speed_scale"):
        gk.mix_cycle({"average": 1.0}, speed_scale=3.0)


# ----- Blender -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def blender():
    bpy = pytest.importorskip("bpy")
    from blend_assets import motion

    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        from blend_assets.character import build_character
    except ImportError:
        rig = motion.build_bare_armature("TestRig")
    else:
        rig, _body = build_character(name="MotionTest")
    actions = motion.create_walk_actions(rig)
    return bpy, motion, rig, actions


def _channelbag_fcurves(action):
    from blend_assets import _action_api

    return _action_api.fcurves(action)


@pytest.mark.blender
def test_actions_exist_with_one_common_frame_range(blender):
    bpy, motion, rig, actions = blender
    assert set(actions) == set(gk.MODEL_NAMES)
    for model, action in actions.items():
        assert action.name == f"gait.{model}" and bpy.data.actions[action.name] == action
        assert tuple(action.frame_range) == (0.0, 32.0)
        fcurves = _channelbag_fcurves(action)
        assert len(fcurves) == 4 * len(gk.skeleton.BONE_NAMES) + 6
        assert all(len(fc.keyframe_points) == 33 for fc in fcurves)
        assert action.use_fake_user


@pytest.mark.blender
def test_actions_loop(blender):
    bpy, motion, rig, actions = blender
    for model in ("average", "stoop_large", "stride_large"):
        motion.assign_action(rig, actions[model])
        poses = []
        for frame in (0, 32, 1, 33):
            bpy.context.scene.frame_set(frame)
            poses.append(({b.name: tuple(b.rotation_quaternion) for b in rig.pose.bones},
                          rig.pose.bones["root"].matrix.translation.copy()))
        (q0, root0), (q32, root32), (q1, root1), (q33, root33) = poses
        for name in q0:
            assert np.allclose(q0[name], q32[name], atol=1e-6), (model, name)
            assert np.allclose(q1[name], q33[name], atol=1e-6), (model, name)
        stride = actions[model]["gait_stride_m"]
        # The root advances one stride per cycle toward -Y, also past the keyed range.
        assert (root32 - root0).y == pytest.approx(-stride, abs=1e-4)
        assert (root33 - root1).y == pytest.approx(-stride, abs=1e-4)


@pytest.mark.blender
def test_evaluated_feet_stay_planted(blender):
    bpy, motion, rig, actions = blender
    frames = np.arange(0, 65, dtype=float)
    for model, action in actions.items():
        sampled = motion.sample_action(rig, action, frames)
        # Right foot bone during its flat-foot stance (~12-40 % of the cycle), twice.
        for start in (0, 32):
            ankle = sampled["foot.R"][start + 4:start + 13]
            assert np.ptp(ankle[:, 0]) <= SKATE_LIMIT_M and np.ptp(ankle[:, 1]) <= SKATE_LIMIT_M
        points = np.stack([sampled[n] for n in gk.CONTACT_POINT_NAMES], axis=1)
        assert gk.foot_skate_m(points) <= SKATE_LIMIT_M, model


@pytest.mark.blender
def test_right_heel_strike_at_frame_0_then_left_leg_swings_forward(blender):
    bpy, motion, rig, actions = blender
    sampled = motion.sample_action(rig, actions["average"], [0, 8, 16])
    heel_r, heel_l = sampled["heel.R"], sampled["heel.L"]
    assert heel_r[0, 1] < heel_l[0, 1] - 0.4  # right foot in front (toward -Y)
    assert heel_r[0, 2] < 0.005  # and its heel on the floor
    assert heel_l[1, 2] > 0.03  # left foot in the air in the first half cycle ...
    assert sampled["foot.L"][2, 1] < sampled["foot.L"][0, 1] - 0.5  # ... moving toward -Y
    assert sampled["root"][2, 1] < sampled["root"][0, 1] - 0.4  # the body walks toward -Y


@pytest.mark.blender
def test_mixed_action(blender):
    bpy, motion, rig, actions = blender
    action = motion.mix_walk_actions(
        rig, {"average": 0.5, "stoop_large": 0.3, "arm_swing_large": 0.2}, name="gait.test_mix",
        cycles=2, period_s=1.2, asymmetry={"arm_front_R": 1.3})
    assert tuple(action.frame_range) == (0.0, 72.0)
    assert action["gait_period_frames"] == pytest.approx(36.0)
    sampled = motion.sample_action(rig, action, np.arange(0, 73, dtype=float))
    points = np.stack([sampled[n] for n in gk.CONTACT_POINT_NAMES], axis=1)
    assert gk.foot_skate_m(points) <= SKATE_LIMIT_M
    travelled = sampled["root"][0, 1] - sampled["root"][-1, 1]
    assert travelled == pytest.approx(2 * action["gait_stride_m"], abs=1e-3)
    assert action["gait_speed_mps"] == pytest.approx(action["gait_stride_m"] / 1.2, rel=1e-6)


@pytest.mark.blender
def test_mixed_action_rejects_bad_counts(blender):
    bpy, motion, rig, actions = blender
    with pytest.raises(GaitInputError, match="cycles"):
        motion.mix_walk_actions(rig, {"average": 1.0}, cycles=0)
    with pytest.raises(GaitInputError, match="period_s"):
        motion.mix_walk_actions(rig, {"average": 1.0}, period_s=0.1)
    with pytest.raises(GaitInputError, match="not an armature"):
        motion.create_walk_actions(bpy.data.objects.new("NotARig", None))


def _walk_pose(bpy, rig, frame):
    bpy.context.scene.frame_set(frame)
    return {b.name: tuple(round(v, 6) for v in b.rotation_quaternion) for b in rig.pose.bones}


@pytest.mark.blender
def test_remix_keeps_the_old_action_that_another_rig_and_an_nla_strip_use(blender):
    """Data loss (issue 24): a re-mix under the same name deleted the old action even when
    another rig played it and an NLA strip held it; both became None."""
    bpy, motion, rig, actions = blender
    rates = {"average": 0.7, "stoop_large": 0.3}
    old = motion.mix_walk_actions(rig, rates, name="gait.remix", cycles=1)
    motion.assign_action(rig, old)
    other = motion.build_bare_armature("AnimatorsRig")
    motion.assign_action(other, old)
    holder = bpy.data.objects.new("NlaHolder", None)
    bpy.context.scene.collection.objects.link(holder)
    track = holder.animation_data_create().nla_tracks.new()
    strip = track.strips.new("walk", 1, old)
    old_frames = tuple(old.frame_range)
    pose_before = _walk_pose(bpy, other, 10)

    new = motion.mix_walk_actions(rig, {"average": 0.2, "arm_swing_large": 0.8}, name="gait.remix", cycles=2)
    motion.assign_action(rig, new)

    assert new.name == "gait.remix" and rig.animation_data.action == new
    assert other.animation_data.action is not None and other.animation_data.action == strip.action
    kept = other.animation_data.action
    assert kept != new and kept.name == "gait.remix.previous"
    assert tuple(kept.frame_range) == old_frames and len(_channelbag_fcurves(kept)) > 0
    assert _walk_pose(bpy, other, 10) == pose_before  # still animates the other rig the same way
    assert track.strips["walk"].action == kept


@pytest.mark.blender
def test_remix_of_an_action_only_the_character_uses_replaces_it(blender):
    bpy, motion, rig, actions = blender
    first = motion.mix_walk_actions(rig, {"average": 1.0}, name="gait.own", cycles=1)
    first.use_fake_user = False
    motion.assign_action(rig, first)
    before = len(bpy.data.actions)
    second = motion.mix_walk_actions(rig, {"stoop_large": 1.0}, name="gait.own", cycles=1)
    motion.assign_action(rig, second)
    assert second.name == "gait.own" and len(bpy.data.actions) == before
    assert bpy.data.actions.get("gait.own.previous") is None
