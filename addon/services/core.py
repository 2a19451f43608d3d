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
from pathlib import Path
from types import ModuleType

__all__ = ["ADDON_PACKAGE", "VENDOR_PACKAGE", "UserError", "is_extension", "gait_core", "blend_assets",
           "gait_core_module", "blend_assets_module", "user_errors", "error_message", "blend_assets_file"]

# ``addon`` from the repository, ``bl_ext.user_default.gait_character`` when installed.
ADDON_PACKAGE = __package__.rpartition(".")[0]
VENDOR_PACKAGE = "_vendor"


class UserError(RuntimeError):
    """An add-on error shown to the user as-is (one line, no traceback), like gait_core's
    ``GaitInputError`` (e.g. ``assets.AssetError``)."""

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
    return importlib.import_module(name)


def gait_core() -> ModuleType:
    """The ``gait_core`` package (light: errors, camera, features)."""
    return _import_top("gait_core")


def blend_assets() -> ModuleType:
    """The ``blend_assets`` package."""
    return _import_top("blend_assets")


def gait_core_module(name: str) -> ModuleType:
    """``gait_core.<name>`` (e.g. ``"camera"``, ``"defaults"``), the vendored copy when installed."""
    return _import_top(f"gait_core.{name}")


def blend_assets_module(name: str) -> ModuleType:
    """``blend_assets.<name>`` (e.g. ``"spec"``, ``"motion"``), the vendored copy when installed."""
    return _import_top(f"blend_assets.{name}")


def user_errors() -> tuple[type[BaseException], ...]:
    """Exception types whose message is shown as-is, without a traceback."""
    return (gait_core().errors.GaitInputError, UserError)


def error_message(error: BaseException) -> str:
    """One line for a user error: the typed errors' ``message``, else ``str(error)``."""
    text = getattr(error, "message", None) or str(error) or type(error).__name__
    return " ".join(str(text).split())


def blend_assets_file(name: str) -> Path:
    """Path of a run-time asset file of ``blend_assets`` (the .blend, standard_models.json)."""
    return Path(blend_assets().__file__).resolve().parent / name
