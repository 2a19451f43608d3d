"""``scene.gait_character``: the panel's inputs, results and blend rates, saved with the .blend.

The camera defaults are the virtual studio's (``gait_core.defaults``); fps 0 = take the frame
rate from the video.  The settings are the UI's state only: a build takes a
``CharacterSpec`` (:func:`spec_from_settings` makes one from the panel, :func:`settings_from_spec`
shows one in it).  The measured features and the solve are kept as JSON so that the person is
saved with the .blend.
"""
# No ``from __future__ import annotations`` here: Blender reads the property annotations
# as objects, not strings.
import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)
from bpy.types import PropertyGroup

from .services import core
# The panel's settings <-> CharacterSpec (in services, so that no service imports this module).
from .services.character import body_rate_property, motion_rate_property
from .services.panel import settings_from_spec, show_built, spec_from_settings

__all__ = ["BODY_MODELS", "MOTION_MODELS", "GaitCharacterSettings", "CLASSES", "register", "unregister",
           "body_rate_property", "motion_rate_property", "spec_from_settings", "settings_from_spec",
           "show_built"]

_defaults = core.gait_core_module("defaults")
BODY_MODELS = _defaults.BODY_MODELS
MOTION_MODELS = _defaults.MOTION_MODELS


def _label(model: str) -> str:
    first, _, second = model.rpartition("_")
    return f"{first.replace('_', ' ').capitalize()}, {second}" if first else model.capitalize()


def _rates_changed(self, context):
    # Runs on every slider drag: cheap, and it never raises into Blender's UI code.
    from .services import character

    character.on_rates_changed(self.id_data, context)


def _rate(model: str, *, kind: str, default: float):
    return FloatProperty(
        name=_label(model),
        description=f"Blend rate of the {model!r} {kind} standard model (rates of one kind sum to 1)",
        default=default, min=0.0, max=1.0, soft_min=0.0, soft_max=1.0, subtype='FACTOR',
        update=_rates_changed)


def _asymmetry_changed(self, context):
    # Re-mix the current character's walk with or without the measured asymmetry.
    from .services import character

    character.on_asymmetry_changed(self.id_data, context)


def _is_character_rig(self, obj):
    return obj.type == 'ARMATURE' and obj.get("gait_character") is not None


_KEY_MODES = [
    ('AUTO', "Auto", "Chroma key when the frames are dominated by green, else background subtraction"),
    ('GREEN', "Green screen", "Key out a green backdrop"),
    ('BLUE', "Blue screen", "Key out a blue backdrop"),
    ('NONE', "Background clip", "Subtract the empty-scene background clip (no chroma key)"),
    ('CUSTOM', "Custom colour", "Key out the colour below"),
]

class GaitCharacterSettings(PropertyGroup):
    """Per-scene settings and results of Gait Character."""

    # ------------------------------------------------------------- inputs
    side_video: StringProperty(name="Side video", subtype='FILE_PATH',
                               description="Side-view walk video (mp4/avi/mov) or a folder of frames")
    front_video: StringProperty(name="Front video", subtype='FILE_PATH',
                                description="Front-view walk video (walker approaching the camera); optional")
    side_background: StringProperty(name="Side background", subtype='FILE_PATH',
                                     description="Empty-scene clip or image of the side camera (optional)")
    front_background: StringProperty(name="Front background", subtype='FILE_PATH',
                                      description="Empty-scene clip or image of the front camera (optional)")
    key_mode: EnumProperty(name="Segmentation", items=_KEY_MODES, default='AUTO',
                           description="How the walker is separated from the background")
    key_colour: FloatVectorProperty(name="Key colour", subtype='COLOR_GAMMA', size=3, min=0.0, max=1.0,
                                    default=(0.0, 0.7, 0.25), description="Backdrop colour to key out")
    key_tolerance: FloatProperty(name="Key tolerance", default=0.0, min=0.0, soft_max=100.0,
                                 description="Chroma-key tolerance; 0 = gait_core's default")
    camera_file: StringProperty(name="Camera file", subtype='FILE_PATH',
                                description="camera.json written by the virtual studio; overrides the numbers below")
    calibration_file: StringProperty(name="Calibration", subtype='FILE_PATH',
                                     description="The camera's calibration (python3 build.py calibrate --camera "
                                                 "camera.json): refers the arm swing to the standard models' studio "
                                                 "before solving; empty = a camera set up like the studio's")
    side_distance_m: FloatProperty(name="Side distance", default=_defaults.STUDIO_SIDE_DISTANCE_M, min=0.3, max=100.0, subtype='DISTANCE',
                                   unit='LENGTH', description="Side camera to the walking line, metres")
    front_distance_m: FloatProperty(name="Front distance", default=_defaults.STUDIO_FRONT_DISTANCE_M, min=0.3, max=100.0, subtype='DISTANCE',
                                    unit='LENGTH',
                                    description="Front camera to the middle of the capture section, metres "
                                                "(informational)")
    focal_px: FloatProperty(name="Focal length (px)", default=_defaults.STUDIO_FOCAL_PX, min=20.0, max=50000.0,
                            description="Focal length in pixels (both cameras)")
    fps: FloatProperty(name="FPS", default=0.0, min=0.0, max=1000.0,
                       description="Frame rate; 0 = use the video's own (needed for folders of frames)")

    # ------------------------------------------------------------- measure / results
    progress: FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0, subtype='FACTOR',
                            description="Progress of the running measurement")
    status: StringProperty(name="Status", default="", description="What the last measurement did")
    features_json: StringProperty(name="Features JSON", default="", options={'HIDDEN'},
                                  description="The measured features (gait-features/1)")
    features_path: StringProperty(name="Features file", subtype='FILE_PATH', default="")
    sheet_path: StringProperty(name="Measurement sheet", subtype='FILE_PATH', default="")
    sheet_image: PointerProperty(name="Sheet image", type=bpy.types.Image)
    blend_json: StringProperty(name="Blend result JSON", default="", options={'HIDDEN'})

    # ------------------------------------------------------------- blend rates
    __annotations__.update({body_rate_property(m): _rate(m, kind="body", default=1.0 / len(BODY_MODELS))
                            for m in BODY_MODELS})
    __annotations__.update({motion_rate_property(m): _rate(m, kind="motion", default=1.0 if m == "average" else 0.0)
                            for m in MOTION_MODELS})

    # ------------------------------------------------------------- character
    character_name: StringProperty(name="Name", default="",
                                   description="Name of the next character's collection; empty = the features "
                                               "file's (or output) name.  Existing names get .001, .002 ...")
    cycles: IntProperty(name="Gait cycles", default=4, min=1, max=200,
                        description="Number of gait cycles (two steps each) in the walk animation")
    asymmetry: BoolProperty(name="Asymmetry", default=True, update=_asymmetry_changed,
                            description="Apply the measured left/right arm-swing and leg-phase asymmetry")
    match_stride: BoolProperty(name="Match measured stride", default=True,
                               description="Stretch the blended leg swing (within 0.6-1.5x) so that the "
                                           "character's stride, hence its speed at the measured period, "
                                           "matches the measurement; the feet stay planted either way")
    fit_frame_range: BoolProperty(name="Fit frame range", default=False,
                                  description="Set the scene's start and end frame to the new character's walk "
                                              "(otherwise the scene's frame range is left as it is)")
    character_rig: PointerProperty(name="Character", type=bpy.types.Object, poll=_is_character_rig,
                                   description="The character the sliders, Preview Render and Export act on "
                                               "(the last one built)")

    # ------------------------------------------------------------- output
    output_dir: StringProperty(name="Output folder", subtype='DIR_PATH', default="",
                               description="Where features, sheets, renders and exports go; empty = "
                                           "'gait_output' next to the .blend (or the add-on's user folder)")
    output_name: StringProperty(name="Name", default="",
                                description="File-name stem of the outputs; empty = the video's name")
    overwrite: BoolProperty(name="Overwrite", default=False,
                            description="Replace existing output files (otherwise they are never overwritten)")
    preview_width_px: IntProperty(name="Width", default=_defaults.STUDIO_WIDTH_PX, min=16, max=8192,
                                  subtype='PIXEL')
    preview_height_px: IntProperty(name="Height", default=_defaults.STUDIO_HEIGHT_PX, min=16, max=8192,
                                   subtype='PIXEL')


CLASSES = (GaitCharacterSettings,)


def register() -> None:
    bpy.types.Scene.gait_character = PointerProperty(type=GaitCharacterSettings)


def unregister() -> None:
    if hasattr(bpy.types.Scene, "gait_character"):
        del bpy.types.Scene.gait_character
