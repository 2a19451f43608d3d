"""The names of the standard models and the virtual studio's camera: each defined once here.

Everything else (the blend solver, the add-on's sliders, the character's shape keys and
actions, the CLIs' camera defaults, the studio renderer) reads these.
"""
from __future__ import annotations

__all__ = ["BODY_MODELS", "MOTION_MODELS", "STUDIO_SIDE_DISTANCE_M", "STUDIO_FRONT_DISTANCE_M",
           "STUDIO_FOCAL_PX", "STUDIO_WIDTH_PX", "STUDIO_HEIGHT_PX", "STUDIO_CAMERA_HEIGHT_M",
           "STUDIO_FPS", "MODEL_REST_HEIGHT_M"]

# The standard models: 4 body shapes (shape keys) and 7 walk motions (actions ``gait.<name>``).
BODY_MODELS: tuple[str, ...] = ("tall_large", "tall_small", "short_large", "short_small")
MOTION_MODELS: tuple[str, ...] = ("average", "arm_swing_large", "arm_swing_small", "stoop_large",
                                  "stoop_small", "stride_large", "stride_small")

# The virtual studio (the method's booth): side camera 3.5 m from the walking line, front camera
# on the line 5 m from the middle of the 4 m section, both 1 m high, 560 px at 640 x 480, 30 fps.
STUDIO_SIDE_DISTANCE_M = 3.5
STUDIO_FRONT_DISTANCE_M = 5.0
STUDIO_FOCAL_PX = 560.0
STUDIO_WIDTH_PX = 640
STUDIO_HEIGHT_PX = 480
STUDIO_CAMERA_HEIGHT_M = 1.0
STUDIO_FPS = 30.0

# The standard character's Basis body (the four shape keys at 0.25 each), on which every motion
# model is measured: its standing height, metres.
MODEL_REST_HEIGHT_M = 1.70
