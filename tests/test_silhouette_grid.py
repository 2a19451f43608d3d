"""The extractor's working grid: tall walkers are segmented on every other row (or coarser),
with full-resolution widths and sub-pixel extent, the same in batches as frame by frame."""
from __future__ import annotations

import cv2
import numpy as np

from gait_core.gsv import gsv_from_contours
from gait_core.silhouette import ChromaKey, SilhouetteExtractor

KEY = (64, 177, 0)          # a studio green, BGR
CLOTHES = (40, 40, 50)
SUPERSAMPLE = 8


def _walker_frame(shape, *, top, bottom, left, right):
    """A head (a narrower box) on a body spanning ``[left, right) × [top, bottom)``, edges at
    multiples of 1/8 pixel, anti-aliased by supersampling (coverage mixed in linear light),
    on the key colour."""
    height, width = shape
    k = SUPERSAMPLE
    fine = np.zeros((height * k, width * k), np.uint8)
    at = lambda value: int(round(value * k))
    neck, half_head = top + 0.12 * (bottom - top), 0.2 * (right - left)
    centre_x = 0.5 * (left + right)
    fine[at(top):at(neck), at(centre_x - half_head):at(centre_x + half_head)] = 255
    fine[at(neck):at(bottom), at(left):at(right)] = 255
    coverage = cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA).astype(float) / 255
    linear = lambda bgr: (np.asarray(bgr) / 255.0) ** 2.2
    mixed = coverage[..., None] * linear(CLOTHES) + (1 - coverage[..., None]) * linear(KEY)
    return np.round(255 * mixed ** (1 / 2.2)).astype(np.uint8)


def test_walkers_twice_the_gsv_height_are_segmented_on_every_other_row():
    shape = (480, 640)
    frame = _walker_frame(shape, top=60.375, bottom=380.625, left=290, right=350)
    silhouette = SilhouetteExtractor(ChromaKey().calibrate(frame), image_shape=shape)(frame)
    assert (silhouette.row_step, silhouette.step) == (2, 1)
    # Widths keep the full column resolution, the extent its sub-pixel measurement.
    assert (silhouette.left_px, silhouette.right_px) == (290.0, 350.0)
    assert abs(silhouette.top_px - 60.375) < 0.05 and abs(silhouette.bottom_px - 380.625) < 0.05
    # The blob covers the body's rows (each grid row stands for two frame rows).
    mask = silhouette.full_mask(shape)
    assert mask[100:380, 290:350].all() and mask[61:98, 314:326].all()
    assert not mask[:, :288].any() and not mask[:, 352:].any()


def test_batches_give_the_silhouettes_of_single_frames_on_coarse_grids():
    shape = (480, 640)
    key = ChromaKey().calibrate(_walker_frame(shape, top=60, bottom=380, left=100, right=160))
    frames = []
    for i in range(12):   # walking right, the body bobbing by a fraction of a pixel
        x = 100 + 9.25 * i
        tall = i >= 6     # then closer to the camera: a coarser grid across too
        top, bottom = (20.5, 462.25) if tall else (60.25 + 0.125 * (i % 3), 380.625)
        frames.append(_walker_frame(shape, top=top, bottom=bottom, left=x, right=x + (90 if tall else 60)))
    singly = SilhouetteExtractor(key, image_shape=shape)
    expected = [singly(frame) for frame in frames]
    batched = SilhouetteExtractor(key, image_shape=shape, batch_frames=5)
    results = [s for frame in frames for s in batched.push(frame)] + batched.finish()
    assert {(s.row_step, s.step) for s in expected} == {(2, 1), (3, 2)}
    for a, b in zip(expected, results):
        fields = ("origin", "row_step", "step", "top_px", "bottom_px", "left_px", "right_px", "centroid_x_px")
        assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields]
        assert all(np.array_equal(p, q) for p, q in zip(a.contours, b.contours))


def test_gsv_of_a_grid_of_every_other_row_matches_the_full_grid_one():
    # Each grid row stands for the two frame rows centred on the one it sampled, so the GSV
    # of every other row differs from the full-resolution one only at the ends of a part.
    full = np.zeros((320, 120), np.uint8)
    full[10:310, 30:71] = 255
    full[100:181, 20:30] = 255     # an arm
    coarse = np.ascontiguousarray(full[::2])
    contours_full, _ = cv2.findContours(full, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    contours_coarse, _ = cv2.findContours(coarse, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    for centroid in (45.0, 45.37, 45.5):
        placement = dict(top_px=10.0, bottom_px=310.0, centroid_x_px=centroid)
        expected = gsv_from_contours(contours_full, **placement)
        frame = gsv_from_contours(contours_coarse, row_step=2, **placement)
        assert expected[0].any() and expected[-1].any() and frame[0].any() and frame[-1].any()
        assert np.count_nonzero((frame != expected).any(axis=1)) <= 4   # of 128 rows
