"""One person of a batch: the Blender subprocess, its outputs checked, moved into place at once.

:func:`run_person` runs wherever the scheduler puts it (a thread of the local pool, a Dask
worker) and uses the standard library only: it never imports ``bpy``, ``addon`` or
``gait_core``, so a Dask worker receives it by value and needs nothing but the shared paths.
The Blender work is a fresh interpreter (``python -m addon.batch._blender``): bpy is not
fork-safe, Dask's workers are daemonic (no child processes of their own through
multiprocessing), and a crash in Blender then costs this person only.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

STATE_FILE = "batch.json"            # per person, in OUT/<person>/: the key and the outputs' checksums
STATE_SCHEMA = "gait-batch-person/1"
WORK_FOLDER = ".batch-work"          # inside OUT: each run's temporary folder, renamed into place
LOG_FOLDER = "logs"                  # OUT/logs/<person>.log: the Blender process's own output

# Set by a Dask nanny for its own worker process (distributed.nanny.pre-spawn-environ): a
# Blender started from a worker would inherit them, and the low malloc trim threshold with
# one BLAS thread made a make ~25 % slower here.  A job carries the batch's own values.
WORKER_ENVIRON = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

# Output kinds in report order, and how each is recognised by its first bytes.
OUTPUT_KINDS = ("features", "sheet", "blend_rates", "blend", "preview", "gltf")
_PNG = b"\x89PNG\r\n\x1a\n"
_ZSTD = b"\x28\xb5\x2f\xfd"          # a compressed .blend
_GZIP = b"\x1f\x8b"


# ------------------------------------------------------------------------------ outputs
def _json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def find_outputs(folder: Path) -> dict[str, str]:
    """The outputs ``make`` (and the glTF step) wrote into ``folder``, by kind: file names.

    Recognised by content and extension rather than by fixed names (``features.json`` today,
    person-named files tomorrow): the features JSON has schema ``gait-features/*``, the blend
    rates a ``body`` and a ``motion`` part.
    """
    found: dict[str, str] = {}
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")
                   and p.name != STATE_FILE)
    for path in files:
        suffix = path.suffix.lower()
        if suffix == ".json":
            data = _json(path)
            if not isinstance(data, dict):
                continue
            if str(data.get("schema", "")).startswith("gait-features"):
                found.setdefault("features", path.name)
            elif "body" in data and "motion" in data:
                found.setdefault("blend_rates", path.name)
        elif suffix == ".png" and ("sheet" in path.stem or "sheet" not in found):
            found["sheet"] = path.name
        elif suffix == ".blend":
            found.setdefault("blend", path.name)
        elif suffix in (".mp4", ".mkv", ".avi", ".mov"):
            found.setdefault("preview", path.name)
        elif suffix in (".glb", ".gltf"):
            found.setdefault("gltf", path.name)
    return found


def _looks_valid(kind: str, path: Path) -> str | None:
    """None if ``path`` looks like a complete file of its kind, else what is wrong with it."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as stream:
            head = stream.read(16)
    except OSError as error:
        return f"cannot be read ({error.strerror})"
    if size == 0:
        return "is empty"
    if kind in ("features", "blend_rates"):
        return None if isinstance(_json(path), dict) else "is not a JSON object"
    if kind == "sheet":
        return None if head.startswith(_PNG) else "is not a PNG image"
    if kind == "blend":
        return None if head.startswith((b"BLENDER", _ZSTD, _GZIP)) else "is not a .blend file"
    if kind == "preview":
        return None if head[4:8] == b"ftyp" or head.startswith(_PNG) or path.suffix.lower() != ".mp4" \
            else "is not an MP4 video"
    if kind == "gltf":
        return None if head.startswith(b"glTF") or path.suffix.lower() == ".gltf" else "is not a GLB file"
    return None


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_outputs(folder: Path, outputs: dict[str, dict], *, required: tuple[str, ...]) -> str | None:
    """None if every output recorded in a person's state is there, unchanged and valid."""
    missing = [kind for kind in required if kind not in outputs]
    if missing:
        return f"no {', '.join(missing)} output"
    for kind, record in outputs.items():
        path = folder / record["file"]
        problem = _looks_valid(kind, path)
        if problem is None and (path.stat().st_size != record["bytes"] or file_sha256(path) != record["sha256"]):
            problem = "changed since the batch wrote it"
        if problem:
            return f"{path.name} {problem}"
    return None


def read_state(folder: Path) -> dict | None:
    state = _json(folder / STATE_FILE)
    return state if isinstance(state, dict) and state.get("schema") == STATE_SCHEMA else None


# ------------------------------------------------------------------------------ the process
def _stage_seconds(log_text: str) -> dict[str, float]:
    """``make``'s own timings (its summary line ``times: measure 1.79 s, ...``) and the glTF step's."""
    seconds: dict[str, float] = {}
    for line in log_text.splitlines():
        if line.startswith("times:"):
            for stage, value in re.findall(r"([A-Za-z_ ]+?) ([0-9.]+) s", line[len("times:"):]):
                with contextlib.suppress(ValueError):
                    seconds[stage.strip(" ,")] = float(value)
    return seconds


def _error_line(log_text: str, returncode: int, log_path: Path) -> str:
    """make's one error line (exit code 2), or what became of a process that crashed."""
    lines = [line.strip() for line in log_text.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    if returncode == 2 and errors:
        return errors[-1][len("error:"):].strip()
    if returncode < 0:
        with contextlib.suppress(ValueError):
            name = signal.Signals(-returncode).name
            return f"the Blender process was killed by {name}; its output is in {log_path}."
        return f"the Blender process was killed by signal {-returncode}; its output is in {log_path}."
    last = next((line for line in reversed(lines) if not line.startswith(("File ", "^", "~"))), "")
    return (f"the Blender process failed (exit code {returncode}: {last[:200]}); its output is in {log_path}."
            if last else f"the Blender process failed (exit code {returncode}); its output is in {log_path}.")


class Cancelled(Exception):
    """The batch was stopped while this person's Blender process ran (it was killed)."""


def _run(command: list[str], *, env: dict, log_path: Path, timeout_s: float | None, cwd: str,
         cancel=None) -> tuple[int, float | None]:
    """Run ``command`` with its output into ``log_path``; (exit code, peak memory in MiB)."""
    with open(log_path, "wb") as log:
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                   env=env, cwd=cwd, start_new_session=True)
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    peak_mib = None
    try:
        if hasattr(os, "wait4"):
            # wait4 gives this child's own peak memory (ru_maxrss, KiB on Linux), which
            # RUSAGE_CHILDREN cannot once several people run side by side.
            while True:
                pid, status, usage = os.wait4(process.pid, os.WNOHANG)
                if pid:
                    process.returncode = os.waitstatus_to_exitcode(status)
                    peak_mib = usage.ru_maxrss / 1024.0
                    break
                if deadline is not None and time.monotonic() > deadline:
                    raise subprocess.TimeoutExpired(command, timeout_s)
                if cancel is not None and cancel():
                    raise Cancelled()
                time.sleep(0.05)
        else:
            process.wait(timeout=timeout_s)
    except BaseException:
        # A timeout, Ctrl-C or a cancelled Dask task: the Blender process (and anything it
        # started: its own session) goes too.
        with contextlib.suppress(OSError):
            os.killpg(process.pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            process.wait(timeout=10)
        raise
    return process.returncode, peak_mib


def make_command(job: dict, out: Path) -> list[str]:
    """The command line of one person's Blender process."""
    inputs, options = job["inputs"], job["options"]
    command = [job["python"], "-m", "addon.batch._blender"]
    if options.get("gltf"):
        command.append("--gltf")
    command += ["make", "--side", inputs["side"], "--out", str(out), "--name", job["person"],
                "--walk-cycles", str(options["cycles"]),
                "--preview-size", str(options["preview_size"][0]), str(options["preview_size"][1])]
    for role in ("front", "side_background", "front_background", "camera", "calibration"):
        if inputs.get(role):
            command += [f"--{role.replace('_', '-')}", inputs[role]]
    if options.get("key") not in (None, "auto"):
        command += ["--key", str(options["key"])]
    for name in ("key_tolerance", "fps"):
        if options.get(name) is not None:
            command += [f"--{name.replace('_', '-')}", str(options[name])]
    if not options.get("asymmetry", True):
        command.append("--no-asymmetry")
    return command


def run_person(job: dict, cancel=None) -> dict:
    """Make one person's outputs in ``OUT/<person>/``, all at once or not at all.

    Parameters
    ----------
    job : dict
        ``person``, ``inputs`` (absolute paths by role: side, front, side_background,
        front_background, camera, calibration), ``options`` (cycles, preview_size, gltf, key,
        key_tolerance, fps, asymmetry), ``out_dir``, ``python`` (an interpreter with bpy),
        ``code_root`` (the folder holding ``addon``), ``key`` (the hash of inputs, versions and
        options), ``inputs_record`` (the inputs' checksums), ``timeout_s``.

    Returns
    -------
    dict
        ``status`` ("done" or "failed"), ``error`` (one line, or None), ``seconds`` (``total``
        and make's stages), ``peak_memory_mib`` of the Blender process, ``host``, ``log``.
    """
    started = time.perf_counter()
    person = job["person"]
    out_dir = Path(job["out_dir"])
    target = out_dir / person
    logs = out_dir / LOG_FOLDER
    logs.mkdir(parents=True, exist_ok=True)
    log_path = logs / f"{person}.log"
    outcome = {"person": person, "status": "failed", "error": None, "seconds": {}, "peak_memory_mib": None,
               "host": socket.gethostname(), "pid": os.getpid(), "log": f"{LOG_FOLDER}/{person}.log"}
    (out_dir / WORK_FOLDER).mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f"{person}.", dir=out_dir / WORK_FOLDER))
    try:
        made = work / person
        env = dict(os.environ)
        for name, value in job.get("environ", {}).items():   # as where the batch was started
            if value is None:
                env.pop(name, None)
            else:
                env[name] = value
        env["PYTHONPATH"] = os.pathsep.join([job["code_root"]] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        env.setdefault("PYTHONUNBUFFERED", "1")
        try:
            returncode, peak_mib = _run(make_command(job, made), env=env, log_path=work / "log",
                                        timeout_s=job.get("timeout_s"), cwd=job["code_root"], cancel=cancel)
        except subprocess.TimeoutExpired:
            returncode, peak_mib = None, None
        except Cancelled:
            outcome["error"] = "not made: the batch was stopped (Ctrl-C) while Blender ran."
            return outcome
        log_text = (work / "log").read_text(encoding="utf-8", errors="replace")
        os.replace(work / "log", log_path)
        outcome["peak_memory_mib"] = peak_mib
        outcome["seconds"] = _stage_seconds(log_text)
        if returncode is None:
            outcome["error"] = (f"the Blender process took longer than {job['timeout_s']:g} s and was stopped; "
                                f"its output is in {log_path}.")
            return outcome
        if returncode != 0:
            outcome["error"] = _error_line(log_text, returncode, log_path)
            return outcome
        found = find_outputs(made) if made.is_dir() else {}
        required = tuple(kind for kind in OUTPUT_KINDS if kind != "gltf" or job["options"].get("gltf"))
        missing = [kind for kind in required if kind not in found]
        if missing:
            outcome["error"] = (f"make finished but wrote no {', '.join(missing)} output; "
                                f"its output is in {log_path}.")
            return outcome
        for kind, name in found.items():
            problem = _looks_valid(kind, made / name)
            if problem:
                outcome["error"] = f"{target / name}: {problem}; its output is in {log_path}."
                return outcome
        outputs = {kind: {"file": name, "bytes": (made / name).stat().st_size, "sha256": file_sha256(made / name)}
                   for kind, name in found.items()}
        outcome["seconds"]["total"] = time.perf_counter() - started
        state = {"schema": STATE_SCHEMA, "person": person, "key": job["key"], "inputs": job["inputs_record"],
                 "options": job["options"], "versions": job.get("versions", {}), "outputs": outputs,
                 "seconds": outcome["seconds"], "peak_memory_mib": peak_mib, "host": outcome["host"],
                 "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        (made / STATE_FILE).write_text(json.dumps(state, indent=1, allow_nan=False) + "\n", encoding="utf-8")
        error = _commit(made, target, work)
        if error:
            outcome["error"] = error
            return outcome
        outcome["status"] = "done"
        return outcome
    finally:
        shutil.rmtree(work, ignore_errors=True)
        outcome["seconds"]["total"] = time.perf_counter() - started


def _commit(made: Path, target: Path, work: Path) -> str | None:
    """Put ``made`` in place of ``target`` by renames in one file system.

    A ``target`` the batch made before (it has a state file) is replaced; anything else in
    its place is left alone and the person fails.
    """
    if target.exists() or target.is_symlink():
        if not target.is_dir() or (read_state(target) is None and any(target.iterdir())):
            return (f"{target}: exists and was not made by the batch; not replaced. "
                    "Hint: move it away, or give another --out folder.")
        os.replace(target, work / "previous")
    try:
        os.replace(made, target)
    except OSError as error:
        with contextlib.suppress(OSError):
            os.replace(work / "previous", target)
        return f"{target}: moving the outputs into place failed ({error.strerror}); the previous outputs were kept."
    return None
