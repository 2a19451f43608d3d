"""The Blender extension zip: built from the repository, valid, and working once installed.

The install check runs a fresh Python in which only ``bpy`` and ``numpy`` (Blender's own
bundled packages) are importable: no repository on ``sys.path``, no ``.venv`` site-packages.
So ``cv2``, ``scipy``, ``cvxpy`` and ``gait_core`` can only come from the installed extension.
Wheels are cached under ``build_tmp/wheels`` (the first run downloads ~130 MB from PyPI).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

from tools import package_extension as pkg

ROOT = Path(__file__).resolve().parents[1]
PLATFORM = "linux-x64"


def test_manifest_declares_the_extension():
    manifest = tomllib.loads((ROOT / "addon" / "blender_manifest.toml").read_text(encoding="utf-8"))
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "gait_character" and manifest["name"] == "Gait Character"
    assert manifest["type"] == "add-on"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert manifest["blender_version_min"] == "4.5.0"
    assert manifest["blender_version_max"] == "5.1.0"   # 5.1 embeds Python 3.13 (README, Blender versions)
    assert "files" in manifest["permissions"]
    assert set(manifest["platforms"]) == set(pkg.PLATFORMS)
    assert len(manifest["tagline"]) <= 64 and not manifest["tagline"].endswith((".", "!", "?"))
    from gait_core import __version__

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert manifest["version"] == __version__ == pyproject["project"]["version"]
    # numpy comes with Blender; shipping another copy would shadow it.
    assert not any(Path(w).name.startswith("numpy-") for w in manifest["wheels"])
    for platform in pkg.PLATFORMS:
        names = {Path(w).name.split("-")[0].lower() for w in manifest["wheels"]
                 if platform in pkg.wheel_platforms(w)}
        assert {"scipy", "opencv_python_headless", "cvxpy", "clarabel", "osqp", "scs"} <= names, platform


def test_pins_come_from_requirements_without_numpy():
    pins = pkg.runtime_pins()
    assert pins["scipy"] == "1.17.1" and pins["opencv-python-headless"] == "4.11.0.86"
    assert pins["cvxpy"] == "1.7.5"
    assert "numpy" not in pins


@pytest.mark.parametrize("filename, platforms", [
    ("scipy-1.17.1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", {"linux-x64"}),
    ("cvxpy-1.7.5-cp311-cp311-macosx_10_9_universal2.whl", {"macos-arm64", "macos-x64"}),
    ("scs-3.3.2-cp311-cp311-win_amd64.whl", {"windows-x64"}),
    ("jinja2-3.1.6-py3-none-any.whl", set(pkg.PLATFORMS)),
])
def test_wheel_platforms(filename, platforms):
    assert pkg.wheel_platforms(filename) == platforms


@pytest.mark.parametrize("filename, loads_in", [
    ("scipy-1.17.1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", {(3, 11)}),
    ("clarabel-0.11.1-cp39-abi3-win_amd64.whl", {(3, 10), (3, 11), (3, 12), (3, 13)}),
    ("opencv_python_headless-4.11.0.86-cp312-abi3-macosx_13_0_arm64.whl", {(3, 12), (3, 13)}),
    ("jinja2-3.1.6-py3-none-any.whl", {(3, 10), (3, 11), (3, 12), (3, 13)}),
    ("scs-3.3.2-cp313-cp313-win_amd64.whl", {(3, 13)}),
])
def test_wheel_python_tags(filename, loads_in):
    for python in ((3, 10), (3, 11), (3, 12), (3, 13)):
        assert pkg.wheel_loads_in(filename, python) == (python in loads_in), python


def test_a_blender_range_the_wheels_cannot_serve_is_refused():
    wheels = ["scipy-1.17.1-cp311-cp311-win_amd64.whl", "jinja2-3.1.6-py3-none-any.whl"]
    assert pkg.blenders_admitted({"blender_version_min": "4.5.0", "blender_version_max": "5.1.0"}) == [(4, 5), (5, 0)]
    assert pkg.check_python_range({"blender_version_min": "4.5.0", "blender_version_max": "5.1.0"}, wheels) == []
    (problem,) = pkg.check_python_range({"blender_version_min": "4.5.0"}, wheels)
    assert "Blender 5.1 (Python 3.13) cannot load scipy-1.17.1-cp311-cp311-win_amd64.whl" in problem
    assert "blender_version_max" in problem and "jinja2" not in problem


def test_the_addon_refuses_a_blender_past_the_manifests_range():
    from addon import _compat

    assert _compat.maximum_blender_version() == (5, 1, 0)
    _compat.check_blender_version((4, 5, 18), python_version=(3, 11))
    _compat.check_blender_version((5, 0, 1), python_version=(3, 11))
    with pytest.raises(_compat.UnsupportedBlenderError, match=r"up to, not including, 5\.1\.0.*this is Blender 5\.1\.0"):
        _compat.check_blender_version((5, 1, 0), python_version=(3, 13))
    with pytest.raises(_compat.UnsupportedBlenderError, match=r"needs Python 3\.11.*runs Python 3\.13"):
        _compat.check_blender_version((5, 0, 1), python_version=(3, 13))


def test_vendored_cross_imports_become_relative(tmp_path, monkeypatch):
    root = tmp_path / "fake_ext"
    vendor = root / "_vendor"
    (vendor / "gait_core").mkdir(parents=True)
    (vendor / "blend_assets").mkdir()
    for init in (root, vendor, vendor / "gait_core", vendor / "blend_assets"):
        (init / "__init__.py").write_text("", encoding="utf-8")
    (vendor / "gait_core" / "errors.py").write_text("class GaitInputError(ValueError):\n    pass\n")
    (vendor / "blend_assets" / "studio.py").write_text(textwrap.dedent("""\
        from __future__ import annotations
        from gait_core.errors import (GaitInputError,
                                      GaitInputError as Alias)


        def late():
            from gait_core.errors import GaitInputError  # lazy, inside a function
            return GaitInputError
        """))
    assert pkg.rewrite_vendored_imports(vendor) == 2
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    studio = importlib.import_module("fake_ext._vendor.blend_assets.studio")
    errors = importlib.import_module("fake_ext._vendor.gait_core.errors")
    assert studio.GaitInputError is errors.GaitInputError is studio.late() is studio.Alias

    (vendor / "blend_assets" / "bad.py").write_text("import gait_core.errors\n")
    with pytest.raises(SystemExit, match=r"bad\.py:1"):
        pkg.rewrite_vendored_imports(vendor)


INSTALL_CHECK = textwrap.dedent("""\
    import importlib, json, os, sys, time
    sys.path.append(os.environ["GAIT_TEST_BPY_ONLY"])
    repo = os.environ["GAIT_TEST_REPO"]
    report = {"repo_on_path": [p for p in sys.path if p and os.path.realpath(p).startswith(repo)]}
    import bpy
    start = time.perf_counter()
    result = bpy.ops.extensions.package_install_files(
        filepath=sys.argv[1], repo="user_default", enable_on_install=True)
    report["install_s"] = time.perf_counter() - start
    report["install_result"] = sorted(result)
    report["enabled"] = [a.module for a in bpy.context.preferences.addons if "gait" in a.module]
    report["operators"] = sorted(dir(bpy.ops.gait_character))
    report["heavy_after_enable"] = [m for m in ("cv2", "scipy", "cvxpy") if m in sys.modules]
    ext = importlib.import_module("bl_ext.user_default.gait_character")
    report["register_s"] = ext.LAST_REGISTER_SECONDS
    report["extension_file"] = ext.__file__
    core = importlib.import_module("bl_ext.user_default.gait_character.services.core")
    report["gait_core_file"] = core.gait_core().__file__
    report["blend_assets_file"] = core.blend_assets().__file__
    report["top_level_gait_core"] = "gait_core" in sys.modules
    # A vendored module that needs the numerical stack and relative imports inside _vendor.
    blend = importlib.import_module("bl_ext.user_default.gait_character._vendor.gait_core.blend")
    report["vendored_blend"] = blend.__file__
    start = time.perf_counter()
    import cv2, numpy, scipy, scipy.optimize, cvxpy
    report["import_s"] = time.perf_counter() - start
    report["files"] = {m.__name__: m.__file__ for m in (cv2, scipy, cvxpy, numpy)}
    ok, png = cv2.imencode(".png", numpy.zeros((8, 8, 3), numpy.uint8))
    report["cv2_png"] = bool(ok) and cv2.imdecode(png, cv2.IMREAD_COLOR).shape == (8, 8, 3)
    x = cvxpy.Variable(3)
    problem = cvxpy.Problem(cvxpy.Minimize(cvxpy.sum_squares(x - numpy.array([1.0, 2.0, 3.0]))),
                            [cvxpy.sum(x) == 1, x >= 0])
    report["qp"] = {s: round(problem.solve(solver=s), 4) for s in ("CLARABEL", "OSQP", "SCS")}
    lp = scipy.optimize.linprog([1, 1], A_ub=[[-1, -2]], b_ub=[-2], method="highs")
    report["lp"] = round(float(lp.fun), 6)
    paths = importlib.import_module("bl_ext.user_default.gait_character.services.paths")
    report["user_dir"] = str(paths.user_data_dir())
    settings = bpy.context.scene.gait_character
    settings.output_dir = os.path.join(os.environ["GAIT_TEST_TMP"], "outputs")
    settings.side_video = os.path.join(os.environ["GAIT_TEST_TMP"], "absent walk.mp4")
    try:
        bpy.ops.gait_character.measure()
        report["measure_error"] = None
    except RuntimeError as error:
        report["measure_error"] = str(error)
    # A real measurement with the installed code and wheels (OpenCV decodes the mp4).
    settings.side_video = os.environ["GAIT_TEST_VIDEO"]
    settings.focal_px = 280.0
    start = time.perf_counter()
    report["measure_result"] = sorted(bpy.ops.gait_character.measure())
    report["measure_s"] = time.perf_counter() - start
    report["features"] = json.loads(settings.features_json)
    report["outputs"] = sorted(os.listdir(settings.output_dir))
    print("REPORT " + json.dumps(report))
    """)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    pytest.importorskip("bpy")
    out = tmp_path_factory.mktemp("dist")
    logs = []
    report = pkg.build_extension([PLATFORM], output_dir=out, stage_root=out / "stage", log=logs.append)
    print("\n".join(logs))
    return report


def test_build_produces_a_valid_zip_with_vendored_code_and_wheels(built):
    zip_path = built.zips[PLATFORM]
    assert zip_path.name == "gait_character-0.1.0-linux_x64.zip"
    size_mb = zip_path.stat().st_size / 1e6
    print(f"{zip_path.name}: {size_mb:.1f} MB; times {built.seconds}")
    with zipfile.ZipFile(zip_path) as archive:
        names = set(archive.namelist())
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode("utf-8"))
    assert {"__init__.py", "properties.py", "panels.py", "services/core.py", "operators/measure.py",
            "_vendor/gait_core/__init__.py", "_vendor/gait_core/errors.py", "_vendor/gait_core/features.py",
            "_vendor/blend_assets/__init__.py", "_vendor/blend_assets/skeleton.py"} <= names
    assert not any("__pycache__" in n or n.endswith(".pyc") or n.startswith("tests/") for n in names)
    wheels = {n for n in names if n.startswith("wheels/")}
    assert {f"wheels/{w.name}" for w in built.wheels[PLATFORM]} == wheels
    assert not any("win_amd64" in n or "macosx" in n for n in wheels)
    assert manifest["build"]["generated"]["platforms"] == [PLATFORM]
    # What a user downloads: the linux wheels (~130 MB) plus our code (well under 1 MB);
    # a much larger zip means something unwanted got in (caches, other platforms' wheels).
    assert 100 < size_mb < 150


# What the extension runs of blend_assets: the character, its walk and the retargeting.
RUNTIME_BLEND_ASSETS = {"__init__.py", "skeleton.py", "character.py", "character_data.py", "motion.py",
                        "gait_kinematics.py", "_action_api.py", "standard_models.json", "gait_character.blend"}


def _addon_named_blend_assets_modules() -> set[str]:
    """Every blend_assets module the add-on's code names (imports through services.core)."""
    import re

    pattern = re.compile(r"""blend_assets_module\(\s*["'](\w+)["']|["']blend_assets\.(\w+)["']""")
    found = set()
    for path in (ROOT / "addon").rglob("*.py"):
        if "batch" in path.relative_to(ROOT / "addon").parts:
            continue
        for match in pattern.finditer(path.read_text(encoding="utf-8")):
            found.add(match.group(1) or match.group(2))
    return found


def test_the_zip_ships_what_runs_and_no_test_fixture_benchmark_or_factory_code(built):
    with zipfile.ZipFile(built.zips[PLATFORM]) as archive:
        names = archive.namelist()
    code = [n for n in names if not n.startswith("wheels/")]
    print(f"{len(code)} files besides the wheels:\n  " + "\n  ".join(sorted(code)))
    forbidden = [n for n in code if any(part in {"tests", "test", "benchmarks", "factory", "batch", "conftest.py"}
                                        or part.startswith(("test_", "bench_"))
                                        or part in {"synthetic.py", "makehuman_rig.py", "studio.py", "calibrate.py",
                                                    "check_motion.py", "studio_config.py"}
                                        for part in n.split("/"))]
    assert forbidden == []
    vendored = {n.removeprefix("_vendor/blend_assets/") for n in code
                if n.startswith("_vendor/blend_assets/") and not n.endswith("/")}
    assert RUNTIME_BLEND_ASSETS <= vendored
    modules = {Path(n).stem for n in vendored if n.endswith(".py")}
    assert _addon_named_blend_assets_modules() <= modules   # nothing the add-on calls is missing
    # The add-on itself: every module of addon/ except the command-line batch runner.
    shipped_addon = {n for n in code if n.endswith(".py") and not n.startswith("_vendor/")}
    in_repo = {p.relative_to(ROOT / "addon").as_posix() for p in (ROOT / "addon").rglob("*.py")
               if "batch" not in p.relative_to(ROOT / "addon").parts and "__pycache__" not in p.parts}
    assert shipped_addon == in_repo


def test_every_blender_the_zip_admits_loads_every_wheel(built):
    with zipfile.ZipFile(built.zips[PLATFORM]) as archive:
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode("utf-8"))
        wheels = [Path(n).name for n in archive.namelist() if n.startswith("wheels/") and n.endswith(".whl")]
    admitted = pkg.blenders_admitted(manifest)
    assert admitted == [(4, 5), (5, 0)]
    for release in admitted:
        python = pkg.BLENDER_PYTHON[release]
        assert [w for w in wheels if not pkg.wheel_loads_in(w, python)] == [], release
    # Without the maximum, Blender 5.1's Python 3.13 would get cp311 wheels it cannot load.
    assert any(not pkg.wheel_loads_in(w, pkg.BLENDER_PYTHON[(5, 1)]) for w in wheels)
    assert pkg.check_python_range(manifest, wheels) == []


def _bpy_only_site(folder: Path) -> Path:
    """A folder exposing only bpy and numpy (what Blender itself brings) from this Python."""
    import numpy

    # Once imported, ``bpy`` is Blender's scripts package, so find the module's folder next
    # to numpy in this environment's site-packages.
    site_packages = Path(numpy.__file__).resolve().parents[1]
    folder.mkdir()
    for name in ("bpy", "numpy"):
        source = site_packages / name
        assert source.is_dir(), source
        (folder / name).symlink_to(source, target_is_directory=True)
    return folder


def test_installed_extension_works_from_its_own_files(built, tmp_path):
    from gait_core.camera import ViewCamera
    from tools.synthetic import SyntheticWalker

    camera = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
    truth = SyntheticWalker(side_camera=camera).write_videos(tmp_path / "walk", views=("side",))
    user = tmp_path / "blender user"
    environment = {
        "PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp_path),
        "BLENDER_USER_RESOURCES": str(user), "GAIT_TEST_BPY_ONLY": str(_bpy_only_site(tmp_path / "site")),
        "GAIT_TEST_REPO": str(ROOT.resolve()), "GAIT_TEST_TMP": str(tmp_path),
        "GAIT_TEST_VIDEO": str(tmp_path / "walk" / "side.mp4"),
    }
    script = tmp_path / "install_check.py"
    script.write_text(INSTALL_CHECK, encoding="utf-8")
    # -S: no site-packages of this interpreter; -E: ignore PYTHONPATH & co.
    done = subprocess.run([sys.executable, "-S", "-E", str(script), str(built.zips[PLATFORM])],
                          capture_output=True, text=True, cwd=tmp_path, env=environment, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads(next(l for l in done.stdout.splitlines() if l.startswith("REPORT "))[7:])
    print(json.dumps({k: report[k] for k in ("install_s", "register_s", "import_s", "measure_s")}))

    installed = user / "extensions" / "user_default" / "gait_character"
    site_packages = user / "extensions" / ".local" / "lib" / "python3.11" / "site-packages"
    assert report["repo_on_path"] == []
    assert report["install_result"] == ["FINISHED"]
    assert (installed / "blender_manifest.toml").is_file(), "package_install_files reported FINISHED but installed nothing"
    assert report["enabled"] == ["bl_ext.user_default.gait_character"]
    assert {"measure", "measure_cancel", "load_features", "solve_blend_rates", "build_character",
            "preview_render", "export", "show_sheet"} <= set(report["operators"])
    assert report["heavy_after_enable"] == []
    assert report["register_s"] < 0.1
    assert Path(report["extension_file"]).parent == installed
    assert Path(report["gait_core_file"]).parent == installed / "_vendor" / "gait_core"
    assert Path(report["blend_assets_file"]).parent == installed / "_vendor" / "blend_assets"
    assert report["top_level_gait_core"] is False
    assert Path(report["vendored_blend"]).is_relative_to(installed / "_vendor")
    for module in ("cv2", "scipy", "cvxpy"):
        assert Path(report["files"][module]).is_relative_to(site_packages), (module, report["files"][module])
    assert report["cv2_png"] is True
    assert report["qp"] == {"CLARABEL": 9.0, "OSQP": 9.0, "SCS": 9.0}
    assert report["lp"] == pytest.approx(1.0)
    assert Path(report["user_dir"]) == user / "extensions" / ".user" / "user_default" / "gait_character"
    assert report["measure_error"] is not None and "absent walk.mp4" in report["measure_error"]
    assert "Traceback" not in report["measure_error"]
    assert report["measure_result"] == ["FINISHED"]
    assert report["features"]["height_m"] == pytest.approx(truth["height_m"], abs=0.04)
    assert report["outputs"] == ["side.features.json", "side.sheet.png"]
