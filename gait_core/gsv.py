"""The Gait Silhouette Volume (GSV, section 2.3.1 of the method): normalise each frame's
silhouette to ``h_g × w_g`` = 128 × 88 pixels and stack them.

Each silhouette is cropped to its box, scaled to 128 rows keeping its aspect ratio, and
placed in an 88-column frame centred on its horizontal centroid (Okumura, Makihara, Yagi,
§2.3.1, after Makihara et al.'s GSV).  :func:`build_silhouette_volume` runs the whole stage
on a video, a folder of frames or an array, streaming: memory grows only by one 128 × 88
frame and a few numbers per video frame.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from .errors import InputFileError, MeasurementCancelled, NoPersonError
from .silhouette import (BackgroundSubtractor, ChromaKey, MaskInput, SilhouetteExtractor,
                         estimate_background)
from .sources import FrameSource, open_frames, read_image
from .volume import GSV_HEIGHT_PX, GSV_WIDTH_PX, SilhouetteVolume

__all__ = ["GsvBox", "gsv_frame", "gsv_from_contours", "build_silhouette_volume", "choose_segmenter",
           "load_background", "SEGMENTATIONS", "BACKGROUND_SAMPLES"]

SEGMENTATIONS = ("auto", "chroma", "background", "mask")

# Frames sampled through a clip to estimate its background (median): enough for the median
# to see past a walker who covers any one place for a fifth of the clip, few enough to seek.
BACKGROUND_SAMPLES = 25

# 'auto' picks the chroma key when at least this fraction of the first frame is key-coloured.
_KEY_DOMINANT_FRACTION = 0.4


@dataclass(frozen=True)
class GsvBox:
    """A silhouette's box and horizontal centroid, in pixels of the mask it came from
    (edge coordinates)."""

    top_px: float
    bottom_px: float
    left_px: float
    right_px: float
    centroid_x_px: float

    @property
    def height_px(self) -> float:
        """The box's height, image pixels."""
        return self.bottom_px - self.top_px


def gsv_frame(mask: np.ndarray, *, height_px: int = GSV_HEIGHT_PX, width_px: int = GSV_WIDTH_PX
              ) -> tuple[np.ndarray, GsvBox | None]:
    """One GSV frame: the silhouette cropped to its box, scaled to ``height_px`` rows
    (aspect ratio kept) and centred on its horizontal centroid.

    Parameters
    ----------
    mask : (H, W) bool, or numbers where more than half the maximum is the silhouette
        The silhouette (used as it is: several blobs and holes stay).
    height_px, width_px : int
        Size of the GSV frame (``h_g``, ``w_g``).

    Returns
    -------
    frame : (height_px, width_px) bool
        The box scaled by ``height_px / box height``, with the silhouette's horizontal
        centroid on the frame's centre line (``width_px / 2``); columns beyond the frame are
        cut.  A GSV pixel is set when the silhouette covers at least half of it.  All False
        for an empty mask.
    box : GsvBox or None
        The silhouette's box and horizontal centroid in ``mask`` pixels (edge coordinates);
        None for an empty mask.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D (H, W), got shape {mask.shape}")
    if mask.dtype != bool:
        peak = float(mask.max()) if mask.size else 0.0
        mask = mask > 0.5 * peak if peak > 0 else np.zeros(mask.shape, bool)
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return np.zeros((height_px, width_px), dtype=bool), None
    cols = np.flatnonzero(mask.any(axis=0))
    top, bottom, left, right = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    crop = np.ascontiguousarray(mask[top:bottom, left:right]).view(np.uint8) * np.uint8(255)
    column_sums = crop.sum(axis=0, dtype=np.int64)
    centroid = left + float(np.dot(column_sums, np.arange(right - left) + 0.5) / column_sums.sum())
    box = GsvBox(top_px=float(top), bottom_px=float(bottom), left_px=float(left), right_px=float(right),
                 centroid_x_px=centroid)
    frame = _place_in_gsv(crop, block=(1, 1), left=left, top=top, top_px=top, bottom_px=bottom,
                          centroid_x_px=centroid, height_px=height_px, width_px=width_px)
    return frame, box


def gsv_from_contours(contours, *, origin=(0, 0), step: int = 1, row_step: int | None = None,
                      top_px: float, bottom_px: float, centroid_x_px: float,
                      height_px: int = GSV_HEIGHT_PX, width_px: int = GSV_WIDTH_PX,
                      out: np.ndarray | None = None, coverage_out: np.ndarray | None = None,
                      edge_coverage: np.ndarray | None = None) -> np.ndarray:
    """A GSV frame from a silhouette's outer contours (filled: holes closed).

    Parameters
    ----------
    contours : list of (N, 1, 2) int
        Outer contours on the grid ``(x0 + step * u, y0 + row_step * v)`` of the frame;
        each contour pixel stands for a ``row_step × step`` block.
    origin : (int, int)
        ``(y0, x0)``.
    step : int
        Grid step across (columns).
    row_step : int, optional
        Grid step down (rows); by default ``step``.
    top_px, bottom_px : float
        The frame rows mapped to the GSV's top and bottom edge (the silhouette's extent,
        sub-pixel).
    centroid_x_px : float
        The frame column mapped to the GSV's centre line.
    out : (height_px, width_px) bool, optional
        Written into (e.g. the volume's own frame) instead of a new array.
    coverage_out : (height_px, width_px) uint8, optional
        Receives each GSV pixel's coverage, 0–255 (the frame is ``coverage >= 128``).
    edge_coverage : (N, 5) int16, optional
        :attr:`~gait_core.silhouette.Silhouette.edge_coverage`: the outline's edge pixels
        are drawn with their measured coverage instead of all-or-nothing, so the GSV's
        coverage places the left and right edges to a fraction of a frame pixel.

    Returns
    -------
    (height_px, width_px) bool
    """
    if not bottom_px - top_px > 0:
        if coverage_out is not None:
            coverage_out[:] = 0
        if out is None:
            return np.zeros((height_px, width_px), dtype=bool)
        out[:] = False
        return out
    if out is None:
        out = np.zeros((height_px, width_px), dtype=bool)
    row_step = step if row_step is None else row_step
    _gsv_frames([(contours, origin, step, row_step, top_px, bottom_px, centroid_x_px, edge_coverage, out,
                  coverage_out)], height_px=height_px, width_px=width_px, cleared=False)
    return out


_EDGE_MARGIN_PX = 5   # an edge's pixels (the snap may have moved it a pixel in) and its background reference
# Frames drawn together by _gsv_frames: enough to spread numpy's cost per call, few enough
# that their canvases stay in the CPU's cache between drawing and resampling.
_GSV_CHUNK_FRAMES = 16


def _gsv_frames(jobs: list, *, height_px: int, width_px: int, cleared: bool) -> None:
    """:func:`gsv_from_contours` of many silhouettes at once (each with ``bottom_px > top_px``).

    ``jobs`` are ``(contours, origin, step, row_step, top_px, bottom_px, centroid_x_px,
    edge_coverage, out, coverage_out)`` tuples (``coverage_out`` may be None); ``cleared``
    says that ``out`` and ``coverage_out`` are all zero already.  The canvases of up to
    ``_GSV_CHUNK_FRAMES`` frames share one buffer, so that their edge coverage is drawn by a
    few numpy calls (numpy's cost per call would otherwise dominate: a frame has a few
    hundred edges).
    """
    if len(jobs) > _GSV_CHUNK_FRAMES:
        for start in range(0, len(jobs), _GSV_CHUNK_FRAMES):
            _gsv_frames(jobs[start:start + _GSV_CHUNK_FRAMES], height_px=height_px, width_px=width_px,
                        cleared=cleared)
        return
    boxes = []
    total = 0
    for job in jobs:
        contours, edges = job[0], job[7]
        x, y, w, h = cv2.boundingRect(contours[0] if len(contours) == 1 else np.concatenate(contours))
        soft = edges is not None and len(edges) > 0
        if soft:
            # Room for the pixels just outside the blob (partly covered) and their references.
            x, w = x - _EDGE_MARGIN_PX, w + 2 * _EDGE_MARGIN_PX
        boxes.append((x, y, w, h, total, soft))
        total += w * h
    buffer = np.zeros(total, dtype=np.uint8)
    canvases = []
    for job, (x, y, w, h, offset, _) in zip(jobs, boxes):
        canvas = buffer[offset:offset + w * h].reshape(h, w)
        cv2.drawContours(canvas, job[0], -1, 255, thickness=cv2.FILLED, offset=(-x, -y))
        canvases.append(canvas)
    soft = [k for k, box in enumerate(boxes) if box[5]]
    if soft:
        _draw_edge_coverage(buffer, [jobs[k][7] for k in soft], [boxes[k] for k in soft])
    for job, canvas, (x, y, *_) in zip(jobs, canvases, boxes):
        _, (y0, x0), step, row_step, top_px, bottom_px, centroid_x_px, _, out, coverage_out = job
        # A grid pixel holds its block's first frame pixel, so a coarse grid places the blob
        # up to half a block right and down.  Where the grid is coarser down than across,
        # its blocks are centred on the sampled rows by the difference, so that rows and
        # columns are placed alike (a grid of every other row, full columns: as at full
        # resolution).
        top = y0 + row_step * y - 0.5 * (row_step - step)
        _place_in_gsv(canvas, block=(row_step, step), left=x0 + step * x, top=top, top_px=top_px,
                      bottom_px=bottom_px, centroid_x_px=centroid_x_px, height_px=height_px,
                      width_px=width_px, out=out, coverage_out=coverage_out, cleared=cleared)


def _draw_edge_coverage(buffer: np.ndarray, tables: list, boxes: list) -> None:
    """Give the outlines' edge pixels their measured coverage (in place), for many canvases.

    ``buffer`` (1-D, 0/255) holds the canvases; canvas ``k`` (``boxes[k] = (x, y, w, h,
    offset, _)``) holds grid pixel ``(y + i, x + j)`` at ``buffer[offset + w i + j]``, and
    ``tables[k]`` are its edges (:attr:`Silhouette.edge_coverage`).  An edge is used where
    its references two pixels out and in agree with the drawn blob (background outside,
    walker inside), so that edges of other blobs and of filled holes are left alone.
    """
    counts = [len(t) for t in tables]
    edges = tables[0] if len(tables) == 1 else np.concatenate(tables)
    # Per edge: its row and outer column in its canvas, its canvas's width and height, and
    # the offset of its canvas's pixel (0, 0) in the buffer.
    frame = np.repeat(np.array([(y, x, w, h, offset) for x, y, w, h, offset, _ in boxes], np.intp), counts,
                      axis=0)
    rows = edges[:, 0] - frame[:, 0]
    cols = edges[:, 1] - frame[:, 1]
    width = frame[:, 2]
    sign = edges[:, 2].astype(np.intp)
    # The outer pixel at column c has its references at c - 2s and c + 3s, i.e. columns
    # c - 2 .. c + 3 of a left edge (s = 1) and c - 3 .. c + 2 of a right edge: all in the
    # canvas's row.
    inner = cols - (sign < 0)
    usable = np.flatnonzero((rows >= 0) & (rows < frame[:, 3]) & (inner >= 2) & (inner < width - 3))
    index = (frame[:, 4] + rows * width + cols).take(usable)    # buffer index of the outer pixel
    sign = sign.take(usable)
    kept = np.flatnonzero((buffer.take(index - 2 * sign) == 0) & (buffer.take(index + 3 * sign) == 255))
    index, sign, chosen = index.take(kept), sign.take(kept), usable.take(kept)
    buffer[index] = edges[:, 3].take(chosen)
    buffer[index + sign] = edges[:, 4].take(chosen)


def _place_in_gsv(canvas: np.ndarray, *, block: tuple[int, int], left: float, top: float, top_px: float,
                  bottom_px: float, centroid_x_px: float, height_px: int, width_px: int,
                  out: np.ndarray | None = None, coverage_out: np.ndarray | None = None,
                  cleared: bool = False) -> np.ndarray:
    """Resample a 0/255 silhouette image into the GSV frame.

    ``canvas`` pixel ``(i, j)`` is the frame block ``[left + bx j, +bx) × [top + by i, +by)``,
    ``block = (by, bx)``.  Frame row ``top_px`` maps to GSV row 0, ``bottom_px`` to
    ``height_px``, and column ``centroid_x_px`` to ``width_px / 2``.  An integer-factor area
    average (OpenCV's fast path) brings the canvas close to GSV resolution, and a bilinear
    warp does the exact fractional rest (a true area average for non-integer factors is
    slow in OpenCV).  ``cleared``: ``out`` and ``coverage_out`` are all zero already.
    """
    scale = height_px / (bottom_px - top_px)     # GSV pixels per frame pixel
    block_y, block_x = block
    reduce_y, reduce_x = (max(1, int(1.0 / (b * scale))) for b in block)
    if reduce_y > 1 or reduce_x > 1:
        rows, cols = canvas.shape[0] // reduce_y, canvas.shape[1] // reduce_x
        if rows >= 1 and cols >= 1:
            canvas = cv2.resize(canvas[:rows * reduce_y, :cols * reduce_x], (cols, rows),
                                interpolation=cv2.INTER_AREA)
            block_y, block_x = block_y * reduce_y, block_x * reduce_x
    size_x, size_y = block_x * scale, block_y * scale
    # Destination (pixel-centre) coordinate of source pixel j: size * j + shift.
    shift_x = (left + 0.5 * block_x - centroid_x_px) * scale + 0.5 * width_px - 0.5
    shift_y = (top + 0.5 * block_y - top_px) * scale - 0.5
    if out is None:
        out = np.zeros((height_px, width_px), dtype=bool)
    elif not cleared:
        out[:] = False
    if coverage_out is not None and not cleared:
        coverage_out[:] = 0
    # Only the columns that the bilinear footprint of the canvas reaches are resampled (the
    # warp's cost is per output pixel, and the walker fills about half the GSV's width).
    first = max(0, int(math.floor(shift_x - size_x)))
    stop = min(width_px, int(math.ceil(shift_x + size_x * canvas.shape[1])) + 1)
    if stop <= first:
        return out
    warp = np.array([[size_x, 0.0, shift_x - first], [0.0, size_y, shift_y]])
    # Warped straight into the coverage, thresholded straight into the frame (as 0/1 bytes),
    # where OpenCV can write into them: byte rows (it returns the array it wrote to).
    target = None if coverage_out is None else coverage_out[:, first:stop]
    direct = target is not None and _byte_rows(target)
    resampled = cv2.warpAffine(canvas, warp, (stop - first, height_px), dst=target if direct else None,
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if target is not None and resampled is not target:
        target[:] = resampled
    frame = out[:, first:stop]
    flags = frame.view(np.uint8) if frame.dtype == bool and _byte_rows(frame) else None
    if flags is None or cv2.threshold(resampled, 127, 1, cv2.THRESH_BINARY, dst=flags)[1] is not flags:
        np.greater_equal(resampled, 128, out=frame)
    return out


def _byte_rows(array: np.ndarray) -> bool:
    """A 2-D array of bytes whose rows OpenCV can write into (consecutive bytes)."""
    return array.itemsize == 1 and array.strides[1] == 1 and array.strides[0] >= array.shape[1]


# --------------------------------------------------------------------------- background

def load_background(background, *, shape: tuple[int, int], cancel: Callable[[], bool] | None = None
                    ) -> np.ndarray:
    """The background image for subtraction, from an image, a clip (median) or an array.

    Parameters
    ----------
    background : str, os.PathLike or ndarray
        An image file of the empty scene, a video (or folder of frames) of it, whose median
        over up to 25 sampled frames is used, or an ``(H, W, 3)`` / ``(H, W)`` uint8 array.
    shape : (int, int)
        Height and width of the walk's frames; the background must match.

    Returns
    -------
    (H, W, 3) uint8
    """
    if isinstance(background, np.ndarray):
        name = "background array"
        image = background
        if image.dtype != np.uint8 or image.ndim not in (2, 3):
            raise InputFileError(f"must be (H, W, 3) or (H, W) uint8, got {image.shape} {image.dtype}.",
                                 source=name)
    else:
        path = Path(background)
        name = str(path)
        if not path.exists():
            raise InputFileError("background file not found.", source=name,
                                 hint="Give an image or a clip of the empty scene, or omit it to "
                                      "estimate the background from the walk.")
        if path.is_file() and path.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
            image = read_image(path)
        else:
            with open_frames(path, fps=25.0 if path.is_dir() else None) as clip:
                image = estimate_background(_sampled_frames(clip, cancel=cancel))
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[:2] != tuple(shape):
        raise InputFileError(
            f"the background is {image.shape[1]}×{image.shape[0]} px but the walk's frames are "
            f"{shape[1]}×{shape[0]} px.", source=name,
            hint="Use a background clip from the same camera, position and resolution.")
    return np.ascontiguousarray(image)


def _sampled_frames(source: FrameSource, *, count: int = BACKGROUND_SAMPLES,
                    cancel: Callable[[], bool] | None = None):
    """Up to ``count`` frames spread evenly through ``source`` (BGR)."""
    total = source.info.frame_count
    if total is None:
        # Unknown length: read through, keeping every k-th frame of a growing stride.
        kept, stride = [], 1
        for index, image in source:
            _check_cancel(cancel)
            if index % stride == 0:
                kept.append(image)
                if len(kept) >= 2 * count:
                    kept, stride = kept[::2], stride * 2
        yield from kept
        return
    indices = np.unique(np.linspace(0, total - 1, min(count, total)).round().astype(int))
    for _, image in source.read_frames_at(indices):
        _check_cancel(cancel)
        yield image


def _check_cancel(cancel) -> None:
    if cancel is not None and cancel():
        raise MeasurementCancelled("measurement cancelled")


# --------------------------------------------------------------------------- segmenters

def choose_segmenter(source: FrameSource, first_frame: np.ndarray, *, segmentation: str = "auto",
                     key_color="green", key_tolerance: float = 0.5, background=None,
                     cancel: Callable[[], bool] | None = None):
    """The calibrated segmenter for a source (what ``segmentation='auto'`` would pick).

    'auto' takes masks as they are, uses the chroma key when at least 40 % of the first
    frame has the key colour, and otherwise subtracts the background (the given one, or the
    median of frames sampled through the source).

    Parameters
    ----------
    source : FrameSource
        The opened video (sampled for a background when one is needed).
    first_frame : numpy.ndarray, shape (H, W, 3) or (H, W), uint8
        Its first frame.
    segmentation : {"auto", "chroma", "background", "mask"}, optional
    key_color : str or (int, int, int), optional
        ``"green"``, ``"blue"`` or a B, G, R colour, for the chroma key.
    key_tolerance : float, optional
        The chroma key's tolerance.
    background : path or numpy.ndarray, optional
        An image or clip of the empty scene, for background subtraction.
    cancel : callable, optional
        Returns True to stop (:class:`~gait_core.errors.MeasurementCancelled`).

    Returns
    -------
    ChromaKey, BackgroundSubtractor or MaskInput
    """
    name = source.info.name
    if segmentation not in SEGMENTATIONS:
        raise InputFileError(f"unknown segmentation {segmentation!r}.", source="segmentation",
                             hint=f"Use one of: {', '.join(SEGMENTATIONS)}.")
    if segmentation == "mask" or (segmentation == "auto" and source.info.is_mask):
        return MaskInput()
    colour = first_frame.ndim == 3
    if segmentation in ("auto", "chroma"):
        try:
            key = ChromaKey(key_color, tolerance=key_tolerance)
        except ValueError as error:
            which = "key_tolerance" if "tolerance" in str(error) else "key_color"
            raise InputFileError(str(error), source=which,
                                 hint="Use 'green', 'blue', '#RRGGBB' or a (B, G, R) triple; "
                                      "a tolerance between 0 and 1.") from None
        small = _downscaled(first_frame) if colour else None
        if segmentation == "chroma" or (colour and key.key_fraction(small) >= _KEY_DOMINANT_FRACTION):
            if not colour:
                raise NoPersonError("the frames are grey, so a chroma key cannot work.", source=name,
                                    hint="Use segmentation='background', or give colour video.")
            try:
                return key.calibrate(small)
            except ValueError:
                raise NoPersonError(f"no pixel of the first frame has the key colour {key_color!r}.",
                                    source=name, hint="Is the key colour right (key_color=...)? "
                                    "Without a screen, use segmentation='background'.") from None
    if background is not None:
        image = load_background(background, shape=first_frame.shape[:2], cancel=cancel)
    else:
        image = estimate_background(_as_colour(f) for f in _sampled_frames(source, cancel=cancel))
    return BackgroundSubtractor(image).calibrate(_as_colour(first_frame))


def _downscaled(image: np.ndarray, target_width: int = 160) -> np.ndarray:
    # Enough pixels (~19 000) to judge and calibrate a screen, and cheap.
    factor = max(1, image.shape[1] // target_width)
    if factor == 1:
        return image
    return cv2.resize(image, (image.shape[1] // factor, image.shape[0] // factor),
                      interpolation=cv2.INTER_AREA)


def _as_colour(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image


# --------------------------------------------------------------------------- the volume

def build_silhouette_volume(source, *, segmentation: str = "auto", key_color="green",
                            key_tolerance: float = 0.5, background=None, fps: float | None = None,
                            progress: Callable[[float], None] | None = None,
                            cancel: Callable[[], bool] | None = None) -> SilhouetteVolume:
    """Segment the walker in every frame and build the Gait Silhouette Volume.

    Parameters
    ----------
    source : str, os.PathLike, ndarray or FrameSource
        A video file, a folder of frames (or of silhouettes), or frames as an array; see
        :func:`gait_core.sources.open_frames`.
    segmentation : {'auto', 'chroma', 'background', 'mask'}
        How to find the walker.  'auto': masks if the frames already are silhouettes, the
        chroma key if the first frame is dominated by the key colour, else background
        subtraction.
    key_color : str or (B, G, R)
        Chroma-key colour: ``'green'``, ``'blue'``, ``'#RRGGBB'`` or a BGR triple.
    key_tolerance : float
        Chroma-key tolerance in (0, 1); see :class:`gait_core.silhouette.ChromaKey`.
    background : str, os.PathLike, ndarray or None
        The empty scene for background subtraction: an image, a clip (its median) or an
        array.  None: estimated as the median of 25 frames sampled through the walk itself
        (the walker moves, so each place is empty in most of them); this costs a seek-and-
        decode of those frames.
    fps : float, optional
        Frame rate; overrides the video's own, required for folders and arrays.
    progress : callable, optional
        Called with the fraction done (float in [0, 1]) about every 1 %, or with the number
        of frames done (int) every 25 frames when the length is unknown.
    cancel : callable, optional
        Polled once a frame; when it returns True, :class:`MeasurementCancelled` is raised.

    Returns
    -------
    SilhouetteVolume
        One entry per source frame; see ``volume.usable`` for the full-body frames.

    Raises
    ------
    NoPersonError
        No walker in any frame, or the walker touches the image border in every frame.
    InputFileError, VideoDecodeError, CameraParameterError
        Bad input (see :func:`gait_core.sources.open_frames`).
    MeasurementCancelled
        ``cancel()`` returned True.
    """
    frames = source if isinstance(source, FrameSource) else open_frames(source, fps=fps)
    info = frames.info
    name = info.name
    with frames:
        first = frames.first_frame()
        segmenter = choose_segmenter(frames, first, segmentation=segmentation, key_color=key_color,
                                     key_tolerance=key_tolerance, background=background, cancel=cancel)
        extractor = SilhouetteExtractor(segmenter, image_shape=(info.height_px, info.width_px))
        needs_colour = not isinstance(segmenter, MaskInput)
        collector = _Collector(info.frame_count)
        reporter = _ProgressReporter(progress, info.frame_count)
        image_area = info.width_px * info.height_px
        frame_filling = 0   # frames whose "walker" fills most of the image
        indices: deque = deque()   # frames pushed whose silhouettes are still to come

        def collect(silhouettes):
            nonlocal frame_filling
            slots = []
            for silhouette in silhouettes:
                index = indices.popleft()
                if silhouette is None:
                    collector.add_empty(index)
                    continue
                slots.append((collector.add(index, silhouette), silhouette))
                box_area = (silhouette.right_px - silhouette.left_px) * silhouette.height_px
                frame_filling += box_area > 0.6 * image_area
            # The GSV frames of the batch at once, into the collector's (zeroed) slots, taken
            # once all are added (adding may grow, i.e. move, the collector's arrays).
            jobs = [(s.contours, s.origin, s.step, s.row_step, s.top_px, s.bottom_px, s.centroid_x_px,
                     s.edge_coverage, *collector.slot(slot)) for slot, s in slots if s.bottom_px - s.top_px > 0]
            if jobs:
                _gsv_frames(jobs, height_px=GSV_HEIGHT_PX, width_px=GSV_WIDTH_PX, cleared=True)

        # The extractor copies what it needs out of each frame, so the decoder may reuse
        # one buffer for all frames.
        for index, image in frames.stream(reuse_buffers=True):
            _check_cancel(cancel)
            if needs_colour and image.ndim == 2:
                image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
            indices.append(index)
            collect(extractor.push(image))
            reporter.update(len(indices) + collector.count)
        collect(extractor.finish())
        reporter.finish(collector.count)
    volume = collector.volume(fps=info.fps, width_px=info.width_px, height_px=info.height_px, name=name)
    if not volume.has_person.any():
        raise NoPersonError(f"no walker found in any of its {len(volume)} frames "
                            f"(segmentation: {segmenter.name}).", source=name,
                            hint=_no_person_hint(segmenter, key_color, background))
    if not volume.usable.any() and frame_filling >= 0.5 * volume.has_person.sum():
        raise NoPersonError("nearly the whole image differs from the background in every frame, so no "
                            "walker can be told apart.", source=name,
                            hint=_no_person_hint(segmenter, key_color, background))
    if not volume.usable.any():
        raise NoPersonError("the walker touches the image border in every frame, so the whole body "
                            "is never in view.", source=name,
                            hint="Frame the whole walker: move the camera back or use a wider lens.")
    return volume


def _no_person_hint(segmenter, key_color, background) -> str:
    if isinstance(segmenter, ChromaKey):
        return (f"Is the key colour right (key_color={key_color!r})? Is the walker in front of "
                "the screen? Try a larger key_tolerance, or segmentation='background'.")
    if isinstance(segmenter, MaskInput):
        return "Silhouette frames must show the walker in white on black."
    if background is not None:
        return ("Is the background clip from the same camera, position and lighting as the walk? "
                "Without it, the background is estimated from the walk itself.")
    return ("The background was estimated from the walk itself, which needs the walker to move "
            "through the frame; give a clip of the empty scene as background.")


class _Collector:
    """Per-frame results, in arrays grown by doubling (no per-frame Python objects kept)."""

    def __init__(self, expected: int | None):
        capacity = max(16, int(expected) + 2 if expected else 256)
        self.count = 0
        self._frames = np.zeros((capacity, GSV_HEIGHT_PX, GSV_WIDTH_PX), dtype=bool)
        self._coverage = np.zeros((capacity, GSV_HEIGHT_PX, GSV_WIDTH_PX), dtype=np.uint8)
        self._numbers = np.full((capacity, 5), np.nan)   # top, bottom, left, right, centroid
        self._index = np.zeros(capacity, dtype=np.int64)
        self._flags = np.zeros((capacity, 2), dtype=bool)  # has_person, touches_border

    def _grow(self):
        if self.count < len(self._index):
            return
        size = 2 * len(self._index)
        self._frames = np.concatenate([self._frames, np.zeros_like(self._frames)])[:size]
        self._coverage = np.concatenate([self._coverage, np.zeros_like(self._coverage)])[:size]
        self._numbers = np.concatenate([self._numbers, np.full_like(self._numbers, np.nan)])[:size]
        self._index = np.concatenate([self._index, np.zeros_like(self._index)])[:size]
        self._flags = np.concatenate([self._flags, np.zeros_like(self._flags)])[:size]

    def add_empty(self, index: int):
        self._grow()
        self._index[self.count] = index
        self.count += 1

    def add(self, index: int, silhouette) -> int:
        """Record a frame's silhouette; returns its slot, whose GSV frame and coverage (all
        zero) are to be filled in."""
        self._grow()
        i = self.count
        self._index[i] = index
        self._numbers[i] = (silhouette.top_px, silhouette.bottom_px, silhouette.left_px,
                            silhouette.right_px, silhouette.centroid_x_px)
        self._flags[i] = (True, silhouette.touches_border)
        self.count += 1
        return i

    def slot(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The GSV frame and coverage of slot ``i`` (views, valid until the next :meth:`add`)."""
        return self._frames[i], self._coverage[i]

    def volume(self, *, fps, width_px, height_px, name) -> SilhouetteVolume:
        n = self.count
        # A prefix view when the buffer is about full (no second copy of the frames at the
        # peak); a compact copy when it was over-allocated.
        compact = n >= 0.8 * len(self._frames)
        frames = self._frames[:n] if compact else self._frames[:n].copy()
        coverage = self._coverage[:n] if compact else self._coverage[:n].copy()
        self._frames = self._coverage = None
        numbers = self._numbers[:n].T.copy()
        flags = self._flags[:n].T.copy()
        return SilhouetteVolume(
            frames=frames, frame_index=self._index[:n].copy(),
            top_px=numbers[0], bottom_px=numbers[1], left_px=numbers[2], right_px=numbers[3],
            centroid_x_px=numbers[4], has_person=flags[0], touches_border=flags[1], fps=float(fps),
            image_width_px=int(width_px), image_height_px=int(height_px), source_name=name,
            coverage=coverage)


class _ProgressReporter:
    def __init__(self, callback, expected: int | None):
        self.callback = callback
        self.expected = expected
        self._last = -1.0

    def update(self, done: int):
        if self.callback is None:
            return
        if self.expected:
            fraction = min(1.0, done / self.expected)
            if fraction - self._last >= 0.01:
                self._last = fraction
                self.callback(fraction)
        elif done % 25 == 0:
            self.callback(done)

    def finish(self, done: int):
        if self.callback is None:
            return
        if self.expected:
            if self._last < 1.0:
                self.callback(1.0)
        else:
            self.callback(done)
