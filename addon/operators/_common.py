"""What every operator does with a service call: run it, and turn errors into one-line reports."""
import traceback

from ..services import core
from ..services.wording import in_panel_words

__all__ = ["call_service", "redraw_sidebar"]


def call_service(operator, function, *args, **kwargs):
    """Run ``function``; on failure report ``{'ERROR'}`` and return ``(False, None)``.

    User errors (gait_core's ``GaitInputError``, the add-on's ``UserError``) are reported with
    their one-line message only, its hints naming the panel's fields (``services.wording``).  Anything else is a bug: the report says so in one line and
    the traceback goes to the console (Blender's system console / stdout).
    """
    try:
        return True, function(*args, **kwargs)
    except core.user_errors() as error:
        operator.report({'ERROR'}, in_panel_words(core.error_message(error)))
    except Exception as error:
        print(f"Gait Character: {operator.bl_idname} failed\n{traceback.format_exc()}")
        operator.report({'ERROR'}, f"{operator.bl_label} failed ({type(error).__name__}: "
                                   f"{core.error_message(error)}); details on the console")
    return False, None


def redraw_sidebar(context) -> None:
    """Ask the 3D Views to redraw (the progress bar lives in their sidebar)."""
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type == 'VIEW_3D':
            area.tag_redraw()
