"""``gait_character.load_features`` and ``gait_character.show_sheet``."""
from pathlib import Path

from bpy.props import StringProperty
from bpy.types import Operator

from ._common import call_service

__all__ = ["GAIT_CHARACTER_OT_load_features", "GAIT_CHARACTER_OT_show_sheet", "CLASSES"]


class GAIT_CHARACTER_OT_load_features(Operator):
    """Load measured gait features from a features JSON file (gait-features/1)"""

    bl_idname = "gait_character.load_features"
    bl_label = "Load Features"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(name="File", subtype='FILE_PATH', options={'SKIP_SAVE'})
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        import bpy
        from ..services import results

        if not self.filepath:
            self.report({'ERROR'}, "No features file given: pick a .features.json file")
            return {'CANCELLED'}
        path = Path(bpy.path.abspath(self.filepath))
        ok, features = call_service(self, results.load_features_file, context.scene.gait_character, path)
        if not ok:
            return {'CANCELLED'}
        note = f" ({len(features.warnings)} warnings)" if features.warnings else ""
        self.report({'INFO'}, f"Loaded {path.name}{note}")
        return {'FINISHED'}


class GAIT_CHARACTER_OT_show_sheet(Operator):
    """Show the measurement sheet (PNG) in an Image Editor and in the Results panel"""

    bl_idname = "gait_character.show_sheet"
    bl_label = "Show Measurement Sheet"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        from ..services import sheet

        ok, image = call_service(self, sheet.load_sheet, context.scene.gait_character)
        if not ok:
            return {'CANCELLED'}
        ok, shown = call_service(self, sheet.show_in_image_editor, context, image)
        if not ok:
            return {'CANCELLED'}
        where = "in the Image Editor" if shown else "in the Results panel"
        self.report({'INFO'}, f"Measurement sheet {image.name!r} shown {where}")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_load_features, GAIT_CHARACTER_OT_show_sheet)
