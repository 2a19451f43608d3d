"""Which Blender this add-on runs in, checked before anything is registered.

The range is the manifest's ``blender_version_min`` .. ``blender_version_max`` (exclusive;
``blender_manifest.toml``, next to this file in the repository and in the installed
extension), so the two never disagree.  Blender itself refuses to enable an extension outside
that range; this check covers the other ways in (a legacy add-on install,
``import addon; addon.register()`` in another bpy module) with a clear message instead of a
failure deep inside the walk actions or an import error of a bundled wheel.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

__all__ = ["UnsupportedBlenderError", "minimum_blender_version", "maximum_blender_version",
           "check_blender_version", "unregister_at_exit", "MANIFEST"]

MANIFEST = Path(__file__).resolve().parent / "blender_manifest.toml"
# Used only if the manifest cannot be read (it always ships with the add-on).
_FALLBACK_MINIMUM = (4, 5, 0)
# The bundled wheels are built for CPython 3.11 (cp311), the Python of Blender 4.2 to 5.0.
_WHEELS_PYTHON = (3, 11)


class UnsupportedBlenderError(RuntimeError):
    """This Blender (or its Python) is older than the add-on needs; the message says which to use."""

    @property
    def message(self) -> str:
        return str(self)


def _version_text(version) -> str:
    return ".".join(str(int(part)) for part in tuple(version)[:3])


def _manifest_version(key: str, manifest: Path):
    try:
        text = manifest.read_text(encoding="utf-8")
    except OSError:
        return None
    # One key of a flat TOML file: a regular expression is enough (no tomllib needed).
    match = re.search(rf'^\s*{key}\s*=\s*"(\d+)\.(\d+)(?:\.(\d+))?"', text, re.MULTILINE)
    if match is None:
        return None
    return int(match[1]), int(match[2]), int(match[3] or 0)


def minimum_blender_version(manifest: Path = MANIFEST) -> tuple[int, int, int]:
    """``blender_version_min`` of the manifest as a tuple, e.g. ``(4, 5, 0)``."""
    return _manifest_version("blender_version_min", manifest) or _FALLBACK_MINIMUM


def maximum_blender_version(manifest: Path = MANIFEST) -> tuple[int, int, int] | None:
    """``blender_version_max`` of the manifest (the first version *not* supported), or None."""
    return _manifest_version("blender_version_max", manifest)


def check_blender_version(version=None, *, python_version=None) -> None:
    """Raise :class:`UnsupportedBlenderError` if this Blender is outside the manifest's range,
    or its Python cannot load the bundled wheels.

    Parameters
    ----------
    version : tuple of int, optional
        Blender's version; default ``bpy.app.version``.
    python_version : tuple of int, optional
        Default ``sys.version_info``.
    """
    if version is None:
        import bpy

        version = bpy.app.version
    python_version = tuple(python_version or sys.version_info[:2])
    minimum, maximum = minimum_blender_version(), maximum_blender_version()
    this = tuple(int(v) for v in tuple(version)[:3])
    if this < minimum:
        raise UnsupportedBlenderError(
            f"Gait Character needs Blender {_version_text(minimum)} or newer (layered walk actions); "
            f"this is Blender {_version_text(version)}. Hint: install Blender 4.5 LTS or later.")
    if maximum is not None and this >= maximum:
        raise UnsupportedBlenderError(
            f"Gait Character supports Blender {_version_text(minimum)} up to, not including, "
            f"{_version_text(maximum)} (its bundled wheels are for Python "
            f"{'.'.join(map(str, _WHEELS_PYTHON))}); this is Blender {_version_text(version)}. "
            "Hint: use Blender 4.5 LTS or 5.0.")
    if python_version[:2] != _WHEELS_PYTHON:
        raise UnsupportedBlenderError(
            f"Gait Character needs Python {'.'.join(map(str, _WHEELS_PYTHON))} (its bundled wheels); this "
            f"Blender runs Python {'.'.join(map(str, python_version[:2]))}. Hint: use Blender 4.5 LTS or 5.0.")


_exit_hooks: list = []


def _run_exit_hooks() -> None:
    while _exit_hooks:
        try:
            _exit_hooks.pop()()
        except Exception:  # already unregistered, or Blender half torn down: nothing to keep
            pass


def unregister_at_exit(unregister) -> None:
    """With bpy as a Python module (``bpy.app.module``), call ``unregister`` before Python exits.

    The bpy 4.5 module hangs at interpreter exit while an operator class is still registered
    (5.0 does not); a script that registers the add-on (``addon.cli make``, a pipeline script)
    would never return.  In Blender itself, add-ons are Blender's to unload.
    """
    import atexit

    import bpy

    if not getattr(bpy.app, "module", False) or unregister in _exit_hooks:
        return
    if not _exit_hooks:
        atexit.register(_run_exit_hooks)
    _exit_hooks.append(unregister)
