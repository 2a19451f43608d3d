"""The GSV stage end to end: real video files, folders and arrays of a drawn walker with known
boxes, the real CASIA-B walks, the synthetic walker, errors, progress, cancel and memory."""
from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest

from gait_core.errors import InputFileError, MeasurementCancelled, NoPersonError
from gait_core.gsv import build_silhouette_volume, choose_segmenter, gsv_frame
from gait_core.silhouette import BackgroundSubtractor, ChromaKey, MaskInput, srgb_to_linear
from gait_core.sources import open_frames
from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

DEBUG_DIR = Path("/tmp/h1-gsv")
KEY = (64, 177, 0)
H, W = 240, 320


# ----------------------------------------------------------------------------- drawing

def _encode(linear):
    linear = np.clip(linear, 0, 1)
    return np.round(255 * np.where(linear <= 0.0031308, 12.92 * linear,
                                   1.055 * linear ** (1 / 2.4) - 0.055)).astype(np.uint8)


def _coverage(box, shape=(H, W)):
    x0, y0, x1, y1 = box
    cx = np.clip(np.minimum(np.arange(shape[1]) + 1, x1) - np.maximum(np.arange(shape[1]), x0), 0, 1)
    cy = np.clip(np.minimum(np.arange(shape[0]) + 1, y1) - np.maximum(np.arange(shape[0]), y0), 0, 1)
    return cy[:, None] * cx[None, :]


def walker_boxes(x, phase):
    """A blocky walker (head, trunk, arm, two legs) whose left edge of the trunk is at ``x``;
    its legs scissor with ``phase``.  Boxes in edge coordinates (x0, y0, x1, y1)."""
    swing = 10 * np.sin(phase)
    return [(x + 6.3, 40.4, x + 22.3, 58), (x, 58, x + 28, 130),            # head, trunk
            (x + 12 + swing, 75, x + 19 + swing, 125),                       # arm (over the trunk)
            # Legs; the swinging one lifted (painting two partly covered edges in the same row
            # over each other would darken that row beyond the union's coverage).
            (x + 3 + swing, 130, x + 13 + swing, 207.6), (x + 15 - swing, 130, x + 25 - swing, 205.3)]


def draw_walker(background, boxes, colours=((140, 170, 215), (150, 60, 40), (120, 80, 60),
                                            (60, 50, 45), (60, 50, 45))):
    """Paint the boxes over ``background`` with exact anti-aliasing in linear light."""
    image = srgb_to_linear(background).astype(np.float64)
    for box, colour in zip(boxes, colours):
        coverage = _coverage(box)[..., None]
        image = coverage * srgb_to_linear(np.array(colour, np.uint8)) + (1 - coverage) * image
    return _encode(image)


def truth_of(boxes):
    coverage = np.max([_coverage(b) for b in boxes], axis=0)
    mask = coverage >= 0.5
    top = min(b[1] for b in boxes)
    bottom = max(b[3] for b in boxes)
    cols = np.flatnonzero(mask.any(axis=0))
    centroid = float((mask.sum(axis=0) * (np.arange(W) + 0.5)).sum() / mask.sum()) if mask.any() else np.nan
    return dict(mask=mask, top=top, bottom=bottom, left=cols[0] if cols.size else None,
                right=cols[-1] + 1 if cols.size else None, centroid=centroid)


def green_studio():
    image = np.empty((H, W, 3), np.uint8)
    image[:] = KEY
    image[180:] = _encode(srgb_to_linear(np.array(KEY, np.uint8)) * 0.5)   # floor in shadow
    return image


def textured_room(seed=0):
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.normal(0, 1, (H, W, 3)).astype(np.float32), (0, 0), 4)
    noise = (noise - noise.min()) / np.ptp(noise) - 0.5
    image = np.clip(np.array([100, 140, 120]) * (1 + 0.5 * noise), 0, 255).astype(np.uint8)
    image[:, ::20] = (40, 90, 60)
    image[200:] = (90, 120, 110)
    return image


def walk_frames(background, count=40, *, x0=-20.0, speed=9.0, noise=0, seed=1):
    rng = np.random.default_rng(seed)
    frames, truths = [], []
    for i in range(count):
        boxes = walker_boxes(x0 + speed * i, 0.5 * i)
        frame = draw_walker(background, boxes)
        if noise:
            frame = np.clip(frame.astype(np.int16) + rng.integers(-noise, noise + 1, frame.shape), 0, 255).astype(np.uint8)
        frames.append(frame)
        truths.append(truth_of(boxes))
    return frames, truths


def write_video(path, frames, fourcc="mp4v", fps=25.0):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (frames[0].shape[1], frames[0].shape[0]))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def write_pngs(folder, frames, prefix="frame"):
    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(frames):
        ok, data = cv2.imencode(".png", frame)
        data.tofile(str(folder / f"{prefix}{i}.png"))
    return folder


def check_against_truth(volume, truths, *, edge_tol, side_tol, centroid_tol, iou_min=0.9):
    """Every frame with the walker fully inside is usable and its box matches the drawing."""
    inside = 0
    for i, truth in enumerate(truths):
        if truth["left"] is None:
            assert not volume.has_person[i], f"frame {i}: a person where none was drawn"
            continue
        fully_inside = truth["left"] >= 2 and truth["right"] <= W - 2
        if not fully_inside:
            assert volume.touches_border[i] or not volume.has_person[i], f"frame {i}: cut walker not flagged"
            continue
        inside += 1
        assert volume.usable[i], f"frame {i}: walker fully in view but not usable"
        assert abs(volume.top_px[i] - truth["top"]) < edge_tol, (i, volume.top_px[i], truth["top"])
        assert abs(volume.bottom_px[i] - truth["bottom"]) < edge_tol, (i, volume.bottom_px[i], truth["bottom"])
        assert abs(volume.left_px[i] - truth["left"]) <= side_tol
        assert abs(volume.right_px[i] - truth["right"]) <= side_tol
        assert abs(volume.centroid_x_px[i] - truth["centroid"]) < centroid_tol
        expected, _ = gsv_frame(truth["mask"])
        overlap = (volume.frames[i] & expected).sum() / (volume.frames[i] | expected).sum()
        assert overlap > iou_min, f"frame {i}: GSV IoU {overlap:.3f} with the drawn silhouette's"
    assert inside >= 10
    return inside


# ----------------------------------------------------------------------------- gsv_frame

def test_gsv_frame_scales_to_128_rows_and_centres_on_the_centroid():
    mask = np.zeros((400, 300), bool)
    mask[50:350, 100:200] = True              # 300 × 100 px
    frame, box = gsv_frame(mask)
    assert frame.shape == (GSV_HEIGHT_PX, GSV_WIDTH_PX) and frame.dtype == bool
    assert (box.top_px, box.bottom_px, box.left_px, box.right_px, box.centroid_x_px) == (50, 350, 100, 200, 150)
    assert frame.any(axis=1).all()                                      # all 128 rows
    columns = np.flatnonzero(frame.any(axis=0))
    assert (columns[0], columns[-1]) == (23, 64)                        # 42.7 columns centred on 44
    # An L shape: centred on its centroid, not on its box.
    mask[300:350, 200:240] = True
    frame, box = gsv_frame(mask)
    column_mass = frame.sum(axis=0)
    centre = (column_mass * (np.arange(GSV_WIDTH_PX) + 0.5)).sum() / column_mass.sum()
    assert abs(centre - GSV_WIDTH_PX / 2) < 0.6
    assert box.right_px == 240 and 150 < box.centroid_x_px < 170


def test_gsv_frame_crops_wide_silhouettes_and_handles_empty_and_soft_masks():
    wide = np.zeros((100, 400), bool)
    wide[10:90, 20:380] = True
    frame, _ = gsv_frame(wide)
    assert frame.all()                                                  # wider than 88: cut
    empty_frame, empty_box = gsv_frame(np.zeros((50, 50), bool))
    assert empty_box is None and not empty_frame.any()
    soft = np.zeros((200, 100), np.uint8)
    soft[20:180, 30:70] = 200
    frame_soft, box_soft = gsv_frame(soft)
    frame_bool, box_bool = gsv_frame(soft > 0)
    assert np.array_equal(frame_soft, frame_bool) and box_soft == box_bool


def test_gsv_from_contours_keeps_every_column_at_any_sub_pixel_placement():
    """The resampling covers the silhouette's whole footprint wherever its centroid falls
    (the warp is limited to the columns the silhouette reaches), and writes into a given
    frame exactly what it returns."""
    from gait_core.gsv import gsv_from_contours
    mask = np.zeros((320, 200), np.uint8)
    mask[10:310, 60:150] = 255                         # 300 × 90 px: 38.4 GSV columns
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    areas = []
    for shift in np.linspace(0, 1, 17):
        centroid = 105.0 + shift
        frame = gsv_from_contours(contours, top_px=10.0, bottom_px=310.0, centroid_x_px=centroid)
        columns = np.flatnonzero(frame.any(axis=0))
        assert frame[:, columns[0]:columns[-1] + 1].all(), "a gap inside the rectangle"
        assert 38 <= len(columns) <= 39
        areas.append(frame.sum())
        into = np.ones((GSV_HEIGHT_PX, GSV_WIDTH_PX), bool)
        assert gsv_from_contours(contours, top_px=10.0, bottom_px=310.0, centroid_x_px=centroid, out=into) is into
        assert np.array_equal(into, frame)
    assert max(areas) - min(areas) <= GSV_HEIGHT_PX      # at most one column more or less
    # Cut at the GSV's sides when the silhouette is placed off-centre.
    edge = gsv_from_contours(contours, top_px=10.0, bottom_px=310.0, centroid_x_px=40.0)
    assert edge[:, -1].all() and not edge[:, :40].any()


# ----------------------------------------------------------------------------- chroma key

@pytest.mark.parametrize("fourcc, name", [("mp4v", "walk é.mp4"), ("XVID", "walk.avi")])
def test_chroma_key_video_boxes_match_the_drawing(out_dir, fourcc, name):
    frames, truths = walk_frames(green_studio(), count=40)
    path = write_video(out_dir / name, frames, fourcc)
    volume = build_silhouette_volume(path)
    assert len(volume) == 40 and volume.source_name == str(path) and volume.fps == 25.0
    assert (volume.image_width_px, volume.image_height_px) == (W, H)
    assert np.array_equal(volume.frame_index, np.arange(40))
    # 4:2:0 chroma and ringing of the codec: whole-pixel sides within 2 px.
    # (The legs are 7.7 GSV pixels wide: a pixel more or less on a side is 13 % of a leg.)
    check_against_truth(volume, truths, edge_tol=0.35, side_tol=2, centroid_tol=0.6, iou_min=0.85)
    # Entering and leaving: cut off at the borders.
    seen = np.flatnonzero(volume.has_person)
    assert volume.touches_border[seen[0]] and volume.touches_border[seen[-1]] and seen[0] == 0
    for name in ("top_px", "bottom_px", "left_px", "right_px", "centroid_x_px"):
        values = getattr(volume, name)
        assert np.isfinite(values[volume.has_person]).all() and np.isnan(values[~volume.has_person]).all()


def test_auto_picks_chroma_for_a_studio_background_for_a_room_and_masks_for_silhouettes(out_dir):
    studio = open_frames(np.stack(walk_frames(green_studio(), count=3)[0]), fps=25)
    assert isinstance(choose_segmenter(studio, studio.first_frame()), ChromaKey)
    room = open_frames(np.stack(walk_frames(textured_room(), count=12)[0]), fps=25)
    assert isinstance(choose_segmenter(room, room.first_frame()), BackgroundSubtractor)
    masks = open_frames(np.stack([t["mask"] for t in walk_frames(green_studio(), count=3)[1]]), fps=25)
    assert isinstance(choose_segmenter(masks, masks.first_frame()), MaskInput)


# ----------------------------------------------------------------------------- background

def test_background_image_video_and_self_estimated(out_dir):
    room = textured_room()
    frames, truths = walk_frames(room, count=40, noise=2)
    path = write_video(out_dir / "room.avi", frames, "MJPG")
    ok, png = cv2.imencode(".png", room)
    png.tofile(str(out_dir / "empty room é.png"))
    rng = np.random.default_rng(4)
    empty = [np.clip(room.astype(np.int16) + rng.integers(-2, 3, room.shape), 0, 255).astype(np.uint8)
             for _ in range(10)]
    write_video(out_dir / "empty.avi", empty, "MJPG")
    for background in (out_dir / "empty room é.png", out_dir / "empty.avi", room, None):
        volume = build_silhouette_volume(path, background=background)
        check_against_truth(volume, truths, edge_tol=0.6, side_tol=2, centroid_tol=1.0, iou_min=0.85)


def test_wrong_background_clip_is_reported(out_dir):
    frames, _ = walk_frames(textured_room(seed=0), count=12)
    path = write_video(out_dir / "walk.avi", frames, "MJPG")
    with pytest.raises(NoPersonError, match=r"walk.avi: nearly the whole image differs from the background.*same camera"):
        # A clip of another scene, with other exposure.
        build_silhouette_volume(path, background=(textured_room(seed=9) * 0.6).astype(np.uint8))


def test_background_of_another_size_and_missing_background(out_dir):
    frames, _ = walk_frames(textured_room(), count=5)
    path = write_video(out_dir / "walk.avi", frames, "MJPG")
    small = out_dir / "small bg.png"
    cv2.imencode(".png", textured_room()[:100, :100])[1].tofile(str(small))
    with pytest.raises(InputFileError, match=r"small bg.png: the background is 100×100 px but the walk's frames are 320×240 px"):
        build_silhouette_volume(path, background=small)
    with pytest.raises(InputFileError, match=r"nope.png: background file not found"):
        build_silhouette_volume(path, background=out_dir / "nope.png")


# ----------------------------------------------------------------------------- folders, arrays

def test_image_folder_silhouette_folder_and_arrays(out_dir):
    frames, truths = walk_frames(green_studio(), count=30)
    folder = write_pngs(out_dir / "frames", frames)
    volume = build_silhouette_volume(folder, fps=30)
    assert volume.fps == 30.0
    check_against_truth(volume, truths, edge_tol=0.05, side_tol=1, centroid_tol=0.5)
    masks = [(t["mask"] * 255).astype(np.uint8) for t in truths]
    volume = build_silhouette_volume(write_pngs(out_dir / "silhouettes", masks, prefix="s_"), fps=30)
    check_against_truth(volume, truths, edge_tol=0.55, side_tol=0, centroid_tol=0.05)
    volume = build_silhouette_volume(np.stack(frames), fps=30)
    check_against_truth(volume, truths, edge_tol=0.05, side_tol=1, centroid_tol=0.5)
    volume = build_silhouette_volume(np.stack([t["mask"] for t in truths]), fps=30)
    check_against_truth(volume, truths, edge_tol=0.55, side_tol=0, centroid_tol=0.05)


# ----------------------------------------------------------------------------- errors

def test_nobody_in_the_video(out_dir):
    path = write_video(out_dir / "empty studio.mp4", [green_studio()] * 10)
    with pytest.raises(NoPersonError, match=r"empty studio.mp4: no walker found in any of its 10 frames.*key colour"):
        build_silhouette_volume(path)


def test_wrong_key_colour(out_dir):
    frames, _ = walk_frames(green_studio(), count=5)
    path = write_video(out_dir / "walk.mp4", frames)
    with pytest.raises(NoPersonError, match=r"walk.mp4: no pixel of the first frame has the key colour 'blue'"):
        build_silhouette_volume(path, segmentation="chroma", key_color="blue")
    with pytest.raises(InputFileError, match=r"key_color: unknown key colour 'purple'"):
        build_silhouette_volume(path, key_color="purple")
    with pytest.raises(InputFileError, match=r"key_tolerance: key tolerance must be between 0 and 1"):
        build_silhouette_volume(path, key_tolerance=1.5)
    with pytest.raises(InputFileError, match=r"segmentation: unknown segmentation 'magic'"):
        build_silhouette_volume(path, segmentation="magic")


def test_walker_always_cut_off(out_dir):
    frames = [draw_walker(green_studio(), [(100 + 3 * i, -10, 140 + 3 * i, 200)]) for i in range(10)]
    path = write_video(out_dir / "too close.mp4", frames)
    with pytest.raises(NoPersonError, match=r"too close.mp4: the walker touches the image border in every frame"):
        build_silhouette_volume(path)


def test_a_walk_with_a_cut_off_start_is_usable_where_the_walker_is_whole():
    frames, truths = walk_frames(green_studio(), count=20, x0=-40)
    volume = build_silhouette_volume(np.stack(frames), fps=25)
    assert not volume.usable[:4].any() and volume.touches_border[2:4].all() and volume.usable.sum() >= 10
    run = volume.longest_usable_run()
    assert volume.usable[run].all() and run.stop - run.start == volume.usable.sum()


# ----------------------------------------------------------------------------- progress, cancel

def test_progress_reports_fractions_up_to_one(out_dir):
    frames, _ = walk_frames(green_studio(), count=30)
    path = write_video(out_dir / "walk.mp4", frames)
    seen = []
    build_silhouette_volume(path, progress=seen.append)
    assert seen[-1] == 1.0 and all(0 <= f <= 1 for f in seen) and seen == sorted(seen) and len(seen) >= 10


def test_cancel_stops_the_measurement(out_dir):
    frames, _ = walk_frames(green_studio(), count=30)
    path = write_video(out_dir / "walk.mp4", frames)
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 5

    with pytest.raises(MeasurementCancelled):
        build_silhouette_volume(path, cancel=cancel)
    assert len(calls) == 6


# ----------------------------------------------------------------------------- memory, speed

def _peak_memory_of_volume(path) -> tuple[int, int]:
    tracemalloc.start()
    try:
        volume = build_silhouette_volume(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, len(volume)


def _long_walk(path, count):
    """A walker crossing back and forth for ``count`` frames (320 × 240, MJPG; drawn with
    OpenCV's fast whole-pixel rectangles)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H))
    background = green_studio()
    for i in range(count):
        x = 20 + (i * 5) % 250
        image = background.copy()
        for box, colour in zip(walker_boxes(x, 0.5 * i), ((140, 170, 215), (150, 60, 40), (120, 80, 60),
                                                           (60, 50, 45), (60, 50, 45))):
            cv2.rectangle(image, (int(box[0]), int(box[1])), (int(box[2]) - 1, int(box[3]) - 1), colour, -1)
        writer.write(image)
    writer.release()
    return path


@pytest.mark.parametrize("long_count", [600, pytest.param(1500, marks=pytest.mark.slow)])
def test_memory_grows_only_by_the_gsv_frames(out_dir, long_count):
    short_peak, short_n = _peak_memory_of_volume(_long_walk(out_dir / "short.avi", 150))
    long_peak, long_n = _peak_memory_of_volume(_long_walk(out_dir / "long.avi", long_count))
    assert (short_n, long_n) == (150, long_count)
    # A GSV frame, its coverage (one byte a pixel each) and 8 numbers.
    per_frame_output = 2 * GSV_HEIGHT_PX * GSV_WIDTH_PX + 8 * 8
    allowed = (long_n - short_n) * per_frame_output * 1.2 + 1_000_000
    growth = long_peak - short_peak
    print(f"\npeak memory: {short_n} frames {short_peak / 1e6:.2f} MB, {long_n} frames "
          f"{long_peak / 1e6:.2f} MB; growth {growth / (long_n - short_n):.0f} B/frame "
          f"(GSV frame {GSV_HEIGHT_PX * GSV_WIDTH_PX} B)")
    assert growth < allowed


@pytest.mark.slow
def test_speed_against_decoding(out_dir):
    """Decoding vs silhouette + GSV at 640 × 480 (the synthetic walker, MPEG-4 Part 2).

    The target is silhouette + GSV ≤ half the decode time.  On a shared, loaded machine the
    figures swing by 2×, so this only guards against gross regressions (a full-frame float
    pipeline costs ~10 × decode; the code before the batched sub-pixel stage 1.3–2.6 ×, the
    current one ~1.0–1.1 × in CPU time) and prints the figures for the benchmark log.
    """
    synthetic = pytest.importorskip("tools.synthetic")
    walker = synthetic.SyntheticWalker(n_frames=150)
    walker.write_videos(out_dir, views=("side",))
    path = out_dir / "side.mp4"
    decode, full = [], []
    for _ in range(3):
        start = time.process_time()
        count = sum(1 for _ in open_frames(path, read_ahead=0))
        decode.append((time.process_time() - start) / count)
        start = time.process_time()
        build_silhouette_volume(open_frames(path, read_ahead=0))
        full.append((time.process_time() - start) / count)
    decode_ms, full_ms = 1e3 * min(decode), 1e3 * min(full)
    stages_ms = full_ms - decode_ms
    print(f"\n640x480 mp4v, CPU time: decode {decode_ms:.2f} ms/frame, silhouette + GSV {stages_ms:.2f} "
          f"ms/frame ({stages_ms / decode_ms:.2f} x decode); whole stage {full_ms / decode_ms:.2f} x decode")
    assert stages_ms < 2.5 * decode_ms


# ----------------------------------------------------------------------------- real footage

def _save_debug(path, volume, frames_wanted, tag):
    DEBUG_DIR.mkdir(parents=True, exist_ok=True)
    with open_frames(path) as frames:
        tiles = []
        for index, image in frames:
            if index not in frames_wanted:
                continue
            i = int(np.flatnonzero(volume.frame_index == index)[0])
            if volume.has_person[i]:
                x0, x1 = int(volume.left_px[i]), int(volume.right_px[i])
                y0, y1 = int(round(volume.top_px[i])), int(round(volume.bottom_px[i]))
                colour = (0, 0, 255) if volume.touches_border[i] else (255, 0, 0)
                cv2.rectangle(image, (x0, y0), (x1 - 1, y1 - 1), colour, 1)
            gsv = cv2.resize(volume.frames[i].astype(np.uint8) * 255, (int(88 * image.shape[0] / 128), image.shape[0]),
                             interpolation=cv2.INTER_NEAREST)
            tiles.append(np.hstack([image, cv2.cvtColor(gsv, cv2.COLOR_GRAY2BGR)]))
    cv2.imwrite(str(DEBUG_DIR / f"{Path(path).stem}_{tag}.png"), np.vstack(tiles))


@pytest.mark.parametrize("with_background_clip", [True, False], ids=["background-clip", "self-estimated"])
def test_casia_walks_give_clean_consistent_silhouettes(casia_dir, with_background_clip):
    background = casia_dir / "001-bkgrd-090.avi" if with_background_clip else None
    medians = []
    for walk in range(1, 7):
        path = casia_dir / f"001-nm-0{walk}-090.avi"
        volume = build_silhouette_volume(path, background=background)
        usable = volume.usable
        # The data README: the whole body is in frame for ~51–61 frames a walk.
        assert 48 <= usable.sum() <= 64, f"{path.name}: {usable.sum()} usable frames"
        run = volume.longest_usable_run()
        assert run.stop - run.start >= 0.9 * usable.sum()
        heights = volume.height_px[usable]
        widths = (volume.right_px - volume.left_px)[usable]
        # A clean walker: about 140 px tall, no floor markers or shadows attached.
        assert 130 < np.median(heights) < 150 and heights.min() > 120 and heights.max() < 155
        assert 0.15 < (widths / heights).min() and (widths / heights).max() < 0.75
        fill = volume.frames[usable].mean(axis=(1, 2))
        assert 0.12 < fill.min() and fill.max() < 0.45
        medians.append(np.median(heights))
        if walk in (1, 4):
            shown = volume.frame_index[usable][[0, len(heights) // 3, 2 * len(heights) // 3, -1]]
            _save_debug(path, volume, set(shown.tolist()), "clip" if with_background_clip else "self")
    medians = np.array(medians)
    assert (medians.max() - medians.min()) / np.median(medians) < 0.02, medians


def test_casia_background_clip_and_self_estimate_agree(casia_dir):
    path = casia_dir / "001-nm-02-090.avi"
    with_clip = build_silhouette_volume(path, background=casia_dir / "001-bkgrd-090.avi")
    estimated = build_silhouette_volume(path)
    both = with_clip.usable & estimated.usable
    assert both.sum() >= 0.95 * with_clip.usable.sum()
    assert np.median(np.abs(with_clip.height_px[both] - estimated.height_px[both])) < 0.5
    assert (with_clip.frames[both] == estimated.frames[both]).mean() > 0.98


# ----------------------------------------------------------------------------- synthetic walker

def test_synthetic_walker_video_end_to_end(out_dir):
    synthetic = pytest.importorskip("tools.synthetic")
    walker = synthetic.SyntheticWalker(n_frames=50)
    walker.write_videos(out_dir, views=("side",))
    volume = build_silhouette_volume(out_dir / "side.mp4")
    exact = walker.volume("side")         # built from the renderer's exact masks
    assert len(volume) == len(exact) == 50
    assert np.array_equal(volume.usable, exact.usable)
    both = volume.usable
    height_error = volume.height_px[both] - exact.height_px[both]
    # Well inside the 1 cm height target (272 px/1.7 m = 160 px/m: 1 cm = 1.6 px).
    assert abs(np.median(height_error)) < 0.6 and np.percentile(np.abs(height_error), 90) < 0.9
    assert np.abs(volume.centroid_x_px[both] - exact.centroid_x_px[both]).max() < 1.5
    overlap = (volume.frames[both] & exact.frames[both]).sum() / (volume.frames[both] | exact.frames[both]).sum()
    assert overlap > 0.88


def test_volume_coverage_places_the_walkers_edges_to_a_fraction_of_a_pixel():
    """The volume keeps each GSV pixel's coverage: the frames are exactly its pixels of at
    least half coverage, a subset keeps the two aligned, and on a walker whose left edge
    is moved by a quarter of a frame pixel at a time the covered area moves with it (a
    boolean GSV moves by whole pixels or not at all)."""
    from tools.synthetic import SyntheticWalker
    from gait_core.volume import SilhouetteVolume

    walker = SyntheticWalker(n_frames=12, start_x_m=0.0, speed_m_per_s=1.2)
    _, bgr = walker.render("side")
    volume = build_silhouette_volume(bgr, fps=walker.fps)
    assert volume.coverage is not None and volume.coverage.dtype == np.uint8
    assert np.array_equal(volume.frames, volume.coverage >= 128)
    part = volume.subset(slice(3, 9))
    assert np.array_equal(part.coverage, volume.coverage[3:9])
    with pytest.raises(ValueError, match="coverage"):
        SilhouetteVolume(**{**{f: getattr(volume, f) for f in volume.__dataclass_fields__},
                            "coverage": volume.coverage[:, :, :10]})

    # A still rectangle on the key colour, its left edge stepped by 1/4 px through the whole
    # chroma key, outline snap and GSV path: the covered area grows by a quarter of a frame
    # pixel per row each time (in GSV pixels: rows × 1/4 × scale²).
    screen = srgb_to_linear(np.array(KEY, np.uint8))[None, None, :]
    cloth = srgb_to_linear(np.array((90, 60, 160), np.uint8))[None, None, :]
    areas, booleans = [], []
    for quarter in range(5):
        fine = np.zeros((H, 4 * W))
        fine[40:200, 4 * 100 - quarter:4 * 180] = 1.0
        alpha = cv2.resize(fine, (W, H), interpolation=cv2.INTER_AREA)[..., None]
        image = _encode(alpha * cloth + (1 - alpha) * screen)
        one = build_silhouette_volume(np.repeat(image[None], 2, axis=0), fps=25.0, segmentation="chroma")
        areas.append(one.coverage[0].sum(dtype=np.int64) / 255.0)
        booleans.append(int(one.frames[0].sum()))
    scale = GSV_HEIGHT_PX / 160.0
    expected = 160 * 0.25 * scale ** 2
    steps = np.diff(areas)
    assert np.all(steps > 0.4 * expected), (areas, expected)
    assert abs((areas[-1] - areas[0]) - 4 * expected) <= 0.15 * 4 * expected, (areas, expected)
    assert len(set(booleans)) < len(booleans), "a boolean GSV cannot follow a quarter pixel"
