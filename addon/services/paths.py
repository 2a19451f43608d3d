"""Folders and file names the add-on reads and writes.

- User data (caches, default outputs): ``bpy.utils.extension_path_user(<package>, create=True)``
  when installed as an extension; from a repository run, ``$GAIT_CHARACTER_USER_DIR`` if set,
  else Blender's user data folder ``<user resources>/datafiles/gait_character``.
- Outputs go to the folder set in the panel; when it is empty, to ``//gait_output`` next to
  the saved .blend file, or to ``<user data>/output`` for an unsaved file.

Existing files are never replaced unless the user ticked *Overwrite* (gait_core's
``force`` convention): :func:`check_writable` raises ``OutputFileError`` otherwise.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from . import core

__all__ = ["user_data_dir", "output_dir", "abspath", "check_writable", "safe_stem"]

USER_DIR_ENV = "GAIT_CHARACTER_USER_DIR"


def user_data_dir() -> Path:
    """The add-on's writable user folder (created)."""
    import bpy

    if core.is_extension():
        return Path(bpy.utils.extension_path_user(core.ADDON_PACKAGE, create=True))
    override = os.environ.get(USER_DIR_ENV)
    if override:
        folder = Path(override)
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    return Path(bpy.utils.user_resource('DATAFILES', path="gait_character", create=True))


def abspath(path: str) -> Path | None:
    """A panel path (maybe ``//relative`` to the .blend) as an absolute ``Path``; None if empty."""
    import bpy

    text = (path or "").strip()
    if not text:
        return None
    return Path(bpy.path.abspath(text)).expanduser()


def output_dir(settings) -> Path:
    """The output folder for ``settings`` (not created here)."""
    import bpy

    chosen = abspath(settings.output_dir)
    if chosen is not None:
        return chosen
    if bpy.data.filepath:
        return Path(bpy.path.abspath("//gait_output"))
    return user_data_dir() / "output"


def check_writable(path: Path, *, overwrite: bool) -> Path:
    """Refuse an existing ``path`` unless ``overwrite`` (raises ``OutputFileError``)."""
    errors = core.gait_core().errors
    if path.is_dir():
        raise errors.OutputFileError("is a folder.", source=str(path), hint="Choose a file name.")
    if path.exists() and not overwrite:
        raise errors.OutputFileError(
            "exists already; not overwritten.", source=str(path),
            hint="Choose another output folder or name, or tick Overwrite in the Output panel.")
    return path


_UNSAFE = re.compile(r"[^\w.\- ]+", re.UNICODE)


def safe_stem(text: str, *, default: str = "gait") -> str:
    """A file-name stem from a video name or user text (keeps letters of any script)."""
    stem = _UNSAFE.sub("_", (text or "").strip()).strip(" ._")
    return stem or default
