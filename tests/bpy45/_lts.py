"""Helpers of the Blender 4.5 LTS part (tests/bpy45): the repository, Blender's own packages."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def bpy50_python() -> Path:
    """The main environment's Python (bpy 5.0), for the comparison with 5.0."""
    python = Path(os.environ.get("GAIT_BPY50_PYTHON") or ROOT / ".venv" / "bin" / "python")
    if not python.is_file():
        pytest.fail(f"{python} is missing: run `python3 build.py test` (it sets up .venv and .venv-bpy45)")
    return python


def bpy_only_site(folder: Path) -> Path:
    """A folder exposing only bpy and numpy (what Blender itself brings) from this Python."""
    import numpy

    site_packages = Path(numpy.__file__).resolve().parents[1]
    folder.mkdir()
    for name in ("bpy", "numpy"):
        source = site_packages / name
        assert source.is_dir(), source
        (folder / name).symlink_to(source, target_is_directory=True)
    return folder
