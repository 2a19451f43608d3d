"""The Gait Silhouette Volume (GSV) of one view: the contract between the silhouette stage
(``gait_core.gsv`` builds it) and the analysis stages (period, key frames, features).

Pixel conventions: image coordinates in pixels of the *original* video frame, x to the right,
y downward, pixel ``i`` covering ``[i, i + 1)``; so ``bottom_px - top_px`` is the silhouette's
height in pixels (sub-pixel where the segmentation gives soft edges).  GSV frames are
``GSV_HEIGHT_PX × GSV_WIDTH_PX`` = 128 × 88 booleans, row 0 at the top of the head.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SilhouetteVolume", "GSV_HEIGHT_PX", "GSV_WIDTH_PX"]

GSV_HEIGHT_PX = 128  # h_g of the method
GSV_WIDTH_PX = 88    # w_g of the method


@dataclass(frozen=True, eq=False)
class SilhouetteVolume:
    """Height-normalized silhouettes of one view, with each frame's box in the original image.

    Attributes
    ----------
    frames : (T, 128, 88) bool
        The GSV: each silhouette cropped to its box, scaled to 128 rows keeping the aspect
        ratio, centred horizontally on its centroid and padded to 88 columns.  All False
        where ``has_person`` is False.
    frame_index : (T,) int
        Index of each frame in the source (0-based).
    top_px, bottom_px, left_px, right_px : (T,) float
        The silhouette's box in the original image (edge coordinates); NaN without a person.
    centroid_x_px : (T,) float
        Horizontal centroid of the silhouette in the original image; NaN without a person.
    has_person : (T,) bool
        A walker blob was found in the frame.
    touches_border : (T,) bool
        The walker's blob touches the image border (cut off): not used for measuring.
    fps : float
        Frames per second of the source.
    image_width_px, image_height_px : int
        Size of the original frames.
    source_name : str
        The file or folder the frames came from (for messages).
    coverage : (T, 128, 88) uint8 or None
        How much of each GSV pixel the silhouette covers, 0–255 (``frames`` is
        ``coverage >= 128``); it locates the silhouette's edges to a fraction of a GSV pixel.
        None when the volume was made from booleans only.
    gsv_scale : (T,) float
        GSV rows per original-image pixel (``128 / height_px``); NaN without a person.
    """

    frames: np.ndarray
    frame_index: np.ndarray
    top_px: np.ndarray
    bottom_px: np.ndarray
    left_px: np.ndarray
    right_px: np.ndarray
    centroid_x_px: np.ndarray
    has_person: np.ndarray
    touches_border: np.ndarray
    fps: float
    image_width_px: int
    image_height_px: int
    source_name: str = "<array>"
    coverage: np.ndarray | None = None

    def __post_init__(self):
        count = len(self.frames)
        if self.frames.shape[1:] != (GSV_HEIGHT_PX, GSV_WIDTH_PX) or self.frames.dtype != bool:
            raise ValueError(f"frames must be (T, {GSV_HEIGHT_PX}, {GSV_WIDTH_PX}) bool, "
                             f"got {self.frames.shape} {self.frames.dtype}")
        for name in ("frame_index", "top_px", "bottom_px", "left_px", "right_px", "centroid_x_px",
                     "has_person", "touches_border"):
            if len(getattr(self, name)) != count:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries, frames has {count}")
        if self.coverage is not None and (self.coverage.shape != self.frames.shape
                                          or self.coverage.dtype != np.uint8):
            raise ValueError(f"coverage must be {self.frames.shape} uint8, got "
                             f"{self.coverage.shape} {self.coverage.dtype}")

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def usable(self) -> np.ndarray:
        """(T,) bool: a full-body walker is in the frame (found and not cut by the border)."""
        return self.has_person & ~self.touches_border

    @property
    def height_px(self) -> np.ndarray:
        """(T,) float: silhouette height in original-image pixels (NaN without a person)."""
        return self.bottom_px - self.top_px

    @property
    def gsv_scale(self) -> np.ndarray:
        """GSV pixels per image pixel of each frame, shape (T,)."""
        return GSV_HEIGHT_PX / self.height_px

    @property
    def duration_s(self) -> float:
        """The volume's length, seconds."""
        return len(self) / self.fps

    def longest_usable_run(self) -> slice:
        """The longest run of consecutive usable frames.

        Returns
        -------
        slice
            Into the volume's arrays; empty when no frame is usable.
        """
        usable = self.usable.astype(np.int8)
        best_start, best_length, start = 0, 0, None
        for i, flag in enumerate(np.append(usable, 0)):
            if flag and start is None:
                start = i
            elif not flag and start is not None:
                if i - start > best_length:
                    best_start, best_length = start, i - start
                start = None
        return slice(best_start, best_start + best_length)

    def subset(self, index) -> "SilhouetteVolume":
        """A new volume with only the frames selected by ``index``.

        Parameters
        ----------
        index : slice or numpy.ndarray of bool, shape (T,)

        Returns
        -------
        SilhouetteVolume
        """
        return SilhouetteVolume(
            frames=self.frames[index], frame_index=self.frame_index[index],
            top_px=self.top_px[index], bottom_px=self.bottom_px[index],
            left_px=self.left_px[index], right_px=self.right_px[index],
            centroid_x_px=self.centroid_x_px[index], has_person=self.has_person[index],
            touches_border=self.touches_border[index], fps=self.fps,
            image_width_px=self.image_width_px, image_height_px=self.image_height_px,
            source_name=self.source_name,
            coverage=None if self.coverage is None else self.coverage[index])
