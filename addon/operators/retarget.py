"""``gait_character.apply_gait``: the person's walk on the selected armature (``..services.retarget``)."""
from bpy.props import BoolProperty, StringProperty
from bpy.types import Operator

from ._common import call_service

__all__ = ["GAIT_CHARACTER_OT_apply_gait", "GAIT_CHARACTER_OT_save_bone_map", "CLASSES"]


class GAIT_CHARACTER_OT_apply_gait(Operator):
    """Retarget the person's walk onto the selected armature as a new action (its own actions, NLA tracks and constraints are kept)"""

    bl_idname = "gait_character.apply_gait"
    bl_label = "Apply Gait"
    bl_options = {'REGISTER', 'UNDO'}

    bone_map: StringProperty(name="Bone Map", default="",
                             description="A bone-map preset name or a bone map .json file; empty: detect the preset "
                                         "that fits")
    scale_to_height: BoolProperty(name="Scale to Height", default=True,
                                  description="Scale the armature to the person's measured height")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == 'ARMATURE' and context.mode in {'OBJECT', 'POSE'}

    def execute(self, context):
        import bpy

        from ..services import retarget

        rig = context.active_object
        posing = context.mode == 'POSE'   # an animator is usually posing the rig: back to that after
        if posing:
            bpy.ops.object.mode_set(mode='OBJECT')
        try:
            ok, result = call_service(self, retarget.apply_gait, bpy.context, rig,
                                      bone_map=self.bone_map.strip() or None, scale_to_height=self.scale_to_height)
        finally:
            if posing and bpy.context.view_layer.objects.active == rig:
                bpy.ops.object.mode_set(mode='POSE')
        if not ok:
            return {'CANCELLED'}
        for note in result.notes:
            self.report({'INFO'}, note)
        self.report({'INFO'}, result.summary())
        return {'FINISHED'}


class GAIT_CHARACTER_OT_save_bone_map(Operator):
    """Save the bone map found for the selected armature as a JSON file in the add-on's user folder, to edit and reuse"""

    bl_idname = "gait_character.save_bone_map"
    bl_label = "Save Bone Map"
    bl_options = {'REGISTER'}

    name: StringProperty(name="Name", default="", description="File name of the map (default: the armature's)")
    overwrite: BoolProperty(name="Overwrite", default=False)

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == 'ARMATURE'

    def execute(self, context):
        from ..services import retarget

        rig = context.active_object
        ok, found = call_service(self, retarget.resolve_bone_map, rig)
        if not ok:
            return {'CANCELLED'}
        bone_map, summary = found
        name = self.name.strip() or rig.name
        ok, path = call_service(self, retarget.save_user_map, bone_map, name, overwrite=self.overwrite)
        if not ok:
            return {'CANCELLED'}
        self.report({'INFO'}, f"Saved {summary} as {path}")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_apply_gait, GAIT_CHARACTER_OT_save_bone_map)
