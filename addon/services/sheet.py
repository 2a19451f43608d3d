"""The measurement sheet PNG as a Blender image, shown in an Image Editor or in the panel."""
from __future__ import annotations

from pathlib import Path

from . import core, paths

__all__ = ["load_sheet", "show_in_image_editor", "sheet_png"]


def sheet_png(measurement) -> bytes:
    """The measurement sheet of a ``gait_core.Measurement`` as PNG bytes, in memory
    (``gait_core.sheet.sheet_png``): rendered before anything is written, so that the sheet and
    the features file can be written together, all or nothing."""
    return core.gait_core_module("sheet").sheet_png(measurement)


def load_sheet(settings, path: Path | None = None):
    """Load (or reload) the sheet image and remember it in ``settings.sheet_image``."""
    import bpy

    errors = core.gait_core().errors
    sheet = Path(path) if path else paths.abspath(settings.sheet_path)
    if sheet is None:
        raise errors.InputFileError("no measurement sheet yet.", source="Results",
                                    hint="Measure a walk first (it writes <name>.sheet.png).")
    if not sheet.is_file():
        raise errors.InputFileError("measurement sheet not found.", source=str(sheet),
                                    hint="Measure again, or load the features file that sits next to it.")
    try:
        image = bpy.data.images.load(str(sheet), check_existing=True)
    except RuntimeError as error:
        raise errors.InputFileError(f"cannot be read as an image ({error}).", source=str(sheet)) from None
    image.reload()  # the file may have been rewritten since it was first loaded
    image.preview_ensure()  # the Results panel shows it as a large icon
    settings.sheet_image = image
    return image


def show_in_image_editor(context, image) -> bool:
    """Show ``image`` in an Image Editor of the current screen, or in a new window.

    Returns False when there is no window (background mode): the panel preview remains.
    """
    import bpy

    screen = getattr(context, "screen", None)
    if screen is not None:
        for area in screen.areas:
            if area.type == 'IMAGE_EDITOR':
                area.spaces.active.image = image
                area.tag_redraw()
                return True
    window = getattr(context, "window", None)
    if window is None or bpy.app.background:
        return False
    known = set(context.window_manager.windows[:])
    try:
        with context.temp_override(window=window):
            bpy.ops.wm.window_new()
    except RuntimeError:  # no window can be opened from here: the panel preview remains
        return False
    new = [w for w in context.window_manager.windows if w not in known]
    if not new:
        return False
    area = new[0].screen.areas[0]
    area.type = 'IMAGE_EDITOR'
    area.spaces.active.image = image
    return True
