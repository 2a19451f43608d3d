"""``gait_character.measure`` (modal, background thread) and ``gait_character.measure_cancel``.

Interactive use (a window exists): ``invoke`` starts the worker and returns
``RUNNING_MODAL``; a window-manager timer calls ``modal`` every 0.1 s, which copies the
progress into the scene (the panel shows it as a bar) and passes every other event through,
so Blender stays responsive.  Esc or the panel's Cancel button sets the job's cancel flag.

Scripts and background mode (no window): ``execute`` runs the same session and waits for it,
stepping it every 0.05 s, so the result and the reports are the same.
"""
import bpy
from bpy.props import StringProperty
from bpy.types import Operator

from ..services import jobs
from ._common import call_service, redraw_sidebar

__all__ = ["GAIT_CHARACTER_OT_measure", "GAIT_CHARACTER_OT_measure_cancel", "CLASSES", "TIMER_STEP_S"]

TIMER_STEP_S = 0.1
EXEC_POLL_S = 0.05


def _start_session(operator, context):
    from ..services.measure import MeasureSession

    ok, session = call_service(operator, MeasureSession.start, context.scene)
    return session if ok else None


def _finish(operator, result) -> set:
    """Report the session's last step and return the operator's result set."""
    if result.message:
        operator.report({result.level}, result.message)
    return {'FINISHED'} if result.state == jobs.FINISHED else {'CANCELLED'}


def _remove_timer(operator, context) -> None:
    timer = getattr(operator, "_timer", None)
    if timer is not None:
        context.window_manager.event_timer_remove(timer)
        operator._timer = None


class GAIT_CHARACTER_OT_measure(Operator):
    """Measure the walk's gait features from the videos (runs in the background; Esc cancels)"""

    bl_idname = "gait_character.measure"
    bl_label = "Measure Walk"
    bl_options = {'REGISTER', 'UNDO'}

    _session = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def invoke(self, context, event):
        if context.window is None or bpy.app.background:
            return self.execute(context)
        session = _start_session(self, context)
        if session is None:
            return {'CANCELLED'}
        self._session = session
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(TIMER_STEP_S, window=context.window)
        window_manager.modal_handler_add(self)
        redraw_sidebar(context)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC' and event.value == 'PRESS':
            self._session.cancel()
            consumed = True
        elif event.type == 'TIMER':
            consumed = False
        else:
            return {'PASS_THROUGH'}
        result = self._session.step()
        redraw_sidebar(context)
        if result.state == jobs.RUNNING:
            return {'RUNNING_MODAL'} if consumed else {'PASS_THROUGH'}
        _remove_timer(self, context)
        return _finish(self, result)

    def cancel(self, context):
        # Blender ends the modal operator (file load, window closed): stop the worker too.
        if self._session is not None:
            self._session.cancel()
        _remove_timer(self, context)

    def execute(self, context):
        session = _start_session(self, context)
        if session is None:
            return {'CANCELLED'}
        try:
            while (result := session.step(wait_s=EXEC_POLL_S)).state == jobs.RUNNING:
                pass
        except KeyboardInterrupt:
            session.cancel()
            session.job.wait()
            session.step()
            raise
        return _finish(self, result)


class GAIT_CHARACTER_OT_measure_cancel(Operator):
    """Stop the running measurement (nothing is written)"""

    bl_idname = "gait_character.measure_cancel"
    bl_label = "Cancel Measurement"
    bl_options = {'REGISTER', 'INTERNAL'}

    scene: StringProperty(name="Scene", default="", options={'SKIP_SAVE'},
                          description="Scene whose measurement to cancel; empty = the current one")

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        name = self.scene or context.scene.name
        if not jobs.cancel(name):
            self.report({'INFO'}, "No measurement is running")
            return {'CANCELLED'}
        self.report({'INFO'}, "Cancelling the measurement…")
        return {'FINISHED'}


CLASSES = (GAIT_CHARACTER_OT_measure, GAIT_CHARACTER_OT_measure_cancel)
