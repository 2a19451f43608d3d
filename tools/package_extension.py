"""Build the Blender extension zip(s): ``dist/gait_character-<version>-<platform>.zip``.

``python3 build.py extension`` runs ``python -m tools.package_extension``.  Steps:

1. **Wheels.**  Download unmodified PyPI wheels of the run-time dependencies (the pins of
   ``requirements.txt`` minus numpy, which Blender bundles, plus the pure-Python packages osqp
   imports at run time) for each platform with ``pip download --only-binary=:all: --no-deps
   --platform ... --python-version 3.11 --implementation cp --abi cp311`` into
   ``build_tmp/wheels/<platform>/`` (a cache: reruns download nothing).
2. **Manifest check.**  ``addon/blender_manifest.toml`` lists the wheels by file name; the
   resolved files must be exactly those (``--update-manifest`` rewrites the list).  Every
   Blender its ``blender_version_min`` .. ``blender_version_max`` admits must be able to load
   every wheel (:data:`BLENDER_PYTHON`: 4.5 and 5.0 embed Python 3.11, 5.1 Python 3.13).
3. **Stage.**  ``build_tmp/extension/gait_character/`` = ``addon/`` + ``_vendor/gait_core``
   + ``_vendor/blend_assets`` (run-time parts only: not ``factory/``) + ``wheels/`` + a manifest
   limited to the platforms being built.  ``addon/batch`` (the command-line batch runner) and
   the test fixture ``gait_core/synthetic.py`` are left out, and the stage is refused if any
   test, fixture, benchmark or factory file got in.  The vendored packages are sub-packages of the add-on; their
   absolute imports of each other (``from gait_core.errors import ...``) are rewritten to
   relative ones (``from ..gait_core.errors import ...``) in the staged copy only.
4. **Build and validate** with the extension CLI shipped inside the ``bpy`` module
   (``bpy/<ver>/scripts/addons_core/bl_pkg/cli/blender_ext.py build --split-platforms``,
   then ``validate`` on each zip).

Prints wheel and zip sizes and the time of each step.
"""
from __future__ import annotations

import argparse
import ast
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["PLATFORMS", "EXTRA_RUNTIME_PINS", "BLENDER_PYTHON", "runtime_pins", "resolve_wheels", "stage_extension",
           "build_extension", "rewrite_vendored_imports", "blender_ext_cli", "wheel_platforms",
           "wheel_loads_in", "blenders_admitted", "check_python_range", "main"]

ROOT = Path(__file__).resolve().parents[1]
ADDON_DIR = ROOT / "addon"
MANIFEST = ADDON_DIR / "blender_manifest.toml"
BUILD_TMP = ROOT / "build_tmp"
WHEEL_CACHE = BUILD_TMP / "wheels"
STAGE_ROOT = BUILD_TMP / "extension"
DIST = ROOT / "dist"
VENDOR = "_vendor"
VENDORED_PACKAGES = ("gait_core", "blend_assets")

# Blender platform -> pip --platform tags (best first).  Linux: Blender 4.5/5.0 need glibc
# 2.28, so manylinux up to 2_28.  macOS arm64: opencv 4.11's wheel needs macOS 13.
PLATFORMS: dict[str, tuple[str, ...]] = {
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_24_x86_64",
                  "manylinux_2_17_x86_64", "manylinux2014_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_13_0_arm64",),
}
DEFAULT_PLATFORMS = tuple(PLATFORMS)

# Not bundled: Blender ships numpy (1.26 in 4.5/5.0); our wheels are built against it.
BUNDLED_BY_BLENDER = {"numpy"}
# Imported by osqp at run time (its code generation templates) but not in requirements.txt
# because pip pulls them in as dependencies there.  Pinned to the versions tested in .venv.
# Not shipped: joblib, setuptools (osqp's codegen build step only) and cffi (clarabel's
# optional interface); `import cvxpy` and solving with CLARABEL/OSQP/SCS/HiGHS work without.
EXTRA_RUNTIME_PINS = {"jinja2": "3.1.6", "markupsafe": "3.0.4"}

# blend_assets: what the add-on runs (the character, its walk, the typed request, retargeting
# onto the user's own rig) and its data.  Local modules these import (relative imports) are
# added automatically.  Not shipped: blend_assets/factory/ (the studio, asset build and
# calibration: build time) and makehuman_rig.py (a test and benchmark rig from ../shared/data).
BLEND_ASSETS_RUNTIME = ("__init__.py", "skeleton.py", "character.py", "character_data.py", "motion.py",
                        "gait_kinematics.py", "_action_api.py", "spec.py", "retarget.py", "bvh.py",
                        "bone_map.py", "bone_maps/*.json", "standard_models.json", "*.blend")
# addon/ folders that are not part of the extension: addon/batch is the command-line batch
# runner (python -m addon.batch, with tqdm and Dask), run from the repository.
ADDON_EXCLUDED = ("batch",)
# Never in the zip, wherever they are: tests, fixtures, benchmarks and the asset factory.
NOT_SHIPPED = re.compile(r"(^|/)(tests?|benchmarks?|factory|conftest\.py|test_[^/]*\.py|bench_[^/]*\.py"
                         r"|synthetic\.py|makehuman_rig\.py)(/|$)")

# The Python each Blender release embeds.  Every bundled wheel must load in every Blender the
# manifest admits, from blender_version_min up to (not including) blender_version_max: 5.1
# embeds Python 3.13, where the cp311 wheels do not load, so the manifest stops before it.
BLENDER_PYTHON: dict[tuple[int, int], tuple[int, int]] = {
    (4, 2): (3, 11), (4, 3): (3, 11), (4, 4): (3, 11), (4, 5): (3, 11), (5, 0): (3, 11), (5, 1): (3, 13),
}

_PIN = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;#]+)")
_WHEELS_BLOCK = re.compile(r"(?ms)^wheels = \[\n.*?^\]\n")


def _normalise(name: str) -> str:
    """Wheel-file form of a distribution name (PEP 427/503: lower case, runs of -_. -> _)."""
    return re.sub(r"[-_.]+", "_", name).lower()


def runtime_pins(requirements: Path = ROOT / "requirements.txt") -> dict[str, str]:
    """``{name: version}`` to ship: requirements.txt's pins minus Blender's own, plus extras."""
    pins = {}
    for line in requirements.read_text(encoding="utf-8").splitlines():
        match = _PIN.match(line)
        if match and _normalise(match.group(1)) not in BUNDLED_BY_BLENDER:
            pins[match.group(1).lower()] = match.group(2)
    for name, version in EXTRA_RUNTIME_PINS.items():
        pins.setdefault(name, version)
    return pins


def wheel_platforms(filename: str) -> set[str]:
    """Blender platforms a wheel file serves (``any`` -> every platform we build)."""
    tags = Path(filename).stem.split("-")[-1].split(".")
    found = set()
    for tag in tags:
        if tag == "any":
            return set(PLATFORMS)
        if tag.startswith(("manylinux", "musllinux", "linux")):
            if tag.endswith("x86_64"):
                found.add("linux-x64")
            elif tag.endswith("aarch64"):
                found.add("linux-arm64")
        elif tag in ("win_amd64",):
            found.add("windows-x64")
        elif tag.startswith("macosx"):
            if tag.endswith(("arm64", "universal2")):
                found.add("macos-arm64")
            if tag.endswith(("x86_64", "universal2", "intel")):
                found.add("macos-x64")
    return found


def wheel_loads_in(filename: str, python: tuple[int, int]) -> bool:
    """Whether a wheel's Python and ABI tags (PEP 425) let CPython ``python`` import it.

    ``cp311-cp311`` loads in 3.11 only, ``cp39-abi3`` in 3.9 and later, ``py3-none`` anywhere.
    """
    parts = Path(filename).stem.split("-")
    python_tags, abi_tags = parts[-3].split("."), parts[-2].split(".")
    major, minor = python
    for tag in python_tags:
        for abi in abi_tags:
            if tag.startswith("py") and abi == "none" and tag[2:3] in ("", str(major)):
                return True
            if not tag.startswith("cp") or not tag[2:].isdigit() or int(tag[2]) != major:
                continue
            tag_minor = int(tag[3:] or 0)
            if abi == "abi3" and tag_minor <= minor:
                return True
            if tag_minor == minor and abi in (f"cp{major}{minor}", "none"):
                return True
    return False


def _version(text: str | None) -> tuple[int, ...] | None:
    return None if not text else tuple(int(part) for part in text.split("."))


def blenders_admitted(manifest: dict) -> list[tuple[int, int]]:
    """The Blender releases of :data:`BLENDER_PYTHON` the manifest's version range admits."""
    low = _version(manifest.get("blender_version_min")) or (0,)
    high = _version(manifest.get("blender_version_max"))
    return [release for release in BLENDER_PYTHON
            if low[:2] <= release and (high is None or release + (0,) < high)]


def check_python_range(manifest: dict, wheel_names) -> list[str]:
    """Problems with the manifest's Blender range for these wheels (empty = every Blender it
    admits can load every wheel)."""
    problems = []
    for release in blenders_admitted(manifest):
        python = BLENDER_PYTHON[release]
        refused = sorted(Path(name).name for name in wheel_names if not wheel_loads_in(Path(name).name, python))
        if refused:
            problems.append(f"Blender {release[0]}.{release[1]} (Python {python[0]}.{python[1]}) cannot load "
                            f"{', '.join(refused)}: lower blender_version_max, or ship wheels for that Python")
    return problems


def _cached(folder: Path, name: str, version: str) -> Path | None:
    prefix = f"{_normalise(name)}-{version}-"
    hits = sorted(p for p in folder.glob("*.whl") if p.name.lower().startswith(prefix.lower()))
    return hits[0] if hits else None


def resolve_wheels(platform: str, pins: dict[str, str], *, offline: bool = False,
                   log=print) -> list[Path]:
    """Wheels for ``platform`` (downloaded into the cache when missing); sorted by name."""
    folder = WHEEL_CACHE / platform
    folder.mkdir(parents=True, exist_ok=True)
    missing = [(n, v) for n, v in pins.items() if _cached(folder, n, v) is None]
    if missing:
        if offline:
            raise SystemExit(f"package_extension: {platform}: not cached and --offline: "
                             + ", ".join(f"{n}=={v}" for n, v in missing))
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix=".download-", dir=folder) as partial:
            command = [sys.executable, "-m", "pip", "download", "--disable-pip-version-check", "--quiet",
                       "--only-binary=:all:", "--no-deps", "--python-version", "3.11",
                       "--implementation", "cp", "--abi", "cp311", "--dest", partial]
            for tag in PLATFORMS[platform]:
                command += ["--platform", tag]
            command += [f"{n}=={v}" for n, v in missing]
            log(f"  downloading {len(missing)} wheels for {platform}: " + " ".join(f"{n}=={v}" for n, v in missing))
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"package_extension: pip download failed for {platform}:\n{done.stderr.strip()}")
            # Move complete downloads into the cache only now: an interrupted run leaves no
            # half wheel that a later run would take for a cached one.
            for wheel in Path(partial).glob("*.whl"):
                os.replace(wheel, folder / wheel.name)
        log(f"  downloaded in {time.perf_counter() - start:.1f} s")
    wheels = []
    for name, version in pins.items():
        wheel = _cached(folder, name, version)
        if wheel is None:
            raise SystemExit(f"package_extension: {platform}: pip gave no wheel for {name}=={version}")
        if platform not in wheel_platforms(wheel.name):
            raise SystemExit(f"package_extension: {wheel.name} does not serve {platform}")
        wheels.append(wheel)
    return sorted(wheels, key=lambda p: p.name.lower())


# ----------------------------------------------------------------------------- manifest
def manifest_wheel_names(text: str) -> list[str]:
    data = tomllib.loads(text)
    return [Path(w).name for w in data.get("wheels", [])]


def render_wheels_block(names) -> str:
    lines = "".join(f'  "./wheels/{name}",\n' for name in sorted(set(names), key=str.lower))
    return f"wheels = [\n{lines}]\n"


def manifest_for_stage(text: str, platforms: list[str], wheel_names: list[str]) -> str:
    """The repository manifest limited to ``platforms`` and their wheels."""
    if not _WHEELS_BLOCK.search(text):
        raise SystemExit(f"package_extension: {MANIFEST} has no 'wheels = [' ... ']' block")
    text = _WHEELS_BLOCK.sub(lambda _m: render_wheels_block(wheel_names), text, count=1)
    listed = ", ".join(f'"{p}"' for p in platforms)
    text, count = re.subn(r"(?m)^platforms = \[.*\]$", f"platforms = [{listed}]", text)
    if count != 1:
        raise SystemExit(f"package_extension: {MANIFEST} needs one 'platforms = [...]' line")
    return text


def check_manifest(text: str, resolved: dict[str, list[Path]]) -> list[str]:
    """Differences between the manifest's wheel list and the resolved wheels (empty = OK)."""
    listed = manifest_wheel_names(text)
    problems = []
    for platform, wheels in resolved.items():
        want = {w.name for w in wheels}
        have = {name for name in listed if platform in wheel_platforms(name)}
        for name in sorted(want - have):
            problems.append(f"{platform}: {name} is not listed in the manifest")
        for name in sorted(have - want):
            problems.append(f"{platform}: the manifest lists {name}, which the pins do not resolve to")
    return problems


# ----------------------------------------------------------------------------- staging
class VendoringError(SystemExit):
    pass


def rewrite_vendored_imports(vendor_root: Path, *, packages=VENDORED_PACKAGES) -> int:
    """Make the vendored packages' imports of each other relative; returns how many changed.

    ``from gait_core.errors import X`` in ``_vendor/blend_assets/motion.py`` becomes
    ``from ..gait_core.errors import X`` (statements inside functions too).  A plain
    ``import gait_core...`` cannot be rewritten without changing the names it binds, so it
    is refused with the file and line.
    """
    changed = 0
    for path in sorted(vendor_root.rglob("*.py")):
        source = path.read_text(encoding="utf-8")
        tree = ast.parse(source, filename=str(path))
        depth = len(path.relative_to(vendor_root).parent.parts)  # package depth below _vendor
        lines = source.splitlines(keepends=True)
        edits = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.partition(".")[0] in packages:
                        raise VendoringError(
                            f"package_extension: {path}:{node.lineno}: 'import {alias.name}' cannot be "
                            f"vendored; write 'from {alias.name.rpartition('.')[0] or alias.name} import ...' instead")
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                    and node.module.partition(".")[0] in packages:
                edits.append((node.lineno - 1, node.col_offset, node.module))
        for line_index, column, module in sorted(edits, reverse=True):
            line = lines[line_index]
            pattern = re.compile(r"from\s+" + re.escape(module) + r"\b")
            match = pattern.match(line, column)
            if match is None:
                raise VendoringError(f"package_extension: {path}:{line_index + 1}: cannot rewrite this import")
            dots = "." * (depth + 1)
            lines[line_index] = line[:match.start()] + f"from {dots}{module}" + line[match.end():]
            changed += 1
        if edits:
            path.write_text("".join(lines), encoding="utf-8")
    return changed


def _absolute_imports_of(folder: Path, packages=VENDORED_PACKAGES, *, skip: Path | None = None) -> list[str]:
    found = []
    for path in sorted(folder.rglob("*.py")):
        if skip is not None and skip in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else []
            if any(n.partition(".")[0] in packages for n in names):
                found.append(f"{path.relative_to(folder)}:{node.lineno}")
    return found


def _local_imports(path: Path) -> set[str]:
    """Sibling module names a file imports relatively (``from .x import`` / ``from . import x``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                names.add(node.module.partition(".")[0])
            else:
                names.update(a.name for a in node.names)
    return names


def blend_assets_runtime_files(source: Path = ROOT / "blend_assets") -> list[Path]:
    """The run-time files of blend_assets plus the local modules they import."""
    chosen: dict[str, Path] = {}
    for pattern in BLEND_ASSETS_RUNTIME:
        for path in source.glob(pattern):
            chosen[path.relative_to(source).as_posix()] = path
    queue = [p for p in chosen.values() if p.suffix == ".py"]
    while queue:
        for module in _local_imports(queue.pop()):
            candidate = source / f"{module}.py"
            if (source / module).is_dir():
                raise VendoringError(f"package_extension: a run-time module of blend_assets imports the "
                                     f"sub-package {module!r}, which the extension does not ship")
            if candidate.is_file() and candidate.name not in chosen:
                chosen[candidate.name] = candidate
                queue.append(candidate)
    return sorted(chosen.values())


def _not_shipped(names) -> list[str]:
    return sorted(n for n in names if NOT_SHIPPED.search(n))


_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.blend1", ".*")
# The synthetic walker is a test fixture (its home is tools/), never imported at run time.
_GAIT_CORE_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.blend1", ".*", "synthetic.py")


def stage_extension(platforms: list[str], wheels: dict[str, list[Path]], *, stage_root: Path = STAGE_ROOT,
                    log=print) -> Path:
    """Lay out the extension source folder; returns it."""
    stage = stage_root / "gait_character"
    if stage.exists():
        shutil.rmtree(stage)
    stage_root.mkdir(parents=True, exist_ok=True)
    top_level = shutil.ignore_patterns("__pycache__", "*.pyc", ".*", "blender_manifest.toml", VENDOR, "wheels",
                                       *ADDON_EXCLUDED)
    nested = shutil.ignore_patterns("__pycache__", "*.pyc", ".*")
    shutil.copytree(ADDON_DIR, stage, ignore=lambda folder, names: (
        top_level if Path(folder) == ADDON_DIR else nested)(folder, names))
    leaked = _absolute_imports_of(stage)
    if leaked:
        raise VendoringError("package_extension: addon/ must reach gait_core and blend_assets through "
                             "services.core, not absolute imports: " + ", ".join(leaked))
    vendor = stage / VENDOR
    vendor.mkdir()
    (vendor / "__init__.py").write_text(
        '"""gait_core and the run-time parts of blend_assets, vendored by tools/package_extension.py."""\n',
        encoding="utf-8")
    shutil.copytree(ROOT / "gait_core", vendor / "gait_core", ignore=_GAIT_CORE_IGNORE)
    (vendor / "blend_assets").mkdir()
    source = ROOT / "blend_assets"
    runtime = blend_assets_runtime_files(source)
    for path in runtime:
        target = vendor / "blend_assets" / path.relative_to(source)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, target)
    rewritten = rewrite_vendored_imports(vendor)
    leaked = _not_shipped(p.relative_to(stage).as_posix() for p in stage.rglob("*"))
    if leaked:
        raise VendoringError("package_extension: test, fixture, benchmark or factory code would ship: "
                             + ", ".join(leaked))
    log(f"  vendored gait_core ({sum(1 for _ in (vendor / 'gait_core').rglob('*.py'))} modules) and "
        f"blend_assets ({', '.join(p.relative_to(source).as_posix() for p in runtime)}); "
        f"{rewritten} cross imports made relative")
    wheel_dir = stage / "wheels"
    wheel_dir.mkdir()
    names = []
    for platform in platforms:
        for wheel in wheels[platform]:
            target = wheel_dir / wheel.name
            if not target.exists():
                try:
                    os.link(wheel, target)
                except OSError:
                    shutil.copy2(wheel, target)
            names.append(wheel.name)
    text = MANIFEST.read_text(encoding="utf-8")
    (stage / "blender_manifest.toml").write_text(manifest_for_stage(text, platforms, names), encoding="utf-8")
    return stage


# ----------------------------------------------------------------------------- build
def blender_ext_cli() -> Path:
    """The extension CLI shipped inside the ``bpy`` module (no Blender binary needed)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("package_extension: the bpy module is not installed in this Python "
                         "(run it with .venv/bin/python, or python3 build.py extension)")
    base = Path(list(spec.submodule_search_locations)[0])
    hits = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not hits:
        raise SystemExit(f"package_extension: blender_ext.py not found under {base}")
    return hits[-1]


def _run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(blender_ext_cli()), *map(str, args)], capture_output=True, text=True)


@dataclass
class BuildReport:
    zips: dict[str, Path]
    wheels: dict[str, list[Path]]
    stage: Path
    seconds: dict[str, float]


def build_extension(platforms=DEFAULT_PLATFORMS, *, output_dir: Path = DIST, offline: bool = False,
                    update_manifest: bool = False, stage_root: Path = STAGE_ROOT, log=print) -> BuildReport:
    """Resolve wheels, stage, build with ``--split-platforms`` and validate every zip."""
    platforms = list(dict.fromkeys(platforms))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        raise SystemExit(f"package_extension: unknown platform {unknown[0]!r}; known: {', '.join(PLATFORMS)}")
    seconds = {}
    pins = runtime_pins()
    start = time.perf_counter()
    log(f"wheels ({', '.join(f'{n}=={v}' for n, v in pins.items())}):")
    wanted = list(PLATFORMS) if update_manifest else platforms
    resolved = {p: resolve_wheels(p, pins, offline=offline, log=log) for p in wanted}
    seconds["wheels"] = time.perf_counter() - start
    for platform in platforms:
        total = sum(w.stat().st_size for w in resolved[platform])
        log(f"  {platform}: {len(resolved[platform])} wheels, {total / 1e6:.1f} MB")
        for wheel in resolved[platform]:
            log(f"    {wheel.stat().st_size / 1e6:8.2f} MB  {wheel.name}")

    text = MANIFEST.read_text(encoding="utf-8")
    if update_manifest:
        names = [w.name for p in PLATFORMS for w in resolved[p]]
        MANIFEST.write_text(_WHEELS_BLOCK.sub(lambda _m: render_wheels_block(names), text, count=1),
                            encoding="utf-8")
        log(f"updated the wheel list in {MANIFEST.relative_to(ROOT)}")
        text = MANIFEST.read_text(encoding="utf-8")
    problems = check_manifest(text, {p: resolved[p] for p in platforms})
    if problems:
        raise SystemExit("package_extension: addon/blender_manifest.toml does not match the pinned wheels:\n  "
                         + "\n  ".join(problems) + "\nRun: python -m tools.package_extension --update-manifest")

    problems = check_python_range(tomllib.loads(text), [w.name for p in platforms for w in resolved[p]])
    if problems:
        raise SystemExit("package_extension: addon/blender_manifest.toml admits a Blender these wheels do not "
                         "load in:\n  " + "\n  ".join(problems))

    start = time.perf_counter()
    stage = stage_extension(platforms, resolved, stage_root=stage_root, log=log)
    done = _run_cli("validate", stage)
    if done.returncode != 0:
        raise SystemExit(f"package_extension: the staged extension is not valid:\n{done.stdout}{done.stderr}")
    seconds["stage"] = time.perf_counter() - start

    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    done = _run_cli("build", "--source-dir", stage, "--output-dir", output_dir, "--split-platforms")
    if done.returncode != 0:
        raise SystemExit(f"package_extension: blender_ext build failed:\n{done.stdout}{done.stderr}")
    seconds["build"] = time.perf_counter() - start

    version = tomllib.loads(text)["version"]
    zips = {}
    start = time.perf_counter()
    for platform in platforms:
        path = output_dir / f"gait_character-{version}-{platform.replace('-', '_')}.zip"
        if not path.is_file():
            raise SystemExit(f"package_extension: the build did not produce {path}:\n{done.stdout}")
        checked = _run_cli("validate", path)
        if checked.returncode != 0:
            raise SystemExit(f"package_extension: {path.name} is not valid:\n{checked.stdout}{checked.stderr}")
        zips[platform] = path
    seconds["validate"] = time.perf_counter() - start
    for platform, path in zips.items():
        log(f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: {path.stat().st_size / 1e6:.1f} MB")
    log("times: " + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()))
    return BuildReport(zips=zips, wheels={p: resolved[p] for p in platforms}, stage=stage, seconds=seconds)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.package_extension", description=__doc__.split("\n\n")[0])
    parser.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                        help="platform to build (repeatable); default: all of " + ", ".join(PLATFORMS))
    parser.add_argument("--output-dir", type=Path, default=DIST, help="where the zips go (default: dist/)")
    parser.add_argument("--offline", action="store_true", help="use cached wheels only")
    parser.add_argument("--update-manifest", action="store_true",
                        help="rewrite the wheel list of addon/blender_manifest.toml from the pins")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    build_extension(args.platform or DEFAULT_PLATFORMS, output_dir=args.output_dir, offline=args.offline,
                    update_manifest=args.update_manifest)
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
