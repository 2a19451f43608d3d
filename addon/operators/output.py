"""``gait_character.preview_render`` and ``gait_character.export``."""
from bpy.props import EnumProperty
from bpy.types import Operator

from ._common import call_service

__all__ = ["GAIT_CHARACTER_OT_preview_render", "GAIT_CHARACTER_OT_export", "CLASSES", "EXPORT_FORMATS",
           "PREVIEW_MODES"]

EXPORT_FORMATS = [
    ('GLB', "glTF Binary (.glb)", "One .glb file with mesh, armature and walk animation"),
    ('GLTF', "glTF Separate (.gltf)", "A .gltf file with its .bin next to it"),
    ('FBX', "FBX (.fbx)", "Autodesk FBX with the armature and the baked walk"),
]


PREVIEW_MODES = [
    ('AUTO', "Auto", "The walk as a video when the character walks, else the current frame as a PNG"),
    ('VIDEO', "Video", "The walk (the character's walk frames, else the scene's range) as an H.264 MP4"),
    ('STILL', "Still", "The current frame as a PNG"),
]


class GAIT_CHARACTER_OT_preview_render(Operator):
    """Render a Workbench preview into the output folder: the walk as MP4, or the current frame as PNG"""

    bl_idname = "gait_character.preview_render"
    bl_label = "Preview Render"
    bl_options = {'REGISTER'}

    mode: EnumProperty(name="Mode", items=PREVIEW_MODES, default='AUTO')

    def execute(self, context):
        from ..services import render

        scene = context.scene
        settings = scene.gait_character
        walk = render.walk_frames(scene, context)
        video = self.mode == 'VIDEO' or (self.mode == 'AUTO' and walk is not None)
        function = render.preview_video if video else render.preview_render
        ok, path = call_service(self, function, scene, width_px=settings.preview_width_px,
                                height_px=settings.preview_height_px, overwrite=settings.overwrite)
        if not ok:
            return {'CANCELLED'}
        if self.mode == 'AUTO' and not video:
            # Say why there is no video: the user asked for a preview of the walk.
            self.report({'WARNING'}, f"No character walk to render (build a character first): wrote a still of "
                                     f"frame {scene.frame_current} instead, {path}")
        else:
            self.report({'INFO'}, f"Wrote {path}")
        return {'FINISHED'}


class GAIT_CHARACTER_OT_export(Operator):
    """Export the character (or the selected objects) as glTF or FBX into the output folder"""

    bl_idname = "gait_character.export"
    bl_label = "Export Character"
    bl_options = {'REGISTER'}

    format: EnumProperty(name="Format", items=EXPORT_FORMATS, default='GLB')

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode == 'OBJECT'

    def execute(self, context):
        from ..services import export

        settings = context.scene.gait_character
        ok, path = call_service(self, export.export_character, context, fmt=self.format,
                                overwrite=settings.overwrite)
        if not ok:
            return {'CANCELLED'}
        self.report({'INFO'}, f"Wrote {path}")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_preview_render, GAIT_CHARACTER_OT_export)
