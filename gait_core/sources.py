"""Frame sources: video files, folders of numbered images and numpy arrays, streamed.

:func:`open_frames` is the one entry point.  Whatever the input, the result iterates over
``(frame_index, image)`` pairs, ``image`` being ``(H, W, 3) uint8`` BGR, or ``(H, W) uint8`` for
grey or silhouette (mask) input, and describes itself in ``.info`` (:class:`FrameInfo`).
Frames are decoded one at a time and handed on: a source holds at most ``read_ahead`` decoded
frames besides the one being processed (by default 2 when the process may use more than one
CPU core, decoded by a background thread so that decoding overlaps the caller's work; none on
one core, where a thread cannot help), so a long video costs no more memory than a short
one.  A consumer that is done with each frame before asking for the next can let a video be
decoded into the same few buffers (``stream(reuse_buffers=True)``).

Paths with spaces and non-ASCII characters work: images are read with ``np.fromfile`` +
``cv2.imdecode`` (``cv2.imread`` cannot open non-ASCII paths on Windows), and a video that
OpenCV cannot open under its own name is opened through an ASCII alias (a short 8.3 name on
Windows, else a temporary hard or symbolic link).
"""
from __future__ import annotations

import math
import os
import queue
import re
import shutil
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from .errors import CameraParameterError, InputFileError, VideoDecodeError

__all__ = ["FrameInfo", "FrameSource", "open_frames", "default_read_ahead", "IMAGE_EXTENSIONS",
           "natural_sort_key"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")

# Leading bytes of still-image formats: a still image handed over as "the video" is a
# common mistake, and OpenCV's FFmpeg backend would happily open it as a 1-frame clip.
_IMAGE_MAGIC = (b"\x89PNG", b"\xff\xd8\xff", b"BM", b"II*\x00", b"MM\x00*", b"GIF8")

# A silhouette image is grey, and nearly all of its pixels are pure black or pure white
# (anti-aliased or resampled masks have a thin band of grey along the outline).
_MASK_EXTREME_FRACTION = 0.97

# Container frame counts are estimates for some formats; a decode that stops short of the
# count by more than this is reported as a truncated file.
_TRUNCATION_SLACK_FRACTION = 0.05
_TRUNCATION_SLACK_FRAMES = 2

_MAX_FPS = 1000.0


@dataclass(frozen=True)
class FrameInfo:
    """What a frame source holds.

    Attributes
    ----------
    name : str
        The file or folder (``"<array>"`` for arrays), for messages.
    fps : float
        Frames per second (the video's own unless overridden).
    frame_count : int or None
        Number of frames; an estimate from the container for videos, None if unknown.
    width_px, height_px : int
        Frame size.
    kind : {'video', 'images', 'array'}
    is_mask : bool
        The frames are already silhouettes (binary black/white); images are then ``(H, W)``.
    """

    name: str
    fps: float
    frame_count: int | None
    width_px: int
    height_px: int
    kind: str
    is_mask: bool


def natural_sort_key(name: str) -> tuple:
    """Sort key that orders embedded numbers by value: ``frame2`` before ``frame10``.

    Parameters
    ----------
    name : str
        A file name.

    Returns
    -------
    tuple
        Compares case-insensitively, numbers by value.

    Examples
    --------
    >>> sorted(["f10.png", "f2.png", "f1.png"], key=natural_sort_key)
    ['f1.png', 'f2.png', 'f10.png']
    """
    parts = re.split(r"(\d+)", name.lower())
    return tuple((0, int(part), part) if part.isdigit() else (1, 0, part) for part in parts)


def is_mask_image(image: np.ndarray) -> bool:
    """True if ``image`` is a binary black/white silhouette (grey, almost all 0 or 255).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8

    Returns
    -------
    bool
    """
    if image.ndim == 3:
        # A colour image whose channels are equal is a grey image saved as RGB.
        if not (np.array_equal(image[..., 0], image[..., 1])
                and np.array_equal(image[..., 0], image[..., 2])):
            return False
        image = image[..., 0]
    extreme = np.count_nonzero((image == 0) | (image == 255))
    # A frame that is all black or all white is no evidence either way; demand both values.
    has_both = np.any(image == 255) and np.any(image == 0)
    return bool(has_both and extreme >= _MASK_EXTREME_FRACTION * image.size)


def _to_grey_if_equal(image: np.ndarray) -> np.ndarray:
    return image[..., 0].copy() if image.ndim == 3 else image


class FrameSource:
    """Base class: an iterable of ``(frame_index, image)`` that is also a context manager.

    Subclasses set ``info`` and implement ``_iter_frames`` and ``read_frames_at``.
    ``read_ahead`` frames are decoded ahead by a background thread (0: decode in the caller's
    thread).
    """

    info: FrameInfo
    read_ahead: int = 0

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        return self.stream()

    def stream(self, *, reuse_buffers: bool | int = False) -> Iterator[tuple[int, np.ndarray]]:
        """Iterate over ``(frame_index, image)``.

        Parameters
        ----------
        reuse_buffers : bool or int
            Videos are decoded into a few buffers used over and over (saves allocating and
            touching a new frame each time): with True, an image is valid only until the
            next one is asked for; with an int ``k >= 1``, the last ``k`` images handed out
            stay valid (a ring of ``k`` buffers, more with the read-ahead thread).  Copy what
            must be kept longer.

        Returns
        -------
        iterator of (int, numpy.ndarray)
            ``(frame_index, image)``, image ``(H, W, 3)`` BGR or ``(H, W)`` uint8.
        """
        keep = 0 if reuse_buffers is False else max(1, int(reuse_buffers))
        if self.read_ahead > 0:
            # The thread holds up to read_ahead decoded frames in its queue, one in hand.
            ring = keep + self.read_ahead + 2 if keep else 0
            return _read_ahead(lambda: self._iter_frames(ring), self.read_ahead)
        return self._iter_frames(keep)

    def _iter_frames(self, buffers: int = 0) -> Iterator[tuple[int, np.ndarray]]:  # pragma: no cover
        """The frames; a video may decode into a ring of ``buffers`` reused arrays (0: new
        arrays)."""
        raise NotImplementedError

    def read_frames_at(self, indices) -> Iterator[tuple[int, np.ndarray]]:
        """Decode only the frames at ``indices``, for sampling.

        Parameters
        ----------
        indices : iterable of int
            0-based frame numbers, sorted; those beyond the end are skipped.

        Yields
        ------
        (int, numpy.ndarray)
            ``(frame_index, image)``, image ``(H, W, 3)`` or ``(H, W)`` uint8.
        """
        raise NotImplementedError  # pragma: no cover - abstract

    def first_frame(self) -> np.ndarray:
        """The first frame (decoded when the source was opened; no extra decode).

        Returns
        -------
        numpy.ndarray, shape (H, W, 3) or (H, W), uint8
        """
        first = getattr(self, "_first", None)
        if first is None:
            first = next(iter(self.read_frames_at([0])))[1]
        self._first = None  # hand it over rather than keep a full frame alive
        return first

    def close(self) -> None:
        """Release held resources.  Decoders belong to iterations and are released when an
        iteration ends or is abandoned; the source can be iterated again after ``close``."""

    def __enter__(self) -> "FrameSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        i = self.info
        return (f"<{type(self).__name__} {i.name!r} {i.width_px}x{i.height_px} {i.fps:g} fps "
                f"{i.frame_count} frames{' mask' if i.is_mask else ''}>")


class _Failure:
    def __init__(self, error: BaseException):
        self.error = error


_END = object()


def _read_ahead(make_iterator, depth: int):
    """Run ``make_iterator()`` in a worker thread, ``depth`` items ahead of the consumer.

    OpenCV's decoders release the GIL, so decoding the next frame overlaps the caller's
    processing of this one.  Errors raised by the iterator are re-raised in the consumer;
    abandoning the generator stops the worker and closes the iterator (and its decoder).
    """
    items: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                items.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def work():
        iterator = make_iterator()
        try:
            for item in iterator:
                if not put(item):
                    return
            put(_END)
        except BaseException as error:  # handed to the consumer, which re-raises it
            put(_Failure(error))
        finally:
            iterator.close()

    worker = threading.Thread(target=work, name="gait-frame-reader", daemon=True)
    worker.start()
    try:
        while True:
            item = items.get()
            if item is _END:
                return
            if isinstance(item, _Failure):
                raise item.error
            yield item
    finally:
        stop.set()
        while worker.is_alive():
            try:
                items.get(timeout=0.05)
            except queue.Empty:
                pass
        worker.join()


def default_read_ahead() -> int:
    """Frames to decode ahead by default.

    Returns
    -------
    int
        2 when this process may run on more than one CPU core (decoding then overlaps the
        caller's work), else 0 (the thread would only add its hand-over cost).
    """
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):   # not on Linux
        cores = os.cpu_count() or 1
    return 2 if cores > 1 else 0


def open_frames(source, *, fps: float | None = None, read_ahead: int | None = None) -> FrameSource:
    """Open a video file, a folder of frames or an array as a stream of frames.

    Parameters
    ----------
    source : str, os.PathLike or numpy.ndarray
        A video file that OpenCV decodes (mp4, avi, mov, mkv...), a folder of images
        (png/jpg/bmp/tif, ordered by natural sort: ``frame2`` before ``frame10``; binary
        black/white images are taken as silhouettes), or an array ``(T, H, W)`` (grey or mask)
        or ``(T, H, W, 3)`` (BGR) of uint8 (bool arrays are masks).
    fps : float, optional
        Frame rate.  Overrides a video's own; required for folders and arrays, which have none.
    read_ahead : int, optional
        Frames decoded ahead by a background thread (files only); 0 decodes in the caller's
        thread, holding a single frame.  Default: :func:`default_read_ahead` (2, or 0 when
        the process is confined to one CPU core).

    Returns
    -------
    FrameSource
        Iterate for ``(frame_index, image)``; ``.info`` describes the frames.  Use it in a
        ``with`` block (or call ``close()``) to release the decoder early.

    Raises
    ------
    InputFileError
        Missing path, a still image given as a video, a folder without images, folder images
        of different sizes (raised while iterating, naming the first odd file), no fps for a
        folder or array.
    VideoDecodeError
        A file that cannot be decoded, has no frames, or is truncated (raised at the end of
        the iteration, when the decoder stops well short of the container's frame count).
    CameraParameterError
        ``fps`` that is not a positive number.
    """
    if fps is not None:
        if not (isinstance(fps, (int, float, np.number)) and math.isfinite(float(fps))
                and 0 < float(fps) <= _MAX_FPS):
            raise CameraParameterError(f"fps must be a number between 0 and {_MAX_FPS:g}, got {fps!r}.",
                                       source="fps", hint="Omit it to use the video's own frame rate.")
        fps = float(fps)
    if isinstance(source, np.ndarray):
        return ArraySource(source, fps=fps)
    read_ahead = default_read_ahead() if read_ahead is None else max(0, int(read_ahead))
    if not isinstance(source, (str, os.PathLike)):
        raise InputFileError(f"expected a video file, a folder of images or an array, got "
                             f"{type(source).__name__}.", source=repr(source)[:80])
    path = Path(source)
    if not path.exists():
        parent = path.parent
        hint = ("Check the spelling; the folder exists." if parent.is_dir()
                else f"The folder {parent} does not exist either.")
        raise InputFileError("no such file or folder.", source=str(path), hint=hint)
    frames = ImageFolderSource(path, fps=fps) if path.is_dir() else VideoSource(path, fps=fps)
    frames.read_ahead = read_ahead
    return frames


def _require_fps(fps, name: str, what: str) -> float:
    if fps is None:
        raise InputFileError(f"{what} has no frame rate of its own.", source=name,
                             hint="Give the frame rate, e.g. --fps 30 (fps=30 in Python).")
    return fps


# --------------------------------------------------------------------------- arrays

class ArraySource(FrameSource):
    """Frames from an in-memory array ``(T, H, W)`` or ``(T, H, W, 3)``."""

    def __init__(self, array: np.ndarray, *, fps: float | None):
        name = "<array>"
        fps = _require_fps(fps, name, "an array of frames")
        if array.ndim not in (3, 4) or (array.ndim == 4 and array.shape[3] != 3):
            raise InputFileError(f"array frames must be (T, H, W) or (T, H, W, 3), got shape "
                                 f"{array.shape}.", source=name)
        if array.shape[0] == 0:
            raise VideoDecodeError("the array holds no frames.", source=name)
        if array.dtype == bool:
            self._scale = 255
        elif array.dtype == np.uint8:
            self._scale = None
        else:
            raise InputFileError(f"array frames must be uint8 (or bool masks), got {array.dtype}.",
                                 source=name, hint="Convert with (frames * 255).astype(np.uint8) "
                                 "if they are floats in 0..1.")
        self._array = array
        self._mask_from_colour = False
        first = self._frame(0)
        is_mask = array.dtype == bool or is_mask_image(first)
        # A (T, H, W, 3) array of black/white frames is a mask sequence: hand out (H, W).
        self._mask_from_colour = bool(is_mask and array.ndim == 4)
        self.info = FrameInfo(name=name, fps=fps, frame_count=int(array.shape[0]),
                              width_px=int(array.shape[2]), height_px=int(array.shape[1]),
                              kind="array", is_mask=bool(is_mask))

    def _frame(self, index: int) -> np.ndarray:
        frame = self._array[index]
        if self._scale is not None:
            frame = frame.astype(np.uint8) * np.uint8(self._scale)
        if self._mask_from_colour:
            frame = frame[..., 0]
        return np.ascontiguousarray(frame)

    def _iter_frames(self, buffers: int = 0):
        for index in range(self._array.shape[0]):
            yield index, self._frame(index)

    def read_frames_at(self, indices):
        """See :meth:`FrameSource.read_frames_at`."""
        for index in indices:
            if 0 <= index < self._array.shape[0]:
                yield int(index), self._frame(int(index))


# --------------------------------------------------------------------------- images

def read_image(path: Path, *, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    """Read an image file (any path, non-ASCII included) as 8-bit BGR ``(H, W, 3)`` or grey ``(H, W)``.

    16-bit images are reduced to 8 bits, and an alpha channel is dropped.

    Parameters
    ----------
    path : pathlib.Path
    flags : int, optional
        ``cv2.imdecode`` flags.

    Returns
    -------
    numpy.ndarray, shape (H, W, 3) or (H, W), uint8

    Raises
    ------
    InputFileError
        The file cannot be read.
    VideoDecodeError
        The file is not a decodable image.
    """
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as error:
        raise InputFileError(f"cannot be read ({error.strerror or error}).", source=str(path),
                             hint="Check the file's permissions.") from None
    image = cv2.imdecode(data, flags) if data.size else None
    if image is None:
        raise VideoDecodeError("is not a readable image (corrupt or an unsupported format).",
                               source=str(path), hint="Re-export it as PNG or JPEG.")
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    return image


class ImageFolderSource(FrameSource):
    """Frames from a folder of numbered images, in natural order."""

    def __init__(self, folder: Path, *, fps: float | None):
        name = str(folder)
        files = sorted((p for p in folder.iterdir()
                        if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS and not p.name.startswith(".")),
                       key=lambda p: natural_sort_key(p.name))
        if not files:
            raise InputFileError("is a folder with no images (png/jpg/bmp/tif) in it.", source=name,
                                 hint="Give a video file, or a folder of numbered frames.")
        fps = _require_fps(fps, name, "a folder of images")
        self._files = files
        first = read_image(files[0])
        # Judge "silhouettes" on a few frames spread through the sequence, not one: the first
        # frame of a mask sequence can be empty (nobody in view yet).
        probe = [first] + [read_image(files[i]) for i in sorted({len(files) // 2, len(files) - 1} - {0})]
        self._is_mask = any(is_mask_image(im) for im in probe) and all(
            is_mask_image(im) or _is_uniform_grey(im) for im in probe)
        self._first_name = files[0].name
        self._shape = first.shape[:2]
        self._first = _to_grey_if_equal(first) if self._is_mask else first
        self.info = FrameInfo(name=name, fps=fps, frame_count=len(files),
                              width_px=int(first.shape[1]), height_px=int(first.shape[0]),
                              kind="images", is_mask=bool(self._is_mask))

    def _load(self, index: int) -> np.ndarray:
        path = self._files[index]
        image = read_image(path)
        if image.shape[:2] != self._shape:
            height, width = image.shape[:2]
            raise InputFileError(
                f"is {width}×{height} px but the first frame {self._first_name} is "
                f"{self._shape[1]}×{self._shape[0]} px; all frames must have one size.",
                source=str(path), hint="Remove the odd file, or re-export the sequence at one size.")
        if self._is_mask:
            image = _to_grey_if_equal(image)
        return image

    def _iter_frames(self, buffers: int = 0):
        for index in range(len(self._files)):
            yield index, self._load(index)

    def read_frames_at(self, indices):
        """See :meth:`FrameSource.read_frames_at`."""
        for index in indices:
            if 0 <= index < len(self._files):
                yield int(index), self._load(int(index))


def _is_uniform_grey(image: np.ndarray) -> bool:
    grey = image if image.ndim == 2 else image[..., 0]
    return (image.ndim == 2 or (np.array_equal(image[..., 0], image[..., 1])
                                and np.array_equal(image[..., 0], image[..., 2]))) and (
        grey.min() == grey.max() and grey.flat[0] in (0, 255))


# --------------------------------------------------------------------------- video

def _looks_like_still_image(path: Path) -> bool:
    if path.suffix.lower() in IMAGE_EXTENSIONS + (".gif", ".webp"):
        return True
    try:
        with open(path, "rb") as handle:
            head = handle.read(12)
    except OSError:
        return False
    return head.startswith(_IMAGE_MAGIC) or (head[:4] == b"RIFF" and head[8:12] == b"WEBP")


class _CaptureHandle:
    """An OpenCV capture opened under the file's own name or through an ASCII alias."""

    def __init__(self, path: Path):
        self.path = path
        self._alias_dir: str | None = None
        self.capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        if not self.capture.isOpened() and not str(path).isascii():
            alias = self._ascii_alias(path)
            if alias is not None:
                self.capture = cv2.VideoCapture(alias, cv2.CAP_FFMPEG)

    def _ascii_alias(self, path: Path) -> str | None:
        """An ASCII-only path to the same file, or None (OpenCV's FFmpeg backend on Windows
        takes narrow-character paths, so non-ASCII names fail to open there)."""
        if os.name == "nt":
            try:
                import ctypes
                buffer = ctypes.create_unicode_buffer(32768)
                if ctypes.windll.kernel32.GetShortPathNameW(str(path), buffer, len(buffer)) and buffer.value.isascii():
                    return buffer.value
            except (AttributeError, OSError):
                pass
        folder = tempfile.mkdtemp(prefix="gait_video_")
        if not folder.isascii():
            shutil.rmtree(folder, ignore_errors=True)
            return None
        self._alias_dir = folder
        alias = os.path.join(folder, "video" + (path.suffix if path.suffix.isascii() else ""))
        for link in (os.link, os.symlink):
            try:
                link(str(path), alias)
                return alias
            except (OSError, NotImplementedError, AttributeError):
                continue
        return None

    def release(self) -> None:
        self.capture.release()
        if self._alias_dir is not None:
            shutil.rmtree(self._alias_dir, ignore_errors=True)
            self._alias_dir = None


class VideoSource(FrameSource):
    """Frames decoded from a video file by OpenCV (FFmpeg backend)."""

    def __init__(self, path: Path, *, fps: float | None):
        name = str(path)
        self._path = path
        if _looks_like_still_image(path):
            raise InputFileError("is a still image; give a video or a folder of frames.", source=name,
                                 hint="Put the numbered frames in a folder and pass the folder.")
        if not os.access(path, os.R_OK):
            raise InputFileError("cannot be read (permission denied).", source=name)
        if path.stat().st_size == 0:
            raise VideoDecodeError("is an empty file (0 bytes).", source=name,
                                   hint="Copy or export the video again.")
        handle = _CaptureHandle(path)
        if not handle.capture.isOpened():
            handle.release()
            hint = ("Rename the file or folder to ASCII characters only."
                    if not name.isascii() else
                    "Check that it is a complete video file; re-encode it to H.264 MP4 if it plays elsewhere.")
            raise VideoDecodeError("cannot be opened as a video (corrupt, truncated or an unsupported "
                                   "format).", source=name, hint=hint)
        capture = handle.capture
        count = capture.get(cv2.CAP_PROP_FRAME_COUNT)
        own_fps = capture.get(cv2.CAP_PROP_FPS)
        ok, first = capture.read()
        if not ok or first is None:
            handle.release()
            raise VideoDecodeError("contains no decodable frames.", source=name,
                                   hint="The file may be truncated or use a codec OpenCV lacks; "
                                        "re-encode it to H.264 MP4.")
        if fps is None:
            if not (math.isfinite(own_fps) and 0 < own_fps <= _MAX_FPS):
                handle.release()
                raise InputFileError(f"the video does not state a usable frame rate ({own_fps!r}).",
                                     source=name, hint="Give the frame rate, e.g. --fps 30 (fps=30 in Python).")
            fps = float(own_fps)
        frame_count = int(round(count)) if math.isfinite(count) and count >= 1 else None
        first = _normalise_video_frame(first)
        self._is_mask = is_mask_image(first)
        self._first = _to_grey_if_equal(first) if self._is_mask else first
        self.info = FrameInfo(name=name, fps=float(fps), frame_count=frame_count,
                              width_px=int(first.shape[1]), height_px=int(first.shape[0]),
                              kind="video", is_mask=self._is_mask)
        self.frames_decoded: int | None = None
        # The decoder, one frame in, is kept for the first iteration (opening a video and
        # decoding its first frame again would cost a few ms); close() releases it.
        self._parked: tuple | None = (handle, self._first)

    def first_frame(self) -> np.ndarray:
        """See :meth:`FrameSource.first_frame` (a copy while the first iteration holds it)."""
        first = super().first_frame()
        parked = self._parked
        if parked is not None and parked[1] is first:
            first = first.copy()   # the first iteration still hands out the original
        return first

    def close(self) -> None:
        """Release the decoder parked after opening (see :meth:`FrameSource.close`)."""
        parked, self._parked = getattr(self, "_parked", None), None
        if parked is not None:
            parked[0].release()

    def __del__(self):
        try:
            self.close()
        except Exception:   # pragma: no cover - interpreter shutdown
            pass

    def _open(self) -> _CaptureHandle:
        handle = _CaptureHandle(self._path)
        if not handle.capture.isOpened():
            handle.release()
            raise VideoDecodeError("could not be reopened.", source=self.info.name)
        return handle

    def _iter_frames(self, buffers: int = 0):
        # Each iteration owns its decoder (a read-ahead thread may be running it), released
        # when the iteration ends or is abandoned.
        parked, self._parked = self._parked, None
        handle = self._open() if parked is None else parked[0]
        index = 0
        ring: list = []     # reused decode buffers: OpenCV decodes into an array of the right size
        try:
            if parked is not None:
                yield 0, parked[1]
                index = 1
            start = index   # the ring's first frame (the parked one is not in it)
            while True:
                if buffers:
                    slot = (index - start) % buffers
                    ok, frame = handle.capture.read(ring[slot] if slot < len(ring) else None)
                    if ok and frame is not None and slot >= len(ring):
                        ring.append(frame)
                else:
                    ok, frame = handle.capture.read()
                if not ok or frame is None:
                    break
                frame = _normalise_video_frame(frame)
                if self._is_mask:
                    frame = _to_grey_if_equal(frame)
                yield index, frame
                index += 1
        finally:
            handle.release()
        self.frames_decoded = index
        expected = self.info.frame_count
        if index == 0:
            raise VideoDecodeError("contains no decodable frames.", source=self.info.name)
        if expected is not None and index < expected - max(_TRUNCATION_SLACK_FRAMES,
                                                           _TRUNCATION_SLACK_FRACTION * expected):
            raise VideoDecodeError(f"decoding stopped after {index} of {expected} frames: the file is "
                                   "truncated or corrupt.", source=self.info.name,
                                   hint="Copy or export the video again.")

    def read_frames_at(self, indices):
        """Decode the frames at ``indices``, seeking when the gap is long and reading through
        short gaps (seeking costs a decode from the previous key frame).

        Parameters
        ----------
        indices : iterable of int
            0-based frame numbers; negative ones are skipped, the rest decoded in order.

        Yields
        ------
        (int, numpy.ndarray)
            ``(frame_index, image)``.
        """
        indices = sorted({int(i) for i in indices if i >= 0})
        if not indices:
            return
        handle = self._open()
        try:
            position = 0
            for target in indices:
                if target - position > 8:
                    handle.capture.set(cv2.CAP_PROP_POS_FRAMES, target)
                    position = int(handle.capture.get(cv2.CAP_PROP_POS_FRAMES))
                    if position != target:  # imprecise seek: restart and read through
                        handle.capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        position = 0
                while position < target:
                    if not handle.capture.grab():
                        return
                    position += 1
                ok, frame = handle.capture.read()
                if not ok or frame is None:
                    return
                position += 1
                frame = _normalise_video_frame(frame)
                if self._is_mask:
                    frame = _to_grey_if_equal(frame)
                yield target, frame
        finally:
            handle.release()


def _normalise_video_frame(frame: np.ndarray) -> np.ndarray:
    if frame.dtype != np.uint8:
        frame = (frame >> 8).astype(np.uint8) if frame.dtype == np.uint16 else frame.astype(np.uint8)
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[..., 0]
    return frame
