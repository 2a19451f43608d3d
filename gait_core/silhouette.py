"""Silhouette extraction: chroma key, background subtraction, clean-up and sub-pixel extent.

Three segmenters turn a frame (or a crop of it) into a foreground mask:

* :class:`ChromaKey` for the virtual studio (and real green/blue screens).  A pixel is
  background when its chroma along the key's hue, *relative to its intensity*, is close to
  the key's: a shadow scales a pixel's colour, not its chromaticity, so a shadowed green
  floor stays background, while green spill on clothes (low chroma relative to intensity)
  stays foreground.  The test is three linear inequalities in BGR, so it runs as one
  ``cv2.transform`` + ``cv2.inRange`` on 8-bit data.
* :class:`BackgroundSubtractor` against a background image (given, the median of a
  background clip, or estimated from the walk itself, :func:`estimate_background`).  It
  separates *brightness* and *chromaticity* changes (after Horprasert et al., "A statistical
  approach for real-time robust background subtraction and shadow detection", ICCV FRAME-RATE
  workshop 1999): a pixel darker than the background by a moderate factor, with the same
  chromaticity, is a shadow (background); a much darker pixel, or one of another colour, is
  the walker.
* :class:`MaskInput` for frames that already are silhouettes.

:class:`SilhouetteExtractor` runs one of them on each frame, touching few pixels: it
finds the walker on a subsampled copy (or inside the box tracked from the previous frame),
segments only that region, on a grid no finer than the GSV needs; sets the pixels along
the left and right edges by their coverage (:func:`snap_outline`, so that widths do not
depend on the clothes' colours); keeps the walker's blob (the largest one, plus detached
pieces next to it such as an arm) as outer contours, which fills its holes; flags blobs
that touch the image border; and measures the top of the head and the bottom of the feet
to a fraction of a pixel by unmixing the edge pixels' colours between the local background
and the walker (:func:`subpixel_top_bottom`), for many frames at once.

Colours are unmixed in linear light: renderers anti-alias, and camera optics blur, in
linear light, so a pixel's linear colour is the coverage-weighted mean of what it sees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "KEY_COLORS_BGR", "parse_key_color", "ChromaKey", "BackgroundSubtractor", "MaskInput",
    "Silhouette", "SilhouetteExtractor", "subpixel_top_bottom", "snap_outline", "srgb_to_linear",
    "estimate_background", "median_of_images",
]

KEY_COLORS_BGR = {"green": (0, 255, 0), "blue": (255, 0, 0)}

# Intensity (mean of B, G, R): the same weight for every hue, so that green and blue keys
# (and any other) are judged alike.
_INTENSITY_BGR = np.full(3, 1.0 / 3.0)

# sRGB decoding table: anti-aliasing in renders and optical blur in cameras mix colours in
# linear light, so edge coverage is unmixed from linear values (IEC 61966-2-1 transfer curve).
_codes = np.arange(256) / 255.0
_SRGB_TO_LINEAR = np.where(_codes <= 0.04045, _codes / 12.92,
                           ((_codes + 0.055) / 1.055) ** 2.4).astype(np.float32)
_IDENTITY_UNIT = (np.arange(256) / 255.0).astype(np.float32)
# The same as (1, 256) tables for cv2.LUT (much faster than numpy's take on uint8 codes).
_SRGB_TO_LINEAR_ROW = _SRGB_TO_LINEAR.reshape(1, 256)
_IDENTITY_UNIT_ROW = _IDENTITY_UNIT.reshape(1, 256)
del _codes


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """Linear-light intensities of 8-bit sRGB code values.

    Parameters
    ----------
    values : numpy.ndarray of uint8, any shape

    Returns
    -------
    numpy.ndarray of float32, same shape
        In ``[0, 1]``.
    """
    return _SRGB_TO_LINEAR[values]


def parse_key_color(key_color) -> tuple[float, float, float]:
    """The key colour as a BGR triple (0–255).

    Parameters
    ----------
    key_color : str or sequence of 3 numbers
        A name (``'green'``, ``'blue'``), an HTML hex colour ``'#RRGGBB'`` (RGB order, as
        colour pickers show it), or a BGR triple in 0–255 (OpenCV's channel order).

    Returns
    -------
    (float, float, float)
        Blue, green, red, each 0–255.

    Raises
    ------
    ValueError
        Not a colour, or a grey (a grey key has no hue to key on).
    """
    if isinstance(key_color, str):
        text = key_color.strip().lower()
        if text in KEY_COLORS_BGR:
            bgr = KEY_COLORS_BGR[text]
        elif len(text) == 7 and text.startswith("#"):
            try:
                red, green, blue = (int(text[i:i + 2], 16) for i in (1, 3, 5))
            except ValueError:
                raise ValueError(f"key colour {key_color!r} is not a #RRGGBB hex colour.") from None
            bgr = (blue, green, red)
        else:
            raise ValueError(f"unknown key colour {key_color!r}; use one of "
                             f"{', '.join(KEY_COLORS_BGR)}, '#RRGGBB' or a BGR triple.")
    else:
        try:
            bgr = tuple(float(v) for v in key_color)
        except TypeError:
            raise ValueError(f"key colour {key_color!r} is not a colour.") from None
        if len(bgr) != 3 or not all(math.isfinite(v) and 0 <= v <= 255 for v in bgr):
            raise ValueError(f"key colour {key_color!r} must be 3 numbers in 0–255 (B, G, R).")
    bgr = tuple(float(v) for v in bgr)
    if max(bgr) - min(bgr) < 20:
        raise ValueError(f"key colour {key_color!r} is (nearly) grey; a chroma key needs a "
                         "saturated colour such as green or blue.")
    return bgr


def _chroma_axes(key_bgr) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors ``u`` (the key's hue direction in the chroma plane) and ``v`` (the chroma
    direction orthogonal to it), in BGR space."""
    key = np.asarray(key_bgr, dtype=np.float64)
    grey = np.ones(3) / math.sqrt(3.0)
    chroma = key - key.dot(grey) * grey
    u = chroma / np.linalg.norm(chroma)
    v = np.cross(grey, u)
    return u, v / np.linalg.norm(v)


class ChromaKey:
    """Chroma-key segmenter (green by default).

    A pixel ``p`` (BGR) has key chroma ``a = p·u`` along the key's hue, off-hue chroma
    ``b = p·v`` and intensity ``I`` (mean of B, G, R).  Its *key strength* is
    ``s = (a - |b|) / I``: invariant to shadows (which scale ``p``), low for greys, skin,
    clothes and spill, negative for other hues.  The pixel is background when
    ``s >= (1 - tolerance) * s_screen`` and its key chroma ``a`` is at least that times a
    floor intensity (so that near-black pixels, whose chroma is compression noise, stay
    foreground).

    Parameters
    ----------
    key_color : str or sequence of 3 numbers
        See :func:`parse_key_color`.  It selects the hue; :meth:`calibrate` then measures the
        actual screen (its hue and key strength ``s_screen``) on a frame.
    tolerance : float
        Fraction, in (0, 1), by which a pixel's key strength may fall short of the screen's
        and still be background.  Larger keys out more (risking dark-green clothes); smaller
        keeps more (risking a green fringe).

    Attributes
    ----------
    linear_light : bool
        Edge coverage is unmixed in linear light (colour footage).
    """

    linear_light = True
    name = "chroma"

    # Key strengths relative to the nominal colour's (pure green or blue: s = 2.45): the
    # virtual studio's green ~0.6, a lit real green screen ~0.27, a dull one ~0.14, CASIA-B's
    # green-tinted walls ~0.04.  'auto' wants a frame dominated by the first kind
    # (DOMINANT_FRACTION); calibration accepts all screens (KEY_LIKE_FRACTION).
    DOMINANT_FRACTION = 0.15
    KEY_LIKE_FRACTION = 0.1

    def __init__(self, key_color="green", *, tolerance: float = 0.5):
        if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
            raise ValueError(f"key tolerance must be between 0 and 1, got {tolerance!r}.")
        self.key_bgr = parse_key_color(key_color)
        self.tolerance = float(tolerance)
        self._set_key(self.key_bgr)
        nominal = np.asarray(self.key_bgr)
        self._nominal_strength = float(self._strength(nominal[None, :])[0])
        self._calibrated = False

    def _set_key(self, key_bgr) -> None:
        self._u, self._v = _chroma_axes(key_bgr)
        self._axes = np.array([self._u, self._v, _INTENSITY_BGR], dtype=np.float32)

    def _project(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Key chroma ``a``, off-hue chroma ``b`` and intensity of ``(N, 3)`` BGR pixels
        (float32), by one ``cv2.transform`` (numpy's products along a 3-long axis are slow)."""
        pixels = np.asarray(pixels, dtype=np.float32).reshape(-1, 1, 3)
        projected = cv2.transform(pixels, self._axes).reshape(-1, 3)
        return projected[:, 0], projected[:, 1], projected[:, 2]

    def _strength(self, pixels: np.ndarray, *, intensity_floor: float = 1.0) -> np.ndarray:
        """Key strength ``s`` of ``(N, 3)`` BGR pixels (float)."""
        a, b, intensity = self._project(pixels)
        return (a - np.abs(b)) / np.maximum(intensity, intensity_floor)

    def key_fraction(self, image: np.ndarray) -> float:
        """Fraction of the pixels of ``image`` that look like a chroma-key screen.

        Parameters
        ----------
        image : numpy.ndarray, shape (H, W, 3) or (H, W), uint8
            A BGR frame (grey: 0).

        Returns
        -------
        float
            In [0, 1].
        """
        if image.ndim != 3:
            return 0.0
        strength = self._strength(image.reshape(-1, 3), intensity_floor=16.0)
        return float(np.count_nonzero(strength >= self.DOMINANT_FRACTION * self._nominal_strength)
                     / len(strength))

    def calibrate(self, image: np.ndarray) -> "ChromaKey":
        """Measure the screen's actual hue and key strength on a frame.

        Parameters
        ----------
        image : numpy.ndarray, shape (h, w, 3), uint8
            BGR pixels (a frame, or a crop of one).

        Returns
        -------
        ChromaKey
            ``self``, calibrated.

        Raises
        ------
        ValueError
            No pixel of the frame looks like the key colour.
        """
        pixels = image.reshape(-1, 3).astype(np.float32)
        strength = self._strength(pixels, intensity_floor=16.0)
        key_like = strength >= self.KEY_LIKE_FRACTION * self._nominal_strength
        count = np.count_nonzero(key_like)
        if count < max(16, 0.02 * len(pixels)):
            raise ValueError("the frame shows (almost) no key colour")
        # Refine the hue on the screen's own mean colour (OpenCV's masked mean, in double
        # precision: numpy's means along a 3-long axis are slow), then take its typical
        # strength.
        screen = key_like.view(np.uint8).reshape(-1, 1)
        self._set_key(cv2.mean(pixels.reshape(-1, 1, 3), mask=screen)[:3])
        a, b, intensity = self._project(pixels)
        strength = (a - np.abs(b)) / np.maximum(intensity, 16.0)
        self.screen_strength = float(np.median(strength[key_like]))
        screen_intensity = float(np.median(intensity[key_like]))
        self.threshold = (1.0 - self.tolerance) * self.screen_strength
        # Below a quarter of the screen's intensity, chroma is judged against a fixed floor.
        self.intensity_floor = max(8.0, 0.25 * screen_intensity)
        u, v, w = self._u, self._v, _INTENSITY_BGR
        t = self.threshold
        gain = 4.0  # resolution of the 8-bit saturating test around its zero point
        self._matrix = np.array([
            np.append(gain * (u - v - t * w), 128.0),
            np.append(gain * (u + v - t * w), 128.0),
            np.append(gain * u, 128.0 - gain * t * self.intensity_floor),
        ], dtype=np.float32)
        self._calibrated = True
        return self

    def foreground(self, image: np.ndarray, *, origin=(0, 0), step=1) -> np.ndarray:
        """Foreground mask of a BGR image, or of a crop / subsampled view of a frame.

        Parameters
        ----------
        image : numpy.ndarray, shape (h, w, 3), uint8
            BGR pixels (a frame, or a crop of one).
        origin, step : optional
            Where ``image`` lies in the frame; they do not matter to a chroma key.

        Returns
        -------
        numpy.ndarray, shape (h, w), uint8
            255 = walker, 0 = screen.
        """
        if not self._calibrated:
            self.calibrate(image)
        scores = cv2.transform(np.ascontiguousarray(image), self._matrix)
        # Background where all three scores reach 128, i.e. where the lowest one does: the
        # channel-wise minimum of the split planes, thresholded (a third of the time of
        # flagging each score and merging them with a grey conversion, or of cv2.inRange).
        lowest, second, third = cv2.split(scores)
        cv2.min(lowest, second, dst=lowest)
        cv2.min(lowest, third, dst=lowest)
        return cv2.threshold(lowest, 127, 255, cv2.THRESH_BINARY_INV, dst=lowest)[1]

    def alpha(self, image: np.ndarray) -> np.ndarray:
        """Soft foreground alpha: a linear ramp of the key strength about :meth:`foreground`'s threshold.

        Parameters
        ----------
        image : numpy.ndarray, shape (h, w, 3), uint8
            BGR pixels (a frame, or a crop of one).

        Returns
        -------
        numpy.ndarray, shape (h, w), float32
            In ``[0, 1]``: 1 = walker, 0 = screen, 0.5 on the threshold.
        """
        if not self._calibrated:
            self.calibrate(image)
        pixels = image.reshape(-1, 3).astype(np.float32)
        a = pixels @ self._u.astype(np.float32)
        b = pixels @ self._v.astype(np.float32)
        intensity = np.maximum(pixels @ _INTENSITY_BGR.astype(np.float32), 1.0)
        strength = np.minimum((a - np.abs(b)) / intensity, a / self.intensity_floor)
        ramp = 0.25 * self.screen_strength
        alpha = np.clip(0.5 + (self.threshold - strength) / (2 * ramp), 0.0, 1.0)
        return alpha.reshape(image.shape[:2]).astype(np.float32)


class BackgroundSubtractor:
    """Background subtraction with shadow suppression, against a fixed background image.

    For a pixel ``p`` and its background ``B`` (BGR), the brightness ratio is
    ``r = p·B / B·B`` and the chromaticity distortion ``d = |p - r B|`` (8-bit units).  The
    pixel is foreground when ``d > chroma_threshold``, or ``r < shadow_ratio`` (much darker
    than a shadow: dark clothes), or ``r > highlight_ratio``.

    Parameters
    ----------
    background : (H, W, 3) uint8
        The empty scene, BGR, the size of the frames.
    chroma_threshold : float, optional
        Chromaticity distortion (8-bit units) above which a pixel is foreground; by default
        measured from the noise of the frame given to :meth:`calibrate`.
    shadow_ratio : float
        Pixels darker than this fraction of the background's brightness are foreground;
        between it and 1 with the background's chromaticity they are shadow.
    highlight_ratio : float
        Pixels brighter than this multiple of the background are foreground.
    """

    linear_light = True
    name = "background"

    def __init__(self, background: np.ndarray, *, chroma_threshold: float | None = None,
                 shadow_ratio: float = 0.6, highlight_ratio: float = 1.5):
        if background.ndim != 3 or background.shape[2] != 3:
            raise ValueError(f"background must be (H, W, 3) BGR, got {background.shape}")
        self.background = np.ascontiguousarray(background, dtype=np.uint8)
        background = self.background.astype(np.float32)
        # +100 keeps r finite over black background pixels (a 2 % bias on a mid grey).
        self._norm2 = np.einsum("ijk,ijk->ij", background, background) + 100.0
        # Channel-planar (3, H, W): numpy is fast on long rows, slow on rows of 3 channels.
        self._planes = np.ascontiguousarray(background.transpose(2, 0, 1))
        self.chroma_threshold = chroma_threshold
        self.shadow_ratio = float(shadow_ratio)
        self.highlight_ratio = float(highlight_ratio)

    def _views(self, origin, step, shape):
        """The background planes (float32) and their squared norm on the pixels of a crop."""
        y0, x0 = origin
        row_step, col_step = (step, step) if isinstance(step, int) else step
        height, width = shape[:2]
        rows = slice(y0, y0 + row_step * height, row_step)
        cols = slice(x0, x0 + col_step * width, col_step)
        return self._planes[:, rows, cols], self._norm2[rows, cols]

    @staticmethod
    def _distortions(image, planes, norm2):
        """Brightness ratio and chromaticity distortion of each pixel of ``image`` (h, w, 3)
        against the background ``planes`` (3, h, w)."""
        blue, green, red = cv2.split(np.ascontiguousarray(image))
        ratio = (blue * planes[0] + green * planes[1] + red * planes[2]) / norm2
        blue = blue - ratio * planes[0]
        green = green - ratio * planes[1]
        red = red - ratio * planes[2]
        return ratio, np.sqrt(blue * blue + green * green + red * red)

    def _classify(self, image, planes, norm2) -> np.ndarray:
        if self.chroma_threshold is None:
            raise RuntimeError("call calibrate() on a frame first")
        ratio, distortion = self._distortions(image, planes, norm2)
        foreground = ((distortion > self.chroma_threshold) | (ratio < self.shadow_ratio)
                      | (ratio > self.highlight_ratio))
        return foreground.view(np.uint8) * np.uint8(255)

    def calibrate(self, image: np.ndarray) -> "BackgroundSubtractor":
        """Set the chromaticity threshold from the noise of a frame (mostly background).

        Parameters
        ----------
        image : numpy.ndarray, shape (H, W, 3), uint8
            A BGR frame of the scene.

        Returns
        -------
        BackgroundSubtractor
            ``self``, calibrated.
        """
        if self.chroma_threshold is None:
            step = max(1, image.shape[1] // 320)
            sample = np.ascontiguousarray(image[::step, ::step])
            _, distortion = self._distortions(sample, *self._views((0, 0), step, sample.shape))
            # The median distortion of the (mostly background) pixels is the noise scale;
            # 6 of them, and at least 12 levels, keep compression noise out.
            self.chroma_threshold = float(max(12.0, 6.0 * np.median(distortion)))
        return self

    def foreground(self, image: np.ndarray, *, origin=(0, 0), step=1) -> np.ndarray:
        """Foreground mask of ``image``, a cropped ``frame[y0::row_step, x0::col_step]``.

        Parameters
        ----------
        image : numpy.ndarray, shape (h, w, 3), uint8
            BGR pixels (a frame, or a crop of one).
        origin : (int, int), optional
            ``(y0, x0)`` in the frame, pixels.
        step : int or (int, int), optional
            ``(row_step, col_step)``; an int for both.

        Returns
        -------
        numpy.ndarray, shape (h, w), uint8
            255 = walker.
        """
        return self._classify(image, *self._views(origin, step, image.shape))

    def foreground_rows(self, image: np.ndarray, *, rows: np.ndarray, x0: int) -> np.ndarray:
        """Foreground of ``image``, the frame's rows ``rows`` (any, e.g. two bands) from column ``x0`` on.

        Parameters
        ----------
        image : numpy.ndarray, shape (len(rows), w, 3), uint8
        rows : numpy.ndarray of int
            The frame rows ``image`` holds.
        x0 : int
            The frame column of ``image``'s first column.

        Returns
        -------
        numpy.ndarray, shape (len(rows), w), uint8
            255 = walker.
        """
        width = image.shape[1]
        return self._classify(image, self._planes[:, rows, x0:x0 + width],
                              self._norm2[rows, x0:x0 + width])


class MaskInput:
    """Frames that already are silhouettes: white (> 127) is the walker."""

    linear_light = False
    name = "mask"

    def calibrate(self, image, **_):
        """See :meth:`ChromaKey.calibrate`: nothing to calibrate here; returns ``self``."""
        return self

    def foreground(self, image: np.ndarray, *, origin=(0, 0), step=1) -> np.ndarray:
        """See :meth:`ChromaKey.foreground`: the mask frame thresholded at 127 (255 = walker)."""
        if image.ndim == 3:
            image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY)
        _, mask = cv2.threshold(np.ascontiguousarray(image), 127, 255, cv2.THRESH_BINARY)
        return mask


@dataclass(frozen=True, eq=False)
class Silhouette:
    """The walker's silhouette in one frame.

    The blob is kept as its outer contours (holes are filled by construction), traced on
    the frame subsampled by ``row_step`` down and ``step`` across from ``origin``: contour
    point ``(u, v)`` is the pixel ``(x0 + step * u, y0 + row_step * v)`` of the frame.

    Attributes
    ----------
    contours : list of (N, 1, 2) int32
        Outer contours of the walker's blob and of the pieces that belong to it.
    origin : (int, int)
        Row and column ``(y0, x0)`` in the frame of the contours' pixel (0, 0).
    step : int
        Subsampling step of the contours' pixel grid across (columns).
    top_px, bottom_px : float
        Top of the head and bottom of the feet, edge coordinates, sub-pixel.
    left_px, right_px : float
        Leftmost and rightmost edge of the blob (to ``step`` pixels).
    centroid_x_px : float
        Horizontal centroid of the blob's area (edge coordinates).
    touches_border : bool
        The blob reaches the image border (the walker is cut off).
    row_step : int, optional
        Subsampling step of the grid down (rows); by default ``step``.
    edge_coverage : (N, 5) int16 or None
        The coverage the outline snap (:func:`snap_outline`) measured at the left and right
        edges, on the contours' grid: per edge its row, the column of its outer (background
        side) pixel, the direction ``+1`` / ``-1`` to the inner pixel (the walker lies to the
        right / left) and the two pixels' coverage, 0–255.  The GSV uses it to place the
        edges to a fraction of a pixel; it may include edges of other blobs.
    """

    contours: list
    origin: tuple[int, int]
    step: int
    top_px: float
    bottom_px: float
    left_px: float
    right_px: float
    centroid_x_px: float
    touches_border: bool
    row_step: int | None = None
    edge_coverage: np.ndarray | None = None

    def __post_init__(self):
        if self.row_step is None:
            object.__setattr__(self, "row_step", self.step)

    @property
    def height_px(self) -> float:
        """Head top to feet bottom, image pixels (sub-pixel)."""
        return self.bottom_px - self.top_px

    def full_mask(self, shape: tuple[int, int]) -> np.ndarray:
        """The blob (holes filled) as a mask of the whole frame.

        Parameters
        ----------
        shape : (int, int)
            The frame's ``(H, W)``, pixels.

        Returns
        -------
        numpy.ndarray, shape (H, W), bool
        """
        canvas = np.zeros(shape, dtype=np.uint8)
        y0, x0 = self.origin
        kx, ky = self.step, self.row_step
        # Each contour pixel stands for a row_step × step block of the frame.
        points = [(c.reshape(-1, 2) * (kx, ky) + (x0, y0)).astype(np.int32) for c in self.contours]
        cv2.drawContours(canvas, [p.reshape(-1, 1, 2) for p in points], -1, 1, thickness=cv2.FILLED)
        if kx > 1 or ky > 1:   # extend each grid pixel over its block, to the right and down
            canvas = cv2.dilate(canvas, np.ones((ky, kx), np.uint8), anchor=(kx - 1, ky - 1))
        return canvas.view(bool)


# --------------------------------------------------------------------------- outline snapping

# Columns, relative to the left pixel c of an edge between c and c + 1, of the background
# reference, the outer (background) edge pixel, the inner (walker) edge pixel and the walker
# reference: of a left edge (walker on the right), and of a right edge (its mirror image).
_SNAP_COLUMNS_LEFT = np.array([-2, 0, 1, 3])[:, None]
_SNAP_COLUMNS_RIGHT = 1 - _SNAP_COLUMNS_LEFT
# Both as a (4, 2) table, column 0 for a left edge and 1 for a right one: a take along its
# rows picks an edge's columns (faster than np.where between the two).
_SNAP_COLUMNS = np.hstack([_SNAP_COLUMNS_LEFT, _SNAP_COLUMNS_RIGHT]).astype(np.intp)
_ONES_3 = np.ones(3, np.float32)
_NO_EDGE_COVERAGE = np.zeros((0, 5), np.int16)


def _snap_mask(mask: np.ndarray, pixels: np.ndarray, *, channels: int, base: int, row_stride: int,
               step: int, linear_light: bool, coverage_out: list | None = None) -> np.ndarray:
    """:func:`snap_outline` on a binary mask whose pixel ``(r, c)`` has its colour at pixel
    ``base + r * row_stride + step * c`` of ``pixels`` (1-D uint8, ``channels`` per pixel).

    ``coverage_out``, a list, receives the edges' raw coverage measurements, to be made an
    :attr:`Silhouette.edge_coverage` array by :func:`_edge_coverage_arrays` (for many frames
    at once: numpy's cost per call would otherwise dominate).
    """
    height, width = mask.shape
    if coverage_out is not None:
        coverage_out.append(_NO_EDGE_COVERAGE)
    if width < 6:
        return mask
    # Edges between columns c and c + 1 whose references (c - 2 and c + 3) lie in the mask,
    # 2 <= c <= width - 4, with the background reference on the background and the walker
    # reference on the walker: mask[c - 2] == mask[c] != mask[c + 1] == mask[c + 3].  The
    # columns where c + 1 differs from c are found by whole-image OpenCV operations (a few
    # microseconds each), flagged at column c of an array shaped like the mask (zero
    # elsewhere, so that their flat indices are the mask's; as 0/1 values viewed as bool,
    # numpy finds them several times faster than OpenCV's findNonZero, and than numpy on
    # uint8); numpy then checks the references of those few.
    flags = np.empty_like(mask)
    flags[:, :2] = 0
    flags[:, width - 3:] = 0
    edges = cv2.bitwise_xor(mask[:, 2:width - 3], mask[:, 3:width - 2], dst=flags[:, 2:width - 3])
    cv2.threshold(edges, 0, 1, cv2.THRESH_BINARY, dst=edges)
    at = np.flatnonzero(flags.view(bool))   # flat index of column c in the mask
    # 1-D takes on flat indices are much cheaper than 2-D fancy indexing in numpy.
    flat_mask = mask.reshape(-1)
    near = flat_mask.take(at + _SNAP_COLUMNS_LEFT)   # columns c - 2, c, c + 1, c + 3
    agree = (near[0] == near[1]) & (near[3] == near[2])
    at = at[agree]
    if at.size == 0:
        return mask
    right_edge = near[1][agree] != 0   # the walker at c: on the left of the edge
    n = at.size
    same_grid = base == 0 and row_stride == width and step == 1
    if same_grid:
        pixel = at
    else:
        rows = at // width
        pixel = base + rows * row_stride + step * (at - rows * width)
    # Colours of the background reference, the outer and inner edge pixels and the walker
    # reference, ``(4, n, C)``, in linear light: one take of whole pixels (a quarter of the
    # indices of a take per channel).
    index = (_SNAP_COLUMNS if step == 1 else step * _SNAP_COLUMNS).take(right_edge.view(np.uint8), axis=1)
    index += pixel
    lut = _SRGB_TO_LINEAR_ROW if linear_light else _IDENTITY_UNIT_ROW
    values = cv2.LUT(pixels.reshape(-1, channels).take(index, axis=0), lut).reshape(4, n, channels)
    # Each edge pixel is unmixed between the references and set by whether its coverage
    # (its projection on the contrast, walker minus background) reaches one half: the
    # outer pixel may turn walker, the inner one background.
    relative = values[1:] - values[:1]                  # outer, inner, walker − background
    relative *= relative[2].copy()                      # times the contrast (walker − background)
    # Their dot products with the contrast; for colour as a matrix product (numpy's sums
    # along a short last axis are slow).
    dots = relative @ _ONES_3 if channels == 3 else relative.sum(axis=-1)
    strong = dots[2] >= _MIN_EDGE_CONTRAST ** 2
    covered = dots[:2] >= 0.5 * dots[2]
    # The outer pixel (c, or c + 1) and the inner one (c + 1, or c): on the mask's own
    # grid, the pixels whose colours were taken.
    if same_grid:
        outer, inner = index[1], index[2]
    else:
        outer, inner = at + right_edge, at + ~right_edge
    flat_mask[outer[strong & covered[0]]] = 255
    flat_mask[inner[strong > covered[1]]] = 0    # strong, and not covered
    if coverage_out is not None:
        # Only the strong edges are measurements: picked out by _edge_coverage_arrays, for
        # many frames at once.
        coverage_out[-1] = (outer, right_edge, dots, strong, width)
    return mask


def _edge_coverage_arrays(raw: list) -> list:
    """:attr:`Silhouette.edge_coverage` arrays from the raw records of :func:`_snap_mask`
    (``(outer flat index, right edge, dots, strong, mask width)`` of each edge found, of
    which the ``strong`` ones are kept; or the empty array), computed for all of them at
    once."""
    records = [r for r in raw if isinstance(r, tuple)]
    if not records:
        return list(raw)
    found = np.array([len(r[3]) for r in records])
    kept = np.flatnonzero(np.concatenate([r[3] for r in records]))   # the strong edges
    # Strong edges per record: kept indices below each record's end, by a sorted search.
    ends = np.searchsorted(kept, np.cumsum(found))
    counts = np.diff(ends, prepend=0)
    outer = np.concatenate([r[0] for r in records]).take(kept)
    right_edge = np.concatenate([r[1] for r in records]).take(kept)
    dots = np.concatenate([r[2] for r in records], axis=1).take(kept, axis=1)
    widths = np.repeat(np.array([r[4] for r in records]), counts)
    # Coverage 0–255 of the outer and inner pixels (strong edges: no division by zero).
    alpha = dots[:2] / dots[2]
    np.maximum(alpha, 0.0, out=alpha)
    np.minimum(alpha, 1.0, out=alpha)
    alpha *= 255.0
    np.rint(alpha, out=alpha)
    table = np.empty((len(kept), 5), np.int16)
    table[:, 0], table[:, 1] = np.divmod(outer, widths)
    table[:, 2] = np.where(right_edge, -1, 1)
    table[:, 3:] = alpha.astype(np.int16).T   # (a contiguous cast, then a copy)
    bounds = np.cumsum(counts).tolist()
    pieces = iter([table[start:stop] for start, stop in zip([0] + bounds[:-1], bounds)])
    return [next(pieces) if isinstance(r, tuple) else r for r in raw]


def snap_outline(image: np.ndarray, mask: np.ndarray, *, origin=(0, 0), step: int = 1,
                 linear_light: bool = True) -> np.ndarray:
    """Move the left and right edges of a mask to where the walker covers half a pixel.

    A colour test decides each pixel on its own, so where a pixel is partly covered it says
    "walker" at some coverage that depends on the colours: a chroma key calls a pixel
    background until dark clothes cover nearly all of it (a dark mix looks like a shadow),
    but keys out bright colours only below a third or so.  Silhouette widths would then
    depend on the clothes by a pixel or more.  Here, for each horizontal edge of the mask,
    the two pixels on either side are unmixed (in linear light) between the background two
    pixels further out and the walker two pixels further in, and each is set by whether
    that coverage reaches one half.  Rows are what the GSV widths measure, and a row never
    straddles the backdrop-floor boundary, so a shadowed floor is its own reference.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) uint8
        The frame (C-contiguous).
    mask : (h, w) uint8
        Binary foreground mask (255 = walker, 0 = background) of the grid ``(y0 + step i,
        x0 + step j)`` of the frame; updated in place and returned.
    origin : (int, int)
        ``(y0, x0)``.
    step : int
        Grid step.
    linear_light : bool
        Unmix sRGB-decoded values (colour footage); False for coverage masks.

    Returns
    -------
    numpy.ndarray, shape (h, w), uint8
        ``mask``, edges moved.
    """
    frame_width = image.shape[1]
    y0, x0 = int(origin[0]), int(origin[1])
    return _snap_mask(mask, image.reshape(-1), channels=1 if image.ndim == 2 else image.shape[2],
                      base=y0 * frame_width + x0, row_stride=step * frame_width, step=step,
                      linear_light=linear_light)


# --------------------------------------------------------------------------- blobs

def _blob_pixel_area(contour: np.ndarray) -> float:
    # A contour runs through the centres of the boundary pixels: add half the perimeter so
    # that thin blobs (one-pixel lines, specks) are not counted as empty.
    if len(contour) <= 2:   # a speck of one or two pixels (or a short line)
        return 1.0 + 0.5 * len(contour)
    return cv2.contourArea(contour) + 0.5 * cv2.arcLength(contour, True) + 1.0


def _select_walker(foreground: np.ndarray, *, min_height_px: float, min_area_px: float, row_scale: float = 1.0):
    """Pick the walker's blob and the pieces that belong to it.

    Returns ``(contours, (x, y, w, h))`` in pixels of ``foreground``, or None when no blob
    is large enough.  ``row_scale``: a grid row's height over a grid column's width (a grid
    subsampled more down than across), for the shape of a detached head.
    """
    contours, _ = cv2.findContours(foreground, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    areas = [_blob_pixel_area(c) for c in contours]
    main = max(range(len(areas)), key=areas.__getitem__)   # the first largest, as np.argmax
    x, y, w, h = cv2.boundingRect(contours[main])
    if h < min_height_px or areas[main] < min_area_px:
        return None
    if len(contours) == 1:
        return [contours[0]], (x, y, w, h)
    # Pieces that belong to the walker: a hand, an arm or the head that the segmentation
    # detached, lying within (or just beside) the walker's box, and not mere specks.
    reach_x, reach_y = 0.15 * h + 2, 0.05 * h + 2
    keep = [contours[main]]
    x0, y0, x1, y1 = x, y, x + w, y + h
    min_piece = max(4.0, 0.003 * areas[main])
    head = None
    for index, contour in enumerate(contours):
        if index == main or areas[index] < min_piece:
            continue
        px, py, pw, ph = cv2.boundingRect(contour)
        if px < x + w + reach_x and px + pw > x - reach_x and py < y + h + reach_y and py + ph > y - reach_y:
            keep.append(contour)
            x0, y0, x1, y1 = min(x0, px), min(y0, py), max(x1, px + pw), max(y1, py + ph)
        elif _is_detached_head((px, py, pw, ph), areas[index], (x, y, w, h), areas[main],
                               row_scale=row_scale) and \
                (head is None or areas[index] > areas[head[0]]):
            head = (index, (px, py, pw, ph))
    if head is not None:
        # Silhouette completion: the walker's head, cut off from the rest by clothes the
        # colour of the background (the trunk lost), keeps the walker's full height; the
        # plausibility check then names the missing trunk.
        (index, (px, py, pw, ph)) = head
        keep.append(contours[index])
        x0, y0, x1, y1 = min(x0, px), min(y0, py), max(x1, px + pw), max(y1, py + ph)
    return keep, (x0, y0, x1 - x0, y1 - y0)


# A head cut off from the walker's blob (silhouette completion): its box above the blob's top
# by at most this many blob heights (legs alone are ~0.55 of the body, the head ~0.13, the trunk
# between them ~0.32: a gap of ~0.6 blob heights), over the blob's columns, head-shaped
# (height over width 0.8-2.5, counting hair and a hand raised to it), and at least this
# fraction of the blob's area (a head is ~0.25 of the legs').
_HEAD_GAP_HEIGHTS = 0.75
_HEAD_MIN_AREA_FRACTION = 0.08
_HEAD_ASPECT = (0.8, 2.5)


def _is_detached_head(box, area, main_box, main_area, *, row_scale: float = 1.0) -> bool:
    """Whether a blob ``box`` (x, y, w, h) looks like the walker's head above ``main_box``."""
    px, py, pw, ph = box
    x, y, w, h = main_box
    above = py + ph <= y and py >= y - _HEAD_GAP_HEIGHTS * h
    over = px >= x - 0.1 * w and px + pw <= x + 1.1 * w
    shaped = _HEAD_ASPECT[0] * pw <= ph * row_scale <= _HEAD_ASPECT[1] * pw and pw < 0.8 * w
    return above and over and shaped and area >= _HEAD_MIN_AREA_FRACTION * main_area


def _area_centroid_x(contours) -> float:
    """Horizontal centroid of the area inside outer contours, in contour pixel units
    (edge coordinates: +0.5 for the pixel centres the contours run through)."""
    area = moment_x = 0.0
    for contour in contours:
        moments = cv2.moments(contour)
        area += moments["m00"]
        moment_x += moments["m10"]
    if area <= 0:
        points = np.concatenate([c.reshape(-1, 2) for c in contours])
        return float(points[:, 0].mean()) + 0.5
    return moment_x / area + 0.5


# --------------------------------------------------------------------------- sub-pixel extent

# Rows sampled around an edge by the sub-pixel measurement: the window must span the
# anti-aliasing (1 px) and the chroma blur of 4:2:0 video (2 px); the references lie just
# outside it.
_EDGE_HALF_WINDOW = 2
_MIN_EDGE_CONTRAST = 0.04   # of full scale; weaker edges keep whole-pixel positions
_EDGE_COLUMNS_PX = 1.0      # columns within this of the extreme take part in the fit
# Offsets from a top edge row (the first walker row of a column): background reference,
# the window (2 × half rows), walker reference; negated for a bottom edge row.
_TOP_OFFSETS = np.arange(-_EDGE_HALF_WINDOW - 1, _EDGE_HALF_WINDOW + 1)[None, :]   # -3 .. 2
# 4:2:0 video shares chroma between row pairs: along a horizontal edge (the soles, the top
# of the head) a dark row can inherit the screen's chroma and key out, leaving a one-row gap
# in the mask next to the edge.  A vertical closing (by 3 rows) fills gaps of up to 2 rows
# in the edge bands (the colour unmixing itself is not fooled: chroma blur is linear).


def _segment_starts(groups: np.ndarray) -> np.ndarray:
    """Start indices of the runs of equal values in a sorted int array (non-empty)."""
    # (np.r_ would be simpler, but costs tens of microseconds a call.)
    change = np.empty(len(groups), bool)
    change[0] = True
    np.not_equal(groups[1:], groups[:-1], out=change[1:])
    return np.flatnonzero(change)


def _run_ends(starts: np.ndarray, total: int) -> np.ndarray:
    """End indices (exclusive) of the runs that begin at ``starts``, of ``total`` items."""
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:]
    ends[-1] = total
    return ends


def _unmix_edge_columns(pixels: np.ndarray, *, channels: int, base, row_stride, rows, cols, bottom,
                        groups, n_groups: int, height: int, linear_light: bool) -> np.ndarray:
    """Sub-pixel edges of many columns of many edges (several frames at once).

    Column ``i`` has a whole-pixel edge row ``rows[i]`` at column ``cols[i]``: the first
    walker row of a top edge, or the last of a bottom edge (``bottom[i]``).  Its colours
    are pixel ``base[i] + r * row_stride[i] + cols[i]`` of ``pixels`` (1-D uint8,
    ``channels`` per pixel) for rows ``r`` around the edge (rows outside ``[0, height)`` are
    not usable).  The columns of an edge form a group (``groups``, sorted, with ascending
    ``cols`` inside a group).  Returns ``(n_groups,)`` float: each group's extreme edge (the
    top of a rounded head, the bottom of a heel), NaN where no column could be unmixed.
    """
    out = np.full(n_groups, np.nan)
    if len(rows) == 0:
        return out
    sign = np.where(bottom, -1, 1)
    sample_rows = rows[None, :] + sign[None, :] * _TOP_OFFSETS.T              # (6, N)
    valid = (sample_rows.min(axis=0) >= 0) & (sample_rows.max(axis=0) < height)
    sample_rows = np.clip(sample_rows, 0, height - 1)
    index = (base + cols) + sample_rows * row_stride
    index = index.reshape(1, -1) * channels + np.arange(channels)[:, None]
    # Channel-planar (C, 6, N): numpy is fast on long rows, slow on short ones.
    lut = _SRGB_TO_LINEAR_ROW if linear_light else _IDENTITY_UNIT_ROW
    values = cv2.LUT(pixels.take(index), lut).reshape(channels, 6, -1)
    background, foreground = values[:, 0], values[:, -1]
    contrast = foreground - background
    contrast2 = (contrast * contrast).sum(axis=0)
    valid &= contrast2 >= _MIN_EDGE_CONTRAST ** 2
    # Columns at the side of the head or a foot are only partly covered, so is their walker
    # reference: their unmixing is noisy (and a textured background does not cancel out).
    # Keep the columns whose contrast is at least about half the typical one of their edge.
    count = np.bincount(groups, weights=valid.astype(float), minlength=n_groups)
    total = np.bincount(groups, weights=np.where(valid, contrast2, 0.0), minlength=n_groups)
    floor = np.where(count >= 3, 0.25 * total / np.maximum(count, 1), -np.inf)
    valid &= contrast2 >= floor[groups]
    if not valid.any():
        return out
    alpha = ((values[:, 1:-1] - background[:, None]) * contrast[:, None]).sum(axis=0)     # (4, N)
    coverage = np.clip(alpha / np.maximum(contrast2, 1e-12), 0.0, 1.0).sum(axis=0)
    # The window covers rows [r - half, r + half) around the top edge row r, and
    # [r - half + 1, r + half] around the bottom one; the edge lies `coverage` pixels
    # outward from the window's inner end.
    half = _EDGE_HALF_WINDOW
    edges = np.where(bottom, rows + 1 - half + coverage, rows + half - coverage)
    used_groups = groups[valid]
    extremes = _profile_extremes(cols[valid].astype(float), edges[valid], sign[valid].astype(float),
                                 used_groups)
    out[used_groups[_segment_starts(used_groups)]] = extremes
    return out


def _profile_extremes(x: np.ndarray, edge: np.ndarray, sign: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Extreme of each edge profile ``edge(x)`` (one per run of ``groups``): the vertex of a
    parabola fitted to the columns near the extreme, or the fitted value at an end of them
    (flat or sloping edges).  ``sign`` is +1 for a top edge (lowest value wanted), -1 for a
    bottom edge; ``x`` ascends within a group."""
    values = sign * edge
    starts = _segment_starts(groups)
    counts = _run_ends(starts, len(groups)) - starts
    lowest = np.minimum.reduceat(values, starts)
    near = values <= np.repeat(lowest, counts) + _EDGE_COLUMNS_PX
    x, values, groups = x[near], values[near], groups[near]
    starts = _segment_starts(groups)
    ends = _run_ends(starts, len(groups))
    n = (ends - starts).astype(float)
    group_sign = sign[near][starts]
    mean_value = np.add.reduceat(values, starts) / n
    # Least-squares parabola c0 + c1 d + c2 d² (d = x - its mean) from its 3 × 3 normal
    # equations, solved by Cramer's rule for all groups at once.
    centre = np.add.reduceat(x, starts) / n
    d = x - np.repeat(centre, ends - starts)
    d2 = d * d
    s1, s2, s3, s4 = (np.add.reduceat(t, starts) for t in (d, d2, d2 * d, d2 * d2))
    r0, r1, r2 = (np.add.reduceat(t, starts) for t in (values, d * values, d2 * values))
    s0 = n
    det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
    fit = (n >= 4) & (x[ends - 1] - x[starts] >= 3) & (np.abs(det) >= 1e-9)
    det = np.where(fit, det, 1.0)
    c0 = (r0 * (s2 * s4 - s3 * s3) - s1 * (r1 * s4 - s3 * r2) + s2 * (r1 * s3 - s2 * r2)) / det
    c1 = (s0 * (r1 * s4 - s3 * r2) - r0 * (s1 * s4 - s3 * s2) + s2 * (s1 * r2 - r1 * s2)) / det
    c2 = (s0 * (s2 * r2 - r1 * s3) - s1 * (s1 * r2 - r1 * s2) + r0 * (s1 * s3 - s2 * s2)) / det
    lo, hi = x[starts] - centre, x[ends - 1] - centre
    best = np.minimum(c0 + c1 * lo + c2 * lo * lo, c0 + c1 * hi + c2 * hi * hi)
    curved = c2 > 1e-6
    vertex = -c1 / (2 * np.where(curved, c2, 1.0))
    inside = curved & (vertex >= lo) & (vertex <= hi)
    best = np.where(inside, np.minimum(best, c0 - c1 * c1 / (4 * np.where(curved, c2, 1.0))), best)
    # The fit smooths the columns' noise but must not overshoot the most extreme column (a
    # flat edge that drops at one end bends the parabola out); a rounded edge's vertex lies
    # at most a few hundredths of a pixel beyond its most extreme column.
    low = np.minimum.reduceat(values, starts)
    high = np.maximum.reduceat(values, starts)
    best = np.minimum(np.maximum(best, low - 0.05), high)
    return group_sign * np.where(fit, best, mean_value)


def _column_codes(flags: np.ndarray) -> np.ndarray:
    """The columns of an ``(n, M)`` bool array as ``(M,)`` int64 bit codes: bit k of code j
    is ``flags[k, j]`` (n <= 52).

    One matrix-vector product with the powers of two (exact in floating point), several
    times faster than numpy's bit packing or argmax down the columns of a wide array (both
    walk each column with a stride).
    """
    weights = np.ldexp(1.0, np.arange(len(flags)))
    if len(flags) <= 24:   # single precision holds 24-bit integers exactly
        weights = weights.astype(np.float32)
    return (weights @ flags).astype(np.int64)


def _lowest_bit(codes: np.ndarray) -> np.ndarray:
    """Index of the lowest set bit of each int64 code (0 for 0): the exponent of the code's
    lowest set bit, which is a power of two."""
    return (np.frexp((codes & -codes).astype(np.float64))[1] - 1).clip(0).astype(np.intp)


def _first_true_row(flags: np.ndarray) -> np.ndarray:
    """``flags.argmax(axis=0)`` of an ``(n, M)`` bool array, n <= 52."""
    return _lowest_bit(_column_codes(flags))


def _edge_rows_from_bands(bands: np.ndarray, *, reach: int, step: int, widths: np.ndarray,
                          t0: np.ndarray, b1: np.ndarray, left: np.ndarray):
    """Whole-pixel edge rows of the head and the feet of several frames, from their bands.

    ``bands`` is ``(n, sum 2 w)`` uint8: for each frame, the ``n = 2 reach + 1`` rows from
    ``t0`` down (the head) beside the ``n`` rows from ``b1 - 1`` up (the feet, upside down,
    so both are searched from the outside in), over its ``w`` columns from ``left``.

    Returns ``(top_rows, bottom_rows, columns)``: per frame the first walker row at the head
    and one past the last at the feet (NaN where no column qualifies), and the columns that
    take part in the sub-pixel measurement as ``(rows, cols, bottom, groups)``, group
    ``2 i`` (head) and ``2 i + 1`` (feet) of frame ``i``.
    """
    n = 2 * reach + 1
    count = len(widths)
    # The columns as bit codes (bit k: row k is walker), closed by 3 rows: a dilation, then
    # an erosion, where rows beyond the band neither add walker nor remove it (as OpenCV's
    # morphology does at the border).
    code = _column_codes(bands > 0)
    full = (1 << n) - 1
    dilated = (code | (code << 1) | (code >> 1)) & full
    closed = dilated & ((dilated << 1) | 1) & ((dilated >> 1) | (1 << (n - 1)))
    first = _lowest_bit(closed)            # first walker row from the outside
    columns = np.arange(len(closed))
    # A column counts if the walker continues 2 rows inward (where the unmixing's walker
    # reference lies: not a speck, not the tip of a one-pixel spike) and its edge is
    # where the cleaned blob says it is (to a grid step).
    ok = (first + 2 < n) & (first >= reach - step - 1) & (first <= reach + step + 2)
    ok &= ((closed >> first) & 0b111) == 0b111   # rows first .. first + 2
    groups = np.repeat(np.arange(2 * count), np.repeat(widths, 2))
    frame = groups >> 1
    bottom = (groups & 1).astype(bool)
    group_start = np.repeat(np.cumsum(np.repeat(widths, 2)) - np.repeat(widths, 2), np.repeat(widths, 2))
    cols = left[frame] + (columns - group_start)
    rows = np.where(bottom, b1[frame] - 1 - first, t0[frame] + first)
    top_rows = np.full(count, np.nan)
    bottom_rows = np.full(count, np.nan)
    if not ok.any():
        return top_rows, bottom_rows, (rows[:0], cols[:0], bottom[:0], groups[:0])
    rows, cols, bottom, groups = rows[ok], cols[ok], bottom[ok], groups[ok]
    # Only columns whose edge row is within 2 rows of the extreme one take part.
    key = np.where(bottom, -rows, rows)
    starts = _segment_starts(groups)
    extreme = np.minimum.reduceat(key, starts)
    near = key <= np.repeat(extreme, _run_ends(starts, len(groups)) - starts) + 2
    present = groups[starts]
    head = (present & 1) == 0
    top_rows[present[head] >> 1] = extreme[head]
    bottom_rows[present[~head] >> 1] = 1 - extreme[~head]
    return top_rows, bottom_rows, (rows[near], cols[near], bottom[near], groups[near])


def _unmix_edges(image, first_rows, top_cols, last_rows, bottom_cols, *, linear_light):
    """Sub-pixel top and bottom edges from whole-pixel edge rows (frame coordinates).

    ``first_rows[i]`` is the first walker row of frame column ``top_cols[i]`` near the top
    of the head, ``last_rows[j]`` the last walker row of ``bottom_cols[j]`` near the feet.
    Returns ``(top, bottom)``, each None where no column could be unmixed.
    """
    rows = np.concatenate([first_rows, last_rows]).astype(np.intp)
    cols = np.concatenate([top_cols, bottom_cols]).astype(np.intp)
    bottom = np.concatenate([np.zeros(len(first_rows), bool), np.ones(len(last_rows), bool)])
    zeros = np.zeros(len(rows), np.intp)
    top, bottom_edge = _unmix_edge_columns(
        np.ascontiguousarray(image).reshape(-1), channels=1 if image.ndim == 2 else image.shape[2],
        base=zeros, row_stride=zeros + image.shape[1], rows=rows, cols=cols, bottom=bottom,
        groups=bottom.astype(np.intp), n_groups=2, height=image.shape[0], linear_light=linear_light)
    return (None if np.isnan(top) else float(top)), (None if np.isnan(bottom_edge) else float(bottom_edge))


def subpixel_top_bottom(image: np.ndarray, mask: np.ndarray, origin=(0, 0), *,
                        linear_light: bool = True) -> tuple[float, float]:
    """Top and bottom of a silhouette to a fraction of a pixel (edge coordinates).

    In each column near the top of the head (bottom of the feet), the colours of the few
    rows across the edge are unmixed between the background just outside and the walker just
    inside (in linear light for colour footage), and their foreground fractions summed: the
    edge lies that many pixels from the inner end of the window.  That sum is unaffected by
    any linear blur (anti-aliasing, optics, chroma subsampling) that stays inside the window.
    The columns' edges are combined by fitting a parabola around the extreme column, whose
    vertex is the top of a rounded head or the bottom of a heel, and whose mean is the edge
    of a flat one.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) uint8
        The frame.
    mask : (h, w) bool
        The walker's blob (whole pixels), a region of the frame starting at ``origin``.
    origin : (int, int)
        Row and column of ``mask[0, 0]`` in ``image``.
    linear_light : bool
        Unmix sRGB-decoded values (colour footage); False for masks, whose values already
        are coverage.

    Returns
    -------
    top_px, bottom_px : float
        Falls back to the whole-pixel edge where the edge cannot be unmixed (image border,
        weak contrast).
    """
    mask = np.asarray(mask, dtype=bool)
    rows_used = np.flatnonzero(mask.any(axis=1))
    if rows_used.size == 0:
        raise ValueError("the mask is empty")
    top_whole, bottom_whole = int(rows_used[0]), int(rows_used[-1])
    # Only columns whose first (last) walker row is within 2 px of the extreme take part,
    # so only the 3 rows at the extreme need looking at.
    band = mask[top_whole:top_whole + 3]
    top_cols = np.flatnonzero(band.any(axis=0))
    first = top_whole + band[:, top_cols].argmax(axis=0)
    band = mask[max(0, bottom_whole - 2):bottom_whole + 1][::-1]
    bottom_cols = np.flatnonzero(band.any(axis=0))
    last = bottom_whole - band[:, bottom_cols].argmax(axis=0)
    # The walker reference (2 rows inside) must lie on the walker, not beyond a thin spike.
    inner = np.clip(first + 2, 0, mask.shape[0] - 1)
    keep = mask[inner, top_cols]
    first, top_cols = first[keep], top_cols[keep]
    inner = np.clip(last - 2, 0, mask.shape[0] - 1)
    keep = mask[inner, bottom_cols]
    last, bottom_cols = last[keep], bottom_cols[keep]
    oy, ox = int(origin[0]), int(origin[1])
    top, bottom = _unmix_edges(image, first + oy, top_cols + ox, last + oy, bottom_cols + ox,
                               linear_light=linear_light)
    return (float(oy + top_whole) if top is None else top,
            float(oy + bottom_whole + 1) if bottom is None else bottom)


# --------------------------------------------------------------------------- the extractor

class _Edges:
    """A frame's bands of rows at the head and the feet, waiting for the sub-pixel
    measurement: the ``n`` rows from ``t0`` down and the ``n`` rows above ``b1``, over the
    columns from ``left``.  Their masks ``(n, w)`` uint8 run from the outside in (the feet
    band upside down); their colours ``(n, w, C)`` uint8 are in frame order."""

    __slots__ = ("mask_top", "mask_bottom", "pixels_top", "pixels_bottom", "t0", "b1", "left", "reach",
                 "step")

    def __init__(self, mask_top, mask_bottom, pixels_top, pixels_bottom, t0, b1, left, reach, step):
        self.mask_top, self.mask_bottom = mask_top, mask_bottom
        self.pixels_top, self.pixels_bottom = pixels_top, pixels_bottom
        self.t0, self.b1, self.left, self.reach, self.step = t0, b1, left, reach, step


class SilhouetteExtractor:
    """Extract the walker's silhouette frame after frame (keeps tracking state).

    Each frame costs little more than segmenting the pixels around the walker:

    1. The region: the walker's box from the previous frame, grown by the motion that one
       frame allows; or, on the first frame, when the walker left that box, and every
       ``search_every`` frames, the box found on the frame subsampled to ~160 × 120.
    2. The region is segmented on a grid subsampled by ``step`` across (1 for walkers up to
       ~340 px tall, 2 up to ~510, ...) and by ``row_step`` down (1 for walkers up to
       ~255 px tall, 2 up to ~383, ...: the GSV has 128 rows, so more rows are wasted,
       while widths keep the finer grid), its left and right edges are snapped to half
       coverage (:func:`snap_outline`), and the walker's blob and its pieces are kept as
       outer contours (which fills holes).
    3. Top and bottom are measured at full resolution in a thin band of rows at the head and
       at the feet (:func:`subpixel_top_bottom`'s unmixing).  The bands are copied out of
       the frame and measured for many frames at once (numpy's cost per call would
       otherwise dominate: a band holds a few thousand pixels).

    :meth:`push` takes frames and returns the silhouettes completed so far (in frame order;
    none while a batch fills up); :meth:`finish` completes the rest.  Calling the extractor
    on a frame does both for that one frame.  The frames themselves are not kept: a frame
    may be overwritten as soon as :meth:`push` returns.

    Parameters
    ----------
    segmenter : ChromaKey, BackgroundSubtractor or MaskInput
        Calibrated.
    image_shape : (int, int)
        Height and width of the frames.
    min_height_fraction : float
        Smallest walker, as a fraction of the image height, that counts as a person.
    open_px : int, optional
        Size of a morphological opening applied to the mask (removes noise specks); default
        3 for background subtraction, none for chroma keys and masks.
    search_every : int
        Re-find the walker on the whole (subsampled) frame every this many frames, even when
        tracking succeeds.
    snap_outline : bool
        Set the pixels along the left and right edges by their coverage
        (:func:`snap_outline`), so that widths do not depend on the clothes' colours.
    batch_frames : int
        Frames whose sub-pixel extent is measured together (each holds ~10 kB of bands).
    """

    # Work on a grid where the walker is at least this many columns' steps tall (widths
    # are measured across, to well below a GSV pixel) ...
    _MIN_WORK_HEIGHT_PX = 170
    # ... and at least as many rows tall as the GSV (128 rows): each GSV row then gets a
    # grid row or more, and segmenting twice as many rows only costs time.
    _MIN_WORK_ROWS = 128

    def __init__(self, segmenter, *, image_shape: tuple[int, int], min_height_fraction: float = 0.08,
                 open_px: int | None = None, search_every: int = 12, snap_outline: bool = True,
                 batch_frames: int = 64):
        self.segmenter = segmenter
        self.height, self.width = int(image_shape[0]), int(image_shape[1])
        # The coarse search works at ~160×120: enough to find a walker a tenth of the
        # image tall, and cheap.
        self.search_step = max(1, min(self.width // 160, self.height // 120))
        self.min_height_px = min_height_fraction * self.height
        # A standing person covers ~0.15 h²; accept much less (a walker entering the frame).
        self.min_area_px = 0.02 * self.min_height_px ** 2
        if open_px is None:
            open_px = 3 if isinstance(segmenter, BackgroundSubtractor) else 0
        self._kernel = (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px))
                        if open_px and open_px > 1 else None)
        self.search_every = int(search_every)
        self._snap_outline = bool(snap_outline)
        self.batch_frames = max(1, int(batch_frames))
        self._previous: tuple[int, int, int, int] | None = None   # x, y, w, h of the last blob
        self._since_search = 0
        self._work = None
        self._scratch = np.empty(0, np.uint8)   # the region's pixels, reused frame after frame
        self._pending: list = []   # [silhouette fields, _Edges or None] or None, in frame order

    # -- regions -------------------------------------------------------------------------
    def _step_for(self, height_px: float) -> int:
        """The grid step across (columns) for a walker ``height_px`` tall."""
        return max(1, int(height_px // self._MIN_WORK_HEIGHT_PX))

    def _grid_for(self, height_px: float) -> tuple[int, int]:
        """The grid steps ``(down, across)`` for a walker ``height_px`` tall."""
        step = self._step_for(height_px)
        return max(step, int(height_px // self._MIN_WORK_ROWS)), step

    def _coarse_region(self, image):
        """``(region, grid)`` around the walker, found on a subsampled copy, or None."""
        f = self.search_step
        # Nearest-neighbour resizing by an integer factor picks pixels (f i, f j), the same
        # grid as image[::f, ::f], and is much faster than numpy's strided copy.
        small = (cv2.resize(image, None, fx=1.0 / f, fy=1.0 / f, interpolation=cv2.INTER_NEAREST)
                 if f > 1 else image)
        foreground = self.segmenter.foreground(small, origin=(0, 0), step=f)
        found = _select_walker(foreground, min_height_px=self.min_height_px / f,
                               min_area_px=self.min_area_px / (f * f))
        if found is None:
            return None
        _, (x, y, w, h) = found
        margin_x, margin_y = f * (2 + 0.1 * h), f * (2 + 0.04 * h)
        region = self._clip(f * x - margin_x, f * y - margin_y, f * (x + w) + margin_x, f * (y + h) + margin_y)
        return region, self._grid_for(f * h)

    def _tracked_region(self):
        x, y, w, h = self._previous
        # Between frames a walker moves a few pixels and swings a hand by a few more; a
        # blob that reaches the region's side triggers a fresh search anyway.
        margin_x, margin_y = 6 + 0.06 * h, 4 + 0.03 * h
        return self._clip(x - margin_x, y - margin_y, x + w + margin_x, y + h + margin_y)

    def _clip(self, x0, y0, x1, y1):
        return (max(0, int(math.floor(x0))), max(0, int(math.floor(y0))),
                min(self.width, int(math.ceil(x1))), min(self.height, int(math.ceil(y1))))

    def _segment_region(self, image, region, grid):
        x0, y0, x1, y1 = region
        row_step, step = grid
        # Subsample rows while copying the region out (whole rows copy fast, and the copy is
        # reused frame after frame), columns on the 1-channel mask (a strided copy of
        # 3-channel pixels is slow in numpy).
        rows = image[y0:y1:row_step, x0:x1]
        size = rows.size
        if self._scratch.size < size:
            self._scratch = np.empty(2 * size, np.uint8)
        crop = self._scratch[:size].reshape(rows.shape)
        np.copyto(crop, rows)
        foreground = self.segmenter.foreground(crop, origin=(y0, x0), step=(row_step, 1))
        if step > 1:
            foreground = np.ascontiguousarray(foreground[:, ::step])
        edge_coverage = None
        if self._snap_outline:
            recorded: list = []
            _snap_mask(foreground, crop.reshape(-1), channels=1 if crop.ndim == 2 else crop.shape[2],
                       base=0, row_stride=crop.shape[1], step=step, linear_light=self.segmenter.linear_light,
                       coverage_out=recorded)
            edge_coverage = recorded[0]
        if self._kernel is not None:
            foreground = cv2.morphologyEx(foreground, cv2.MORPH_OPEN, self._kernel)
        self._work = (foreground, region, crop, grid, edge_coverage)
        return _select_walker(foreground, min_height_px=self.min_height_px / row_step,
                              min_area_px=self.min_area_px / (row_step * step), row_scale=row_step / step)

    def _inside(self, box, region, grid) -> bool:
        """The blob does not run into a side of the region that is not the image border."""
        bx, by, bw, bh = box
        x0, y0, x1, y1 = region
        row_step, step = grid
        width, height = -(-(x1 - x0) // step), -(-(y1 - y0) // row_step)
        return ((bx > 0 or x0 == 0) and (by > 0 or y0 == 0)
                and (bx + bw < width or x1 == self.width) and (by + bh < height or y1 == self.height))

    # -- per frame -----------------------------------------------------------------------
    def push(self, image: np.ndarray) -> list:
        """Take the next frame.

        Parameters
        ----------
        image : numpy.ndarray, shape (H, W, 3) or (H, W), uint8

        Returns
        -------
        list of Silhouette or None
            The frames completed meanwhile, in frame order (None: nobody); often empty.
        """
        self._pending.append(self._segment(image))
        if len(self._pending) >= self.batch_frames:
            return self.finish()
        return []

    def finish(self) -> list:
        """Complete the pending frames.

        Returns
        -------
        list of Silhouette or None
            Their silhouettes in frame order (None: nobody).
        """
        pending, self._pending = self._pending, []
        jobs = [entry for entry in pending if entry is not None and entry[1] is not None]
        if jobs:
            _measure_edges(jobs, linear_light=self.segmenter.linear_light)
        found = [entry for entry in pending if entry is not None]
        for entry, coverage in zip(found, _edge_coverage_arrays([entry[0][10] for entry in found])):
            entry[0][10] = coverage
        return [None if entry is None else Silhouette(*entry[0]) for entry in pending]

    def __call__(self, image: np.ndarray) -> Silhouette | None:
        """The walker's silhouette in ``image``, or None if nobody is found."""
        done = self.push(image) + self.finish()
        return done[-1]

    def _segment(self, image):
        """Everything but the sub-pixel extent: ``[fields of the Silhouette, _Edges or
        None]``, or None if nobody is found."""
        found = None
        if self._previous is not None and self._since_search < self.search_every:
            region, grid = self._tracked_region(), self._grid_for(self._previous[3])
            found = self._segment_region(image, region, grid)
            if found is not None and not self._inside(found[1], region, grid):
                found = None   # the walker left the tracked box: search afresh
        if found is None:
            self._since_search = 0
            coarse = self._coarse_region(image)
            if coarse is not None:
                region, grid = coarse
                found = self._segment_region(image, region, grid)
        else:
            self._since_search += 1
        if found is None:
            self._previous = None
            return None
        contours, (bx, by, bw, bh) = found
        x0, y0 = region[0], region[1]
        row_step, step = grid
        left, top = x0 + step * bx, y0 + row_step * by
        right, bottom = min(self.width, left + step * bw), min(self.height, top + row_step * bh)
        centroid = x0 + step * _area_centroid_x(contours)
        # Within a pixel (a grid step) of the border counts: the edge pixels of a cut-off
        # blob are often lost to compression or to the border blur of the camera.
        touches = (left <= step or top <= row_step or right >= self.width - step
                   or bottom >= self.height - row_step)
        edges = None if touches else self._edge_bands(image, left, right, top, bottom, row_step)
        fields = [contours, (y0, x0), step, float(top), float(bottom), float(left), float(right),
                  float(centroid), bool(touches), row_step, self._work[4]]
        height = bottom - top
        if edges is not None and self._step_for(height - 2) != self._step_for(height + 2):
            # Near a change of the grid step across, the next frame's step depends on this
            # frame's sub-pixel extent: measure it now rather than with the batch (such
            # frames are rare).  Otherwise the next region follows the whole-pixel box, in
            # a batch as for single frames (whose extent is measured after tracking too),
            # so that both sample the same rows.
            _measure_edges([[fields, edges]], linear_light=self.segmenter.linear_light)
            edges = None
        # Tracking needs whole pixels only (the sub-pixel extent, when known, rounded out).
        top_px, bottom_px = fields[3], fields[4]
        self._previous = (left, int(top_px), right - left, max(1, int(math.ceil(bottom_px - top_px))))
        return [fields, edges]

    def _edge_bands(self, image, left, right, top, bottom, step) -> _Edges | None:
        """The bands of rows around the walker's first and last row, copied out of the frame
        for the sub-pixel measurement (None where they leave the image); ``step`` is the
        grid step down.

        The region's mask is reused for the bands when it is at full resolution and holds
        them; otherwise they are segmented afresh at full resolution.
        """
        reach = step + _EDGE_HALF_WINDOW + 2
        # The walker's first row lies in [top - step, top + step), its last in
        # [bottom - step, bottom + step): bands of 2 reach + 1 rows around them; the bottom
        # band upside down, so that both are searched from the outside in.
        t0, b1 = top - reach, bottom + reach
        if t0 < 0 or b1 > self.height:
            return None
        n = 2 * reach + 1
        mask, (x0, y0, x1, y1), crop, grid, _ = self._work
        if grid == (1, 1) and y0 <= t0 and b1 <= y1 and x0 <= left and right <= x1:
            # Views of this frame's mask (not written to again); copies of the colours (the
            # region's copy is reused for the next frame).
            top_rows, bottom_rows = slice(t0 - y0, t0 - y0 + n), slice(b1 - n - y0, b1 - y0)
            cols = slice(left - x0, right - x0)
            return _Edges(mask[top_rows, cols], mask[bottom_rows, cols][::-1], crop[top_rows, cols].copy(),
                          crop[bottom_rows, cols].copy(), t0, b1, left, reach, step)
        # Both bands in one array, segmented by one call (the segmenters' cost per call
        # exceeds their cost per pixel on bands this small).
        bands = np.empty((2 * n, right - left) + image.shape[2:], np.uint8)
        bands[:n], bands[n:] = image[t0:t0 + n, left:right], image[b1 - n:b1, left:right]
        if isinstance(self.segmenter, BackgroundSubtractor):
            rows = np.concatenate([np.arange(t0, t0 + n), np.arange(b1 - n, b1)])
            masks = self.segmenter.foreground_rows(bands, rows=rows, x0=left)
        else:
            masks = self.segmenter.foreground(bands)
        return _Edges(masks[:n], masks[n:][::-1], bands[:n], bands[n:], t0, b1, left, reach, step)


def _measure_edges(jobs: list, *, linear_light: bool) -> None:
    """The sub-pixel top and bottom of many frames at once: ``jobs`` are ``[fields,
    _Edges]`` entries whose ``fields[3]`` (top) and ``fields[4]`` (bottom) are updated.

    Where no column of a band qualifies, the whole-pixel extent stays; where the columns
    cannot be unmixed (weak contrast), the whole-pixel edge row found in the band is used.
    """
    by_reach: dict = {}
    for entry in jobs:
        by_reach.setdefault((entry[1].reach, entry[1].step), []).append(entry)
    for (reach, step), group in by_reach.items():
        n = 2 * reach + 1
        edges = [entry[1] for entry in group]
        bands = np.hstack([part for e in edges for part in (e.mask_top, e.mask_bottom)])
        widths = np.array([e.mask_top.shape[1] for e in edges])
        t0 = np.array([e.t0 for e in edges])
        b1 = np.array([e.b1 for e in edges])
        left = np.array([e.left for e in edges])
        top_rows, bottom_rows, (rows, cols, bottom, groups) = _edge_rows_from_bands(
            bands, reach=reach, step=step, widths=widths, t0=t0, b1=b1, left=left)
        channels = 1 if edges[0].pixels_top.ndim == 2 else edges[0].pixels_top.shape[2]
        pixels = np.concatenate([p.reshape(-1) for e in edges for p in (e.pixels_top, e.pixels_bottom)])
        # Colour of frame row r, column c: row r - t0 of the head band, or r - (b1 - n) of
        # the feet band, each row `width` pixels from column `left`.
        block = n * widths
        offsets = np.cumsum(2 * block) - 2 * block
        top_base = offsets - t0 * widths - left
        bottom_base = offsets + block - (b1 - n) * widths - left
        frame = groups >> 1
        base = np.where(bottom, bottom_base[frame], top_base[frame])
        stride = widths[frame]
        # (All sampled rows lie inside the bands: no image height to check against.)
        fine = _unmix_edge_columns(pixels, channels=channels, base=base, row_stride=stride, rows=rows,
                                   cols=cols, bottom=bottom, groups=groups, n_groups=2 * len(edges),
                                   height=np.iinfo(np.int32).max, linear_light=linear_light)
        for k, entry in enumerate(group):
            fields = entry[0]
            for value, whole, slot in ((fine[2 * k], top_rows[k], 3), (fine[2 * k + 1], bottom_rows[k], 4)):
                if np.isfinite(value):
                    fields[slot] = float(value)
                elif np.isfinite(whole):
                    fields[slot] = float(whole)


def estimate_background(frames, *, max_pixels: int = 400_000) -> np.ndarray:
    """Median of sampled frames: the empty scene, when the walker moves through it.

    Parameters
    ----------
    frames : iterable of (H, W, 3) uint8
        A few (≤ ~25) frames spread through the clip.
    max_pixels : int
        Frames larger than this are stored downscaled (by an integer factor) to bound memory;
        the median is scaled back to full size.

    Returns
    -------
    (H, W, 3) uint8
    """
    stack, shape = [], None
    factor = 1
    for frame in frames:
        if frame.ndim != 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        if shape is None:
            shape = frame.shape[:2]
            factor = max(1, math.ceil(math.sqrt(shape[0] * shape[1] / max_pixels)))
        if factor > 1:
            frame = cv2.resize(frame, (shape[1] // factor, shape[0] // factor), interpolation=cv2.INTER_AREA)
        stack.append(frame)
    if not stack:
        raise ValueError("no frames to estimate the background from")
    median = median_of_images(stack)
    if factor > 1:
        median = cv2.resize(median, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    return median


def median_of_images(images) -> np.ndarray:
    """Pixel-wise median of equally sized uint8 images (as ``np.median(..., axis=0)``
    truncated to uint8: the mean of the two middle values, rounded down, for an even count).

    Sorts the images pixel by pixel with Batcher's odd-even merge sorting network (K. E.
    Batcher, "Sorting networks and their applications", AFIPS 1968), whose compare-exchange
    steps are element-wise minima and maxima of whole images: ~15 × faster than numpy's
    median for 25 VGA frames.

    Parameters
    ----------
    images : sequence of (H, W) or (H, W, C) uint8

    Returns
    -------
    (H, W) or (H, W, C) uint8
    """
    shape = images[0].shape
    planes = [np.ascontiguousarray(image, dtype=np.uint8).reshape(-1) for image in images]
    count = len(planes)
    span = 1
    while span < count:
        gap = span
        while gap >= 1:
            for start in range(gap % span, count - gap, 2 * gap):
                for i in range(start, min(start + gap, count - gap)):
                    # Compare-exchange only within the merge blocks of size 2 span.
                    if i // (2 * span) == (i + gap) // (2 * span):
                        low, high = planes[i], planes[i + gap]
                        planes[i], planes[i + gap] = cv2.min(low, high), cv2.max(low, high)
            gap //= 2
        span *= 2
    middle = count // 2
    if count % 2:
        median = planes[middle]
    else:
        median = ((planes[middle - 1].astype(np.uint16) + planes[middle]) // 2).astype(np.uint8)
    return median.reshape(shape)
