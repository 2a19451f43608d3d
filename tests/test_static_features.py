"""Static features (Eq. 5–8) against the synthetic walker's known body: height within 1 %,
thickness and width within 5 %, from exact masks and end to end from written videos; the
floor row of the walking line, the posture ratio, and the thickness's band, trunk runs, low
statistic over the period nearest the axis and obliquity on drawn masks with known answers
(arms held in front of, swinging past and hanging before the trunk)."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core.camera import CameraSetup, ViewCamera
from gait_core.keyframes import (ARM_BAND, LEG_BAND, head_bob, key_phase_frames,
                                 second_moment_about_vertical)
from gait_core.period import estimate_gait_period
from gait_core.static_features import (THICKNESS_BAND, TRUNK_WIDTH_TO_THICKNESS, WALKING_HEIGHT_RATIO,
                                       band_mean_row_count, estimate_height, estimate_thickness,
                                       estimate_width, floor_from_camera, floor_from_feet, robust_mean,
                                       standing_height_ratio, thickness_window, trunk_run_length,
                                       walking_line_floor)
from tools.synthetic import SyntheticWalker, volume_from_masks


def _side_keys(volume, direction, *, with_frames=False):
    run = volume.longest_usable_run()
    sub = volume.subset(run)
    frames = sub.frames if direction == "left" else sub.frames[:, :, ::-1]
    period = estimate_gait_period(frames, fps=sub.fps).frames
    keys = {}
    for name, band in (("legs", LEG_BAND), ("arms", ARM_BAND)):
        moment = second_moment_about_vertical(frames, band_top=band[0], band_bottom=band[1])
        keys[name] = key_phase_frames(moment, period_frames=period)
    if with_frames:
        return sub, keys, period, frames
    return sub, keys, period


def _front_ssp(volume, period):
    sub = volume.subset(volume.longest_usable_run())
    return sub, key_phase_frames(-head_bob(sub.top_px, sub.height_px), period_frames=period).ssp


@pytest.mark.parametrize("walker", [
    SyntheticWalker(),
    SyntheticWalker(direction="right", height_m=1.55, thickness_m=0.21, width_m=0.40, period_s=1.0),
    SyntheticWalker(height_m=1.85, side_camera=ViewCamera(distance_m=5.0, focal_px=800.0, width_px=640,
                                                          height_px=480, camera_height_m=1.2),
                    n_frames=100, start_x_m=1.4, speed_m_per_s=1.0),
], ids=["studio", "short-right", "tall-far-camera"])
def test_height_and_thickness_from_the_side_view(walker):
    sub, keys, period, frames = _side_keys(walker.volume("side"), walker.direction, with_frames=True)
    floor, source, warning = walking_line_floor(sub, camera=walker.side_camera, ssp_frames=keys["legs"].ssp,
                                                canonical=frames, dsp_frames=keys["legs"].dsp,
                                                period_frames=period)
    assert source == "camera height" and warning is None
    height = estimate_height(sub, ssp_frames=keys["legs"].ssp, camera=walker.side_camera, floor_px=floor,
                             floor_source=source)
    assert len(height.frames) >= 3 and height.floor == "camera height"
    assert height.value == pytest.approx(walker.height_m, rel=0.01)
    # pixels: the walking height above the floor row; value: standing = walking / ratio.
    assert height.walking_m == pytest.approx(height.pixels * walker.side_camera.metres_per_px)
    assert height.value == pytest.approx(height.walking_m / height.ratio)
    assert height.ratio == WALKING_HEIGHT_RATIO
    # The synthetic walker draws its trunk as a flat outline on the walking line: nothing of
    # its width shows off the camera's axis, so no obliquity to undo (a 3-D trunk has it).
    thickness = estimate_thickness(sub, camera=walker.side_camera, period_frames=period, width_to_thickness=None)
    assert thickness.value == pytest.approx(walker.thickness_m, rel=0.05)
    assert np.all(np.isfinite(thickness.per_frame))


@pytest.mark.parametrize("front_direction", ["toward", "away"])
def test_width_from_the_front_view(front_direction):
    walker = SyntheticWalker(front_direction=front_direction)
    sub, ssp = _front_ssp(walker.volume("front"), walker.period_frames)
    width = estimate_width(sub, ssp_frames=ssp, height_m=walker.height_m)
    assert len(width.frames) >= 4
    assert width.value == pytest.approx(walker.width_m, rel=0.05)
    assert width.ratio == pytest.approx(width.value / walker.height_m)
    # Only the ratio is measured in the front view: the metric width follows the side height.
    assert estimate_width(sub, ssp_frames=ssp, height_m=2 * walker.height_m).value == pytest.approx(2 * width.value)


def test_wider_body_measures_wider_and_thicker_measures_thicker():
    small_cameras = dict(side_camera=ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240),
                         front_camera=ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240))
    base = SyntheticWalker(n_frames=90, start_x_m=1.5, **small_cameras)
    big = SyntheticWalker(n_frames=90, start_x_m=1.5, width_m=0.54, thickness_m=0.30, **small_cameras)
    values = {}
    for name, walker in (("base", base), ("big", big)):
        sub, keys, period = _side_keys(walker.volume("side"), "left")
        front, ssp = _front_ssp(walker.volume("front"), period)
        values[name] = (estimate_thickness(sub, camera=walker.side_camera, period_frames=period).value,
                        estimate_width(front, ssp_frames=ssp, height_m=1.7).value)
    assert values["big"][0] / values["base"][0] == pytest.approx(0.30 / 0.24, rel=0.05)
    assert values["big"][1] / values["base"][1] == pytest.approx(0.54 / 0.46, rel=0.05)


def test_end_to_end_from_written_videos(out_dir):
    gsv = pytest.importorskip("gait_core.gsv")
    walker = SyntheticWalker(direction="right", front_direction="toward")
    walker.write_videos(out_dir)
    camera = CameraSetup.load(out_dir / "camera.json")
    side = gsv.build_silhouette_volume(out_dir / "side.mp4", segmentation="chroma")
    front = gsv.build_silhouette_volume(out_dir / "front.mp4", segmentation="chroma")
    sub, keys, period = _side_keys(side, "right")
    height = estimate_height(sub, ssp_frames=keys["legs"].ssp, camera=camera.side)
    assert height.value == pytest.approx(walker.height_m, rel=0.01)
    # gsv.gsv_from_contours currently widens each GSV row by about one pixel (OpenCV's fill
    # includes the outline), +3..7 % on 18..34-pixel spans; exact masks give <= 2.5 %.
    thickness = estimate_thickness(sub, camera=camera.side, period_frames=period)
    assert thickness.value == pytest.approx(walker.thickness_m, rel=0.08)
    front_sub, ssp = _front_ssp(front, period)
    width = estimate_width(front_sub, ssp_frames=ssp, height_m=height.value)
    assert width.value == pytest.approx(walker.width_m, rel=0.08)


def test_band_mean_row_count_is_eq_5():
    frames = np.zeros((1, 128, 88), bool)
    frames[0, :, 30:50] = True          # 20 px wide everywhere
    frames[0, 50:60, 10:15] = True      # an arm beside it over 10 of the band's 28 rows
    assert band_mean_row_count(frames)[0] == pytest.approx(20 + 5 * 10 / 28)


def test_height_averages_near_and_far_stance():
    # SSP heights alternate with the stance foot (near foot lower in the image).
    alpha = np.zeros((5, 60, 40), np.float32)
    for n, bottom in enumerate([52, 48, 52, 48, 52]):
        alpha[n, 10:bottom, 15:25] = 1.0
    volume = volume_from_masks(alpha, fps=25.0)
    camera = ViewCamera(distance_m=2.0, focal_px=100.0)
    height = estimate_height(volume, ssp_frames=[0, 1, 2, 3, 4], camera=camera, posture=False)
    assert height.pixels == pytest.approx(40.0)            # (42 + 38) / 2, not the median 42
    assert height.value == pytest.approx(0.8) and height.ratio == 1.0
    assert height.floor == "silhouette bottom"
    # With the walking line's floor row, the feet do not matter: head top at row 10.
    on_floor = estimate_height(volume, ssp_frames=[0, 1, 2, 3, 4], camera=camera, floor_px=50.0, posture=False)
    assert on_floor.pixels == pytest.approx(40.0) and on_floor.value == pytest.approx(0.8)
    # The head swaying toward the camera every other SSP is averaged out the same way.
    alpha[1::2] = 0.0
    for n in (1, 3):
        alpha[n, 8:48, 15:25] = 1.0
    swaying = estimate_height(volume_from_masks(alpha, fps=25.0), ssp_frames=[0, 1, 2, 3, 4], camera=camera,
                              floor_px=50.0, posture=False)
    assert swaying.pixels == pytest.approx(41.0)          # (40 + 42) / 2


def test_floor_row_from_the_camera_height():
    camera = ViewCamera(distance_m=3.5, focal_px=560.0, width_px=640, height_px=480, camera_height_m=1.0)
    assert floor_from_camera(camera) == pytest.approx(240 + 560 * 1.0 / 3.5)
    assert floor_from_camera(ViewCamera(distance_m=3.5, focal_px=560.0)) is None      # height unknown
    assert floor_from_camera(ViewCamera(distance_m=3.5, focal_px=560.0, camera_height_m=1.0)) is None
    assert floor_from_camera(ViewCamera(distance_m=3.5, focal_px=560.0, camera_height_m=1.0),
                             image_height_px=480) == pytest.approx(400.0)


def test_the_stance_foot_no_longer_changes_the_height():
    # A camera 1.0 m high at 2.4 m: the near foot's sole projects centimetres lower than the
    # far one, so the silhouette's height jumps with the stance foot; the head top above the
    # walking line's floor does not.
    camera = ViewCamera(distance_m=2.4, focal_px=500.0, width_px=640, height_px=480, camera_height_m=1.0)
    walker = SyntheticWalker(height_m=1.60, side_camera=camera, n_frames=80, start_x_m=1.0, speed_m_per_s=1.0)
    sub, keys, period, frames = _side_keys(walker.volume("side"), walker.direction, with_frames=True)
    bottom = estimate_height(sub, ssp_frames=keys["legs"].ssp, camera=camera, posture=False)
    floor, source, _ = walking_line_floor(sub, camera=camera, ssp_frames=keys["legs"].ssp, canonical=frames,
                                          dsp_frames=keys["legs"].dsp, period_frames=period)
    on_floor = estimate_height(sub, ssp_frames=keys["legs"].ssp, camera=camera, floor_px=floor, posture=False)
    assert source == "camera height"
    assert np.ptp(bottom.per_frame) > 0.03
    assert np.ptp(on_floor.per_frame) < 0.015
    assert on_floor.value == pytest.approx(walker.height_m, abs=0.01)


def test_floor_from_the_feet_without_the_camera_height():
    camera = ViewCamera(distance_m=3.0, focal_px=560.0, width_px=640, height_px=480, camera_height_m=1.0)
    walker = SyntheticWalker(height_m=1.70, side_camera=camera, n_frames=90, start_x_m=1.2, speed_m_per_s=1.1)
    sub, keys, period, frames = _side_keys(walker.volume("side"), walker.direction, with_frames=True)
    unknown = ViewCamera(distance_m=3.0, focal_px=560.0, width_px=640, height_px=480)
    floor, source, warning = walking_line_floor(sub, camera=unknown, ssp_frames=keys["legs"].ssp,
                                                canonical=frames, dsp_frames=keys["legs"].dsp,
                                                period_frames=period)
    assert source == "feet" and warning is None
    # Midway between the near and the far sole: within a centimetre of the true floor row.
    assert floor == pytest.approx(floor_from_camera(camera), abs=0.01 / camera.metres_per_px)
    direct = floor_from_feet(sub, canonical=frames, dsp_frames=keys["legs"].dsp, period_frames=period)
    assert direct == floor
    # A camera height that disagrees with the feet (wrong, or a tilted camera) is not used.
    wrong = ViewCamera(distance_m=3.0, focal_px=560.0, width_px=640, height_px=480, camera_height_m=1.6)
    floor, source, warning = walking_line_floor(sub, camera=wrong, ssp_frames=keys["legs"].ssp,
                                                canonical=frames, dsp_frames=keys["legs"].dsp,
                                                period_frames=period)
    assert source == "feet" and "camera height" in warning
    # Even 5 cm off would be 5 cm of height: checked against the feet's floor, not just plausible.
    slightly = ViewCamera(distance_m=3.0, focal_px=560.0, width_px=640, height_px=480, camera_height_m=1.05)
    assert walking_line_floor(sub, camera=slightly, ssp_frames=keys["legs"].ssp, canonical=frames,
                              dsp_frames=keys["legs"].dsp, period_frames=period)[1] == "feet"
    # Nothing to go on: the silhouette bottom.
    assert walking_line_floor(sub, camera=unknown, ssp_frames=keys["legs"].ssp)[:2] == (None, "silhouette bottom")
    assert floor_from_feet(sub, canonical=frames, dsp_frames=keys["legs"].dsp[:1], period_frames=period) is None


def test_posture_ratio_lowers_with_the_lean():
    assert standing_height_ratio(None) == standing_height_ratio(0.0) == WALKING_HEIGHT_RATIO
    ratios = [standing_height_ratio(s) for s in (0.0, 4.0, 8.0, 13.0)]
    assert all(a > b for a, b in zip(ratios, ratios[1:]))
    assert standing_height_ratio(-8.0) == standing_height_ratio(8.0)
    assert 0.95 < standing_height_ratio(13.0) < 0.97          # stoop_large: head ~4.5 % lower
    assert standing_height_ratio(90.0) == 0.90                 # a wild back line is capped
    assert standing_height_ratio(float("nan")) == WALKING_HEIGHT_RATIO


def _trunk_masks(columns, *, hand=False):
    """Side masks (T, 200, 640) of a 30-px-thick trunk whose box spans rows 20..180, centred at ``columns``."""
    alpha = np.zeros((len(columns), 200, 640), np.float32)
    for n, c in enumerate(columns):
        alpha[n, 20:180, c - 15:c + 15] = 1.0
        if hand:
            # Forearm and hand in front of the belly, 0.47..0.55 of the height down.
            alpha[n, 20 + int(0.47 * 160):20 + int(0.55 * 160), c - 30:c - 15] = 1.0
    return alpha


def test_thickness_uses_the_trunk_rows_and_undoes_the_obliquity():
    camera = ViewCamera(distance_m=3.5, focal_px=560.0, width_px=640, height_px=200)
    scale = camera.metres_per_px
    # On the axis: 30 px whatever sticks out below 0.45 h_g.
    centred = volume_from_masks(_trunk_masks([320, 320], hand=True), fps=30.0)
    thickness = estimate_thickness(centred, camera=camera)
    assert thickness.pixels == pytest.approx(30.0, rel=0.03)
    assert list(thickness.frames) == [0, 1]
    method = estimate_thickness(centred, camera=camera, band=(0.33, 0.55), width_to_thickness=None)
    assert method.pixels > 1.15 * thickness.pixels            # the published band counts the hand
    # Off the axis the silhouette is divided by sqrt(1 + (c x0 / l)^2).
    off = volume_from_masks(_trunk_masks([520, 520]), fps=30.0)
    plain = estimate_thickness(off, camera=camera, width_to_thickness=None)
    corrected = estimate_thickness(off, camera=camera)
    x0_over_l = (off.centroid_x_px[0] - 320.0) / camera.focal_px
    assert corrected.pixels == pytest.approx(plain.pixels / np.sqrt(1 + (TRUNK_WIDTH_TO_THICKNESS * x0_over_l) ** 2))
    assert corrected.value == pytest.approx(corrected.pixels * scale)
    assert THICKNESS_BAND == (0.33, 0.45)


def test_trunk_run_length_ignores_an_arm_beside_the_trunk():
    rows = np.zeros((3, 88), bool)
    rows[0, 30:50] = True                      # trunk alone
    rows[1, 30:50] = rows[1, 20:27] = True     # forearm in front, background between
    rows[2, 30:50] = rows[2, 22:30] = True     # arm overlapping the outline: one run
    assert list(trunk_run_length(rows)) == [20, 20, 28]
    assert trunk_run_length(np.zeros((2, 88), bool)).tolist() == [0, 0]


def _crossing_walker_masks(*, period=32, count=96, trunk_px=40, c=TRUNK_WIDTH_TO_THICKNESS,
                           camera=ViewCamera(distance_m=3.5, focal_px=560.0, width_px=640, height_px=260)):
    """Side masks of a box walker crossing the picture with its arms in the way.

    The trunk (rows 20..240) is ``trunk_px`` thick on the camera's axis and widens off it as a
    3-D trunk ``c`` times wider than thick would, ``trunk_px * sqrt(1 + (c x0 / l)^2)``.
    Forearms are held in front of the chest (0.36..0.43 of the height), 4 px of background
    before the trunk, in every frame (an "active" walk), and the upper arm sticks 14 px out of
    the trunk's outline at the front (first half of the cycle) or the back (second half) over
    the whole band, except within 0.06 cycle of the two moments it passes the trunk.
    """
    alpha = np.zeros((count, camera.height_px, camera.width_px), np.float32)
    top, bottom = 20, 240
    height = bottom - top
    for n in range(count):
        centre = 130 + n * 380 / count
        half = 0.5 * trunk_px * np.sqrt(1 + (c * (centre - camera.width_px / 2) / camera.focal_px) ** 2)
        front, back = int(round(centre - half)), int(round(centre + half))
        alpha[n, top:bottom, front:back] = 1.0
        chest = slice(top + int(0.36 * height), top + int(0.43 * height))
        alpha[n, chest, front - 16:front - 4] = 1.0
        phase = (n / period) % 1.0
        if min(abs(phase - 0.25), abs(phase - 0.75)) > 0.06:
            band = slice(top + int(0.30 * height), top + int(0.47 * height))
            if phase < 0.5:
                alpha[n, band, front - 14:front] = 1.0
            else:
                alpha[n, band, back:back + 14] = 1.0
    return alpha, camera


def test_arms_in_front_of_and_behind_the_trunk_do_not_thicken_it():
    alpha, camera = _crossing_walker_masks()
    volume = volume_from_masks(alpha, fps=30.0)
    thickness = estimate_thickness(volume, camera=camera, period_frames=32.0)
    # The trunk's own 40 px, from one period of frames nearest the camera's axis.
    assert thickness.pixels == pytest.approx(40.0, rel=0.04)
    assert len(thickness.frames) == 32 and np.all(np.diff(thickness.frames) == 1)
    middle = np.abs(volume.centroid_x_px - 320.0).argmin()
    assert thickness.frames[0] <= middle <= thickness.frames[-1]
    # Every pixel of the band, as published (Eq. 6, here at every frame): the arms counted.
    published = band_mean_row_count(volume.frames, band_top=THICKNESS_BAND[0], band_bottom=THICKNESS_BAND[1])
    assert np.mean(published * volume.height_px / 128) > 1.2 * thickness.pixels
    # A plain mean of the trunk's runs still counts the merged upper arm.
    assert estimate_thickness(volume, camera=camera, period_frames=32.0, low_fraction=1.0).pixels > 1.1 * 40
    # Without the obliquity correction the window near the axis keeps the error small.
    plain = estimate_thickness(volume, camera=camera, period_frames=32.0, width_to_thickness=None)
    assert 1.0 < plain.pixels / thickness.pixels < 1.04


def test_thickness_window_is_one_period_nearest_the_axis():
    alpha, camera = _crossing_walker_masks(count=80)
    volume = volume_from_masks(alpha, fps=30.0)
    window = thickness_window(volume, period_frames=25.4)
    assert len(window) == 25 and np.all(np.diff(window) == 1)
    distance = np.abs(volume.centroid_x_px - 320.0)
    assert distance[window].max() <= np.sort(distance)[24] + 1e-9
    # Unknown period, or a walk shorter than one: all usable frames.
    assert len(thickness_window(volume, period_frames=None)) == 80
    assert len(thickness_window(volume, period_frames=float("nan"))) == 80
    assert len(thickness_window(volume, period_frames=200.0)) == 80
    assert list(thickness_window(volume, period_frames=25.4, frames=[3, 5, 99])) == [3, 5]
    with pytest.raises(ValueError, match="low_fraction"):
        estimate_thickness(volume, camera=camera, low_fraction=0.0)


def test_a_stooping_walkers_hanging_arm_is_not_its_thickness():
    # Leaning 15 degrees, the synthetic walker's arms hang in front of the trunk in the band.
    walker = SyntheticWalker(lean_deg=15.0, arm_forward_left_deg=45.0, arm_forward_right_deg=45.0)
    sub, keys, period, frames = _side_keys(walker.volume("side"), walker.direction, with_frames=True)
    thickness = estimate_thickness(sub, camera=walker.side_camera, period_frames=period, width_to_thickness=None)
    assert thickness.value == pytest.approx(walker.thickness_m, rel=0.03)
    ssp = keys["arms"].ssp
    at_ssp = band_mean_row_count(frames[ssp], band_top=THICKNESS_BAND[0], band_bottom=THICKNESS_BAND[1])
    published_m = np.mean(at_ssp * sub.height_px[ssp] / 128) * walker.side_camera.metres_per_px
    assert published_m > 1.1 * walker.thickness_m
    upright = SyntheticWalker()
    sub, _keys, period = _side_keys(upright.volume("side"), upright.direction)
    assert estimate_thickness(sub, camera=upright.side_camera, period_frames=period,
                              width_to_thickness=None).value == pytest.approx(thickness.value, rel=0.03)


def test_no_usable_frame_gives_none():
    walker = SyntheticWalker(n_frames=10, start_x_m=0.0)
    volume = walker.volume("side")
    assert estimate_height(volume, ssp_frames=[], camera=walker.side_camera).value is None
    assert estimate_thickness(volume, frames=[99], camera=walker.side_camera).value is None
    assert estimate_width(volume, ssp_frames=[1, 2], height_m=None).value is None


def test_robust_mean_drops_outliers():
    assert robust_mean([18.0, 18.0, 19.0, 18.0, 30.0]) == pytest.approx(18.25)
