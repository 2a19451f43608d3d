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
and the walker (:func:`subpixel_top_bottom`).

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
del _codes


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """Linear-light intensities in ``[0, 1]`` (float32) of 8-bit sRGB code values."""
    return _SRGB_TO_LINEAR[values]


def parse_key_color(key_color) -> tuple[float, float, float]:
    """The key colour as a BGR triple (0–255).

    Parameters
    ----------
    key_color : str or sequence of 3 numbers
        A name (``'green'``, ``'blue'``), an HTML hex colour ``'#RRGGBB'`` (RGB order, as
        colour pickers show it), or a BGR triple in 0–255 (OpenCV's channel order).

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

    def _strength(self, pixels: np.ndarray, *, intensity_floor: float = 1.0) -> np.ndarray:
        """Key strength ``s`` of ``(N, 3)`` BGR pixels (float)."""
        pixels = np.asarray(pixels, dtype=np.float32)
        a = pixels @ self._u.astype(np.float32)
        b = pixels @ self._v.astype(np.float32)
        intensity = np.maximum(pixels @ _INTENSITY_BGR.astype(np.float32), intensity_floor)
        return (a - np.abs(b)) / intensity

    def key_fraction(self, image: np.ndarray) -> float:
        """Fraction of the pixels of ``image`` (BGR) that look like a chroma-key screen."""
        if image.ndim != 3:
            return 0.0
        strength = self._strength(image.reshape(-1, 3), intensity_floor=16.0)
        return float(np.mean(strength >= self.DOMINANT_FRACTION * self._nominal_strength))

    def calibrate(self, image: np.ndarray) -> "ChromaKey":
        """Measure the screen's actual hue and key strength on a frame (BGR).

        Raises
        ------
        ValueError
            No pixel of the frame looks like the key colour.
        """
        pixels = image.reshape(-1, 3).astype(np.float32)
        strength = self._strength(pixels, intensity_floor=16.0)
        key_like = strength >= self.KEY_LIKE_FRACTION * self._nominal_strength
        if np.count_nonzero(key_like) < max(16, 0.02 * len(pixels)):
            raise ValueError("the frame shows (almost) no key colour")
        # Refine the hue on the screen's own mean colour, then take its typical strength.
        screen = pixels[key_like]
        self._set_key(screen.mean(axis=0))
        strength = self._strength(screen, intensity_floor=16.0)
        self.screen_strength = float(np.median(strength))
        screen_intensity = float(np.median(screen @ _INTENSITY_BGR.astype(np.float32)))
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
        """Foreground mask of a BGR image, or of a crop / subsampled view of a frame
        (``origin`` and ``step`` do not matter to a chroma key): ``(h, w) uint8``, 255 = walker."""
        if not self._calibrated:
            self.calibrate(image)
        scores = cv2.transform(np.ascontiguousarray(image), self._matrix)
        background = cv2.inRange(scores, (128, 128, 128), (255, 255, 255))
        return cv2.bitwise_not(background)

    def alpha(self, image: np.ndarray) -> np.ndarray:
        """Soft foreground alpha in ``[0, 1]`` (float32, ``(h, w)``): 1 = walker, 0 = screen,
        0.5 on the threshold of :meth:`foreground`, a linear ramp of the key strength between."""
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
        self._background = self.background.astype(np.float32)
        # +100 keeps r finite over black background pixels (a 2 % bias on a mid grey).
        self._norm2 = np.einsum("ijk,ijk->ij", self._background, self._background) + 100.0
        self.chroma_threshold = chroma_threshold
        self.shadow_ratio = float(shadow_ratio)
        self.highlight_ratio = float(highlight_ratio)

    def _views(self, origin, step, shape):
        """The background (float32) and its squared norm on the pixels of a crop."""
        y0, x0 = origin
        row_step, col_step = (step, step) if isinstance(step, int) else step
        height, width = shape[:2]
        rows = slice(y0, y0 + row_step * height, row_step)
        cols = slice(x0, x0 + col_step * width, col_step)
        return self._background[rows, cols], self._norm2[rows, cols]

    @staticmethod
    def _distortions(image, background, norm2):
        """Brightness ratio and chromaticity distortion of each pixel against the background."""
        pixels = image.astype(np.float32)
        ratio = np.einsum("ijk,ijk->ij", pixels, background) / norm2
        residual = pixels - ratio[..., None] * background
        return ratio, np.sqrt(np.einsum("ijk,ijk->ij", residual, residual))

    def _classify(self, image, background, norm2) -> np.ndarray:
        if self.chroma_threshold is None:
            raise RuntimeError("call calibrate() on a frame first")
        ratio, distortion = self._distortions(image, background, norm2)
        foreground = ((distortion > self.chroma_threshold) | (ratio < self.shadow_ratio)
                      | (ratio > self.highlight_ratio))
        return foreground.view(np.uint8) * np.uint8(255)

    def calibrate(self, image: np.ndarray) -> "BackgroundSubtractor":
        """Set the chromaticity threshold from the noise of a frame (mostly background)."""
        if self.chroma_threshold is None:
            step = max(1, image.shape[1] // 320)
            sample = np.ascontiguousarray(image[::step, ::step])
            _, distortion = self._distortions(sample, *self._views((0, 0), step, sample.shape))
            # The median distortion of the (mostly background) pixels is the noise scale;
            # 6 of them, and at least 12 levels, keep compression noise out.
            self.chroma_threshold = float(max(12.0, 6.0 * np.median(distortion)))
        return self

    def foreground(self, image: np.ndarray, *, origin=(0, 0), step=1) -> np.ndarray:
        """Foreground mask ``(h, w) uint8`` (255 = walker) of ``image``, which is
        ``frame[y0::row_step, x0::col_step]`` cropped; ``origin = (y0, x0)``, ``step`` an int
        or ``(row_step, col_step)``."""
        return self._classify(image, *self._views(origin, step, image.shape))

    def foreground_rows(self, image: np.ndarray, *, rows: np.ndarray, x0: int) -> np.ndarray:
        """Foreground of ``image``, the frame's rows ``rows`` (any, e.g. two bands) from
        column ``x0`` on."""
        width = image.shape[1]
        return self._classify(image, self._background[rows, x0:x0 + width],
                              self._norm2[rows, x0:x0 + width])


class MaskInput:
    """Frames that already are silhouettes: white (> 127) is the walker."""

    linear_light = False
    name = "mask"

    def calibrate(self, image, **_):
        return self

    def foreground(self, image: np.ndarray, *, origin=(0, 0), step=1) -> np.ndarray:
        if image.ndim == 3:
            image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY)
        _, mask = cv2.threshold(np.ascontiguousarray(image), 127, 255, cv2.THRESH_BINARY)
        return mask


@dataclass(frozen=True, eq=False)
class Silhouette:
    """The walker's silhouette in one frame.

    The blob is kept as its outer contours (holes are filled by construction), traced on
    the frame subsampled by ``step`` from ``origin``: contour point ``(u, v)`` is the pixel
    ``(x0 + step * u, y0 + step * v)`` of the frame.

    Attributes
    ----------
    contours : list of (N, 1, 2) int32
        Outer contours of the walker's blob and of the pieces that belong to it.
    origin : (int, int)
        Row and column ``(y0, x0)`` in the frame of the contours' pixel (0, 0).
    step : int
        Subsampling step of the contours' pixel grid.
    top_px, bottom_px : float
        Top of the head and bottom of the feet, edge coordinates, sub-pixel.
    left_px, right_px : float
        Leftmost and rightmost edge of the blob (to ``step`` pixels).
    centroid_x_px : float
        Horizontal centroid of the blob's area (edge coordinates).
    touches_border : bool
        The blob reaches the image border (the walker is cut off).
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

    @property
    def height_px(self) -> float:
        return self.bottom_px - self.top_px

    def full_mask(self, shape: tuple[int, int]) -> np.ndarray:
        """The blob (holes filled) as a ``(H, W) bool`` mask of the whole frame."""
        canvas = np.zeros(shape, dtype=np.uint8)
        y0, x0 = self.origin
        k = self.step
        # Each contour pixel stands for a step × step block of the frame.
        points = [(c.reshape(-1, 2) * k + (x0, y0)).astype(np.int32) for c in self.contours]
        cv2.drawContours(canvas, [p.reshape(-1, 1, 2) for p in points], -1, 1, thickness=cv2.FILLED)
        if k > 1:   # extend each grid pixel over its block, to the right and down
            canvas = cv2.dilate(canvas, np.ones((k, k), np.uint8), anchor=(k - 1, k - 1))
        return canvas.view(bool)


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
        Foreground mask (255 = walker) of the grid ``(y0 + step i, x0 + step j)`` of the
        frame; updated in place and returned.
    origin : (int, int)
        ``(y0, x0)``.
    step : int
        Grid step.
    linear_light : bool
        Unmix sRGB-decoded values (colour footage); False for coverage masks.
    """
    width = mask.shape[1]
    if width < 6:
        return mask
    # Horizontal edges (OpenCV's findNonZero: numpy's nonzero is several times slower).
    edges = cv2.findNonZero(cv2.absdiff(mask[:, 1:], mask[:, :-1]))
    if edges is None:
        return mask
    # Flat indices (1-D takes are much cheaper than 2-D fancy indexing in numpy), into the
    # mask and, for the colours, into the whole frame (a view; a crop would be copied).
    flat_mask = mask.reshape(-1)
    frame_width = image.shape[1]
    flat_image = image.reshape(image.shape[0] * frame_width, -1)
    cols = edges[:, 0, 0].astype(np.intp)
    rows = edges[:, 0, 1].astype(np.intp)
    base = rows * width
    left_edge = flat_mask[base + cols] == 0      # background at c, walker at c + 1
    direction = np.where(left_edge, 1, -1)       # towards the walker
    outer = np.where(left_edge, cols, cols + 1)
    inner = outer + direction
    background_ref = outer - 2 * direction
    walker_ref = inner + 2 * direction
    ok = (np.minimum(background_ref, walker_ref) >= 0) & (np.maximum(background_ref, walker_ref) < width)
    ok[ok] = (flat_mask[base[ok] + background_ref[ok]] == 0) & (flat_mask[base[ok] + walker_ref[ok]] > 0)
    rows, base = rows[ok], base[ok]
    columns = np.stack([outer[ok], inner[ok], background_ref[ok], walker_ref[ok]])   # (4, n)
    n = rows.size
    if n == 0:
        return mask
    y0, x0 = int(origin[0]), int(origin[1])
    frame_index = (y0 + step * rows) * frame_width + x0 + step * columns
    lut = _SRGB_TO_LINEAR if linear_light else _IDENTITY_UNIT
    values = lut[flat_image[frame_index.reshape(-1)]]
    p_outer, p_inner, back, walker = values[:n], values[n:2 * n], values[2 * n:3 * n], values[3 * n:]
    contrast = walker - back
    # (einsum: numpy's sum over a trailing axis of 3 is slow)
    contrast2 = np.einsum("ij,ij->i", contrast, contrast)
    strong = contrast2 >= _MIN_EDGE_CONTRAST ** 2
    half = 0.5 * contrast2
    grow = strong & (np.einsum("ij,ij->i", p_outer - back, contrast) >= half)
    shrink = strong & (np.einsum("ij,ij->i", p_inner - back, contrast) < half)
    flat_mask[base[grow] + columns[0, grow]] = 255
    flat_mask[base[shrink] + columns[1, shrink]] = 0
    return mask


def _blob_pixel_area(contour: np.ndarray) -> float:
    # A contour runs through the centres of the boundary pixels: add half the perimeter so
    # that thin blobs (one-pixel lines, specks) are not counted as empty.
    if len(contour) <= 2:   # a speck of one or two pixels (or a short line)
        return 1.0 + 0.5 * len(contour)
    return cv2.contourArea(contour) + 0.5 * cv2.arcLength(contour, True) + 1.0


def _select_walker(foreground: np.ndarray, *, min_height_px: float, min_area_px: float):
    """Pick the walker's blob and the pieces that belong to it.

    Returns ``(contours, (x, y, w, h))`` in pixels of ``foreground``, or None when no blob
    is large enough.
    """
    contours, _ = cv2.findContours(foreground, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    areas = [_blob_pixel_area(c) for c in contours]
    main = int(np.argmax(areas))
    x, y, w, h = cv2.boundingRect(contours[main])
    if h < min_height_px or areas[main] < min_area_px:
        return None
    # Pieces that belong to the walker: a hand, an arm or the head that the segmentation
    # detached, lying within (or just beside) the walker's box, and not mere specks.
    reach_x, reach_y = 0.15 * h + 2, 0.05 * h + 2
    keep = [contours[main]]
    x0, y0, x1, y1 = x, y, x + w, y + h
    min_piece = max(4.0, 0.003 * areas[main])
    for index, contour in enumerate(contours):
        if index == main or areas[index] < min_piece:
            continue
        px, py, pw, ph = cv2.boundingRect(contour)
        if px < x + w + reach_x and px + pw > x - reach_x and py < y + h + reach_y and py + ph > y - reach_y:
            keep.append(contour)
            x0, y0, x1, y1 = min(x0, px), min(y0, py), max(x1, px + pw), max(y1, py + ph)
    return keep, (x0, y0, x1 - x0, y1 - y0)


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
# in the mask next to the edge.  A vertical closing fills gaps of up to 2 rows in the edge
# bands (the colour unmixing itself is not fooled: chroma blur is linear).
_GAP_KERNEL = np.ones((3, 1), np.uint8)


def _unmix_edges(image, first_rows, top_cols, last_rows, bottom_cols, *, linear_light):
    """Sub-pixel top and bottom edges from whole-pixel edge rows (frame coordinates).

    ``first_rows[i]`` is the first walker row of frame column ``top_cols[i]`` near the top
    of the head, ``last_rows[j]`` the last walker row of ``bottom_cols[j]`` near the feet.
    Returns ``(top, bottom)``, each None where no column could be unmixed.
    """
    n_top = len(top_cols)
    rows = np.concatenate([first_rows[:, None] + _TOP_OFFSETS, last_rows[:, None] - _TOP_OFFSETS])
    cols = np.concatenate([top_cols, bottom_cols])
    height = image.shape[0]
    valid = (rows.min(axis=1) >= 0) & (rows.max(axis=1) < height)
    rows = np.clip(rows, 0, height - 1)
    lut = _SRGB_TO_LINEAR if linear_light else _IDENTITY_UNIT
    values = lut[image[rows, cols[:, None]]]
    if values.ndim == 2:
        values = values[..., None]
    background, foreground = values[:, 0], values[:, -1]
    contrast = foreground - background
    contrast2 = np.einsum("ij,ij->i", contrast, contrast)
    valid &= contrast2 >= _MIN_EDGE_CONTRAST ** 2
    # Columns at the side of the head or a foot are only partly covered, so is their walker
    # reference: their unmixing is noisy (and a textured background does not cancel out).
    # Keep the columns whose contrast is at least about half the typical one of their edge.
    for part in (slice(0, n_top), slice(n_top, None)):
        strong = contrast2[part][valid[part]]
        if strong.size >= 3:
            valid[part] &= contrast2[part] >= 0.25 * float(strong.mean())
    alpha = np.einsum("nkc,nc->nk", values[:, 1:-1] - background[:, None], contrast)
    coverage = np.clip(alpha / np.maximum(contrast2, 1e-12)[:, None], 0.0, 1.0).sum(axis=1)
    # The window covers rows [r - half, r + half) around the top edge row r, and
    # [r - half + 1, r + half] around the bottom one; the edge lies `coverage` pixels
    # outward from the window's inner end.
    half = _EDGE_HALF_WINDOW
    edges = np.concatenate([first_rows + half - coverage[:n_top],
                            last_rows + 1 - half + coverage[n_top:]])
    top = bottom = None
    use = valid[:n_top]
    if use.any():
        top = _extreme_of_profile(cols[:n_top][use], edges[:n_top][use], lowest=True)
    use = valid[n_top:]
    if use.any():
        bottom = _extreme_of_profile(cols[n_top:][use], edges[n_top:][use], lowest=False)
    return top, bottom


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


def _extreme_of_profile(x: np.ndarray, edge: np.ndarray, *, lowest: bool) -> float:
    """Extreme of an edge profile ``edge(x)``: the vertex of a parabola fitted to the columns
    near the extreme, or the fitted value at an end of them (flat or sloping edges).

    A few dozen points at most, so plain Python beats numpy's per-call overhead here.
    """
    sign = 1.0 if lowest else -1.0
    values = [sign * v for v in edge.tolist()]
    limit = min(values) + _EDGE_COLUMNS_PX
    points = [(float(c), v) for c, v in zip(x.tolist(), values) if v <= limit]
    n = len(points)
    mean_value = sum(v for _, v in points) / n
    if n < 4 or points[-1][0] - points[0][0] < 3:
        return sign * mean_value
    # Least-squares parabola c0 + c1 x + c2 x² (x centred) from its 3 × 3 normal equations,
    # solved by Cramer's rule.
    centre = sum(c for c, _ in points) / n
    s1 = s2 = s3 = s4 = r0 = r1 = r2 = 0.0
    for c, v in points:
        d = c - centre
        d2 = d * d
        s1 += d
        s2 += d2
        s3 += d2 * d
        s4 += d2 * d2
        r0 += v
        r1 += d * v
        r2 += d2 * v
    s0 = float(n)
    det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
    if abs(det) < 1e-9:
        return sign * mean_value
    c0 = (r0 * (s2 * s4 - s3 * s3) - s1 * (r1 * s4 - s3 * r2) + s2 * (r1 * s3 - s2 * r2)) / det
    c1 = (s0 * (r1 * s4 - s3 * r2) - r0 * (s1 * s4 - s3 * s2) + s2 * (s1 * r2 - r1 * s2)) / det
    c2 = (s0 * (s2 * r2 - r1 * s3) - s1 * (s1 * r2 - r1 * s2) + r0 * (s1 * s3 - s2 * s2)) / det
    lo, hi = points[0][0] - centre, points[-1][0] - centre
    candidates = [c0 + c1 * lo + c2 * lo * lo, c0 + c1 * hi + c2 * hi * hi]
    if c2 > 1e-6:
        vertex = -c1 / (2 * c2)
        if lo <= vertex <= hi:
            candidates.append(c0 - c1 * c1 / (4 * c2))
    # The fit smooths the columns' noise but must not overshoot the most extreme column (a
    # flat edge that drops at one end bends the parabola out); a rounded edge's vertex lies
    # at most a few hundredths of a pixel beyond its most extreme column.
    low = min(v for _, v in points)
    high = max(v for _, v in points)
    return sign * min(max(min(candidates), low - 0.05), high)


class SilhouetteExtractor:
    """Extract the walker's silhouette frame after frame (keeps tracking state).

    Each frame costs little more than segmenting the pixels around the walker:

    1. The region: the walker's box from the previous frame, grown by the motion that one
       frame allows; or, on the first frame, when the walker left that box, and every
       ``search_every`` frames, the box found on the frame subsampled to ~160 × 120.
    2. The region is segmented on a grid subsampled by ``step`` (1 for walkers up to ~340 px
       tall, 2 up to ~510, ...; the GSV has 128 rows, so finer is wasted), its left and
       right edges are snapped to half coverage (:func:`snap_outline`), and the walker's
       blob and its pieces are kept as outer contours (which fills holes).
    3. Top and bottom are measured at full resolution in a thin band of rows at the head and
       at the feet (:func:`subpixel_top_bottom`'s unmixing).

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
    """

    # Work on a grid where the walker is at least this many rows tall (≥ the GSV's 128).
    _MIN_WORK_HEIGHT_PX = 170

    def __init__(self, segmenter, *, image_shape: tuple[int, int], min_height_fraction: float = 0.08,
                 open_px: int | None = None, search_every: int = 12, snap_outline: bool = True):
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
        self._previous: tuple[int, int, int, int] | None = None   # x, y, w, h of the last blob
        self._since_search = 0
        self._work = None

    # -- regions -------------------------------------------------------------------------
    def _step_for(self, height_px: float) -> int:
        return max(1, int(height_px // self._MIN_WORK_HEIGHT_PX))

    def _coarse_region(self, image):
        """``(region, step)`` around the walker, found on a subsampled copy, or None."""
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
        return region, self._step_for(f * h)

    def _tracked_region(self):
        x, y, w, h = self._previous
        # Between frames a walker moves a few pixels and swings a hand by a few more; a
        # blob that reaches the region's side triggers a fresh search anyway.
        margin_x, margin_y = 6 + 0.06 * h, 4 + 0.03 * h
        return self._clip(x - margin_x, y - margin_y, x + w + margin_x, y + h + margin_y)

    def _clip(self, x0, y0, x1, y1):
        return (max(0, int(math.floor(x0))), max(0, int(math.floor(y0))),
                min(self.width, int(math.ceil(x1))), min(self.height, int(math.ceil(y1))))

    def _segment_region(self, image, region, step):
        x0, y0, x1, y1 = region
        # Subsample rows by slicing (whole rows copy fast), columns on the 1-channel mask
        # (a strided copy of 3-channel pixels is slow in numpy).
        crop = image[y0:y1:step, x0:x1]
        if step > 1:
            crop = np.ascontiguousarray(crop)
        foreground = self.segmenter.foreground(crop, origin=(y0, x0), step=(step, 1))
        if step > 1:
            foreground = np.ascontiguousarray(foreground[:, ::step])
        if self._snap_outline:
            foreground = snap_outline(image, foreground, origin=(y0, x0), step=step,
                                      linear_light=self.segmenter.linear_light)
        if self._kernel is not None:
            foreground = cv2.morphologyEx(foreground, cv2.MORPH_OPEN, self._kernel)
        self._work = (foreground, region)
        return _select_walker(foreground, min_height_px=self.min_height_px / step,
                              min_area_px=self.min_area_px / (step * step))

    def _inside(self, box, region, step) -> bool:
        """The blob does not run into a side of the region that is not the image border."""
        bx, by, bw, bh = box
        x0, y0, x1, y1 = region
        width, height = -(-(x1 - x0) // step), -(-(y1 - y0) // step)
        return ((bx > 0 or x0 == 0) and (by > 0 or y0 == 0)
                and (bx + bw < width or x1 == self.width) and (by + bh < height or y1 == self.height))

    # -- per frame -----------------------------------------------------------------------
    def __call__(self, image: np.ndarray) -> Silhouette | None:
        """The walker's silhouette in ``image``, or None if nobody is found."""
        found = None
        if self._previous is not None and self._since_search < self.search_every:
            region, step = self._tracked_region(), self._step_for(self._previous[3])
            found = self._segment_region(image, region, step)
            if found is not None and not self._inside(found[1], region, step):
                found = None   # the walker left the tracked box: search afresh
        if found is None:
            self._since_search = 0
            coarse = self._coarse_region(image)
            if coarse is not None:
                region, step = coarse
                found = self._segment_region(image, region, step)
        else:
            self._since_search += 1
        if found is None:
            self._previous = None
            return None
        contours, (bx, by, bw, bh) = found
        x0, y0 = region[0], region[1]
        left, top = x0 + step * bx, y0 + step * by
        right, bottom = min(self.width, left + step * bw), min(self.height, top + step * bh)
        centroid = x0 + step * _area_centroid_x(contours)
        # Within a pixel (a grid step) of the border counts: the edge pixels of a cut-off
        # blob are often lost to compression or to the border blur of the camera.
        margin = step
        touches = (left <= margin or top <= margin or right >= self.width - margin
                   or bottom >= self.height - margin)
        top_px, bottom_px = float(top), float(bottom)
        if not touches:
            top_px, bottom_px = self._refine_top_bottom(image, left, right, top, bottom, step, self._work)
        self._previous = (left, int(top_px), right - left, max(1, int(math.ceil(bottom_px - top_px))))
        return Silhouette(contours=contours, origin=(y0, x0), step=step, top_px=top_px,
                          bottom_px=bottom_px, left_px=float(left), right_px=float(right),
                          centroid_x_px=float(centroid), touches_border=bool(touches))

    def _refine_top_bottom(self, image, left, right, top, bottom, step, work=None):
        """Whole-pixel edge rows at full resolution in thin bands at the head and the feet,
        then their sub-pixel positions (see :func:`subpixel_top_bottom`).

        ``work`` is ``(mask, region)``: the region's mask when it is at full resolution
        (``step == 1``), whose rows are reused instead of segmenting the bands again.
        """
        reach = step + _EDGE_HALF_WINDOW + 2
        # The walker's first row lies in [top - step, top + step), its last in
        # [bottom - step, bottom + step): bands of 2 reach + 1 rows around them; the bottom
        # band upside down, so that both are searched from the outside in.
        t0, b1 = top - reach, bottom + reach
        if t0 < 0 or b1 > self.height:
            return float(top), float(bottom)
        rows = np.r_[t0:top + reach + 1, b1 - 1:bottom - reach - 2:-1]
        n = 2 * reach + 1
        if work is not None and step == 1:
            mask, (x0, y0, x1, y1) = work
            inside = y0 <= t0 and b1 <= y1 and x0 <= left and right <= x1
        else:
            inside = False
        if inside:
            bands = mask[rows - y0, left - x0:right - x0]
        else:
            pixels = image[rows, left:right]
            if isinstance(self.segmenter, BackgroundSubtractor):
                bands = self.segmenter.foreground_rows(pixels, rows=rows, x0=left)
            else:
                bands = self.segmenter.foreground(pixels)
        width = right - left
        # Side by side: [top band | bottom band flipped], each n rows.
        bands = np.hstack([bands[:n], bands[n:]])
        bands = cv2.morphologyEx(bands, cv2.MORPH_CLOSE, _GAP_KERNEL) > 0
        first = bands.argmax(axis=0)              # first walker row from the outside
        columns = np.arange(bands.shape[1])
        # A column counts if the walker continues 2 rows inward (where the unmixing's walker
        # reference lies: not a speck, not the tip of a one-pixel spike) and its edge is
        # where the cleaned blob says it is (to a grid step).
        ok = (first + 2 < n) & (first >= reach - step - 1) & (first <= reach + step + 2)
        depth = np.minimum(first + 2, n - 1)
        ok &= bands[first, columns] & bands[np.minimum(first + 1, n - 1), columns] & bands[depth, columns]
        ok_top, ok_bottom = ok[:width], ok[width:]
        top_px, bottom_px = float(top), float(bottom)
        if ok_top.any():
            top_cols = np.flatnonzero(ok_top)
            first_rows = first[top_cols] + t0
            near = first_rows <= first_rows.min() + 2
            top_cols, first_rows = top_cols[near], first_rows[near]
            top_px = float(first_rows.min())
        else:
            top_cols = first_rows = np.zeros(0, np.intp)
        if ok_bottom.any():
            bottom_cols = np.flatnonzero(ok_bottom)
            last_rows = (b1 - 1) - first[width + bottom_cols]
            near = last_rows >= last_rows.max() - 2
            bottom_cols, last_rows = bottom_cols[near], last_rows[near]
            bottom_px = float(last_rows.max() + 1)
        else:
            bottom_cols = last_rows = np.zeros(0, np.intp)
        fine_top, fine_bottom = _unmix_edges(image, first_rows, top_cols + left, last_rows,
                                             bottom_cols + left, linear_light=self.segmenter.linear_light)
        return (top_px if fine_top is None else fine_top,
                bottom_px if fine_bottom is None else fine_bottom)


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
    median = np.median(np.stack(stack), axis=0).astype(np.uint8)
    if factor > 1:
        median = cv2.resize(median, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    return median
