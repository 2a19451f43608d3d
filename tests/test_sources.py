"""Frame sources: real video files, image folders and arrays, and every bad-input message."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest

from gait_core.errors import CameraParameterError, InputFileError, VideoDecodeError
from gait_core.sources import natural_sort_key, open_frames

H, W = 96, 128


def _frame(index: int) -> np.ndarray:
    """A frame whose bright bar sits at column 4 * index (so the order is checkable)."""
    image = np.full((H, W, 3), (40, 160, 60), np.uint8)
    x = 4 + 4 * (index % 28)
    image[20:80, x:x + 8] = (230, 230, 230)
    return image


def _bar_column(image: np.ndarray) -> int:
    """Left edge of the bright bar (from its centre, robust to codec blur)."""
    grey = image if image.ndim == 2 else image.mean(axis=2)
    return int(round(np.flatnonzero(grey[50] > 150).mean() - 3.5))


def _write_video(path: Path, count: int, fourcc: str, fps: float = 25.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (W, H))
    assert writer.isOpened(), f"cannot write {fourcc} into {path}"
    for i in range(count):
        writer.write(_frame(i))
    writer.release()
    return path


def _write_png(path: Path, image: np.ndarray) -> None:
    ok, data = cv2.imencode(path.suffix, image)
    assert ok
    data.tofile(str(path))


@pytest.mark.parametrize("fourcc, name", [("mp4v", "walk é.mp4"), ("XVID", "walk.avi"), ("MJPG", "walk mjpg.avi")])
def test_video_file_streams_frames_in_order(out_dir, fourcc, name):
    path = _write_video(out_dir / name, 12, fourcc, fps=25.0)
    with open_frames(path) as frames:
        info = frames.info
        got = [(i, im.shape, im.dtype, _bar_column(im)) for i, im in frames]
    assert (info.kind, info.fps, info.width_px, info.height_px, info.is_mask) == ("video", 25.0, W, H, False)
    assert info.frame_count == 12 and info.name == str(path)
    assert [g[0] for g in got] == list(range(12))
    assert all(g[1] == (H, W, 3) and g[2] == np.uint8 for g in got)
    # The bar moves 4 px a frame: decoded in order, nothing dropped (codec blur ±1 px).
    assert all(abs(g[3] - (4 + 4 * g[0])) <= 1 for g in got)


def test_fps_argument_overrides_the_video(out_dir):
    path = _write_video(out_dir / "v.mp4", 3, "mp4v", fps=25.0)
    assert open_frames(path, fps=50).info.fps == 50.0


def test_read_ahead_and_direct_decoding_give_the_same_frames(out_dir):
    path = _write_video(out_dir / "v.avi", 10, "MJPG")
    direct = [im for _, im in open_frames(path, read_ahead=0)]
    ahead = [im for _, im in open_frames(path, read_ahead=3)]
    assert len(direct) == len(ahead) == 10
    assert all(np.array_equal(a, b) for a, b in zip(direct, ahead))


def test_stopping_early_releases_the_reader_and_the_source_can_be_read_again(out_dir):
    path = _write_video(out_dir / "v.mp4", 20, "mp4v")
    frames = open_frames(path)
    for index, _ in frames:
        if index == 3:
            break
    again = [index for index, _ in frames]
    assert again == list(range(20))


@pytest.mark.parametrize("read_ahead", [0, 2])
def test_reused_buffers_give_the_same_frames(out_dir, read_ahead):
    path = _write_video(out_dir / "v.avi", 14, "MJPG")
    plain = [im for _, im in open_frames(path, read_ahead=read_ahead)]
    seen, arrays = [], []
    for index, image in open_frames(path, read_ahead=read_ahead).stream(reuse_buffers=True):
        seen.append((index, image.copy()))   # valid until the next frame is asked for
        arrays.append(image)
    assert [i for i, _ in seen] == list(range(14))
    assert all(np.array_equal(a, b) for a, (_, b) in zip(plain, seen))
    # The decoder wrote into a few buffers, over and over (frame 0 is the opening decode).
    distinct = {id(a) for a in arrays[1:]}
    assert len(distinct) <= (1 if read_ahead == 0 else read_ahead + 3)


def test_default_read_ahead_is_off_on_one_core(out_dir, monkeypatch):
    import gait_core.sources as sources
    path = _write_video(out_dir / "v.avi", 3, "MJPG")
    monkeypatch.setattr(sources.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert sources.default_read_ahead() == 0 and open_frames(path).read_ahead == 0
    monkeypatch.setattr(sources.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert sources.default_read_ahead() == 2 and open_frames(path).read_ahead == 2
    assert open_frames(path, read_ahead=0).read_ahead == 0


def test_first_frame_then_iteration_decode_the_opening_frame_once(out_dir):
    path = _write_video(out_dir / "v.avi", 6, "MJPG")
    source = open_frames(path, read_ahead=0)
    first = source.first_frame()
    first[:] = 0                                  # the caller's copy: scribbling on it is harmless
    frames = [im for _, im in source]
    assert len(frames) == 6 and _bar_column(frames[0]) == 4 and frames[0].any()
    assert [_bar_column(im) for im in frames] == [4 + 4 * i for i in range(6)]
    # A source closed before it was iterated releases its decoder and still reads.
    other = open_frames(path)
    other.close()
    assert sum(1 for _ in other) == 6


def test_read_frames_at_returns_the_requested_frames(out_dir):
    path = _write_video(out_dir / "v.avi", 30, "MJPG")
    got = list(open_frames(path).read_frames_at([0, 13, 29, 40]))
    assert [i for i, _ in got] == [0, 13, 29]
    assert [abs(_bar_column(im) - (4 + 4 * (i % 28))) <= 1 for i, im in got] == [True] * 3


def test_image_folder_is_sorted_naturally_and_paths_may_be_non_ascii(out_dir):
    folder = out_dir / "frames ü"
    folder.mkdir()
    for i in range(12):   # frame2 must come before frame10
        _write_png(folder / f"frame{i}.png", _frame(i))
    (folder / "notes.txt").write_text("not an image")
    frames = open_frames(folder, fps=30)
    assert (frames.info.kind, frames.info.frame_count, frames.info.fps, frames.info.is_mask) == ("images", 12, 30.0, False)
    assert [_bar_column(im) for _, im in frames] == [4 + 4 * i for i in range(12)]


def test_folder_of_silhouettes_is_recognised_as_masks(out_dir):
    folder = out_dir / "masks"
    folder.mkdir()
    for i in range(4):
        mask = np.zeros((H, W), np.uint8)
        mask[20:80, 10 + 5 * i:30 + 5 * i] = 255
        _write_png(folder / f"m_{i:03d}.png", mask if i % 2 else cv2.cvtColor(mask, cv2.COLOR_GRAY2BGR))
    frames = open_frames(folder, fps=25)
    assert frames.info.is_mask
    images = [im for _, im in frames]
    assert all(im.shape == (H, W) and set(np.unique(im)) <= {0, 255} for im in images)


def test_grey_photos_are_not_taken_for_masks(out_dir):
    folder = out_dir / "grey"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        _write_png(folder / f"{i}.png", rng.integers(0, 256, (H, W), dtype=np.uint8))
    assert not open_frames(folder, fps=25).info.is_mask


def test_arrays_colour_grey_and_bool():
    colour = np.stack([_frame(i) for i in range(5)])
    source = open_frames(colour, fps=30)
    assert (source.info.kind, source.info.name, source.info.frame_count, source.info.is_mask) == ("array", "<array>", 5, False)
    assert [_bar_column(im) for _, im in source] == [4 + 4 * i for i in range(5)]
    masks = np.zeros((3, H, W), bool)
    masks[:, 10:50, 20:40] = True
    source = open_frames(masks, fps=30)
    assert source.info.is_mask
    first = next(iter(source))[1]
    assert first.dtype == np.uint8 and first.shape == (H, W) and first.max() == 255


def test_streaming_a_long_video_holds_only_a_few_frames(out_dir):
    path = _write_video(out_dir / "long.avi", 300, "MJPG")
    frame_bytes = H * W * 3
    tracemalloc.start()
    try:
        count = sum(1 for _ in open_frames(path))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == 300
    assert peak < 8 * frame_bytes, f"peak {peak} B is more than 8 frames of {frame_bytes} B"


# ----------------------------------------------------------------------------- errors

def test_missing_path_names_the_file(out_dir):
    path = out_dir / "nothere.mp4"
    with pytest.raises(InputFileError, match="nothere.mp4: no such file or folder"):
        open_frames(path)


def test_folder_without_images_says_so(out_dir):
    (out_dir / "readme.txt").write_text("x")
    with pytest.raises(InputFileError, match=r"out dir é: is a folder with no images"):
        open_frames(out_dir, fps=30)


def test_folder_without_fps_asks_for_it(out_dir):
    _write_png(out_dir / "0.png", _frame(0))
    with pytest.raises(InputFileError, match=r"out dir é: a folder of images has no frame rate.*--fps"):
        open_frames(out_dir)


def test_array_without_fps_asks_for_it():
    with pytest.raises(InputFileError, match=r"<array>: .*no frame rate.*--fps"):
        open_frames(np.zeros((2, 4, 4), np.uint8))


@pytest.mark.parametrize("fps", [0, -5, float("nan"), 5000, "30"])
def test_bad_fps_is_rejected(out_dir, fps):
    with pytest.raises(CameraParameterError, match="fps must be a number"):
        open_frames(np.zeros((2, 4, 4), np.uint8), fps=fps)


def test_bad_arrays_are_rejected():
    with pytest.raises(InputFileError, match=r"must be \(T, H, W\) or \(T, H, W, 3\)"):
        open_frames(np.zeros((4, 4), np.uint8), fps=30)
    with pytest.raises(InputFileError, match="must be uint8"):
        open_frames(np.zeros((2, 4, 4), np.float32), fps=30)
    with pytest.raises(VideoDecodeError, match="no frames"):
        open_frames(np.zeros((0, 4, 4), np.uint8), fps=30)


def test_still_image_given_as_video_says_so(out_dir):
    path = out_dir / "photo.png"
    _write_png(path, _frame(0))
    with pytest.raises(InputFileError, match=r"photo.png: is a still image; give a video or a folder of frames"):
        open_frames(path)
    # The same with a misleading extension: recognised by its content.
    renamed = out_dir / "photo.mp4"
    renamed.write_bytes(path.read_bytes())
    with pytest.raises(InputFileError, match="photo.mp4: is a still image"):
        open_frames(renamed)


def test_corrupt_and_empty_files_name_the_file(out_dir):
    garbage = out_dir / "garbage.mp4"
    garbage.write_bytes(b"this is not a video" * 200)
    with pytest.raises(VideoDecodeError, match="garbage.mp4: cannot be opened as a video"):
        open_frames(garbage)
    empty = out_dir / "empty.avi"
    empty.write_bytes(b"")
    with pytest.raises(VideoDecodeError, match=r"empty.avi: is an empty file \(0 bytes\)"):
        open_frames(empty)


def test_video_without_frames_names_the_file(out_dir):
    path = out_dir / "noframes.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H))
    writer.release()
    with pytest.raises(VideoDecodeError, match="noframes.avi: .*(no decodable frames|cannot be opened|empty file)"):
        open_frames(path)


def test_truncated_video_is_reported_at_the_end_of_decoding(out_dir):
    path = _write_video(out_dir / "full.avi", 60, "MJPG")
    data = path.read_bytes()
    cut = out_dir / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    frames = open_frames(cut)
    decoded = []
    with pytest.raises(VideoDecodeError, match=r"cut.avi: decoding stopped after \d+ of 60 frames: the file is truncated"):
        for index, _ in frames:
            decoded.append(index)
    assert 10 < len(decoded) < 50


def test_mixed_image_sizes_name_the_first_odd_file(out_dir):
    folder = out_dir / "mixed"
    folder.mkdir()
    for i in range(5):
        image = _frame(i) if i != 3 else cv2.resize(_frame(i), (W // 2, H // 2))
        _write_png(folder / f"f{i}.png", image)
    _write_png(folder / "f4.png", cv2.resize(_frame(4), (W // 2, H // 2)))
    with pytest.raises(InputFileError, match=r"f3.png: is 64×48 px but the first frame f0.png is 128×96 px"):
        list(open_frames(folder, fps=25))


def test_unreadable_image_in_a_folder_names_it(out_dir):
    folder = out_dir / "bad"
    folder.mkdir()
    _write_png(folder / "a1.png", _frame(0))
    (folder / "a2.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(VideoDecodeError, match="a2.png: is not a readable image"):
        list(open_frames(folder, fps=25))


def test_non_ascii_video_opens_through_an_ascii_alias_too(out_dir):
    """The Windows fallback (an ASCII hard/symbolic link) reads the same frames."""
    from gait_core.sources import _CaptureHandle
    path = _write_video(out_dir / "vidéo ü.avi", 5, "MJPG")
    handle = _CaptureHandle(path)
    alias = handle._ascii_alias(path)
    try:
        assert alias is not None and alias.isascii()
        capture = cv2.VideoCapture(alias, cv2.CAP_FFMPEG)
        count = 0
        while capture.read()[0]:
            count += 1
        capture.release()
        assert count == 5
    finally:
        handle.release()
    assert not Path(alias).exists()


def test_natural_sort_key():
    names = ["img10.png", "img2.png", "img1.png", "Img3.png", "img20b.png", "img20a.png"]
    assert sorted(names, key=natural_sort_key) == ["img1.png", "img2.png", "Img3.png", "img10.png",
                                                   "img20a.png", "img20b.png"]


def test_a_ring_of_k_buffers_keeps_the_last_k_frames(tmp_path):
    """stream(reuse_buffers=k): the last k frames handed out are still intact."""
    path = tmp_path / "ring.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for i in range(12):
        writer.write(np.full((48, 64, 3), 20 * i, np.uint8))
    writer.release()
    held = []
    for index, image in open_frames(path, read_ahead=0).stream(reuse_buffers=4):
        held = (held + [(index, image)])[-4:]
        for i, frame in held:
            assert abs(int(frame[24, 32, 0]) - 20 * i) <= 6, (index, i)
