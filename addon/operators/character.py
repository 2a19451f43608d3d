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
        from ..services import blend, character

        ok, result = call_service(self, blend.solve, context.scene.gait_character)
        if not ok:
            return {'CANCELLED'}
        ok, _ = call_service(self, character.store_solution, context.scene, result, context=context)
        if not ok:
            return {'CANCELLED'}
        for warning in blend.warnings_of(result)[:3]:
            self.report({'WARNING'}, warning)
        self.report({'INFO'}, "Blend rates solved (fit residual: body {:.3f}, motion {:.3f})".format(
            result["body"]["residual"], result["motion"]["residual"]))
        return {'FINISHED'}


class GAIT_CHARACTER_OT_build_character(Operator):
    """Build a new character from the standard models with the current blend rates (adds a new collection)"""

    bl_idname = "gait_character.build_character"
    bl_label = "Build Character"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode == 'OBJECT'

    def execute(self, context):
        from ..services import panel

        ok, built = call_service(self, panel.build_from_settings, context, context.scene.gait_character)
        if not ok:
            return {'CANCELLED'}
        spec = built.spec
        walk = built.walk
        for note in walk.get("notes", []):
            self.report({'WARNING'}, note)
        measured = walk.get("measured_speed_m_per_s")
        versus = f" (measured {measured:.2f} m/s)" if measured else ""
        where = ", ".join(f"{v:.2f}" for v in spec.location_m)
        self.report({'INFO'}, f"Built {built.collection.name!r} at ({where}) m in {built.seconds:.2f} s: "
                              f"{walk['cycles']} cycles of "
                              f"{walk['period_s']:.2f} s, stride {walk['stride_m']:.2f} m, "
                              f"speed {walk['speed_m_per_s']:.2f} m/s{versus}")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_solve_blend_rates, GAIT_CHARACTER_OT_build_character)
