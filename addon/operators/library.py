"""``gait_character.load_motion_library``: a studio's own mocap walks as motion models."""
from pathlib import Path

from bpy.props import BoolProperty, StringProperty
from bpy.types import Operator

from ._common import call_service

__all__ = ["GAIT_CHARACTER_OT_load_motion_library", "CLASSES"]


class GAIT_CHARACTER_OT_load_motion_library(Operator):
    """Load a motion library (gait-motion-library/1): the next solve blends its walks"""

    bl_idname = "gait_character.load_motion_library"
    bl_label = "Load Motion Library"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(name="File", subtype='FILE_PATH', options={'SKIP_SAVE'})
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})
    alone: BoolProperty(name="Library alone", default=False,
                        description="Blend the library's walks only, not beside the built-in seven")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        import bpy
        from ..services import library

        if not self.filepath:
            self.report({'ERROR'}, "No motion library given: pick a motion library .json file")
            return {'CANCELLED'}
        path = Path(bpy.path.abspath(self.filepath))
        ok, names = call_service(self, library.load_library, context.scene, path, alone=self.alone)
        if not ok:
            return {'CANCELLED'}
        where = "alone" if self.alone else "beside the built-in seven"
        self.report({'INFO'}, f"Loaded {path.name}: {len(names)} motions ({', '.join(names)}), solved {where}")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_load_motion_library,)
