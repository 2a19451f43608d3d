"""The virtual capture studio's set-up, as data (pure Python, no bpy).

The geometry follows section 2.2 of the method paper: two synchronized cameras, one to the
side of a straight walking line and one in front of the walker; a 4 m capture section
(two gait cycles at an estimated 1 m maximum step length), 3 m for acceleration before it
and 3 m for deceleration after it; the side camera 3.5 m from the walking line so that the
section fits its field of view; a light-green chroma-key backdrop lit evenly.

World layout (Blender axes, metres, Z up), chosen so that the standard character, which faces
and walks toward -Y (``blend_assets/skeleton.py``), needs no rotation:

- The walking line is the world **Y axis** (x = 0); the walker walks toward **-Y**.
- The capture section is centred on y = 0, from ``y = +section_length_m / 2`` (entry) to
  ``y = -section_length_m / 2`` (exit); the walker starts ``acceleration_m`` before the entry,
  at ``y = +5`` for the defaults, and would stop ``deceleration_m`` after the exit.
- The side camera stands at ``x = +side_distance_m`` (the walker's left, as the paper's side
  camera: its Fig. 2.5.1 walker moves left and shows its left leg nearer the camera), looking
  toward -X, so the walker moves **right to left** in the side image.  With
  ``side_on_walker_left=False`` it stands at -X and the walker moves left to right.
- The front camera stands on the walking line ``front_beyond_section_m`` past the exit
  (y = -5 for the defaults), looking toward +Y at the approaching walker, who is 3-7 m away
  within the section.

All lengths in metres, focal lengths in pixels, frame rates in frames per second.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from gait_core import defaults
from gait_core.camera import CameraSetup, ViewCamera
from gait_core.errors import CameraParameterError

__all__ = ["StudioConfig", "CHROMA_GREEN_LINEAR", "WALK_AXIS", "WALK_DIRECTION"]

# Flat chroma green, linear RGB (sRGB about (89, 225, 124)): far from skin and clothing hues.
CHROMA_GREEN_LINEAR = (0.1, 0.75, 0.2)
WALK_AXIS = "Y"
WALK_DIRECTION = (0.0, -1.0, 0.0)

_SHADING_LIGHTS = ("FLAT", "STUDIO")
_RENDER_AA = ("OFF", "FXAA", "5", "8", "11", "16", "32")
_VIDEO_QUALITY = ("LOSSLESS", "PERC_LOSSLESS", "HIGH", "MEDIUM", "LOW")


@dataclass(frozen=True)
class StudioConfig:
    """Defaults of the virtual capture set-up; every field can be overridden.

    Parameters
    ----------
    width_px, height_px : int
        Image size of both cameras.
    fps : float
        Frame rate of both cameras (and of the scene).
    side_focal_px, front_focal_px : float
        Focal lengths in pixels; Blender's lens is ``focal_px * sensor_width_mm / width_px``
        with a horizontal sensor fit.
    side_distance_m : float
        Distance from the side camera's optical centre to the walking line.
    side_camera_height_m, front_camera_height_m : float
        Heights of the optical centres above the floor; both optical axes are horizontal.
    section_length_m, acceleration_m, deceleration_m : float
        Capture section, and the run-up before / run-out after it.
    front_beyond_section_m : float
        Distance from the section's exit to the front camera, along the walking line.
    side_on_walker_left : bool
        Side camera on the walker's left (+X; walker moves right to left in the image).
    view_margin_m : float
        Frames are rendered while the walker's root is within the section extended by this
        much at both ends, so the body entering / leaving the side view is included.
    margin_frames : int
        Extra frames rendered before and after that range.
    background_frames : int
        Length of the empty-studio clips.
    chroma_rgb_linear : tuple of 3 float
        Backdrop and floor colour, linear RGB.
    shading_light : {'FLAT', 'STUDIO'}
        Workbench lighting.  FLAT (default) is the evenly lit studio: every backdrop pixel is
        exactly ``chroma_rgb_linear`` and the walker shows its materials' colours unshaded.
        STUDIO gives the walker relief, but darkens the walls and ceiling that the cameras
        see at grazing angles (still green, never grey shadows).
    render_aa : str
        Workbench anti-aliasing samples; '8' keeps sub-pixel edges and is deterministic.
    video_quality : str
        H.264 constant-rate-factor preset of Blender's FFMPEG writer.
    sensor_width_mm : float
        Blender camera sensor width (only the ratio to ``lens`` matters).
    walk_start_frame : int
        Scene frame at which the walker stands at the start of the run-up.
    animation_fps : float
        Frame rate the walk actions are keyed at (30 for the standard actions).  When
        ``fps`` differs, Blender's time remapping plays them at their real speed.
    max_walk_s : float
        Give up if the walker has not left the section after this long.
    """

    width_px: int = defaults.STUDIO_WIDTH_PX
    height_px: int = defaults.STUDIO_HEIGHT_PX
    fps: float = defaults.STUDIO_FPS
    side_focal_px: float = defaults.STUDIO_FOCAL_PX
    front_focal_px: float = defaults.STUDIO_FOCAL_PX
    side_distance_m: float = defaults.STUDIO_SIDE_DISTANCE_M
    side_camera_height_m: float = defaults.STUDIO_CAMERA_HEIGHT_M
    front_camera_height_m: float = defaults.STUDIO_CAMERA_HEIGHT_M
    section_length_m: float = 4.0
    acceleration_m: float = 3.0
    deceleration_m: float = 3.0
    # The front camera stands defaults.STUDIO_FRONT_DISTANCE_M from the section's middle.
    front_beyond_section_m: float = defaults.STUDIO_FRONT_DISTANCE_M - 4.0 / 2
    side_on_walker_left: bool = True
    view_margin_m: float = 0.5
    margin_frames: int = 0
    background_frames: int = 5
    chroma_rgb_linear: tuple = CHROMA_GREEN_LINEAR
    shading_light: str = "FLAT"
    render_aa: str = "8"
    video_quality: str = "HIGH"
    sensor_width_mm: float = 36.0
    walk_start_frame: int = 0
    animation_fps: float = 30.0
    max_walk_s: float = 60.0

    def __post_init__(self):
        for name in ("width_px", "height_px", "background_frames"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and 0 < value <= 16384):
                _bad(name, value, "a positive whole number")
        if self.width_px % 2 or self.height_px % 2:
            _bad("width_px/height_px", (self.width_px, self.height_px),
                 "even numbers (H.264 with 4:2:0 chroma needs them)")
        for name in ("fps", "side_focal_px", "front_focal_px", "side_distance_m",
                     "side_camera_height_m", "front_camera_height_m", "section_length_m",
                     "front_beyond_section_m", "sensor_width_mm", "max_walk_s", "animation_fps"):
            if not _positive(getattr(self, name)):
                _bad(name, getattr(self, name), "a positive number")
        for name in ("acceleration_m", "deceleration_m", "view_margin_m"):
            if not _non_negative(getattr(self, name)):
                _bad(name, getattr(self, name), "zero or a positive number")
        if not (isinstance(self.margin_frames, int) and self.margin_frames >= 0):
            _bad("margin_frames", self.margin_frames, "zero or a positive whole number")
        if not isinstance(self.walk_start_frame, int):
            _bad("walk_start_frame", self.walk_start_frame, "a whole number")
        for name in ("fps", "animation_fps"):
            if not 1 <= getattr(self, name) <= 240:
                _bad(name, getattr(self, name), "between 1 and 240")
        if (len(tuple(self.chroma_rgb_linear)) != 3
                or not all(_non_negative(c) and c <= 1 for c in self.chroma_rgb_linear)):
            _bad("chroma_rgb_linear", self.chroma_rgb_linear, "three numbers in [0, 1]")
        if self.shading_light not in _SHADING_LIGHTS:
            _bad("shading_light", self.shading_light, f"one of {_SHADING_LIGHTS}")
        if self.render_aa not in _RENDER_AA:
            _bad("render_aa", self.render_aa, f"one of {_RENDER_AA}")
        if self.video_quality not in _VIDEO_QUALITY:
            _bad("video_quality", self.video_quality, f"one of {_VIDEO_QUALITY}")
        # Let gait_core's own plausibility checks speak for the camera parameters.
        self.camera_setup()

    # -- derived geometry (world coordinates, metres) -------------------------------------

    @property
    def section_entry_y_m(self) -> float:
        """y where the walker enters the capture section."""
        return self.section_length_m / 2

    @property
    def section_exit_y_m(self) -> float:
        """y where the walker leaves the capture section."""
        return -self.section_length_m / 2

    @property
    def walk_start_y_m(self) -> float:
        """y of the walker's root at ``walk_start_frame`` (start of the run-up)."""
        return self.section_entry_y_m + self.acceleration_m

    @property
    def walk_end_y_m(self) -> float:
        """y where the run-out ends."""
        return self.section_exit_y_m - self.deceleration_m

    @property
    def side_camera_location_m(self) -> tuple[float, float, float]:
        x = self.side_distance_m if self.side_on_walker_left else -self.side_distance_m
        return (x, 0.0, self.side_camera_height_m)

    @property
    def side_view_direction(self) -> tuple[float, float, float]:
        """Unit vector of the side camera's optical axis (horizontal, toward the line)."""
        return (-1.0, 0.0, 0.0) if self.side_on_walker_left else (1.0, 0.0, 0.0)

    @property
    def front_camera_location_m(self) -> tuple[float, float, float]:
        return (0.0, self.section_exit_y_m - self.front_beyond_section_m,
                self.front_camera_height_m)

    @property
    def front_view_direction(self) -> tuple[float, float, float]:
        return (0.0, 1.0, 0.0)

    @property
    def front_distance_m(self) -> float:
        """Distance from the front camera to the middle of the section."""
        return self.front_beyond_section_m + self.section_length_m / 2

    @property
    def side_walk_direction(self) -> str:
        """Direction the walker moves in the side image: ``'left'`` or ``'right'``."""
        return "left" if self.side_on_walker_left else "right"

    def lens_mm(self, focal_px: float) -> float:
        """Blender ``camera.lens`` for a focal length in pixels (horizontal sensor fit)."""
        return float(focal_px) * self.sensor_width_mm / self.width_px

    def camera_setup(self) -> CameraSetup:
        """The ``gait_core`` cameras of this set-up (what ``camera.json`` holds)."""
        common = dict(width_px=self.width_px, height_px=self.height_px, fps=float(self.fps))
        side = ViewCamera(distance_m=float(self.side_distance_m), focal_px=float(self.side_focal_px),
                          camera_height_m=float(self.side_camera_height_m), **common)
        front = ViewCamera(distance_m=float(self.front_distance_m),
                           focal_px=float(self.front_focal_px),
                           camera_height_m=float(self.front_camera_height_m), **common)
        return CameraSetup(side=side, front=front)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["chroma_rgb_linear"] = list(self.chroma_rgb_linear)
        return data

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


def _positive(value) -> bool:
    try:
        return not isinstance(value, bool) and math.isfinite(float(value)) and float(value) > 0
    except (TypeError, ValueError):
        return False


def _non_negative(value) -> bool:
    try:
        return not isinstance(value, bool) and math.isfinite(float(value)) and float(value) >= 0
    except (TypeError, ValueError):
        return False


def _bad(name, value, wanted):
    raise CameraParameterError(f"{name} = {value!r}; it must be {wanted}.", source="studio config",
                               hint="See blend_assets.factory.studio_config.StudioConfig for the defaults.")
