#!/usr/bin/env python3
"""Gait Character: the one entry point for set-up, tests, demo, assets, packaging and benchmarks.

Usage::

    python3 build.py test [pytest args...]   # set up both venvs, run the whole test suite (the
                                             # args go to the main suite) and the Blender 4.5 part
    python3 build.py test45 [pytest args...] # only the Blender 4.5 LTS part (tests/bpy45/ and the
                                             # walk, character and retargeting tests on 4.5)
    python3 build.py demo                    # set up .venv, run the main job on the bundled sample
    python3 build.py assets                  # rebuild blend_assets/ (.blend + standard_models.json)
    python3 build.py calibrate --camera camera.json --out calibration.json
                                             # the arm swing of your camera set-up vs the studio's
    python3 build.py extension               # build dist/gait_character-<version>-<platform>.zip
    python3 build.py bench [--quick]         # write BENCHMARKS.md and benchmarks/latest.json
    python3 build.py setup                   # only create / refresh .venv and .venv-bpy45

Runs under any Python 3.11 (no third-party packages needed): everything else happens inside
``.venv`` (bpy 5.0, requirements-dev.txt) and, for the tests, ``.venv-bpy45`` (bpy 4.5 LTS,
requirements-bpy45.txt: the same runtime pins), each created on first use and rebuilt when
its requirement files change.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SUPPORTED_PYTHON = (3, 11)
STAMP_NAME = ".gait-character-requirements.sha256"
# The Blender 4.5 LTS part of the suite, run in .venv-bpy45 after the main suite: the LTS tests
# proper, and the main suite's walk-action, character and retargeting tests again on 4.5.
BPY45_TESTS = ("tests/bpy45", "tests/test_motion.py", "tests/test_remix_keeps_actions.py", "tests/test_character.py",
               "tests/test_retarget.py")


@dataclass(frozen=True)
class Environment:
    """A virtual environment of the project: its folder and the requirement file it installs."""
    folder: Path
    requirements: Path          # what pip installs (-r of requirements.txt inside)
    stamped: tuple              # every file whose content the stamp covers

    @property
    def python(self) -> Path:
        return self.folder / ("Scripts/python.exe" if os.name == "nt" else "bin/python")

    @property
    def stamp(self) -> Path:
        return self.folder / STAMP_NAME


MAIN_ENV = Environment(ROOT / ".venv", ROOT / "requirements-dev.txt",
                       (ROOT / "requirements.txt", ROOT / "requirements-dev.txt"))
BPY45_ENV = Environment(ROOT / ".venv-bpy45", ROOT / "requirements-bpy45.txt",
                        (ROOT / "requirements.txt", ROOT / "requirements-bpy45.txt"))
VENV = MAIN_ENV.folder


def _requirements_digest(env: Environment = MAIN_ENV) -> str:
    digest = hashlib.sha256()
    for path in env.stamped:
        digest.update(path.read_bytes())
    digest.update(f"{sys.version_info[:2]}".encode())
    return digest.hexdigest()


def _run(cmd: list[str | os.PathLike], **kwargs) -> int:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.call([str(c) for c in cmd], cwd=kwargs.pop("cwd", ROOT), **kwargs)


def ensure_venv(env: Environment = MAIN_ENV) -> Path:
    """Create ``env`` if it is missing or stale and install its pinned requirements."""
    if sys.version_info[:2] != SUPPORTED_PYTHON:
        sys.exit(
            f"build.py: Python {SUPPORTED_PYTHON[0]}.{SUPPORTED_PYTHON[1]} is required "
            f"(bpy 4.5 and 5.0 are built for it); this is {sys.version.split()[0]}. "
            "Run it with python3.11."
        )
    wanted = _requirements_digest(env)
    python = env.python
    name = env.folder.relative_to(ROOT)
    if python.exists() and env.stamp.exists() and env.stamp.read_text().strip() == wanted:
        return python
    print(f"build.py: setting up {name} (pinned requirements of {env.requirements.name})", flush=True)
    if not python.exists():
        venv.EnvBuilder(with_pip=True, clear=True).create(env.folder)
    pip = [python, "-m", "pip", "--disable-pip-version-check"]
    if _run(pip + ["install", "--quiet", "--upgrade", "pip"]) != 0:
        sys.exit(f"build.py: could not upgrade pip inside {name}")
    if _run(pip + ["install", "--quiet", "-r", env.requirements]) != 0:
        sys.exit(f"build.py: installing {env.requirements.name} into {name} failed (see pip's message above)")
    env.stamp.write_text(wanted + "\n")
    return python


def cmd_setup(_args: list[str]) -> int:
    ensure_venv()
    ensure_venv(BPY45_ENV)
    return 0


def _run_bpy45_part(args: list[str]) -> int:
    python = ensure_venv(BPY45_ENV)
    # The comparison with 5.0 runs a script in the main environment too.
    env = dict(os.environ, GAIT_BPY50_PYTHON=str(MAIN_ENV.python))
    # test45 tests/bpy45/test_x.py picks its own tests; other arguments go with the default set.
    chosen = [] if any((ROOT / a.split("::")[0]).exists() for a in args if not a.startswith("-")) else BPY45_TESTS
    return _run([python, "-m", "pytest", *chosen, *args], env=env)


def cmd_test(args: list[str]) -> int:
    """The main suite (bpy 5.0, with ``args``), then the Blender 4.5 part; fails if either fails."""
    python = ensure_venv()
    ensure_venv(BPY45_ENV)
    main_code = _run([python, "-m", "pytest", *args])
    lts_code = _run_bpy45_part([])
    verdict = lambda code: "passed" if code == 0 else f"FAILED (exit {code})"
    print(f"build.py test: main suite (bpy 5.0) {verdict(main_code)}; "
          f"Blender 4.5 LTS part ({', '.join(BPY45_TESTS)}) {verdict(lts_code)}", flush=True)
    return main_code or lts_code


def cmd_test45(args: list[str]) -> int:
    ensure_venv()  # the 4.5-vs-5.0 comparison needs both
    return _run_bpy45_part(args)


def cmd_demo(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "tools.demo", *args])


def cmd_assets(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "blend_assets.factory.build", *args])


def cmd_calibrate(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "blend_assets.factory.calibrate", *args])


def cmd_extension(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "tools.package_extension", *args])


def cmd_bench(args: list[str]) -> int:
    python = ensure_venv()
    return _run([python, "-m", "benchmarks.run", *args])


COMMANDS = {
    "setup": cmd_setup,
    "test": cmd_test,
    "test45": cmd_test45,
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
