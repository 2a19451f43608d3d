"""The people of a batch: person folders (``gait_core.batch.walk_from_folder``'s layout) or a manifest.

A person whose recordings cannot be used (no side video, a bad ``camera.json``) still
becomes a :class:`Person`, with ``error`` set: it costs its own report line, not the batch.
A manifest that cannot be read at all is a :class:`BatchInputError`.
"""
from __future__ import annotations

import csv
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from ._job import LOG_FOLDER, WORK_FOLDER, file_sha256

ROLES = ("side", "front", "side_background", "front_background", "camera", "calibration")
_RESERVED = {LOG_FOLDER, WORK_FOLDER, "report.json", "report.html"}
_SAFE_NAME = re.compile(r"^[^/\\\x00-\x1f.][^/\\\x00-\x1f]*$")


def _gait_core_errors():
    from gait_core import errors

    return errors


class BatchInputError(ValueError):
    """A batch that cannot start: its one-line message names the file or option and a fix."""


@dataclass(frozen=True)
class Person:
    """One person of a batch.

    Attributes
    ----------
    name : str
        The output folder's name (``OUT/<name>/``) and the character's.
    inputs : dict
        Absolute paths by role (``side``, ``front``, ``side_background``,
        ``front_background``, ``camera``, ``calibration``); missing roles are absent.
    error : str or None
        Why this person cannot be made (one line), found before any work.
    """

    name: str
    inputs: dict = field(default_factory=dict)
    error: str | None = None


def _name_problem(name: str) -> str | None:
    if not name or not _SAFE_NAME.match(name) or name.strip() != name:
        return f"{name!r} cannot name an output folder (no leading dot or space, no slashes)."
    if name in _RESERVED:
        return f"{name!r} is a name the batch uses for itself in the output folder; rename the person."
    return None


def person_from_folder(folder: Path, *, camera: Path | None = None, calibration: Path | None = None) -> Person:
    """The person recorded in ``folder`` (side.<video>, optional front.<video>, backgrounds,
    and an optional ``camera.json`` that takes precedence over ``camera``)."""
    from gait_core.batch import walk_from_folder

    folder = Path(folder).absolute()
    name = folder.name
    problem = _name_problem(name)
    if problem:
        return Person(name, error=f"{folder}: {problem}")
    try:
        walk = walk_from_folder(folder)   # the same layout and checks as measure-many
    except _gait_core_errors().GaitInputError as error:
        return Person(name, error=error.message)
    if walk.side is None:
        return Person(name, error=f"{folder}: holds no side.<video> recording. Hint: the chain needs the side "
                                  "view (the front view alone gives no gait); name it side.mp4.")
    inputs = {"side": walk.side, "front": walk.front, "side_background": walk.side_background,
              "front_background": walk.front_background,
              "camera": folder / "camera.json" if (folder / "camera.json").is_file() else camera,
              "calibration": calibration}
    return Person(name, inputs={k: str(Path(v).absolute()) for k, v in inputs.items() if v is not None})


def person_folders(root: Path, *, exclude: tuple[Path, ...] = ()) -> list[Path]:
    """The person folders in ``root``, by name: every visible sub-folder (not ``exclude``)."""
    skip = {Path(p).resolve() for p in exclude}
    return sorted((p for p in Path(root).iterdir()
                   if p.is_dir() and not p.name.startswith(".") and p.resolve() not in skip),
                  key=lambda p: p.name)


def people_from_manifest(manifest: Path, *, camera: Path | None = None,
                         calibration: Path | None = None) -> list[Person]:
    """The people listed in a manifest: CSV with a header (``person,side,front,camera``; also
    ``side_background``, ``front_background``) or JSON (a list of such objects, or
    ``{"people": [...]}``).  Relative paths are relative to the manifest's folder; an empty
    camera is ``camera``.

    Raises
    ------
    BatchInputError
        The manifest cannot be read, lacks a column, or names a person twice.
    """
    manifest = Path(manifest).absolute()
    try:
        text = manifest.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise BatchInputError(f"{manifest}: cannot be read ({getattr(error, 'strerror', None) or error}). "
                              "Hint: give a person folder, or a manifest .csv / .json.") from None
    if manifest.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except ValueError as error:
            raise BatchInputError(f"{manifest}: is not valid JSON ({error}).") from None
        rows = data.get("people") if isinstance(data, dict) else data
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise BatchInputError(f"{manifest}: holds no list of people. Hint: write "
                                  '[{"person": "alice", "side": "alice/side.mp4", "front": ..., "camera": ...}].')
    elif manifest.suffix.lower() == ".csv":
        reader = csv.DictReader(text.splitlines())
        rows = [{(k or "").strip(): (v or "").strip() for k, v in row.items()} for row in reader]
        if reader.fieldnames is None or not {"person", "side"} <= {f.strip() for f in reader.fieldnames}:
            raise BatchInputError(f"{manifest}: needs a header line with the columns person and side "
                                  "(and optionally front, camera). Hint: person,side,front,camera")
    else:
        raise BatchInputError(f"{manifest}: is neither a folder nor a .csv / .json manifest.")
    people, seen = [], set()
    for number, row in enumerate(rows, start=1):
        name = str(row.get("person") or row.get("name") or "").strip()
        where = f"{manifest} (person {number})"
        if not name:
            raise BatchInputError(f"{where}: has no person name.")
        if name in seen:
            raise BatchInputError(f"{where}: names {name!r} a second time; their outputs would collide. "
                                  "Hint: give each person a name of their own.")
        seen.add(name)
        problem = _name_problem(name)
        if problem:
            people.append(Person(name, error=f"{where}: {problem}"))
            continue
        inputs, error = {}, None
        for role in ROLES[:-1]:
            value = str(row.get(role) or "").strip()
            if not value:
                continue
            path = Path(value) if Path(value).is_absolute() else manifest.parent / value
            if not path.exists():
                error = error or f"{path}: {role.replace('_', ' ')} not found. Hint: check the path in {manifest}."
            inputs[role] = str(path.absolute())
        if "side" not in inputs:
            error = error or f"{where}: {name} has no side video. Hint: fill in the side column."
        if "camera" not in inputs and camera is not None:
            inputs["camera"] = str(Path(camera).absolute())
        if calibration is not None:
            inputs["calibration"] = str(Path(calibration).absolute())
        people.append(Person(name, inputs=inputs, error=error))
    return people


# ------------------------------------------------------------------------------ the key
def _file_record(path: Path, previous: dict | None) -> dict:
    """Size, mtime and SHA-256 of a file or frame folder; the previous run's checksum is kept
    when size and mtime are unchanged (a video is read once, not at every re-run)."""
    stat = path.stat()
    record = {"path": str(path), "bytes": stat.st_size, "mtime_ns": stat.st_mtime_ns}
    if path.is_dir():   # a folder of numbered frames
        digest = hashlib.sha256()
        for child in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(f"{child.relative_to(path)}\0{file_sha256(child)}\0".encode())
        record.update(bytes=sum(p.stat().st_size for p in path.rglob("*") if p.is_file()), sha256=digest.hexdigest())
        return record
    if previous and all(previous.get(k) == record[k] for k in ("path", "bytes", "mtime_ns")) \
            and previous.get("sha256"):
        record["sha256"] = previous["sha256"]
    else:
        record["sha256"] = file_sha256(path)
    return record


def person_key(person: Person, *, options: dict, versions: dict, previous: dict | None = None) -> tuple[str, dict]:
    """(the hash that decides whether ``person`` must be made again, the inputs' records).

    The hash covers the inputs' contents (not their paths: a moved recording is the same
    recording), the person's name, the chain's options and the versions of the code,
    Blender and the standard models.
    """
    records = {role: _file_record(Path(path), (previous or {}).get(role)) for role, path in person.inputs.items()}
    material = {"person": person.name, "inputs": {role: r["sha256"] for role, r in records.items()},
                "options": options, "versions": versions}
    key = hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()
    return key, records


def versions(python: str, code_root: Path) -> dict:
    """What the outputs depend on besides the inputs: the batch's format, gait_core's and the
    add-on's versions, bpy's (of ``python``) and the standard models' files."""
    import subprocess
    import tomllib

    import gait_core

    try:
        bpy_version = subprocess.run(
            [python, "-c", "import importlib.metadata as m; print(m.version('bpy'))"],
            capture_output=True, text=True, timeout=60).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        bpy_version = ""
    if not bpy_version:
        raise BatchInputError(f"{python}: has no bpy module to build the characters with. Hint: give --python, "
                              "an interpreter with bpy (e.g. .venv/bin/python after python3 build.py setup).")
    manifest = code_root / "addon" / "blender_manifest.toml"
    with open(manifest, "rb") as stream:
        addon_version = tomllib.load(stream).get("version", "")
    assets = code_root / "blend_assets"
    asset_files = sorted(p for p in assets.rglob("*")
                         if p.is_file() and (p.suffix == ".blend" or p.name == "standard_models.json")
                         and not any(part.startswith(".") for part in p.relative_to(assets).parts))
    return {"batch": 1, "gait_core": gait_core.__version__, "addon": addon_version, "bpy": bpy_version,
            "assets": {str(p.relative_to(code_root)): file_sha256(p) for p in asset_files}}


def scan_signature(folder: Path) -> tuple:
    """What a person folder holds now (names, sizes, mtimes): unchanged over a settling time
    means its recordings have finished arriving."""
    try:
        return tuple(sorted((p.name, s.st_size, s.st_mtime_ns) for p in folder.iterdir()
                            for s in [p.stat()]))
    except OSError:
        return ()
