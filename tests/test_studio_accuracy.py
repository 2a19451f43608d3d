"""Accuracy on real renders of the virtual studio: the standard character, 640×480 H.264,
side camera 3.0-3.5 m from the walking line, f = 560 px, camera 1.0 m high.

Two short walks are rendered once for the module (56 frames each, both views, about a
minute in all):

- a symmetric walk (a blended body, the average walk), walking right to left;
- a walk whose left leg swings 0.05 of a cycle longer than the right (``leg_phase`` 0.05:
  +3.2 frames, the benchmark's 20 %-of-a-step threshold), walking left to right, 3.0 m away.

They check the two perspective biases of the method on the studio's geometry: the near leg
being larger and lower in the image made the DSP-to-DSP swings of a symmetric walker
alternate by about 2 frames, and the near foot's sole, ~0.1 m nearer the camera than the
walking line, made the silhouette 2.5-4 cm taller than the walker.
"""
from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blend_assets import character, motion  # noqa: E402
from blend_assets.factory import studio  # noqa: E402
from blend_assets.factory.studio_config import StudioConfig  # noqa: E402
from gait_core.camera import CameraSetup  # noqa: E402
from gait_core.pipeline import measure_walk  # noqa: E402

FRAMES = 56   # 1.75 cycles: enough for the period (1.5 cycles) and one swing of each leg

WALKS = {
    "symmetric": dict(body={"tall_small": 0.5, "short_large": 0.5}, motion={"average": 1.0},
                      asymmetry=None, config=StudioConfig()),
    "left_slower": dict(body={"tall_large": 0.6, "short_small": 0.4},
                        motion={"average": 0.7, "stride_large": 0.3}, asymmetry={"leg_phase": 0.05},
                        config=StudioConfig(side_distance_m=3.0, side_on_walker_left=False)),
}


def _render(folder, *, body, motion_rates, asymmetry, config):
    """Render one walk of the standard character into ``folder``; returns its truth dict."""
    kinds = ("objects", "actions", "meshes", "armatures", "materials", "collections")
    before = {kind: set(getattr(bpy.data, kind)) for kind in kinds}
    rig, mesh = character.build_character(name="AccuracyWalker")
    try:
        character.apply_body_rates(rig, mesh, body)
        action = motion.mix_walk_actions(rig, motion_rates, name="gait.accuracy", cycles=8,
                                         asymmetry=asymmetry)
        motion.assign_action(rig, action)
        return studio.render_walk(folder, character=rig, config=config, frames=FRAMES)["truth"]
    finally:
        for kind in kinds:        # objects first: they use the data blocks
            blocks = getattr(bpy.data, kind)
            for block in set(blocks) - before[kind]:
                blocks.remove(block)


@pytest.fixture(scope="module")
def walks(tmp_path_factory):
    """``{name: (truth, Measurement)}`` of the two walks, rendered and measured once."""
    out = {}
    for name, walk in WALKS.items():
        folder = tmp_path_factory.mktemp(name)
        truth = _render(folder, body=walk["body"], motion_rates=walk["motion"], asymmetry=walk["asymmetry"],
                        config=walk["config"])
        measured = measure_walk(folder / "side.mp4", folder / "front.mp4",
                                camera=CameraSetup.load(folder / "camera.json"))
        out[name] = (truth, measured)
    return out


def test_renders_are_what_the_cases_say(walks):
    for name, (truth, measured) in walks.items():
        assert truth["n_frames"] == FRAMES
        assert measured.side.walking_direction_side == truth["direction"], name
        assert measured.side.frames_used >= 50, name    # the whole body in view nearly throughout


def test_symmetric_walk_has_no_leg_phase_asymmetry(walks):
    truth, measured = walks["symmetric"]
    side = measured.side
    assert side.leg_phase_asymmetry_frames is not None
    # Before the reach timing: about -2 frames here (the DSPs of the far leg 1-2 frames late).
    assert abs(side.leg_phase_asymmetry_frames) <= 0.7
    # The swings are timed within a frame of the heel strikes, both legs alike.
    for side_name in ("left", "right"):
        strikes = np.array(truth[f"{side_name}_heel_strike_frames"], float)
        for reach in side.leg_reach_time + side.frame_index[0]:
            lag = reach - strikes[np.argmin(np.abs(strikes - reach))]
            if abs(lag) < 4:       # this leg's strike
                assert -2.5 < lag < 0.5


def test_slower_left_leg_is_measured_positive(walks):
    truth, measured = walks["left_slower"]
    expected = 0.05 * 2 * truth["period_frames"]          # 3.2 frames, left minus right
    value = measured.side.leg_phase_asymmetry_frames
    assert value is not None and value > 0
    assert value == pytest.approx(expected, abs=1.0)


@pytest.mark.parametrize("name", list(WALKS))
def test_height_within_1_cm_of_the_standing_height(walks, name):
    truth, measured = walks[name]
    side = measured.side
    assert side.height_floor == "camera height"
    assert side.height_m == pytest.approx(truth["height_m"], abs=0.01)
    # The head at mid-stance is below the standing height; the posture ratio accounts for it.
    assert side.walking_height_m < side.height_m


def test_speed_step_and_period(walks):
    for name, (truth, measured) in walks.items():
        f = measured.features
        assert f.speed_m_per_s == pytest.approx(truth["speed_m_per_s"], rel=0.02), name
        assert f.step_length_m == pytest.approx(truth["step_length_m"], rel=0.03), name
        assert f.gait_period_frames == pytest.approx(truth["period_frames"], abs=0.5), name
