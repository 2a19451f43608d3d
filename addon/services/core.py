"""Where the add-on finds ``gait_core`` and ``blend_assets``, imported only on first use.

Two layouts are supported:

- **Installed extension** (``bl_ext.<repo>.gait_character``): ``tools/package_extension.py``
  copies ``gait_core/`` and the run-time parts of ``blend_assets/`` into the extension as
  ``gait_character/_vendor/gait_core`` and ``gait_character/_vendor/blend_assets``.  They are
  sub-packages of the add-on, so nothing is added to ``sys.path`` and nothing can clash with
  another extension (Blender's wheels must come unmodified from PyPI, so our own code is not
  shipped as a wheel).
- **Repository run** (tests, ``python -m addon.cli``): the repository root is on
  ``sys.path`` and the add-on is the top-level package ``addon``; ``gait_core`` and
  ``blend_assets`` are imported as the top-level packages next to it.

Nothing here is imported at register time except this module itself (stdlib only).
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
from pathlib import Path
from types import ModuleType

__all__ = ["ADDON_PACKAGE", "VENDOR_PACKAGE", "BackendMissingError", "is_extension", "gait_core",
           "blend_assets", "import_backend", "backend_function", "user_errors", "error_message",
           "call_with_supported", "blend_assets_file"]

# ``addon`` from the repository, ``bl_ext.user_default.gait_character`` when installed.
ADDON_PACKAGE = __package__.rpartition(".")[0]
VENDOR_PACKAGE = "_vendor"


class BackendMissingError(RuntimeError):
    """A feature whose implementation is not part of this build (yet).

    Shown to the user like a :class:`gait_core.errors.GaitInputError`: one line, no traceback.
    """

    @property
    def message(self) -> str:
        return str(self)


def is_extension() -> bool:
    """True when running as an installed Blender extension (``bl_ext.*``)."""
    return ADDON_PACKAGE.startswith("bl_ext.")


def _import_top(name: str) -> ModuleType:
    """Import ``gait_core`` / ``blend_assets`` (or a sub-module) from the right place."""
    if is_extension():
        # Relative to the add-on package: the vendored copy inside the extension, never a
        # same-named package that happens to be on sys.path.
        return importlib.import_module(f".{VENDOR_PACKAGE}.{name}", ADDON_PACKAGE)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        top = name.partition(".")[0]
        if error.name != top:
            raise
        raise BackendMissingError(
            f"cannot import {top}: run Blender with the repository root on sys.path, or install "
            "the built extension (python3 build.py extension).") from None


def gait_core() -> ModuleType:
    """The ``gait_core`` package (light: errors, camera, features)."""
    return _import_top("gait_core")


def blend_assets() -> ModuleType:
    """The ``blend_assets`` package."""
    return _import_top("blend_assets")


def import_backend(module: str, *, feature: str, owner: str = "") -> ModuleType:
    """Import ``gait_core.<x>`` / ``blend_assets.<x>``, or say clearly that it is not there.

    Parameters
    ----------
    module : str
        Dotted name below the vendored root, e.g. ``"gait_core.blend"``.
    feature : str
        What the user tried to do, for the message (``"Solving blend rates"``).
    owner : str, optional
        Who provides it, for the message.

    Raises
    ------
    BackendMissingError
        When the module itself does not exist in this build.  An ``ImportError`` raised
        *inside* an existing module (a missing wheel, a bug) is not hidden.
    """
    try:
        return _import_top(module)
    except ModuleNotFoundError as error:
        wanted = {module, f"{ADDON_PACKAGE}.{VENDOR_PACKAGE}.{module}"}
        if error.name not in wanted:
            raise
        extra = f" ({owner})" if owner else ""
        raise BackendMissingError(
            f"{feature} is not available yet: {module}{extra} is not part of this build.") from None


def backend_exists(module: str) -> bool:
    """Whether ``gait_core.<x>`` / ``blend_assets.<x>`` is part of this build, without
    importing it (only its light parent package is imported)."""
    name = f"{ADDON_PACKAGE}.{VENDOR_PACKAGE}.{module}" if is_extension() else module
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def backend_function(module: str, names: tuple[str, ...], *, feature: str, owner: str = ""):
    """The first of ``names`` that ``module`` defines (see :func:`import_backend`)."""
    mod = import_backend(module, feature=feature, owner=owner)
    for name in names:
        function = getattr(mod, name, None)
        if callable(function):
            return function
    raise BackendMissingError(
        f"{feature} is not available yet: {module} has no {' / '.join(names)}().")


def user_errors() -> tuple[type[BaseException], ...]:
    """Exception types whose message is shown as-is, without a traceback."""
    return (gait_core().errors.GaitInputError, BackendMissingError)


def error_message(error: BaseException) -> str:
    """One line for a user error: the typed errors' ``message``, else ``str(error)``."""
    text = getattr(error, "message", None) or str(error) or type(error).__name__
    return " ".join(str(text).split())


def call_with_supported(function, /, **kwargs):
    """Call ``function`` with those of ``kwargs`` it declares (tolerates API drift of backends)."""
    try:
        parameters = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return function(**kwargs)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return function(**kwargs)
    return function(**{k: v for k, v in kwargs.items() if k in parameters})


def blend_assets_file(name: str) -> Path:
    """Path of a run-time asset file of ``blend_assets`` (the .blend, standard_models.json)."""
    return Path(blend_assets().__file__).resolve().parent / name
