"""The Blender 4.5 LTS part of the suite: collected only under bpy 4.5 (``.venv-bpy45``).

``python3 build.py test`` runs the main suite in ``.venv`` (bpy 5.0) and then
``pytest tests/bpy45`` in ``.venv-bpy45`` (bpy 4.5.x, the same runtime pins); the main suite
skips this folder.  What runs here is what a user on the LTS does: the extension zip built
and installed into a fresh user folder, the panel's workflow through its operators, the saved
file reopened and played, and the same character as on 5.0.
"""
from __future__ import annotations

import pytest

LTS = (4, 5)

try:
    import bpy
except ImportError:  # no Blender here at all: nothing of this folder can run
    bpy = None

if bpy is None or tuple(bpy.app.version[:2]) != LTS:
    # The main suite (bpy 5.0) skips this folder; build.py runs it in .venv-bpy45.
    collect_ignore_glob = ["*.py"]


@pytest.fixture(scope="session")
def lts_zip(tmp_path_factory):
    """The linux-x64 extension zip, built as ``python3 build.py extension`` builds it, by the
    extension CLI of this Blender 4.5 (so 4.5 also validates the manifest)."""
    from tools import package_extension as pkg

    out = tmp_path_factory.mktemp("dist")
    logs = []
    report = pkg.build_extension(["linux-x64"], output_dir=out, stage_root=out / "stage", log=logs.append)
    print("\n".join(logs))
    assert "/4.5/" in str(pkg.blender_ext_cli())
    return report.zips["linux-x64"]
