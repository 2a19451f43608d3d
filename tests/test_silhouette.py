"""Silhouette extraction on drawn scenes with known truth: chroma key (shadows, spill),
background subtraction (texture, shadows), blob clean-up, border flags and sub-pixel extent."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from gait_core.silhouette import (BackgroundSubtractor, ChromaKey, MaskInput, SilhouetteExtractor,
                                  estimate_background, parse_key_color, srgb_to_linear,
                                  subpixel_top_bottom)

KEY = (64, 177, 0)          # a studio green, BGR


def _encode_srgb(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0, 1)
    encoded = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    return np.round(encoded * 255).astype(np.uint8)


class rect:
    """Axis-aligned rectangle [x0, x1) × [y0, y1) in edge coordinates; exact coverage."""

    def __init__(self, x0, y0, x1, y1):
        self.box = (x0, y0, x1, y1)

    def coverage(self, shape) -> np.ndarray:
        x0, y0, x1, y1 = self.box
        height, width = shape
        cx = np.clip(np.minimum(np.arange(width) + 1, x1) - np.maximum(np.arange(width), x0), 0, 1)
        cy = np.clip(np.minimum(np.arange(height) + 1, y1) - np.maximum(np.arange(height), y0), 0, 1)
        return cy[:, None] * cx[None, :]

    def inside(self, x, y):
        x0, y0, x1, y1 = self.box
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)


class ellipse:
    """Filled ellipse; coverage by 32 × 32 supersampling of the pixels near it."""

    def __init__(self, cx, cy, rx, ry):
        self.params = (cx, cy, rx, ry)

    def inside(self, x, y):
        cx, cy, rx, ry = self.params
        return ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2 <= 1

    def coverage(self, shape) -> np.ndarray:
        cx, cy, rx, ry = self.params
        height, width = shape
        out = np.zeros(shape)
        x0, x1 = max(0, int(cx - rx) - 1), min(width, int(cx + rx) + 2)
        y0, y1 = max(0, int(cy - ry) - 1), min(height, int(cy + ry) + 2)
        n = 32
        ys = y0 + (np.arange((y1 - y0) * n) + 0.5) / n
        xs = x0 + (np.arange((x1 - x0) * n) + 0.5) / n
        inside = self.inside(xs[None, :], ys[:, None])
        out[y0:y1, x0:x1] = inside.reshape(y1 - y0, n, x1 - x0, n).mean(axis=(1, 3))
        return out


def render(shape, layers, background) -> np.ndarray:
    """Anti-aliased render in linear light, as a renderer or a camera makes it.

    ``layers``: list of (shape, BGR colour), painted in order over ``background``
    ((H, W, 3) uint8).  Returns (H, W, 3) uint8.
    """
    image = srgb_to_linear(background).astype(np.float64)
    for item, colour in layers:
        coverage = item.coverage(shape)[..., None]
        colour_linear = srgb_to_linear(np.array(colour, np.uint8)).astype(np.float64)
        image = coverage * colour_linear + (1 - coverage) * image
    return _encode_srgb(image)


def studio(shape, *, floor_y=None, shadow=0.45):
    """Green screen; below ``floor_y`` a floor in shadow (``shadow`` × brightness)."""
    image = np.empty(shape + (3,), np.uint8)
    image[:] = KEY
    if floor_y is not None:
        dark = _encode_srgb(srgb_to_linear(np.array(KEY, np.uint8)) * shadow)
        image[floor_y:] = dark
    return image


def truth_mask(shape, shapes) -> np.ndarray:
    height, width = shape
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    mask = np.zeros(shape, bool)
    for item in shapes:
        mask |= item.inside(xs, ys)
    return mask


# ----------------------------------------------------------------------------- chroma key

def test_chroma_key_keeps_the_walker_and_keys_out_shadows_but_not_spill():
    shape = (240, 200)
    background = studio(shape, floor_y=170, shadow=0.4)
    # A contact shadow, darker still, around the feet.
    background = render(shape, [(ellipse(100, 205, 60, 8), tuple(int(v) for v in
                        _encode_srgb(srgb_to_linear(np.array(KEY, np.uint8)) * 0.2)))], background)
    body = [ellipse(100, 40, 12, 15), rect(85, 55, 115, 130), rect(88, 130, 98, 205), rect(102, 130, 112, 205)]
    colours = [(140, 170, 215),   # skin
               (120, 150, 115),   # light grey shirt with green spill
               (40, 40, 40), (40, 40, 40)]   # dark trousers
    frame = render(shape, list(zip(body, colours)), background)
    key = ChromaKey().calibrate(frame)
    mask = key.foreground(frame) > 0
    truth = truth_mask(shape, body)
    edge = cv2.dilate(truth.view(np.uint8), np.ones((3, 3), np.uint8)) ^ cv2.erode(truth.view(np.uint8), np.ones((3, 3), np.uint8))
    wrong = (mask != truth) & ~edge.astype(bool)
    assert wrong.sum() == 0, f"{wrong.sum()} pixels away from the outline are misclassified"
    # The floor shadow (and the darker contact shadow) is background; the spilled shirt is walker.
    assert not mask[175:, :80].any() and not mask[200:210, 40:85].any()
    assert mask[60:125, 88:112].all()


def test_soft_alpha_is_one_on_the_walker_zero_on_the_screen_and_between_at_edges():
    shape = (100, 100)
    frame = render(shape, [(rect(30.5, 20.5, 70.5, 80.5), (50, 50, 50))], studio(shape))
    alpha = ChromaKey().calibrate(frame).alpha(frame)
    assert alpha.dtype == np.float32 and alpha.shape == shape
    assert alpha[30:75, 35:65].min() == 1.0 and alpha[:15].max() == 0.0
    assert 0.1 < alpha[50, 30] < 0.9   # the half-covered column


def test_blue_key_and_key_colour_forms():
    shape = (120, 100)
    screen = np.full(shape + (3,), (200, 90, 20), np.uint8)   # a blue screen, BGR
    frame = render(shape, [(rect(40, 30, 60, 100), (60, 160, 60))], screen)   # a green shirt
    mask = ChromaKey("blue").calibrate(frame).foreground(frame) > 0
    assert mask[35:95, 42:58].all() and not mask[:, :35].any()
    assert parse_key_color("green") == (0.0, 255.0, 0.0)
    assert parse_key_color("#00FF00") == (0.0, 255.0, 0.0)
    assert parse_key_color("#0000ff") == (255.0, 0.0, 0.0)
    assert parse_key_color((10, 200, 30)) == (10.0, 200.0, 30.0)
    for bad, message in [("purple", "unknown key colour"), ((128, 128, 128), "grey"),
                         ((0, 300, 0), "0–255"), ("#12345", "unknown key colour")]:
        with pytest.raises(ValueError, match=message):
            parse_key_color(bad)


def test_key_fraction_tells_a_studio_from_a_lit_room(casia_dir):
    shape = (120, 160)
    assert ChromaKey().key_fraction(studio(shape, floor_y=80)) > 0.95
    capture = cv2.VideoCapture(str(casia_dir / "001-nm-01-090.avi"))
    ok, room = capture.read()
    capture.release()
    assert ok
    # CASIA-B's walls are green-tinted, but far from a chroma-key green.
    assert ChromaKey().key_fraction(room) < 0.1


def test_calibration_refuses_a_frame_without_the_key_colour():
    with pytest.raises(ValueError, match="no key colour"):
        ChromaKey("green").calibrate(np.full((50, 50, 3), (200, 90, 20), np.uint8))


# ----------------------------------------------------------------------------- background

def _texture(shape, seed=0):
    """A room-like background: a green-grey wall with blotches and sharp dark stripes."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.normal(0, 1, shape + (3,)).astype(np.float32), (0, 0), 3)
    noise = (noise - noise.min()) / np.ptp(noise) - 0.5
    image = np.clip(np.array([100, 140, 120]) * (1 + 0.5 * noise), 0, 255).astype(np.uint8)
    image[:, ::16] = (40, 90, 60)   # stripes: sharp edges that must not show up as walker
    return image


def test_background_subtraction_on_texture_ignores_shadows():
    shape = (200, 240)
    background = _texture(shape)
    body = [ellipse(120, 40, 10, 13), rect(105, 53, 135, 190)]
    frame = render(shape, list(zip(body, [(150, 170, 200), (50, 45, 40)])), background)
    # A soft shadow beside the walker: the background at 65 % brightness.
    shadow = np.zeros(shape, np.float32)
    shadow[150:195, 140:220] = 1
    shadow = cv2.GaussianBlur(shadow, (0, 0), 2)[..., None]
    frame = np.clip(frame * (1 - 0.35 * shadow), 0, 255).astype(np.uint8)
    rng = np.random.default_rng(1)
    frame = np.clip(frame.astype(np.int16) + rng.integers(-3, 4, frame.shape), 0, 255).astype(np.uint8)
    subtractor = BackgroundSubtractor(background).calibrate(frame)
    mask = subtractor.foreground(frame) > 0
    truth = truth_mask(shape, body)
    interior = cv2.erode(truth.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    outside = ~cv2.dilate(truth.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert mask[interior].mean() > 0.99
    assert mask[outside].mean() < 0.002, "shadow or texture leaks into the walker mask"


def test_background_is_the_median_of_frames_with_a_moving_walker():
    shape = (80, 120)
    background = _texture(shape, seed=3)
    frames = []
    for i in range(15):
        frame = background.copy()
        cv2.rectangle(frame, (5 + 7 * i, 10), (20 + 7 * i, 75), (255, 255, 255), -1)
        frames.append(frame)
    estimate = estimate_background(frames)
    assert np.abs(estimate.astype(int) - background).max() <= 1


# ----------------------------------------------------------------------------- blobs

def _extract(frame, segmenter=None):
    segmenter = segmenter or ChromaKey().calibrate(frame)
    return SilhouetteExtractor(segmenter, image_shape=frame.shape[:2])(frame)


def test_detached_arm_is_kept_and_a_far_object_is_not():
    shape = (240, 320)
    body = [ellipse(150, 40, 12, 15), rect(135, 55, 165, 220)]
    arm = rect(170, 90, 178, 150)           # 5 px from the body: segmented as its own blob
    stray = rect(280, 200, 300, 215)        # something else in the scene
    frame = render(shape, [(s, (60, 60, 60)) for s in body + [arm, stray]], studio(shape))
    silhouette = _extract(frame)
    assert silhouette.left_px == 135 and silhouette.right_px == 178
    mask = silhouette.full_mask(shape)
    assert mask[100:140, 171:177].all() and not mask[200:215, 280:300].any()


def test_holes_are_filled():
    shape = (200, 160)
    frame = render(shape, [(rect(50, 20, 110, 190), (60, 60, 60)), (rect(70, 60, 90, 100), KEY)], studio(shape))
    mask = _extract(frame).full_mask(shape)
    assert mask[60:100, 70:90].all()


def test_border_flag():
    shape = (200, 200)
    inside = render(shape, [(rect(60, 20, 100, 190), (60, 60, 60))], studio(shape))
    cut = render(shape, [(rect(0, 20, 30, 190), (60, 60, 60))], studio(shape))
    assert _extract(inside).touches_border is False
    silhouette = _extract(cut)
    assert silhouette.touches_border is True and silhouette.left_px == 0


def test_nobody_gives_none():
    frame = studio((120, 160))
    assert _extract(frame, ChromaKey().calibrate(frame)) is None


def test_tracking_follows_a_moving_walker_and_recovers_after_a_jump():
    shape = (240, 320)
    key = ChromaKey().calibrate(studio(shape))
    extractor = SilhouetteExtractor(key, image_shape=shape)
    positions = [20 + 3 * i for i in range(20)] + [250 + 3 * i for i in range(5)]
    for x in positions:
        frame = render(shape, [(rect(x, 30, x + 30, 220), (60, 60, 60))], studio(shape))
        silhouette = extractor(frame)
        assert (silhouette.left_px, silhouette.right_px) == (x, x + 30)
        assert abs(silhouette.centroid_x_px - (x + 15)) < 0.6


def test_tall_walkers_are_segmented_on_a_coarser_grid_with_the_same_box():
    shape = (480, 320)
    frame = render(shape, [(ellipse(160, 40, 20, 24), (60, 60, 60)), (rect(131, 60, 189, 455), (60, 60, 60))],
                   studio(shape))
    silhouette = _extract(frame)
    assert silhouette.step == 2
    assert abs(silhouette.left_px - 131) <= 1 and abs(silhouette.right_px - 189) <= 1
    assert abs(silhouette.top_px - 16) < 0.05 and abs(silhouette.bottom_px - 455) < 0.05


# ----------------------------------------------------------------------------- sub-pixel

def _head_and_body(top, bottom, cx=100.0):
    return [ellipse(cx, top + 20, 15, 20), rect(cx - 25, top + 38, cx + 25, bottom)]


@pytest.mark.parametrize("floor_shadow", [False, True])
def test_top_and_bottom_are_sub_pixel_on_anti_aliased_renders(floor_shadow):
    rng = np.random.default_rng(11)
    shape = (300, 200)
    errors = []
    for _ in range(12):
        top, bottom = 30 + 4 * rng.random(), 260 + 4 * rng.random()
        background = studio(shape, floor_y=int(bottom) - 20 if floor_shadow else None)
        frame = render(shape, [(s, (40, 40, 50)) for s in _head_and_body(top, bottom, 100 + rng.random())],
                       background)
        silhouette = _extract(frame)
        errors += [silhouette.top_px - top, silhouette.bottom_px - bottom]
    assert np.abs(errors).max() < 0.05


def _write(path, frames, fourcc):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, frames[0].shape[1::-1])
    for frame in frames:
        writer.write(frame)
    writer.release()


@pytest.mark.parametrize("fourcc, ext", [("mp4v", "mp4"), ("MJPG", "avi")])
def test_top_and_bottom_stay_sub_pixel_through_video_compression(out_dir, fourcc, ext):
    from gait_core.sources import open_frames
    rng = np.random.default_rng(5)
    shape = (300, 200)
    truth, frames = [], []
    for _ in range(15):
        top, bottom = 30 + 4 * rng.random(), 260 + 4 * rng.random()
        truth.append((top, bottom))
        frames.append(render(shape, [(s, (40, 40, 50)) for s in _head_and_body(top, bottom, 100 + rng.random())],
                             studio(shape)))
    path = out_dir / f"edges.{ext}"
    _write(path, frames, fourcc)
    decoded = [image for _, image in open_frames(path)]
    key = ChromaKey().calibrate(decoded[0])
    errors = []
    for image, (top, bottom) in zip(decoded, truth):
        silhouette = SilhouetteExtractor(key, image_shape=shape)(image)
        errors += [silhouette.top_px - top, silhouette.bottom_px - bottom]
    errors = np.array(errors)
    # 0.3 px ≈ 2 mm at 160 px/m: well inside the 1 cm height target.
    assert np.abs(errors).max() < 0.35 and abs(errors.mean()) < 0.15


def test_subpixel_top_bottom_on_a_soft_mask():
    """Masks whose edge pixels hold coverage (anti-aliased silhouettes): no gamma."""
    shape = (200, 120)
    top, bottom = 20.3, 180.7
    soft = np.round(rect(40, top, 80, bottom).coverage(shape) * 255).astype(np.uint8)
    mask = soft > 127
    got_top, got_bottom = subpixel_top_bottom(soft, mask, linear_light=False)
    assert abs(got_top - top) < 0.01 and abs(got_bottom - bottom) < 0.01
    silhouette = SilhouetteExtractor(MaskInput(), image_shape=shape)(soft)
    assert abs(silhouette.top_px - top) < 0.01 and abs(silhouette.bottom_px - bottom) < 0.01


def test_rounded_head_top_is_the_vertex_not_an_average():
    shape = (200, 200)
    for top in (20.1, 20.5, 20.9):
        frame = render(shape, [(ellipse(100.3, top + 40, 30, 40), (40, 40, 50)),
                               (rect(70, top + 60, 130, 190), (40, 40, 50))], studio(shape))
        assert abs(_extract(frame).top_px - top) < 0.05


# ----------------------------------------------------------------------------- outline snapping

def _snap_by_hand(image, mask, *, origin=(0, 0), step=1, linear_light=True):
    """The snapping rule of snap_outline, edge by edge (float64, pure Python)."""
    from gait_core.silhouette import srgb_to_linear
    linear = (srgb_to_linear(image) if linear_light else image / 255.0).astype(np.float64)
    if linear.ndim == 2:
        linear = linear[..., None]     # grey: one channel
    y0, x0 = origin
    out = mask.copy()
    grows, shrinks = [], []
    height, width = mask.shape
    for r in range(height):
        for c in range(2, width - 3):
            if (mask[r, c] > 0) == (mask[r, c + 1] > 0):
                continue
            if mask[r, c] == 0:      # walker on the right
                outer, inner, back, walker = c, c + 1, c - 2, c + 3
            else:
                outer, inner, back, walker = c + 1, c, c + 3, c - 2
            if mask[r, back] != 0 or mask[r, walker] == 0:
                continue

            def colour(col):
                return linear[y0 + step * r, x0 + step * col]

            contrast = colour(walker) - colour(back)
            contrast2 = contrast @ contrast
            if contrast2 < 0.04 ** 2:
                continue
            if (colour(outer) - colour(back)) @ contrast >= 0.5 * contrast2:
                grows.append((r, outer))
            if (colour(inner) - colour(back)) @ contrast < 0.5 * contrast2:
                shrinks.append((r, inner))
    for r, c in grows:
        out[r, c] = 255
    for r, c in shrinks:
        out[r, c] = 0
    return out


@pytest.mark.parametrize("step", [1, 2])
def test_snap_outline_sets_each_edge_pixel_by_its_coverage(step):
    from gait_core.silhouette import snap_outline
    rng = np.random.default_rng(3)
    shape = (160, 200)
    layers = [(ellipse(70 + 5 * rng.random(), 60, 18.3, 25.7), (140, 170, 215)),   # skin
              (rect(40.3, 80.6, 110.7, 150.2), (40, 40, 50)),                       # dark
              (rect(120.5, 30.25, 131.8, 140.5), (200, 220, 230)),                  # light, thin
              (ellipse(160.2, 90.4, 12.6, 40.1), (60, 90, 60))]                     # greenish
    frame = render(shape, layers, studio(shape, floor_y=130))
    # A deliberately poor mask (a loose threshold) so that many edges move.
    key = ChromaKey(tolerance=0.8).calibrate(frame)
    origin = (3, 5)
    crop = np.ascontiguousarray(frame[origin[0]::step, origin[1]:])
    mask = np.ascontiguousarray(key.foreground(crop)[:, ::step])
    expected = _snap_by_hand(frame, mask, origin=origin, step=step)
    snapped = snap_outline(frame, mask.copy(), origin=origin, step=step)
    changed = (expected != mask).sum()
    assert changed > 20, "the scene should exercise the rule"
    assert np.array_equal(snapped, expected)


@pytest.mark.parametrize("step", [1, 2])
def test_snap_outline_on_grey_coverage_frames(step):
    # Silhouette frames with soft (anti-aliased) edges: grey values are coverage, unmixed as
    # they are (no sRGB decoding), on a mask thresholded too low so that edges move.
    from gait_core.silhouette import snap_outline
    shape = (120, 150)
    layers = [(ellipse(60.4, 40.2, 20.3, 28.6), (255, 255, 255)),
              (rect(30.3, 60.6, 95.7, 110.2), (255, 255, 255)),
              (rect(110.5, 20.25, 118.8, 100.5), (255, 255, 255))]
    grey = render(shape, layers, np.zeros(shape + (3,), np.uint8))[..., 1].copy()
    origin = (2, 4)
    crop = grey[origin[0]::step, origin[1]::step]
    mask = np.where(crop > 20, 255, 0).astype(np.uint8)
    expected = _snap_by_hand(grey, mask, origin=origin, step=step, linear_light=False)
    snapped = snap_outline(grey, mask.copy(), origin=origin, step=step, linear_light=False)
    assert (expected != mask).sum() > 10, "the scene should exercise the rule"
    assert np.array_equal(snapped, expected)


# ----------------------------------------------------------------------------- batches

def _moving_walker_frames(count=14):
    shape = (240, 320)
    frames = []
    for i in range(count):
        x = 30 + 13 * i + 0.37 * i
        top = 30.2 + 0.3 * np.sin(i)
        body = _head_and_body(top, 220.6 - 0.2 * (i % 3), cx=x)
        frames.append(render(shape, [(s, (40, 40, 50)) for s in body], studio(shape, floor_y=200)))
    frames.append(studio(shape, floor_y=200))     # nobody
    return frames


def test_batched_frames_give_the_silhouettes_of_frame_by_frame_extraction():
    frames = _moving_walker_frames()
    key = ChromaKey().calibrate(frames[0])
    one = SilhouetteExtractor(key, image_shape=frames[0].shape[:2])
    singly = [one(frame) for frame in frames]
    batched = SilhouetteExtractor(key, image_shape=frames[0].shape[:2], batch_frames=4)
    results = []
    for frame in frames:
        results += batched.push(frame)
        assert len(results) % 4 == 0           # completed a batch at a time, in order
    results += batched.finish()
    assert len(results) == len(frames) and results[-1] is None and singly[-1] is None
    for a, b in zip(singly[:-1], results[:-1]):
        assert (a.top_px, a.bottom_px, a.left_px, a.right_px, a.centroid_x_px, a.touches_border) == \
               (b.top_px, b.bottom_px, b.left_px, b.right_px, b.centroid_x_px, b.touches_border)
        assert all(np.array_equal(p, q) for p, q in zip(a.contours, b.contours))
    # Sub-pixel, as on single frames.
    assert all(abs(s.top_px - (30.2 + 0.3 * np.sin(i))) < 0.05 for i, s in enumerate(results[:-1]))


def test_a_pushed_frame_may_be_overwritten_at_once():
    frames = _moving_walker_frames(6)
    key = ChromaKey().calibrate(frames[0])
    reference = SilhouetteExtractor(key, image_shape=frames[0].shape[:2], batch_frames=10)
    expected = [s for frame in frames for s in reference.push(frame)] + reference.finish()
    extractor = SilhouetteExtractor(key, image_shape=frames[0].shape[:2], batch_frames=10)
    buffer = np.empty_like(frames[0])
    results = []
    for frame in frames:
        buffer[:] = frame
        results += extractor.push(buffer)
        buffer[:] = KEY                          # as a decoder reusing its buffer would
    results += extractor.finish()
    assert [(s.top_px, s.bottom_px, s.centroid_x_px) for s in results[:-1]] == \
           [(s.top_px, s.bottom_px, s.centroid_x_px) for s in expected[:-1]]


def test_edge_groups_measured_together_equal_each_measured_alone():
    """Several frames' head and feet edges go through the unmixing in one call."""
    from gait_core.silhouette import _unmix_edge_columns, _unmix_edges
    rng = np.random.default_rng(8)
    shape = (300, 200)
    frames, columns = [], []
    for _ in range(5):
        top, bottom = 30 + 4 * rng.random(), 260 + 4 * rng.random()
        frame = render(shape, [(s, (40, 40, 50)) for s in _head_and_body(top, bottom, 100 + rng.random())],
                       studio(shape))
        frames.append(frame)
        mask = ChromaKey().calibrate(frame).foreground(frame) > 0
        rows = np.flatnonzero(mask.any(axis=1))
        top_cols = np.flatnonzero(mask[rows[0]:rows[0] + 3].any(axis=0))
        first = rows[0] + mask[rows[0]:rows[0] + 3, top_cols].argmax(axis=0)
        bottom_cols = np.flatnonzero(mask[rows[-1] - 2:rows[-1] + 1].any(axis=0))
        last = rows[-1] - mask[rows[-1] - 2:rows[-1] + 1][::-1][:, bottom_cols].argmax(axis=0)
        columns.append((first, top_cols, last, bottom_cols))
    alone = [_unmix_edges(f, *c, linear_light=True) for f, c in zip(frames, columns)]
    # All frames' columns in one call: the frames stacked into one tall image, one group
    # per edge (head of frame i: 2 i, feet: 2 i + 1).
    stacked = np.vstack(frames)
    rows, cols, bottom, groups = [], [], [], []
    for i, (first, top_cols, last, bottom_cols) in enumerate(columns):
        for part, (edge_rows, edge_cols) in enumerate(((first, top_cols), (last, bottom_cols))):
            rows.append(edge_rows + i * shape[0])
            cols.append(edge_cols)
            bottom.append(np.full(len(edge_cols), bool(part)))
            groups.append(np.full(len(edge_cols), 2 * i + part))
    rows, cols, bottom, groups = (np.concatenate(a) for a in (rows, cols, bottom, groups))
    zeros = np.zeros(len(rows), np.intp)
    together = _unmix_edge_columns(stacked.reshape(-1), channels=3, base=zeros, row_stride=zeros + shape[1],
                                   rows=rows, cols=cols, bottom=bottom, groups=groups,
                                   n_groups=2 * len(frames), height=stacked.shape[0], linear_light=True)
    for i, (top, bottom_px) in enumerate(alone):
        assert top is not None and bottom_px is not None
        assert together[2 * i] - i * shape[0] == pytest.approx(top, abs=1e-9)
        assert together[2 * i + 1] - i * shape[0] == pytest.approx(bottom_px, abs=1e-9)


def test_first_true_row_is_argmax_down_the_columns():
    from gait_core.silhouette import _first_true_row
    rng = np.random.default_rng(2)
    for rows in (3, 8, 11, 16):
        flags = rng.random((rows, 500)) < 0.2
        assert np.array_equal(_first_true_row(flags), flags.argmax(axis=0))


def test_a_shirt_the_colour_of_the_wall_keeps_the_head_and_is_named(monkeypatch):
    """Real rooms: a light shirt against a light wall vanishes in the background subtraction,
    leaving the legs (and forearms) as the walker's blob.  The head, cut off above it, is
    kept (silhouette completion), so the height is the walker's; and the features say the
    trunk is missing.  Before: height 1.11 m for a 1.70 m walker, and no warning."""
    import tools.synthetic as synthetic
    from gait_core import CameraSetup
    from gait_core.pipeline import measure_walk
    from gait_core.plausibility import PREFIX

    wall = (188, 200, 192)
    monkeypatch.setattr(synthetic, "CHROMA_GREEN_BGR", wall)
    monkeypatch.setattr(synthetic, "_SHIRT", (190, 203, 193))
    walker = synthetic.SyntheticWalker()
    _alpha, frames = walker.render("side")
    noise = np.random.default_rng(0).integers(-3, 4, frames.shape)
    frames = np.clip(frames.astype(int) + noise, 0, 255).astype(np.uint8)
    empty_room = np.full(frames.shape[1:], wall, np.uint8)
    result = measure_walk(side=frames, camera=CameraSetup(side=walker.side_camera), fps=walker.fps,
                          side_background=empty_room, key="none")
    assert result.features.height_m == pytest.approx(walker.height_m, rel=0.03)
    warnings = [w for w in result.features.warnings if w.startswith(PREFIX)]
    assert any("the trunk is lost" in w for w in warnings), result.features.warnings
