"""The "Gait" tab of the 3D View's sidebar (N panel): one parent panel and six sub-panels.

Drawing only reads ``scene.gait_character`` and the job registry; it imports nothing heavy
(the Results rows are parsed from the stored JSON with the stdlib, cached).
"""
from bpy.types import Panel

from .properties import BODY_MODELS, MOTION_MODELS, body_rate_property, motion_rate_property
from .services import jobs, results
from .services.character import tag_of
from .services.results import blend_summary, character_summary

__all__ = ["CLASSES", "PANEL_CATEGORY"]

PANEL_CATEGORY = "Gait"


class _GaitPanel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = PANEL_CATEGORY

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "gait_character")


class GAIT_CHARACTER_PT_main(_GaitPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_main"
    bl_label = "Gait Character"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.gait_character
        job = jobs.active(context.scene.name)
        if job is not None and not job.done:
            layout.label(text="Measuring…", icon='TIME')
        elif settings.features_json:
            layout.label(text="Measured: " + (settings.features_path or "features in the scene"), icon='CHECKMARK')
        else:
            layout.label(text="Pick the walk videos, then Measure", icon='INFO')


class _GaitSubPanel(_GaitPanel):
    bl_parent_id = "GAIT_CHARACTER_PT_main"


class GAIT_CHARACTER_PT_inputs(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_inputs"
    bl_label = "Inputs"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.gait_character
        col = layout.column()
        col.prop(settings, "side_video")
        col.prop(settings, "front_video")
        col = layout.column(heading="Background")
        col.prop(settings, "side_background", text="Side")
        col.prop(settings, "front_background", text="Front")
        col = layout.column()
        col.prop(settings, "key_mode")
        if settings.key_mode == 'CUSTOM':
            col.prop(settings, "key_colour")
        if settings.key_mode != 'NONE':
            col.prop(settings, "key_tolerance")
        box = layout.box()
        box.label(text="Camera", icon='CAMERA_DATA')
        col = box.column()
        col.prop(settings, "camera_file")
        sub = col.column()
        sub.active = not settings.camera_file
        sub.prop(settings, "side_distance_m")
        sub.prop(settings, "front_distance_m")
        sub.prop(settings, "focal_px")
        sub.prop(settings, "fps")
        col.prop(settings, "calibration_file")


class GAIT_CHARACTER_PT_measure(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_measure"
    bl_label = "Measure"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.gait_character
        job = jobs.active(context.scene.name)
        if job is not None and not job.done:
            snap = job.snapshot()
            layout.progress(factor=snap.fraction, type='BAR',
                            text=f"{settings.status or 'Measuring'}  {100 * snap.fraction:.0f} %")
            row = layout.row()
            row.enabled = not snap.cancel_requested
            row.operator("gait_character.measure_cancel", text="Cancel", icon='CANCEL')
        else:
            row = layout.row()
            row.scale_y = 1.4
            row.operator("gait_character.measure", icon='PLAY')
            if settings.status:
                layout.label(text=settings.status)
        layout.operator("gait_character.load_features", icon='FILE_FOLDER')


class GAIT_CHARACTER_PT_results(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_results"
    bl_label = "Results"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.gait_character
        rows = results.summary_rows(settings.features_json)
        if not rows:
            layout.label(text="No measurement yet")
            return
        grid = layout.grid_flow(row_major=True, columns=2, even_columns=False, align=True)
        for label, value in rows:
            grid.label(text=label)
            grid.label(text=value)
        warnings = results.warnings_of(settings.features_json)
        for warning in warnings[:3]:
            layout.label(text=warning, icon='ERROR')
        if len(warnings) > 3:
            layout.label(text=f"… and {len(warnings) - 3} more warnings (see the features file)")
        row = layout.row()
        row.enabled = bool(settings.sheet_path)
        row.operator("gait_character.show_sheet", icon='IMAGE_DATA')
        image = settings.sheet_image
        if image is not None and image.preview is not None:
            layout.template_icon(icon_value=image.preview.icon_id, scale=8.0)


def _motion_library_rows(layout, scene, settings):
    """The motion library's file and Load button, and which motion models the solve used."""
    from .services import library

    row = layout.row(align=True)
    if library.library_path(scene):
        row.prop(scene, f'["{library.PATH_KEY}"]', text="Motion library")
    else:
        row.label(text="Motion library: none (the built-in seven)")
    row.operator("gait_character.load_motion_library", text="", icon='FILE_FOLDER')
    used = library.models_summary(settings.blend_json)
    if used:
        layout.label(text=used, icon='ARMATURE_DATA')


class GAIT_CHARACTER_PT_blend_rates(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_blend_rates"
    bl_label = "Blend Rates"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.gait_character
        row = layout.row()
        row.enabled = bool(settings.features_json)
        row.operator("gait_character.solve_blend_rates", icon='MOD_VERTEX_WEIGHT')
        _motion_library_rows(layout, context.scene, settings)
        summary = blend_summary(settings.blend_json)
        for title, kind, models, prop_name in (("Body", "body", BODY_MODELS, body_rate_property),
                                               ("Motion", "motion", MOTION_MODELS, motion_rate_property)):
            box = layout.box()
            total = sum(getattr(settings, prop_name(m)) for m in models)
            header = box.row()
            header.label(text=title)
            header.label(text=f"sum {total:.2f}", icon='NONE' if abs(total - 1.0) < 1e-3 else 'ERROR')
            col = box.column(align=True)
            for model in models:
                col.prop(settings, prop_name(model), slider=True)
            part = summary.get(kind)
            if part:
                if part.get("residual") is not None:
                    box.label(text=f"Fit residual {part['residual']:.3f} (1 = the models' spread)")
                if part["outside_range"]:
                    box.label(text="Outside the standard models' range: " + ", ".join(part["outside_range"]),
                              icon='ERROR')
                for warning in part["warnings"][:2]:
                    box.label(text=warning, icon='INFO')
        gains = summary.get("calibration")
        if gains:
            layout.label(text="Arm swing referred to the studio (camera calibration: ×"
                              + " ×".join(f"{1 / g:.2f}" for g in gains.values()) + ")", icon='CAMERA_DATA')
        asym = summary.get("asymmetry")
        if asym:
            layout.label(text=f"Asymmetry: arm swing L {asym.get('arm_swing_scale_left', 1):.2f} / "
                              f"R {asym.get('arm_swing_scale_right', 1):.2f}, left leg phase "
                              f"{asym.get('leg_phase_offset_cycles', 0):+.3f} cycle")


class GAIT_CHARACTER_PT_character(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_character"
    bl_label = "Character"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.gait_character
        layout.prop(settings, "character_name")
        layout.prop(settings, "cycles")
        layout.prop(settings, "asymmetry")
        layout.prop(settings, "match_stride")
        layout.prop(settings, "fit_frame_range")
        layout.label(text="Placed at the 3D cursor", icon='PIVOT_CURSOR')
        row = layout.row()
        row.scale_y = 1.3
        row.operator("gait_character.build_character", icon='ARMATURE_DATA')
        layout.prop(settings, "character_rig")
        rig = settings.character_rig
        info = character_summary(tag_of(rig)) if rig is not None else {}
        if info:
            col = layout.column(align=True)
            for label, value in info["rows"]:
                row = col.row()
                row.label(text=label)
                row.label(text=value)
            for note in info["notes"]:
                layout.label(text=note, icon='ERROR')
        layout.box().operator("gait_character.apply_gait", icon='MOD_ARMATURE')  # onto the selected armature


class GAIT_CHARACTER_PT_output(_GaitSubPanel, Panel):
    bl_idname = "GAIT_CHARACTER_PT_output"
    bl_label = "Output"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.gait_character
        col = layout.column()
        col.prop(settings, "output_dir")
        col.prop(settings, "output_name")
        col.prop(settings, "overwrite")
        row = layout.row(align=True)
        row.prop(settings, "preview_width_px")
        row.prop(settings, "preview_height_px")
        layout.operator("gait_character.preview_render", icon='RENDER_STILL')
        row = layout.row(align=True)
        row.operator("gait_character.export", text="glTF", icon='EXPORT').format = 'GLB'
        row.operator("gait_character.export", text="FBX", icon='EXPORT').format = 'FBX'


CLASSES = (GAIT_CHARACTER_PT_main, GAIT_CHARACTER_PT_inputs, GAIT_CHARACTER_PT_measure,
           GAIT_CHARACTER_PT_results, GAIT_CHARACTER_PT_blend_rates, GAIT_CHARACTER_PT_character,
           GAIT_CHARACTER_PT_output)
