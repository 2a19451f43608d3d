"""Dynamic features against the synthetic walker: speed and direction, near leg and leg-phase
asymmetry (Eq. 9–12), arm swing and its sides (Eq. 13–15), stoop (section 2.5.3)."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core.camera import ViewCamera
from gait_core.dynamic_features import (REACH_BAND, arm_passing_frames, arm_swing, canonical_frames, foot_moments,
                                        front_back_lines, front_direction, front_leg_moment,
                                        front_reach_times, k_curvature, leg_phase_asymmetry, near_leg,
                                        stoop, walking_velocity)
from gait_core.keyframes import ARM_BAND, LEG_BAND, key_phase_frames, second_moment_about_vertical
from tools.synthetic import SyntheticWalker

SMALL = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
SMALL_FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)


def _side(walker: SyntheticWalker):
    """Canonical run frames, leg and arm key frames, and the run's offset in the walk."""
    volume = walker.volume("side")
    run = volume.longest_usable_run()
    frames = canonical_frames(volume.frames[run], direction=walker.direction)
    keys = {}
    for name, band in (("legs", LEG_BAND), ("arms", ARM_BAND)):
        moment = second_moment_about_vertical(frames, band_top=band[0], band_bottom=band[1])
        keys[name] = key_phase_frames(moment, period_frames=walker.period_frames)
    return frames, keys, run.start


@pytest.mark.parametrize("direction, speed", [("left", 1.2), ("right", 1.2), ("left", 0.8), ("right", 1.5)])
def test_speed_within_2_percent_and_direction(direction, speed):
    walker = SyntheticWalker(direction=direction, speed_m_per_s=speed, period_s=1.34 / speed * 1.0,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    volume = walker.volume("side")
    velocity = walking_velocity(volume.subset(volume.longest_usable_run()), camera=SMALL)
    assert velocity.direction == direction
    assert velocity.speed_m_per_s == pytest.approx(speed, rel=0.02)
    assert np.sign(velocity.px_per_frame) == (-1 if direction == "left" else 1)


def test_a_walker_who_does_not_move_has_no_speed_or_direction():
    walker = SyntheticWalker(speed_m_per_s=0.0, n_frames=60, start_x_m=0.0, side_camera=SMALL,
                             front_camera=SMALL_FRONT)
    velocity = walking_velocity(walker.volume("side"), camera=SMALL)
    assert velocity.speed_m_per_s is None and velocity.direction is None


@pytest.mark.parametrize("front, expected", [("toward", "toward"), ("away", "away")])
def test_front_direction_from_the_silhouette_growing_or_shrinking(front, expected):
    walker = SyntheticWalker(front_direction=front, side_camera=SMALL, front_camera=SMALL_FRONT)
    assert front_direction(walker.volume("front")) == expected


@pytest.mark.parametrize("direction", ["left", "right"])
def test_near_leg_and_the_leg_in_front(direction):
    walker = SyntheticWalker(direction=direction, period_s=1.1, side_camera=SMALL, front_camera=SMALL_FRONT)
    frames, keys, offset = _side(walker)
    legs = near_leg(frames, leg_ssp=keys["legs"].ssp, direction=direction)
    assert legs.near_side == direction and legs.confidence > 0.05
    truth = walker.truth()
    # At each drawn heel strike the striking leg is in front.
    for side in ("right", "left"):
        for frame in truth[f"{side}_heel_strike_frames"]:
            if 3 <= frame - offset < len(frames) - 3:
                assert legs.front_leg_at(frame - offset) == side


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize("asymmetry", [-4.0, 0.0, 4.0])
def test_leg_phase_asymmetry(direction, asymmetry):
    walker = SyntheticWalker(direction=direction, asymmetry_frames=asymmetry, period_s=1.2, speed_m_per_s=1.1,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    frames, keys, _ = _side(walker)
    legs = near_leg(frames, leg_ssp=keys["legs"].ssp, direction=direction)
    result = leg_phase_asymmetry(keys["legs"], legs)
    assert len(result.left_swings) >= 1 and len(result.right_swings) >= 1
    if asymmetry:
        assert np.sign(result.frames) == np.sign(asymmetry)
    assert result.frames == pytest.approx(asymmetry, abs=1.5)


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize("asymmetry", [-4.0, 0.0, 4.0])
def test_leg_phase_asymmetry_timed_on_the_front_leg_reach(direction, asymmetry):
    walker = SyntheticWalker(direction=direction, asymmetry_frames=asymmetry, period_s=1.2, speed_m_per_s=1.1,
                             side_camera=SMALL, front_camera=SMALL_FRONT)
    frames, keys, offset = _side(walker)
    legs = near_leg(frames, leg_ssp=keys["legs"].ssp, direction=direction)
    reach = front_reach_times(front_leg_moment(frames), dsp_time=keys["legs"].dsp_time,
                              ssp_time=keys["legs"].ssp_time, period_frames=walker.period_frames)
    assert np.all(np.isfinite(reach))
    # The reach is the end of the swing: within a frame of the drawn heel strikes.
    strikes = np.sort(walker.truth()["left_heel_strike_frames"] + walker.truth()["right_heel_strike_frames"])
    for time in reach + offset:
        assert np.min(np.abs(strikes - time)) < 1.0
    result = leg_phase_asymmetry(keys["legs"], legs, dsp_time=reach)
    assert np.array_equal(result.times, reach)
    if asymmetry:
        assert np.sign(result.frames) == np.sign(asymmetry)
    assert result.frames == pytest.approx(asymmetry, abs=1.5)


def test_front_leg_moment_sees_the_front_half_below_the_knee_only():
    frames = np.zeros((1, 128, 88), bool)
    frames[0, 120, 10] = True      # front half, in the band: (10.5 - 44)^2
    frames[0, 120, 60] = True      # back half: not counted
    frames[0, 60, 10] = True       # front half, above the knee: not counted
    assert REACH_BAND == (0.7, 1.0)
    assert front_leg_moment(frames)[0] == pytest.approx((10.5 - 44) ** 2)


def test_front_reach_times_peak_and_edges():
    t = np.arange(60, dtype=float)
    curve = np.maximum(0.0, 100.0 - (t - 20.4) ** 2) + np.maximum(0.0, 100.0 - (t - 36.2) ** 2)
    reach = front_reach_times(curve, dsp_time=[21.5, 37.0, 58.0, np.nan], period_frames=32.0)
    assert reach[:2] == pytest.approx([20.4, 36.2], abs=0.05)
    assert np.isnan(reach[2]) and np.isnan(reach[3])     # rising into the walk's end; no DSP
    assert np.all(np.isnan(front_reach_times(curve[:3], dsp_time=[1.0], period_frames=32.0)))
    # A long double support (a slow walk) puts the legs' maximum well after the reach: the
    # search then spans the half cycle between the SSPs around the DSP.
    late = [26.0, 42.0]
    assert np.isnan(front_reach_times(curve, dsp_time=late, period_frames=32.0)[0])
    reach = front_reach_times(curve, dsp_time=late, ssp_time=[12.0, 28.5, 44.0], period_frames=32.0)
    assert reach == pytest.approx([20.4, 36.2], abs=0.05)


def test_leg_phase_asymmetry_skips_untimed_double_supports():
    frames = np.zeros((60, 128, 88), bool)
    frames[:, 124, 0:30] = True    # the front foot low: even intervals' leg in front is near
    frames[10:25, 124, :] = False
    frames[10:25, 124, 58:88] = True
    legs = near_leg(frames, leg_ssp=[10, 25, 40], direction="left")
    keys = key_phase_frames(np.cos(np.arange(60) * 4 * np.pi / 30.0), period_frames=30.0)
    times = np.array([3.0, 18.0, 34.0, 47.0])
    full = leg_phase_asymmetry(keys, legs, dsp_time=times)
    assert len(full.left_swings) + len(full.right_swings) == 3
    gap = leg_phase_asymmetry(keys, legs, dsp_time=np.array([3.0, np.nan, 34.0, 47.0]))
    assert len(gap.left_swings) + len(gap.right_swings) == 1


def _arm_areas(**options):
    walker = SyntheticWalker(period_s=1.1, side_camera=SMALL, front_camera=SMALL_FRONT, **options)
    frames, keys, _ = _side(walker)
    legs = near_leg(frames, leg_ssp=keys["legs"].ssp, direction=walker.direction)
    return arm_swing(frames, arm_keys=keys["arms"], legs=legs, period_frames=walker.period_frames)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_larger_arm_swing_sweeps_a_larger_area(direction):
    small = _arm_areas(direction=direction, arm_forward_left_deg=12, arm_forward_right_deg=12,
                       arm_backward_left_deg=8, arm_backward_right_deg=8)
    large = _arm_areas(direction=direction, arm_forward_left_deg=32, arm_forward_right_deg=32,
                       arm_backward_left_deg=26, arm_backward_right_deg=26)
    for name in ("front_left", "front_right", "back_left", "back_right"):
        assert getattr(large, name) > 1.5 * getattr(small, name), name


@pytest.mark.parametrize("direction", ["left", "right"])
def test_arm_swing_is_assigned_to_the_right_arm(direction):
    # The far arm is partly hidden and smaller, so a clear difference is needed to win on
    # the far side; both walking directions put each arm once on each side.
    forward = _arm_areas(direction=direction, arm_forward_left_deg=35, arm_forward_right_deg=10)
    assert forward.front_left > 1.5 * forward.front_right
    forward = _arm_areas(direction=direction, arm_forward_left_deg=10, arm_forward_right_deg=35)
    assert forward.front_right > 1.5 * forward.front_left
    backward = _arm_areas(direction=direction, arm_backward_left_deg=32, arm_backward_right_deg=5)
    assert backward.back_left > 1.5 * backward.back_right
    # Every half cycle knows its forward arm, and the sheet's whole-pixel masks show the
    # sub-pixel areas to within a pixel per band row.
    assert all(h.forward_arm in ("left", "right") for h in backward.half_cycles)
    rows = 0.5 * 128 - 0.156 * 128
    assert all(abs(h.front_mask.sum() - h.front_area) <= rows and abs(h.back_mask.sum() - h.back_area) <= rows
               for h in backward.half_cycles)
    assert backward.representative() in backward.half_cycles


def test_arm_swing_does_not_count_trunk_drift_as_sweep():
    # Arms held still: the centroid-centred GSV still moves the trunk by a pixel or two as the
    # legs swing; registered on the head, little is swept forward compared with swinging arms.
    still = _arm_areas(arm_forward_left_deg=0, arm_forward_right_deg=0, arm_backward_left_deg=0,
                       arm_backward_right_deg=0)
    swinging = _arm_areas()
    for name in ("front_left", "front_right"):
        assert getattr(still, name) < 0.3 * getattr(swinging, name), name


def test_arm_swing_without_leg_labels_has_no_sides():
    walker = SyntheticWalker(period_s=1.1, side_camera=SMALL, front_camera=SMALL_FRONT)
    frames, keys, _ = _side(walker)
    result = arm_swing(frames, arm_keys=keys["arms"], legs=None, period_frames=walker.period_frames)
    assert result.front_left is None and result.back_right is None
    assert result.half_cycles and all(h.front_area > 0 for h in result.half_cycles)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_stoop_slope_follows_the_drawn_lean(direction):
    slopes = []
    for lean in (0.0, 8.0, 16.0):
        walker = SyntheticWalker(direction=direction, lean_deg=lean, side_camera=SMALL, front_camera=SMALL_FRONT)
        frames, keys, _ = _side(walker)
        result = stoop(frames, ssp_frames=keys["arms"].ssp)
        slopes.append(result.slope_deg)
        assert result.slope_deg == pytest.approx(lean, abs=2.0)
    assert slopes[0] < slopes[1] < slopes[2]


def test_hunched_upper_back_has_a_larger_curvature():
    values = []
    for bend in (0.0, 25.0):
        walker = SyntheticWalker(upper_back_curvature_deg=bend, side_camera=SMALL, front_camera=SMALL_FRONT)
        frames, keys, _ = _side(walker)
        values.append(stoop(frames, ssp_frames=keys["arms"].ssp).curvature_rad)
    assert values[1] > values[0] + 0.02


def test_k_curvature_sign_and_size():
    y = np.arange(40, dtype=float)
    assert np.allclose(k_curvature(10 + 0.3 * y, y), 0.0)
    # A circle of radius 100 bulging to the right (a convex back in a canonical frame).
    x = 20 + np.sqrt(100.0 ** 2 - (y - 20) ** 2)
    turning = k_curvature(x, y, k=8)
    assert len(turning) == 40 - 16
    assert np.allclose(turning, 8 / 100, rtol=0.05)
    assert np.all(k_curvature(40 - x, y, k=8) < 0)


def test_front_back_lines_and_foot_moments():
    frame = np.zeros((128, 88), bool)
    frame[20:64, 30:50] = True
    rows, front, back = front_back_lines(frame)
    assert rows[0] == 20 and rows[-1] == 63
    assert np.all(front == 30) and np.all(back == 50)
    frames = np.zeros((1, 128, 88), bool)
    frames[0, 127, 10] = True      # front half, (127.5 - 116.992)^2
    frames[0, 120, 60] = True      # back half
    s_front, s_back = foot_moments(frames)
    y_line = 0.914 * 128
    assert s_front[0] == pytest.approx((127.5 - y_line) ** 2)
    assert s_back[0] == pytest.approx((120.5 - y_line) ** 2)


def test_canonical_frames_mirror_a_walk_to_the_right():
    frames = np.zeros((1, 4, 6), bool)
    frames[0, :, 0] = True
    assert canonical_frames(frames, direction="left")[0, 0, 0]
    assert canonical_frames(frames, direction="right")[0, 0, 5]
    with pytest.raises(ValueError):
        canonical_frames(frames, direction="up")


@pytest.mark.parametrize("direction", ["left", "right"])
def test_stoop_from_the_arms_passing_frames_follows_the_lean(direction):
    # The analysis' reading: frames midway between arm DSPs, innermost back edge over three.
    slopes = []
    for lean in (0.0, 8.0, 16.0):
        walker = SyntheticWalker(direction=direction, lean_deg=lean, side_camera=SMALL, front_camera=SMALL_FRONT)
        frames, keys, _ = _side(walker)
        passing = arm_passing_frames(keys["arms"].dsp, period_frames=walker.period_frames, n_frames=len(frames))
        assert len(passing) >= 2
        # Each a quarter period before the next arm DSP (midway between two DSPs).
        dsp = np.asarray(keys["arms"].dsp)
        assert all(abs(dsp[dsp > p][0] - p - walker.period_frames / 4) <= 1.5 for p in passing)
        result = stoop(frames, ssp_frames=passing, line_window_frames=1)
        assert result.slope_deg == pytest.approx(lean, abs=2.0)
        slopes.append(result.slope_deg)
    assert slopes[0] < slopes[1] < slopes[2]


def test_stance_soles_decide_the_near_leg_when_they_differ():
    walker = SyntheticWalker(period_s=1.1, side_camera=SMALL, front_camera=SMALL_FRONT)
    frames, keys, _ = _side(walker)
    ssp, dsp = keys["legs"].ssp, np.asarray(keys["legs"].dsp)
    by_moments = near_leg(frames, leg_ssp=ssp, direction=walker.direction)
    assert by_moments.cue == "foot moments" and by_moments.even_leg_is_near is not None
    # Soles that put the *other* parity's front foot lower (nearer) overrule Eq. 9-12 ...
    parity = (np.searchsorted(by_moments.boundaries, dsp, side="right") - 1) % 2
    lower_when_odd = np.where(parity == 1, 400.0, 392.0) if by_moments.even_leg_is_near \
        else np.where(parity == 0, 400.0, 392.0)
    by_soles = near_leg(frames, leg_ssp=ssp, direction=walker.direction, dsp_frames=dsp,
                        front_sole_px=lower_when_odd)
    assert by_soles.cue == "soles" and by_soles.sole_gap_px == pytest.approx(8.0 if not by_moments.even_leg_is_near
                                                                             else -8.0)
    assert by_soles.even_leg_is_near is (not by_moments.even_leg_is_near)
    assert by_soles.front_leg_at(dsp[0]) != by_moments.front_leg_at(dsp[0])
    # ... but soles level within a pixel (a camera at floor height) leave it to Eq. 9-12.
    level = near_leg(frames, leg_ssp=ssp, direction=walker.direction, dsp_frames=dsp,
                     front_sole_px=400.0 + 0.2 * (parity == 1))
    assert level.cue == "foot moments" and level.even_leg_is_near is by_moments.even_leg_is_near


def test_band_edges_from_coverage_find_a_blurred_step_edge_to_a_hundredth_of_a_pixel():
    """Each band row's front and back edges from the GSV's coverage: a step edge at any
    sub-pixel position, blurred as the GSV's bilinear resampling blurs it, is found within
    0.02 px; without coverage the edges are whole pixels."""
    from gait_core.dynamic_features import _band_edges

    width = 40
    x = np.arange(width) + 0.5
    fronts = np.linspace(10.0, 11.0, 9)             # edge coordinates
    backs = np.linspace(25.0, 26.0, 9)
    coverage = np.zeros((len(fronts), 6, width), np.uint8)
    for t, (front, back) in enumerate(zip(fronts, backs)):
        # Coverage of each pixel [i, i + 1) by [front, back), then a 1-px tent (bilinear) blur.
        exact = np.clip(np.minimum(x + 0.5, back) - np.maximum(x - 0.5, front), 0.0, 1.0)
        blurred = np.convolve(exact, [0.25, 0.5, 0.25], mode="same")
        coverage[t] = np.rint(255 * blurred)
    frames = coverage >= 128
    front, back = _band_edges(frames, slice(1, 5), coverage)
    assert np.allclose(front, fronts[:, None], atol=0.02)
    assert np.allclose(back, backs[:, None], atol=0.02)
    whole_front, whole_back = _band_edges(frames, slice(1, 5))
    assert np.all(whole_front == np.round(whole_front)) and np.all(whole_back == np.round(whole_back))
    # Empty rows stay NaN either way.
    empty = np.zeros((1, 6, width), np.uint8)
    assert np.isnan(_band_edges(empty >= 128, slice(0, 6), empty)[0]).all()


def _arm_swing_spread(walkers) -> tuple[np.ndarray, np.ndarray]:
    """Each arm's (front + back) swing of each walk through the whole side analysis, and the
    spread (max − min) / mean of each arm over the walks."""
    from gait_core.analysis import analyse_side
    from gait_core.gsv import build_silhouette_volume

    readings = []
    for walker in walkers:
        _, bgr = walker.render("side")
        side = analyse_side(build_silhouette_volume(bgr, fps=walker.fps), walker.camera_setup().side)
        readings.append((side.arm_swing_front_left + side.arm_swing_back_left,
                         side.arm_swing_front_right + side.arm_swing_back_right))
    readings = np.array(readings)
    return readings, (readings.max(axis=0) - readings.min(axis=0)) / readings.mean(axis=0)


def test_arm_swing_does_not_depend_on_where_the_pixel_grid_falls():
    """The same synthetic walk, its start moved by a quarter of an image pixel at a time:
    the arm swing of each arm reads within 3 %.  With all-or-nothing edge pixels it read up
    to 10 % apart, which was the closed-loop benchmark's noise floor."""
    base = SyntheticWalker(n_frames=80, start_x_m=1.8)
    px_per_m = base.side_camera.focal_px / base.side_camera.distance_m
    readings, spread = _arm_swing_spread(
        SyntheticWalker(n_frames=80, start_x_m=1.8 + quarter / (4 * px_per_m)) for quarter in range(4))
    assert np.all(spread <= 0.03), f"arm swing spread {spread} over {readings.tolist()}"


def test_arm_swing_does_not_depend_on_the_phase_the_frames_sample():
    """The same synthetic walk, started a quarter of a frame later in its gait phase at a
    time: the arm swing of each arm reads within 5 %.  Counting every half cycle alike, the
    first one came and went with the phase and the arms read up to 22 % apart."""
    period_frames = SyntheticWalker(n_frames=80, start_x_m=1.8).period_frames
    readings, spread = _arm_swing_spread(
        SyntheticWalker(n_frames=80, start_x_m=1.8, phase0=quarter / (4 * period_frames)) for quarter in range(4))
    assert np.all(spread <= 0.05), f"arm swing spread {spread} over {readings.tolist()}"


def test_arm_swing_parallax_correction_steadies_walks_started_at_other_phases(monkeypatch):
    """The same synthetic walk started a third of a cycle apart: off the optical axis the
    arms shift against the trunk's outline (the near arm ahead, the far arm behind), so which
    half cycles fall near the picture's sides changed each arm's reading by up to 11 %.  The
    parallax correction brings both arms closer together, to within 10 %."""
    from gait_core import dynamic_features

    def walks():
        return (SyntheticWalker(n_frames=80, start_x_m=1.8, phase0=k / 3) for k in range(3))

    corrected, spread = _arm_swing_spread(walks())
    monkeypatch.setattr(dynamic_features, "ARM_PARALLAX_PX", dict.fromkeys(dynamic_features.ARM_PARALLAX_PX, 0.0))
    _, spread_uncorrected = _arm_swing_spread(walks())
    assert np.all(spread <= 0.10), f"arm swing spread {spread} over {corrected.tolist()}"
    assert np.all(spread < spread_uncorrected), (spread, spread_uncorrected)


def test_view_tangents_point_the_way_the_walker_goes():
    from gait_core.dynamic_features import view_tangents

    centroids = np.array([100.0, 320.0, 540.0])
    left = view_tangents(centroids, image_width_px=640, focal_px=560.0, direction="left")
    right = view_tangents(centroids, image_width_px=640, focal_px=560.0, direction="right")
    # Walking left, the left part of the picture lies ahead: positive there.
    assert left[0] > 0 > left[2] and left[1] == 0.0 and np.allclose(right, -left)
    assert left[0] == pytest.approx(220.0 / 560.0)
    with pytest.raises(ValueError, match="direction"):
        view_tangents(centroids, image_width_px=640, focal_px=560.0, direction="toward")


def test_half_cycles_weigh_less_toward_the_image_sides_and_the_run_ends():
    from gait_core.dynamic_features import view_weights

    weights = view_weights(np.linspace(0.0, 640.0, 9), image_width_px=640, focal_px=560.0)
    assert weights[4] == pytest.approx(1.0) and weights[0] == pytest.approx(0.0, abs=1e-6)
    assert np.all(np.diff(weights[:5]) > 0) and np.allclose(weights, weights[::-1])
    # This phase puts an arm DSP so early that its half cycle starts at the run's first frame.
    period_frames = SyntheticWalker(n_frames=80, start_x_m=1.8).period_frames
    walker = SyntheticWalker(n_frames=80, start_x_m=1.8, phase0=1 / (4 * period_frames))
    frames, keys, start = _side(walker)
    volume = walker.volume("side")
    sub_weights = view_weights(volume.centroid_x_px[start:start + len(frames)],
                               image_width_px=volume.image_width_px, focal_px=walker.side_camera.focal_px)
    swing = arm_swing(frames, arm_keys=keys["arms"], legs=None, period_frames=walker.period_frames,
                      view_weight=sub_weights)
    weights = [half.weight for half in swing.half_cycles]
    assert all(0.0 <= w <= 1.0 for w in weights)
    # The half cycle that starts right at the run's first frame barely counts.
    assert min(weights) < 0.1 < max(weights)
    with pytest.raises(ValueError, match="view_weight"):
        arm_swing(frames, arm_keys=keys["arms"], legs=None, period_frames=walker.period_frames,
                  view_weight=sub_weights[:-1])
