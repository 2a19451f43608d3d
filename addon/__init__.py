"""Gait Character: measure a walk from side and front videos and build a character that walks like it.

Blender extension (``blender_manifest.toml``); from the repository it is the package ``addon``
(``import addon; addon.register()`` with the repository root on ``sys.path``).

Registering defines the ``scene.gait_character`` settings, the ``gait_character.*`` operators
and the sidebar panels (3D View > N > Gait).  It imports no numerical package: OpenCV, SciPy
and cvxpy (and the gait_core stages using them) load on first use; the time ``register()``
took is kept in :data:`LAST_REGISTER_SECONDS`.
"""
import time

from . import _compat, _registry, operators, panels, properties

__all__ = ["register", "unregister", "CLASSES", "LAST_REGISTER_SECONDS"]

CLASSES = (*properties.CLASSES, *operators.CLASSES, *panels.CLASSES)

_classes = _registry.ClassRegistry(CLASSES)

LAST_REGISTER_SECONDS: float | None = None


def _cancel_jobs_on_load(*_args) -> None:
    # A measurement (or a queued slider re-mix) of a scene that is about to disappear
    # (File > Open / New) is pointless.
    from .services import character, jobs

    jobs.cancel_all(timeout_s=2.0)
    character.cancel_pending()


def _adopt_saved_characters(*_args) -> None:
    # A file saved by a headless run (make, a script) has its character but no panel state.
    import bpy

    from .services import panel

    for scene in bpy.data.scenes:
        try:
            panel.adopt_saved_character(scene)
        except Exception as error:   # opening a file must never fail on the panel's account
            print(f"Gait Character: could not show the saved character of {scene.name!r}: {error}")


def _handler_list():
    import bpy

    return bpy.app.handlers.load_pre


def _load_post_list():
    import bpy

    return bpy.app.handlers.load_post


def register() -> None:
    global LAST_REGISTER_SECONDS
    start = time.perf_counter()
    # Before anything is registered: an unsupported Blender gets one clear line, and no
    # half-registered add-on.
    _compat.check_blender_version()
    try:
        _classes.register()
        properties.register()
        handlers = _handler_list()
        if _cancel_jobs_on_load not in handlers:
            handlers.append(_cancel_jobs_on_load)
        import bpy

        loaded = _load_post_list()
        if _adopt_saved_characters not in loaded:
            loaded.append(bpy.app.handlers.persistent(_adopt_saved_characters))
    except BaseException:
        # All or nothing: a registration that fails half-way leaves Blender as it was.
        _remove_registration()
        raise
    LAST_REGISTER_SECONDS = time.perf_counter() - start
    _compat.unregister_at_exit(unregister)  # bpy 4.5 as a module hangs at exit otherwise


def _remove_registration() -> None:
    handlers = _handler_list()
    while _cancel_jobs_on_load in handlers:
        handlers.remove(_cancel_jobs_on_load)
    loaded = _load_post_list()
    while _adopt_saved_characters in loaded:
        loaded.remove(_adopt_saved_characters)
    properties.unregister()
    _classes.unregister()


def unregister() -> None:
    from .services import character, jobs

    jobs.cancel_all(timeout_s=5.0)
    character.cancel_pending()
    _remove_registration()
