"""Which Blender this add-on runs in, checked before anything is registered.

The minimum version is the manifest's ``blender_version_min`` (``blender_manifest.toml``, next
to this file in the repository and in the installed extension), so the two never disagree.
Blender itself refuses to enable an extension below that version; this check covers the
other ways in (a legacy add-on install, ``import addon; addon.register()`` in an old bpy
module) with a clear message instead of a failure deep inside the walk actions.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

__all__ = ["UnsupportedBlenderError", "minimum_blender_version", "check_blender_version", "MANIFEST"]

MANIFEST = Path(__file__).resolve().parent / "blender_manifest.toml"
# Used only if the manifest cannot be read (it always ships with the add-on).
_FALLBACK_MINIMUM = (4, 5, 0)
_MINIMUM_PYTHON = (3, 11)


class UnsupportedBlenderError(RuntimeError):
    """This Blender (or its Python) is older than the add-on needs; the message says which to use."""

    @property
    def message(self) -> str:
        return str(self)


def _version_text(version) -> str:
    return ".".join(str(int(part)) for part in tuple(version)[:3])


def minimum_blender_version(manifest: Path = MANIFEST) -> tuple[int, int, int]:
    """``blender_version_min`` of the manifest as a tuple, e.g. ``(4, 5, 0)``."""
    try:
        text = manifest.read_text(encoding="utf-8")
    except OSError:
        return _FALLBACK_MINIMUM
    # One key of a flat TOML file: a regular expression is enough (tomllib needs Python 3.11,
    # which is what this check guards).
    match = re.search(r'^\s*blender_version_min\s*=\s*"(\d+)\.(\d+)(?:\.(\d+))?"', text, re.MULTILINE)
    if match is None:
        return _FALLBACK_MINIMUM
    return int(match[1]), int(match[2]), int(match[3] or 0)


def check_blender_version(version=None, *, python_version=None) -> None:
    """Raise :class:`UnsupportedBlenderError` if this Blender is older than the manifest's minimum.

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
    minimum = minimum_blender_version()
    if tuple(int(v) for v in tuple(version)[:3]) < minimum:
        raise UnsupportedBlenderError(
            f"Gait Character needs Blender {_version_text(minimum)} or newer (layered walk actions); "
            f"this is Blender {_version_text(version)}. Hint: install Blender 4.5 LTS or later.")
    if python_version[:2] < _MINIMUM_PYTHON:
        raise UnsupportedBlenderError(
            f"Gait Character needs Python {'.'.join(map(str, _MINIMUM_PYTHON))} (its bundled wheels); this "
            f"Blender runs Python {'.'.join(map(str, python_version[:2]))}. Hint: install Blender 4.5 LTS or later.")
