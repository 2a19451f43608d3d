#!/usr/bin/env python3
"""Gait Character: the one entry point for set-up, tests, demo, assets, packaging and benchmarks.

Usage::

    python3 build.py test [pytest args...]   # set up .venv, run the whole test suite
    python3 build.py demo                    # set up .venv, run the main job on the bundled sample
    python3 build.py assets                  # rebuild blend_assets/ (.blend + standard_models.json)
    python3 build.py calibrate --camera camera.json --out calibration.json
                                             # the arm swing of your camera set-up vs the studio's
    python3 build.py extension               # build dist/gait_character-<version>-<platform>.zip
    python3 build.py bench [--quick]         # write BENCHMARKS.md and benchmarks/latest.json
    python3 build.py setup                   # only create / refresh .venv

Runs under any Python 3.11 (no third-party packages needed): everything else happens inside
``.venv``, which is created on first use and rebuilt when the requirement files change.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
REQUIREMENT_FILES = (ROOT / "requirements.txt", ROOT / "requirements-dev.txt")
STAMP = VENV / ".gait-character-requirements.sha256"
SUPPORTED_PYTHON = (3, 11)


def _venv_python() -> Path:
    return VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _requirements_digest() -> str:
    digest = hashlib.sha256()
    for path in REQUIREMENT_FILES:
        digest.update(path.read_bytes())
    digest.update(f"{sys.version_info[:2]}".encode())
    return digest.hexdigest()


def _run(cmd: list[str | os.PathLike], **kwargs) -> int:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.call([str(c) for c in cmd], cwd=kwargs.pop("cwd", ROOT), **kwargs)


def ensure_venv() -> Path:
    """Create ``.venv`` if it is missing or stale and install the pinned requirements."""
    if sys.version_info[:2] != SUPPORTED_PYTHON:
        sys.exit(
            f"build.py: Python {SUPPORTED_PYTHON[0]}.{SUPPORTED_PYTHON[1]} is required "
            f"(bpy 5.0 is built for it); this is {sys.version.split()[0]}. "
            "Run it with python3.11."
        )
    wanted = _requirements_digest()
    python = _venv_python()
    if python.exists() and STAMP.exists() and STAMP.read_text().strip() == wanted:
        return python
    print(f"build.py: setting up {VENV.relative_to(ROOT)} (pinned requirements)", flush=True)
    if not python.exists():
        venv.EnvBuilder(with_pip=True, clear=True).create(VENV)
    pip = [python, "-m", "pip", "--disable-pip-version-check"]
    if _run(pip + ["install", "--quiet", "--upgrade", "pip"]) != 0:
        sys.exit("build.py: could not upgrade pip inside .venv")
    if _run(pip + ["install", "--quiet", "-r", ROOT / "requirements-dev.txt"]) != 0:
        sys.exit("build.py: installing requirements-dev.txt failed (see pip's message above)")
    STAMP.write_text(wanted + "\n")
    return python


def cmd_setup(_args: list[str]) -> int:
    ensure_venv()
    return 0


def cmd_test(args: list[str]) -> int:
    python = ensure_venv()
    code = _run([python, "-m", "pytest", *args])
    return code


def cmd_demo(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "tools.demo", *args])


def cmd_assets(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "blend_assets.build", *args])


def cmd_calibrate(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "blend_assets.calibrate", *args])


def cmd_extension(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "tools.package_extension", *args])


def cmd_bench(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "benchmarks.run", *args])


COMMANDS = {
    "setup": cmd_setup,
    "test": cmd_test,
    "demo": cmd_demo,
    "assets": cmd_assets,
    "calibrate": cmd_calibrate,
    "extension": cmd_extension,
    "bench": cmd_bench,
}


def main(argv: list[str]) -> int:
    if not argv or argv[0] in {"-h", "--help", "help"} or argv[0] not in COMMANDS:
        print(__doc__)
        return 0 if argv and argv[0] in {"-h", "--help", "help"} else 2
    return COMMANDS[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
