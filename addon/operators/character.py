"""``gait_character.solve_blend_rates`` and ``gait_character.build_character``."""
from bpy.types import Operator

from ._common import call_service

__all__ = ["GAIT_CHARACTER_OT_solve_blend_rates", "GAIT_CHARACTER_OT_build_character", "CLASSES"]


class GAIT_CHARACTER_OT_solve_blend_rates(Operator):
    """Solve the blend rates of the 4 body and 7 motion standard models for the measured walk"""

    bl_idname = "gait_character.solve_blend_rates"
    bl_label = "Solve Blend Rates"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        from ..services import blend

        ok, result = call_service(self, blend.solve, context.scene.gait_character)
        if not ok:
            return {'CANCELLED'}
        ok, _ = call_service(self, blend.store, context.scene, result)
        if not ok:
            return {'CANCELLED'}
        for warning in blend.warnings_of(result)[:3]:
            self.report({'WARNING'}, warning)
        self.report({'INFO'}, "Blend rates solved (fit residual: body {:.3f}, motion {:.3f})".format(
            result["body"]["residual"], result["motion"]["residual"]))
        return {'FINISHED'}


class GAIT_CHARACTER_OT_build_character(Operator):
    """Build the character from the standard models with the current blend rates (adds new objects)"""

    bl_idname = "gait_character.build_character"
    bl_label = "Build Character"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode == 'OBJECT'

    def execute(self, context):
        from ..services import character

        ok, objects = call_service(self, character.build, context, context.scene.gait_character)
        if not ok:
            return {'CANCELLED'}
        self.report({'INFO'}, f"Built the character ({len(objects)} new objects)")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_solve_blend_rates, GAIT_CHARACTER_OT_build_character)
