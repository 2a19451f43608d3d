"""The batched paths (edge coverage of many frames at once, GSV frames drawn in chunks) give
exactly what the frame-by-frame paths give, on a real walk."""
from __future__ import annotations

import numpy as np
import pytest

from gait_core.gsv import build_silhouette_volume, choose_segmenter, gsv_from_contours
from gait_core.silhouette import SilhouetteExtractor
from gait_core.sources import open_frames
from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX


@pytest.fixture(scope="module")
def casia_walk(casia_dir):
    walk, background = casia_dir / "001-nm-01-090.avi", casia_dir / "001-bkgrd-090.avi"
    volume = build_silhouette_volume(walk, segmentation="background", background=background)
    # The same walk frame by frame: batches of one frame, one GSV frame at a time.
    with open_frames(walk) as frames:
        first = frames.first_frame()
        segmenter = choose_segmenter(frames, first, segmentation="background", background=background)
        extractor = SilhouetteExtractor(segmenter, image_shape=first.shape[:2], batch_frames=1)
        silhouettes = [extractor.push(image)[0] for _, image in frames]
    return volume, silhouettes


def test_batched_volume_equals_frame_by_frame_extraction(casia_walk):
    volume, silhouettes = casia_walk
    assert len(volume) == len(silhouettes)
    found = [s for s in silhouettes if s is not None]
    assert len(found) > 40 and sum(s.edge_coverage is not None and len(s.edge_coverage) > 0 for s in found) > 40
    for k, silhouette in enumerate(silhouettes):
        assert volume.has_person[k] == (silhouette is not None)
        if silhouette is None:
            assert not volume.frames[k].any() and not volume.coverage[k].any()
            continue
        assert (volume.top_px[k], volume.bottom_px[k]) == (silhouette.top_px, silhouette.bottom_px)
        coverage = np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), np.uint8)
        frame = gsv_from_contours(silhouette.contours, origin=silhouette.origin, step=silhouette.step,
                                  row_step=silhouette.row_step, top_px=silhouette.top_px,
                                  bottom_px=silhouette.bottom_px, centroid_x_px=silhouette.centroid_x_px,
                                  coverage_out=coverage, edge_coverage=silhouette.edge_coverage)
        np.testing.assert_array_equal(volume.frames[k], frame)
        np.testing.assert_array_equal(volume.coverage[k], coverage)


def test_gsv_from_contours_fills_strided_and_reused_outputs(casia_walk):
    volume, silhouettes = casia_walk
    silhouette = next(s for s in silhouettes if s is not None and not s.touches_border)
    placement = dict(origin=silhouette.origin, step=silhouette.step, row_step=silhouette.row_step,
                     top_px=silhouette.top_px, bottom_px=silhouette.bottom_px,
                     centroid_x_px=silhouette.centroid_x_px, edge_coverage=silhouette.edge_coverage)
    expected_coverage = np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), np.uint8)
    expected = gsv_from_contours(silhouette.contours, coverage_out=expected_coverage, **placement)
    assert expected.any() and 0 < np.count_nonzero((expected_coverage > 0) & (expected_coverage < 255))
    # Outputs that are views with gaps (every other column of wider arrays), dirty from an
    # earlier use: written in full all the same.
    frames = np.ones((GSV_HEIGHT_PX, 2 * GSV_WIDTH_PX), bool)
    coverage = np.full((GSV_HEIGHT_PX, 2 * GSV_WIDTH_PX), 7, np.uint8)
    out = gsv_from_contours(silhouette.contours, out=frames[:, ::2], coverage_out=coverage[:, ::2], **placement)
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(frames[:, ::2], expected)
    np.testing.assert_array_equal(coverage[:, ::2], expected_coverage)
    assert frames[:, 1::2].all() and (coverage[:, 1::2] == 7).all()
